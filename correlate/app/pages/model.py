"""Model page: the current model's effects and parameters, add an effect, calibrate, the ladder, undo."""

from __future__ import annotations

import streamlit as st

from correlate import plots
from correlate.app import compute, loop, state, ui
from correlate.report.content import NotAvailable, table_from_rows

st.title("Model")
camp, mkey, an = ui.open_analysis("Model")
ui.setup_hint(camp)

msg = st.session_state.pop(state.LAST_ACTION, None)
if msg:
    st.success(msg)
ui.verdict_banner(an, mkey)

with ui.user_errors("Model"):
    model = an.model
    st.caption(
        "The current model is the last step of the campaign's ladder of models "
        f"({compute.ladder_path(camp.store_path).name} next to its store): "
        + (f"{model.name}" if model is not None else "each configuration's own baseline")
        + ". Every page, `correlate compare` and the report use it."
    )

st.subheader("Effects")
with ui.user_errors("Effects"):
    effects = an.available_effects()
    st.dataframe(
        [
            {
                "effect": e["name"],
                "on": e["on"],
                "equation": e.get("equation") or "",
                "parameters": ", ".join(f"{p['name']} [{p['unit'] or '1'}]" for p in e["parameters"]),
            }
            for e in effects
        ],
        hide_index=True,
        key="effects_table",
    )
    st.caption(
        "An effect is switched on by adding it (a new ladder step, recalibrated with its parameters "
        "free) and off by undoing to a step without it."
    )
    off = [e["name"] for e in effects if not e["on"]]
    held = st.session_state.get(state.DIAGNOSIS)
    top = an.top_candidate(held["result"]) if held else None
    if off:
        choice = st.selectbox(
            "effect to add",
            off,
            index=off.index(top) if top in off else 0,
            key="add_effect_choice",
            help="Preselected: the top candidate of the last diagnosis.",
        )
        if st.button("Add effect", key="add_effect"):
            with ui.user_errors("Adding the effect"):
                if an.current_error() is None:
                    loop.run("Calibrating the baseline ...", "baseline calibrated", an.calibrate)
                out = loop.run(f"Adding {choice} and recalibrating ...", "effect added", an.add_effect, choice)
                st.session_state[state.LAST_ACTION] = f"Added {choice}: {an.step_summary(out)}."
                st.rerun()

st.subheader("Parameters")
with ui.user_errors("Model parameters"):
    ui.show_table(an.model_parameters_table(), key="model_parameters")
with ui.user_errors("Fitted parameters"):
    ui.show_table(an.parameters_table(), key="fitted_parameters")

st.subheader("Calibrate")
st.caption(
    "Recalibrates the current model on the fit runs (the manifest's [model] free parameters and the "
    "parameters of the effects added), starting where the last step ended; adds a ladder step."
)
if st.button("Calibrate", key="calibrate", type="primary"):
    with ui.user_errors("Calibration"):
        out = loop.run("Calibrating ...", "calibration done", an.calibrate)
        st.session_state[state.LAST_ACTION] = f"calibration done: {an.step_summary(out)}."
        st.rerun()

st.subheader("Ladder of models")
with ui.user_errors("Ladder"):
    try:
        steps = an.ladder_steps()
    except NotAvailable as exc:
        st.info(f"Ladder: not available yet. {exc.reason}.")
        steps = []
    if steps:
        if steps[-1].get("error") is not None:
            st.markdown(f"current error: {steps[-1]['error']:.6g}")  # read by the browser test
            ui.error_caption(an)
        ui.plot(plots.ladder_figure(steps, error_key="error", error_label="weighted SSE", log=True), key="ladder_chart")
        ui.show_table(
            table_from_rows(
                ["step", "model", "effects", "weighted SSE", "mean ISO rating", "validation SSE"],
                [
                    [s["index"], s["label"], "+".join(s["effects"]) or "-", s["error"], s["iso"], s["validation"]]
                    for s in steps
                ],
            ),
            key="ladder_table",
        )
        found = an.discovered_terms()
        if found:
            st.markdown("**Terms discovered from the data** (in the current model)")
            ui.show_table(
                table_from_rows(["effect", "balance", "term", "coefficient", "unit"], found), key="discovered_terms"
            )
        if len(steps) > 1:
            back = st.selectbox(
                "undo to step",
                list(range(len(steps) - 1)),
                index=len(steps) - 2,
                format_func=lambda i: f"{i}: {steps[i]['label']}",
                key="undo_step",
            )
            st.caption("Undo adds a new step that restores the chosen step's model and values; no step is deleted.")
            if st.button("Undo to this step", key="undo"):
                new = an.undo_to(back)
                st.session_state[state.LAST_ACTION] = f"Restored step {back} as ladder step {new}."
                st.rerun()
