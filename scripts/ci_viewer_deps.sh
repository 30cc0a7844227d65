#!/usr/bin/env bash
# System packages the tests need on a headless Debian/Ubuntu machine: Open MPI for the
# distributed tests, and for the viewer tests
# a virtual X server (Xvfb), Mesa's software OpenGL (llvmpipe) and the xcb/xkb
# libraries Qt's xcb platform plugin loads; and Debian's Chromium with its WebDriver for
# the notebook widget's and HTML replay's browser tests. Idempotent; needs root.
# Usage: sudo scripts/ci_viewer_deps.sh
# Then:  xvfb-run -a -s "-screen 0 1280x1024x24" pytest -m viewer
set -euo pipefail

PACKAGES=(
    # virtual display
    xvfb xauth
    # OpenGL: Mesa (llvmpipe software rasteriser) behind libglvnd
    libgl1 libglx-mesa0 libgl1-mesa-dri libegl1
    # what Qt 6's xcb platform plugin links against
    libxkbcommon0 libxkbcommon-x11-0 libx11-xcb1
    libxcb-cursor0 libxcb-icccm4 libxcb-image0 libxcb-keysyms1 libxcb-randr0
    libxcb-render-util0 libxcb-shape0 libxcb-xinerama0 libxcb-xfixes0
    # fonts, D-Bus and GLib, loaded by QtGui
    libfontconfig1 libdbus-1-3 libglib2.0-0
    # headless browser for tests/test_notebook_*.py (Selenium drives it; no download)
    chromium chromium-driver
    # MPI launcher and library for tests/test_mpi_jobs.py (DistributedSimulation)
    openmpi-bin
)

if [[ ${EUID:-$(id -u)} -ne 0 ]]; then
    echo "ci_viewer_deps.sh: needs root (run it with sudo)" >&2
    exit 1
fi

missing=()
for pkg in "${PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
    echo "ci_viewer_deps.sh: all ${#PACKAGES[@]} packages already installed"
    exit 0
fi

echo "ci_viewer_deps.sh: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
