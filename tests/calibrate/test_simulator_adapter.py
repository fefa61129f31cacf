"""Adapters to correlate.sim."""

import pytest

from correlate import sim


def test_effect_candidates_are_the_library_effects_the_model_lacks():
    from correlate.calibrate.simulator import effect_candidates

    model = sim.Model.named("pathfinder-baseline")
    cands = effect_candidates(model)
    names = {c.name for c in cands}
    assert "ground_friction" not in names  # already in the model
    assert {"heat_loss", "porosity_leak"} <= names
    for c in cands:
        for p in c.parameters:
            assert p.value == p.off_value  # every candidate starts switched off
            assert p.bounds[0] <= p.off_value <= p.bounds[1]


def test_effects_that_cannot_act_in_any_run_are_not_candidates():
    """A plate drop has no tendons, no deploying bag and no wrapped skin; the presets that have them keep them."""
    from pathlib import Path

    from correlate.calibrate.simulator import effect_candidates

    plate = sim.load_config(Path(__file__).resolve().parents[2] / "test_data" / "hidden_heat_loss" / "plate_drop.toml")
    model = sim.Model.named("core")
    needs_more = {"skin_compliance", "fold_resistance", "fabric_damping"}
    on_plate = {c.name for c in effect_candidates(model, configurations=[plate])}
    assert not needs_more & on_plate and {"heat_loss", "porosity_leak"} <= on_plate
    lander, sphere = sim.load_config("pathfinder-t3-bottom"), sim.load_config("afrl-sphere")
    assert "skin_compliance" in {c.name for c in effect_candidates(model, configurations=[plate, lander])}
    on_sphere = {c.name for c in effect_candidates(model, configurations=[sphere])}
    assert {"fold_resistance", "fabric_damping"} <= on_sphere


def test_missing_configuration_is_a_clear_error():
    from correlate.calibrate.simulator import simulator_problem
    from correlate.errors import SchemaError
    from correlate.synthetic import AnalyticDrop

    run = AnalyticDrop().run("d1")
    with pytest.raises(SchemaError, match="no test configuration for run"):
        simulator_problem({"d1": run}, {}, sim.Model.named("core"), parameters=[])


def test_simulator_problem_calibrates_a_cheap_configuration():
    from correlate.calibrate import calibrate
    from correlate.calibrate.simulator import model_parameters, simulator_problem

    preset = sim.list_presets()[0]
    model = sim.Model.named("core").with_effect("heat_loss", h=40.0)
    truth = sim.simulate(preset, model, run_id="d1")
    start = model.with_params(**{"heat_loss.h": 20.0})
    params = model_parameters(start, ["heat_loss.h"])
    prob = simulator_problem({"d1": truth}, {"d1": preset}, start, parameters=params)
    res = calibrate(prob)
    assert res.values["heat_loss.h"] == pytest.approx(40.0, rel=0.05)
