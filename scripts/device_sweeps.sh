#!/usr/bin/env bash
# The performance experiments on the GPU machine (16 cores, H100), after
# scripts/gpu_session.sh has installed the engine into /tmp/softbody-site:
# CPU sweep at 1, 16, 32 and 64 threads, GPU sweep (both CUDA modes), NumPy baseline.
# Results are tarred into $OUT/results.tgz (untar into benches/results/).
set -uo pipefail
. scripts/device_env.sh
R=/tmp/results
rm -rf "$R" && mkdir -p "$R"
run() { timeout "${SWEEP_TIMEOUT:-240}" python3 -m softbody.bench "$@" --out "$R" --quiet 2>&1 | tail -n 40; }
case "${SWEEPS:-cpu,gpu,baseline}" in *cpu*) run cpu --sizes 64..4096 --threads 1,16,32,64 ;; esac
case "${SWEEPS:-cpu,gpu,baseline}" in *gpu*) run gpu --sizes 64..16384 ;; esac
case "${SWEEPS:-cpu,gpu,baseline}" in *baseline*) run baseline --sizes 64..2048 ;; esac
tar czf "$OUT/results.tgz" -C "$R" .
ls -la "$R"
