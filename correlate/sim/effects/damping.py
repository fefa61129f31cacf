"""Structural damping of the tendons and the skin in contact."""

from __future__ import annotations

import math

from numba import njit

from ..kernel import _moment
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
    # every field read once (a field read inside the loop is reloaded after each store); the force
    # applied as apply_contact_force does, inline
    cs_A = S.cs_A
    cs_hdot = S.cs_hdot
    cs_n = S.cs_n
    cs_pt = S.cs_pt
    F = S.F
    Tq = S.Tq
    xb = S.xb
    sf_F = S.sf_F
    cs_lobe = K.cs_lobe
    cs_surf = K.cs_surf
    lb_body = K.lb_body
    sf_body = K.sf_body
    for k in range(cs_lobe.shape[0]):
        if cs_A[k] == 0.0:
            continue
        Fn = c_skin * cs_A[k] * cs_hdot[k]
        fx = Fn * cs_n[k, 0]
        fy = Fn * cs_n[k, 1]
        fz = Fn * cs_n[k, 2]
        s = cs_surf[k]
        for b, sign in ((lb_body[cs_lobe[k]], 1.0), (sf_body[s], -1.0)):
            gx = sign * fx
            gy = sign * fy
            gz = sign * fz
            F[b, 0] += gx
            F[b, 1] += gy
            F[b, 2] += gz
            mx, my, mz = _moment(cs_pt[k, 0] - xb[b, 0], cs_pt[k, 1] - xb[b, 1], cs_pt[k, 2] - xb[b, 2], gx, gy, gz)
            Tq[b, 0] += mx
            Tq[b, 1] += my
            Tq[b, 2] += mz
        sf_F[s, 0] -= fx
        sf_F[s, 1] -= fy
        sf_F[s, 2] -= fz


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
