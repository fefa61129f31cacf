"""Running a sweep: design, task, executor and results folder put together.

:func:`run_sweep` is the API behind ``correlate sweep SPEC``::

    from correlate.sweep import run_sweep, DaskExecutor

    result = run_sweep("landing.toml")                          # local Dask cluster
    result = run_sweep("landing.toml", executor=DaskExecutor("tcp://head:8786"))
    result.frame                                                # one row per sample
    result.sobol("peak_accel")                                  # with method = "sobol"

The same spec and seed give the same results on any executor: every sample's
inputs and seed come from the design, not from the executor, and results are
ordered by sample id.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from ..errors import ParameterError
from .design import Design, build_design
from .execute import FAILED, OK, DaskExecutor, SerialExecutor
from .spec import SweepSpec, load_spec, parse_spec
from .store import ResultStore
from .tasks import SimulatorTask, load_task

#: Largest automatic batch (samples per executor task).
MAX_AUTO_BATCH = 64


@dataclasses.dataclass(frozen=True)
class Progress:
    """State of a running sweep, passed to the progress callback.

    ``done`` counts samples finished in this call, out of ``todo``; ``stored``
    were already in the results folder.  ``rate`` [samples/s] and ``eta`` [s]
    are measured over this call.
    """

    done: int
    todo: int
    stored: int
    total: int
    failed: int
    elapsed: float
    rate: float
    eta: float

    @property
    def fraction(self) -> float:
        return 1.0 if self.todo == 0 else self.done / self.todo


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def format_progress(p: Progress, width: int = 28) -> str:
    """One line: bar, count, percentage, rate and time left."""
    filled = int(round(width * p.fraction))
    bar = "#" * filled + "." * (width - filled)
    failed = f", {p.failed} failed" if p.failed else ""
    return (
        f"[{bar}] {p.done}/{p.todo} {100 * p.fraction:5.1f}%  {p.rate:7.1f} runs/s  "
        f"elapsed {_clock(p.elapsed)}  left {_clock(p.eta)}{failed}"
    )


class TextProgress:
    """A progress callback that redraws one line on a stream (stderr by default)
    at most ``interval`` seconds apart, and ends the line when the sweep ends."""

    def __init__(self, stream=None, interval: float = 0.2):
        self.stream = stream if stream is not None else sys.stderr
        self.interval = interval
        self._last = -math.inf

    def __call__(self, p: Progress) -> None:
        now = time.monotonic()
        final = p.done >= p.todo
        if not final and now - self._last < self.interval:
            return
        self._last = now
        self.stream.write("\r" + format_progress(p) + ("\n" if final else ""))
        self.stream.flush()


@dataclasses.dataclass
class SweepResult:
    """The stored results of a sweep.

    Attributes
    ----------
    frame : pandas.DataFrame
        One row per stored sample, ordered by ``sample_id``: ``seed``,
        ``status``, ``error``, inputs (SI), outputs (SI), ``elapsed_s``, ``worker``.
    design : Design
    path : Path
        The results folder.
    ran : int
        Samples run by this call (0 when only loaded).
    skipped : int
        Samples found already stored and not run again.
    """

    frame: pd.DataFrame
    design: Design
    path: Path
    ran: int = 0
    skipped: int = 0
    executor: dict = dataclasses.field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def spec(self) -> SweepSpec:
        return self.design.spec

    @property
    def inputs(self) -> list[str]:
        return self.design.names

    @property
    def outputs(self) -> list[str]:
        fixed = {"sample_id", "seed", "status", "error", "elapsed_s", "worker", *self.inputs}
        return [c for c in self.frame.columns if c not in fixed]

    @property
    def ok(self) -> pd.DataFrame:
        return self.frame[self.frame["status"] == OK]

    @property
    def failed(self) -> pd.DataFrame:
        return self.frame[self.frame["status"] == FAILED]

    @property
    def missing(self) -> list[int]:
        """Design sample ids with no stored result."""
        have = set(self.frame["sample_id"].tolist())
        return [i for i in range(len(self.design)) if i not in have]

    @property
    def complete(self) -> bool:
        return len(self.frame) == len(self.design)

    def summary(self) -> dict:
        """Counts, per-output statistics of the successful samples (SI units) and the first errors."""
        ok = self.ok
        stats = {}
        for col in self.outputs:
            v = pd.to_numeric(ok[col], errors="coerce").dropna() if col in ok else pd.Series([], dtype=float)
            if len(v):
                stats[col] = {
                    "mean": float(v.mean()),
                    "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                    "min": float(v.min()),
                    "p50": float(v.quantile(0.5)),
                    "p99": float(v.quantile(0.99)),
                    "max": float(v.max()),
                }
        errors = self.failed["error"].value_counts().head(5) if len(self.failed) else pd.Series([], dtype=int)
        return {
            "title": self.spec.title,
            "path": str(self.path),
            "method": self.design.method,
            "samples": len(self.design),
            "stored": len(self.frame),
            "ok": int(len(ok)),
            "failed": int(len(self.failed)),
            "missing": len(self.design) - len(self.frame),
            "ran": self.ran,
            "skipped": self.skipped,
            "wall_s": self.wall_s,
            "rate_per_s": self.ran / self.wall_s if self.wall_s > 0 else None,
            "executor": self.executor,
            "inputs": self.inputs,
            "outputs": stats,
            "errors": [{"error": e, "samples": int(n)} for e, n in errors.items()],
        }

    # analysis shortcuts (see correlate.sweep.sensitivity / envelope)
    def sobol(self, output: str, **kw):
        from .sensitivity import sobol

        return sobol(self, output, **kw)

    def morris(self, output: str, **kw):
        from .sensitivity import morris

        return morris(self, output, **kw)

    def sensitivity(self, output: str, **kw):
        from .sensitivity import sensitivity

        return sensitivity(self, output, **kw)

    def exceedance(self, output: str, **kw):
        from .envelope import exceedance

        return exceedance(self, output, **kw)


def default_results_path(spec: SweepSpec) -> Path:
    """``<spec folder>/<spec name>.sweep`` (or ``./<title>.sweep`` for a spec not read from a file)."""
    if spec.source:
        src = Path(spec.source)
        return src.with_name(src.stem + ".sweep")
    return Path.cwd() / f"{spec.title}.sweep"


def make_task(spec: SweepSpec):
    """The task a spec describes: the simulator adapter or a named callable."""
    s = spec.sweep
    if s.task is not None:
        return load_task(s.task, spec.task, source=spec.source)
    return SimulatorTask(s.configuration, model=s.model, effects=s.effects, overrides=spec.overrides, rocks=spec.rocks)


def auto_batch_size(n_todo: int, workers: int) -> int:
    """About eight batches per worker (so the load balances and progress moves),
    at most ``MAX_AUTO_BATCH`` samples each."""
    if n_todo <= 0:
        return 1
    return max(1, min(MAX_AUTO_BATCH, math.ceil(n_todo / (8 * max(workers, 1)))))


def _as_spec(spec) -> SweepSpec:
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, dict):
        return parse_spec(spec)
    return load_spec(spec)


def run_sweep(
    spec,
    *,
    out: str | Path | None = None,
    executor=None,
    task=None,
    batch_size: int | None = None,
    progress: Callable[[Progress], None] | None = None,
    fresh: bool = False,
    retry_failed: bool = False,
    limit: int | None = None,
) -> SweepResult:
    """Run (or resume) a sweep and return its stored results.

    Parameters
    ----------
    spec : SweepSpec, dict or path
        The sweep spec (a path is read with :func:`load_spec`).
    out : path, optional
        Results folder (default: :func:`default_results_path`).  If it holds
        results of the same spec, their sample ids are skipped (resume).
    executor : SerialExecutor or DaskExecutor, optional
        Default: a :class:`DaskExecutor` on a local cluster started for this
        call and closed after it.  An executor already entered is used as is.
    task : callable, optional
        ``task(inputs, seed)``, instead of the one the spec names.
    batch_size : int, optional
        Samples per executor task (default: the spec's, else :func:`auto_batch_size`).
    progress : callable, optional
        Called with a :class:`Progress` after each batch.
    fresh : bool
        Remove the folder's earlier results of this sweep and start over.
    retry_failed : bool
        Run the stored failed samples again.
    limit : int, optional
        Run at most this many of the missing samples (the rest stay missing).

    Raises
    ------
    KeyboardInterrupt
        Passed on after the finished batches are safely stored.
    """
    spec = _as_spec(spec)
    design = build_design(spec)
    if task is None:
        task = make_task(spec)
        if hasattr(task, "check"):
            task.check()
    store = ResultStore.open(out or default_results_path(spec), spec, design, fresh=fresh)
    stored = store.stored_ids()
    if retry_failed:
        stored -= store.stored_ids(status=FAILED)
    todo = [i for i in range(len(design)) if i not in stored]
    if limit is not None:
        if limit < 0:
            raise ParameterError(f"limit {limit}", field="parameter 'limit'", expected="a count >= 0")
        todo = todo[:limit]
    frame = design.frame
    ids = frame["sample_id"].to_numpy()
    seeds = frame["seed"].to_numpy()
    names = design.names
    cols = {n: frame[n].tolist() for n in names}

    def item(i):
        return (int(ids[i]), int(seeds[i]), {n: cols[n][i] for n in names})

    own = executor is None
    if not todo:
        executor = SerialExecutor()  # nothing to run: no cluster to start
    elif own:
        executor = DaskExecutor()
    t0 = time.perf_counter()
    done = failed = 0
    entered = False
    try:
        if own or getattr(executor, "client", True) is None:
            executor.__enter__()
            entered = True
        t0 = time.perf_counter()  # rate and time left count from here, not from the cluster's start
        bs = batch_size or spec.sweep.batch_size or auto_batch_size(len(todo), executor.workers)
        batches = [[item(i) for i in todo[k : k + bs]] for k in range(0, len(todo), bs)]
        if progress is not None and todo:
            progress(Progress(0, len(todo), len(stored), len(design), 0, 0.0, 0.0, math.nan))
        for _, records in executor.map_batches(task, batches, spec.outputs):
            store.write_part(records, frame)
            done += len(records)
            failed += sum(r["status"] == FAILED for r in records)
            if progress is not None:
                el = time.perf_counter() - t0
                rate = done / el if el > 0 else 0.0
                eta = (len(todo) - done) / rate if rate > 0 else math.nan
                progress(Progress(done, len(todo), len(stored), len(design), failed, el, rate, eta))
        described = executor.describe()
    finally:
        wall = time.perf_counter() - t0
        if entered:
            executor.__exit__(None, None, None)
        if store.manifest_path.exists():
            store.update_manifest(last_run={"ran": done, "failed": failed, "wall_s": wall})
    result_frame = store.load()
    return SweepResult(result_frame, design, store.path, ran=done, skipped=len(stored), executor=described, wall_s=wall)


def load_sweep(path: str | Path) -> SweepResult:
    """The stored results of a sweep folder (no simulation is run)."""
    store = ResultStore(path)
    manifest = store.manifest()
    spec = parse_spec(manifest["spec"], source=manifest.get("spec_source"))
    design = build_design(spec)
    return SweepResult(store.load(), design, store.path)
