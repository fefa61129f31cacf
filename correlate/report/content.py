"""Building blocks the dashboard and the report share: provenance, feature rows, tables, sections.

The numbers come from a :class:`correlate.study.Study` (through
:class:`correlate.report.analysis.StudyView`); this module formats them.  A
view that cannot be shown for a stated reason (runs without a campaign, no
ladder step yet) raises :class:`NotAvailable`, and the page or report section
says so instead of showing made-up numbers.
"""

from __future__ import annotations

import dataclasses
import math
import platform
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from ..campaign import Campaign
from ..data import Run
from ..io.assemble import sha256_file, source_hashes
from ..reduce.features import drop_features
from ..sim import EFFECTS


class NotAvailable(Exception):
    """A view a page or section shows cannot be made, for a reason the user can act on.

    Parameters
    ----------
    what : str
        The view ("comparison", "ladder" ...).
    reason : str
        Why, in one sentence ("no ladder of models has been recorded for this campaign yet").
    """

    def __init__(self, what: str, reason: str):
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")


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
    """SHA-256 of a file (the readers' own provenance digest)."""
    return sha256_file(path)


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
            for p in campaign.lab_files(spec.id):
                name = p.relative_to(campaign.root).as_posix()
                files.append({"run": spec.id, "path": name, "size": p.stat().st_size, "sha256": sha256_of(p)})
        man = campaign.manifest_path
        files.insert(0, {"run": "(manifest)", "path": man.name, "size": man.stat().st_size, "sha256": sha256_of(man)})
    else:
        for run in runs:
            hashes = source_hashes(run)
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
        "model": campaign.manifest.model.model_dump(exclude_defaults=True) if campaign is not None else {},
        "software": software_versions(),
    }


# --- data -----------------------------------------------------------------------
def features(runs: Iterable[Run]) -> dict[str, Any]:
    """Run id -> FeatureSet from :func:`correlate.reduce.drop_features`."""
    return {run.id: drop_features(run) for run in runs}


def features_rows(feature_sets: Mapping[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """A feature table (feature, unit, one column per run) in display units (SI under
    ``correlate.plots.use_units("si")``, the dashboard's units toggle)."""
    from ..plots import units_system
    from ..units import QUANTITY_SI, to_display

    def as_si(value, quantity):
        return value, QUANTITY_SI.get(quantity, "")

    convert = as_si if units_system() == "si" else to_display

    keys: list[str] = []
    units: dict[str, str] = {}
    values: dict[str, dict[str, Any]] = {}
    for run_id, fs in feature_sets.items():
        for f in fs.values():
            v, u = convert(f.value, f.quantity)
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
    page: bool = False  # printed from a new page (the test matrix, the sign-off)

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


def effect_library() -> dict[str, dict[str, Any]]:
    """Every library effect: name -> equation, source and parameters (unit, bounds, off value, default)."""
    out = {}
    for name, cls in EFFECTS.items():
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


# --- test matrix -------------------------------------------------------------------
#: SI unit of a configuration key by its last name (correlate/sim/config.py: "All values are SI
#: (m, kg, s, Pa, K, N) unless a key says otherwise").
CONFIG_UNITS = {
    "speed": "m/s",
    "velocity": "m/s",
    "pressure": "Pa",
    "open_pressure": "Pa",
    "temperature": "K",
    "mass": "kg",
    "radius": "m",
    "diameter": "m",
    "length": "m",
    "height": "m",
    "width": "m",
    "thickness": "m",
    "area": "m^2",
    "volume": "m^3",
    "cd": "1",
    "angle_deg": "deg",
    "duration": "s",
    "t_end": "s",
    "stiffness": "N/m",
    "damping": "N s/m",
}


def config_unit(name: str) -> str:
    """The SI unit of a ``config.*`` parameter from its last key (``config.impact.speed`` -> ``m/s``);
    ``""`` when the key is not a known one."""
    if not name.startswith("config."):
        return ""
    return CONFIG_UNITS.get(name.rsplit(".", 1)[-1], "")


def with_unit(name: str) -> str:
    """A configuration key as a column header with its unit: ``config.impact.speed [m/s]``."""
    unit = config_unit(name)
    return f"{name} [{unit}]" if unit else name


def test_matrix(campaign: Campaign | None, runs: Sequence[Run]) -> list[dict]:
    """One entry per run: id, role, configuration, description, the test conditions the manifest
    sets (``config.*`` overrides, SI) and the measured scalars (name, value, unit, uncertainty, source)."""
    out = []
    for run in runs:
        spec = campaign.run_spec(run.id) if campaign is not None and run.id in campaign.run_ids else None
        scalars = []
        if spec is not None:
            for name, sc in spec.scalars.items():
                scalars.append([name, sc.value, sc.unit or "", sc.uncertainty, sc.source or "-"])
        else:
            for name, sc in run.scalars.items():
                scalars.append(
                    [name, sc.value, sc.meta.get("original_unit", ""), sc.uncertainty, sc.meta.get("source", "-")]
                )
        out.append(
            {
                "id": run.id,
                "role": spec.role if spec is not None else "-",
                "configuration": (spec.configuration if spec is not None else run.configuration) or "-",
                "description": (spec.description if spec is not None else run.meta.get("description")) or "-",
                "conditions": dict(spec.overrides) if spec is not None else {},
                "scalars": scalars,
            }
        )
    return out
