#!/usr/bin/env bash
# On the GPU machine (no Qt there): the graphics sweep's backend-side costs (physics
# alone, and physics plus reading positions back every frame) for cpu, cuda and
# cuda-fast, and a CUDA trace of the viewer's demo scene for the video
# (`softbody record --replay trace-cuda.npz` films it where Qt is).
set -uo pipefail
OUT=${OUT:-$PWD/out}
mkdir -p "$OUT"
SITE=/tmp/softbody-site
if [ ! -d "$SITE/softbody" ]; then
  SESSION_TESTS=0 SESSION_BENCH=0 bash scripts/gpu_session.sh >/dev/null
fi
cp -r python/softbody/. "$SITE/softbody/"
export PYTHONPATH=$SITE PYTHONUNBUFFERED=1 SOFTBODY_CUDA_SOURCE=$PWD/cuda/softbody.cu
R=/tmp/results-graphics
rm -rf "$R" && mkdir -p "$R"
timeout 300 python3 -m softbody.bench graphics --backends cpu,cuda,cuda-fast \
  --modes physics,readback --sizes 64,256,1024 --out "$R" --quiet 2>&1 | tail -n 40
for b in cuda cpu; do
  timeout 120 python3 -m softbody.viewer.cli trace --backend "$b" --seconds 20 \
    --out "$OUT/trace-$b.npz" 2>&1 | tail -n 3
done
tar czf "$OUT/results-graphics.tgz" -C "$R" .
