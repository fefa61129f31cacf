"""Session state of the dashboard: the open campaign, settings, time window.

Keys of ``st.session_state`` used across pages (one place, so pages agree):

- ``campaign_path``: folder of the open campaign (str) or absent;
- ``settings``: reduction settings in force (dict, JSON-able);
- ``window_ms``: the shared time window ``(start, end)`` [ms] of every plot;
- ``diagnosis``: the last diagnosis of this session and the model it was made for.

The current model is not session state: it is the campaign ladder's last step
(``<store>/ladder.json``), so every page, the CLI and the report agree on it.
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path
from typing import Any

import streamlit as st

from ..campaign import MANIFEST_NAME, Campaign
from ..errors import CorrelateError
from .uploads import session_workspace

CAMPAIGN = "campaign_path"
SETTINGS = "settings"
WINDOW = "window_ms"
SESSION = "workspace_id"
#: The campaign's name (manifest) for the sidebar caption; a message shown once after an Open.
CAMPAIGN_NAME = "campaign_name"
FLASH = "flash"
#: The units toggle of the sidebar: "lab" or "si" (correlate.plots.use_units).
UNITS = "units"


def repo_root() -> Path:
    """The repository root (where app.py and test_data/ are)."""
    return Path(__file__).resolve().parents[2]


def bundled_root() -> Path:
    """Folder of bundled campaigns: ``$CORRELATE_TEST_DATA`` or ``<repo>/test_data``."""
    env = os.environ.get("CORRELATE_TEST_DATA")
    return Path(env) if env else repo_root() / "test_data"


def bundled_campaigns() -> dict[str, Path]:
    """Name -> folder of every bundled campaign (a folder with a campaign.toml)."""
    root = bundled_root()
    if not root.is_dir():
        return {}
    return {p.name: p for p in sorted(root.iterdir()) if (p / MANIFEST_NAME).is_file()}


def default_campaign() -> str | None:
    """The campaign the dashboard opens first: ``$CORRELATE_CAMPAIGN``, else a
    bundled hidden-effect campaign, else the first bundled one."""
    env = os.environ.get("CORRELATE_CAMPAIGN")
    if env:
        return env
    camps = bundled_campaigns()
    for name in camps:
        if "hidden" in name:
            return str(camps[name])
    return str(next(iter(camps.values()))) if camps else None


#: The URL query parameter naming the session's workspace, so that a browser reload finds it again.
QUERY = "ws"
#: What a reload restores, from ``<workspace>/session.json``.
SAVED = (CAMPAIGN, CAMPAIGN_NAME, SETTINGS, WINDOW, UNITS, "diagnosis")
SESSION_FILE = "session.json"


def _valid_id(value) -> bool:
    return isinstance(value, str) and len(value) == 32 and all(c in "0123456789abcdef" for c in value)


def workspace() -> Path:
    """This session's workspace folder (uploads, generated reports, the saved session).

    Its id is also in the page's URL (``?ws=...``): a browser reload starts a new streamlit session
    on the same URL, which finds the workspace, and :func:`restore_session` what was open in it.
    """
    if SESSION not in st.session_state:
        given = st.query_params.get(QUERY)
        st.session_state[SESSION] = given if _valid_id(given) else uuid.uuid4().hex
    if st.query_params.get(QUERY) != st.session_state[SESSION]:
        st.query_params[QUERY] = st.session_state[SESSION]
    return session_workspace(st.session_state[SESSION])


def save_session() -> None:
    """Write what a reload restores (the open campaign, settings, time window, units, last diagnosis)
    to the workspace, atomically."""
    from ..io.atomic import atomic_write_bytes

    data = {k: st.session_state[k] for k in SAVED if k in st.session_state}
    if not data:
        return
    text = json.dumps(data, default=lambda o: o.item() if hasattr(o, "item") else str(o))
    path = workspace() / SESSION_FILE
    if not path.exists() or path.read_text() != text:
        atomic_write_bytes(path, text.encode("utf-8"))


def restore_session() -> bool:
    """After a reload (a workspace id in the URL, no state yet): restore the saved session.

    The campaign comes back only if it still opens; a diagnosis only with it.  Returns whether
    anything was restored.
    """
    given = st.query_params.get(QUERY)
    if not _valid_id(given) or CAMPAIGN in st.session_state:
        return False
    path = session_workspace(given) / SESSION_FILE
    try:
        data = json.loads(path.read_text())
        Campaign.load(data[CAMPAIGN])
    except (OSError, ValueError, KeyError, CorrelateError):
        return False
    st.session_state[SESSION] = given
    for k in SAVED:
        if k in data:
            st.session_state[k] = tuple(data[k]) if k == WINDOW and data[k] else data[k]
    return True


def open_campaign(path: str | Path) -> Campaign:
    """Validate and open a campaign; resets the settings to its manifest's."""
    camp = Campaign.load(path)
    st.session_state[CAMPAIGN] = str(camp.root)
    st.session_state[CAMPAIGN_NAME] = camp.name
    st.session_state[SETTINGS] = dict(camp.reduction_settings)
    st.session_state.pop("diagnosis", None)
    st.session_state.pop("last_action", None)
    return camp


def opened(message: str) -> None:
    """After an Open: keep ``message`` for the page and rerun, so that the sidebar (drawn before the
    page) names the campaign just opened."""
    st.session_state[FLASH] = message
    st.rerun()


def same_folder(a: str | Path | None, b: str | Path | None) -> bool:
    """Whether two folder names are the same folder (relative, absolute, through links)."""
    if not a or not b:
        return False
    return Path(a).resolve() == Path(b).resolve()


def bundled_index(camps: dict[str, Path]) -> int:
    """Index of the open campaign among the bundled ones (0 when it is not one of them)."""
    current = st.session_state.get(CAMPAIGN)
    return next((i for i, p in enumerate(camps.values()) if same_folder(p, current)), 0)


def current_campaign() -> Campaign | None:
    path = st.session_state.get(CAMPAIGN)
    if not path:
        return None
    return Campaign.load(path)


def settings() -> dict[str, Any]:
    if SETTINGS not in st.session_state:
        camp = current_campaign()
        st.session_state[SETTINGS] = dict(camp.reduction_settings) if camp else {}
    return dict(st.session_state[SETTINGS])


def settings_key() -> str:
    """The settings as canonical JSON: a hashable cache key."""
    return json.dumps(settings(), sort_keys=True, default=str)


def window_s() -> tuple[float, float] | None:
    """The shared time window in seconds, or None for the whole record."""
    w = st.session_state.get(WINDOW)
    if not w:
        return None
    return (float(w[0]) / 1e3, float(w[1]) / 1e3)


#: Page files, relative to app.py (st.Page / st.page_link / AppTest.switch_page take these).
PAGES = {
    "campaign": "correlate/app/pages/campaign.py",
    "builder": "correlate/app/pages/builder.py",
    "compare": "correlate/app/pages/compare.py",
    "diagnose": "correlate/app/pages/diagnose.py",
    "model": "correlate/app/pages/model.py",
    "report": "correlate/app/pages/report.py",
}


# --- the loop (Diagnose and Model pages) ------------------------------------------------------
#: The last diagnosis of this session: ``{"result": diagnose_campaign dict, "model_key": ...}``.
DIAGNOSIS = "diagnosis"
#: The message of the last loop action (shown once on the Model page).
LAST_ACTION = "last_action"
