"""Which effect is missing: screen every candidate, refit the admissible ones, decide on the refits.

1. :func:`correlate.diagnose.score_test.screen` ranks every candidate by the
   projected score test.  The screen ranks; it never vetoes.
2. Candidates whose first-order sensitivity at their off value is nearly zero
   (a lag whose time constant starts at 0, a threshold) are also probed with a
   finite step: the error with the effect at its typical size.
3. Every candidate admissible by either test is refitted with the model's own
   free parameters free too (up to :data:`MAX_REFITS`, best first).
4. A refit is **accepted** when all of these hold (docs/calibration.md):

   - significant by the likelihood ratio on the effective sample size,
     ``LR = n_eff ln(SSE_0 / SSE_1)``, p < :data:`ALPHA` (chi2(q); for one
     bounded parameter the 50:50 mixture of chi2_0 and chi2_1);
   - BIC clearly lower: ``dBIC = n_eff ln(SSE_1/SSE_0) + q ln(n_eff)`` <
     :data:`BIC_MARGIN`;
   - the weighted SSE falls by at least :data:`MIN_DROP`;
   - consistent across runs: at least half the runs improve, and the error the
     runs that get worse gain is at most :data:`RUN_WORSE` of what the others
     lose (a library form that differs from the truth may cost a run a little;
     an effect that buys one run at the others' expense is not accepted);
   - the held-out runs (role validate), predicted with the refit, improve;
   - the effect parameter moved off its off value and did not run to the far
     bound of its plausible range (a form forced onto a misfit it does not fit).
5. The verdict weighs the best accepted refit against the *structured* misfit,
   the excess of the weighted SSE over what the noise explains (``SSE - n``):

   ==================  ========================================================
   ``missing_effect``  it removes at least :data:`EXPLAINED_FULL` of the excess and
                       leaves what the noise explains: chi2/n after it at most
                       :data:`STRUCTURED_CHI2`, or at least :data:`EXPLAINED_CLEAN`
                       of the excess removed (what remains is its form difference),
                       and no measured value pulled beyond :data:`PULL_LIMIT`
   ``partial``         it removes :data:`EXPLAINED_PARTIAL` to EXPLAINED_FULL, or
                       more but leaves structure (``leaves_structure``: a second
                       missing effect, or a library form unlike the physics; the
                       loop adds it on trial, :meth:`correlate.study.Study.run_loop`)
   ``not_in_library``  it removes less, or nothing is accepted while the misfit
                       stays far above the noise (chi2/n > :data:`STRUCTURED_CHI2`)
                       or measured parameters are pulled far from their
                       measurements
   ``tie``             two accepted look-alikes within :data:`TIE_SSE`, or screen look-alikes
                       whose refits the likelihood ratio does not separate
   ``instrument``      the best is an instrument candidate (a sensor lag, an
                       offset) that removes at least EXPLAINED_FULL: not physics
   ``none``            nothing accepted, the misfit is what the noise explains
   ==================  ========================================================
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy import stats

from ..calibrate.blas import few_blas_threads
from ..calibrate.calibration import CalibrationResult, calibrate
from ..calibrate.candidates import EffectCandidate
from ..calibrate.failure_map import failure_map
from ..calibrate.problem import FitProblem, simulate_together
from ..errors import CorrelateError
from .score_test import WRONG_SIGN, WRONG_SIGN_BUT_REFIT, Screen, screen
from .signatures import separation

ALPHA = 1e-3
BIC_MARGIN = -10.0
MIN_DROP = 0.10
TIE_SSE = 0.05
#: The runs a refit makes worse may gain at most this share of the error the other runs lose.
RUN_WORSE = 0.25
#: Shares of the structured misfit (SSE - n) the best effect must remove for "missing_effect" / "partial".
EXPLAINED_FULL = 0.5
EXPLAINED_PARTIAL = 0.2
#: chi2 per residual above which a misfit nothing explains is "not in the library" rather than noise.
STRUCTURED_CHI2 = 2.0
#: Share of the structured misfit a named effect must remove when its refit leaves chi2/n above
#: STRUCTURED_CHI2: the right effect in a slightly different form leaves a few per cent of a large
#: misfit (its form difference); a library form that only resembles the physics leaves more.
EXPLAINED_CLEAN = 0.9
#: Pull of a measured parameter (|fitted - measured| / uncertainty) that counts as evidence.
PULL_LIMIT = 3.0
#: Evaluation budget of a refit: this plus 5 per free parameter (Jacobians not counted).
REFIT_NFEV = 10
#: Halvings of a refit's starting step while it is worse than the calibrated model without the effect.
START_HALVINGS = 3
#: Relative fall of the weighted SSE at which a refit stops.
REFIT_FTOL = 1e-4
#: At most this many candidates are refitted (best first by the screen and the finite-step probe).
MAX_REFITS = 12
NO_EFFECT = "no missing effect found at this noise level"
VERDICT_KINDS = ("missing_effect", "partial", "not_in_library", "tie", "instrument", "none")


@dataclasses.dataclass
class Refit:
    """A candidate refitted together with the model's own parameters, and the judgement of it."""

    name: str
    calibration: CalibrationResult | None
    sse_before: float
    sse_after: float
    drop_fraction: float
    delta_bic: float
    delta_aic: float
    fitted: dict[str, float]
    accepted: bool
    reasons: list[str]
    error: str | None = None
    kind: str = "physics"
    lr_p_value: float = 1.0
    run_change: dict[str, float] = dataclasses.field(default_factory=dict)  # run -> change of its weighted SSE
    validation: dict | None = None  # {"before": sse, "after": sse} of the held-out runs
    pulls: dict[str, float] = dataclasses.field(default_factory=dict)  # measured parameter -> pull after

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "sse_before": self.sse_before,
            "sse_after": self.sse_after,
            "drop_fraction": self.drop_fraction,
            "delta_bic": self.delta_bic,
            "delta_aic": self.delta_aic,
            "lr_p_value": self.lr_p_value,
            "run_change": self.run_change,
            "validation": self.validation,
            "pulls": self.pulls,
            "fitted": self.fitted,
            "accepted": self.accepted,
            "reasons": self.reasons,
            "error": self.error,
            "converged": None if self.calibration is None else self.calibration.converged,
            "stderr": {}
            if self.calibration is None
            else {p.key: p.stderr for p in self.calibration.parameters if p.key in self.fitted},
        }


@dataclasses.dataclass
class Misfit:
    """What the calibrated model leaves: noise, structure, and pulled measured parameters.

    Attributes
    ----------
    sse, n, n_eff : float
        Weighted SSE of the calibrated model, residual count, effective sample size.
    structured : bool
        The residual is much more correlated than the measurement noise.
    pulls : dict
        Measured parameter (``config.impact.speed[drop01]``) -> (fitted - measured) / uncertainty.
    where : list of dict
        The worst cells of the failure map (run, target, phase, sign, share).
    """

    sse: float
    n: int
    n_eff: float
    structured: bool
    pulls: dict[str, float]
    where: list[dict]

    @property
    def chi2(self) -> float:
        """Weighted SSE per residual (1 when the noise explains the misfit)."""
        return self.sse / self.n if self.n else math.nan

    @property
    def excess(self) -> float:
        """The structured part of the misfit: SSE beyond what the noise explains (>= a tiny floor)."""
        return max(self.sse - self.n, 1e-12 * max(self.sse, 1.0))

    def explained_by(self, sse_after: float) -> float:
        """Share of the excess that a model with weighted SSE ``sse_after`` removes."""
        return max(0.0, min(1.0, (self.sse - sse_after) / self.excess))

    @property
    def pulled(self) -> dict[str, float]:
        return {k: v for k, v in self.pulls.items() if abs(v) > PULL_LIMIT}

    def to_dict(self) -> dict:
        return {
            "sse": self.sse,
            "n": self.n,
            "n_eff": self.n_eff,
            "chi2_per_n": self.chi2,
            "excess": self.excess,
            "structured": self.structured,
            "pulls": self.pulls,
            "where": self.where,
        }


@dataclasses.dataclass
class Diagnosis:
    """The verdict on which effect is missing."""

    screen: Screen
    refits: list[Refit]
    accepted: str | None
    tie: list[str]
    also: list[str]
    verdict: str
    explanation: str
    n_simulations: int
    elapsed: float = 0.0
    kind: str = "none"
    effects: list[str] = dataclasses.field(default_factory=list)
    explained_fraction: float | None = None
    misfit: Misfit | None = None
    probes: dict[str, float] = dataclasses.field(default_factory=dict)
    #: The best candidate removes most of the structured misfit but leaves more than the noise explains
    #: (a ``partial`` verdict): a second missing effect, or a library form unlike the physics.
    leaves_structure: bool = False

    @property
    def best(self) -> Refit | None:
        for r in self.refits:
            if r.name == self.accepted:
                return r
        return None

    def to_dict(self) -> dict:
        return {
            "screen": self.screen.to_dict(),
            "refits": [r.to_dict() for r in self.refits],
            "accepted": self.accepted,
            "tie": self.tie,
            "also": self.also,
            "verdict": self.verdict,
            "verdict_kind": self.kind,
            "effects": list(self.effects),
            "explained_fraction": self.explained_fraction,
            "leaves_structure": self.leaves_structure,
            "misfit": None if self.misfit is None else self.misfit.to_dict(),
            "finite_step_probes": self.probes,
            "explanation": self.explanation,
            "n_simulations": self.n_simulations,
            "elapsed_s": self.elapsed,
            "thresholds": {
                "alpha": ALPHA,
                "bic_margin": BIC_MARGIN,
                "min_drop": MIN_DROP,
                "tie_sse": TIE_SSE,
                "run_worse": RUN_WORSE,
                "explained_full": EXPLAINED_FULL,
                "explained_partial": EXPLAINED_PARTIAL,
                "structured_chi2": STRUCTURED_CHI2,
                "explained_clean": EXPLAINED_CLEAN,
                "pull_limit": PULL_LIMIT,
            },
        }

    def __str__(self) -> str:
        lines = [str(self.screen), "Refits (model parameters free):"]
        for r in self.refits:
            if r.error:
                lines.append(f"  {r.name:<24s} failed: {r.error}")
                continue
            vals = ", ".join(f"{k} = {v:.4g}" for k, v in r.fitted.items())
            lines.append(
                f"  {r.name:<24s} SSE {r.sse_before:.4g} -> {r.sse_after:.4g} "
                f"({100 * r.drop_fraction:.1f} % lower), dBIC {r.delta_bic:+.1f}; {vals}"
                + ("  ACCEPTED" if r.accepted else f"  not accepted: {'; '.join(r.reasons)}")
            )
        if self.misfit is not None:
            m = self.misfit
            lines.append(
                f"Misfit of the calibrated model: chi2/n = {m.chi2:.2f} (n = {m.n}, n_eff = {m.n_eff:.0f})"
                + (", structured" if m.structured else "")
            )
            for k, v in m.pulled.items():
                lines.append(f"  measured parameter {k} pulled {v:+.1f} sigma from its measurement")
        lines.append(f"Verdict ({self.kind}): {self.verdict}")
        if self.explanation:
            lines.append(f"Why: {self.explanation}")
        lines.append(f"({self.n_simulations} simulations, {self.elapsed:.1f} s)")
        return "\n".join(lines)


def _start_values(cand: EffectCandidate, step: dict[str, float]) -> dict[str, float]:
    out = {}
    for q in cand.parameters:
        v = q.off_value + step.get(q.name, 0.0)
        lo, hi = q.bounds
        # start inside the admissible range: a GN step that overshoots is halved back into it
        if not lo <= v <= hi:
            v = min(max(v, lo + 0.5 * (q.off_value - lo)), hi - 0.5 * (hi - q.off_value))
        if v == q.off_value:
            d = cand.direction(q)
            v = q.off_value + (d if d != 0 else 1) * 0.1 * q.scale
        out[q.name] = v
    return out


#: Sizes of the finite-step probe, in units of each parameter's scale (its typical size).
PROBE_SIZES = (0.3, 1.0, 3.0)
#: A candidate whose screen or probe promises less than this share of the best refit's drop is not refitted.
PRUNE = 0.3


def _trial_values(cand: EffectCandidate, size: float = 1.0) -> dict[str, float]:
    """The candidate at ``size`` times its typical size into its admissible range."""
    out = {}
    for q in cand.parameters:
        d = cand.direction(q)
        v = q.off_value + (d if d != 0 else 1) * size * q.scale
        lo, hi = q.bounds
        out[q.name] = min(max(v, lo), hi)
    return out


def run_sse(problem: FitProblem, r: np.ndarray) -> dict[str, float]:
    """Weighted SSE of each run's blocks (channels and scalars)."""
    out: dict[str, float] = {}
    for b in problem.blocks:
        rb = r[b.rows]
        out[b.run_id] = out.get(b.run_id, 0.0) + float(rb @ rb)
    return out


def pulls_of(problem: FitProblem, r: np.ndarray) -> dict[str, float]:
    """Measured parameter -> (fitted - measured) / uncertainty, from the prior rows (``prior:<name>``).

    A prior row's weighted residual is (measured - fitted) / uncertainty, so the pull is its negative.
    """
    out = {}
    for b in problem.blocks:
        if b.is_scalar and b.name.startswith("prior:"):
            out[f"{b.name[len('prior:') :]}[{b.run_id}]"] = -float(r[b.rows][0])
    return out


def _lr_p_value(n_eff: float, sse0: float, sse1: float, cand: EffectCandidate) -> float:
    """Likelihood-ratio p-value of a refit on the effective sample size."""
    lr = n_eff * math.log(max(sse0, 1e-300) / max(sse1, 1e-300))
    if lr <= 0:
        return 1.0
    q = len(cand.parameters)
    if q == 1 and cand.direction(cand.parameters[0]) != 0:
        return float(0.5 * stats.chi2.sf(lr, 1))  # bounded at its off value: 50:50 chi2_0 / chi2_1
    return float(stats.chi2.sf(lr, q))


def refit(
    problem: FitProblem,
    calibration: CalibrationResult,
    cand: EffectCandidate,
    step: dict[str, float],
    p_value: float | None = None,
    *,
    n_eff: float,
    max_nfev: int | None = None,
    progress=None,
    validate: Callable[[Mapping[str, float]], float] | None = None,
    validation_before: float | None = None,
    model_step: Mapping[str, float] | None = None,
    sensitivity: np.ndarray | None = None,
) -> Refit:
    """Refit one candidate with the model's own parameters free and judge it.

    Parameters
    ----------
    step : dict
        Where the candidate starts: its Gauss-Newton step from the off value (or a trial size).
    model_step : dict, optional
        Where the model's free parameters start, as changes from the calibrated values (the
        screen's linearised step, :attr:`CandidateScore.model_step`); default: calibrated.
    sensitivity : ndarray, optional
        The candidate's sensitivities at its off value (:attr:`CandidateScore.sensitivity`): with the
        calibration's Jacobian they are the refit's first Jacobian, which saves its finite differences.
    p_value : float, optional
        The screen's p-value, kept for the record; the screen never vetoes a refit.
    validate : callable, optional
        ``validate(values) -> weighted SSE`` of the held-out runs predicted with ``values``.
    validation_before : float, optional
        That SSE for the calibrated model without the candidate.
    """
    sse0 = calibration.cost_after
    ext = _start_problem(problem, calibration, cand, step, model_step or {})
    for _ in range(START_HALVINGS):
        # a linearised step that lands worse than the calibrated model without the effect
        # overshot (a strongly nonlinear effect): half of it, before any Jacobian is spent there
        try:
            if ext.sse() <= sse0:
                break
        except CorrelateError:
            break  # the calibration below reports it
        step = {k: 0.5 * v for k, v in step.items()}
        model_step = {k: 0.5 * v for k, v in (model_step or {}).items()}
        ext = _start_problem(problem, calibration, cand, step, model_step)
    if max_nfev is None:  # it starts at the calibrated point and the screen's step: near its optimum
        max_nfev = REFIT_NFEV + 5 * len(ext.free_keys)
    try:
        cal = calibrate(
            ext,
            max_nfev=max_nfev,
            ftol=REFIT_FTOL,
            scores=False,
            progress=progress,
            jacobian0=_start_jacobian(ext, problem, calibration, cand, sensitivity),
        )
    except CorrelateError as exc:
        return Refit(cand.name, None, sse0, math.nan, 0.0, math.inf, math.inf, {}, False, [str(exc)], error=str(exc))
    sse1 = min(cal.cost_after, cal.cost_before)
    q = len(cand.parameters)
    ratio = sse1 / sse0 if sse0 > 0 else 1.0
    dbic = n_eff * math.log(max(ratio, 1e-300)) + q * math.log(max(n_eff, 2.0))
    daic = n_eff * math.log(max(ratio, 1e-300)) + 2 * q
    fitted = {k: cal.values[k] for k in cand.names}
    lr_p = _lr_p_value(n_eff, sse0, sse1, cand)
    before, after = run_sse(problem, calibration.residual), run_sse(ext, cal.residual)
    change = {rid: after[rid] - before[rid] for rid in before}
    val = None
    if validate is not None and validation_before is not None:
        try:
            val = {"before": validation_before, "after": float(validate(cal.values))}
        except CorrelateError as exc:
            val = {"before": validation_before, "after": math.nan, "error": str(exc)}
    reasons = _reasons(cand, cal, fitted, ratio, dbic, lr_p, change, val)
    return Refit(
        cand.name,
        cal,
        sse0,
        sse1,
        1 - ratio,
        dbic,
        daic,
        fitted,
        not reasons,
        reasons,
        kind=getattr(cand, "kind", "physics"),
        lr_p_value=lr_p,
        run_change=change,
        validation=val,
        pulls=pulls_of(ext, cal.residual),
    )


def _start_jacobian(ext: FitProblem, problem: FitProblem, calibration, cand, sensitivity) -> np.ndarray | None:
    """The refit's first Jacobian: the calibration's columns for the model's parameters and the
    screen's for the candidate's (both at the calibrated point, the candidate off); None when a
    free key of the refit has neither."""
    X = getattr(calibration, "jacobian", None)
    if sensitivity is None or X is None:
        return None
    X, Z = np.asarray(X, dtype=float), np.asarray(sensitivity, dtype=float)
    cols = {k: X[:, j] for j, k in enumerate(problem.free_keys) if j < X.shape[1]}
    cols.update({name: Z[:, j] for j, name in enumerate(cand.names) if j < Z.shape[1]})
    if any(k not in cols for k in ext.free_keys) or X.shape[0] != ext.n or Z.shape[0] != ext.n:
        return None
    out = np.column_stack([cols[k] for k in ext.free_keys])
    return out if np.all(np.isfinite(out)) else None


def _start_problem(problem, calibration, cand, step, model_step) -> FitProblem:
    """The refit's problem: the model's values moved by ``model_step``, the candidate free at ``step``."""
    start = _start_values(cand, step)
    params = [q.replace(value=start[q.name], free=True) for q in cand.parameters]
    return problem.with_values(_model_start(problem, calibration.values, model_step)).with_parameters(params)


def _model_start(problem: FitProblem, values: Mapping[str, float], step: Mapping[str, float]) -> dict[str, float]:
    """The calibrated ``values`` moved by ``step`` (free keys only), inside the bounds: a step
    that would cross a bound goes half way to it, as an effect's start does."""
    out = dict(values)
    ps = problem.parameter_set
    for k, lo, hi in zip(ps.keys, ps.lower, ps.upper):
        if k not in step or k not in out:
            continue
        v0 = out[k]
        v = v0 + step[k]
        if not lo <= v <= hi:
            v = min(max(v, lo + 0.5 * (v0 - lo)), hi - 0.5 * (hi - v0))
        out[k] = float(v)
    return out


def _reasons(cand, cal, fitted, ratio, dbic, lr_p, change, val) -> list[str]:
    """Why a refit is not accepted (empty: accepted)."""
    reasons = []
    if lr_p >= ALPHA:
        reasons.append(f"not significant by the likelihood ratio (p = {lr_p:.2g} >= {ALPHA:g})")
    if dbic >= BIC_MARGIN:
        reasons.append(f"BIC not clearly lower (dBIC = {dbic:+.1f} >= {BIC_MARGIN:g})")
    if 1 - ratio < MIN_DROP:
        reasons.append(f"error drop {100 * (1 - ratio):.1f} % < {100 * MIN_DROP:.0f} %")
    gained = sum(c for c in change.values() if c > 0)
    lost = -sum(c for c in change.values() if c < 0)
    better = [rid for rid, c in change.items() if c < 0]
    if len(change) > 1 and len(better) < math.ceil(len(change) / 2):
        reasons.append(f"better in only {len(better)} of {len(change)} runs")
    elif gained > RUN_WORSE * lost:
        worse = [rid for rid, c in change.items() if c > 0]
        reasons.append(
            "inconsistent across runs: " + ", ".join(worse) + f" gain {gained:.4g} of weighted error "
            f"against {lost:.4g} lost by the others"
        )
    if val is not None and not (val["after"] < val["before"]):
        reasons.append(f"the held-out runs do not improve (weighted SSE {val['before']:.4g} -> {val['after']:.4g})")
    moved = any(abs(fitted[p.name] - p.off_value) > 1e-3 * p.scale for p in cand.parameters)
    if not moved:
        reasons.append("the effect parameter went back to its off value")
    # an effect that runs to the far end of its plausible range is forcing a form that does not fit
    bounded = [
        p.name
        for p in cand.parameters
        for b in p.bounds
        if math.isfinite(b) and b != p.off_value and abs(fitted[p.name] - b) <= 1e-6 * max(p.scale, abs(b))
    ]
    if bounded:
        reasons.append("ran to the bound of its plausible range: " + ", ".join(bounded))
    # a refit stopped by its budget is not a reason to reject: its error is an upper bound of what the
    # effect can do, so the criteria above judge it conservatively
    return reasons


def probe(problem: FitProblem, calibration: CalibrationResult, cand: EffectCandidate) -> tuple[float, float]:
    """The finite-step probe: the largest fall of the error with the candidate at a few finite sizes.

    Screens effects whose sensitivity at the off value is nearly zero (a lag with
    time constant 0, a threshold), where the score test alone would miss them.
    :data:`PROBE_SIZES` simulations per run.  Returns ``(drop [weighted SSE], size)``;
    the drop is negative when every trial makes things worse.
    """
    ext, sets = _probe_sets(problem, calibration, cand)
    return _probe_drop(ext, sets, calibration)


def _probe_sets(problem: FitProblem, calibration: CalibrationResult, cand: EffectCandidate):
    """The problem with the candidate (fixed at its off value) and the probe's parameter sets."""
    ext = problem.with_values(calibration.values).with_parameters(cand.off_parameters(free=False))
    base = ext.values()
    return ext, [{**base, **_trial_values(cand, size)} for size in PROBE_SIZES]


def _probe_drop(ext: FitProblem, sets, calibration: CalibrationResult) -> tuple[float, float]:
    try:
        runs = ext.simulate_many(sets)
    except CorrelateError:
        return -math.inf, 1.0
    drops = []
    for size, r in zip(PROBE_SIZES, runs):
        res = ext.residual_from_runs(r)
        drops.append((float(calibration.cost_after - res @ res), size))
    return max(drops)


def _probe_all(problem: FitProblem, calibration: CalibrationResult, cands: Sequence[EffectCandidate]) -> dict:
    """:func:`probe` of every candidate, their simulations as one parallel batch: {name: (drop, size)}."""
    requests = [_probe_sets(problem, calibration, c) for c in cands]
    # into the shared cache, which the probes below read; when a candidate fails, each probe
    # simulates its own again and reports its own failure
    with contextlib.suppress(CorrelateError):
        simulate_together(requests)
    return {c.name: _probe_drop(ext, sets, calibration) for c, (ext, sets) in zip(cands, requests)}


def misfit_of(problem: FitProblem, calibration: CalibrationResult) -> Misfit:
    """The calibrated model's misfit, its structure, the measured parameters' pulls and where it is."""
    try:
        fm = failure_map(problem, calibration.runs_after)
        where = fm.worst(3).to_dict(orient="records")
    except CorrelateError:
        where = []
    return Misfit(
        float(calibration.cost_after),
        int(calibration.n),
        float(calibration.n_eff),
        bool(calibration.structured_misfit),
        pulls_of(problem, calibration.residual),
        where,
    )


@few_blas_threads  # the screen's projections and the refits: one BLAS thread (correlate/calibrate/blas.py)
def diagnose(
    problem: FitProblem,
    calibration: CalibrationResult,
    candidates: Sequence[EffectCandidate],
    *,
    refit_top: int | None = None,
    cross_check: bool = True,
    max_nfev: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    validate: Callable[[Mapping[str, float]], float] | None = None,
) -> Diagnosis:
    """Find which candidate effect the calibrated model lacks, if any, and how much of the misfit it explains.

    Parameters
    ----------
    problem : FitProblem
        The calibrated problem (free parameters as fitted by ``calibration``).
    calibration : CalibrationResult
    candidates : sequence of EffectCandidate
        Physical effects the model lacks and instrument candidates (``kind = "instrument"``).
    refit_top : int, optional
        Refit at most this many candidates (default: every admissible one, up to :data:`MAX_REFITS`).
    cross_check : bool
        Screen the runner-up again given the winner (LM(b | a)).
    max_nfev : int, optional
        Evaluation budget of each refit.
    progress : callable, optional
        ``progress(done, total, message)``.
    validate : callable, optional
        ``validate(values) -> weighted SSE`` of the held-out runs predicted with ``values``
        (a refit must improve them to be accepted).
    """
    t0 = time.perf_counter()
    progress = progress or (lambda d, t, m: None)
    sims0 = problem.n_simulations
    scr = screen(problem, calibration, candidates, progress=lambda d, t, m: progress(d, 2 * len(candidates), m))
    by_name = {c.name: c for c in candidates}
    to_probe = [by_name[s.name] for s in scr.scores if s.error is None and not (s.admissible and s.predicted_drop > 0)]
    probed = _probe_all(problem, calibration, to_probe)
    probes = {name: d for name, (d, _) in probed.items()}
    sizes = {name: size for name, (_, size) in probed.items()}
    chosen, promise = _refit_order(scr, probes, refit_top)
    total = len(candidates) + len(chosen) + (1 if cross_check else 0)
    val_before = float(validate(calibration.values)) if validate is not None else None
    refits = _refit_all(
        problem,
        calibration,
        scr,
        by_name,
        chosen,
        promise,
        sizes,
        max_nfev=max_nfev,
        validate=validate,
        validation_before=val_before,
        progress=lambda i, name: progress(len(candidates) + i, total, f"refitting with {name}"),
    )
    refits.sort(
        key=lambda r: (r.error is None, -r.sse_after if math.isfinite(r.sse_after) else -math.inf), reverse=True
    )
    misfit = misfit_of(problem, calibration)
    verdict = _verdict(problem, calibration, scr, refits, by_name, misfit, cross_check, progress, total)
    progress(total, total, "diagnosis done")
    return Diagnosis(
        scr,
        refits,
        verdict["accepted"],
        verdict["tie"],
        verdict["also"],
        verdict["text"],
        verdict["explanation"],
        problem.n_simulations - sims0,
        time.perf_counter() - t0,
        kind=verdict["kind"],
        effects=verdict["effects"],
        explained_fraction=verdict["explained"],
        misfit=misfit,
        probes=probes,
        leaves_structure=bool(verdict.get("leaves_structure", False)),
    )


#: The refits that always run (the best candidates by promise).
ALWAYS_REFIT = 3
#: Threads for those refits.  One: a refit's simulations mostly hold the GIL, so refits in parallel
#: threads queued for it and took more CPU and wall time than one after the other (issue 15,
#: bench/RESULTS.md); see :data:`correlate.calibrate.problem.BATCH_THREADS`.
REFIT_THREADS = 1


def _refit_all(problem, calibration, scr, by_name, chosen, promise, sizes, *, progress, **refit_kw) -> list[Refit]:
    """Refit the chosen candidates, best first: the first :data:`ALWAYS_REFIT` always (in
    :data:`REFIT_THREADS` parallel threads), the others one by one unless their promise
    cannot come near the best refit's drop (:data:`PRUNE`)."""

    def one(name: str) -> Refit:
        s = scr.score(name)
        cand = by_name[name]
        model_step, sens = {}, None
        if s.admissible and s.predicted_drop > 0:
            # the screen's linearised step, the model's parameters moved with the effect's
            start, model_step = s.step, getattr(s, "model_step", {})
            sens = getattr(s, "sensitivity", None)
        else:  # admitted by the finite-step probe: start at its best trial size
            trial = _trial_values(cand, sizes.get(name, 1.0))
            start = {q.name: trial[q.name] - q.off_value for q in cand.parameters}
        return refit(
            problem,
            calibration,
            cand,
            start,
            s.p_value,
            n_eff=calibration.n_eff,
            model_step=model_step,
            sensitivity=sens,
            **refit_kw,
        )

    def drop(r: Refit) -> float:
        return r.sse_before - r.sse_after if r.error is None and math.isfinite(r.sse_after) else 0.0

    first = chosen[:ALWAYS_REFIT]
    threads = min(len(first), REFIT_THREADS)
    if threads > 1:
        if refit_kw.get("validate") is not None:
            refit_kw = {**refit_kw, "validate": _one_at_a_time(refit_kw["validate"])}
        for i, name in enumerate(first):
            progress(i, name)
        with concurrent.futures.ThreadPoolExecutor(max_workers=threads) as pool:
            refits = list(pool.map(one, first))
    else:
        refits = []
        for i, name in enumerate(first):
            progress(i, name)
            refits.append(one(name))
    best_drop = max([0.0] + [drop(r) for r in refits])
    for i, name in enumerate(chosen[ALWAYS_REFIT:], start=ALWAYS_REFIT):
        if promise[name] < PRUNE * best_drop:
            continue  # it cannot come near the best refit: its refit would not change the verdict
        progress(i, name)
        refits.append(one(name))
        best_drop = max(best_drop, drop(refits[-1]))
    return refits


def _one_at_a_time(fn: Callable) -> Callable:
    """``fn`` behind a lock: a validation may change process-wide state (the study's held-out
    prediction sets the warnings filters, which ``warnings.catch_warnings`` restores in the
    wrong order when two threads nest it)."""
    lock = threading.Lock()

    def serial(*args, **kwargs):
        with lock:
            return fn(*args, **kwargs)

    return serial


def _refit_order(scr: Screen, probes: dict[str, float], refit_top: int | None) -> tuple[list[str], dict[str, float]]:
    """Candidates to refit, best first (admissible by the score test, or by the finite-step probe), and
    what each promises (predicted or probed drop of the weighted SSE)."""
    gain = {}
    for s in scr.scores:
        if s.error is not None:
            continue
        if s.admissible and s.predicted_drop > 0:
            gain[s.name] = s.predicted_drop
        elif probes.get(s.name, -math.inf) > 0:
            gain[s.name] = probes[s.name]
    order = sorted(gain, key=gain.get, reverse=True)
    # the best three always; the others when their screen or probe promises a tenth of MIN_DROP
    floor = 0.1 * MIN_DROP * scr.sse
    order = order[:3] + [n for n in order[3:] if gain[n] >= floor]
    limit = MAX_REFITS if refit_top is None else refit_top
    return order[:limit], gain


def _verdict(problem, calibration, scr, refits, by_name, misfit, cross_check, progress, total) -> dict:
    accepted = [r for r in refits if r.accepted]
    if not accepted:
        return _no_accepted(refits, misfit)
    win = accepted[0]
    tie = _ties(scr, win, accepted, misfit.n_eff)
    also = []
    if cross_check and win.calibration is not None:
        progress(total - 1, total, "cross-checking the runner-up")
        also = _also_missing(problem, calibration, scr, win, accepted, by_name, tie)
    explained = misfit.explained_by(win.sse_after)
    sc = scr.score(win.name)
    why = sc.explanation.replace(WRONG_SIGN, WRONG_SIGN_BUT_REFIT)
    vals = ", ".join(f"{k} = {v:.4g}" for k, v in win.fitted.items())
    refit_text = (
        f" Refitted with the model's parameters free: {vals}; the weighted error falls by "
        f"{100 * win.drop_fraction:.0f} % (dBIC {win.delta_bic:+.0f}), {100 * explained:.0f} % of the "
        f"structured misfit (the part the noise does not explain)."
    )
    released = _released_pulls(misfit, win)
    if tie:
        names = [win.name, *tie]
        seps = "; ".join(f"{win.name} vs {b}: {separation(win.name, b)}" for b in tie)
        return {
            "kind": "tie",
            "accepted": win.name,
            "tie": tie,
            "also": also,
            "effects": names,
            "explained": explained,
            "text": f"missing effect: {' or '.join(names)} (they look alike at this noise level)",
            "explanation": why + f" To separate them: {seps}." + refit_text + released,
        }
    chi2_after = win.sse_after / misfit.n if misfit.n else math.nan
    still_pulled = _still_pulled(misfit, win)
    noise_left = _leaves_noise(chi2_after, explained)
    leaves = explained >= EXPLAINED_FULL and (not noise_left or bool(still_pulled))
    if leaves:
        kind = "partial"
        text = f"partly explained: {win.name} removes {100 * explained:.0f} % of the structured misfit and leaves "
        text += f"chi2/n = {chi2_after:.2f}" + (
            f", {len(still_pulled)} measured value(s) pulled" if still_pulled else ""
        )
    elif win.kind == "instrument" and explained >= EXPLAINED_FULL:
        kind, text = "instrument", f"an instrument effect, not the physics: {win.name}"
    elif explained >= EXPLAINED_FULL:
        kind, text = "missing_effect", f"missing effect: {win.name}"
    elif explained >= EXPLAINED_PARTIAL:
        kind, text = "partial", f"partly explained: {win.name} removes {100 * explained:.0f} % of the structured misfit"
    else:
        return _not_in_library(misfit, win, explained)
    explanation = why + refit_text + released
    if leaves:
        left = f"chi2/n = {chi2_after:.2f}"
        if not noise_left:
            left += f" > {STRUCTURED_CHI2:g} with less than {100 * EXPLAINED_CLEAN:.0f} % of the misfit removed"
        left += "".join(f"; {k} still {v:+.1f} sigma from its measurement" for k, v in still_pulled.items())
        explanation += (
            f" It leaves more structured misfit than the noise and the measurements explain ({left}): "
            + _where_text(win)
            + ". Either a second effect is missing as well, or the physics is not this library form."
        )
    elif kind == "partial":
        explanation += " The rest is not explained by it: " + _where_text(win) + "."
    if also:
        explanation += " Given it, " + ", ".join(also) + " still looks significant and may also be missing."
    return {
        "kind": kind,
        "accepted": win.name,
        "tie": [],
        "also": also,
        "effects": [win.name],
        "explained": explained,
        "text": text,
        "explanation": explanation,
        "leaves_structure": leaves,
    }


def _leaves_noise(chi2_after: float, explained: float) -> bool:
    """Whether a refit leaves only what the noise and the instrument models explain.

    Either chi2/n after it is at most :data:`STRUCTURED_CHI2`, or it removed at least
    :data:`EXPLAINED_CLEAN` of the structured misfit: what is left of a large misfit is then the
    form difference between the library term and the physics of the test, which no further
    effect should absorb.
    """
    return chi2_after <= STRUCTURED_CHI2 or explained >= EXPLAINED_CLEAN


def _still_pulled(misfit: Misfit, win: Refit) -> dict[str, float]:
    """Measured values the refit leaves beyond :data:`PULL_LIMIT`, unless it released the pulls.

    Released: the sum of the squared pulls fell by at least :data:`EXPLAINED_CLEAN`, as a large
    misfit falls with the right effect; what is left is then its form difference.  A library form
    that only resembles the physics leaves them or pulls harder (issue 11: 4-20 sigma after every
    wrong name of the blind benchmark).
    """
    left = {k: v for k, v in win.pulls.items() if abs(v) > PULL_LIMIT}
    before = sum(v * v for v in misfit.pulls.values())
    after = sum(v * v for v in win.pulls.values())
    return {} if left and after <= (1 - EXPLAINED_CLEAN) * before else left


def _ties(scr: Screen, win: Refit, accepted: list[Refit], n_eff: float) -> list[str]:
    """Accepted runners-up that look like the winner: refits within TIE_SSE, or screen look-alikes
    (projected cosine) whose refit the data do not separate from the winner's.

    The cosine is local (at the off value); when the refits differ significantly (the likelihood
    ratio ``n_eff ln(SSE_b / SSE_a)`` of the two refitted models beyond chi2(1) at ALPHA) the data
    have told them apart, and the runner-up is no tie.
    """
    tied_names = set(scr.tied_with(win.name))
    lr_limit = float(stats.chi2.isf(ALPHA, 1))

    def separated(r: Refit) -> bool:
        return n_eff * math.log(max(r.sse_after, 1e-300) / max(win.sse_after, 1e-300)) > lr_limit

    return [
        r.name
        for r in accepted[1:]
        if r.sse_after <= win.sse_after * (1 + TIE_SSE) or (r.name in tied_names and not separated(r))
    ]


def _also_missing(problem, calibration, scr, win, accepted, by_name, tie) -> list[str]:
    """A runner-up still significant given the winner (LM(b | a)) may be a second missing effect."""
    runner = next((r for r in accepted if r.name != win.name), None)
    if runner is None:
        return []
    winner_problem = problem.with_values(calibration.values).with_parameters(
        [q.replace(value=win.fitted[q.name], free=True) for q in by_name[win.name].parameters]
    )
    winner_problem = winner_problem.with_values(win.calibration.values)
    s_b = screen(winner_problem, win.calibration, [by_name[runner.name]]).scores[0]
    # a look-alike adds nothing given the winner (that is what makes it a tie); a runner-up that
    # still explains much given the winner is a second missing effect
    if s_b.admissible and s_b.p_value < ALPHA and s_b.predicted_fraction >= MIN_DROP:
        if runner.name in tie:
            tie.remove(runner.name)
        return [runner.name]
    return []


def _released_pulls(misfit: Misfit, win: Refit) -> str:
    pulled = misfit.pulled
    if not pulled:
        return ""
    parts = [f"{k} from {v:+.1f} to {win.pulls.get(k, math.nan):+.1f} sigma" for k, v in pulled.items()]
    return " It releases the pull on the measured parameters: " + "; ".join(parts) + "."


def _where_text(ref) -> str:
    where = []
    if isinstance(ref, Refit) and ref.calibration is not None:
        try:
            fm = failure_map(ref.calibration.problem, ref.calibration.runs_after)
            where = fm.worst(3).to_dict(orient="records")
        except CorrelateError:
            where = []
    elif isinstance(ref, Misfit):
        where = ref.where
    if not where:
        return "the misfit is spread over the record"
    return "mostly " + "; ".join(
        f"{w.get('run')}/{w.get('target')} {w.get('phase')} (model {w.get('sign')}, {100 * float(w.get('share', 0)):.0f} %)"
        for w in where
    )


def _not_in_library(misfit: Misfit, best: Refit | None, explained: float | None) -> dict:
    best_text = ""
    if best is not None and best.error is None and math.isfinite(best.sse_after):
        best_text = (
            f" The best library candidate, {best.name}, would remove {100 * misfit.explained_by(best.sse_after):.0f} %"
            " of it" + ("" if best.accepted else f" and is not accepted ({'; '.join(best.reasons)})") + "."
        )
    pulls = "".join(
        f" The fit pulls the measured parameter {k} {v:+.1f} sigma from its measurement."
        for k, v in misfit.pulled.items()
    )
    return {
        "kind": "not_in_library",
        "accepted": None,
        "tie": [],
        "also": [],
        "effects": [],
        "explained": explained,
        "text": "not in the library: the model lacks something no library effect explains",
        "explanation": (
            f"The calibrated model leaves a structured misfit (chi2/n = {misfit.chi2:.1f}), "
            + _where_text(misfit)
            + "."
            + best_text
            + pulls
            + " Describe the missing term from the data (correlate discover)."
        ),
    }


def _no_accepted(refits: list[Refit], misfit: Misfit) -> dict:
    best = next((r for r in refits if r.error is None), None)
    if misfit.pulled or misfit.chi2 > STRUCTURED_CHI2:
        return _not_in_library(misfit, best, None if best is None else misfit.explained_by(best.sse_after))
    best_txt = ""
    if best is not None:
        best_txt = (
            f" The best candidate, {best.name}, would lower the error by {100 * best.drop_fraction:.1f} % "
            f"but is not accepted: {'; '.join(best.reasons)}."
        )
    return {
        "kind": "none",
        "accepted": None,
        "tie": [],
        "also": [],
        "effects": [],
        "explained": None,
        "text": NO_EFFECT,
        "explanation": (
            f"The remaining misfit (chi2/n = {misfit.chi2:.2f}) is what the noise and the instrument models "
            "explain; none of the candidate effects explains it clearly better." + best_txt
        ),
    }
