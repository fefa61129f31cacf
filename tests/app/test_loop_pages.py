"""AppTest tests of the loop widgets (Diagnose: run, add the top effect; Model: calibrate, add effect,
undo) on a copy of the bundled hidden_heat_loss campaign; numbers checked against the API."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from correlate import api
from correlate.app import state

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def loop_app(tmp_path, monkeypatch):
    folder = tmp_path / "test_data" / "hidden_heat_loss"
    shutil.copytree(ROOT / "test_data" / "hidden_heat_loss", folder)
    monkeypatch.setenv("CORRELATE_TEST_DATA", str(folder.parent))
    monkeypatch.setenv("CORRELATE_CAMPAIGN", str(folder))
    monkeypatch.setenv("CORRELATE_WORKSPACE", str(tmp_path / "workspace"))
    from streamlit.testing.v1 import AppTest

    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=120)
    at.run()
    assert not at.exception, at.exception
    return at, folder


def ok(at):
    assert not at.exception, at.exception
    assert not [e.value for e in at.error], [e.value for e in at.error]


def current_error(at) -> float:
    lines = [m.value for m in at.markdown if m.value.startswith("current error: ")]
    assert len(lines) == 1, lines
    return float(lines[0].split(": ")[1])


def frame(at, column):
    """The one table of the page with this column (AppTest finds dataframes by position only)."""
    found = [d.value for d in at.dataframe if column in d.value.columns]
    assert len(found) == 1, [list(d.value.columns) for d in at.dataframe]
    return found[0]


def steps(folder):
    return api.show_ladder(folder)["ladder"]["steps"]


def test_diagnose_add_calibrate_undo(loop_app):
    at, folder = loop_app
    at.switch_page(state.PAGES["diagnose"]).run()
    ok(at)
    assert any("Run the diagnosis" in m.value for m in at.info)
    at.button(key="run_diagnosis").click().run()
    ok(at)
    result = at.session_state[state.DIAGNOSIS]["result"]
    d = result["diagnosis"]
    # the page shows the API's verdict, and the error of the calibrated current model
    assert any(m.value == f"Verdict: {d['verdict']}" for m in at.markdown)
    assert current_error(at) == pytest.approx(result["calibration"]["cost_after"], rel=1e-5)
    ranking = frame(at, "LM_eff")
    assert ranking["effect"].tolist() == [s["name"] for s in d["screen"]["scores"]]
    top = d["accepted"]
    assert top == "heat_loss"  # the campaign's hidden effect (TRUTH.md), found by the score test
    assert at.selectbox(key="diag_candidate").value == top
    assert len(at.get("plotly_chart")) >= 1  # what the top candidate would change
    before = current_error(at)

    at.button(key="add_top_effect").click().run()
    ok(at)
    assert any("calibrate it on the Model page" in s.value for s in at.success)
    lad = steps(folder)
    assert [s["label"] for s in lad] == ["baseline", "+ heat_loss"]  # the baseline is recorded first

    at.switch_page(state.PAGES["model"]).run()
    ok(at)
    assert current_error(at) == pytest.approx(lad[-1]["summary"]["sse"], rel=1e-5)
    effects = frame(at, "equation")
    assert effects.set_index("effect").loc["heat_loss", "on"]
    params = frame(at, "lower bound")
    assert params["parameter"].tolist() == ["heat_loss.h"] and params["unit"].tolist() == ["W/m^2/K"]

    at.button(key="calibrate").click().run()
    ok(at)
    lad = steps(folder)
    assert len(lad) == 3
    after = current_error(at)
    assert after == pytest.approx(lad[-1]["summary"]["sse"], rel=1e-5)
    assert after < before  # the error fell

    # undo to step 0: a new step restoring the baseline model; nothing deleted
    at.selectbox(key="undo_step").set_value(0).run()
    at.button(key="undo").click().run()
    ok(at)
    lad = steps(folder)
    assert len(lad) == 4 and lad[-1]["meta"]["restored_from"] == 0
    assert lad[-1]["summary"] == lad[0]["summary"] and lad[-1]["effects"] == []
    assert current_error(at) == pytest.approx(lad[0]["summary"]["sse"], rel=1e-5)
    assert not frame(at, "equation").set_index("effect").loc["heat_loss", "on"]
    # Diagnose says its diagnosis was made for an earlier model
    at.switch_page(state.PAGES["diagnose"]).run()
    assert any("earlier model" in w.value for w in at.warning)


def test_model_page_add_effect_preselects_top_candidate(loop_app):
    at, folder = loop_app
    at.switch_page(state.PAGES["model"]).run()
    ok(at)
    assert any("no ladder of models" in m.value for m in at.info)
    at.switch_page(state.PAGES["diagnose"]).run()
    at.button(key="run_diagnosis").click().run()
    at.switch_page(state.PAGES["model"]).run()
    assert at.selectbox(key="add_effect_choice").value == "heat_loss"
    at.button(key="add_effect").click().run()
    ok(at)
    assert [s["label"] for s in steps(folder)] == ["baseline", "+ heat_loss"]
    assert any(s.value.startswith("Added heat_loss") for s in at.success)
