"""Campaign-level operations for the CLI and the dashboard: calibrate, diagnose, add-effect, ladder.

Each returns a JSON-serialisable dict (``--json``) and keeps the campaign's
ladder (``<store folder>/ladder.json``) up to date.  The model of a ladder
step is recorded in ``step.meta["model"]`` as the base model name, the
effects added and every parameter value, so that the next step rebuilds it.
A failed step is recorded as an attempt and never touches the steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

from ..errors import CorrelateError, SchemaError
from .calibration import calibrate
from .failure_map import failure_map
from .ladder import Ladder, LadderStep, ladder_path

#: Configuration parameters freed by default (flat simulator names); override per call or in the
#: manifest's ``[model] free = [...]``.
DEFAULT_FREE: tuple[str, ...] = ()

#: Keys of the manifest's ``[model]`` table this module reads (docs/calibration.md, "Campaign model").
MODEL_KEYS = {"base": str, "free": list, "channels": list, "window": list, "stride": int}


def _load(path, store=None):
    from ..campaign import Campaign

    camp = Campaign.load(path, store=store)
    measured, configs, overrides = {}, {}, {}
    missing = []
    for rid in camp.run_ids:
        spec = camp.run_spec(rid)
        if not spec.configuration:
            missing.append(rid)
            continue
        run = camp.read_run(rid)
        try:
            from ..reduce.pipeline import reduce_run

            run = reduce_run(run, camp.reduction_settings)
        except ImportError:
            pass
        measured[rid] = run
        configs[rid] = (
            spec.configuration
            if not Path(camp.root / spec.configuration).exists()
            else str(camp.root / spec.configuration)
        )
        overrides[rid] = dict(spec.overrides)
    if missing:
        raise SchemaError(
            "run(s) without a configuration: " + ", ".join(missing),
            source=camp.manifest_path,
            field="key 'run.configuration'",
            expected="a preset name or configuration file per run",
        )
    return camp, measured, configs, overrides


def _model_of(step: LadderStep | None, base: str | None):
    from ..sim import Model

    if step is None or "model" not in step.meta:
        return Model.named(base or "pathfinder-baseline"), []
    info = step.meta["model"]
    m = Model.named(info["base"])
    for eff in info.get("added", []):
        m = m.with_effect(eff)
    vals = {k: v for k, v in info.get("values", {}).items() if m.has(k.partition(".")[0])}
    if vals:
        m = m.with_params(**vals)
    return m, list(info.get("added", []))


def model_settings(camp) -> dict:
    """The campaign's ``[model]`` table, checked: base, free, channels, window, stride."""
    raw = dict(camp.manifest.model or {})
    out: dict = {}
    for key, val in raw.items():
        if key not in MODEL_KEYS:
            raise SchemaError(
                f"unknown key {key!r} in [model]",
                source=camp.manifest_path,
                field=f"key 'model.{key}'",
                expected="only " + ", ".join(MODEL_KEYS),
            )
        typ = MODEL_KEYS[key]
        if not isinstance(val, typ) or isinstance(val, bool):
            raise SchemaError(
                f"[model] {key} = {val!r} has the wrong type",
                source=camp.manifest_path,
                field=f"key 'model.{key}'",
                expected=f"a {typ.__name__}",
            )
        if key in ("free", "channels") and not all(isinstance(v, str) for v in val):
            raise SchemaError(
                f"[model] {key} must list names",
                source=camp.manifest_path,
                field=f"key 'model.{key}'",
                expected="a list of strings",
            )
        if key == "window":
            if len(val) != 2 or not all(isinstance(v, (int, float)) for v in val) or not val[0] < val[1]:
                raise SchemaError(
                    f"[model] window = {val!r} is not a time window",
                    source=camp.manifest_path,
                    field="key 'model.window'",
                    expected="[start, end] in s with start < end",
                )
            val = (float(val[0]), float(val[1]))
        if key == "stride" and val < 1:
            raise SchemaError(
                f"[model] stride = {val} is below 1",
                source=camp.manifest_path,
                field="key 'model.stride'",
                expected="an integer >= 1",
            )
        out[key] = val
    return out


def _roles(camp, measured) -> tuple[list[str], list[str]]:
    """(runs to fit: role fit or any, runs held out: role validate)."""
    held = [r for r in measured if camp.run_spec(r).role == "validate"]
    fit = [r for r in measured if r not in held]
    if not fit:
        raise SchemaError(
            "every run has role 'validate': nothing to fit",
            source=camp.manifest_path,
            field="key 'run.role'",
            expected="at least one run with role 'fit' or 'any'",
        )
    return fit, held


def _config_value(camp, config, name: str) -> float:
    from ..sim.config import _read_raw, get_path

    raw, _ = _read_raw(config)
    try:
        v = get_path(raw, name[len("config.") :])
    except CorrelateError:
        v = None
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        raise SchemaError(
            f"configuration parameter {name!r} has no numeric value in {config}",
            source=camp.manifest_path,
            field=f"parameter '{name}'",
            expected="a numeric key of the configuration, or a starting value in every run's overrides",
        )
    return float(v)


def _config_bounds(name: str, value: float) -> tuple[float, float]:
    leaf = name.rsplit(".", 1)[-1]
    if leaf == "cd":
        return (0.01, 1.0)
    return (0.0, math.inf) if value > 0 else (-math.inf, math.inf)


def _reducer(camp):
    """The campaign's CFC filters applied to a simulated run (model and test filtered alike), or None."""
    settings = dict(camp.reduction_settings or {})
    cfc = settings.get("cfc")
    if not cfc:
        return None
    try:
        from ..reduce.filters import filter_run
    except ImportError:
        return None

    def post(run):
        return filter_run(run, cfc)

    return post


def _problem(camp, measured, configs, overrides, model, free: Sequence[str], channels, stride, window=None):
    from .parameters import FitParameter
    from .simulator import model_parameters, simulator_problem

    effect_names = [n for n in free if "." in n and not n.startswith("config.")]
    params = model_parameters(model, effect_names) if effect_names else []
    for n in free:
        if not n.startswith("config."):
            continue
        vals = {rid: float(overrides[rid][n]) for rid in measured if n in overrides[rid]}
        if vals and len(vals) != len(measured):
            raise SchemaError(
                f"configuration parameter {n!r} needs a starting value in every run's overrides",
                source=camp.manifest_path,
                field=f"key 'run.overrides.{n}'",
            )
        if vals:  # per run: each run's override is its starting value
            lo = min(vals.values())
            params.append(FitParameter(n, vals, _config_bounds(n, lo), scale=0.1 * max(abs(lo), 1e-12), per_run=True))
        else:  # shared: one value for every run, starting at the (first run's) configuration
            v = _config_value(camp, configs[next(iter(measured))], n)
            params.append(FitParameter(n, v, _config_bounds(n, v), scale=0.1 * abs(v) if v else 1.0))
    return simulator_problem(
        measured,
        configs,
        model,
        parameters=params,
        channels=channels,
        overrides=overrides,
        stride=stride,
        window=window,
        postprocess=_reducer(camp),
    )


def _setup(path, store, free, channels, stride, model=None):
    """Load the campaign and its ladder; return everything a step needs."""
    camp, measured, configs, overrides = _load(path, store)
    ms = model_settings(camp)
    free = list(free) if free else list(ms.get("free", DEFAULT_FREE))
    channels = channels or ms.get("channels")
    stride = stride if stride not in (None, 1) else ms.get("stride", 1)
    lad = Ladder(ladder_path(camp.store_path), campaign=camp.name)
    m, added = _model_of(lad.last, model or ms.get("base"))
    # the parameters of effects added on the ladder stay free in every later recalibration
    for d in m.parameters():
        eff = d["name"].partition(".")[0]
        if eff in added and d["off_value"] is not None and d["name"] not in free:
            free.append(d["name"])
    full = _problem(camp, measured, configs, overrides, m, free, channels, stride, ms.get("window"))
    if lad.last is not None:
        # start where the last ladder step ended (fitted configuration and effect parameters)
        last = {k: d["value"] for k, d in lad.last.parameters.items() if d.get("value") is not None}
        keys = set(full.values())
        start = {k: v for k, v in last.items() if k in keys}
        if start:
            full = full.with_values(start)
    fit_runs, held = _roles(camp, measured)
    prob = full.subset(fit_runs) if held else full
    base = (
        lad.last.meta["model"]["base"] if lad.last and "model" in lad.last.meta else (model or ms.get("base") or m.name)
    )
    return camp, lad, m, added, full, prob, held, free, base


def validation_scores(full, calibration, held: Sequence[str]) -> dict | None:
    """Held-out (role validate) runs predicted with the fitted shared values.

    Per-run parameters of the held-out runs stay at their starting values (their
    manifest overrides): that is a prediction, not a fit.
    """
    if not held:
        return None
    from .scores import block_scores, summarise_scores

    test = full.subset(list(held))
    vals = dict(test.values())
    vals.update({k: v for k, v in calibration.values.items() if "[" not in k and k in vals})
    runs = test.simulate(vals)
    rows = block_scores(test, runs)
    return {"runs": list(held), "scores": rows, "summary": summarise_scores(rows)}


def _record(lad, res, full, held, *, label, added, effect_added=None, base, m, diagnosis=None):
    info = {
        "base": base,
        "added": list(added),
        "values": {**{d["name"]: d["value"] for d in m.parameters()}, **res.values},
    }
    val = validation_scores(full, res, held)
    meta = {"model": info}
    if val is not None:
        meta["validation"] = {"runs": val["runs"], "summary": val["summary"]}
    step = lad.append(
        LadderStep.from_calibration(
            res, label=label, effects=list(added), effect_added=effect_added, diagnosis=diagnosis, meta=meta
        )
    )
    return step, val


def calibrate_campaign(
    path,
    *,
    free: Sequence[str] = DEFAULT_FREE,
    model: str | None = None,
    channels=None,
    store=None,
    stride: int = 1,
    label: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict:
    """Calibrate the ladder's current model (or ``model``) on a campaign and add it as a ladder step.

    Defaults for ``free``, ``model``, ``channels`` and the window come from the
    manifest's ``[model]`` table.  Runs with role ``validate`` are left out of
    the fit and predicted with the fitted shared parameters (``"validation"``).
    """
    _camp, lad, m, added, full, prob, held, free, base = _setup(path, store, free, channels, stride, model)
    label = label or ("baseline" if not lad.steps else f"recalibrated {m.name}")
    try:
        res = calibrate(prob, progress=progress)
    except CorrelateError as exc:
        lad.record_failure(label, str(exc))
        raise
    step, val = _record(lad, res, full, held, label=label, added=added, base=base, m=m)
    report = str(res) + _validation_text(val)
    return {
        "calibration": res.to_dict(),
        "report": report,
        "ladder_step": step.index,
        "validation": None if val is None else {"runs": val["runs"], "summary": val["summary"]},
        "failure_map": failure_map(prob, res.runs_after).to_dict(),
    }


def _validation_text(val) -> str:
    if not val:
        return ""
    s = val["summary"]
    iso = "n/a" if s["mean_iso18571"] is None else f"{s['mean_iso18571']:.3f}"
    return (
        f"\nHeld-out runs ({', '.join(val['runs'])}, role validate, predicted with the fitted shared "
        f"parameters): weighted SSE {s['sse']:.4g}, mean ISO/TS 18571 rating {iso}"
    )


def diagnose_campaign(
    path,
    *,
    free: Sequence[str] = DEFAULT_FREE,
    channels=None,
    store=None,
    stride: int = 1,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict:
    """Calibrate the ladder's current model and diagnose which library effect it lacks.

    Only the fit runs (role fit/any) enter the diagnosis; the ladder is not changed.
    """
    from ..diagnose import diagnose
    from .simulator import effect_candidates

    _camp, _lad, m, _added, _full, prob, _held, free, _base = _setup(path, store, free, channels, stride)
    res = calibrate(prob, progress=progress)
    d = diagnose(prob.with_values(res.values), res, effect_candidates(m), progress=progress)
    return {
        "diagnosis": d.to_dict(),
        "report": str(d),
        "model": m.name,
        "free": free,
        "calibration": {"cost_after": res.to_dict().get("cost_after"), "summary": res.to_dict().get("summary")},
        "failure_map": failure_map(prob, res.runs_after).to_dict(),
    }


def add_effect(
    path,
    effect: str,
    *,
    free: Sequence[str] = DEFAULT_FREE,
    channels=None,
    store=None,
    stride: int = 1,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict:
    """Add a library effect to the ladder's current model, recalibrate with its parameters free, add a step."""
    from .simulator import effect_candidates

    _camp, lad, m, added, full, prob, held, free, base = _setup(path, store, free, channels, stride)
    label = f"+ {effect}"
    try:
        cands = {c.name: c for c in effect_candidates(m)}
        if effect not in cands:
            raise SchemaError(
                f"effect {effect!r} is not a library effect the model lacks",
                field="effect",
                expected="one of " + ", ".join(cands),
            )
        cand = cands[effect]
        # start the effect at the score test's Gauss-Newton step (docs/diagnosis.md step 6), which is where
        # the linearised problem puts it; a fixed small start can end in a poor local minimum
        from ..diagnose.diagnosis import _start_values
        from ..diagnose.score_test import screen

        base_res = calibrate(prob, progress=progress)
        sc = screen(prob.with_values(base_res.values), base_res, [cand]).scores[0]
        first = _start_values(cand, sc.step) if sc.admissible and sc.error is None else {}
        start = [q.replace(value=first.get(q.name, q.off_value + q.scale * 0.1), free=True) for q in cand.parameters]
        prob = prob.with_values(base_res.values)
        res = calibrate(prob.with_parameters(start), progress=progress)
        full = full.with_parameters([q.replace(free=False) for q in start])
    except CorrelateError as exc:
        lad.record_failure(label, str(exc), effect_added=effect)
        raise
    step, val = _record(lad, res, full, held, label=label, added=added + [effect], effect_added=effect, base=base, m=m)
    return {
        "calibration": res.to_dict(),
        "report": str(res) + _validation_text(val),
        "ladder_step": step.index,
        "validation": None if val is None else {"runs": val["runs"], "summary": val["summary"]},
    }


def show_ladder(path, *, store=None, export_csv=None, export_json=None) -> dict:
    """The campaign's ladder (optionally exported)."""
    from ..campaign import Campaign

    camp = Campaign.load(path, store=store)
    lad = Ladder(ladder_path(camp.store_path), campaign=camp.name)
    out = {"ladder": lad.to_dict(), "report": str(lad), "path": str(lad.path)}
    if export_csv:
        out["csv"] = str(lad.export_csv(export_csv))
    if export_json:
        out["json"] = str(lad.export_json(export_json))
    return out


def current_state(path, *, store=None):
    """The ladder's current model and each run's configuration overrides.

    The model is that of the ladder's last step (base model, effects added and
    every fitted effect parameter); before any step it is the manifest's
    ``[model] base`` (None when the manifest names none: each configuration's
    own baseline).  The overrides of a run are its manifest overrides updated
    with the last step's fitted ``config.*`` values: shared ones for every
    run, per-run ones (``name[run_id]``) for their run.  Held-out runs
    (role ``validate``) keep their own per-run overrides, as in
    :func:`validation_scores`.  Nothing is read but the manifest and the
    ladder file.

    Returns
    -------
    model : correlate.sim.Model or None
    overrides : dict
        run id -> ``{"config.<key path>": value}``.
    """
    from ..campaign import Campaign

    camp = Campaign.load(path, store=store)
    ms = model_settings(camp)
    lad = Ladder(ladder_path(camp.store_path), campaign=camp.name)
    overrides = {rid: dict(camp.run_spec(rid).overrides) for rid in camp.run_ids}
    if lad.last is None or "model" not in lad.last.meta:
        return (camp.default_model() if ms.get("base") else None), overrides
    model, _ = _model_of(lad.last, ms.get("base"))
    values = dict(lad.last.meta["model"].get("values", {}))
    values.update({k: d["value"] for k, d in lad.last.parameters.items() if d.get("value") is not None})
    for key, v in values.items():
        if not key.startswith("config.") or v is None:
            continue
        name, _, rid = key.partition("[")
        if rid:
            rid = rid.rstrip("]")
            if rid in overrides:
                overrides[rid][name] = float(v)
        else:
            for rid in overrides:
                overrides[rid][name] = float(v)
    return model, overrides
