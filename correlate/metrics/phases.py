"""Impact phases of a drop test, and the scores split by phase.

A drop has four phases, found from the measured run itself so that test and
model are cut at the same instants:

=================  ==============================================
pre_impact         record start .. first contact
compression        first contact .. maximum compression
restitution        maximum compression .. separation
after_separation   separation .. record end
=================  ==============================================

Detection (also in docs/metrics.md):

- The acceleration channel: the one given, else the ``accel_*`` channel with
  the largest excursion (a ``*_z`` channel preferred on equal footing).
- Baseline: the median of the first 5 % of the record (at least 5 samples),
  so a sensor bias does not shift the threshold.
- First contact / separation: where ``|a - baseline|`` crosses ``threshold``
  (default 5 %) of its peak, going back / forward from the peak (linear
  interpolation between the samples).  For a half-sine pulse this is
  ``T_c asin(0.05) / pi`` = 1.6 % of the contact time after the true contact.
- Maximum compression, in this order of preference: the maximum of a
  ``stroke`` channel; the minimum of a ``disp_*_z`` channel; the zero of the
  velocity integrated from the ``impact_velocity`` scalar through the
  vertical acceleration (``v = -v_impact + integral(a - baseline - g)``);
  else the time of peak acceleration.  Each is searched between contact and
  separation.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import numpy as np

from ..constants import G0
from ..data import Channel, Run
from ..errors import ComparisonError, ReductionError
from ..reduce.timezero import find_pulse
from .scores import ChannelScores, score_aligned
from .timebase import MIN_SAMPLES, align

#: Phase names in time order: the one definition of the workbench's impact phases.
PHASES = ("pre_impact", "compression", "restitution", "after_separation")
#: How a phase is written for a reader (tables, failure maps, explanations).
PHASE_LABELS = {name: name.replace("_", " ") for name in PHASES}


@dataclasses.dataclass(frozen=True)
class Phases:
    """Phase boundaries [s] of one drop test and how each was found."""

    contact: float
    max_compression: float
    separation: float
    channel: str
    method: dict[str, str] = dataclasses.field(default_factory=dict)

    def bounds(self, start: float, end: float) -> dict[str, tuple[float, float]]:
        """Half-open intervals ``[a, b)`` of the four phases within ``[start, end]``
        (the last one closed); phases outside the span are left out."""
        edges = [start, self.contact, self.max_compression, self.separation, end]
        out = {}
        for name, a, b in zip(PHASES, edges[:-1], edges[1:]):
            a, b = max(a, start), min(b, end)
            if b > a:
                out[name] = (a, b)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "contact_s": self.contact,
            "max_compression_s": self.max_compression,
            "separation_s": self.separation,
            "channel": self.channel,
            "method": dict(self.method),
        }


def _pick_accel(run: Run, channel: str | None) -> Channel:
    if channel is not None:
        if channel not in run:
            raise ComparisonError(
                f"run {run.id!r} has no channel {channel!r}",
                field=f"channel {channel!r}",
                expected="one of " + ", ".join(run.names),
            )
        return run[channel]
    cands = [c for c in run if c.quantity == "acceleration" and c.name.startswith("accel_")]
    if not cands:
        cands = run.by_quantity("acceleration")
    if not cands:
        raise ComparisonError(
            f"run {run.id!r} has no acceleration channel to find the impact phases from",
            field="channels",
            expected="an accel_<body>_<dir> channel",
        )

    def excursion(c: Channel) -> tuple[float, bool]:
        v = c.values[np.isfinite(c.values)]
        if v.size == 0:
            return (0.0, False)
        base = np.median(v[: max(5, v.size // 20)])
        return (float(np.abs(v - base).max()), c.name.endswith("_z"))

    return max(cands, key=excursion)


def detect_phases(run: Run, channel: str | None = None, *, threshold: float = 0.05) -> Phases:
    """First contact, maximum compression and separation of a measured run.

    Parameters
    ----------
    run : Run
        The measured run (phases always come from the test side).
    channel : str, optional
        Acceleration channel to use (default: see the module text).
    threshold : float
        Contact threshold as a fraction of the peak excursion.

    Raises
    ------
    ComparisonError
        No acceleration channel, NaN in it, or no pulse above the threshold.
    """
    if not 0 < threshold < 1:
        raise ComparisonError(
            f"contact threshold {threshold!r}",
            field="parameter 'threshold'",
            expected="a fraction of the peak between 0 and 1",
        )
    acc = _pick_accel(run, channel)
    t, a = acc.time, acc.values
    if not np.all(np.isfinite(a)):
        k = int(np.argmax(~np.isfinite(a)))
        raise ComparisonError(
            f"acceleration channel {acc.name!r} holds NaN/inf at t = {t[k]:.6g} s",
            source=acc.meta.get("source_file"),
            field=f"channel {acc.name!r}",
            expected="finite samples to find the impact phases",
        )
    # One contact / separation rule for the whole workbench: the reduction's.
    try:
        pulse = find_pulse(acc, fraction=threshold)
    except ReductionError as exc:
        raise ComparisonError(
            f"acceleration channel {acc.name!r} of run {run.id!r} shows no impact pulse ({exc.problem})",
            field=f"channel {acc.name!r}",
            expected="a pulse above the pre-impact level",
        ) from None
    base, contact, separation = pulse.baseline, pulse.start, pulse.end
    rule = f"{threshold:.0%} of the pulse on {acc.name} (correlate.reduce.timezero.find_pulse)"
    method = {
        "contact": "record start (pulse from the first sample)" if pulse.meta.get("starts_in_pulse") else rule,
        "separation": "record end (pulse to the last sample)" if pulse.meta.get("ends_in_pulse") else rule,
    }
    tmax, how = _max_compression(run, acc, base, contact, separation)
    method["max_compression"] = how
    tmax = min(max(tmax, contact), separation)
    return Phases(contact=contact, max_compression=tmax, separation=separation, channel=acc.name, method=method)


def _inside(ch: Channel, a: float, b: float):
    t = ch.time
    m = (t >= a) & (t <= b) & np.isfinite(ch.values)
    return t[m], ch.values[m]


def _max_compression(run: Run, acc: Channel, base: float, contact: float, separation: float) -> tuple[float, str]:
    if "stroke" in run:
        t, v = _inside(run["stroke"], contact, separation)
        if v.size:
            return float(t[np.argmax(v)]), "maximum of 'stroke'"
    disp = [c for c in run if c.quantity == "displacement" and re.fullmatch(r"disp_\w+_z", c.name)]
    for c in disp:
        t, v = _inside(c, contact, separation)
        if v.size:
            return float(t[np.argmin(v)]), f"minimum of {c.name!r}"
    vi = run.scalars.get("impact_velocity")
    if vi is not None and acc.name.endswith("_z"):
        t, v = _inside(acc, contact, separation)
        if v.size > 2:
            # v(t) = -v_impact + integral (specific force - g) dt, z up
            dv = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1] - 2 * base) * np.diff(t))))
            vel = -abs(vi.value) + dv - G0 * (t - t[0])
            up = np.flatnonzero(vel >= 0)
            if up.size and up[0] > 0:
                k = int(up[0])
                t0 = t[k - 1] + (0 - vel[k - 1]) / (vel[k] - vel[k - 1]) * (t[k] - t[k - 1])
                return float(t0), f"zero of the velocity integrated from impact_velocity through {acc.name!r}"
    t, v = _inside(acc, contact, separation)
    if v.size:
        return float(t[np.argmax(np.abs(v - base))]), f"peak of |{acc.name}| (no stroke or displacement)"
    return 0.5 * (contact + separation), "middle of contact"


def score_phases(
    test: Channel,
    model: Channel,
    phases: Phases,
    metrics=None,
    *,
    window: tuple[float | None, float | None] | None = None,
    dt: float | None = None,
    min_samples: int = MIN_SAMPLES,
    skipped: list | None = None,
    **params,
) -> dict[str, ChannelScores]:
    """Scores of the whole window and of each impact phase.

    Every phase is scored on its own samples, with the corridor / NRMSE /
    bias scale of the whole window (a quiet phase is judged on the scale of
    the signal, not of its own noise).  A phase with fewer than
    ``min_samples`` common samples is left out, and so is a phase on which a
    chosen measure is undefined (a curve identically zero there, see
    :mod:`correlate.metrics.geers`); the reason is appended to ``skipped``
    when a list is given.  The whole window must score (else
    :class:`~correlate.errors.ComparisonError`).

    Returns
    -------
    dict
        ``"whole"`` and each phase name -> :class:`ChannelScores`.
    """
    al = align(test, model, window, dt=dt, min_samples=min_samples)
    scale = float(np.abs(al.test).max())
    out = {"whole": score_aligned(al, metrics, **params)}
    t = al.time
    bounds = phases.bounds(float(t[0]), float(t[-1]))
    last = PHASES[-1]
    for name in PHASES:
        if name not in bounds:
            continue
        a, b = bounds[name]
        mask = (t >= a) & ((t <= b) if name == last or b >= t[-1] else (t < b))
        seg = al.slice(mask)
        if seg.n < min_samples:
            if skipped is not None:
                skipped.append(f"channel {test.name!r}, phase {name}: {seg.n} samples (< {min_samples})")
            continue
        try:
            out[name] = score_aligned(seg, metrics, norm=scale, phase=name, **params)
        except ComparisonError as exc:
            if skipped is not None:
                skipped.append(f"channel {test.name!r}, phase {name}: {exc.problem}")
    return out
