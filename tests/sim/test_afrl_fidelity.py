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


@pytest.mark.parametrize("row", _paper(), ids=lambda r: f"{r['preset']}-{r['quantity']}")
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
