#!/usr/bin/env bash
# The demo command: set-up, then the interactive viewer (a headless run where no display is).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh viewer
. .venv/bin/activate
if [ -n "${DISPLAY:-}${WAYLAND_DISPLAY:-}" ] && python -c "import softbody.viewer" 2>/dev/null; then
    exec softbody view "$@"
fi
echo "No display here: running the headless demo (softbody demo) instead of the viewer."
exec softbody demo "$@"
