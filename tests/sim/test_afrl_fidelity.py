"""The AFRL presets against the values the AFRL report states (test_data/afrl/paper_values.csv), and the
deployment effects (fold_resistance, wall_patch, fabric_damping): off values, what each changes."""

import csv
import pathlib

import numpy as np
import pytest

from correlate.sim import Model, simulate

VALUES = pathlib.Path(__file__).resolve().parents[2] / "test_data" / "afrl" / "paper_values.csv"


def _paper():
    lines = [ln for ln in VALUES.read_text().splitlines() if ln and not ln.startswith("#")]
    return list(csv.DictReader(lines))


def _peak_time_ms(ch):
    return 1e3 * float(ch.time[np.argmax(ch.values)])


@pytest.fixture(scope="module")
def runs():
    return {p: simulate(p, "afrl-correlated") for p in ("afrl-inflation", "afrl-wall", "afrl-sphere")}


def _quantity(run, q):
    f = run.meta["features"]
    return {
        "volume1_peak_L": lambda: f["volume1_peak_L"],
        "t_P1_peak_ms": lambda: _peak_time_ms(run["P1"]),
        "t_contact_ms": lambda: 1e3 * f["t_contact_s"],
        "force_wall_peak_N": lambda: float(np.max(run["force_wall"].values)),
        "t_force_wall_peak_ms": lambda: _peak_time_ms(run["force_wall"]),
        "contact_time_ms": lambda: 1e3 * f["contact_time_s"],
        "peak_accel_sphere_x_g": lambda: f["peak_accel_sphere_x_g"],
        "rebound_velocity_m_s": lambda: f["rebound_velocity_m_s"],
    }[q]()


@pytest.mark.parametrize(
    "row", [r for r in _paper() if r["target"] == "yes"], ids=lambda r: f"{r['preset']}-{r['quantity']}"
)
def test_within_15_percent_of_the_report(row, runs):
    value = _quantity(runs[row["preset"]], row["quantity"])
    paper = float(row["value"])
    assert abs(value / paper - 1) <= 0.15, f"{row['quantity']}: {value:.4g} against the report's {paper} {row['unit']}"


def test_folded_bag_pressure_peaks_first(runs):
    # the report: the gas flowing into the small folded volume gives the high initial pressure (8-10 ms)
    p = runs["afrl-inflation"]["P1"]
    t_peak = _peak_time_ms(p)
    assert 8.0 * 0.85 <= t_peak <= 10.0 * 1.15
    later = p.values[p.time > 0.015]
    assert later.min() < p.values.max() - 0.3 * (p.values.max() - 1e5)  # a real peak, not a plateau


def test_wall_force_drops_then_peaks_then_oscillates(runs):
    fw = runs["afrl-wall"]["force_wall"]
    t, f = 1e3 * fw.time, fw.values
    early = f[(t >= 15) & (t <= 22)].max()
    dip = f[(t >= 20) & (t <= 26)].min()
    assert dip < 0.7 * early  # the report: sharp drop between 20-23 ms as the bag moves along the wall
    after = f[(t >= 25) & (t <= 50)]
    maxima = np.sum((after[1:-1] > after[:-2]) & (after[1:-1] > after[2:]))
    assert maxima >= 2  # the report: from 25 ms the bag oscillates between base and wall


def _same(a, b):
    return a.names == b.names and all(np.array_equal(a[n].values, b[n].values) for n in a.names)


@pytest.mark.parametrize(
    "preset,effect,param",
    [
        ("afrl-wall", "fold_resistance", "p_fold"),
        ("afrl-wall", "wall_patch", "tau"),
        ("afrl-sphere", "fabric_damping", "beta"),
    ],
)
def test_deployment_effects_off_and_on(preset, effect, param):
    core = Model.named("afrl-baseline").without_effect("fold_resistance").without_effect("wall_patch")
    without = simulate(preset, core)
    off = simulate(preset, core.with_effect(effect, **{param: 0.0}))
    assert _same(without, off), f"{effect} at its off value changes the result"
    on = simulate(preset, core.with_effect(effect))
    assert not _same(without, on), f"{effect} at its default does nothing"


def test_fold_resistance_delays_the_front_and_raises_the_early_pressure():
    core = Model.named("afrl-baseline").without_effect("fold_resistance")
    free = simulate("afrl-inflation", core)
    held = simulate("afrl-inflation", core.with_effect("fold_resistance"))
    i = int(np.searchsorted(free["P1"].time, 0.008))
    assert held["P1"].values[i] > free["P1"].values[i]
    assert held["volume1"].values[i] < free["volume1"].values[i]


def test_wall_patch_lowers_the_early_wall_force():
    core = Model.named("afrl-baseline").without_effect("wall_patch")
    whole = simulate("afrl-wall", core)
    patch = simulate("afrl-wall", core.with_effect("wall_patch", tau=0.02))
    t0 = whole.meta["features"]["t_contact_s"]
    i = int(np.searchsorted(whole["force_wall"].time, t0 + 0.003))
    assert patch["force_wall"].values[i] < whole["force_wall"].values[i]


def test_fabric_damping_only_removes_energy():
    base = simulate("afrl-sphere", "afrl-baseline").meta["features"]
    damped = simulate("afrl-sphere", "afrl-correlated").meta["features"]
    assert damped["rebound_velocity_m_s"] < base["rebound_velocity_m_s"]
    wall = simulate("afrl-wall", "afrl-baseline")
    assert _same(wall, simulate("afrl-wall", "afrl-correlated"))  # no wrapped skin on a wall: no effect


@pytest.mark.parametrize("preset", ["afrl-inflation", "afrl-wall"])
def test_deploying_bag_kernel_agrees_with_solve_ivp(preset):
    from correlate.sim import kernel as kn
    from correlate.sim.reference import solve_reference
    from correlate.sim.simulate import assemble_problem

    over = {"config.end.t_end": 0.04}  # through the fold break-out, the wall contact and the patch growth
    run = simulate(preset, "afrl-correlated", overrides=over)
    prob = assemble_problem(preset, "afrl-correlated", overrides=over)
    ref = solve_reference(prob, rtol=1e-9)
    if preset == "afrl-wall":
        assert run.meta["features"]["t_contact_s"] == pytest.approx(ref["t_contact"], abs=1e-6)
    o = kn.chamber_offset(prob.K.b_mass.shape[0], 0)
    m_ref = ref["y"][o + kn.CH_M, -1]
    assert run["mass1"].values[-1] == pytest.approx(m_ref, rel=1e-5)


def test_wall_patch_keeps_the_energy_balance():
    # closed bag, plate on a lobe (tests/sim/conftest.py), no gravity: kinetic + internal + ambient p V is constant
    from .conftest import drop_config

    cv, pa, m_plate = 718.0, 1.0e5, 20.0
    run = simulate(drop_config(), Model.named("core").with_effect("wall_patch", tau=0.01))
    v, m, T, V = (run[n].values for n in ("vel_plate_z", "mass1", "Tgas1", "volume1"))
    E = 0.5 * m_plate * v**2 + cv * m * T + pa * V
    ke0 = 0.5 * m_plate * 8.0**2
    assert np.max(np.abs(E - E[0])) < 1e-4 * ke0
    whole = simulate(drop_config(), "core")
    # the patch lags the cap: less force at first, so the plate sinks deeper
    i = int(np.searchsorted(run["accel_plate_z"].time, whole.meta["features"]["t_contact_s"] + 0.005))
    assert run["accel_plate_z"].values[i] < whole["accel_plate_z"].values[i]
    assert run.meta["features"]["stroke_m"] > whole.meta["features"]["stroke_m"]


def _deploy_cfg():
    """A closed deploying bag without fabric (no compliance), front of 0.2 kg, no gravity."""
    return {
        "name": "test-deploy",
        "ambient": {"pressure": 1.0e5, "temperature": 293.15},
        "gas": {"name": "air"},
        "gravity": [0.0, 0.0, 0.0],
        "bodies": [{"name": "front", "mass": 0.2, "motion": "axis", "axis": [1, 0, 0], "position": [0, 0, 0]}],
        "bags": [
            {
                "name": "bag",
                "body": "front",
                "pressure": 5.0e5,  # enough to unfold: 5 bar * (20/50)^1.4 = 1.4 bar at the design volume
                "temperature": 293.15,
                "wall_area": 0.8,
                "deploy": {"front": "front", "axis": [1, 0, 0], "depth": 0.3, "volume_design": 0.05,
                           "volume_folded": 0.02,  "shape": "dome", "tether_stiffness": 1.0e5},
            }
        ],
        "end": {"t_end": 0.03},
        "output": {"sample_rate": 20000.0},
        "channels": [
            {"name": "vel_front_x", "kind": "velocity", "body": "front", "axis": [1, 0, 0], "frame": "world"},
            {"name": "P1", "kind": "pressure", "bag": "bag"},
            {"name": "volume1", "kind": "volume", "bag": "bag"},
        ],
    }  # fmt: skip


def test_dome_volume_law():
    cfg = _deploy_cfg()
    cfg["channels"].append(
        {"name": "disp_front_x", "kind": "displacement", "body": "front", "axis": [1, 0, 0], "frame": "world"}
    )
    run = simulate(cfg, "core")
    xi = np.clip(run["disp_front_x"].values / 0.3, None, 1.0)
    assert xi.max() == 1.0  # the front reaches the design depth
    assert np.allclose(run["volume1"].values, 0.02 + 0.03 * xi * (2 - xi), rtol=1e-9, atol=1e-12)


def test_fold_resistance_only_removes_energy():
    # the front of a closed deploying bag: without the folds gas + front energy is constant, with them it falls
    cfg = _deploy_cfg()
    g = 1005.0 / 718.0

    def energy(run):
        v, p, V = run["vel_front_x"].values, run["P1"].values, run["volume1"].values
        return 0.5 * 0.2 * v**2 + p * V / (g - 1) + 1.0e5 * V  # tether energy is zero before the design depth

    free = simulate(cfg, "core")
    held = simulate(cfg, Model.named("core").with_effect("fold_resistance"))
    E_free, E_held = energy(free), energy(held)
    before = free["volume1"].values < 0.05  # before the front reaches the tether
    drift = np.max(np.abs(E_free[before] - E_free[0]))
    assert drift < 2e-4 * E_free[0]  # integration error only
    lost = E_held[0] - E_held[held["volume1"].values < 0.05][-1]
    assert lost > 20 * drift  # the folds' work is gone


def test_unknown_deployment_shape_names_the_key():
    from correlate.errors import SchemaError
    from correlate.sim import load_config
    from correlate.sim.config import read_raw

    raw, _ = read_raw("afrl-inflation")
    raw["bags"][0]["deploy"]["shape"] = "cone"
    with pytest.raises(SchemaError) as exc:
        load_config(raw)
    assert "deploy.shape" in exc.value.message and "prism" in exc.value.message, exc.value.message
