"""Benchmark of the built-in simulator (issue 3 speed targets).

Prints, after warm-up (compilation excluded):
- per-run wall time of the Table 3 configuration (30 DOF, 24 lobes, impact and
  rebound; target <= 50 ms) and the AFRL sphere case (target <= 20 ms);
- the same problems solved by the solve_ivp reference with a pure-Python
  right-hand side (correlate.sim.reference), and the speed-up (target >= 30x);
- how the cost grows with the number of lobes and with the simulated time.

Run:  .venv/bin/python bench/bench_simulate.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from correlate.sim import simulate
from correlate.sim.reference import solve_reference
from correlate.sim.simulate import assemble_problem, integrate


def best_of(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), float(np.median(ts))


def lobe_row(n):
    """n lobes of one bag in a row under a flat plate."""
    return {
        "name": f"bench-{n}-lobes",
        "ambient": {"pressure": 1e5},
        "gas": {"name": "air"},
        "gravity": [0, 0, 0],
        "bodies": [{"name": "plate", "mass": 20.0 * n, "motion": "axis", "axis": [0, 0, 1], "position": [0, 0, 0.601]}],
        "bags": [
            {
                "name": "bag",
                "body": "world",
                "pressure": 1.2e5,
                "temperature": 293.15,
                "lobes": [{"center": [0.5 * i, 0, 0.3], "radius": 0.3} for i in range(n)],
            }
        ],
        "surfaces": [{"name": "plate", "kind": "plane", "body": "plate", "normal": [0, 0, -1]}],
        "impact": {"body": "plate", "surface": "plate", "bag": "bag", "speed": 6.0, "direction": [0, 0, -1]},
        "end": {"t_end": 0.3, "post": 0.0},
        "channels": [{"name": "P1", "kind": "pressure", "bag": "bag"}],
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args(argv)
    rows = []
    for name, target in (("pathfinder-t3-bottom", 0.050), ("afrl-sphere", 0.020)):
        simulate(name)  # warm-up: compile / load the cached kernel
        best, med = best_of(lambda name=name: simulate(name), args.repeat)
        prob = assemble_problem(name)
        kbest, _ = best_of(lambda prob=prob: integrate(prob), args.repeat)
        t0 = time.perf_counter()
        ref = solve_reference(prob, rtol=prob.config.solver.rtol, method="RK45")
        tref = time.perf_counter() - t0
        run = simulate(name)
        rows.append((name, best, med, kbest, tref, tref / best, target, run.meta["solver"]["steps"], ref["nfev"]))
    print("\nper-run wall time after warm-up")
    print(
        f"{'configuration':<22} {'simulate best':>13} {'median':>9} {'kernel':>9} {'solve_ivp':>10} "
        f"{'speed-up':>9} {'target':>8} {'steps':>6} {'ref nfev':>9}"
    )
    for name, best, med, kb, tref, ratio, target, steps, nfev in rows:
        flag = "ok" if best <= target and ratio >= 30 else "MISS"
        print(
            f"{name:<22} {best * 1e3:10.1f} ms {med * 1e3:6.1f} ms {kb * 1e3:6.1f} ms {tref:8.2f} s "
            f"{ratio:8.0f}x {target * 1e3:5.0f} ms {steps:6d} {nfev:9d}  {flag}"
        )

    print("\ncost against the number of lobes (one bag, flat plate, impact and rebound)")
    print(f"{'lobes':>6} {'best':>10} {'steps':>7}")
    for n in (1, 2, 4, 8, 16, 24, 48):
        cfg = lobe_row(n)
        simulate(cfg, "core")
        best, _ = best_of(lambda cfg=cfg: simulate(cfg, "core"), max(3, args.repeat // 3))
        steps = simulate(cfg, "core").meta["solver"]["steps"]
        print(f"{n:6d} {best * 1e3:7.2f} ms {steps:7d}")

    print("\ncost against simulated time (afrl-inflation, no events)")
    print(f"{'t_end':>8} {'best':>10} {'steps':>7}")
    for t_end in (0.025, 0.05, 0.1, 0.2, 0.4):
        simulate("afrl-inflation", t_end=t_end)
        best, _ = best_of(lambda t_end=t_end: simulate("afrl-inflation", t_end=t_end), max(3, args.repeat // 3))
        steps = simulate("afrl-inflation", t_end=t_end).meta["solver"]["steps"]
        print(f"{t_end:8.3f} {best * 1e3:7.2f} ms {steps:7d}")


if __name__ == "__main__":
    main()
