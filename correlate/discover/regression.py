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

The threshold is chosen by leave-one-run-out cross-validation: each support
STLSQ gives on a grid of thresholds (from the largest scaled least-squares
coefficient down to :data:`MIN_THRESHOLD`), and every subset of one or two
terms (collinear terms can make STLSQ jump past a one-term model), is fitted
on all runs but one and scored by the weighted squared error of the run left
out; the best support of each size is kept, and a denser one is preferred only
when it lowers the held-out total by more than :data:`MIN_GAIN` chi-square per
extra term.  The result is a discovery only when it
predicts *every* held-out run better than no term at all and the total
held-out chi-square falls by more than :func:`required_gain` (at least the
number of bumps): a fit to one run, or a gain the noise could give, is not.

What recalibration can still move (each vent's enthalpy flow, scaled by its
discharge coefficient) is fitted beside every support as a nuisance column,
never thresholded and never reported: a leak the calibrated discharge
coefficient has half absorbed is then found whole, as the diagnosis's score
test projects on what recalibration can absorb.
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings

import numpy as np
import pysindy as ps

from .balances import Balance

MIN_THRESHOLD = 3.0  # scaled coefficient (noise units) below which a term is noise
N_THRESHOLDS = 24
MIN_GAIN = 9.0  # held-out chi-square a denser model must gain per extra term (3 sigma)
RIDGE = 1e-6  # STLSQ ridge on the unit-norm columns (collinear terms stay finite)
#: a support whose terms' separate contributions exceed their sum by this factor (in squared norm) is
#: made of near copies that cancel each other: not a form the data hold
MAX_CANCELLATION = 2.0
#: a kept term's coefficient must exceed its jackknife standard error across runs by this factor
MIN_STABILITY = 2.0


def required_gain(null_chi2: float, n_terms: int, n_bumps: int = 0) -> float:
    """Held-out chi-square a discovery must remove.

    At least 25 for its first term and 9 for each further one (3 and 5 sigma), 2 % of the chi-square
    without any term, and the number of bumps: a misfit of the noise's own size in every bump (a noise
    level misjudged by the channel estimate, the bumps' overlap) is not a discovery.
    """
    return max(25.0 + MIN_GAIN * max(n_terms - 1, 0), 0.02 * null_chi2, float(n_bumps))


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
        In-sample chi-square of the fit and of no term (the nuisance columns fitted in both).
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
        return every and (self.cv_null - self.cv_chi2) > required_gain(self.cv_null, len(self.support), self.n)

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


def _weighted(balance: Balance) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(scaled term columns X, scaled nuisance columns N, weighted residual y, term column scales),
    every column of unit norm."""
    w = 1.0 / balance.sigma
    X = balance.theta * w[:, None]
    norms = np.linalg.norm(X, axis=0)
    norms[norms == 0] = 1.0
    N = balance.nuisance * w[:, None] if balance.nuisance.size else np.zeros((len(w), 0))
    nn = np.linalg.norm(N, axis=0)
    nn[nn == 0] = 1.0
    X, N, y = X / norms, N / nn, balance.residual * w
    if balance.offset.size:
        X, N, y = _within_runs(balance.offset * w, balance.runs, X, N, y)
    return X, N, y, norms


def _within_runs(c, runs, *arrays):
    """The arrays with their part along the column ``c`` removed run by run (least squares on each
    run's own rows): a constant of each run's own, fitted in every run, the held-out one too, without
    carrying anything from one run to another."""
    out = [np.array(a, dtype=float) for a in arrays]
    for r in np.unique(runs):
        rows = runs == r
        cr = c[rows]
        cc = float(cr @ cr)
        if cc == 0.0:
            continue
        for a in out:
            a[rows] -= np.multiply.outer(cr, cr @ a[rows]) / cc if a.ndim == 2 else cr * (cr @ a[rows]) / cc
    return tuple(out)


def _design(X, N, support) -> np.ndarray:
    return np.hstack([N, X[:, list(support)]])


def _cv_support(X, N, y, runs, support) -> tuple[float, dict]:
    """Held-out chi-square of least squares on ``support`` (and the nuisance columns), each run left
    out in turn."""
    cv, per, _ = _cv_folds(X, N, y, runs, support)
    return cv, per


def _cv_folds(X, N, y, runs, support) -> tuple[float, dict, np.ndarray]:
    """:func:`_cv_support` and the coefficients of the support's terms fitted without each run
    (folds, terms)."""
    A = _design(X, N, support)
    q = N.shape[1]
    per, betas = {}, []
    for r in np.unique(runs):
        held = runs == r
        if A.shape[1]:
            beta, *_ = np.linalg.lstsq(A[~held], y[~held], rcond=None)
            pred = A[held] @ beta
            betas.append(beta[q:])
        else:
            pred = 0.0
        per[str(r)] = (float(np.sum((y[held] - pred) ** 2)), float(np.sum(y[held] ** 2)))
    return sum(m for m, _ in per.values()), per, np.array(betas).reshape(len(per), len(support))


def stable(X, N, y, support, folds: np.ndarray) -> bool:
    """Every term of ``support`` keeps the sign of its fit on all runs in every fit without one run,
    and its coefficient is more than :data:`MIN_STABILITY` times its uncertainty from zero (the one
    reported: the larger of the least-squares one, scaled by the reduced chi-square when above 1, and
    the jackknife across runs): a term the runs do not agree on, or the noise could give, is not kept."""
    n = folds.shape[0]
    if not support or n < 2:
        return True
    A = _design(X, N, support)
    beta, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = max(len(y) - A.shape[1], 1)
    chi2 = float(np.sum((y - A @ beta) ** 2))
    q = N.shape[1]
    ls = np.sqrt(np.maximum(np.diag(np.linalg.pinv(A.T @ A))[q:] * max(1.0, chi2 / dof), 0.0))
    jack = np.sqrt((n - 1) / n * np.sum((folds - folds.mean(axis=0)) ** 2, axis=0))
    beta = beta[q:]
    same_sign = np.all(np.sign(folds) == np.sign(beta), axis=0)
    return bool(np.all(same_sign & (np.abs(beta) > MIN_STABILITY * np.maximum(ls, jack))))


def _project_out(N, *arrays):
    """The arrays with their part along the nuisance columns removed (least squares)."""
    if N.shape[1] == 0:
        return arrays
    Q, _ = np.linalg.qr(N)
    return tuple(a - Q @ (Q.T @ a) for a in arrays)


def _thresholds(X, y) -> np.ndarray:
    xi, *_ = np.linalg.lstsq(X, y, rcond=None)
    top = max(float(np.max(np.abs(xi))) * 1.01, 2 * MIN_THRESHOLD)
    return np.geomspace(top, MIN_THRESHOLD, N_THRESHOLDS)


def candidate_supports(X, y) -> dict[tuple[int, ...], float]:
    """Supports to cross-validate: every STLSQ support along the threshold grid (support -> the largest
    threshold giving it) and every subset of one or two terms (threshold ``nan``): collinear terms can
    make STLSQ jump past the one-term model the data hold."""
    out: dict[tuple[int, ...], float] = {(): np.inf}
    for lam in _thresholds(X, y):
        sup = tuple(int(j) for j in np.flatnonzero(_stlsq(X, y, lam)))
        out.setdefault(sup, float(lam))
    m = X.shape[1]
    for size in (1, 2):
        for sup in itertools.combinations(range(m), size):
            out.setdefault(sup, np.nan)
    return out


def cancellation(X, N, y, support) -> float:
    """How much the terms of ``support`` cancel each other in the least-squares fit: the sum of the
    squared norms of their separate contributions over the squared norm of their sum (1 for one term
    or orthogonal terms; large for near copies fitted with large opposite coefficients, such as
    ``A_wall dp`` and ``A_wall rho dp`` at an almost constant density)."""
    if len(support) < 2:
        return 1.0
    beta, *_ = np.linalg.lstsq(_design(X, N, support), y, rcond=None)
    parts = X[:, list(support)] * beta[N.shape[1] :]
    total = float(np.sum(parts.sum(axis=1) ** 2))
    return float(np.sum(parts**2)) / total if total > 0 else np.inf


def _choose(path) -> int:
    """Index of the chosen support: the best of each size, from no term up, a denser one taken only
    when it lowers the held-out chi-square by more than MIN_GAIN per extra term."""
    best_of: dict[int, int] = {}
    for i, (_, sup, cv, _) in enumerate(path):
        if len(sup) not in best_of or cv < path[best_of[len(sup)]][2]:
            best_of[len(sup)] = i
    best = best_of[0]
    for size in sorted(best_of):
        i = best_of[size]
        if path[best][2] - path[i][2] > MIN_GAIN * (size - len(path[best][1])):
            best = i
    return best


def fit_balance(balance: Balance) -> Fit:
    """The sparse, cross-validated fit of one balance (module docstring)."""
    X, N, y, norms = _weighted(balance)
    runs = balance.runs
    Xp, yp = _project_out(N, X, y)
    supports = candidate_supports(Xp, yp) if len(np.unique(runs)) >= 2 else {(): np.inf}
    path = []
    for sup, lam in supports.items():
        if cancellation(X, N, y, sup) > MAX_CANCELLATION:
            continue
        cv, per, folds = _cv_folds(X, N, y, runs, sup)
        if not stable(X, N, y, sup, folds):
            continue
        path.append((lam, sup, cv, per))
    lam, sup, cv, per = path[_choose(path)]
    cv_null = path[0][2]
    support = list(sup)
    q = N.shape[1]
    coef = np.zeros(X.shape[1])
    cov = np.zeros((len(support), len(support)))
    jack = np.zeros(len(support))
    chi2_null = _chi2(_design(X, N, []), y)
    chi2 = chi2_null
    if support:
        A = _design(X, N, support)
        beta, *_ = np.linalg.lstsq(A, y, rcond=None)
        chi2 = _chi2(A, y)
        dof = max(len(y) - A.shape[1], 1)
        cov_s = (np.linalg.pinv(A.T @ A) * max(1.0, chi2 / dof))[q:, q:]
        coef[support] = beta[q:] / norms[support]
        cov = cov_s / np.outer(norms[support], norms[support])
        jack = _jackknife(A, y, runs)[q:] / norms[support]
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
        chi2_null,
        len(y),
        [(float(p[0]), len(p[1]), float(p[2])) for p in path if np.isfinite(p[0]) or not p[1]],
    )


def _chi2(A, y) -> float:
    if A.shape[1] == 0:
        return float(np.sum(y**2))
    beta, *_ = np.linalg.lstsq(A, y, rcond=None)
    return float(np.sum((y - A @ beta) ** 2))


def _jackknife(Xs, y, runs) -> np.ndarray:
    ids = np.unique(runs)
    if len(ids) < 2:
        return np.zeros(Xs.shape[1])
    est = np.array([np.linalg.lstsq(Xs[runs != r], y[runs != r], rcond=None)[0] for r in ids])
    n = len(ids)
    return np.sqrt((n - 1) / n * np.sum((est - est.mean(axis=0)) ** 2, axis=0))
