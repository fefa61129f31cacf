"""The verdict logic of the diagnosis on a model whose answer is known in closed form.

A synthetic "simulator": every channel is a sum of known shapes, each candidate effect adds
its own shape (one acting only above a threshold, so that its sensitivity at the off value is
exactly zero), and the measurements are the truth's sum plus white noise of known sigma.
The residual misfit, its structured part and each candidate's best drop are then known
exactly, so each verdict kind can be provoked and checked.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from correlate.calibrate import ChannelTarget, FitParameter, FitProblem, calibrate
from correlate.calibrate.candidates import EffectCandidate
from correlate.data import Channel, Run
from correlate.diagnose import diagnose

DT = 1e-3
T = np.arange(-0.1, 0.3, DT)  # 100 ms of pre-trigger: the noise (and its correlation) is measured there
SIGMA = 1.0
RUNS = ("r1", "r2", "r3")
#: a pulse on the accelerometer so that every run has its impact phases
PULSE = np.where((T > 0) & (T < 0.1), 50.0 * np.sin(np.pi * np.clip(T, 0, 0.1) / 0.1), 0.0)


def _shape(kind: str, run: int) -> np.ndarray:
    """Shapes on the pressure channel; each run scales them differently (different drop conditions)."""
    s = 1.0 + 0.3 * run
    t = np.clip(T, 0, None)
    return {
        "base": s * 30.0 * np.exp(-((t - 0.05) ** 2) / 0.001),
        "decay": s * 8.0 * (1 - np.exp(-t / 0.05)),  # a loss after contact
        "ripple": s * 6.0 * np.sin(2 * np.pi * 40 * t) * (t > 0),  # something no candidate has
        "late": s * 8.0 * (t > 0.15),
        "slow": s * 8.0 * (1 - np.exp(-t / 0.08)),  # a look-alike of "decay" with another time constant
    }[kind]


def run_of(rid: str, terms: dict[str, float], rng=None) -> Run:
    i = RUNS.index(rid)
    p = 1000.0 + sum(a * _shape(k, i) for k, a in terms.items())
    if rng is not None:
        p = p + rng.normal(0, SIGMA, p.size)
    acc = PULSE + (0 if rng is None else rng.normal(0, 0.01, PULSE.size))
    return Run(
        rid,
        [
            Channel("P1", "pressure", p, dt=DT, t0=float(T[0])),
            Channel("accel_plate_z", "acceleration", acc, dt=DT, t0=float(T[0])),
        ],
    )


#: candidate name -> (shape, how its parameter enters: "linear" or "quadratic")
CANDIDATES = {
    "leak": ("decay", "linear"),
    "lag": ("decay", "quadratic"),
    "gate": ("decay", "threshold"),
    "vent": ("late", "linear"),
}
FORMS = {"linear": lambda k: k, "quadratic": lambda k: k * k, "threshold": lambda k: max(k - 0.5, 0.0)}


def predict_run(run_id: str, params: dict) -> Run:
    terms = {"base": params["base.a"]}
    for name, (shape, form) in CANDIDATES.items():
        terms[shape] = terms.get(shape, 0.0) + FORMS[form](params.get(f"{name}.k", 0.0))
    return run_of(run_id, terms)


def problem_of(truth: dict[str, float], seed: int = 1) -> FitProblem:
    rng = np.random.default_rng(seed)
    measured = {rid: run_of(rid, truth, rng) for rid in RUNS}
    targets = [ChannelTarget(rid, "P1") for rid in RUNS]  # noise estimated from the pre-trigger
    params = [FitParameter("base.a", 0.8, (0.0, 5.0), scale=0.1)]
    return FitProblem(measured, targets, params, predict_run=predict_run, name="shapes")


def candidates(names=CANDIDATES) -> list[EffectCandidate]:
    return [EffectCandidate(n, [FitParameter(f"{n}.k", 0.0, (0.0, 10.0), scale=1.0, off_value=0.0)]) for n in names]


def diagnosed(truth, names=CANDIDATES, seed=1):
    prob = problem_of(truth, seed)
    cal = calibrate(prob, scores=False)
    return diagnose(prob.with_values(cal.values), cal, candidates(names))


def test_a_flat_effect_is_found_by_the_finite_step_and_accepted_on_its_refit():
    # only the threshold candidate exists: its score at the off value is exactly zero
    d = diagnosed({"base": 1.0, "decay": 1.0}, names=["gate"])
    s = d.screen.score("gate")
    assert s.lm == 0 and not (s.admissible and s.predicted_drop > 0)
    assert d.probes["gate"] > 0
    assert d.accepted == "gate" and d.kind == "missing_effect", str(d)
    assert d.best.fitted["gate.k"] == pytest.approx(1.5, rel=0.02)  # k - 0.5 = 1


def test_a_quadratic_effect_is_accepted_with_its_value():
    d = diagnosed({"base": 1.0, "decay": 1.0}, names=["lag"])
    assert d.accepted == "lag" and d.kind == "missing_effect", str(d)
    assert d.best.fitted["lag.k"] == pytest.approx(1.0, rel=0.02)  # k^2 = 1


def test_the_right_effect_wins_on_the_refit():
    d = diagnosed({"base": 1.0, "decay": 1.0})
    assert d.kind in ("missing_effect", "tie"), str(d)
    # leak, lag and gate all make the decay shape: the same prediction, a tie
    assert set(d.effects) <= {"leak", "lag", "gate"} and len(d.effects) >= 2
    assert "vent" not in d.effects


def test_a_look_alike_the_refits_separate_is_no_tie(monkeypatch):
    # "slow" correlates with "decay" above the tie cosine at the off value, but its refit leaves a
    # misfit the likelihood ratio on n_eff rejects: the data tell them apart (blind benchmark, issue 11)
    monkeypatch.setitem(CANDIDATES, "slowleak", ("slow", "linear"))
    d = diagnosed({"base": 1.0, "decay": 1.5}, names=["leak", "slowleak"])
    assert "slowleak" in d.screen.tied_with("leak")
    slow = next(r for r in d.refits if r.name == "slowleak")
    assert d.misfit.n_eff * math.log(slow.sse_after / d.best.sse_after) > 10.83  # chi2(1) at 1e-3
    assert d.kind == "missing_effect" and d.accepted == "leak" and not d.tie, str(d)


def test_nothing_missing_is_none():
    d = diagnosed({"base": 1.0})
    assert d.kind == "none" and d.accepted is None, str(d)
    assert d.misfit.chi2 == pytest.approx(1.0, abs=0.1)


def test_misfit_outside_the_library_is_said_so():
    # a ripple no candidate can make: nothing explains it, chi2/n far above 1
    d = diagnosed({"base": 1.0, "ripple": 1.0})
    assert d.kind == "not_in_library" and d.accepted is None, str(d)
    assert d.misfit.chi2 > 2 and "not in the library" in d.verdict


def test_partial_when_the_best_candidate_leaves_most_of_the_misfit():
    # the decay is in the library, the ripple is not: the leak explains only part of the excess
    d = diagnosed({"base": 1.0, "decay": 1.0, "ripple": 2.5}, names=["leak", "vent"])
    expected = _explained_share({"base": 1.0, "decay": 1.0, "ripple": 2.5})
    assert 0.2 < expected < 0.5  # the case is built so
    assert d.kind == "partial" and d.accepted == "leak", str(d)
    assert d.explained_fraction == pytest.approx(expected, abs=0.1)


def _explained_share(truth) -> float:
    """Share of the structured misfit (SSE - n) that adding the decay removes, from the shapes alone."""
    sse0 = sse1 = 0.0
    for i, _ in enumerate(RUNS):
        ripple = truth["ripple"] * _shape("ripple", i)
        decay = truth["decay"] * _shape("decay", i)
        base = _shape("base", i)
        for keep in (True, False):
            # best fit of base.a alone (and of base.a + decay when keep is False)
            X = np.column_stack([base] if keep else [base, _shape("decay", i)])
            y = base + decay + ripple
            coef, *_ = np.linalg.lstsq(X, y, rcond=None)
            r = (y - X @ coef) / SIGMA
            if keep:
                sse0 += r @ r
            else:
                sse1 += r @ r
    return (sse0 - sse1) / sse0  # the noise adds n to both; the excess is the shapes' misfit


def test_every_verdict_names_its_kind_in_the_json():
    d = diagnosed({"base": 1.0, "decay": 1.0})
    out = d.to_dict()
    assert out["verdict_kind"] == d.kind and out["effects"] == d.effects
    assert math.isclose(out["misfit"]["chi2_per_n"], d.misfit.chi2)


def test_a_candidate_that_leaves_structure_is_partial_not_named():
    # the leak removes most of the misfit, but a ripple no candidate makes stays far above the noise:
    # naming the leak as "the" missing effect would be a confident claim the data do not support
    truth = {"base": 1.0, "decay": 1.0, "ripple": 1.0}
    expected = _explained_share(truth)
    assert 0.5 < expected < 0.9  # the case is built so: most of the excess, not all
    d = diagnosed(truth, names=["leak", "vent"])
    assert d.kind == "partial" and d.leaves_structure and d.accepted == "leak", str(d)
    assert d.explained_fraction == pytest.approx(expected, abs=0.1)
    assert "P1" in d.explanation  # where the misfit is left


def test_the_right_effect_alone_is_named_not_partial():
    d = diagnosed({"base": 1.0, "decay": 1.0}, names=["leak", "vent"])
    assert d.kind == "missing_effect" and not d.leaves_structure and d.accepted == "leak", str(d)
