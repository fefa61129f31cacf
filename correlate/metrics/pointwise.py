"""Plain sample-by-sample errors: normalised RMS error, bias, peak shift.

    nrmse = sqrt(mean((C - T)^2)) / S       S = max |T| (the ISO corridor scale)
    bias  = mean(C - T) / S                 signed: > 0 where the model is high
    peak time shift  = t(peak C) - t(peak T)   [s], > 0 when the model peaks late
    peak error       = (|peak C| - |peak T|) / |peak T|   (> 0: model peak larger)

The peak is the extreme of the test curve's dominant polarity (the sign of
the test sample of largest magnitude), taken on both curves, first sample on
a tie.  The per-phase scores pass the whole window's S so that a quiet phase
is judged on the scale of the whole signal.

Degenerate: S = 0 (test identically zero) gives 0 when the model is also
zero, else :class:`~correlate.errors.ComparisonError`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ComparisonError


@dataclasses.dataclass(frozen=True)
class PeakResult:
    time_shift: float  # [s]
    error: float  # relative
    test_time: float  # [s]
    test_value: float
    model_time: float  # [s]
    model_value: float


def _scale(test, norm):
    return float(np.abs(test).max()) if norm is None else float(norm)


def _zero_test(model, what: str, name: str) -> float:
    if not np.any(model):
        return 0.0
    raise ComparisonError(
        f"the test curve is identically zero over the window: the {what} (relative to the test scale) is infinite",
        field=f"channel {name!r}",
        expected="a test curve that is not identically zero",
    )


def nrmse(test, model, *, norm: float | None = None, name: str = "signal") -> float:
    """RMS of model - test over the scale S (default max |test|)."""
    test = np.asarray(test, dtype=np.float64)
    model = np.asarray(model, dtype=np.float64)
    s = _scale(test, norm)
    if s <= 0.0:
        return _zero_test(model - test, "normalised RMS error", name)
    return float(np.sqrt(np.mean((model - test) ** 2)) / s)


def bias(test, model, *, norm: float | None = None, name: str = "signal") -> float:
    """Mean of model - test over the scale S (default max |test|)."""
    test = np.asarray(test, dtype=np.float64)
    model = np.asarray(model, dtype=np.float64)
    s = _scale(test, norm)
    if s <= 0.0:
        return _zero_test(model - test, "normalised bias", name)
    return float(np.mean(model - test) / s)


def peak(t, test, model, *, norm: float | None = None, name: str = "signal") -> PeakResult:
    """Peak time shift and peak error relative to |peak T| (or to ``norm``)."""
    t = np.asarray(t, dtype=np.float64)
    test = np.asarray(test, dtype=np.float64)
    model = np.asarray(model, dtype=np.float64)
    i_abs = int(np.argmax(np.abs(test)))
    sign = -1.0 if test[i_abs] < 0 else 1.0
    it = int(np.argmax(sign * test))
    im = int(np.argmax(sign * model))
    vt, vm = float(test[it]), float(model[im])
    ref = abs(vt) if norm is None else float(norm)
    if ref <= 0.0:
        err = _zero_test(model, "relative peak error", name)
    else:
        err = sign * (vm - vt) / ref
    return PeakResult(
        time_shift=float(t[im] - t[it]),
        error=float(err),
        test_time=float(t[it]),
        test_value=vt,
        model_time=float(t[im]),
        model_value=vm,
    )
