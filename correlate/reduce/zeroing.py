"""Bias removal and time-zero shifting.

Bias (offset) removal subtracts the mean of a quiet pre-trigger window from
a channel.  It suits channels whose true value in that window is known to be
zero, above all accelerometers (specific force is 0 in free fall), so the
window must lie in the free fall, after release and before contact.  It must
*not* be applied to absolute bag pressures or preloaded tendon forces, whose
pre-impact value is physical (their "initial" feature).

The window is given in seconds on the channel's current time axis, as
``(start, end)`` with ``start <= t < end``; the default ``(-0.010, 0.0)``
takes the 10 ms before time zero (metrics.md section 2).  Alternatively
``first=0.005`` takes the first 5 ms of the record.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from ..data import Channel, Run
from ..errors import ParameterError, ReductionError

#: Default pre-trigger window [s] relative to time zero.
DEFAULT_WINDOW = (-0.010, 0.0)


def _window_mask(ch: Channel, window, first) -> tuple[np.ndarray, tuple[float, float]]:
    t = ch.time
    if first is not None:
        first = float(first)
        if not (math.isfinite(first) and first > 0):
            raise ParameterError(
                f"first={first!r} is not a positive duration", field="parameter 'first'", expected="a duration [s] > 0"
            )
        start = float(t[0]) if t.size else 0.0
        end = start + first
        return (t >= start) & (t < end), (start, end)
    try:
        start, end = (
            float(-np.inf if window[0] is None else window[0]),
            float(np.inf if window[1] is None else window[1]),
        )
    except (TypeError, ValueError, IndexError):
        raise ParameterError(
            f"bias window {window!r} is not a (start, end) pair",
            field="parameter 'window'",
            expected="(start, end) in seconds, e.g. (-0.010, 0.0)",
        ) from None
    if not start < end:
        raise ParameterError(
            f"bias window {window!r} is empty or reversed", field="parameter 'window'", expected="start < end [s]"
        )
    return (t >= start) & (t < end), (start, end)


def bias(channel: Channel, window=DEFAULT_WINDOW, *, first: float | None = None) -> float:
    """The mean of the channel in the bias window (SI units).

    Raises
    ------
    ReductionError
        When the window holds no sample, or a non-finite one.
    """
    mask, (start, end) = _window_mask(channel, window, first)
    n = int(mask.sum())
    if n == 0:
        span = f"{channel.time[0]:g}..{channel.time[-1]:g} s" if channel.n else "no samples"
        raise ReductionError(
            f"channel {channel.name!r}: the bias window {start:g}..{end:g} s holds no samples "
            f"(the record spans {span})",
            source=channel.meta.get("source_file"),
            field="parameter 'window'",
            expected="a pre-trigger window inside the record, or no zeroing for a record without pre-trigger data",
        )
    vals = channel.values[mask]
    if not np.all(np.isfinite(vals)):
        raise ReductionError(
            f"channel {channel.name!r}: the bias window {start:g}..{end:g} s holds non-finite samples",
            source=channel.meta.get("source_file"),
            field="values",
            expected="finite values",
        )
    return float(np.mean(vals))


def remove_bias(channel: Channel, window=DEFAULT_WINDOW, *, first: float | None = None) -> Channel:
    """Subtract the mean of a pre-trigger window from a channel.

    Parameters
    ----------
    channel : Channel
    window : (start, end)
        Window [s] on the channel's time axis, ``start <= t < end``; None for
        an open end.  Default the 10 ms before time zero.
    first : float, optional
        Use the first ``first`` seconds of the record instead of ``window``.

    Returns
    -------
    Channel
        With ``{"step": "remove_bias", "params": {window, offset, samples}}``
        in its history (offset in the channel's SI unit).
    """
    offset = bias(channel, window, first=first)
    mask, (start, end) = _window_mask(channel, window, first)
    step = {"step": "remove_bias", "params": {"window": [start, end], "offset": offset, "samples": int(mask.sum())}}
    return channel.with_values(channel.values - offset, step=step)


def zero_run(
    run: Run,
    window=DEFAULT_WINDOW,
    *,
    first: float | None = None,
    quantities: Iterable[str] = ("acceleration",),
    names: Iterable[str] | None = None,
    missing: str = "error",
) -> Run:
    """Remove the bias of the channels of some quantities (or names) of a run.

    Parameters
    ----------
    run : Run
    window, first
        As :func:`remove_bias`.
    quantities : iterable of str
        Quantities to zero; default accelerations only.
    names : iterable of str, optional
        Channel names to zero instead of by quantity.
    missing : {"error", "skip"}
        What to do when a channel's window holds no samples (a record without
        pre-trigger data, e.g. a simulation starting at contact).

    Returns
    -------
    Run
        With ``{"step": "remove_bias", "params": {..., "offsets": {name: offset}}}``
        appended to ``meta["pipeline"]``.
    """
    if missing not in ("error", "skip"):
        raise ParameterError(f"missing={missing!r}", field="parameter 'missing'", expected="'error' or 'skip'")
    wanted = set(names) if names is not None else None
    qset = set(quantities)
    offsets: dict[str, float] = {}
    skipped: list[str] = []
    new = []
    for ch in run:
        selected = ch.name in wanted if wanted is not None else ch.quantity in qset
        if not selected:
            new.append(ch)
            continue
        mask, _ = _window_mask(ch, window, first)
        if not mask.any() and missing == "skip":
            skipped.append(ch.name)
            new.append(ch)
            continue
        zeroed = remove_bias(ch, window, first=first)
        offsets[ch.name] = zeroed.meta["history"][-1]["params"]["offset"]
        new.append(zeroed)
    params = {
        "window": None if first is not None else list(window),
        "first": first,
        "quantities": sorted(qset) if wanted is None else None,
        "names": sorted(wanted) if wanted is not None else None,
        "offsets": offsets,
    }
    if skipped:
        params["skipped_no_samples"] = skipped
    return run.replace(channels=new, step={"step": "remove_bias", "params": params})


def shift_time(channel: Channel, t0: float) -> Channel:
    """The channel with time ``t0`` [s] moved to zero (``t_new = t - t0``)."""
    t0 = float(t0)
    if not math.isfinite(t0):
        raise ParameterError(f"time zero {t0!r} is not finite", field="parameter 't0'", expected="a time [s]")
    step = {"step": "set_time_zero", "params": {"t0": t0}}
    if channel.is_uniform:
        return channel.replace(t0=channel.t0 - t0, step=step)
    return channel.replace(time_explicit=channel.time_explicit - t0, step=step)


def set_time_zero(run: Run, t0: float, *, how: dict | None = None) -> Run:
    """Shift every channel's time base so that ``t0`` [s] becomes time zero.

    ``how`` (e.g. the :class:`~correlate.reduce.timezero.TimeZero` record)
    is stored with the step.  The shift is recorded in each channel's history
    and in ``run.meta["pipeline"]``; ``run.meta["time_zero_shift"]`` holds
    the total shift applied so far [s] (the original time of the new zero).
    """
    t0 = float(t0)
    new = [shift_time(ch, t0) for ch in run]
    meta = dict(run.meta)
    meta["time_zero_shift"] = float(meta.get("time_zero_shift", 0.0)) + t0
    params = {"t0": t0}
    if how:
        params["how"] = dict(how)
    return run.replace(channels=new, meta=meta, step={"step": "set_time_zero", "params": params})
