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
dependency and compiles to vector code.  Nothing is stored per cell: storing
the step taken into each of the 2 n w band cells (one byte each, packed from
the vector compares) cost as much as the recurrence itself.  Instead every
:data:`SEGMENT`-th pair of anti-diagonals is kept (a checkpoint), and the
backtrack recomputes, segment by segment, only the cells it can reach: from a
path cell on anti-diagonal ``s`` at row ``i`` the path stays on rows
``>= i - (s - t)`` of anti-diagonal ``t``, a region the recurrence closes over
(row ``r`` needs rows ``r - 1`` and ``r`` only), so the recomputed costs are
bit for bit those of the forward pass and the backtrack takes the same steps.
That is about ``SEGMENT / 2`` cells per anti-diagonal instead of ``2 w``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..errors import ParameterError

#: Tie orders of the backtrack: the order in which equal-cost predecessors win.
TIE_ORDERS = ("reference", "diagonal")

_INF = np.inf


#: Anti-diagonals per checkpoint segment of the backtrack (see the module text).
SEGMENT = 32


@numba.njit(cache=True, nogil=True)
def _diagonal(xs, ys, a_, b_, g_, out, diagonal_first):
    """One anti-diagonal: ``out = min(a, b, g) + (xs - ys)^2``, the minimum taken in the tie order.

    Selects on contiguous slices (no branches, no index wrap-around): LLVM
    vectorises it.
    """
    for q in range(xs.size):
        diff = xs[q] - ys[q]
        a = a_[q]
        b = b_[q]
        g = g_[q]
        if diagonal_first:
            m1 = a if a < g else g
            out[q] = (b if b < m1 else m1) + diff * diff
        else:
            m1 = b if b < a else a
            out[q] = (g if g < m1 else m1) + diff * diff


@numba.njit(cache=True, nogil=True, inline="always")
def _band(s, n, m, w):
    """First and last row of anti-diagonal ``s`` in the band (first > last: empty)."""
    return max(0, s - m + 1, (s - w + 1) // 2), min(n - 1, s, (s + w) // 2)


@numba.njit(cache=True, nogil=True)
def _forward(x, y, w, diagonal_first, seg):
    """Accumulated cost in the band; returns ``(total, checkpoints)``.

    ``checkpoints[c, k, r - lo]`` is the cost on anti-diagonal ``c seg - 2 + k``
    at row ``r`` (``lo``: the diagonal's first row), for ``c >= 1``.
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
    n_diag = n + m - 1
    ck = np.empty(((n_diag - 1) // seg + 1, 2, w + 1))
    for s in range(n_diag):
        if s > 0 and s % seg == 0:
            for k in range(2):
                lo, hi = _band(s - 2 + k, n, m, w)
                if lo <= hi:
                    ck[s // seg, k, : hi - lo + 1] = (d2 if k == 0 else d1)[lo + 1 : hi + 2]
        lo, hi = _band(s, n, m, w)
        if lo > hi:
            d0[:] = _INF  # an empty diagonal (odd s in a band of half width 0)
        elif s == 0:
            diff = x[0] - y[0]
            d0[1] = diff * diff
        else:
            off = m - 1 - s
            _diagonal(
                x[lo : hi + 1],
                yr[off + lo : off + hi + 1],
                d1[lo : hi + 1],
                d1[lo + 1 : hi + 2],
                d2[lo : hi + 1],
                d0[lo + 1 : hi + 2],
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
    return d1[n], ck


@numba.njit(cache=True, nogil=True)
def _segment(x, y, w, ck, seg, s0, s, i, diagonal_first, loc):
    """Recompute the costs the backtrack from row ``i`` of anti-diagonal ``s`` can read down to ``s0 - 2``.

    Rows ``>= i - (s - t)`` of each anti-diagonal ``t`` (from the checkpoint at
    ``s0``, or from the start), into ``loc[t - s0 + 2, r - base]``; every other
    entry is +inf.  Returns ``base``.
    """
    n = x.size
    m = y.size
    base = i - (s - s0) - 3  # row of column 0 (one below the lowest row read)
    loc[: s - s0 + 3, : i - base + 1] = _INF
    if s0 > 0:
        for k in range(2):
            t = s0 - 2 + k
            lo, hi = _band(t, n, m, w)
            for r in range(max(lo, i - (s - t)), min(hi, i) + 1):
                loc[k, r - base] = ck[s0 // seg, k, r - lo]
    for t in range(s0, s + 1):
        d = t - s0 + 2
        lo, hi = _band(t, n, m, w)
        for r in range(max(lo, i - (s - t)), min(hi, i) + 1):
            q = r - base
            diff = x[r] - y[t - r]
            if t == 0:
                loc[d, q] = diff * diff
                continue
            a = loc[d - 1, q - 1]
            b = loc[d - 1, q]
            g = loc[d - 2, q - 1]
            if diagonal_first:
                m1 = a if a < g else g
                loc[d, q] = (b if b < m1 else m1) + diff * diff
            else:
                m1 = b if b < a else a
                loc[d, q] = (g if g < m1 else m1) + diff * diff
    return base


@numba.njit(cache=True, nogil=True, inline="always")
def _step(a, b, g, diagonal_first):
    """The predecessor taken: 0 = (i-1, j), 1 = (i, j-1), 2 = (i-1, j-1), ties in the tie order."""
    if diagonal_first:
        k = 0 if a < g else 2
        return 1 if b < (a if a < g else g) else k
    k = 1 if b < a else 0
    return 2 if g < (b if b < a else a) else k


@numba.njit(cache=True, nogil=True)
def _dtw_band_kernel(x, y, w, diagonal_first, seg):
    """Accumulated cost in the band and the backtracked L1 sums.

    Returns ``(total_cost, sum_abs_diff, sum_abs_y, path_length)`` where the
    sums run over the cells of the warping path: ``sum |x[i] - y[j]|`` and
    ``sum |y[j]|``.
    """
    total, ck = _forward(x, y, w, diagonal_first, seg)
    loc = np.empty((seg + 2, seg + 4))
    i = x.size - 1
    j = y.size - 1
    sum_diff = abs(x[i] - y[j])
    sum_y = abs(y[j])
    length = 1
    while i > 0 or j > 0:
        s0 = ((i + j) // seg) * seg
        base = _segment(x, y, w, ck, seg, s0, i + j, i, diagonal_first, loc)
        while (i > 0 or j > 0) and i + j >= s0:
            d = i + j - s0 + 2
            q = i - base
            k = _step(loc[d - 1, q - 1], loc[d - 1, q], loc[d - 2, q - 1], diagonal_first)
            if k != 1:
                i -= 1
            if k != 0:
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
    _, sd, sy, length = _dtw_band_kernel(x, y, w, ties == "diagonal", SEGMENT)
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
