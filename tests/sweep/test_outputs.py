"""Output features computed from a Run, checked against the closed-form drop pulse."""

from __future__ import annotations

import numpy as np
import pytest

from correlate.data import Channel, Run, Scalar
from correlate.errors import ReductionError
from correlate.sweep.outputs import Output, contact_phases, evaluate
from correlate.sweep.tasks import SyntheticDrop
from correlate.synthetic import AnalyticDrop


def outs(*tables):
    return [Output.model_validate(t) for t in tables]


def test_features_of_the_analytic_drop_match_its_closed_form():
    drop = AnalyticDrop(
        v_impact=13.5, contact_duration=0.04, restitution=0.5, p_peak=11e3, f_peak=520.0, sample_rate=20_000.0
    )
    run = SyntheticDrop(sample_rate=20_000.0)(
        {"impact.velocity": 13.5, "contact_duration": 0.04, "restitution": 0.5, "p_peak": 11e3, "f_peak": 520.0}, seed=1
    )
    values = evaluate(
        run,
        outs(
            {"name": "a", "feature": "peak_acceleration", "channel": "accel_plate_z"},
            {"name": "s", "feature": "stroke"},
            {"name": "p", "feature": "peak_pressure"},
            {"name": "f", "feature": "max_tendon_force"},
            {"name": "v", "feature": "scalar", "scalar": "impact_velocity"},
            {"name": "z", "feature": "final", "channel": "disp_plate_z"},
        ),
    )
    # the peak (at T_c / 2) lies on a sample: exact
    assert values["a"] == pytest.approx(drop.amplitude, rel=1e-12)
    # stroke: maximum of the sampled curve, within the curvature error of one sample step
    dt = 1 / 20_000.0
    assert values["s"] <= drop.stroke + 1e-12
    assert values["s"] == pytest.approx(drop.stroke, abs=drop.amplitude * dt**2)
    assert values["p.P1"] == pytest.approx(11e3, rel=1e-12)
    assert values["f"] == pytest.approx(520.0, rel=1e-12)
    assert values["v"] == 13.5
    t_end = run["disp_plate_z"].t_end
    ta = t_end - drop.contact_duration
    z_end = float(drop.position(drop.contact_duration)) + drop.rebound_velocity * ta - 0.5 * 9.80665 * ta * ta
    assert values["z"] == pytest.approx(z_end, rel=1e-9)


def _run(**series):
    dt = 1e-3
    return Run("r", [Channel(name, q, v, dt=dt) for name, (q, v) in series.items()])


def test_bounce_count_counts_contact_phases_after_the_first():
    t = np.arange(0, 1, 1e-3)
    pulses = np.maximum(np.sin(2 * np.pi * 3 * t), 0.0) * np.exp(-t)  # three decaying contacts
    run = _run(stroke=("displacement", pulses))
    assert contact_phases(pulses, 0.05) == 3
    assert evaluate(run, outs({"name": "b", "feature": "bounce_count"}))["b"] == 2.0
    single = _run(stroke=("displacement", np.sin(np.pi * t)))
    assert evaluate(single, outs({"name": "b", "feature": "bounce_count"}))["b"] == 0.0


def test_resultant_peak_acceleration_and_final_position_of_a_body():
    n = 50
    run = _run(
        accel_lander_x=("acceleration", np.full(n, 3.0)),
        accel_lander_z=("acceleration", np.full(n, 4.0)),
        disp_lander_x=("displacement", np.linspace(0.0, 3.0, n)),
        disp_lander_y=("displacement", np.linspace(1.0, 5.0, n)),
    )
    v = evaluate(
        run,
        outs(
            {"name": "a", "feature": "peak_acceleration", "body": "lander"},
            {"name": "rest", "feature": "final_position", "body": "lander"},
        ),
    )
    assert v["a"] == pytest.approx(5.0)  # 3-4-5 triangle
    assert v["rest.x"] == 3.0 and v["rest.y"] == 5.0
    assert v["rest.distance"] == pytest.approx(5.0)  # moved (3, 4)


def test_peak_pressure_per_bag_in_bag_order():
    run = _run(P2=("pressure", [1.0, 5.0]), P10=("pressure", [2.0, 1.0]), P1=("pressure", [7.0, 3.0]))
    v = evaluate(run, outs({"name": "pk", "feature": "peak_pressure"}))
    assert list(v) == ["pk.P1", "pk.P2", "pk.P10"]
    assert (v["pk.P1"], v["pk.P2"], v["pk.P10"]) == (7.0, 5.0, 2.0)


def test_missing_channel_is_a_reduction_error_naming_what_exists():
    run = _run(P1=("pressure", [1.0, 2.0]))
    with pytest.raises(ReductionError, match="no channel 'stroke'.*expected one of P1"):
        evaluate(run, outs({"name": "s", "feature": "stroke"}))
    with pytest.raises(ReductionError, match="F1, F2"):
        evaluate(run, outs({"name": "f", "feature": "max_tendon_force"}))
    with pytest.raises(ReductionError, match="no scalar"):
        evaluate(
            Run("r", [], scalars=[Scalar("x", 1.0, "velocity")]),
            outs({"name": "v", "feature": "scalar", "scalar": "y"}),
        )


def test_output_quantities_for_plots():
    o = outs(
        {"name": "a", "feature": "peak", "channel": "accel_sphere_x"},
        {"name": "p", "feature": "peak", "channel": "P3"},
        {"name": "q", "feature": "final", "channel": "custom", "quantity": "energy"},
    )
    assert [x.column_quantity(x.name) for x in o] == ["acceleration", "pressure", "energy"]
