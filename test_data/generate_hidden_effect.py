"""Generate the hidden-effect campaigns in test_data/hidden_*/ and test_data/no_hidden_effect/.

Each campaign is a plate-on-bag drop test series whose "measured" channels
come from the built-in simulator (:func:`correlate.sim.simulate`) with ONE
physical effect switched on that the campaign's starting model (``core``)
lacks, in a *truth form* that differs from the workbench's library form
(:mod:`hidden_truth`, next to this script; the workbench never imports it):

=========================  ===============================================  ==========================
campaign                   truth (what the workbench should find)           truth form
=========================  ===============================================  ==========================
hidden_heat_loss           heat loss gas -> fabric (library: heat_loss)      h = C |T - T_w|^(1/3)
hidden_leak                fabric leak (library: porosity_leak)              Darcy, mdot ~ rho (p - p_a);
                                                                             drop05 with the vent sealed
hidden_fabric_elasticity   fabric elasticity (library: fabric_elasticity)    stiffening, saturating dV
no_hidden_effect           nothing beyond the model                          --
=========================  ===============================================  ==========================

The truth of every campaign is also written to ``<campaign>/TRUTH.md`` for
humans; no workbench code reads that file, and the manifests do not carry the
``hidden_truth`` key.

Test set-up (``plate_drop.toml``, copied into each campaign folder): a 25 kg
rigid plate guided along z falls onto a pre-inflated spherical air bag
(r = 0.30 m) on a rigid floor with one vent, sealed until contact (its tape
bursts at contact, so the pre-trigger record holds the inflation state: the
configuration says so with open_time = 0, ramp = 0).  Four runs: two impact
velocities (nominal 4.0 and 6.0 m/s) x two inflation pressures (nominal 10
and 20 kPa gauge).  The "real" test differs from the nominal set-up the way a
real one does: the vent discharge coefficient is 0.60 (nominal 0.65) and the
impact velocities are 1-2 % below the light-gate values written in the
manifest.

Instrumentation (applied to the simulation, which is computed at 100 kHz):

- accelerometer on the plate: second-order mount resonance at 3.5 kHz,
  damping ratio 0.04; bias +0.6 g; white noise 0.3 g;
- bag pressure P1 (absolute): white noise 0.15 kPa;
- string potentiometer stroke: white noise 0.3 mm;
- 20 ms of pre-trigger free fall (time zero = first contact, a contact switch
  triggers the recorder), 150 ms after contact;
- anti-alias filter (8-pole Butterworth at 4 kHz, zero phase) and sampling at
  10 kHz; lab units in the files (ms, g, kPa, mm).

Files per run: ``<run>.csv`` (drop01, drop02, drop04) or an ISO/TS 13499
folder ``<run>_mme`` (drop03), written with the correlate.io writers;
``campaign.toml`` with the configuration, per-run overrides (impact speed,
inflation pressure), roles (drop03 is held out: role "validate"), reduction
settings and the starting model with its default free parameters.

Deterministic (fixed seeds, no timestamps); run from the repository root::

    .venv/bin/python test_data/generate_hidden_effect.py

The first run compiles the truth effects (about a minute); later runs use
numba's disk cache.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import hidden_truth as ht
from scipy import signal

from correlate.data import Channel, Run, Scalar
from correlate.io.csv import write_csv
from correlate.io.mme import write_mme
from correlate.sim import Model, simulate

G0 = 9.80665
CONFIG = "plate_drop.toml"
FS_SIM = 100_000.0  # simulation output rate [Hz]
FS_DAQ = 10_000.0  # recorder rate [Hz]
T_PRE = 0.020  # pre-trigger [s]
T_POST = 0.150  # recorded after contact [s]
CD_TRUE = 0.60  # nominal (configuration): 0.65
MOUNT_HZ, MOUNT_ZETA = 3500.0, 0.04
NOISE = {"accel_plate_z": 0.3 * G0, "P1": 150.0, "stroke": 3e-4}
BIAS = {"accel_plate_z": 0.6 * G0}
#: anti-alias filter of the recorder: 8-pole Butterworth at 4 kHz (unity gain at DC)
AA_SOS = signal.butter(8, 4000.0, fs=FS_SIM, output="sos")
UNITS = {"accel_plate_z": "g", "P1": "kPa", "stroke": "mm"}

#: run id -> (nominal impact speed [m/s], true/nominal speed, inflation pressure abs [Pa], role)
RUNS = {
    "drop01": (4.0, 0.988, 1.10e5, "fit"),
    "drop02": (6.0, 0.985, 1.10e5, "fit"),
    "drop03": (4.0, 0.982, 1.20e5, "validate"),
    "drop04": (6.0, 0.990, 1.20e5, "fit"),
}

#: campaign -> {run id: (nominal speed, true/nominal speed, pressure abs [Pa], role, extra overrides, description)}:
#: runs a lab adds to separate look-alikes (docs/diagnosis.md, "Separating look-alikes")
EXTRA_RUNS = {
    # a leak and a vent whose discharge grows with pressure are both outflows that rise with p - p_amb;
    # a drop with the vent taped shut has no vent flow at all, so only a leak acts there
    "hidden_leak": {"drop05": (4.0, 0.984, 1.10e5, "fit", {"config.vents.vent.area": 0.0}, "vent taped shut")},
}

#: campaign -> (truth effect class or None, its parameters, TRUTH.md text)
CAMPAIGNS = {
    "hidden_heat_loss": (
        ht.NaturalConvectionHeatLoss,
        {"C": 350.0},
        """\
Hidden effect: heat loss from the gas to the fabric, in the natural-convection-like form
dU/dt -= C A_wall |T - T_w|^(1/3) (T - T_w) with C = 350 W/m^2/K^(4/3), T_w = 293.15 K.
With the temperature rises of these drops (5-25 K) the effective coefficient
h = C |dT|^(1/3) is 600-1000 W/m^2/K at the pressure peak, falling toward zero as the gas
returns to the wall temperature. The library's heat_loss uses a constant h.
Visible failure of the adiabatic model: after separation the measured pressure relaxes to a
plateau several kPa below the model's; the rebound of the model is too high.
Expected verdict: heat_loss (constant-h equivalent several hundred W/m^2/K).""",
    ),
    "hidden_leak": (
        ht.LaminarLeak,
        {"kappa": 1.5e-6},
        """\
Hidden effect: gas leak through the fabric in the Darcy (laminar) form
dm/dt = -kappa A_wall rho (p - p_amb), kappa = 1.5e-6 m/s/Pa: the bag loses
kappa A_wall (p - p_amb) / V = 1.5-3 % of its gas per 100 ms at 10-20 kPa gauge.
The library's porosity_leak uses the Bernoulli form f A_wall sqrt(2 rho (p - p_amb));
equivalent f at 15 kPa gauge: kappa sqrt(rho dp / 2) ~ 1.5e-4.
Run drop05 was made with the vent taped shut (overrides config.vents.vent.area = 0):
there a vent whose discharge grows with pressure (pressure_dependent_cd, the look-alike of a
leak when the vent is open all the time) does nothing, while the leak makes the pressure decay
after the rebound with no plateau.
Expected verdict: porosity_leak, separated from pressure_dependent_cd by drop05.""",
    ),
    "hidden_fabric_elasticity": (
        ht.StiffeningFabric,
        {"k": 1.0, "p_s": 2.0e4},
        """\
Hidden effect: elastic fabric with a stiffening (saturating) volume compliance
V = V_geom + k C_m dp / (1 + |dp| / p_s), k = 1.0, p_s = 20 kPa, C_m the thin-membrane
compliance of the bag (E = 200 MPa, t = 0.3 mm, nu = 0.4; C_m = 5.1e-7 m^3/Pa): the volume
grows by about 5 % (5e-3 m^3 of 0.113 m^3) at a 20 kPa pressure rise. The library's
fabric_elasticity is linear: V = V_geom + k C_m dp.
Visible failure of the rigid-bag model: the acceleration and pressure peaks are too high and
too early, the contact too short.
Expected verdict: fabric_elasticity with k between 0.3 and 1.0 (the secant over the pressure
swing of these drops).""",
    ),
    "no_hidden_effect": (
        None,
        {},
        """\
No hidden effect: the measured data come from the starting model itself (core: adiabatic
gas, vent, cap contact) with the true vent Cd and impact velocities.
Expected verdict: no missing effect found at this noise level.""",
    ),
}

MANIFEST = """\
# Plate-on-bag drop tests with a hidden physical effect: written by
# test_data/generate_hidden_effect.py (see its docstring for the set-up and the
# instrumentation). The starting model is the simulator's core model.

[campaign]
name = "{name}"
description = "25 kg plate on a pre-inflated 0.3 m spherical bag, 2 velocities x 2 pressures"
laboratory = "synthetic (correlate.sim + instrumentation model)"

[reduction]
time_zero = "none"          # the recorder is triggered by a contact switch: t = 0 is contact
cfc = {{ acceleration = 600, pressure = 600 }}

[model]
base = "core"
free = ["config.vents.vent.cd", "config.impact.speed"]
channels = ["accel_plate_z", "P1"]
window = [0.0, 0.149]
"""

RUN_TOML = """
[[run]]
id = "{rid}"
configuration = "plate_drop.toml"
files = ["{file}"]
role = "{role}"
description = "{description}"
overrides = {overrides}
[run.scalars]
impact_velocity = {{ value = {v:.3f}, unit = "m/s", uncertainty = 0.05, source = "light gate" }}
"""


def _mount(y: np.ndarray, fs: float) -> np.ndarray:
    w = 2 * np.pi * MOUNT_HZ
    b, a = signal.bilinear([w * w], [1.0, 2 * MOUNT_ZETA * w, w * w], fs=fs)
    return signal.lfilter(b, a, y)


def run_specs(name: str) -> dict:
    """Run id -> (nominal speed, true/nominal speed, pressure abs [Pa], role, extra overrides, description)."""
    out = {rid: (*spec, {}, "") for rid, spec in RUNS.items()}
    out.update(EXTRA_RUNS.get(name, {}))
    return out


def measured_run(run_id: str, model: Model, config: Path, seed: int, spec: tuple | None = None) -> Run:
    """One instrumented "measured" run of the truth model."""
    v_nom, ratio, p0, _, extra, _ = spec if spec is not None else (*RUNS[run_id], {}, "")
    sim = simulate(
        config,
        model,
        overrides={
            "config.impact.speed": v_nom * ratio,
            "config.bags.bag.pressure": p0,
            "config.vents.vent.cd": CD_TRUE,
            **extra,
        },
        t_end=T_POST,
        sample_rate=FS_SIM,
        run_id=run_id,
    )
    rng = np.random.default_rng(seed)
    n_pre = int(round(T_PRE * FS_SIM))
    q = int(FS_SIM / FS_DAQ)
    chans = []
    for name in ("accel_plate_z", "P1", "stroke"):
        ch = sim[name]
        # free fall before contact: zero specific force, initial pressure, no stroke
        y = np.concatenate([np.full(n_pre, ch.values[0]), ch.values])
        if name == "accel_plate_z":
            y = _mount(y, FS_SIM)
        y = y + BIAS.get(name, 0.0)
        y = signal.sosfiltfilt(AA_SOS, y)[::q]
        y = y + NOISE[name] * rng.standard_normal(y.size)
        chans.append(
            Channel(
                name,
                ch.quantity,
                y,
                dt=1.0 / FS_DAQ,
                t0=-T_PRE,
                meta={k: v for k, v in ch.meta.items() if k in ("location", "bag", "direction", "pressure_reference")},
            )
        )
    return Run(
        run_id,
        chans,
        configuration="plate_drop",
        scalars=[Scalar("impact_velocity", v_nom, "velocity")],
        meta={"kind": "measured"},
    )


def _overrides_toml(v: float, p: float, extra: dict) -> str:
    items = [f'"config.impact.speed" = {v:.3f}', f'"config.bags.bag.pressure" = {p:.1f}']
    items += [f'"{k}" = {float(val)!r}' for k, val in extra.items()]
    return "{ " + ", ".join(items) + " }"


def generate(
    root: Path = HERE, names=None, *, seed_offset: int = 0, params: dict | None = None, folder_name: str | None = None
) -> list[Path]:
    """Write campaigns; returns the campaign folders.

    Parameters
    ----------
    root : Path
        Where the campaign folders go (default: next to this script).
    names : list of str, optional
        Campaigns to write (default all of :data:`CAMPAIGNS`).
    seed_offset : int
        Added to every noise seed (the campaigns in test_data use 0; tests repeat the
        no-effect campaign with other noise realisations).
    params : dict, optional
        Truth parameters replacing a campaign's (experiments with the effect size).
    folder_name : str, optional
        Folder name for a single campaign (default its name).
    """
    cfg_src = HERE / "hidden_effect_plate_drop.toml"
    out = []
    for ci, (name, (effect, cparams, truth)) in enumerate(CAMPAIGNS.items()):
        if names is not None and name not in names:
            continue
        folder = root / (folder_name or name)
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        shutil.copyfile(cfg_src, folder / CONFIG)
        model = Model.named("core")
        if effect is not None:
            model = model.with_effect(effect, **(params if params is not None else cparams))
        manifest = MANIFEST.format(name=name)
        for i, (rid, spec) in enumerate(run_specs(name).items()):
            run = measured_run(rid, model, folder / CONFIG, seed=1000 * ci + i + seed_offset, spec=spec)
            header = {
                "Laboratory": "correlate hidden-effect generator",
                "Sample rate": "10000 Hz",
                "Comment": "time zero at first contact (contact switch)",
            }
            if rid == "drop03":
                write_mme(
                    folder / f"{rid}_mme",
                    run,
                    test_number=rid,
                    units=UNITS,
                    digits=7,
                    laboratory="correlate hidden-effect generator",
                    comments=["Time zero: contact switch"],
                    overwrite=True,
                )
                fname = f"{rid}_mme"
            else:
                write_csv(folder / f"{rid}.csv", run, units=UNITS, time_unit="ms", digits=7, header=header)
                fname = f"{rid}.csv"
            v_nom, _, p0, role, extra, desc = spec
            description = f"{v_nom:.1f} m/s, {(p0 - 1e5) / 1e3:.0f} kPa gauge" + (f", {desc}" if desc else "")
            manifest += RUN_TOML.format(
                rid=rid,
                file=fname,
                role=role,
                v=v_nom,
                description=description,
                overrides=_overrides_toml(v_nom, p0, extra),
            )
        (folder / "campaign.toml").write_text(manifest)
        (folder / "TRUTH.md").write_text(
            f"# {name}: the truth (for humans; the workbench never reads this)\n\n"
            f"{truth}\n\nGenerated by test_data/generate_hidden_effect.py.\n"
        )
        out.append(folder)
    return out


def main() -> int:
    for folder in generate():
        size = sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())
        print(f"{folder.relative_to(HERE.parent)}  {size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
