#!/usr/bin/env bash
# The CUDA engine's extended path without a GPU: cuda/softbody.cu compiled for the host
# (build.sh: g++, no contraction; shim.h stands in for the CUDA built-ins) and driven by
# backends/cuda.py through a NumPy stand-in for CuPy (fake/cupy). Then
# tests/test_cuda_extras.py's GPU tests run against the CPU engine, bit for bit.
# This checks the kernel's arithmetic and the host's buffer rotation, torn bits and
# divergence handling; not the CUDA compiler, not races. (run_parity.sh: the stream and
# resident kernels, tests/test_cuda_parity.py.)
#   scripts/host_emulation/run.sh [pytest args]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="$("$here/build.sh" | tail -n 1)"
cd "$repo"
SOFTBODY_CUDA_CACHE="$build/cache" SOFTBODY_HOST_EMULATION="$build" PYTHONPATH="$here/fake${PYTHONPATH:+:$PYTHONPATH}" \
    python -m pytest -q -p no:cacheprovider tests/test_cuda_extras.py -k "not switching" "$@"
