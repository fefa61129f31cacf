"""Bias removal and time-zero shifting."""

import numpy as np
import pytest

from correlate.data import Channel, Run
from correlate.errors import ParameterError, ReductionError
from correlate.reduce import bias, remove_bias, set_time_zero, shift_time, zero_run
from correlate.synthetic import AnalyticDrop


def test_bias_of_analytic_drop_is_removed():
    """The accelerometer offset of AnalyticDrop is the mean of its free fall (specific force 0)."""
    drop = AnalyticDrop(bias_accel=4.2)
    ch = drop.run()["accel_plate_z"]
    out = remove_bias(ch)
    assert out.meta["history"][-1]["params"]["offset"] == pytest.approx(4.2, abs=1e-12)
    np.testing.assert_allclose(out.values, ch.values - 4.2, atol=1e-12)
    # 10 ms at 10 kHz before time zero, 0 excluded
    assert out.meta["history"][-1]["params"]["samples"] == 100


def test_noisy_bias_within_standard_error():
    drop = AnalyticDrop(bias_accel=-3.0, noise_accel=2.0, seed=7)
    ch = drop.run()["accel_plate_z"]
    n = 100
    assert bias(ch) == pytest.approx(-3.0, abs=4 * 2.0 / np.sqrt(n))


def test_first_window():
    ch = Channel("a", "acceleration", np.r_[np.full(50, 2.0), np.full(50, 7.0)], dt=1e-4, t0=-0.02)
    assert bias(ch, first=0.005) == pytest.approx(2.0)
    assert remove_bias(ch, first=0.005).values[0] == pytest.approx(0.0)


def test_empty_window_is_refused():
    """A simulation that starts at contact has no pre-trigger samples."""
    ch = AnalyticDrop(pre_trigger=0.0).run()["accel_plate_z"]
    with pytest.raises(ReductionError, match=r"accel_plate_z.*holds no samples.*0\.\.0\.07") as err:
        remove_bias(ch)
    assert "pre-trigger" in str(err.value)


def test_non_finite_in_window_is_refused():
    x = np.zeros(300)
    x[150] = np.nan  # t = -5 ms
    ch = Channel("a", "acceleration", x, dt=1e-4, t0=-0.02)
    with pytest.raises(ReductionError, match="non-finite"):
        remove_bias(ch)


@pytest.mark.parametrize("window", [(0.0, -0.01), "abc", (None,)])
def test_bad_window(window):
    ch = Channel("a", "acceleration", np.zeros(300), dt=1e-4, t0=-0.02)
    with pytest.raises(ParameterError):
        remove_bias(ch, window)


def test_zero_run_only_accelerations_and_skip():
    run = AnalyticDrop(bias_accel=1.5).run()
    out = zero_run(run)
    assert out["accel_plate_z"].values[0] == pytest.approx(0.0, abs=1e-12)
    # absolute pressure and tendon preload are physical: left alone
    np.testing.assert_array_equal(out["P1"].values, run["P1"].values)
    np.testing.assert_array_equal(out["F1"].values, run["F1"].values)
    step = out.meta["pipeline"][-1]
    assert step["step"] == "remove_bias" and step["params"]["offsets"] == {"accel_plate_z": pytest.approx(1.5)}
    sim = AnalyticDrop(pre_trigger=0.0).run()
    with pytest.raises(ReductionError):
        zero_run(sim)
    skipped = zero_run(sim, missing="skip")
    assert skipped.meta["pipeline"][-1]["params"]["skipped_no_samples"] == ["accel_plate_z"]


def test_set_time_zero_shifts_all_channels():
    t = np.cumsum(np.r_[0.0, np.full(99, 1e-4)]) + 0.5
    run = Run(
        "r",
        [
            Channel("a", "acceleration", np.zeros(100), dt=1e-4, t0=0.5),
            Channel("b", "force", np.zeros(100), time_explicit=t),
        ],
    )
    out = set_time_zero(run, 0.501, how={"method": "given"})
    assert out["a"].time[10] == pytest.approx(0.0)
    assert out["b"].time[10] == pytest.approx(0.0)
    assert out.meta["pipeline"][-1] == {"step": "set_time_zero", "params": {"t0": 0.501, "how": {"method": "given"}}}
    assert out["a"].meta["history"][-1]["step"] == "set_time_zero"
    again = set_time_zero(out, 0.001)
    assert again.meta["time_zero_shift"] == pytest.approx(0.502)
    assert run["a"].t0 == 0.5  # the input run is unchanged


def test_shift_time_rejects_nan():
    with pytest.raises(ParameterError):
        shift_time(Channel("a", "acceleration", np.zeros(3), dt=1.0), float("nan"))
