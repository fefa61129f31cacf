"""Report page: build the HTML correlation report and download it."""

from __future__ import annotations

import streamlit as st

from correlate.app import compute, loop, state, ui
from correlate.report import build_report

st.title("Report")
camp = ui.require_campaign()
st.caption(
    "One self-contained HTML file (plotly.js embedded, opens offline) with every section of the "
    "correlation: the same data as these pages and as `correlate report`."
)
title = st.text_input("title", value=f"Correlation report: {camp.name}", key="report_title")
if st.button("Build the report", key="build_report", type="primary"):
    with ui.user_errors(), st.status("Building the report ...", expanded=False) as status:
        out = state.workspace() / "report.html"
        path, fp = compute.key_of(camp)
        # the session's diagnosis of this model, so that the report's verdict is the pages' verdict;
        # without one the model is diagnosed here and the diagnosis kept for the pages too
        mkey = compute.model_key(camp)
        diagnosis = ui.session_diagnosis(mkey)
        if diagnosis is None and camp.manifest.model.free:
            an = compute.analysis(path, fp, state.settings_key(), mkey)
            with ui.user_errors("Diagnosis"):
                diagnosis = loop.run("Diagnosing the current model ...", "diagnosis done", an.diagnosis)
                st.session_state[state.DIAGNOSIS] = {"result": diagnosis, "model_key": mkey}
        result = build_report(
            compute.study(path, fp, state.settings_key()).fork(), out, title=title, diagnosis=diagnosis
        )
        st.session_state["report"] = {"path": str(out), "sections": result.to_dict()["sections"], "bytes": result.size}
        status.update(label="Report built", state="complete")

rep = st.session_state.get("report")
if rep:
    from pathlib import Path

    data = Path(rep["path"]).read_bytes()
    st.download_button(
        "Download the report",
        data=data,
        file_name=f"{camp.root.name}_report.html",
        mime="text/html",
        key="download_report",
    )
    st.write(f"{rep['bytes'] / 1e6:.1f} MB, {len(rep['sections'])} sections")
    st.dataframe(
        [
            {"section": s["title"], "available": "yes" if s["available"] else "no", "note": s["reason"] or ""}
            for s in rep["sections"]
        ],
        hide_index=True,
        key="report_sections",
    )
