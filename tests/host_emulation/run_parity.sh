#!/usr/bin/env bash
# The CUDA engine's fused, resident and cluster kernels without a GPU (build.sh, fake/cupy):
# tests/test_cuda_parity.py's GPU tests against the CPU engine, bit for bit, on the
# small grids (every CUDA thread is a fiber on one core: the big grids take too long),
# without the Ctrl-C tests (they time a real GPU); then fuzz_parity.py (random call
# sequences, every exact engine against the CPU after every call).
# EMU_SCHEDULE_SEED=N: threads run in a pseudo-random order (an order-dependent result
# is a race). EMU_BARRIER_TIMEOUT=1: the resident kernel's grid barrier gives up at once
# (SOFTBODY_BARRIER_SPINS=0), so each resident engine falls back to the graph path.
#   tests/host_emulation/run_parity.sh [pytest args]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${TMPDIR:-/tmp}/softbody-host-emulation"
if [ -n "${EMU_BARRIER_TIMEOUT:-}" ]; then
    build="$build-barrier-timeout"
    export EMU_DEFS="${EMU_DEFS:-} -DSOFTBODY_BARRIER_SPINS=0u"
fi
build="$("$here/build.sh" "$build" | tail -n 1)"
cd "$repo"
export SOFTBODY_CUDA_CACHE="$build/cache" SOFTBODY_HOST_EMULATION="$build" PYTHONPATH="$here/fake${PYTHONPATH:+:$PYTHONPATH}"
python -m pytest -q -p no:cacheprovider tests/test_cuda_parity.py \
    -k "not ctrl_c and not 1000x1000 and not 2048x2048 and not 256x256 and not 300-200 and not recaptures" "$@"
# The ensemble kernel: every member of softbody.Ensemble(backend="cuda") against the CPU.
python -m pytest -q -p no:cacheprovider tests/test_ensemble.py -k cuda
# A card that refuses clusters of more than 8 blocks: the engine takes a portable shape.
EMU_PORTABLE_CLUSTERS=1 python -m pytest -q -p no:cacheprovider tests/test_cuda_parity.py \
    -k "parity_with_cpu and 37x53 or name_the_kernel"
# Graph captures depend on the host code alone: the recapture test in smoke mode.
SOFTBODY_HOST_SMOKE=1 python -m pytest -q -p no:cacheprovider tests/test_cuda_parity.py -k recaptures
python "$here/fuzz_parity.py"
# DistributedSimulation on the CUDA engines (rows_pair, device checkpoints): two MPI ranks
# against one-process Simulations, where an MPI launcher is installed.
if command -v mpirun >/dev/null && python -c "import mpi4py" 2>/dev/null; then
    for backend in cuda cuda-fast; do
        SOFTBODY_DIST_BACKEND=$backend OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
            OMPI_MCA_btl_vader_single_copy_mechanism=none \
            mpirun -n 2 --oversubscribe --bind-to none python -m mpi4py -m pytest -q -p no:cacheprovider \
            tests/test_distributed.py -k "call_sequence and (random or tearing or bend) or velocities or divergence or replayed or band_cut"
    done
fi
