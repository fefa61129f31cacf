"""Exports: time histories (CSV, MME), tables (CSV, Excel), figures (zip of PNG / SVG)."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pandas as pd
import pytest

from correlate.errors import InputError
from correlate.report import exports
from correlate.synthetic import AnalyticDrop


@pytest.fixture
def pairs():
    test = AnalyticDrop(noise_accel=0.3, seed=1).run("drop01").select(["accel_plate_z", "P1"])
    model = AnalyticDrop(restitution=0.45, p_peak=11.5e3).run("drop01").select(["accel_plate_z", "P1"])
    return {"drop01": (test, model)}


def test_time_histories_csv_holds_test_model_and_residual(pairs):
    frame = pd.read_csv(io.BytesIO(exports.time_histories_csv(pairs, channels=["P1"])))
    test, model = pairs["drop01"]
    assert set(frame["channel"]) == {"P1"} and list(frame["unit"].unique()) == ["Pa"]
    assert len(frame) == test["P1"].n
    np.testing.assert_allclose(frame["time [s]"], test["P1"].time, rtol=1e-9)
    np.testing.assert_allclose(frame["test"], test["P1"].values, rtol=1e-9)
    # the model at the test's sample times, by numpy's own interpolation, and the difference
    want = np.interp(test["P1"].time, model["P1"].time, model["P1"].values)
    np.testing.assert_allclose(frame["model"], want, rtol=1e-9)
    np.testing.assert_allclose(frame["residual"], want - test["P1"].values, rtol=1e-8, atol=1e-6)


def test_time_histories_mme_reads_back(pairs, tmp_path):
    from correlate.io import read

    data = exports.time_histories_mme(pairs)
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        zf.extractall(tmp_path)
        names = zf.namelist()
    assert any(n.endswith(".mme") for n in names)
    run = read(tmp_path / "drop01")
    test = pairs["drop01"][0]
    assert {"accel_plate_z", "P1"} <= set(run.names)
    assert {"P1_model", "P1_residual"} <= set(run.names)
    np.testing.assert_allclose(run["P1"].values, test["P1"].values, rtol=1e-6)


def test_tables_excel_and_csv():
    import openpyxl

    a = pd.DataFrame({"test": [1.5, 2.0], "analysis": [1.4, 2.2]}, index=pd.Index(["peak", "rebound"], name="response"))
    b = pd.DataFrame({"iso_rating": [0.91]}, index=pd.Index(["P1"], name="channel"))
    book = openpyxl.load_workbook(io.BytesIO(exports.tables_excel({"Run drop01: Tables 1-4": a, "scores": b})))
    assert book.sheetnames == ["Run drop01_ Tables 1-4", "scores"]
    rows = list(book["Run drop01_ Tables 1-4"].values)
    assert rows[0] == ("response", "test", "analysis") and rows[1] == ("peak", 1.5, 1.4)
    csv = pd.read_csv(io.BytesIO(exports.tables_csv({"a": a, "b": b})))
    assert list(csv["table"]) == ["a", "a", "b"] and csv.loc[2, "iso_rating"] == 0.91
    with pytest.raises(InputError):
        exports.tables_excel({})


def test_figures_zip_names_every_figure(monkeypatch):
    import plotly.graph_objects as go

    figs = [("drop01: P1", go.Figure()), ("ladder", go.Figure())]
    with pytest.raises(InputError, match="png or svg"):
        exports.figures_zip(figs, "gif")
    monkeypatch.setattr(exports, "static_export_available", lambda: False)
    with pytest.raises(InputError, match="kaleido or Chromium missing"):
        exports.figures_zip(figs, "svg")

    def render(figures, fmt, folder):  # kaleido's part: a file per figure
        paths = []
        for name, _ in figures:
            p = folder / f"{exports._safe(name)}.{fmt}"
            p.write_text("<svg/>")
            paths.append(p)
        return paths

    monkeypatch.setattr(exports, "static_export_available", lambda: True)
    monkeypatch.setattr(exports, "_render", render)
    with zipfile.ZipFile(io.BytesIO(exports.figures_zip(figs, "svg"))) as zf:
        assert sorted(zf.namelist()) == ["drop01_P1.svg", "ladder.svg"]
