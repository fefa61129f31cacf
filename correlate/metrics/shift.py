"""Correlation of two curves at every time shift, all shifts at once.

ISO/TS 18571 (phase part) and CORA (cross-correlation part) shift the model
curve against the test curve by up to a fifth of the window and correlate the
overlapping parts.  Doing that shift by shift costs O(N^2); here the lagged
sums come from one FFT cross-correlation and running sums, O(N log N).

Shifts are signed in samples: ``+n`` pairs ``test[0:N-n]`` with
``model[n:N]`` (the model is *late* by n samples), ``-n`` pairs
``test[n:N]`` with ``model[0:N-n]`` (the model is early).  The candidate order
is ``0, +1, -1, +2, -2, ...``: the first candidate within rounding of the best
value wins, so ties favour the smaller shift, and at one shift the late-model
pairing (the order of ISO/TS 18571 and of objective-rating-metrics).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import fft as sfft

#: Two correlations closer than this count as a tie (rounding of the FFT sums).
TIE_TOLERANCE = 1e-12


@dataclasses.dataclass(frozen=True)
class LaggedSums:
    """Sums over the overlap of test ``a`` and shifted model ``b`` per shift.

    All arrays run over the candidate order ``shifts = [0, +1, -1, +2, ...]``.
    """

    shifts: np.ndarray  # signed shift [samples]
    count: np.ndarray  # overlap length m
    sa: np.ndarray
    sb: np.ndarray
    saa: np.ndarray
    sbb: np.ndarray
    sab: np.ndarray


def candidate_shifts(max_shift: int) -> np.ndarray:
    """``[0, 1, -1, 2, -2, ..., max_shift, -max_shift]``."""
    k = np.arange(1, max_shift + 1)
    out = np.zeros(2 * max_shift + 1, dtype=np.int64)
    out[1::2] = k
    out[2::2] = -k
    return out


def lagged_sums(a: np.ndarray, b: np.ndarray, max_shift: int, *, centre: bool) -> LaggedSums:
    """Sums of the overlapping parts of ``a`` (test) and ``b`` (model) at every
    shift ``|n| <= max_shift``.

    ``centre=True`` subtracts each curve's global mean first; a per-window
    Pearson correlation does not change under that, and the sums are better
    conditioned (pressures ride on a large inflation pressure).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = a.size
    if centre:
        a = a - a.mean()
        b = b - b.mean()
    ca = np.concatenate(([0.0], np.cumsum(a)))
    cb = np.concatenate(([0.0], np.cumsum(b)))
    ca2 = np.concatenate(([0.0], np.cumsum(a * a)))
    cb2 = np.concatenate(([0.0], np.cumsum(b * b)))
    size = sfft.next_fast_len(2 * n - 1, real=True)
    r = sfft.irfft(sfft.rfft(b, size) * np.conj(sfft.rfft(a, size)), size)
    # r[k] = sum_i b[i + k] a[i]  (k >= 0: model late);  r[size - k] = sum_i b[i] a[i + k]
    shifts = candidate_shifts(max_shift)
    k = np.abs(shifts)
    m = n - k
    late = shifts >= 0
    sa = np.where(late, ca[m], ca[n] - ca[k])
    saa = np.where(late, ca2[m], ca2[n] - ca2[k])
    sb = np.where(late, cb[n] - cb[k], cb[m])
    sbb = np.where(late, cb2[n] - cb2[k], cb2[m])
    sab = np.where(late, r[k], r[(size - k) % size])
    return LaggedSums(shifts, m, sa, sb, saa, sbb, sab)


def pick_best(values: np.ndarray) -> int:
    """Index of the first candidate within :data:`TIE_TOLERANCE` of the largest
    finite value; 0 (no shift) when no value is finite."""
    finite = np.isfinite(values)
    if not finite.any():
        return 0
    best = values[finite].max()
    return int(np.flatnonzero(finite & (values >= best - TIE_TOLERANCE))[0])


def pearson_by_shift(test: np.ndarray, model: np.ndarray, max_shift: int) -> tuple[np.ndarray, np.ndarray]:
    """Pearson correlation of the overlapping parts at every candidate shift.

    A window where either curve is constant has no correlation: its value is
    ``-inf`` so that it is never picked.

    Returns
    -------
    shifts : numpy.ndarray of int
    rho : numpy.ndarray
    """
    s = lagged_sums(test, model, max_shift, centre=True)
    m = s.count.astype(np.float64)
    cov = s.sab - s.sa * s.sb / m
    va = s.saa - s.sa * s.sa / m
    vb = s.sbb - s.sb * s.sb / m
    # "constant": spread below rounding of the curve's own scale
    tiny_a = (1e-12 * max(np.abs(test).max(), 1e-300)) ** 2 * m
    tiny_b = (1e-12 * max(np.abs(model).max(), 1e-300)) ** 2 * m
    ok = (va > tiny_a) & (vb > tiny_b)
    rho = np.full(m.size, -np.inf)
    rho[ok] = np.clip(cov[ok] / np.sqrt(va[ok] * vb[ok]), -1.0, 1.0)
    return s.shifts, rho


def normalised_xcorr_by_shift(
    test: np.ndarray, model: np.ndarray, max_shift: int
) -> tuple[np.ndarray, np.ndarray, LaggedSums]:
    """Uncentred normalised cross-correlation ``sum(a b) / sqrt(sum a^2 sum b^2)``
    of the overlapping parts at every candidate shift (CORA's K); ``-inf``
    where either part has zero energy."""
    s = lagged_sums(test, model, max_shift, centre=False)
    ok = (s.saa > 0) & (s.sbb > 0)
    k = np.full(s.shifts.size, -np.inf)
    k[ok] = np.clip(s.sab[ok] / np.sqrt(s.saa[ok] * s.sbb[ok]), -1.0, 1.0)
    return s.shifts, k, s


def shifted_pair(test: np.ndarray, model: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """The overlapping parts at a signed shift (see the module text)."""
    n = test.size
    k = abs(int(shift))
    if shift >= 0:
        return test[: n - k], model[k:]
    return test[k:], model[: n - k]
