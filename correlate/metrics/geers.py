"""Magnitude and phase error measures: Sprague & Geers, Geers 1984, Russell.

With ``m`` the measured and ``c`` the computed curve on one uniform time base
(metrics.md sec. 5; the time integrals are sample means, the rectangle rule,
which is exact for whole periods of a sampled sine):

    psi_mm = mean(m^2), psi_cc = mean(c^2), psi_mc = mean(m c)
    Sprague-Geers: M = sqrt(psi_cc / psi_mm) - 1
                   P = acos(psi_mc / sqrt(psi_mm psi_cc)) / pi
                   C = sqrt(M^2 + P^2)
    Geers 1984:    same M; P = 1 - psi_mc / sqrt(psi_mm psi_cc)
    Russell:       mr = (psi_cc - psi_mm) / sqrt(psi_mm psi_cc)
                   RM = sign(mr) log10(1 + |mr|); RP = P (Sprague-Geers)
                   RC = sqrt(pi/4 (RM^2 + RP^2))

0 is a perfect match.  These are not shift-invariant: a curve riding on a
large offset (absolute pressure) scores much better than its transient
deserves; score the transient (subtract the initial value) when that matters.

A curve that is identically zero over the window has no phase, and the
magnitude ratios divide by zero.  Both zero: every measure is 0 (a perfect
match).  Exactly one zero: :class:`~correlate.errors.ComparisonError` (the
measures are infinite or undefined; no number is invented).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ComparisonError


@dataclasses.dataclass(frozen=True)
class MagnitudePhase:
    """Magnitude, phase and comprehensive error (0 = perfect)."""

    magnitude: float
    phase: float
    comprehensive: float


def _psi(m, c) -> tuple[float, float, float]:
    m = np.asarray(m, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    return float(np.mean(m * m)), float(np.mean(c * c)), float(np.mean(m * c))


def _degenerate(psi_mm: float, psi_cc: float, measure: str, name: str) -> bool:
    """True when both curves are zero; raises when exactly one is."""
    if psi_mm > 0.0 and psi_cc > 0.0:
        return False
    if psi_mm == 0.0 and psi_cc == 0.0:
        return True
    side = "test" if psi_mm == 0.0 else "model"
    raise ComparisonError(
        f"the {side} curve is identically zero over the window: the {measure} magnitude and phase "
        "are infinite or undefined",
        field=f"channel {name!r}",
        expected="curves that are not identically zero (choose another window or drop this measure)",
    )


def _cos(psi_mm, psi_cc, psi_mc) -> float:
    return min(1.0, max(-1.0, psi_mc / math.sqrt(psi_mm * psi_cc)))


def sprague_geers(m, c, *, name: str = "signal") -> MagnitudePhase:
    """Sprague & Geers magnitude M, phase P and comprehensive C."""
    mm, cc, mc = _psi(m, c)
    if _degenerate(mm, cc, "Sprague-Geers", name):
        return MagnitudePhase(0.0, 0.0, 0.0)
    mag = math.sqrt(cc / mm) - 1.0
    ph = math.acos(_cos(mm, cc, mc)) / math.pi
    return MagnitudePhase(mag, ph, math.hypot(mag, ph))


def geers_1984(m, c, *, name: str = "signal") -> MagnitudePhase:
    """Geers (1984): the Sprague-Geers magnitude, phase ``1 - cos``."""
    mm, cc, mc = _psi(m, c)
    if _degenerate(mm, cc, "Geers", name):
        return MagnitudePhase(0.0, 0.0, 0.0)
    mag = math.sqrt(cc / mm) - 1.0
    ph = 1.0 - _cos(mm, cc, mc)
    return MagnitudePhase(mag, ph, math.hypot(mag, ph))


def russell(m, c, *, name: str = "signal") -> MagnitudePhase:
    """Russell magnitude RM, phase RP and comprehensive RC."""
    mm, cc, mc = _psi(m, c)
    if _degenerate(mm, cc, "Russell", name):
        return MagnitudePhase(0.0, 0.0, 0.0)
    mr = (cc - mm) / math.sqrt(mm * cc)
    mag = math.copysign(math.log10(1.0 + abs(mr)), mr)
    ph = math.acos(_cos(mm, cc, mc)) / math.pi
    return MagnitudePhase(mag, ph, math.sqrt(math.pi / 4.0 * (mag * mag + ph * ph)))
