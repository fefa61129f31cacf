"""ISO/TS 18571: objective rating of a model curve against a test curve.

Four parts, each in [0, 1] (1 = perfect), combined into the overall rating R:

- corridor score Z on the unshifted curves,
- phase score E_P from the shift that maximises the Pearson correlation,
- magnitude score E_M from the L1 error after dynamic time warping of the
  shifted pair,
- slope score E_S from the L1 error of the smoothed derivatives of the
  shifted pair;

``R = 0.4 Z + 0.2 E_P + 0.2 E_M + 0.2 E_S``.  Definitions and constants are
those of docs/metrics_background.md sec. 3; the choices the standard
leaves open are listed in docs/metrics.md (DTW tie order, band convention,
ties of the phase search, degenerate curves).

Degenerate curves get defined values, never NaN:

- test identically 0: the corridors have zero width, so ``c_i = 1`` where
  the curves agree exactly and 0 elsewhere;
- a constant curve has no Pearson correlation at any shift: no shift is
  taken (n = 0, E_P = 1, as in objective-rating-metrics);
- ``sum |T_w| = 0`` (or ``sum |T'| = 0``): the error ratio is 0 when the
  model matches exactly, else infinite, so the score is 1 or 0.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ParameterError
from .dtw import TIE_ORDERS, band_half_width, dtw_l1
from .shift import pearson_by_shift, pick_best, shifted_pair

#: Grade limits usually quoted with ISO/TS 18571 (R strictly above the limit).
GRADES = (("excellent", 0.94), ("good", 0.80), ("fair", 0.58))


@dataclasses.dataclass(frozen=True)
class ISOParameters:
    """Constants of ISO/TS 18571 (defaults: the standard's).

    Attributes
    ----------
    a0, b0 : float
        Inner / outer corridor half width as a fraction of max |T|.
    k_z, k_p, k_m, k_s : float
        Exponents of the corridor, phase, magnitude and slope scores.
    eps_p : float
        Largest shift, as a fraction of the curve length N.
    eps_m, eps_s : float
        Magnitude and slope error at which the score reaches 0.
    w_z, w_p, w_m, w_s : float
        Weights of the overall rating (sum 1).
    dtw_band : float
        Sakoe-Chiba band as a fraction of the shifted curve length.
    dtw_ties : {"reference", "diagonal"}
        Tie order of the DTW backtrack (see :mod:`correlate.metrics.dtw`).
    """

    a0: float = 0.05
    b0: float = 0.5
    k_z: float = 2.0
    eps_p: float = 0.2
    k_p: float = 1.0
    eps_m: float = 0.5
    k_m: float = 1.0
    eps_s: float = 2.0
    k_s: float = 1.0
    w_z: float = 0.4
    w_p: float = 0.2
    w_m: float = 0.2
    w_s: float = 0.2
    dtw_band: float = 0.1
    dtw_ties: str = "reference"

    def __post_init__(self):
        for name in ("a0", "b0", "k_z", "eps_p", "k_p", "eps_m", "k_m", "eps_s", "k_s", "dtw_band"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(
                    f"ISO/TS 18571 constant {name} = {v!r}", field=f"parameter {name!r}", expected="a positive number"
                )
        if not self.a0 < self.b0:
            raise ParameterError(
                f"inner corridor a0 = {self.a0} is not inside the outer b0 = {self.b0}",
                field="parameter 'a0'",
                expected="a0 < b0",
            )
        if self.eps_p >= 1:
            raise ParameterError(f"eps_p = {self.eps_p}", field="parameter 'eps_p'", expected="a fraction below 1")
        weights = (self.w_z, self.w_p, self.w_m, self.w_s)
        if any(w < 0 for w in weights) or abs(sum(weights) - 1.0) > 1e-9:
            raise ParameterError(
                f"weights {weights} of the overall rating",
                field="parameter 'w_z'",
                expected="non-negative weights that sum to 1",
            )
        if self.dtw_ties not in TIE_ORDERS:
            raise ParameterError(
                f"DTW tie order {self.dtw_ties!r}", field="parameter 'dtw_ties'", expected=" or ".join(TIE_ORDERS)
            )


DEFAULT = ISOParameters()


@dataclasses.dataclass(frozen=True)
class ISOResult:
    """Scores of ISO/TS 18571 for one pair of curves.

    Attributes
    ----------
    corridor, phase, magnitude, slope, rating : float
        Z, E_P, E_M, E_S and R, each in [0, 1].
    shift : int
        Signed shift of the model [samples]; positive when the model is late.
    rho : float
        Pearson correlation at that shift (-1 when none is defined).
    e_mag, e_slope : float
        Magnitude and slope errors (may be inf for a zero test curve).
    """

    corridor: float
    phase: float
    magnitude: float
    slope: float
    rating: float
    shift: int
    rho: float
    e_mag: float
    e_slope: float

    @property
    def grade(self) -> str:
        return grade(self.rating)


def grade(rating: float) -> str:
    """ "excellent" (R > 0.94), "good" (> 0.80), "fair" (> 0.58) or "poor"."""
    for name, limit in GRADES:
        if rating > limit:
            return name
    return "poor"


def corridor_points(test, model, p: ISOParameters = DEFAULT, *, norm: float | None = None) -> np.ndarray:
    """Corridor rating of every sample, c_i in [0, 1].

    Parameters
    ----------
    test, model : numpy.ndarray
    norm : float, optional
        The corridor scale [unit of the curves]; default ``max |test|``.  The
        per-phase scores pass the scale of the whole window here.
    """
    test = np.asarray(test, dtype=np.float64)
    model = np.asarray(model, dtype=np.float64)
    tn = float(np.abs(test).max()) if norm is None else float(norm)
    d = np.abs(test - model)
    if tn <= 0.0:
        return (d == 0.0).astype(np.float64)
    d_in, d_out = p.a0 * tn, p.b0 * tn
    c = np.clip((d_out - d) / (d_out - d_in), 0.0, 1.0) ** p.k_z
    c[d < d_in] = 1.0
    c[d > d_out] = 0.0
    return c


def corridor(test, model, p: ISOParameters = DEFAULT, *, norm: float | None = None) -> float:
    """Corridor score Z = mean(c_i) of the unshifted curves."""
    return float(corridor_points(test, model, p, norm=norm).mean())


def phase_shift(test, model, p: ISOParameters = DEFAULT) -> tuple[int, float]:
    """The signed shift [samples] with the highest Pearson correlation, |n| <=
    floor(eps_p N), and that correlation (-1 when none is defined)."""
    n = np.asarray(test).size
    max_shift = int(math.floor(p.eps_p * n))
    shifts, rho = pearson_by_shift(test, model, max_shift)
    best = pick_best(rho)
    r = float(rho[best]) if np.isfinite(rho[best]) else -1.0
    return int(shifts[best]), r


def phase_score(shift: int, n: int, p: ISOParameters = DEFAULT) -> float:
    """E_P = ((eps_p N - |n|) / (eps_p N))^k_P, 1 at n = 0, 0 from eps_p N on."""
    limit = p.eps_p * n
    k = abs(int(shift))
    if k == 0:
        return 1.0
    if k >= limit:
        return 0.0
    return float(((limit - k) / limit) ** p.k_p)


def magnitude_error(test_s, model_s, p: ISOParameters = DEFAULT) -> float:
    """E_mag = sum |C_w - T_w| / sum |T_w| after DTW of the shifted pair."""
    w = band_half_width(np.asarray(test_s).size, p.dtw_band)
    sd, sy, _ = dtw_l1(model_s, test_s, half_width=w, ties=p.dtw_ties)
    if sy == 0.0:
        return 0.0 if sd == 0.0 else math.inf
    return sd / sy


def magnitude_score(e_mag: float, p: ISOParameters = DEFAULT) -> float:
    if e_mag == 0.0:
        return 1.0
    if e_mag > p.eps_m:
        return 0.0
    return float(((p.eps_m - e_mag) / p.eps_m) ** p.k_m)


def smoothed_derivative(y, dt: float = 1.0) -> np.ndarray:
    """Central differences (one-sided at the ends), then a 9-point moving
    average; the k-th sample from either end (k < 4) averages the 2k+1
    samples that fit (1, 3, 5, 7 points), as objective-rating-metrics does."""
    d = np.gradient(np.asarray(y, dtype=np.float64), dt)
    n = d.size
    out = np.empty(n)
    c = np.concatenate(([0.0], np.cumsum(d)))
    if n >= 9:
        out[4 : n - 4] = (c[9:] - c[:-9]) / 9.0
    for k in range(min(4, (n + 1) // 2)):
        w = 2 * k + 1
        out[k] = c[w] / w
        out[n - 1 - k] = (c[n] - c[n - w]) / w
    if n < 9:  # short curve: centred average over what fits
        for i in range(4, n - 4):
            out[i] = d[i - 4 : i + 5].mean()
    return out


def slope_error(test_s, model_s, dt: float = 1.0) -> float:
    """E_sl = sum |C' - T'| / sum |T'| of the smoothed derivatives."""
    dtst = smoothed_derivative(test_s, dt)
    dmod = smoothed_derivative(model_s, dt)
    den = float(np.abs(dtst).sum())
    num = float(np.abs(dmod - dtst).sum())
    if den == 0.0:
        return 0.0 if num == 0.0 else math.inf
    return num / den


def slope_score(e_slope: float, p: ISOParameters = DEFAULT) -> float:
    if e_slope <= 0.0:
        return 1.0
    if e_slope >= p.eps_s:
        return 0.0
    return float(((p.eps_s - e_slope) / p.eps_s) ** p.k_s)


def iso18571(test, model, dt: float = 1.0, p: ISOParameters = DEFAULT, *, norm: float | None = None) -> ISOResult:
    """All parts of ISO/TS 18571 for two curves on one uniform time base.

    Parameters
    ----------
    test, model : array_like
        Equal-length curves (checked, finite: see :func:`correlate.metrics.timebase.align`).
    dt : float
        Sample interval [s] (cancels in the slope ratio; kept for the units).
    p : ISOParameters
    norm : float, optional
        Corridor scale (default max |test|).
    """
    test = np.ascontiguousarray(test, dtype=np.float64)
    model = np.ascontiguousarray(model, dtype=np.float64)
    n = test.size
    z = corridor(test, model, p, norm=norm)
    shift, rho = phase_shift(test, model, p)
    e_p = phase_score(shift, n, p)
    ts, ms = shifted_pair(test, model, shift)
    e_mag = magnitude_error(ts, ms, p)
    e_m = magnitude_score(e_mag, p)
    e_sl = slope_error(ts, ms, dt)
    e_s = slope_score(e_sl, p)
    r = p.w_z * z + p.w_p * e_p + p.w_m * e_m + p.w_s * e_s
    return ISOResult(
        corridor=z,
        phase=e_p,
        magnitude=e_m,
        slope=e_s,
        rating=float(r),
        shift=shift,
        rho=rho,
        e_mag=e_mag,
        e_slope=e_sl,
    )
