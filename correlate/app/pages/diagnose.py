"""Diagnose page: which effect the current model lacks, with the evidence, ties and explanations;
add the top effect; plots of what each candidate would change."""

from __future__ import annotations

import streamlit as st

from correlate import plots
from correlate.app import loop, state, ui

st.title("Diagnose")
camp, mkey, an = ui.open_analysis("Diagnosis")
ui.setup_hint(camp)
window = ui.window_control(an.reduced)

st.caption(
    "Calibrates the current model (the ladder's last step) and ranks the library effects it lacks by a "
    "score test on the residuals (correlate.diagnose); the best candidates are refitted; look-alike "
    "effects are reported as a tie with the measurement that separates them. The ladder is not changed."
)
if st.button("Run the diagnosis", key="run_diagnosis", type="primary"):
    with ui.user_errors("Diagnosis"):
        result = loop.run("Diagnosing ...", "diagnosis done", an.diagnosis)
        st.session_state[state.DIAGNOSIS] = {"result": result, "model_key": mkey}

held = st.session_state.get(state.DIAGNOSIS)
if held is None:
    st.info("Press 'Run the diagnosis' to rank the missing effects of the current model.")
    st.stop()
result = held["result"]
if held["model_key"] != mkey:
    st.warning("This diagnosis was made for an earlier model (the ladder has changed since): run it again.")

ui.verdict_banner(an, mkey)
cal = result.get("calibration") or {}
# one error everywhere: the ladder's current step; before the first step, the calibrated baseline
# the diagnosis started from (the number "Add the top effect" records as step 0)
error = an.current_error() if an.current_error() is not None else cal.get("cost_after")
if error is not None:
    st.markdown(f"current error: {error:.6g}")  # weighted SSE, read by the browser test
    ui.error_caption(an)
    st.caption(
        f"The diagnosis recalibrated the current model ({result.get('model')}) first: weighted SSE "
        f"{cal.get('cost_after', float('nan')):.6g}; free: {', '.join(result.get('free') or []) or '-'}."
    )

with ui.user_errors("Diagnosis"):
    for kind, value, *title in an.diagnosis_blocks(result):
        name = title[0] if title and title[0] else None
        if name:
            st.markdown(f"**{name}**")
        if kind == "table":
            ui.show_table(value, key=f"diag_{name or kind}")
        elif kind == "text":
            st.write(value)
        elif kind == "note":
            st.info(value)
        elif kind == "list":
            for item in value:
                st.markdown(f"- {item}")

ranking = an.ranking(result)
top = an.top_candidate(result)
if top is not None:
    st.subheader("Add the top effect")
    if top in {e["name"] for e in an.available_effects() if e["on"]}:
        st.info(f"The current model already has {top}.")
    elif st.button(f"Add the top effect ({top}) to the model", key="add_top_effect"):
        with ui.user_errors("Adding the effect"):
            if an.current_error() is None:  # the ladder starts with the calibrated baseline
                loop.run("Calibrating the baseline ...", "baseline calibrated", an.calibrate)
            out = loop.run(f"Adding {top} and recalibrating ...", "effect added", an.add_effect, top)
            msg = f"Added {top} and recalibrated ({an.step_summary(out)}); see and calibrate it on the Model page."
            st.session_state[state.LAST_ACTION] = msg
            st.success(msg)

admissible = [r for r in ranking if r["admissible"]]
if admissible:
    st.subheader("What a candidate would change")
    st.caption(
        "Test, current model and the current model with the candidate at its Gauss-Newton step "
        "(the score test's linearised best value), on the runs and channels where it helps most."
    )
    labels = [r["effect"] for r in admissible]
    choice = st.selectbox("candidate", labels, index=labels.index(top) if top in labels else 0, key="diag_candidate")
    cand = next(r for r in admissible if r["effect"] == choice)
    with ui.user_errors("Candidate changes"):
        with st.spinner(f"Simulating the model with {choice} ..."):
            changes = an.candidate_changes(cand)
        step = ", ".join(f"{k} = {v:.4g}" for k, v in cand["step"].items())
        for rid, meas, now, with_ in changes:
            ui.plot(
                plots.candidate_figure(
                    meas,
                    now,
                    with_,
                    candidate_label=f"+ {choice} ({step})",
                    title=f"{rid}: {meas.name} with {choice}",
                    window=window,
                ),
                key=f"cand_{choice}_{rid}_{meas.name}",
            )
