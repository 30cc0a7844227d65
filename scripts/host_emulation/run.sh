#!/usr/bin/env bash
# The CUDA engine's extended path without a GPU: cuda/softbody.cu compiled for the host
# (g++, no contraction; shim.h stands in for the CUDA built-ins, one thread at a time)
# and driven by backends/cuda.py through a NumPy stand-in for CuPy (fake/cupy). Then
# tests/test_cuda_extras.py's GPU tests run against the CPU engine, bit for bit.
# This checks the kernel's arithmetic and the host's buffer rotation, torn bits and
# divergence handling; not the CUDA compiler, not races. Only the extended kernel runs
# (the stream and resident kernels need warps and barriers).
#   scripts/host_emulation/run.sh [pytest args]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${TMPDIR:-/tmp}/softbody-host-emulation"
mkdir -p "$build"
defs=$(cd "$repo" && python -c "from softbody.backends import cuda_loader as L; print(' '.join(o for o in L.COMPILE_OPTIONS[L.EXTENDED_MODE] if o.startswith('-D')))")
g++ -O2 -ffp-contract=off -fno-fast-math -std=c++17 -shared -fPIC -Wno-unknown-pragmas \
    -include "$here/shim.h" -I "$repo/cuda" $defs "$here/driver.cpp" -o "$build/libemu.so"
cd "$repo"
SOFTBODY_HOST_EMULATION="$build/libemu.so" PYTHONPATH="$here/fake${PYTHONPATH:+:$PYTHONPATH}" \
    python -m pytest -q -p no:cacheprovider tests/test_cuda_extras.py -k "not switching" "$@"
