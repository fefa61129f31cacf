"""The sweep spec: a TOML file saying what to vary, how to sample and what to keep.

See docs/sweeps.md for the format.  The file is validated with pydantic
(unknown keys are errors); every problem becomes a
:class:`~correlate.errors.SchemaError` naming the file and the key path, such
as ``spec.toml: inputs."impact.velocity".std: Input should be greater than 0``.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import CorrelateError, SchemaError
from .distributions import DISTRIBUTION_NAMES, Distribution, Grid
from .outputs import Output
from .rocks import RockField

METHODS = ("monte-carlo", "latin-hypercube", "sobol", "morris", "grid")


class SobolOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    #: Also sample for second-order indices (N (2D + 2) runs instead of N (D + 2)).
    second_order: bool = False


class MorrisOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    #: Number of grid levels p of each input (even; 4 is the usual choice).
    levels: int = Field(default=4, ge=2)
    #: Quantile cut off each tail of an unbounded distribution: Morris levels
    #: span the quantiles [tail, 1 - tail] instead of [0, 1].
    tail: float = Field(default=0.005, gt=0, lt=0.5)


class SweepSection(BaseModel):
    """The ``[sweep]`` table."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str | None = None
    #: Preset name or configuration file (relative to the spec file) to simulate.
    configuration: str | None = None
    #: Instead of the simulator: any task ``"package.module:callable"``
    #: called as ``task(inputs, seed)``; ``[task]`` holds its keyword arguments.
    task: str | None = None
    #: Instead of a configuration: a campaign folder (relative to the spec file) and one of its runs;
    #: the sweep varies around that run's CURRENT model (the last step of the campaign's ladder).
    campaign: str | None = None
    run: str | None = None
    model: str | None = None
    effects: list[str | dict[str, Any]] = Field(default_factory=list)
    method: Literal[METHODS] = "monte-carlo"  # type: ignore[valid-type]
    #: Monte Carlo / Latin hypercube: samples (per grid point); Sobol: base
    #: sample N (a power of 2); Morris: trajectories; grid: repeats per point.
    samples: int = Field(default=1, ge=1)
    seed: int = Field(default=0, ge=0)
    #: Samples per executor task (default: chosen from the sweep size).
    batch_size: int | None = Field(default=None, ge=1)
    sobol: SobolOptions = Field(default_factory=SobolOptions)
    morris: MorrisOptions = Field(default_factory=MorrisOptions)

    @model_validator(mode="after")
    def _check(self):
        given = [k for k in ("configuration", "task", "campaign") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give either configuration (the simulator), campaign + run, or task (a Python callable)")
        if (self.campaign is None) != (self.run is None):
            raise ValueError("campaign and run go together: the run of the campaign whose current model is swept")
        if self.campaign is not None and (self.model is not None or self.effects):
            raise ValueError("a campaign sweep takes the campaign's current model: no model or effects of its own")
        if self.task is not None and ":" not in self.task:
            raise ValueError(f"task {self.task!r} must be written 'package.module:callable'")
        if self.method == "sobol" and self.samples & (self.samples - 1):
            raise ValueError(f"Sobol sampling needs a power of 2 for samples, got {self.samples}")
        return self


class SweepSpec(BaseModel):
    """A whole sweep spec file."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    sweep: SweepSection
    #: Keyword arguments of a ``task`` (not used with the simulator).
    task: dict[str, Any] = Field(default_factory=dict)
    #: Fixed overrides of configuration parameters (flat names, SI units).
    overrides: dict[str, Any] = Field(default_factory=dict)
    inputs: dict[str, Distribution] = Field(default_factory=dict)
    rocks: RockField | None = None
    outputs: list[Output] = Field(default_factory=list)

    #: Set by :func:`load_spec`: the file the spec was read from (not hashed).
    source: str | None = Field(default=None, exclude=True)

    @model_validator(mode="after")
    def _check(self):
        s = self.sweep
        varied = self.varied()
        if not varied:
            raise ValueError("a sweep needs at least one input under [inputs] (or a varied rock parameter)")
        both = sorted(set(self.inputs) & set(self.overrides))
        if both:
            raise ValueError(f"{both[0]!r} is both a fixed override and a varied input")
        if self.rocks is not None and (self.rocks.override in self.inputs or self.rocks.override in self.overrides):
            raise ValueError(f"{self.rocks.override!r} is drawn from the [rocks] table; do not also set it")
        grids = [k for k, d in varied.items() if isinstance(d, Grid)]
        if s.method in ("sobol", "morris") and grids:
            raise ValueError(f"method {s.method!r} cannot take the grid input {grids[0]!r}: use a distribution")
        if s.method == "grid" and len(grids) != len(varied):
            other = next(k for k in varied if k not in grids)
            raise ValueError(f"method 'grid' needs every input to be a grid; {other!r} is not")
        if (s.configuration is not None or s.campaign is not None) and not self.outputs:
            raise ValueError("a simulator sweep needs at least one [[outputs]] table")
        if self.task and s.task is None:
            raise ValueError("a [task] table only applies with sweep.task")
        if s.task is not None:
            given = [
                k
                for k, v in (
                    ("sweep.model", s.model),
                    ("sweep.effects", s.effects),
                    ("[overrides]", self.overrides),
                    ("[rocks]", self.rocks),
                )
                if v
            ]
            if given:
                raise ValueError(f"{given[0]} only applies to the simulator (sweep.configuration), not to a task")
        names = [o.name for o in self.outputs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"two outputs named {dup[0]!r}")
        clash = sorted(set(names) & set(varied))
        if clash:
            raise ValueError(f"{clash[0]!r} is both an input and an output name")
        return self

    def varied(self) -> dict[str, Any]:
        """Every varied input by name: ``[inputs]`` then varied rock parameters."""
        out = dict(self.inputs)
        if self.rocks is not None:
            out.update(self.rocks.varied())
        return out

    def canonical(self) -> dict:
        """The spec as plain data, without the execution-only settings; two
        specs with the same canonical form give the same results."""
        data = self.model_dump(mode="json")
        data["sweep"].pop("batch_size", None)
        data["sweep"].pop("name", None)
        return data

    def digest(self) -> str:
        """SHA-256 of the canonical form: identifies a sweep for resuming."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def title(self) -> str:
        if self.sweep.name:
            return self.sweep.name
        return Path(self.source).stem if self.source else "sweep"


def _key(part) -> str:
    text = str(part)
    if isinstance(part, int):
        return f"[{part}]"
    return f'"{text}"' if ("." in text or " " in text) else text


def _clean_loc(loc: tuple) -> list:
    """The key path of a pydantic error location, without the labels pydantic
    adds for union members (a distribution tag, "float", "function-after[...]")."""
    parts = []
    for i, p in enumerate(loc):
        if isinstance(p, str) and i >= 2 and (p in DISTRIBUTION_NAMES or "[" in p or p in _MEMBER_LABELS):
            continue
        parts.append(p)
    return parts


_MEMBER_LABELS = {
    "float",
    "int",
    "str",
    "bool",
    "list[float]",
    "list[str]",
    "dict[str,any]",
    "Uniform",
    "Normal",
    "TruncatedNormal",
    "LogNormal",
    "Choice",
    "Grid",
}


def _format_loc(loc) -> str:
    text = ""
    for p in _clean_loc(tuple(loc)):
        k = _key(p)
        text += k if k.startswith("[") or not text else "." + k
    return text


def schema_error(exc: ValidationError, source) -> SchemaError:
    """The first problem of a pydantic validation error as a SchemaError."""
    errs = exc.errors(include_url=False)
    # in a union, the deepest error is the one inside the member the user meant
    e = max(errs, key=lambda er: len(_clean_loc(tuple(er.get("loc", ())))))
    loc = _format_loc(tuple(e.get("loc", ())))
    msg = e.get("msg", "invalid value")
    msg = msg.removeprefix("Value error, ")
    expected = None
    kind = e.get("type", "")
    if kind == "extra_forbidden":
        msg = "unknown key"
        expected = "only the keys docs/sweeps.md lists"
    elif kind == "missing":
        msg = "required key is missing"
    elif kind == "union_tag_invalid":
        msg = f"unknown distribution {e.get('ctx', {}).get('tag', '?')!r}"
        expected = "distribution = " + " | ".join(repr(n) for n in DISTRIBUTION_NAMES)
    elif kind == "union_tag_not_found":
        msg = "a varied input needs a distribution key"
        expected = "distribution = " + " | ".join(repr(n) for n in DISTRIBUTION_NAMES)
    # other members of the same union failing too are not other problems
    head = _clean_loc(tuple(e.get("loc", ())))[:2]
    others = len(
        {tuple(_clean_loc(tuple(x.get("loc", ())))) for x in errs if _clean_loc(tuple(x.get("loc", ())))[:2] != head}
    )
    if others:
        msg += f" (and {others} more problem{'s' if others > 1 else ''})"
    return SchemaError(msg, source=source, field=f"key {loc}" if loc else None, expected=expected)


def parse_spec(data: dict, source: str | Path | None = None) -> SweepSpec:
    """Validate spec data (a dict as TOML gives it).

    Raises
    ------
    SchemaError
        Naming ``source`` and the key path of the first problem.
    """
    if not isinstance(data, dict):
        raise SchemaError("a sweep spec must be a table of tables", source=source)
    data = dict(data)
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise schema_error(exc, source) from None
    except CorrelateError as exc:  # a unit check inside a validator
        raise SchemaError(exc.problem, source=source, field=exc.field, expected=exc.expected) from None
    _check_units(spec, source)
    spec = spec.model_copy(update={"source": None if source is None else str(source)})
    if spec.sweep.campaign is not None:
        spec = _from_campaign(spec, source)
    if spec.sweep.configuration is not None and source is not None:
        # a configuration file is found relative to the spec that names it
        cfg = Path(spec.sweep.configuration)
        if cfg.suffix == ".toml" and not cfg.is_absolute():
            cand = Path(source).parent / cfg
            if cand.exists():
                sweep = spec.sweep.model_copy(update={"configuration": str(cand.resolve())})
                spec = spec.model_copy(update={"sweep": sweep})
    return spec


def _from_campaign(spec: SweepSpec, source) -> SweepSpec:
    """Resolve ``campaign`` + ``run`` into the run's configuration, the campaign's current model and its
    fitted values (:meth:`correlate.study.Study.current_model_of`); the spec's overrides win."""
    from ..study import Study

    folder = Path(spec.sweep.campaign)
    if not folder.is_absolute() and source is not None:
        folder = Path(source).parent / folder
    try:
        now = Study.open(folder).current_model_of(spec.sweep.run)
    except CorrelateError as exc:
        raise SchemaError(exc.message, source=source, field="key sweep.campaign", expected=exc.expected) from None
    if now["configuration"] is None:
        raise SchemaError(
            f"run {spec.sweep.run!r} of the campaign has no configuration", source=source, field="key sweep.run"
        )
    sweep = spec.sweep.model_copy(
        update={"configuration": str(now["configuration"]), "model": now["model"], "effects": list(now["effects"])}
    )
    return spec.model_copy(update={"sweep": sweep, "overrides": {**now["overrides"], **spec.overrides}})


def _check_units(spec: SweepSpec, source) -> None:
    from ..units import _parse

    for name, dist in spec.varied().items():
        if dist.unit is not None:
            try:
                _parse(dist.unit)
            except CorrelateError as exc:
                raise SchemaError(
                    exc.problem, source=source, field=f"key inputs.{_key(name)}.unit", expected=exc.expected
                ) from None
    if spec.rocks is not None:
        from ..units import check_unit

        try:
            check_unit(spec.rocks.unit, "displacement")
        except CorrelateError as exc:
            raise SchemaError(
                exc.problem, source=source, field="key rocks.unit", expected="a unit of length such as m or mm"
            ) from None
    for name, value in spec.overrides.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise SchemaError(
                f"override {name!r} is not a finite number", source=source, field=f"key overrides.{_key(name)}"
            )


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec file.

    Raises
    ------
    SchemaError
        When the file is missing, is not TOML, or breaks the schema.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SchemaError("sweep spec file not found", source=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SchemaError(f"cannot read the sweep spec: {exc}", source=path) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        import re

        # Python 3.11's TOMLDecodeError has the position only in its text
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        problem = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc)) if m else str(exc)
        raise SchemaError(
            f"not valid TOML: {problem}", source=path, field=f"line {m.group(1)}" if m else None, expected="TOML syntax"
        ) from None
    return parse_spec(data, source=path)
