"""Adapters between the calibration core and :mod:`correlate.sim` (and campaigns).

The numerical core (problem, calibration, scores) works with any
``predict_run``; this module is where it meets the simulator.

Parameter names are the simulator's flat namespace: ``"<effect>.<param>"``
for effect parameters (set through ``overrides`` when the model has the
effect, or by ``model.with_effect`` when it is a candidate the model lacks)
and ``"config.<key path>"`` for configuration parameters (``overrides``).
"""

from __future__ import annotations

import concurrent.futures
import math
import threading
from collections.abc import Mapping, Sequence

from .. import sim
from ..data import Run
from ..errors import ParameterError, SchemaError
from .parameters import FitParameter
from .problem import FitProblem, batch_threads
from .targets import ChannelTarget


def _registry() -> dict:
    return dict(sim.EFFECTS)


def _scale_of(p, value: float) -> float:
    lo, hi = p.bounds
    typical = abs(value) if value else abs(p.default) if p.default else 0.0
    if typical > 0:
        return 0.1 * typical if p.scale == "linear" else typical
    if math.isfinite(hi - lo):
        return 0.01 * (hi - lo)
    return 1.0


def effect_parameter(effect: str, name: str, *, value: float | None = None, free: bool = True) -> FitParameter:
    """A FitParameter for ``<effect>.<name>`` from the simulator's own Parameter (bounds, unit, off value)."""
    reg = _registry()
    if effect not in reg:
        raise ParameterError(
            f"no effect {effect!r} in the library",
            field=f"parameter '{effect}.{name}'",
            expected="one of " + ", ".join(reg),
        )
    p = reg[effect].parameter(name)
    v = p.default if value is None else float(value)
    return FitParameter(
        f"{effect}.{name}",
        v,
        tuple(p.bounds),
        scale=_scale_of(p, v),
        free=free,
        unit=p.unit,
        off_value=p.off_value,
        description=p.description,
    )


def model_parameters(model, names: Sequence[str] | None = None) -> list[FitParameter]:
    """FitParameters of a model's effect parameters (``names`` to choose), at the model's values."""
    out = []
    for d in model.parameters():
        if names is not None and d["name"] not in names:
            continue
        eff, _, pname = d["name"].partition(".")
        out.append(effect_parameter(eff, pname, value=d["value"]))
    return out


def effect_candidates(model, *, exclude: Sequence[str] = (), configurations: Sequence = ()) -> list:
    """Every library effect the model lacks, as diagnosis candidates.

    The parameters with an off value are the candidate's parameters; the others
    (shape parameters) stay at their defaults.  Given the runs'
    ``configurations``, an effect that cannot act in any of them
    (``Effect.cannot_act``) is left out.
    """
    from .candidates import EffectCandidate

    out = []
    for name, cls in _registry().items():
        if model.has(name) or name in exclude:
            continue
        if configurations and all(cls.cannot_act(c) for c in configurations):
            continue
        params = []
        for p in cls.parameters:
            if p.off_value is None:
                continue
            fp = effect_parameter(name, p.name, value=p.off_value)
            # the step scale of an effect at its off value: its default is the typical size
            params.append(fp.replace(scale=_scale_of(p, p.default)))
        if params:
            out.append(EffectCandidate(name, params))
    return out


def sim_predictor(
    configurations: Mapping[str, object],
    model,
    *,
    overrides: Mapping[str, Mapping] | None = None,
    t_end: float | None = None,
    sample_rate: float | None = None,
    postprocess=None,
):
    """``predict_run(run_id, params)`` simulating each run's configuration with ``model``.

    ``postprocess(run) -> Run`` is applied to every simulated run: the campaign's
    reduction (CFC filters), so that model and measurement are filtered alike
    (SAE J211 compares filtered with filtered).

    ``params`` keys ``"<effect>.<param>"`` of effects the model lacks add the
    effect (``with_effect``); all keys are then run overrides.  One prepared
    simulator (:func:`correlate.sim.prepare`) is kept per run and model structure
    (the effects added), so a parameter change never parses or assembles the
    configuration again.  ``predict_run.many(run_id, list_of_params)`` runs a batch
    of one run's parameter sets (``run_many``, in parallel threads when
    :data:`correlate.calibrate.problem.BATCH_THREADS` allows); FitProblem uses it for
    finite-difference Jacobians and screening steps.
    """
    reg = _registry()
    overrides = {k: dict(v) for k, v in (overrides or {}).items()}
    prepared: dict[tuple, object] = {}
    lock = threading.Lock()

    def added_effects(params: Mapping) -> tuple[str, ...]:
        return tuple(sorted({k.partition(".")[0] for k in params if k.partition(".")[0] in reg} - _has(model, reg)))

    def simulator(run_id: str, added: tuple[str, ...]):
        key = (run_id, added)
        with lock:
            if key not in prepared:
                m = model
                for eff in added:
                    m = m.with_effect(eff)
                prepared[key] = sim.prepare(configurations[run_id], m, overrides.get(run_id, {}))
            return prepared[key]

    def finish(run: Run) -> Run:
        return postprocess(run) if postprocess is not None else run

    def predict_run(run_id: str, params: dict) -> Run:
        prep = simulator(run_id, added_effects(params))
        return finish(prep.run(dict(params), run_id=run_id, t_end=t_end, sample_rate=sample_rate))

    def many(run_id: str, list_of_params: Sequence[Mapping]) -> list[Run]:
        groups: dict[tuple[str, ...], list[int]] = {}
        for i, params in enumerate(list_of_params):
            groups.setdefault(added_effects(params), []).append(i)
        sims = {added: simulator(run_id, added) for added in groups}  # prepared (and checked) before any run

        def one_group(added: tuple[str, ...], workers: int) -> list[Run]:
            return sims[added].run_many(
                [dict(list_of_params[i]) for i in groups[added]],
                run_id=run_id,
                t_end=t_end,
                sample_rate=sample_rate,
                workers=workers,
            )

        # several effect sets (the screen's candidates): the groups in parallel threads, each one
        # simulated in its thread; one effect set (a Jacobian): its variants in parallel (run_many);
        # with batch_threads() 1 (the default, problem.BATCH_THREADS) all one after the other
        threads = batch_threads()
        n = min(len(groups), threads)
        if n > 1:
            with concurrent.futures.ThreadPoolExecutor(max_workers=n) as pool:
                done = dict(zip(groups, pool.map(lambda added: one_group(added, 1), groups)))
        else:
            done = {added: one_group(added, threads) for added in groups}
        out: list[Run | None] = [None] * len(list_of_params)
        for added, idx in groups.items():
            for i, run in zip(idx, done[added]):
                out[i] = finish(run)
        return out

    predict_run.many = many
    return predict_run


def _has(model, reg) -> set[str]:
    """Names of the library effects the model has."""
    return {name for name in reg if model.has(name)}


def simulator_problem(
    measured: Mapping[str, Run],
    configurations: Mapping[str, object],
    model,
    *,
    parameters: Sequence[FitParameter],
    channels: Sequence[str] | None = None,
    window: tuple[float, float] | None = None,
    overrides: Mapping[str, Mapping] | None = None,
    stride: int = 1,
    t_end: float | None = None,
    sample_rate: float | None = None,
    executor=None,
    postprocess=None,
) -> FitProblem:
    """A FitProblem of measured runs against ``correlate.sim.simulate``.

    Parameters
    ----------
    measured : mapping run id -> Run
    configurations : mapping run id -> configuration (preset name, file or Config)
    model : correlate.sim.Model
    parameters : FitParameters (flat names)
    channels : channel names to fit (default: every measured channel of quantity acceleration, pressure
        or force, assumed simulated too)
    """
    missing = [r for r in measured if r not in configurations or configurations[r] is None]
    if missing:
        raise SchemaError(
            "no test configuration for run(s) " + ", ".join(missing),
            field="configuration",
            expected="a configuration (preset or file) for every run to simulate",
        )
    targets = []
    for rid, run in measured.items():
        names = channels or [c.name for c in run if c.quantity in ("acceleration", "pressure", "force")]
        for c in names:
            if c in run:
                targets.append(ChannelTarget(rid, c, window=window, stride=stride))
    if not targets:
        raise SchemaError(
            "no measured channel to fit", field="channels", expected="channels present in the measured runs"
        )
    return FitProblem(
        measured,
        targets,
        parameters,
        predict_run=sim_predictor(
            configurations, model, overrides=overrides, t_end=t_end, sample_rate=sample_rate, postprocess=postprocess
        ),
        executor=executor,
        name="simulator",
    )
