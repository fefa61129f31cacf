"""A pre-contact lead: the model starts where a drop test's record starts, in free fall."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from correlate.constants import G0
from correlate.sim import Model, simulate

CONFIG = Path(__file__).resolve().parents[2] / "test_data" / "hidden_heat_loss" / "plate_drop.toml"
#: a sealed bag: the vent's area made negligible, so nothing changes before contact
SEALED = {"config.impact.speed": 4.0, "config.vents.vent.area": 1e-12}


@pytest.fixture(scope="module")
def runs():
    core = Model.named("core")
    return simulate(CONFIG, core, overrides=SEALED), simulate(
        CONFIG, core, overrides={**SEALED, "config.impact.lead": 0.03}
    )


def test_the_record_starts_at_minus_lead_and_contact_stays_at_zero(runs):
    plain, lead = runs
    t = lead["accel_plate_z"].time
    assert t[0] == pytest.approx(-0.03, abs=1e-12)
    assert np.min(np.abs(t)) < 1e-12  # t = 0 is a sample
    assert lead["accel_plate_z"].n - plain["accel_plate_z"].n == 300  # 30 ms at 10 kHz
    # the contact instant is located by the event finder to about 1e-5 of the speed
    assert lead.meta["features"]["impact_velocity_m_s"] == pytest.approx(4.0, rel=2e-5)


def test_free_fall_before_contact(runs):
    _, lead = runs
    acc = lead["accel_plate_z"]
    before = acc.time < -1e-4
    assert np.all(acc.values[before] == 0.0)  # an accelerometer reads 0 in free fall
    assert np.all(lead["stroke"].values[before] == 0.0)


def test_a_sealed_bag_gives_the_same_impact_with_or_without_the_lead(runs):
    plain, lead = runs
    for name in ("accel_plate_z", "P1", "stroke"):
        a, b = plain[name], lead[name]
        vb = np.interp(a.time, b.time, b.values)
        assert np.max(np.abs(vb - a.values)) <= 1e-4 * np.ptp(a.values), name


def test_the_lead_position_is_the_free_fall_one():
    # dropped from rest: after L of free fall the speed is g L, reached at the configured position
    lead = 0.05
    run = simulate(
        CONFIG, Model.named("core"), overrides={**SEALED, "config.impact.speed": G0 * lead, "config.impact.lead": lead}
    )
    assert run.meta["features"]["impact_velocity_m_s"] == pytest.approx(G0 * lead, rel=2e-5)
