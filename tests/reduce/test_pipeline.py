"""The reduction pipeline, its settings and the features table."""

import numpy as np
import pytest

from correlate.data import Run
from correlate.errors import ParameterError, ReductionError, SchemaError
from correlate.reduce import DEFAULT_CFC, Pipeline, ReductionSettings, Step, drop_features, features_table, reduce_run
from correlate.reduce.zeroing import set_time_zero
from correlate.synthetic import AnalyticDrop


def measured(**kw):
    return AnalyticDrop(noise_accel=5.0, noise_pressure=50.0, noise_force=2.0, bias_accel=3.0, seed=4, **kw).run()


def test_reduce_run_records_every_step():
    run = measured()
    out = reduce_run(run)
    steps = [s["step"] for s in out.meta["pipeline"]]
    assert steps == ["cfc_filter", "set_time_zero", "remove_bias"]
    assert out["accel_plate_z"].meta["cfc"] == 180
    assert out["P1"].meta["cfc"] == 600 and out["F1"].meta["cfc"] == 600
    assert "cfc" not in out["disp_plate_z"].meta  # displacement: unfiltered by default
    hist = [h["step"] for h in out["accel_plate_z"].meta["history"]]
    assert hist == ["cfc_filter", "set_time_zero", "remove_bias"]
    assert [h["step"] for h in out["P1"].meta["history"]] == ["cfc_filter", "set_time_zero"]
    assert out.meta["time_zero"]["method"] == "threshold"
    assert out.meta["reduction_settings"] == ReductionSettings().to_dict()
    # the bias is gone from the pre-contact free fall, and contact is at zero
    pre = out["accel_plate_z"].window(-0.010, -0.0001)
    assert abs(np.mean(pre.values)) < 0.5
    # the input run is untouched
    assert "pipeline" not in run.meta and "history" not in run["accel_plate_z"].meta


def test_settings_from_a_manifest_table():
    s = ReductionSettings.from_dict(
        {
            "cfc": {"acceleration": 60, "displacement": "none"},
            "zero_window": [-0.005, 0.0],
            "time_zero": "given",
            "time_zero_time": 0.0,
        }
    )
    assert s.cfc == {**DEFAULT_CFC, "acceleration": 60, "displacement": None}
    assert s.zero_window == (-0.005, 0.0)
    again = ReductionSettings.from_dict(s.to_dict())
    assert again == s
    flat = ReductionSettings.from_dict({"cfc_acceleration": 1000, "cfc_pressure": "off"})
    assert flat.cfc == {**DEFAULT_CFC, "acceleration": 1000, "pressure": None}
    out = reduce_run(measured(), s)
    assert out["accel_plate_z"].meta["cfc"] == 60
    assert out.meta["time_zero"]["method"] == "given"


@pytest.mark.parametrize(
    "table, key",
    [
        ({"cfc_class": 180}, "cfc_class"),
        ({"cfc": {"acceleration": -5}}, "cfc.acceleration"),
        ({"cfc": {"accel": 180}}, "cfc.accel"),
        ({"cfc": {"acceleration": "fast"}}, "cfc.acceleration"),
        ({"time_zero": "guess"}, "time_zero"),
        ({"time_zero": "given"}, "time_zero_time"),
        ({"zero_window": [0.0, -0.01]}, "zero_window"),
        ({"time_zero_fraction": 2.0}, "time_zero_fraction"),
        ({"resample_dt": -1e-4}, "resample_dt"),
    ],
)
def test_bad_settings(table, key):
    with pytest.raises(SchemaError) as err:
        ReductionSettings.from_dict(table, source="campaign.toml")
    assert key in str(err.value) and "campaign.toml" in str(err.value)


def test_simulated_run_is_not_zeroed_and_measured_without_pretrigger_is_refused():
    sim = AnalyticDrop(pre_trigger=0.0).run()
    sim.meta["kind"] = "simulated"
    out = reduce_run(sim)
    assert out.meta["pipeline"][-1] == {"step": "remove_bias", "params": {"skipped": "simulated run"}}
    bare = AnalyticDrop(pre_trigger=0.0).run()  # kind "measured", no pre-trigger
    with pytest.raises(ReductionError, match="holds no samples") as err:
        reduce_run(bare)
    assert "analytic_drop" in str(err.value) and "remove_bias" in str(err.value)
    skipped = reduce_run(bare, {"zero_missing": "skip"})
    assert skipped.meta["pipeline"][-1]["params"]["skipped_no_samples"] == ["accel_plate_z"]


def test_resample_step():
    out = reduce_run(measured(), {"resample_dt": 2e-4, "resample_window": [-0.01, 0.06]})
    assert {c.dt for c in out} == {2e-4}
    assert {c.n for c in out} == {351}
    assert out.meta["pipeline"][-1]["step"] == "resample"


def test_custom_pipeline():
    def shift(run: Run) -> Run:
        return set_time_zero(run, 0.001)

    pipe = Pipeline([Pipeline.from_settings().steps[0], shift])
    assert repr(pipe) == "Pipeline([cfc_filter, shift])"
    out = pipe(measured())
    assert [s["step"] for s in out.meta["pipeline"]] == ["cfc_filter", "set_time_zero"]
    assert isinstance(pipe.steps[1], Step)


def test_features_table():
    a = reduce_run(measured())
    b = reduce_run(AnalyticDrop(v_impact=10.0).run(run_id="drop02"))
    table = features_table([a, b])
    assert list(table.columns) == ["analytic_drop", "drop02"]
    assert table.loc["impact_velocity", "drop02"] == 10.0
    assert list(table.index[:3]) == ["impact_velocity", "rebound_velocity", "velocity_change"]
    assert table.attrs["units"]["P1.peak"] == "Pa" and table.attrs["units"]["restitution"] == "1"
    assert table.loc["restitution", "analytic_drop"] == pytest.approx(0.5, abs=0.01)
    # precomputed feature sets are used as given
    fs_b = drop_features(b)
    again = features_table([b], features={"drop02": fs_b})
    assert again["drop02"].to_dict() == pytest.approx(fs_b.as_dict())
    assert features_table({"x": fs_b}).columns.tolist() == ["x"]
    with pytest.raises(ParameterError, match="two runs"):
        features_table([a, a])
