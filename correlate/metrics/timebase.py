"""Put a test and a model channel on one uniform time base over one window.

Every time-history score compares two curves sample by sample, so both must
share one uniform time base.  The rules (also in docs/metrics.md):

- The channels must measure the same quantity; two pressures must share the
  pressure reference (absolute / gauge) when both state one.
- The scores are taken over the *overlap* of the two channels, cut to the
  user's window when one is given.  A window reaching outside the overlap is
  refused (:class:`~correlate.errors.ComparisonError`), not silently shortened.
- The common sample interval is the test channel's (the reference curve), or
  ``dt`` when given.  A channel already on that grid is used as it is; any
  other is linearly interpolated onto it.  No anti-alias filter is applied:
  filter both channels to the same CFC before scoring.
- NaN or infinite samples in the part that is used are refused with the
  channel, the side (test / model) and the time of the first bad sample.
- Fewer than ``min_samples`` samples in the window is refused.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..data import Channel
from ..errors import ComparisonError

#: Fewest samples a window must hold for the scores (the 9-point slope
#: smoothing of ISO/TS 18571 on a curve trimmed by up to 20 % needs >= 9).
MIN_SAMPLES = 20

#: Relative tolerance [fraction of dt] for "already on the grid".
_GRID_TOL = 1e-6


@dataclasses.dataclass(frozen=True)
class Aligned:
    """Two curves on one uniform time base.

    Attributes
    ----------
    time : numpy.ndarray
        Common sample times [s].
    test, model : numpy.ndarray
        Values in the SI unit of ``quantity``.
    dt : float
        Sample interval [s].
    test_name, model_name : str
    quantity : str
    resampled : tuple of bool
        Whether the test and the model were interpolated.
    """

    time: np.ndarray
    test: np.ndarray
    model: np.ndarray
    dt: float
    test_name: str = "test"
    model_name: str = "model"
    quantity: str = "dimensionless"
    resampled: tuple[bool, bool] = (False, False)

    @property
    def n(self) -> int:
        return int(self.time.size)

    @property
    def window(self) -> tuple[float, float]:
        return float(self.time[0]), float(self.time[-1])

    def slice(self, mask: np.ndarray) -> Aligned:
        """The samples where ``mask`` is true (a contiguous block)."""
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return dataclasses.replace(self, time=self.time[:0], test=self.test[:0], model=self.model[:0])
        sl = slice(int(idx[0]), int(idx[-1]) + 1)
        return dataclasses.replace(self, time=self.time[sl], test=self.test[sl], model=self.model[sl])


def _source(ch: Channel) -> str | None:
    return ch.meta.get("source_file")


def _describe(ch: Channel, side: str) -> str:
    return f"{side} channel {ch.name!r}"


def check_finite(ch: Channel, side: str, start: float, end: float) -> None:
    """Refuse NaN / inf samples of ``ch`` in ``[start, end]`` [s] (plus one
    sample either side, which interpolation may touch)."""
    t = ch.time
    i0 = max(0, int(np.searchsorted(t, start, "left")) - 1)
    i1 = min(ch.n, int(np.searchsorted(t, end, "right")) + 1)
    seg = ch.values[i0:i1]
    bad = ~np.isfinite(seg)
    if bad.any():
        k = i0 + int(np.argmax(bad))
        what = "NaN" if np.isnan(ch.values[k]) else "an infinite value"
        raise ComparisonError(
            f"{_describe(ch, side)} holds {what} at t = {t[k]:.6g} s (sample {k}); "
            f"{int(bad.sum())} bad samples in the scored window",
            source=_source(ch),
            field=f"channel {ch.name!r}",
            expected="finite samples (cut the window or repair the channel)",
        )


def _check_pair(test: Channel, model: Channel) -> None:
    if test.quantity != model.quantity:
        raise ComparisonError(
            f"test channel {test.name!r} is a {test.quantity} [{test.unit}] but model channel "
            f"{model.name!r} is a {model.quantity} [{model.unit}]",
            source=_source(test) or _source(model),
            field=f"channel {model.name!r}",
            expected="two channels of the same quantity",
        )
    rt, rm = test.meta.get("pressure_reference"), model.meta.get("pressure_reference")
    if test.quantity == "pressure" and rt and rm and rt != rm:
        raise ComparisonError(
            f"test channel {test.name!r} is {rt} pressure but model channel {model.name!r} is {rm}",
            source=_source(test) or _source(model),
            field=f"channel {model.name!r}",
            expected="both absolute or both gauge (convert one first)",
        )
    for ch, side in ((test, "test"), (model, "model")):
        if ch.n < 2:
            raise ComparisonError(
                f"{_describe(ch, side)} has {ch.n} sample(s)",
                source=_source(ch),
                field=f"channel {ch.name!r}",
                expected="a time history",
            )


def _on_grid(ch: Channel, t0: float, dt: float) -> bool:
    if not ch.is_uniform or abs(ch.dt - dt) > _GRID_TOL * dt:
        return False
    k = (ch.t0 - t0) / dt
    return abs(k - round(k)) < _GRID_TOL


def _take(ch: Channel, grid: np.ndarray, dt: float) -> tuple[np.ndarray, bool]:
    """Values of ``ch`` on ``grid``: by index when on the grid, else interpolated."""
    if _on_grid(ch, float(grid[0]), dt):
        i0 = int(round((grid[0] - ch.t0) / dt))
        if i0 >= 0 and i0 + grid.size <= ch.n:
            return np.asarray(ch.values[i0 : i0 + grid.size]), False
    return np.interp(grid, ch.time, ch.values), True


def align(
    test: Channel,
    model: Channel,
    window: tuple[float | None, float | None] | None = None,
    *,
    dt: float | None = None,
    min_samples: int = MIN_SAMPLES,
) -> Aligned:
    """Both channels on one uniform time base over the window.

    Parameters
    ----------
    test, model : Channel
        The measured (reference) and the computed channel.
    window : (float or None, float or None), optional
        Start and end [s]; None (or a None end) means the start / end of the
        overlap of the two channels.
    dt : float, optional
        Common sample interval [s]; default the test channel's.
    min_samples : int
        Fewest samples accepted in the window.

    Raises
    ------
    ComparisonError
        Different quantities or pressure references, no overlap, a window
        outside the overlap or holding too few samples, NaN / inf samples.
    """
    _check_pair(test, model)
    lo = max(float(test.time[0]), float(model.time[0]))
    hi = min(float(test.time[-1]), float(model.time[-1]))
    field = f"channel {test.name!r}" if test.name == model.name else f"channels {test.name!r} / {model.name!r}"
    if hi <= lo:
        raise ComparisonError(
            f"the curves do not overlap in time: test {test.name!r} spans [{test.time[0]:.6g}, "
            f"{test.time[-1]:.6g}] s, model {model.name!r} spans [{model.time[0]:.6g}, {model.time[-1]:.6g}] s",
            source=_source(test) or _source(model),
            field=field,
            expected="channels recorded over a common time span",
        )
    step = float(dt) if dt is not None else float(test.sample_interval)
    if not (math.isfinite(step) and step > 0):
        raise ComparisonError(
            f"common sample interval {dt!r} is not a positive number",
            field="parameter 'dt'",
            expected="a sample interval in s",
        )
    w0, w1 = (None, None) if window is None else window
    tol = 0.5 * step
    if w0 is not None or w1 is not None:
        a = lo if w0 is None else float(w0)
        b = hi if w1 is None else float(w1)
        if not (math.isfinite(a) and math.isfinite(b)) or b <= a:
            raise ComparisonError(
                f"window [{w0}, {w1}] s is empty or not a pair of times",
                field="parameter 'window'",
                expected="T0 < T1 in s",
            )
        if a < lo - tol or b > hi + tol:
            raise ComparisonError(
                f"window [{a:.6g}, {b:.6g}] s reaches outside the time span both curves cover, [{lo:.6g}, {hi:.6g}] s",
                source=_source(test) or _source(model),
                field=field,
                expected=f"a window inside [{lo:.6g}, {hi:.6g}] s",
            )
        lo, hi = max(a, lo), min(b, hi)
    # grid: the test's own samples when it is the reference grid, else a fresh one
    if dt is None and test.is_uniform:
        i0 = int(math.ceil((lo - test.t0) / step - 1e-9))
        i1 = int(math.floor((hi - test.t0) / step + 1e-9))
        grid = test.t0 + step * np.arange(i0, i1 + 1, dtype=np.float64)
    else:
        count = int(math.floor((hi - lo) / step + 1e-9)) + 1
        grid = lo + step * np.arange(count, dtype=np.float64)
    if grid.size < min_samples:
        raise ComparisonError(
            f"the window [{lo:.6g}, {hi:.6g}] s holds {grid.size} common samples at dt = {step:.6g} s",
            source=_source(test) or _source(model),
            field=field,
            expected=f"at least {min_samples} samples (widen the window)",
        )
    check_finite(test, "test", float(grid[0]), float(grid[-1]))
    check_finite(model, "model", float(grid[0]), float(grid[-1]))
    yt, rt = _take(test, grid, step)
    ym, rm = _take(model, grid, step)
    return Aligned(
        time=grid,
        test=yt,
        model=ym,
        dt=step,
        test_name=test.name,
        model_name=model.name,
        quantity=test.quantity,
        resampled=(rt, rm),
    )


def aligned_arrays(
    t, y_test, y_model, *, window=None, name: str = "signal", quantity: str = "dimensionless"
) -> Aligned:
    """Two sample arrays on one time base ``t`` [s] (checked, cut to ``window``) as :class:`Aligned`."""
    t = np.asarray(t, dtype=np.float64)
    yt = np.asarray(y_test, dtype=np.float64)
    ym = np.asarray(y_model, dtype=np.float64)
    if not (t.ndim == yt.ndim == ym.ndim == 1 and t.size == yt.size == ym.size):
        raise ComparisonError(
            f"time, test and model arrays have shapes {t.shape}, {yt.shape}, {ym.shape}",
            field=f"channel {name!r}",
            expected="three 1-D arrays of one length",
        )
    test = Channel(name, quantity, yt, time_explicit=t)
    model = Channel(name, quantity, ym, time_explicit=t)
    d = np.diff(t)
    if d.size and np.all(np.abs(d - d[0]) <= 1e-6 * abs(d[0])):
        test = Channel(name, quantity, yt, dt=float((t[-1] - t[0]) / (t.size - 1)), t0=float(t[0]))
        model = Channel(name, quantity, ym, dt=test.dt, t0=test.t0)
    return align(test, model, window)
