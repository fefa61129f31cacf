"""Impact phases found from the measured run, and scores split by phase."""

from __future__ import annotations

import math

import numpy as np
import pytest

from correlate.errors import ComparisonError
from correlate.metrics import PHASES, detect_phases, score_phases
from correlate.metrics.iso18571 import corridor_points
from correlate.synthetic import AnalyticDrop

from .conftest import TEST_PARAMS

DT = 1e-4


def test_boundaries_of_the_analytic_pulse(test_drop):
    """Half sine of T_c starting at t = 0: the reduction's contact rule (5 %
    threshold backtracked along the rising edge to the initial level) finds
    contact at 0 and separation at T_c within a sample -- the bare 5 %
    crossing would sit T_c asin(0.05) / pi = 0.64 ms late; maximum compression
    is where v = 0 (AnalyticDrop.time_of_max_stroke), found on disp_plate_z."""
    ph = detect_phases(test_drop.run())
    tc = test_drop.contact_duration
    lag = tc * math.asin(0.05) / math.pi
    assert lag > 5 * DT  # the backtracking matters at this sample rate
    assert ph.contact == pytest.approx(0.0, abs=DT)
    assert ph.separation == pytest.approx(tc, abs=DT)
    assert ph.max_compression == pytest.approx(test_drop.time_of_max_stroke, abs=DT)
    assert "disp_plate_z" in ph.method["max_compression"]
    assert ph.channel == "accel_plate_z"


def test_fallbacks_for_max_compression(test_drop):
    run = test_drop.run()
    no_disp = run.select(["accel_plate_z", "P1", "F1"])
    ph = detect_phases(no_disp)  # integration from the light-gate impact velocity
    assert "integrated" in ph.method["max_compression"]
    assert ph.max_compression == pytest.approx(test_drop.time_of_max_stroke, abs=3 * DT)
    bare = no_disp.replace(scalars=[])
    ph = detect_phases(bare)  # peak of the pulse, T_c / 2
    assert ph.max_compression == pytest.approx(test_drop.contact_duration / 2, abs=DT)


def test_bias_does_not_move_the_contact():
    d = AnalyticDrop(**TEST_PARAMS, bias_accel=30.0, noise_accel=1.0, seed=2)
    ph = detect_phases(d.run())
    assert ph.contact == pytest.approx(0.0, abs=3 * DT)  # true contact of the pulse


def test_no_pulse_and_no_channel():
    run = AnalyticDrop(**TEST_PARAMS).run()
    flat = run.map_channels(lambda c: c.with_values(np.zeros(c.n)))
    with pytest.raises(ComparisonError, match="no impact pulse"):
        detect_phases(flat)
    with pytest.raises(ComparisonError, match="no acceleration channel"):
        detect_phases(run.select(["P1"]))
    with pytest.raises(ComparisonError, match="no channel 'accel_x'"):
        detect_phases(run, "accel_x")


def test_phase_corridors_add_up_to_the_whole(test_drop, model_drop):
    """The phase corridors use the whole window's scale, so sum(n_p Z_p) = N Z."""
    a, b = test_drop.run(), model_drop.run()
    ph = detect_phases(a)
    out = score_phases(a["F1"], b["F1"], ph)
    assert list(out) == ["whole"] + list(PHASES)
    whole = out["whole"]
    total = sum(s.n * s["iso_corridor"] for k, s in out.items() if k != "whole")
    assert sum(s.n for k, s in out.items() if k != "whole") == whole.n
    assert total == pytest.approx(whole.n * whole["iso_corridor"])
    # before contact the model is off by its preload, 420 - 400 N, on a scale of
    # 520 N (the threshold lag adds a few contact samples: 2 %)
    assert out["pre_impact"]["bias"] == pytest.approx(20 / 520, rel=0.02)
    assert out["compression"]["nrmse"] > 2 * out["pre_impact"]["nrmse"]
    c = corridor_points(a["F1"].values, b["F1"].values[: a["F1"].n])
    assert whole["iso_corridor"] == pytest.approx(c.mean())


def test_undefined_phase_is_skipped_with_a_reason(test_drop, model_drop):
    """Measured accelerometer noise before contact against a simulated exact zero:
    Sprague-Geers is undefined there, so that phase row is left out, with why."""
    a = AnalyticDrop(**TEST_PARAMS, noise_accel=2.0, seed=5).run()
    m = model_drop.run()["accel_plate_z"]
    m = m.with_values(np.where(m.time < 1e-3, 0.0, m.values))  # silent until 1 ms
    notes = []
    b = m
    out = score_phases(a["accel_plate_z"], b, detect_phases(a), skipped=notes)
    assert "pre_impact" not in out and "compression" in out
    assert any("pre_impact" in n and "identically zero" in n for n in notes)
    out = score_phases(a["accel_plate_z"], b, detect_phases(a), metrics=["iso", "nrmse"])
    assert "pre_impact" in out
    assert all(math.isfinite(v) for s in out.values() for v in s.values.values())
