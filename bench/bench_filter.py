"""Benchmark: cfc_filter against bare scipy.signal.sosfiltfilt on a large run.

A 100-channel x 1,000,000-sample block (float64, 800 MB) of random values is
filtered with CFC 180 at 20 kHz by :func:`correlate.reduce.cfc_filter` and by
a bare :func:`scipy.signal.sosfiltfilt` call on the whole 2-D block with the
same second-order section, interleaved in this process (best of ``--repeat``).  The times
and their ratio are printed (aim: cfc_filter within 1.5 x of the bare call).

cfc_filter adds the checks (sample rate, finite values) and the ISO 6487 end
padding (100 samples here, the bare call pads 9); it filters the block row by
row into one output array, which keeps the temporaries to one row.

Usage::

    .venv/bin/python bench/bench_filter.py [--channels 100] [--samples 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import gc
import resource
import time

import numpy as np
from scipy import signal

from correlate.reduce import cfc_filter, cfc_sos


def timed(fn):
    gc.collect()
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channels", type=int, default=100)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--rate", type=float, default=20_000.0, help="sample rate [Hz]")
    ap.add_argument("--cfc", type=float, default=180)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    dt = 1.0 / args.rate
    rng = np.random.default_rng(0)
    x = rng.standard_normal((args.channels, args.samples))
    sos = cfc_sos(args.cfc, dt)
    print(
        f"data: {args.channels} x {args.samples} float64 = {x.nbytes / 1e9:.2f} GB, "
        f"CFC {args.cfc:g} at {args.rate:g} Hz"
    )

    # interleaved (cfc, bare, cfc, bare ...) so that a change of machine load
    # hits both; the best of each is reported
    t_cfc, t_bare, diff = [], [], 0.0
    for _ in range(args.repeat):
        t, y_cfc = timed(lambda: cfc_filter(x, args.cfc, dt=dt))
        t_cfc.append(t)
        interior = y_cfc[:, 1000:-1000].copy()
        del y_cfc
        t, y_bare = timed(lambda: signal.sosfiltfilt(sos, x, axis=-1))
        t_bare.append(t)
        diff = max(diff, float(np.max(np.abs(y_bare[:, 1000:-1000] - interior))))
        del y_bare, interior

    fmt = ", ".join
    print(f"cfc_filter             : best {min(t_cfc):7.3f} s  (runs: {fmt(f'{t:.2f}' for t in t_cfc)})")
    print(f"scipy sosfiltfilt (2-D): best {min(t_bare):7.3f} s  (runs: {fmt(f'{t:.2f}' for t in t_bare)})")
    print(f"ratio cfc/bare         : {min(t_cfc) / min(t_bare):7.3f}  (aim <= 1.5)")
    print(f"max |difference| away from the ends: {diff:.2e}")
    print(f"peak memory (max RSS) : {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB")


if __name__ == "__main__":
    main()
