"""Per run and channel scores of a prediction against the measured targets.

The weighted sum of squares is what the calibration minimises; the
normalised RMS error (NRMSE = rms(f - y) / range(y)) is what an engineer
reads; the ISO/TS 18571 rating comes from :mod:`correlate.metrics.iso18571`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..data import Run
from ..errors import CorrelateError
from ..metrics.iso18571 import iso18571
from .phases import PHASES

#: Samples a phase needs before it gets its own ISO/TS 18571 rating.
MIN_PHASE_SAMPLES = 50


def iso18571_rating(time: np.ndarray, measured: np.ndarray, simulated: np.ndarray) -> float | None:
    """ISO/TS 18571 overall rating R of a simulated against a measured curve, or None.

    Returns None when the standard refuses the pair (too short, or a flat test
    curve): a descriptive score never stops a calibration.
    """
    try:
        dt = float(np.median(np.diff(time)))
        return float(iso18571(measured, simulated, dt).rating)
    except CorrelateError:
        return None


def block_scores(problem, runs: Mapping[str, Run], *, iso: bool = True) -> list[dict]:
    """One row per target: run, target, n, weighted SSE, rms [sigma], NRMSE, bias, ISO rating.

    Channel rows also carry ``iso18571_phases``: the rating of each impact phase with at
    least :data:`MIN_PHASE_SAMPLES` samples (pressure channels rated on their change from the
    initial value, as the whole window).
    """
    f = problem.model_values(runs)
    r = problem.sqrt_w * (problem.y - f)
    rows = []
    for b in problem.blocks:
        rb = r[b.rows]
        yb, fb = problem.y[b.rows], f[b.rows]
        span = float(np.ptp(yb)) if yb.size > 1 else abs(float(yb[0]))
        err = fb - yb
        row = {
            "run": b.run_id,
            "target": b.name,
            "kind": "scalar" if b.is_scalar else "channel",
            "n": int(yb.size),
            "sse": float(rb @ rb),
            "rms_sigma": float(math.sqrt(np.mean(rb * rb))),
            "nrmse": float(np.sqrt(np.mean(err * err)) / span) if span > 0 else float("nan"),
            "bias": float(np.mean(err)),
            "iso18571": None,
        }
        if b.is_scalar:
            row["relative_error"] = float(err[0] / yb[0]) if yb[0] != 0 else float("nan")
        elif iso and yb.size >= 20:
            ch = problem.measured[b.run_id].get(b.name, None)
            ref = 0.0
            if ch is not None and ch.quantity == "pressure":
                # rate the pressure change: an absolute pressure (~1e5 Pa) would make the corridor
                # (scaled by max |test|) so wide that any model rates near 1
                ref = float(np.median(yb[: min(5, yb.size)]))
            row["iso18571"] = iso18571_rating(b.time, yb - ref, fb - ref)
            # per impact phase: an effect that acts in one phase (heat loss and leakage after
            # separation) hides in the whole-window rating, whose corridors scale with the peak
            phases = {}
            for k, ph in enumerate(PHASES):
                sel = b.phase == k
                if np.count_nonzero(sel) >= MIN_PHASE_SAMPLES:
                    phases[ph] = iso18571_rating(b.time[sel], yb[sel] - ref, fb[sel] - ref)
            row["iso18571_phases"] = phases
        rows.append(row)
    return rows


def summarise_scores(rows: list[dict]) -> dict:
    """Total weighted SSE, mean NRMSE of the channels and mean ISO rating (None when unavailable)."""
    sse = float(sum(r["sse"] for r in rows))
    ch = [r for r in rows if r["kind"] == "channel"]
    nr = [r["nrmse"] for r in ch if math.isfinite(r["nrmse"])]
    iso = [r["iso18571"] for r in ch if r["iso18571"] is not None]
    return {
        "sse": sse,
        "mean_nrmse": float(np.mean(nr)) if nr else None,
        "mean_iso18571": float(np.mean(iso)) if iso else None,
    }
