"""score_channels / score_pair: the common time base, every metric, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from correlate.data import Channel
from correlate.errors import ComparisonError, CorrelateError, ParameterError
from correlate.metrics import GROUPS, metric_keys, score_channels, score_pair
from correlate.metrics.iso18571 import iso18571
from correlate.synthetic import AnalyticDrop

from .conftest import MODEL_PARAMS, TEST_PARAMS


@pytest.fixture
def pair():
    a = AnalyticDrop(**TEST_PARAMS).run()["accel_plate_z"]
    b = AnalyticDrop(**MODEL_PARAMS).run()["accel_plate_z"]
    return a, b


def test_every_metric_is_there_and_finite(pair):
    s = score_channels(*pair)
    assert list(s.values) == list(metric_keys())
    assert all(math.isfinite(v) for v in s.values.values())
    assert s.iso_grade in ("excellent", "good", "fair", "poor")
    d = s.to_dict()
    assert d["scores"]["iso_rating"] == s["iso_rating"]


def test_identity_perfect_scores():
    ch = AnalyticDrop(**TEST_PARAMS, noise_pressure=30.0, seed=3).run()["P1"]
    s = score_channels(ch, ch)
    for k in ("iso_rating", "cora_rating", "iso_corridor", "cora_corridor"):
        assert s[k] == 1.0
    for k in (
        "sg_comprehensive",
        "geers_comprehensive",
        "russell_comprehensive",
        "nrmse",
        "bias",
        "peak_time_shift",
        "peak_error",
        "iso_shift",
        "cora_shift",
    ):
        assert s[k] == pytest.approx(0.0, abs=1e-7)


def test_metric_selection(pair):
    s = score_channels(*pair, metrics=["iso", "peak"])
    assert list(s.values) == list(GROUPS["iso"] + GROUPS["peak"])
    assert list(score_channels(*pair, metrics="sprague_geers,nrmse").values) == list(
        GROUPS["sprague_geers"] + GROUPS["nrmse"]
    )
    with pytest.raises(ParameterError, match="unknown metric group 'iso2'"):
        score_channels(*pair, metrics=["iso2"])


def test_shift_in_seconds_and_sign():
    """The model late by 2.5 ms: iso_shift = +2.5 ms, peak_time_shift = +2.5 ms."""
    t = np.arange(2000) * 1e-4
    a = np.exp(-(((t - 0.08) / 0.01) ** 2))
    b = np.exp(-(((t - 0.0825) / 0.01) ** 2))
    s = score_pair(t, a, b)
    assert s["iso_shift"] == pytest.approx(2.5e-3)
    assert s["cora_shift"] == pytest.approx(2.5e-3)
    assert s["peak_time_shift"] == pytest.approx(2.5e-3)


def test_window(pair):
    a, b = pair
    s = score_channels(a, b, window=(0.0, 0.04))
    assert s.window == pytest.approx((0.0, 0.04))
    assert s.n == 401
    al = a.window(0.0, 0.04).values
    bl = b.window(0.0, 0.04).values
    assert s["iso_rating"] == pytest.approx(iso18571(al, bl, 1e-4).rating)
    s2 = score_channels(a, b, window=(None, 0.04))
    assert s2.window[0] == pytest.approx(max(a.t0, b.t0))


# --- different lengths and time bases -----------------------------------------------------
def test_different_lengths_use_the_overlap(pair):
    """The model record is longer (longer contact): the scores run over the overlap
    and equal those of the test's samples against the model's on those times."""
    a, b = pair
    assert b.n > a.n
    s = score_channels(a, b)
    assert s.n == a.n and s.resampled == (False, False)
    assert s["iso_rating"] == pytest.approx(iso18571(a.values, b.values[: a.n], a.dt).rating)


def test_different_time_bases_are_interpolated(pair):
    """A model sampled at 20 kHz and starting at another time is interpolated onto the
    test's 10 kHz samples; a smooth pulse gives nearly the same scores as sampling
    it on the test's base directly."""
    a, _ = pair
    fine = AnalyticDrop(**MODEL_PARAMS, sample_rate=20_000.0, pre_trigger=0.015).run()["accel_plate_z"]
    coarse = AnalyticDrop(**MODEL_PARAMS, pre_trigger=0.015).run()["accel_plate_z"]
    s_fine = score_channels(a, fine)
    s_coarse = score_channels(a, coarse)
    assert s_fine.resampled == (False, True) and s_fine.notes
    assert s_fine.window[0] == pytest.approx(-0.015)
    assert s_fine["iso_rating"] == pytest.approx(s_coarse["iso_rating"], abs=5e-3)
    assert s_fine["sg_comprehensive"] == pytest.approx(s_coarse["sg_comprehensive"], abs=5e-3)


def test_explicit_time_base_and_common_dt(pair):
    a, b = pair
    expl = Channel(b.name, b.quantity, b.values, time_explicit=b.time)
    s = score_channels(a, expl)
    assert s["iso_rating"] == pytest.approx(score_channels(a, b)["iso_rating"], abs=1e-12)
    s2 = score_channels(a, b, dt=2e-4)
    assert s2.dt == 2e-4 and s2.resampled == (True, True)


# --- refusals ---------------------------------------------------------------------------
def _ch(values, dt=1e-3, t0=0.0, name="P1", quantity="pressure", **meta):
    return Channel(name, quantity, np.asarray(values, float), dt=dt, t0=t0, meta=meta)


def test_nan_is_refused_with_channel_side_and_time():
    good = _ch(np.sin(np.arange(100) / 10.0) + 2)
    bad_vals = good.values.copy()
    bad_vals[42] = np.nan
    bad = _ch(bad_vals, source_file="sim.h5")
    with pytest.raises(ComparisonError) as exc:
        score_channels(good, bad)
    msg = str(exc.value)
    assert "model channel 'P1'" in msg and "NaN" in msg and "t = 0.042 s" in msg and "sim.h5" in msg
    with pytest.raises(ComparisonError, match="test channel 'P1'"):
        score_channels(bad, good)
    # a NaN outside the window does not matter
    assert math.isfinite(score_channels(good, bad, window=(0.05, 0.099))["iso_rating"])
    inf_vals = good.values.copy()
    inf_vals[3] = np.inf
    with pytest.raises(ComparisonError, match="infinite"):
        score_channels(good, _ch(inf_vals))


def test_no_overlap_and_windows_outside():
    a = _ch(np.ones(100))
    b = _ch(np.ones(100), t0=1.0)
    with pytest.raises(ComparisonError, match="do not overlap"):
        score_channels(a, b)
    c = _ch(np.ones(100), t0=0.05)
    with pytest.raises(ComparisonError, match="reaches outside"):
        score_channels(a, c, window=(0.0, 0.09))
    with pytest.raises(ComparisonError, match="empty"):
        score_channels(a, a, window=(0.05, 0.05))
    with pytest.raises(ComparisonError, match="empty"):
        score_channels(a, a, window=(0.06, 0.02))
    with pytest.raises(ComparisonError, match="holds 11 common samples"):
        score_channels(a, a, window=(0.01, 0.02))


def test_quantity_and_reference_mismatch():
    p = _ch(np.ones(50) * 1e4, pressure_reference="absolute")
    f = _ch(np.ones(50), name="F1", quantity="force")
    with pytest.raises(ComparisonError, match="pressure.*force"):
        score_channels(p, f)
    g = _ch(np.ones(50) * 1e3, pressure_reference="gauge")
    with pytest.raises(ComparisonError, match="absolute pressure.*gauge"):
        score_channels(p, g)


def test_constant_signals_defined_or_refused():
    """Constant, non-zero curves: ISO, CORA and the error measures are defined (no
    NaN); a test curve identically zero against a non-zero model: Sprague-Geers
    and friends are infinite, so a clear error unless those groups are left out."""
    one, other = _ch(np.ones(50)), _ch(np.full(50, 1.2))
    s = score_channels(one, other)
    assert all(math.isfinite(v) for v in s.values.values())
    assert s["sg_magnitude"] == pytest.approx(0.2)
    zero = _ch(np.zeros(50))
    with pytest.raises(ComparisonError, match="identically zero"):
        score_channels(zero, other)
    s = score_channels(zero, other, metrics=["iso", "cora"])
    assert all(math.isfinite(v) for v in s.values.values())
    s = score_channels(zero, zero)
    assert s["iso_rating"] == 1.0 and s["sg_comprehensive"] == 0.0 and s["nrmse"] == 0.0


def test_score_pair_bad_arrays():
    t = np.arange(50) * 1e-3
    with pytest.raises(ComparisonError, match="shapes"):
        score_pair(t, np.ones(50), np.ones(49))
    with pytest.raises(CorrelateError, match="increasing"):
        score_pair(t[::-1], np.ones(50), np.ones(50))
    with pytest.raises(ComparisonError, match="NaN"):
        score_pair(t, np.where(t > 0.02, np.nan, 1.0), np.ones(50))
    with pytest.raises(ComparisonError):
        score_pair(t[:1], np.ones(1), np.ones(1))
