"""Structural damping of the tendons and the skin in contact."""

from __future__ import annotations

import math

from numba import njit

from ..kernel import apply_contact_force
from ..model import Effect, Parameter, register_effect


@njit(cache=True, error_model="numpy")
def damping_geometry(t, y, dy, K, S, P, po, so):
    zeta = P[po]
    for k in range(S.td_c.shape[0]):
        S.td_c[k] += zeta * 2.0 * math.sqrt(K.td_k[k] * S.td_kf[k] * K.td_meff[k])


@njit(cache=True, error_model="numpy")
def damping_forces(t, y, dy, K, S, P, po, so):
    c_skin = P[po + 1]
    if c_skin == 0.0:
        return  # the default: the tendon part is all in damping_geometry
    for k in range(K.cs_lobe.shape[0]):
        if S.cs_A[k] == 0.0:
            continue
        apply_contact_force(K, S, k, c_skin * S.cs_A[k] * S.cs_hdot[k])


class StructuralDamping(Effect):
    """Viscous damping of tendons and of the skin in contact.

    Tendons: ``c = 2 zeta sqrt(k m_eff)`` added to the tendon damping
    (tension-only, ``T = max(0, T_el + c dl/dt)``), ``m_eff`` the lighter body
    the tendon joins.  Skin in contact: ``F_n += c_skin A dh/dt``.  Removes
    energy, reduces ringing.
    """

    name = "structural_damping"
    source = "the JPL paper sec. 5 (assumed internal damping); docs/physics.md sec. 3"
    equation = "T += 2 zeta sqrt(k m_eff) dl/dt;  F_n += c_skin A dh/dt"
    parameters = (
        Parameter("zeta", "-", 0.05, (0.0, 2.0), 0.0, "linear", "tendon damping ratio"),
        Parameter("c_skin", "Pa s/m", 0.0, (0.0, 1e6), 0.0, "linear", "skin damping per contact area"),
    )
    geometry = damping_geometry
    forces = damping_forces


register_effect(StructuralDamping, builtin=True)
