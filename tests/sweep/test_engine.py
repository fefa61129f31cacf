"""Running sweeps: executors agree, interrupted sweeps resume, bad samples are isolated."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from correlate.errors import InputError, ParameterError
from correlate.sweep import DaskExecutor, Ishigami, Progress, SerialExecutor, TextProgress, load_sweep, run_sweep
from correlate.sweep.store import ResultStore

from .conftest import ishigami_spec

KEEP = ["sample_id", "seed", "status", "error", "x1", "x2", "x3", "y"]


class Stop(KeyboardInterrupt):
    """What Ctrl-C raises in the middle of a sweep."""


class StopAfter:
    """Ishigami that is interrupted when it is called for the (k+1)-th time."""

    def __init__(self, k):
        self.k, self.calls = k, 0

    def __call__(self, inputs, seed):
        if self.calls >= self.k:
            raise Stop()
        self.calls += 1
        return {**Ishigami()(inputs, seed), "session": 1.0}


class Session:
    """Ishigami that tags every result with the session that computed it."""

    def __init__(self, session):
        self.session = float(session)

    def __call__(self, inputs, seed):
        return {**Ishigami()(inputs, seed), "session": self.session}


class FailsNear:
    """Ishigami that raises for samples with x1 > limit (a bad input region)."""

    def __init__(self, limit):
        self.limit = limit

    def __call__(self, inputs, seed):
        if inputs["x1"] > self.limit:
            raise ValueError(f"solver diverged at x1 = {inputs['x1']:.3f}")
        return Ishigami()(inputs, seed)


class NaNBelow:
    def __call__(self, inputs, seed):
        return {"y": math.nan if inputs["x1"] < 0 else 1.0}


def test_serial_and_dask_local_cluster_give_the_same_results(tmp_path):
    spec = ishigami_spec(method="latin-hypercube", samples=120, seed=9)
    serial = run_sweep(spec, out=tmp_path / "serial", executor=SerialExecutor(), batch_size=16)
    with DaskExecutor(n_workers=2, processes=False) as ex:
        dask = run_sweep(spec, out=tmp_path / "dask", executor=ex, batch_size=7)
    assert serial.complete and dask.complete
    pd.testing.assert_frame_equal(serial.frame[KEEP], dask.frame[KEEP])
    assert dask.frame["sample_id"].tolist() == list(range(120))
    # the values are the Ishigami function of the stored inputs, not just equal to each other
    row = serial.frame.iloc[17]
    assert row["y"] == Ishigami()({"x1": row["x1"], "x2": row["x2"], "x3": row["x3"]}, 0)["y"]


def test_dask_worker_processes_give_the_same_results(tmp_path):
    spec = ishigami_spec(method="monte-carlo", samples=40, seed=3)
    serial = run_sweep(spec, out=tmp_path / "serial", executor=SerialExecutor())
    with DaskExecutor(n_workers=2, processes=True) as ex:
        dask = run_sweep(spec, out=tmp_path / "procs", executor=ex, batch_size=5)
        assert ex.workers == 2
    pd.testing.assert_frame_equal(serial.frame[KEEP], dask.frame[KEEP])
    assert dask.frame["worker"].nunique() >= 1


def test_interrupted_sweep_resumes_running_only_the_missing_samples(tmp_path):
    spec = ishigami_spec(method="monte-carlo", samples=50, seed=4)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out=out, executor=SerialExecutor(), task=StopAfter(23), batch_size=5)
    # four whole batches were stored; the interrupted fifth (samples 20-24) was not
    first = load_sweep(out).frame
    assert first["sample_id"].tolist() == list(range(20))
    assert not list((out / "parts").glob(".*"))  # no temporary file left behind
    resumed = run_sweep(spec, out=out, executor=SerialExecutor(), task=Session(2), batch_size=5)
    assert resumed.complete and resumed.ran == 30 and resumed.skipped == 20
    by_session = resumed.frame.groupby("session")["sample_id"].apply(list)
    assert by_session[1.0] == list(range(20))  # kept, not run again
    assert by_session[2.0] == list(range(20, 50))  # only the missing ones ran
    # and the results equal an uninterrupted sweep
    whole = run_sweep(spec, out=tmp_path / "whole", executor=SerialExecutor())
    pd.testing.assert_frame_equal(resumed.frame[KEEP], whole.frame[KEEP])


def test_limit_then_resume_on_dask(tmp_path):
    spec = ishigami_spec(method="latin-hypercube", samples=30, seed=5)
    out = tmp_path / "run"
    part = run_sweep(spec, out=out, executor=SerialExecutor(), task=Session(1), limit=12, batch_size=4)
    assert part.missing == list(range(12, 30)) and not part.complete
    with DaskExecutor(n_workers=2, processes=False) as ex:
        rest = run_sweep(spec, out=out, executor=ex, task=Session(2), batch_size=4)
    assert rest.ran == 18
    assert (rest.frame["session"] == 1.0).sum() == 12
    # a third call finds nothing to do and starts no cluster
    again = run_sweep(spec, out=out, task=Session(3))
    assert again.ran == 0 and set(again.frame["session"]) == {1.0, 2.0}


@pytest.mark.parametrize("executor", ["serial", "dask"])
def test_a_failing_sample_is_recorded_not_fatal(tmp_path, executor):
    spec = ishigami_spec(method="monte-carlo", samples=40, seed=6)
    task = FailsNear(2.5)
    if executor == "serial":
        res = run_sweep(spec, out=tmp_path / "r", executor=SerialExecutor(), task=task, batch_size=8)
    else:
        with DaskExecutor(n_workers=2, processes=False) as ex:
            res = run_sweep(spec, out=tmp_path / "r", executor=ex, task=task, batch_size=8)
    bad = res.frame["x1"] > 2.5
    assert bad.any() and (~bad).any()
    assert (res.frame.loc[bad, "status"] == "failed").all()
    assert (res.frame.loc[~bad, "status"] == "ok").all()
    assert res.frame.loc[bad, "error"].str.startswith("ValueError: solver diverged at x1 = ").all()
    assert res.frame.loc[bad, "y"].isna().all()
    assert res.summary()["failed"] == int(bad.sum())


def test_retry_failed_runs_only_the_failed_samples(tmp_path):
    spec = ishigami_spec(method="monte-carlo", samples=30, seed=6)
    out = tmp_path / "r"
    first = run_sweep(spec, out=out, executor=SerialExecutor(), task=FailsNear(2.0))
    n_failed = len(first.failed)
    assert n_failed > 0
    again = run_sweep(spec, out=out, executor=SerialExecutor(), task=Session(2), retry_failed=True)
    assert again.ran == n_failed and again.failed.empty
    assert sorted(again.frame.loc[again.frame["session"] == 2.0, "sample_id"]) == sorted(first.failed["sample_id"])


def test_non_finite_output_is_a_failed_sample(tmp_path):
    res = run_sweep(
        ishigami_spec(method="monte-carlo", samples=20), out=tmp_path / "r", executor=SerialExecutor(), task=NaNBelow()
    )
    neg = res.frame["x1"] < 0
    assert (res.frame.loc[neg, "status"] == "failed").all()
    assert res.frame.loc[neg, "error"].str.contains("not finite").all()


def test_folder_of_another_spec_is_refused_unless_fresh(tmp_path):
    out = tmp_path / "r"
    run_sweep(ishigami_spec(method="monte-carlo", samples=10, seed=1), out=out, executor=SerialExecutor())
    other = ishigami_spec(method="monte-carlo", samples=10, seed=2)
    with pytest.raises(ParameterError, match="different sweep spec"):
        run_sweep(other, out=out, executor=SerialExecutor())
    res = run_sweep(other, out=out, executor=SerialExecutor(), fresh=True)
    assert res.ran == 10 and res.skipped == 0


def test_non_sweep_folder_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ParameterError, match="not empty"):
        run_sweep(ishigami_spec(method="monte-carlo", samples=4), out=tmp_path, executor=SerialExecutor())
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_damaged_part_is_a_clear_error(tmp_path):
    out = tmp_path / "r"
    run_sweep(ishigami_spec(method="monte-carlo", samples=8), out=out, executor=SerialExecutor(), batch_size=4)
    part = ResultStore(out).part_files()[0]
    part.write_bytes(part.read_bytes()[:40])
    with pytest.raises(InputError, match="result part cannot be read"):
        load_sweep(out)


def test_progress_reports_rate_and_time_left(tmp_path):
    seen: list[Progress] = []
    run_sweep(
        ishigami_spec(method="monte-carlo", samples=30),
        out=tmp_path / "r",
        executor=SerialExecutor(),
        batch_size=10,
        progress=seen.append,
    )
    assert [p.done for p in seen] == [0, 10, 20, 30]
    assert all(p.todo == 30 for p in seen)
    assert seen[-1].eta == 0.0 and seen[-1].rate > 0
    assert math.isnan(seen[0].eta)


def test_text_progress_line(tmp_path):
    import io

    buf = io.StringIO()
    bar = TextProgress(buf, interval=0.0)
    bar(Progress(done=25, todo=100, stored=0, total=100, failed=2, elapsed=5.0, rate=5.0, eta=15.0))
    line = buf.getvalue()
    assert "25/100" in line and "25.0%" in line and "5.0 runs/s" in line and "left 00:15" in line
    assert "2 failed" in line


def test_stored_results_reload_identically(tmp_path):
    res = run_sweep(ishigami_spec(method="sobol", samples=8), out=tmp_path / "r", executor=SerialExecutor())
    again = load_sweep(tmp_path / "r")
    pd.testing.assert_frame_equal(res.frame, again.frame)
    assert again.design.method == "sobol" and len(again.design) == len(res.design)


class EchoesInput:
    def __call__(self, inputs, seed):
        return {"x1": 1.0}


def test_output_named_like_an_input_is_a_failed_sample(tmp_path):
    res = run_sweep(
        ishigami_spec(method="monte-carlo", samples=3),
        out=tmp_path / "r",
        executor=SerialExecutor(),
        task=EchoesInput(),
    )
    assert (res.frame["status"] == "failed").all()
    assert res.frame["error"].str.contains("'x1' is an input").all()


def test_local_cluster_workers_run_without_the_statistical_profiler():
    # it samples the task thread every 10 ms under the GIL; only the dashboard would show it
    with DaskExecutor(n_workers=1, processes=False) as ex:
        callbacks = ex.client.run(lambda dask_worker: sorted(dask_worker.periodic_callbacks))
    assert callbacks and all("profile" not in names for names in callbacks.values())
