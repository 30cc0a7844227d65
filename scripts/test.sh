#!/usr/bin/env bash
# The test command: set-up, lint, Rust tests, CUDA compile check, the CUDA kernels in
# host emulation, pytest (viewer under Xvfb; notebook widget and replay in headless Chromium).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" = 0 ] && [ -x scripts/ci_viewer_deps.sh ]; then
    scripts/ci_viewer_deps.sh
fi
scripts/setup.sh "dev,viewer,bench,notebook,mpi"
. .venv/bin/activate

echo "== lint"
cargo fmt --all -- --check
cargo clippy --release --all-targets -- -D warnings
cargo clippy --release --features python -- -D warnings
ruff check python tests benches scripts
ruff format --check python tests benches scripts
clang-format --dry-run --Werror cuda/*.cu tests/host_emulation/*.h tests/host_emulation/*.cpp
python -m mypy.stubtest softbody._core
# The facade and the engines it creates (the Engine Protocol is the contract they keep),
# and the benchmark harness.
python -m mypy --follow-imports=silent python/softbody/simulation.py python/softbody/backends/__init__.py \
    python/softbody/backends/base.py python/softbody/backends/cpu.py python/softbody/stability.py \
    python/softbody/machine.py python/softbody/savefile.py python/softbody/config.py \
    python/softbody/errors.py python/softbody/grid.py python/softbody/contract.py \
    python/softbody/ensemble.py python/softbody/ensemble_file.py python/softbody/distributed/ \
    python/softbody/bench/
# Parameter studies (pandas, tqdm and Dask are checked as untyped: no stub packages).
python -m mypy --follow-imports=silent --ignore-missing-imports python/softbody/study/

echo "== cargo test"
cargo test --release

echo "== CUDA source compiles (NVRTC, sm_90)"
if [ -f scripts/check_cuda_compile.py ]; then
    python scripts/check_cuda_compile.py
fi

echo "== CUDA kernels on the host (g++ emulation), bit for bit against the CPU engine"
if command -v g++ >/dev/null; then
    tests/host_emulation/run.sh
    tests/host_emulation/run_parity.sh
else
    echo "skipped: no g++"
fi

echo "== pytest"
if command -v xvfb-run >/dev/null && [ -z "${DISPLAY:-}" ]; then
    xvfb-run -a -s "-screen 0 1280x1024x24" python -m pytest -ra "$@"
else
    python -m pytest -ra "$@"
fi
