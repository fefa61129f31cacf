"""The step loop of the simulator: Dormand-Prince 5(4), a Rosenbrock-W method for stiff phases, events.

Dormand-Prince 5(4) with FSAL, max-norm error control (so that a state whose
error is identically zero never changes the step sequence) and Hairer's
proportional-integral step control; where the problem turns stiff (Hairer's
test, confirmed by the Jacobian's spectral radius) the Rosenbrock-W method
ROS34PW2 with a reused forward-difference Jacobian (docs/simulator.md,
"Stiff phases").  Cubic Hermite dense output at the sample times, and event
location of first contact and separation by bisection on the dense output.

The functions that call the right-hand side (:data:`TEMPLATE_FUNCTIONS`) are
templates: :mod:`correlate.sim.codegen` copies their text (``inspect.getsource``)
into each generated kernel module, after that module's ``rhs`` (the core stages
plus the effect library's hooks), so that numba compiles and caches them
together; the rest of this module is imported from there.  Used from this
module itself they integrate the core equations without effect hooks
(:func:`correlate.sim.kernel.rhs_core`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .borrowed import borrowed
from .kernel import (
    BODY_Q,
    BODY_V,
    BODY_W,
    EV_ALLOW_STIFF,
    EV_CUBIC,
    EV_ERROLD,
    EV_HAD,
    EV_HLU,
    EV_IN,
    EV_JAGE,
    EV_MODE,
    EV_NFEV,
    EV_NJAC,
    EV_NONSTIFF,
    EV_NREJ,
    EV_NSAMPLE,
    EV_NSTIFFSTEPS,
    EV_REJECTED,
    EV_STIFF,
    EV_TC,
    EV_TS,
    EV_TSTOP,
    NB_STATE,
    ST_CHUNK,
    ST_CONTACTS,
    ST_HMIN,
    ST_NAN,
    ST_REBOUND,
    ST_TEND,
    ST_VOLUME,
    stage_record,
)
from .kernel import rhs_core as rhs

#: the functions codegen compiles with each kernel's own ``rhs`` (they call it)
TEMPLATE_FUNCTIONS = (
    "_gap_at",
    "_locate",
    "_first_evaluation",
    "_dp_stages",
    "_jacobian",
    "_w_step",
    "_dp_attempt",
    "_w_attempt",
    "_step_events",
    "_record_samples",
    "_steps",
    "rhs_at",
    "integrate",
)
_CACHE = True  # a generated kernel module sets its own (False when a hook cannot be cached)

# Dormand-Prince 5(4) tableau
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1 = 71.0 / 57600.0
_E3 = -71.0 / 16695.0
_E4 = 71.0 / 1920.0
_E5 = -17253.0 / 339200.0
_E6 = 22.0 / 525.0
_E7 = -1.0 / 40.0


# Rosenbrock-W method ROS34PW2 (Rang and Angermann, BIT 45 (2005) 761-787): 4 stages, order 3 for
# any matrix W in place of the Jacobian (so the Jacobian is reused over many steps), embedded order
# 2, stiffly accurate, L-stable.  Its tableau (alpha, Gamma, b, b_hat) is written below in the
# transformed variables U_i = sum_j Gamma_ij k_j, which need no product with the Jacobian:
#   (I / (h gamma) - J) U_i = f(t + c_i h, y + sum_j a_ij U_j) + sum_j (c_ij / h) U_j + h g_i f_t
#   y1 = y + sum_i m_i U_i,   error = sum_i e_i U_i
# with a = alpha Gamma^-1, c = diag(1/gamma) - Gamma^-1, m = b Gamma^-1, e = (b - b_hat) Gamma^-1.
def _ros34pw2():
    g = 0.435866521508459
    alpha = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [0.87173304301691801, 0.0, 0.0, 0.0],
            [0.84457060015369423, -0.11299064236484185, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    gam = np.array(
        [
            [g, 0.0, 0.0, 0.0],
            [-0.87173304301691801, g, 0.0, 0.0],
            [-0.90338057013044082, 0.054180672388095326, g, 0.0],
            [0.24212380706095346, -1.2232505839045147, 0.54526025533510214, g],
        ]
    )
    b = np.array([0.24212380706095346, -1.2232505839045147, 1.5452602553351020, g])
    bhat = np.array([0.37810903145819369, -0.096042292212423178, 0.5, 0.2179332607542295])
    gi = np.linalg.inv(gam)
    a = alpha @ gi
    c = np.diag(1.0 / np.diag(gam)) - gi
    return g, a, c, b @ gi, (b - bhat) @ gi, alpha.sum(axis=1), gam.sum(axis=1)


_RG, _RA, _RC, _RM, _RE, _RT, _RGS = _ros34pw2()
_RA21 = float(_RA[1, 0])
_RA31, _RA32 = float(_RA[2, 0]), float(_RA[2, 1])
_RA41, _RA42, _RA43 = float(_RA[3, 0]), float(_RA[3, 1]), float(_RA[3, 2])
_RC21 = float(_RC[1, 0])
_RC31, _RC32 = float(_RC[2, 0]), float(_RC[2, 1])
_RC41, _RC42, _RC43 = float(_RC[3, 0]), float(_RC[3, 1]), float(_RC[3, 2])
_RM1, _RM2, _RM3, _RM4 = (float(x) for x in _RM)
_RE1, _RE2, _RE3, _RE4 = (float(x) for x in _RE)
_RT2, _RT3, _RT4 = float(_RT[1]), float(_RT[2]), float(_RT[3])
_RG1, _RG2, _RG3, _RG4 = (float(x) for x in _RGS)
_RG = float(_RG)
del _RA, _RC, _RM, _RE, _RT, _RGS

# stiffness switch.  Hairer's DOPRI5 test estimates h |lambda| from the last two stages of each
# accepted Dormand-Prince step; after _STIFF_N steps above _STIFF_HL (before _NONSTIFF_N steps that
# are not) the Jacobian is evaluated and its spectral radius rho estimated: the Rosenbrock-W method
# takes over while h rho >= _BACK_HL.  Dormand-Prince is stable to h rho of about 3.3 on the negative
# real axis, but its error estimate grows with h rho well before: in the equalisation of chambers
# it settles at h rho = 1.5-2.7 (measured), its steps limited by the stiff mode, not the solution.
# Problems with more than _STIFF_MAX_STATES changing states stay with Dormand-Prince: a
# forward-difference Jacobian costs one right-hand side per state (the 30-DOF Pathfinder model,
# 73 of them, took more evaluations with the switch than without).
_STIFF_HL = 1.0
_STIFF_N = 15
_NONSTIFF_N = 6
_BACK_HL = 1.0
_STIFF_MAX_STATES = 48
_JAC_AGE = 20  # accepted Rosenbrock-W steps before the Jacobian is evaluated again


@njit(cache=_CACHE, error_model="numpy")
def _active_states(K, act):
    """Indices of the states whose derivative is not identically zero (fixed bodies, the attitude of
    bodies on an axis are not); returns their number (the first entries of ``act``)."""
    n = act.shape[0]
    na = 0
    nb = K.b_mass.shape[0]
    for i in range(n):
        b = i // NB_STATE
        if b < nb:
            mode = K.b_mode[b]
            k = i - NB_STATE * b
            if mode == 1 or (mode == 2 and (BODY_Q <= k < BODY_V or k >= BODY_W)):
                continue
        act[na] = i
        na += 1
    return na


@njit(cache=_CACHE, error_model="numpy")
def _lu(a, piv, na):
    """LU factorisation with partial pivoting of ``a[:na, :na]`` in place; False if singular."""
    for k in range(na):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, na):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(na):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, na):
            lik = a[i, k] * inv
            a[i, k] = lik
            if lik != 0.0:
                for j in range(k + 1, na):
                    a[i, j] -= lik * a[k, j]
    return True


@njit(cache=_CACHE, error_model="numpy")
def _lu_solve(a, piv, x, na):
    """Solve with the factors of :func:`_lu`, ``x[:na]`` in place."""
    for k in range(na):
        p = piv[k]
        if p != k:
            tmp = x[k]
            x[k] = x[p]
            x[p] = tmp
    for i in range(na):
        s = x[i]
        for j in range(i):
            s -= a[i, j] * x[j]
        x[i] = s
    for i in range(na - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, na):
            s -= a[i, j] * x[j]
        x[i] = s / a[i, i]


@njit(cache=_CACHE, error_model="numpy")
def _spectral_radius(jac, na, sc, v, w):
    """Power-iteration estimate of the spectral radius of ``jac[:na, :na]`` (scaled by ``sc``)."""
    for i in range(na):
        v[i] = math.cos(1.7 * i + 0.3)  # not ones: conserved totals (mass, energy) make that a null direction
    rho = 0.0
    for _ in range(20):
        nv = 0.0
        nw = 0.0
        for i in range(na):
            s = 0.0
            for j in range(na):
                s += jac[i, j] * sc[j] * v[j]
            w[i] = s / sc[i]
            nv += v[i] * v[i]
            nw += w[i] * w[i]
        if nw == 0.0 or nv == 0.0:
            return 0.0
        rho = math.sqrt(nw / nv)
        nw = math.sqrt(nw)
        for i in range(na):
            v[i] = w[i] / nw
    return rho


@njit(cache=_CACHE, error_model="numpy")
def _stiffness(h, y1, ysti, k6, k7, atol, rtol, n):
    """Hairer's estimate h |lambda| of a Dormand-Prince step: stages 6 and 7 share the time t + h."""
    num = 0.0
    den = 0.0
    for i in range(n):
        sc = atol[i] + rtol * abs(y1[i])
        df = (k7[i] - k6[i]) / sc
        dy = (y1[i] - ysti[i]) / sc
        num += df * df
        den += dy * dy
    if den <= 0.0:
        return 0.0
    return h * math.sqrt(num / den)


@njit(cache=_CACHE, error_model="numpy")
def _hermite(y0, f0, y1, f1, h, th, out):
    h00 = 2.0 * th**3 - 3.0 * th**2 + 1.0
    h10 = th**3 - 2.0 * th**2 + th
    h01 = -2.0 * th**3 + 3.0 * th**2
    h11 = th**3 - th**2
    for i in range(y0.shape[0]):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]


@njit(cache=_CACHE, error_model="numpy")
def _gap_at(t0, h, th, y0, f0, y1, f1, K, S, P, yt, ft):
    _hermite(y0, f0, y1, f1, h, th, yt)
    rhs(t0 + th * h, yt, ft, K, S, P)
    return S.gap[0]


@njit(cache=_CACHE, error_model="numpy")
def _locate(t0, h, y0, f0, y1, f1, K, S, P, yt, ft, want_negative):
    lo = 0.0
    hi = 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        gm = _gap_at(t0, h, mid, y0, f0, y1, f1, K, S, P, yt, ft)
        if (gm < 0.0) == want_negative:
            hi = mid
        else:
            lo = mid
    _hermite(y0, f0, y1, f1, h, hi, yt)
    return t0 + hi * h


_GO = 99  # internal status: carry on


@njit(cache=_CACHE, error_model="numpy")
def _store_row(obs, iout, row):
    for i in range(row.shape[0]):
        obs[iout, i] = row[i]


@njit(cache=_CACHE, error_model="numpy")
def _first_evaluation(t, y, f, K, S, P, ts_out, obs, iout, ev, y_events, row):
    """Derivative at the start, samples at or before it, contact at the start.  Returns (status, iout)."""
    S.flag[0] = 0
    rhs(t, y, f, K, S, P)
    ev[EV_NFEV] = 1.0
    if S.flag[0] == 2:
        return ST_CONTACTS, iout
    if S.flag[0] != 0:
        return ST_VOLUME, iout
    while iout < ts_out.shape[0] and ts_out[iout] <= t:
        stage_record(t, y, K, S, row)
        _store_row(obs, iout, row)
        iout += 1
    ev[EV_IN] = 1.0 if S.gap[0] < 0.0 else 0.0
    ev[EV_HAD] = ev[EV_IN]
    if ev[EV_HAD] > 0.0:
        ev[EV_TC] = t
        for i in range(y.shape[0]):
            y_events[0, i] = y[i]
    return _GO, iout


@njit(cache=_CACHE, error_model="numpy")
def _dp_stages(t, h, y, f, K, S, P, k2, k3, k4, k5, k6, k7, y1, ytmp):
    """The six new stages of one Dormand-Prince step from (t, y) with f = y'(t); y1 the 5th-order solution."""
    n = y.shape[0]
    for i in range(n):
        ytmp[i] = y[i] + h * _A21 * f[i]
    rhs(t + h / 5.0, ytmp, k2, K, S, P)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A31 * f[i] + _A32 * k2[i])
    rhs(t + 3.0 * h / 10.0, ytmp, k3, K, S, P)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A41 * f[i] + _A42 * k2[i] + _A43 * k3[i])
    rhs(t + 4.0 * h / 5.0, ytmp, k4, K, S, P)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A51 * f[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
    rhs(t + 8.0 * h / 9.0, ytmp, k5, K, S, P)
    for i in range(n):
        ytmp[i] = y[i] + h * (_A61 * f[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i] + _A65 * k5[i])
    rhs(t + h, ytmp, k6, K, S, P)
    for i in range(n):
        y1[i] = y[i] + h * (_B1 * f[i] + _B3 * k3[i] + _B4 * k4[i] + _B5 * k5[i] + _B6 * k6[i])
    rhs(t + h, y1, k7, K, S, P)


@njit(cache=_CACHE, error_model="numpy")
def _error_norm(h, y, y1, f, k3, k4, k5, k6, k7, rtol, atol):
    """(max-norm of the scaled error estimate, whether the new state and derivative are finite)."""
    err = 0.0
    for i in range(y.shape[0]):
        e = h * (_E1 * f[i] + _E3 * k3[i] + _E4 * k4[i] + _E5 * k5[i] + _E6 * k6[i] + _E7 * k7[i])
        if not (math.isfinite(y1[i]) and math.isfinite(k7[i])):
            return err, False
        sc = atol[i] + rtol * max(abs(y[i]), abs(y1[i]))
        r = abs(e) / sc
        if r > err:
            err = r
    return err, True


@njit(cache=_CACHE, error_model="numpy")
def _open_vents(t, h, K, S, pprev):
    """Pressure-opened vents: opening time by linear interpolation of the pressure over the step."""
    for iv in range(K.vt_chamber.shape[0]):
        po = K.vt_popen[iv]
        if S.vt_topen[iv] == np.inf and po > 0.0:
            c = K.vt_chamber[iv]
            if S.p[c] >= po:
                dpp = S.p[c] - pprev[c]
                frac = 1.0 if dpp <= 0.0 else (po - pprev[c]) / dpp
                S.vt_topen[iv] = t + min(max(frac, 0.0), 1.0) * h
    for c in range(pprev.shape[0]):
        pprev[c] = S.p[c]


@njit(cache=_CACHE, error_model="numpy")
def _step_events(t, h, y, f, y1, k7, K, S, P, yt, ft, ev, y_events, gap1, tstop, post, stop_on_rebound, eb, ep, eax):
    """First contact, then separation (rebound), inside the accepted step [t, t + h].  Returns tstop [s]."""
    n = y.shape[0]
    if ev[EV_HAD] == 0.0 and gap1 < 0.0:
        tc = _locate(t, h, y, f, y1, k7, K, S, P, yt, ft, True)
        ev[EV_HAD] = 1.0
        ev[EV_IN] = 1.0
        ev[EV_TC] = tc
        for i in range(n):
            y_events[0, i] = yt[i]
    elif ev[EV_IN] > 0.0 and gap1 > 0.0:
        tsep = _locate(t, h, y, f, y1, k7, K, S, P, yt, ft, False)
        ev[EV_IN] = 0.0
        # a separation counts as the rebound only when the impactor moves away
        vrel = 0.0
        for i in range(3):
            vrel += (yt[NB_STATE * eb + BODY_V + i] - yt[NB_STATE * ep + BODY_V + i]) * eax[i]
        if vrel < 0.0:
            ev[EV_TS] = tsep
            for i in range(n):
                y_events[1, i] = yt[i]
            if stop_on_rebound:
                ev[EV_TSTOP] = tsep + post
                if ev[EV_TSTOP] < tstop:
                    tstop = ev[EV_TSTOP]
    elif ev[EV_HAD] > 0.0 and ev[EV_IN] == 0.0 and gap1 < 0.0 and ev[EV_TS] == 0.0:
        ev[EV_IN] = 1.0  # contact again after a bounce of the bag
    return tstop


_NODE_MIN = 3  # samples in a step above which its samples come from the cubic through four rows
_SWITCH_FRAC = 1e-9  # change of a quantity, in its largest magnitude so far, that counts as a switch
_NODE_TOL = 1.0  # Simpson's 3/8 rule's miss of a step's increment allowed for the cubic, in tolerances


@njit(cache=_CACHE, error_model="numpy")
def _cubic_row(nodes, th, obs, iout):
    """Row ``iout`` of ``obs`` from the Lagrange cubic through the rows at 0, 1/3, 2/3 and 1 of a step.

    Written on the differences from the first row, so that a quantity constant over the step (a
    bag at its design volume, a closed vent's zero flow) is that constant exactly.
    """
    a = th - 1.0 / 3.0
    b = th - 2.0 / 3.0
    c = th - 1.0
    w1 = 13.5 * th * b * c
    w2 = -13.5 * th * a * c
    w3 = 4.5 * th * a * b
    for i in range(nodes.shape[1]):
        n0 = nodes[0, i]
        obs[iout, i] = n0 + w1 * (nodes[1, i] - n0) + w2 * (nodes[2, i] - n0) + w3 * (nodes[3, i] - n0)


@njit(cache=_CACHE, error_model="numpy")
def _switches(nodes):
    """Whether a recorded quantity switches on or off inside the step: exactly zero at some of the
    four rows and not at all (a contact force, a vent's flow), or frozen between two neighbouring
    rows and moving elsewhere (a chamber's volume before its lobe touches, a bag at its design
    volume) - a kink that the cubic would round off.  Only a change of more than _SWITCH_FRAC of
    the quantity's largest magnitude so far (``nodes[4]``) counts: an orifice's flow between two
    chambers at equal pressure flickers through zero at 1e-12 of its peak."""
    for i in range(nodes.shape[1]):
        zeros = 0
        lo = nodes[0, i]
        hi = lo
        for k in range(4):
            v = nodes[k, i]
            if v == 0.0:
                zeros += 1
            lo = min(lo, v)
            hi = max(hi, v)
        frozen = nodes[0, i] == nodes[1, i] or nodes[1, i] == nodes[2, i] or nodes[2, i] == nodes[3, i]
        if (0 < zeros < 4 or (frozen and lo != hi)) and hi - lo > _SWITCH_FRAC * nodes[4, i]:
            return True
    return False


@njit(cache=_CACHE, error_model="numpy")
def _record_samples(t, h, tstop, y, f, y1, k7, K, S, P, yt, ft, fa, row, ts_out, obs, iout, nodes, rtol, atol, ev):
    """Output samples inside the accepted step, from the dense output.  Returns the next sample index.

    ``nodes[0]`` and ``nodes[3]`` are the observation rows at the step's start and end.  By default
    each sample is a right-hand side at the Hermite state.  With ``[output] cubic_samples``
    (``ev[EV_CUBIC]``) a step with more than _NODE_MIN samples gets the rows at 1/3 and 2/3 of
    the step (Hermite state, one right-hand side each) and its samples from the cubic through the four rows: two evaluations
    instead of one per sample.  Where the derivative is not smooth inside the step (a lobe's
    contact begins or ends, a vent opens: a kink that a cubic rounds off) the step's samples are a
    right-hand side each, as without the cubic: when a recorded quantity is zero at some of the
    four rows only, or when Simpson's 3/8 rule on the four derivatives misses the step's increment
    ``y1 - y`` by more than _NODE_TOL error tolerances.
    """
    tn = t + h
    m = 0
    while iout + m < ts_out.shape[0] and ts_out[iout + m] <= tn * (1.0 + 1e-15) and ts_out[iout + m] <= tstop:
        m += 1
    if m > _NODE_MIN and ev[EV_CUBIC] > 0.0:
        _hermite(y, f, y1, k7, h, 1.0 / 3.0, yt)
        rhs(t + h / 3.0, yt, fa, K, S, P)
        stage_record(t + h / 3.0, yt, K, S, nodes[1])
        _hermite(y, f, y1, k7, h, 2.0 / 3.0, yt)
        rhs(t + 2.0 * h / 3.0, yt, ft, K, S, P)
        stage_record(t + 2.0 * h / 3.0, yt, K, S, nodes[2])
        ev[EV_NSAMPLE] += 2.0
        smooth = not _switches(nodes)
        for i in range(y.shape[0] if smooth else 0):
            miss = h * 0.125 * (f[i] + 3.0 * fa[i] + 3.0 * ft[i] + k7[i]) - (y1[i] - y[i])
            if not abs(miss) <= _NODE_TOL * (atol[i] + rtol * max(abs(y[i]), abs(y1[i]))):
                smooth = False
                break
        if smooth:
            for _ in range(m):
                _cubic_row(nodes, (ts_out[iout] - t) / h, obs, iout)
                iout += 1
            return iout
    ev[EV_NSAMPLE] += m
    for _ in range(m):
        th = (ts_out[iout] - t) / h
        _hermite(y, f, y1, k7, h, th, yt)
        rhs(ts_out[iout], yt, ft, K, S, P)
        stage_record(ts_out[iout], yt, K, S, row)
        _store_row(obs, iout, row)
        iout += 1
    return iout


@njit(cache=_CACHE, error_model="numpy")
def _jacobian(t, y, f, K, S, P, jac, act, na, atol, rtol, yt, ft, dfdt):
    """Forward-difference Jacobian of the active states (``jac[:na, :na]``) and ``dfdt``, at (t, y) with f = y'."""
    n = y.shape[0]
    for i in range(n):
        yt[i] = y[i]
    for jj in range(na):
        j = act[jj]
        yt[j] = y[j] + 1.4901161193847656e-08 * max(abs(y[j]), atol[j] / rtol)
        d = yt[j] - y[j]  # the increment as represented
        rhs(t, yt, ft, K, S, P)
        for ii in range(na):
            jac[ii, jj] = (ft[act[ii]] - f[act[ii]]) / d
        yt[j] = y[j]
    dt = 1.4901161193847656e-08 * max(abs(t), 1e-3)
    rhs(t + dt, yt, ft, K, S, P)
    for i in range(n):
        dfdt[i] = (ft[i] - f[i]) / dt


@njit(cache=_CACHE, error_model="numpy")
def _w_solve(u, lu, piv, act, na, hg, rb):
    """One stage's solve: ``u`` holds the stage's right-hand side on entry, the stage value on exit.

    The rows of states that never change are zero in the Jacobian: their value is h gamma times
    the right-hand side (zero); the others solve the factored ``I / (h gamma) - J`` of :func:`_lu`."""
    for ii in range(na):
        rb[ii] = u[act[ii]]
    _lu_solve(lu, piv, rb, na)
    for i in range(u.shape[0]):
        u[i] *= hg
    for ii in range(na):
        u[act[ii]] = rb[ii]


@njit(cache=_CACHE, error_model="numpy")
def _w_step(t, h, y, f, K, S, P, lu, piv, act, na, dfdt, u1, u2, u3, u4, ytmp, rb, y1, k7):
    """One ROS34PW2 step from (t, y) with f = y'(t); y1 the solution, k7 = y'(t + h, y1) (as the FSAL stage)."""
    n = y.shape[0]
    hg = h * _RG
    for i in range(n):
        u1[i] = f[i] + h * _RG1 * dfdt[i]
    _w_solve(u1, lu, piv, act, na, hg, rb)
    for i in range(n):
        ytmp[i] = y[i] + _RA21 * u1[i]
    rhs(t + _RT2 * h, ytmp, u2, K, S, P)
    for i in range(n):
        u2[i] += _RC21 / h * u1[i] + h * _RG2 * dfdt[i]
    _w_solve(u2, lu, piv, act, na, hg, rb)
    for i in range(n):
        ytmp[i] = y[i] + _RA31 * u1[i] + _RA32 * u2[i]
    rhs(t + _RT3 * h, ytmp, u3, K, S, P)
    for i in range(n):
        u3[i] += (_RC31 * u1[i] + _RC32 * u2[i]) / h + h * _RG3 * dfdt[i]
    _w_solve(u3, lu, piv, act, na, hg, rb)
    for i in range(n):
        ytmp[i] = y[i] + _RA41 * u1[i] + _RA42 * u2[i] + _RA43 * u3[i]
    rhs(t + _RT4 * h, ytmp, u4, K, S, P)
    for i in range(n):
        u4[i] += (_RC41 * u1[i] + _RC42 * u2[i] + _RC43 * u3[i]) / h + h * _RG4 * dfdt[i]
    _w_solve(u4, lu, piv, act, na, hg, rb)
    for i in range(n):
        y1[i] = y[i] + _RM1 * u1[i] + _RM2 * u2[i] + _RM3 * u3[i] + _RM4 * u4[i]
    rhs(t + h, y1, k7, K, S, P)


@njit(cache=_CACHE, error_model="numpy")
def _w_error(y, y1, k7, u1, u2, u3, u4, rtol, atol):
    """(max-norm of the scaled error estimate of a ROS34PW2 step, whether the new state is finite)."""
    err = 0.0
    for i in range(y.shape[0]):
        if not (math.isfinite(y1[i]) and math.isfinite(k7[i])):
            return err, False
        e = _RE1 * u1[i] + _RE2 * u2[i] + _RE3 * u3[i] + _RE4 * u4[i]
        r = abs(e) / (atol[i] + rtol * max(abs(y[i]), abs(y1[i])))
        if r > err:
            err = r
    return err, True


@njit(cache=_CACHE, error_model="numpy")
def _w_matrix(lu, jac, na, h):
    """``I / (h gamma) - J`` of the active states (factored by :func:`_lu` afterwards)."""
    d = 1.0 / (h * _RG)
    for i in range(na):
        for j in range(na):
            lu[i, j] = -jac[i, j]
        lu[i, i] += d


@njit(cache=_CACHE, error_model="numpy")
def _next_step(h, err, ev):
    """Step size after an accepted Dormand-Prince step with error norm ``err``.

    Hairer's DOPRI5 controller: proportional-integral (``err^-0.17 * err_old^0.04``, which damps
    the accept/reject cycles of the plain ``err^-0.2`` rule), growth at most 5x, and no growth
    right after a rejected attempt."""
    fac = err**0.17 / max(ev[EV_ERROLD], 1e-4) ** 0.04 / 0.9
    fac = min(5.0, max(0.2, fac))
    ev[EV_ERROLD] = max(err, 1e-4)
    h_next = h / fac
    if ev[EV_REJECTED] > 0.0:
        ev[EV_REJECTED] = 0.0
        if h_next > h:
            h_next = h
    return h_next


_RETRY = 98  # internal status: step rejected, try again with the new h


@njit(cache=_CACHE, error_model="numpy")
def _dp_attempt(t, h, hmin, y, f, K, S, P, k2, k3, k4, k5, k6, k7, y1, ytmp, rtol, atol, ev):
    """One Dormand-Prince step attempt: (_GO, h, next h) if accepted, (_RETRY, new h, 0) or (status, h, 0)."""
    S.flag[0] = 0
    _dp_stages(t, h, y, f, K, S, P, k2, k3, k4, k5, k6, k7, y1, ytmp)
    ev[EV_NFEV] += 6.0
    err, finite = _error_norm(h, y, y1, f, k3, k4, k5, k6, k7, rtol, atol)
    if S.flag[0] == 2:
        return ST_CONTACTS, h, 0.0
    if (not finite) or S.flag[0] != 0:
        h *= 0.25
        ev[EV_NREJ] += 1.0
        if h < hmin:
            return ST_NAN if not finite else ST_VOLUME, h, 0.0
        return _RETRY, h, 0.0
    if err > 1.0:
        ev[EV_NREJ] += 1.0
        ev[EV_REJECTED] = 1.0
        return _RETRY, h / min(5.0, err**0.17 / 0.9), 0.0
    # accepted: Hairer's stiffness test (stages 6 and 7 are both at t + h)
    if ev[EV_NONSTIFF] < 0.0:
        pass  # too many states for the Rosenbrock-W method (see _STIFF_MAX_STATES)
    elif _stiffness(h, y1, ytmp, k6, k7, atol, rtol, y.shape[0]) > _STIFF_HL:
        ev[EV_NONSTIFF] = 0.0
        ev[EV_STIFF] += 1.0
        if ev[EV_STIFF] >= _STIFF_N:
            ev[EV_MODE] = 1.0
            ev[EV_STIFF] = 0.0
            ev[EV_JAGE] = -1.0
    else:
        ev[EV_NONSTIFF] += 1.0
        if ev[EV_NONSTIFF] >= _NONSTIFF_N:
            ev[EV_STIFF] = 0.0
    return _GO, h, _next_step(h, err, ev)


@njit(cache=_CACHE, error_model="numpy")
def _w_attempt(
    t, h, hmin, y, f, K, S, P, u1, u2, u3, u4, k7, y1, ytmp, yt, ft, dfdt, rb, sc, jac, lu, act, piv, na, rtol, atol, ev
):
    """One Rosenbrock-W step attempt, as :func:`_dp_attempt`; evaluates the Jacobian when due."""
    if ev[EV_JAGE] < 0.0:
        _jacobian(t, y, f, K, S, P, jac, act, na, atol, rtol, yt, ft, dfdt)
        ev[EV_NFEV] += na + 1.0
        ev[EV_NJAC] += 1.0
        ev[EV_JAGE] = 0.0
        ev[EV_HLU] = -1.0
        for ii in range(na):
            sc[ii] = atol[act[ii]] + rtol * abs(y[act[ii]])
        if h * _spectral_radius(jac, na, sc, yt, ft) < _BACK_HL:
            ev[EV_MODE] = 0.0  # not stiff at this step size: Dormand-Prince again
            ev[EV_STIFF] = 0.0
            ev[EV_NONSTIFF] = 0.0
            return _RETRY, h, 0.0
    if h != ev[EV_HLU]:
        _w_matrix(lu, jac, na, h)
        ev[EV_HLU] = h
        if not _lu(lu, piv, na):
            ev[EV_HLU] = -1.0
            ev[EV_NREJ] += 1.0
            h *= 0.25
            return (ST_HMIN if h < hmin else _RETRY), h, 0.0
    S.flag[0] = 0
    _w_step(t, h, y, f, K, S, P, lu, piv, act, na, dfdt, u1, u2, u3, u4, ytmp, rb, y1, k7)
    ev[EV_NFEV] += 4.0
    err, finite = _w_error(y, y1, k7, u1, u2, u3, u4, rtol, atol)
    if S.flag[0] == 2:
        return ST_CONTACTS, h, 0.0
    if (not finite) or S.flag[0] != 0 or err > 1.0:
        ev[EV_NREJ] += 1.0
        if ev[EV_JAGE] > 0.0 and not (err <= 5.0):
            ev[EV_JAGE] = -1.0  # a large error with an old Jacobian: the Jacobian may be what failed
        if (not finite) or S.flag[0] != 0:
            h *= 0.25
            if h < hmin:
                return ST_NAN if not finite else ST_VOLUME, h, 0.0
            return _RETRY, h, 0.0
        h *= max(0.2, 0.9 * err ** (-1.0 / 3.0))
        ev[EV_REJECTED] = 1.0
        return (ST_HMIN if h < hmin else _RETRY), h, 0.0
    ev[EV_NSTIFFSTEPS] += 1.0
    ev[EV_JAGE] += 1.0
    if ev[EV_JAGE] >= _JAC_AGE:
        ev[EV_JAGE] = -1.0
    fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** (-1.0 / 3.0)))
    if ev[EV_REJECTED] > 0.0:
        ev[EV_REJECTED] = 0.0
        fac = min(fac, 1.0)  # no growth right after a rejected attempt
    return _GO, h, (h if 1.0 <= fac <= 1.2 else h * fac)  # a small change keeps the factored matrix


@njit(cache=_CACHE, nogil=True, error_model="numpy")  # run_many: variants integrate in parallel threads
def integrate(
    y,
    f,
    t,
    t_end,
    h,
    K,
    S,
    P,
    rtol,
    atol,
    hmax,
    max_steps,
    ts_out,
    obs,
    iout,
    ev,
    y_events,
    post,
    stop_on_rebound,
    eb,
    ep,
    eax,
):
    """Advance from t to t_end (or the end of the rebound).

    Returns (status, t, h, iout, nsteps); ``y``, ``f``, ``obs``, ``ev`` and ``y_events`` are updated in
    place, so a call that returns ``ST_CHUNK`` (step budget used up) is resumed by calling again.
    This entry allocates the stage arrays and holds them (and its arguments) for the whole call;
    :func:`_steps` works on borrowed views of them, which numba does not reference-count.
    """
    n = y.shape[0]
    work = np.empty((13, n))  # k2 .. k7, yt, ft, y1, ytmp; Rosenbrock-W: dfdt, solve buffer, scales
    row = np.empty(obs.shape[1])
    nodes = np.zeros((5, obs.shape[1]))  # observation rows at 0, 1/3, 2/3, 1 of a step; largest magnitudes
    pprev = np.empty(K.ch_V0.shape[0])
    mats = np.empty((2, n, n))  # Jacobian, factored iteration matrix (Rosenbrock-W)
    iwork = np.empty((2, n), dtype=np.int64)  # active states, pivots
    return _steps(
        borrowed(y),
        borrowed(f),
        t,
        t_end,
        h,
        K,
        S,
        borrowed(P),
        rtol,
        borrowed(atol),
        hmax,
        max_steps,
        borrowed(ts_out),
        borrowed(obs),
        iout,
        borrowed(ev),
        borrowed(y_events),
        post,
        stop_on_rebound,
        eb,
        ep,
        borrowed(eax),
        work,
        row,
        nodes,
        pprev,
        mats,
        iwork,
    )


@njit(cache=_CACHE, error_model="numpy")
def rhs_at(t, y, dy, K, S, P):
    """The right-hand side called from Python (:mod:`correlate.sim.evaluate`): the arrays borrowed,
    as the integrator passes them, so that ``rhs`` is compiled once."""
    rhs(t, borrowed(y), borrowed(dy), K, S, borrowed(P))


@njit(cache=_CACHE, error_model="numpy")
def _steps(
    y,
    f,
    t,
    t_end,
    h,
    K,
    S,
    P,
    rtol,
    atol,
    hmax,
    max_steps,
    ts_out,
    obs,
    iout,
    ev,
    y_events,
    post,
    stop_on_rebound,
    eb,
    ep,
    eax,
    work_owner,
    row_owner,
    nodes_owner,
    pprev_owner,
    mats_owner,
    iwork_owner,
):
    """The step loop of :func:`integrate` (which owns the work arrays while this runs).

    Dormand-Prince steps while the problem is not stiff; after _STIFF_N steps at its stability
    limit (Hairer's test), ROS34PW2 steps with a Jacobian reused over up to _JAC_AGE steps, until
    that method's step times the Jacobian's spectral radius is small again.  Both give the state
    and derivative at the step's end, so events and samples (Hermite dense output) are the same code.
    """
    n = y.shape[0]
    work = borrowed(work_owner)
    k2 = borrowed(work[0])
    k3 = borrowed(work[1])
    k4 = borrowed(work[2])
    k5 = borrowed(work[3])
    k6 = borrowed(work[4])
    k7 = borrowed(work[5])
    yt = borrowed(work[6])
    ft = borrowed(work[7])
    y1 = borrowed(work[8])
    ytmp = borrowed(work[9])
    dfdt = borrowed(work[10])
    rb = borrowed(work[11])
    sc = borrowed(work[12])
    row = borrowed(row_owner)
    nodes = borrowed(nodes_owner)
    pprev = borrowed(pprev_owner)
    jac = borrowed(mats_owner[0])
    lu = borrowed(mats_owner[1])
    act = borrowed(iwork_owner[0])
    piv = borrowed(iwork_owner[1])
    na = _active_states(K, act)
    if na > _STIFF_MAX_STATES or ev[EV_ALLOW_STIFF] == 0.0:
        ev[EV_NONSTIFF] = -1.0  # never switches
    ev[EV_JAGE] = -1.0  # the Jacobian is evaluated on entering the stiff method (and on a resumed call)
    nsteps = 0
    hmin = 1e-14 * max(1.0, abs(t_end))
    if ev[EV_NFEV] == 0.0:
        status, iout = _first_evaluation(t, y, f, K, S, P, ts_out, obs, iout, ev, y_events, row)
        if status != _GO:
            return status, t, h, iout, nsteps
    elif ev[EV_CUBIC] > 0.0:
        rhs(t, y, ft, K, S, P)  # a resumed call: S at the start for the first step's row (cubic samples)
    stage_record(t, y, K, S, nodes[0])
    for c in range(pprev.shape[0]):
        pprev[c] = S.p[c]
    tstop = t_end
    if ev[EV_TSTOP] > 0.0 and ev[EV_TSTOP] < tstop:
        tstop = ev[EV_TSTOP]
    while nsteps < max_steps:
        if t >= tstop * (1.0 - 1e-15):
            if ev[EV_TSTOP] > 0.0 and tstop == ev[EV_TSTOP]:
                return ST_REBOUND, t, h, iout, nsteps
            return ST_TEND, t, h, iout, nsteps
        if h > hmax:
            h = hmax
        if t + h > tstop:
            h = tstop - t
        if h < hmin:
            return ST_HMIN, t, h, iout, nsteps
        if ev[EV_MODE] == 0.0:
            code, h, h_next = _dp_attempt(t, h, hmin, y, f, K, S, P, k2, k3, k4, k5, k6, k7, y1, ytmp, rtol, atol, ev)
        else:
            code, h, h_next = _w_attempt(
                t, h, hmin, y, f, K, S, P, k2, k3, k4, k5, k7, y1, ytmp, yt, ft, dfdt, rb, sc, jac, lu, act, piv,
                na, rtol, atol, ev,
            )  # fmt: skip
        if code == _RETRY:
            continue
        if code != _GO:
            return code, t, h, iout, nsteps
        # accepted step [t, t + h]; S holds the state at t + h (FSAL stage)
        nsteps += 1
        gap1 = S.gap[0]
        stage_record(t + h, y1, K, S, nodes[3])
        for i in range(nodes.shape[1]):
            nodes[4, i] = max(nodes[4, i], abs(nodes[3, i]), abs(nodes[0, i]))
        _open_vents(t, h, K, S, pprev)
        tstop = _step_events(
            t, h, y, f, y1, k7, K, S, P, yt, ft, ev, y_events, gap1, tstop, post, stop_on_rebound, eb, ep, eax
        )
        iout = _record_samples(
            t, h, tstop, y, f, y1, k7, K, S, P, yt, ft, k2, row, ts_out, obs, iout, nodes, rtol, atol, ev
        )
        for i in range(n):
            y[i] = y1[i]
            f[i] = k7[i]
        for i in range(nodes.shape[1]):
            nodes[0, i] = nodes[3, i]
        t = t + h
        h = h_next
    return ST_CHUNK, t, h, iout, nsteps
