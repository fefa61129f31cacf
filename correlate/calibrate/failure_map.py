"""Where the model fails: error by run, channel and phase, and the features that disagree.

The phases (pre-impact, compression, restitution, after separation) are split
from each measured run's own events (:mod:`correlate.calibrate.phases`).  For
every (run, channel, phase) the map gives the weighted SSE and its share of
the total, the mean error (model minus test, SI unit) and its sign, and the
RMS error in noise standard deviations.  Features compared per channel, each
phrased for an engineer ("rebound too high in model", "peak late",
"pressure decays too slowly"), are ranked by their size relative to the
measured pulse (values) or the contact duration (times).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from ..data import Channel, Run
from .phases import PHASES, PhaseEvents
from .problem import FitProblem

#: Features smaller than this (relative) are not reported.
MIN_RELATIVE = 0.02

_QUANTITY_WORD = {
    "acceleration": "acceleration",
    "pressure": "pressure",
    "force": "force",
    "displacement": "stroke",
    "velocity": "velocity",
    "temperature": "temperature",
}


@dataclasses.dataclass
class FailureMap:
    """Error by (run, channel, phase), worst first, with the features that disagree most."""

    table: pd.DataFrame
    features: pd.DataFrame
    total_sse: float

    def worst(self, k: int = 5) -> pd.DataFrame:
        return self.table.head(k)

    def to_dict(self) -> dict:
        return {
            "total_sse": self.total_sse,
            "cells": self.table.to_dict(orient="records"),
            "features": self.features.to_dict(orient="records"),
        }

    def text(self, k: int = 8) -> str:
        lines = [f"Failure map (weighted SSE {self.total_sse:.4g}; worst first)"]
        for _, r in self.table.head(k).iterrows():
            lines.append(
                f"  {r['run']}/{r['target']:<16s} {r['phase']:<17s} {100 * r['share']:5.1f} % of the error; "
                f"model {r['sign']} by {abs(r['mean_error']):.4g} {r['unit']} on average "
                f"({r['rms_sigma']:.1f} sigma rms)"
            )
        if len(self.features):
            lines.append("Features that disagree most:")
            for _, f in self.features.head(k).iterrows():
                lines.append(f"  {f['run']}: {f['phrase']}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.text()


def _pulse_scale(y: np.ndarray, base: float) -> float:
    return float(np.max(np.abs(y - base))) if y.size else 0.0


def _feature_rows(
    run_id: str, name: str, quantity: str, t: np.ndarray, y: np.ndarray, f: np.ndarray, ev: PhaseEvents, unit: str
) -> list[dict]:
    rows = []
    word = _QUANTITY_WORD.get(quantity, name)
    pre = t < ev.contact
    base_y = float(np.mean(y[pre])) if np.count_nonzero(pre) >= 3 else float(y[0])
    base_f = float(np.mean(f[pre])) if np.count_nonzero(pre) >= 3 else float(f[0])
    amp = _pulse_scale(y, base_y)
    if amp <= 0:
        return rows
    duration = max(ev.separation - ev.contact, float(t[-1] - t[0]) * 0.1, 1e-9)

    def add(feature, measured, model, scale, phrase_hi, phrase_lo, fmt="{:.3g}"):
        diff = model - measured
        rel = diff / scale if scale > 0 else 0.0
        if abs(rel) < MIN_RELATIVE:
            return
        phrase = (
            phrase_hi if diff > 0 else phrase_lo
        ) + f" ({fmt.format(measured)} in test, {fmt.format(model)} in model {unit})"
        rows.append(
            {
                "run": run_id,
                "target": name,
                "feature": feature,
                "measured": float(measured),
                "model": float(model),
                "difference": float(diff),
                "relative": float(rel),
                "severity": float(abs(rel)),
                "phrase": f"{name}: {phrase}",
            }
        )

    i_y, i_f = int(np.argmax(np.abs(y - base_y))), int(np.argmax(np.abs(f - base_f)))
    add("peak", y[i_y], f[i_f], amp, f"peak {word} too high in model", f"peak {word} too low in model")
    dt_peak = float(t[i_f] - t[i_y])
    if abs(dt_peak) / duration >= MIN_RELATIVE:
        rows.append(
            {
                "run": run_id,
                "target": name,
                "feature": "peak_time",
                "measured": float(t[i_y]),
                "model": float(t[i_f]),
                "difference": dt_peak,
                "relative": dt_peak / duration,
                "severity": abs(dt_peak) / duration,
                "phrase": f"{name}: peak {'late' if dt_peak > 0 else 'early'} in model by {1e3 * abs(dt_peak):.2g} ms",
            }
        )
    if quantity == "acceleration":
        contact = (t >= ev.contact) & (t <= ev.separation)
        if np.count_nonzero(contact) > 3:
            dv = float(np.trapezoid(f[contact] - y[contact], t[contact]))
            dv_meas = float(np.trapezoid(y[contact], t[contact]))
            add(
                "velocity_change",
                dv_meas,
                dv_meas + dv,
                abs(dv_meas),
                "rebound too high in model (velocity change over contact larger)",
                "rebound too low in model (velocity change over contact smaller)",
            )
    if quantity == "pressure":
        after = t > ev.separation
        if np.count_nonzero(after) > 5:
            ta, ya, fa = t[after], y[after], f[after]
            add(
                "level_after_separation",
                float(np.mean(ya)),
                float(np.mean(fa)),
                amp,
                "pressure after separation too high in model",
                "pressure after separation too low in model",
            )
            sy = float(np.polyfit(ta, ya, 1)[0])
            sf = float(np.polyfit(ta, fa, 1)[0])
            span = float(ta[-1] - ta[0])
            dslope = (sf - sy) * span
            if abs(dslope) / amp >= MIN_RELATIVE:

                def trend(v):
                    return "rises" if v > 0 else "falls"

                if sy < 0 and sf < 0:
                    what = f"pressure decays too {'slowly' if sf > sy else 'fast'} in model after separation"
                else:
                    what = (
                        f"pressure after separation {trend(sy)} in test but "
                        f"{trend(sf) + (' less' if abs(sf) < abs(sy) and sf * sy > 0 else '')} in model"
                    )
                rows.append(
                    {
                        "run": run_id,
                        "target": name,
                        "feature": "decay_after_separation",
                        "measured": sy,
                        "model": sf,
                        "difference": sf - sy,
                        "relative": dslope / amp,
                        "severity": abs(dslope) / amp,
                        "phrase": f"{name}: {what} ({sy:.3g} Pa/s in test, {sf:.3g} Pa/s in model)",
                    }
                )
    if quantity == "displacement":
        add(
            "max_stroke",
            float(np.max(y)),
            float(np.max(f)),
            amp,
            "stroke too long in model",
            "stroke too short in model",
        )
    if quantity == "force":
        hp_y = y - np.convolve(y, np.ones(9) / 9, mode="same")
        hp_f = f - np.convolve(f, np.ones(9) / 9, mode="same")
        ry, rf = float(np.std(hp_y[5:-5])), float(np.std(hp_f[5:-5]))
        if ry > 0 and rf > 2 * ry:
            rows.append(
                {
                    "run": run_id,
                    "target": name,
                    "feature": "ringing",
                    "measured": ry,
                    "model": rf,
                    "difference": rf - ry,
                    "relative": rf / ry - 1,
                    "severity": (rf - ry) / amp,
                    "phrase": f"{name}: too much ringing in model",
                }
            )
    return rows


def failure_map(
    problem: FitProblem, runs: Mapping[str, Run] | None = None, values: Mapping[str, float] | None = None
) -> FailureMap:
    """The failure map of a prediction.

    Parameters
    ----------
    problem : FitProblem
    runs : mapping of run id to Run, optional
        Simulated runs; default: simulate at ``values`` (default the problem's starting values).
    """
    if runs is None:
        runs = problem.simulate(values)
    f = problem.model_values(runs)
    r = problem.sqrt_w * (problem.y - f)
    total = float(r @ r)
    cells, feats = [], []
    pnames = list(PHASES) + ["scalar"]
    for b in problem.blocks:
        rb, yb, fb = r[b.rows], problem.y[b.rows], f[b.rows]
        unit = _unit_of(problem, b)
        for k in np.unique(b.phase):
            sel = b.phase == k
            err = fb[sel] - yb[sel]
            sse = float(rb[sel] @ rb[sel])
            me = float(np.mean(err))
            cells.append(
                {
                    "run": b.run_id,
                    "target": b.name,
                    "phase": pnames[int(k)],
                    "n": int(sel.sum()),
                    "sse": sse,
                    "share": sse / total if total > 0 else 0.0,
                    "rms_sigma": float(math.sqrt(np.mean(rb[sel] ** 2))),
                    "mean_error": me,
                    "sign": "high" if me > 0 else "low",
                    "unit": unit,
                }
            )
        if b.is_scalar:
            diff = float(fb[0] - yb[0])
            rel = diff / abs(yb[0]) if yb[0] != 0 else 0.0
            if abs(rel) >= MIN_RELATIVE:
                feats.append(
                    {
                        "run": b.run_id,
                        "target": b.name,
                        "feature": b.name,
                        "measured": float(yb[0]),
                        "model": float(fb[0]),
                        "difference": diff,
                        "relative": rel,
                        "severity": abs(rel),
                        "phrase": f"{b.name} too {'high' if diff > 0 else 'low'} in model "
                        f"({yb[0]:.4g} in test, {fb[0]:.4g} in model {unit})",
                    }
                )
        else:
            quantity = problem.measured[b.run_id][b.name].quantity
            feats.extend(_feature_rows(b.run_id, b.name, quantity, b.time, yb, fb, problem.events[b.run_id], unit))
    table = pd.DataFrame(cells).sort_values("sse", ascending=False).reset_index(drop=True)
    cols = ["run", "target", "feature", "measured", "model", "difference", "relative", "severity", "phrase"]
    features = pd.DataFrame(feats, columns=cols)
    if len(features):
        # rank by size, weighted by how much of the error the feature's run and channel carry
        share = table.groupby(["run", "target"])["share"].sum()
        w = [share.get((a, c), 0.0) for a, c in zip(features["run"], features["target"])]
        features["weight"] = w
        features = features.sort_values(["severity"], ascending=False)
        features = features.assign(_rank=features["severity"] * (0.2 + np.asarray(features["weight"])))
        features = features.sort_values("_rank", ascending=False).drop(columns="_rank").reset_index(drop=True)
    return FailureMap(table, features, total)


def _unit_of(problem: FitProblem, b) -> str:
    if b.is_scalar:
        return b.target.unit
    ch: Channel = problem.measured[b.run_id][b.name]
    return ch.unit
