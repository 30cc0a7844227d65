#!/usr/bin/env bash
# Creates .venv (if needed) and builds softbody into it, with the extras named in $1
# (comma-separated, e.g. "viewer" or "dev,viewer,bench"). Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-viewer}"
python="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$python" -m venv .venv
fi
. .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q "maturin>=1.7,<2"
# A release build into the venv, plus the optional extras' dependencies.
python -m pip install -q -e ".[${extras}]"
