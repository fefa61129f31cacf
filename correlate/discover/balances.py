"""The residual of each balance along a measured trajectory, in weak (integrated) form.

For one run the state is reconstructed from the measurements and the
calibrated model (:func:`reconstruct`):

- the impact body moves along the impact axis with the velocity integrated
  from its accelerometer (specific force plus gravity); the impact speed, the
  start offset and the accelerometer's remaining zero offset are fitted to the
  stroke channel when there is one (least squares on ``1, t, t^2 / 2``, so that
  the position is the smooth double integral of the acceleration, not the
  noisy string potentiometer), else the calibrated impact speed is used;
- each chamber with a pressure channel has that pressure: its internal energy
  is set to ``U = p V / (g - 1)`` at the volume of the reconstructed geometry;
  its gas mass is integrated with the model's mass flows from the initial
  fill (the temperature ``T = U / (m c_v)`` follows).

At each state the model's forces and rates come from the compiled right-hand
side (:mod:`correlate.sim.evaluate`).  The residuals:

- **force** on the impact body along the impact axis:
  ``r_F = m a_sf - F_model`` (``a_sf`` the measured specific force: gravity
  drops out) [N];
- **energy** of each chamber with a pressure channel: ``dU/dt - (H - p dV/dt)``
  with ``U = p V / (g - 1)`` from the measured pressure [W]: the pressure rate
  minus the model's, as an energy rate.  A missing heat flow and a missing
  leak (its enthalpy flow) both appear here.

Differentiating a noisy pressure is avoided by the weak form: each residual is
integrated against smooth bumps ``phi_k(t) = (1 - u^2)^2``,
``u = (t - t_k) / w``, that vanish with their slope at both ends, and the rate
of U is moved onto the bump by parts:
``int phi dU/dt dt = -int phi' U dt``.  The candidate terms are integrated
against the same bumps, so the regression is ``R_k = sum_j xi_j Theta_kj``.

Uncertainty: each channel's white-noise level is estimated from the raw
channel (median absolute second difference, ``/ sqrt(6)``: a smooth signal
has almost none) and carried through each bump's linear functional
(``sigma_k^2 = sum_i (w_ki sigma)^2``, ``w_ki`` the weight of sample ``i``);
the CFC filter passes the band of the bumps with unit gain, so the filtered
and raw noise give the same bump integrals.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence

import numpy as np
from scipy.integrate import cumulative_trapezoid

from ..data import Run
from ..errors import InputError
from ..reduce.filters import cfc_response
from ..sim.evaluate import Evaluator
from ..sim.simulate import assemble_problem, impact_axis
from .terms import Term

BUMP_HALF_WIDTH = 0.004  # [s]: half-width w of the weak-form bumps (several CFC-600 time constants)


@dataclasses.dataclass
class Trajectory:
    """The reconstructed state of one run and the model's workspace along it.

    Attributes
    ----------
    run_id : str
    t : (n,) array
        Times [s].
    fields : dict
        Workspace fields stacked over time (:func:`correlate.sim.evaluate.forces_at`).
    accel : (n,) array
        Measured specific force of the impact body along the impact axis [m/s^2].
    mass : float
        Mass of the impact body [kg].
    body : int
        Index of the impact body.
    axis : (3,) array
        Impact axis (unit vector).
    pressure : dict
        Chamber index -> measured absolute pressure [Pa].
    noise : dict
        ``"accel"`` [m/s^2] and chamber index -> pressure noise [Pa] (white, per raw sample).
    problem : Problem
        The assembled problem of the run (configuration, model, kernel data).
    noise_gain : dict
        Chamber index -> the variance of white noise after the reduction's filter of its pressure
        channel over that before (:func:`filter_noise_gain`; 1 unfiltered).
    """

    run_id: str
    t: np.ndarray
    fields: dict
    accel: np.ndarray
    mass: float
    body: int
    axis: np.ndarray
    pressure: dict
    noise: dict
    problem: object
    noise_gain: dict = dataclasses.field(default_factory=dict)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])


@dataclasses.dataclass
class Balance:
    """The weak-form residual of one balance over every run, and its candidate terms.

    Attributes
    ----------
    name : str
        ``"force on plate"``, ``"energy of bag"``.
    kind : {"force", "energy"}
    unit : str
        Unit of the residual before integration (``"N"`` or ``"W"``).
    runs : (k,) array of str
        Run of each bump.
    times : (k,) array
        Centre of each bump [s].
    residual : (k,) array
        Bump integrals of the residual [N s] or [J].
    sigma : (k,) array
        Their standard uncertainties.
    terms : list of Term
    theta : (k, m) array
        Bump integrals of the terms.
    strong : dict
        Run id -> (t [s], residual [N] or [W], every term's value (n, m)): the pointwise form (plots).
    nuisance : (k, q) array
        Bump integrals of what recalibration can still move (each vent's enthalpy flow: its discharge
        coefficient), fitted beside every support and never reported as a discovery.
    nuisance_names : list of str
    offset : (k,) array
        Bump integrals of a constant of each run's own (the force balance: the impact body's mass times
        1 m/s^2, an accelerometer zero offset), projected out within every run; empty where the balance
        has none.
    """

    name: str
    kind: str
    unit: str
    runs: np.ndarray
    times: np.ndarray
    residual: np.ndarray
    sigma: np.ndarray
    terms: list
    theta: np.ndarray
    strong: dict
    nuisance: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    nuisance_names: list = dataclasses.field(default_factory=list)
    offset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


def noise_level(values: np.ndarray) -> float:
    """White-noise standard deviation of a sampled signal: median absolute second difference
    (robust; a smooth signal has almost none) over ``sqrt(6)`` (the second difference of white noise)."""
    d2 = np.diff(np.asarray(values, dtype=float), 2)
    d2 = d2[np.isfinite(d2)]
    if d2.size < 10:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def _need(source: str, channel: str, what: str, expected: str):
    raise InputError(what, source=source, field=f"channel '{channel}'", expected=expected)


def _channel_on(run: Run, name: str, t: np.ndarray, source: str, what: str) -> np.ndarray:
    if name not in run.channels:
        _need(source, name, f"run {run.id!r} has no channel {name!r}: {what}", f"a channel {name!r} in the run's files")
    ch = run[name]
    vals = np.interp(t, ch.time, ch.values)
    if not np.all(np.isfinite(vals)):
        _need(source, name, f"channel {name!r} of run {run.id!r} has gaps in the window", "finite samples")
    return vals


def _accel_channel(cfg, body: str, source: str):
    for ch in cfg.channels:
        if ch.kind == "specific_force" and ch.body == body and ch.axis is not None:
            return ch
    _need(
        source,
        f"accel_{body}_*",
        f"the force balance of {body!r} needs an accelerometer on it",
        f"a configuration channel of kind 'specific_force' on body {body!r} with an axis",
    )


def _pressure_channels(cfg, prob) -> dict[int, tuple[str, bool]]:
    out = {}
    for ch in cfg.channels:
        if ch.kind == "pressure" and ch.bag in prob.bag_index:
            out[prob.bag_index[ch.bag]] = (ch.name, ch.reference == "gauge")
    return out


def _motion(accel_d, g_d, t, v0, stroke):
    """Velocity, displacement [m/s, m] along the axis from the acceleration, and the accelerometer
    offset [m/s^2] the stroke shows.

    With a stroke channel, the impact speed, the start offset and a constant accelerometer offset
    ``b`` are fitted to it by least squares (``stroke = s0 + v0 t + ds + b t^2 / 2``): what the
    reduction's bias removal leaves of the zero offset (its pre-contact window is a few ms of noisy
    free fall) integrates twice into the position, and a line fitted without it leaves the parabola's
    misfit at the ends of the window: the plate then reaches the bag early or late, and the force at
    the start of every contact is off (blind040: 1.8 mm at contact from 0.7 m/s^2).  Without a stroke
    the calibrated impact speed is used and the offset is 0.
    """
    dv = cumulative_trapezoid(accel_d + g_d, t, initial=0.0)
    ds = cumulative_trapezoid(dv, t, initial=0.0)
    tt = t - t[0]
    s0 = b = 0.0
    if stroke is not None:
        X = np.column_stack([np.ones_like(tt), tt, 0.5 * tt**2])
        (s0, v0, b), *_ = np.linalg.lstsq(X, stroke - ds, rcond=None)
    return v0 + dv + b * tt, s0 + v0 * tt + ds + 0.5 * b * tt**2, float(b)


def reconstruct(
    config,
    model,
    overrides: Mapping[str, float],
    measured: Run,
    raw: Run | None,
    window: tuple[float, float] | None = None,
    *,
    source: str = "run",
) -> Trajectory:
    """The state of one run from its measurements and the calibrated model (module docstring).

    Raises
    ------
    InputError
        The run lacks a channel a balance needs (the accelerometer of the impact body, the pressure of
        the impacted bag) or the configuration has no ``[impact]`` table.
    """
    if config.impact is None:
        raise InputError(
            "discovery needs the impact body and bag of the test",
            source=config.source or config.name,
            field="key 'impact'",
            expected="an [impact] table in the configuration",
        )
    over = {k: v for k, v in overrides.items() if k.startswith("config.") or "." in k}
    prob = assemble_problem(config, model, overrides={**over, "config.impact.lead": 0.0})
    imp = config.impact
    b = prob.body_index[imp.body]
    d = impact_axis(prob)
    acc_spec = _accel_channel(config, imp.body, source)
    what = "the force balance needs the measured acceleration"
    if acc_spec.name not in measured.channels:
        _need(source, acc_spec.name, f"run {measured.id!r} has no channel {acc_spec.name!r}: {what}", "that channel")
    ch = measured[acc_spec.name]
    lo, hi = window if window is not None else (0.0, float(ch.time[-1]))
    t = ch.time[(ch.time >= max(lo, 0.0)) & (ch.time <= hi)]
    if t.size < 50:
        _need(source, acc_spec.name, f"run {measured.id!r} has {t.size} samples in the window", ">= 50 samples")
    ax = np.asarray(acc_spec.axis, dtype=float)
    proj = float(ax @ d) / float(np.linalg.norm(ax))
    if abs(abs(proj) - 1.0) > 1e-6:
        _need(source, acc_spec.name, "the accelerometer is not along the impact axis", "an axis parallel to it")
    sf_d = _channel_on(measured, acc_spec.name, t, source, what) * proj
    pch = _pressure_channels(config, prob)
    c_imp = prob.bag_index[imp.bag]
    if c_imp not in pch:
        _need(
            source,
            "P1",
            f"the balances need the pressure of the impacted bag {imp.bag!r}",
            f"a configuration channel of kind 'pressure' on bag {imp.bag!r} measured in the run",
        )
    pa = float(prob.K.amb[0])
    pressure = {}
    for c, (name, gauge) in pch.items():
        if name in measured.channels or c == c_imp:
            vals = _channel_on(measured, name, t, source, "the balances need the chamber pressure")
            pressure[c] = vals + (pa if gauge else 0.0)
    stroke = measured["stroke"] if "stroke" in measured.channels else None
    stroke_vals = None if stroke is None else np.interp(t, stroke.time, stroke.values)
    o = 13 * b
    v0 = float(prob.y0[o + 7 : o + 10] @ d)
    g_d = float(np.asarray(config.gravity) @ d)
    vel, disp, offset = _motion(sf_d, g_d, t, v0, stroke_vals)
    sf_d = sf_d + offset  # the specific force without the offset the stroke shows
    fields = _walk(prob, t, b, d, vel, disp, pressure)
    noise = {"accel": noise_level(raw[acc_spec.name].values) if raw is not None and acc_spec.name in raw else 0.0}
    gain = {}
    for c, (name, _) in pch.items():
        if c in pressure:
            noise[c] = noise_level(raw[name].values) if raw is not None and name in raw else 0.0
            gain[c] = filter_noise_gain(measured[name])
    mass = float(prob.K.b_mass[b])
    return Trajectory(measured.id, t, fields, sf_d, mass, b, d, pressure, noise, prob, gain)


def _walk(prob, t, b, d, vel, disp, pressure) -> dict:
    """Evaluate the model along the reconstructed states, integrating the gas masses forward."""
    ev = Evaluator(prob)
    y = prob.y0.copy()
    o = ev.body_offset(b)
    x0 = y[o : o + 3].copy()
    nc = prob.K.ch_V0.shape[0]
    y[o : o + 3] = x0 + d * disp[0]
    y[o + 7 : o + 10] = d * vel[0]
    # the gas masses start from the measured pressures at the configured temperature: a calibration
    # without the missing term can move a fill pressure far from the measured one
    p_model = ev.at(t[0], y, ("p",))["p"]
    for c, p in pressure.items():
        y[ev.chamber_slice(c)[0]] *= p[0] / p_model[c]
    snaps = []
    for i in range(t.size):
        y[o : o + 3] = x0 + d * disp[i]
        y[o + 7 : o + 10] = d * vel[i]
        y = ev.with_pressures(t[i], y, {c: p[i] for c, p in pressure.items()})
        snap = ev.at(t[i], y)
        snaps.append(snap)
        if i + 1 < t.size:
            h = t[i + 1] - t[i]
            for c in range(nc):
                im, iu = ev.chamber_slice(c)
                y[im] += h * snap["dy"][im]
                if c not in pressure:
                    y[iu] += h * snap["dy"][iu]
    return {k: np.stack([s[k] for s in snaps]) for k in snaps[0]}


# --- weak form ------------------------------------------------------------------------------------
def bumps(t: np.ndarray, half_width: float = BUMP_HALF_WIDTH) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres, phi (k, n), dphi/dt (k, n)) of bumps ``(1 - u^2)^2`` inside ``[t0, t1]``, spaced ``w``."""
    w = half_width
    centres = np.arange(t[0] + w, t[-1] - w + 1e-12, w)
    u = (t[None, :] - centres[:, None]) / w
    inside = np.abs(u) < 1.0
    phi = np.where(inside, (1.0 - u**2) ** 2, 0.0)
    dphi = np.where(inside, -4.0 * u * (1.0 - u**2) / w, 0.0)
    return centres, phi, dphi


def _contact_values(tr: Trajectory) -> tuple[dict, np.ndarray]:
    """Force-balance symbols per contact (n, ncs) and each contact's projection of its normal force on
    the impact body along the axis (n, ncs)."""
    K, f = tr.problem.K, tr.fields
    pa, Tw = float(K.amb[0]), float(K.amb[1])
    lobe = np.asarray(K.cs_lobe)
    ch = np.asarray(K.lb_chamber)[lobe]
    pf = f["pf"][:, ch]
    sign = (np.asarray(K.lb_body)[lobe] == tr.body).astype(float) - (
        np.asarray(K.sf_body)[np.asarray(K.cs_surf)] == tr.body
    ).astype(float)
    proj = sign[None, :] * (f["cs_n"] @ tr.axis) * (f["cs_A"] > 0)
    values = {
        "A": f["cs_A"],
        "h": f["cs_h"],
        "hdot": f["cs_hdot"],
        "p": pf,
        "dp": pf - pa,
        "dT": f["T"][:, ch] - Tw,
        "R": np.broadcast_to(np.asarray(K.lb_R)[lobe], f["cs_A"].shape),
        "dp0": np.broadcast_to(_initial_pressures(tr)[ch] - pa, f["cs_A"].shape),
    }
    return values, proj


def _initial_pressures(tr: Trajectory) -> np.ndarray:
    """(nc,) initial pressure of every chamber [Pa]: the measured one at the window's start where
    there is a channel, else the configured fill pressure."""
    p0 = np.array(tr.problem.K.ch_pref, dtype=float)
    for c, p in tr.pressure.items():
        p0[c] = p[0]
    return p0


def _chamber_values(tr: Trajectory, c: int) -> dict:
    K, f = tr.problem.K, tr.fields
    pa, Tw = float(K.amb[0]), float(K.amb[1])
    V = f["V"][:, c]
    return {
        "p": f["p"][:, c],
        "dp": f["p"][:, c] - pa,
        "T": f["T"][:, c],
        "dT": f["T"][:, c] - Tw,
        "rho": f["rho"][:, c],
        "A_wall": np.full_like(V, float(K.ch_wall_area[c])),
        "V": V,
        "u": np.abs(f["dVg"][:, c]) / V ** (2.0 / 3.0),
        "dp0": np.full_like(V, _initial_pressures(tr)[c] - pa),
    }


def force_terms(tr: Trajectory, terms: Sequence[Term]) -> np.ndarray:
    """(n, m) values of force terms: summed over the contacts, projected on the impact body's axis [N]."""
    values, proj = _contact_values(tr)
    cols = []
    for term in terms:
        v = np.asarray(term.function()(**values), dtype=float) * np.ones_like(proj)
        cols.append(np.sum(np.where(proj != 0, v * proj, 0.0), axis=1))
    return np.column_stack(cols) if cols else np.zeros((tr.t.size, 0))


def energy_terms(tr: Trajectory, c: int, terms: Sequence[Term]) -> np.ndarray:
    """(n, m) values of energy terms of chamber ``c`` as energy rates into the gas [W]: heat flows as
    they are, mass outflows times the upwind enthalpy (``-c_p T`` out, ``-c_p T_amb`` in)."""
    K = tr.problem.K
    cp, Ta = float(K.gas[0]), float(K.amb[1])
    values = _chamber_values(tr, c)
    cols = []
    for term in terms:
        v = np.asarray(term.function()(**values), dtype=float) * np.ones(tr.t.size)
        if term.kind == "flow":
            v = -v * cp * np.where(v >= 0, values["T"], Ta)
        cols.append(v)
    return np.column_stack(cols) if cols else np.zeros((tr.t.size, 0))


def force_balance(tr: Trajectory, terms: Sequence[Term]) -> tuple[dict, np.ndarray, np.ndarray]:
    """Weak force balance of one run: ({"times", "residual", "sigma"}, theta (k, m), strong parts)."""
    f = tr.fields
    F_model = f["F"][:, tr.body, :] @ tr.axis
    r = tr.mass * tr.accel - F_model
    theta_t = force_terms(tr, terms)
    centres, phi, _ = bumps(tr.t)
    dt = tr.dt
    _, proj = _contact_values(tr)
    dF_dp = np.sum(f["cs_A"] * proj, axis=1)  # pressure sensitivity of the model force [m^2]
    c_imp = tr.problem.bag_index[tr.problem.config.impact.bag]
    var = (tr.mass * tr.noise["accel"]) ** 2 + (dF_dp * tr.noise.get(c_imp, 0.0)) ** 2
    sigma = np.sqrt((phi * dt) ** 2 @ var)
    # an accelerometer zero offset (a bias the reduction left) is a force m b of the run's own, in flight too
    out = {"times": centres, "residual": phi @ r * dt, "sigma": sigma, "offset": phi.sum(axis=1) * dt * tr.mass}
    return out, phi @ theta_t * dt, (r, theta_t)


def energy_balance(tr: Trajectory, c: int, terms: Sequence[Term]) -> tuple[dict, np.ndarray, np.ndarray]:
    """Weak energy balance of chamber ``c``: ``int [-phi' U + phi (p dV/dt - H)] dt`` against the terms."""
    f = tr.fields
    g = float(tr.problem.K.gas[3])
    p = tr.pressure[c]
    V = f["V"][:, c]
    U = p * V / (g - 1.0)
    dV = f["dVg"][:, c] + f["C"][:, c] * f["dp"][:, c]
    H = f["edot"][:, c]
    centres, phi, dphi = bumps(tr.t)
    dt = tr.dt
    residual = (-dphi @ U + phi @ (p * dV - H)) * dt
    theta_t = energy_terms(tr, c, terms)
    w = (-dphi * V / (g - 1.0) + phi * dV) * dt
    sigma = np.sqrt(((w**2).sum(axis=1)) * tr.noise.get(c, 0.0) ** 2 + ((phi * dt) ** 2) @ _flow_noise(tr, c))
    # pointwise residual (for plots only: the measured pressure differentiated after the CFC filter)
    dpdt = np.gradient(p, tr.t)
    strong = (V + g * p * f["C"][:, c]) * dpdt / (g - 1.0) + g * p * f["dVg"][:, c] / (g - 1.0) - H
    weak = {
        "times": centres,
        "residual": residual,
        "sigma": sigma,
        "nuisance": phi @ _vent_flows(tr, c) * dt,
        "orifices": phi @ _orifice_flows(tr, c) * dt,
    }
    return weak, phi @ theta_t * dt, (strong, theta_t)


def _vent_flows(tr: Trajectory, c: int) -> np.ndarray:
    """(n, nv_c) enthalpy flow into chamber ``c`` through each of its vents [W]: the model's term a
    recalibrated discharge coefficient scales."""
    K, f = tr.problem.K, tr.fields
    cp, Ta = float(K.gas[0]), float(K.amb[1])
    cols = []
    for i in np.flatnonzero(np.asarray(K.vt_chamber) == c):
        md = f["vt_mdot"][:, i]
        cols.append(-md * cp * np.where(md >= 0, f["T"][:, c], Ta))
    return np.column_stack(cols) if cols else np.zeros((tr.t.size, 0))


@functools.cache
def _sqrt_law_variance_table() -> tuple[np.ndarray, np.ndarray]:
    """``(delta, V)``: the variance of ``sign(x) sqrt(|x|)`` for ``x ~ N(delta, 1)`` on a grid of
    ``delta`` (by quadrature over the normal density; ``V(0) = sqrt(2 / pi)``, ``V -> 1 / (4 delta)``
    far from zero, where the linearisation holds)."""
    delta = np.concatenate([np.linspace(0.0, 6.0, 121), np.geomspace(6.05, 60.0, 60)])
    z = np.linspace(-12.0, 12.0, 24001)
    w = np.exp(-0.5 * z**2)
    w /= w.sum()
    x = delta[:, None] + z[None, :]
    g = np.sign(x) * np.sqrt(np.abs(x))
    mean = g @ w
    return delta, np.maximum((g * g) @ w - mean**2, 0.0)


def sqrt_law_variance(dp: np.ndarray, sigma: float) -> np.ndarray:
    """Variance of ``sign(x) sqrt(|x|)`` for ``x`` normal with mean ``dp`` and standard deviation
    ``sigma`` [Pa]: the noise of a flow that goes as the square root of a noisy pressure drop, per unit
    flow coefficient.  Exact near zero drop, where a linearisation fails (its slope is infinite)."""
    delta, V = _sqrt_law_variance_table()
    u = np.abs(np.asarray(dp, dtype=float)) / sigma
    far = u > delta[-1]
    return sigma * np.where(far, 1.0 / (4.0 * np.maximum(u, 1e-300)), np.interp(np.minimum(u, delta[-1]), delta, V))


def filter_noise_gain(channel) -> float:
    """Variance of white noise after the reduction's filter of ``channel`` over that before (1 when
    the channel was not filtered): the pressures the model's flows are computed from carry the
    filtered noise, correlated over the filter's time scale."""
    cfc = (getattr(channel, "meta", None) or {}).get("cfc")
    if not cfc:
        return 1.0
    f = np.linspace(0.0, 0.5 / channel.dt, 4001)
    return float(np.mean(10.0 ** (cfc_response(float(cfc), f, channel.dt) / 10.0)))


def _flow_noise(tr: Trajectory, c: int) -> np.ndarray:
    """(n,) white-equivalent variance [W^2] of the model's enthalpy flow into chamber ``c`` from the
    noise of the measured pressures it is computed from, per sample.

    An orifice's (or vent's) flow goes as the square root of its pressure drop, ``mdot = k sqrt(dp)``:
    between two chambers at almost the same pressure the drop is a small difference of two noisy
    channels and the flow follows their noise.  The drop's noise is that of the filtered channels
    (variance ``r s^2``, ``r`` the filter's noise gain, :func:`filter_noise_gain`), the flow's variance
    is that of the square-root law of a normal drop (:func:`sqrt_law_variance`: exact near zero drop,
    where the linearisation's slope is infinite), and it is counted ``1 / r`` times per sample (the
    filtered noise is correlated over ``1 / r`` samples): far from zero this is the linearised
    ``(mdot / (2 dp))^2 s^2``; near zero it is several times that (blind040's enthalpy flows scattered
    3-4 times the linearised prediction between bumps).
    """
    K, f = tr.problem.K, tr.fields
    cp, pa = float(K.gas[0]), float(K.amb[0])
    p, T = f["p"], f["T"]
    gain = getattr(tr, "noise_gain", None) or {}
    var = np.zeros(tr.t.size)

    def add(md, dp, s2, r, Tu):
        if s2 == 0.0:
            return var
        k2 = md * md / np.maximum(np.abs(dp), 1e-12)  # the flow coefficient squared: mdot^2 / |dp|
        return var + (cp * Tu) ** 2 * k2 * sqrt_law_variance(dp, float(np.sqrt(r * s2))) / r

    or_a, or_b = np.asarray(K.or_a), np.asarray(K.or_b)
    for i in np.flatnonzero((or_a == c) | (or_b == c)):
        a, b = int(or_a[i]), int(or_b[i])
        md = f["or_mdot"][:, i]
        s2 = tr.noise.get(a, 0.0) ** 2 + tr.noise.get(b, 0.0) ** 2
        r = max(gain.get(a, 1.0), gain.get(b, 1.0))
        var = add(md, p[:, a] - p[:, b], s2, r, np.where(md >= 0, T[:, a], T[:, b]))
    for i in np.flatnonzero(np.asarray(K.vt_chamber) == c):
        md = f["vt_mdot"][:, i]
        r = gain.get(c, 1.0)
        var = add(md, p[:, c] - pa, tr.noise.get(c, 0.0) ** 2, r, np.where(md >= 0, T[:, c], float(K.amb[1])))
    return var


def _orifice_flows(tr: Trajectory, c: int) -> np.ndarray:
    """(n, n_orifices) enthalpy flow into chamber ``c`` through each orifice [W] (0 for an orifice not
    on ``c``): the model's term a recalibrated orifice discharge coefficient scales, one column per
    orifice shared by the two chambers it joins."""
    K, f = tr.problem.K, tr.fields
    cp = float(K.gas[0])
    or_a, or_b = np.asarray(K.or_a), np.asarray(K.or_b)
    cols = []
    for i in range(or_a.shape[0]):
        md = f["or_mdot"][:, i]  # a -> b
        a, b = int(or_a[i]), int(or_b[i])
        h = cp * np.where(md >= 0, f["T"][:, a], f["T"][:, b])
        sign = (c == b) - (c == a)
        cols.append(sign * h * md)
    return np.column_stack(cols) if cols else np.zeros((tr.t.size, 0))


def balances(trajectories: Sequence[Trajectory], terms: Sequence[Term]) -> list[Balance]:
    """Every balance over the runs: the force on the impact body, and the energy of the chambers with a
    pressure channel in every run (one balance: a term's coefficient is the same in every chamber)."""
    force = [t for t in terms if t.balance == "force"]
    energy = [t for t in terms if t.balance == "energy"]
    out = []
    if force:
        name = trajectories[0].problem.config.impact.body
        out.append(_stack(f"force on {name}", "force", "N", trajectories, force, force_balance))
    chambers = sorted(set.intersection(*(set(tr.pressure) for tr in trajectories))) if trajectories else []
    if energy and chambers:
        names = {v: k for k, v in trajectories[0].problem.bag_index.items()}

        def every(tr, ts):
            return chambers_balance(tr, chambers, ts)

        label = "energy of " + ", ".join(str(names.get(c, c)) for c in chambers)
        out.append(_stack(label, "energy", "W", trajectories, energy, every))
    return out


def chambers_balance(tr: Trajectory, chambers: Sequence[int], terms: Sequence[Term]):
    """The energy balances of several chambers as one: the same terms with the same coefficients in
    every chamber (one effect acts on all), each chamber's vents its own nuisance columns."""
    parts = [energy_balance(tr, c, terms) for c in chambers]
    widths = [w["nuisance"].shape[1] for w, _, _ in parts]
    blocks = []
    for k, (w, _, _) in enumerate(parts):
        block = np.zeros((len(w["times"]), sum(widths)))
        block[:, sum(widths[:k]) : sum(widths[: k + 1])] = w["nuisance"]
        blocks.append(block)
    weak = {key: np.concatenate([w[key] for w, _, _ in parts]) for key in ("times", "residual", "sigma")}
    # each orifice's column is shared by the chambers it joins (one discharge coefficient)
    weak["nuisance"] = np.hstack([np.vstack(blocks), np.vstack([w["orifices"] for w, _, _ in parts])])
    theta = np.vstack([th for _, th, _ in parts])
    strong = (np.concatenate([r for _, _, (r, _) in parts]), np.vstack([tt for _, _, (_, tt) in parts]))
    return weak, theta, strong


def _stack(name, kind, unit, trajectories, terms, fn) -> Balance:
    runs, times, res, sig, thetas, nuis, offs, strong = [], [], [], [], [], [], [], {}
    for tr in trajectories:
        weak, theta, (r, theta_t) = fn(tr, terms)
        runs += [tr.run_id] * len(weak["times"])
        times.append(weak["times"])
        res.append(weak["residual"])
        sig.append(weak["sigma"])
        thetas.append(theta)
        nuis.append(weak.get("nuisance", np.zeros((len(weak["times"]), 0))))
        offs.append(weak.get("offset", np.zeros(0)))
        strong[tr.run_id] = (np.resize(tr.t, len(r)), r, theta_t)  # chambers one after the other
    q = min(n.shape[1] for n in nuis)  # the vents every run has (a run may have one taped shut: area 0)
    nuisance = np.vstack([n[:, :q] for n in nuis])
    keep = [j for j in range(q) if np.any(nuisance[:, j] != 0)]
    sigma = np.concatenate(sig)
    # a channel without noise would give infinite weight: floor at a millionth of the typical size
    floor = 1e-6 * max(float(np.max(np.abs(np.concatenate(res)))), 1e-30)
    return Balance(
        name,
        kind,
        unit,
        np.asarray(runs),
        np.concatenate(times),
        np.concatenate(res),
        np.maximum(sigma, floor),
        list(terms),
        np.vstack(thetas),
        strong,
        nuisance[:, keep],
        [f"discharge coefficient {j + 1} (vents, then orifices: recalibration)" for j in keep],
        np.concatenate(offs) if all(o.size for o in offs) else np.zeros(0),
    )
