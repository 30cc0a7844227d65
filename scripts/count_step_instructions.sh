#!/usr/bin/env bash
# Instructions the CPU engine executes for N steps of the specification's model (every
# extra term off), counted by valgrind (callgrind: exact, free of timing noise), for each
# installed build given as a site folder:
#   scripts/count_step_instructions.sh SITE_A SITE_B ...   (e.g. pip install --target SITE wheel)
# Prints, per build, the inclusive instruction count of the native step call for 8 and
# 408 steps of a 128^2 grid on one thread at 8 steps per pass, and their difference.
set -euo pipefail
PY=${PYTHON:-python3}
script=$(mktemp --suffix .py)
cat >"$script" <<'PY'
import sys, softbody
steps = int(sys.argv[1])
sim = softbody.Simulation(softbody.Config(rows=128, cols=128), threads=1, steps_per_pass=8)
assert sim.engine._core.step(steps, 0, True, 0.0) == steps
PY
for site in "$@"; do
  declare -A count=()
  for steps in 8 408; do
    out=$(mktemp)
    PYTHONPATH=$site valgrind --tool=callgrind --callgrind-out-file="$out" "$PY" "$script" "$steps" 2>/dev/null
    count[$steps]=$(callgrind_annotate --inclusive=yes --threshold=100 "$out" | grep "pymethod_step__" | awk '{gsub(",", "", $1); print $1}')
    rm -f "$out"
  done
  commit=$(PYTHONPATH=$site "$PY" -c 'from softbody import _core; print(_core.build_commit)')
  echo "$site ($commit): step(8) ${count[8]}, step(408) ${count[408]}, 400 steps $((count[408] - count[8])) instructions"
done
rm -f "$script"
