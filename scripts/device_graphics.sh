#!/usr/bin/env bash
# On the GPU machine (no Qt there): the graphics sweep for cpu, cuda and cuda-fast
# (physics alone; plus reading positions back; plus drawing every spring through EGL on
# the GPU, bench/graphics.py's EglLineRenderer), and traces of the viewer's demo scene
# for the videos (`softbody record --replay trace-cuda.npz` films them where Qt is).
# Carries: .devcarry/gl/*.deb (the GL loaders EGL needs) and .devcarry/whl (moderngl).
set -uo pipefail
. scripts/device_env.sh
for f in .devcarry/gl/*.deb; do dpkg -x "$f" /; done; ldconfig
python3 -m pip install -q --no-index --no-deps --no-compile --target "$SITE" .devcarry/whl/*.whl
egl=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
[ -f "$egl" ] && export __EGL_VENDOR_LIBRARY_FILENAMES=$egl
R=/tmp/results-graphics
rm -rf "$R" && mkdir -p "$R"
timeout 300 python3 -m softbody.bench graphics --backends cpu,cuda,cuda-fast \
  --sizes 64,256,1024 --out "$R" --quiet 2>&1 | tail -n 40
for b in cuda cpu; do
  timeout 120 python3 -m softbody.viewer.cli trace --backend "$b" --seconds 20 \
    --out "$OUT/trace-$b.npz" 2>&1 | tail -n 3
done
tar czf "$OUT/results-graphics.tgz" -C "$R" .
