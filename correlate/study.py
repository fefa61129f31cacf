"""The campaign loop in one object: simulate, compare, failure map, calibrate, diagnose, add an effect, undo.

A :class:`Study` owns a loaded campaign, its measured runs reduced once, each
run's test configuration parsed once, the model ladder and the current model
(the ladder's last step).  Every caller of the loop goes through it: the CLI
commands, :mod:`correlate.api`, the dashboard, the report.

One rule makes model and measurement comparable (:meth:`Study.model_run`): a
run's configuration is simulated with the model and the run's overrides, and the
simulated run is reduced with the campaign's own reduction settings, exactly as
the test was (same CFC filters, same time-zero rule; bias removal is skipped for
simulated runs, which have no sensor offset).

The HTML report of a study is :func:`correlate.report.build_report` (a layer
above this one).

>>> study = Study.open("test_data/hidden_heat_loss")          # doctest: +SKIP
>>> print(study.diagnose())                                   # doctest: +SKIP
>>> print(study.add_effect("heat_loss"))                      # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .calibrate import FitParameter, FitProblem, Ladder, LadderStep, calibrate, failure_map, ladder_path
from .calibrate.calibration import CalibrationResult
from .calibrate.candidates import EffectCandidate
from .calibrate.failure_map import FailureMap
from .calibrate.scores import block_scores, summarise_scores
from .calibrate.simulator import effect_candidates, model_parameters, sim_predictor
from .calibrate.targets import ChannelTarget
from .campaign import Campaign, MeasuredValue, file_stamp
from .data import Run
from .diagnose import Diagnosis, diagnose, screen
from .diagnose.diagnosis import NO_EFFECT, PULL_LIMIT, STRUCTURED_CHI2, _start_values, pulls_of
from .discover import Discovery, effect_from_spec, reconstruct, spec_of
from .discover import discover as _discover
from .discover import library as _term_library
from .errors import CorrelateError, InputError, SchemaError
from .io.atomic import atomic_write_bytes
from .priors import Prior, check_parameter_exists, tied_scalar_prior
from .reduce.pipeline import ReductionSettings, reduce_run
from .reduce.sensors import PARAMETERS as SENSOR_PARAMETERS
from .reduce.sensors import SensorModel
from .sim import EFFECTS, Model, load_config, simulate
from .sim.config import Config, get_path, read_raw

#: ``progress(done, total, message)`` as the loop reports it.
Progress = Callable[[int, int, str], None] | None


class NoCampaignError(CorrelateError):
    """A loop operation (calibrate, diagnose ...) was asked of runs that have no campaign."""


# --- typed results -------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Validation:
    """The held-out runs (role ``validate``) predicted with the fitted shared parameters.

    Attributes
    ----------
    runs : list of str
    scores : list of dict
        :func:`correlate.calibrate.scores.block_scores` rows.
    summary : dict
        Weighted SSE, mean NRMSE, mean ISO/TS 18571 rating.
    """

    runs: list[str]
    scores: list[dict]
    summary: dict

    def to_dict(self) -> dict:
        return {"runs": list(self.runs), "summary": dict(self.summary)}

    def text(self) -> str:
        s = self.summary
        iso = "n/a" if s["mean_iso18571"] is None else f"{s['mean_iso18571']:.3f}"
        return (
            f"\nHeld-out runs ({', '.join(self.runs)}, role validate, predicted with the fitted shared "
            f"parameters): weighted SSE {s['sse']:.4g}, mean ISO/TS 18571 rating {iso}"
        )


@dataclasses.dataclass
class StepResult:
    """A calibration recorded as a ladder step (calibrate, add-effect)."""

    calibration: CalibrationResult
    step: LadderStep
    validation: Validation | None
    failure_map: FailureMap | None = None
    validation_before: dict | None = None  # summary of the held-out runs under the previous rung

    @property
    def validated(self) -> bool | None:
        """Whether the held-out runs improved on the previous rung (None without held-out runs)."""
        if self.validation is None or self.validation_before is None:
            return None
        return self.validation.summary["sse"] < self.validation_before["sse"]

    @property
    def report(self) -> str:
        return str(self.calibration) + (self.validation.text() if self.validation else "")

    def summary_line(self) -> str:
        """One line: the ladder step and its error before and after the fit."""
        c = self.calibration
        return f"ladder step {self.step.index}: weighted SSE {c.cost_before:.4g} -> {c.cost_after:.4g}"

    def to_dict(self) -> dict:
        out = {
            "calibration": self.calibration.to_dict(),
            "report": self.report,
            "ladder_step": self.step.index,
            "validation": None if self.validation is None else self.validation.to_dict(),
            "validation_before": self.validation_before,
            "validated": self.validated,
        }
        if self.failure_map is not None:
            out["failure_map"] = self.failure_map.to_dict()
        return out

    def __str__(self) -> str:
        return self.report + f"\n\nrecorded as ladder step {self.step.index}"


@dataclasses.dataclass
class DiagnosisResult:
    """A diagnosis of the current model: which library effect it lacks, with the calibration it started from."""

    diagnosis: Diagnosis
    model: str
    free: list[str]
    calibration: CalibrationResult
    failure_map: FailureMap

    def to_dict(self) -> dict:
        cal = self.calibration.to_dict()
        return {
            "diagnosis": self.diagnosis.to_dict(),
            "report": str(self.diagnosis),
            "model": self.model,
            "free": list(self.free),
            "calibration": {"cost_after": cal.get("cost_after"), "summary": cal.get("summary")},
            "failure_map": self.failure_map.to_dict(),
        }

    def __str__(self) -> str:
        return str(self.diagnosis)


@dataclasses.dataclass
class LoopResult:
    """What :meth:`Study.run_loop` did: each rung's verdict and the effect it added, and why it stopped."""

    rungs: list[dict]
    stopped: str
    ladder: dict

    @property
    def added(self) -> list[str]:
        return [r["added"] for r in self.rungs if "added" in r and "undone" not in r]

    def to_dict(self) -> dict:
        return {"rungs": self.rungs, "added": self.added, "stopped": self.stopped, "ladder": self.ladder["ladder"]}

    def __str__(self) -> str:
        lines = ["The loop, rung by rung:"]
        for i, r in enumerate(self.rungs, 1):
            line = f"  {i}. diagnosis: {r['verdict']}"
            if "added" in r:
                line += f"; added {r['added']} (ladder step {r['ladder_step']})"
                if r.get("validated") is not None:
                    line += ", held-out runs " + ("better" if r["validated"] else "worse: undone")
            lines.append(line)
        lines.append(f"Stopped: {self.stopped}")
        lines.append("Effects added: " + (", ".join(self.added) or "none"))
        return "\n".join(lines)


@dataclasses.dataclass(frozen=True)
class FitSetup:
    """What one loop step fits: the problem of every run, the fit subset, the free parameters.

    Attributes
    ----------
    model : correlate.sim.Model
        The model fitted (the ladder's current model).
    added : list of str
        Effects the ladder added to the base model.
    base : str
        Name of the ladder's base model.
    full : FitProblem
        Every run with a configuration (fit and held-out).
    fit : FitProblem
        The runs fitted (role fit or any).
    held : list of str
        The held-out runs (role validate).
    free : list of str
        The free parameters (flat names).
    sensors : list of str
        Sensor parameters the ladder added (instrument rungs), kept free.
    """

    model: Model
    added: list[str]
    base: str
    full: FitProblem
    fit: FitProblem
    held: list[str]
    free: list[str]
    sensors: list[str] = dataclasses.field(default_factory=list)


# --- the study -----------------------------------------------------------------------------------
class Study:
    """A campaign and its loop.

    Parameters
    ----------
    campaign : Campaign, optional
        The campaign; None for runs given directly (:meth:`from_runs`), which
        can be compared but not calibrated or diagnosed.
    runs : sequence of Run, optional
        Measured runs (default: the campaign's files).
    simulated : mapping run id -> Run, optional
        Model runs from elsewhere (another solver); otherwise each run's
        configuration is simulated with the current model.
    reduction : ReductionSettings or mapping, optional
        Reduction settings (default: the campaign's ``[reduction]``).
    """

    def __init__(
        self,
        campaign: Campaign | None = None,
        *,
        runs: Sequence[Run] | None = None,
        simulated: Mapping[str, Run] | None = None,
        reduction: ReductionSettings | Mapping[str, Any] | None = None,
    ):
        self.campaign = campaign
        self._given_runs = None if runs is None else list(runs)
        self._given_simulated = None if simulated is None else dict(simulated)
        if reduction is None:
            self.reduction = campaign.reduction if campaign is not None else ReductionSettings()
        else:
            source = str(campaign.manifest_path) if campaign is not None else None
            self.reduction = ReductionSettings.from_dict(reduction, source=source)
        #: run id -> why it has no model run (no configuration, a solver error ...)
        self.sim_errors: dict[str, str] = {}
        #: run id -> why its configuration could not be read (filled with :attr:`configurations`)
        self.config_errors: dict[str, CorrelateError] = {}

    @classmethod
    def open(cls, path: str | Path, *, store: str | Path | None = None) -> Study:
        """The study of the campaign folder (or manifest) ``path``."""
        return cls(Campaign.load(path, store=store))

    @classmethod
    def from_runs(
        cls,
        runs: Sequence[Run],
        *,
        simulated: Mapping[str, Run] | None = None,
        reduction: ReductionSettings | Mapping[str, Any] | None = None,
    ) -> Study:
        """A study of runs without a campaign: reduction and comparison only."""
        return cls(None, runs=runs, simulated=simulated, reduction=reduction)

    def fork(self) -> Study:
        """A study of the same data (runs read, reduced and configurations parsed once, shared)
        whose model views start afresh: those of the ladder as it is now."""
        new = Study(self.campaign, runs=self._given_runs, simulated=self._given_simulated, reduction=self.reduction)
        for key in ("raw_runs", "measured", "configurations"):
            if key in self.__dict__:
                new.__dict__[key] = self.__dict__[key]
        return new

    # --- the data ------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.campaign.name if self.campaign is not None else "runs"

    def _campaign(self, what: str) -> Campaign:
        if self.campaign is None:
            raise NoCampaignError(
                f"{what} works on a campaign; these runs have none", expected="a campaign folder with campaign.toml"
            )
        return self.campaign

    @functools.cached_property
    def raw_runs(self) -> list[Run]:
        """The runs as read from the lab files (SI units, canonical names)."""
        if self._given_runs is not None:
            return list(self._given_runs)
        return self._campaign("reading runs").measured_runs()

    @functools.cached_property
    def measured(self) -> dict[str, Run]:
        """Run id -> the measured run, reduced with the campaign's settings."""
        return {r.id: reduce_run(r, self.reduction) for r in self.raw_runs}

    @property
    def run_ids(self) -> list[str]:
        return list(self.measured)

    @property
    def settings(self):
        """The manifest's ``[model]`` table (:class:`correlate.campaign.ModelSpec`)."""
        return self._campaign("the model table").manifest.model

    def role(self, run_id: str) -> str:
        return self.campaign.run_spec(run_id).role if self.campaign is not None else "any"

    def configuration_source(self, run_id: str) -> str | None:
        """The run's configuration as named: a file inside the campaign folder or a preset name."""
        if self.campaign is not None and run_id in self.campaign.run_ids:
            if self.campaign.run_spec(run_id).configuration:
                return self.campaign.configuration_for(run_id)
            return None
        run = self.measured.get(run_id)
        return None if run is None else run.configuration

    @functools.cached_property
    def configurations(self) -> dict[str, Config]:
        """Run id -> its test configuration, parsed and validated once.

        Runs without a configuration, or whose configuration cannot be read, are left out;
        why is in :attr:`config_errors`.
        """
        out: dict[str, Config] = {}
        parsed: dict[str, Config | CorrelateError] = {}
        self.config_errors = {}
        for rid in self.run_ids:
            src = self.configuration_source(rid)
            if src is None:
                self.config_errors[rid] = SchemaError(
                    f"run {rid!r} names no test configuration",
                    source=None if self.campaign is None else self.campaign.manifest_path,
                    field="key 'run.configuration'",
                    expected="a preset name or a configuration file",
                )
                continue
            if src not in parsed:
                try:
                    parsed[src] = load_config(src)
                except CorrelateError as exc:
                    parsed[src] = exc
            if isinstance(parsed[src], CorrelateError):
                self.config_errors[rid] = parsed[src]
            else:
                out[rid] = parsed[src]
        return out

    def manifest_overrides(self, run_id: str) -> dict[str, float]:
        """The run's configuration overrides: the manifest's, and the pre-contact lead of a pre-trigger.

        When a run's record starts before contact and the fit window takes that part in
        (``[model] window`` starting before 0, or no window), the model starts where the record
        starts: ``config.impact.lead`` is the record's pre-trigger length (free fall, and the gas
        state before contact, which may already be cooling or leaking), unless the manifest sets it.
        """
        if self.campaign is None or run_id not in self.campaign.run_ids:
            return {}
        out = self.campaign.run_spec(run_id).override_values
        lead = self.pre_trigger(run_id)
        if lead > 0 and "config.impact.lead" not in out:
            out["config.impact.lead"] = lead
        return out

    def pre_trigger(self, run_id: str) -> float:
        """Length [s] of the run's record before contact that the fit uses (0 when it uses none)."""
        window = self.campaign.manifest.model.window if self.campaign is not None else None
        config = self.configurations.get(run_id)
        if config is None or config.impact is None or (window is not None and window[0] >= 0):
            return 0.0
        starts = [float(c.time[0]) for c in self.measured[run_id] if c.n > 1]
        start = min(starts) if starts else 0.0
        if window is not None:
            start = max(start, window[0])
        if start >= 0:
            return 0.0
        dt = 1.0 / config.output.sample_rate
        return round(-start / dt) * dt  # on the model's sample grid, so that contact stays a sample

    def roles(self, run_ids: Sequence[str] | None = None) -> tuple[list[str], list[str]]:
        """``(runs to fit: role fit or any, runs held out: role validate)``."""
        camp = self._campaign("calibration")
        ids = list(run_ids if run_ids is not None else self.run_ids)
        held = [r for r in ids if self.role(r) == "validate"]
        fit = [r for r in ids if r not in held]
        if not fit:
            raise SchemaError(
                "every run has role 'validate': nothing to fit",
                source=camp.manifest_path,
                field="key 'run.role'",
                expected="at least one run with role 'fit' or 'any'",
            )
        return fit, held

    # --- measured parameters and sensors --------------------------------------------------------
    @functools.cached_property
    def priors(self) -> dict[str, list[Prior]]:
        """Run id -> its measured parameters (:mod:`correlate.priors`), checked against its configuration."""
        out: dict[str, list[Prior]] = {}
        if self.campaign is None:
            return out
        camp = self.campaign
        for i, spec in enumerate(camp.manifest.run):
            if spec.id not in self.measured:
                continue
            run = self.measured[spec.id]
            found = []
            for name, s in spec.scalars.items():
                if s.parameter is not None:
                    found.append(
                        (
                            tied_scalar_prior(
                                spec.id, name, run.scalars[name], s, manifest=camp.manifest_path, index=i
                            ),
                            f"key 'run.{i}.scalars.{name}.parameter'",
                        )
                    )
            for key, v in spec.overrides.items():
                if isinstance(v, MeasuredValue):
                    prior = Prior(spec.id, key, v.value, v.uncertainty, v.source or "manifest override")
                    found.append((prior, f"key 'run.{i}.overrides.{key}'"))
            src = self.configuration_source(spec.id)
            raw = read_raw(src)[0] if src is not None else {}
            for prior, field in found:
                check_parameter_exists(
                    prior, raw, spec.override_values, self.settings_model(), manifest=camp.manifest_path, field=field
                )
            out[spec.id] = [p for p, _ in found]
        return out

    def settings_model(self) -> Model | None:
        """The manifest's base model (None when it names none)."""
        base = self.settings.base
        return Model.named(base) if base else None

    @functools.cached_property
    def sensors(self) -> dict[str, SensorModel]:
        """Channel name -> its sensor model (``[sensors]``), checked against the measured channel's quantity."""
        out: dict[str, SensorModel] = {}
        if self.campaign is None:
            return out
        for name, spec in self.campaign.manifest.sensors.items():
            model = SensorModel(**spec.model_dump())
            quantities = {r[name].quantity for r in self.measured.values() if name in r}
            if not quantities:
                raise SchemaError(
                    f"sensor of channel {name!r}, which no run measures",
                    source=self.campaign.manifest_path,
                    field=f"key 'sensors.{name}'",
                    expected="a channel name of the runs (after channel_map)",
                )
            for q in quantities:
                model.check(q, source=self.campaign.manifest_path, field=f"key 'sensors.{name}'")
            out[name] = model
        return out

    def apply_sensors(self, run: Run, values: Mapping[str, float] | None = None) -> Run:
        """A simulated run as the campaign's sensors would measure it.

        ``values`` holds sensor parameters being fitted (``"sensor.<channel>.<name>"``); they
        override the manifest's sensor models and add a sensor where the manifest has none.
        """
        models = dict(self.sensors)
        for key, v in (values or {}).items():
            _, channel, name = key.split(".", 2)
            models[channel] = models.get(channel, SensorModel()).with_values({name: v})
        changed = [models[c.name].apply(c) if c.name in models else c for c in run]
        if all(a is b for a, b in zip(changed, run)):
            return run
        return run.replace(channels=changed, step={"step": "sensors", "channels": sorted(models)})

    # --- the ladder and the current model -----------------------------------------------------
    @property
    def ladder(self) -> Ladder:
        """The campaign's ladder of models (``ladder.json`` next to its store), read fresh."""
        camp = self._campaign("the ladder")
        return Ladder(ladder_path(camp.store_path), campaign=camp.name)

    def _model_of(self, step: LadderStep | None, base: str | None = None) -> tuple[Model, list[str], str]:
        """(model, effects added, base name) of a ladder step (``base`` or the manifest's before any step)."""
        base = base or self.settings.base
        if step is None or "model" not in step.meta:
            name = base or "pathfinder-baseline"
            return Model.named(name), [], name
        info = step.meta["model"]
        for spec in info.get("discovered", {}).values():
            effect_from_spec(spec)  # a discovered effect of an earlier session: registered again
        m = Model.named(info["base"])
        for eff in info.get("added", []):
            m = m.with_effect(eff)
        vals = {k: v for k, v in info.get("values", {}).items() if m.has(k.partition(".")[0])}
        if vals:
            m = m.with_params(**vals)
        return m, list(info.get("added", [])), info["base"]

    @property
    def model(self) -> Model | None:
        """The current model: the ladder's last step, else the manifest's ``[model] base``.

        None when the manifest names no base model and there is no ladder yet: each
        configuration's own baseline is then simulated.
        """
        if self.campaign is None:
            return None
        last = self.ladder.last
        if (last is None or "model" not in last.meta) and self.settings.base is None:
            return None
        return self._model_of(last)[0]

    def current_overrides(self) -> dict[str, dict[str, float]]:
        """Run id -> the current model's configuration overrides.

        A run's manifest overrides updated with the last ladder step's fitted
        ``config.*`` values: shared ones for every run, per-run ones
        (``name[run_id]``) for their run.  Held-out runs keep their own per-run
        overrides (a prediction, not a fit).
        """
        last = self.ladder.last if self.campaign is not None else None
        if last is None or "model" not in last.meta:
            return {rid: self.manifest_overrides(rid) for rid in self.run_ids}
        values = dict(last.meta["model"].get("values", {}))
        values.update({k: d["value"] for k, d in last.parameters.items() if d.get("value") is not None})
        return self._overrides_with(values)

    def _overrides_with(self, values: Mapping[str, float]) -> dict[str, dict[str, float]]:
        """Run id -> the manifest overrides updated with fitted ``config.*`` / ``sensor.*`` ``values``
        (shared ones for every run, ``name[run_id]`` for its run)."""
        overrides = {rid: self.manifest_overrides(rid) for rid in self.run_ids}
        for key, v in values.items():
            if not key.startswith(("config.", "sensor.")) or v is None:
                continue
            name, _, rid = key.partition("[")
            if rid:
                rid = rid.rstrip("]")
                if rid in overrides:
                    overrides[rid][name] = float(v)
            else:
                for ov in overrides.values():
                    ov[name] = float(v)
        return overrides

    def current_model_of(self, run_id: str) -> dict[str, Any]:
        """What the current model of one run is, for a tool that simulates it elsewhere (a sweep):
        ``{"configuration", "model" (base name), "effects" (added), "overrides"}`` with every fitted
        effect parameter (``"<effect>.<param>"``) and configuration value (``"config.*"``)."""
        camp = self._campaign("the current model")
        if run_id not in self.run_ids:
            raise SchemaError(
                f"no run {run_id!r} in the campaign",
                source=camp.manifest_path,
                expected="one of " + ", ".join(self.run_ids),
            )
        model, added, base = self._model_of(self.ladder.last)
        overrides = {k: v for k, v in self.current_overrides()[run_id].items() if k.startswith("config.")}
        overrides.update({d["name"]: d["value"] for d in model.parameters() if d["value"] is not None})
        return {
            "configuration": self.configuration_source(run_id),
            "model": base,
            "effects": added,
            "overrides": overrides,
        }

    # --- simulation: the one rule --------------------------------------------------------------
    def reduce_like_test(self, run: Run) -> Run:
        """A simulated run reduced exactly as the measured runs are (the campaign's reduction)."""
        return reduce_run(run, self.reduction)

    def model_run(self, run_id: str, model: Model | None = None, overrides: Mapping[str, float] | None = None) -> Run:
        """The model's run of ``run_id``: its configuration simulated with ``model`` and ``overrides``,
        measured by the campaign's sensors and reduced like the test.  ``model`` None: the
        configuration's own baseline.  ``sensor.*`` keys of ``overrides`` set sensor parameters."""
        config = self.configurations.get(run_id)
        if config is None:
            raise self.config_errors[run_id]
        overrides = dict(overrides or {})
        sensor = {k: overrides.pop(k) for k in list(overrides) if k.startswith("sensor.")}
        run = simulate(config, model, overrides=overrides or None, run_id=run_id)
        return self.reduce_like_test(self.apply_sensors(run, sensor))

    def model_runs(
        self,
        model: Model | None = None,
        overrides: Mapping[str, Mapping[str, float]] | None = None,
        run_ids: Sequence[str] | None = None,
    ) -> tuple[dict[str, Run], dict[str, str]]:
        """Model runs of several runs; ``(run id -> Run, run id -> why it has none)``."""
        overrides = dict(overrides or {})
        out: dict[str, Run] = {}
        errors: dict[str, str] = {}
        for rid in run_ids if run_ids is not None else self.run_ids:
            if rid not in self.configurations:
                errors[rid] = self.config_errors[rid].message
                continue
            try:
                out[rid] = self.model_run(rid, model, overrides.get(rid))
            except CorrelateError as exc:
                errors[rid] = exc.message
        return out, errors

    @property
    def simulated_given(self) -> bool:
        """Whether the model runs were given (another solver's) rather than simulated here."""
        return self._given_simulated is not None

    @functools.cached_property
    def simulated(self) -> dict[str, Run]:
        """Run id -> the current model's run, reduced like the test (cached: one per study)."""
        if self._given_simulated is not None:
            return {rid: self.reduce_like_test(r) for rid, r in self._given_simulated.items()}
        runs, errors = self.model_runs(self.model, self.current_overrides())
        self.sim_errors.update(errors)
        return runs

    def pairs(self) -> dict[str, tuple[Run, Run | None]]:
        """Run id -> (test run, model run or None), every run."""
        sims = self.simulated
        return {rid: (run, sims.get(rid)) for rid, run in self.measured.items()}

    # --- comparison ------------------------------------------------------------------------------
    @property
    def tolerances(self) -> dict[str, float]:
        return dict(self.campaign.manifest.tolerances) if self.campaign is not None else {}

    @functools.cached_property
    def comparisons(self) -> dict[str, Any]:
        """Run id -> :class:`correlate.metrics.Comparison` of test and current model (Tables 1-4 rows, scores)."""
        from .metrics import compare

        return {rid: compare(m, s, self.tolerances) for rid, (m, s) in self.pairs().items() if s is not None}

    @functools.cached_property
    def score_matrix(self):
        """:func:`correlate.metrics.score_matrix` of every (test, model) pair: (run, channel, phase) x metric."""
        import warnings

        from .metrics import score_matrix

        pairs = [(m, s) for m, s in self.pairs().values() if s is not None]
        if not pairs:
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the skipped rows are listed in df.attrs["skipped"]
            return score_matrix(pairs)

    # --- the fit problem -------------------------------------------------------------------------
    def _config_parameter(self, name: str, fit_ids: Sequence[str]) -> FitParameter:
        """A configuration parameter: per run from the manifest overrides, else shared from the configuration."""
        camp = self._campaign("calibration")
        vals = {
            rid: float(self.manifest_overrides(rid)[name]) for rid in fit_ids if name in self.manifest_overrides(rid)
        }
        if vals and len(vals) != len(fit_ids):
            raise SchemaError(
                f"configuration parameter {name!r} needs a starting value in every run's overrides",
                source=camp.manifest_path,
                field=f"key 'run.overrides.{name}'",
            )
        if vals:  # per run: each run's override is its starting value
            lo = min(vals.values())
            return FitParameter(name, vals, _config_bounds(name, lo), scale=0.1 * max(abs(lo), 1e-12), per_run=True)
        try:  # the value as the configuration file writes it (layout keys before their expansion)
            v = get_path(read_raw(self.configuration_source(fit_ids[0]))[0], name[len("config.") :])
        except CorrelateError:
            v = None
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            raise SchemaError(
                f"configuration parameter {name!r} has no numeric value in {self.configuration_source(fit_ids[0])}",
                source=camp.manifest_path,
                field=f"parameter '{name}'",
                expected="a numeric key of the configuration, or a starting value in every run's overrides",
            )
        v = float(v)
        return FitParameter(name, v, _config_bounds(name, v), scale=0.1 * abs(v) if v else 1.0)

    def problem(
        self,
        model: Model,
        free: Sequence[str],
        *,
        channels: Sequence[str] | None = None,
        stride: int = 1,
        run_ids: Sequence[str] | None = None,
    ) -> FitProblem:
        """The fit problem of ``model`` on the runs with a configuration (all, or ``run_ids``)."""
        camp = self._campaign("calibration")
        ids = [r for r in (run_ids if run_ids is not None else self.run_ids)]
        missing = [r for r in ids if r not in self.configurations]
        unreadable = [r for r in missing if self.configuration_source(r) is not None]
        if unreadable:
            raise self.config_errors[unreadable[0]]
        if missing:
            raise SchemaError(
                "run(s) without a configuration: " + ", ".join(missing),
                source=camp.manifest_path,
                field="key 'run.configuration'",
                expected="a preset name or configuration file per run",
            )
        effect_names = [n for n in free if "." in n and not n.startswith(("config.", "sensor."))]
        params = model_parameters(model, effect_names) if effect_names else []
        params += [self._config_parameter(n, ids) for n in free if n.startswith("config.")]
        params += [self._sensor_parameter(n) for n in free if n.startswith("sensor.")]
        # a measured parameter is always in the problem (fixed when not free), so that its prior is evaluated
        have = {p.name for p in params}
        for name in dict.fromkeys(p.parameter for rid in ids for p in self.priors.get(rid, [])):
            if name not in have and name.startswith("config."):
                params.append(self._config_parameter(name, ids).replace(free=False))
        targets = self._channel_targets(ids, channels, stride)
        needed = {rid: {t.channel for t in targets if t.run_id == rid} for rid in ids}
        targets += [p.target() for rid in ids for p in self.priors.get(rid, [])]
        return FitProblem(
            {rid: self.measured[rid] for rid in ids},
            targets,
            params,
            predict_run=self._predictor(model, ids, needed),
            name="study",
        )

    def _channel_targets(self, ids: Sequence[str], channels, stride: int) -> list[ChannelTarget]:
        targets = []
        for rid in ids:
            run = self.measured[rid]
            names = channels or [c.name for c in run if c.quantity in ("acceleration", "pressure", "force")]
            targets += [ChannelTarget(rid, c, window=self.settings.window, stride=stride) for c in names if c in run]
        if not targets:
            raise SchemaError(
                "no measured channel to fit",
                source=self._campaign("calibration").manifest_path,
                field="key 'model.channels'",
                expected="channels present in the measured runs",
            )
        return targets

    def _predictor(self, model: Model, ids: Sequence[str], needed: Mapping[str, set[str]]):
        """``predict_run(run_id, params)``: the one rule (simulate, sensors, reduce like the test), with the
        parameter values the run was made with in ``meta["parameters"]`` (what the priors read).

        Only the channels the fit compares (``needed``) and the accelerometers (time zero) are reduced.
        """
        simulate_run = sim_predictor(
            {rid: self.configurations[rid] for rid in ids},
            model,
            overrides={rid: self.manifest_overrides(rid) for rid in ids},
        )

        def split(params: Mapping[str, float]) -> tuple[dict, dict]:
            sensor = {k: v for k, v in params.items() if k.startswith("sensor.")}
            return {k: v for k, v in params.items() if k not in sensor}, sensor

        def finish(run_id: str, run: Run, params: Mapping[str, float], sensor: Mapping[str, float]) -> Run:
            keep = [c for c in run if c.name in needed[run_id] or c.quantity == "acceleration"]
            run = self.reduce_like_test(self.apply_sensors(run.replace(channels=keep), sensor))
            made_with = {**self.manifest_overrides(run_id), **params}
            return run.replace(meta={**run.meta, "parameters": made_with})

        def predict_run(run_id: str, params: dict) -> Run:
            physics, sensor = split(params)
            return finish(run_id, simulate_run(run_id, physics), params, sensor)

        def many(run_id: str, list_of_params: Sequence[Mapping[str, float]]) -> list[Run]:
            # a batch of one run's parameter sets in parallel threads (finite differences, screening steps)
            parts = [split(p) for p in list_of_params]
            runs = simulate_run.many(run_id, [physics for physics, _ in parts])
            return [finish(run_id, r, p, s) for r, p, (_, s) in zip(runs, list_of_params, parts)]

        predict_run.many = many
        return predict_run

    def _sensor_parameter(self, name: str) -> FitParameter:
        """A sensor parameter ``sensor.<channel>.<name>`` starting at the manifest's sensor model."""
        parts = name.split(".")
        if len(parts) != 3 or parts[2] not in SENSOR_PARAMETERS:
            raise SchemaError(
                f"{name!r} is not a sensor parameter",
                source=self._campaign("calibration").manifest_path,
                field=f"parameter '{name}'",
                expected="sensor.<channel>.<" + "|".join(SENSOR_PARAMETERS) + ">",
            )
        _, channel, pname = parts
        spec = SENSOR_PARAMETERS[pname]
        start = getattr(self.sensors.get(channel, SensorModel()), pname)
        if start is None:
            raise SchemaError(
                f"{name!r} has no starting value",
                source=self._campaign("calibration").manifest_path,
                field=f"key 'sensors.{channel}.{pname}'",
                expected=f"a starting value in [sensors.{channel}]",
            )
        unit = spec["unit"] or self._channel_unit(channel)
        return FitParameter(
            name,
            float(start),
            spec["bounds"],
            scale=self._sensor_scale(channel, pname, start),
            unit=unit,
            off_value=spec["off"],
            description=spec["description"],
        )

    def _channel_unit(self, channel: str) -> str:
        from .units import QUANTITY_SI

        for run in self.measured.values():
            if channel in run:
                return QUANTITY_SI.get(run[channel].quantity, "")
        return ""

    def _sensor_scale(self, channel: str, pname: str, start: float) -> float:
        """Typical step of a sensor parameter: 1 % of the channel's range for an offset."""
        if pname == "offset":
            spans = [float(np.ptp(r[channel].values)) for r in self.measured.values() if channel in r]
            return 0.01 * max(spans) if spans and max(spans) > 0 else 1.0
        if pname == "time_constant":
            return max(abs(start), 0.01)
        return 0.1 * abs(start) if start else 0.1

    def setup(
        self,
        *,
        free: Sequence[str] = (),
        channels: Sequence[str] | None = None,
        stride: int | None = None,
        model: str | None = None,
    ) -> FitSetup:
        """The current model's fit: defaults for ``free``, ``channels`` and ``stride`` from ``[model]``.

        ``model`` names the base model before the first ladder step (default the
        manifest's ``[model] base``).  The parameters of effects the ladder added
        stay free in every later recalibration, and the fit starts where the
        ladder's last step ended.
        """
        ms = self.settings
        free = list(free) if free else list(ms.free)
        channels = channels or ms.channels
        stride = stride if stride not in (None, 1) else ms.stride
        last = self.ladder.last
        model, added, base = self._model_of(last, model)
        for d in model.parameters():
            if d["name"].partition(".")[0] in added and d["off_value"] is not None and d["name"] not in free:
                free.append(d["name"])
        sensors = list(last.meta.get("model", {}).get("sensors", [])) if last is not None else []
        free += [s for s in sensors if s not in free]
        full = self.problem(model, free, channels=channels, stride=stride)
        if last is not None:
            done = {k: d["value"] for k, d in last.parameters.items() if d.get("value") is not None}
            start = {k: v for k, v in done.items() if k in set(full.values())}
            if start:
                full = full.with_values(start)
        fit_ids, held = self.roles(list(full.measured))
        fit = full.subset(fit_ids) if held else full
        return FitSetup(model, added, base, full, fit, held, free, sensors)

    # --- the loop ----------------------------------------------------------------------------------
    def validation(self, full: FitProblem, calibration: CalibrationResult, held: Sequence[str]) -> Validation | None:
        """Held-out runs predicted with the fitted shared values (per-run values at their starts, the
        measured ones fitted within their priors: :meth:`held_out_values`)."""
        if not held:
            return None
        test = full.subset(list(held))
        vals = dict(test.values())
        vals.update({k: v for k, v in calibration.values.items() if "[" not in k and k in vals})
        vals = self.held_out_values(test, vals)
        rows = block_scores(test, test.simulate(vals))
        return Validation(list(held), rows, summarise_scores(rows))

    def held_out_values(self, test: FitProblem, values: Mapping[str, float]) -> dict[str, float]:
        """Values for predicting held-out runs: the shared (model) values fixed, and each held-out run's
        own *measured* conditions (a light-gate speed, a gauge pressure: free per-run parameters tied
        to a measurement) fitted within their priors.

        A held-out run is a test of the model, not of the errors of its own measured conditions: kept
        at their measured values, a 1-sigma light-gate error can outweigh the difference between two
        models and veto the right one (blind benchmark, issue 11).  Parameters free per run without a
        measurement stay at their starts (nothing would hold them).
        """
        measured = {p.parameter for rid in test.run_ids for p in self.priors.get(rid, [])}
        free = {p.name: bool(p.free and p.per_run and p.name in measured) for p in test.parameters}
        if not any(free.values()):
            return dict(values)
        prob = test.with_values(values, free=free)
        try:
            with warnings.catch_warnings():
                # a short profile: its convergence is not the user's business, the prediction is
                warnings.simplefilter("ignore")
                res = calibrate(prob, max_nfev=10 + 2 * len(prob.free_keys), scores=False)
        except CorrelateError:
            return dict(values)
        return {**values, **{k: v for k, v in res.values.items() if "[" in k}}

    def _record(
        self, setup: FitSetup, res: CalibrationResult, *, label: str, added: list[str], effect_added=None
    ) -> tuple[LadderStep, Validation | None]:
        info = {
            "base": setup.base,
            "added": list(added),
            "sensors": list(setup.sensors),
            "values": {**{d["name"]: d["value"] for d in setup.model.parameters()}, **res.values},
        }
        specs = {
            e: s.discovered_spec for e in added if (s := EFFECTS.get(e)) is not None and hasattr(s, "discovered_spec")
        }
        if specs:
            info["discovered"] = specs
        val = self.validation(setup.full, res, setup.held)
        meta: dict[str, Any] = {"model": info, "misfit": {"chi2_per_n": res.cost_after / res.n, "n": res.n}}
        if val is not None:
            meta["validation"] = val.to_dict()
        step = self.ladder.append(
            LadderStep.from_calibration(res, label=label, effects=list(added), effect_added=effect_added, meta=meta)
        )
        self._forget_model_views()
        return step, val

    def _forget_model_views(self) -> None:
        """A new ladder step changes the current model: drop the cached model runs and comparisons."""
        for key in ("simulated", "comparisons", "score_matrix"):
            self.__dict__.pop(key, None)
        self.sim_errors.clear()

    def calibrate(
        self,
        *,
        free: Sequence[str] = (),
        channels: Sequence[str] | None = None,
        stride: int | None = None,
        model: str | None = None,
        label: str | None = None,
        progress: Progress = None,
    ) -> StepResult:
        """Calibrate the current model and record it as a ladder step.

        Runs with role ``validate`` are left out of the fit and predicted with the
        fitted shared parameters.  ``model`` names the base model of the first step.
        """
        setup = self.setup(free=free, channels=channels, stride=stride, model=model)
        lad = self.ladder
        label = label or ("baseline" if not lad.steps else f"recalibrated {setup.model.name}")
        try:
            res = calibrate(setup.fit, progress=progress)
        except CorrelateError as exc:
            lad.record_failure(label, str(exc))
            raise
        step, val = self._record(setup, res, label=label, added=setup.added)
        return StepResult(res, step, val, failure_map(setup.fit, res.runs_after))

    def diagnose(
        self,
        *,
        free: Sequence[str] = (),
        channels: Sequence[str] | None = None,
        stride: int | None = None,
        progress: Progress = None,
    ) -> DiagnosisResult:
        """Calibrate the current model on the fit runs and diagnose which library effect it lacks.

        The ladder is not changed.
        """
        setup = self.setup(free=free, channels=channels, stride=stride)
        res = calibrate(setup.fit, progress=progress)
        acting_in = [self.configurations[r] for r in setup.fit.run_ids if r in self.configurations]
        candidates = effect_candidates(setup.model, configurations=acting_in) + self.instrument_candidates(setup)
        d = diagnose(
            setup.fit.with_values(res.values),
            res,
            candidates,
            progress=progress,
            validate=self._validator(setup, candidates),
        )
        if d.kind in ("partial", "not_in_library") and setup.added:
            d.explanation += (
                " The model already has " + ", ".join(setup.added) + ": part of what remains may be the "
                "difference between that effect's library form and the physics of the test."
            )
        result = DiagnosisResult(d, setup.model.name, setup.free, res, failure_map(setup.fit, res.runs_after))
        self._save_diagnosis(result, free, channels, stride)
        return result

    # --- diagnoses kept in the store -------------------------------------------------------------
    def _diagnosis_file(self, free: Sequence[str], channels, stride) -> Path | None:
        """Where the diagnosis of this exact state is kept: a digest of everything it depends on.

        The workbench version, the campaign's fingerprint (manifest and lab files), each
        configuration file's stamp (:func:`correlate.campaign.file_stamp`), the reduction
        settings, the ladder (the current model) and the diagnosis' own arguments.  Any change gives another file, so a kept diagnosis is never
        that of another model or other data.
        """
        if self.campaign is None:
            return None
        from . import __version__

        configurations = sorted({src for rid in self.run_ids if (src := self.configuration_source(rid))})
        state = {
            "version": __version__,
            "files": [*self.campaign.fingerprint(), *(file_stamp(Path(c)) for c in configurations)],
            "reduction": self.reduction.to_dict(),
            "ladder": self.ladder.to_dict(),
            "free": list(free),
            "channels": None if channels is None else list(channels),
            "stride": stride,
        }
        key = hashlib.sha256(json.dumps(state, sort_keys=True, default=str).encode()).hexdigest()[:32]
        return Path(self.campaign.store_path).parent / "diagnoses" / f"{key}.json"

    def _save_diagnosis(self, result: DiagnosisResult, free, channels, stride) -> None:
        path = self._diagnosis_file(free, channels, stride)
        if path is None:
            return
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, json.dumps(result.to_dict(), default=_plain).encode("utf-8"))
        except OSError:
            pass  # a read-only store only costs the next report a fresh diagnosis

    def saved_diagnosis(
        self, *, free: Sequence[str] = (), channels: Sequence[str] | None = None, stride: int | None = None
    ) -> dict | None:
        """The diagnosis (:meth:`DiagnosisResult.to_dict`) made of exactly this state, if one is kept.

        :meth:`diagnose` keeps each result in the campaign's store; a report built later on
        the same data, settings and ladder uses it instead of diagnosing again.
        """
        path = self._diagnosis_file(free, channels, stride)
        if path is None or not path.is_file():
            return None
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def instrument_candidates(self, setup: FitSetup) -> list[EffectCandidate]:
        """Sensor terms a fitted channel may lack: a lag on a temperature channel, an offset on a pressure one.

        Screened beside the physical effects and marked ``kind = "instrument"``, so that the verdict
        tells an instrument artefact from missing physics.  A term the manifest already models, or a
        parameter already being fitted, is not a candidate.
        """
        fitted = {b.name for b in setup.fit.blocks if not b.is_scalar}
        known = set(setup.fit.parameter_set.full_values())
        out = []
        for channel in sorted(fitted):
            quantity = next(r[channel].quantity for r in self.measured.values() if channel in r)
            declared = self.sensors.get(channel, SensorModel())
            terms = []
            if quantity == "temperature" and declared.time_constant == 0:
                terms.append(("sensor_lag", "time_constant"))
            if quantity in ("pressure", "temperature") and declared.offset == 0:
                terms.append(("sensor_offset", "offset"))
            for label, pname in terms:
                name = f"sensor.{channel}.{pname}"
                if name in known:
                    continue
                p = self._sensor_parameter(name)
                out.append(EffectCandidate(f"{label}:{channel}", [p.replace(value=p.off_value)], kind="instrument"))
        return out

    def _validator(self, setup: FitSetup, candidates: Sequence[EffectCandidate]):
        """``validate(values) -> weighted SSE`` of the held-out runs predicted with the shared ``values``
        (None without held-out runs)."""
        if not setup.held:
            return None
        held = setup.full.subset(list(setup.held))
        by_name = {q.name: q for c in candidates for q in c.parameters}

        def validate(values: Mapping[str, float]) -> float:
            shared = {k: v for k, v in values.items() if "[" not in k}
            extra = [by_name[k].replace(value=v, free=False) for k, v in shared.items() if k in by_name]
            prob = held.with_parameters([q for q in extra if q.name not in held.values()]) if extra else held
            vals = dict(prob.values())
            vals.update({k: v for k, v in shared.items() if k in vals})
            return prob.sse(self.held_out_values(prob, vals))

        return validate

    def add_effect(
        self,
        effect: str,
        *,
        free: Sequence[str] = (),
        channels: Sequence[str] | None = None,
        stride: int | None = None,
        progress: Progress = None,
    ) -> StepResult:
        """Add a library effect to the current model, recalibrate with its parameters free, add a step.

        The effect starts at the score test's Gauss-Newton step (docs/diagnosis.md, step 6),
        which is where the linearised problem puts it; a fixed small start can end in a
        poor local minimum.
        """
        setup = self.setup(free=free, channels=channels, stride=stride)
        label = f"+ {effect}"
        lad = self.ladder
        before = (lad.last.meta.get("validation") or {}).get("summary") if lad.last is not None else None
        try:
            cands = {c.name: c for c in effect_candidates(setup.model) + self.instrument_candidates(setup)}
            if effect not in cands:
                raise SchemaError(
                    f"effect {effect!r} is not a library effect or instrument term the model lacks",
                    field="effect",
                    expected="one of " + ", ".join(cands),
                )
            cand = cands[effect]
            if any(q.free for q in setup.fit.parameters):
                base_res = calibrate(setup.fit, progress=progress)
                fit0 = setup.fit.with_values(base_res.values)
                sc = screen(fit0, base_res, [cand]).scores[0]
                first = _start_values(cand, sc.step) if sc.admissible and sc.error is None else {}
            else:  # nothing to recalibrate before the effect (no free parameter): it starts at its defaults
                fit0, first = setup.fit, _effect_defaults(cand)
            if hasattr(EFFECTS.get(effect), "discovered_spec"):
                first = _effect_defaults(cand)  # a discovered effect starts at the coefficients discovered
            start = [
                q.replace(value=first.get(q.name, q.off_value + q.scale * 0.1), free=True) for q in cand.parameters
            ]
            res = calibrate(fit0.with_parameters(start), progress=progress)
        except CorrelateError as exc:
            lad.record_failure(label, str(exc), effect_added=effect)
            raise
        setup = dataclasses.replace(setup, full=setup.full.with_parameters([q.replace(free=False) for q in start]))
        if cand.kind == "instrument":
            setup = dataclasses.replace(setup, sensors=[*setup.sensors, *cand.names])
            added = list(setup.added)
        else:
            added = [*setup.added, effect]
        step, val = self._record(setup, res, label=label, added=added, effect_added=effect)
        return StepResult(res, step, val, validation_before=before)

    def run_loop(self, *, max_rungs: int = 4, progress: Progress = None) -> LoopResult:
        """The whole loop, as an engineer would run it: diagnose, add what is missing, recalibrate, repeat.

        Starts with the calibrated baseline when the ladder is empty.  After each diagnosis it adds
        the effect (or instrument term) named by a ``missing_effect`` or ``instrument`` verdict and
        recalibrates.  It stops when the diagnosis finds nothing more (``none``), cannot tell
        (``tie``), finds only a partial explanation (``partial``: adding it would pile up effects
        that absorb a misfit they do not explain; the engineer decides), or the misfit is outside the
        library (``not_in_library``); when a rung makes the held-out runs worse (that rung is
        undone); when after a rung the misfit is what the noise explains (chi2/n at most
        ``STRUCTURED_CHI2``: a final ``none`` rung, no diagnosis run); or after ``max_rungs`` rungs.

        A ``partial`` verdict whose candidate removes most of the misfit but leaves structure
        (``Diagnosis.leaves_structure``: a second missing effect, or a library form unlike the
        physics) is added **on trial** (``"trial": true``).  The next rungs decide: a rung that
        leaves what the noise explains confirms the trial rungs before it (a pair of effects found
        one after the other); if the loop stops otherwise, the trial rungs are undone and the final
        verdict is ``partial``, naming the first of them and where the misfit is (issue 11: an effect
        outside the library is not named as the library effect that resembles it most).
        """
        rungs: list[dict] = []
        trial: list[tuple[dict, int]] = []  # rungs added on trial, with the ladder step before each
        if not self.ladder.steps:
            self.calibrate(label="baseline", progress=progress)
        for _ in range(max_rungs):
            d = self.diagnose(progress=progress).diagnosis
            rung = {"verdict_kind": d.kind, "effects": list(d.effects), "verdict": d.verdict, "why": d.explanation}
            rungs.append(rung)
            on_trial = d.kind == "partial" and d.leaves_structure and d.accepted is not None
            if d.kind not in ("missing_effect", "instrument") and not on_trial:
                return self._loop_end(rungs, trial, f"the diagnosis says {d.kind}: {d.verdict}")
            previous = self.ladder.last.index
            step = self.add_effect(d.accepted, progress=progress)
            rung.update(added=d.accepted, ladder_step=step.step.index, validated=step.validated)
            if step.validated is False:
                rung["undone"] = self.undo(previous)
                return self._loop_end(rungs, trial, f"adding {d.accepted} made the held-out runs worse: undone")
            chi2 = step.calibration.cost_after / max(step.calibration.n, 1)
            if on_trial and (chi2 > STRUCTURED_CHI2 or _pulled(step.calibration)):
                rung["trial"] = True
                trial.append((rung, previous))
                continue
            for r, _ in trial:  # what remains is noise: the rungs on trial were a pair (or more) of effects
                r["confirmed"] = f"by the rung that added {d.accepted}"
            trial = []
            if chi2 <= STRUCTURED_CHI2:
                # the ladder stops when what remains is what the noise and the instrument models explain:
                # a further effect would only absorb the form differences of the ones added (issue 11)
                text = (
                    f"the remaining misfit (chi2/n = {chi2:.2f} <= {STRUCTURED_CHI2:g}) is what the noise and the "
                    "instrument models explain"
                )
                rungs.append({"verdict_kind": "none", "effects": [], "verdict": NO_EFFECT, "why": text})
                return LoopResult(rungs, f"stopped: {text}", self.ladder_summary())
        return self._loop_end(rungs, trial, f"stopped after {max_rungs} rungs")

    def _loop_end(self, rungs: list[dict], trial: list[tuple[dict, int]], stopped: str) -> LoopResult:
        """The loop's result; rungs still on trial are undone and the final verdict is ``partial``."""
        if not trial:
            return LoopResult(rungs, stopped, self.ladder_summary())
        first, before = trial[0]
        undone = self.undo(before)
        for r, _ in trial:
            r["undone"] = undone
        names = ", ".join(r["added"] for r, _ in trial)
        why = (
            f"Added on trial: {names}; no later rung left only what the noise explains, so they are undone. "
            + first["why"]
        )
        rungs.append(
            {"verdict_kind": "partial", "effects": list(first["effects"]), "verdict": first["verdict"], "why": why}
        )
        return LoopResult(rungs, f"{stopped}; the rungs on trial ({names}) are undone", self.ladder_summary())

    def step_model_runs(
        self, index: int, run_ids: Sequence[str] | None = None
    ) -> tuple[dict[str, Run], dict[str, str]]:
        """Model runs of ladder step ``index`` (its model and fitted values, as the current model is
        made from the last step), reduced like the test; ``(run id -> Run, run id -> why it has none)``.

        For overlays of the ladder's rungs (baseline, + heat_loss, ...) against the test.
        """
        lad = self.ladder
        if not 0 <= int(index) < len(lad.steps):
            raise InputError(
                f"no ladder step {index}", source=lad.path, field="steps", expected=f"0 to {len(lad.steps) - 1}"
            )
        step = lad.steps[int(index)]
        if "model" not in step.meta:
            raise InputError(
                f"ladder step {index} records no model", source=lad.path, field="steps", expected="a step of the loop"
            )
        values = dict(step.meta["model"].get("values", {}))
        values.update({k: d["value"] for k, d in step.parameters.items() if d.get("value") is not None})
        return self.model_runs(self._model_of(step)[0], self._overrides_with(values), run_ids)

    # --- discovery of a term the library lacks ------------------------------------------------------
    def discover(self, *, terms: Sequence[str] = (), progress: Progress = None) -> Discovery:
        """Discover the term the current model lacks from the residuals of its balances (docs/discovery.md).

        The residuals are taken against the current model with the ladder's last fitted values (the
        model is calibrated first, without a ladder step, when the ladder is empty), on the runs with
        role ``fit``; held-out runs stay out.  ``terms`` extends the library (``"force: dp*A*h**2"``).
        The ladder is not changed.
        """
        camp = self._campaign("discovery")
        setup = self.setup()
        last = self.ladder.last
        if last is None or "model" not in last.meta:
            has_free = any(q.free for q in setup.fit.parameters)
            values = dict(calibrate(setup.fit, progress=progress).values) if has_free else dict(setup.fit.values())
        else:
            values = dict(last.meta["model"].get("values", {}))
            values.update({k: d["value"] for k, d in last.parameters.items() if d.get("value") is not None})
        model = setup.model
        effect_values = {k: v for k, v in values.items() if "[" not in k and model.has(k.partition(".")[0])}
        if effect_values:
            model = model.with_params(**effect_values)
        overrides = self._overrides_with(values)
        fit_ids, _ = self.roles(self.run_ids)
        raw = {r.id: r for r in self.raw_runs}
        window = tuple(self.settings.window) if self.settings.window else None
        trajectories = []
        for rid in fit_ids:
            config = self.configurations.get(rid)
            if config is None:
                raise self.config_errors[rid]
            files = raw[rid].meta.get("source_files") or [str(camp.manifest_path)]
            trajectories.append(
                reconstruct(config, model, overrides[rid], self.measured[rid], raw[rid], window, source=str(files[0]))
            )
        lib = _term_library(self.configurations.get(fit_ids[0]) if fit_ids else None, terms, source="--term")
        return _discover(trajectories, lib, campaign=self.name, model=model.name)

    def add_discovered(self, discovery: Discovery, *, name: str | None = None, progress: Progress = None) -> StepResult:
        """Make the terms a discovery found an effect (:mod:`correlate.discover.effect`), add it to the
        current model, recalibrate with its coefficients free and record a ladder step (validated on
        the held-out runs like any rung)."""
        effect = effect_from_spec(spec_of(discovery, name))
        return self.add_effect(effect.name, progress=progress)

    def undo(self, index: int) -> int:
        """Go back to ladder step ``index`` by adding a new step that restores its model.

        No step is ever deleted: the new step is a copy of step ``index`` (model,
        fitted values, scores, label ``"undo to step N: ..."``,
        ``meta["restored_from"] = N``), so the next calibration starts from it.
        Returns the index of the new step.
        """
        lad = self.ladder
        if not lad.steps:
            raise InputError(
                "the ladder has no step to go back to",
                source=lad.path,
                field="steps",
                expected="calibrate the model first",
            )
        if not (0 <= int(index) < len(lad.steps)):
            raise InputError(
                f"no ladder step {index}",
                source=lad.path,
                field="steps",
                expected=f"a step between 0 and {len(lad.steps) - 1}",
            )
        old = lad.steps[int(index)]
        step = dataclasses.replace(
            old,
            label=f"undo to step {old.index}: {old.label}",
            effect_added=None,
            created="",
            meta={**old.meta, "restored_from": old.index},
        )
        new = lad.append(step).index
        self._forget_model_views()
        return new

    def ladder_summary(self, *, export_csv=None, export_json=None) -> dict:
        """The ladder as data and text (optionally exported to CSV / JSON)."""
        lad = self.ladder
        out = {"ladder": lad.to_dict(), "report": str(lad), "path": str(lad.path)}
        if export_csv:
            out["csv"] = str(lad.export_csv(export_csv))
        if export_json:
            out["json"] = str(lad.export_json(export_json))
        return out


def _pulled(cal: CalibrationResult) -> dict[str, float]:
    """Measured values a calibration leaves more than ``PULL_LIMIT`` sigma from their measurements."""
    return {k: v for k, v in pulls_of(cal.problem, cal.residual).items() if abs(v) > PULL_LIMIT}


def _effect_defaults(candidate: EffectCandidate) -> dict[str, float]:
    """``"effect.param"`` -> the effect's default value, for the parameters of a library candidate."""
    out = {}
    for q in candidate.parameters:
        eff, _, pname = q.name.partition(".")
        if eff in EFFECTS:
            out[q.name] = EFFECTS[eff].parameter(pname).default
    return out


def _plain(obj):
    """JSON for numpy scalars and arrays in a kept diagnosis (anything else as text)."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def _config_bounds(name: str, value: float) -> tuple[float, float]:
    """Plausible fit bounds of a configuration parameter: a discharge coefficient in (0, 1], else its sign."""
    if name.rsplit(".", 1)[-1] == "cd":
        return (0.01, 1.0)
    return (0.0, math.inf) if value > 0 else (-math.inf, math.inf)
