"""Campaigns: a folder of drop tests described by a manifest.

A campaign folder holds the files a lab delivered and a ``campaign.toml``
manifest that lists the runs, their files and the test configuration each run
belongs to (a shipped preset name or a configuration file).  The manifest
schema is documented in docs/formats.md ("Campaign manifest") and validated
here: unknown keys, wrong types and missing files are reported with the
manifest path and the key path.

Derived data (reduced runs, simulated runs, the model ladder) goes to the
campaign's store, an HDF5 file in the workbench layout, by default
``<campaign>/.correlate/store.h5``.  The lab's files are never written.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .data import Run, Scalar
from .errors import CorrelateError, InputError, SchemaError
from .reduce.pipeline import ReductionSettings

MANIFEST_NAME = "campaign.toml"
DEFAULT_STORE = ".correlate/store.h5"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ScalarSpec(_Strict):
    """A scalar measurement: ``{value = 13.5, unit = "m/s", uncertainty = 0.05}``.

    ``parameter`` ties it to the configuration or model parameter it measures
    (``"config.impact.speed"`` for a light gate, ``"config.bags.bag.pressure"``
    for a pre-contact gauge reading): calibration then treats the parameter as a
    measured quantity, with this value and uncertainty as a prior, and reports a
    fitted value far from it (docs/calibration.md, "Measured parameters").
    """

    value: float
    unit: str
    uncertainty: float | None = Field(default=None, ge=0)
    quantity: str | None = None
    source: str | None = None
    parameter: str | None = None

    @model_validator(mode="after")
    def _tied_needs_uncertainty(self):
        if self.parameter is not None and not self.uncertainty:
            raise ValueError(f"a scalar tied to parameter {self.parameter!r} needs its uncertainty (> 0)")
        return self


class MeasuredValue(_Strict):
    """A configuration value given with its uncertainty: ``{ value = 1.1e5, uncertainty = 300 }`` [SI]."""

    value: float
    uncertainty: float = Field(gt=0)
    source: str | None = None


class SensorSpec(_Strict):
    """The sensor of one measured channel (``[sensors.<channel>]``; :mod:`correlate.reduce.sensors`)."""

    time_constant: float = Field(0.0, ge=0)
    offset: float = 0.0
    gain: float = Field(1.0, gt=0)
    resonance_hz: float | None = Field(None, gt=0)
    damping_ratio: float = Field(0.05, gt=0)


class FileSpec(_Strict):
    """One data file of a run and how to read it."""

    path: str
    format: str | None = None
    time_column: str | None = None
    channel_map: dict[str, str] = Field(default_factory=dict)
    units: dict[str, str] = Field(default_factory=dict)


class RunSpec(_Strict):
    """One run of the campaign."""

    id: str = Field(min_length=1)
    configuration: str | None = None
    files: list[FileSpec | str] = Field(min_length=1)
    channel_map: dict[str, str] = Field(default_factory=dict)
    scalars: dict[str, ScalarSpec] = Field(default_factory=dict)
    overrides: dict[str, float | MeasuredValue] = Field(default_factory=dict)
    role: Literal["fit", "validate", "any"] = "any"
    description: str | None = None
    meta: dict[str, Any] = Field(default_factory=dict)

    @field_validator("id")
    @classmethod
    def _safe_id(cls, v: str) -> str:
        if any(c in v for c in "/\\\0") or v in (".", ".."):
            raise ValueError("a run id may not contain '/', '\\' or be '.' or '..'")
        return v

    @property
    def override_values(self) -> dict[str, float]:
        """The configuration overrides as numbers [SI] (a measured value gives its value)."""
        return {k: (v.value if isinstance(v, MeasuredValue) else float(v)) for k, v in self.overrides.items()}


class ModelSpec(_Strict):
    """The ``[model]`` table: the campaign's starting model and what calibration fits.

    Attributes
    ----------
    base : str, optional
        Name of the starting model (``correlate.sim.Model.named``); None: each
        configuration's own baseline.
    free : list of str
        Parameters calibration fits by default, in the simulator's flat namespace
        (``"config.impact.speed"``, ``"heat_loss.h"``).
    channels : list of str, optional
        Measured channels to fit (default: every acceleration, pressure and force channel).
    window : (float, float), optional
        Time window [s] of the fit.
    stride : int
        Use every ``stride``-th measured sample (speed).
    """

    base: str | None = None
    free: list[str] = Field(default_factory=list)
    channels: list[str] | None = None
    window: tuple[float, float] | None = None
    stride: int = Field(1, ge=1)

    @field_validator("window")
    @classmethod
    def _window_is_ordered(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"window {list(v)} is not a time window: expected [start, end] in s with start < end")
        return v


class CampaignSection(_Strict):
    name: str = Field(min_length=1)
    description: str | None = None
    laboratory: str | None = None
    store: str = DEFAULT_STORE
    hidden_truth: str | None = Field(default=None, description="never read by the workbench")


class ManifestSpec(_Strict):
    """The whole ``campaign.toml``."""

    campaign: CampaignSection
    reduction: dict[str, Any] = Field(default_factory=dict)
    tolerances: dict[str, float] = Field(default_factory=dict)
    model: ModelSpec = Field(default_factory=ModelSpec)
    sensors: dict[str, SensorSpec] = Field(default_factory=dict)
    run: list[RunSpec] = Field(min_length=1)

    @field_validator("run")
    @classmethod
    def _unique_ids(cls, runs: list[RunSpec]) -> list[RunSpec]:
        seen = set()
        for r in runs:
            if r.id in seen:
                raise ValueError(f"run id {r.id!r} appears twice")
            seen.add(r.id)
        return runs


def _pydantic_to_schema_error(exc: ValidationError, source: Path) -> SchemaError:
    first = exc.errors()[0]
    loc = ".".join(str(p) for p in first["loc"])
    kind = first["type"]
    if kind == "extra_forbidden":
        return SchemaError(
            "unknown key",
            source=source,
            field=f"key '{loc}'",
            expected="only the keys documented in docs/formats.md (Campaign manifest)",
        )
    if kind == "missing":
        return SchemaError("required key is missing", source=source, field=f"key '{loc}'")
    got = first.get("input")
    got_txt = "" if isinstance(got, (dict, list)) else f" (got {got!r})"
    return SchemaError(first["msg"] + got_txt, source=source, field=f"key '{loc}'")


def load_manifest(path: str | Path) -> ManifestSpec:
    """Read and validate a campaign manifest.

    Raises
    ------
    SchemaError
        On TOML syntax errors, unknown keys, wrong types or missing keys.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise InputError(
            "manifest not found", source=path, expected=f"a {MANIFEST_NAME} in the campaign folder"
        ) from None
    except UnicodeDecodeError as exc:
        raise SchemaError(f"not UTF-8 text at byte {exc.start}", source=path) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SchemaError(f"TOML syntax error: {exc}", source=path) from None
    try:
        spec = ManifestSpec.model_validate(raw)
    except ValidationError as exc:
        raise _pydantic_to_schema_error(exc, path) from None
    reduction_settings(spec, path)  # the [reduction] table is checked when the manifest is loaded
    return spec


def reduction_settings(spec: ManifestSpec, source: Path) -> ReductionSettings:
    """The manifest's ``[reduction]`` table as :class:`ReductionSettings`, errors naming ``reduction.<key>``."""
    try:
        return ReductionSettings.from_dict(spec.reduction, source=str(source))
    except SchemaError as exc:
        field = exc.field or "key 'reduction'"
        if field.startswith("key '") and not field.startswith("key 'reduction"):
            field = "key 'reduction." + field[len("key '") :]
        raise SchemaError(exc.problem, source=source, field=field, expected=exc.expected) from None


def file_stamp(path: Path) -> tuple[str, int, int]:
    """``(resolved path, size [bytes], modification time [ns])`` of a file; ``-1, -1`` when it is gone."""
    try:
        st = path.stat()
    except OSError:
        return (str(path), -1, -1)
    return (str(path.resolve()), st.st_size, st.st_mtime_ns)


@dataclasses.dataclass
class Campaign:
    """A loaded campaign: its folder, validated manifest and store location.

    Use :meth:`load`; then :meth:`read_run` / :meth:`measured_runs` read the
    lab files into Runs (SI units, canonical names).
    """

    root: Path
    manifest: ManifestSpec
    store_path: Path

    @classmethod
    def load(cls, path: str | Path, *, store: str | Path | None = None) -> Campaign:
        """Load a campaign from its folder (or its manifest file).

        Every file the manifest names must exist; missing ones are reported
        with the run id and the key path.
        """
        path = Path(path)
        if path.is_dir():
            root, manifest_path = path, path / MANIFEST_NAME
        else:
            root, manifest_path = path.parent, path
        if not root.exists():
            raise InputError("campaign folder not found", source=root)
        spec = load_manifest(manifest_path)
        for i, run in enumerate(spec.run):
            for j, f in enumerate(run.files):
                rel = f if isinstance(f, str) else f.path
                p = root / rel
                if not p.exists():
                    raise SchemaError(
                        f"file {rel!r} of run {run.id!r} does not exist",
                        source=manifest_path,
                        field=f"key 'run.{i}.files.{j}'",
                        expected="a path relative to the campaign folder",
                    )
                if not p.resolve().is_relative_to(root.resolve()):
                    raise SchemaError(
                        f"file {rel!r} of run {run.id!r} lies outside the campaign folder",
                        source=manifest_path,
                        field=f"key 'run.{i}.files.{j}'",
                    )
        store_path = Path(store) if store is not None else root / spec.campaign.store
        return cls(root=root, manifest=spec, store_path=store_path)

    # --- properties ---------------------------------------------------------
    @property
    def name(self) -> str:
        return self.manifest.campaign.name

    @property
    def manifest_path(self) -> Path:
        return self.root / MANIFEST_NAME

    @property
    def run_ids(self) -> list[str]:
        return [r.id for r in self.manifest.run]

    @property
    def reduction_settings(self) -> dict[str, Any]:
        """The ``[reduction]`` table as written (plain data, for provenance)."""
        return dict(self.manifest.reduction)

    @property
    def reduction(self) -> ReductionSettings:
        """The ``[reduction]`` table, validated (:class:`correlate.reduce.pipeline.ReductionSettings`)."""
        return reduction_settings(self.manifest, self.manifest_path)

    def run_spec(self, run_id: str) -> RunSpec:
        for r in self.manifest.run:
            if r.id == run_id:
                return r
        raise InputError(
            f"no run {run_id!r} in the campaign",
            source=self.manifest_path,
            expected="one of " + ", ".join(self.run_ids),
        )

    # --- files ----------------------------------------------------------------
    def lab_files(self, run_id: str | None = None) -> list[Path]:
        """Every lab file the manifest names (each file inside a named folder, sorted), in manifest
        order; those of one run with ``run_id``."""
        files: list[Path] = []
        for spec in self.manifest.run:
            if run_id is not None and spec.id != run_id:
                continue
            for f in spec.files:
                path = self.root / (f if isinstance(f, str) else f.path)
                files.extend(sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path])
        return files

    def fingerprint(self) -> tuple:
        """A hashable key that changes whenever the manifest or a lab file changes:
        :func:`file_stamp` of each (the dashboard and the kept diagnoses are keyed on it)."""
        return tuple(file_stamp(p) for p in [self.manifest_path, *self.lab_files()])

    # --- reading ------------------------------------------------------------
    def read_run(self, run_id: str) -> Run:
        """Read every file of one run and merge their channels into one Run."""
        from .io import read

        spec = self.run_spec(run_id)
        channels: dict = {}
        scalars: dict[str, Scalar] = {}
        sources, hashes, pending = [], {}, {}
        for f in spec.files:
            fs = FileSpec(path=f) if isinstance(f, str) else f
            options: dict[str, Any] = {}
            if fs.format:
                options["format"] = fs.format
            if fs.time_column:
                options["time_column"] = fs.time_column
            cmap = {**spec.channel_map, **fs.channel_map}
            if cmap:
                options["channel_map"] = cmap
            if fs.units:
                options["units"] = fs.units
            part = read(self.root / fs.path, **options)
            for ch in part:
                if ch.name in channels:
                    raise InputError(
                        f"channel {ch.name!r} of run {run_id!r} appears in two files",
                        source=self.root / fs.path,
                        expected="each channel in one file only",
                    )
                channels[ch.name] = ch
            scalars.update(part.scalars)
            sources.extend(part.meta.get("source_files", [str(self.root / fs.path)]))
            hashes.update(part.meta.get("source_hashes", {}))
            pending.update(part.meta.get("source_pending", {}))
        for name, s in spec.scalars.items():
            try:
                scalars[name] = Scalar.from_unit(
                    name, s.value, s.unit, uncertainty=s.uncertainty, quantity=s.quantity, source=s.source or "manifest"
                )
            except CorrelateError as exc:
                raise type(exc)(
                    exc.problem,
                    source=self.manifest_path,
                    field=f"key 'run.{run_id}.scalars.{name}'",
                    expected=exc.expected,
                ) from None
        meta = {
            "kind": "measured",
            "campaign": self.name,
            "source_files": sources,
            "source_hashes": hashes,
            **({"source_pending": pending} if pending else {}),
            **spec.meta,
        }
        if spec.description:
            meta["description"] = spec.description
        return Run(run_id, channels.values(), configuration=spec.configuration, scalars=scalars.values(), meta=meta)

    def measured_runs(self) -> list[Run]:
        """All runs of the manifest, read from the lab files, in manifest order."""
        return [self.read_run(rid) for rid in self.run_ids]

    # --- simulation -----------------------------------------------------------
    def configuration_for(self, run_id: str):
        """The configuration of a run: a file path inside the campaign folder when
        one of that name exists there, else the preset name."""
        spec = self.run_spec(run_id)
        if not spec.configuration:
            raise SchemaError(
                f"run {run_id!r} has no configuration",
                source=self.manifest_path,
                field=f"key 'run.{self.run_ids.index(run_id)}.configuration'",
                expected="a preset name (correlate presets) or a configuration file",
            )
        candidate = self.root / spec.configuration
        return str(candidate) if candidate.is_file() else spec.configuration

    def default_model(self):
        """The campaign's starting model: ``[model] base`` of the manifest, else
        None (the configuration's own baseline)."""
        base = self.manifest.model.base
        if base is None:
            return None
        from .sim import Model

        return Model.named(base)
