"""Batched and concurrent simulation in FitProblem: the same runs, cache and counts as one by one."""

import threading
import time

import numpy as np
import pytest

from correlate.calibrate import FitProblem
from correlate.calibrate.problem import simulate_together
from correlate.calibrate.toy import toy_campaign, toy_parameter, toy_predictor, toy_problem


@pytest.fixture(scope="module")
def campaign():
    return toy_campaign(seed=3, mount_hz=None)


def _problem(campaign, predict_run):
    measured, settings = campaign
    prob = toy_problem(measured, settings, free=("vent_cda",))
    return FitProblem(prob.measured, prob.targets, prob.parameters, predict_run=predict_run)


def _batched(settings, log):
    """The toy prediction with a batch form that records which runs ran at once."""
    base = toy_predictor(settings)
    active, lock = set(), threading.Lock()

    def predict_run(rid, params):
        return base(rid, params)

    def many(rid, list_of_params):
        with lock:
            active.add(rid)
            log.append(set(active))
        time.sleep(0.05)  # long enough for the other runs' batches to start meanwhile
        out = [base(rid, p) for p in list_of_params]
        with lock:
            active.discard(rid)
        return out

    predict_run.many = many
    return predict_run


def test_runs_of_one_evaluation_are_simulated_at_once_and_match_one_by_one(campaign, monkeypatch):
    import correlate.calibrate.problem as problem

    monkeypatch.setattr(problem, "BATCH_THREADS", 2)  # the default is one thread (measured faster)
    _, settings = campaign
    log = []
    batched = _problem(campaign, _batched(settings, log))
    serial = _problem(campaign, toy_predictor(settings))
    assert len(batched.run_ids) > 1
    sets = [batched.values(), {**batched.values(), "vent_cda": batched.values()["vent_cda"] * 1.1}]
    got, want = batched.simulate_many(sets), serial.simulate_many(sets)
    for g, w in zip(got, want):
        assert list(g) == list(w) == batched.run_ids
        for rid in g:
            for ch in w[rid]:
                np.testing.assert_array_equal(g[rid][ch.name].values, ch.values)
    assert batched.n_simulations == serial.n_simulations == 2 * len(batched.run_ids)
    # the run batches overlapped in time (two or more threads), when the process may use two CPUs
    from correlate.calibrate.problem import _cpu_count

    if _cpu_count() > 1:
        assert max(len(a) for a in log) > 1


def test_simulate_together_equals_requests_one_by_one(campaign):
    _, settings = campaign
    a = _problem(campaign, toy_predictor(settings))
    b = a.with_parameters([toy_parameter("bag_volume", free=False)])
    v = a.values()
    # the second request asks a's first set again (simulated once); b's runs differ (bag_volume is set)
    requests = [(a, [v, {**v, "vent_cda": v["vent_cda"] * 0.9}]), (a.with_values({}), [v]), (b, [b.values()])]
    together = simulate_together(requests)
    n = a.n_simulations
    assert n == 3 * len(a.run_ids)
    # asked again one by one, every run comes from the cache: the same objects
    one_by_one = [p.simulate_many(sets) for p, sets in requests]
    assert a.n_simulations == n
    for t_req, o_req in zip(together, one_by_one):
        for t, o in zip(t_req, o_req):
            assert all(t[rid] is o[rid] for rid in o)


def test_concurrent_callers_share_the_cache_and_the_counts(campaign):
    _, settings = campaign
    calls = []
    base = toy_predictor(settings)

    def counting(rid, params):
        calls.append(rid)
        return base(rid, params)

    prob = _problem(campaign, counting)
    v = prob.values()
    sets = [{**v, "vent_cda": v["vent_cda"] * (1 + 0.01 * k)} for k in range(6)]
    derived = [prob.with_values({}) for _ in range(4)]
    out = [None] * 4

    def work(i):
        out[i] = derived[i].simulate_many(sets)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    # every caller got every run; no simulation was counted that did not happen
    assert all(len(o) == len(sets) and all(set(r) == set(prob.run_ids) for r in o) for o in out)
    assert prob.n_simulations == len(calls) >= len(sets) * len(prob.run_ids)


def test_a_problem_derived_with_other_parameters_keeps_the_blocks(campaign):
    _, settings = campaign
    prob = _problem(campaign, toy_predictor(settings))
    ext = prob.with_parameters([toy_parameter("bag_volume", free=True)])
    assert ext.blocks is prob.blocks and ext.free_keys != prob.free_keys
    sub = prob.subset(prob.run_ids[:1])  # other targets: blocks of their own
    assert sub.blocks is not prob.blocks and {b.run_id for b in sub.blocks} == {prob.run_ids[0]}
