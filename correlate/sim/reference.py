"""Reference solution: the same equations with a plain-Python right-hand side and scipy.

``solve_reference(prob)`` integrates the problem with
:func:`scipy.integrate.solve_ivp` (DOP853 by default) using a right-hand side
made of the *Python* versions of the kernel stages and effect hooks (their
``py_func``, with every numba helper they call swapped for its Python
version, so nothing in the loop is compiled).  It locates first contact and
separation with solve_ivp's event detection instead of the kernel's own.

Two uses: the speed baseline of bench/bench_simulate.py ("a straightforward
solve_ivp implementation with a Python right-hand side"), and a check of the
fast kernel's integrator, dense output and event location (tests/sim).  The
equations themselves are checked independently against closed forms in the
tests (cap and lens geometry, orifice flow, energy balance, adiabatic stroke).
"""

from __future__ import annotations

import math
import types

import numpy as np
from scipy.integrate import solve_ivp

from . import kernel as kn
from .assemble import Problem

_PY_CACHE: dict[int, object] = {}


def _pythonise(fn, _seen=None):
    """A pure-Python copy of a numba function whose numba callees are pure Python too."""
    py = getattr(fn, "py_func", fn)
    key = id(py)
    if key in _PY_CACHE:
        return _PY_CACHE[key]
    g = dict(py.__globals__)
    new = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    _PY_CACHE[key] = new
    for name in py.__code__.co_names:
        obj = g.get(name)
        if obj is not None and hasattr(obj, "py_func"):
            g[name] = _pythonise(obj)
    return new


def python_rhs(prob: Problem):
    """(rhs(t, y) -> dy, workspace namedtuple) in pure Python for ``prob``."""
    K = prob.K
    S, _ = prob.workspace()
    P = prob.P
    st = {
        name: _pythonise(getattr(kn, name))
        for name in (
            "stage_kinematics",
            "stage_geometry",
            "stage_gas_state",
            "stage_flows",
            "stage_forces",
            "stage_dynamics",
        )
    }
    hooks = {ph: [] for ph in ("geometry", "gas", "forces")}
    for i, cls in enumerate(prob.library):
        if K.eff_active[i]:
            for ph, fn in cls.hooks().items():
                hooks[ph].append((_pythonise(fn), int(K.eff_poff[i]), int(K.eff_soff[i])))

    def rhs(t, y):
        dy = np.zeros_like(y)
        st["stage_kinematics"](t, y, K, S)
        st["stage_geometry"](t, y, K, S)
        for fn, po, so in hooks["geometry"]:
            fn(t, y, dy, K, S, P, po, so)
        st["stage_gas_state"](t, y, K, S)
        for fn, po, so in hooks["gas"]:
            fn(t, y, dy, K, S, P, po, so)
        st["stage_flows"](t, y, dy, K, S)
        st["stage_forces"](t, y, K, S)
        for fn, po, so in hooks["forces"]:
            fn(t, y, dy, K, S, P, po, so)
        st["stage_dynamics"](t, y, dy, K, S)
        return dy

    return rhs, S


def _body_velocity(y, b):
    o = kn.NB_STATE * b + kn.BODY_V
    return y[o : o + 3]


def solve_reference(prob: Problem, *, t_end: float | None = None, rtol: float = 1e-8, method: str = "DOP853"):
    """Integrate with solve_ivp.

    Returns
    -------
    dict with ``t`` (accepted times), ``y`` (states), ``t_contact``,
    ``y_contact``, ``t_separation``, ``y_separation`` (None when absent) and
    ``nfev``.
    """
    cfg = prob.config
    rhs, S = python_rhs(prob)
    t_end = float(t_end if t_end is not None else cfg.end.t_end)
    if prob.K.vt_popen.size and np.any(prob.K.vt_popen > 0):
        raise NotImplementedError("the reference does not model pressure-opened vents")

    def gap(t, y):
        rhs(t, y)
        return S.gap[0]

    y0 = prob.y0.copy()
    out = {"t_contact": None, "y_contact": None, "t_separation": None, "y_separation": None, "nfev": 0}
    ts, ys = [0.0], [y0[:, None]]
    # phase 1: until first contact (if not already in contact)
    t = 0.0
    if gap(0.0, y0) >= 0:
        ev = gap
        ev.terminal, ev.direction = True, -1
        sol = solve_ivp(
            rhs, (0.0, t_end), y0, method=method, rtol=rtol, atol=prob.atol, events=ev, max_step=cfg.solver.hmax or 1e-3
        )
        out["nfev"] += sol.nfev
        ts.extend(sol.t[1:])
        ys.append(sol.y[:, 1:])
        t, y0 = sol.t[-1], sol.y[:, -1].copy()
        if sol.status == 1:
            out["t_contact"], out["y_contact"] = t, y0.copy()
    else:
        out["t_contact"], out["y_contact"] = 0.0, y0.copy()
    # phase 2: until separation while moving away
    if out["t_contact"] is not None and t < t_end:
        imp = cfg.impact
        from .simulate import impact_axis

        eb = prob.body_index[imp.body]
        ep = prob.body_index[imp.payload or cfg.bag(imp.bag).body or "world"]
        ax = impact_axis(prob)

        def ev2(t, y):
            g = gap(t, y)
            vrel = (_body_velocity(y, eb) - _body_velocity(y, ep)) @ ax
            return g if vrel < 0 else min(g, -1e-12)

        ev2.terminal, ev2.direction = True, 1
        sol = solve_ivp(
            rhs, (t, t_end), y0, method=method, rtol=rtol, atol=prob.atol, events=ev2, max_step=cfg.solver.hmax or 1e-3
        )
        out["nfev"] += sol.nfev
        ts.extend(sol.t[1:])
        ys.append(sol.y[:, 1:])
        if sol.status == 1:
            out["t_separation"], out["y_separation"] = sol.t[-1], sol.y[:, -1].copy()
    out["t"] = np.asarray(ts)
    out["y"] = np.concatenate(ys, axis=1)
    if not np.all(np.isfinite(out["y"])) or math.isnan(out["t"][-1]):
        raise FloatingPointError("reference solution is not finite")
    return out
