"""Compare page: test against model for every channel, the Tables 1-4 table, scores, the failure map."""

from __future__ import annotations

import streamlit as st

from correlate import plots
from correlate.app import overlays, state, ui
from correlate.report.content import table_from_frame

st.title("Compare")
camp, mkey, an = ui.open_analysis("Comparison")
window = ui.window_control(an.reduced)
verdict = ui.verdict_banner(an, mkey)
if verdict is None:
    ui.next_step(
        "give every run a configuration the simulator knows (a preset or a TOML file) on the Campaign page.",
        "campaign",
        "Go to the Campaign page",
    )
elif verdict["diagnosis_kind"] is None:
    ui.next_step("run the diagnosis to find which effect the model lacks.", "diagnose", "Go to the Diagnose page")
elif verdict is not None and not verdict["correlates"]:
    ui.next_step("add what the diagnosis finds and recalibrate.", "model", "Go to the Model page")

comparisons = {}
with ui.user_errors("Comparison tables"):
    comparisons = an.comparisons()

tab_tables, tab_overlays, tab_many, tab_scores, tab_map, tab_export = st.tabs(
    ["Tables 1-4", "Overlays", "Runs and rungs", "Scores", "Failure map", "Export"]
)
with tab_tables:
    st.caption(
        "Peak and steady-state values of test and model with their deltas; cells coloured against "
        "the campaign's tolerances (green within, red outside)."
    )
    for run_id, cmp_ in comparisons.items():
        with ui.user_errors("Comparison table"):
            frame, css = an.comparison_frame(cmp_, plots.units_system())
            st.markdown(f"**Run {run_id}**")
            ui.show_table(table_from_frame(frame, css=css), key=f"cmp_{run_id}")

with tab_overlays, ui.user_errors("Overlays"):
    pairs = an.pairs()
    rid = st.selectbox("run", list(pairs), key="overlay_run")
    measured, simulated = pairs[rid]
    for ch in measured:
        sim = simulated.get(ch.name) if simulated is not None else None
        ui.plot(
            plots.overlay_figure(ch, sim, title=f"{rid}: {ch.name}", window=window, tolerance=an.tolerance_of(ch)),
            key=f"ov_{rid}_{ch.name}",
        )

with tab_many, ui.user_errors("Overlays of runs and rungs"):
    overlays.runs_and_rungs(an, window)

with tab_scores, ui.user_errors("Time-history scores"):
    frame, css = an.scores_frame()
    ui.show_table(table_from_frame(frame, css=css), key="scores_table")

with tab_map, ui.user_errors("Failure map"):
    matrix, metric = an.failure_matrix()
    ui.plot(plots.failure_map_figure(matrix, metric=metric), key="failure_map")

with tab_export, ui.user_errors("Export"):
    overlays.export_panel(an, comparisons, key=f"{camp.root}|{state.settings_key()}|{mkey}")
