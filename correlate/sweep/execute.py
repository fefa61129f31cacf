"""Executors: where the batches of a sweep run.

A sweep is cut into batches of a few samples; each batch is one task for the
executor, so that the per-task overhead of a distributed scheduler is paid
once per batch, not once per simulation.  :func:`run_batch` runs one batch and
isolates failures: a sample whose task raises (any ``Exception``) is recorded
with ``status = "failed"`` and its error message, and the batch goes on.

- :class:`SerialExecutor` runs the batches in the calling process, one after
  the other (tiny sweeps, tests, debugging).
- :class:`DaskExecutor` runs them on Dask: on an embedded
  :class:`distributed.LocalCluster` it starts (the default), or on an existing
  scheduler given by its address (``tcp://host:8786``).

Both yield finished batches as they complete; the engine orders results by
sample id, so the results do not depend on the executor.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import time
from collections.abc import Iterator, Sequence
from typing import Any

from ..errors import ParameterError

OK, FAILED = "ok", "failed"


def _plain(v):
    """Numbers as float (JSON/Parquet friendly), names as str."""
    if isinstance(v, str):
        return v
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)):
        return float(v)
    raise TypeError(f"output value {v!r} is not a number or a name")


def run_batch(task, items: Sequence[tuple[int, int, dict]], outputs=()) -> list[dict[str, Any]]:
    """Run the samples of one batch.

    Parameters
    ----------
    task : callable
        ``task(inputs, seed) -> Run | dict``.
    items : sequence of (sample_id, seed, inputs)
    outputs : list of Output
        Applied to a returned Run (:func:`correlate.sweep.outputs.evaluate`).

    Returns
    -------
    list of dict
        One record per sample: ``sample_id``, ``status`` ("ok"/"failed"),
        ``error`` (message or ""), ``elapsed_s``, ``worker`` and the output
        columns.  A failure never raises; an interrupt (``KeyboardInterrupt``,
        ``SystemExit``) does.
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    if hasattr(task, "batch") and len(items) > 1:
        # the task runs the whole batch at once (SimulatorTask: parallel threads); time shared evenly
        t0 = time.perf_counter()
        results = task.batch([(dict(inputs), int(seed)) for _, seed, inputs in items])
        each = (time.perf_counter() - t0) / len(items)
        return [
            _record(sample_id, inputs, result, outputs, each, worker)
            for (sample_id, _, inputs), result in zip(items, results)
        ]
    records = []
    for sample_id, seed, inputs in items:
        t0 = time.perf_counter()
        try:
            result = task(dict(inputs), int(seed))
        except Exception as exc:  # noqa: BLE001  a failed sample is recorded, never stops the sweep
            result = exc
        records.append(_record(sample_id, inputs, result, outputs, time.perf_counter() - t0, worker))
    return records


def _record(sample_id, inputs, result, outputs, elapsed, worker) -> dict[str, Any]:
    """The record of one sample from its task result (a Run, a dict of outputs, or the exception it raised)."""
    from ..data import Run
    from .outputs import evaluate
    from .tasks import EXTRA_KEY

    rec: dict[str, Any] = {"sample_id": int(sample_id), "status": OK, "error": ""}
    try:
        if isinstance(result, Exception):
            raise result
        if isinstance(result, Run):
            values = evaluate(result, list(outputs)) if outputs else {}
            values.update(result.meta.get(EXTRA_KEY, {}))
            if not values:
                raise ParameterError(
                    "the task returned a Run but the spec keeps no outputs", expected="[[outputs]] tables"
                )
        elif isinstance(result, dict):
            values = result
        else:
            raise TypeError(f"the task returned {type(result).__name__}, expected a Run or a dict")
        values = {str(k): _plain(v) for k, v in values.items()}
        bad = [k for k, v in values.items() if isinstance(v, float) and not math.isfinite(v)]
        if bad:
            raise ValueError(f"output {bad[0]!r} is not finite ({values[bad[0]]})")
        clash = [k for k in values if k in rec or k in inputs or k in ("seed", "elapsed_s", "worker")]
        if clash:
            raise ValueError(f"output name {clash[0]!r} is an input or reserved column name")
        rec.update(values)
    except Exception as exc:  # noqa: BLE001  a failed sample is recorded, never stops the sweep
        rec["status"] = FAILED
        rec["error"] = f"{type(exc).__name__}: {exc}"
    rec["elapsed_s"] = elapsed
    rec["worker"] = worker
    return rec


class _Job:
    """Task and outputs sent to every worker once, as one object (a bare list
    would be scattered item by item)."""

    def __init__(self, task, outputs):
        self.task, self.outputs = task, outputs


def _run_job(job: _Job, batch):
    return run_batch(job.task, batch, job.outputs)


class SerialExecutor:
    """Run every batch in the calling process, in order."""

    name = "serial"
    workers = 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map_batches(self, task, batches, outputs=()) -> Iterator[tuple[int, list[dict]]]:
        for i, batch in enumerate(batches):
            yield i, run_batch(task, batch, outputs)

    def describe(self) -> dict:
        return {"executor": self.name, "workers": 1}


def _worker_version() -> str:
    import correlate

    return correlate.__version__


class DaskExecutor:
    """Run batches on Dask.

    Parameters
    ----------
    address : str, optional
        Scheduler address (``tcp://host:8786``) of an existing cluster.  When
        omitted, an embedded :class:`distributed.LocalCluster` is started and
        closed again when the executor is closed.
    n_workers : int, optional
        Workers of the local cluster (default: the number of CPUs).
    threads_per_worker : int
        Threads per local worker; 1 suits the GIL-bound simulator.
    processes : bool
        Local workers as processes (True, real parallelism) or threads in this
        process (False: fast to start, for tests).
    max_in_flight : int, optional
        Batches submitted ahead of the finished ones (default 4 per worker
        thread): bounds memory and lets an interrupt stop quickly.
    timeout : float
        Seconds to wait for the scheduler and for at least one worker [s].
    """

    name = "dask"

    def __init__(
        self,
        address: str | None = None,
        *,
        n_workers: int | None = None,
        threads_per_worker: int = 1,
        processes: bool = True,
        max_in_flight: int | None = None,
        timeout: float = 30.0,
        dashboard: bool = False,
    ):
        if n_workers is not None and n_workers < 1:
            raise ParameterError(f"{n_workers} workers", field="parameter 'n_workers'", expected="at least 1")
        self.address = address
        self.n_workers = n_workers
        self.threads_per_worker = threads_per_worker
        self.processes = processes
        self.max_in_flight = max_in_flight
        self.timeout = timeout
        self.dashboard = dashboard
        self.cluster = None
        self.client = None

    def __enter__(self):
        import warnings

        from distributed import Client, LocalCluster

        if self.address is None:
            import dask

            n = self.n_workers or os.cpu_count() or 1
            # the workers' statistical profiler samples the task thread's stack every 10 ms while
            # holding the GIL: about 8 % of a 4 ms simulation; it only feeds the dashboard
            quiet = {} if self.dashboard else {"distributed.worker.profile.enabled": False}
            with warnings.catch_warnings(), dask.config.set(quiet):
                warnings.simplefilter("ignore")  # dashboard/port notices
                self.cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=self.threads_per_worker,
                    processes=self.processes,
                    dashboard_address=":0" if self.dashboard else None,
                    silence_logs=logging.CRITICAL,
                )
            self.client = Client(self.cluster, set_as_default=False)
        else:
            try:
                self.client = Client(self.address, timeout=self.timeout, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ParameterError(
                    f"cannot reach the Dask scheduler ({exc})",
                    source=self.address,
                    field="option --scheduler",
                    expected="the address dask-scheduler printed, e.g. tcp://host:8786",
                ) from None
            try:
                self.client.wait_for_workers(1, timeout=self.timeout)
            except (TimeoutError, OSError):
                self.close()
                raise ParameterError(
                    f"the scheduler has no workers after {self.timeout:g} s",
                    source=self.address,
                    field="option --scheduler",
                    expected="dask-worker processes connected",
                ) from None
            self._check_versions()
        return self

    def _check_versions(self):
        import correlate

        try:
            versions = self.client.run(_worker_version)
        except Exception as exc:  # noqa: BLE001  any worker-side failure means correlate is not importable there
            self.close()
            raise ParameterError(
                f"the Dask workers cannot import correlate ({exc})",
                source=self.address,
                expected=f"correlate {correlate.__version__} installed on every worker",
            ) from None
        wrong = {w: v for w, v in versions.items() if v != correlate.__version__}
        if wrong:
            w, v = next(iter(wrong.items()))
            self.close()
            raise ParameterError(
                f"worker {w} runs correlate {v}, this client {correlate.__version__}",
                source=self.address,
                expected="the same correlate version on every worker",
            )

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self):
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    @property
    def workers(self) -> int:
        if self.client is None:
            return self.n_workers or 0
        return sum(w.get("nthreads", 1) for w in self.client.scheduler_info(n_workers=-1)["workers"].values())

    def describe(self) -> dict:
        return {
            "executor": self.name,
            "scheduler": self.address or "local cluster",
            "workers": self.workers,
            "processes": self.processes if self.address is None else None,
        }

    def map_batches(self, task, batches, outputs=()) -> Iterator[tuple[int, list[dict]]]:
        from distributed import as_completed

        if self.client is None:
            raise RuntimeError("DaskExecutor used outside its with-block")
        batches = list(batches)
        if not batches:
            return
        # the task and outputs go to every worker once, not with each batch
        try:
            import cloudpickle

            cloudpickle.dumps(task)
        except Exception as exc:  # noqa: BLE001  cloudpickle raises many types
            raise ParameterError(
                f"the task {task!r} cannot be sent to Dask workers: {exc}",
                expected="a picklable task (a module-level function or class instance)",
            ) from None
        job_f = self.client.scatter(_Job(task, tuple(outputs)), broadcast=True, hash=False)
        limit = self.max_in_flight or max(4 * max(self.workers, 1), 2)
        pending = iter(enumerate(batches))
        live: dict = {}
        ac = as_completed(loop=self.client.loop)

        def submit_next():
            try:
                i, batch = next(pending)
            except StopIteration:
                return False
            fut = self.client.submit(_run_job, job_f, batch, pure=False, key=f"sweep-batch-{i}-" + os.urandom(4).hex())
            live[fut.key] = (i, fut)
            ac.add(fut)
            return True

        for _ in range(limit):
            if not submit_next():
                break
        try:
            for fut in ac:
                i, _ = live.pop(fut.key)
                try:
                    records = fut.result()
                except Exception as exc:  # noqa: BLE001  a failed batch is recorded per sample
                    records = [
                        {
                            "sample_id": int(sid),
                            "status": FAILED,
                            "elapsed_s": 0.0,
                            "worker": "",
                            "error": f"batch lost on the cluster: {type(exc).__name__}: {exc}",
                        }
                        for sid, _seed, _inp in batches[i]
                    ]
                fut.release()
                submit_next()
                yield i, records
        finally:
            for _i, fut in live.values():
                fut.cancel()
