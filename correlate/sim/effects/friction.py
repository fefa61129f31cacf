"""Friction between lobes and surfaces (ground, plates, inclines)."""

from __future__ import annotations

import math

from numba import njit

from ..kernel import apply_force
from ..model import Effect, Parameter, register_effect


@njit(cache=True, error_model="numpy")
def friction_forces(t, y, dy, K, S, P, po, so):
    scale = P[po]
    v_eps = P[po + 1]
    for k in range(K.cs_lobe.shape[0]):
        if S.cs_A[k] == 0.0:
            continue
        s = K.cs_surf[k]
        mu = scale * K.sf_mu[s]
        if mu == 0.0:
            continue
        Fn = S.cs_Fn[k]
        if Fn <= 0.0:
            continue
        vx = S.cs_vt[k, 0]
        vy = S.cs_vt[k, 1]
        vz = S.cs_vt[k, 2]
        vm = math.sqrt(vx * vx + vy * vy + vz * vz + v_eps * v_eps)
        f = -mu * Fn / vm
        l = K.cs_lobe[k]
        apply_force(S, K.lb_body[l], f * vx, f * vy, f * vz, S.cs_pt[k, 0], S.cs_pt[k, 1], S.cs_pt[k, 2])
        apply_force(S, K.sf_body[s], -f * vx, -f * vy, -f * vz, S.cs_pt[k, 0], S.cs_pt[k, 1], S.cs_pt[k, 2])
        S.sf_F[s, 0] -= f * vx
        S.sf_F[s, 1] -= f * vy
        S.sf_F[s, 2] -= f * vz


class GroundFriction(Effect):
    """Coulomb friction at lobe contacts, regularised at small slip speed.

    ``F_t = - s mu R_n v_t / sqrt(|v_t|^2 + v_eps^2)`` with ``mu`` the
    ``friction`` of each surface in the configuration and ``R_n = p_gauge A``
    (the JPL paper: ``R_t = R_n x friction coeff``).  Splits energy into sliding and
    spin on oblique and incline impacts.
    """

    name = "ground_friction"
    source = "the JPL paper sec. 3 (tangential ground reaction)"
    equation = "F_t = -s mu R_n v_t / sqrt(|v_t|^2 + v_eps^2)"
    parameters = (
        Parameter("s", "-", 1.0, (0.0, 10.0), 0.0, "linear", "multiplier of the surfaces' friction coefficients"),
        Parameter(
            "v_eps",
            "m/s",
            0.5,
            (1e-3, 10.0),
            None,
            "log",
            "slip speed below which friction is viscous (small values make the equations stiff)",
        ),
    )
    forces = friction_forces


register_effect(GroundFriction, builtin=True)
