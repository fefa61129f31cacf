"""The regression's guards against near copies, and the state reconstructed from the measured pressures."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from correlate.discover import reconstruct
from correlate.discover.regression import MAX_CANCELLATION, cancellation
from correlate.discover.terms import default_library
from correlate.study import Study


def test_orthogonal_terms_do_not_cancel():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(200, 2)))
    y = 3.0 * q[:, 0] - 2.0 * q[:, 1]
    # orthogonal contributions: their squared norms add up to that of their sum (Pythagoras)
    assert abs(cancellation(q, np.zeros((200, 0)), y, (0, 1)) - 1.0) < 1e-12


def test_near_copies_fitted_against_each_other_cancel():
    rng = np.random.default_rng(2)
    x1 = rng.normal(size=300)
    e = 0.05 * rng.normal(size=300)
    x2 = -x1 + e  # an almost exact negative copy of x1
    X = np.column_stack([x1, x2])
    y = x1 + x2  # = e: both coefficients 1, the two contributions cancel to the small remainder
    expected = (x1 @ x1 + x2 @ x2) / (e @ e)
    assert abs(cancellation(X, np.zeros((300, 0)), y, (0, 1)) / expected - 1.0) < 1e-9
    assert expected > MAX_CANCELLATION
    assert cancellation(X, np.zeros((300, 0)), y, (0,)) == 1.0  # one term cannot cancel


def test_library_holds_the_size_relative_patch_and_the_cubic_opening():
    texts = {(t.kind, t.text) for t in default_library()}
    assert ("force", "A*dp*h/R") in texts
    assert ("flow", "sqrt(2)*A_wall*dp**2*sqrt(rho)*Abs(dp)**(3/2)*sign(dp)/dp0**3") in texts


def test_every_outflow_keeps_the_sign_of_the_pressure_difference():
    # below ambient a leak lets gas in: an outflow with the sign of dp (an odd power of dp, or dp^2,
    # would drain a chamber below ambient ever faster)
    values = {"p": 9e4, "T": 290.0, "dT": -3.0, "rho": 1.1, "A_wall": 0.5, "V": 0.03, "u": 1.0, "dp0": 1e4}
    for term in default_library():
        if term.kind != "flow":
            continue
        f = term.function()
        out, into = (float(f(**values, dp=s * 2e3)) for s in (1.0, -1.0))
        assert out > 0 > into, term.text


def test_gas_state_starts_from_the_measured_pressure(bundled):
    # a fill pressure 20 % below the measured one (as a calibration without the missing term can leave
    # it): the gas mass still starts at the measured pressure and the configured 293.15 K
    study = Study.open(bundled("no_hidden_effect"))
    rid = study.roles(study.run_ids)[0][0]
    over = dict(study.current_overrides()[rid])
    good = reconstruct(study.configurations[rid], study.model, over, study.measured[rid], None)
    over["config.bags.bag.pressure"] = 0.8 * over.get("config.bags.bag.pressure", 1.15e5)
    off = reconstruct(study.configurations[rid], study.model, over, study.measured[rid], None)
    p0 = off.pressure[0][0]
    rho0 = off.fields["rho"][0, 0]
    # ideal gas at the configured temperature: rho = p / (R T), R = cp - cv of air (1005 - 718 J/kg/K)
    assert abs(rho0 / (p0 / (287.0 * 293.15)) - 1.0) < 1e-3
    assert abs(off.fields["T"][0, 0] - 293.15) < 0.3
    np.testing.assert_allclose(off.fields["rho"], good.fields["rho"], rtol=1e-3)


def _synthetic_balance(offsets, rng):
    """A force balance of three runs: the residual is 2 x term 0 plus a constant of each run's own."""
    from correlate.discover.balances import Balance

    terms = [t for t in default_library() if t.balance == "force"][:3]
    k = 60
    runs = np.repeat(["r1", "r2", "r3"], k)
    theta = rng.normal(size=(3 * k, 3))
    one = np.ones(3 * k)
    residual = 2.0 * theta[:, 0] + np.repeat(offsets, k) * one + 0.01 * rng.normal(size=3 * k)
    return Balance(
        "force on plate",
        "force",
        "N",
        runs,
        np.arange(3 * k) * 1e-3,
        residual,
        np.full(3 * k, 0.01),
        terms,
        theta,
        {},
        np.zeros((3 * k, 0)),
        [],
        one,
    )


def test_each_runs_offset_is_fitted_within_the_run():
    from correlate.discover.regression import fit_balance

    rng = np.random.default_rng(3)
    bal = _synthetic_balance([5.0, -3.0, 1.0], rng)
    fit = fit_balance(bal)
    # the term the residual was built from, with its coefficient, the offsets projected out run by run
    assert fit.support == [0]
    assert abs(fit.coefficients[0] - 2.0) < 5 * np.sqrt(fit.covariance[0, 0])
    assert fit.significant
    # without the offset column, the constants are left in the residual: the held-out error stays large
    no_offset = fit_balance(dataclasses.replace(bal, offset=np.zeros(0)))
    assert no_offset.cv_chi2 > 100 * fit.cv_chi2


def test_flow_noise_follows_the_square_root_law():
    from types import SimpleNamespace

    from correlate.discover.balances import _flow_noise

    # one vent on chamber 0: mdot = k sqrt(dp); its noise from a normal drop, by Monte Carlo (independent
    # of the quadrature table): far from zero the linearised (mdot / (2 dp))^2 s^2, near zero several
    # times that (the slope of the square root is infinite at 0)
    n, cp, T, pa, s, k = 5, 1005.0, 300.0, 1.0e5, 200.0, 1e-3
    dp = np.array([1e4, 2e4, 400.0, 100.0, 0.0])
    md = k * np.sqrt(dp)
    K = SimpleNamespace(
        gas=np.array([cp, 718.0, 287.0, 1.4]),
        amb=np.array([pa, 293.15, 1.2]),
        or_a=np.zeros(0, int),
        or_b=np.zeros(0, int),
        vt_chamber=np.array([0]),
    )
    tr = SimpleNamespace(
        problem=SimpleNamespace(K=K),
        t=np.arange(n) * 1e-4,
        noise={0: s},
        fields={"p": (pa + dp)[:, None], "T": np.full((n, 1), T), "vt_mdot": md[:, None], "or_mdot": np.zeros((n, 0))},
    )
    var = _flow_noise(tr, 0)
    x = dp[:, None] + s * np.random.default_rng(1).standard_normal((1, 400_000))
    mc = (cp * T * k) ** 2 * np.var(np.sign(x) * np.sqrt(np.abs(x)), axis=1)
    np.testing.assert_allclose(var[:4], mc[:4], rtol=0.02)
    np.testing.assert_allclose(np.sqrt(var[:2]), cp * T * md[:2] / (2 * dp[:2]) * s, rtol=0.01)
    assert var[4] == 0.0  # no flow coefficient to carry it: the flow is 0 at every drop
    assert var[3] > 3 * (cp * T * md[3] / (2 * s) * s) ** 2  # far above the linearisation floored at s
    # a filtered channel: the drop's noise is the filtered one (variance r s^2), counted 1 / r times
    tr.noise_gain = {0: 0.25}
    filt = _flow_noise(tr, 0)
    x = dp[:, None] + 0.5 * s * np.random.default_rng(2).standard_normal((1, 400_000))
    mc = (cp * T * k) ** 2 * np.var(np.sign(x) * np.sqrt(np.abs(x)), axis=1) / 0.25
    np.testing.assert_allclose(filt[:4], mc[:4], rtol=0.02)


def test_filter_noise_gain_is_the_filters_white_noise_variance():
    from correlate.data import Channel
    from correlate.discover.balances import filter_noise_gain
    from correlate.reduce.filters import cfc_filter

    ch = Channel("P1", "pressure", np.zeros(1000), dt=1e-4)
    assert filter_noise_gain(ch) == 1.0  # not filtered
    filtered = cfc_filter(ch, 600)
    white = np.random.default_rng(3).standard_normal(400_000)
    assert filter_noise_gain(filtered) == pytest.approx(np.var(cfc_filter(white, 600, dt=1e-4)), rel=0.02)


def test_a_term_the_runs_do_not_need_is_not_kept():
    from correlate.discover.regression import _cv_folds, stable

    rng = np.random.default_rng(4)
    runs = np.repeat(["r1", "r2", "r3"], 50)
    q, _ = np.linalg.qr(rng.normal(size=(150, 3)))
    X = q[:, :2] * 10.0
    y = 2.0 * X[:, 0] + 0.5 * q[:, 2]  # the second column is orthogonal to y: its coefficient is exactly 0
    N = np.zeros((150, 0))
    for support, expected in (((0,), True), ((0, 1), False)):
        _, _, folds = _cv_folds(X, N, y, runs, support)
        assert stable(X, N, y, support, folds) is expected
