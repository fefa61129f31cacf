"""A toy drop simulator for testing calibration and diagnosis without the real one.

One degree of freedom: a rigid plate of mass m hits, at t = 0 with speed v0,
a spherical gas bag of radius R and volume V0 inflated to p0 (absolute).
Stroke x (positive = compressed), contact through a spherical cap:

    A(x) = pi x (2R - x)                 contact area [m^2]
    V_g(x) = V0 - (pi/3) x^2 (3R - x)    geometric volume [m^3]
    (m + m_add + m_f) du/dt = (m + m_f) g - (p - pa) A(x) - c u     (x > 0)
    dm_g/dt = -mdot_vent - mdot_leak
    dU/dt = -p dV/dt - cp T (mdot_vent + mdot_leak) - Q_heat        (U = m_g cv T)

The vent is a relief orifice of effective area ``vent_cda`` (Cd * A) with the
compressible orifice flow of docs/physics.md sec. 2; it opens smoothly (over 0.5 kPa)
once the pressure exceeds the inflation pressure by ``vent_opening``.  The force vanishes at x = 0
(A(0) = 0), so separation needs no event and the outputs are smooth in the
parameters (a fixed-step RK4 at 100 kHz is enough for finite differences).

Effects (all off at 0), library-like forms named as variants (``<effect>:toy``) of the library effect
whose physics they stand for, so that a toy parameter is never mistaken for a simulator
effect parameter, while the diagnosis still gives the effect's signature:

- ``heat_loss:toy.h`` [W/m^2/K]: Q = h 4 pi R^2 (T - T0)
- ``porosity_leak:toy.area`` [m^2]: mdot = A_p sqrt(2 rho (p - pa))
- ``structural_damping:toy.c`` [N s/m]: force c u during contact
- ``fabric_elasticity:toy.compliance`` [1/Pa]: V = V_g + kappa V0 (p - p0)
- ``added_mass:toy.mass`` [kg]: extra inertia during contact
- ``pressure_dependent_cd:toy.k`` [-]: vent Cd A (1 + k (p - p0) / p0)
- ``gas_inertia:toy.tau`` [s]: the transducer sees the pressure through a first-order lag
- ``fabric_mass:toy.mass`` [kg]: fabric arrested at contact (momentum shared, carried during contact)

Truth forms, used only to generate "measured" data with a hidden effect that
differs from its library form:

- ``truth.heat_loss_k`` [W/m^2/K^(4/3)]: Q = k 4 pi R^2 sign(dT) |T - T0|^(4/3)
- ``truth.leak_k`` [kg/s/Pa]: linear (Darcy) porous flow mdot = k (p - pa)

Outputs: ``accel_plate_z`` (specific force, z up) [m/s^2], ``P1`` [Pa],
``stroke`` [m], ``Tgas1`` [K], and scalars ``rebound_velocity`` [m/s] and
``impact_velocity``.  Before t = 0 the plate is in free fall (accel 0, P1 = p0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numba
import numpy as np

from ..constants import G0
from ..data import Channel, Run, Scalar
from ..errors import ParameterError, SolverError
from .parameters import FitParameter

R_GAS = 287.05
GAMMA = 1.4
VENT_RAMP = 500.0  # pressure range [Pa] over which the relief vent opens fully

#: name -> (default, unit, lower, upper, scale, description)
TOY_PARAMETERS: dict[str, tuple[float, str, float, float, float, str]] = {
    "plate_mass": (27.66, "kg", 1.0, 1000.0, 1.0, "impact plate mass"),
    "impact_velocity": (13.5, "m/s", 0.1, 50.0, 0.2, "plate speed at first contact"),
    "inflation_pressure": (8.1e3, "Pa", 1.0e3, 300e3, 100.0, "absolute bag pressure before impact"),
    "bag_volume": (1.0, "m^3", 0.05, 20.0, 0.02, "bag volume before impact"),
    "bag_radius": (0.80, "m", 0.1, 2.0, 0.02, "bag radius (contact cap)"),
    "vent_cda": (0.02, "m^2", 0.0, 0.2, 1.0e-3, "vent discharge coefficient times area"),
    "ambient_pressure": (670.0, "Pa", 1.0, 2e5, 50.0, "ambient (test chamber) pressure"),
    "gas_temperature": (293.15, "K", 150.0, 600.0, 5.0, "gas and wall temperature before impact"),
    "heat_loss:toy.h": (0.0, "W/m^2/K", 0.0, 1e4, 20.0, "gas-to-fabric heat transfer coefficient"),
    "porosity_leak:toy.area": (0.0, "m^2", 0.0, 0.05, 1.0e-3, "effective porous leak area"),
    "structural_damping:toy.c": (0.0, "N s/m", 0.0, 1e5, 100.0, "contact damping coefficient"),
    "fabric_elasticity:toy.compliance": (0.0, "1/Pa", 0.0, 1e-4, 1e-6, "volume compliance dV/V0 per Pa"),
    "added_mass:toy.mass": (0.0, "kg", 0.0, 100.0, 1.0, "air added mass during contact"),
    "pressure_dependent_cd:toy.k": (0.0, "", -0.9, 10.0, 0.2, "vent Cd change per relative overpressure"),
    "gas_inertia:toy.tau": (0.0, "s", 0.0, 0.01, 2e-4, "transducer/gas lag time constant"),
    "fabric_mass:toy.mass": (0.0, "kg", 0.0, 50.0, 0.5, "fabric mass arrested at contact"),
    "truth.heat_loss_k": (0.0, "W/m^2/K^(4/3)", 0.0, 1e5, 10.0, "truth: natural-convection-like heat loss"),
    "truth.leak_k": (0.0, "kg/s/Pa", 0.0, 1.0, 1e-5, "truth: linear porous leak"),
    "vent_opening": (1.0e3, "Pa", 0.0, 1e5, 100.0, "overpressure above inflation at which the vent starts to open"),
}

_ORDER = list(TOY_PARAMETERS)

#: Library effects of the toy and their parameters.
TOY_EFFECTS: dict[str, list[str]] = {
    "heat_loss:toy": ["heat_loss:toy.h"],
    "porosity_leak:toy": ["porosity_leak:toy.area"],
    "structural_damping:toy": ["structural_damping:toy.c"],
    "fabric_elasticity:toy": ["fabric_elasticity:toy.compliance"],
    "added_mass:toy": ["added_mass:toy.mass"],
    "pressure_dependent_cd:toy": ["pressure_dependent_cd:toy.k"],
    "gas_inertia:toy": ["gas_inertia:toy.tau"],
    "fabric_mass:toy": ["fabric_mass:toy.mass"],
}


@numba.njit(cache=True)
def _state_pressure(x, mg, U, P):
    # P: parameter vector (see _ORDER)
    R = P[4]
    V0 = P[3]
    p0 = P[2]
    kap = P[11]
    xc = x if x > 0.0 else 0.0
    if xc > R:
        xc = R
    Vg = V0 - math.pi / 3.0 * xc * xc * (3.0 * R - xc)
    if kap > 0.0:
        b = Vg - kap * V0 * p0
        V = 0.5 * (b + math.sqrt(b * b + 4.0 * kap * V0 * (GAMMA - 1.0) * U))
    else:
        V = Vg
    p = (GAMMA - 1.0) * U / V
    return p, V, Vg, xc


@numba.njit(cache=True)
def _rhs(x, u, mg, U, P, out):
    m = P[0]
    p0 = P[2]
    V0 = P[3]
    R = P[4]
    cda = P[5]
    pa = P[6]
    T0 = P[7]
    h = P[8]
    a_leak = P[9]
    c_damp = P[10]
    kap = P[11]
    m_add = P[12]
    k_cd = P[13]
    m_f = P[15]
    k_heat_t = P[16]
    k_leak_t = P[17]
    p_open = P[18]
    cv = R_GAS / (GAMMA - 1.0)
    cp = cv + R_GAS
    p, V, _Vg, xc = _state_pressure(x, mg, U, P)
    contact = x > 0.0
    A = math.pi * xc * (2.0 * R - xc) if contact else 0.0
    dVg = -A * u
    T = U / (mg * cv)
    rho = mg / V
    mdot = 0.0
    if p > pa:
        # relief vent: opens smoothly over VENT_RAMP above the opening overpressure
        s_open = (p - p0 - p_open) / VENT_RAMP
        if s_open <= 0.0:
            opening = 0.0
        elif s_open >= 1.0:
            opening = 1.0
        else:
            opening = s_open * s_open * (3.0 - 2.0 * s_open)
        cd_eff = opening * cda * (1.0 + k_cd * (p - p0) / p0)
        if cd_eff < 0.0:
            cd_eff = 0.0
        qc = (2.0 / (GAMMA + 1.0)) ** (GAMMA / (GAMMA - 1.0))
        q = pa / p
        if q < qc:
            q = qc
        mdot += (
            cd_eff
            * math.sqrt(2.0 * GAMMA / (GAMMA - 1.0) * p * rho)
            * q ** (1.0 / GAMMA)
            * math.sqrt(max(0.0, 1.0 - q ** ((GAMMA - 1.0) / GAMMA)))
        )
        mdot += a_leak * math.sqrt(2.0 * rho * (p - pa))
        mdot += k_leak_t * (p - pa)
    Aw = 4.0 * math.pi * R * R
    dT = T - T0
    q_heat = h * Aw * dT
    if k_heat_t > 0.0:
        q_heat += k_heat_t * Aw * math.copysign(abs(dT) ** (4.0 / 3.0), dT)
    qo = -cp * T * mdot - q_heat
    if kap > 0.0:
        c = kap * V0 * (GAMMA - 1.0) / V
        D = 1.0 + kap * V0 * (GAMMA - 1.0) * U / (V * V)
        dU = (qo - p * dVg / D) / (1.0 + p * c / D)
    else:
        dU = qo - p * dVg
    mf_in = m_f if contact else 0.0
    force = (p - pa) * A + (c_damp * u if contact else 0.0)
    du = ((m + mf_in) * G0 - force) / (m + (m_add if contact else 0.0) + mf_in)
    out[0] = u
    out[1] = du
    out[2] = -mdot
    out[3] = dU


@numba.njit(cache=True)
def _integrate(P, n_steps, dt, every):
    m = P[0]
    v0 = P[1]
    p0 = P[2]
    V0 = P[3]
    T0 = P[7]
    tau = P[14]
    m_f = P[15]
    cv = R_GAS / (GAMMA - 1.0)
    mg = p0 * V0 / (R_GAS * T0)
    U = mg * cv * T0
    x = 0.0
    u = v0 * m / (m + m_f)
    ps = p0
    n_out = n_steps // every + 1
    acc = np.empty(n_out)
    pres = np.empty(n_out)
    strk = np.empty(n_out)
    temp = np.empty(n_out)
    k1 = np.empty(4)
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    lag = 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0
    j = 0
    _rhs(x, u, mg, U, P, k1)
    acc[0] = G0 - k1[1]
    pres[0] = ps
    strk[0] = 0.0
    temp[0] = T0
    j = 1
    u_sep = math.nan
    for i in range(1, n_steps + 1):
        x_prev = x
        u_prev = u
        _rhs(x, u, mg, U, P, k1)
        _rhs(x + 0.5 * dt * k1[0], u + 0.5 * dt * k1[1], mg + 0.5 * dt * k1[2], U + 0.5 * dt * k1[3], P, k2)
        _rhs(x + 0.5 * dt * k2[0], u + 0.5 * dt * k2[1], mg + 0.5 * dt * k2[2], U + 0.5 * dt * k2[3], P, k3)
        _rhs(x + dt * k3[0], u + dt * k3[1], mg + dt * k3[2], U + dt * k3[3], P, k4)
        x += dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        u += dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        mg += dt / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        U += dt / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        if x_prev > 0.0 and x <= 0.0 and math.isnan(u_sep):
            w = x_prev / (x_prev - x)
            u_sep = u_prev + w * (u - u_prev)
        p, _V, _Vg, xc = _state_pressure(x, mg, U, P)
        ps += (p - ps) * lag
        if i % every == 0:
            _rhs(x, u, mg, U, P, k1)
            acc[j] = G0 - k1[1]
            pres[j] = ps
            strk[j] = xc
            temp[j] = U / (mg * cv)
            j += 1
    return acc, pres, strk, temp, u_sep


def toy_values(params: Mapping[str, float] | None = None) -> dict[str, float]:
    """Defaults updated with ``params``; unknown names raise ParameterError."""
    vals = {k: v[0] for k, v in TOY_PARAMETERS.items()}
    for k, v in (params or {}).items():
        if k not in vals:
            raise ParameterError(
                f"the toy simulator has no parameter {k!r}",
                field=f"parameter '{k}'",
                expected="one of " + ", ".join(TOY_PARAMETERS),
            )
        vals[k] = float(v)
    return vals


def toy_simulate(
    params: Mapping[str, float] | None = None,
    *,
    run_id: str = "toy",
    t_pre: float = 0.01,
    t_end: float = 0.15,
    sample_rate: float = 10_000.0,
    substeps: int = 10,
    configuration: str | None = "toy-drop",
) -> Run:
    """Simulate one toy drop; returns a Run (see the module docstring for channels).

    Raises
    ------
    ParameterError
        Unknown parameter or a value outside its bounds.
    SolverError
        When the solution leaves the physical range (bottoming out, negative gas mass).
    """
    vals = toy_values(params)
    for k, v in vals.items():
        lo, hi = TOY_PARAMETERS[k][2], TOY_PARAMETERS[k][3]
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ParameterError(
                f"value {v:g} is outside its bounds", field=f"parameter '{k}'", expected=f"{lo:g} <= value <= {hi:g}"
            )
    P = np.array([vals[k] for k in _ORDER], dtype=float)
    dt_out = 1.0 / sample_rate
    n_out_post = int(round(t_end / dt_out))
    acc, pres, strk, temp, u_sep = _integrate(P, n_out_post * substeps, dt_out / substeps, substeps)
    if not (np.all(np.isfinite(acc)) and np.all(np.isfinite(pres))) or np.max(strk) >= 0.999 * vals["bag_radius"]:
        raise SolverError(
            "the toy drop bottomed out or diverged",
            source="toy simulator",
            field=f"run '{run_id}'",
            expected="a stroke below the bag radius",
        )
    n_pre = int(round(t_pre / dt_out))
    p0 = vals["inflation_pressure"]
    accel = np.concatenate([np.zeros(n_pre), acc])
    pressure = np.concatenate([np.full(n_pre, p0), pres])
    stroke = np.concatenate([np.zeros(n_pre), strk])
    tgas = np.concatenate([np.full(n_pre, vals["gas_temperature"]), temp])
    common = dict(dt=dt_out, t0=-n_pre * dt_out)
    chans = [
        Channel("accel_plate_z", "acceleration", accel, meta={"location": "plate", "direction": "z"}, **common),
        Channel(
            "P1", "pressure", pressure, meta={"location": "bag1", "bag": 1, "pressure_reference": "absolute"}, **common
        ),
        Channel("stroke", "displacement", stroke, meta={"location": "bag1"}, **common),
        Channel("Tgas1", "temperature", tgas, meta={"location": "bag1", "bag": 1}, **common),
    ]
    # upward speed at separation (u > 0 compresses); NaN when the plate has not left the bag by t_end
    rebound = float(-u_sep)
    scalars = [
        Scalar("impact_velocity", vals["impact_velocity"], "velocity"),
        *([Scalar("rebound_velocity", rebound, "velocity")] if math.isfinite(rebound) else []),
    ]
    return Run(
        run_id,
        chans,
        configuration=configuration,
        scalars=scalars,
        meta={"kind": "simulated", "simulator": "correlate.calibrate.toy", "parameters": vals},
    )


def instrument(
    run: Run,
    *,
    seed: int = 0,
    noise: Mapping[str, float] | None = None,
    bias: Mapping[str, float] | None = None,
    mount_hz: float | None = 900.0,
    mount_zeta: float = 0.05,
    mount_channel: str = "accel_plate_z",
) -> Run:
    """Make a simulated run look measured: white noise, offsets and an accelerometer mount resonance.

    Parameters
    ----------
    noise : mapping channel -> standard deviation [SI]
        Default: 2 m/s^2 on acceleration, 30 Pa on pressure, 0.5 mm on stroke, 0.5 K on temperature.
    bias : mapping channel -> offset [SI]
    mount_hz, mount_zeta : float
        Natural frequency [Hz] and damping ratio of a second-order mount between
        plate and accelerometer (None: rigid mount).
    """
    from scipy import signal

    rng = np.random.default_rng(seed)
    noise = dict({"accel_plate_z": 2.0, "P1": 30.0, "stroke": 5e-4, "Tgas1": 0.5}, **(noise or {}))
    bias = dict(bias or {})
    chans = []
    for ch in run:
        y = np.array(ch.values, dtype=float)
        if ch.name == mount_channel and mount_hz:
            w = 2 * math.pi * mount_hz
            b, a = signal.bilinear([w * w], [1.0, 2 * mount_zeta * w, w * w], fs=ch.sample_rate)
            y = signal.lfilter(b, a, y)
        y = y + bias.get(ch.name, 0.0) + noise.get(ch.name, 0.0) * rng.standard_normal(y.size)
        chans.append(ch.with_values(y, step={"step": "instrument", "seed": seed}))
    return run.replace(channels=chans, meta={**run.meta, "kind": "measured"})


def toy_parameter(name: str, *, free: bool = True, per_run: bool = False, value=None) -> FitParameter:
    """A FitParameter of the toy simulator with its default bounds, scale and unit."""
    default, unit, lo, hi, scale, desc = TOY_PARAMETERS[name]
    off = default if name.split(".")[0] in TOY_EFFECTS or name.startswith("truth.") else None
    return FitParameter(
        name,
        default if value is None else value,
        (lo, hi),
        scale=scale,
        free=free,
        per_run=per_run,
        unit=unit,
        off_value=off,
        description=desc,
    )


def toy_predictor(run_settings: Mapping[str, Mapping[str, float]], **sim_options):
    """``predict_run(run_id, params)`` for the toy: per-run settings (impact speed...) overlaid by the fit's params."""

    def predict_run(run_id: str, params: dict) -> Run:
        vals = dict(run_settings.get(run_id, {}))
        vals.update(params)
        return toy_simulate(vals, run_id=run_id, **sim_options)

    return predict_run


def toy_candidates():
    """The toy's library effects as diagnosis candidates."""
    from .candidates import EffectCandidate

    return [
        EffectCandidate(name, [toy_parameter(p, free=True) for p in params]) for name, params in TOY_EFFECTS.items()
    ]


#: Parameters of the toy's "true" bag used by :func:`toy_campaign` (the model starts from the defaults).
TOY_TRUTH = {"vent_cda": 0.024, "bag_volume": 1.1, "inflation_pressure": 8.4e3, "bag_radius": 0.78}
#: Impact speeds [m/s] of the toy campaign's runs.
TOY_SPEEDS = (11.0, 13.5, 15.0, 17.0)
#: Model parameters a toy calibration frees by default.
TOY_FREE = ("vent_cda", "bag_volume", "inflation_pressure", "bag_radius", "vent_opening")


def toy_campaign(
    hidden: Mapping[str, float] | None = None,
    *,
    truth: Mapping[str, float] | None = None,
    speeds=TOY_SPEEDS,
    seed: int = 0,
    mount_hz: float | None = 900.0,
    t_pre: float = 0.02,
    noise: Mapping[str, float] | None = None,
):
    """Measured runs of a toy campaign: the true bag plus a hidden effect, instrumented.

    Returns
    -------
    measured : dict of run id to Run
    settings : dict of run id to the per-run configuration (impact speed)
    """
    truth = dict(TOY_TRUTH if truth is None else truth)
    truth.update(hidden or {})
    settings = {f"drop{i + 1:02d}": {"impact_velocity": float(v)} for i, v in enumerate(speeds)}
    measured = {}
    for i, (rid, s) in enumerate(settings.items()):
        sim = toy_simulate({**truth, **s}, run_id=rid, t_pre=t_pre)
        measured[rid] = instrument(sim, seed=seed + i, mount_hz=mount_hz, noise=noise)
    return measured, settings


def toy_problem(
    measured,
    settings,
    *,
    free=TOY_FREE,
    channels=("accel_plate_z", "P1"),
    window: tuple[float, float] | None = (-0.01, 0.15),
    extra=(),
    stride: int = 1,
):
    """A FitProblem of the toy campaign with the toy's default parameters as the starting model."""
    from .problem import FitProblem
    from .targets import ChannelTarget

    targets = [ChannelTarget(rid, c, window=window, stride=stride) for rid in measured for c in channels]
    params = [toy_parameter(n) for n in free] + list(extra)
    return FitProblem(measured, targets, params, predict_run=toy_predictor(settings), name="toy")
