"""Physics checks of the blind benchmark's truth generator (closed forms and conservation laws)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench.blind.truth import effects as fx
from bench.blind.truth.physics import AIR_CP, AIR_CV, G0, Chamber, Drop, simulate

FABRIC = {"thickness": 5e-4, "density": 1100.0, "E": 2e8, "nu": 0.4}
GAMMA = AIR_CP / AIR_CV


def _drop(**kw) -> Drop:
    base = {
        "mass": 30.0,
        "speed": 4.0,
        "chambers": [Chamber([0.25], [(0.0, 0.0)], 1.15e5, 293.15)],
        "orifices": [],
        "vent": None,
        "p_amb": 1e5,
        "T_amb": 293.15,
        "fabric": FABRIC,
        "t_pre": 0.03,
        "t_post": 0.10,
    }
    base.update(kw)
    return Drop(**base)


def test_free_fall_before_contact_is_the_closed_form():
    d = _drop()
    r = simulate(d, fs=10_000.0, rtol=1e-9)
    pre = r["t"] < 0.0
    t = r["t"][pre]
    # z(t) = z_c - v t - g t^2 / 2 reaches the bag top at t = 0 with speed v
    assert np.allclose(r["z"][pre], d.z_contact - d.speed * t - 0.5 * G0 * t * t, atol=1e-9)
    assert np.allclose(r["vz"][pre], -(d.speed + G0 * t), atol=1e-9)
    assert np.all(r["sf"][pre] == 0.0)  # an accelerometer reads nothing in free fall
    assert np.all(r["p"][0][pre] == 1.15e5)


def test_closed_bag_conserves_energy_and_mass_and_compresses_isentropically():
    two = [
        Chamber([0.25, 0.22], [(0.0, 0.0), (0.5, 0.0)], 1.15e5, 293.15),
        Chamber([0.2], [(0.0, 0.5)], 1.15e5, 293.15),
    ]
    d = _drop(chambers=two, orifices=[(0, 1, 10e-4, 0.6)])
    r = simulate(d, fs=10_000.0, rtol=1e-9)
    e = r["energy"]
    ke0 = 0.5 * d.mass * d.speed**2
    assert np.ptp(e) < 1e-5 * ke0  # plate + gas + ambient work: nothing lost with every effect off
    m = r["m"].sum(axis=0)
    assert np.ptp(m) < 1e-10 * m[0]
    assert r["stroke"].max() > 0.05  # the bag was really pressed


def test_single_chamber_follows_the_adiabat():
    d = _drop()
    r = simulate(d, fs=10_000.0, rtol=1e-9)
    pv = r["p"][0] * r["V"][0] ** GAMMA
    assert np.ptp(pv) < 1e-6 * pv[0]
    assert r["p"][0].max() > 1.2e5


def test_orifice_equalises_two_chambers_to_the_mixed_state():
    # plate far above: only the gas moves; closed, rigid, adiabatic: total U and mass are kept
    ch = [Chamber([0.25], [(0.0, 0.0)], 1.30e5, 293.15), Chamber([0.20], [(0.0, 0.6)], 1.05e5, 293.15)]
    d = _drop(chambers=ch, orifices=[(0, 1, 20e-4, 0.6)], speed=0.0, t_pre=0.01, t_post=0.4, gravity=0.0)
    r = simulate(d, fs=1000.0, rtol=1e-9)
    V = np.array([c.volume for c in ch])
    U = sum(c.pressure * v / (GAMMA - 1.0) for c, v in zip(ch, V))
    p_mixed = (GAMMA - 1.0) * U / V.sum()
    assert r["p"][0][-1] == pytest.approx(p_mixed, rel=1e-5)
    assert r["p"][1][-1] == pytest.approx(p_mixed, rel=1e-5)
    assert np.all(np.diff(r["p"][0]) <= 1e-2)  # quasi-steady orifice: no overshoot (1e-2 Pa: the solver)


def test_patch_growth_volume_is_the_integral_of_its_area():
    R, b = 0.25, 0.8
    h = np.linspace(0.0, 0.15, 3001)
    V0, A0 = math.pi * h * h * (3 * R - h) / 3, math.pi * h * (2 * R - h)
    V, A = fx.patch_growth({"b": b}, h, R, V0, A0)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (A[1:] + A[:-1]) * np.diff(h))])
    assert np.allclose(V, integral, rtol=1e-5, atol=1e-12)


@pytest.mark.parametrize(("effect", "params"), [("wall_heating", {"h": 200.0}), ("rim_damping", {"c": 60.0})])
def test_a_dissipative_truth_effect_removes_energy(effect, params):
    d = _drop(effects={effect: params})
    r = simulate(d, fs=10_000.0, rtol=1e-9)
    assert r["energy"][-1] < r["energy"][0] - 1e-3 * 0.5 * d.mass * d.speed**2
