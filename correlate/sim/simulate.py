"""``simulate(config, model)`` -> Run, with channels named as the measurements.

Parameters of one flat namespace (see docs/simulator.md):

- ``"<effect>.<param>"`` -- an effect parameter of the model (``"heat_loss.h"``);
- ``"config.<key path>"`` -- any numeric value of the configuration, list
  entries by name (``"config.vents.vent1.area"``, ``"config.impact.speed"``,
  ``"config.layout.tendon_EA"``, ``"config.bodies.plate.velocity.2"``).

``overrides={...}`` takes both kinds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..constants import G0
from ..data import Channel, Run, Scalar
from ..errors import ParameterError, SolverError
from . import kernel as kn
from .assemble import Problem, assemble
from .codegen import kernel_for
from .config import Config, list_presets, load_config  # noqa: F401  (re-exported)
from .model import Model

_WARM: set[int] = set()

_STATUS_TEXT = {
    kn.ST_NAN: "the solution became non-finite (NaN or overflow)",
    kn.ST_HMIN: "the step size fell below its minimum (stiff or discontinuous equations)",
    kn.ST_VOLUME: "a chamber volume or gas mass collapsed to zero or below",
    kn.ST_CONTACTS: "more rocks touch one lobe at once than surfaces.<name>.max_rock_contacts allows",
}


def default_model(cfg: Config) -> Model:
    """The baseline model of a configuration: by its name's family, else the core model."""
    if cfg.name.startswith("afrl"):
        return Model.named("afrl-correlated")
    if cfg.name.startswith("pathfinder"):
        return Model.named("pathfinder-baseline")
    return Model.named("core")


def resolve_model(cfg: Config, model: Model | str | None) -> Model:
    if model is None:
        return default_model(cfg)
    if isinstance(model, str):
        return Model.named(model)
    return model


def split_overrides(overrides: Mapping[str, Any] | None) -> tuple[dict, dict]:
    """(configuration overrides, effect parameter overrides) of the flat namespace."""
    cfg, eff = {}, {}
    for k, v in (overrides or {}).items():
        if k.startswith("config."):
            cfg[k] = v
        elif "." in k:
            eff[k] = v
        else:
            raise ParameterError(
                f"parameter name {k!r} has no namespace",
                source="overrides",
                field=f"parameter '{k}'",
                expected="'config.<key path>' or '<effect>.<parameter>'",
            )
    return cfg, eff


def assemble_problem(config_or_name, model: Model | str | None = None, *, overrides=None) -> Problem:
    """Load, override and assemble (no integration): the low-level :class:`Problem`.

    :func:`correlate.sim.prepare` is the same once, for many runs.
    """
    cfg_over, eff_over = split_overrides(overrides)
    cfg = load_config(config_or_name, cfg_over)
    model = resolve_model(cfg, model)
    if eff_over:
        model = model.with_params(**eff_over)
    return assemble(cfg, model)


def integrate(prob: Problem, *, t_end: float | None = None, sample_rate: float | None = None):
    """Run the kernel; returns (times, obs rows, event array, event states, stats)."""
    cfg = prob.config
    mod = kernel_for(prob.library)
    t_end = float(t_end if t_end is not None else cfg.end.t_end)
    fs = float(sample_rate if sample_rate is not None else cfg.output.sample_rate)
    if not (t_end > 0 and fs > 0 and math.isfinite(t_end) and math.isfinite(fs)):
        raise ParameterError(
            "t_end and sample_rate must be positive", source=cfg.name, expected="t_end > 0 [s], sample_rate > 0 [Hz]"
        )
    # a pre-contact lead starts the record (and the integration) at t = -lead; contact stays at t = 0
    lead = float(cfg.impact.lead) if cfg.impact is not None else 0.0
    n_out = int(math.floor((t_end + lead) * fs + 1e-9)) + 1
    if n_out > 5_000_000:
        raise ParameterError(
            f"{n_out} output samples requested",
            source=cfg.name,
            field="parameter 'sample_rate'",
            expected="at most 5 million samples per channel",
        )
    ts = np.arange(n_out, dtype=np.float64) / fs - lead
    obs = np.zeros((n_out, prob.n_obs))
    _, S = prob.workspace()
    y = prob.y0.copy()
    f = np.zeros_like(y)
    ev = np.zeros(kn.EV_SIZE)
    ev[kn.EV_CUBIC] = 1.0 if cfg.output.cubic_samples else 0.0
    ev[kn.EV_ALLOW_STIFF] = 1.0 if cfg.solver.stiff else 0.0
    yev = np.full((2, y.size), np.nan)
    hmax = cfg.solver.hmax if cfg.solver.hmax is not None else min(1e-3, 0.5 * t_end)
    h = min(1e-5, hmax)
    t = -lead
    iout = 0
    steps = 0
    if cfg.impact is not None:
        eb = prob.body_index[cfg.impact.body]
        ep = prob.body_index[cfg.impact.payload or cfg.bag(cfg.impact.bag).body or "world"]
        eax = impact_axis(prob)
    else:
        eb, ep, eax = 0, 0, np.zeros(3)
    fresh = id(mod) not in _WARM
    t0 = t_start = time.perf_counter()
    was_fresh = fresh
    chunk = min(20000, cfg.solver.max_steps)
    while True:
        status, t, h, iout, n = mod.integrate(
            y,
            f,
            t,
            t_end,
            h,
            prob.Kr,
            S,
            prob.P,
            cfg.solver.rtol,
            prob.atol,
            hmax,
            chunk,
            ts,
            obs,
            iout,
            ev,
            yev,
            cfg.end.post,
            cfg.end.rebound and cfg.impact is not None,
            eb,
            ep,
            eax,
        )
        steps += n
        if fresh:  # the first call compiled the kernel: do not count that against the wall-time cap
            _WARM.add(id(mod))
            fresh = False
            t0 = time.perf_counter()
        if status != kn.ST_CHUNK:
            break
        wall = time.perf_counter() - t0
        if steps >= cfg.solver.max_steps:
            raise SolverError(
                f"no result after {steps} steps (t = {t:.6g} s of {t_end:g} s)",
                source=cfg.source or cfg.name,
                field="solver.max_steps",
                expected="a configuration that is not this stiff, or a larger max_steps",
            )
        if wall > cfg.solver.max_wall_time:
            raise SolverError(
                f"no result after {wall:.1f} s wall time (t = {t:.6g} s of {t_end:g} s)",
                source=cfg.source or cfg.name,
                field="solver.max_wall_time",
                expected="a configuration that is not this stiff, or a larger max_wall_time",
            )
    if status < 0:
        raise SolverError(
            f"{_STATUS_TEXT.get(status, 'solver failure')} at t = {t:.6g} s",
            source=cfg.source or cfg.name,
            field=f"model {prob.model.name!r}",
            expected="physically possible parameters (check masses, volumes, areas, stiffness)",
        )
    ts = ts[:iout]
    obs = obs[:iout]
    if not np.all(np.isfinite(obs)):
        raise SolverError(
            "non-finite output samples", source=cfg.source or cfg.name, expected="physically possible parameters"
        )
    stats = {
        "steps": steps,
        "rhs_evaluations": int(ev[kn.EV_NFEV]),
        "rejected": int(ev[kn.EV_NREJ]),
        "stiff_steps": int(ev[kn.EV_NSTIFFSTEPS]),  # Rosenbrock-W steps (integrator._steps)
        "jacobians": int(ev[kn.EV_NJAC]),
        "sample_evaluations": int(ev[kn.EV_NSAMPLE]),  # right-hand sides for output samples
        "t_final": t,
        "status": "rebound" if status == kn.ST_REBOUND else "t_end",
        "wall_time_s": time.perf_counter() - t_start,
        "compiled_or_loaded_kernel": was_fresh,
    }
    return ts, obs, ev, yev, stats


# --------------------------------------------------------------------------
# channels
# --------------------------------------------------------------------------


def _body_cols(prob, obs, name):
    b = prob.body_index[name]
    o = prob.obs_offsets["body"] + kn.OBS_BODY * b
    return (
        obs[:, o + kn.OBS_SF : o + kn.OBS_SF + 3],
        obs[:, o + kn.OBS_V : o + kn.OBS_V + 3],
        obs[:, o + kn.OBS_X : o + kn.OBS_X + 3],
        obs[:, o + kn.OBS_Q : o + kn.OBS_Q + 4],
    )


def _state_block(y, b, offset, n=3):
    """States ``offset .. offset + n`` of body ``b``'s block of a state vector (kernel.BODY_*)."""
    o = kn.NB_STATE * b + offset
    return y[o : o + n]


def _to_body_frame(vec, quats):
    """Rotate world vectors into the body frames given by unit quaternions (w, x, y, z), row by row."""
    q = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return np.einsum("nji,nj->ni", R, vec)


def _project(vec, axis):
    if axis is None:
        return np.linalg.norm(vec, axis=1)
    a = np.asarray(axis, dtype=float)
    return vec @ (a / np.linalg.norm(a))


def impact_axis(prob) -> np.ndarray:
    """World direction of the impact: the impact body's travel (toward the bag)."""
    cfg = prob.config
    imp = cfg.impact
    if imp.direction is not None:
        d = np.asarray(imp.direction, dtype=float)
    else:
        d = np.asarray(cfg.body(imp.body).velocity, dtype=float)
        if np.linalg.norm(d) == 0:
            d = -np.asarray(cfg.gravity, dtype=float)
    return d / np.linalg.norm(d)


def stroke_series(prob, obs, y_contact) -> np.ndarray:
    """Approach of the impact body to the payload since first contact, along the impact axis [m]."""
    cfg = prob.config
    imp = cfg.impact
    payload = imp.payload or cfg.bag(imp.bag).body or imp.body
    ax = impact_axis(prob)
    _, _, xi, _ = _body_cols(prob, obs, imp.body)
    _, _, xp, _ = _body_cols(prob, obs, payload)
    sep = (xp - xi) @ ax
    if y_contact is None or not np.all(np.isfinite(y_contact)):
        return np.zeros(obs.shape[0])
    bi, bp = prob.body_index[imp.body], prob.body_index[payload]
    sep0 = (_state_block(y_contact, bp, kn.BODY_X) - _state_block(y_contact, bi, kn.BODY_X)) @ ax
    s = sep0 - sep
    return s


def build_channels(prob: Problem, ts, obs, ev, yev) -> list[Channel]:
    cfg = prob.config
    dt = 1.0 / cfg.output.sample_rate if len(ts) < 2 else float(ts[1] - ts[0])
    chans = []
    specs = list(cfg.channels) or default_channels(cfg)
    ycontact = yev[0] if ev[kn.EV_HAD] > 0 else None
    for spec in specs:
        kind = spec.kind
        meta: dict[str, Any] = {"source": "simulation", "history": []}
        if kind in ("specific_force", "velocity", "displacement"):
            sf, v, x, q = _body_cols(prob, obs, spec.body)
            vec = {"specific_force": sf, "velocity": v, "displacement": x}[kind]
            if spec.frame == "body":
                vec = _to_body_frame(vec, q)
            vals = _project(vec, spec.axis)
            quantity = {"specific_force": "acceleration", "velocity": "velocity", "displacement": "displacement"}[kind]
            meta.update(location=spec.body, direction=_dir_name(spec.axis))
        elif kind in ("pressure", "temperature", "volume", "gas_mass"):
            c = prob.bag_index[spec.bag]
            col = (
                prob.obs_offsets["chamber"]
                + kn.OBS_CHAMBER * c
                + {"pressure": kn.OBS_P, "temperature": kn.OBS_T, "volume": kn.OBS_VOL, "gas_mass": kn.OBS_M}[kind]
            )
            vals = obs[:, col].copy()
            quantity = {"pressure": "pressure", "temperature": "temperature", "volume": "volume", "gas_mass": "mass"}[
                kind
            ]
            bag = cfg.bag(spec.bag)
            meta.update(location=spec.bag, bag=bag.number or c + 1)
            if kind == "pressure":
                if spec.reference == "gauge":
                    vals = vals - cfg.ambient.pressure
                meta["pressure_reference"] = spec.reference
        elif kind == "tendon_force":
            k = prob.tendon_index[spec.tendon]
            vals = obs[:, prob.obs_offsets["tendon"] + k].copy()
            quantity = "force"
            t = cfg.tendons[k]
            meta.update(tendon=t.number or k + 1, location=spec.tendon)
        elif kind == "surface_force":
            s = prob.surface_index[spec.surface]
            o = prob.obs_offsets["surface"] + 3 * s
            vec = obs[:, o : o + 3]
            vals = _project(vec, spec.axis)
            quantity = "force"
            meta.update(location=spec.surface, direction=_dir_name(spec.axis))
        elif kind == "vent_mass_flow":
            i = prob.vent_index[spec.vent]
            vals = obs[:, prob.obs_offsets["vent"] + i].copy()
            quantity = "mass_flow"
            meta.update(location=spec.vent)
        elif kind == "stroke":
            vals = stroke_series(prob, obs, ycontact)
            if ev[kn.EV_HAD] > 0:
                vals = np.where(ts >= ev[kn.EV_TC], vals, 0.0)
            quantity = "displacement"
            meta.update(location=cfg.impact.bag, bag=cfg.bag(cfg.impact.bag).number or 1)
        else:  # pragma: no cover - schema forbids
            continue
        chans.append(Channel(spec.name, quantity, np.asarray(vals, dtype=float), dt=dt, t0=float(ts[0]), meta=meta))
    return chans


def _dir_name(axis):
    if axis is None:
        return "r"
    a = np.abs(np.asarray(axis, dtype=float))
    if np.count_nonzero(a > 1e-12) == 1:
        return "xyz"[int(np.argmax(a))]
    return "axis"


def default_channels(cfg: Config):
    from .config import OutChannel

    out = []
    for i, bag in enumerate(cfg.bags):
        n = bag.number or i + 1
        out.append(OutChannel(name=f"P{n}", kind="pressure", bag=bag.name))
        out.append(OutChannel(name=f"Tgas{n}", kind="temperature", bag=bag.name))
        out.append(OutChannel(name=f"volume{n}", kind="volume", bag=bag.name))
    for i, t in enumerate(cfg.tendons):
        out.append(OutChannel(name=f"F{t.number or i + 1}", kind="tendon_force", tendon=t.name))
    if cfg.impact is not None:
        b = cfg.impact.body
        out.append(OutChannel(name=f"accel_{b}_r", kind="specific_force", body=b))
        out.append(OutChannel(name="stroke", kind="stroke"))
    return out


# --------------------------------------------------------------------------
# headline features (exact, from the simulation state)
# --------------------------------------------------------------------------


def headline(prob: Problem, ts, obs, ev, yev, channels) -> dict[str, Any]:
    cfg = prob.config
    out: dict[str, Any] = {"configuration": cfg.name, "model": prob.model.name}
    had = ev[kn.EV_HAD] > 0
    out["contact"] = bool(had)
    if cfg.impact is not None:
        imp = cfg.impact
        ax = impact_axis(prob)
        b = prob.body_index[imp.body]
        payload = imp.payload or cfg.bag(imp.bag).body or imp.body
        bp = prob.body_index[payload]

        def rel_v(yv):
            return (_state_block(yv, b, kn.BODY_V) - _state_block(yv, bp, kn.BODY_V)) @ ax

        if had:
            out["t_contact_s"] = float(ev[kn.EV_TC])
            out["impact_velocity_m_s"] = float(rel_v(yev[0]))
        separated = ev[kn.EV_TS] > 0 and np.all(np.isfinite(yev[1]))
        out["separated"] = bool(separated)
        if separated:
            out["t_separation_s"] = float(ev[kn.EV_TS])
            out["contact_time_s"] = float(ev[kn.EV_TS] - ev[kn.EV_TC])
            out["rebound_velocity_m_s"] = float(-rel_v(yev[1]))
        elif had and len(ts):
            _, v, _, _ = _body_cols(prob, obs[-1:], imp.body)
            _, vp, _, _ = _body_cols(prob, obs[-1:], payload)
            out["rebound_velocity_m_s"] = float(-((v[0] - vp[0]) @ ax))
            out["contact_time_s"] = float(ts[-1] - ev[kn.EV_TC])
    for ch in channels:
        if not ch.n:
            continue
        if ch.quantity == "acceleration":
            out[f"peak_{ch.name}_g"] = float(np.max(np.abs(ch.values)) / G0)
        elif ch.name == "stroke":
            out["stroke_m"] = float(np.max(ch.values))
        elif ch.quantity == "pressure":
            out[f"{ch.name}_initial_kPa"] = float(ch.values[0] / 1e3)
            out[f"{ch.name}_peak_kPa"] = float(np.max(ch.values) / 1e3)
        elif ch.quantity == "force":
            out[f"{ch.name}_initial_N"] = float(ch.values[0])
            out[f"{ch.name}_peak_N"] = float(np.max(np.abs(ch.values)))
        elif ch.quantity == "volume":
            out[f"{ch.name}_peak_L"] = float(np.max(ch.values) * 1e3)
        elif ch.quantity == "velocity":
            out[f"{ch.name}_final_m_s"] = float(ch.values[-1])
    return out


def run_problem(
    prob: Problem,
    *,
    parameters: dict[str, Any] | None = None,
    run_id: str | None = None,
    t_end: float | None = None,
    sample_rate: float | None = None,
) -> Run:
    """Integrate an assembled problem and build its Run (channels, headline features, meta).

    ``parameters`` is what ``Run.meta["parameters"]`` records (the overrides that made ``prob``).
    """
    ts, obs, ev, yev, stats = integrate(prob, t_end=t_end, sample_rate=sample_rate)
    channels = build_channels(prob, ts, obs, ev, yev)
    feats = headline(prob, ts, obs, ev, yev, channels)
    cfg = prob.config
    scalars = []
    if "impact_velocity_m_s" in feats:
        scalars.append(
            Scalar("impact_velocity", feats["impact_velocity_m_s"], "velocity", meta={"source": "simulation"})
        )
    if "rebound_velocity_m_s" in feats:
        scalars.append(
            Scalar("rebound_velocity", feats["rebound_velocity_m_s"], "velocity", meta={"source": "simulation"})
        )
    meta = {
        "kind": "simulated",
        "configuration": cfg.name,
        "configuration_source": cfg.source,
        "model": prob.model.as_dict(),
        "model_description": prob.model.describe(),
        "parameters": dict(parameters or {}),
        "solver": stats,
        "features": feats,
    }
    rid = run_id or f"sim-{cfg.name}"
    return Run(rid, channels, configuration=cfg.name, scalars=scalars, meta=meta)
