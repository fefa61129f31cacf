"""ISO/TS 18571: hand-checked parts, identity, invariances, and agreement with
the public package objective-rating-metrics (TU Graz)."""

from __future__ import annotations

import time
import warnings

import dtwalign
import numpy as np
import objective_rating_metrics.rating as orm
import pytest

from correlate.errors import ParameterError
from correlate.metrics import iso18571 as iso
from correlate.metrics.dtw import TIE_ORDERS, band_half_width, dtw_l1, dtw_path
from correlate.metrics.shift import pick_best
from correlate.synthetic import AnalyticDrop

from .conftest import MODEL_PARAMS, TEST_PARAMS


def reference(t, test, model):
    """The package's five scores, unrounded."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # it warns on constant windows (corrcoef 0/0)
        r = orm.ISO18571(np.c_[t, test], np.c_[t, model])
        return np.array(
            [
                r.corridor_rating(-1),
                r.phase_rating(-1),
                r.magnitude_rating(-1),
                r.slope_rating(-1),
                r.overall_rating(-1),
            ],
            dtype=float,
        )


def ours(t, test, model):
    r = iso.iso18571(test, model, float(t[1] - t[0]))
    return np.array([r.corridor, r.phase, r.magnitude, r.slope, r.rating])


# --- hand-checked parts ------------------------------------------------------------
def test_corridor_hand_case():
    """max|T| = 10: inner corridor 0.5, outer 5.  Differences 0, 0.4, 2.75, 5, 6 give
    c = 1 (inside), 1 (inside), ((5 - 2.75) / 4.5)^2 = 0.25, 0 (on the outer edge:
    (0/4.5)^2), 0 (outside); Z = 2.25 / 5 = 0.45.  With k_Z = 1: 0.5 -> Z = 0.5."""
    t = np.array([10.0, 0, 0, 0, 0])
    c = np.array([10.0, 0.4, 2.75, 5.0, 6.0])
    assert iso.corridor_points(t, c).tolist() == pytest.approx([1, 1, 0.25, 0, 0])
    assert iso.corridor(t, c) == pytest.approx(0.45)
    assert iso.corridor(t, c, iso.ISOParameters(k_z=1)) == pytest.approx(0.5)
    # the corridor is relative to max|T|: a negative test curve scales the same way
    assert iso.corridor(-t, -c) == pytest.approx(0.45)


def _bump(n=60, centre=20.0, width=4.0):
    k = np.arange(n, dtype=float)
    return np.exp(-(((k - centre) / width) ** 2))


def test_phase_hand_case_model_late():
    """N = 60, eps_P N = 12.  The model is the test delayed by 3 samples, so
    test[0:57] and model[3:60] are the same numbers: rho = 1 at n = +3, and
    E_P = (12 - 3) / 12 = 0.75 (k_P = 1); with k_P = 2, 0.5625."""
    t = _bump()
    c = np.concatenate((np.zeros(3), t[:-3]))
    n, rho = iso.phase_shift(t, c)
    assert (n, rho) == (3, pytest.approx(1.0, abs=1e-12))
    assert iso.phase_score(n, t.size) == pytest.approx(0.75)
    assert iso.phase_score(n, t.size, iso.ISOParameters(k_p=2)) == pytest.approx(0.5625)


def test_phase_hand_case_model_early_and_limit():
    """Model early by 5: n = -5, E_P = (12 - 5) / 12.  A shift of 12 = eps_P N scores 0."""
    t = _bump(centre=30.0)
    c = np.concatenate((t[5:], np.zeros(5)))
    n, _ = iso.phase_shift(t, c)
    assert n == -5
    assert iso.phase_score(n, 60) == pytest.approx(7 / 12)
    assert iso.phase_score(12, 60) == 0.0
    assert iso.phase_score(0, 60) == 1.0


def test_phase_tie_goes_to_the_late_model_then_smaller_shift():
    """A test bump symmetric about the centre and a model of two half bumps
    n = 8 samples either side: rho(+8) equals rho(-8) by mirror symmetry; the
    standard's order (rho_L first, strictly greater to replace) keeps +8."""
    n, d = 81, 8
    t = _bump(n, centre=40.0, width=3.0)
    c = 0.5 * (_bump(n, 40.0 - d, 3.0) + _bump(n, 40.0 + d, 3.0))
    shift, _ = iso.phase_shift(t, c)
    assert shift == d
    # equal values: the first candidate in the order 0, +1, -1, +2 ... wins
    assert pick_best(np.array([0.5, 0.9, 0.9, 0.9 - 1e-14])) == 1
    assert pick_best(np.array([-np.inf, -np.inf])) == 0


def test_slope_smoothing_hand_case():
    """y = k^2 (dt = 1): np.gradient gives 1 at k = 0 (one-sided), 2k inside and
    2n - 3 at the end.  The first samples average 1, 3, 5, 7 values: 1,
    (1+2+4)/3, (1+2+4+6+8)/5, (1+2+4+6+8+10+12)/7; sample 4 averages nine,
    (1 + 2+4+...+16)/9 = 73/9; from sample 5 on the window holds only 2k
    values, and the mean of a linear sequence is its centre, 2k."""
    n = 30
    y = np.arange(n, dtype=float) ** 2
    d = iso.smoothed_derivative(y)
    assert d[:5].tolist() == pytest.approx([1, 7 / 3, 21 / 5, 43 / 7, 73 / 9])
    assert d[5 : n - 5].tolist() == pytest.approx((2 * np.arange(5, n - 5)).tolist())
    end = 2 * n - 3
    assert d[-1] == pytest.approx(end)
    assert d[-2] == pytest.approx((2 * (n - 2) + 2 * (n - 3) + end) / 3)


def test_slope_hand_case_scaled_ramp():
    """T = k, C = 1.5 k: T' = 1, C' = 1.5 everywhere, E_sl = 0.5 N / N = 0.5,
    E_S = (2 - 0.5) / 2 = 0.75."""
    k = np.arange(50, dtype=float)
    assert iso.slope_error(k, 1.5 * k) == pytest.approx(0.5)
    assert iso.slope_score(0.5) == pytest.approx(0.75)


def test_constant_signals_full_hand_case():
    """T = 1, C = 1.2 (constant, 40 samples).  Corridor: |d| = 0.2 between 0.05
    and 0.5, c = ((0.5 - 0.2) / 0.45)^2 = 4/9.  Phase: no correlation is
    defined, no shift, E_P = 1.  Magnitude: every path cell differs by 0.2,
    E_mag = 0.2, E_M = (0.5 - 0.2) / 0.5 = 0.6.  Slope: both derivatives are
    0, E_sl = 0, E_S = 1.  R = 0.4 * 4/9 + 0.2 + 0.2 * 0.6 + 0.2 = 0.69778."""
    r = iso.iso18571(np.ones(40), np.full(40, 1.2))
    assert r.corridor == pytest.approx(4 / 9)
    assert (r.shift, r.phase) == (0, 1.0)
    assert r.e_mag == pytest.approx(0.2)
    assert r.magnitude == pytest.approx(0.6)
    assert r.slope == 1.0
    assert r.rating == pytest.approx(0.4 * 4 / 9 + 0.2 + 0.12 + 0.2)


def test_zero_test_curve_defined_values():
    """T = 0: zero-width corridors (c = 1 only where C == T), sum|T_w| = 0 so
    E_M = 0 unless the model is 0 too; never NaN."""
    z = np.zeros(40)
    c = np.zeros(40)
    c[10:20] = 1.0
    r = iso.iso18571(z, c)
    assert r.corridor == pytest.approx(30 / 40)
    assert r.magnitude == 0.0 and r.slope == 0.0
    assert np.isfinite(r.rating)
    assert iso.iso18571(z, z).rating == 1.0


# --- identity and invariances ----------------------------------------------------------
@pytest.mark.parametrize("channel", ["accel_plate_z", "P1", "F1", "disp_plate_z"])
def test_identity_scores_one(channel):
    ch = AnalyticDrop(**TEST_PARAMS, noise_accel=3.0, noise_pressure=20.0, seed=4).run()[channel]
    r = iso.iso18571(ch.values, ch.values, ch.dt)
    assert (r.corridor, r.phase, r.magnitude, r.slope, r.rating) == (1.0, 1.0, 1.0, 1.0, 1.0)
    assert r.grade == "excellent"


def test_scale_invariance():
    """Every part is relative (to max|T|, sum|T|, sum|T'|, and Pearson): scaling
    both curves by the same factor, or flipping both signs, keeps all scores."""
    a = AnalyticDrop(**TEST_PARAMS).run()["accel_plate_z"].values
    b = AnalyticDrop(**MODEL_PARAMS).run()["accel_plate_z"].values[: a.size]
    base = iso.iso18571(a, b)
    for s in (1e-3, 7.0, -2.0):
        r = iso.iso18571(s * a, s * b)
        assert [r.corridor, r.phase, r.magnitude, r.slope, r.rating] == pytest.approx(
            [base.corridor, base.phase, base.magnitude, base.slope, base.rating], abs=1e-12
        )
    # dt cancels in the slope ratio
    assert iso.iso18571(a, b, dt=1e-4).rating == pytest.approx(base.rating, abs=1e-12)


def test_scores_stay_in_unit_interval_and_grades():
    rng = np.random.default_rng(2)
    for _ in range(5):
        a, b = rng.standard_normal(200), rng.standard_normal(200)
        r = iso.iso18571(a, b)
        assert all(0.0 <= v <= 1.0 for v in (r.corridor, r.phase, r.magnitude, r.slope, r.rating))
    assert [iso.grade(x) for x in (0.95, 0.94, 0.81, 0.80, 0.59, 0.58)] == [
        "excellent",
        "good",
        "good",
        "fair",
        "fair",
        "poor",
    ]


def test_bad_parameters():
    with pytest.raises(ParameterError, match="weights"):
        iso.ISOParameters(w_z=0.5)
    with pytest.raises(ParameterError, match="a0"):
        iso.ISOParameters(a0=0.6)
    with pytest.raises(ParameterError, match="tie"):
        iso.ISOParameters(dtw_ties="random")


# --- DTW ------------------------------------------------------------------------------
def test_band_convention():
    """|i - j| < ceil(0.1 n): half width ceil(0.1 n) - 1 (the package passes that to dtwalign)."""
    assert band_half_width(100) == 9
    assert band_half_width(101) == 10
    assert band_half_width(5) == 0


def test_dtw_matches_dtwalign_path_and_tie_order():
    """The compiled kernel returns the sums over the same path as dtwalign with the
    package's step pattern, including ties on integer-valued curves."""
    from dtwalign.step_pattern import UserStepPattern
    from dtwalign.window import SakoechibaWindow
    from scipy.spatial.distance import cdist

    pattern = UserStepPattern(
        [
            dict(indices=[(-1, 0), (0, 0)], weights=[1]),
            dict(indices=[(0, -1), (0, 0)], weights=[1]),
            dict(indices=[(-1, -1), (0, 0)], weights=[1]),
        ],
        normalize_guide="none",
    )
    rng = np.random.default_rng(7)
    for trial in range(16):
        n = int(rng.integers(2, 30))
        w = int(rng.integers(0, n))
        if trial % 2:
            x, y = rng.integers(0, 3, n).astype(float), rng.integers(0, 3, n).astype(float)
        else:
            x, y = rng.standard_normal(n), rng.standard_normal(n)
        res = dtwalign.dtw_low(
            cdist(x[:, None], y[:, None], "sqeuclidean"), window=SakoechibaWindow(n, n, size=w), pattern=pattern
        )
        p = res.path
        assert np.array_equal(dtw_path(x, y, half_width=w), p)
        sd, sy, length = dtw_l1(x, y, half_width=w)
        assert length == len(p)
        assert sd == pytest.approx(np.abs(x[p[:, 0]] - y[p[:, 1]]).sum())
        assert sy == pytest.approx(np.abs(y[p[:, 1]]).sum())


@pytest.mark.parametrize("segment", [1, 2, 3, 5, 32])
def test_dtw_checkpointed_backtrack_follows_the_full_matrix_path(segment):
    """The kernel keeps only every segment-th pair of anti-diagonals and recomputes the
    rest on the backtrack: its path must be the one of the plain full-matrix DP
    (dtw_path, both tie orders), also when segment boundaries cut the path often."""
    from correlate.metrics.dtw import _dtw_band_kernel

    rng = np.random.default_rng(segment)
    for trial in range(24):
        n = int(rng.integers(1, 40))
        w = int(rng.integers(0, n + 1))
        if trial % 3 == 0:  # integer values: many ties
            x, y = rng.integers(0, 3, n).astype(float), rng.integers(0, 3, n).astype(float)
        elif trial % 3 == 1:
            x, y = np.zeros(n), np.zeros(n)  # every step a tie
        else:
            x, y = rng.standard_normal(n), rng.standard_normal(n)
        for ties in TIE_ORDERS:
            p = dtw_path(x, y, half_width=w, ties=ties)
            _, sd, sy, length = _dtw_band_kernel(x, y, w, ties == "diagonal", segment)
            assert length == len(p), (n, w, ties)
            assert sd == pytest.approx(np.abs(x[p[:, 0]] - y[p[:, 1]]).sum(), rel=1e-12, abs=1e-12)
            assert sy == pytest.approx(np.abs(y[p[:, 1]]).sum(), rel=1e-12, abs=1e-12)


def test_dtw_tie_order_hand_case():
    """x = y = [0, 0, 0]: every cost and accumulated cost is 0, so every step is a
    tie.  Reference order ((i-1, j) first, then (i, j-1), then the diagonal)
    from (2, 2): (1, 2), (0, 2), then the only way left, (0, 1), (0, 0): five
    cells.  Diagonal first: (1, 1), (0, 0): three cells."""
    z = np.zeros(3)
    assert dtw_path(z, z, half_width=2).tolist() == [[0, 0], [0, 1], [0, 2], [1, 2], [2, 2]]
    assert dtw_path(z, z, half_width=2, ties="diagonal").tolist() == [[0, 0], [1, 1], [2, 2]]
    assert dtw_l1(z, z, half_width=2)[2] == 5
    assert dtw_l1(z, z, half_width=2, ties="diagonal")[2] == 3


def test_dtw_tie_order_changes_the_magnitude_error():
    """x = [0, 0, 0, 1], y = [1, 2, 0, 1] (found by search): the reference path
    gives sum|x_w - y_w| / sum|y_w| = 5 / 7, diagonal-first 3 / 4: the tie
    order is a real choice (documented in docs/metrics.md)."""
    x, y = np.array([0.0, 0, 0, 1]), np.array([1.0, 2, 0, 1])
    sd, sy, _ = dtw_l1(x, y, half_width=3)
    assert sd / sy == pytest.approx(5 / 7)
    sd, sy, _ = dtw_l1(x, y, half_width=3, ties="diagonal")
    assert sd / sy == pytest.approx(3 / 4)


# --- agreement with objective-rating-metrics ---------------------------------------------
def _pairs():
    t = np.arange(1500) * 1e-4
    s = np.sin(2 * np.pi * 8 * t)
    rng = np.random.default_rng(11)
    yield "scaled sine", t, s, 1.2 * s
    yield "late sine", t, s, np.sin(2 * np.pi * 8 * (t - 0.004))
    yield "early, smaller sine", t, s, 0.85 * np.sin(2 * np.pi * 8 * (t + 0.006))
    yield "damped vs faster", t, np.exp(-8 * t) * s, 1.1 * np.exp(-10 * t) * np.sin(2 * np.pi * 9 * t)
    yield "noise", t, rng.standard_normal(t.size), rng.standard_normal(t.size)
    yield (
        "pulse plus noise",
        t,
        np.exp(-(((t - 0.07) / 0.01) ** 2)),
        np.exp(-(((t - 0.075) / 0.012) ** 2)) + 0.02 * rng.standard_normal(t.size),
    )
    a = AnalyticDrop(**TEST_PARAMS, noise_accel=4.0, noise_pressure=15.0, noise_force=2.0, seed=1).run()
    b = AnalyticDrop(**MODEL_PARAMS).run()
    for ch in ("accel_plate_z", "P1", "F1", "disp_plate_z"):
        yield f"drop {ch}", a[ch].time, a[ch].values, b[ch].values[: a[ch].n]


@pytest.mark.parametrize("name,t,test,model", list(_pairs()), ids=[p[0] for p in _pairs()])
def test_agrees_with_objective_rating_metrics(name, t, test, model):
    """Where the definitions agree, every part within the standard's 0.001 (the
    kernels are the same algorithm: agreement is to rounding)."""
    assert ours(t, test, model) == pytest.approx(reference(t, test, model), abs=1e-3)
    assert ours(t, test, model) == pytest.approx(reference(t, test, model), abs=1e-9)


def test_difference_constant_test_curve():
    """Pinned difference: for a constant test curve sum|T'| = 0; the package
    divides 0/0 and its slope (and overall) rating is NaN.  We define E_sl = 0
    when the model slope is 0 too (E_S = 1), else E_S = 0."""
    t = np.arange(200) * 1e-4
    ref = reference(t, np.ones(200), np.full(200, 1.2))
    assert np.isnan(ref[3]) and np.isnan(ref[4])
    mine = ours(t, np.ones(200), np.full(200, 1.2))
    assert np.all(np.isfinite(mine))
    assert ref[:3] == pytest.approx(mine[:3])  # corridor, phase, magnitude agree


def test_difference_unequal_lengths():
    """Pinned difference: the package refuses curves of different length
    (CurveLengthError, "Interpolation not implemented"); score_channels puts
    them on the test's time base over the overlap (see test_bad_input)."""
    t = np.arange(100) * 1e-4
    with pytest.raises(orm.CurveLengthError):
        orm.ISO18571(np.c_[t, t], np.c_[t[:90], t[:90]])


def test_speed_is_compiled():
    """10,000 samples well under a second after warm-up (the benchmark measures
    the 50 ms target; this only guards against losing the compiled kernels)."""
    t = np.arange(10_000) * 1e-4
    a = np.exp(-(((t - 0.4) / 0.1) ** 2)) * np.sin(2 * np.pi * 5 * t)
    b = 1.1 * np.exp(-(((t - 0.42) / 0.11) ** 2)) * np.sin(2 * np.pi * 5 * (t - 0.01))
    iso.iso18571(a, b)
    t0 = time.perf_counter()
    iso.iso18571(a, b)
    assert time.perf_counter() - t0 < 1.0
