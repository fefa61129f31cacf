"""Benchmark of issue 17: what the deployment effects cost on the three AFRL presets.

Each preset is prepared with ``afrl-correlated`` (fold resistance, wall patch, fabric damping) and with the
effect set before issue 17 (fabric elasticity and mass only) on the same configuration, and both are run
alternately (side by side; medians of thread CPU time, much less disturbed by the other processes of a
loaded machine).  Prints the times, their ratio, the solver's steps and right-hand-side evaluations, and the
load average.

    .venv/bin/python bench/bench_afrl.py [--json] [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from correlate.sim import Model, prepare

PRESETS = ("afrl-inflation", "afrl-wall", "afrl-sphere")


def _old_model() -> Model:
    return Model.named("afrl-baseline").without_effect("fold_resistance").without_effect("wall_patch")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--repeat", type=int, default=15, help="runs of each model (alternating)")
    args = ap.parse_args()
    rows = []
    for name in PRESETS:
        sims = {"afrl-correlated": prepare(name, "afrl-correlated"), "before issue 17": prepare(name, _old_model())}
        times = {k: [] for k in sims}
        solver = {k: s.run().meta["solver"] for k, s in sims.items()}  # warm-up
        for _ in range(args.repeat):
            for k, s in sims.items():
                c0 = time.thread_time()
                s.run()
                times[k].append(time.thread_time() - c0)
        med = {k: statistics.median(v) for k, v in times.items()}
        rows.append(
            {
                "preset": name,
                "new_ms": 1e3 * med["afrl-correlated"],
                "old_ms": 1e3 * med["before issue 17"],
                "ratio": med["afrl-correlated"] / med["before issue 17"],
                "new_steps": solver["afrl-correlated"]["steps"],
                "old_steps": solver["before issue 17"]["steps"],
                "new_rhs": solver["afrl-correlated"]["rhs_evaluations"],
                "old_rhs": solver["before issue 17"]["rhs_evaluations"],
            }
        )
    out = {"rows": rows, "load_average": os.getloadavg()}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for r in rows:
        print(
            f"{r['preset']:15s} afrl-correlated {r['new_ms']:.2f} ms ({r['new_steps']} steps, {r['new_rhs']} rhs)  "
            f"before issue 17 {r['old_ms']:.2f} ms ({r['old_steps']} steps, {r['old_rhs']} rhs)  ratio {r['ratio']:.2f}"
        )
    print("load average", " ".join(f"{x:.1f}" for x in out["load_average"]))


if __name__ == "__main__":
    main()
