"""The score (Lagrange-multiplier) test for effects the model lacks (docs/diagnosis.md).

At the calibrated point th^ with residual r0 = W^(1/2) (y - f(th^, ph0)):

    X = W^(1/2) df/dth (n x p)           from the calibration
    Z = W^(1/2) df/dph (n x q)           one forward difference per effect parameter, from its
                                         off value into the admissible range
    Zp = M Z,  M = I - X (X'X)^+ X'      the part of the effect recalibration cannot absorb
    dph = (Zp'Zp)^-1 Zp' r0              one Gauss-Newton step (the joint GN step's ph part)
    LM = r0' Zp (Zp'Zp)^-1 Zp' r0 / s2   ~ chi2(q) without the effect; q = 1: z = zp'r0 / (sqrt(s2) |zp|)
    predicted SSE drop = LM s2

``Zp' r0`` is used (rather than ``Z' r0``): they agree at an exact minimum,
and ``Zp' r0`` stays right when the fit stopped short of it.  The statistic
is corrected for autocorrelated residuals by the effective sample size of the
calibration, ``LM_eff = LM n_eff / n``.  For a bounded parameter at its null
(h >= 0) the test is one-sided: the GN step must point into the admissible
range, else the candidate is "inadmissible" (the data ask for a negative heat
loss).  Where it would help: the predicted drop row by row,
``r0^2 - (r0 - Zp dph)^2``, summed over run, channel and phase.

Cost: one simulation per run and effect parameter.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats

from ..calibrate.calibration import CalibrationResult
from ..calibrate.candidates import EffectCandidate
from ..calibrate.problem import FitProblem, simulate_together
from ..errors import CorrelateError
from .signatures import separation, signature

#: Cosine between projected sensitivities above which two candidates are a tie.
TIE_COSINE = 0.9
#: Default finite-difference step, a fraction of each effect parameter's scale.
DIFF_STEP = 1e-2


@dataclasses.dataclass
class CandidateScore:
    """The score test of one candidate effect."""

    name: str
    parameters: list[str]
    z: float | None  # signed score (q = 1), positive = admissible direction
    lm: float  # LM statistic (white-noise)
    lm_eff: float  # LM n_eff / n
    p_value: float  # one-sided (q = 1, bounded) or chi2(q), on lm_eff
    admissible: bool
    step: dict[str, float]  # one GN step of each effect parameter
    predicted_drop: float  # SSE
    predicted_fraction: float  # of the calibrated SSE
    where: list[dict]  # run, target, phase, share of the predicted drop (largest first)
    n_simulations: int
    explanation: str = ""
    error: str | None = None
    projected: np.ndarray | None = dataclasses.field(default=None, repr=False)  # Zp dph (n,)
    #: The model's free parameters' part of the same linearised step (key -> change): with the effect
    #: at ``step`` they move to where recalibration puts them (the projection assumed they would).
    model_step: dict[str, float] = dataclasses.field(default_factory=dict)
    #: The effect parameters' sensitivities Z = -dr/dphi at the off value (n x q), columns as ``parameters``.
    sensitivity: np.ndarray | None = dataclasses.field(default=None, repr=False)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("projected")
        d.pop("sensitivity")
        return d


@dataclasses.dataclass
class Screen:
    """The score test of every candidate, ranked (best first), with ties."""

    scores: list[CandidateScore]
    ties: list[dict]  # {"a", "b", "cosine", "separation"}
    sse: float
    s2: float
    n: int
    n_eff: float
    n_simulations: int
    projected: bool = True

    def ranked(self) -> list[CandidateScore]:
        return list(self.scores)

    def score(self, name: str) -> CandidateScore:
        for s in self.scores:
            if s.name == name:
                return s
        raise KeyError(name)

    def tied_with(self, name: str) -> list[str]:
        return [t["b"] if t["a"] == name else t["a"] for t in self.ties if name in (t["a"], t["b"])]

    def table(self):
        import pandas as pd

        return pd.DataFrame(
            [
                {
                    "effect": s.name,
                    "z": s.z,
                    "LM": s.lm,
                    "LM_eff": s.lm_eff,
                    "p": s.p_value,
                    "admissible": s.admissible,
                    "predicted_drop_%": 100 * s.predicted_fraction,
                    "where": ", ".join(f"{w['run']}/{w['target']} {w['phase']}" for w in s.where[:2]),
                    "error": s.error,
                }
                for s in self.scores
            ]
        )

    def to_dict(self) -> dict:
        return {
            "scores": [s.to_dict() for s in self.scores],
            "ties": self.ties,
            "sse": self.sse,
            "s2": self.s2,
            "n": self.n,
            "n_eff": self.n_eff,
            "n_simulations": self.n_simulations,
            "projected": self.projected,
        }

    def __str__(self) -> str:
        lines = [
            f"Score test of {len(self.scores)} candidate effect(s) (n = {self.n}, n_eff = {self.n_eff:.0f}, "
            f"{self.n_simulations} simulations)"
        ]
        lines.append(f"  {'effect':<24s} {'z':>7s} {'LM_eff':>9s} {'p':>9s} {'pred. drop':>10s}  where")
        for s in self.scores:
            if s.error:
                lines.append(f"  {s.name:<24s} failed: {s.error}")
                continue
            z = "" if s.z is None else f"{s.z:+.2f}"
            adm = "" if s.admissible else "  (wrong sign: inadmissible)"
            where = ", ".join(f"{w['run']}/{w['target']} {w['phase']} {100 * w['share']:.0f}%" for w in s.where[:2])
            lines.append(
                f"  {s.name:<24s} {z:>7s} {s.lm_eff:>9.3g} {s.p_value:>9.2g} "
                f"{100 * s.predicted_fraction:>9.1f}%  {where}{adm}"
            )
        for t in self.ties:
            lines.append(f"  tie: {t['a']} or {t['b']} (cosine {t['cosine']:.2f}); to separate them: {t['separation']}")
        return "\n".join(lines)


def _projector(X: np.ndarray):
    """Function z -> M z with M the projection off the column space of X (rank-safe, via SVD)."""
    if X.size == 0:
        return lambda z: z
    U, sv, _ = np.linalg.svd(X, full_matrices=False)
    keep = sv > sv[0] * 1e-10 if sv.size else np.zeros(0, bool)
    U = U[:, keep]
    return lambda z: z - U @ (U.T @ z)


def _model_step(X: np.ndarray, r0: np.ndarray, zstep: np.ndarray, keys: Sequence[str]) -> dict[str, float]:
    """The model parameters' change that goes with an effect step of sensitivity ``zstep`` (= Z dph).

    The linearised residual is r0 - X dth - Z dph; for the effect's step the model parameters'
    best change is the least-squares dth = X+ (r0 - Z dph): the point whose error the projected
    score test predicts.  The effect step alone, with the model held, is a different point, far
    worse when the effect looks like a model parameter (a leak like the vent's Cd).  Empty when
    the Jacobian is unknown (not finite) or does not match the keys.
    """
    if X.ndim != 2 or X.shape[1] != len(keys) or X.shape[1] == 0 or not np.all(np.isfinite(X)):
        return {}
    dth, *_ = np.linalg.lstsq(X, r0 - zstep, rcond=None)
    return {k: float(v) for k, v in zip(keys, dth)}


def _where(problem: FitProblem, r0: np.ndarray, v: np.ndarray, top: int = 6) -> list[dict]:
    gain = r0 * r0 - (r0 - v) ** 2
    labels = problem.row_labels()
    import pandas as pd

    df = pd.DataFrame({"run": labels["run"], "target": labels["target"], "phase": labels["phase"], "gain": gain})
    g = df.groupby(["run", "target", "phase"], sort=False)["gain"].sum().reset_index()
    total = float(g["gain"].clip(lower=0).sum())
    g = g.sort_values("gain", ascending=False)
    out = []
    for _, row in g.head(top).iterrows():
        if row["gain"] <= 0:
            break
        out.append(
            {
                "run": row["run"],
                "target": row["target"],
                "phase": row["phase"],
                "drop": float(row["gain"]),
                "share": float(row["gain"] / total) if total > 0 else 0.0,
            }
        )
    return out


#: What :func:`explain` says of a candidate whose first-order score has the wrong sign.
WRONG_SIGN = " Here the data ask for it with the wrong sign, so it is not a candidate."
#: What the verdict says instead when the finite-step screen and the refit accepted it all the same.
WRONG_SIGN_BUT_REFIT = (
    " Its first-order score at the off value points the other way (it acts beyond first order here);"
    " the finite step and the refit, which decide, find it."
)


def explain(score: CandidateScore) -> str:
    """A short physical explanation of a candidate from its signature and where it helps."""
    does, sig = signature(score.name)
    text = f"{score.name}: {does}. Typical signature (test minus model): {sig}."
    if score.error:
        return text + f" Not tested: {score.error}."
    if not score.admissible:
        return text + WRONG_SIGN
    steps = ", ".join(f"{k} ~ {v:+.3g}" for k, v in score.step.items())
    where = "; ".join(f"{w['run']}/{w['target']} {w['phase']} ({100 * w['share']:.0f} %)" for w in score.where[:3])
    return (
        text + f" Adding it ({steps}) would remove about {100 * score.predicted_fraction:.0f} % of the "
        f"remaining error" + (f", mostly in {where}." if where else ".")
    )


def _steps(cand: EffectCandidate, diff_step: float) -> tuple[list[int], list[float]]:
    """Each effect parameter's admissible direction and its finite-difference step from the off value."""
    dirs, steps = [], []
    for q in cand.parameters:
        d = cand.direction(q)
        dirs.append(d)
        steps.append((d if d != 0 else 1) * diff_step * q.scale)
    return dirs, steps


def _prefetch(problem: FitProblem, candidates, known: set, base_values: dict, steps_of: dict) -> dict:
    """Every candidate's problem and point at its off value ({name: (problem, values)}), its
    finite-difference simulations made as one batch in parallel threads (into the shared cache,
    which the score tests read); a failing candidate simulates again on its own and reports it."""
    exts, requests = {}, []
    for cand in candidates:
        if any(q in known for q in cand.names):
            continue
        ext = problem.with_parameters(cand.off_parameters(free=False))
        values = dict(base_values)
        values.update({q.name: q.off_value for q in cand.parameters})
        exts[cand.name] = (ext, values)
        requests.append((ext, ext.sensitivity_sets(values, cand.names, steps_of[cand.name][1], base=False)))
    with contextlib.suppress(CorrelateError):
        simulate_together(requests)
    return exts


def screen(
    problem: FitProblem,
    calibration: CalibrationResult,
    candidates: Sequence[EffectCandidate],
    *,
    diff_step: float = DIFF_STEP,
    project: bool = True,
    progress: Callable[[int, int, str], None] | None = None,
) -> Screen:
    """Score-test every candidate effect at the calibrated point.

    Parameters
    ----------
    problem : FitProblem
        The calibrated problem (its free parameters are the ones ``calibration`` fitted).
    calibration : CalibrationResult
        Supplies th^, r0, X and n_eff.
    candidates : sequence of EffectCandidate
        Effects the model lacks; their parameters must be unknown to the problem.
    diff_step : float
        Finite-difference step as a fraction of each effect parameter's scale.
    project : bool
        Project the candidates' sensitivities off what recalibration absorbs
        (always, except to show what happens without it).
    progress : callable, optional
        ``progress(done, total, message)``.

    Returns
    -------
    Screen
    """
    progress = progress or (lambda d, t, m: None)
    sims0 = problem.n_simulations
    r0 = np.asarray(calibration.residual, dtype=float)
    X = np.asarray(calibration.jacobian, dtype=float)
    n, p = X.shape
    sse = float(r0 @ r0)
    s2 = sse / max(n - p, 1)
    ratio = calibration.n_eff / n
    M = _projector(X) if project else (lambda z: z)
    base_values = dict(calibration.values)
    known = set(problem.parameter_set.full_values())
    steps_of = {cand.name: _steps(cand, diff_step) for cand in candidates}
    progress(0, len(candidates), f"simulating the {len(candidates)} candidates at their off values")
    exts = _prefetch(problem, candidates, known, base_values, steps_of)
    scores: list[CandidateScore] = []
    for k, cand in enumerate(candidates):
        progress(k, len(candidates), f"score test of {cand.name}")
        s_start = problem.n_simulations
        clash = [q for q in cand.names if q in known]
        if clash:
            scores.append(
                CandidateScore(
                    cand.name,
                    cand.names,
                    None,
                    0.0,
                    0.0,
                    1.0,
                    False,
                    {},
                    0.0,
                    0.0,
                    [],
                    0,
                    error="already a parameter of the model: " + ", ".join(clash),
                )
            )
            continue
        ext, values = exts[cand.name]
        dirs, steps = steps_of[cand.name]
        try:
            Z = ext.sensitivities(values, cand.names, steps, r0=r0)
        except CorrelateError as exc:
            scores.append(
                CandidateScore(
                    cand.name,
                    cand.names,
                    None,
                    0.0,
                    0.0,
                    1.0,
                    False,
                    {},
                    0.0,
                    0.0,
                    [],
                    problem.n_simulations - s_start,
                    error=str(exc),
                )
            )
            continue
        Zp = np.column_stack([M(Z[:, j]) for j in range(Z.shape[1])])
        r_use = M(r0) if project else r0
        active = list(range(len(cand.parameters)))
        admissible = True
        dph = np.zeros(0)
        for _ in range(len(active) + 1):
            if not active:
                admissible = False
                break
            A = Zp[:, active]
            dph, *_ = np.linalg.lstsq(A, r_use, rcond=None)
            wrong = [active[i] for i, v in enumerate(dph) if dirs[active[i]] * v < 0]
            if not wrong:
                break
            active = [i for i in active if i not in wrong]
        if active and admissible:
            A = Zp[:, active]
            v = A @ dph
            drop = float(r_use @ v)  # = r'A (A'A)^-1 A'r
            lm = drop / s2
            step = {cand.names[i]: float(dph[j]) for j, i in enumerate(active)}
            model_step = _model_step(X, r0, Z[:, active] @ dph, problem.free_keys)
        else:
            model_step = {}
            v = np.zeros(n)
            drop = 0.0
            # the (inadmissible) unconstrained statistic, for the report
            dfull, *_ = np.linalg.lstsq(Zp, r_use, rcond=None)
            lm = float(r_use @ (Zp @ dfull)) / s2
            step = {nm: float(x) for nm, x in zip(cand.names, dfull)}
        z = None
        if len(cand.parameters) == 1:
            zp = Zp[:, 0]
            nz = float(np.linalg.norm(zp))
            z_raw = float(zp @ r_use) / (math.sqrt(s2) * nz) if nz > 0 else 0.0
            z = z_raw * (dirs[0] if dirs[0] != 0 else (1 if z_raw >= 0 else -1))
        lm_eff = lm * ratio
        if not (active and admissible):
            pval = 1.0
        elif len(active) == 1 and dirs[active[0]] != 0:
            pval = float(stats.norm.sf(math.sqrt(max(lm_eff, 0.0))))
        else:
            pval = float(stats.chi2.sf(lm_eff, len(active)))
        cs = CandidateScore(
            cand.name,
            cand.names,
            z,
            float(lm),
            float(lm_eff),
            pval,
            bool(active and admissible),
            step,
            drop,
            drop / sse if sse > 0 else 0.0,
            _where(problem, r_use, v) if drop > 0 else [],
            problem.n_simulations - s_start,
            projected=v,
            model_step=model_step,
            sensitivity=Z,
        )
        cs.explanation = cand.description or explain(cs)
        scores.append(cs)
    scores.sort(key=lambda s: (s.error is None, s.admissible, s.lm_eff), reverse=True)
    ties = find_ties(scores)
    progress(len(candidates), len(candidates), "score test done")
    return Screen(scores, ties, sse, s2, n, calibration.n_eff, problem.n_simulations - sims0, project)


def find_ties(scores: Sequence[CandidateScore], threshold: float = TIE_COSINE) -> list[dict]:
    """Pairs of admissible candidates whose projected corrections point the same way (cosine > threshold)."""
    ok = [s for s in scores if s.admissible and s.projected is not None and np.any(s.projected)]
    ties = []
    for i in range(len(ok)):
        for j in range(i + 1, len(ok)):
            a, b = ok[i].projected, ok[j].projected
            c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
            if c > threshold:
                ties.append(
                    {"a": ok[i].name, "b": ok[j].name, "cosine": c, "separation": separation(ok[i].name, ok[j].name)}
                )
    return ties
