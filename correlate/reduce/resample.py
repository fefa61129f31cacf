"""Resampling channels onto a uniform, common time base.

Test and model data rarely share a time base: a lab records at 10 or 20 kHz
from a trigger, a simulator writes at its own output interval from first
contact.  Comparison needs both on one grid.

Methods
    ``"linear"``
        Linear interpolation (:func:`numpy.interp`): any time base, and the
        only method for up-sampling or an explicit (non-uniform) time base.
    ``"polyphase"``
        :func:`scipy.signal.resample_poly` for a uniform channel whose old/new
        interval ratio is a small fraction; its FIR filter is the anti-alias
        filter.  The ends are extended by a line fit (``padtype="line"``) so
        that no zero-padding dip appears at the ends.
    ``"auto"`` (default)
        Down-sampling a uniform channel: polyphase when the ratio is a
        fraction p/q with q <= 64 and p <= 64, else a zero-phase 8th-order
        Butterworth low-pass at 0.8 x the new Nyquist frequency followed by
        linear interpolation.  Otherwise linear interpolation.

Grids are anchored at time zero: the samples of a common time base sit at
integer multiples of ``dt`` (``t = k dt``), so that test and model samples
coincide when both time axes are at first contact.  Resampling never
extrapolates: the target grid must lie within the channel's time span.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from fractions import Fraction

import numpy as np
from scipy import signal

from ..data import Channel, Run
from ..errors import ParameterError, ReductionError

#: Relative tolerance on sample intervals for an explicit time base to count as uniform.
UNIFORM_RTOL = 1e-6


def uniform_interval(channel: Channel, rtol: float = UNIFORM_RTOL) -> float | None:
    """The sample interval [s] if the time base is uniform, else None.

    An explicit time base counts as uniform when every interval is within
    ``rtol`` (relative) of the mean interval.
    """
    if channel.is_uniform:
        return channel.dt
    t = channel.time_explicit
    if t.size < 2:
        return None
    d = np.diff(t)
    mean = (t[-1] - t[0]) / (t.size - 1)
    if np.max(np.abs(d - mean)) <= rtol * mean:
        return float(mean)
    return None


@dataclasses.dataclass(frozen=True)
class TimeBase:
    """A uniform time base ``t_k = t0 + k dt``, k = 0 .. n-1 [s]."""

    t0: float
    dt: float
    n: int

    @property
    def time(self) -> np.ndarray:
        return self.t0 + self.dt * np.arange(self.n, dtype=np.float64)

    @property
    def t_end(self) -> float:
        return self.t0 + self.dt * (self.n - 1)

    def as_dict(self) -> dict:
        return {"t0": self.t0, "dt": self.dt, "n": self.n}


def _check_dt(dt) -> float:
    try:
        v = float(dt)
    except (TypeError, ValueError):
        v = float("nan")
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(
            f"sample interval {dt!r} is not a positive number",
            field="parameter 'dt'",
            expected="a sample interval [s] > 0",
        )
    return v


def grid(start: float, end: float, dt: float) -> TimeBase:
    """The samples ``k dt`` (anchored at t = 0) that lie within [start, end]."""
    dt = _check_dt(dt)
    k0 = math.ceil(start / dt - 1e-9)
    k1 = math.floor(end / dt + 1e-9)
    if k1 < k0:
        raise ReductionError(
            f"no sample of interval {dt:g} s fits between {start:g} s and {end:g} s",
            field="parameter 'window'",
            expected="a window longer than one sample interval",
        )
    return TimeBase(k0 * dt, dt, k1 - k0 + 1)


def common_time_base(
    channels: Iterable[Channel] | Run, dt: float | None = None, window: tuple[float | None, float | None] | None = None
) -> TimeBase:
    """The uniform time base that every channel covers.

    Parameters
    ----------
    channels : iterable of Channel, or Run
    dt : float, optional
        Sample interval [s]; default the coarsest interval among the channels
        (so that no channel is up-sampled beyond its content).
    window : (start, end), optional
        Limits [s]; either may be None.  The result is also cut to the time
        span all channels share.

    Returns
    -------
    TimeBase
        Samples at multiples of ``dt`` inside the shared span.

    Raises
    ------
    ReductionError
        When the channels share no time span.
    """
    chans = list(channels)
    if not chans:
        raise ReductionError(
            "no channels to build a common time base from",
            field="parameter 'channels'",
            expected="at least one channel",
        )
    start = max(float(c.time[0]) for c in chans)
    end = min(float(c.time[-1]) for c in chans)
    if window is not None:
        w0, w1 = window
        if w0 is not None:
            start = max(start, float(w0))
        if w1 is not None:
            end = min(end, float(w1))
    if end < start:
        spans = ", ".join(f"{c.name}: {c.time[0]:g}..{c.time[-1]:g} s" for c in chans)
        raise ReductionError(
            f"the channels share no time span ({spans})",
            field="parameter 'window'",
            expected="overlapping time spans (set time zero first)",
        )
    if dt is None:
        dt = max(c.sample_interval for c in chans)
    return grid(start, end, dt)


def _ratio(old_dt: float, new_dt: float, limit: int = 64) -> tuple[int, int] | None:
    """(up, down) with new_dt / old_dt = down / up exactly enough, or None."""
    fr = Fraction(new_dt / old_dt).limit_denominator(limit)
    if fr.numerator == 0 or fr.numerator > limit:
        return None
    if abs(fr.numerator / fr.denominator - new_dt / old_dt) > 1e-9 * (new_dt / old_dt):
        return None
    return fr.denominator, fr.numerator


def resample(
    channel: Channel,
    dt: float | None = None,
    *,
    time_base: TimeBase | None = None,
    window: tuple[float | None, float | None] | None = None,
    method: str = "auto",
    anti_alias: bool = True,
) -> Channel:
    """Resample one channel onto a uniform time base.

    Parameters
    ----------
    channel : Channel
    dt : float, optional
        New sample interval [s] (grid anchored at t = 0 inside the channel's
        span or ``window``).  Give either this or ``time_base``.
    time_base : TimeBase, optional
        The exact target grid; must lie within the channel's span.
    window : (start, end), optional
        Limits [s] of the new grid when ``dt`` is given.
    method : {"auto", "linear", "polyphase"}
        See the module notes.
    anti_alias : bool
        Low-pass before down-sampling (ignored for ``"polyphase"``, whose
        FIR filter always acts).

    Returns
    -------
    Channel
        On the uniform grid, with ``{"step": "resample", ...}`` in its history.
    """
    if (dt is None) == (time_base is None):
        raise ParameterError(
            "give either dt or time_base", field="parameter 'dt'", expected="one of dt [s] or a TimeBase"
        )
    where = f"channel {channel.name!r}"
    source = channel.meta.get("source_file")
    if channel.n < 2:
        raise ReductionError(
            f"{where}: {channel.n} samples cannot be resampled",
            source=source,
            field="values",
            expected="at least 2 samples",
        )
    if not np.all(np.isfinite(channel.values)):
        i = int(np.argmax(~np.isfinite(channel.values)))
        raise ReductionError(
            f"{where}: sample {i} (t = {channel.time[i]:g} s) is not finite",
            source=source,
            field="values",
            expected="finite values",
        )
    t_old = channel.time
    if time_base is None:
        w0, w1 = window if window is not None else (None, None)
        start = float(t_old[0]) if w0 is None else max(float(w0), float(t_old[0]))
        end = float(t_old[-1]) if w1 is None else min(float(w1), float(t_old[-1]))
        time_base = grid(start, end, dt)
    tol = 1e-9 * max(1.0, abs(time_base.t0), abs(time_base.t_end))
    if time_base.t0 < t_old[0] - tol or time_base.t_end > t_old[-1] + tol:
        raise ReductionError(
            f"{where} spans {t_old[0]:g}..{t_old[-1]:g} s and cannot be resampled onto "
            f"{time_base.t0:g}..{time_base.t_end:g} s without extrapolation",
            source=source,
            field="time",
            expected="a target grid inside the channel's span",
        )
    new_dt = time_base.dt
    old_dt = uniform_interval(channel)
    key = method.lower()
    if key not in ("auto", "linear", "polyphase"):
        raise ParameterError(
            f"unknown resampling method {method!r}",
            field="parameter 'method'",
            expected="'auto', 'linear' or 'polyphase'",
        )
    downsampling = old_dt is not None and new_dt > old_dt * (1 + 1e-9)
    ratio = _ratio(old_dt, new_dt) if old_dt is not None else None
    used = "linear"
    t_new = time_base.time
    if key == "polyphase" and ratio is None:
        raise ReductionError(
            f"{where}: the interval ratio {new_dt:g}/{old_dt if old_dt else float('nan'):g} "
            "is not a small fraction (or the time base is not uniform)",
            source=source,
            field="parameter 'method'",
            expected="method 'linear' or 'auto'",
        )
    x = channel.values
    if key == "polyphase" or (key == "auto" and downsampling and ratio is not None):
        up, down = ratio
        y = signal.resample_poly(x, up, down, padtype="antireflect")
        t_poly = float(t_old[0]) + (old_dt * down / up) * np.arange(y.size)
        values = np.interp(t_new, t_poly, y)
        used = f"polyphase {up}/{down}"
    elif downsampling and anti_alias:
        fc = 0.8 * 0.5 / new_dt
        sos = signal.butter(8, fc, fs=1.0 / old_dt, output="sos")
        padlen = min(channel.n - 1, 3 * 17)
        smooth = signal.sosfiltfilt(sos, x, padtype="odd", padlen=padlen)
        values = np.interp(t_new, t_old, smooth)
        used = f"low-pass {fc:g} Hz + linear"
    else:
        values = np.interp(t_new, t_old, x)
    step = {"step": "resample", "params": {"dt": new_dt, "t0": time_base.t0, "n": time_base.n, "method": used}}
    return channel.replace(values=values, dt=new_dt, t0=time_base.t0, time_explicit=None, step=step)


def align_channels(
    channels: Iterable[Channel] | Run,
    dt: float | None = None,
    window: tuple[float | None, float | None] | None = None,
    method: str = "auto",
) -> list[Channel]:
    """Resample channels onto their :func:`common_time_base`."""
    chans = list(channels)
    tb = common_time_base(chans, dt=dt, window=window)
    return [resample(c, time_base=tb, method=method) for c in chans]


def resample_run(
    run: Run,
    dt: float | None = None,
    *,
    window: tuple[float | None, float | None] | None = None,
    names: Sequence[str] | None = None,
    method: str = "auto",
) -> Run:
    """A run whose (named, default all) channels share one uniform time base."""
    wanted = run.names if names is None else list(names)
    chans = [run[n] for n in wanted]
    tb = common_time_base(chans, dt=dt, window=window)
    new = {c.name: resample(c, time_base=tb, method=method) for c in chans}
    step = {"step": "resample", "params": {**tb.as_dict(), "channels": wanted, "method": method}}
    return run.replace(channels=[new.get(c.name, c) for c in run], step=step)
