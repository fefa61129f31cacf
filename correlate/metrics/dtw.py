"""Dynamic time warping in a Sakoe-Chiba band, as ISO/TS 18571 uses it.

The magnitude part of ISO/TS 18571 warps the (phase-shifted) model curve onto
the test curve before it compares amplitudes.  This module holds the one
compiled kernel the workbench needs for that:

- local cost ``(x_i - y_j)^2``, steps ``(1, 0)``, ``(0, 1)``, ``(1, 1)`` all of
  weight 1 (no diagonal weight 2),
- a Sakoe-Chiba band ``|i - j| <= half_width``,
- the path from ``(0, 0)`` to ``(n-1, m-1)``; on the backtrack the predecessor
  with the smallest accumulated cost is taken, and **ties** go, in this order,
  to ``(i-1, j)``, ``(i, j-1)``, ``(i-1, j-1)`` (``ties="reference"``, the order
  of ``dtwalign``'s step pattern as ``objective-rating-metrics`` configures it),
  or to the diagonal first (``ties="diagonal"``).

The accumulated cost is computed one anti-diagonal at a time: the cells of one
anti-diagonal do not depend on each other, so the inner loop has no serial
dependency and compiles to vector code.  Only the step taken into each cell is
stored (one byte per band cell), not the cost matrix.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..errors import ParameterError

#: Tie orders of the backtrack: the order in which equal-cost predecessors win.
TIE_ORDERS = ("reference", "diagonal")

_INF = np.inf


@numba.njit(cache=True, nogil=True)
def _diagonal(xs, ys, a_, b_, g_, out, st, diagonal_first):
    """One anti-diagonal: ``out = min(a, b, g) + (xs - ys)^2`` and the step taken.

    Written as selects on contiguous slices (no branches, no index
    wrap-around) so that LLVM vectorises it.
    """
    for q in range(xs.size):
        diff = xs[q] - ys[q]
        a = a_[q]
        b = b_[q]
        g = g_[q]
        if diagonal_first:
            ag = a < g
            m1 = a if ag else g
            k1 = np.uint8(0) if ag else np.uint8(2)
            bm = b < m1
            out[q] = (b if bm else m1) + diff * diff
            st[q] = np.uint8(1) if bm else k1
        else:
            ba = b < a
            m1 = b if ba else a
            k1 = np.uint8(1) if ba else np.uint8(0)
            gm = g < m1
            out[q] = (g if gm else m1) + diff * diff
            st[q] = np.uint8(2) if gm else k1


@numba.njit(cache=True, nogil=True)
def _dtw_band_kernel(x, y, w, diagonal_first):
    """Accumulated cost in the band and the backtracked L1 sums.

    Returns ``(total_cost, sum_abs_diff, sum_abs_y, path_length)`` where the
    sums run over the cells of the warping path: ``sum |x[i] - y[j]|`` and
    ``sum |y[j]|``.
    """
    n = x.size
    m = y.size
    yr = y[::-1].copy()  # y[s - i] == yr[m - 1 - s + i]: ascending in i
    # three anti-diagonals indexed by row, shifted by one (slot i+1 holds row
    # i, slot 0 is row -1); slots outside a diagonal's cells are kept at +inf
    # so that the recurrence needs no bounds tests
    d0 = np.full(n + 1, _INF)  # diagonal s
    d1 = np.full(n + 1, _INF)  # diagonal s-1
    d2 = np.full(n + 1, _INF)  # diagonal s-2
    # step into each cell: 0 = from (i-1, j), 1 = from (i, j-1), 2 = from (i-1, j-1);
    # row s holds diagonal s, column i - ceil((s - w) / 2)
    n_diag = n + m - 1
    steps = np.empty((n_diag, w + 1), dtype=np.uint8)
    for s in range(n_diag):
        lo = max(0, s - m + 1, (s - w + 1) // 2)
        hi = min(n - 1, s, (s + w) // 2)
        base = (s - w + 1) // 2
        if lo > hi:
            d0[:] = _INF  # an empty diagonal (odd s in a band of half width 0)
        elif s == 0:
            diff = x[0] - y[0]
            d0[1] = diff * diff
            steps[0, -base] = 0
        else:
            off = m - 1 - s
            _diagonal(
                x[lo : hi + 1],
                yr[off + lo : off + hi + 1],
                d1[lo : hi + 1],
                d1[lo + 1 : hi + 2],
                d2[lo : hi + 1],
                d0[lo + 1 : hi + 2],
                steps[s, lo - base : hi - base + 1],
                diagonal_first,
            )
        if lo <= hi:
            # the cells just outside this diagonal must read as +inf later
            d0[lo] = _INF
            if hi + 2 <= n:
                d0[hi + 2] = _INF
        tmp = d2
        d2 = d1
        d1 = d0
        d0 = tmp
    total = d1[n]
    # backtrack from (n-1, m-1)
    i = n - 1
    j = m - 1
    sum_diff = abs(x[i] - y[j])
    sum_y = abs(y[j])
    length = 1
    while i > 0 or j > 0:
        s = i + j
        base = (s - w + 1) // 2
        k = steps[s, i - base]
        if k == 0:
            i -= 1
        elif k == 1:
            j -= 1
        else:
            i -= 1
            j -= 1
        sum_diff += abs(x[i] - y[j])
        sum_y += abs(y[j])
        length += 1
    return total, sum_diff, sum_y, length


def band_half_width(n: int, band: float = 0.1) -> int:
    """Half width of the Sakoe-Chiba band for curves of ``n`` samples.

    The band holds the cells with ``|i - j| < ceil(band * n)``, that is
    ``|i - j| <= ceil(band * n) - 1`` (the convention of
    ``objective-rating-metrics``, which passes ``ceil(0.1 n) - 1`` to
    ``dtwalign``'s ``|i - j| <= size`` window).
    """
    return max(0, int(math.ceil(band * n)) - 1)


def dtw_l1(x, y, *, half_width: int, ties: str = "reference") -> tuple[float, float, int]:
    """Warp ``x`` onto ``y`` and return the L1 sums over the warping path.

    Parameters
    ----------
    x, y : array_like
        The two curves (ISO/TS 18571: x = model, y = test), same length.
    half_width : int
        Sakoe-Chiba band half width [samples]: cells with ``|i - j| <= half_width``.
    ties : {"reference", "diagonal"}
        Which predecessor wins a tie on the backtrack (see the module text).

    Returns
    -------
    sum_abs_diff : float
        ``sum |x_w - y_w|`` over the warped pair.
    sum_abs_y : float
        ``sum |y_w|``.
    path_length : int
    """
    if ties not in TIE_ORDERS:
        raise ParameterError(
            f"unknown DTW tie order {ties!r}", field="parameter 'ties'", expected=" or ".join(TIE_ORDERS)
        )
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        raise ParameterError(
            "dynamic time warping of an empty curve", field="parameter 'x'", expected="at least one sample"
        )
    if x.size != y.size:
        raise ParameterError(
            f"curves of {x.size} and {y.size} samples", field="parameter 'y'", expected="curves of equal length"
        )
    w = max(0, int(half_width))
    _, sd, sy, length = _dtw_band_kernel(x, y, w, ties == "diagonal")
    return float(sd), float(sy), int(length)


def dtw_path(x, y, *, half_width: int, ties: str = "reference") -> np.ndarray:
    """The warping path as an ``(L, 2)`` array of ``(i, j)`` (slow; for tests
    and plots).  Plain Python over the full matrix, same tie order."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n, m = x.size, y.size
    D = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(max(0, i - half_width), min(m, i + half_width + 1)):
            c = (x[i] - y[j]) ** 2
            if i == 0 and j == 0:
                D[i, j] = c
                continue
            a = D[i - 1, j] if i > 0 else np.inf
            b = D[i, j - 1] if j > 0 else np.inf
            g = D[i - 1, j - 1] if i > 0 and j > 0 else np.inf
            D[i, j] = c + min(a, b, g)
    path = [(n - 1, m - 1)]
    i, j = n - 1, m - 1
    while i > 0 or j > 0:
        a = D[i - 1, j] if i > 0 else np.inf
        b = D[i, j - 1] if j > 0 else np.inf
        g = D[i - 1, j - 1] if i > 0 and j > 0 else np.inf
        order = [(g, 2), (a, 0), (b, 1)] if ties == "diagonal" else [(a, 0), (b, 1), (g, 2)]
        best = min(v for v, _ in order)
        k = next(k for v, k in order if v == best)
        if k == 0:
            i -= 1
        elif k == 1:
            j -= 1
        else:
            i, j = i - 1, j - 1
        path.append((i, j))
    return np.array(path[::-1])
