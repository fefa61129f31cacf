"""Prepared simulators (issue 15): parse, validate and assemble once, then run variants.

The independent check is the one-shot path: a prepared run must equal, bit for bit,
``simulate(config, model, overrides=...)`` with the same overrides, which parses,
validates and assembles everything from scratch; a partly re-assembled problem must
equal a full ``assemble`` of the overridden configuration array by array.
"""

from __future__ import annotations

import numpy as np
import pytest

from correlate.errors import ParameterError, SchemaError
from correlate.sim import Model, PreparedSimulator, load_config, prepare, simulate
from correlate.sim.assemble import assemble
from correlate.sim.simulate import assemble_problem


def ball(rocks=()):
    """A 10 kg ball with one lobe (R = 0.5 m) dropped at 3 m/s onto a plane, 60 ms."""
    return {
        "name": "prepared-ball",
        "ambient": {"pressure": 1.0e5, "temperature": 293.15},
        "gas": {"name": "air"},
        "bodies": [
            {
                "name": "ball",
                "mass": 10.0,
                "inertia": [1.0, 1.0, 1.0],
                "position": [0.0, 0.0, 0.55],
                "velocity": [0.0, 0.0, -3.0],
            }
        ],
        "bags": [
            {
                "name": "bag",
                "body": "ball",
                "pressure": 1.2e5,
                "temperature": 293.15,
                "lobes": [{"name": "l", "center": [0.0, 0.0, 0.0], "radius": 0.5}],
            }
        ],
        "vents": [{"name": "vent", "bag": "bag", "area": 1e-4, "cd": 0.6}],
        "surfaces": [{"name": "ground", "kind": "plane", "incline_deg": 0.0, "rocks": [dict(r) for r in rocks]}],
        "impact": {"body": "ball", "surface": "ground", "bag": "bag"},
        "end": {"t_end": 0.06, "rebound": False},
        "output": {"sample_rate": 5000.0},
    }


def same_run(a, b) -> bool:
    return a.names == b.names and all(np.array_equal(a[n].values, b[n].values) for n in a.names)


@pytest.fixture(scope="module")
def sphere():
    return prepare("afrl-sphere", Model.named("afrl-baseline").with_effect("heat_loss", h=30.0))


def test_prepare_keeps_config_and_model(sphere):
    assert isinstance(sphere, PreparedSimulator)
    assert sphere.config.name == "afrl-sphere"
    assert sphere.model.has("heat_loss") and sphere.model.value("heat_loss.h") == 30.0
    assert same_run(sphere.run(), simulate("afrl-sphere", sphere.model))


@pytest.mark.parametrize(
    "overrides",
    [
        {"heat_loss.h": 45.0},
        {"config.vents.vent.area": 8.0e-4},
        {"config.impact.speed": 8.5, "fabric_elasticity.k": 1.3},
        {"config.bodies.sphere.mass": 5.5},
    ],
)
def test_run_equals_simulate(sphere, overrides):
    run = sphere.run(overrides, run_id="v")
    direct = simulate("afrl-sphere", sphere.model, overrides=overrides, run_id="v")
    assert same_run(run, direct)
    assert run.meta["features"] == direct.meta["features"]
    assert run.meta["parameters"] == direct.meta["parameters"] == overrides


def test_prepared_overrides_apply_to_every_run():
    sim = prepare("afrl-sphere", overrides={"config.impact.speed": 9.0, "fabric_elasticity.k": 1.2})
    run = sim.run({"config.vents.vent.area": 8.0e-4})
    both = {"config.impact.speed": 9.0, "fabric_elasticity.k": 1.2, "config.vents.vent.area": 8.0e-4}
    assert same_run(run, simulate("afrl-sphere", overrides=both))
    assert run.meta["parameters"] == both


def test_effect_values_share_the_kernel_data(sphere):
    before = sphere.assemblies.shared
    prob = sphere.problem_for({"heat_loss.h": 12.0})
    assert prob.K is sphere.problem.K and prob.Kr is sphere.problem.Kr
    assert sphere.assemblies.shared == before + 1
    full = assemble(sphere.config, sphere.model.with_params(**{"heat_loss.h": 12.0}))
    assert np.array_equal(prob.P, full.P) and np.array_equal(prob.y0, full.y0)


def test_config_value_rebuilds_only_its_parts(sphere):
    before = (sphere.assemblies.partial, sphere.assemblies.full)
    prob = sphere.problem_for({"config.vents.vent.area": 7.0e-4})
    assert (sphere.assemblies.partial, sphere.assemblies.full) == (before[0] + 1, before[1])
    # the bodies part was not recomputed: the same object
    assert prob.parts["bodies"] is sphere.problem.parts["bodies"]
    assert prob.parts["gas_network"] is not sphere.problem.parts["gas_network"]
    full = assemble_problem("afrl-sphere", sphere.model, overrides={"config.vents.vent.area": 7.0e-4})
    for name, a, b in zip(prob.K._fields, prob.K, full.K):
        assert np.array_equal(a, b), name
    assert np.array_equal(prob.y0, full.y0) and np.array_equal(prob.atol, full.atol)


def test_same_config_values_reuse_their_problem():
    """A variant with the configuration values of an earlier one and other effect values (a
    Jacobian's effect column) reuses that problem: nothing loaded or assembled, the same run."""
    sim = prepare("afrl-sphere", Model.named("afrl-baseline").with_effect("heat_loss", h=30.0))
    area = {"config.vents.vent.area": 7.0e-4}
    first = sim.problem_for(area)
    counts = (sim.assemblies.shared, sim.assemblies.partial, sim.assemblies.full)
    both = {**area, "heat_loss.h": 12.0}
    prob = sim.problem_for(both)
    assert (sim.assemblies.shared, sim.assemblies.partial, sim.assemblies.full) == (
        counts[0] + 1,
        counts[1],
        counts[2],
    )
    assert prob.K is first.K
    full = assemble_problem("afrl-sphere", sim.model, overrides=both)
    assert np.array_equal(prob.P, full.P) and np.array_equal(prob.y0, full.y0)
    assert not np.array_equal(prob.P, first.P)
    assert same_run(sim.run(both), simulate("afrl-sphere", sim.model, overrides=both))
    assert sim.problem_for(dict(area)).K is first.K  # the same values again


def test_structure_change_reassembles():
    sim = prepare(ball(), "core")
    rock = {"x": 0.3, "y": 0.0, "radius": 0.2}
    run = sim.run({"config.surfaces.ground.rocks": [rock]})
    assert sim.assemblies.full == 1
    assert same_run(run, simulate(ball([rock]), "core"))
    sim.run({"config.vents.vent.area": 2e-4})
    assert sim.assemblies.full == 1 and sim.assemblies.partial == 1


def test_layout_key_reassembles():
    sim = prepare("pathfinder-t1-flat")
    prob = sim.problem_for({"config.layout.tendon_EA": 4.0e4})
    assert sim.assemblies.full == 1
    full = assemble_problem("pathfinder-t1-flat", overrides={"config.layout.tendon_EA": 4.0e4})
    assert np.array_equal(prob.K.td_k, full.K.td_k) and not np.array_equal(prob.K.td_k, sim.problem.K.td_k)


def test_run_many_equals_one_at_a_time(sphere):
    variants = [{"heat_loss.h": h} for h in (5.0, 20.0, 60.0)] + [{"config.vents.vent.area": 7.5e-4}, {}]
    many = sphere.run_many(variants, run_id="m")
    assert len(many) == len(variants)
    for run, ov in zip(many, variants):
        assert same_run(run, sphere.run(ov, run_id="m"))
    assert sphere.run_many([]) == []


def test_run_batch_spans_simulators(sphere):
    # a Jacobian over two runs in one batch: each Run as its own simulator gives it alone
    from correlate.sim.prepared import run_batch

    other = prepare("afrl-sphere", Model.named("afrl-baseline"), {"config.impact.speed": 9.0})
    jobs = [(sphere, {"heat_loss.h": 20.0}), (other, {}), (sphere, None), (other, {"config.vents.vent.cd": 0.7})]
    runs = run_batch(jobs, run_id="b")
    assert len(runs) == len(jobs)
    for run, (sim, ov) in zip(runs, jobs):
        assert same_run(run, sim.run(ov, run_id="b"))
    assert not same_run(runs[1], runs[2])  # the two simulators' runs differ
    with pytest.raises(SchemaError):  # a bad override raises before anything is integrated
        run_batch([(sphere, {}), (other, {"config.impact.no_such_key": 1.0})])


@pytest.mark.parametrize(
    ("key", "value", "error"),
    [
        ("config.impact.no_such_key", 1.0, SchemaError),
        ("config.vents.no_such_vent.area", 1e-4, ParameterError),
        ("config.vents.vent.area", -1.0, SchemaError),
        ("porosity_leak.area_fraction", 1e-5, ParameterError),  # an effect the model lacks
        ("heat_loss.no_such_parameter", 1.0, ParameterError),
        ("nonamespace", 1.0, ParameterError),
    ],
)
def test_bad_overrides_raise(sphere, key, value, error):
    with pytest.raises(error) as exc:
        sphere.run({key: value})
    assert key.split(".")[-1] in str(exc.value) or key in str(exc.value)
    with pytest.raises(error):
        sphere.run_many([{"heat_loss.h": 10.0}, {key: value}])


def test_prepare_bad_input():
    with pytest.raises(SchemaError):
        prepare("no-such-preset")
    with pytest.raises(ParameterError):
        prepare("afrl-sphere", "no-such-model")
    cfg = load_config("afrl-sphere")
    with pytest.raises(SchemaError):
        prepare(cfg, overrides={"config.bags.airbag.pressure": -5.0})
