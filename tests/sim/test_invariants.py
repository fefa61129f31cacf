"""Conservation laws and closed-form checks of the core equations."""

import math

import numpy as np
import pytest
from scipy.integrate import quad, trapezoid
from scipy.optimize import brentq

from correlate.sim import Model, simulate
from correlate.sim.geometry import cap_area, cap_volume
from correlate.sim.simulate import assemble_problem

from .conftest import drop_config

CV_AIR, CP_AIR = 718.0, 1005.0


def two_chambers(area):
    return {
        "name": "two-chambers",
        "ambient": {"pressure": 1.0e5},
        "gas": {"name": "air"},
        "bags": [
            {"name": "a", "volume": 0.1, "pressure": 2.0e5, "temperature": 350.0},
            {"name": "b", "volume": 0.2, "pressure": 1.0e5, "temperature": 290.0},
        ],
        "orifices": [{"name": "o", "between": ["a", "b"], "area": area, "cd": 0.6}],
        "end": {"t_end": 0.5, "rebound": False},
        "output": {"sample_rate": 2000.0},
        "channels": [
            {"name": n + str(i + 1), "kind": k, "bag": b}
            for i, b in enumerate("ab")
            for n, k in (("P", "pressure"), ("mass", "gas_mass"), ("Tgas", "temperature"))
        ],
    }


def test_closed_orifice_conserves_each_chamber():
    run = simulate(two_chambers(0.0), "core")
    for name in ("mass1", "mass2", "P1", "P2"):
        v = run[name].values
        assert np.max(np.abs(v / v[0] - 1)) < 1e-14  # constant up to the rounding of the dense output


def test_orifice_conserves_mass_and_energy_and_equalises():
    run = simulate(two_chambers(1e-3), "core")
    m = run["mass1"].values + run["mass2"].values
    assert np.max(np.abs(m / m[0] - 1)) < 1e-9
    # adiabatic, fixed volumes: total internal energy is conserved
    U = CV_AIR * (run["mass1"].values * run["Tgas1"].values + run["mass2"].values * run["Tgas2"].values)
    assert np.max(np.abs(U / U[0] - 1)) < 1e-7
    p1, p2 = run["P1"].values, run["P2"].values
    assert abs(p1[-1] - p2[-1]) / p2[-1] < 1e-4
    # equal volumes-weighted final pressure: p = (g - 1) U / V_total
    assert p1[-1] == pytest.approx((CP_AIR / CV_AIR - 1) * U[0] / 0.3, rel=1e-4)


def test_lossless_bag_rebounds_at_impact_speed():
    run = simulate(drop_config(), "core")
    f = run.meta["features"]
    assert f["separated"]
    assert f["rebound_velocity_m_s"] == pytest.approx(f["impact_velocity_m_s"], rel=1e-4)


def test_adiabatic_stroke_and_peak_force_match_energy_integral():
    cfg = drop_config()
    run = simulate(cfg, "core")
    R, p0, pa, m, v, g = 0.5, 1.2e5, 1.0e5, 20.0, 8.0, CP_AIR / CV_AIR
    V0 = 4 / 3 * math.pi * R**3

    def p(h):
        return p0 * (V0 / (V0 - cap_volume(h, R))) ** g

    def work(h):
        return quad(lambda x: (p(x) - pa) * cap_area(x, R), 0.0, h)[0]

    hmax = brentq(lambda h: work(h) - 0.5 * m * v * v, 1e-6, R)
    assert run.meta["features"]["stroke_m"] == pytest.approx(hmax, rel=2e-4)
    a_peak = (p(hmax) - pa) * cap_area(hmax, R) / m
    assert np.max(run["accel_plate_z"].values) == pytest.approx(a_peak, rel=1e-3)


def test_energy_balance_closes_with_vent_and_heat_loss():
    cfg = drop_config()
    cfg["vents"] = [{"name": "v", "bag": "bag", "area": 2e-4, "cd": 0.7}]
    cfg["channels"].append({"name": "mdot_v", "kind": "vent_mass_flow", "vent": "v"})
    model = Model.named("core").with_effect("heat_loss", h=200.0)
    run = simulate(cfg, model)
    prob = assemble_problem(cfg, model)
    A_wall = prob.K.ch_wall_area[0]
    t = run["P1"].time
    m, T, V = run["mass1"].values, run["Tgas1"].values, run["volume1"].values
    vel = run["vel_plate_z"].values
    pa, Ta = 1.0e5, 293.15
    vented = np.concatenate(
        [
            [0.0],
            np.cumsum(
                0.5 * np.diff(t) * ((CP_AIR * T * run["mdot_v"].values)[1:] + (CP_AIR * T * run["mdot_v"].values)[:-1])
            ),
        ]
    )
    q = 200.0 * A_wall * (T - Ta)
    heat = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (q[1:] + q[:-1]))])
    E = 0.5 * 20.0 * vel**2 + CV_AIR * m * T + pa * V + vented + heat
    ke0 = 0.5 * 20.0 * 8.0**2
    assert np.max(np.abs(E - E[0])) / ke0 < 2e-3
    # the losses are real: the rebound is slower
    assert run.meta["features"]["rebound_velocity_m_s"] < 0.999 * 8.0
    assert trapezoid(q, t) > 0


def hanging(damping=None):
    cfg = {
        "name": "hanging",
        "ambient": {"pressure": 1e5},
        "gravity": [0, 0, -9.80665],
        "bodies": [
            {
                "name": "m",
                "mass": 5.0,
                "motion": "axis",
                "axis": [0, 0, 1],
                "position": [0, 0, -1.0],
                "velocity": [0, 0, 3.0],
                "markers": [{"name": "top", "position": [0, 0, 0]}],
            },
            {
                "name": "anchor",
                "mass": 1.0,
                "motion": "fixed",
                "position": [0, 0, 0],
                "markers": [{"name": "p", "position": [0, 0, 0]}],
            },
        ],
        "bags": [{"name": "dummy", "volume": 0.1, "pressure": 1e5, "temperature": 293.15}],
        "tendons": [{"name": "t", "start": "anchor.p", "end": "m.top", "stiffness": 2000.0, "preload": 49.0}],
        "end": {"t_end": 2.0, "rebound": False},
        "output": {"sample_rate": 2000.0},
        "channels": [
            {"name": "vel_m_z", "kind": "velocity", "body": "m", "axis": [0, 0, 1], "frame": "world"},
            {"name": "disp_m_z", "kind": "displacement", "body": "m", "axis": [0, 0, 1], "frame": "world"},
            {"name": "F1", "kind": "tendon_force", "tendon": "t"},
        ],
    }
    return cfg


def test_tendon_strain_and_potential_energy_conserved_through_slack():
    run = simulate(hanging(), "core")
    v, z, F = run["vel_m_z"].values, run["disp_m_z"].values, run["F1"].values
    assert np.any(F == 0.0)  # the tendon goes slack (tension only)
    E = 0.5 * 5.0 * v**2 + F**2 / (2 * 2000.0) + 5.0 * 9.80665 * z
    assert np.max(np.abs(E - E[0])) < 1e-4 * 0.5 * 5.0 * 9.0


def test_structural_damping_only_removes_energy():
    run = simulate(hanging(), Model.named("core").with_effect("structural_damping", zeta=0.05))
    v, z, _F = run["vel_m_z"].values, run["disp_m_z"].values, run["F1"].values
    k = 2000.0
    # elastic part of the tension is unknown once damped; use the position: stretch = F_el / k
    E = 0.5 * 5.0 * v**2 + 5.0 * 9.80665 * z
    l0 = 1.0 - 49.0 / k
    stretch = np.maximum(-z - l0, 0.0)
    E = E + 0.5 * k * stretch**2
    ke0 = 0.5 * 5.0 * 3.0**2
    assert E[0] - E[-1] > 0.5 * ke0
    # while the tendon is slack the energy is purely mechanical and must never have grown
    slack = stretch == 0.0
    assert slack.sum() > 10
    assert np.all(np.diff(E[slack]) < 1e-6 * ke0)


def test_pressure_opened_vent_opens_at_its_pressure():
    cfg = drop_config()
    cfg["vents"] = [{"name": "v", "bag": "bag", "area": 5e-4, "cd": 0.7, "open_pressure": 1.25e5, "ramp": 0.0}]
    run = simulate(cfg, "core")
    p, m = run["P1"].values, run["mass1"].values
    first = int(np.argmax(p >= 1.25e5))
    assert first > 0
    assert np.max(np.abs(m[:first] / m[0] - 1)) < 1e-14  # closed below the opening pressure
    assert m[-1] < m[0] * (1 - 1e-4)  # open afterwards


def test_inflator_mass_balance():
    run = simulate("afrl-inflation")
    t = run["mass1"].time
    vented = trapezoid(run["mdot_vent"].values, t)
    from correlate.sim import load_config

    inf = load_config("afrl-inflation").inflators[0]
    supplied = trapezoid(inf.mass_flow, inf.time)
    m = run["mass1"].values
    assert m[-1] - m[0] == pytest.approx(supplied - vented, rel=2e-3)


def test_bag_rigidly_attached_to_its_payload_is_lossless():
    cfg = drop_config()
    cfg["bodies"] = [{"name": "payload", "mass": 20.0, "motion": "axis", "axis": [0, 0, 1], "position": [0, 0, 0.501]}]
    cfg["bags"][0]["body"] = "payload"
    cfg["bags"][0]["lobes"] = [{"center": [0, 0, 0], "radius": 0.5}]
    cfg["surfaces"] = [{"name": "ground", "kind": "plane", "normal": [0, 0, 1]}]
    cfg["impact"] = {
        "body": "payload",
        "surface": "ground",
        "bag": "bag",
        "payload": "world",
        "speed": 8.0,
        "direction": [0, 0, -1],
    }
    cfg["channels"] = [c for c in cfg["channels"] if c.get("body") != "plate"]
    f = simulate(cfg, "core").meta["features"]
    assert f["rebound_velocity_m_s"] == pytest.approx(8.0, rel=1e-4)
    assert f["stroke_m"] == pytest.approx(simulate(drop_config(), "core").meta["features"]["stroke_m"], rel=1e-4)
