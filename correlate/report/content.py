"""What the dashboard and the report show, gathered from the workbench's API.

The dashboard and the HTML report show the same data because both get it from
here, and this module only *calls* the workbench (reading, reduction,
simulation, metrics, diagnosis, calibration); it computes nothing of its own
beyond formatting.  Where a part of the API does not exist yet, the function
raises :class:`NotAvailable` with a plain reason, and the page or report
section says so instead of showing made-up numbers.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import math
import platform
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from ..campaign import Campaign
from ..data import Run


class NotAvailable(Exception):
    """A part of the workbench's API that a page or section needs is not there yet.

    Parameters
    ----------
    what : str
        The feature ("comparison", "diagnosis" ...).
    reason : str
        Why, in one sentence ("correlate.metrics.compare does not exist yet").
    """

    def __init__(self, what: str, reason: str):
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")


def optional(what: str, module: str, *names: str):
    """Import ``names`` from ``module`` or raise :class:`NotAvailable`.

    Returns the single object for one name, a tuple for several.
    """
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise NotAvailable(what, f"the module {module} is not available yet ({exc})") from None
    out = []
    for name in names:
        obj = getattr(mod, name, None)
        if obj is None:
            raise NotAvailable(what, f"{module}.{name} does not exist yet")
        out.append(obj)
    return out[0] if len(out) == 1 else tuple(out)


# --- provenance -----------------------------------------------------------------
#: Distributions whose versions the report records.
SOFTWARE = ("correlate", "numpy", "scipy", "pandas", "pint", "h5py", "plotly", "streamlit", "jinja2", "lmfit", "numba")


def software_versions() -> dict[str, str]:
    """Python and the versions of the packages the numbers depend on."""
    out = {"python": platform.python_version()}
    for dist in SOFTWARE:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return out


def sha256_of(path: Path) -> str:
    """SHA-256 of a file, through the readers' own provenance helper when present."""
    try:
        from ..io.assemble import sha256_file
    except ImportError:  # the io package not there yet: the same digest by hashlib
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 22), b""):
                h.update(block)
        return h.hexdigest()
    return sha256_file(path)


def _expand(path: Path) -> list[Path]:
    """A lab file, or every file inside a lab folder (an ISO/TS 13499 MME test folder), sorted."""
    if path.is_dir():
        return sorted(p for p in path.rglob("*") if p.is_file())
    return [path]


def campaign_files(campaign: Campaign) -> list[Path]:
    """The manifest and every lab file it names (the files of a named folder), in manifest order."""
    files = [campaign.manifest_path]
    for spec in campaign.manifest.run:
        for f in spec.files:
            files.extend(_expand(campaign.root / (f if isinstance(f, str) else f.path)))
    return files


def fingerprint(campaign: Campaign) -> tuple:
    """A hashable key that changes whenever a file of the campaign changes.

    ``(path, size, mtime_ns)`` of the manifest and each lab file: the
    dashboard caches its computations on this plus the settings, nothing
    else.
    """
    out = []
    for p in campaign_files(campaign):
        try:
            st = p.stat()
            out.append((str(p.resolve()), st.st_size, st.st_mtime_ns))
        except OSError:
            out.append((str(p), -1, -1))
    return tuple(out)


def provenance(campaign: Campaign | None, runs: Sequence[Run], settings: Mapping[str, Any] | None = None) -> dict:
    """Configuration and data provenance of a report.

    Returns
    -------
    dict
        ``campaign`` (name, description, laboratory, folder), ``files`` (one
        entry per file: run, path relative to the campaign, size [bytes],
        sha256), ``runs`` (id, configuration, role), ``reduction`` (the
        settings used), ``software`` (versions).
    """
    files = []
    if campaign is not None:
        for spec in campaign.manifest.run:
            for f in spec.files:
                rel = f if isinstance(f, str) else f.path
                for p in _expand(campaign.root / rel):
                    name = p.relative_to(campaign.root).as_posix()
                    files.append({"run": spec.id, "path": name, "size": p.stat().st_size, "sha256": sha256_of(p)})
        man = campaign.manifest_path
        files.insert(0, {"run": "(manifest)", "path": man.name, "size": man.stat().st_size, "sha256": sha256_of(man)})
    else:
        for run in runs:
            hashes = run.meta.get("source_hashes", {}) or {}
            for src in run.meta.get("source_files", []) or []:
                files.append(
                    {
                        "run": run.id,
                        "path": Path(src).name,
                        "size": None,
                        "sha256": hashes.get(src) or hashes.get(Path(src).name),
                    }
                )
    info = None
    if campaign is not None:
        sec = campaign.manifest.campaign
        info = {
            "name": sec.name,
            "description": sec.description,
            "laboratory": sec.laboratory,
            "folder": campaign.root.name,
        }
    run_rows = []
    for run in runs:
        role = None
        if campaign is not None and run.id in campaign.run_ids:
            role = campaign.run_spec(run.id).role
        run_rows.append(
            {
                "id": run.id,
                "configuration": run.configuration,
                "role": role,
                "channels": len(run),
                "pipeline": run.meta.get("pipeline", []),
            }
        )
    if settings is None and campaign is not None:
        settings = campaign.reduction_settings
    return {
        "campaign": info,
        "files": files,
        "runs": run_rows,
        "reduction": dict(settings or {}),
        "tolerances": dict(campaign.manifest.tolerances) if campaign is not None else {},
        "model": dict(campaign.manifest.model) if campaign is not None else {},
        "software": software_versions(),
    }


# --- data -----------------------------------------------------------------------
def measured_runs(campaign: Campaign) -> list[Run]:
    """Every run of the campaign as read from the lab files (through :mod:`correlate.io`)."""
    optional("reading lab files", "correlate.io", "read")
    return campaign.measured_runs()


def reduce_runs(runs: Iterable[Run], settings: Mapping[str, Any]) -> list[Run]:
    """The runs reduced with ``settings`` by :func:`correlate.reduce.reduce_run`."""
    reduce_run = optional("reduction", "correlate.reduce", "reduce_run")
    return [reduce_run(run, dict(settings)) for run in runs]


def features(runs: Iterable[Run]) -> dict[str, Any]:
    """Run id -> FeatureSet from :func:`correlate.reduce.drop_features`."""
    drop_features = optional("drop-test features", "correlate.reduce", "drop_features")
    return {run.id: drop_features(run) for run in runs}


def features_rows(feature_sets: Mapping[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """A feature table (feature, unit, one column per run) in display units."""
    from ..units import to_display

    keys: list[str] = []
    units: dict[str, str] = {}
    values: dict[str, dict[str, Any]] = {}
    for run_id, fs in feature_sets.items():
        for f in fs.values():
            v, u = to_display(f.value, f.quantity)
            values.setdefault(f.key, {})[run_id] = v
            units.setdefault(f.key, u)
            if f.key not in keys:
                keys.append(f.key)
    run_ids = list(feature_sets)
    headers = ["feature", "unit"] + run_ids
    rows = [[k, units[k]] + [values[k].get(r) for r in run_ids] for k in keys]
    return headers, rows


def channel_rows(run: Run) -> list[dict[str, Any]]:
    """One row per channel: name, quantity, SI unit, file unit, rate, samples, duration, min, max."""
    return run.summary()


@dataclasses.dataclass
class Block:
    """One piece of a section: ``kind`` is ``text``, ``note``, ``table``, ``figure``, ``keyvalue`` or ``list``."""

    kind: str
    value: Any
    title: str | None = None


@dataclasses.dataclass
class Section:
    """One section of the report.

    ``available`` is False when the API it needs is not there yet; ``reason``
    then says why, and ``blocks`` is empty.
    """

    key: str
    title: str
    blocks: list[Block] = dataclasses.field(default_factory=list)
    available: bool = True
    reason: str | None = None

    def add(self, kind: str, value: Any, title: str | None = None) -> Section:
        self.blocks.append(Block(kind, value, title))
        return self


# --- table formatting -------------------------------------------------------------
@dataclasses.dataclass
class Cell:
    """One table cell as text, with a CSS class (``ok``, ``bad``, ``warn`` or ``""``)."""

    text: str
    css: str = ""
    numeric: bool = False
    raw: str = ""  # full-precision value (repr) for numeric cells: data-value in the report


@dataclasses.dataclass
class Table:
    """A table ready for the template (cells already formatted, never markup)."""

    headers: list[str]
    rows: list[list[Cell]]
    caption: str | None = None


def fmt(v: Any, digits: int = 4) -> str:
    """A value as table text: four significant figures, ``-`` for missing or non-finite."""
    import numpy as np
    import pandas as pd

    from ..textable import format_value

    if v is None or v is pd.NA or v is pd.NaT:
        return "-"
    if isinstance(v, np.generic):
        v = v.item()
    return format_value(v, digits)


def table_from_rows(
    headers: Sequence[str],
    rows: Sequence[Sequence[Any]],
    *,
    caption: str | None = None,
    css: Sequence[Sequence[str]] | None = None,
) -> Table:
    """A :class:`Table` from plain rows; numbers formatted to four significant figures."""
    out = []
    for i, row in enumerate(rows):
        cells = []
        for j, v in enumerate(row):
            c = "" if css is None else css[i][j]
            cells.append(_cell(v, c))
        out.append(cells)
    return Table([str(h) for h in headers], out, caption)


def table_from_frame(df, *, caption: str | None = None, css=None, index: bool = True) -> Table:
    """A :class:`Table` from a pandas DataFrame (index levels become the first columns).

    ``css`` is an optional DataFrame of the same shape holding a CSS class per
    cell (for the colouring of deltas against their tolerance).
    """
    frame = df.reset_index() if index else df
    n_index = frame.shape[1] - df.shape[1] if index else 0
    headers = [" / ".join(map(str, c)) if isinstance(c, tuple) else str(c) for c in frame.columns]
    rows = []
    for i in range(frame.shape[0]):
        cells = []
        for j in range(frame.shape[1]):
            v = frame.iat[i, j]
            klass = ""
            if css is not None and j >= n_index:
                klass = str(css.iat[i, j - n_index] or "")
            cells.append(_cell(v, klass))
        rows.append(cells)
    return Table(headers, rows, caption)


def _cell(v: Any, css: str = "") -> Cell:
    import numpy as np
    import pandas as pd

    if v is pd.NA:
        v = None
    if isinstance(v, np.generic):
        v = v.item()
    numeric = isinstance(v, (int, float)) and not isinstance(v, bool)
    raw = repr(v) if numeric and finite(v) else ""
    return Cell(fmt(v), css, numeric, raw)


def finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


# --- the current model and the calibrate / diagnose loop (correlate.calibrate.workflow) ----------
#: ``progress(done, total, message)`` as the workbench's loop calls it.
Progress = Any


def _workflow(what: str, *names: str):
    return optional(what, "correlate.calibrate.workflow", *names)


def ladder_file(campaign: Campaign) -> Path:
    """The campaign's ladder file (``ladder.json`` next to its store)."""
    ladder_path = optional("ladder", "correlate.calibrate.ladder", "ladder_path")
    return Path(ladder_path(campaign.store_path))


def ladder_key(campaign: Campaign) -> tuple:
    """``(ladder file, mtime_ns, size)``: part of every cache key that depends on the current model,
    so that a cached view is recomputed after a ladder step."""
    try:
        path = ladder_file(campaign)
    except NotAvailable:
        return ("", -1, -1)
    try:
        st = path.stat()
    except OSError:
        return (str(path), -1, -1)
    return (str(path), st.st_mtime_ns, st.st_size)


def current_model(campaign: Campaign):
    """The ladder's current model and each run's overrides (fitted ``config.*`` values included).

    See :func:`correlate.calibrate.workflow.current_state`; ``(None, manifest overrides)`` when the
    campaign has no model table and no ladder (each configuration's own baseline is simulated).
    """
    current_state = _workflow("current model", "current_state")
    return current_state(campaign.root, store=campaign.store_path)


def model_runs(
    campaign: Campaign | None,
    runs: Sequence[Run],
    *,
    model=None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    settings: Mapping[str, Any] | None = None,
) -> tuple[dict[str, Run], dict[str, str]]:
    """Simulate each run's configuration with ``model`` and its overrides, reduced like the test.

    Returns
    -------
    simulated : dict
        run id -> model run (reduced with ``settings``).
    errors : dict
        run id -> why it has no model run (no configuration, a solver error ...).
    """
    from ..errors import CorrelateError

    simulate = optional("simulation", "correlate.sim", "simulate")
    overrides = dict(overrides or {})
    out: dict[str, Run] = {}
    errors: dict[str, str] = {}
    for run in runs:
        config = run.configuration
        if campaign is not None and run.id in campaign.run_ids:
            config = campaign.configuration_for(run.id) or config
        if config is None:
            errors[run.id] = "the run names no test configuration"
            continue
        ov = dict(overrides.get(run.id) or {})
        if not ov and campaign is not None and run.id in campaign.run_ids:
            ov = dict(campaign.run_spec(run.id).overrides)
        try:
            sim = simulate(config, model, overrides=ov or None, run_id=run.id)
            out[run.id] = reduce_runs(
                [sim],
                settings if settings is not None else (campaign.reduction_settings if campaign is not None else {}),
            )[0]
        except CorrelateError as exc:
            errors[run.id] = exc.message
    return out, errors


def diagnose(campaign: Campaign, progress: Progress = None) -> dict:
    """:func:`correlate.calibrate.workflow.diagnose_campaign` of the current model (the ladder is unchanged)."""
    fn = _workflow("diagnosis", "diagnose_campaign")
    return fn(campaign.root, store=campaign.store_path, progress=progress)


def calibrate(campaign: Campaign, progress: Progress = None) -> dict:
    """:func:`correlate.calibrate.workflow.calibrate_campaign`: recalibrate the current model, add a step."""
    fn = _workflow("calibration", "calibrate_campaign")
    return fn(campaign.root, store=campaign.store_path, progress=progress)


def add_effect(campaign: Campaign, effect: str, progress: Progress = None) -> dict:
    """:func:`correlate.calibrate.workflow.add_effect`: add a library effect, recalibrate, add a step."""
    fn = _workflow("adding an effect", "add_effect")
    return fn(campaign.root, effect, store=campaign.store_path, progress=progress)


def ladder(campaign: Campaign) -> dict:
    """:func:`correlate.calibrate.workflow.show_ladder`: every step of the campaign's ladder."""
    fn = _workflow("ladder", "show_ladder")
    return fn(campaign.root, store=campaign.store_path)


def undo_to(campaign: Campaign, index: int) -> int:
    """Go back to ladder step ``index`` by adding a new step that restores its model.

    The ladder (:class:`correlate.calibrate.ladder.Ladder`) has no way to remove steps, and none
    is ever deleted: the new step is a copy of step ``index`` (model, fitted values, scores,
    label ``"undo to step N: ..."``, ``meta["restored_from"] = N``), so the next calibration
    starts from it.  Returns the index of the new step.
    """
    import dataclasses

    from ..errors import InputError

    Ladder = optional("ladder", "correlate.calibrate.ladder", "Ladder")
    lad = Ladder(ladder_file(campaign), campaign=campaign.name)
    if not lad.steps:
        raise InputError(
            "the ladder has no step to go back to", source=lad.path, field="steps", expected="calibrate the model first"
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
    return lad.append(step).index


def effect_library() -> dict[str, dict[str, Any]]:
    """Every library effect: name -> equation, source and parameters (unit, bounds, off value)."""
    optional("effects", "correlate.sim", "EFFECTS")
    import correlate.sim as sim
    from correlate.sim import effects as _effects  # noqa: F401  (registers the built-in library)

    out = {}
    for name, cls in sim.EFFECTS.items():
        out[name] = {
            "name": name,
            "equation": cls.equation,
            "source": cls.source,
            "parameters": [
                {
                    "name": f"{name}.{p.name}",
                    "unit": p.unit,
                    "bounds": tuple(p.bounds),
                    "off_value": p.off_value,
                    "default": p.default,
                }
                for p in cls.parameters
            ],
        }
    return out
