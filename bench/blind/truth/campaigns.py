"""Random blind campaigns: configuration, hidden truth, user set-up; written as workbench folders.

:func:`draw` makes one :class:`CampaignPlan` from a seed and a truth class; :func:`write`
simulates its runs with :mod:`.physics`, records them with :mod:`.instruments` and writes

- ``<folder>/campaign.toml`` (manifest), ``<folder>/bag.toml`` (the nominal configuration:
  what the engineer believes), ``<folder>/<run>.csv`` (lab units: ms, g, kPa, mm, degC);
- the truth as a dict (the benchmark keeps it apart from the folder, as ``truth.json``).

Truth classes: ``null`` (nothing hidden), ``single`` (one library effect in its truth form),
``pair`` (two), ``outside`` (an effect outside the library), ``sensor`` (a thermocouple lag
or a pressure-transducer offset the manifest does not declare).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from correlate.data import Channel, Run
from correlate.io.csv import write_csv

from .effects import LIBRARY_NAME
from .instruments import Instruments, record
from .physics import G0, Chamber, Drop, simulate

T_PRE = 0.030  # pre-trigger free fall [s] (the workbench sets impact.lead from it)
LIBRARY_TRUTHS = [k for k, v in LIBRARY_NAME.items() if v is not None]
OUTSIDE_TRUTHS = [k for k, v in LIBRARY_NAME.items() if v is None]
SENSOR_TRUTHS = ["thermocouple_lag", "transducer_offset"]

#: typical (clearly visible) strength of each truth effect; draws span 0.15-1.5 of it (log-uniform)
TYPICAL = {
    "wall_heating": {"h": 150.0},  # [W/m^2/K]
    "forchheimer_leak": {"f": 2e-4},  # porous area fraction [-]; laminar coefficient set per bag
    "fabric_cubic": {"k": 2.0},
    "skin_arrest": {"k": 8.0},
    "rim_damping": {"c": 60.0},  # [N s/m^2] per metre of rim
    "acoustic_lag": {"k": 3.0},
    "cd_sqrt": {"k": 0.5},
    "patch_growth": {"b": 1.0},
    "pressure_porosity": {"f": 3e-4},
    "speed_heat": {"C": 300.0},  # [W/m^2/K / (m/s)^0.8]
}
#: pairs of library truths hidden together (different physics, both observable in any bag)
PAIRS = [
    ("wall_heating", "forchheimer_leak"),
    ("fabric_cubic", "skin_arrest"),
    ("forchheimer_leak", "fabric_cubic"),
    ("wall_heating", "rim_damping"),
    ("acoustic_lag", "forchheimer_leak"),
    ("fabric_cubic", "wall_heating"),
    ("skin_arrest", "forchheimer_leak"),
    ("rim_damping", "fabric_cubic"),
]
#: the class of each campaign, by index modulo 60 (12 null, 24 single, 8 pairs, 9 outside, 7 sensor)
TEMPLATE = ["null"] * 12 + ["single"] * 24 + ["pair"] * 8 + ["outside"] * 9 + ["sensor"] * 7


@dataclass
class RunPlan:
    """One run: the truth drop, what the lab measured of it, and what the manifest says."""

    run_id: str
    drop: Drop
    role: str
    gate_speed: float  # light-gate speed at contact [m/s]
    gauge_pressure: float  # pre-contact reading of P1 [Pa abs], what the overrides give
    nominal_overrides: dict = field(default_factory=dict)


@dataclass
class CampaignPlan:
    """One campaign: truth, instruments and the user's set-up."""

    name: str
    truth_class: str
    hidden: dict  # truth effect -> parameters (physical effects)
    sensor: dict  # {"kind": ..., ...} or {}
    runs: list[RunPlan]
    nominal: dict  # the configuration the engineer believes (a raw configuration dict)
    instruments: Instruments
    setup: dict  # user set-up: free parameters, measured scalars, fitted channels, window
    temperature: bool  # a thermocouple in chamber 0


def _chambers(rng, p0: float, T0: float) -> list[Chamber]:
    n_ch = int(rng.choice([1, 2, 3, 4], p=[0.2, 0.3, 0.25, 0.25]))
    n_lobes = int(rng.choice([1, 2, 3], p=[0.4, 0.35, 0.25]))
    R0 = float(rng.uniform(0.18, 0.32))
    radii = [R0] + [R0 * float(rng.uniform(0.85, 0.98)) for _ in range(n_lobes - 1)]
    centres, x = [], 0.0
    for i, r in enumerate(radii):
        if i:
            x += radii[i - 1] + r + 0.02
        centres.append((x, 0.0))
    chambers = [Chamber(radii, centres, p0, T0)]
    for j in range(n_ch - 1):
        rs = R0 * float(rng.uniform(0.6, 0.95))
        ang = math.pi / 2 + j * math.pi / max(1, n_ch - 1)
        d = R0 + rs + 0.05
        chambers.append(Chamber([rs], [(d * math.cos(ang), d * math.sin(ang) + 0.0)], p0, T0))
    return chambers


def _hidden(rng, cls: str, has_vent: bool) -> tuple[dict, dict]:
    """(physical truth effects with parameters, sensor artefact) of a campaign of class ``cls``."""

    def strength(name):
        s = float(np.exp(rng.uniform(np.log(0.15), np.log(1.5))))
        return {k: v * s for k, v in TYPICAL[name].items()}, s

    hidden, sensor = {}, {}
    if cls == "single":
        name = LIBRARY_TRUTHS[int(rng.integers(len(LIBRARY_TRUTHS)))]
        hidden[name], _ = strength(name)
    elif cls == "pair":
        for name in PAIRS[int(rng.integers(len(PAIRS)))]:
            # pairs at visible strengths (0.7-1.5 of typical): the target is that both are found
            s = float(rng.uniform(0.7, 1.5))
            hidden[name] = {k: v * s for k, v in TYPICAL[name].items()}
    elif cls == "outside":
        name = OUTSIDE_TRUTHS[int(rng.integers(len(OUTSIDE_TRUTHS)))]
        hidden[name], _ = strength(name)
    elif cls == "sensor":
        kind = SENSOR_TRUTHS[int(rng.integers(2))]
        if kind == "thermocouple_lag":
            sensor = {"kind": kind, "channel": "Tgas1", "tau": float(rng.uniform(0.02, 0.06))}
        else:
            sensor = {"kind": kind, "channel": "P1", "offset": float(rng.choice([-1, 1]) * rng.uniform(600.0, 2500.0))}
    return hidden, sensor


def _finish_hidden(hidden: dict, p0: float, T0: float) -> None:
    if "forchheimer_leak" in hidden:
        rho0 = p0 / ((1005.0 - 718.0) * T0)
        dp0 = 0.5 * (p0 - 1.0)  # laminar and inertial parts comparable near the inflation gauge
        hidden["forchheimer_leak"]["a"] = math.sqrt(2.0 * rho0 * max(dp0, 100.0))


def _nominal_config(d: Drop, fabric: dict, t_post: float, temperature: bool) -> dict:
    """The configuration file the engineer writes (nominal values)."""
    bags = []
    for i, c in enumerate(d.chambers):
        bags.append(
            {
                "name": f"c{i + 1}",
                "number": i + 1,
                "body": "world",
                "lobes": [
                    {"name": f"l{k + 1}", "center": [x, y, r], "radius": r}
                    for k, (r, (x, y)) in enumerate(zip(c.radii, c.centres))
                ],
                "volume": c.volume,
                "wall_area": c.wall_area,
                "pressure": c.pressure,
                "temperature": c.temperature,
                "fabric": dict(fabric),
            }
        )
    cfg = {
        "name": "blind-drop",
        "description": "plate dropped onto a multi-chamber bag in a vacuum chamber (blind benchmark)",
        "gravity": [0.0, 0.0, -G0],
        "gas": {"name": "air"},
        "ambient": {"pressure": d.p_amb, "temperature": d.T_amb},
        "bodies": [
            {
                "name": "plate",
                "mass": d.mass,
                "motion": "axis",
                "axis": [0.0, 0.0, 1.0],
                "position": [0.0, 0.0, d.z_contact],
            }
        ],
        "bags": bags,
        "orifices": [
            {"name": f"o{b + 1}", "between": [f"c{a + 1}", f"c{b + 1}"], "area": area, "cd": 0.6}
            for a, b, area, _ in d.orifices
        ],
        "vents": [{"name": "vent", "bag": "c1", "area": d.vent[0], "cd": 0.65}] if d.vent else [],
        "surfaces": [
            {"name": "plate", "kind": "plane", "body": "plate", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, -1.0]}
        ],
        "contact": {"bag_bag": False},
        "impact": {
            "body": "plate",
            "surface": "plate",
            "bag": "c1",
            "payload": "world",
            "speed": d.speed,
            "direction": [0.0, 0.0, -1.0],
        },
        "end": {"t_end": t_post, "rebound": False},
        "output": {"sample_rate": 10000.0},
        "channels": [{"name": "accel_plate_z", "kind": "specific_force", "body": "plate", "axis": [0.0, 0.0, 1.0]}]
        + [{"name": f"P{i + 1}", "kind": "pressure", "bag": f"c{i + 1}"} for i in range(len(d.chambers))]
        + [{"name": "stroke", "kind": "stroke"}]
        + ([{"name": "Tgas1", "kind": "temperature", "bag": "c1"}] if temperature else []),
    }
    if not cfg["vents"]:
        del cfg["vents"]
    if not cfg["orifices"]:
        del cfg["orifices"]
    return cfg


def _setup(rng, d: Drop, temperature: bool, sensor: dict) -> dict:
    """The user's choices: free parameters, measured scalars, fitted channels, window."""
    speed_mode = str(rng.choice(["tied", "free", "fixed"], p=[0.7, 0.15, 0.15]))
    pressure_measured = bool(rng.random() < 0.5) or sensor.get("kind") == "transducer_offset"
    free_vent = d.vent is not None and bool(rng.random() < 0.8)
    free_orifice = bool(d.orifices) and bool(rng.random() < 0.4)
    channels = ["accel_plate_z"]
    if rng.random() < 0.9 or sensor.get("channel") == "P1":
        channels.append("P1")
    channels += [f"P{i + 1}" for i in range(1, len(d.chambers)) if rng.random() < 0.5]
    if rng.random() < 0.3:
        channels.append("stroke")
    fit_temperature = temperature and (bool(rng.random() < 0.5) or sensor.get("kind") == "thermocouple_lag")
    if fit_temperature:
        channels.append("Tgas1")
    if speed_mode == "fixed" and not (pressure_measured or free_vent or free_orifice):
        speed_mode = "tied"  # something must be free to calibrate
    return {
        "speed": speed_mode,
        "pressure_measured": pressure_measured,
        "free_vent_cd": free_vent,
        "free_orifice_cd": free_orifice,
        "channels": channels,
        "window": None if rng.random() < 0.5 else [-T_PRE, None],
    }


def _check_drop(d: Drop) -> bool:
    """A drop the bag stops without bottoming out (cap height below 0.6 R of the main lobe)."""
    r = simulate(d, fs=10_000.0, rtol=1e-5)
    R0 = d.chambers[0].radii[0]
    return bool(r["stroke"].max() < 0.6 * R0 and np.all(np.isfinite(r["p"])))


def draw(
    seed: int, index: int, cls: str | None = None, *, small: bool = False, hidden: dict | None = None
) -> CampaignPlan:
    """One random campaign (deterministic in ``seed`` and ``index``).

    ``small``: one chamber of one lobe, three runs of 0.1 s, accelerometer and P1 fitted, the
    light gate tied (the fixed subset of the test suite).  ``hidden``: these truth effects
    (name -> parameters) instead of the drawn ones.
    """
    rng = np.random.default_rng([seed, index])
    cls = cls or TEMPLATE[index % len(TEMPLATE)]
    p_amb = float(rng.choice([rng.uniform(500.0, 1000.0), rng.uniform(2e4, 1.013e5)]))
    T0 = float(rng.uniform(280.0, 300.0))
    dp0 = float(rng.uniform(6e3, 25e3))
    chambers = _chambers(rng, p_amb + dp0, T0)
    if small:
        chambers = [Chamber(chambers[0].radii[:1], chambers[0].centres[:1], p_amb + dp0, T0)]
    V0 = chambers[0].volume
    vent = (float(rng.uniform(2e-4, 12e-4) * (V0 / 0.1) ** (2 / 3)), 0.65) if rng.random() < 0.7 else None
    orifices = [(0, j, float(rng.uniform(5e-4, 40e-4)), 0.6) for j in range(1, len(chambers))]
    fabric = {
        "thickness": float(rng.uniform(0.3e-3, 1.0e-3)),
        "density": 1100.0,
        "E": float(rng.uniform(1.5e8, 4e8)),
        "nu": 0.4,
    }
    hidden_drawn, sensor = _hidden(rng, cls, vent is not None)
    hidden = dict(hidden_drawn if hidden is None else hidden)
    _finish_hidden(hidden, dp0, T0)
    temperature = bool(rng.random() < 0.5) or sensor.get("kind") == "thermocouple_lag"
    speed = float(rng.uniform(3.0, 8.0))
    # payload mass from an energy budget: the bag should stop it near 0.4 R of cap on the main lobe
    R0 = chambers[0].radii[0]
    h = 0.4 * R0
    cap = math.pi * h * h * (3 * R0 - h) / 3 * len(chambers[0].radii)
    mass = float(np.clip(2.0 * rng.uniform(1.0, 2.0) * dp0 * cap / speed**2, 5.0, 120.0))
    t_post = float(rng.uniform(0.12, 0.20)) if not small else 0.10
    temperature = temperature and not small
    base = Drop(mass, speed, chambers, orifices, vent, p_amb, T0, fabric, T_PRE, t_post, dict(hidden))
    for _ in range(8):  # slow down until the bag holds the fastest run
        fast = _variant(base, speed * 1.15, 1.0)
        if _check_drop(fast):
            break
        speed *= 0.85
        base.speed = speed
    ins = Instruments(
        mount_hz=float(rng.uniform(2500.0, 5000.0)),
        mount_zeta=float(rng.uniform(0.03, 0.08)),
        accel_bias=float(rng.uniform(-1.0, 1.0) * G0),
        accel_noise=float(rng.uniform(0.1, 0.5) * G0),
        pressure_noise=float(rng.uniform(50.0, 300.0)),
        stroke_noise=float(rng.uniform(2e-4, 6e-4)),
        temperature_noise=float(rng.uniform(0.1, 0.4)),
        tc_tau=sensor.get("tau", float(rng.uniform(0.003, 0.010))),
        offsets={sensor["channel"]: sensor["offset"]} if sensor.get("kind") == "transducer_offset" else {},
    )
    setup = _setup(rng, base, temperature, sensor)
    if small:
        setup.update(speed="tied", pressure_measured=False, free_orifice_cd=False, channels=["accel_plate_z", "P1"])
    true_vent_cd = 0.65 * float(rng.uniform(0.85, 1.1)) if setup["free_vent_cd"] else 0.65
    true_or_cd = 0.6 * float(rng.uniform(0.9, 1.1)) if setup["free_orifice_cd"] else 0.6
    runs = _runs(rng, base, speed, dp0, p_amb, true_vent_cd, true_or_cd, setup, 3 if small else None)
    nominal = _nominal_config(base, fabric, t_post, temperature)
    return CampaignPlan(f"blind{index:03d}", cls, hidden, sensor, runs, nominal, ins, setup, temperature)


def _variant(base: Drop, speed: float, p_scale: float, vent_cd=None, or_cd=None) -> Drop:
    dp0 = base.chambers[0].pressure - base.p_amb
    chambers = [Chamber(c.radii, c.centres, base.p_amb + dp0 * p_scale, c.temperature) for c in base.chambers]
    vent = (base.vent[0], vent_cd or base.vent[1]) if base.vent else None
    # only the first orifice's cd may differ from nominal (the one the user may free: o2)
    orifices = [(a, b, area, (or_cd or cd) if i == 0 else cd) for i, (a, b, area, cd) in enumerate(base.orifices)]
    return Drop(
        base.mass,
        speed,
        chambers,
        orifices,
        vent,
        base.p_amb,
        base.T_amb,
        base.fabric,
        base.t_pre,
        base.t_post,
        dict(base.effects),
    )


def _runs(rng, base, speed, dp0, p_amb, vent_cd, or_cd, setup, n_runs=None) -> list[RunPlan]:
    n_drawn = int(rng.choice([3, 4], p=[0.6, 0.4]))
    n_runs = n_runs or n_drawn
    grid = [(0.85, 1.0), (1.15, 1.0), (1.0, 1.35), (0.9, 1.35)][:n_runs]
    validate = int(rng.integers(n_runs))
    runs = []
    u_gate = float(rng.uniform(0.02, 0.05))
    u_p = 0.005 * dp0
    for i, (vs, ps) in enumerate(grid):
        v_true = speed * vs
        d = _variant(base, v_true, ps, vent_cd, or_cd)
        p_true = d.chambers[0].pressure
        gate = v_true + u_gate * float(rng.standard_normal())
        if setup["speed"] == "fixed":
            gate = v_true  # the engineer fixes the speed because it is known (a precise measurement)
        gauge = p_true + (u_p * float(rng.standard_normal()) if setup["pressure_measured"] else 0.0)
        rp = RunPlan(f"drop{i + 1:02d}", d, "validate" if i == validate else "fit", gate, gauge)
        rp.nominal_overrides = {"u_gate": u_gate, "u_p": u_p}
        runs.append(rp)
    return runs


# ---------------------------------------------------------------------------- writing

UNITS = {"accel_plate_z": "g", "stroke": "mm", "Tgas1": "degC"}
QUANTITY = {"accel_plate_z": "acceleration", "stroke": "displacement", "Tgas1": "temperature"}


def _run_toml(plan: CampaignPlan, rp: RunPlan) -> dict:
    s = plan.setup
    u_gate, u_p = rp.nominal_overrides["u_gate"], rp.nominal_overrides["u_p"]
    overrides: dict = {}
    scalars = {
        "impact_velocity": {
            "value": round(rp.gate_speed, 4),
            "unit": "m/s",
            "uncertainty": round(u_gate, 4),
            "source": "light gate",
        }
    }
    if s["speed"] == "tied":
        scalars["impact_velocity"]["parameter"] = "config.impact.speed"
    overrides["config.impact.speed"] = round(rp.gate_speed, 4)
    for i in range(len(rp.drop.chambers)):
        key = f"config.bags.c{i + 1}.pressure"
        if s["pressure_measured"]:
            overrides[key] = {
                "value": round(rp.gauge_pressure, 1),
                "uncertainty": round(u_p, 1),
                "source": "pre-contact gauge",
            }
        else:
            overrides[key] = round(rp.gauge_pressure, 1)
    v, dp = rp.gate_speed, (rp.gauge_pressure - rp.drop.p_amb) / 1e3
    return {
        "id": rp.run_id,
        "configuration": "bag.toml",
        "files": [f"{rp.run_id}.csv"],
        "role": rp.role,
        "description": f"{v:.2f} m/s, {dp:.1f} kPa gauge",
        "overrides": overrides,
        "scalars": scalars,
    }


def manifest(plan: CampaignPlan) -> dict:
    """The campaign.toml of a plan (a dict for tomli_w)."""
    s = plan.setup
    free = []
    if s["speed"] in ("tied", "free"):
        free.append("config.impact.speed")
    if s["free_vent_cd"]:
        free.append("config.vents.vent.cd")
    if s["free_orifice_cd"]:
        free.append("config.orifices.o2.cd")
    if s["pressure_measured"]:
        # a gauge reading given with its uncertainty is fitted with that prior (per run)
        free += [f"config.bags.c{i + 1}.pressure" for i in range(len(plan.runs[0].drop.chambers))]
    model = {"base": "core", "free": free, "channels": s["channels"]}
    t_post = plan.runs[0].drop.t_post
    if s["window"] is not None:
        model["window"] = [-T_PRE, round(t_post - 0.002, 4)]
    out = {
        "campaign": {
            "name": plan.name,
            "description": f"plate on a {len(plan.runs[0].drop.chambers)}-chamber bag, {len(plan.runs)} drops",
            "laboratory": "blind benchmark generator (bench/blind/truth)",
        },
        "reduction": {"time_zero": "none", "cfc": {"acceleration": 600, "pressure": 600}},
        "model": model,
    }
    if plan.temperature:
        declared = plan.instruments.tc_tau if plan.sensor.get("kind") != "thermocouple_lag" else 0.0
        if declared > 0:
            out["sensors"] = {"Tgas1": {"time_constant": round(declared, 4)}}
    out["run"] = [_run_toml(plan, rp) for rp in plan.runs]
    return out


def _effect_size(plan: CampaignPlan, recs: dict, clean_off: dict) -> float:
    """RMS over fitted channels and fit runs (after contact) of (with - without hidden truth) / noise."""
    sig = {
        "accel_plate_z": plan.instruments.accel_noise,
        "stroke": plan.instruments.stroke_noise,
        "Tgas1": plan.instruments.temperature_noise,
    }
    acc = []
    for rp in plan.runs:
        if rp.role != "fit":
            continue
        r, r0 = recs[rp.run_id], clean_off[rp.run_id]
        post = r["t"] >= 0.0
        for ch in plan.setup["channels"]:
            s = sig.get(ch, plan.instruments.pressure_noise)
            acc.append(np.mean(((r["clean:" + ch] - r0["clean:" + ch])[post] / s) ** 2))
    return float(np.sqrt(np.mean(acc))) if acc else 0.0


def write(plan: CampaignPlan, folder: Path, seed: int) -> dict:
    """Simulate, record and write the campaign into ``folder``; returns its truth (a dict)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "bag.toml").write_text(tomli_w.dumps(plan.nominal))
    recs, offs = {}, {}
    for i, rp in enumerate(plan.runs):
        rng = np.random.default_rng([seed, i, 7])
        sim = simulate(rp.drop)
        recs[rp.run_id] = rec = record(sim, plan.instruments, rng, temperature=plan.temperature)
        chans = [
            Channel(
                name, QUANTITY.get(name, "pressure"), rec[name], dt=1.0 / plan.instruments.fs_daq, t0=float(rec["t"][0])
            )
            for name in rec
            if name != "t" and not name.startswith("clean:")
        ]
        units = {**UNITS, **{c.name: "kPa" for c in chans if c.name.startswith("P")}}
        header = {"Laboratory": "blind benchmark generator", "Comment": "time zero at first contact (contact switch)"}
        write_csv(
            folder / f"{rp.run_id}.csv",
            Run(rp.run_id, chans, configuration="bag"),
            units=units,
            time_unit="ms",
            digits=8,
            header=header,
        )
        if (plan.hidden or plan.sensor) and rp.role == "fit":
            off = _variant(rp.drop, rp.drop.speed, 1.0)
            off.effects = {}
            ins0 = Instruments(**{**plan.instruments.__dict__, "offsets": {}, "tc_tau": _declared_tau(plan)})
            offs[rp.run_id] = record(simulate(off), ins0, np.random.default_rng(0), temperature=plan.temperature)
    (folder / "campaign.toml").write_text(
        "# Blind benchmark campaign written by bench/blind/truth (the truth is kept apart).\n"
        + tomli_w.dumps(manifest(plan))
    )
    size = _effect_size(plan, recs, offs) if offs else 0.0
    return truth_dict(plan, size)


def _declared_tau(plan: CampaignPlan) -> float:
    return 0.0 if plan.sensor.get("kind") == "thermocouple_lag" else plan.instruments.tc_tau


def truth_dict(plan: CampaignPlan, effect_size: float) -> dict:
    """What the runner compares verdicts with."""
    lib = sorted({LIBRARY_NAME[k] for k in plan.hidden if LIBRARY_NAME[k]})
    d0 = plan.runs[0].drop
    return {
        "campaign": plan.name,
        "class": plan.truth_class,
        "hidden": plan.hidden,
        "library_names": lib,
        "outside": [k for k in plan.hidden if LIBRARY_NAME[k] is None],
        "sensor": plan.sensor,
        "effect_size": effect_size,
        "chambers": len(d0.chambers),
        "lobes": len(d0.chambers[0].radii),
        "vent": d0.vent is not None,
        "ambient_pa": d0.p_amb,
        "setup": plan.setup,
        "runs": {
            rp.run_id: {
                "speed": rp.drop.speed,
                "gate": rp.gate_speed,
                "pressure": rp.drop.chambers[0].pressure,
                "vent_cd": rp.drop.vent[1] if rp.drop.vent else None,
                "role": rp.role,
            }
            for rp in plan.runs
        },
    }
