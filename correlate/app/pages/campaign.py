"""Campaign page: open a bundled campaign or upload one, browse channels, set the reduction."""

from __future__ import annotations

import streamlit as st

from correlate import plots
from correlate.app import compute, state, ui, uploads
from correlate.report import content

st.title("Campaign")

# --- open ------------------------------------------------------------------------
flash = st.session_state.pop(state.FLASH, None)
if flash:  # the message of an Open, shown once after the rerun that refreshed the sidebar
    st.success(flash)

src_bundled, src_upload = st.tabs(["Bundled campaign", "Upload files"])
with src_bundled:
    camps = state.bundled_campaigns()
    if not camps:
        st.info("No bundled campaign found (set CORRELATE_TEST_DATA to a folder of campaigns).")
    else:
        names = list(camps)
        idx = state.bundled_index(camps)
        choice = st.selectbox("bundled campaign", names, index=idx, key="bundled_choice")
        if st.button("Open", key="open_bundled"):
            with ui.user_errors():
                state.open_campaign(camps[choice])
                state.opened(f"Opened {choice}.")

with src_upload:
    st.markdown(
        "Upload the lab files and either a `campaign.toml` manifest, or choose a test configuration "
        "and one run is made of each data file. Accepted: "
        + ", ".join("." + t for t in uploads.ALLOWED_TYPES)
        + f"; at most {uploads.MAX_FILE_BYTES // 2**20} MB a file. The campaign that is open stays "
        "open until the uploaded one has been read completely."
    )
    # The types are checked by uploads.check_upload (a clear message naming the file), not by
    # streamlit's own filter, which raises an exception into the page for a refused type.
    files = st.file_uploader("lab files", accept_multiple_files=True, key="uploads")
    config = st.text_input(
        "test configuration (preset name or uploaded configuration file)",
        key="upload_config",
        help="Used when no campaign.toml is uploaded.",
    )
    if st.button("Open uploaded files", key="open_upload", disabled=not files):
        with ui.user_errors():
            ws = state.workspace()
            staged = uploads.stage_campaign([(f.name, f.getvalue()) for f in files], ws, config or None)
            state.open_campaign(staged.root)
            uploads.forget_uploads(ws, keep=staged.root)
            state.opened(f"Opened {len(files)} uploaded file(s) as {staged.name}.")

camp = ui.require_campaign()
st.subheader(camp.name)
ui.next_step(
    "compare the current model with the test (Tables 1-4, overlays, failure map).", "compare", "Go to the Compare page"
)
if camp.manifest.campaign.description:
    st.caption(camp.manifest.campaign.description)

# --- reduction choices -------------------------------------------------------------
CLASSES = [None, 60, 180, 600, 1000]
with ui.user_errors("Reduction settings"):
    from correlate.reduce import ReductionSettings

    current = ReductionSettings.from_dict(state.settings(), source="reduction settings")
    with st.expander("Reduction settings (CFC, windows, time zero)", expanded=False):
        st.caption(
            "Start from the campaign manifest's [reduction] table; every plot, table, "
            "comparison and the report use what is applied here."
        )
        with st.form("reduction_form"):
            cols = st.columns(len(current.cfc) or 1)
            cfc = {}
            for col, (q, c) in zip(cols, current.cfc.items()):
                cfc[q] = col.selectbox(
                    f"CFC {q}",
                    CLASSES,
                    index=CLASSES.index(c) if c in CLASSES else 0,
                    format_func=lambda v: "unfiltered" if v is None else f"CFC {v}",
                    key=f"cfc_{q}",
                )
            c1, c2, c3 = st.columns(3)
            standard = c1.selectbox(
                "filter standard",
                ["SAE", "ISO"],
                index=0 if str(current.standard).upper() == "SAE" else 1,
                key="cfc_standard",
            )
            methods = ["threshold", "given", "meta", "trigger_channel", "none"]
            tz = c2.selectbox("time zero", methods, index=methods.index(current.time_zero), key="time_zero")
            tz_time = c3.number_input(
                "time zero when given [ms]",
                value=1e3 * (current.time_zero_time or 0.0),
                format="%.4f",
                key="time_zero_time",
            )
            c4, c5, c6 = st.columns(3)
            zero = c4.checkbox("remove accelerometer bias", value=current.zero, key="zero")
            z0 = c5.number_input(
                "bias window start [ms]", value=1e3 * float(current.zero_window[0]), format="%.3f", key="zero_w0"
            )
            z1 = c6.number_input(
                "bias window end [ms]", value=1e3 * float(current.zero_window[1]), format="%.3f", key="zero_w1"
            )
            rs = st.number_input(
                "resample to a common interval [ms] (0 = keep each channel's)",
                value=1e3 * (current.resample_dt or 0.0),
                min_value=0.0,
                format="%.4f",
                key="resample_dt",
            )
            if st.form_submit_button("Apply settings"):
                new = current.to_dict()
                new.update(
                    cfc={q: v for q, v in cfc.items()},
                    standard=standard,
                    time_zero=tz,
                    time_zero_time=tz_time / 1e3 if tz == "given" else None,
                    zero=zero,
                    zero_window=[z0 / 1e3, z1 / 1e3],
                    resample_dt=rs / 1e3 if rs > 0 else None,
                )
                checked = ReductionSettings.from_dict(new, source="reduction settings")
                st.session_state[state.SETTINGS] = checked.to_dict()
                st.rerun()

path, fp = compute.key_of(camp)
runs = None
with ui.user_errors("Reading the lab files"):
    runs = compute.measured(path, fp)
if runs is None:
    st.stop()

reduced = None
with ui.user_errors("Reduction") as g:
    reduced = compute.reduced(path, fp, state.settings_key())
shown = reduced if reduced is not None else runs
window = ui.window_control(shown)

# --- browse ----------------------------------------------------------------------
st.markdown(f"**{len(runs)} run(s)**: " + ", ".join(r.id for r in runs))
run_ids = [r.id for r in shown]
rid = st.selectbox("run", run_ids, key="browse_run")
run = next(r for r in shown if r.id == rid)
view = st.radio(
    "data",
    ["reduced", "as read"],
    horizontal=True,
    key="browse_view",
    disabled=reduced is None,
    index=0 if reduced is not None else 1,
)
if view == "as read":
    run = next(r for r in runs if r.id == rid)
st.dataframe(run.summary(), hide_index=True, key="channel_summary")
names = st.multiselect("channels", run.names, default=run.names[:1], key="browse_channels")
chans = [run[n] for n in names]
for q in dict.fromkeys(c.quantity for c in chans):
    ui.plot(
        plots.channels_figure([c for c in chans if c.quantity == q], title=f"{rid}: {q}", window=window),
        key=f"chan_fig_{q}",
    )

st.subheader("Drop-test features")
with ui.user_errors("Drop-test features"):
    headers, rows = compute.features_table(path, fp, state.settings_key(), plots.units_system())
    ui.show_table(content.table_from_rows(headers, rows), key="features_table")
