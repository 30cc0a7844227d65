#!/usr/bin/env bash
# The CUDA engine's extended path without a GPU: cuda/softbody.cu compiled for the host
# (build.sh: g++, no contraction; shim.h stands in for the CUDA built-ins) and driven by
# backends/cuda.py through a NumPy stand-in for CuPy (fake/cupy). Then
# tests/test_cuda_extras.py's GPU tests run against the CPU engine, bit for bit, and
# tests/test_notebook_widget_engines.py drives the notebook widget on both CUDA backends.
# This checks the kernel's arithmetic and the host's buffer rotation, torn bits and
# divergence handling; not the CUDA compiler, not races. (run_parity.sh: the stream and
# resident kernels, tests/test_cuda_parity.py.)
#   tests/host_emulation/run.sh [pytest args]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="$("$here/build.sh" | tail -n 1)"
cd "$repo"
export SOFTBODY_CUDA_CACHE="$build/cache" SOFTBODY_HOST_EMULATION="$build" PYTHONPATH="$here/fake${PYTHONPATH:+:$PYTHONPATH}"
python -m pytest -q -p no:cacheprovider tests/test_cuda_extras.py -k "not switching" "$@"
# The notebook widget's Python side on both CUDA backends (stepping thread, frames packed
# from sim.positions, pause, keys, the grab, set_state from another cell); no browser.
python -m pytest -q -p no:cacheprovider tests/test_notebook_widget_engines.py -k cuda
# softbody bench gpu end to end (CUDA events, the device copy, every variant, the JSON):
# the fake's timings mean nothing, but the harness must not first fail on the GPU machine.
bench="$build/bench"
rm -rf "$bench"
python -m softbody.bench gpu --sizes 16 --repeats 2 --min-repeat-s 0.001 --warmup-s 0 --no-calls --quiet --out "$bench"
python - "$bench" <<'PY'
import glob, json, sys
from softbody import steps_per_pass_options
from softbody.bench.gpu import GPU_BACKENDS
(path,) = glob.glob(f"{sys.argv[1]}/gpu-*.json")
doc = json.load(open(path))
want = {(b, k) for b in GPU_BACKENDS for k in steps_per_pass_options(b)}
got = {(r["backend"], r["steps_per_pass"]) for r in doc["records"] if r["clock"] == "cuda-events"}
assert want <= got and not doc["skipped"], (sorted(want - got), doc["skipped"])
assert doc["bandwidth"]["device_copy"]["gbps"] > 0
print(f"bench gpu under emulation: {len(doc['records'])} points timed by events, {path}")
PY
python -m softbody.bench ensemble --backend cuda --sizes 8x16 --repeats 2 --min-repeat-s 0.001 --warmup-s 0 --quiet --out "$bench"
