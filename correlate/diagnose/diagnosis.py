"""Which effect is missing: score test, refit of the best candidates, and a verdict.

1. :func:`correlate.diagnose.score_test.screen` ranks every candidate.
2. The best ``refit_top`` admissible candidates are refitted with the model's
   own free parameters free as well (starting from the calibrated point and
   the Gauss-Newton step of the screen, clipped into the bounds).
3. Each refit is judged on the effective sample size n_eff of the calibrated
   model (a shared n, so that the criteria compare like with like):

       dBIC = n_eff ln(SSE_1 / SSE_0) + q ln(n_eff)
       dAIC = n_eff ln(SSE_1 / SSE_0) + 2 q

An effect is **accepted** only when all of these hold (thresholds are module
constants, documented in docs/calibration.md):

- the score test is significant: one-sided p < :data:`ALPHA` = 1e-3 on LM_eff
  (about z > 3.1; Bonferroni for ~10 candidates at 1 %);
- the refit lowers BIC clearly: dBIC < :data:`BIC_MARGIN` = -10 ("very
  strong" on the Kass-Raftery scale);
- the refit removes at least :data:`MIN_DROP` = 10 % of the weighted SSE
  (smaller gains are within what instrumentation artefacts such as a mount
  resonance or a bias produce);
- the fitted effect parameter has moved off its off value.

When two accepted candidates have projected sensitivities with cosine above
0.9, or refits within :data:`TIE_SSE` (5 %) of each other, the verdict is a tie
"a or b" with the measurement that would separate them.  After the winner is
refitted, the runner-up is screened again given it (LM(b | a)); a runner-up
still significant there is reported as "may also be missing".  Without an
accepted effect the verdict is "no missing effect found at this noise level".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

from ..calibrate.calibration import CalibrationResult, calibrate
from ..calibrate.candidates import EffectCandidate
from ..calibrate.problem import FitProblem
from ..errors import CorrelateError
from .score_test import Screen, screen
from .signatures import separation

ALPHA = 1e-3
BIC_MARGIN = -10.0
MIN_DROP = 0.10
TIE_SSE = 0.05
NO_EFFECT = "no missing effect found at this noise level"


@dataclasses.dataclass
class Refit:
    """A candidate refitted together with the model's own parameters."""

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

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "sse_before": self.sse_before,
            "sse_after": self.sse_after,
            "drop_fraction": self.drop_fraction,
            "delta_bic": self.delta_bic,
            "delta_aic": self.delta_aic,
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
            "explanation": self.explanation,
            "n_simulations": self.n_simulations,
            "elapsed_s": self.elapsed,
            "thresholds": {"alpha": ALPHA, "bic_margin": BIC_MARGIN, "min_drop": MIN_DROP, "tie_sse": TIE_SSE},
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
        lines.append(f"Verdict: {self.verdict}")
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


def refit(
    problem: FitProblem,
    calibration: CalibrationResult,
    cand: EffectCandidate,
    step: dict[str, float],
    p_value: float,
    *,
    n_eff: float,
    max_nfev: int | None = None,
    progress=None,
) -> Refit:
    """Refit one candidate with the model's own parameters free and judge it."""
    sse0 = calibration.cost_after
    start = _start_values(cand, step)
    params = [q.replace(value=start[q.name], free=True) for q in cand.parameters]
    base = problem.with_values(calibration.values)
    ext = base.with_parameters(params)
    try:
        cal = calibrate(ext, max_nfev=max_nfev, scores=False, progress=progress)
    except CorrelateError as exc:
        return Refit(cand.name, None, sse0, math.nan, 0.0, math.inf, math.inf, {}, False, [str(exc)], error=str(exc))
    sse1 = min(cal.cost_after, cal.cost_before)
    q = len(cand.parameters)
    ratio = sse1 / sse0 if sse0 > 0 else 1.0
    dbic = n_eff * math.log(max(ratio, 1e-300)) + q * math.log(max(n_eff, 2.0))
    daic = n_eff * math.log(max(ratio, 1e-300)) + 2 * q
    fitted = {k: cal.values[k] for k in cand.names}
    reasons = []
    if p_value >= ALPHA:
        reasons.append(f"score test not significant (p = {p_value:.2g} >= {ALPHA:g})")
    if dbic >= BIC_MARGIN:
        reasons.append(f"BIC not clearly lower (dBIC = {dbic:+.1f} >= {BIC_MARGIN:g})")
    if 1 - ratio < MIN_DROP:
        reasons.append(f"error drop {100 * (1 - ratio):.1f} % < {100 * MIN_DROP:.0f} %")
    moved = any(abs(fitted[p.name] - p.off_value) > 1e-3 * p.scale for p in cand.parameters)
    if not moved:
        reasons.append("the effect parameter went back to its off value")
    if not cal.converged:
        reasons.append("the refit did not converge")
    return Refit(cand.name, cal, sse0, sse1, 1 - ratio, dbic, daic, fitted, not reasons, reasons)


def diagnose(
    problem: FitProblem,
    calibration: CalibrationResult,
    candidates: Sequence[EffectCandidate],
    *,
    refit_top: int = 3,
    cross_check: bool = True,
    max_nfev: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> Diagnosis:
    """Find which candidate effect the calibrated model lacks, if any.

    Parameters
    ----------
    problem : FitProblem
        The calibrated problem (free parameters as fitted by ``calibration``).
    calibration : CalibrationResult
    candidates : sequence of EffectCandidate
    refit_top : int
        How many of the best admissible candidates to refit (2-3 is usual).
    cross_check : bool
        Screen the runner-up again given the winner (LM(b | a)).
    max_nfev : int, optional
        Evaluation budget of each refit.
    progress : callable, optional
        ``progress(done, total, message)``.
    """
    import time

    t0 = time.perf_counter()
    progress = progress or (lambda d, t, m: None)
    sims0 = problem.n_simulations
    total = len(candidates) + refit_top + (1 if cross_check else 0)
    scr = screen(problem, calibration, candidates, progress=lambda d, t, m: progress(d, total, m))
    by_name = {c.name: c for c in candidates}
    n_eff = calibration.n_eff
    top = [s for s in scr.scores if s.admissible and s.error is None and s.predicted_drop > 0][:refit_top]
    refits: list[Refit] = []
    for i, s in enumerate(top):
        progress(len(candidates) + i, total, f"refitting with {s.name}")
        refits.append(refit(problem, calibration, by_name[s.name], s.step, s.p_value, n_eff=n_eff, max_nfev=max_nfev))
    refits.sort(
        key=lambda r: (r.error is None, -r.sse_after if math.isfinite(r.sse_after) else -math.inf), reverse=True
    )
    accepted = [r for r in refits if r.accepted]
    also: list[str] = []
    tie: list[str] = []
    if not accepted:
        best_txt = ""
        if refits and refits[0].error is None:
            r = refits[0]
            best_txt = (
                f" The best candidate, {r.name}, would lower the error by {100 * r.drop_fraction:.1f} % "
                f"but is not accepted: {'; '.join(r.reasons)}."
            )
        verdict = NO_EFFECT
        explanation = (
            "None of the candidate effects explains the remaining error clearly better than noise "
            "and instrumentation artefacts." + best_txt
        )
        progress(total, total, "diagnosis done")
        return Diagnosis(
            scr, refits, None, [], [], verdict, explanation, problem.n_simulations - sims0, time.perf_counter() - t0
        )
    win = accepted[0]
    tied_names = set(scr.tied_with(win.name))
    for r in accepted[1:]:
        close = r.sse_after <= win.sse_after * (1 + TIE_SSE)
        if r.name in tied_names or close:
            tie.append(r.name)
    if cross_check and len(top) > 1 and win.calibration is not None:
        progress(total - 1, total, f"cross-checking the runner-up given {win.name}")
        runner = next((s for s in top if s.name != win.name), None)
        if runner is not None:
            winner_problem = problem.with_values(calibration.values).with_parameters(
                [q.replace(value=win.fitted[q.name], free=True) for q in by_name[win.name].parameters]
            )
            winner_problem = winner_problem.with_values(win.calibration.values)
            sub = screen(winner_problem, win.calibration, [by_name[runner.name]])
            s_b = sub.scores[0]
            # a look-alike adds nothing given the winner (that is what makes it a tie); a runner-up that
            # still explains much given the winner is a second missing effect
            if s_b.admissible and s_b.p_value < ALPHA and s_b.predicted_fraction >= MIN_DROP:
                also.append(runner.name)
                if runner.name in tie:
                    tie.remove(runner.name)
    sc = scr.score(win.name)
    if tie:
        names = " or ".join([win.name] + tie)
        seps = "; ".join(f"{win.name} vs {b}: {separation(win.name, b)}" for b in tie)
        verdict = f"missing effect: {names} (they look alike at this noise level)"
        explanation = sc.explanation + f" To separate them: {seps}."
    else:
        verdict = f"missing effect: {win.name}"
        explanation = sc.explanation
    vals = ", ".join(f"{k} = {v:.4g}" for k, v in win.fitted.items())
    explanation += (
        f" Refitted with the model's parameters free: {vals}; the weighted error falls by "
        f"{100 * win.drop_fraction:.0f} % (dBIC {win.delta_bic:+.0f})."
    )
    if also:
        explanation += " Given it, " + ", ".join(also) + " still looks significant and may also be missing."
    progress(total, total, "diagnosis done")
    return Diagnosis(
        scr, refits, win.name, tie, also, verdict, explanation, problem.n_simulations - sims0, time.perf_counter() - t0
    )
