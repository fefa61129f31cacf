"""Weighted least-squares calibration of a :class:`FitProblem`, with honest error bars.

The fit is ``scipy.optimize.least_squares`` (trust-region reflective, bounds,
``x_scale`` from each parameter's scale) with a forward-difference Jacobian
whose steps are a fraction of each parameter's scale (backward at an upper
bound), computed through :meth:`FitProblem.sensitivities` so that all the
perturbed simulations of one Jacobian are requested at once (cached per run,
parallel when the problem has an executor).

After the fit (``th^``, residual ``r``, ``X = W^(1/2) df/dth``):

- ``s2 = r'r / (n - p)``; covariance ``s2 (X'X)^-1``;
- the measurement noise of a filtered time history is correlated: each
  channel's integrated autocorrelation time ``tau`` is estimated from its
  pre-trigger noise (:func:`correlate.calibrate.targets.noise_correlation_time`),
  the effective sample size is ``n_eff = sum_blocks n_b / tau_b`` and the
  standard errors are inflated by ``sqrt(n / n_eff)``.  The residual itself is
  *not* used for that when the noise is known: its autocorrelation contains
  the systematic misfit of a model that lacks physics and would make a large
  missing effect look like "few independent samples" (docs/diagnosis.md, pitfalls).
  A channel without a pre-trigger falls back to the residual's lag-1
  autocorrelation, ``n_eff = n (1 - rho) / (1 + rho)`` (conservative);
- the residual's pooled lag-1 autocorrelation ``rho`` is still reported, as a
  check of the model: residuals much more correlated than the noise
  (AR(1) correlation time ``(1 + rho) / (1 - rho)`` above
  :data:`INADEQUACY_RATIO` times the noise's) mean structured misfit, and the
  standard errors (which assume the residual is noise) are then approximate
  lower bounds;
- collinearity index ``gamma = 1 / sqrt(min eig(S'S))`` of the unit-length
  sensitivity columns; ``gamma > 20`` names the parameters of the weakest
  direction as not identifiable (Brun et al. 2001, docs/diagnosis.md);
- parameters at a bound are named (their standard error is not meaningful).
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
import warnings
from collections.abc import Callable, Mapping

import numpy as np
from scipy.optimize import least_squares

from ..errors import CorrelateError, CorrelateWarning, ParameterError
from .blas import few_blas_threads
from .problem import FitProblem
from .scores import block_scores, summarise_scores

#: Collinearity index above which a parameter set is called not identifiable.
GAMMA_LIMIT = 20.0
#: Lag-1 autocorrelation above which standard errors are called approximate when the noise
#: correlation is unknown (the residual is then the only estimate of it).
RHO_APPROXIMATE = 0.1
#: Residual correlation time over the noise's above which the residual is called structured misfit.
INADEQUACY_RATIO = 2.0
#: Default finite-difference step as a fraction of each parameter's scale.
DIFF_STEP = 1e-2

Progress = Callable[[int, int, str], None]


def _no_progress(done: int, total: int, message: str) -> None:
    return None


def lag1_autocorrelation(problem: FitProblem, r: np.ndarray) -> float:
    """Pooled lag-1 autocorrelation of the residual within each time-history block."""
    num = den = 0.0
    for b in problem.blocks:
        if b.is_scalar or b.y.size < 3:
            continue
        rb = r[b.rows] - np.mean(r[b.rows])
        num += float(rb[:-1] @ rb[1:])
        den += float(rb @ rb)
    if den <= 0:
        return 0.0
    return float(np.clip(num / den, -0.999, 0.999))


def _ar1_time(rho: float) -> float:
    rho = min(max(rho, -0.999), 0.999)
    return (1.0 + rho) / (1.0 - rho)


def noise_effective_size(problem: FitProblem, r: np.ndarray) -> tuple[float, float, str]:
    """Effective sample size of the residual vector under the noise model.

    Returns ``(n_eff, rho_noise, source)``: ``n_eff = sum n_b / tau_b`` with each
    channel's noise correlation time from its pre-trigger; blocks without one use
    the residual's own lag-1 autocorrelation (AR(1)); ``rho_noise`` is the
    row-weighted lag-1 autocorrelation of the noise; ``source`` says which.
    """
    total, rho_sum, rows, fallback = 0.0, 0.0, 0, []
    for b in problem.blocks:
        k = b.y.size
        if b.is_scalar:
            total += k
            continue
        tau = b.tau
        if tau is None:
            rb = r[b.rows] - np.mean(r[b.rows])
            den = float(rb @ rb)
            rho_b = float(rb[:-1] @ rb[1:]) / den if den > 0 and k > 2 else 0.0
            tau = _ar1_time(max(rho_b, 0.0))
            fallback.append(b.target.label)
            rho_sum += k * max(rho_b, 0.0)
        else:
            rho_sum += k * b.rho_noise
        rows += k
        total += k / max(tau, 1e-12)
    n_eff = float(min(max(total, 1.0), problem.n / 0.2))
    source = (
        "pre-trigger noise"
        if not fallback
        else (
            "residual (no pre-trigger: " + ", ".join(fallback) + ")"
            if len(fallback) < len(problem.blocks)
            else "residual (no pre-trigger)"
        )
    )
    return n_eff, (rho_sum / rows if rows else 0.0), source


def collinearity(X: np.ndarray, names: list[str]) -> tuple[float, list[str], list[str]]:
    """Collinearity index and the parameters of its weakest direction.

    Returns
    -------
    gamma : float
        ``1 / sqrt(min eig(S'S))``, S the columns of X scaled to unit length (inf
        when a column is zero).
    weak : list of str
        Parameters with a large share of the weakest direction when gamma exceeds
        :data:`GAMMA_LIMIT`.
    insensitive : list of str
        Parameters the residuals do not depend on at all.
    """
    if X.shape[1] == 0:
        return 1.0, [], []
    norms = np.linalg.norm(X, axis=0)
    insensitive = [n for n, v in zip(names, norms) if not v > 0]
    if insensitive:
        return math.inf, list(insensitive), list(insensitive)
    S = X / norms
    evals, evecs = np.linalg.eigh(S.T @ S)
    lam = max(float(evals[0]), 0.0)
    gamma = math.inf if lam == 0 else 1.0 / math.sqrt(lam)
    weak = []
    if gamma > GAMMA_LIMIT:
        v = np.abs(evecs[:, 0])
        order = np.argsort(-v)
        weak = [names[i] for i in order if v[i] >= 0.25]
    return gamma, weak, []


@dataclasses.dataclass
class FittedParameter:
    """One fitted vector entry."""

    key: str
    name: str
    run_id: str | None
    initial: float
    value: float
    stderr: float | None
    unit: str
    bounds: tuple[float, float]
    at_bound: str | None = None  # "lower" / "upper" / None
    identifiable: bool = True

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["bounds"] = [None if not math.isfinite(b) else b for b in self.bounds]
        return d


@dataclasses.dataclass
class CalibrationResult:
    """What a calibration found, and how far to trust it.

    Attributes
    ----------
    problem : FitProblem
        The problem as fitted (starting values).
    parameters : list of FittedParameter
        The free entries.
    values : dict
        Every vector entry (free and fixed) at the solution.
    cost_before, cost_after : float
        Weighted SSE ``r'r`` at the start and at the solution.
    n, n_eff, rho, s2 : float
        Residual count, effective sample size, lag-1 autocorrelation, residual variance.
    covariance, correlation : ndarray
        Of the free entries (standard errors inflated by sqrt(n / n_eff)).
    gamma : float
        Collinearity index of the fitted set.
    not_identifiable, at_bound : list of str
    converged : bool
    status : str
    n_simulations : int
        Single-run simulations this calibration asked for (cache hits excluded).
    warnings : list of str
    jacobian : ndarray
        X = W^(1/2) df/dth at the solution (n x p), reused by the diagnosis.
    residual : ndarray
        r at the solution.
    scores_before, scores_after : list of dict
        Per run and target (see :func:`correlate.calibrate.scores.block_scores`).
    runs_before, runs_after : dict of run id to Run
        The simulated runs at the start and at the solution.
    """

    problem: FitProblem
    parameters: list[FittedParameter]
    values: dict[str, float]
    cost_before: float
    cost_after: float
    n: int
    n_eff: float
    rho: float
    s2: float
    covariance: np.ndarray
    correlation: np.ndarray
    gamma: float
    not_identifiable: list[str]
    at_bound: list[str]
    converged: bool
    status: str
    n_simulations: int
    n_evaluations: int
    elapsed: float
    warnings: list[str]
    jacobian: np.ndarray
    residual: np.ndarray
    scores_before: list[dict]
    scores_after: list[dict]
    runs_before: dict
    runs_after: dict
    rho_noise: float = 0.0
    n_eff_source: str = "pre-trigger noise"
    structured_misfit: bool = False

    @property
    def approximate(self) -> bool:
        """Standard errors are approximate (structured misfit, unknown noise correlation with correlated
        residuals, or a parameter at a bound)."""
        unknown = self.n_eff_source.startswith("residual") and self.rho > RHO_APPROXIMATE
        return self.structured_misfit or unknown or bool(self.at_bound)

    @property
    def improvement(self) -> float:
        """Fraction of the weighted SSE removed by the fit."""
        return 1.0 - self.cost_after / self.cost_before if self.cost_before > 0 else 0.0

    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.parameters]

    def fitted_problem(self) -> FitProblem:
        """The problem with the fitted values as starting values."""
        return self.problem.with_values(self.values)

    def comparison(self, when: str = "after"):
        """``correlate.metrics.compare`` of every run (measured vs simulated), when that package exists."""
        from ..metrics import compare  # optional dependency

        runs = self.runs_after if when == "after" else self.runs_before
        return {rid: compare(self.problem.measured[rid], runs[rid]) for rid in self.problem.run_ids}

    def to_dict(self) -> dict:
        def fin(v):
            return None if v is None or not math.isfinite(v) else float(v)

        return {
            "parameters": [p.to_dict() for p in self.parameters],
            "values": {k: float(v) for k, v in self.values.items()},
            "cost_before": float(self.cost_before),
            "cost_after": float(self.cost_after),
            "improvement": float(self.improvement),
            "n": int(self.n),
            "n_eff": float(self.n_eff),
            "rho": float(self.rho),
            "s2": fin(self.s2),
            "rho_noise": float(self.rho_noise),
            "n_eff_source": self.n_eff_source,
            "structured_misfit": bool(self.structured_misfit),
            "correlation": [[fin(v) for v in row] for row in self.correlation],
            "gamma": fin(self.gamma),
            "not_identifiable": list(self.not_identifiable),
            "at_bound": list(self.at_bound),
            "approximate": bool(self.approximate),
            "converged": bool(self.converged),
            "status": self.status,
            "n_simulations": int(self.n_simulations),
            "elapsed_s": float(self.elapsed),
            "warnings": list(self.warnings),
            "scores_before": self.scores_before,
            "scores_after": self.scores_after,
            "summary_before": summarise_scores(self.scores_before),
            "summary_after": summarise_scores(self.scores_after),
        }

    def __str__(self) -> str:
        lines = [
            f"Calibration of {len(self.parameters)} parameter(s) on {len(self.problem.run_ids)} run(s) "
            f"({self.n} residuals)"
        ]
        lines.append(
            f"  status: {'converged' if self.converged else 'NOT CONVERGED'} ({self.status}); "
            f"{self.n_simulations} simulations, {self.elapsed:.1f} s"
        )
        lines.append(
            f"  weighted SSE: {self.cost_before:.4g} -> {self.cost_after:.4g} ({100 * self.improvement:.1f} % lower)"
        )
        approx = " (approximate)" if self.approximate else ""
        lines.append(
            f"  effective sample size {self.n_eff:.0f} of {self.n} (from the {self.n_eff_source}; noise "
            f"lag-1 rho {self.rho_noise:.3f}); residual lag-1 rho {self.rho:.3f}"
            + (" (structured misfit)" if self.structured_misfit else "")
        )
        lines.append(f"  {'parameter':<28s} {'start':>11s} {'fitted':>11s} {'std. error' + approx:>24s}  unit")
        for p in self.parameters:
            se = "n/a" if p.stderr is None or not math.isfinite(p.stderr) else f"{p.stderr:.3g}"
            flags = []
            if p.at_bound:
                flags.append(f"at {p.at_bound} bound")
            if not p.identifiable:
                flags.append("not identifiable")
            lines.append(
                f"  {p.key:<28s} {p.initial:>11.4g} {p.value:>11.4g} {se:>24s}  {p.unit}"
                + (f"   [{', '.join(flags)}]" if flags else "")
            )
        lines.append(
            f"  collinearity index gamma = {self.gamma:.3g}"
            + (
                " -> not identifiable: " + ", ".join(self.not_identifiable)
                if self.not_identifiable
                else " (identifiable)"
            )
        )
        k = len(self.parameters)
        for i in range(k):
            for j in range(i + 1, k):
                c = self.correlation[i, j]
                if math.isfinite(c) and abs(c) > 0.9:
                    lines.append(
                        f"  strongly correlated: {self.parameters[i].key} ~ {self.parameters[j].key} (r = {c:+.3f})"
                    )
        for w in self.warnings:
            lines.append(f"  WARNING: {w}")
        return "\n".join(lines)


class _Abort(Exception):
    pass


def _fd_steps(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, scales: np.ndarray, rel: float) -> np.ndarray:
    h = rel * scales
    back = x + h > upper
    h = np.where(back, -h, h)
    # neither direction fits: shrink to the room there is
    room = np.maximum(upper - x, x - lower)
    h = np.where(np.abs(h) > room, np.sign(h) * 0.5 * room, h)
    return h


@few_blas_threads  # tall least-squares matrices: BLAS threads only spin (correlate/calibrate/blas.py)
def calibrate(
    problem: FitProblem,
    *,
    max_nfev: int | None = None,
    diff_step: float = DIFF_STEP,
    ftol: float = 1e-6,
    xtol: float = 1e-6,
    gtol: float = 1e-8,
    scores: bool = True,
    progress: Progress | None = None,
    jacobian0: np.ndarray | None = None,
) -> CalibrationResult:
    """Fit the free parameters of ``problem`` by weighted least squares.

    Parameters
    ----------
    problem : FitProblem
    max_nfev : int, optional
        Most residual evaluations (Jacobians excluded); default ``30 + 15 p``.
        Reaching it leaves ``converged`` False with a warning.
    diff_step : float
        Finite-difference step as a fraction of each parameter's scale.
    ftol, xtol, gtol : float
        Tolerances of ``scipy.optimize.least_squares``.
    scores : bool
        Compute per run and target scores (ISO/TS 18571 when available) before and after.
    progress : callable, optional
        ``progress(done, total, message)`` after every evaluation.
    jacobian0 : ndarray, optional
        Sensitivities ``X = -dr/dx`` (n x p, columns in ``problem.free_keys`` order) to take as the
        first Jacobian, at the start, instead of finite differences there (a refit's, from the
        calibration and the screen).  Later Jacobians and the one at the solution are computed.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ParameterError
        When a starting value lies outside its bounds (raised by FitParameter) or
        no parameter is free.
    CorrelateError
        When the first simulation fails (later failures stop the fit with a warning).
    """
    progress = progress or _no_progress
    t_start = _time.perf_counter()
    sims_start = problem.n_simulations
    keys = problem.free_keys
    p = len(keys)
    if p == 0:
        raise ParameterError("no parameter is free", field="parameters", expected="at least one free parameter")
    x0 = problem.x0
    ps = problem.parameter_set
    if max_nfev is None:
        max_nfev = 30 + 15 * p

    progress(0, max_nfev, "simulating the starting point")
    runs_before = problem.simulate(problem.values(x0))
    r_before = problem.residual_from_runs(runs_before)
    cost_before = float(r_before @ r_before)
    if jacobian0 is not None and np.shape(jacobian0) != (problem.n, p):
        raise ParameterError(
            f"jacobian0 has shape {np.shape(jacobian0)}",
            field="parameter 'jacobian0'",
            expected=f"({problem.n}, {p}): residuals x free parameters",
        )
    fit = _least_squares(problem, cost_before, max_nfev, diff_step, (ftol, xtol, gtol), progress, jacobian0)
    notes = list(fit.notes)
    values = problem.values(fit.x)
    runs_after = problem.simulate(values)
    r = problem.residual_from_runs(runs_after)
    cost_after = float(r @ r)
    if fit.jac is not None and np.array_equal(fit.jac_x, fit.x):
        X = fit.jac
    else:
        try:
            X = problem.sensitivities(values, keys, _fd_steps(fit.x, ps.lower, ps.upper, ps.scales, diff_step), r0=r)
        except CorrelateError as exc:
            X = np.full((problem.n, p), np.nan)
            notes.append(f"the sensitivities at the solution could not be computed: {exc}")
    unc = _uncertainty(problem, r, X, cost_after)
    fitted, at_bound = _fitted_parameters(problem, fit.x, fit.active, unc.sd, unc.weak)
    notes += _trust_notes(unc, at_bound)
    notes.extend(w for w in problem.warnings if w not in notes)
    for w in notes:
        if "did not converge" in w or "stopped" in w:
            warnings.warn(w, CorrelateWarning, stacklevel=2)
    sb = block_scores(problem, runs_before) if scores else []
    sa = block_scores(problem, runs_after) if scores else []
    progress(max_nfev, max_nfev, "calibration done")
    return CalibrationResult(
        problem=problem,
        parameters=fitted,
        values=values,
        cost_before=cost_before,
        cost_after=cost_after,
        n=problem.n,
        n_eff=unc.n_eff,
        rho=unc.rho,
        s2=unc.s2,
        covariance=unc.cov,
        correlation=unc.corr,
        gamma=unc.gamma,
        not_identifiable=unc.weak,
        at_bound=at_bound,
        converged=fit.converged,
        status=fit.status,
        n_simulations=problem.n_simulations - sims_start,
        n_evaluations=fit.nfev,
        elapsed=_time.perf_counter() - t_start,
        warnings=notes,
        jacobian=X,
        residual=r,
        scores_before=sb,
        scores_after=sa,
        runs_before=runs_before,
        runs_after=runs_after,
        rho_noise=unc.rho_noise,
        n_eff_source=unc.n_eff_source,
        structured_misfit=bool(unc.structured),
    )


@dataclasses.dataclass
class _Fit:
    """What the least-squares search returned."""

    x: np.ndarray
    converged: bool
    status: str
    active: np.ndarray
    notes: list[str]
    nfev: int
    jac_x: np.ndarray | None
    jac: np.ndarray | None


#: Trial points whose simulation fails that the search steps back from before it stops.
MAX_FAILED_TRIALS = 5


def _least_squares(
    problem: FitProblem, cost_before: float, max_nfev: int, diff_step: float, tols, progress, jacobian0=None
) -> _Fit:
    """``scipy.optimize.least_squares`` (trf, bounds) on the noise-weighted residuals, finite-difference
    Jacobians.

    A trial point whose simulation fails (a solver that diverges where a long step landed) is given
    a cost far above the best one, so that the trust region rejects the step and shrinks, as it does
    for any step that does not lower the cost: the search steps back towards the point it came from
    instead of ending there.  After :data:`MAX_FAILED_TRIALS` such points, or when a Jacobian's
    small steps fail, the search stops at the best point found.
    """
    ps = problem.parameter_set
    keys = problem.free_keys
    x0 = problem.x0
    state = {
        "nfev": 0,
        "best_x": x0.copy(),
        "best_cost": cost_before,
        "jac_x": None,
        "jac": None,
        "error": None,
        "failed": [],
    }
    state["jac0"] = None if jacobian0 is None else np.asarray(jacobian0, dtype=float)
    n_res = problem.n

    def fun(x):
        try:
            r = problem.residual_x(x)
        except CorrelateError as exc:
            state["failed"].append(exc)
            if len(state["failed"]) > MAX_FAILED_TRIALS:
                state["error"] = exc
                raise _Abort() from exc
            # a residual of uniform size whose cost is 100 times the best: a rejected step
            return np.full(n_res, np.sqrt((100.0 * state["best_cost"] + 1.0) / max(n_res, 1)))
        c = float(r @ r)
        state["nfev"] += 1
        if c < state["best_cost"]:
            state["best_cost"], state["best_x"] = c, np.array(x, dtype=float)
        progress(min(state["nfev"], max_nfev), max_nfev, f"evaluation {state['nfev']}: weighted SSE {c:.4g}")
        return r

    def jac(x, *args):
        if state["jac0"] is not None and np.array_equal(x, x0):
            X0, state["jac0"] = state["jac0"], None  # once: the start's, given
            return -X0
        h = _fd_steps(np.asarray(x, dtype=float), ps.lower, ps.upper, ps.scales, diff_step)
        try:
            X = problem.sensitivities(problem.values(x), keys, h)
        except CorrelateError as exc:
            state["error"] = exc
            raise _Abort() from exc
        state["jac_x"], state["jac"] = np.array(x, dtype=float), X
        return -X

    ftol, xtol, gtol = tols
    notes: list[str] = []

    def stepped_back() -> None:
        failed = [e for e in state["failed"] if e is not state["error"]]
        if failed:
            notes.append(
                f"{len(failed)} trial point(s) could not be simulated and the search stepped back from them "
                f"(first: {failed[0]})"
            )

    try:
        res = least_squares(
            fun,
            x0,
            jac=jac,
            bounds=(ps.lower, ps.upper),
            method="trf",
            x_scale=ps.scales,
            ftol=ftol,
            xtol=xtol,
            gtol=gtol,
            max_nfev=max_nfev,
        )
    except _Abort:
        stepped_back()
        notes.append(f"the fit stopped because a simulation failed: {state['error']}; the values are the best found")
        return _Fit(
            state["best_x"],
            False,
            f"stopped: a simulation failed ({state['error']})",
            np.zeros(len(keys), dtype=int),
            notes,
            state["nfev"],
            state["jac_x"],
            state["jac"],
        )
    stepped_back()
    converged = bool(res.status > 0)
    if not converged:
        notes.append(
            f"the fit did not converge within {max_nfev} evaluations ({res.message}); the values are the "
            "best found, not a minimum"
        )
    return _Fit(
        np.asarray(res.x, dtype=float),
        converged,
        str(res.message),
        np.asarray(res.active_mask),
        notes,
        state["nfev"],
        state["jac_x"],
        state["jac"],
    )


@dataclasses.dataclass
class _Uncertainty:
    """Residual statistics and the parameter covariance at the solution."""

    n: int
    s2: float
    rho: float
    n_eff: float
    rho_noise: float
    n_eff_source: str
    inflate: float
    structured: bool
    cov: np.ndarray
    sd: np.ndarray
    corr: np.ndarray
    gamma: float
    weak: list[str]
    insensitive: list[str]


def _uncertainty(problem: FitProblem, r: np.ndarray, X: np.ndarray, cost_after: float) -> _Uncertainty:
    """Covariance s2 (X'X)^-1 inflated by n / n_eff (noise effective sample size), collinearity."""
    n, p = problem.n, X.shape[1]
    dof = n - p
    s2 = cost_after / dof if dof > 0 else math.nan
    rho = lag1_autocorrelation(problem, r)
    n_eff, rho_noise, n_eff_source = noise_effective_size(problem, r)
    structured = _ar1_time(rho) > INADEQUACY_RATIO * _ar1_time(max(rho_noise, 0.0))
    finite_X = bool(np.all(np.isfinite(X)))
    if finite_X and math.isfinite(s2):
        cov = s2 * np.linalg.pinv(X.T @ X) * (n / n_eff)
    else:
        cov = np.full((p, p), np.nan)
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = np.nan
    gamma, weak, insensitive = collinearity(X, problem.free_keys) if finite_X else (math.nan, [], [])
    return _Uncertainty(
        n,
        s2,
        rho,
        n_eff,
        rho_noise,
        n_eff_source,
        math.sqrt(n / n_eff),
        structured,
        cov,
        sd,
        corr,
        gamma,
        weak,
        insensitive,
    )


def _fitted_parameters(
    problem: FitProblem, x_hat: np.ndarray, active: np.ndarray, sd: np.ndarray, weak: list[str]
) -> tuple[list[FittedParameter], list[str]]:
    """The free entries at the solution, with standard errors, and those at a bound."""
    ps = problem.parameter_set
    fitted, at_bound = [], []
    for i, e in enumerate(ps.free):
        tol = 1e-6 * ps.scales[i]
        side = None
        if active[i] < 0 or x_hat[i] - ps.lower[i] <= tol:
            side = "lower"
        elif active[i] > 0 or ps.upper[i] - x_hat[i] <= tol:
            side = "upper"
        if side:
            at_bound.append(e.key)
        fitted.append(
            FittedParameter(
                e.key,
                e.name,
                e.run_id,
                e.value,
                float(x_hat[i]),
                float(sd[i]) if math.isfinite(sd[i]) else None,
                e.parameter.unit,
                e.parameter.bounds,
                side,
                e.key not in weak,
            )
        )
    return fitted, at_bound


def _trust_notes(unc: _Uncertainty, at_bound: list[str]) -> list[str]:
    """What limits the trust in the fitted values: identifiability, bounds, correlated residuals."""
    notes = []
    if unc.weak:
        notes.append(
            f"not identifiable (collinearity index {unc.gamma:.3g} > {GAMMA_LIMIT:g}): "
            + ", ".join(unc.weak)
            + (" (no effect on the residuals)" if unc.insensitive else "")
        )
    if at_bound:
        notes.append("at a bound (standard error not meaningful): " + ", ".join(at_bound))
    if unc.n_eff_source.startswith("residual"):
        if unc.rho > RHO_APPROXIMATE:
            notes.append(
                f"residuals are autocorrelated (lag-1 rho = {unc.rho:.2f}) and the noise correlation is "
                f"unknown ({unc.n_eff_source}): standard errors are approximate, inflated by {unc.inflate:.2f} "
                f"for an effective sample size of {unc.n_eff:.0f}"
            )
    elif unc.structured:
        notes.append(
            f"the residual is much more correlated than the measurement noise (lag-1 rho {unc.rho:.3f} "
            f"against {unc.rho_noise:.3f} in the pre-trigger): structured misfit, the model lacks something; "
            f"the standard errors (noise n_eff {unc.n_eff:.0f} of {unc.n}) are approximate lower bounds"
        )
    return notes


def evaluate(problem: FitProblem, values: Mapping[str, float] | None = None, *, scores: bool = True) -> dict:
    """Weighted SSE and per-target scores of a problem at given values (no fit)."""
    runs = problem.simulate(values)
    r = problem.residual_from_runs(runs)
    rows = block_scores(problem, runs) if scores else []
    return {"sse": float(r @ r), "scores": rows, "runs": runs, "residual": r}
