#!/usr/bin/env bash
# One GPU session on the device machine, from the repository root:
#   install the CPU engine wheel (.devcarry/*.whl), refuse it unless it was built from
#   this checkout's engine sources (scripts/source_hash.py), put this checkout's Python
#   sources over it, then run the stages named in $STAGES (default "tests,bench"):
#     tests   the GPU tests (CUDA vs CPU parity, fast mode, divergence, the extended step)
#     quick   scripts/gpu_quick.py (a few sizes, the small-grid call pattern)
#     tune    scripts/gpu_tune.py (stream_kernel shapes; TUNE_ARGS)
#     bench   softbody bench gpu (BENCH_ARGS)
#     cpu     softbody bench cpu on this host's cores (CPU_ARGS), the 16-core experiment,
#             and every fused depth (DEPTH_ARGS)
#     terms   softbody bench terms on the CPU and CUDA engines (TERMS_ARGS)
#     ensemble  softbody bench ensemble on cuda and cuda-fast (ENSEMBLE_ARGS; default
#             4096 cloths of 64^2, issue target >= 100 G point-steps/s) and on this
#             host's CPU cores against the loop
#     mpi     DistributedSimulation on this host: bit parity for 2-16 CPU ranks and for
#             1-4 CUDA ranks sharing the card (scripts/mpi_parity.py), then strong scaling
#             at MPI_SIZE^2 (default 16384) over 1-16 ranks (1 thread each, and ranks x
#             threads = 16) and weak scaling (MPI_ROWS_PER_RANK rows each), results/mpi/;
#             MPI_PARTS picks among parity, scaling, cuda-timing and large (parity at 4099x4096)
#     widget  the notebook widget's Python side on cuda and cuda-fast
#             (tests/test_notebook_widget_engines.py), with anywidget and its
#             dependencies from the wheels in .whl-notebook/ (carry it too)
#     peers   scripts/peer_taichi.py on CUDA and on this host's CPU cores, from the Taichi
#             and dill wheels in .whl/ (carry it too; PEERS_CUDA_SIZES, PEERS_CPU_SIZES)
#     trace   softbody trace of the video scenes (TRACE_COMMANDS, one per line; default:
#             the 512^2 CPU-vs-CUDA race of README's videos, filmed here with
#             xvfb-run -a softbody record --replay trace-512-cpu16.npz
#             --replay trace-512-cuda.npz --size 1280x720 --out docs/video/race-512-cpu-vs-cuda.mp4)
#   Logs and results (results/: untar into benches/results/) are packed into
#   $OUT/session.tgz after every stage, with pytest_gpu.log beside it: at most 8 files come
#   back from the device, and a session cut off by its time limit keeps what it finished.
#
#   run(command="bash scripts/gpu_session.sh", carry=[".devcarry"], kind="nvidia-h100-x1")
set -uo pipefail
OUT=${OUT:-$PWD/out}
mkdir -p "$OUT"
LOG=/tmp/session   # what session.tgz holds
rm -rf "$LOG"; mkdir -p "$LOG"
R=$LOG/results
mkdir -p "$R"
pack() {
  tar czf /tmp/session.tgz.part -C "$LOG" . && mv /tmp/session.tgz.part "$OUT/session.tgz"
  [ -f "$LOG/pytest_gpu.log" ] && cp "$LOG/pytest_gpu.log" "$OUT/"
  return 0
}
export PYTHONUNBUFFERED=1
SITE=/tmp/softbody-site
rc=0

{
  nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv
  python3 -c 'import cupy, numpy; print("cupy", cupy.__version__, "numpy", numpy.__version__)'
  nproc
} >"$LOG/env.txt" 2>&1
cat "$LOG/env.txt"

wheel=$(ls .devcarry/softbody-*.whl 2>/dev/null | head -1)
if [ -z "$wheel" ]; then
  echo "no wheel in .devcarry/: build one with maturin build --release" | tee -a "$LOG/env.txt"
  exit 1
fi
rm -rf "$SITE"; python3 -m pip install -q --no-index --no-deps --no-compile --target "$SITE" "$wheel" || exit 1
# This checkout's Python over the wheel's; the wheel's _core stays (a local build's
# ignored _core*.so is not copied).
(cd python && find softbody -type f ! -name '_core*.so' ! -path '*__pycache__*' -exec cp --parents {} "$SITE/" \;)
export PYTHONPATH=$SITE SOFTBODY_CUDA_SOURCE=$PWD/cuda/softbody.cu
python3 scripts/source_hash.py --check 2>&1 | tee -a "$LOG/env.txt"
[ "${PIPESTATUS[0]}" = 0 ] || exit 1

python3 - <<'PY' 2>&1 | tee "$LOG/compile.txt"
import time
from softbody.backends import cuda_loader
modules = [(mode, mode, cuda_loader.kernel_names()) for mode in cuda_loader.MODES]
modules.append(("extended", cuda_loader.EXTENDED_MODE, cuda_loader.extended_kernel_names()))
for label, mode, names in modules:
    t0 = time.perf_counter()
    mod = cuda_loader.load_module(mode, names=names)
    print(f"{label}: {len(names)} kernels compiled in {time.perf_counter() - t0:.1f} s")
    for n in names:
        k = mod.get_function(n)
        print(f"  {n}: {k.num_regs} regs, {k.local_size_bytes} B local, {k.shared_size_bytes} B shared")
PY

# A selected stage first packs what the stages before it left.
stage() { case ",${STAGES:-tests,bench}," in *",$1,"*) pack; return 0 ;; esac; return 1; }
if stage tests; then
  timeout "${TEST_TIMEOUT:-400}" python3 -m pytest -q -rsfE -p no:cacheprovider -m gpu tests/test_cuda_parity.py tests/test_cuda_extras.py \
    ${PYTEST_ARGS:-} 2>&1 | tee "$LOG/pytest_gpu.log"
  [ "${PIPESTATUS[0]}" = 0 ] || rc=1
fi
if stage quick; then
  timeout "${QUICK_TIMEOUT:-200}" python3 scripts/gpu_quick.py ${QUICK_ARGS:-} 2>&1 | tee "$LOG/quick.log"
  cp /tmp/gpu_quick.json "$LOG/" 2>/dev/null
fi
if stage tune; then
  timeout "${TUNE_TIMEOUT:-240}" python3 scripts/gpu_tune.py --out "$LOG/tune.json" ${TUNE_ARGS:-} 2>&1 | tee "$LOG/tune.log"
fi
if stage bench; then
  timeout "${BENCH_TIMEOUT:-300}" python3 -m softbody.bench gpu --out "$R" ${BENCH_ARGS:-} 2>&1 | tail -n 60 | tee "$LOG/bench.log"
fi
RACE="trace --backend cpu --threads 16 --rows 512 --cols 512 --spring-coeff 80 --scenario hang --seconds 15 --time-scale 4 --out trace-512-cpu16.npz
trace --backend cuda --rows 512 --cols 512 --spring-coeff 80 --scenario hang --seconds 15 --time-scale 4 --out trace-512-cuda.npz"
if stage trace; then
  mkdir -p "$LOG/traces"
  while IFS= read -r line; do
    [ -n "$line" ] && (cd "$LOG/traces" && timeout "${TRACE_TIMEOUT:-120}" python3 -m softbody $line) 2>&1 | tail -n 5 | tee -a "$LOG/trace.log"
  done <<<"${TRACE_COMMANDS:-$RACE}"
fi
if stage cpu; then
  timeout "${CPU_TIMEOUT:-200}" python3 -m softbody.bench cpu --out "$R" ${CPU_ARGS:---sizes 64,256,1024,2048,4096 --threads 1,2,4,8,16,32,64} 2>&1 | tail -n 60 | tee "$LOG/cpu.log"
  # every fused depth where the pass-length rule lets depth matter (results/depths/)
  timeout "${CPU_TIMEOUT:-200}" python3 -m softbody.bench cpu --out "$R/depths" ${DEPTH_ARGS:---sizes 1024,4096 --threads 16 --steps-per-pass all} 2>&1 | tail -n 30 | tee "$LOG/depths.log"
fi
if stage terms; then
  timeout "${TERMS_TIMEOUT:-150}" python3 -m softbody.bench terms --out "$R" ${TERMS_ARGS:---sizes 256,1024,4096} 2>&1 | tail -n 40 | tee "$LOG/terms.log"
fi
if stage ensemble; then
  for b in cuda cuda-fast; do
    timeout "${ENSEMBLE_TIMEOUT:-120}" python3 -m softbody.bench ensemble --backend "$b" --out "$R" ${ENSEMBLE_ARGS:---sizes 4096x64,1024x128,256x32} 2>&1 | tail -n 10 | tee -a "$LOG/ensemble.log"
  done
  timeout "${ENSEMBLE_TIMEOUT:-120}" python3 -m softbody.bench ensemble --threads "$(nproc)" --out "$R/ensemble-cpu" 2>&1 | tail -n 10 | tee -a "$LOG/ensemble.log"
fi
if stage mpi; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
  M=$R/mpi; mkdir -p "$M"
  host=$(nproc); n=${MPI_SIZE:-16384}; steps=${MPI_STEPS:-16}
  # mpi MPIRUN-OPTIONS -- SCRIPT ARGS
  mpi() {
    local opts=(); while [ "$1" != "--" ]; do opts+=("$1"); shift; done; shift
    timeout "${MPI_TIMEOUT:-240}" mpirun --oversubscribe "${opts[@]}" python3 -m mpi4py "$@"
  }
  part() { case ",${MPI_PARTS:-parity,scaling,cuda-timing}," in *",$1,"*) return 0 ;; esac; return 1; }
  part parity && for p in 2 3 16; do mpi -n $p --bind-to none -- scripts/mpi_parity.py --out "$M/parity.jsonl"; done 2>&1 | tee -a "$LOG/mpi.log"
  part parity && for p in 1 2 4; do
    mpi -n $p --bind-to none -- scripts/mpi_parity.py --backend cuda --references cuda,cpu --out "$M/parity.jsonl"
    mpi -n $p --bind-to none -- scripts/mpi_parity.py --backend cuda-fast --references cuda-fast --out "$M/parity.jsonl"
  done 2>&1 | tee -a "$LOG/mpi.log"
  part large && {
    mpi -n 16 --bind-to none -- scripts/mpi_parity.py --cases large --out "$M/parity-large.jsonl"
    mpi -n 4 --bind-to none -- scripts/mpi_parity.py --cases large --backend cuda --references cuda,cpu --out "$M/parity-large.jsonl"
    mpi -n 4 --bind-to none -- scripts/mpi_parity.py --cases large --backend cuda-fast --references cuda-fast --out "$M/parity-large.jsonl"
  } 2>&1 | tee -a "$LOG/mpi.log"
  part scaling && {
    python3 scripts/mpi_scaling.py --single --rows $n --cols $n --threads 1 --steps $steps --series strong1 --out "$M/scaling.jsonl"
    python3 scripts/mpi_scaling.py --single --rows $n --cols $n --threads $host --steps $steps --series all --out "$M/scaling.jsonl"
    for p in 1 2 4 8 16; do
      mpi -n $p --bind-to core --map-by slot:PE=1 -- scripts/mpi_scaling.py --rows $n --cols $n --threads 1 --steps $steps --series strong1 --out "$M/scaling.jsonl"
      t=$((host / p))
      mpi -n $p --bind-to core --map-by slot:PE=$t -- scripts/mpi_scaling.py --rows $n --cols $n --threads $t --steps $steps --series all --out "$M/scaling.jsonl"
      mpi -n $p --bind-to core --map-by slot:PE=1 -- scripts/mpi_scaling.py --rows $((p * ${MPI_ROWS_PER_RANK:-1024})) --cols $n --threads 1 --steps $steps --series weak1 --out "$M/scaling.jsonl"
    done
  } 2>&1 | tee -a "$LOG/mpi.log"
  part cuda-timing && {
    python3 scripts/mpi_scaling.py --single --backend cuda --rows 8192 --cols 8192 --steps 256 --series cuda-shared --out "$M/scaling.jsonl"
    for p in 1 2 4; do
      mpi -n $p --bind-to none -- scripts/mpi_scaling.py --backend cuda --rows 8192 --cols 8192 --steps 256 --series cuda-shared --out "$M/scaling.jsonl"
    done
  } 2>&1 | tee -a "$LOG/mpi.log"
fi
if stage widget; then
  if ls .whl-notebook/anywidget-*.whl >/dev/null 2>&1; then
    python3 -m pip install -q --no-index --no-deps --no-compile --target "$SITE" .whl-notebook/*.whl
    timeout "${WIDGET_TIMEOUT:-200}" python3 -m pytest -q -rsfE -p no:cacheprovider tests/test_notebook_widget_engines.py \
      2>&1 | tee "$LOG/widget.log"
    [ "${PIPESTATUS[0]}" = 0 ] || rc=1
  else
    echo "widget: no anywidget wheel in .whl-notebook/" | tee "$LOG/widget.log"
  fi
fi
if stage peers; then
  if ls .whl/taichi-*.whl >/dev/null 2>&1; then
    TI=/tmp/taichi-site
    [ -d "$TI/taichi" ] || python3 -m pip install -q --no-index --no-deps --no-compile --target "$TI" .whl/*.whl
    mkdir -p "$R/peers"
    host=$(nproc)
    (PYTHONPATH=$TI timeout "${PEERS_TIMEOUT:-150}" python3 scripts/peer_taichi.py --arch cuda \
      --sizes ${PEERS_CUDA_SIZES:-64 256 1024 4096 8192} --min-repeat-s 0.1 --out "$R/peers/taichi-cuda.json"
     PYTHONPATH=$TI timeout "${PEERS_TIMEOUT:-150}" python3 scripts/peer_taichi.py --arch cpu --threads "$host" \
      --sizes ${PEERS_CPU_SIZES:-64 1024 4096} --min-repeat-s 0.1 --out "$R/peers/taichi-cpu-${host}t.json") 2>&1 | grep -v '^\[Taichi\]' | tee "$LOG/peers.log"
  else
    echo "peers: no Taichi wheel in .whl/" | tee "$LOG/peers.log"
  fi
fi
pack
exit $rc
