"""Leakage through the fabric (porosity) and seams."""

from __future__ import annotations

import math

from numba import njit

from ..model import Effect, Parameter, register_effect

DP_SMOOTH = 1.0  # [Pa] regularises sqrt(dp) at dp = 0


@njit(cache=True, error_model="numpy")
def porosity_gas(t, y, dy, K, S, P, po, so):
    frac = P[po]
    pa = K.amb[0]
    cp = K.gas[0]
    for c in range(S.p.shape[0]):
        Ap = frac * K.ch_wall_area[c]
        dp = S.p[c] - pa
        if dp >= 0.0:
            rho = S.rho[c]
            h = cp * S.T[c]
        else:
            rho = K.amb[2]
            h = cp * K.amb[1]
        # Bernoulli flow A sqrt(2 rho |dp|), smoothed below DP_SMOOTH
        md = Ap * math.sqrt(2.0 * rho) * dp / (dp * dp + DP_SMOOTH * DP_SMOOTH) ** 0.25
        S.mdot[c] -= md
        S.edot[c] -= h * md


class PorosityLeak(Effect):
    """Gas leaking through the porous fabric to the ambient.

    ``mdot = A_p sqrt(2 rho (p - p_amb))`` with the porous area
    ``A_p = f A_wall``; the leaking gas carries its enthalpy ``cp T``.  Removes
    mass: the pressure decays toward ambient with no plateau.
    """

    name = "porosity_leak"
    source = "fabric porosity, Bernoulli form (docs/physics.md sec. 2, 3)"
    equation = "dm/dt -= f A_wall sqrt(2 rho (p - p_amb)); dU/dt -= cp T mdot"
    parameters = (
        Parameter("area_fraction", "-", 1e-5, (0.0, 1e-2), 0.0, "log", "effective porous area per wall area"),
    )
    gas = porosity_gas


register_effect(PorosityLeak, builtin=True)
