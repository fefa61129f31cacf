"""Contact and separation detection."""

import math

import numpy as np
import pytest

from correlate.data import Channel
from correlate.errors import ParameterError, ReductionError
from correlate.reduce import cfc_filter, find_pulse, find_time_zero, noise_sigma
from correlate.synthetic import AnalyticDrop


def onset_bound(tc, fraction=0.05):
    """How early the tangent onset of a half sine A sin(pi t / tc) may land [s] (> 0).

    The onset is the zero of a straight line fitted to the rising edge up to
    4 x fraction of the peak.  The sine is concave there, so such a line lies
    between its chords and its tangent at the top of the edge, and its zero
    between 0 and the zero of that tangent: tc / pi (asin L - L / sqrt(1 - L^2)),
    L = 4 x fraction (35 us for tc = 40 ms)."""
    level = 4 * fraction
    return -tc / math.pi * (math.asin(level) - level / math.sqrt(1 - level**2))


def test_noise_free_pulse():
    drop = AnalyticDrop()
    p = find_pulse(drop.run()["accel_plate_z"])
    bound = onset_bound(drop.contact_duration)
    assert -bound <= p.start <= 0.0
    assert 0.0 <= p.end - drop.contact_duration <= bound
    assert p.peak_time == pytest.approx(drop.contact_duration / 2)
    assert p.peak == pytest.approx(drop.peak_acceleration)
    assert p.sign == 1 and p.baseline == 0.0


def test_noisy_biased_filtered_pulse():
    """Noise 5 m/s^2, bias 3 m/s^2, CFC 180: contact within one sample of the truth.

    Noise on the fitted edge moves the onset by about sigma / slope, the
    slope of the half sine being pi A / T_c (63,600 m/s^3 here)."""
    drop = AnalyticDrop(noise_accel=5.0, bias_accel=3.0, seed=11)
    ch = cfc_filter(drop.run()["accel_plate_z"], 180)
    p = find_pulse(ch)
    dt = 1 / drop.sample_rate
    assert abs(p.start) < dt
    assert abs(p.end - drop.contact_duration) < 2 * dt
    assert p.baseline == pytest.approx(3.0, abs=1.0)
    assert "median" in p.meta["baseline"]


def test_pulse_sign_and_force_with_preload():
    """A tendon force rising from its preload; and the same pulse upside down."""
    drop = AnalyticDrop()
    f1 = drop.run()["F1"]
    p = find_pulse(f1)
    assert p.baseline == pytest.approx(drop.f0)
    assert abs(p.start) < 1e-4 and p.peak == pytest.approx(drop.f_peak)
    neg = f1.with_values(-f1.values)
    q = find_pulse(neg)
    assert q.sign == -1 and q.start == pytest.approx(p.start) and q.end == pytest.approx(p.end)


def test_spike_before_contact_is_not_contact():
    """A single noise spike of 20 % of peak 5 ms before contact does not last 1 ms."""
    drop = AnalyticDrop()
    ch = drop.run()["accel_plate_z"]
    x = ch.values.copy()
    i = int(np.searchsorted(ch.time, -0.005))
    x[i] = 0.2 * drop.peak_acceleration
    p = find_pulse(ch.with_values(x))
    assert abs(p.start) < 1e-4
    # with no sustain requirement the spike is taken: the rule matters
    q = find_pulse(ch.with_values(x), sustain=0.0)
    assert q.start < -0.004


def test_record_starting_at_contact():
    drop = AnalyticDrop(pre_trigger=0.0)
    p = find_pulse(drop.run()["accel_plate_z"])
    assert p.start == 0.0 and not p.meta.get("starts_in_pulse")
    assert p.meta["baseline"] == "first sample"


def test_record_starting_inside_the_pulse_is_flagged():
    drop = AnalyticDrop()
    ch = drop.run()["accel_plate_z"].window(0.01, None)
    p = find_pulse(ch)
    assert p.meta["starts_in_pulse"] and p.start == pytest.approx(0.01)


def test_band_onset():
    drop = AnalyticDrop()
    p = find_pulse(drop.run()["accel_plate_z"], onset="band")
    # the 0.2 % band is crossed at asin(0.002) T_c / pi after contact
    assert p.start == pytest.approx(math.asin(0.002) * drop.contact_duration / math.pi, abs=2e-6)


def test_noise_sigma_of_white_noise():
    x = np.random.default_rng(5).normal(0.0, 2.0, 20_000)
    assert noise_sigma(x) == pytest.approx(2.0, rel=0.05)


def test_no_pulse_in_noise():
    x = np.random.default_rng(5).normal(0.0, 2.0, 2000)
    with pytest.raises(ReductionError, match="no pulse"):
        find_pulse(Channel("accel_plate_z", "acceleration", x, dt=1e-4))


def test_nan_refused():
    x = np.zeros(100)
    x[4] = np.nan
    with pytest.raises(ReductionError, match="not finite"):
        find_pulse(Channel("a", "acceleration", x, dt=1e-4))


def test_find_time_zero_methods():
    drop = AnalyticDrop()
    run = drop.run()
    tz = find_time_zero(run)
    assert tz.method == "threshold" and tz.channel == "accel_plate_z" and abs(tz.time) < 1e-4
    assert tz.meta["separation"] == pytest.approx(drop.contact_duration, abs=1e-4)
    assert find_time_zero(run, method="given", time=0.003).time == 0.003
    run.meta["trigger_time"] = -0.002
    assert find_time_zero(run, method="meta").as_dict()["time"] == -0.002
    # a trigger voltage stepping from 0 to 5 V at t = 3.05 ms
    t = run["accel_plate_z"].time
    trig = Channel("trigger", "voltage", np.where(t >= 0.00305, 5.0, 0.0), dt=1e-4, t0=float(t[0]))
    tz = find_time_zero(run.with_channel(trig), method="trigger_channel", channel="trigger")
    assert tz.time == pytest.approx(0.00305, abs=1e-4)


def test_find_time_zero_errors():
    run = AnalyticDrop().run()
    with pytest.raises(ParameterError):
        find_time_zero(run, method="given")
    with pytest.raises(ReductionError, match="trigger_time"):
        find_time_zero(run, method="meta")
    with pytest.raises(ParameterError):
        find_time_zero(run, method="psychic")
    with pytest.raises(ReductionError, match="no acceleration channel"):
        find_time_zero(run.select(["P1"]))
    with pytest.raises(ParameterError):
        find_pulse(run["accel_plate_z"], fraction=1.5)
