"""CFC filters against SAE J211-1 / ISO 6487 and against scipy's own design."""

import math
import warnings

import numpy as np
import pytest
from scipy import signal
from scipy.optimize import brentq

from correlate.data import Channel, Run
from correlate.errors import CorrelateWarning, ParameterError, ReductionError
from correlate.reduce import cfc_filter, cfc_response, cfc_sos, filter_run
from correlate.reduce.filters import STANDARD_FACTORS

# SAE J211-1 (Mar 1995) figure 1 / table 1, the same in ISO 6487:2015 figure 1:
# channel class -> (F_H [Hz], F_N [Hz], stop-band floor N [dB]); F_L = 0.1 Hz.
# Corridor: upper limit +0.5 dB from F_L to F_N, then falling at -9 dB/octave
# down to N and flat at N beyond; lower limit -0.5 dB at F_L rising/falling
# (log-linearly) to -1 dB at F_H and -4 dB at F_N, then -24 dB/octave down to
# N, where it drops vertically (slope "f = infinity").  The F_H, F_N and N
# values agree with metrics.md (table of section 1: -3 dB at 100/300/1000/
# 1650 Hz, floors -30/-30/-40/-40 dB).  Note: the `search` tool found no
# stored copy of the standard's figure; the corner values are the standard's
# as widely reproduced, and the corridor shape above is how this test reads
# the figure's segments a..g.
CORRIDOR = {
    60: (60.0, 100.0, -30.0),
    180: (180.0, 300.0, -30.0),
    600: (600.0, 1000.0, -40.0),
    1000: (1000.0, 1650.0, -40.0),
}
F_L = 0.1


def corridor(f, cfc):
    """Lower and upper limits [dB] of the J211-1 corridor at frequencies f [Hz]."""
    fh, fn, floor = CORRIDOR[cfc]
    lf = np.log2(f)
    upper = np.where(f <= fn, 0.5, np.maximum(0.5 - 9.0 * (lf - np.log2(fn)), floor))
    lower = np.full(f.shape, -np.inf)
    m = f <= fh
    lower[m] = np.interp(lf[m], [np.log2(F_L), np.log2(fh)], [-0.5, -1.0])
    m = (f > fh) & (f <= fn)
    lower[m] = np.interp(lf[m], [np.log2(fh), np.log2(fn)], [-1.0, -4.0])
    m = f > fn
    tail = -4.0 - 24.0 * (lf[m] - np.log2(fn))
    tail[tail < floor] = -np.inf
    lower[m] = tail
    return lower, upper


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
def test_coefficients_are_the_bilinear_butterworth(cfc):
    """The J211 formulas are the bilinear-transform Butterworth at k CFC (scipy's independent design)."""
    fs = 20.0 * cfc
    for std, k in STANDARD_FACTORS.items():
        ours = cfc_sos(cfc, 1.0 / fs, standard=std)
        ref = signal.butter(2, k * cfc, fs=fs, output="sos")
        np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
@pytest.mark.parametrize("rate_factor", [20, 100])
def test_response_inside_j211_corridor(cfc, rate_factor):
    """SAE J211-1 corridor (see CORRIDOR) from F_L = 0.1 Hz to just below Nyquist.

    From 20 x CFC on, the whole forward-backward response lies inside; at the
    10 x CFC minimum the bilinear warping makes it fall faster than the
    -24 dB/octave lower line near Nyquist (checked separately below)."""
    dt = 1.0 / (rate_factor * cfc)
    f = np.geomspace(F_L, 0.4999 / dt, 3000)
    r = cfc_response(cfc, f, dt)
    lower, upper = corridor(f, cfc)
    assert np.all(r <= upper + 1e-9), f[r > upper + 1e-9][:5]
    assert np.all(r >= lower - 1e-9), f[r < lower - 1e-9][:5]


@pytest.mark.parametrize("cfc", [60, 180, 600, 1000])
@pytest.mark.parametrize("rate_factor", [10, 20, 100])
@pytest.mark.parametrize("standard", ["SAE", "ISO"])
def test_class_points(cfc, rate_factor, standard):
    """At the class points: F_H within +0.5/-1 dB, F_N within +0.5/-4 dB, flat pass band,
    -3 dB near 5/3 CFC (metrics.md table), floor beyond where the upper limit meets it."""
    dt = 1.0 / (rate_factor * cfc)
    fh, fn, floor = CORRIDOR[cfc]
    r_fl, r_fh, r_fn = cfc_response(cfc, [F_L, fh, fn], dt, standard=standard)
    assert -0.5 <= r_fl <= 0.5
    assert -1.0 <= r_fh <= 0.5
    assert -4.0 <= r_fn <= 0.5
    f3 = brentq(lambda f: cfc_response(cfc, [f], dt, standard=standard)[0] + 3.0, fh, 0.4999 / dt)
    # closed form of the bilinear Butterworth: |H|^2 = 1 / (1 + (tan(pi f T) / tan(pi fd T))^4),
    # and -3 dB forward-backward means |H|^2 = 10^-0.15
    k = STANDARD_FACTORS[standard]
    exact = math.atan((10**0.15 - 1) ** 0.25 * math.tan(math.pi * k * cfc * dt)) / (math.pi * dt)
    assert f3 == pytest.approx(exact, rel=1e-6)
    # table: 100/300/1000/1650 Hz, "about 5/3 CFC"; at the 10 x CFC minimum the
    # frequency warping moves it up by 5-6.5 %
    minus3 = {60: 100.0, 180: 300.0, 600: 1000.0, 1000: 1650.0}[cfc]
    assert abs(f3 / minus3 - 1.0) < (0.07 if rate_factor == 10 else 0.03)
    f_floor = fn * 2.0 ** ((0.5 - floor) / 9.0)  # where the -9 dB/octave upper line reaches N
    f = np.geomspace(f_floor, 0.4999 / dt, 200) if f_floor < 0.4999 / dt else np.array([])
    if f.size:
        assert np.all(cfc_response(cfc, f, dt, standard=standard) <= floor)


def test_sae_and_iso_differ_little():
    """metrics.md: the SAE and ISO factors differ by 0.3 % in cutoff, < 0.04 dB in response."""
    assert abs(STANDARD_FACTORS["ISO"] / STANDARD_FACTORS["SAE"] - 1.0) < 0.003
    dt = 1e-5
    f = np.geomspace(F_L, 5.0 / 3.0 * 600, 400)
    diff = cfc_response(600, f, dt, standard="SAE") - cfc_response(600, f, dt, standard="ISO")
    assert np.max(np.abs(diff)) < 0.04


def test_response_matches_filtering_a_tone():
    """cfc_response is the gain the filter actually applies (steady tone, middle of the record)."""
    fs, cfc, f0 = 10_000.0, 180, 300.0
    t = np.arange(20_000) / fs
    x = np.sin(2 * np.pi * f0 * t)
    y = cfc_filter(x, cfc, dt=1 / fs)
    mid = slice(5000, 15000)
    gain_db = 20 * np.log10(np.std(y[mid]) / np.std(x[mid]))
    assert gain_db == pytest.approx(cfc_response(cfc, [f0], 1 / fs)[0], abs=0.01)


# --- end effects ---------------------------------------------------------------
def ramp_residual(cfc, slope, t_pad, standard="SAE"):
    """Bound on what is left at the ends of a filtered ramp.

    Each pass starts in the steady state of a constant; on a ramp that is off
    by slope x (DC group delay 2 zeta / wc) and the error decays as
    exp(-zeta wc t) over the padding; two passes, zeta = 1/sqrt(2),
    wc = 2 pi k CFC."""
    wc = 2 * np.pi * STANDARD_FACTORS[standard] * cfc
    zeta = 1 / np.sqrt(2)
    return 2 * abs(slope) * (2 * zeta / wc) * np.exp(-zeta * wc * t_pad) + 1e-10


def test_constant_and_ramp_pass_unchanged_to_the_ends():
    """Point-reflection padding continues a straight line: no start-up transient at the ends."""
    fs = 10_000.0
    t = np.arange(3000) / fs
    for slope, x in ((0.0, np.full(t.size, 9.81)), (250.0, 3.0 + 250.0 * t)):
        for cfc in (60, 180, 600, 1000):
            y = cfc_filter(x, cfc, dt=1 / fs)
            np.testing.assert_allclose(y, x, rtol=0, atol=ramp_residual(cfc, slope, 0.010))


def test_zero_initial_state_would_leave_a_transient():
    """The check above can fail: a zero-state forward-backward pass distorts the ends of a constant."""
    fs, x = 10_000.0, np.full(3000, 9.81)
    sos = cfc_sos(180, 1 / fs)
    naive = signal.sosfilt(sos, signal.sosfilt(sos, x)[::-1])[::-1]
    assert abs(naive[0] - x[0]) > 0.1 * x[0] and abs(naive[-1] - x[-1]) > 0.1 * x[-1]
    y = cfc_filter(x, 180, dt=1 / fs)
    assert abs(y[0] - x[0]) < 1e-9 and abs(y[-1] - x[-1]) < 1e-9
    # and without the end extension a ramp's ends move by far more than the bound
    ramp = 3.0 + 250.0 * np.arange(3000) / fs
    bare = cfc_filter(ramp, 60, dt=1 / fs, padding="none")
    assert abs(bare[0] - ramp[0]) > 10 * ramp_residual(60, 250.0, 0.010)


def test_slow_sine_ends_within_tolerance():
    """A 5 Hz sine (pass band of CFC 60) keeps its end values within 0.5 % of its amplitude."""
    fs = 10_000.0
    t = np.arange(4000) / fs
    x = 2.0 + np.sin(2 * np.pi * 5.0 * t + 0.7)
    y = cfc_filter(x, 60, dt=1 / fs)
    assert abs(y[0] - x[0]) < 0.005 and abs(y[-1] - x[-1]) < 0.005
    assert np.max(np.abs(y - x)) < 0.005


def test_iso_padding_length():
    """max(0.01 s, 100 samples), recorded with the step."""
    for fs, want in ((1_000.0, 100), (10_000.0, 100), (50_000.0, 500)):
        ch = Channel("a", "acceleration", np.zeros(2000), dt=1 / fs)
        out = cfc_filter(ch, 60)
        assert out.meta["history"][-1]["params"]["pad_samples"] == want


def test_short_record_pads_less_and_warns():
    ch = Channel("a", "acceleration", np.linspace(0, 1, 50), dt=1e-4)
    with pytest.warns(CorrelateWarning, match="too few"):
        out = cfc_filter(ch, 180)
    assert out.meta["history"][-1]["params"]["pad_samples"] == 49
    np.testing.assert_allclose(out.values, ch.values, atol=ramp_residual(180, 1 / (49 * 1e-4), 49 * 1e-4))


def test_zero_phase_keeps_the_peak_time():
    fs = 10_000.0
    t = np.arange(2001) / fs
    x = np.exp(-0.5 * ((t - 0.1) / 0.004) ** 2)
    y = cfc_filter(x, 60, dt=1 / fs)
    assert int(np.argmax(y)) == int(np.argmax(x)) == 1000


# --- channels, runs, blocks -----------------------------------------------------------
def test_channel_meta_and_history():
    ch = Channel("P1", "pressure", np.ones(500) * 1e5, dt=1e-4, meta={"source_file": "x.csv"})
    out = cfc_filter(ch, 600, standard="ISO")
    assert out.meta["cfc"] == 600
    step = out.meta["history"][-1]
    assert step["step"] == "cfc_filter" and step["params"]["standard"] == "ISO"
    assert "cfc" not in ch.meta and "history" not in ch.meta  # the input is unchanged
    assert out.dt == ch.dt and out.t0 == ch.t0


def test_block_equals_rows():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((4, 3000))
    y = cfc_filter(x, 180, dt=1e-4)
    for i in range(4):
        np.testing.assert_allclose(y[i], cfc_filter(x[i], 180, dt=1e-4), rtol=0, atol=1e-13)
    np.testing.assert_allclose(
        y[1], signal.sosfiltfilt(cfc_sos(180, 1e-4), x[1], padtype="odd", padlen=100), atol=1e-13
    )


@pytest.mark.parametrize("cfc, rate", [(60, 10_000.0), (180, 10_000.0), (600, 20_000.0), (1000, 40_000.0)])
@pytest.mark.parametrize("npad", [0, 1, 5, 100, 399])
def test_filtering_is_scipys_sosfiltfilt_bit_for_bit(cfc, rate, npad):
    # the filter keeps each section's initial conditions (scipy solves for them per call): the
    # outputs must stay scipy's own, every bit, for 1-D records and rows of a block
    from correlate.reduce.filters import _filter_block

    rng = np.random.default_rng(cfc + npad)
    x = np.cumsum(rng.standard_normal(400)) + 50.0 * np.sin(np.linspace(0.0, 9.0, 400))
    sos = cfc_sos(cfc, 1.0 / rate)
    want = signal.sosfiltfilt(sos, x, padtype="odd" if npad else None, padlen=npad)
    for _ in range(2):  # the second call takes the kept initial conditions
        got = _filter_block(x, sos, npad)
        assert np.array_equal(got, want)
    block = np.vstack([x, -2.0 * x, x[::-1].copy()])
    rows = [signal.sosfiltfilt(sos, r, padtype="odd" if npad else None, padlen=npad) for r in block]
    assert np.array_equal(_filter_block(block, sos, npad), np.vstack(rows))


def test_filter_run_by_quantity():
    t_n = 1000
    run = Run(
        "r",
        [
            Channel("accel_plate_z", "acceleration", np.zeros(t_n), dt=1e-4),
            Channel("P1", "pressure", np.ones(t_n), dt=1e-4),
            Channel("disp_plate_z", "displacement", np.zeros(t_n), dt=1e-4),
        ],
    )
    out = filter_run(run, {"acceleration": 180, "pressure": 600}, channels={"P1": 1000})
    assert out["accel_plate_z"].meta["cfc"] == 180
    assert out["P1"].meta["cfc"] == 1000
    assert "cfc" not in out["disp_plate_z"].meta
    assert out.meta["pipeline"][-1]["step"] == "cfc_filter"
    assert out.meta["pipeline"][-1]["params"]["applied"] == {"accel_plate_z": 180, "P1": 1000}


def test_explicit_but_uniform_time_is_accepted():
    t = np.arange(1000) * 1e-4
    ch = Channel("a", "acceleration", np.ones(1000), time_explicit=t)
    assert cfc_filter(ch, 180).meta["cfc"] == 180


# --- bad input ----------------------------------------------------------------------------
def test_non_uniform_time_is_refused():
    t = np.cumsum(np.r_[0.0, np.full(499, 1e-4), np.full(500, 2e-4)])
    ch = Channel("accel_plate_z", "acceleration", np.zeros(t.size), time_explicit=t, meta={"source_file": "drop01.csv"})
    with pytest.raises(ReductionError, match="non-uniform") as err:
        cfc_filter(ch, 180)
    assert "resample" in str(err.value) and "drop01.csv" in str(err.value)


def test_rate_below_minimum_warns():
    """8 x CFC: below the 10 x CFC minimum, yet the design frequency 2.0775 CFC < fs/2."""
    ch = Channel(
        "accel_plate_z", "acceleration", np.zeros(1000), dt=1 / (8 * 180.0), meta={"source_file": "drop01.csv"}
    )
    with pytest.warns(CorrelateWarning, match=r"accel_plate_z.*1440 Hz.*1800 Hz"):
        cfc_filter(ch, 180)


def test_rate_at_minimum_is_silent():
    ch = Channel("a", "acceleration", np.zeros(1000), dt=1 / 1800.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cfc_filter(ch, 180)


def test_rate_too_low_is_refused():
    """4 x CFC: the design frequency 2.0775 CFC passes Nyquist (2 CFC)."""
    ch = Channel("accel_plate_z", "acceleration", np.zeros(1000), dt=1 / 720.0, meta={"source_file": "drop01.csv"})
    with pytest.raises(ReductionError) as err:
        cfc_filter(ch, 180)
    msg = str(err.value)
    assert "accel_plate_z" in msg and "drop01.csv" in msg and "720 Hz" in msg and "1800 Hz" in msg


def test_nan_is_refused():
    x = np.zeros(1000)
    x[321] = np.nan
    ch = Channel("P2", "pressure", x, dt=1e-4, meta={"source_file": "bag.tdms"})
    with pytest.raises(ReductionError, match=r"P2.*sample 321") as err:
        cfc_filter(ch, 600)
    assert "bag.tdms" in str(err.value)
    block = np.zeros((3, 500))
    block[2, 7] = np.inf
    with pytest.raises(ReductionError, match="row 2, sample 7"):
        cfc_filter(block, 600, dt=1e-4)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"cfc": -60, "dt": 1e-4}, "positive"),
        ({"cfc": "abc", "dt": 1e-4}, "positive"),
        ({"cfc": 60}, "dt"),
        ({"cfc": 60, "dt": 0.0}, "positive"),
        ({"cfc": 60, "dt": 1e-4, "standard": "DIN"}, "standard"),
        ({"cfc": 60, "dt": 1e-4, "padding": "mirror"}, "padding"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        cfc_filter(np.zeros(100), **kwargs)


def test_too_few_samples():
    with pytest.raises(ReductionError, match="too few"):
        cfc_filter(np.zeros(2), 60, dt=1e-4)


def test_response_frequencies_checked():
    with pytest.raises(ParameterError, match="Nyquist"):
        cfc_response(60, [6000.0], 1e-4)
    assert cfc_response(60, [5000.0], 1e-4)[0] < -300.0  # the bilinear zeros sit at Nyquist
