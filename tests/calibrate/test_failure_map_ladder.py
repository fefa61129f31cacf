"""Phases, failure map and the model ladder."""

import json
import math

import numpy as np
import pytest

from correlate.calibrate import ChannelTarget, FitParameter, FitProblem, calibrate, find_events
from correlate.calibrate.failure_map import failure_map
from correlate.calibrate.ladder import Ladder, LadderStep, ladder_path
from correlate.calibrate.toy import toy_campaign, toy_problem
from correlate.errors import SchemaError
from correlate.synthetic import AnalyticDrop


def test_phase_events_of_the_analytic_pulse():
    drop = AnalyticDrop(contact_duration=0.040)
    ev = find_events(drop.run())
    tc = drop.contact_duration
    # the half sine starts at 0 and ends at Tc; the contact rule backtracks the
    # 5 % crossing (Tc asin(0.05) / pi = 0.64 ms late) along the edge to the
    # true start; maximum compression is where v = 0 (on disp_plate_z)
    dt = 1.0 / drop.sample_rate
    assert tc * math.asin(0.05) / math.pi > 5 * dt
    assert abs(ev.contact - 0.0) < dt
    assert abs(ev.separation - tc) < dt
    assert abs(ev.max_compression - drop.time_of_max_stroke) < dt
    assert list(ev.phase_of([-0.01, 0.01, 0.03, 0.06])) == [0, 1, 2, 3]


def _offset_problem(offset):
    # the "model" is the measured run plus a constant offset on P1 after separation
    run = AnalyticDrop(noise_pressure=10.0, noise_accel=1.0, seed=3).run()
    tc = 0.040

    def predict_run(rid, params):
        p = run["P1"]
        shifted = p.values + np.where(p.time > tc + 2e-3, params["dp"], 0.0)
        return run.with_channel(p.with_values(shifted))

    targets = [ChannelTarget(run.id, "P1"), ChannelTarget(run.id, "accel_plate_z")]
    return FitProblem(
        {run.id: run}, targets, [FitParameter("dp", offset, (-1e4, 1e4), scale=10.0)], predict_run=predict_run
    )


def test_failure_map_finds_phase_and_sign():
    prob = _offset_problem(300.0)
    fm = failure_map(prob)
    worst = fm.table.iloc[0]
    assert (worst["target"], worst["phase"], worst["sign"]) == ("P1", "after separation", "high")
    assert worst["mean_error"] == pytest.approx(300.0, rel=0.1)
    assert worst["share"] > 0.9
    assert fm.table["sse"].is_monotonic_decreasing
    phrases = " ".join(fm.features["phrase"])
    assert "pressure after separation too high in model" in phrases
    assert "after separation" in fm.text()
    neg = failure_map(_offset_problem(-300.0)).table.iloc[0]
    assert neg["sign"] == "low"


def test_failure_map_of_a_model_without_heat_loss():
    measured, settings = toy_campaign({"truth.heat_loss_k": 20.0}, seed=4)
    prob = toy_problem(measured, settings)
    res = calibrate(prob)
    fm = failure_map(prob, res.runs_after)
    # heat loss shows after separation on the pressure (docs/physics.md sec. 3)
    assert fm.table.iloc[0]["target"] == "P1"
    assert fm.table.iloc[0]["phase"] in ("after separation", "restitution")
    assert any("after separation" in p for p in fm.features["phrase"])


@pytest.fixture()
def calibrated():
    measured, settings = toy_campaign(seed=8, speeds=(12.0, 15.0))
    prob = toy_problem(measured, settings, free=("vent_cda", "bag_volume"), stride=4)
    return prob, calibrate(prob)


def test_ladder_survives_restart_and_failed_steps(tmp_path, calibrated):
    _prob, res = calibrated
    path = ladder_path(tmp_path / ".correlate" / "store.h5")
    assert path == tmp_path / ".correlate" / "ladder.json"
    lad = Ladder(path, campaign="toy")
    s0 = lad.append(LadderStep.from_calibration(res, label="baseline", effects=[]))
    s1 = lad.append(
        LadderStep.from_calibration(res, label="+ heat loss", effects=["heat_loss:toy"], effect_added="heat_loss:toy")
    )
    assert (s0.index, s1.index) == (0, 1)
    lad.record_failure("+ leak", "SolverError: diverged", effect_added="porosity_leak:toy")
    again = Ladder(path)
    assert [s.label for s in again.steps] == ["baseline", "+ heat loss"]
    assert again.steps[1].effect_added == "heat_loss:toy"
    assert again.steps[0].summary["sse"] == pytest.approx(res.cost_after)
    assert again.attempts[0]["effect_added"] == "porosity_leak:toy"
    # a step that cannot be written leaves the ladder as it was
    bad = LadderStep.from_calibration(res, label="bad", effects=[])
    bad.meta["x"] = object()  # _clean turns unknown objects into strings: still writable
    again.append(bad)
    assert len(Ladder(path)) == 3


def test_corrupt_ladder_is_reported_and_not_overwritten(tmp_path):
    path = tmp_path / "ladder.json"
    path.write_text("{ not json")
    with pytest.raises(SchemaError, match="cannot be read"):
        Ladder(path)
    assert path.read_text() == "{ not json"
    path.write_text(json.dumps({"schema": "other"}))
    with pytest.raises(SchemaError, match="not a correlate ladder"):
        Ladder(path)


def test_ladder_exports_and_figure(tmp_path, calibrated):
    _prob, res = calibrated
    lad = Ladder(tmp_path / "ladder.json", campaign="toy")
    lad.append(LadderStep.from_calibration(res, label="baseline", effects=[]))
    csv = lad.export_csv(tmp_path / "ladder.csv")
    import pandas as pd

    df = pd.read_csv(csv)
    assert set(df["target"]) == {"accel_plate_z", "P1"} and len(df) == len(res.scores_after)
    js = json.loads(lad.export_json(tmp_path / "out.json").read_text())
    assert js["steps"][0]["label"] == "baseline"
    fig = lad.figure()
    assert fig.data[0].name == "weighted SSE"
    assert "baseline" in str(lad)
