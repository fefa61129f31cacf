"""Benchmark: ISO/TS 18571 of a pair of 10,000-sample signals.

Times correlate's implementation (after warm-up: numba compiles or loads its
cache on the first call) and the public package objective-rating-metrics on
the same pair, in one run, and prints both with their ratio and the scores.

    .venv/bin/python bench/bench_iso18571.py [--repeat 20] [--reference-repeat 3] [--no-reference]

Target (issue 4): 50 ms or less for correlate.  The reference package builds
the full N x N cost matrix (800 MB at N = 10,000) and compiles dtwalign on its
first call (about a minute on two cores): the whole run takes a few minutes.
Run it on an idle machine: the figures are wall-clock times.

The reference's time varies a lot from run to run (5.7, 8.1 and 12.1 s on
different days; it allocates and fills that 800 MB matrix every call), so it is timed
``--reference-repeat`` times (default 3) after its warm-up call, and the
speed-up is quoted both ways: median against median and best against best
(the best of a few runs is the least disturbed one of each).
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np


def signals(n: int = 10_000, dt: float = 1e-4):
    """A damped oscillating pulse and a model of it 10 % larger, 1 ms late,
    slightly wider, with a little noise (so no part is trivially perfect)."""
    t = np.arange(n) * dt
    rng = np.random.default_rng(0)
    test = np.exp(-(((t - 0.4) / 0.1) ** 2)) * np.sin(2 * np.pi * 5 * t)
    model = 1.1 * np.exp(-(((t - 0.42) / 0.11) ** 2)) * np.sin(
        2 * np.pi * 5 * (t - 0.001)
    ) + 0.002 * rng.standard_normal(n)
    return t, test, model


def _time(fn, repeat: int) -> tuple[float, float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="samples per signal")
    ap.add_argument("--repeat", type=int, default=20, help="timed runs of correlate")
    ap.add_argument(
        "--reference-repeat",
        type=int,
        default=3,
        help="timed runs of objective-rating-metrics after its warm-up (5-25 s each at 10,000 samples)",
    )
    ap.add_argument("--no-reference", action="store_true", help="time correlate only")
    args = ap.parse_args(argv)

    from correlate.metrics.iso18571 import iso18571

    t, test, model = signals(args.n)
    dt = float(t[1] - t[0])

    t0 = time.perf_counter()
    iso18571(test, model, dt)
    warm = time.perf_counter() - t0
    med, best, ours = _time(lambda: iso18571(test, model, dt), args.repeat)

    print(f"ISO/TS 18571, two signals of {args.n} samples")
    print(f"  correlate                 first call {warm * 1e3:9.1f} ms (compile / cache load)")
    print(
        f"  correlate                 median {med * 1e3:9.2f} ms   best {best * 1e3:8.2f} ms   "
        f"({args.repeat} runs)  target <= 50 ms: {'met' if med <= 0.050 else 'NOT met'}"
    )
    print(
        f"    Z {ours.corridor:.6f}  E_P {ours.phase:.6f}  E_M {ours.magnitude:.6f}  "
        f"E_S {ours.slope:.6f}  R {ours.rating:.6f}  ({ours.grade})"
    )

    if args.no_reference:
        return 0
    try:
        from objective_rating_metrics.rating import ISO18571
    except ImportError:
        print("  objective-rating-metrics not installed: no ratio")
        return 0

    def reference():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = ISO18571(np.c_[t, test], np.c_[t, model])
            return (
                r.corridor_rating(-1),
                r.phase_rating(-1),
                r.magnitude_rating(-1),
                r.slope_rating(-1),
                r.overall_rating(-1),
            )

    t0 = time.perf_counter()
    reference()
    warm_ref = time.perf_counter() - t0
    med_ref, best_ref, ref = _time(reference, args.reference_repeat)
    print(f"  objective-rating-metrics  first call {warm_ref * 1e3:9.1f} ms (numba compile of dtwalign)")
    print(
        f"  objective-rating-metrics  median {med_ref * 1e3:9.2f} ms   best {best_ref * 1e3:8.2f} ms   "
        f"({args.reference_repeat} runs)"
    )
    print(f"    Z {ref[0]:.6f}  E_P {ref[1]:.6f}  E_M {ref[2]:.6f}  E_S {ref[3]:.6f}  R {ref[4]:.6f}")
    diff = max(abs(a - b) for a, b in zip((ours.corridor, ours.phase, ours.magnitude, ours.slope, ours.rating), ref))
    print(f"  speed-up (median reference / median correlate): {med_ref / med:.1f} x")
    print(f"  speed-up (best reference / best correlate):     {best_ref / best:.1f} x")
    print(f"  largest score difference: {diff:.2e} (tolerance of the standard: 1e-3)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
