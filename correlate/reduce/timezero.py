"""Time-zero (first contact) and separation detection.

The contact pulse is found on a force or acceleration channel by a
threshold with a noise-robust rule (:func:`find_pulse`):

1. *Initial level*: a first pass measures from the first sample; when the
   record holds at least 20 samples ending 1 ms before the rise found by
   that pass (a pre-trigger), the level is their median and the pass is
   repeated.  A given ``baseline`` replaces this.  (A record that starts at
   contact, such as a noise-free simulation, keeps its first sample.)
2. The pulse sign is that of the largest deviation from the initial level;
   ``y`` is the deviation in that sign and ``amp`` its peak.
3. The *crossing* is the first sample at which ``y`` exceeds
   ``fraction * amp`` (default 5 %) and stays above it for ``sustain``
   seconds (default 1 ms, at least one sample), so that a noise spike before
   contact does not count.
4. The crossing is *backtracked to the start of the rise*.  Default
   (``onset="tangent"``): a least-squares line through the rising edge
   between half the threshold and 4 x the threshold (20 % of the peak for
   5 %) is extended back to the initial level, the tangent onset.  Noise
   averages out over the edge samples, and a zero-phase CFC filter, which
   rounds the corner of the rise and leaks it ahead of contact, hardly moves
   the straight part of the edge; a half-sine pulse gives its true start to
   within 0.015 % of its duration.  ``onset="band"``: the last sample before
   the crossing inside the noise band ``max(3 sigma, 0.2 % amp)`` (sigma
   from the second differences, ``1.4826 MAD / sqrt(6)``, or the quiet
   pre-trigger, whichever is larger), interpolated; it is kept in
   ``meta["first_deviation"]`` either way.  A record that starts inside the
   rise gives its first sample time, flagged ``"starts_in_pulse"``.
5. Separation is found the same way from the other side: the first sample
   after the peak below the threshold for ``sustain``, then the falling edge
   extended forward to the initial level (or the band crossing,
   ``meta["last_deviation"]``).

:func:`find_time_zero` wraps this and the other ways of fixing time zero:
a given time, a trigger channel (first sustained crossing of the half-way
level), or a time in the run metadata.  It returns a :class:`TimeZero`
saying what was found and how.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..data import Channel, Run
from ..errors import ParameterError, ReductionError

#: Default threshold as a fraction of the pulse amplitude.
DEFAULT_FRACTION = 0.05
#: Default time the signal must stay beyond the threshold [s].
DEFAULT_SUSTAIN = 0.001
#: Floor of the noise band as a fraction of the pulse amplitude.
BAND_FLOOR = 0.002
#: The edge fitted for the tangent onset spans LO_FACTOR .. HI_FACTOR x the threshold.
LO_FACTOR = 0.5
HI_FACTOR = 4.0


@dataclasses.dataclass(frozen=True)
class Pulse:
    """A contact pulse on one channel.

    Attributes
    ----------
    start, end : float
        Contact start and separation [s].
    peak_time : float
        Time of the extreme [s].
    peak : float
        Value at the extreme (SI units, not the deviation).
    baseline : float
        Initial level the pulse rises from.
    sign : int
        +1 for a positive pulse, -1 for a negative one.
    threshold : float
        Threshold level (absolute value of the channel) used.
    band : float
        Noise band (deviation from the baseline) the start/end were tracked to.
    noise : float
        Estimated noise standard deviation.
    channel : str
    meta : dict
        ``starts_in_pulse`` / ``ends_in_pulse`` flags and the rule's settings.
    """

    start: float
    end: float
    peak_time: float
    peak: float
    baseline: float
    sign: int
    threshold: float
    band: float
    noise: float
    channel: str
    meta: dict = dataclasses.field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.end - self.start

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["duration"] = self.duration
        return d


@dataclasses.dataclass(frozen=True)
class TimeZero:
    """Time zero and how it was found.

    Attributes
    ----------
    time : float
        Time zero on the original time axis [s].
    method : str
        ``"threshold"``, ``"given"``, ``"trigger_channel"`` or ``"meta"``.
    channel : str or None
        Channel it was found on.
    meta : dict
        Details (threshold, band, pulse end, metadata key ...).
    """

    time: float
    method: str
    channel: str | None = None
    meta: dict = dataclasses.field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"time": self.time, "method": self.method, "channel": self.channel, "meta": dict(self.meta)}


def noise_sigma(values: np.ndarray) -> float:
    """Robust white-noise deviation from second differences (SI units)."""
    x = np.asarray(values, dtype=np.float64)
    if x.size < 5:
        return 0.0
    d2 = np.diff(x, 2)
    mad = np.median(np.abs(d2 - np.median(d2)))
    return float(1.4826 * mad / math.sqrt(6.0))


def _sustained(flags: np.ndarray, m: int) -> np.ndarray:
    """flags[i:i+m] all True, for each i in 0 .. n-m (False beyond)."""
    n = flags.size
    out = np.zeros(n, dtype=bool)
    if m <= 1:
        return flags.copy()
    if n < m:
        return out
    c = np.concatenate(([0], np.cumsum(flags, dtype=np.int64)))
    out[: n - m + 1] = (c[m:] - c[:-m]) == m
    return out


def find_pulse(
    channel: Channel,
    *,
    fraction: float = DEFAULT_FRACTION,
    sustain: float = DEFAULT_SUSTAIN,
    baseline: float | None = None,
    window: tuple[float | None, float | None] | None = None,
    onset: str = "tangent",
) -> Pulse:
    """Find the contact pulse (start, peak, separation) on a channel.

    Parameters
    ----------
    channel : Channel
        Force or acceleration (any quantity works).
    fraction : float
        Threshold as a fraction of the pulse amplitude, in (0, 1).
    sustain : float
        Time [s] the signal must stay beyond the threshold.
    baseline : float, optional
        Level the pulse rises from (SI units); default the initial level of
        the record (see module notes).
    window : (start, end), optional
        Only look inside this time window [s].
    onset : {"tangent", "band"}
        How the crossing is backtracked to the start of the rise (and
        forward to the end of the fall), see module notes.

    Raises
    ------
    ReductionError
        No pulse standing out of the noise, or non-finite samples.
    """
    where = f"channel {channel.name!r}"
    source = channel.meta.get("source_file")
    if not (0.0 < float(fraction) < 1.0):
        raise ParameterError(
            f"threshold fraction {fraction!r} is outside (0, 1)",
            field="parameter 'fraction'",
            expected="a fraction such as 0.05",
        )
    if not (math.isfinite(float(sustain)) and float(sustain) >= 0):
        raise ParameterError(
            f"sustain {sustain!r} is not a duration", field="parameter 'sustain'", expected="a duration [s] >= 0"
        )
    if onset not in ("tangent", "band"):
        raise ParameterError(f"unknown onset rule {onset!r}", field="parameter 'onset'", expected="'tangent' or 'band'")
    ch = channel if window is None else channel.window(*window)
    x = ch.values
    t = ch.time
    if x.size < 3:
        raise ReductionError(
            f"{where}: {x.size} samples are too few to find a pulse",
            source=source,
            field="values",
            expected="at least 3 samples",
        )
    if not np.all(np.isfinite(x)):
        i = int(np.argmax(~np.isfinite(x)))
        raise ReductionError(
            f"{where}: sample at t = {t[i]:g} s is not finite", source=source, field="values", expected="finite values"
        )
    dt_med = float(np.median(np.diff(t)))
    m = max(1, int(round(float(sustain) / dt_med)))
    sigma = noise_sigma(x)
    meta: dict[str, Any] = {
        "fraction": float(fraction),
        "sustain": float(sustain),
        "sustain_samples": m,
        "onset": onset,
    }

    base = float(x[0]) if baseline is None else float(baseline)
    edges = _edges(x, t, base, fraction, m, onset, sigma)
    if baseline is None:
        # refine the level on the quiet record before the rise (1 ms clear of
        # it, out of reach of a zero-phase filter's smoothing)
        quiet = t < edges["start"] - max(0.001, 5 * dt_med)
        if quiet.sum() >= 20:
            base = float(np.median(x[quiet]))
            sigma = max(sigma, float(1.4826 * np.median(np.abs(x[quiet] - base))))
            edges = _edges(x, t, base, fraction, m, onset, sigma)
            meta["baseline"] = f"median of {int(quiet.sum())} samples before the rise"
        else:
            meta["baseline"] = "first sample"
    else:
        meta["baseline"] = "given"
    amp = edges["amp"]
    scale = float(np.max(np.abs(x))) or 1.0
    if not amp > max(10.0 * sigma, 1e-12 * scale):
        raise ReductionError(
            f"{where}: no pulse stands out of the noise (peak deviation {amp:g} "
            f"{channel.unit}, noise {sigma:g} {channel.unit})",
            source=source,
            field="values",
            expected="a contact pulse well above the noise",
        )
    for flag in ("starts_in_pulse", "ends_in_pulse"):
        if edges[flag]:
            meta[flag] = True
    meta["first_deviation"] = edges["first_deviation"]
    meta["last_deviation"] = edges["last_deviation"]
    sign = edges["sign"]
    return Pulse(
        start=edges["start"],
        end=edges["end"],
        peak_time=float(t[edges["ipk"]]),
        peak=float(x[edges["ipk"]]),
        baseline=base,
        sign=sign,
        threshold=base + sign * fraction * amp,
        band=edges["band"],
        noise=sigma,
        channel=channel.name,
        meta=meta,
    )


def _line_zero(t: np.ndarray, y: np.ndarray, idx: np.ndarray) -> float | None:
    """Time where the least-squares line through (t[idx], y[idx]) reaches 0."""
    if idx.size < 2:
        return None
    tt = t[idx] - t[idx[0]]
    beta, alpha = np.polyfit(tt, y[idx], 1)
    if beta == 0:
        return None
    return float(t[idx[0]] - alpha / beta)


def _edges(x, t, base, fraction, m, onset, sigma) -> dict[str, Any]:
    """Rise and fall of the pulse relative to ``base`` (see module notes)."""
    n = x.size
    dev = x - base
    ipk = int(np.argmax(np.abs(dev)))
    sign = 1 if dev[ipk] >= 0 else -1
    y = sign * dev
    amp = float(y[ipk])
    thr = fraction * amp
    hi = min(HI_FACTOR * fraction, 0.5) * amp
    band = max(3.0 * sigma, BAND_FLOOR * amp)
    if band >= thr:  # extreme noise: keep the band under the threshold
        band = 0.5 * thr
    out: dict[str, Any] = {
        "ipk": ipk,
        "sign": sign,
        "amp": amp,
        "band": band,
        "starts_in_pulse": False,
        "ends_in_pulse": False,
    }
    if amp <= 0:
        out.update(start=float(t[0]), end=float(t[-1]), first_deviation=float(t[0]), last_deviation=float(t[-1]))
        return out

    # rise: first sustained crossing at or before the peak
    above = y > thr
    sus = _sustained(above, min(m, ipk + 1))
    cand = np.flatnonzero(sus[: ipk + 1])
    ic = int(cand[0]) if cand.size else int(np.flatnonzero(above[: ipk + 1])[0])
    low = np.flatnonzero(y[:ic] <= band)
    first_dev = _cross(t, y, int(low[-1]), int(low[-1]) + 1, band) if low.size else float(t[0])
    if ic == 0:
        start = float(t[0])
        out["starts_in_pulse"] = True
    elif onset == "band":
        start = first_dev
        out["starts_in_pulse"] = not low.size
    else:
        top = ic + int(np.argmax(y[ic : ipk + 1] >= hi)) if np.any(y[ic : ipk + 1] >= hi) else ipk
        idx = np.arange(ic - 1, top + 1)
        idx = idx[(y[idx] >= LO_FACTOR * thr) & (y[idx] <= hi)] if idx.size > 2 else idx
        if idx.size < 2:
            idx = np.array([ic - 1, ic])
        t_on = _line_zero(t, y, idx)
        t_cross = _cross(t, y, ic - 1, ic, thr)
        if t_on is None or t_on > t_cross:
            t_on = first_dev
        if t_on < t[0]:
            out["starts_in_pulse"] = t_on < t[0] - dt_of(t)
            t_on = float(t[0])
        start = t_on

    # fall: first sustained drop below the threshold after the peak
    below = y[ipk:] <= thr
    sus_b = _sustained(below, min(m, below.size))
    cand = np.flatnonzero(sus_b)
    if not cand.size:
        out.update(
            start=start, end=float(t[-1]), ends_in_pulse=True, first_deviation=first_dev, last_deviation=float(t[-1])
        )
        return out
    kc = ipk + int(cand[0])
    after = np.flatnonzero(y[kc:] <= band)
    last_dev = _cross(t, y, kc + int(after[0]) - 1, kc + int(after[0]), band) if after.size else float(t[-1])
    if onset == "band":
        end = last_dev
        out["ends_in_pulse"] = not after.size
    else:
        hi_idx = np.flatnonzero(y[ipk : kc + 1] >= hi)
        bottom = ipk + int(hi_idx[-1]) if hi_idx.size else ipk
        idx = np.arange(bottom, min(kc + 1, n - 1) + 1)
        idx = idx[(y[idx] >= LO_FACTOR * thr) & (y[idx] <= hi)] if idx.size > 2 else idx
        if idx.size < 2:
            idx = np.array([kc - 1, kc])
        t_off = _line_zero(t, y, idx)
        t_cross = _cross(t, y, kc - 1, kc, thr)
        if t_off is None or t_off < t_cross:
            t_off = last_dev
        if t_off > t[-1]:
            out["ends_in_pulse"] = t_off > t[-1] + dt_of(t)
            t_off = float(t[-1])
        end = t_off
    out.update(start=start, end=end, first_deviation=first_dev, last_deviation=last_dev)
    return out


def dt_of(t: np.ndarray) -> float:
    return float(t[1] - t[0]) if t.size > 1 else 0.0


def _cross(t: np.ndarray, y: np.ndarray, i: int, j: int, level: float) -> float:
    """Time where y passes ``level`` between samples i and j (linear)."""
    yi, yj = float(y[i]), float(y[j])
    if yj == yi:
        return float(t[j])
    s = min(max((level - yi) / (yj - yi), 0.0), 1.0)
    return float(t[i] + s * (t[j] - t[i]))


def pick_accel_channel(run: Run, name: str | None = None) -> Channel:
    """The acceleration channel a drop test is reduced from.

    ``name`` if given; else ``accel_plate_z``; else the first acceleration
    channel in the z direction; else the first acceleration channel.
    """
    if name is not None:
        if name not in run:
            raise ReductionError(
                f"run {run.id!r} has no channel {name!r}",
                field="parameter 'accel'",
                expected="one of " + ", ".join(run.names),
            )
        return run[name]
    if "accel_plate_z" in run:
        return run["accel_plate_z"]
    accels = run.by_quantity("acceleration")
    for ch in accels:
        if ch.meta.get("direction") == "z" or ch.name.endswith("_z"):
            return ch
    if accels:
        return accels[0]
    raise ReductionError(
        f"run {run.id!r} has no acceleration channel to find the contact pulse on",
        field="channels",
        expected="an accel_<body>_<dir> channel, or give the channel",
    )


def find_time_zero(
    data: Run | Channel,
    *,
    method: str = "threshold",
    channel: str | None = None,
    time: float | None = None,
    fraction: float = DEFAULT_FRACTION,
    sustain: float = DEFAULT_SUSTAIN,
    baseline: float | None = None,
    meta_key: str = "trigger_time",
) -> TimeZero:
    """Find time zero (first contact) of a run or channel.

    Parameters
    ----------
    data : Run or Channel
    method : {"threshold", "given", "trigger_channel", "meta"}
        ``"threshold"``: first contact by :func:`find_pulse` on ``channel``
        (default the plate acceleration). ``"given"``: ``time``.
        ``"trigger_channel"``: first sustained crossing of the half-way level
        of the ``channel`` (a trigger or light-gate voltage).
        ``"meta"``: ``run.meta[meta_key]``.
    channel : str, optional
    time : float, optional
        For ``"given"`` [s].
    fraction, sustain, baseline
        As :func:`find_pulse` (``"threshold"``).

    Returns
    -------
    TimeZero
    """
    if method == "given":
        if time is None or not math.isfinite(float(time)):
            raise ParameterError(
                "time-zero method 'given' needs a finite time", field="parameter 'time'", expected="time=<seconds>"
            )
        return TimeZero(float(time), "given", channel)
    if method == "meta":
        if not isinstance(data, Run) or meta_key not in data.meta:
            raise ReductionError(
                f"no {meta_key!r} in the run metadata",
                field=f"meta key {meta_key!r}",
                expected="a trigger time [s] given with the data, or another method",
            )
        value = float(data.meta[meta_key])
        return TimeZero(value, "meta", None, {"key": meta_key})
    if isinstance(data, Channel):
        ch = data
    elif isinstance(data, Run):
        if method == "trigger_channel" and channel is None:
            raise ParameterError(
                "time-zero method 'trigger_channel' needs the channel name",
                field="parameter 'channel'",
                expected="channel=<trigger channel>",
            )
        ch = pick_accel_channel(data, channel)
    else:
        raise ParameterError(
            f"cannot find time zero in a {type(data).__name__}", field="parameter 'data'", expected="a Run or a Channel"
        )
    if method == "threshold":
        p = find_pulse(ch, fraction=fraction, sustain=sustain, baseline=baseline)
        return TimeZero(
            p.start,
            "threshold",
            ch.name,
            {
                "fraction": fraction,
                "sustain": sustain,
                "threshold": p.threshold,
                "band": p.band,
                "baseline": p.baseline,
                "noise": p.noise,
                "separation": p.end,
                "peak_time": p.peak_time,
                **p.meta,
            },
        )
    if method == "trigger_channel":
        p = find_pulse(ch, fraction=0.5, sustain=sustain, baseline=baseline)
        x = p.sign * (ch.values - p.baseline)
        t = ch.time
        lvl = 0.5 * abs(p.peak - p.baseline)
        above = _sustained(x > lvl, max(1, int(round(sustain / ch.sample_interval))))
        i = int(np.flatnonzero(above)[0]) if above.any() else int(np.argmax(x > lvl))
        t_cross = _cross(t, x, i - 1, i, lvl) if i > 0 else float(t[0])
        return TimeZero(t_cross, "trigger_channel", ch.name, {"level": p.baseline + p.sign * lvl})
    raise ParameterError(
        f"unknown time-zero method {method!r}",
        field="parameter 'method'",
        expected="'threshold', 'given', 'trigger_channel' or 'meta'",
    )
