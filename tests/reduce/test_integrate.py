"""Integration of the analytic half-sine pulse (correlate.synthetic.AnalyticDrop)."""

import numpy as np
import pytest

from correlate.constants import G0
from correlate.data import Channel
from correlate.errors import ParameterError, ReductionError
from correlate.reduce import (
    acceleration_to_velocity,
    cumulative_integral,
    integrate_motion,
    remove_linear_drift,
    velocity_to_displacement,
)
from correlate.synthetic import AnalyticDrop


def trapezoid_error_bound(drop, order):
    """Composite trapezoid error bound T dt^2 / 12 max|f''| for the half sine
    (f'' <= A (pi / T_c)^2), integrated once more for displacement."""
    dt = 1 / drop.sample_rate
    tc = drop.contact_duration
    e = tc * dt**2 / 12 * drop.amplitude * (np.pi / tc) ** 2
    return e if order == 1 else e * tc


def test_velocity_and_position_of_the_half_sine():
    drop = AnalyticDrop()
    ch = drop.run()["accel_plate_z"]
    vel, disp = integrate_motion(ch, v0=-drop.v_impact)
    assert vel.name == "vel_plate_z" and vel.quantity == "velocity"
    assert disp.name == "disp_plate_z" and disp.quantity == "displacement"
    inside = (vel.time >= 0) & (vel.time <= drop.contact_duration)
    np.testing.assert_allclose(
        vel.values[inside], drop.velocity(vel.time[inside]), atol=trapezoid_error_bound(drop, 1) + 1e-12
    )
    np.testing.assert_allclose(
        disp.values[inside], drop.position(disp.time[inside]), atol=trapezoid_error_bound(drop, 2) + 1e-12
    )
    # velocity change over contact: 2 A T_c / pi - g T_c, i.e. rebound + impact
    v_sep = np.interp(drop.contact_duration, vel.time, vel.values)
    assert v_sep == pytest.approx(drop.rebound_velocity, abs=trapezoid_error_bound(drop, 1))
    # stroke: deepest sample below contact; the sampled minimum misses the true one by
    # at most (A + g) (dt / 2)^2 / 2 (parabola at the bottom), plus the trapezoid error
    stroke = -disp.values[inside].min()
    grid_miss = 0.5 * (drop.amplitude + G0) * (0.5 / drop.sample_rate) ** 2
    assert stroke == pytest.approx(drop.stroke, abs=grid_miss + trapezoid_error_bound(drop, 2))
    # before contact the plate was falling freely: v = -v_impact - g t
    pre = vel.time < 0
    np.testing.assert_allclose(vel.values[pre], -drop.v_impact - G0 * vel.time[pre], atol=1e-9)


def test_gravity_only_on_the_vertical_axis():
    ch = Channel("accel_sphere_x", "acceleration", np.zeros(101), dt=1e-3, meta={"direction": "x"})
    v = acceleration_to_velocity(ch, v0=2.0)
    np.testing.assert_allclose(v.values, 2.0)
    vz = acceleration_to_velocity(ch, v0=2.0, vertical=True)
    assert vz.values[-1] == pytest.approx(2.0 - G0 * 0.1)
    assert vz.meta["history"][-1]["params"]["vertical"] is True


def test_pin_not_at_the_start():
    """Pinned at 0.05 s, the integral of a constant 1 m/s^2 is t - 0.05."""
    ch = Channel("accel_x", "acceleration", np.ones(101), dt=1e-3)
    v = acceleration_to_velocity(ch, v0=0.0, t_pin=0.05)
    np.testing.assert_allclose(v.values, v.time - 0.05, atol=1e-12)


def test_linear_drift_from_a_bias_is_removed_by_a_known_end_velocity():
    """A 0.5 m/s^2 offset makes a linear velocity drift; knowing v at separation removes it."""
    drop = AnalyticDrop(bias_accel=0.5)
    ch = drop.run()["accel_plate_z"]
    clean = acceleration_to_velocity(AnalyticDrop().run()["accel_plate_z"], v0=-drop.v_impact)
    tc = drop.contact_duration
    drifted = acceleration_to_velocity(ch, v0=-drop.v_impact)
    # the trapezoid integrates a constant exactly: the drift is 0.5 t from the pin
    np.testing.assert_allclose(drifted.values - clean.values, 0.5 * drifted.time, atol=1e-12)
    fixed = acceleration_to_velocity(ch, v0=-drop.v_impact, known=(tc, drop.rebound_velocity))
    inside = (fixed.time >= 0) & (fixed.time <= tc)
    np.testing.assert_allclose(
        fixed.values[inside], drop.velocity(fixed.time[inside]), atol=2 * trapezoid_error_bound(drop, 1)
    )
    assert np.interp(tc, fixed.time, fixed.values) == pytest.approx(drop.rebound_velocity, abs=1e-12)
    assert fixed.meta["history"][-1]["step"] == "remove_linear_drift"


def test_free_fall_window_removes_the_offset():
    drop = AnalyticDrop(bias_accel=0.5)
    ch = drop.run()["accel_plate_z"]
    clean = acceleration_to_velocity(AnalyticDrop().run()["accel_plate_z"], v0=-drop.v_impact)
    v = acceleration_to_velocity(ch, v0=-drop.v_impact, free_fall=(-0.02, 0.0))
    assert v.meta["history"][-1]["params"]["free_fall_offset"] == pytest.approx(0.5)
    np.testing.assert_allclose(v.values, clean.values, atol=1e-12)


def test_remove_linear_drift_keeps_the_pin():
    ch = Channel("vel_x", "velocity", 1.0 + 3.0 * np.linspace(0, 1, 11), dt=0.1)
    out = remove_linear_drift(ch, t_known=1.0, value_known=1.0, t_pin=0.0)
    np.testing.assert_allclose(out.values, 1.0, atol=1e-12)


def test_bad_inputs():
    x = np.zeros(100)
    x[50] = np.nan
    with pytest.raises(ReductionError, match="not finite"):
        acceleration_to_velocity(Channel("accel_plate_z", "acceleration", x, dt=1e-4))
    with pytest.raises(ReductionError, match="not acceleration"):
        acceleration_to_velocity(Channel("P1", "pressure", np.zeros(10), dt=1e-4))
    with pytest.raises(ReductionError, match="not velocity"):
        velocity_to_displacement(Channel("P1", "pressure", np.zeros(10), dt=1e-4))
    with pytest.raises(ReductionError, match="outside the record"):
        cumulative_integral(np.zeros(10), np.arange(10.0), t_pin=20.0)
    with pytest.raises(ReductionError, match="free-fall window"):
        acceleration_to_velocity(Channel("a", "acceleration", np.zeros(10), dt=1e-4), free_fall=(5.0, 6.0))
    with pytest.raises(ParameterError):
        integrate_motion(Channel("a", "acceleration", np.zeros(10), dt=1e-4), v0=float("nan"))
    with pytest.raises(ParameterError):
        remove_linear_drift(Channel("v", "velocity", np.zeros(10), dt=0.1), t_known=0.0, value_known=0.0)
