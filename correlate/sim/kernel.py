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

from numba import njit

from .gasflow import critical_ratio, orifice_mdot_q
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
# the integrator's method (0 Dormand-Prince, 1 Rosenbrock-W), its stiffness-test counters and work counts
EV_MODE, EV_STIFF, EV_NONSTIFF, EV_NJAC, EV_NSTIFFSTEPS = 7, 8, 9, 10, 11
EV_JAGE, EV_HLU = 12, 13  # Rosenbrock-W: steps since the Jacobian (-1: evaluate it), step size of the factors
EV_ERROLD, EV_REJECTED = 14, 15  # step control: the last accepted error norm, whether the last attempt failed
EV_NSAMPLE = 16  # right-hand sides evaluated for output samples (not in EV_NFEV)
EV_CUBIC = 17  # 1: output samples from the cubic through four rows per step ([output] cubic_samples)
EV_ALLOW_STIFF = 18  # 1: stiff phases may switch to the Rosenbrock-W method ([solver] stiff)
EV_SIZE = 19


@njit(cache=True, error_model="numpy")
def body_offset(b):
    """Index of body ``b``'s first state in ``y``."""
    return NB_STATE * b


@njit(cache=True, error_model="numpy")
def chamber_offset(nb, c):
    """Index of chamber ``c``'s first state in ``y`` (after the ``nb`` body blocks)."""
    return NB_STATE * nb + NC_STATE * c


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def point_velocity(S, b, x, out_v):
    """Velocity of the material point of body ``b`` currently at world ``x``."""
    rx = x[0] - S.xb[b, 0]
    ry = x[1] - S.xb[b, 1]
    rz = x[2] - S.xb[b, 2]
    w = S.wb[b]
    out_v[0] = S.vb[b, 0] + w[1] * rz - w[2] * ry
    out_v[1] = S.vb[b, 1] + w[2] * rx - w[0] * rz
    out_v[2] = S.vb[b, 2] + w[0] * ry - w[1] * rx


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _rotation(q0, q1, q2, q3):
    """Rotation matrix (row by row, 9 scalars) of a quaternion w-x-y-z, normalised (as quat_to_R)."""
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0 /= n
    q1 /= n
    q2 /= n
    q3 /= n
    return (
        1.0 - 2.0 * (q2 * q2 + q3 * q3),
        2.0 * (q1 * q2 - q0 * q3),
        2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q1 * q2 + q0 * q3),
        1.0 - 2.0 * (q1 * q1 + q3 * q3),
        2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q1 * q3 - q0 * q2),
        2.0 * (q2 * q3 + q0 * q1),
        1.0 - 2.0 * (q1 * q1 + q2 * q2),
    )


@njit(cache=True, error_model="numpy")
def _body_points(body, local, R3, xb, vb, wb, out_x, out_v):
    """World position and velocity of points given in their bodies' frames (body_point, row by row)."""
    for m in range(body.shape[0]):
        b = body[m]
        for i in range(3):
            out_x[m, i] = xb[b, i] + R3[b, i, 0] * local[m, 0] + R3[b, i, 1] * local[m, 1] + R3[b, i, 2] * local[m, 2]
        rx = out_x[m, 0] - xb[b, 0]
        ry = out_x[m, 1] - xb[b, 1]
        rz = out_x[m, 2] - xb[b, 2]
        out_v[m, 0] = vb[b, 0] + wb[b, 1] * rz - wb[b, 2] * ry
        out_v[m, 1] = vb[b, 1] + wb[b, 2] * rx - wb[b, 0] * rz
        out_v[m, 2] = vb[b, 2] + wb[b, 0] * ry - wb[b, 1] * rx


@njit(cache=True, error_model="numpy")
def stage_kinematics(t, y, K, S):
    """Body rotations, positions, velocities; marker, lobe and surface points; forces cleared."""
    R3 = S.R
    xb = S.xb
    vb = S.vb
    wb = S.wb
    F = S.F
    Tq = S.Tq
    for b in range(K.b_mass.shape[0]):
        o = body_offset(b)
        q = o + BODY_Q
        (
            R3[b, 0, 0], R3[b, 0, 1], R3[b, 0, 2],
            R3[b, 1, 0], R3[b, 1, 1], R3[b, 1, 2],
            R3[b, 2, 0], R3[b, 2, 1], R3[b, 2, 2],
        ) = _rotation(y[q], y[q + 1], y[q + 2], y[q + 3])  # fmt: skip
        for i in range(3):
            xb[b, i] = y[o + BODY_X + i]
            vb[b, i] = y[o + BODY_V + i]
        # world angular velocity w = R w_body
        w = o + BODY_W
        for i in range(3):
            wb[b, i] = R3[b, i, 0] * y[w] + R3[b, i, 1] * y[w + 1] + R3[b, i, 2] * y[w + 2]
            F[b, i] = 0.0
            Tq[b, i] = 0.0
    _body_points(K.mk_body, K.mk_local, R3, xb, vb, wb, S.mk_x, S.mk_v)
    _body_points(K.lb_body, K.lb_local, R3, xb, vb, wb, S.lb_x, S.lb_v)
    sf_body = K.sf_body
    sf_normal = K.sf_normal
    sf_n = S.sf_n
    sf_F = S.sf_F
    _body_points(sf_body, K.sf_point, R3, xb, vb, wb, S.sf_x, S.sf_v)
    for s in range(sf_body.shape[0]):
        b = sf_body[s]
        for i in range(3):
            sf_n[s, i] = R3[b, i, 0] * sf_normal[s, 0] + R3[b, i, 1] * sf_normal[s, 1] + R3[b, i, 2] * sf_normal[s, 2]
            sf_F[s, i] = 0.0


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _rigid_velocity(vx, vy, vz, wx, wy, wz, rx, ry, rz):
    """Velocity v + w x r [m/s] of a point at r from a body's centre (scalars only: no reference counting)."""
    return vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx


@njit(cache=True, error_model="numpy")
def _tangential(lx, ly, lz, px, py, pz, nx, ny, nz):
    """Tangential part (to the unit normal n) of the relative velocity l - p [m/s]."""
    t0 = lx - px
    t1 = ly - py
    t2 = lz - pz
    vn = 0.0
    vn += t0 * nx
    vn += t1 * ny
    vn += t2 * nz
    return t0 - vn * nx, t1 - vn * ny, t2 - vn * nz


@njit(cache=True, error_model="numpy")
def stage_lobe_surfaces(K, S, gap):
    """Fixed lobe-surface pairs (planes and rigid spheres; the rock slots after them are stage_rocks').

    Plane: distance d of the lobe centre along the normal, cap of height h = R - d; sphere: the lens
    of the lobe and the rigid sphere.  Every field is read once per call and the per-pair work is
    inline or in scalar helpers: a structure field read or an array passed to a function costs
    reference counting, which cost more than the geometry.  Returns the event gap [m]: the smallest
    clearance of an event contact (negative in contact).
    """
    lb_x = S.lb_x
    lb_v = S.lb_v
    sf_x = S.sf_x
    sf_n = S.sf_n
    sf_v = S.sf_v
    xb = S.xb
    vb = S.vb
    wb = S.wb
    cs_n = S.cs_n
    cs_pt = S.cs_pt
    cs_vt = S.cs_vt
    cs_A = S.cs_A
    cs_h = S.cs_h
    cs_hdot = S.cs_hdot
    cs_Adot = S.cs_Adot
    cs_dVdh = S.cs_dVdh
    Vg = S.Vg
    dVg = S.dVg
    lb_R = K.lb_R
    lb_chamber = K.lb_chamber
    cs_event = K.cs_event
    sf_body = K.sf_body
    sf_R = K.sf_R
    sf_kind = K.sf_kind
    cs_lobe = K.cs_lobe
    cs_surf = K.cs_surf
    ncs = cs_lobe.shape[0] if K.rb_lobe.shape[0] == 0 else K.rb_cs0[0]
    for k in range(ncs):
        l = cs_lobe[k]
        s = cs_surf[k]
        b = sf_body[s]
        R = lb_R[l]
        c = lb_chamber[l]
        cs_A[k] = 0.0
        cs_h[k] = 0.0
        cs_hdot[k] = 0.0
        if sf_kind[s] == 0:
            # plane: distance of the lobe centre along the surface normal
            d = 0.0
            for i in range(3):
                d += (lb_x[l, i] - sf_x[s, i]) * sf_n[s, i]
            for i in range(3):
                cs_n[k, i] = sf_n[s, i]
                cs_pt[k, i] = lb_x[l, i] - d * sf_n[s, i]
            # rate of d: lobe velocity minus velocity of the plane's material point under the lobe
            px, py, pz = _rigid_velocity(
                vb[b, 0], vb[b, 1], vb[b, 2], wb[b, 0], wb[b, 1], wb[b, 2],
                cs_pt[k, 0] - xb[b, 0], cs_pt[k, 1] - xb[b, 1], cs_pt[k, 2] - xb[b, 2],
            )  # fmt: skip
            dd = 0.0
            dd += (lb_v[l, 0] - px) * sf_n[s, 0]
            dd += (lb_v[l, 1] - py) * sf_n[s, 1]
            dd += (lb_v[l, 2] - pz) * sf_n[s, 2]
            h = R - d
            if cs_event[k] and h > -gap:
                gap = -h
            if h > 0.0:
                A = cap_area(h, R)
                Vg[c] -= cap_volume(h, R)
                dVg[c] -= A * (-dd)
                cs_h[k] = h
                cs_hdot[k] = -dd
                cs_A[k] = A
                cs_Adot[k] = 2.0 * PI * (R - h) * (-dd)
                cs_dVdh[k] = A
        else:
            # rigid sphere: lens intersection with the lobe
            Rs = sf_R[s]
            dx = lb_x[l, 0] - sf_x[s, 0]
            dy = lb_x[l, 1] - sf_x[s, 1]
            dz = lb_x[l, 2] - sf_x[s, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d < 1e-12:
                d = 1e-12
            cs_n[k, 0] = dx / d
            cs_n[k, 1] = dy / d
            cs_n[k, 2] = dz / d
            dd = ((lb_v[l, 0] - sf_v[s, 0]) * dx + (lb_v[l, 1] - sf_v[s, 1]) * dy + (lb_v[l, 2] - sf_v[s, 2]) * dz) / d
            if cs_event[k] and (R + Rs - d) > -gap:
                gap = d - R - Rs
            h1, h2, a2, x1, dx1 = lens(d, R, Rs)
            for i in range(3):
                cs_pt[k, i] = lb_x[l, i] - x1 * cs_n[k, i]
            if a2 > 0.0 and d < R + Rs:
                A = PI * a2
                Vg[c] -= cap_volume(h1, R) + cap_volume(h2, Rs)
                dVg[c] -= A * (-dd)
                cs_h[k] = R + Rs - d
                cs_hdot[k] = -dd
                cs_A[k] = A
                # d(pi a^2)/dt with a^2 = R^2 - x1^2
                cs_Adot[k] = -2.0 * PI * x1 * dx1 * dd
                cs_dVdh[k] = A
            px, py, pz = _rigid_velocity(
                vb[b, 0], vb[b, 1], vb[b, 2], wb[b, 0], wb[b, 1], wb[b, 2],
                cs_pt[k, 0] - xb[b, 0], cs_pt[k, 1] - xb[b, 1], cs_pt[k, 2] - xb[b, 2],
            )  # fmt: skip
        # tangential relative velocity at the contact point
        cs_vt[k, 0], cs_vt[k, 1], cs_vt[k, 2] = _tangential(
            lb_v[l, 0], lb_v[l, 1], lb_v[l, 2], px, py, pz, cs_n[k, 0], cs_n[k, 1], cs_n[k, 2]
        )
        if cs_A[k] == 0.0:
            cs_Adot[k] = 0.0
            cs_dVdh[k] = 0.0
    return gap


@njit(cache=True, error_model="numpy")
def stage_lobe_lobe(K, S):
    """Lobes of different bags: each loses its cap beyond the intersection plane."""
    cl_i = K.cl_i
    cl_j = K.cl_j
    lb_R = K.lb_R
    lb_chamber = K.lb_chamber
    lb_x = S.lb_x
    lb_v = S.lb_v
    cl_a2 = S.cl_a2
    cl_u = S.cl_u
    cl_d = S.cl_d
    cl_ddot = S.cl_ddot
    cl_dx1 = S.cl_dx1
    cl_pt = S.cl_pt
    Vg = S.Vg
    dVg = S.dVg
    for k in range(cl_i.shape[0]):
        i1 = cl_i[k]
        i2 = cl_j[k]
        R1 = lb_R[i1]
        R2 = lb_R[i2]
        dx = lb_x[i2, 0] - lb_x[i1, 0]
        dy = lb_x[i2, 1] - lb_x[i1, 1]
        dz = lb_x[i2, 2] - lb_x[i1, 2]
        d2 = dx * dx + dy * dy + dz * dz
        cl_a2[k] = 0.0
        if d2 >= (R1 + R2) * (R1 + R2):
            continue  # apart: no square root (most pairs of a layout are)
        d = math.sqrt(d2)
        if d >= R1 + R2 or d < 1e-9:
            continue
        u0 = dx / d
        u1 = dy / d
        u2 = dz / d
        cl_u[k, 0] = u0
        cl_u[k, 1] = u1
        cl_u[k, 2] = u2
        dd = (lb_v[i2, 0] - lb_v[i1, 0]) * u0 + (lb_v[i2, 1] - lb_v[i1, 1]) * u1 + (lb_v[i2, 2] - lb_v[i1, 2]) * u2
        h1, h2, a2, x1, dx1 = lens(d, R1, R2)
        cl_a2[k] = a2
        cl_d[k] = d
        cl_ddot[k] = dd
        cl_dx1[k] = dx1
        for i in range(3):
            cl_pt[k, i] = lb_x[i1, i] + x1 * cl_u[k, i]
        c1 = lb_chamber[i1]
        c2 = lb_chamber[i2]
        A = PI * a2
        Vg[c1] -= cap_volume(h1, R1)
        Vg[c2] -= cap_volume(h2, R2)
        dVg[c1] += A * dx1 * dd
        dVg[c2] += A * (1.0 - dx1) * dd


@njit(cache=True, error_model="numpy")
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
        if K.dp_shape[j] == 1 and s > 0.0:
            # dome: the front area falls to zero at the design depth (the bag rounds out), V = V_design beyond
            xi = min(s / K.dp_depth[j], 1.0)
            S.Vg[c] += K.dp_Vfold[j] + Af * K.dp_depth[j] * xi * (2.0 - xi)
            dVds = 2.0 * Af * (1.0 - xi)
        elif K.dp_shape[j] == 1:
            S.Vg[c] += K.dp_Vfold[j] + 2.0 * Af * s  # folded deeper than the pack: the start slope continued
            dVds = 2.0 * Af
        else:
            S.Vg[c] += K.dp_Vfold[j] + Af * s  # ch_V0 is 0 for deploying chambers
            dVds = Af
        S.dVg[c] += dVds * sd
        S.dp_s[j] = s
        S.dp_sdot[j] = sd
        S.dp_dVds[j] = dVds


@njit(cache=True, error_model="numpy")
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
    if K.cl_i.shape[0] > 0:
        stage_lobe_lobe(K, S)
    if K.dp_chamber.shape[0] > 0:
        stage_deployment(K, S)


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _table(t, xs, ys, o, n):
    """``np.interp(t, xs[o:o+n], ys[o:o+n])`` without the slices (the same arithmetic, scalar only)."""
    if t <= xs[o]:
        return ys[o]
    last = o + n - 1
    if t >= xs[last]:
        return ys[last]
    lo = o  # xs[lo] <= t < xs[hi]
    hi = last
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= t:
            lo = mid
        else:
            hi = mid
    slope = (ys[hi] - ys[lo]) / (xs[hi] - xs[lo])
    v = slope * (t - xs[lo]) + ys[lo]
    if math.isnan(v):
        v = slope * (t - xs[hi]) + ys[hi]
        if math.isnan(v) and ys[hi] == ys[lo]:
            v = ys[lo]
    return v


@njit(cache=True, error_model="numpy")
def _inflator_flows(t, K, S, cp):
    """Mass and enthalpy flows of the inflators (tabulated; nothing outside the table's times)."""
    for i in range(K.if_chamber.shape[0]):
        c = K.if_chamber[i]
        o = K.if_off[i]
        n = K.if_n[i]
        md = _table(t, K.if_t, K.if_mdot, o, n)
        Tin = _table(t, K.if_t, K.if_T, o, n)
        if t < K.if_t[o] or t > K.if_t[o + n - 1]:
            md = 0.0
        S.if_mdot[i] = md
        S.mdot[c] += md
        S.edot[c] += cp * Tin * md


@njit(cache=True, error_model="numpy")
def stage_flows(t, y, dy, K, S):
    """Orifice, vent and inflator flows; mass and energy balances of the chambers."""
    nb = K.b_mass.shape[0]
    cp = K.gas[0]
    g = K.gas[3]
    pa = K.amb[0]
    Ta = K.amb[1]
    rhoa = K.amb[2]
    qcrit = critical_ratio(g)  # once for every orifice and vent
    for i in range(K.or_a.shape[0]):
        a = K.or_a[i]
        b = K.or_b[i]
        cda = K.or_cda[i] * S.or_cdf[i]
        if S.p[a] >= S.p[b]:
            md = orifice_mdot_q(cda, S.p[a], S.rho[a], S.p[b], g, qcrit)
            h = cp * S.T[a]
        else:
            md = -orifice_mdot_q(cda, S.p[b], S.rho[b], S.p[a], g, qcrit)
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
            md = orifice_mdot_q(cda, S.p[c], S.rho[c], pa, g, qcrit)
            h = cp * S.T[c]
        else:
            md = -orifice_mdot_q(cda, pa, rhoa, S.p[c], g, qcrit)
            h = cp * Ta
        S.vt_mdot[i] = md
        S.mdot[c] -= md
        S.edot[c] -= h * md
    if K.if_chamber.shape[0] > 0:
        _inflator_flows(t, K, S, cp)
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


@njit(cache=True, error_model="numpy")
def _moment(rx, ry, rz, fx, fy, fz):
    """Moment r x f [N m] of a force f [N] at r [m] from a body's centre (as apply_force)."""
    return ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx


@njit(cache=True, error_model="numpy")
def _add_force(F, Tq, xb, b, fx, fy, fz, px, py, pz):
    """apply_force on the workspace arrays (for the few calls per evaluation; loops use _moment inline)."""
    F[b, 0] += fx
    F[b, 1] += fy
    F[b, 2] += fz
    mx, my, mz = _moment(px - xb[b, 0], py - xb[b, 1], pz - xb[b, 2], fx, fy, fz)
    Tq[b, 0] += mx
    Tq[b, 1] += my
    Tq[b, 2] += mz


@njit(cache=True, error_model="numpy")
def _contact_forces(K, S, pa):
    """Pressure force of every lobe-surface contact (and the wrapped skin beyond its depth)."""
    F = S.F
    Tq = S.Tq
    xb = S.xb
    cs_A = S.cs_A
    cs_Fn = S.cs_Fn
    cs_h = S.cs_h
    cs_n = S.cs_n
    cs_pt = S.cs_pt
    sf_F = S.sf_F
    pf = S.pf
    cs_lobe = K.cs_lobe
    cs_surf = K.cs_surf
    lb_chamber = K.lb_chamber
    lb_body = K.lb_body
    sf_body = K.sf_body
    sf_wrap_h = K.sf_wrap_h
    sf_wrap_k = K.sf_wrap_k
    for k in range(cs_lobe.shape[0]):
        cs_Fn[k] = 0.0
        if cs_A[k] == 0.0:
            continue
        l = cs_lobe[k]
        s = cs_surf[k]
        c = lb_chamber[l]
        Fn = (pf[c] - pa) * cs_A[k]
        over = cs_h[k] - sf_wrap_h[s]
        if over > 0.0:
            Fn += sf_wrap_k[s] * over  # the skin wrapped over the surface carries it
        cs_Fn[k] = Fn
        # apply_contact_force: on the lobe's body, the opposite on the surface's, the reaction recorded
        fx = Fn * cs_n[k, 0]
        fy = Fn * cs_n[k, 1]
        fz = Fn * cs_n[k, 2]
        bb = lb_body[l]
        F[bb, 0] += fx
        F[bb, 1] += fy
        F[bb, 2] += fz
        mx, my, mz = _moment(cs_pt[k, 0] - xb[bb, 0], cs_pt[k, 1] - xb[bb, 1], cs_pt[k, 2] - xb[bb, 2], fx, fy, fz)
        Tq[bb, 0] += mx
        Tq[bb, 1] += my
        Tq[bb, 2] += mz
        bb = sf_body[s]
        F[bb, 0] += -fx
        F[bb, 1] += -fy
        F[bb, 2] += -fz
        mx, my, mz = _moment(cs_pt[k, 0] - xb[bb, 0], cs_pt[k, 1] - xb[bb, 1], cs_pt[k, 2] - xb[bb, 2], -fx, -fy, -fz)
        Tq[bb, 0] += mx
        Tq[bb, 1] += my
        Tq[bb, 2] += mz
        sf_F[s, 0] -= fx
        sf_F[s, 1] -= fy
        sf_F[s, 2] -= fz


@njit(cache=True, error_model="numpy")
def _lobe_lobe_forces(K, S, pa):
    F = S.F
    Tq = S.Tq
    xb = S.xb
    cl_a2 = S.cl_a2
    cl_Fn = S.cl_Fn
    cl_dx1 = S.cl_dx1
    cl_u = S.cl_u
    cl_pt = S.cl_pt
    pf = S.pf
    cl_i = K.cl_i
    cl_j = K.cl_j
    lb_chamber = K.lb_chamber
    lb_body = K.lb_body
    for k in range(cl_i.shape[0]):
        cl_Fn[k] = 0.0
        if cl_a2[k] == 0.0:
            continue
        i1 = cl_i[k]
        i2 = cl_j[k]
        c1 = lb_chamber[i1]
        c2 = lb_chamber[i2]
        dx1 = cl_dx1[k]
        Fn = PI * cl_a2[k] * ((pf[c1] - pa) * dx1 + (pf[c2] - pa) * (1.0 - dx1))
        cl_Fn[k] = Fn
        fx = Fn * cl_u[k, 0]
        fy = Fn * cl_u[k, 1]
        fz = Fn * cl_u[k, 2]
        bb = lb_body[i2]
        F[bb, 0] += fx
        F[bb, 1] += fy
        F[bb, 2] += fz
        mx, my, mz = _moment(cl_pt[k, 0] - xb[bb, 0], cl_pt[k, 1] - xb[bb, 1], cl_pt[k, 2] - xb[bb, 2], fx, fy, fz)
        Tq[bb, 0] += mx
        Tq[bb, 1] += my
        Tq[bb, 2] += mz
        bb = lb_body[i1]
        F[bb, 0] += -fx
        F[bb, 1] += -fy
        F[bb, 2] += -fz
        mx, my, mz = _moment(cl_pt[k, 0] - xb[bb, 0], cl_pt[k, 1] - xb[bb, 1], cl_pt[k, 2] - xb[bb, 2], -fx, -fy, -fz)
        Tq[bb, 0] += mx
        Tq[bb, 1] += my
        Tq[bb, 2] += mz


@njit(cache=True, error_model="numpy")
def _tendon_forces(K, S):
    """Tension-only tendons with stiffness factor and damping (set by effects)."""
    F = S.F
    Tq = S.Tq
    xb = S.xb
    mk_x = S.mk_x
    mk_v = S.mk_v
    td_l = S.td_l
    td_ldot = S.td_ldot
    td_u = S.td_u
    td_T = S.td_T
    td_kf = S.td_kf
    td_c = S.td_c
    td_m1 = K.td_m1
    td_m2 = K.td_m2
    td_T0 = K.td_T0
    td_k = K.td_k
    td_l0 = K.td_l0
    mk_body = K.mk_body
    for k in range(td_m1.shape[0]):
        m1 = td_m1[k]
        m2 = td_m2[k]
        dx = mk_x[m2, 0] - mk_x[m1, 0]
        dy = mk_x[m2, 1] - mk_x[m1, 1]
        dz = mk_x[m2, 2] - mk_x[m1, 2]
        L = math.sqrt(dx * dx + dy * dy + dz * dz)
        if L < 1e-12:
            L = 1e-12
        u0 = dx / L
        u1 = dy / L
        u2 = dz / L
        Ld = (mk_v[m2, 0] - mk_v[m1, 0]) * u0 + (mk_v[m2, 1] - mk_v[m1, 1]) * u1 + (mk_v[m2, 2] - mk_v[m1, 2]) * u2
        td_l[k] = L
        td_ldot[k] = Ld
        td_u[k, 0] = u0
        td_u[k, 1] = u1
        td_u[k, 2] = u2
        # tension only: a slack tendon carries nothing, its damper included
        T = td_T0[k] + td_k[k] * td_kf[k] * (L - td_l0[k])
        if T <= 0.0:
            T = 0.0
        else:
            T += td_c[k] * Ld
            if T < 0.0:
                T = 0.0
        td_T[k] = T
        if T > 0.0:
            bb = mk_body[m1]
            F[bb, 0] += T * u0
            F[bb, 1] += T * u1
            F[bb, 2] += T * u2
            mx, my, mz = _moment(
                mk_x[m1, 0] - xb[bb, 0], mk_x[m1, 1] - xb[bb, 1], mk_x[m1, 2] - xb[bb, 2], T * u0, T * u1, T * u2
            )
            Tq[bb, 0] += mx
            Tq[bb, 1] += my
            Tq[bb, 2] += mz
            bb = mk_body[m2]
            F[bb, 0] += -T * u0
            F[bb, 1] += -T * u1
            F[bb, 2] += -T * u2
            mx, my, mz = _moment(
                mk_x[m2, 0] - xb[bb, 0], mk_x[m2, 1] - xb[bb, 1], mk_x[m2, 2] - xb[bb, 2], -T * u0, -T * u1, -T * u2
            )
            Tq[bb, 0] += mx
            Tq[bb, 1] += my
            Tq[bb, 2] += mz


@njit(cache=True, error_model="numpy")
def _deployment_forces(K, S, pa):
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
        _add_force(S.F, S.Tq, S.xb, bf, fx, fy, fz, S.xb[bf, 0], S.xb[bf, 1], S.xb[bf, 2])
        _add_force(S.F, S.Tq, S.xb, bb, -fx, -fy, -fz, S.xb[bb, 0], S.xb[bb, 1], S.xb[bb, 2])


@njit(cache=True, error_model="numpy")
def stage_forces(t, y, K, S):
    """Pressure contact forces, tendon forces and deployment forces on the bodies."""
    pa = K.amb[0]
    _contact_forces(K, S, pa)
    if K.cl_i.shape[0] > 0:
        _lobe_lobe_forces(K, S, pa)
    if K.td_m1.shape[0] > 0:
        _tendon_forces(K, S)
    if K.dp_chamber.shape[0] > 0:
        _deployment_forces(K, S, pa)


@njit(cache=True, error_model="numpy")
def stage_dynamics(t, y, dy, K, S):
    """Newton-Euler equations of the rigid bodies (free, fixed or on one axis)."""
    g = K.grav
    b_mode = K.b_mode
    b_mass = K.b_mass
    b_axis = K.b_axis
    b_inertia = K.b_inertia
    F = S.F
    Tq = S.Tq
    acc = S.acc
    R3 = S.R
    for b in range(b_mass.shape[0]):
        o = body_offset(b)
        for i in range(NB_STATE):
            dy[o + i] = 0.0
        mode = b_mode[b]
        if mode == 1:  # fixed
            for i in range(3):
                acc[b, i] = 0.0
            continue
        m = b_mass[b]
        for i in range(3):
            dy[o + BODY_X + i] = y[o + BODY_V + i]
        if mode == 2:  # translation along one world axis only
            fa = (
                (F[b, 0] / m + g[0]) * b_axis[b, 0]
                + (F[b, 1] / m + g[1]) * b_axis[b, 1]
                + (F[b, 2] / m + g[2]) * b_axis[b, 2]
            )
            for i in range(3):
                acc[b, i] = fa * b_axis[b, i]
                dy[o + BODY_V + i] = fa * b_axis[b, i]
            continue
        for i in range(3):
            a = F[b, i] / m + g[i]
            acc[b, i] = a
            dy[o + BODY_V + i] = a
        # body-frame torque and Euler's equations with principal inertia
        tb0 = R3[b, 0, 0] * Tq[b, 0] + R3[b, 1, 0] * Tq[b, 1] + R3[b, 2, 0] * Tq[b, 2]
        tb1 = R3[b, 0, 1] * Tq[b, 0] + R3[b, 1, 1] * Tq[b, 1] + R3[b, 2, 1] * Tq[b, 2]
        tb2 = R3[b, 0, 2] * Tq[b, 0] + R3[b, 1, 2] * Tq[b, 1] + R3[b, 2, 2] * Tq[b, 2]
        I0 = b_inertia[b, 0]
        I1 = b_inertia[b, 1]
        I2 = b_inertia[b, 2]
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


@njit(cache=True, error_model="numpy")
def stage_record(t, y, K, S, row):
    """Fill one output row (layout: :func:`correlate.sim.assemble.obs_layout`)."""
    grav = K.grav
    acc = S.acc
    j = 0
    for b in range(K.b_mass.shape[0]):
        o = body_offset(b)
        for i in range(3):
            row[j + OBS_SF + i] = acc[b, i] - grav[i]  # specific force (what an accelerometer reads)
            row[j + OBS_V + i] = y[o + BODY_V + i]
            row[j + OBS_X + i] = y[o + BODY_X + i]
        for i in range(4):
            row[j + OBS_Q + i] = y[o + BODY_Q + i]
        j += OBS_BODY
    Sp = S.p
    ST = S.T
    SV = S.V
    Sm = S.m
    for c in range(Sp.shape[0]):
        row[j + OBS_P] = Sp[c]
        row[j + OBS_T] = ST[c]
        row[j + OBS_VOL] = SV[c]
        row[j + OBS_M] = Sm[c]
        j += OBS_CHAMBER
    td_T = S.td_T
    for k in range(td_T.shape[0]):
        row[j] = td_T[k]
        j += 1
    sf_F = S.sf_F
    for s in range(sf_F.shape[0]):
        for i in range(3):
            row[j + i] = sf_F[s, i]
        j += 3
    for src in (S.vt_mdot, S.or_mdot, S.if_mdot):
        for i in range(src.shape[0]):
            row[j] = src[i]
            j += 1
    row[j] = S.gap[0]


@njit(cache=True, error_model="numpy")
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
