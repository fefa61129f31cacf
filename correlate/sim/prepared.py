"""Prepared simulators: parse, validate and assemble a configuration once, then run parameter variants.

``sim = prepare(config, model)`` does everything that does not depend on the
parameter values of a run: reading and validating the configuration,
assembling the kernel arrays and loading the compiled kernel.  Each
``sim.run(overrides)`` then changes only values:

- ``"<effect>.<param>"`` overrides (the model's effects) change the parameter
  vector ``P`` (and the initial states of effects that have any); the kernel
  data is shared with the prepared problem, nothing is re-assembled;
- ``"config.<key path>"`` overrides are applied to the prepared configuration
  and validated like any configuration (a bad value is the usual
  ``SchemaError`` / ``ParameterError``).  The kernel arrays are then rebuilt
  part by part (:func:`correlate.sim.assemble.reassemble`): only the parts that
  read a changed section of the configuration are computed again; a change of
  structure (a rock field, a layout key, a list entry: anything that changes
  an array shape) re-assembles the whole problem.

``sim.run_many(list_of_overrides)`` runs independent variants in parallel
threads: the integrator is compiled with ``nogil=True``, so the variants'
step loops run on all cores while Python builds the channels of those done.

Results are the same as :func:`correlate.sim.simulate` with the same
overrides, bit for bit (tested).
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import os
import threading
from collections.abc import Mapping, Sequence
from typing import Any

from ..data import Run
from .assemble import Problem, assemble, reassemble, with_effect_values
from .codegen import kernel_for
from .config import load_config
from .model import Model
from .simulate import default_model, resolve_model, run_problem, split_overrides  # noqa: F401  (default_model re-exported)
from .structs import make_kernel_data

#: Problems kept per prepared simulator, by configuration overrides.
CONFIG_CACHE = 16


def _config_key(cfg_over: Mapping[str, Any]) -> tuple | None:
    """A hashable key of configuration overrides (None when a value is not hashable: not cached)."""
    # the type too: 1, 1.0 and True are equal keys of a dict, not always equal to the schema
    key = tuple(sorted((k, type(v).__name__, v) for k, v in cfg_over.items()))
    try:
        hash(key)
    except TypeError:
        return None
    return key


@dataclasses.dataclass
class AssemblyCounter:
    """How the variants of a prepared simulator were built (for tests and benchmarks)."""

    shared: int = 0  # no override, or effect parameters only: the prepared kernel data
    partial: int = 0  # configuration values: only the changed parts rebuilt
    full: int = 0  # structure changed: the whole problem assembled again


class PreparedSimulator:
    """A configuration and a model, parsed, validated and assembled once.

    Parameters
    ----------
    config : str, Path, dict or Config
        A preset name, a TOML file, a raw dict or a loaded configuration.
    model : Model or str, optional
        Default: the configuration's baseline (:func:`default_model`).
    overrides : dict, optional
        Overrides applied to every run (the flat namespace).

    Attributes
    ----------
    config : Config
        The configuration with the prepared overrides.
    model : Model
        The model with the prepared overrides.
    problem : Problem
        The assembled problem of ``config`` and ``model``.
    """

    def __init__(self, config, model: Model | str | None = None, overrides: Mapping[str, Any] | None = None):
        cfg_over, eff_over = split_overrides(overrides)
        self._config_overrides = cfg_over
        # a loaded Config keeps its raw form before overrides: runs apply theirs to that
        self.config = load_config(config, cfg_over)
        model = resolve_model(self.config, model)
        self.model = model.with_params(**eff_over) if eff_over else model
        self.overrides = dict(overrides or {})
        self.problem = assemble(self.config, self.model)
        self.kernel = kernel_for(self.problem.library)
        self.assemblies = AssemblyCounter()
        self._lock = threading.Lock()
        # the problems of the last configuration overrides: variants that differ in effect values
        # only (a Jacobian's effect columns, a screen's steps, probes) share their configuration's
        self._by_config: collections.OrderedDict = collections.OrderedDict()

    def __repr__(self) -> str:
        return f"PreparedSimulator({self.config.name!r}, model={self.model.name!r})"

    # --- variants -----------------------------------------------------------------
    def problem_for(self, overrides: Mapping[str, Any] | None = None) -> Problem:
        """The assembled problem of one run: the prepared one with ``overrides`` applied.

        Raises
        ------
        ParameterError, SchemaError
            An unknown key, a value the configuration schema rejects, or an effect the model lacks.
        """
        cfg_over, eff_over = split_overrides(overrides)
        model = self.model.with_params(**eff_over) if eff_over else self.model
        if not cfg_over:
            self._count("shared")
            return with_effect_values(self.problem, model) if eff_over else self.problem
        key = _config_key(cfg_over)
        with self._lock:
            known = self._by_config.get(key) if key is not None else None
            if known is not None:
                self._by_config.move_to_end(key)
        if known is not None:
            # the same configuration: only the effect values differ (kernel data shared, as above)
            self._count("shared")
            return with_effect_values(known, model) if model is not known.model else known
        cfg = load_config(self.config, {**self._config_overrides, **cfg_over})
        prob, how = reassemble(self.problem, cfg, model)
        self._count(how)
        if key is not None:
            with self._lock:
                self._by_config[key] = prob
                while len(self._by_config) > CONFIG_CACHE:
                    self._by_config.popitem(last=False)
        return prob

    def _count(self, how: str) -> None:
        with self._lock:
            setattr(self.assemblies, how, getattr(self.assemblies, how) + 1)

    def all_overrides(self, overrides: Mapping[str, Any] | None) -> dict[str, Any]:
        """The prepared overrides updated with a run's own (what ``Run.meta["parameters"]`` records)."""
        return {**self.overrides, **dict(overrides or {})}

    # --- runs ---------------------------------------------------------------------
    def run(
        self,
        overrides: Mapping[str, Any] | None = None,
        *,
        run_id: str | None = None,
        t_end: float | None = None,
        sample_rate: float | None = None,
    ) -> Run:
        """Simulate one variant: the same Run as :func:`correlate.sim.simulate` with these overrides.

        Parameters
        ----------
        overrides : dict, optional
            ``{"<effect>.<param>": value, "config.<key path>": value}`` on top of the prepared ones.
        run_id : str, optional
            Id of the Run (default ``"sim-<configuration>"``).
        t_end : float, optional
            End time [s] (default: the configuration's ``end.t_end``).
        sample_rate : float, optional
            Output sample rate [Hz] (default: the configuration's ``output.sample_rate``).

        Raises
        ------
        ParameterError, SchemaError
            Bad override.
        SolverError
            The solve diverged, went stiff or ran out of its step or wall-time budget.
        """
        prob = self.problem_for(overrides)
        return run_problem(
            prob, parameters=self.all_overrides(overrides), run_id=run_id, t_end=t_end, sample_rate=sample_rate
        )

    def run_many(
        self,
        list_of_overrides: Sequence[Mapping[str, Any] | None],
        *,
        run_id: str | None = None,
        t_end: float | None = None,
        sample_rate: float | None = None,
        workers: int | None = None,
    ) -> list[Run]:
        """Simulate independent variants in parallel threads; the Runs in the order of the overrides.

        Every variant is built (and its overrides checked) in the calling thread before any is
        integrated, so a bad override raises before any work is done; the worker threads then
        integrate the variants (the step loop runs without the GIL) and build their channels.
        The first variant whose integration fails raises its error.

        Parameters
        ----------
        list_of_overrides : sequence of dict
            One override dict per variant (``None`` or ``{}``: the prepared problem).
        run_id, t_end, sample_rate
            As :meth:`run`, the same for every variant.
        workers : int, optional
            Threads (default: the CPUs this process may use, at most the number of variants).
        """
        return run_batch(
            [(self, o) for o in list_of_overrides], run_id=run_id, t_end=t_end, sample_rate=sample_rate, workers=workers
        )


def run_batch(
    jobs: Sequence[tuple[PreparedSimulator, Mapping[str, Any] | None]],
    *,
    run_id: str | None = None,
    t_end: float | None = None,
    sample_rate: float | None = None,
    workers: int | None = None,
) -> list[Run]:
    """Simulate variants of several prepared simulators in one set of threads (as ``run_many``).

    A finite-difference Jacobian over several runs (5 parameters x 3 runs) in one batch keeps
    both cores busy to the end, where one batch per run waits for its slowest variant three
    times (5 variants on 2 threads: 3 rounds, a ceiling of 1.67x).

    Parameters
    ----------
    jobs : sequence of (PreparedSimulator, dict)
        The simulator and the overrides of each variant (``None`` or ``{}``: its prepared problem).
    run_id, t_end, sample_rate, workers
        As :meth:`PreparedSimulator.run_many`.

    Returns
    -------
    list of Run
        In the order of ``jobs``.
    """
    items = [(sim, dict(o or {})) for sim, o in jobs]
    if not items:
        return []
    n = workers or min(len(items), _cpu_count())

    def one(prob: Problem, job: tuple[PreparedSimulator, dict]) -> Run:
        sim, overrides = job
        return run_problem(
            prob, parameters=sim.all_overrides(overrides), run_id=run_id, t_end=t_end, sample_rate=sample_rate
        )

    problems = [sim.problem_for(o) for sim, o in items]  # every override checked before any run
    if n <= 1 or len(items) == 1:
        return [one(p, job) for p, job in zip(problems, items)]
    # every variant its own kernel-data structure: variants share the arrays, and the
    # reference count of one shared structure, hit by both cores at once, serialises them
    problems = [dataclasses.replace(p, Kr=make_kernel_data(*p.K)) for p in problems]
    # Built before any is integrated: a calling thread building variants holds the GIL
    # while a worker that has finished its step loop waits for it (up to the interpreter's
    # switch interval, 5 ms, longer than an AFRL run), which serialised the batch.
    with concurrent.futures.ThreadPoolExecutor(max_workers=n) as pool:
        return list(pool.map(one, problems, items))


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def prepare(config, model: Model | str | None = None, overrides: Mapping[str, Any] | None = None) -> PreparedSimulator:
    """Parse, validate and assemble a configuration once (:class:`PreparedSimulator`).

    Parameters
    ----------
    config : str, Path, dict or Config
        A preset name, a TOML file, a raw dict or a loaded configuration.
    model : Model or str, optional
        Default: the configuration's baseline model.
    overrides : dict, optional
        Overrides applied to every run.

    Examples
    --------
    >>> sim = prepare("afrl-sphere")                               # doctest: +SKIP
    >>> runs = sim.run_many([{"fabric_elasticity.k": k} for k in (0.8, 1.0, 1.2)])  # doctest: +SKIP
    """
    return PreparedSimulator(config, model, overrides)


def simulate(
    config_or_name,
    model: Model | str | None = None,
    *,
    overrides: dict[str, Any] | None = None,
    t_end: float | None = None,
    sample_rate: float | None = None,
    run_id: str | None = None,
) -> Run:
    """Simulate a configuration with a model.

    Parameters
    ----------
    config_or_name : str, Path, dict or Config
        A preset name, a TOML file, a raw dict or a loaded configuration.
    model : Model or str, optional
        Default: the configuration's baseline ("pathfinder-baseline",
        "afrl-baseline" or "core").
    overrides : dict, optional
        ``{"config.<key path>": value, "<effect>.<param>": value}``.
    t_end : float, optional
        End time [s] (default: the configuration's ``end.t_end``).
    sample_rate : float, optional
        Output sample rate [Hz].

    Returns
    -------
    Run
        ``meta["kind"] == "simulated"``; ``meta["features"]`` holds the
        headline features (impact/rebound velocity, peaks, stroke, contact time).

    Raises
    ------
    SchemaError, ParameterError
        Bad configuration or parameter.
    SolverError
        The solve diverged, went stiff, produced non-finite values or ran out
        of its step or wall-time budget.
    """
    return prepare(config_or_name, model, overrides).run(t_end=t_end, sample_rate=sample_rate, run_id=run_id)
