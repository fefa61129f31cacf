"""Drop-test features against the exact values of the analytic half-sine pulse."""

import math

import numpy as np
import pytest

from correlate.constants import G0
from correlate.data import Channel, Run, Scalar
from correlate.errors import ParameterError, ReductionError
from correlate.reduce import Feature, FeatureSet, channel_features, drop_features, reduce_run
from correlate.synthetic import AnalyticDrop


def onset_bias(drop):
    """Bound on how far the tangent onset of the half sine is off [s] (test_timezero.onset_bound)."""
    level = 0.2
    return -drop.contact_duration / math.pi * (math.asin(level) - level / math.sqrt(1 - level**2))


def trapezoid_velocity_error(drop):
    """Exact composite-trapezoid error of the half sine: dt^2 / 12 [f'(T_c) - f'(0)] = dt^2 A pi / (6 T_c)."""
    dt = 1 / drop.sample_rate
    return dt**2 * drop.amplitude * math.pi / (6 * drop.contact_duration)


def test_noise_free_features_are_exact():
    drop = AnalyticDrop()
    fs = drop_features(drop.run())
    exact = drop.features()
    assert set(exact) <= set(fs)
    db = onset_bias(drop)
    # velocities: trapezoid error plus gravity over the onset error at both ends
    dv_tol = trapezoid_velocity_error(drop) + 2 * G0 * db + 1e-9
    assert fs.value("impact_velocity") == exact["impact_velocity"]
    assert fs.value("rebound_velocity") == pytest.approx(exact["rebound_velocity"], abs=dv_tol)
    assert fs.value("velocity_change") == pytest.approx(
        exact["impact_velocity"] + exact["rebound_velocity"], abs=dv_tol
    )
    assert fs.value("restitution") == pytest.approx(exact["restitution"], abs=dv_tol / drop.v_impact)
    # stroke from the displacement channel, measured from the detected contact point
    assert fs.value("stroke") == pytest.approx(exact["stroke"], abs=drop.v_impact * db + 1e-9)
    assert fs["stroke"].time == pytest.approx(drop.time_of_max_stroke, abs=1 / drop.sample_rate)
    assert fs.value("peak_acceleration") == pytest.approx(exact["peak_acceleration"], rel=1e-12)
    assert fs.value("peak_time") == pytest.approx(exact["peak_time"], abs=1e-12)
    assert fs.value("contact_duration") == pytest.approx(exact["contact_duration"], abs=2 * db)
    for key in ("P1.initial", "P1.peak", "F1.initial", "F1.peak"):
        assert fs.value(key) == pytest.approx(exact[key], rel=1e-12)
    assert fs.value("P1.steady_state") == pytest.approx(drop.p0)
    assert fs.value("P1.peak_time") == pytest.approx(drop.contact_duration / 2)
    assert fs["impact_velocity"].meta["method"] == "scalar 'impact_velocity'"


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noisy_biased_features_after_zeroing_and_cfc(seed):
    """Noise, accelerometer bias, reduce_run (CFC 180 / 600, contact at t = 0, zeroing).

    Tolerances, from the noise (sigma) and the sampling (dt = 0.1 ms):
    - contact and separation within one sample (test_timezero);
    - velocity change: the bias left after zeroing over 10 ms is
      sigma sqrt(dt / 10 ms) = 0.5 m/s^2, over T_c = 40 ms that is 0.02 m/s;
      3.5 of those: 0.07 m/s;
    - stroke: v_impact x one sample of contact error, 1.35 mm;
    - peaks: 5 deviations of the filtered noise, sigma sqrt(2 B dt) with B
      about 1.1 x the -3 dB frequency (CFC 180: 1.3 m/s^2 -> 6.5 m/s^2;
      CFC 600: 23 Pa -> 120 Pa and 0.95 N -> 5 N);
    - initial values: 4 x sigma sqrt(dt / 10 ms) (mean of the pre-impact window);
    - peak time: the top of the half sine is flat; a 2-sigma noise bump moves
      the argmax by T_c / pi sqrt(4 sigma_f / A), about 1 ms -> 1.5 ms.
    """
    sig_a, sig_p, sig_f = 5.0, 50.0, 2.0
    drop = AnalyticDrop(noise_accel=sig_a, noise_pressure=sig_p, noise_force=sig_f, bias_accel=3.0, seed=seed)
    run = reduce_run(drop.run())
    fs = drop_features(run)
    exact = drop.features()
    dt = 1 / drop.sample_rate
    assert abs(fs.value("contact_time")) < dt  # time zero was put at contact
    assert fs.value("impact_velocity") == exact["impact_velocity"]
    assert fs.value("rebound_velocity") == pytest.approx(exact["rebound_velocity"], abs=0.07)
    assert fs.value("restitution") == pytest.approx(exact["restitution"], abs=0.07 / drop.v_impact)
    assert fs.value("stroke") == pytest.approx(exact["stroke"], abs=drop.v_impact * dt)
    integrated = drop_features(run, stroke="integration")
    assert integrated.value("stroke") == pytest.approx(exact["stroke"], abs=drop.v_impact * dt)
    assert "double integration" in integrated["stroke"].meta["method"]
    assert fs.value("peak_acceleration") == pytest.approx(exact["peak_acceleration"], abs=6.5)
    assert fs.value("peak_time") == pytest.approx(exact["peak_time"], abs=1.5e-3)
    assert fs.value("contact_duration") == pytest.approx(exact["contact_duration"], abs=2 * dt)
    mean_sd = math.sqrt(dt / 0.010)
    assert fs.value("P1.initial") == pytest.approx(exact["P1.initial"], abs=4 * sig_p * mean_sd)
    assert fs.value("F1.initial") == pytest.approx(exact["F1.initial"], abs=4 * sig_f * mean_sd)
    assert fs.value("P1.peak") == pytest.approx(exact["P1.peak"], abs=120.0)
    assert fs.value("F1.peak") == pytest.approx(exact["F1.peak"], abs=5.0)


def test_simulated_run_starting_at_contact():
    """No pre-trigger, no noise, no light gate: same features, found from the channels."""
    drop = AnalyticDrop(pre_trigger=0.0)
    sim = drop.run().replace(scalars=[])
    sim.meta["kind"] = "simulated"
    reduced = reduce_run(sim)
    assert reduced.meta["pipeline"][2]["params"] == {"skipped": "simulated run"}
    exact = drop.features()
    for run in (sim, reduced):
        fs = drop_features(run)
        assert fs.value("contact_time") == 0.0
        # one-sided second-order derivative of z at contact: error dt^2 / 3 |z'''|, z''' = pi A / T_c
        dz_tol = (1 / drop.sample_rate) ** 2 / 3 * math.pi * drop.amplitude / drop.contact_duration
        assert fs.value("impact_velocity") == pytest.approx(exact["impact_velocity"], abs=dz_tol)
        assert "derivative" in fs["impact_velocity"].meta["method"]
        assert fs.value("rebound_velocity") == pytest.approx(exact["rebound_velocity"], abs=2e-3)
        assert fs.value("stroke") == pytest.approx(exact["stroke"], rel=1e-6)
        assert fs.value("P1.initial") == pytest.approx(exact["P1.initial"], rel=1e-9)
        assert fs["P1.initial"].meta["method"].startswith("value at contact")
        assert fs.value("F1.peak") == pytest.approx(exact["F1.peak"], rel=1e-6)


def test_measured_and_simulated_agree():
    """The same pulse recorded with and without a pre-trigger gives the same features.

    Raw, they agree within the onset bound (contact moves stroke by v dt_onset).
    Reduced (CFC 180), the filter rounds the contact corner of the record with a
    pre-trigger, but not of the record that starts at contact (its ISO point
    reflection continues the pulse), so contact can move by up to the filter's
    reach, its DC group delay sqrt(2) / (2 pi 2.0775 CFC) = 0.6 ms; peaks and
    pressure/force values stay within 0.1 %."""
    drop = AnalyticDrop()
    sim = AnalyticDrop(pre_trigger=0.0).run()
    sim.meta["kind"] = "simulated"
    raw_m, raw_s = drop_features(drop.run()), drop_features(sim)
    for key in ("impact_velocity", "rebound_velocity", "peak_acceleration", "P1.peak", "F1.initial"):
        assert raw_s.value(key) == pytest.approx(raw_m.value(key), rel=1e-4), key
    assert raw_s.value("stroke") == pytest.approx(raw_m.value("stroke"), abs=drop.v_impact * onset_bias(drop))
    red_m, red_s = drop_features(reduce_run(drop.run())), drop_features(reduce_run(sim))
    reach = math.sqrt(2) / (2 * math.pi * 2.0775 * 180)
    assert abs(red_m.value("contact_time") - red_s.value("contact_time")) < reach
    for key in ("rebound_velocity", "peak_acceleration", "P1.peak", "F1.initial", "F1.peak"):
        assert red_s.value(key) == pytest.approx(red_m.value(key), rel=1e-3), key


def test_impact_velocity_sources():
    drop = AnalyticDrop()
    base = drop.run()
    plain = base.replace(scalars=[])
    # the quadratic fit of the free fall in disp_plate_z
    fs = drop_features(plain)
    t_imp = fs.value("contact_time")
    assert fs.value("impact_velocity") == pytest.approx(drop.v_impact + G0 * t_imp, abs=1e-9)
    assert "quadratic fit" in fs["impact_velocity"].meta["method"]
    # a velocity channel
    t = base["accel_plate_z"].time
    v = np.where(t < 0, -drop.v_impact - G0 * t, drop.velocity(np.clip(t, 0, drop.contact_duration)))
    with_vel = plain.with_channel(Channel("vel_plate_z", "velocity", v, dt=1e-4, t0=float(t[0])))
    assert drop_features(with_vel)["impact_velocity"].meta["method"] == "channel 'vel_plate_z' at contact"
    # given
    assert drop_features(plain, impact_velocity=-12.0).value("impact_velocity") == 12.0
    # drop height: sqrt(2 g h)
    no_disp = plain.select(["accel_plate_z", "P1", "F1"])
    h = drop.v_impact**2 / (2 * G0)
    fs_h = drop_features(no_disp.with_scalar(Scalar("drop_height", h, "displacement")))
    assert fs_h.value("impact_velocity") == pytest.approx(drop.v_impact, rel=1e-12)
    assert "double integration" in fs_h["stroke"].meta["method"]
    # free fall from release at rest, 1.38 s before contact
    long = AnalyticDrop(pre_trigger=1.5).run().select(["accel_plate_z"]).replace(scalars=[])
    long.meta["release_time"] = -drop.v_impact / G0
    fs_r = drop_features(long)
    assert fs_r.value("impact_velocity") == pytest.approx(drop.v_impact + G0 * fs_r.value("contact_time"), abs=1e-6)
    # nothing to go on
    with pytest.raises(ReductionError, match="impact velocity is unknown") as err:
        drop_features(no_disp)
    assert "light gate" in str(err.value)


def test_channel_features_windows():
    t0 = -0.02
    x = np.r_[np.full(200, 5.0), np.full(100, 9.0), np.full(200, 6.0)]
    ch = Channel("P3", "pressure", x, dt=1e-4, t0=t0)
    fs = channel_features(ch, t_impact=0.0, t_separation=0.01)
    assert fs.as_dict() == {
        "P3.initial": 5.0,
        "P3.peak": 9.0,
        "P3.peak_time": pytest.approx(0.0),
        "P3.steady_state": 6.0,
    }
    low = channel_features(ch, t_impact=0.0, peak="min")
    assert low.value("P3.peak") == 6.0
    late = channel_features(ch, t_impact=0.0, steady_window=(0.02, 0.03))
    assert late.value("P3.steady_state") == 6.0
    starts_late = channel_features(ch.window(0.001, None), t_impact=0.0)
    assert "initial" in starts_late.meta["skipped"] and "P3.initial" not in starts_late
    with pytest.raises(ParameterError):
        channel_features(ch, t_impact=0.0, peak="median")
    with pytest.raises(ParameterError):
        channel_features(ch, t_impact=0.0, pre_window=(0.0, -1.0))


def test_vented_pressure_peak_is_the_maximum():
    """A bag pressure 153 kPa at contact, up to 158.5 kPa at 15 ms, vented to 146 kPa at
    separation: its largest deviation is the drop, but its peak is the maximum."""
    t = -0.02 + 1e-4 * np.arange(800)
    p = np.interp(t, [-0.02, 0.0, 0.015, 0.04, 0.06], [153e3, 153e3, 158.5e3, 146e3, 146e3])
    ch = Channel("P1", "pressure", p, dt=1e-4, t0=-0.02)
    fs = channel_features(ch, t_impact=0.0, t_separation=0.04)
    assert fs.value("P1.peak") == pytest.approx(158.5e3, rel=1e-9)
    assert fs.value("P1.peak_time") == pytest.approx(0.015, abs=1e-9)
    assert channel_features(ch, t_impact=0.0, t_separation=0.04, peak="auto").value("P1.peak") < 153e3


def test_horizontal_impact_without_gravity():
    """A sphere moving along +x into a wall: negative half-sine, no gravity on x.

    Exact: delta v = 2 A T_c / pi, so A = (v_i + v_r) pi / (2 T_c) gives v_r."""
    v_i, v_r, tc, dt = 10.0, 6.0, 0.03, 1e-4
    amp = (v_i + v_r) * math.pi / (2 * tc)
    t = np.arange(-0.01, 0.05, dt)
    f = -amp * np.where((t >= 0) & (t <= tc), np.sin(math.pi * np.clip(t, 0, tc) / tc), 0.0)
    run = Run(
        "wall",
        [Channel("accel_sphere_x", "acceleration", f, dt=dt, t0=float(t[0]), meta={"direction": "x"})],
        scalars=[Scalar("impact_velocity", v_i, "velocity")],
    )
    fs = drop_features(run)
    assert fs.meta["vertical"] is False and fs.meta["detection"]["direction_of_travel"] == 1
    tol = dt**2 * amp * math.pi / (6 * tc)  # trapezoid error, no gravity term
    assert fs.value("rebound_velocity") == pytest.approx(v_r, abs=tol + 1e-9)
    assert fs.value("restitution") == pytest.approx(v_r / v_i, abs=(tol + 1e-9) / v_i)
    assert fs.value("peak_acceleration") == pytest.approx(-amp, rel=1e-3)
    # stroke by double integration: x(t) = v_i t - (A T_c / pi)(t - T_c/pi sin(pi t/T_c)), max where v = 0
    t_star = tc / math.pi * math.acos(1 - v_i * math.pi / (amp * tc))
    x_star = v_i * t_star - amp * tc / math.pi * (t_star - tc / math.pi * math.sin(math.pi * t_star / tc))
    assert fs.value("stroke") == pytest.approx(x_star, rel=1e-3)


def test_feature_set_api():
    f = Feature("restitution", None, 0.5, "dimensionless", time=0.04, meta={"method": "x"})
    g = Feature("peak", "P1", 1.1e4, "pressure")
    fs = FeatureSet([f, g], run_id="r")
    assert list(fs) == ["restitution", "P1.peak"] and g.key == "P1.peak"
    assert fs.as_dict() == {"restitution": 0.5, "P1.peak": 1.1e4}
    frame = fs.to_frame()
    assert list(frame.index) == ["restitution", "P1.peak"]
    assert frame.loc["P1.peak", "unit"] == "Pa" and frame.loc["restitution", "method"] == "x"
    with pytest.raises(ParameterError):
        FeatureSet([f, f])
    with pytest.raises(ParameterError):
        Feature("x", None, 1.0, "furlongs")
    with pytest.raises(KeyError, match="restitution"):
        fs["nope"]


def test_bad_inputs():
    drop = AnalyticDrop()
    run = drop.run()
    p = run["P1"].values.copy()
    p[400] = np.nan
    with pytest.raises(ReductionError, match=r"'P1'.*not finite"):
        drop_features(run.with_channel(run["P1"].with_values(p)))
    a = run["accel_plate_z"].values.copy()
    a[10] = np.inf
    with pytest.raises(ReductionError, match="not finite"):
        drop_features(run.with_channel(run["accel_plate_z"].with_values(a)))
    with pytest.raises(ReductionError, match="no acceleration channel"):
        drop_features(run.select(["P1", "F1"]))
    with pytest.raises(ReductionError, match="not after contact"):
        drop_features(run, t_impact=0.03, t_separation=0.01)
    with pytest.raises(ParameterError):
        drop_features(run, stroke="laser")
    with pytest.raises(ReductionError, match="no channel 'P9'"):
        drop_features(run, channels=["P9"])
