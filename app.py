"""The correlate dashboard: ``streamlit run app.py``.

Opens a bundled campaign (the hidden-effect campaign when there is one, or
``$CORRELATE_CAMPAIGN``) and offers the whole loop on six pages: Campaign
(data and reduction), Build (a campaign from raw lab files), Compare (test against model), Diagnose (which effect is
missing), Model (effects, parameters, calibration, ladder) and Report (the
HTML correlation report).  See docs/dashboard.md.
"""

from pathlib import Path

import streamlit as st

from correlate import plots
from correlate.app import state, ui

st.set_page_config(page_title="correlate", layout="wide")

ROOT = Path(__file__).resolve().parent

# A reload (the workspace id in the URL) restores the session; else the default campaign opens.
if not st.session_state.get("_restore_tried"):
    st.session_state["_restore_tried"] = True
    state.restore_session()
if state.CAMPAIGN not in st.session_state and not st.session_state.get("_default_tried"):
    st.session_state["_default_tried"] = True
    default = state.default_campaign()
    if default:
        with ui.user_errors():
            state.open_campaign(default)

pages = [
    st.Page(str(ROOT / state.PAGES["campaign"]), title="Campaign", default=True),
    st.Page(str(ROOT / state.PAGES["builder"]), title="Build"),
    st.Page(str(ROOT / state.PAGES["compare"]), title="Compare"),
    st.Page(str(ROOT / state.PAGES["diagnose"]), title="Diagnose"),
    st.Page(str(ROOT / state.PAGES["model"]), title="Model"),
    st.Page(str(ROOT / state.PAGES["report"]), title="Report"),
]

with st.sidebar:
    st.markdown("**correlate** test-analysis correlation")
    camp_path = st.session_state.get(state.CAMPAIGN)
    name = st.session_state.get(state.CAMPAIGN_NAME) or (Path(camp_path).name if camp_path else None)
    st.caption(f"Campaign: {name}" if camp_path else "No campaign open")

    units = st.radio(
        "units",
        list(plots.UNIT_SYSTEMS),
        format_func={"lab": "lab (ms, g, kPa)", "si": "SI (s, m/s², Pa)"}.get,
        horizontal=True,
        key=state.UNITS,
        help="Every plot and the feature table of every page.",
    )

# the units toggle holds for the whole page run: every figure built on it
try:
    with plots.use_units(units):
        st.navigation(pages).run()
finally:  # also when a page stops early (st.stop, st.rerun): a reload finds what is open now
    state.save_session()
