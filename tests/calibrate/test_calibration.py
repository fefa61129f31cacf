"""Calibration on the toy drop simulator: recovery, identifiability, scalars, bad input."""

import math

import numpy as np
import pytest

from correlate.calibrate import ChannelTarget, FitParameter, FitProblem, ScalarTarget, calibrate, estimate_noise
from correlate.calibrate.crossval import cross_validate
from correlate.calibrate.toy import TOY_TRUTH, toy_campaign, toy_parameter, toy_predictor, toy_problem, toy_simulate
from correlate.data import Channel
from correlate.errors import ComparisonError, CorrelateWarning, InputError, ParameterError, SolverError
from correlate.synthetic import AnalyticDrop


@pytest.fixture(scope="module")
def clean_campaign():
    # white noise only (rigid mount): the textbook case for standard errors
    return toy_campaign(seed=11, mount_hz=None)


@pytest.fixture(scope="module")
def recovery(clean_campaign):
    measured, settings = clean_campaign
    prob = toy_problem(measured, settings, free=("vent_cda", "bag_volume", "inflation_pressure", "bag_radius"))
    return prob, calibrate(prob)


def test_recovers_true_parameters_within_standard_errors(recovery):
    _prob, res = recovery
    assert res.converged
    for p in res.parameters:
        truth = TOY_TRUTH[p.key]
        assert p.stderr is not None and p.stderr > 0
        # 3 standard errors: a 99.7 % interval for an unbiased estimate with honest errors
        assert abs(p.value - truth) < 3 * p.stderr, (p.key, p.value, truth, p.stderr)
    # white noise: the weighted SSE per residual is about 1 (chi2 with n - p dof, sd sqrt(2/n))
    assert abs(res.cost_after / (res.n - len(res.parameters)) - 1) < 6 * math.sqrt(2 / res.n)
    assert res.rho < 0.1 and not res.approximate
    assert res.gamma < 20 and res.not_identifiable == []


def test_result_report_and_dict(recovery):
    _prob, res = recovery
    text = str(res)
    for p in res.parameters:
        assert p.key in text
    assert "weighted SSE" in text and "simulations" in text
    d = res.to_dict()
    assert d["n_simulations"] == res.n_simulations > 0
    assert d["cost_after"] < d["cost_before"]
    import json

    json.dumps(d, allow_nan=False)  # JSON-serialisable without NaN


def test_simulations_are_counted(clean_campaign):
    measured, settings = clean_campaign
    calls = []
    base = toy_predictor(settings)

    def counting(rid, params):
        calls.append(rid)
        return base(rid, params)

    prob = toy_problem(measured, settings, free=("vent_cda",))
    prob = FitProblem(prob.measured, prob.targets, prob.parameters, predict_run=counting)
    res = calibrate(prob)
    assert res.n_simulations == len(calls)


def test_given_first_jacobian_saves_its_simulations(clean_campaign):
    """jacobian0 equal to the start's own finite differences: the same search, bit for bit, less
    that Jacobian's simulations (one per run and parameter: both parameters act on every run)."""
    measured, settings = clean_campaign
    free = ("vent_cda", "bag_volume")
    ref = calibrate(toy_problem(measured, settings, free=free))
    other = toy_problem(measured, settings, free=free)  # its own cache: given's starts empty
    h = 1e-2 * other.parameter_set.scales  # calibrate's forward steps (DIFF_STEP), inside the bounds here
    X0 = other.sensitivities(other.values(), other.free_keys, h)
    given = toy_problem(measured, settings, free=free)
    res = calibrate(given, jacobian0=X0)
    assert res.n_simulations == ref.n_simulations - len(free) * len(given.run_ids)
    assert res.values == ref.values and res.cost_after == ref.cost_after
    with pytest.raises(ParameterError, match="jacobian0"):
        calibrate(given, jacobian0=X0[:, :1])


def test_collinear_parameters_are_flagged(clean_campaign):
    # Cd and A enter the vent flow only as their product (docs/physics.md): perfectly collinear
    measured, settings = clean_campaign
    base = toy_predictor(settings)

    def predict(rid, params):
        params = dict(params)
        params["vent_cda"] = params.pop("cd") * params.pop("area")
        return base(rid, params)

    targets = [ChannelTarget(r, c) for r in measured for c in ("accel_plate_z", "P1")]
    params = [
        FitParameter("cd", 0.6, (0.1, 1.0), scale=0.05),
        FitParameter("area", 0.035, (1e-3, 0.2), scale=3e-3),
        toy_parameter("bag_volume"),
    ]
    res = calibrate(FitProblem(measured, targets, params, predict_run=predict), max_nfev=30)
    assert res.gamma > 20
    assert set(res.not_identifiable) >= {"cd", "area"}
    assert "bag_volume" not in res.not_identifiable
    assert "not identifiable" in str(res)


def test_insensitive_parameter_is_not_identifiable(clean_campaign):
    measured, settings = clean_campaign
    base = toy_predictor(settings)

    def predict(rid, params):
        params = dict(params)
        params.pop("unused")
        return base(rid, params)

    prob = toy_problem(measured, settings, free=("vent_cda",))
    prob = FitProblem(
        measured, prob.targets, prob.parameters + [FitParameter("unused", 1.0, (0, 2))], predict_run=predict
    )
    res = calibrate(prob)
    assert "unused" in res.not_identifiable and math.isinf(res.gamma)


def test_scalar_targets_only(clean_campaign):
    # the Pathfinder tables give only scalars: peak acceleration, stroke, rebound, peak pressure
    measured, settings = clean_campaign
    truth = {"vent_cda": TOY_TRUTH["vent_cda"], "bag_volume": TOY_TRUTH["bag_volume"]}  # the rest at the defaults
    truth_runs = {rid: toy_simulate({**truth, **s}, run_id=rid) for rid, s in settings.items()}
    targets = []
    for rid, run in truth_runs.items():
        for key, rel in (
            ("accel_plate_z.peak", 0.02),
            ("P1.peak", 0.01),
            ("stroke.peak", 0.02),
            ("rebound_velocity", 0.02),
        ):
            from correlate.calibrate import extract_scalar

            v = extract_scalar(run, key)
            targets.append(ScalarTarget(rid, key, v, sigma=rel * abs(v)))
    params = [toy_parameter("vent_cda"), toy_parameter("bag_volume")]
    res = calibrate(FitProblem(measured, targets, params, predict_run=toy_predictor(settings)))
    assert res.converged
    assert res.values["vent_cda"] == pytest.approx(TOY_TRUTH["vent_cda"], rel=0.02)
    assert res.values["bag_volume"] == pytest.approx(TOY_TRUTH["bag_volume"], rel=0.02)
    assert res.cost_after < 1e-3  # exact scalars of the truth: residual vanishes at the truth


def test_per_run_parameter_only_resimulates_its_run(clean_campaign):
    measured, settings = clean_campaign
    prob = toy_problem(
        measured,
        settings,
        free=("vent_cda", "bag_volume", "bag_radius"),
        extra=[toy_parameter("inflation_pressure", per_run=True)],
    )
    assert len(prob.free_keys) == 3 + len(measured)
    x = prob.values()
    before = prob.n_simulations
    prob.sensitivities(x, prob.free_keys, [1e-5, 1e-3, 1e-3] + [10.0] * len(measured))
    # base point (4 runs) + three shared entries (4 runs each) + one run per per-run entry
    assert prob.n_simulations - before == 4 * len(measured) + len(measured)
    res = calibrate(prob)
    for rid in measured:
        assert res.values[f"inflation_pressure[{rid}]"] == pytest.approx(TOY_TRUTH["inflation_pressure"], rel=0.01)


def test_noise_estimate_from_pre_trigger_and_high_pass():
    drop = AnalyticDrop(noise_accel=3.0, noise_pressure=20.0, seed=5, pre_trigger=0.03)
    run = drop.run()
    sigma, method = estimate_noise(run["accel_plate_z"])
    assert method == "pre-trigger"
    # 300 samples: the sample sd is within 4 of its standard errors sigma / sqrt(2 n)
    assert abs(sigma - 3.0) < 4 * 3.0 / math.sqrt(2 * 300)
    no_pre = run["P1"].window(0.0, None)
    sigma, method = estimate_noise(no_pre)
    assert method == "high-pass"
    assert sigma == pytest.approx(20.0, rel=0.15)


def test_cross_validation_improves_held_out_runs():
    measured, settings = toy_campaign(seed=21)
    prob = toy_problem(measured, settings, free=("vent_cda", "bag_volume", "inflation_pressure", "bag_radius"))
    cv = cross_validate(prob, ["drop01", "drop03"])
    assert cv.test_runs == ["drop02", "drop04"]
    assert cv.improved
    assert all(v > 0.5 for v in cv.improvement.values())
    assert "held out" in str(cv)
    with pytest.raises(InputError):
        cross_validate(prob, ["drop01"], ["drop01"])
    with pytest.raises(InputError):
        cross_validate(prob, ["nope"])


# --- bad input --------------------------------------------------------------------


def test_value_outside_bounds_is_a_parameter_error():
    with pytest.raises(ParameterError, match="outside its bounds"):
        FitParameter("vent_cda", 0.5, (0.0, 0.1))
    with pytest.raises(ParameterError):
        FitParameter("x", 1.0, (2.0, 1.0))
    with pytest.raises(ParameterError):
        FitParameter("x", float("nan"), (0, 1))


def test_window_without_samples_is_a_clear_error(clean_campaign):
    measured, settings = clean_campaign
    with pytest.raises(ComparisonError, match="window"):
        toy_problem(measured, settings, window=(5.0, 6.0))


def test_missing_measured_channel_is_a_clear_error(clean_campaign):
    measured, settings = clean_campaign
    with pytest.raises(ComparisonError, match="no measured channel 'F9'"):
        toy_problem(measured, settings, channels=("F9",))


def test_missing_simulated_channel_is_a_clear_error(clean_campaign):
    measured, settings = clean_campaign
    rng = np.random.default_rng(0)
    m = {
        rid: r.with_channel(Channel("F1", "force", rng.normal(size=r["P1"].n), dt=r["P1"].dt, t0=r["P1"].t0))
        for rid, r in measured.items()
    }
    prob = toy_problem(m, settings, channels=("F1",))
    with pytest.raises(ComparisonError, match="simulation of run .* has no channel 'F1'"):
        calibrate(prob)


def test_unknown_run_in_target_is_a_clear_error(clean_campaign):
    measured, settings = clean_campaign
    with pytest.raises(InputError, match="not among the measured runs"):
        FitProblem(
            measured, [ChannelTarget("ghost", "P1")], [toy_parameter("vent_cda")], predict_run=toy_predictor(settings)
        )


def test_fit_that_does_not_converge_warns(clean_campaign):
    measured, settings = clean_campaign
    prob = toy_problem(measured, settings)
    with pytest.warns(CorrelateWarning, match="did not converge"):
        res = calibrate(prob, max_nfev=2)
    assert not res.converged
    assert any("did not converge" in w for w in res.warnings)
    assert "NOT CONVERGED" in str(res)
    assert res.cost_after <= res.cost_before


def test_simulation_failure_mid_fit_keeps_best_point(clean_campaign):
    measured, settings = clean_campaign
    base = toy_predictor(settings)
    state = {"n": 0}

    def flaky(rid, params):
        state["n"] += 1
        if state["n"] > 12:
            raise SolverError("diverged", field=f"run '{rid}'")
        return base(rid, params)

    prob = toy_problem(measured, settings, free=("vent_cda", "bag_volume"))
    prob = FitProblem(measured, prob.targets, prob.parameters, predict_run=flaky)
    with pytest.warns(CorrelateWarning, match="stopped because a simulation failed"):
        res = calibrate(prob)
    # the best point found so far is kept (its simulations are cached), with a clear warning
    assert not res.converged and "diverged" in res.status
    assert res.cost_after <= res.cost_before


def test_search_steps_back_from_a_trial_point_that_fails(clean_campaign):
    # a solver that diverges on long jumps: more than half the way from the start to the truth in any
    # parameter, counted from the last point that simulated.  The first Gauss-Newton step (about 90 %
    # of the way) fails; a fit that stopped there would end at its start, one that steps back shrinks
    # its trust region and walks to the minimum in shorter steps
    measured, settings = clean_campaign
    keys = ("vent_cda", "bag_volume", "inflation_pressure", "bag_radius")
    base = toy_predictor(settings)
    prob = toy_problem(measured, settings, free=keys)
    start = np.array([prob.values()[k] for k in keys])
    span = np.array([TOY_TRUTH[k] for k in keys]) - start
    last = {"x": None, "failed": 0}

    def stiff(rid, params):
        x = np.array([params[k] for k in keys])
        if last["x"] is not None and np.max(np.abs(x - last["x"]) / np.abs(span)) > 0.5:
            last["failed"] += 1
            raise SolverError("diverged", field=f"run '{rid}'")
        out = base(rid, params)
        last["x"] = x
        return out

    prob = FitProblem(measured, prob.targets, prob.parameters, predict_run=stiff)
    res = calibrate(prob)
    assert last["failed"] >= 1  # the long step was tried and failed
    assert any("stepped back" in w for w in res.warnings)
    assert res.converged
    for p in res.parameters:  # the same minimum as the recovery test's
        assert abs(p.value - TOY_TRUTH[p.key]) < 3 * p.stderr, (p.key, p.value, p.stderr)


def test_no_free_parameter_is_an_error(clean_campaign):
    measured, settings = clean_campaign
    prob = toy_problem(measured, settings, free=())
    with pytest.raises(ParameterError, match="no parameter is free"):
        calibrate(prob)
