"""CORA (CORrelation and Analysis), corridor and cross-correlation parts with
the defaults of CORAplus 4 (metrics.md sec. 4).

    Z   corridor score, as ISO/TS 18571 (a0 = 0.05, b0 = 0.5, K = 2), weight G_1
    E_V = (0.5 (K(d*) + 1))^K_V    progression; K the normalised (uncentred)
                                   cross-correlation at the best shift d*
    E_G = (min(Ix, Iy) / max(Ix, Iy))^K_G   size; energies of the overlapping parts
    E_P = 1 if |d*| <= D_MIN T; 0 if |d*| >= D_MAX T; ((D_MAX T - |d*|) / ((D_MAX - D_MIN) T))^K_P
    CORA = G_1 Z + G_2 (G_V E_V + G_G E_G + G_P E_P)

T is the evaluation interval, (N - 1) dt.  The shift search runs over
``|d| <= floor((1 - overlap_min) N)`` samples, so the curves always overlap by
at least ``overlap_min``.  Ties of K favour the smaller shift, then the late
model (as in the ISO phase search).  The manual's formulas have not been
checked against a CORA reference run (metrics.md says so too).

Degenerate curves: where either overlapping part has zero energy K is
undefined and that shift is never picked.  When no shift has a K: both
curves zero gives K = 1 and E_G = 1 (a perfect match); one curve zero gives
K = 0 and E_G = 0.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ParameterError
from .iso18571 import ISOParameters, corridor
from .shift import normalised_xcorr_by_shift, pick_best


@dataclasses.dataclass(frozen=True)
class CORAParameters:
    """CORAplus 4 defaults."""

    a0: float = 0.05
    b0: float = 0.5
    k_z: float = 2.0
    d_min: float = 0.01
    d_max: float = 0.12
    overlap_min: float = 0.80
    k_v: float = 10.0
    k_g: float = 1.0
    k_p: float = 1.0
    g_1: float = 0.5
    g_2: float = 0.5
    g_v: float = 0.5
    g_g: float = 0.25
    g_p: float = 0.25

    def __post_init__(self):
        for name in ("a0", "b0", "k_z", "d_max", "k_v", "k_g", "k_p"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(
                    f"CORA constant {name} = {v!r}", field=f"parameter {name!r}", expected="a positive number"
                )
        if not 0 <= self.d_min < self.d_max:
            raise ParameterError(
                f"shift limits d_min = {self.d_min}, d_max = {self.d_max}",
                field="parameter 'd_min'",
                expected="0 <= d_min < d_max",
            )
        if not 0 < self.overlap_min <= 1:
            raise ParameterError(
                f"overlap_min = {self.overlap_min}", field="parameter 'overlap_min'", expected="a fraction in (0, 1]"
            )
        for group in ((self.g_1, self.g_2), (self.g_v, self.g_g, self.g_p)):
            if any(w < 0 for w in group) or abs(sum(group) - 1.0) > 1e-9:
                raise ParameterError(
                    f"CORA weights {group}",
                    field="parameter 'g_1'",
                    expected="non-negative weights summing to 1 in each group",
                )


DEFAULT = CORAParameters()


@dataclasses.dataclass(frozen=True)
class CORAResult:
    """CORA scores (1 = perfect) and the shift found."""

    corridor: float
    progression: float
    size: float
    phase: float
    rating: float
    shift: int  # signed [samples], positive when the model is late
    xcorr: float  # K(d*)


def cora(test, model, p: CORAParameters = DEFAULT, *, norm: float | None = None) -> CORAResult:
    """CORA rating of two equal-length curves on one uniform time base."""
    test = np.asarray(test, dtype=np.float64)
    model = np.asarray(model, dtype=np.float64)
    n = test.size
    z = corridor(test, model, ISOParameters(a0=p.a0, b0=p.b0, k_z=p.k_z), norm=norm)
    max_shift = int(math.floor((1.0 - p.overlap_min) * n + 1e-9))
    shifts, k, sums = normalised_xcorr_by_shift(test, model, max_shift)
    best = pick_best(k)
    shift = int(shifts[best])
    if np.isfinite(k[best]):
        kd = float(k[best])
        ix, iy = float(sums.saa[best]), float(sums.sbb[best])
        e_g = (min(ix, iy) / max(ix, iy)) ** p.k_g
    else:
        both_zero = not np.any(test) and not np.any(model)
        kd = 1.0 if both_zero else 0.0
        e_g = 1.0 if both_zero else 0.0
    e_v = (0.5 * (kd + 1.0)) ** p.k_v
    interval = float(n - 1)
    lo, hi = p.d_min * interval, p.d_max * interval
    d = abs(shift)
    if d <= lo:
        e_p = 1.0
    elif d >= hi:
        e_p = 0.0
    else:
        e_p = ((hi - d) / (hi - lo)) ** p.k_p
    rating = p.g_1 * z + p.g_2 * (p.g_v * e_v + p.g_g * e_g + p.g_p * e_p)
    return CORAResult(
        corridor=z,
        progression=float(e_v),
        size=float(e_g),
        phase=float(e_p),
        rating=float(rating),
        shift=shift,
        xcorr=kd,
    )
