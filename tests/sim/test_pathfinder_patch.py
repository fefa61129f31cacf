"""The merged-lobe contact patch (``merged_lobe_patch``) against a closed form and conservation of energy."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from correlate.sim import Model, simulate
from correlate.sim.geometry import cap_area, cap_volume

from .conftest import drop_config

CV_AIR, CP_AIR = 718.0, 1005.0


@pytest.mark.parametrize("phi", [0.3, 0.6])
def test_stroke_and_peak_force_match_the_energy_integral(phi):
    # one lobe (R = 0.5 m, its own sphere's volume) struck by a 20 kg plate at 8 m/s, adiabatic air:
    # patch (1 - phi) pi h (2R - h), volume lost (1 - phi) pi h^2 (3R - h) / 3;
    # 1/2 m v^2 = int_0^hmax (p(h) - pa) A(h) dh
    run = simulate(drop_config(), Model.named("core").with_effect("merged_lobe_patch", phi=phi))
    R, p0, pa, m, v, g = 0.5, 1.2e5, 1.0e5, 20.0, 8.0, CP_AIR / CV_AIR
    V0 = 4 / 3 * math.pi * R**3

    def p(h):
        return p0 * (V0 / (V0 - (1 - phi) * cap_volume(h, R))) ** g

    def work(h):
        return quad(lambda x: (p(x) - pa) * (1 - phi) * cap_area(x, R), 0.0, h)[0]

    hmax = brentq(lambda h: work(h) - 0.5 * m * v * v, 1e-6, 2 * R - 1e-6)
    assert run.meta["features"]["stroke_m"] == pytest.approx(hmax, rel=2e-4)
    a_peak = (p(hmax) - pa) * (1 - phi) * cap_area(hmax, R) / m
    assert np.max(run["accel_plate_z"].values) == pytest.approx(a_peak, rel=1e-3)


def test_the_patch_is_lossless():
    # the gas does the work the reaction does: a lossless bag still rebounds at the impact speed
    f = simulate(drop_config(), Model.named("core").with_effect("merged_lobe_patch", phi=0.4)).meta["features"]
    assert f["rebound_velocity_m_s"] == pytest.approx(f["impact_velocity_m_s"], rel=1e-4)


def test_the_lander_faces_are_not_touched():
    # the effect acts on the impact surface only: the rest state on the lander faces stays at rest
    m = Model.named("pathfinder-baseline").with_effect("merged_lobe_patch", phi=0.5)
    run = simulate("pathfinder-t1-flat", m, overrides={"config.layout.gap": 0.1})
    f = run.meta["features"]
    ch = run["F1"]
    before = ch.values[ch.time < f["t_contact_s"] - 1e-3]  # up to 1 ms (13 mm) before the plate arrives
    assert before.size > 20
    assert float(before.max() - before.min()) < 1e-6 * f["F1_peak_N"]


def test_the_patch_cannot_act_without_an_impact_plane():
    from correlate.sim import EFFECTS
    from correlate.sim.config import load_config

    cls = EFFECTS["merged_lobe_patch"]
    assert cls.cannot_act(load_config("pathfinder-t4-side")) is None
    assert cls.cannot_act(load_config("afrl-inflation")) is not None  # the bag inflates in free air
