#!/usr/bin/env bash
# Run every benchmark one after the other (never in parallel: the machines are
# noisy and the comparisons are side by side within each script).
# Usage: bash bench/run_all.sh > bench_results.txt
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh test
for b in bench_hdf5 bench_readers bench_filter bench_iso18571 bench_simulate bench_calibrate bench_sweep bench_pathfinder bench_afrl bench_report bench_discover; do
    echo "===== $b ($(date -u +%H:%M:%S))"
    .venv/bin/python "bench/$b.py" || echo "$b exited with $?"
done
