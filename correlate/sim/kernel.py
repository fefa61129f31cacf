"""The numba-compiled core of the simulator: right-hand-side stages and integrator.

The right-hand side of the equations of motion is assembled (see
:mod:`correlate.sim.codegen`) from the stages below plus the hooks of the
model's effects::

    kinematics -> geometry -> [effect geometry hooks] -> gas_state
      -> [effect gas hooks] -> flows -> forces -> [effect force hooks]
      -> dynamics -> (record)

Every stage reads the kernel data ``K`` (a numba structure of arrays built from
the configuration by :mod:`correlate.sim.assemble`; its fields are listed once,
in :data:`correlate.sim.structs.KD_SPEC`) and reads/writes the shared
workspace ``S`` (a numba structure of arrays: pressures, contact areas,
forces ...; :data:`correlate.sim.structs.WS_SPEC`).  Both are structrefs,
passed by reference; the pure-Python reference (:mod:`correlate.sim.reference`)
runs the same stages on namedtuples of the same arrays.  Effects communicate
with the core only through ``S``; they never call each other.

State vector ``y`` (SI units): per body ``b`` a block of :data:`NB_STATE` states
starting at :func:`body_offset` ``(b)``: position at ``+BODY_X`` (3),
attitude quaternion w-x-y-z at ``+BODY_Q`` (4), velocity at ``+BODY_V`` (3),
body-frame angular velocity at ``+BODY_W`` (3); then per chamber ``c`` a block
of :data:`NC_STATE` at :func:`chamber_offset` ``(nb, c)``: gas mass [kg] at
``+CH_M``, internal energy U = m cv T [J] at ``+CH_U``; then the states of
effects that have any (``K.eff_soff``).

Chamber volume law: ``V = Vg + C (p - p_ref)`` with ``Vg`` the geometric volume
(nominal volume minus cap and lens losses, or the deployment law) and ``C``
a pressure compliance [m^3/Pa] contributed by effects (0 in the baseline).
With ``p V = (g - 1) U`` the energy equation
``dU/dt = H - p dV/dt`` (H = enthalpy flows + heat) gives the closed form
``dp/dt = ((g - 1) H - g p dVg/dt) / (V + g p C)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .gasflow import orifice_mdot
from .geometry import PI, cap_area, cap_volume, lens

NB_STATE = 13  # states per rigid body
BODY_X, BODY_Q, BODY_V, BODY_W = 0, 3, 7, 10  # position, quaternion, velocity, body angular velocity
NC_STATE = 2  # states per chamber
CH_M, CH_U = 0, 1  # gas mass, internal energy

# one output row (stage_record): per body a block of OBS_BODY values, per chamber OBS_CHAMBER
OBS_BODY = 13
OBS_SF, OBS_V, OBS_X, OBS_Q = 0, 3, 6, 9  # specific force, velocity, position, quaternion
OBS_CHAMBER = 4
OBS_P, OBS_T, OBS_VOL, OBS_M = 0, 1, 2, 3  # pressure, temperature, volume, gas mass

# status codes returned by the integrator
ST_TEND = 0  # reached t_end
ST_REBOUND = 1  # rebound complete
ST_CHUNK = 2  # step budget of this call used up (resume)
ST_NAN = -1  # non-finite state or derivative
ST_HMIN = -2  # step size underflow (stiff or discontinuous)
ST_VOLUME = -3  # a chamber volume or gas mass collapsed
ST_CONTACTS = -4  # more rocks touch one lobe than it has contact slots

# indices into the event array ``ev``
EV_HAD, EV_IN, EV_TC, EV_TS, EV_NFEV, EV_NREJ, EV_TSTOP = 0, 1, 2, 3, 4, 5, 6
EV_SIZE = 8


@njit(cache=True)
def body_offset(b):
    """Index of body ``b``'s first state in ``y``."""
    return NB_STATE * b


@njit(cache=True)
def chamber_offset(nb, c):
    """Index of chamber ``c``'s first state in ``y`` (after the ``nb`` body blocks)."""
    return NB_STATE * nb + NC_STATE * c


@njit(cache=True)
def quat_to_R(q0, q1, q2, q3, R):
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0 /= n
    q1 /= n
    q2 /= n
    q3 /= n
    R[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@njit(cache=True)
def body_point(S, b, local, out_x, out_v):
    """World position and velocity of a point given in body ``b``'s frame."""
    R = S.R[b]
    for i in range(3):
        out_x[i] = S.xb[b, i] + R[i, 0] * local[0] + R[i, 1] * local[1] + R[i, 2] * local[2]
    rx = out_x[0] - S.xb[b, 0]
    ry = out_x[1] - S.xb[b, 1]
    rz = out_x[2] - S.xb[b, 2]
    w = S.wb[b]
    out_v[0] = S.vb[b, 0] + w[1] * rz - w[2] * ry
    out_v[1] = S.vb[b, 1] + w[2] * rx - w[0] * rz
    out_v[2] = S.vb[b, 2] + w[0] * ry - w[1] * rx


@njit(cache=True)
def point_velocity(S, b, x, out_v):
    """Velocity of the material point of body ``b`` currently at world ``x``."""
    rx = x[0] - S.xb[b, 0]
    ry = x[1] - S.xb[b, 1]
    rz = x[2] - S.xb[b, 2]
    w = S.wb[b]
    out_v[0] = S.vb[b, 0] + w[1] * rz - w[2] * ry
    out_v[1] = S.vb[b, 1] + w[2] * rx - w[0] * rz
    out_v[2] = S.vb[b, 2] + w[0] * ry - w[1] * rx


@njit(cache=True)
def apply_force(S, b, fx, fy, fz, px, py, pz):
    """Add force (fx, fy, fz) [N] acting at world point (px, py, pz) on body ``b``."""
    S.F[b, 0] += fx
    S.F[b, 1] += fy
    S.F[b, 2] += fz
    rx = px - S.xb[b, 0]
    ry = py - S.xb[b, 1]
    rz = pz - S.xb[b, 2]
    S.Tq[b, 0] += ry * fz - rz * fy
    S.Tq[b, 1] += rz * fx - rx * fz
    S.Tq[b, 2] += rx * fy - ry * fx


@njit(cache=True)
def apply_contact_force(K, S, k, Fn):
    """Apply a normal force ``Fn`` [N] of lobe-surface contact ``k`` along its
    normal: on the lobe's body, the opposite on the surface's body, and record
    the reaction on the surface (its force channel)."""
    l = K.cs_lobe[k]
    s = K.cs_surf[k]
    fx = Fn * S.cs_n[k, 0]
    fy = Fn * S.cs_n[k, 1]
    fz = Fn * S.cs_n[k, 2]
    apply_force(S, K.lb_body[l], fx, fy, fz, S.cs_pt[k, 0], S.cs_pt[k, 1], S.cs_pt[k, 2])
    apply_force(S, K.sf_body[s], -fx, -fy, -fz, S.cs_pt[k, 0], S.cs_pt[k, 1], S.cs_pt[k, 2])
    S.sf_F[s, 0] -= fx
    S.sf_F[s, 1] -= fy
    S.sf_F[s, 2] -= fz


@njit(cache=True)
def stage_kinematics(t, y, K, S):
    nb = K.b_mass.shape[0]
    for b in range(nb):
        o = body_offset(b)
        q = o + BODY_Q
        quat_to_R(y[q], y[q + 1], y[q + 2], y[q + 3], S.R[b])
        R = S.R[b]
        for i in range(3):
            S.xb[b, i] = y[o + BODY_X + i]
            S.vb[b, i] = y[o + BODY_V + i]
        # world angular velocity w = R w_body
        w = o + BODY_W
        for i in range(3):
            S.wb[b, i] = R[i, 0] * y[w] + R[i, 1] * y[w + 1] + R[i, 2] * y[w + 2]
            S.F[b, i] = 0.0
            S.Tq[b, i] = 0.0
    for m in range(K.mk_body.shape[0]):
        body_point(S, K.mk_body[m], K.mk_local[m], S.mk_x[m], S.mk_v[m])
    for l in range(K.lb_body.shape[0]):
        body_point(S, K.lb_body[l], K.lb_local[l], S.lb_x[l], S.lb_v[l])
    for s in range(K.sf_body.shape[0]):
        b = K.sf_body[s]
        body_point(S, b, K.sf_point[s], S.sf_x[s], S.sf_v[s])
        R = S.R[b]
        for i in range(3):
            S.sf_n[s, i] = R[i, 0] * K.sf_normal[s, 0] + R[i, 1] * K.sf_normal[s, 1] + R[i, 2] * K.sf_normal[s, 2]
            S.sf_F[s, i] = 0.0


@njit(cache=True)
def _rock_first(u, off, n, key):
    """First index in the sorted u[off:off+n] with u >= key (binary search)."""
    lo = off
    hi = off + n
    while lo < hi:
        mid = (lo + hi) // 2
        if u[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def stage_rocks(K, S, gap):
    """Lobe-rock contacts: the lens of the lobe and the rigid rock sphere, in contact slots.

    Broad phase: a lobe whose centre is higher above the plane than its radius plus the tallest
    rock touches no rock; otherwise only the rocks whose downhill coordinate is within the lobe
    radius plus the largest rock radius (binary search in the sorted rk_u) are tested.  The
    slots a (lobe, surface) block used at the previous evaluation are cleared first, so every
    slot beyond the rocks now in contact has zero area (effects skip it).  Returns the updated
    event gap [m] (only its sign is used, and a skipped rock is always clear).
    """
    for b in range(K.rb_lobe.shape[0]):
        k0 = K.rb_cs0[b]
        for j in range(S.rb_n[b]):
            k = k0 + j
            S.cs_A[k] = 0.0
            S.cs_h[k] = 0.0
            S.cs_hdot[k] = 0.0
            S.cs_Adot[k] = 0.0
            S.cs_dVdh[k] = 0.0
            S.cs_rock[k] = -1
            for i in range(3):
                S.cs_vt[k, i] = 0.0
        S.rb_n[b] = 0
        l = K.rb_lobe[b]
        s = K.rb_surf[b]
        R = K.lb_R[l]
        c = K.lb_chamber[l]
        hn = 0.0
        u = 0.0
        for i in range(3):
            hn += (S.lb_x[l, i] - S.sf_x[s, i]) * S.sf_n[s, i]
            u += (S.lb_x[l, i] - S.sf_x[s, i]) * K.sf_dir[s, i]
        if hn - R >= K.sf_rk_top[s]:
            continue
        reach = R + K.sf_rk_Rmax[s]
        off = K.sf_rk_off[s]
        end = off + K.sf_rk_n[s]
        r = _rock_first(K.rk_u, off, K.sf_rk_n[s], u - reach)
        nact = 0
        ev = K.cs_event[k0] != 0
        while r < end and K.rk_u[r] <= u + reach:
            Rs = K.rk_R[r]
            dx = S.lb_x[l, 0] - K.rk_c[r, 0]
            dy = S.lb_x[l, 1] - K.rk_c[r, 1]
            dz = S.lb_x[l, 2] - K.rk_c[r, 2]
            d2 = dx * dx + dy * dy + dz * dz
            lim = R + Rs
            if d2 >= lim * lim or d2 < 1e-24:
                r += 1
                continue
            if nact >= K.rb_M[b]:
                S.flag[0] = 2  # more rocks under this lobe than slots
                break
            k = k0 + nact
            nact += 1
            d = math.sqrt(d2)
            if ev and (d - lim) < gap:
                gap = d - lim
            S.cs_n[k, 0] = dx / d
            S.cs_n[k, 1] = dy / d
            S.cs_n[k, 2] = dz / d
            # the rock is fixed: relative velocity is the lobe's
            dd = (S.lb_v[l, 0] * dx + S.lb_v[l, 1] * dy + S.lb_v[l, 2] * dz) / d
            h1, h2, a2, x1, dx1 = lens(d, R, Rs)
            A = PI * a2
            for i in range(3):
                S.cs_pt[k, i] = S.lb_x[l, i] - x1 * S.cs_n[k, i]
            S.Vg[c] -= cap_volume(h1, R) + cap_volume(h2, Rs)
            S.dVg[c] -= A * (-dd)
            S.cs_h[k] = lim - d
            S.cs_hdot[k] = -dd
            S.cs_A[k] = A
            S.cs_Adot[k] = -2.0 * PI * x1 * dx1 * dd
            S.cs_dVdh[k] = A
            S.cs_rock[k] = r
            # tangential slip of the lobe's point at the contact (the lobe's velocity, as for a sphere surface)
            vn = 0.0
            for i in range(3):
                S.cs_vt[k, i] = S.lb_v[l, i]
                vn += S.cs_vt[k, i] * S.cs_n[k, i]
            for i in range(3):
                S.cs_vt[k, i] -= vn * S.cs_n[k, i]
            r += 1
        S.rb_n[b] = nact
    return gap


@njit(cache=True)
def _reset_geometry(K, S):
    """Nominal volumes, zero rates and compliances, unit factors (effects change them every evaluation)."""
    for c in range(K.ch_V0.shape[0]):
        S.Vg[c] = K.ch_V0[c]
        S.dVg[c] = 0.0
        S.C[c] = 0.0
    for i in range(K.or_a.shape[0]):
        S.or_cdf[i] = 1.0
    for i in range(K.vt_chamber.shape[0]):
        S.vt_cdf[i] = 1.0
    for i in range(K.td_k.shape[0]):
        S.td_kf[i] = 1.0
        S.td_c[i] = K.td_c[i]


@njit(cache=True)
def _contact_plane(K, S, k, l, s, gap):
    """Lobe ``l`` against plane ``s`` (contact ``k``): cap geometry, volume loss, slip.  Returns the event gap [m]."""
    R = K.lb_R[l]
    c = K.lb_chamber[l]
    # distance of the lobe centre along the surface normal
    d = 0.0
    dd = 0.0
    for i in range(3):
        d += (S.lb_x[l, i] - S.sf_x[s, i]) * S.sf_n[s, i]
    for i in range(3):
        S.cs_n[k, i] = S.sf_n[s, i]
        S.cs_pt[k, i] = S.lb_x[l, i] - d * S.sf_n[s, i]
    # rate of d: lobe velocity minus velocity of the plane's material point under the lobe
    point_velocity(S, K.sf_body[s], S.cs_pt[k], S.cs_vt[k])
    for i in range(3):
        dd += (S.lb_v[l, i] - S.cs_vt[k, i]) * S.sf_n[s, i]
    h = R - d
    if K.cs_event[k] and h > -gap:
        gap = -h
    if h > 0.0:
        A = cap_area(h, R)
        S.Vg[c] -= cap_volume(h, R)
        S.dVg[c] -= A * (-dd)
        S.cs_h[k] = h
        S.cs_hdot[k] = -dd
        S.cs_A[k] = A
        S.cs_Adot[k] = 2.0 * PI * (R - h) * (-dd)
        S.cs_dVdh[k] = A
    # tangential relative velocity at the contact point
    vn = 0.0
    for i in range(3):
        S.cs_vt[k, i] = S.lb_v[l, i] - S.cs_vt[k, i]
    for i in range(3):
        vn += S.cs_vt[k, i] * S.sf_n[s, i]
    for i in range(3):
        S.cs_vt[k, i] -= vn * S.sf_n[s, i]
    return gap


@njit(cache=True)
def _contact_sphere(K, S, k, l, s, gap):
    """Lobe ``l`` against rigid sphere ``s`` (contact ``k``): lens geometry, volume loss, slip.  Returns the gap [m]."""
    R = K.lb_R[l]
    c = K.lb_chamber[l]
    Rs = K.sf_R[s]
    dx = S.lb_x[l, 0] - S.sf_x[s, 0]
    dy = S.lb_x[l, 1] - S.sf_x[s, 1]
    dz = S.lb_x[l, 2] - S.sf_x[s, 2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if d < 1e-12:
        d = 1e-12
    S.cs_n[k, 0] = dx / d
    S.cs_n[k, 1] = dy / d
    S.cs_n[k, 2] = dz / d
    vr0 = S.lb_v[l, 0] - S.sf_v[s, 0]
    vr1 = S.lb_v[l, 1] - S.sf_v[s, 1]
    vr2 = S.lb_v[l, 2] - S.sf_v[s, 2]
    dd = (vr0 * dx + vr1 * dy + vr2 * dz) / d
    if K.cs_event[k] and (R + Rs - d) > -gap:
        gap = d - R - Rs
    h1, h2, a2, x1, dx1 = lens(d, R, Rs)
    for i in range(3):
        S.cs_pt[k, i] = S.lb_x[l, i] - x1 * S.cs_n[k, i]
    if a2 > 0.0 and d < R + Rs:
        A = PI * a2
        S.Vg[c] -= cap_volume(h1, R) + cap_volume(h2, Rs)
        S.dVg[c] -= A * (-dd)
        S.cs_h[k] = R + Rs - d
        S.cs_hdot[k] = -dd
        S.cs_A[k] = A
        # d(pi a^2)/dt with a^2 = R^2 - x1^2
        S.cs_Adot[k] = -2.0 * PI * x1 * dx1 * dd
        S.cs_dVdh[k] = A
    point_velocity(S, K.sf_body[s], S.cs_pt[k], S.cs_vt[k])
    vn = 0.0
    for i in range(3):
        S.cs_vt[k, i] = S.lb_v[l, i] - S.cs_vt[k, i]
        vn += S.cs_vt[k, i] * S.cs_n[k, i]
    for i in range(3):
        S.cs_vt[k, i] -= vn * S.cs_n[k, i]
    return gap


@njit(cache=True)
def stage_lobe_surfaces(K, S, gap):
    """Fixed lobe-surface pairs (planes and rigid spheres; the rock slots after them are stage_rocks').

    Returns the event gap [m]: the smallest clearance of an event contact (negative in contact).
    """
    ncs = K.cs_lobe.shape[0] if K.rb_lobe.shape[0] == 0 else K.rb_cs0[0]
    for k in range(ncs):
        l = K.cs_lobe[k]
        s = K.cs_surf[k]
        S.cs_A[k] = 0.0
        S.cs_h[k] = 0.0
        S.cs_hdot[k] = 0.0
        if K.sf_kind[s] == 0:
            gap = _contact_plane(K, S, k, l, s, gap)
        else:
            gap = _contact_sphere(K, S, k, l, s, gap)
        if S.cs_A[k] == 0.0:
            S.cs_Adot[k] = 0.0
            S.cs_dVdh[k] = 0.0
    return gap


@njit(cache=True)
def stage_lobe_lobe(K, S):
    """Lobes of different bags: each loses its cap beyond the intersection plane."""
    for k in range(K.cl_i.shape[0]):
        i1 = K.cl_i[k]
        i2 = K.cl_j[k]
        R1 = K.lb_R[i1]
        R2 = K.lb_R[i2]
        dx = S.lb_x[i2, 0] - S.lb_x[i1, 0]
        dy = S.lb_x[i2, 1] - S.lb_x[i1, 1]
        dz = S.lb_x[i2, 2] - S.lb_x[i1, 2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        S.cl_a2[k] = 0.0
        if d >= R1 + R2 or d < 1e-9:
            continue
        u0 = dx / d
        u1 = dy / d
        u2 = dz / d
        S.cl_u[k, 0] = u0
        S.cl_u[k, 1] = u1
        S.cl_u[k, 2] = u2
        dd = (
            (S.lb_v[i2, 0] - S.lb_v[i1, 0]) * u0
            + (S.lb_v[i2, 1] - S.lb_v[i1, 1]) * u1
            + (S.lb_v[i2, 2] - S.lb_v[i1, 2]) * u2
        )
        h1, h2, a2, x1, dx1 = lens(d, R1, R2)
        S.cl_a2[k] = a2
        S.cl_d[k] = d
        S.cl_ddot[k] = dd
        S.cl_dx1[k] = dx1
        for i in range(3):
            S.cl_pt[k, i] = S.lb_x[i1, i] + x1 * S.cl_u[k, i]
        c1 = K.lb_chamber[i1]
        c2 = K.lb_chamber[i2]
        A = PI * a2
        S.Vg[c1] -= cap_volume(h1, R1)
        S.Vg[c2] -= cap_volume(h2, R2)
        S.dVg[c1] += A * dx1 * dd
        S.dVg[c2] += A * (1.0 - dx1) * dd


@njit(cache=True)
def stage_deployment(K, S):
    """Deploying bags: the volume follows the distance of the front from the base."""
    for j in range(K.dp_chamber.shape[0]):
        c = K.dp_chamber[j]
        bf = K.dp_front[j]
        bb = K.dp_base[j]
        s = 0.0
        sd = 0.0
        for i in range(3):
            s += (S.xb[bf, i] - S.xb[bb, i]) * K.dp_axis[j, i]
            sd += (S.vb[bf, i] - S.vb[bb, i]) * K.dp_axis[j, i]
        # V = V_fold + A_f s: the front pushes out a prism of the bag's face area
        Af = (K.dp_Vdesign[j] - K.dp_Vfold[j]) / K.dp_depth[j]
        S.Vg[c] += K.dp_Vfold[j] + Af * s  # ch_V0 is 0 for deploying chambers
        dVds = Af
        S.dVg[c] += dVds * sd
        S.dp_s[j] = s
        S.dp_sdot[j] = sd
        S.dp_dVds[j] = dVds


@njit(cache=True)
def stage_geometry(t, y, K, S):
    """Contact geometry, geometric chamber volumes Vg and their rates dVg/dt.

    Order: reset, lobe-surface pairs, rock slots, lobe-lobe pairs, deployment (the volume
    losses are summed in this order).
    """
    _reset_geometry(K, S)
    gap = stage_lobe_surfaces(K, S, 1e300)
    if K.rb_lobe.shape[0] > 0:
        gap = stage_rocks(K, S, gap)
    S.gap[0] = gap
    stage_lobe_lobe(K, S)
    stage_deployment(K, S)


@njit(cache=True)
def stage_gas_state(t, y, K, S):
    """Pressure and temperature from gas mass, internal energy and volume law."""
    nb = K.b_mass.shape[0]
    cv = K.gas[1]
    g = K.gas[3]
    Rg = K.gas[2]
    ok = True
    for c in range(K.ch_V0.shape[0]):
        o = chamber_offset(nb, c)
        m = y[o + CH_M]
        U = y[o + CH_U]
        S.m[c] = m
        S.U[c] = U
        if not (m > 0.0 and U > 0.0):
            ok = False
        C = S.C[c]
        if C == 0.0:
            V = S.Vg[c]
            p = (g - 1.0) * U / V
        else:
            b = S.Vg[c] - C * K.ch_pref[c]
            p = 2.0 * (g - 1.0) * U / (b + math.sqrt(b * b + 4.0 * C * (g - 1.0) * U))
            V = S.Vg[c] + C * (p - K.ch_pref[c])
        if not (V > 0.0):
            ok = False
        S.V[c] = V
        S.p[c] = p
        S.pf[c] = p
        S.T[c] = U / (m * cv)
        S.rho[c] = m / V
        S.mdot[c] = 0.0
        S.edot[c] = 0.0
    if not ok:
        S.flag[0] = 1
    _ = Rg


@njit(cache=True)
def stage_flows(t, y, dy, K, S):
    """Orifice, vent and inflator flows; mass and energy balances of the chambers."""
    nb = K.b_mass.shape[0]
    cp = K.gas[0]
    g = K.gas[3]
    pa = K.amb[0]
    Ta = K.amb[1]
    rhoa = K.amb[2]
    for i in range(K.or_a.shape[0]):
        a = K.or_a[i]
        b = K.or_b[i]
        cda = K.or_cda[i] * S.or_cdf[i]
        if S.p[a] >= S.p[b]:
            md = orifice_mdot(cda, S.p[a], S.rho[a], S.p[b], g)
            h = cp * S.T[a]
        else:
            md = -orifice_mdot(cda, S.p[b], S.rho[b], S.p[a], g)
            h = cp * S.T[b]
        S.or_mdot[i] = md
        S.mdot[a] -= md
        S.mdot[b] += md
        S.edot[a] -= h * md
        S.edot[b] += h * md
    for i in range(K.vt_chamber.shape[0]):
        c = K.vt_chamber[i]
        topen = S.vt_topen[i]
        if K.vt_ramp[i] > 0.0:
            f = (t - topen) / K.vt_ramp[i]
            if f < 0.0:
                f = 0.0
            elif f > 1.0:
                f = 1.0
        else:
            f = 1.0 if t >= topen else 0.0
        cda = K.vt_cda[i] * S.vt_cdf[i] * f
        if S.p[c] >= pa:
            md = orifice_mdot(cda, S.p[c], S.rho[c], pa, g)
            h = cp * S.T[c]
        else:
            md = -orifice_mdot(cda, pa, rhoa, S.p[c], g)
            h = cp * Ta
        S.vt_mdot[i] = md
        S.mdot[c] -= md
        S.edot[c] -= h * md
    for i in range(K.if_chamber.shape[0]):
        c = K.if_chamber[i]
        o = K.if_off[i]
        n = K.if_n[i]
        md = np.interp(t, K.if_t[o : o + n], K.if_mdot[o : o + n])
        Tin = np.interp(t, K.if_t[o : o + n], K.if_T[o : o + n])
        if t < K.if_t[o] or t > K.if_t[o + n - 1]:
            md = 0.0
        S.if_mdot[i] = md
        S.mdot[c] += md
        S.edot[c] += cp * Tin * md
    for c in range(K.ch_V0.shape[0]):
        o = chamber_offset(nb, c)
        p = S.p[c]
        H = S.edot[c]
        C = S.C[c]
        dp = ((g - 1.0) * H - g * p * S.dVg[c]) / (S.V[c] + g * p * C)
        dV = S.dVg[c] + C * dp
        S.dp[c] = dp
        dy[o + CH_M] = S.mdot[c]
        dy[o + CH_U] = H - p * dV


@njit(cache=True)
def stage_forces(t, y, K, S):
    """Pressure contact forces, tendon forces and deployment forces on the bodies."""
    pa = K.amb[0]
    for k in range(K.cs_lobe.shape[0]):
        S.cs_Fn[k] = 0.0
        if S.cs_A[k] == 0.0:
            continue
        l = K.cs_lobe[k]
        s = K.cs_surf[k]
        c = K.lb_chamber[l]
        Fn = (S.pf[c] - pa) * S.cs_A[k]
        over = S.cs_h[k] - K.sf_wrap_h[s]
        if over > 0.0:
            Fn += K.sf_wrap_k[s] * over  # the skin wrapped over the surface carries it
        S.cs_Fn[k] = Fn
        apply_contact_force(K, S, k, Fn)
    for k in range(K.cl_i.shape[0]):
        S.cl_Fn[k] = 0.0
        if S.cl_a2[k] == 0.0:
            continue
        i1 = K.cl_i[k]
        i2 = K.cl_j[k]
        c1 = K.lb_chamber[i1]
        c2 = K.lb_chamber[i2]
        dx1 = S.cl_dx1[k]
        Fn = PI * S.cl_a2[k] * ((S.pf[c1] - pa) * dx1 + (S.pf[c2] - pa) * (1.0 - dx1))
        S.cl_Fn[k] = Fn
        fx = Fn * S.cl_u[k, 0]
        fy = Fn * S.cl_u[k, 1]
        fz = Fn * S.cl_u[k, 2]
        apply_force(S, K.lb_body[i2], fx, fy, fz, S.cl_pt[k, 0], S.cl_pt[k, 1], S.cl_pt[k, 2])
        apply_force(S, K.lb_body[i1], -fx, -fy, -fz, S.cl_pt[k, 0], S.cl_pt[k, 1], S.cl_pt[k, 2])
    for k in range(K.td_k.shape[0]):
        m1 = K.td_m1[k]
        m2 = K.td_m2[k]
        dx = S.mk_x[m2, 0] - S.mk_x[m1, 0]
        dy = S.mk_x[m2, 1] - S.mk_x[m1, 1]
        dz = S.mk_x[m2, 2] - S.mk_x[m1, 2]
        L = math.sqrt(dx * dx + dy * dy + dz * dz)
        if L < 1e-12:
            L = 1e-12
        u0 = dx / L
        u1 = dy / L
        u2 = dz / L
        Ld = (
            (S.mk_v[m2, 0] - S.mk_v[m1, 0]) * u0
            + (S.mk_v[m2, 1] - S.mk_v[m1, 1]) * u1
            + (S.mk_v[m2, 2] - S.mk_v[m1, 2]) * u2
        )
        S.td_l[k] = L
        S.td_ldot[k] = Ld
        S.td_u[k, 0] = u0
        S.td_u[k, 1] = u1
        S.td_u[k, 2] = u2
        # tension only: a slack tendon carries nothing, its damper included
        T = K.td_T0[k] + K.td_k[k] * S.td_kf[k] * (L - K.td_l0[k])
        if T <= 0.0:
            T = 0.0
        else:
            T += S.td_c[k] * Ld
            if T < 0.0:
                T = 0.0
        S.td_T[k] = T
        if T > 0.0:
            apply_force(S, K.mk_body[m1], T * u0, T * u1, T * u2, S.mk_x[m1, 0], S.mk_x[m1, 1], S.mk_x[m1, 2])
            apply_force(S, K.mk_body[m2], -T * u0, -T * u1, -T * u2, S.mk_x[m2, 0], S.mk_x[m2, 1], S.mk_x[m2, 2])
    for j in range(K.dp_chamber.shape[0]):
        c = K.dp_chamber[j]
        bf = K.dp_front[j]
        bb = K.dp_base[j]
        # gas pushes the front out; mass-weighted damping of the unfolding fabric (the AFRL report)
        F = (S.pf[c] - pa) * S.dp_dVds[j] - K.dp_damping[j] * K.b_mass[bf] * S.dp_sdot[j]
        stretch = S.dp_s[j] - K.dp_depth[j]
        if stretch > 0.0:
            F -= K.dp_tether[j] * stretch  # the fabric holds the front at the design depth
        fx = F * K.dp_axis[j, 0]
        fy = F * K.dp_axis[j, 1]
        fz = F * K.dp_axis[j, 2]
        apply_force(S, bf, fx, fy, fz, S.xb[bf, 0], S.xb[bf, 1], S.xb[bf, 2])
        apply_force(S, bb, -fx, -fy, -fz, S.xb[bb, 0], S.xb[bb, 1], S.xb[bb, 2])


@njit(cache=True)
def stage_dynamics(t, y, dy, K, S):
    """Newton-Euler equations of the rigid bodies (free, fixed or on one axis)."""
    nb = K.b_mass.shape[0]
    g = K.grav
    for b in range(nb):
        o = body_offset(b)
        for i in range(NB_STATE):
            dy[o + i] = 0.0
        mode = K.b_mode[b]
        if mode == 1:  # fixed
            for i in range(3):
                S.acc[b, i] = 0.0
            continue
        m = K.b_mass[b]
        for i in range(3):
            dy[o + BODY_X + i] = y[o + BODY_V + i]
        if mode == 2:  # translation along one world axis only
            ax = K.b_axis[b]
            fa = (S.F[b, 0] / m + g[0]) * ax[0] + (S.F[b, 1] / m + g[1]) * ax[1] + (S.F[b, 2] / m + g[2]) * ax[2]
            for i in range(3):
                S.acc[b, i] = fa * ax[i]
                dy[o + BODY_V + i] = fa * ax[i]
            continue
        for i in range(3):
            a = S.F[b, i] / m + g[i]
            S.acc[b, i] = a
            dy[o + BODY_V + i] = a
        R = S.R[b]
        # body-frame torque and Euler's equations with principal inertia
        tb0 = R[0, 0] * S.Tq[b, 0] + R[1, 0] * S.Tq[b, 1] + R[2, 0] * S.Tq[b, 2]
        tb1 = R[0, 1] * S.Tq[b, 0] + R[1, 1] * S.Tq[b, 1] + R[2, 1] * S.Tq[b, 2]
        tb2 = R[0, 2] * S.Tq[b, 0] + R[1, 2] * S.Tq[b, 1] + R[2, 2] * S.Tq[b, 2]
        I0 = K.b_inertia[b, 0]
        I1 = K.b_inertia[b, 1]
        I2 = K.b_inertia[b, 2]
        ow = o + BODY_W
        w0 = y[ow]
        w1 = y[ow + 1]
        w2 = y[ow + 2]
        dy[ow] = (tb0 - (I2 - I1) * w1 * w2) / I0
        dy[ow + 1] = (tb1 - (I0 - I2) * w2 * w0) / I1
        dy[ow + 2] = (tb2 - (I1 - I0) * w0 * w1) / I2
        oq = o + BODY_Q
        q0 = y[oq]
        q1 = y[oq + 1]
        q2 = y[oq + 2]
        q3 = y[oq + 3]
        dy[oq] = 0.5 * (-q1 * w0 - q2 * w1 - q3 * w2)
        dy[oq + 1] = 0.5 * (q0 * w0 + q2 * w2 - q3 * w1)
        dy[oq + 2] = 0.5 * (q0 * w1 + q3 * w0 - q1 * w2)
        dy[oq + 3] = 0.5 * (q0 * w2 + q1 * w1 - q2 * w0)


@njit(cache=True)
def stage_record(t, y, K, S, row):
    """Fill one output row (layout: :func:`correlate.sim.assemble.obs_layout`)."""
    nb = K.b_mass.shape[0]
    j = 0
    for b in range(nb):
        o = body_offset(b)
        for i in range(3):
            row[j + OBS_SF + i] = S.acc[b, i] - K.grav[i]  # specific force (what an accelerometer reads)
            row[j + OBS_V + i] = y[o + BODY_V + i]
            row[j + OBS_X + i] = y[o + BODY_X + i]
        for i in range(4):
            row[j + OBS_Q + i] = y[o + BODY_Q + i]
        j += OBS_BODY
    for c in range(K.ch_V0.shape[0]):
        row[j + OBS_P] = S.p[c]
        row[j + OBS_T] = S.T[c]
        row[j + OBS_VOL] = S.V[c]
        row[j + OBS_M] = S.m[c]
        j += OBS_CHAMBER
    for k in range(K.td_k.shape[0]):
        row[j] = S.td_T[k]
        j += 1
    for s in range(K.sf_body.shape[0]):
        for i in range(3):
            row[j + i] = S.sf_F[s, i]
        j += 3
    for i in range(K.vt_chamber.shape[0]):
        row[j] = S.vt_mdot[i]
        j += 1
    for i in range(K.or_a.shape[0]):
        row[j] = S.or_mdot[i]
        j += 1
    for i in range(K.if_chamber.shape[0]):
        row[j] = S.if_mdot[i]
        j += 1
    row[j] = S.gap[0]


@njit(cache=True)
def rhs_core(t, y, dy, K, S, P):
    """Right-hand side of the core equations, without effect hooks (the stages in their order).

    Each generated kernel module (:mod:`correlate.sim.codegen`) has its own ``rhs``: these stages with
    the effect library's hooks between them.
    """
    stage_kinematics(t, y, K, S)
    stage_geometry(t, y, K, S)
    stage_gas_state(t, y, K, S)
    stage_flows(t, y, dy, K, S)
    stage_forces(t, y, K, S)
    stage_dynamics(t, y, dy, K, S)
