"""Resampling onto uniform and common time bases."""

import numpy as np
import pytest

from correlate.data import Channel, Run
from correlate.errors import ParameterError, ReductionError
from correlate.reduce import align_channels, cfc_filter, common_time_base, resample, resample_run, uniform_interval


def sine_channel(fs, f0, duration=0.2, t0=-0.05, name="P1"):
    t = t0 + np.arange(int(round(duration * fs)) + 1) / fs
    return Channel(name, "pressure", 1e5 + 1e3 * np.sin(2 * np.pi * f0 * t), dt=1 / fs, t0=t0)


def test_linear_of_a_line_is_exact_on_explicit_time():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 0.1, 400))
    ch = Channel("F1", "force", 3.0 + 20.0 * t, time_explicit=t)
    out = resample(ch, 1e-4)
    assert out.is_uniform and out.dt == 1e-4
    np.testing.assert_allclose(out.values, 3.0 + 20.0 * out.time, rtol=1e-12)
    assert out.meta["history"][-1]["params"]["method"] == "linear"


@pytest.mark.parametrize("method", ["auto", "polyphase"])
def test_downsampling_keeps_a_slow_tone_to_the_ends(method):
    """20 kHz -> 5 kHz of a 50 Hz tone: the content is kept, the ends have no dip."""
    ch = sine_channel(20_000, 50.0)
    out = resample(ch, 2e-4, method=method)
    assert out.meta["history"][-1]["params"]["method"].startswith("polyphase")
    expect = 1e5 + 1e3 * np.sin(2 * np.pi * 50.0 * out.time)
    np.testing.assert_allclose(out.values, expect, atol=2.0)  # 0.2 % of the amplitude


@pytest.mark.parametrize("new_dt", [2e-4, 3.3e-4, 2.0003e-4])
def test_downsampling_removes_what_would_alias(new_dt):
    """A 3.5 kHz tone cannot be held at 5 kHz or 3 kHz (Nyquist 2.5 / 1.5 kHz): it must not fold back."""
    fs = 20_000
    t = np.arange(4001) / fs
    ch = Channel("a", "acceleration", np.sin(2 * np.pi * 3500 * t), dt=1 / fs)
    out = resample(ch, new_dt)
    mid = out.values[out.n // 4 : 3 * out.n // 4]
    assert np.std(mid) < 0.05  # more than 23 dB down (the tone's rms is 0.707)
    naive = np.interp(out.time, ch.time, ch.values)
    assert np.std(naive[out.n // 4 : 3 * out.n // 4]) > 0.3  # plain interpolation aliases


def test_common_time_base_is_the_overlap_anchored_at_zero():
    a = sine_channel(10_000, 20, duration=0.1, t0=-0.0203)
    b = sine_channel(2_000, 20, duration=0.1, t0=-0.01)
    tb = common_time_base([a, b])
    assert tb.dt == pytest.approx(5e-4)  # the coarsest
    assert tb.t0 == pytest.approx(-0.01) and tb.t_end <= min(a.t_end, b.t_end)
    assert np.allclose(np.round(tb.time / tb.dt), tb.time / tb.dt)  # multiples of dt
    tb2 = common_time_base([a, b], dt=1e-4, window=(0.0, 0.05))
    assert tb2.t0 == 0.0 and tb2.n == 501
    chans = align_channels([a, b], dt=1e-4, window=(0.0, 0.05))
    assert all(c.n == 501 and c.t0 == 0.0 for c in chans)


def test_resample_run_records_step():
    run = Run("r", [sine_channel(10_000, 20), sine_channel(20_000, 20, name="P2")])
    out = resample_run(run, 1e-4)
    assert out["P1"].dt == out["P2"].dt == 1e-4 and out["P1"].n == out["P2"].n
    assert out.meta["pipeline"][-1]["step"] == "resample"


def test_non_uniform_then_filter():
    """The filter refuses a non-uniform base; resampled, the same data filter fine."""
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.5e-4, 1.5e-4, 2000))
    ch = Channel("accel_plate_z", "acceleration", np.sin(2 * np.pi * 5 * t), time_explicit=t)
    assert uniform_interval(ch) is None
    with pytest.raises(ReductionError, match="resample"):
        cfc_filter(ch, 180)
    assert cfc_filter(resample(ch, 1e-4), 180).meta["cfc"] == 180


def test_no_extrapolation():
    ch = sine_channel(10_000, 20, duration=0.1, t0=0.0)
    from correlate.reduce.resample import TimeBase

    with pytest.raises(ReductionError, match="extrapolation"):
        resample(ch, time_base=TimeBase(-0.01, 1e-4, 100))


def test_disjoint_spans():
    a = sine_channel(10_000, 20, duration=0.1, t0=0.0)
    b = sine_channel(10_000, 20, duration=0.1, t0=0.5)
    with pytest.raises(ReductionError, match="share no time span"):
        common_time_base([a, b])


def test_bad_arguments():
    ch = sine_channel(10_000, 20)
    with pytest.raises(ParameterError):
        resample(ch)
    with pytest.raises(ParameterError):
        resample(ch, -1.0)
    with pytest.raises(ParameterError):
        resample(ch, 1e-4, method="cubic")
    with pytest.raises(ReductionError, match="small fraction"):
        resample(ch, 1.234567e-4, method="polyphase")
    x = ch.values.copy()
    x[3] = np.nan
    with pytest.raises(ReductionError, match="not finite"):
        resample(ch.with_values(x), 2e-4)
