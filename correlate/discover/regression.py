"""Sparse regression of a balance's residual on its candidate terms, thresholded by cross-validation.

The weak-form residual ``R`` and the term integrals ``Theta`` of a balance
(:mod:`correlate.discover.balances`) are weighted by the residual's standard
uncertainty, and each term column is scaled to unit norm.  A coefficient of a
scaled column is then the term's contribution in units of the noise: a term
whose scaled coefficient is below about 3 cannot be told from noise.
Sequentially thresholded least squares (STLSQ, Brunton, Proctor and Kutz,
"Discovering governing equations from data by sparse identification of
nonlinear dynamical systems", PNAS 2016; PySINDy's :class:`pysindy.STLSQ`)
keeps the terms whose scaled coefficient exceeds the threshold.

The threshold is chosen by leave-one-run-out cross-validation: for each
threshold of a grid (from the largest scaled least-squares coefficient down to
:data:`MIN_THRESHOLD`), fit on all runs but one and score the weighted squared
error of the run left out; the threshold with the lowest total is taken, a
sparser model preferred unless a denser one is better by more than
:data:`MIN_GAIN` chi-square per term.  The result is a discovery only when it
predicts *every* held-out run better than no term at all and the total
held-out chi-square falls by more than :func:`required_gain`: a fit to one
run, or a gain the noise could give, is not.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pysindy as ps

from .balances import Balance

MIN_THRESHOLD = 3.0  # scaled coefficient (noise units) below which a term is noise
N_THRESHOLDS = 24
MIN_GAIN = 9.0  # held-out chi-square a denser model must gain per extra term (3 sigma)
RIDGE = 1e-6  # STLSQ ridge on the unit-norm columns (collinear terms stay finite)


def required_gain(null_chi2: float, n_terms: int) -> float:
    """Held-out chi-square a discovery must remove: 25 for its first term, 9 for each further one,
    and at least 2 % of the chi-square without any term (a term the noise model misses cannot
    make a discovery of an effect that carries less)."""
    return max(25.0 + MIN_GAIN * max(n_terms - 1, 0), 0.02 * null_chi2)


@dataclasses.dataclass
class Fit:
    """The sparse fit of one balance.

    Attributes
    ----------
    support : list of int
        Indices of the terms kept.
    coefficients : (m,) array
        Coefficient of every term (0 outside the support), in the unit of the term's coefficient.
    covariance : (s, s) array
        Covariance of the kept coefficients (scaled by the reduced chi-square when above 1).
    jackknife : (s,) array
        Leave-one-run-out (jackknife) standard errors of the kept coefficients.
    threshold : float
        The threshold chosen (noise units).
    cv_chi2, cv_null : float
        Held-out chi-square of the chosen model and of no term.
    cv_runs : dict
        Run id -> (held-out chi-square with the model, without).
    chi2, chi2_null : float
        In-sample chi-square of the fit and of no term.
    n : int
        Number of bumps.
    path : list of (threshold, support size, held-out chi-square)
    """

    support: list
    coefficients: np.ndarray
    covariance: np.ndarray
    jackknife: np.ndarray
    threshold: float
    cv_chi2: float
    cv_null: float
    cv_runs: dict
    chi2: float
    chi2_null: float
    n: int
    path: list

    @property
    def significant(self) -> bool:
        """Every held-out run better than no term, and the total gain above :func:`required_gain`."""
        if not self.support:
            return False
        every = all(m < z for m, z in self.cv_runs.values())
        return every and (self.cv_null - self.cv_chi2) > required_gain(self.cv_null, len(self.support))

    @property
    def share(self) -> float:
        """Share of the weighted residual the kept terms explain (in sample)."""
        return 0.0 if self.chi2_null <= 0 else max(0.0, 1.0 - self.chi2 / self.chi2_null)

    @property
    def cv_share(self) -> float:
        """Share of the held-out weighted residual the model explains."""
        return 0.0 if self.cv_null <= 0 else max(0.0, 1.0 - self.cv_chi2 / self.cv_null)


def _stlsq(X: np.ndarray, y: np.ndarray, threshold: float) -> np.ndarray:
    opt = ps.STLSQ(threshold=threshold, alpha=RIDGE, max_iter=25, unbias=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "sparsity parameter is too big": every term removed is an answer
        opt.fit(X, y)
    return np.asarray(opt.coef_, dtype=float).ravel()


def _weighted(balance: Balance) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(scaled columns X, weighted residual y, column scales) with X unit-norm columns."""
    w = 1.0 / balance.sigma
    X = balance.theta * w[:, None]
    norms = np.linalg.norm(X, axis=0)
    norms[norms == 0] = 1.0
    return X / norms, balance.residual * w, norms


def _cv(X, y, runs, threshold) -> tuple[float, dict, int]:
    per = {}
    sizes = []
    for r in np.unique(runs):
        held = runs == r
        xi = _stlsq(X[~held], y[~held], threshold)
        sizes.append(int(np.count_nonzero(xi)))
        per[str(r)] = (float(np.sum((y[held] - X[held] @ xi) ** 2)), float(np.sum(y[held] ** 2)))
    return sum(m for m, _ in per.values()), per, int(np.median(sizes))


def _thresholds(X, y) -> np.ndarray:
    xi, *_ = np.linalg.lstsq(X, y, rcond=None)
    top = max(float(np.max(np.abs(xi))) * 1.01, 2 * MIN_THRESHOLD)
    return np.geomspace(top, MIN_THRESHOLD, N_THRESHOLDS)


def _choose(path) -> int:
    """Index of the chosen threshold: start from no term, go denser while each step gains enough."""
    best = 0
    for i in range(1, len(path)):
        _, size, cv, _ = path[i]
        _, bsize, bcv, _ = path[best]
        denser_and_better = size > bsize and bcv - cv > MIN_GAIN * (size - bsize)
        if denser_and_better or (size <= bsize and cv < bcv):
            best = i
    return best


def fit_balance(balance: Balance) -> Fit:
    """The sparse, cross-validated fit of one balance (module docstring)."""
    X, y, norms = _weighted(balance)
    runs = balance.runs
    null_runs = {str(r): float(np.sum(y[runs == r] ** 2)) for r in np.unique(runs)}
    cv_null = sum(null_runs.values())
    path = [(np.inf, 0, cv_null, {r: (z, z) for r, z in null_runs.items()})]
    if len(null_runs) >= 2:
        for lam in _thresholds(X, y):
            cv, per, size = _cv(X, y, runs, lam)
            path.append((float(lam), size, cv, per))
    i = _choose(path)
    lam, _, cv, per = path[i]
    xi = _stlsq(X, y, lam) if np.isfinite(lam) else np.zeros(X.shape[1])
    support = [int(j) for j in np.flatnonzero(xi)]
    coef = np.zeros(X.shape[1])
    cov = np.zeros((len(support), len(support)))
    jack = np.zeros(len(support))
    chi2 = float(np.sum(y**2))
    if support:
        Xs = X[:, support]
        beta, *_ = np.linalg.lstsq(Xs, y, rcond=None)
        chi2 = float(np.sum((y - Xs @ beta) ** 2))
        dof = max(len(y) - len(support), 1)
        cov_s = np.linalg.pinv(Xs.T @ Xs) * max(1.0, chi2 / dof)
        coef[support] = beta / norms[support]
        cov = cov_s / np.outer(norms[support], norms[support])
        jack = _jackknife(Xs, y, runs) / norms[support]
    return Fit(
        support,
        coef,
        cov,
        jack,
        float(lam),
        float(cv),
        float(cv_null),
        per,
        chi2,
        float(np.sum(y**2)),
        len(y),
        [(float(p[0]), p[1], float(p[2])) for p in path],
    )


def _jackknife(Xs, y, runs) -> np.ndarray:
    ids = np.unique(runs)
    if len(ids) < 2:
        return np.zeros(Xs.shape[1])
    est = np.array([np.linalg.lstsq(Xs[runs != r], y[runs != r], rcond=None)[0] for r in ids])
    n = len(ids)
    return np.sqrt((n - 1) / n * np.sum((est - est.mean(axis=0)) ** 2, axis=0))
