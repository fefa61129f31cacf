"""The simulator adapter: overrides, models, rock fields; and a small sweep of the real simulator."""

from __future__ import annotations

import types

import numpy as np
import pytest

from correlate.data import Channel, Run
from correlate.sweep import SerialExecutor, SimulatorTask, parse_spec, run_sweep
from correlate.sweep.engine import make_task
from correlate.sweep.rocks import RockField

ROCKS = {
    "density": 0.3,
    "diameter": {"distribution": "uniform", "low": 0.1, "high": 0.5},
    "min_diameter": 0.1,
    "max_diameter": 0.5,
    "area": (4.0, 4.0),
}


def fake_sim():
    """A stand-in for correlate.sim that records what it was prepared and run with."""
    calls, prepares = [], []

    class Model:
        def __init__(self, name="core", effects=()):
            self.name, self.effects = name, tuple(effects)

        @classmethod
        def named(cls, name):
            return cls(name)

        def with_effect(self, name, **params):
            return Model(self.name, self.effects + ((name, params),))

    class Prepared:
        def __init__(self, config, model, overrides):
            self.config, self.model, self.overrides = config, model, dict(overrides or {})

        def run(self, overrides=None, **kw):
            ov = {**self.overrides, **dict(overrides or {})}
            calls.append({"config": self.config, "model": self.model, "overrides": ov})
            v = float(ov.get("config.impact.speed", 1.0))
            return Run("sim", [Channel("accel_sphere_x", "acceleration", np.array([0.0, 3.0 * v, 0.0]), dt=1e-3)])

        def run_many(self, list_of_overrides, **kw):
            return [self.run(ov, **kw) for ov in list_of_overrides]

    def prepare(config, model=None, overrides=None):
        prepares.append(config)
        return Prepared(config, model, overrides)

    return types.SimpleNamespace(prepare=prepare, Model=Model), calls, prepares


def spec(rocks=None, effects=()):
    data = {
        "sweep": {
            "configuration": "afrl-sphere",
            "model": "afrl-baseline",
            "effects": list(effects),
            "method": "monte-carlo",
            "samples": 6,
            "seed": 1,
        },
        "overrides": {"config.ambient.pressure": 1.0e5},
        "inputs": {"config.impact.speed": {"distribution": "uniform", "low": 8.0, "high": 12.0}},
        "outputs": [{"name": "peak_accel", "feature": "peak_acceleration", "channel": "accel_sphere_x"}],
    }
    if rocks:
        data["rocks"] = rocks
    return parse_spec(data)


def test_adapter_passes_inputs_and_fixed_overrides(tmp_path, monkeypatch):
    sim, calls, _ = fake_sim()
    monkeypatch.setattr(SimulatorTask, "_sim", staticmethod(lambda: sim))
    s = spec(effects=["heat_loss", {"name": "porosity", "area": 1e-4}])
    res = run_sweep(s, out=tmp_path / "r", executor=SerialExecutor())
    assert len(calls) == 6 and (res.frame["status"] == "ok").all()
    for call, (_, row) in zip(calls, res.frame.iterrows()):
        assert call["config"] == "afrl-sphere"
        assert call["overrides"] == {
            "config.ambient.pressure": 1.0e5,
            "config.impact.speed": row["config.impact.speed"],
        }
        assert call["model"].name == "afrl-baseline"
        assert call["model"].effects == (("heat_loss", {}), ("porosity", {"area": 1e-4}))
    assert res.frame["peak_accel"].tolist() == pytest.approx((3.0 * res.frame["config.impact.speed"]).tolist())


def test_rock_field_goes_to_the_simulator_as_ground_rocks(tmp_path, monkeypatch):
    sim, calls, _ = fake_sim()
    monkeypatch.setattr(SimulatorTask, "_sim", staticmethod(lambda: sim))
    res = run_sweep(spec(rocks=ROCKS), out=tmp_path / "r", executor=SerialExecutor())
    field = RockField.model_validate(ROCKS)
    for call, (_, row) in zip(calls, res.frame.iterrows()):
        assert call["overrides"]["config.surfaces.ground.rocks"] == field.generate(int(row["seed"]))
        assert row["rocks.count"] == len(call["overrides"]["config.surfaces.ground.rocks"])


def _has_preset(name):
    try:
        from correlate.sim import list_presets
    except ImportError:
        return False
    # list_presets() gives names (or, in older versions, {"name": ...} tables)
    return name in {p["name"] if isinstance(p, dict) else p for p in list_presets()}


@pytest.mark.skipif(not _has_preset("afrl-sphere"), reason="the simulator's afrl-sphere preset is not there yet")
def test_small_sweep_of_the_real_simulator_matches_direct_calls(tmp_path):
    from correlate import sim
    from correlate.sweep.outputs import evaluate

    data = {
        "sweep": {"configuration": "afrl-sphere", "method": "latin-hypercube", "samples": 4, "seed": 5},
        "inputs": {"config.impact.speed": {"distribution": "uniform", "low": 9.0, "high": 11.0}},
        "outputs": [{"name": "stroke", "feature": "stroke"}],
    }
    s = parse_spec(data)
    res = run_sweep(s, out=tmp_path / "r", executor=SerialExecutor())
    assert (res.frame["status"] == "ok").all(), res.frame["error"].tolist()
    row = res.frame.iloc[2]
    direct = sim.simulate("afrl-sphere", overrides={"config.impact.speed": row["config.impact.speed"]})
    assert row["stroke"] == pytest.approx(evaluate(direct, s.outputs)["stroke"], rel=1e-9)
    # a faster impact compresses the bag further
    f = res.frame.sort_values("config.impact.speed")
    assert f["stroke"].is_monotonic_increasing


def test_a_batch_of_the_real_simulator_runs_in_threads_and_isolates_failures():
    from correlate import sim

    task = make_task(spec())
    samples = [({"config.impact.speed": v}, k) for k, v in enumerate((9.0, 11.0, 10.0))]
    runs = task.batch(samples)
    for (inputs, _), run in zip(samples, runs):
        direct = sim.simulate("afrl-sphere", "afrl-baseline", overrides={"config.ambient.pressure": 1.0e5, **inputs})
        assert np.array_equal(run["accel_sphere_x"].values, direct["accel_sphere_x"].values)
    # a sample the simulator rejects fails alone
    out = task.batch([({"config.impact.speed": 9.0}, 0), ({"config.impact.speed": -1.0}, 1)])
    assert isinstance(out[0], Run) and isinstance(out[1], Exception)


def test_configuration_is_prepared_once_per_process_not_per_sample(tmp_path, monkeypatch):
    sim, calls, prepares = fake_sim()
    monkeypatch.setattr(SimulatorTask, "_sim", staticmethod(lambda: sim))
    task = make_task(spec())
    res = run_sweep(spec(), out=tmp_path / "r", executor=SerialExecutor(), task=task)
    assert (res.frame["status"] == "ok").all()
    assert prepares == ["afrl-sphere"]
    # every sample is a run of the one prepared simulator, with its own overrides
    assert [c["overrides"]["config.impact.speed"] for c in calls] == res.frame["config.impact.speed"].tolist()
    # the prepared simulator stays on the worker: a pickled task carries only its name
    import pickle

    assert pickle.loads(pickle.dumps(task))._prepared is None
