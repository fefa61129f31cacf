"""A browser reload keeps the open campaign (an uploaded one included), its settings and the last
diagnosis: the session is saved in its workspace, whose id is in the page's URL."""

from __future__ import annotations

import json
from pathlib import Path

from correlate.app import state

ROOT = Path(__file__).resolve().parents[2]


def _reload(at):
    """A new session on the same URL (what a browser reload is to streamlit)."""
    from streamlit.testing.v1 import AppTest

    again = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    for k, v in at.query_params.items():
        again.query_params[k] = v[0] if isinstance(v, list) else v
    return again.run()


def test_reload_restores_an_uploaded_campaign_and_its_diagnosis(app, bundled):
    app.file_uploader(key="uploads").set_value(
        [("drop02.csv", (bundled / "analytic" / "drop02.csv").read_bytes(), "text/csv")]
    ).run()
    app.text_input(key="upload_config").set_value("analytic-half-sine")
    app.button(key="open_upload").click().run()
    opened = app.session_state[state.CAMPAIGN]
    assert "upload-" in opened
    app.sidebar.radio(key=state.UNITS).set_value("si").run()
    # a diagnosis kept in the session (made for the current model key)
    app.session_state[state.DIAGNOSIS] = {"result": {"diagnosis": {"verdict_kind": "none"}}, "model_key": "k"}
    app.run()
    saved = json.loads((Path(opened).parent / state.SESSION_FILE).read_text())
    assert saved[state.CAMPAIGN] == opened
    again = _reload(app)
    assert not again.exception
    assert again.session_state[state.CAMPAIGN] == opened
    assert again.session_state[state.UNITS] == "si"
    assert again.session_state[state.DIAGNOSIS]["result"]["diagnosis"]["verdict_kind"] == "none"
    assert "drop02" in " ".join(c.value for c in again.sidebar.caption)


def test_reload_of_a_forgotten_workspace_opens_the_default(app, bundled, tmp_path):
    from streamlit.testing.v1 import AppTest

    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.query_params[state.QUERY] = "0" * 32  # no such workspace
    at.run()
    assert not at.exception
    assert Path(at.session_state[state.CAMPAIGN]).name == "analytic"
