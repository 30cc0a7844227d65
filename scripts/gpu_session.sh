#!/usr/bin/env bash
# One GPU session on the device machine, from the repository root:
#   install the CPU engine wheel (.devcarry/*.whl) with this checkout's Python sources
#   over it, run the GPU tests (CUDA vs CPU parity, fast mode, divergence), then the GPU
#   benchmark. Logs and JSON go to $OUT (default ./out).
#
#   run(command="bash scripts/gpu_session.sh", carry=[".devcarry"], kind="nvidia-h100-x1")
#
# Environment: SESSION_TESTS=0 skips the tests, SESSION_BENCH=0 the benchmark,
# BENCH_ARGS passes options to benches/gpu_bench.py, PYTEST_ARGS to pytest;
# TEST_TIMEOUT and BENCH_TIMEOUT (seconds, default 300) bound each part.
set -uo pipefail
OUT=${OUT:-$PWD/out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
SITE=/tmp/softbody-site
rc=0

{
  nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv
  python3 -c 'import cupy, numpy; print("cupy", cupy.__version__, "numpy", numpy.__version__)'
} >"$OUT/env.txt" 2>&1
cat "$OUT/env.txt"

wheel=$(ls .devcarry/softbody-*.whl 2>/dev/null | head -1)
if [ -z "$wheel" ]; then
  echo "no wheel in .devcarry/: the CPU engine is missing, parity tests will fail" | tee -a "$OUT/env.txt"
else
  python3 -m pip install -q --no-index --no-deps --no-compile --target "$SITE" "$wheel" || rc=1
fi
mkdir -p "$SITE/softbody"
cp -r python/softbody/. "$SITE/softbody/"   # newest sources; the wheel's _core stays
export PYTHONPATH=$SITE
export SOFTBODY_CUDA_SOURCE=$PWD/cuda/softbody.cu

python3 - <<'PY' 2>&1 | tee "$OUT/compile.txt"
import time
from softbody.backends import cuda_loader
for mode in cuda_loader.MODES:
    t0 = time.perf_counter()
    mod = cuda_loader.load_module(mode)
    names = cuda_loader.kernel_names()
    print(f"{mode}: {len(names)} kernels compiled in {time.perf_counter() - t0:.1f} s")
    for n in names:
        k = mod.get_function(n)
        print(f"  {n}: {k.num_regs} regs, {k.local_size_bytes} B local, {k.shared_size_bytes} B shared")
PY

if [ "${SESSION_TESTS:-1}" != 0 ]; then
  timeout "${TEST_TIMEOUT:-300}" python3 -m pytest -q -rsfP -p no:cacheprovider tests/test_cuda_parity.py \
    --junitxml="$OUT/pytest_gpu.xml" ${PYTEST_ARGS:-} 2>&1 | tee "$OUT/pytest_gpu.log"
  [ "${PIPESTATUS[0]}" = 0 ] || rc=1
fi
if [ "${SESSION_BENCH:-1}" != 0 ]; then
  timeout "${BENCH_TIMEOUT:-300}" python3 benches/gpu_bench.py --out "$OUT/gpu_bench.json" ${BENCH_ARGS:-} 2>&1 | tee "$OUT/gpu_bench.log"
  [ "${PIPESTATUS[0]}" = 0 ] || rc=1
fi
exit $rc
