"""The regression's guards against near copies, and the state reconstructed from the measured pressures."""

from __future__ import annotations

import numpy as np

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
    assert ("flow", "sqrt(2)*A_wall*dp**3*sqrt(rho)*sqrt(Abs(dp))*sign(dp)/dp0**3") in texts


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
