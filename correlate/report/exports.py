"""Exports of a correlation: time histories (CSV, ISO/TS 13499 MME), tables (CSV, Excel), figures (PNG, SVG).

Every export is built in memory and returned as bytes (the dashboard offers them
for download; a script writes them where it likes), from what a
:class:`~correlate.report.analysis.StudyView` shows, in SI units unless a column
says otherwise:

- :func:`time_histories_frame` / :func:`time_histories_csv`: test, model and
  residual (model - test, the model interpolated at the test's sample times) of
  the chosen runs and channels, one row per test sample;
- :func:`time_histories_mme`: the same as one ISO/TS 13499 test per run (a zip of
  MME folders, :func:`correlate.io.mme.write_mme`), channels ``<name>`` (test),
  ``<name>_model`` and ``<name>_residual``;
- :func:`tables_csv` / :func:`tables_excel`: tables (the comparison tables of
  Tables 1-4, the scores) as one CSV with a ``table`` column, or one Excel sheet each
  (openpyxl);
- :func:`figures_zip`: every figure as PNG or SVG, rendered by kaleido when it and a
  Chromium are installed (:func:`static_export_available`); otherwise the dashboard
  offers plotly's own client-side download of each figure.
"""

from __future__ import annotations

import io
import re
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..data import Channel, Run
from ..errors import InputError


def _residual(test: Channel, model: Channel | None) -> tuple[np.ndarray, np.ndarray]:
    """Model at the test's sample times (NaN outside the model's record) and model - test."""
    t = test.time
    if model is None or model.n == 0:
        nan = np.full(t.size, np.nan)
        return nan, nan
    m = np.interp(t, model.time, model.values, left=np.nan, right=np.nan)
    return m, m - test.values


def time_histories_frame(
    pairs: Mapping[str, tuple[Run, Run | None]],
    run_ids: Sequence[str] | None = None,
    channels: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Test, model and residual of the chosen runs and channels, one row per test sample (SI).

    Columns: ``run``, ``channel``, ``unit``, ``time [s]``, ``test``, ``model``, ``residual``
    (model - test); the model column is empty where the model has no value.
    """
    frames = []
    for rid in run_ids if run_ids is not None else list(pairs):
        if rid not in pairs:
            raise InputError(f"no run {rid!r}", field="run", expected="one of " + ", ".join(pairs))
        test, model = pairs[rid]
        for ch in test:
            if channels is not None and ch.name not in channels:
                continue
            sim = model.get(ch.name) if model is not None and ch.name in model else None
            m, r = _residual(ch, sim)
            frames.append(
                pd.DataFrame(
                    {
                        "run": rid,
                        "channel": ch.name,
                        "unit": ch.unit,
                        "time [s]": ch.time,
                        "test": ch.values,
                        "model": m,
                        "residual": r,
                    }
                )
            )
    if not frames:
        raise InputError("nothing to export", field="channels", expected="at least one run and channel")
    return pd.concat(frames, ignore_index=True)


def time_histories_csv(pairs, run_ids=None, channels=None) -> bytes:
    """:func:`time_histories_frame` as CSV (full precision, ``.`` decimal point)."""
    return time_histories_frame(pairs, run_ids, channels).to_csv(index=False, float_format="%.10g").encode("utf-8")


def time_histories_mme(pairs, run_ids=None, channels=None) -> bytes:
    """One ISO/TS 13499 MME test per run, zipped: the test channels, ``<name>_model`` and ``<name>_residual``."""
    from ..io.mme import write_mme

    frame = time_histories_frame(pairs, run_ids, channels)
    buf = io.BytesIO()
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for rid, part in frame.groupby("run", sort=False):
            test = pairs[rid][0]
            chans = []
            for name, rows in part.groupby("channel", sort=False):
                src = test[name]
                for suffix, col in (("", "test"), ("_model", "model"), ("_residual", "residual")):
                    values = rows[col].to_numpy(dtype=float)
                    if not np.isfinite(values).any():
                        continue
                    chans.append(src.replace(name=name + suffix, values=np.nan_to_num(values, nan=0.0)))
            folder = Path(tmp) / _safe(rid)
            write_mme(folder, Run(rid, chans, meta={"description": "test, model and residual (model - test)"}))
            for p in sorted(folder.rglob("*")):
                if p.is_file():
                    zf.write(p, p.relative_to(tmp).as_posix())
    return buf.getvalue()


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._") or "run"


def tables_csv(tables: Mapping[str, pd.DataFrame]) -> bytes:
    """Several tables as one CSV, a first column ``table`` naming each row's table."""
    frames = [df.reset_index().assign(table=name) for name, df in tables.items()]
    if not frames:
        raise InputError("no table to export", expected="a comparison or score table")
    out = pd.concat(frames, ignore_index=True)
    out = out[["table"] + [c for c in out.columns if c != "table"]]
    return out.to_csv(index=False).encode("utf-8")


def tables_excel(tables: Mapping[str, pd.DataFrame]) -> bytes:
    """Several tables as an Excel workbook (.xlsx, openpyxl), one sheet each (names cut to Excel's 31
    characters, made unique)."""
    if not tables:
        raise InputError("no table to export", expected="a comparison or score table")
    buf = io.BytesIO()
    used: set[str] = set()
    with pd.ExcelWriter(buf, engine="openpyxl") as xl:
        for name, df in tables.items():
            sheet = re.sub(r"[\[\]:*?/\\]", "_", str(name))[:31] or "table"
            k = 2
            while sheet in used:
                sheet = f"{sheet[:28]}_{k}"
                k += 1
            used.add(sheet)
            df.reset_index().to_excel(xl, sheet_name=sheet, index=False)
    return buf.getvalue()


def static_export_available() -> bool:
    """Whether figures can be rendered to PNG / SVG here (kaleido and a Chromium it can start)."""
    import shutil

    try:
        import kaleido  # noqa: F401
    except ImportError:
        return False
    return any(shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome", "chrome"))


def _render(figures: Sequence[tuple[str, object]], fmt: str, folder: Path) -> list[Path]:
    """Render figures with kaleido, one browser for all of them."""
    import kaleido

    jobs = [
        {"fig": fig, "path": str(folder / f"{_safe(name)}.{fmt}"), "opts": {"format": fmt}} for name, fig in figures
    ]
    kaleido.write_fig_from_object_sync(jobs)
    return [Path(j["path"]) for j in jobs]


def figures_zip(figures: Sequence[tuple[str, object]], fmt: str = "png") -> bytes:
    """Every figure as ``<name>.png`` or ``<name>.svg`` in one zip (kaleido; :func:`static_export_available`)."""
    if fmt not in ("png", "svg"):
        raise InputError(f"figure format {fmt!r}", field="format", expected="png or svg")
    if not figures:
        raise InputError("no figure to export", expected="at least one figure")
    if not static_export_available():
        raise InputError(
            "figures cannot be rendered here (kaleido or Chromium missing)",
            field="format",
            expected="the download button of each figure (plotly's own), or kaleido and chromium installed",
        )
    buf = io.BytesIO()
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in _render(figures, fmt, Path(tmp)):
            zf.write(p, p.name)
    return buf.getvalue()
