"""The score test and the diagnosis on toy campaigns with a known hidden effect."""

import types

import numpy as np
import pytest

from correlate.calibrate import calibrate
from correlate.calibrate.toy import toy_campaign, toy_candidates, toy_parameter, toy_problem
from correlate.diagnose import NO_EFFECT, EffectCandidate, diagnose, screen
from correlate.errors import ParameterError


def _calibrated(hidden, seed, **kw):
    measured, settings = toy_campaign(hidden, seed=seed, **kw)
    prob = toy_problem(measured, settings, stride=2)
    res = calibrate(prob)
    return prob.with_values(res.values), res


@pytest.fixture(scope="module")
def heat_case():
    # truth form (|dT|^(4/3) law) differs from the library form (linear in dT)
    return _calibrated({"truth.heat_loss_k": 20.0}, seed=100)


@pytest.fixture(scope="module")
def leak_case():
    # truth form (linear Darcy flow) differs from the library form (sqrt orifice flow)
    return _calibrated({"truth.leak_k": 3e-6}, seed=200)


@pytest.fixture(scope="module")
def null_case():
    return _calibrated({}, seed=300)


def test_score_test_ranks_hidden_heat_loss_first(heat_case):
    prob, res = heat_case
    scr = screen(prob, res, toy_candidates())
    top = scr.scores[0]
    assert top.name == "heat_loss:toy" and top.admissible
    assert top.p_value < 1e-6
    # one simulation per run and effect parameter
    assert scr.n_simulations == len(toy_candidates()) * len(prob.run_ids)
    # the predicted drop is LM s2
    assert top.predicted_drop == pytest.approx(top.lm * scr.s2, rel=1e-9)
    # heat loss shows in the pressure after separation (plateau) and restitution
    assert top.where[0]["target"] == "P1"
    assert "removes energy, not mass" in top.explanation


def test_diagnosis_accepts_heat_loss_and_recovers_a_plausible_coefficient(heat_case):
    prob, res = heat_case
    d = diagnose(prob, res, toy_candidates())
    assert d.accepted == "heat_loss:toy", str(d)
    best = d.best
    assert best.drop_fraction > 0.5
    # the truth k |dT|^(4/3) with |dT| ~ 10-30 K corresponds to a linear h = k |dT|^(1/3) of about 40-60 W/m^2/K
    assert 25 < best.fitted["heat_loss:toy.h"] < 100
    assert "heat_loss:toy" in d.verdict and "Why" in str(d)


def test_diagnosis_finds_hidden_leak(leak_case):
    prob, res = leak_case
    d = diagnose(prob, res, toy_candidates())
    assert d.accepted == "porosity_leak:toy", str(d)
    assert d.best.drop_fraction > 0.3
    heat = d.screen.score("heat_loss:toy")
    assert not heat.admissible  # a leak asks for a negative heat loss (the pressure recovers less)


def test_no_effect_accepted_when_none_is_missing(null_case):
    prob, res = null_case
    d = diagnose(prob, res, toy_candidates())
    assert d.accepted is None
    assert d.verdict == NO_EFFECT
    assert all(not r.accepted for r in d.refits)


def test_projection_matters():
    # The data differ from the model only by the vent area, which the model can recalibrate.  At the
    # uncalibrated start, leakage mimics the vent error: without the projection it looks like a large
    # gain; projected off what recalibrating vent_cda absorbs, it explains little.
    measured, settings = toy_campaign({}, truth={"vent_cda": 0.03}, seed=400, mount_hz=None)
    prob = toy_problem(measured, settings, free=("vent_cda",), stride=2)
    x = prob.values()
    r0 = prob.residual(x)
    steps = [1e-2 * p.scale for p in prob.parameters]
    X = prob.sensitivities(x, prob.free_keys, steps, r0=r0)
    at_start = types.SimpleNamespace(residual=r0, jacobian=X, values=x, n_eff=float(prob.n))
    leak = [c for c in toy_candidates() if c.name == "porosity_leak:toy"]
    raw = screen(prob, at_start, leak, project=False).scores[0]
    proj = screen(prob, at_start, leak, project=True).scores[0]
    assert raw.predicted_fraction > 0.2
    assert proj.predicted_fraction < 0.5 * raw.predicted_fraction
    # after the real calibration nothing is attributed to leakage
    res = calibrate(prob)
    d = diagnose(prob.with_values(res.values), res, leak)
    assert d.accepted is None


def test_identical_candidates_are_a_tie_with_a_separation(leak_case):
    prob, res = leak_case
    leak = toy_parameter("porosity_leak:toy.area")
    cands = [EffectCandidate("porosity_leak:toy", [leak]), EffectCandidate("vent_discharge", [leak])]
    d = diagnose(prob, res, cands, refit_top=2)
    assert d.screen.ties and d.screen.ties[0]["cosine"] == pytest.approx(1.0, abs=1e-9)
    assert d.accepted in ("porosity_leak:toy", "vent_discharge") and d.tie
    assert " or " in d.verdict
    assert "vent opens" in d.explanation  # the recorded separation of vent discharge and leakage


def test_candidate_validation():
    with pytest.raises(ParameterError):
        EffectCandidate("x", [])
    with pytest.raises(ParameterError):
        EffectCandidate("x", [toy_parameter("inflation_pressure", per_run=True)])


def test_candidate_already_in_the_model_is_reported(null_case):
    prob, res = null_case
    scr = screen(prob, res, [EffectCandidate("vent", [toy_parameter("vent_cda")])])
    assert scr.scores[0].error and "already a parameter" in scr.scores[0].error


def test_parallel_refits_validate_one_at_a_time(monkeypatch):
    """With REFIT_THREADS > 1 the first refits run in parallel threads; the held-out validation
    they call sets the warnings filters (as Study's does), so it must run one call at a time and
    leave the process's filters as they were."""
    import threading
    import time
    import warnings

    import correlate.diagnose.diagnosis as diagnosis

    lock, active, seen = threading.Lock(), [0], []

    def validate(values):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with lock:
                active[0] += 1
                seen.append(active[0])
            time.sleep(0.02)  # long enough for the other threads to come in meanwhile
            with lock:
                active[0] -= 1
        return 0.0

    def fake_refit(problem, calibration, cand, start, p_value, *, n_eff, validate=None, **kw):
        validate({})
        return types.SimpleNamespace(name=cand.name, error=None, sse_before=1.0, sse_after=0.5)

    monkeypatch.setattr(diagnosis, "refit", fake_refit)
    monkeypatch.setattr(diagnosis, "REFIT_THREADS", 3)
    names = ["a", "b", "c"]
    score = types.SimpleNamespace(admissible=True, predicted_drop=1.0, step={}, p_value=0.1)
    scr = types.SimpleNamespace(score=lambda name: score)
    filters = list(warnings.filters)
    out = diagnosis._refit_all(
        None,
        types.SimpleNamespace(n_eff=10.0),
        scr,
        {n: types.SimpleNamespace(name=n) for n in names},
        names,
        dict.fromkeys(names, 1.0),
        {},
        progress=lambda i, name: None,
        max_nfev=None,
        validate=validate,
        validation_before=0.0,
    )
    assert [r.name for r in out] == names  # in the order of promise, whatever thread finished first
    assert seen == [1, 1, 1]
    assert warnings.filters == filters


def test_model_step_is_the_joint_least_squares_step():
    """Frisch-Waugh-Lovell: the projected step of the effect (Zp = M Z on M r0) is the effect's part
    of the joint least-squares step of [X Z]; the model's part is then X+ (r0 - Z dph)."""
    from correlate.diagnose.score_test import _model_step, _projector

    rng = np.random.default_rng(4)
    X, Z, r0 = rng.normal(size=(200, 3)), rng.normal(size=(200, 2)), rng.normal(size=200)
    joint, *_ = np.linalg.lstsq(np.column_stack([X, Z]), r0, rcond=None)
    M = _projector(X)
    Zp = np.column_stack([M(Z[:, j]) for j in range(2)])
    dph, *_ = np.linalg.lstsq(Zp, M(r0), rcond=None)
    np.testing.assert_allclose(dph, joint[3:], rtol=1e-10)
    step = _model_step(X, r0, Z @ dph, ["a", "b", "c"])
    np.testing.assert_allclose([step["a"], step["b"], step["c"]], joint[:3], rtol=1e-10)
    assert _model_step(np.full((200, 3), np.nan), r0, Z @ dph, ["a", "b", "c"]) == {}


def test_model_start_stays_inside_the_bounds():
    from correlate.diagnose.diagnosis import _model_start

    prob = types.SimpleNamespace(
        parameter_set=types.SimpleNamespace(keys=["cd", "v"], lower=np.array([0.0, 1.0]), upper=np.array([1.0, 9.0]))
    )
    out = _model_start(prob, {"cd": 0.6, "v": 4.0, "fixed": 2.0}, {"cd": -1.3, "v": 0.5})
    assert out == {"cd": 0.3, "v": 4.5, "fixed": 2.0}  # cd half way to its bound 0, v moved
