"""AppTest tests of every dashboard page: widgets set, outputs asserted, no exception."""

from __future__ import annotations

import importlib
from pathlib import Path

from correlate.app import state
from correlate.report import content
from correlate.study import Study


def _has(module, name):
    try:
        return hasattr(importlib.import_module(module), name)
    except ImportError:
        return False


def texts(at, kind):
    return [e.value for e in getattr(at, kind)]


def no_problem(at):
    assert not at.exception, at.exception
    assert not texts(at, "error"), texts(at, "error")


# --- Campaign ----------------------------------------------------------------------------
def test_campaign_opens_bundled_by_default(app, bundled):
    no_problem(app)
    assert app.session_state[state.CAMPAIGN] == str(bundled / "analytic")
    assert "analytic test" in texts(app, "subheader")
    assert app.selectbox(key="bundled_choice").value == "analytic"
    assert app.selectbox(key="browse_run").options == ["drop01", "drop02"]


def test_campaign_features_table_equals_the_api(app, bundled):
    study = Study.open(bundled / "analytic")
    headers, rows = content.features_rows(content.features(study.measured.values()))
    df = app.dataframe[-1].value
    assert list(df.columns) == headers
    assert df.iloc[:, 0].tolist() == [r[0] for r in rows]
    assert df.iloc[:, 2].tolist() == [content.fmt(r[2]) for r in rows]


def test_campaign_channels_plot_one_figure_per_quantity(app):
    app.multiselect(key="browse_channels").set_value(["accel_plate_z", "P1", "F1"]).run()
    no_problem(app)
    assert len(app.get("plotly_chart")) == 3  # acceleration, pressure, force
    app.multiselect(key="browse_channels").set_value(["P1"]).run()
    assert len(app.get("plotly_chart")) == 1
    # the channel summary lists every channel of the run as read
    names = app.dataframe[0].value["name"].tolist()
    assert names == ["accel_plate_z", "P1", "F1", "disp_plate_z"]


def test_campaign_reduction_settings_apply(app):
    before = app.dataframe[-1].value.copy()
    app.selectbox(key="cfc_acceleration").set_value(60)
    app.button(key="FormSubmitter:reduction_form-Apply settings").click().run()
    no_problem(app)
    assert app.session_state[state.SETTINGS]["cfc"]["acceleration"] == 60
    after = app.dataframe[-1].value
    # a lower filter class lowers the filtered peak acceleration of a 40 ms half sine... only slightly,
    # but the table is recomputed from the new settings: some value differs
    assert not before.equals(after)


def test_campaign_bad_reduction_setting_is_an_error_not_a_traceback(app):
    app.number_input(key="zero_w0").set_value(5.0)  # window start after its end (0 ms)
    app.button(key="FormSubmitter:reduction_form-Apply settings").click().run()
    assert not app.exception
    errors = texts(app, "error")
    assert len(errors) == 1 and "zero_window" in errors[0] and errors[0].startswith("error: ")


def test_campaign_time_window_is_shared(app):
    lo, hi = app.slider(key="_window_ms_widget").value
    app.slider(key="_window_ms_widget").set_value((0.0, 40.0)).run()
    no_problem(app)
    assert app.session_state[state.WINDOW] == (0.0, 40.0)
    assert lo < 0.0 < 40.0 < hi
    app.switch_page(state.PAGES["report"]).run()
    app.switch_page(state.PAGES["campaign"]).run()
    assert app.slider(key="_window_ms_widget").value == (0.0, 40.0)


def test_campaign_upload(app, bundled, tmp_path):
    src = bundled / "analytic"
    up = app.file_uploader(key="uploads")
    up.set_value([("../../evil/drop01.csv", (src / "drop01.csv").read_bytes(), "text/csv")]).run()
    app.text_input(key="upload_config").set_value("analytic-half-sine")
    app.button(key="open_upload").click().run()
    no_problem(app)
    ws = Path(app.session_state[state.CAMPAIGN])
    workspace_root = tmp_path / "workspace"
    assert ws.resolve().is_relative_to(workspace_root.resolve())
    assert (ws / "drop01.csv").is_file() and not (tmp_path / "evil").exists()
    assert app.selectbox(key="browse_run").options == ["drop01"]


def test_campaign_upload_refused_type(app, tmp_path):
    app.file_uploader(key="uploads").set_value([("notes.exe", b"MZ", "application/octet-stream")]).run()
    app.button(key="open_upload").click().run()
    assert not app.exception
    errors = texts(app, "error")
    assert len(errors) == 1 and "notes.exe" in errors[0] and ".exe" in errors[0]
    assert not (tmp_path / "workspace").exists() or not any((tmp_path / "workspace").rglob("notes*"))


def test_campaign_broken_upload_is_a_clear_error(app):
    bad = b"[campaign]\nname = 'x'\n[[run]]\nid = 'a'\nfiles = ['missing.csv']\n"
    app.file_uploader(key="uploads").set_value([("campaign.toml", bad, "text/plain")]).run()
    app.button(key="open_upload").click().run()
    assert not app.exception
    errors = texts(app, "error")
    assert len(errors) == 1 and "missing.csv" in errors[0] and "run.0.files.0" in errors[0]


# --- Compare, Diagnose, Model ----------------------------------------------------------------
def test_compare_page(app):
    app.switch_page(state.PAGES["compare"]).run()
    assert not app.exception
    assert "Compare" in texts(app, "title")
    if _has("correlate.sim", "simulate") and _has("correlate.metrics", "compare"):
        no_problem(app)
        assert app.get("plotly_chart")
    else:
        assert any("not available yet" in m for m in texts(app, "info"))


def test_diagnose_page(app):
    app.switch_page(state.PAGES["diagnose"]).run()
    assert not app.exception
    assert "Diagnose" in texts(app, "title")
    app.button(key="run_diagnosis").click().run()
    assert not app.exception
    # the analytic fixture campaign has no [model] table (nothing to calibrate): a one-line user
    # error from the loop, never a traceback, and no diagnosis kept
    errors = texts(app, "error")
    assert len(errors) == 1 and errors[0].startswith("error: "), errors
    assert "diagnosis" not in app.session_state


def test_model_page(app):
    app.switch_page(state.PAGES["model"]).run()
    assert not app.exception
    assert "Model" in texts(app, "title")
    assert texts(app, "subheader") == ["Effects", "Parameters", "Calibrate", "Ladder of models"]
    # no base model and no ladder yet: said plainly
    assert any("no ladder of models" in m for m in texts(app, "info"))
    assert any("names no base model" in m for m in texts(app, "info"))


# --- Report ------------------------------------------------------------------------------------
def test_report_page_builds_and_offers_download(app, tmp_path):
    app.switch_page(state.PAGES["report"]).run()
    no_problem(app)
    app.text_input(key="report_title").set_value("My <b>report</b>")
    app.button(key="build_report").click().run()
    no_problem(app)
    rep = app.session_state["report"]
    path = Path(rep["path"])
    assert path.is_file() and path.resolve().is_relative_to((tmp_path / "workspace").resolve())
    text = path.read_text()
    assert "<title>My &lt;b&gt;report&lt;/b&gt;</title>" in text
    assert len(app.get("download_button")) == 1
    listed = app.dataframe[-1].value["section"].tolist()
    from correlate.report.sections import SECTIONS

    assert listed == [fn.title for fn in SECTIONS]


def test_no_campaign_pages_say_so(tmp_path, monkeypatch):
    from streamlit.testing.v1 import AppTest

    monkeypatch.setenv("CORRELATE_TEST_DATA", str(tmp_path / "empty"))
    monkeypatch.delenv("CORRELATE_CAMPAIGN", raising=False)
    at = AppTest.from_file(str(Path(__file__).resolve().parents[2] / "app.py"), default_timeout=60).run()
    for name, page in state.PAGES.items():
        at.switch_page(page).run()
        assert not at.exception, page
        # the Build page makes a campaign: it needs none open, it asks for the files
        want = "Choose the lab files first" if name == "builder" else "No campaign is open"
        assert any(want in m for m in texts(at, "info")), page
