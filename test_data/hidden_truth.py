"""The "real physics" of the hidden-effect campaigns: truth forms that differ from the library.

These effects exist only to make synthetic "measured" data for
``test_data/generate_hidden_effect.py``.  They follow the simulator's effect
protocol (:class:`correlate.sim.Effect` with numba hooks, see
:mod:`correlate.sim.model`) but are deliberately *not* the forms of the
workbench's effect library, because real physics never matches a library
term exactly.  The workbench never imports this module.

===========================  ==================================================  ===================================
truth effect                 truth form                                          library form it should be found as
===========================  ==================================================  ===================================
``truth_natural_convection``  ``dU/dt -= C A_wall |T - T_w|^(1/3) (T - T_w)``     ``heat_loss``: ``h A_wall (T - T_w)``
                             (natural-convection-like ``h = C |dT|^(1/3)``)       with constant ``h``
``truth_laminar_leak``       ``dm/dt -= kappa A_wall rho (p - p_amb)``            ``porosity_leak``: ``f A_wall
                             (Darcy / laminar, linear in the pressure drop)       sqrt(2 rho (p - p_amb))``
``truth_stiffening_fabric``  ``V = V_geom + k C_m dp / (1 + |dp| / p_s)``        ``fabric_elasticity``: ``V = V_geom
                             (stiffening membrane: compliance falls with load)   + k C_m dp`` (linear)
===========================  ==================================================  ===================================
"""

from __future__ import annotations

import math

from numba import njit

from correlate.sim import Effect, Parameter
from correlate.sim.kernel import NB_STATE, NC_STATE


@njit(cache=True)
def natural_convection_gas(t, y, dy, K, S, P, po, so):
    C = P[po]
    Tw = K.amb[1]
    for c in range(S.T.shape[0]):
        dT = S.T[c] - Tw
        S.edot[c] -= C * K.ch_wall_area[c] * abs(dT) ** (1.0 / 3.0) * dT


class NaturalConvectionHeatLoss(Effect):
    """Heat loss with a natural-convection-like coefficient ``h = C |T - T_w|^(1/3)``.

    ``dU/dt -= C A_wall |T - T_w|^(1/3) (T - T_w)``, ``T_w`` the ambient
    temperature.  ``C`` [W/m^2/K^(4/3)].
    """

    name = "truth_natural_convection"
    source = "truth form for the hidden_heat_loss campaign (Nu ~ Ra^(1/3) scaling)"
    equation = "dU/dt -= C A_wall |T - T_w|^(1/3) (T - T_w)"
    parameters = (Parameter("C", "W/m^2/K^(4/3)", 0.0, (0.0, 1e4), 0.0, "linear", "convection constant"),)
    gas = natural_convection_gas


@njit(cache=True)
def laminar_leak_gas(t, y, dy, K, S, P, po, so):
    kappa = P[po]
    pa = K.amb[0]
    cp = K.gas[0]
    for c in range(S.p.shape[0]):
        dp = S.p[c] - pa
        if dp >= 0.0:
            rho = S.rho[c]
            h = cp * S.T[c]
        else:
            rho = K.amb[2]
            h = cp * K.amb[1]
        md = kappa * K.ch_wall_area[c] * rho * dp
        S.mdot[c] -= md
        S.edot[c] -= h * md


class LaminarLeak(Effect):
    """Darcy (laminar) leak through the fabric: ``mdot = kappa A_wall rho (p - p_amb)``.

    ``kappa`` [m/s/Pa] is the fabric permeability over the gas viscosity and the
    fabric thickness; the leaking gas carries its enthalpy.
    """

    name = "truth_laminar_leak"
    source = "truth form for the hidden_leak campaign (Darcy flow through a woven fabric)"
    equation = "dm/dt -= kappa A_wall rho (p - p_amb); dU/dt -= cp T mdot"
    parameters = (Parameter("kappa", "m/s/Pa", 0.0, (0.0, 1.0), 0.0, "linear", "permeability / (mu t)"),)
    gas = laminar_leak_gas


@njit(cache=True)
def stiffening_geometry(t, y, dy, K, S, P, po, so):
    k = P[po]
    ps = P[po + 1]
    nb = K.b_mass.shape[0]
    g = K.gas[3]
    for c in range(S.C.shape[0]):
        C0 = k * K.ch_compliance[c]
        if C0 == 0.0:
            continue
        U = y[NB_STATE * nb + NC_STATE * c + 1]
        p0 = K.ch_pref[c]
        Vg = S.Vg[c]
        # secant compliance C(p) = C0 / (1 + |p - p0| / ps), consistent with the
        # pressure the kernel will solve for: fixed-point iteration on p
        p = (g - 1.0) * U / Vg
        Cs = C0
        for _ in range(30):
            Cs = C0 / (1.0 + abs(p - p0) / ps)
            b = Vg - Cs * p0
            pn = 2.0 * (g - 1.0) * U / (b + math.sqrt(b * b + 4.0 * Cs * (g - 1.0) * U))
            if abs(pn - p) < 1e-9 * p:
                p = pn
                break
            p = 0.5 * (p + pn)
        S.C[c] += C0 / (1.0 + abs(p - p0) / ps)


class StiffeningFabric(Effect):
    """Membrane compliance that falls with load: ``V = V_geom + k C_m dp / (1 + |dp| / p_s)``.

    ``C_m`` is the configuration's thin-membrane compliance (as in the library's
    fabric_elasticity); the woven fabric's yarns straighten and stiffen, so the
    volume growth saturates at ``k C_m p_s``.
    """

    name = "truth_stiffening_fabric"
    source = "truth form for the hidden_fabric_elasticity campaign (yarn crimp interchange)"
    equation = "V = V_geom + k C_m dp / (1 + |dp| / p_s)"
    parameters = (
        Parameter("k", "-", 0.0, (0.0, 50.0), 0.0, "linear", "compliance multiplier at dp = 0"),
        Parameter("p_s", "Pa", 1e4, (1.0, 1e7), None, "log", "stiffening pressure"),
    )
    geometry = stiffening_geometry


TRUTH_EFFECTS = {c.name: c for c in (NaturalConvectionHeatLoss, LaminarLeak, StiffeningFabric)}
