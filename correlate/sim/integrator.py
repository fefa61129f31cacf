"""The step loop of the simulator: Dormand-Prince 5(4) with dense output and impact events.

Dormand-Prince 5(4) with FSAL, max-norm error control (so that a state whose
error is identically zero never changes the step sequence), cubic Hermite
dense output at the sample times, and event location of first contact and
separation by bisection on the dense output.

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

from .kernel import (
    BODY_V,
    EV_HAD,
    EV_IN,
    EV_NFEV,
    EV_NREJ,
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
from .structs import borrowed

#: the functions codegen compiles with each kernel's own ``rhs`` (they call it)
TEMPLATE_FUNCTIONS = (
    "_gap_at",
    "_locate",
    "_first_evaluation",
    "_dp_stages",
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


@njit(cache=_CACHE, error_model="numpy")
def _record_samples(t, h, tstop, y, f, y1, k7, K, S, P, yt, ft, row, ts_out, obs, iout):
    """Output samples inside the accepted step, from the dense output.  Returns the next sample index."""
    tn = t + h
    while iout < ts_out.shape[0] and ts_out[iout] <= tn * (1.0 + 1e-15) and ts_out[iout] <= tstop:
        th = (ts_out[iout] - t) / h
        _hermite(y, f, y1, k7, h, th, yt)
        rhs(ts_out[iout], yt, ft, K, S, P)
        stage_record(ts_out[iout], yt, K, S, row)
        _store_row(obs, iout, row)
        iout += 1
    return iout


@njit(cache=_CACHE, error_model="numpy")
def _next_step(h, err):
    """Step size after an accepted step with error norm ``err`` (growth at most 5x)."""
    fac = 0.9 * err ** (-0.2) if err > 0.0 else 5.0
    if fac > 5.0:
        fac = 5.0
    return h * fac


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
    work = np.empty((10, n))  # k2 .. k7, yt, ft, y1, ytmp
    row = np.empty(obs.shape[1])
    pprev = np.empty(K.ch_V0.shape[0])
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
        pprev,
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
    pprev_owner,
):
    """The step loop of :func:`integrate` (which owns the work arrays while this runs)."""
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
    row = borrowed(row_owner)
    pprev = borrowed(pprev_owner)
    nsteps = 0
    hmin = 1e-14 * max(1.0, abs(t_end))
    if ev[EV_NFEV] == 0.0:
        status, iout = _first_evaluation(t, y, f, K, S, P, ts_out, obs, iout, ev, y_events, row)
        if status != _GO:
            return status, t, h, iout, nsteps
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
        S.flag[0] = 0
        _dp_stages(t, h, y, f, K, S, P, k2, k3, k4, k5, k6, k7, y1, ytmp)
        ev[EV_NFEV] += 6.0
        err, finite = _error_norm(h, y, y1, f, k3, k4, k5, k6, k7, rtol, atol)
        if S.flag[0] == 2:
            return ST_CONTACTS, t, h, iout, nsteps
        if (not finite) or S.flag[0] != 0:
            h *= 0.25
            ev[EV_NREJ] += 1.0
            if h < hmin:
                return ST_NAN if not finite else ST_VOLUME, t, h, iout, nsteps
            continue
        if err > 1.0:
            fac = 0.9 * err ** (-0.2)
            if fac < 0.2:
                fac = 0.2
            h *= fac
            ev[EV_NREJ] += 1.0
            continue
        # accepted step [t, t + h]; S holds the state at t + h (FSAL stage)
        nsteps += 1
        gap1 = S.gap[0]
        _open_vents(t, h, K, S, pprev)
        tstop = _step_events(
            t, h, y, f, y1, k7, K, S, P, yt, ft, ev, y_events, gap1, tstop, post, stop_on_rebound, eb, ep, eax
        )
        iout = _record_samples(t, h, tstop, y, f, y1, k7, K, S, P, yt, ft, row, ts_out, obs, iout)
        for i in range(n):
            y[i] = y1[i]
            f[i] = k7[i]
        t = t + h
        h = _next_step(h, err)
    return ST_CHUNK, t, h, iout, nsteps
