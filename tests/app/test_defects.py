"""The defects of issue 13, one test each (AppTest for the pages)."""

from __future__ import annotations

import io
import shutil
import zipfile
from pathlib import Path

import pytest

from correlate.app import state

ROOT = Path(__file__).resolve().parents[2]
APP = ROOT / "app.py"


def _fixtures():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "report_fixtures_for_defects", ROOT / "tests/report/report_fixtures.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


FIXTURES = _fixtures()


def texts(at, kind):
    return [e.value for e in getattr(at, kind)]


def sidebar_caption(at) -> str:
    return " ".join(c.value for c in at.sidebar.caption)


def _upload(at, files, config=""):
    at.file_uploader(key="uploads").set_value([(n, d, "application/octet-stream") for n, d in files]).run()
    at.text_input(key="upload_config").set_value(config)
    at.button(key="open_upload").click().run()
    return at


def _zip(members):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members:
            zf.writestr(zipfile.ZipInfo(name), data)
    return buf.getvalue()


@pytest.fixture
def uploaded(app, bundled):
    """The app with the analytic drop01.csv uploaded and opened (one run, no manifest)."""
    _upload(app, [("drop01.csv", (bundled / "analytic" / "drop01.csv").read_bytes())], "analytic-half-sine")
    assert not texts(app, "error"), texts(app, "error")
    return app


# --- 2: a refused upload keeps the open campaign ---------------------------------------------
@pytest.mark.parametrize(
    "bad",
    [
        [("noise.csv", bytes(range(256)) * 8)],  # random bytes: not a CSV the reader understands
        [("evil.zip", _zip([("ok.csv", b"1"), ("../evil.csv", b"2")]))],  # a member climbing out
    ],
)
def test_refused_upload_keeps_the_open_campaign(uploaded, bad, tmp_path):
    before = uploaded.session_state[state.CAMPAIGN]
    _upload(uploaded, bad)
    errors = texts(uploaded, "error")
    assert len(errors) == 1, errors  # the refusal alone, no "manifest not found" after it
    assert uploaded.session_state[state.CAMPAIGN] == before and (Path(before) / "drop01.csv").is_file()
    assert not (tmp_path / "evil.csv").exists()
    for page in ("campaign", "compare"):  # the other pages still work on it
        uploaded.switch_page(state.PAGES[page]).run()
        assert not uploaded.exception and not texts(uploaded, "error"), (page, texts(uploaded, "error"))


# --- 3: no success beside a failure, no server path ---------------------------------------------
def test_failure_alone_and_without_server_paths(uploaded, tmp_path):
    _upload(uploaded, [("broken.csv", b"time [s],a [g]\n0,1\n0.001,oops\n0.002,3\n")])
    errors = texts(uploaded, "error")
    assert len(errors) == 1 and "broken.csv" in errors[0], errors
    assert not any("Opened" in m for m in texts(uploaded, "success"))
    workspace = str((tmp_path / "workspace").resolve())
    session = uploaded.session_state[state.SESSION]
    for msg in errors:
        assert workspace not in msg and str(tmp_path) not in msg and session not in msg


# --- 4: the open campaign is preselected, whatever the form of its path --------------------------
def test_relative_campaign_path_is_preselected(tmp_path, monkeypatch):
    from streamlit.testing.v1 import AppTest

    root = tmp_path / "test_data"
    FIXTURES.write_campaign(root / "a_first")
    FIXTURES.write_campaign(root / "b_second")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("CORRELATE_TEST_DATA", "test_data")
    monkeypatch.setenv("CORRELATE_CAMPAIGN", "test_data/b_second")  # as scripts/run.sh sets it
    monkeypatch.setenv("CORRELATE_WORKSPACE", str(tmp_path / "workspace"))
    at = AppTest.from_file(str(APP), default_timeout=60).run()
    assert not at.exception
    assert at.selectbox(key="bundled_choice").value == "b_second"
    at.button(key="open_bundled").click().run()  # pressing Open does not switch campaigns
    assert Path(at.session_state[state.CAMPAIGN]).resolve() == (root / "b_second").resolve()


# --- 5: the sidebar names the campaign just opened, by its name ---------------------------------
def test_sidebar_names_the_campaign_just_opened(bundled):
    from streamlit.testing.v1 import AppTest

    second = FIXTURES.write_campaign(bundled / "zz_other")
    manifest = second / "campaign.toml"
    manifest.write_text(manifest.read_text().replace('name = "analytic test"', 'name = "second campaign"'))
    at = AppTest.from_file(str(APP), default_timeout=60).run()
    assert "analytic test" in sidebar_caption(at)
    at.selectbox(key="bundled_choice").set_value("zz_other").run()
    at.button(key="open_bundled").click().run()
    assert "second campaign" in sidebar_caption(at), sidebar_caption(at)
    assert any("Opened zz_other" in m for m in texts(at, "success"))


def test_uploads_are_named_after_their_files(uploaded):
    assert "upload" not in sidebar_caption(uploaded).replace("uploaded", "")
    assert "drop01" in sidebar_caption(uploaded)


# --- 9: a CSV header with doubled quotes --------------------------------------------------------
def test_doubled_quotes_in_a_csv_header_are_unescaped(app):
    rows = "".join(f"{k * 1e-4:.4f},{k % 7},{100 + k % 3}\n" for k in range(200))  # 10 kHz
    csv = ('time [s],"""x"" [g]",P1 [kPa]\n' + rows).encode()
    _upload(app, [("quoted.csv", csv)])
    assert not app.exception and any("Opened" in m for m in texts(app, "success")), texts(app, "error")
    frames = [d.value for d in app.dataframe if "name" in getattr(d.value, "columns", ())]
    assert frames and '"x"' in list(frames[0]["name"])


# --- 10: the ladder's log axis has several labels -------------------------------------------------
def test_ladder_log_axis_labels_span_the_errors():
    from correlate import plots

    steps = [{"label": "baseline", "error": 2.032e5}, {"label": "+ heat_loss", "error": 1.29e4}]
    axis = plots.ladder_figure(steps, log=True).layout.yaxis
    ticks = list(axis.tickvals)
    assert axis.type == "log" and len(ticks) >= 3
    assert min(ticks) <= 1.29e4 * 1.5 and max(ticks) >= 2.032e5 / 1.5
    # less than a decade apart: still three labels
    assert len(plots.log_ticks([2.0e5, 1.6e5])) >= 3


# --- 11: Campaign and Compare say what to do next ----------------------------------------------------
def test_campaign_and_compare_give_a_next_step(app):
    # the fixture's runs name no simulator configuration: Compare sends the user to fix that
    for page, target in (("campaign", "Compare"), ("compare", "Campaign")):
        app.switch_page(state.PAGES[page]).run()
        assert not app.exception
        assert any(m.startswith("Next step") for m in texts(app, "info")), (page, texts(app, "info"))
        assert any(target in link.label for link in app.get("page_link")), page


# --- 6: one error definition ---------------------------------------------------------------------------
def test_add_effect_message_uses_the_ladder_error(tmp_path):
    """After "Add effect" the line gives the previous rung's error and the new one, the numbers of
    the ladder table (not the calibration's starting cost with the effect at its first guess), and
    the scope names the fit runs and channels of the manifest."""
    from correlate.report.analysis import StudyView
    from correlate.study import Study

    camp = tmp_path / "hidden_heat_loss"
    shutil.copytree(ROOT / "test_data" / "hidden_heat_loss", camp, ignore=shutil.ignore_patterns(".correlate"))
    an = StudyView(Study.open(camp))
    an.calibrate()
    line = an.step_summary(an.add_effect("heat_loss"))
    steps = an.ladder_steps()
    assert line == (
        f"ladder step 1: weighted SSE {steps[0]['error']:.4g} (step 0: baseline) -> {steps[1]['error']:.4g}"
    )
    scope = an.error_scope()
    assert scope["runs"] == ["drop01", "drop02", "drop04"] and scope["held_out"] == ["drop03"]
    assert scope["channels"] == ["accel_plate_z", "P1"]
    assert "drop01, drop02, drop04" in scope["text"] and "accel_plate_z, P1" in scope["text"]


# --- 7: data without a manifest is not a dead end ------------------------------------------------
def test_upload_without_manifest_points_to_the_builder(uploaded):
    for page in ("diagnose", "model"):
        uploaded.switch_page(state.PAGES[page]).run()
        assert not uploaded.exception
        assert any("nothing to calibrate or diagnose" in m for m in texts(uploaded, "warning")), page
        assert any("Build" in link.label for link in uploaded.get("page_link")), page
    # and the Build page offers the open upload's files
    uploaded.switch_page(state.PAGES["builder"]).run()
    assert "the files of the open upload" in uploaded.radio(key="build_source").options
