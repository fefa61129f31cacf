"""Benchmark of issue 16: the four Pathfinder cross-validations (target: 60 s or less in total).

Fits one table's TEST column and predicts the other table of the same scale, in the four directions
(T1 -> T2, T2 -> T1, T3 -> T4, T4 -> T3; ``correlate.calibrate.tables.cross_validation``, max_nfev 40,
as ``correlate pathfinder --all`` runs them).  Prints each direction's wall time, the process CPU time
(``time.process_time``: every thread, the finite-difference batches run in worker threads; much less
disturbed by the other processes of a loaded machine), the number of simulations and the CPU time per
simulation, the total against the 60 s target, and the load average.

    .venv/bin/python bench/bench_pathfinder.py [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

from correlate.calibrate.tables import DIRECTIONS, pathfinder_report
from correlate.errors import CorrelateWarning

TARGET_S = 60.0  # [s] the four cross-validations together (issue 16)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args()
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrelateWarning)
        pathfinder_report(1, 2, max_nfev=1)  # warm-up: numba caches, presets
        for fit, pred in DIRECTIONS:
            w0, c0 = time.perf_counter(), time.process_time()
            rep = pathfinder_report(fit, pred, max_nfev=40)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            rows.append({"direction": f"T{fit}->T{pred}", "wall_s": wall, "cpu_s": cpu, "n_sim": rep["n_simulations"]})
    total = sum(r["wall_s"] for r in rows)
    out = {"rows": rows, "total_wall_s": total, "target_s": TARGET_S, "load_average": os.getloadavg()}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{'direction':<10} {'wall [s]':>9} {'cpu [s]':>8} {'sims':>5} {'ms/sim':>7}")
    for r in rows:
        print(
            f"{r['direction']:<10} {r['wall_s']:9.2f} {r['cpu_s']:8.2f} {r['n_sim']:5d} {1e3 * r['cpu_s'] / r['n_sim']:7.1f}"
        )
    print(f"total {total:.1f} s wall, {sum(r['cpu_s'] for r in rows):.1f} s CPU (target <= {TARGET_S:.0f} s)")
    print("load average " + ", ".join(f"{x:.1f}" for x in out["load_average"]))


if __name__ == "__main__":
    main()
