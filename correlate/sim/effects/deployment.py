"""Deployment effects of a folded bag: the folds that resist unfolding, the patch that spreads along a wall."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..kernel import apply_contact_force, apply_force
from ..model import Effect, Parameter, register_effect


@njit(cache=True, error_model="numpy")
def fold_forces(t, y, dy, K, S, P, po, so):
    p_fold = P[po]
    s_fold = P[po + 1]
    v_eps = P[po + 2]
    if p_fold == 0.0:
        return
    for j in range(K.dp_chamber.shape[0]):
        bf = K.dp_front[j]
        bb = K.dp_base[j]
        s = S.dp_s[j]
        sd = S.dp_sdot[j]
        # the folds still closed hold the front back while it moves out (dissipative, like friction)
        F = -p_fold * S.dp_dVds[j] * math.exp(-max(s, 0.0) / s_fold) * sd / math.sqrt(sd * sd + v_eps * v_eps)
        fx = F * K.dp_axis[j, 0]
        fy = F * K.dp_axis[j, 1]
        fz = F * K.dp_axis[j, 2]
        apply_force(S, bf, fx, fy, fz, S.xb[bf, 0], S.xb[bf, 1], S.xb[bf, 2])
        apply_force(S, bb, -fx, -fy, -fz, S.xb[bb, 0], S.xb[bb, 1], S.xb[bb, 2])


class FoldResistance(Effect):
    """Resistance of the folds of a packed bag to unfolding.

    A deploying bag (``[bags.deploy]``) starts as a small folded pack of volume
    ``V_fold``; the gas has to open the folds before the front can move.  The
    folds still closed at a front distance ``s`` hold the front back with the
    pressure ``p_fold exp(-s / s_fold)`` over the front area ``A_f = dV/ds``,
    opposite to its motion::

        F = -p_fold A_f exp(-s / s_fold) sdot / sqrt(sdot^2 + v_eps^2)

    The inflow then first compresses the gas in the small folded volume (the
    early pressure peak), until the gauge pressure exceeds ``p_fold`` and the
    front breaks out; the front speed follows from the gas pressure, the
    front's fabric mass and this resistance.  The work ``-F sdot >= 0`` is
    dissipated (folds opening, fabric friction); ``p_fold = 0`` is the model
    without it.
    """

    name = "fold_resistance"
    source = (
        "the AFRL report (the high initial pressure is due to the gas flowing into the small volume of the folded "
        "airbag, which resists the expansion: pressure peak at 8-10 ms)"
    )
    equation = "F_front = -p_fold A_f exp(-s/s_fold) sdot/sqrt(sdot^2 + v_eps^2)"
    parameters = (
        Parameter("p_fold", "Pa", 4.0e4, (0.0, 1.0e6), 0.0, "linear", "gauge pressure the closed folds resist"),
        Parameter(
            "s_fold",
            "m",
            0.03,
            (1e-3, 1.0),
            None,
            "log",
            "front travel over which the folds open (1/e of the resistance)",
        ),
        Parameter("v_eps", "m/s", 0.5, (1e-3, 10.0), None, "log", "front speed below which the resistance is viscous"),
    )
    forces = fold_forces

    @classmethod
    def cannot_act(cls, config) -> str | None:
        return None if any(b.deploy is not None for b in config.bags) else "no deploying bag ([bags.deploy])"


@njit(cache=True, error_model="numpy")
def _patch_area(A, Ap):
    """Area of the patch in contact [m^2]: the geometric contact area, as far as the patch has spread."""
    return min(A, max(Ap, 0.0))


@njit(cache=True, error_model="numpy")
def patch_geometry(t, y, dy, K, S, P, po, so):
    tau = P[po]
    n = K.cs_lobe.shape[0]
    for k in range(n):
        if tau == 0.0 or K.sf_kind[K.cs_surf[k]] != 0:
            dy[so + k] = 0.0
            dy[so + n + k] = 0.0
            continue
        A = S.cs_A[k]
        Ap = y[so + k]
        dy[so + k] = (A - Ap) / tau  # the patch spreads toward the geometric contact area
        # the part of the cap not yet on the wall is bag pushed aside along it: its volume stays in the bag
        spread = A - _patch_area(A, Ap)
        dy[so + n + k] = spread * S.cs_hdot[k]
        c = K.lb_chamber[K.cs_lobe[k]]
        S.Vg[c] += y[so + n + k]
        S.dVg[c] += spread * S.cs_hdot[k]


@njit(cache=True, error_model="numpy")
def patch_forces(t, y, dy, K, S, P, po, so):
    tau = P[po]
    if tau == 0.0:
        return
    pa = K.amb[0]
    for k in range(K.cs_lobe.shape[0]):
        A = S.cs_A[k]
        if A == 0.0 or K.sf_kind[K.cs_surf[k]] != 0:
            continue
        c = K.lb_chamber[K.cs_lobe[k]]
        # only the patch on the wall carries the gas pressure to it
        apply_contact_force(K, S, k, -(S.pf[c] - pa) * (A - _patch_area(A, y[so + k])))


class WallPatch(Effect):
    """Contact patch of an unfolding front that spreads along a flat wall.

    The core lobe-plane contact loads the wall with the gauge pressure over the
    whole cap area ``A(h)`` at once.  An unfolding bag reaches a wall first with
    a small patch that grows as the front spreads along the wall.  Per
    lobe-plane contact the patch area ``A_p`` (one state) follows the cap area
    with the spreading time ``tau``; the wall carries the pressure only over
    ``A_e = min(A, A_p)``::

        dA_p/dt = (A - A_p) / tau,   F_wall = (p - p_amb) A_e,
        dV_s/dt = (A - A_e) dh/dt,   V += V_s

    ``V_s`` (one state) is the volume of the cap not yet on the wall, which is
    bag pushed aside along the wall, so the gas keeps it: the pressure force
    does exactly the work the gas loses (energy balance kept).  Lower, later
    wall force; sphere contacts are not affected.  ``tau = 0`` is the model
    without it.
    """

    name = "wall_patch"
    source = (
        "the AFRL report (rigid wall at 15 cm: bag slap 12-20 ms, the force drops between 20-23 ms as the unfolding "
        "bag moves along the wall, maximum of about 4000 N at 30 ms)"
    )
    equation = "dA_p/dt = (A - A_p)/tau; F_n = (p - p_amb) min(A, A_p); V += int (A - min(A, A_p)) dh"
    parameters = (Parameter("tau", "s", 0.005, (0.0, 1.0), 0.0, "linear", "time the patch takes to spread (1/e)"),)
    geometry = patch_geometry
    forces = patch_forces

    @classmethod
    def cannot_act(cls, config) -> str | None:
        # the patch spreads with an unfolding front; a bag inflated before contact meets the wall with its cap
        return None if any(b.deploy is not None for b in config.bags) else "no deploying bag ([bags.deploy])"

    @classmethod
    def n_states(cls, kd) -> int:
        return 2 * kd.cs_lobe.shape[0]

    @classmethod
    def state_atol(cls, kd, y0):
        n = kd.cs_lobe.shape[0]
        return np.concatenate([np.full(n, 1e-7), np.full(n, 1e-9)])


register_effect(FoldResistance, builtin=True)
register_effect(WallPatch, builtin=True)
