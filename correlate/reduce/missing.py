"""Missing samples: what the reduction does with samples a file marks as missing.

Readers keep a sample the file marks as missing (an ISO/TS 13499 ``NOVALUE``
sample, a transducer dropout) as NaN and count it in
``channel.meta["missing_samples"]``.  A CFC filter would spread one NaN over
the whole record and an integral over every later sample, so the reduction's
first step deals with them, as ``ReductionSettings.missing`` says:

``"interpolate"`` (default)
    A gap between two samples is filled by linear interpolation in time
    between its neighbours,
    ``x(t) = x_a + (x_b - x_a) (t - t_a) / (t_b - t_a)``;
    missing samples at the start or end of the record are cut off (nothing
    to interpolate from: the record is shorter).  The filled spans are listed
    in ``meta["missing_filled"]`` and the step in the channel's history.
``"error"``
    A :class:`~correlate.errors.ReductionError` naming the channel and the
    time of its first missing sample.

Comparison (:mod:`correlate.metrics`) takes the reduced runs, which have no
missing samples left; given a run that was not reduced, it refuses NaN
samples in the scored window with a ComparisonError that names the time.
"""

from __future__ import annotations

import numpy as np

from ..data import Channel, Run
from ..errors import ReductionError

#: The choices of ``ReductionSettings.missing``.
MISSING_POLICIES = ("interpolate", "error")


def _spans(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(first, last)]`` index runs where ``mask`` is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def fill_missing(channel: Channel) -> Channel:
    """A channel without NaN samples: interior gaps interpolated linearly, end gaps cut off.

    Raises
    ------
    ReductionError
        When no sample of the channel is there, or one is infinite (not a
        missing sample: an overflow the file recorded).
    """
    x = channel.values
    missing = np.isnan(x)
    if not missing.any():
        return channel
    if np.isinf(x).any():
        i = int(np.argmax(np.isinf(x)))
        raise ReductionError(
            f"channel {channel.name!r}: sample {i} (t = {channel.time[i]:g} s) is infinite",
            source=channel.meta.get("source_file"),
            field="values",
            expected="finite samples or missing (NaN) ones",
        )
    present = np.flatnonzero(~missing)
    if present.size < 2:
        raise ReductionError(
            f"channel {channel.name!r}: {present.size} of {channel.n} samples are there",
            source=channel.meta.get("source_file"),
            field="values",
            expected="at least 2 samples that are not missing",
        )
    t = channel.time
    first, last = int(present[0]), int(present[-1])
    inner = missing.copy()
    inner[:first] = False
    inner[last + 1 :] = False
    filled = x.copy()
    filled[inner] = np.interp(t[inner], t[present], x[present])
    spans = [[float(t[a]), float(t[b])] for a, b in _spans(inner)]
    meta = dict(channel.meta)
    meta["missing_filled"] = {"samples": int(inner.sum()), "spans": spans, "cut": int(first + (channel.n - 1 - last))}
    step = {
        "step": "fill_missing",
        "params": {"method": "linear interpolation", "filled": int(inner.sum()), "cut": meta["missing_filled"]["cut"]},
    }
    out = channel.replace(values=filled, meta=meta, step=step)
    return out.window(float(t[first]), float(t[last])) if (first > 0 or last < channel.n - 1) else out


def check_missing(channel: Channel) -> None:
    """Raise a ReductionError when a sample of the channel is missing (``missing="error"``)."""
    bad = np.isnan(channel.values)
    if bad.any():
        i = int(np.argmax(bad))
        raise ReductionError(
            f"channel {channel.name!r}: {int(bad.sum())} missing sample(s), the first at t = {channel.time[i]:g} s",
            source=channel.meta.get("source_file"),
            field="values",
            expected="no missing samples, or the reduction setting missing = 'interpolate'",
        )


def missing_run(run: Run, policy: str = "interpolate") -> Run:
    """Apply the missing-sample policy to every channel of a run (see the module docstring)."""
    if policy not in MISSING_POLICIES:
        raise ReductionError(
            f"unknown missing-sample policy {policy!r}",
            field="parameter 'missing'",
            expected=" or ".join(MISSING_POLICIES),
        )
    if not any(np.isnan(np.sum(ch.values)) for ch in run):
        return run  # nothing missing: no step recorded, the pipeline is the one of complete data
    changed = []
    channels = []
    for ch in run:
        if np.isnan(np.sum(ch.values)):
            if policy == "error":
                check_missing(ch)
            ch = fill_missing(ch)
            changed.append(ch.name)
        channels.append(ch)
    return run.replace(
        channels=channels, step={"step": "fill_missing", "params": {"policy": policy, "channels": changed}}
    )
