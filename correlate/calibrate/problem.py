"""A calibration problem, independent of any simulator.

A :class:`FitProblem` holds the measured runs, the targets (channels on
windows, scalars), the parameters, and a prediction function.  It turns a
parameter vector into the stacked, noise-weighted residual

    r = W^(1/2) (y - f)        r_i = sqrt(weight_i) (y_i - f_i) / sigma_i

over runs, channels and windows (simulated channels linearly interpolated onto
the measured time base), and counts every simulation it asks for.

The prediction is either

- ``predict_run(run_id, params) -> Run``: one run at a time, ``params`` the
  plain ``{name: value}`` of that run (per-run parameters resolved).  Results
  are cached per run and parameter values, so a finite-difference step of a
  per-run parameter re-simulates only its own run; or
- ``predict(params) -> {run_id: Run}``: all runs at once, with per-run
  parameters passed as ``"name[run_id]"``.

Prediction functions may be given an ``executor`` (a
``concurrent.futures.Executor``) to simulate independent runs in parallel.  A
``predict_run`` with a batch form ``predict_run.many(run_id, list_of_params)``
(the simulator's, :func:`correlate.calibrate.simulator.sim_predictor`) gets the
parameter sets of one call (the steps of a finite-difference Jacobian) as one
batch per run instead.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import math
import os
import threading
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..data import Run
from ..errors import ComparisonError, CorrelateError, InputError, SolverError
from .parameters import FitParameter, ParameterSet, merge_parameters
from .phases import PHASES, PhaseEvents, find_events
from .targets import ChannelTarget, ScalarTarget, estimate_noise, noise_correlation_time, pre_trigger_segment

#: Cached simulations kept per problem.
CACHE_SIZE = 512


@dataclasses.dataclass
class SimulationCounter:
    """Counts simulations (single-run solves) and prediction calls; shared by derived problems.

    Its ``lock`` guards the counts and the simulation cache the derived problems
    share, so that problems may simulate from several threads at once.
    """

    simulations: int = 0
    calls: int = 0
    cache_hits: int = 0
    lock: threading.Lock = dataclasses.field(default_factory=threading.Lock, repr=False, compare=False)


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


#: Threads the simulations of one batch (a residual evaluation's runs, a Jacobian, the screen's
#: candidates) may use.  One: most of a simulation holds the GIL (configuration load and
#: validation, reassembly, channels, the campaign's CFC reduction; only the kernel's step loop
#: releases it), so threads mostly queue for it and every batch waits for its slowest thread.
#: Measured on the 2-core machine (bench/RESULTS.md, issue 15): the diagnosis of hidden_heat_loss
#: took more process CPU and more wall time with threads than without, idle and loaded.
BATCH_THREADS = 1


def batch_threads() -> int:
    """Threads for one batch of simulations: :data:`BATCH_THREADS`, at most the CPUs this process may use."""
    return max(1, min(BATCH_THREADS, _cpu_count()))


@dataclasses.dataclass(frozen=True)
class Block:
    """The rows of the residual vector that belong to one target."""

    target: ChannelTarget | ScalarTarget
    rows: slice
    time: np.ndarray | None  # measured sample times [s] (None for a scalar)
    y: np.ndarray  # measured values [SI]
    sigma: float  # noise standard deviation [SI]
    sqrt_w: float  # sqrt(weight) / sigma
    phase: np.ndarray  # phase index per row (len(PHASES) for a scalar)
    noise_method: str
    tau: float | None = 1.0  # integrated autocorrelation time of the noise [rows]; None: unknown
    rho_noise: float = 0.0  # lag-1 autocorrelation of the noise (rows)
    tau_method: str = "scalar"  # "pre-trigger (k runs)", "scalar", "given", "unknown"

    @property
    def run_id(self) -> str:
        return self.target.run_id

    @property
    def name(self) -> str:
        return self.target.channel if isinstance(self.target, ChannelTarget) else self.target.name

    @property
    def is_scalar(self) -> bool:
        return isinstance(self.target, ScalarTarget)


class FitProblem:
    """Measured runs, targets, parameters and a prediction: everything a calibration needs.

    Parameters
    ----------
    measured : mapping of run id to Run
        The measured (reduced) runs.
    targets : sequence of ChannelTarget or ScalarTarget
    parameters : sequence of FitParameter
    predict_run : callable, optional
        ``predict_run(run_id, params) -> Run``.
    predict : callable, optional
        ``predict(params) -> {run_id: Run}``; give this or ``predict_run``.
    events : mapping of run id to PhaseEvents, optional
        Phase events per run; found from the measured runs when not given.
    executor : concurrent.futures.Executor, optional
        Runs independent single-run simulations in parallel (``predict_run`` only).
    name : str
        For reports.
    """

    def __init__(
        self,
        measured: Mapping[str, Run],
        targets: Sequence[ChannelTarget | ScalarTarget],
        parameters: Sequence[FitParameter],
        *,
        predict_run: Callable[[str, dict], Run] | None = None,
        predict: Callable[[dict], Mapping[str, Run]] | None = None,
        events: Mapping[str, PhaseEvents] | None = None,
        executor=None,
        name: str = "",
        _counter: SimulationCounter | None = None,
        _cache=None,
        _blocks: list[Block] | None = None,
    ):
        if (predict_run is None) == (predict is None):
            raise InputError("give exactly one of predict_run and predict", field="FitProblem")
        if not targets:
            raise InputError("a fit needs at least one target", field="targets", expected="channel or scalar targets")
        self.measured = dict(measured)
        self.targets = list(targets)
        self.predict_run_fn = predict_run
        self.predict_fn = predict
        self.executor = executor
        self.name = name
        self.counter = _counter or SimulationCounter()
        self._cache = _cache if _cache is not None else collections.OrderedDict()
        self.warnings: list[str] = []
        self._short: set[str] = set()
        run_ids: list[str] = []
        for tg in self.targets:
            if tg.run_id not in self.measured:
                raise InputError(
                    f"target {tg.label!r} names run {tg.run_id!r}, which is not among the measured runs",
                    field=f"target '{tg.label}'",
                    expected="one of " + ", ".join(self.measured),
                )
            if tg.run_id not in run_ids:
                run_ids.append(tg.run_id)
        self.run_ids = run_ids
        self.events: dict[str, PhaseEvents] = {}
        for rid in run_ids:
            if events is not None and rid in events:
                self.events[rid] = events[rid]
            else:
                try:
                    self.events[rid] = find_events(self.measured[rid])
                except CorrelateError:
                    self.events[rid] = PhaseEvents(0.0, 0.0, 0.0, source="none")
        self.parameters = list(parameters)
        self.parameter_set = ParameterSet(self.parameters, run_ids)
        # a problem derived with other parameters only has the same blocks: their noise estimates
        # are the costly part of building a problem, which the diagnosis does dozens of times
        self.blocks = _blocks if _blocks is not None else self._build_blocks()
        self.n = self.blocks[-1].rows.stop
        self._y = np.concatenate([b.y for b in self.blocks])
        self._sqrt_w = np.concatenate([np.full(b.y.size, b.sqrt_w) for b in self.blocks])

    # --- construction helpers ------------------------------------------------
    def _build_blocks(self) -> list[Block]:
        blocks, row = [], 0
        segments: dict[str, list[np.ndarray]] = {}
        for tg in self.targets:
            run = self.measured[tg.run_id]
            if isinstance(tg, ChannelTarget):
                if tg.channel not in run:
                    raise ComparisonError(
                        f"run {tg.run_id!r} has no measured channel {tg.channel!r}",
                        field=f"target '{tg.label}'",
                        expected="one of " + ", ".join(run.names),
                    )
                ch = run[tg.channel]
                t_all = ch.time
                lo, hi = tg.window if tg.window is not None else (t_all[0], t_all[-1])
                sel = (t_all >= lo - 1e-12) & (t_all <= hi + 1e-12) & np.isfinite(ch.values)
                idx = np.flatnonzero(sel)[:: int(tg.stride)]
                if idx.size < 3:
                    raise ComparisonError(
                        f"channel {tg.channel!r} of run {tg.run_id!r} has {idx.size} samples in the "
                        f"window {lo:g} .. {hi:g} s",
                        field=f"target '{tg.label}'",
                        expected="a window that overlaps the measured channel",
                    )
                if tg.sigma is None:
                    ev = self.events[tg.run_id]
                    # stay clear of the pulse foot: the 5 % threshold fires after the true first contact
                    quiet_end = (
                        ev.contact - max(2e-3, 0.05 * (ev.separation - ev.contact)) if ev.source != "none" else 0.0
                    )
                    sigma, method = estimate_noise(ch, pre_trigger_end=quiet_end)
                else:
                    sigma, method = float(tg.sigma), "given"
                t = np.array(t_all[idx])
                y = np.array(ch.values[idx])
                phase = self.events[tg.run_id].phase_of(t)
            else:
                t, y, sigma, method = None, np.array([tg.value]), float(tg.sigma), "given"
                phase = np.array([len(PHASES)])
            rows = slice(row, row + y.size)
            row += y.size
            blocks.append(Block(tg, rows, t, y, sigma, math.sqrt(tg.weight) / sigma, phase, method))
            if isinstance(tg, ChannelTarget):
                ev = self.events[tg.run_id]
                quiet_end = ev.contact - max(2e-3, 0.05 * (ev.separation - ev.contact)) if ev.source != "none" else 0.0
                seg = pre_trigger_segment(run[tg.channel], pre_trigger_end=quiet_end)
                if seg is not None:
                    segments.setdefault(tg.channel, []).append(seg)
        return self._noise_correlation(blocks, segments)

    @staticmethod
    def _noise_correlation(blocks: list[Block], segments: dict[str, list[np.ndarray]]) -> list[Block]:
        """Noise correlation time of every channel block from the pre-trigger noise of that channel.

        The segments of every run of a channel are pooled (one instrument, one reduction):
        200 samples per run alone give a noisy estimate.  A channel without any
        pre-trigger gets ``tau = None``; the calibration then falls back to the residual.
        """
        cache: dict[tuple[str, int], tuple[float, float]] = {}
        out = []
        for b in blocks:
            if b.is_scalar:
                out.append(b)
                continue
            segs = segments.get(b.name)
            if not segs:
                out.append(dataclasses.replace(b, tau=None, tau_method="unknown"))
                continue
            key = (b.name, int(b.target.stride))
            if key not in cache:
                cache[key] = noise_correlation_time(segs, stride=key[1])
            tau, rho1 = cache[key]
            out.append(dataclasses.replace(b, tau=tau, rho_noise=rho1, tau_method=f"pre-trigger ({len(segs)} runs)"))
        return out

    @property
    def noise_n_eff(self) -> float | None:
        """Effective sample size from the noise: sum of rows / tau over the blocks (None if any tau is unknown)."""
        if any(b.tau is None for b in self.blocks):
            return None
        return float(sum(b.y.size / b.tau for b in self.blocks))

    def derive(
        self,
        *,
        parameters: Sequence[FitParameter] | None = None,
        targets: Sequence[ChannelTarget | ScalarTarget] | None = None,
        name: str | None = None,
    ) -> FitProblem:
        """A problem with other parameters or targets, sharing prediction, cache and simulation counter."""
        measured = self.measured
        if targets is not None:
            wanted = {t.run_id for t in targets}
            measured = {k: v for k, v in self.measured.items() if k in wanted}
        return FitProblem(
            measured,
            list(self.targets if targets is None else targets),
            list(self.parameters if parameters is None else parameters),
            predict_run=self.predict_run_fn,
            predict=self.predict_fn,
            events=self.events,
            executor=self.executor,
            name=self.name if name is None else name,
            _counter=self.counter,
            _cache=self._cache,
            _blocks=self.blocks if targets is None else None,
        )

    def with_parameters(self, extra: Sequence[FitParameter]) -> FitProblem:
        """This problem with parameters added (or replaced by name)."""
        return self.derive(parameters=merge_parameters(self.parameters, extra))

    def with_values(self, values: Mapping[str, float], *, free: Mapping[str, bool] | None = None) -> FitProblem:
        """Starting values (vector keys, e.g. from a calibration) and free flags changed."""
        params = []
        for p in self.parameters:
            changes = {}
            if p.per_run:
                vals = {rid: float(values.get(f"{p.name}[{rid}]", p.value_for(rid))) for rid in self.run_ids}
                changes["value"] = vals
            elif p.name in values:
                changes["value"] = float(values[p.name])
            if free is not None and p.name in free:
                changes["free"] = bool(free[p.name])
            params.append(p.replace(**changes) if changes else p)
        return self.derive(parameters=params)

    def subset(self, run_ids: Sequence[str]) -> FitProblem:
        """The same problem restricted to the targets of some runs."""
        wanted = set(run_ids)
        targets = [t for t in self.targets if t.run_id in wanted]
        if not targets:
            raise InputError(
                "none of the runs " + ", ".join(run_ids) + " has a target",
                field="run_ids",
                expected="runs among " + ", ".join(self.run_ids),
            )
        params = []
        for p in self.parameters:
            if p.per_run and isinstance(p.value, Mapping):
                p = p.replace(value={k: v for k, v in p.value.items() if k in wanted} or p.value)
            params.append(p)
        return self.derive(targets=targets, parameters=params)

    # --- the vector ------------------------------------------------------------
    @property
    def free_keys(self) -> list[str]:
        return self.parameter_set.keys

    @property
    def x0(self) -> np.ndarray:
        return self.parameter_set.x0

    def values(self, x=None) -> dict[str, float]:
        """All vector entries (free and fixed) for a free vector ``x`` (default the start)."""
        return self.parameter_set.full_values(x)

    @property
    def y(self) -> np.ndarray:
        return self._y

    @property
    def sqrt_w(self) -> np.ndarray:
        """sqrt(weight)/sigma per row [1/SI unit of the row]."""
        return self._sqrt_w

    # --- simulation ------------------------------------------------------------
    @property
    def n_simulations(self) -> int:
        return self.counter.simulations

    def _run_key(self, run_id: str, params: Mapping[str, float]) -> tuple:
        return (id(self.predict_run_fn), run_id, tuple(sorted((k, float(v)) for k, v in params.items())))

    def simulate_many(self, value_sets: Sequence[Mapping[str, float]]) -> list[dict[str, Run]]:
        """Simulate every run for several parameter sets; runs already simulated come from the cache.

        Safe to call from several threads at once (on this problem or problems derived from it).
        """
        for vals in value_sets:
            self.parameter_set.check(vals)
        if self.predict_fn is not None:
            return self._simulate_many_whole(value_sets)
        jobs: dict[tuple, tuple[str, dict]] = {}
        found: dict[tuple, Run] = {}
        plan = self._plan(value_sets, jobs, found)
        self._execute(jobs, found)
        return [{rid: found[key] for rid, key in row.items()} for row in plan]

    def _plan(self, value_sets, jobs: dict, found: dict) -> list[dict[str, tuple]]:
        """Cache keys of every run of every set; cached runs into ``found``, the others into ``jobs``."""
        plan = []
        with self.counter.lock:
            for vals in value_sets:
                row = {}
                for rid in self.run_ids:
                    params = self.parameter_set.for_run(rid, vals)
                    key = self._run_key(rid, params)
                    row[rid] = key
                    if key in self._cache:
                        self.counter.cache_hits += 1
                        found[key] = self._cache[key]
                    elif key not in jobs:
                        jobs[key] = (rid, params)
                plan.append(row)
        return plan

    def _execute(self, jobs: dict, found: dict) -> None:
        """Simulate the jobs (one batch) and remember them."""
        if not jobs:
            return
        with self.counter.lock:
            self.counter.calls += 1
        items = list(jobs.items())
        batch = getattr(self.predict_run_fn, "many", None)
        if batch is not None and len(items) > 1:
            results = self._predict_batched(batch, [it[1] for it in items])
        elif self.executor is not None and len(items) > 1:
            results = list(self.executor.map(self._call_predict, [it[1] for it in items]))
        else:
            results = [self._call_predict(it[1]) for it in items]
        with self.counter.lock:
            self.counter.simulations += len(items)
            for (key, _), run in zip(items, results):
                self._remember(key, run)
                found[key] = run

    def _simulate_many_whole(self, value_sets: Sequence[Mapping[str, float]]) -> list[dict[str, Run]]:
        """simulate_many through ``predict(params) -> {run_id: Run}`` (one call per parameter set)."""
        out = []
        for vals in value_sets:
            key = ("batch", tuple(sorted(vals.items())))
            with self.counter.lock:
                hit = self._cache.get(key)
                if hit is not None:
                    self.counter.cache_hits += 1
                else:
                    self.counter.calls += 1
            if hit is not None:
                out.append(hit)
                continue
            runs = dict(self.predict_fn(dict(vals)))
            missing = [r for r in self.run_ids if r not in runs]
            if missing:
                raise SolverError(
                    "the prediction returned no run " + ", ".join(map(repr, missing)),
                    field="predict",
                    expected="one simulated run per measured run",
                )
            with self.counter.lock:
                self.counter.simulations += len(runs)
                self._remember(key, runs)
            out.append(runs)
        return out

    def _predict_batched(self, batch, jobs: list[tuple[str, dict]]) -> list[Run]:
        """The jobs through the prediction's batch form ``many(run_id, list_of_params)``: one batch per run.

        With :data:`BATCH_THREADS` above one the runs' batches go to parallel threads (the
        kernel's step loop releases the GIL); by default they run one after the other.
        """
        by_run: dict[str, list[int]] = {}
        for i, (rid, _) in enumerate(jobs):
            by_run.setdefault(rid, []).append(i)

        def one_run(rid: str) -> list[Run]:
            return batch(rid, [dict(jobs[i][1]) for i in by_run[rid]])

        workers = min(len(by_run), batch_threads())
        if workers > 1:
            with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
                per_run = dict(zip(by_run, pool.map(one_run, by_run)))
        else:
            per_run = {rid: one_run(rid) for rid in by_run}
        results: list[Run | None] = [None] * len(jobs)
        for rid, idx in by_run.items():
            for i, run in zip(idx, per_run[rid]):
                if not isinstance(run, Run):
                    raise SolverError(f"the prediction for run {rid!r} is not a Run", field="predict_run")
                results[i] = run
        return results

    def _call_predict(self, job):
        rid, params = job
        run = self.predict_run_fn(rid, dict(params))
        if not isinstance(run, Run):
            raise SolverError(f"the prediction for run {rid!r} is not a Run", field="predict_run")
        return run

    def _remember(self, key, value):
        self._cache[key] = value
        self._cache.move_to_end(key)
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)

    def simulate(self, values: Mapping[str, float] | None = None) -> dict[str, Run]:
        """Simulated runs at parameter values (vector keys; default the starting values)."""
        return self.simulate_many([self.values() if values is None else values])[0]

    # --- residuals -------------------------------------------------------------
    def model_values(self, runs: Mapping[str, Run]) -> np.ndarray:
        """The model's value f_i for every row (SI units), simulated channels interpolated onto the measured time."""
        f = np.empty(self.n)
        for b in self.blocks:
            run = runs[b.run_id]
            if b.is_scalar:
                f[b.rows] = b.target.evaluate(run)
                continue
            if b.name not in run:
                raise ComparisonError(
                    f"the simulation of run {b.run_id!r} has no channel {b.name!r}",
                    field=f"target '{b.target.label}'",
                    expected="a channel the simulator produces: " + ", ".join(run.names),
                )
            ch = run[b.name]
            t = ch.time
            if t[0] > b.time[0] + 1e-9 or t[-1] < b.time[-1] - 1e-9:
                self._short.add(b.target.label)
            f[b.rows] = np.interp(b.time, t, ch.values)
        if self._short:
            msg = (
                "the simulation does not cover the whole measured window of "
                + ", ".join(sorted(self._short))
                + ": its first/last values are held there"
            )
            if msg not in self.warnings:
                self.warnings = [w for w in self.warnings if not w.startswith("the simulation does not cover")]
                self.warnings.append(msg)
        if not np.all(np.isfinite(f)):
            bad = [b.target.label for b in self.blocks if not np.all(np.isfinite(f[b.rows]))]
            raise SolverError(
                "the simulation produced non-finite values in " + ", ".join(bad),
                field="predict",
                expected="finite simulated channels",
            )
        return f

    def residual_from_runs(self, runs: Mapping[str, Run]) -> np.ndarray:
        return self._sqrt_w * (self._y - self.model_values(runs))

    def residual(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """r = W^(1/2) (y - f) at parameter values (vector keys)."""
        return self.residual_from_runs(self.simulate(values))

    def residual_x(self, x) -> np.ndarray:
        return self.residual(self.values(x))

    def sse(self, values: Mapping[str, float] | None = None) -> float:
        r = self.residual(values)
        return float(r @ r)

    @staticmethod
    def sensitivity_sets(
        values: Mapping[str, float], keys: Sequence[str], steps: Sequence[float], *, base: bool = True
    ) -> list[dict[str, float]]:
        """The parameter sets :meth:`sensitivities` simulates: the base point (``base``), then one per key."""
        value_sets = [dict(values)] if base else []  # a given r0 saves the base simulation
        for k, h in zip(keys, steps):
            v = dict(values)
            v[k] = v[k] + h
            value_sets.append(v)
        return value_sets

    def sensitivities(
        self, values: Mapping[str, float], keys: Sequence[str], steps: Sequence[float], r0: np.ndarray | None = None
    ) -> np.ndarray:
        """Forward differences X = W^(1/2) df/dk (n x len(keys)) at ``values``.

        ``steps`` are signed parameter increments (negative for a backward
        difference at an upper bound).  X = -dr/dk.
        """
        value_sets = self.sensitivity_sets(values, keys, steps, base=r0 is None)
        sims = self.simulate_many(value_sets)
        if r0 is None:
            r_base, sims = self.residual_from_runs(sims[0]), sims[1:]
        else:
            r_base = r0
        cols = [-(self.residual_from_runs(s) - r_base) / h for s, h in zip(sims, steps)]
        return np.column_stack(cols) if cols else np.zeros((self.n, 0))

    # --- labels ------------------------------------------------------------------
    def row_labels(self) -> dict[str, np.ndarray]:
        """Per row: run id, target name, phase name (``"scalar"`` for scalar targets)."""
        runs, names, phases = [], [], []
        pnames = np.array(list(PHASES) + ["scalar"], dtype=object)
        for b in self.blocks:
            k = b.y.size
            runs.append(np.full(k, b.run_id, dtype=object))
            names.append(np.full(k, b.name, dtype=object))
            phases.append(pnames[b.phase])
        return {"run": np.concatenate(runs), "target": np.concatenate(names), "phase": np.concatenate(phases)}

    def describe(self) -> str:
        lines = [
            f"FitProblem {self.name or ''}: {len(self.run_ids)} run(s), {len(self.targets)} target(s), "
            f"{self.n} residuals, {len(self.free_keys)} free parameter(s)"
        ]
        for b in self.blocks:
            tau = "?" if b.tau is None else f"{b.tau:.3g}"
            lines.append(
                f"  {b.target.label:<28s} n={b.y.size:<6d} sigma={b.sigma:.4g} ({b.noise_method}), "
                f"noise tau={tau} ({b.tau_method})"
            )
        return "\n".join(lines)


def simulate_together(
    requests: Sequence[tuple[FitProblem, Sequence[Mapping[str, float]]]],
) -> list[list[dict[str, Run]]]:
    """:meth:`FitProblem.simulate_many` of several problems derived from one, as one batch.

    The simulations of all requests run together (in parallel threads), which
    balances the cores better than one request after the other; the results,
    the cache and the counts are those of the requests made one by one.
    Problems that do not share their prediction and cache are simulated one by one.
    """
    if not requests:
        return []
    first = requests[0][0]
    shared = all(
        p.predict_fn is None and p.predict_run_fn is first.predict_run_fn and p._cache is first._cache
        for p, _ in requests
    )
    if not shared:
        return [p.simulate_many(sets) for p, sets in requests]
    jobs: dict[tuple, tuple[str, dict]] = {}
    found: dict[tuple, Run] = {}
    plans = []
    for p, sets in requests:
        for vals in sets:
            p.parameter_set.check(vals)
        plans.append(p._plan(sets, jobs, found))
    first._execute(jobs, found)
    return [[{rid: found[key] for rid, key in row.items()} for row in plan] for plan in plans]
