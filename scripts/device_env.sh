# Sourced by the scripts that run on the GPU machine: installs the engine once per
# machine (scripts/gpu_session.sh) with this checkout's Python sources over it, and
# points Python at it. Sets OUT and SITE.
OUT=${OUT:-$PWD/out}
mkdir -p "$OUT"
SITE=/tmp/softbody-site
if [ ! -d "$SITE/softbody" ]; then
  STAGES=none bash scripts/gpu_session.sh >/dev/null
fi
cp -r python/softbody/. "$SITE/softbody/"
export PYTHONPATH=$SITE PYTHONUNBUFFERED=1 SOFTBODY_CUDA_SOURCE=$PWD/cuda/softbody.cu
