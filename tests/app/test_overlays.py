"""Compare's "Runs and rungs" and "Export" tabs, and the units toggle, on a copy of hidden_heat_loss
with its baseline and + heat_loss rungs recorded."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from correlate.app import state
from correlate.study import Study

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def laddered(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ov") / "test_data" / "hidden_heat_loss"
    shutil.copytree(ROOT / "test_data" / "hidden_heat_loss", folder, ignore=shutil.ignore_patterns(".correlate"))
    study = Study.open(folder)
    study.calibrate(label="baseline")
    study.add_effect("heat_loss")
    return folder


@pytest.fixture
def compare(laddered, tmp_path, monkeypatch):
    from streamlit.testing.v1 import AppTest

    monkeypatch.setenv("CORRELATE_TEST_DATA", str(laddered.parent))
    monkeypatch.setenv("CORRELATE_CAMPAIGN", str(laddered))
    monkeypatch.setenv("CORRELATE_WORKSPACE", str(tmp_path / "workspace"))
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=120).run()
    at.switch_page(state.PAGES["compare"]).run()
    assert not at.exception and not [e.value for e in at.error], [e.value for e in at.error]
    return at


def _figure(at):
    """The overlay figure of the page (the one whose traces carry peak markers)."""
    import json

    specs = [json.loads(c.proto.spec) for c in at.get("plotly_chart")]
    return next(s for s in specs if any((t.get("name") or "").startswith("peak") for t in s["data"]))


def test_baseline_and_rung_against_the_test_on_one_plot(compare, laddered):
    at = compare
    at.radio(key="ov_mode").set_value("ladder steps of one run").run()
    at.selectbox(key="ov_step_run").set_value("drop01").run()
    at.multiselect(key="ov_channels").set_value(["P1"]).run()
    assert not at.exception and not [e.value for e in at.error], [e.value for e in at.error]
    fig = _figure(at)
    names = [t["name"] for t in fig["data"] if not t["name"].startswith("peak")]
    assert names == ["drop01 test", "step 0: baseline", "step 1: + heat_loss"]
    # the rung's curve is the model of that step: the last step is the current model, so its peak
    # marker equals the current model's P1 peak [kPa]
    study = Study.open(laddered)
    sim = study.simulated["drop01"]["P1"]
    marker = next(t for t in fig["data"] if t["name"] == "peak step 1: + heat_loss")
    v = sim.values
    assert marker["y"][0] == pytest.approx(v[np.argmax(np.abs(v - v[0]))] / 1e3, rel=1e-6)
    assert fig["layout"]["hovermode"] == "x unified"


def test_several_runs_and_the_units_toggle(compare):
    at = compare
    at.multiselect(key="ov_runs").set_value(["drop01", "drop02"]).run()
    fig = _figure(at)
    assert {"drop01 test", "drop02 test", "drop01 model", "drop02 model"} <= {t["name"] for t in fig["data"]}
    assert "[ms]" in str(fig["layout"]) and "[kPa]" in str(fig["layout"])
    at.sidebar.radio(key=state.UNITS).set_value("si").run()
    fig = _figure(at)
    assert "time [s]" in str(fig["layout"]) and "[Pa]" in str(fig["layout"]) and "[kPa]" not in str(fig["layout"])


def test_the_units_toggle_converts_the_tables(compare):
    """Tables 1-4 follow the toggle: the P1 peak of drop01 in kPa (lab), then the same value in Pa (SI)."""

    def p1_peak(at):
        frame = next(df.value for df in at.dataframe if "response" in df.value.columns)
        row = frame[frame["response"].astype(str) == "pressure P1 peak"]
        return str(row["unit"].iloc[0]), float(row["test"].iloc[0])

    at = compare
    lab_unit, lab = p1_peak(at)
    at.sidebar.radio(key=state.UNITS).set_value("si").run()
    si_unit, si = p1_peak(at)
    assert (lab_unit, si_unit) == ("kPa", "Pa")
    assert si == pytest.approx(1e3 * lab, rel=1e-9)


def test_export_tab_offers_every_download(compare):
    labels = {b.proto.label for b in compare.get("download_button")}
    assert {"Time histories (CSV)", "Tables (CSV)", "Tables (Excel)"} <= labels


def test_step_model_runs_refuses_a_step_the_ladder_lacks(laddered):
    from correlate.errors import InputError

    study = Study.open(laddered)
    with pytest.raises(InputError, match="no ladder step 5"):
        study.step_model_runs(5)
    runs, errors = study.step_model_runs(0, ["drop01"])
    assert list(runs) == ["drop01"] and not errors
