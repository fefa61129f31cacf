"""The Compare page's "Runs and rungs" and "Export" tabs: overlays across runs and ladder steps,
peak readouts, and the downloads (time histories, tables, figures).  The figures are
:func:`correlate.plots.overlays_figure`, the files :mod:`correlate.report.exports`."""

from __future__ import annotations

import streamlit as st

from correlate import plots
from correlate.report import exports
from correlate.report.content import NotAvailable, table_from_rows

from . import ui


def _ladder_choices(an) -> list[dict]:
    try:
        return an.ladder_steps()
    except NotAvailable:
        return []


def runs_and_rungs(an, window) -> None:
    """Pick channels, runs and ladder steps; one panel per channel on a shared time axis."""
    pairs = an.pairs()
    run_ids = list(pairs)
    channels = list(dict.fromkeys(c.name for test, _ in pairs.values() for c in test))
    c1, c2 = st.columns(2)
    chans = c1.multiselect("channels", channels, default=channels[:2], key="ov_channels")
    mode = c2.radio("overlay", ["several runs (current model)", "ladder steps of one run"], key="ov_mode")
    panels = []
    if mode.startswith("several"):
        runs = st.multiselect("runs", run_ids, default=run_ids[:2], key="ov_runs")
        show_model = st.checkbox("with the current model", value=True, key="ov_with_model")
        for ch in chans:
            curves = []
            for rid in runs:
                test, model = pairs[rid]
                if ch in test:
                    curves.append((f"{rid} test", test[ch]))
                if show_model and model is not None and ch in model:
                    curves.append((f"{rid} model", model[ch]))
            if curves:
                panels.append((ch, curves))
    else:
        steps = _ladder_choices(an)
        if not steps:
            st.info("Ladder steps: not available yet. Calibrate the model first (Model page).")
            return
        rid = st.selectbox("run", run_ids, key="ov_step_run")
        labels = {s["index"]: f"step {s['index']}: {s['label']}" for s in steps}
        chosen = st.multiselect(
            "ladder steps", list(labels), default=list(labels), format_func=labels.get, key="ov_steps"
        )
        with st.spinner("Simulating the ladder's steps ..."):
            runs_of = {i: an.step_runs(i) for i in chosen}
        test = pairs[rid][0]
        for ch in chans:
            curves = [(f"{rid} test", test[ch])] if ch in test else []
            curves += [(labels[i], runs_of[i][rid][ch]) for i in chosen if rid in runs_of[i] and ch in runs_of[i][rid]]
            if curves:
                panels.append((ch, curves))
    if not panels:
        st.info("Choose at least one channel and one run.")
        return
    st.caption(
        "One panel per channel on a shared time axis: zooming one zooms all. The cursor reads every "
        "curve at its time; diamonds mark each curve's peak."
    )
    ui.plot(plots.overlays_figure(panels, window=window), key="ov_figure")
    for title, curves in panels:
        unit = plots.display_unit(curves[0][1].quantity)
        tu = plots.time_unit()
        ui.show_table(
            table_from_rows(
                ["curve", f"peak time [{tu}]", f"peak [{unit}]", f"Δt to the first [{tu}]", f"Δvalue [{unit}]"],
                plots.peak_rows(curves),
                caption=f"{title}: peaks, and their differences to the first curve",
            ),
            key=f"ov_peaks_{title}",
        )


@st.cache_data(max_entries=8, show_spinner=False)
def _time_histories_csv(key: str, runs: tuple, chans: tuple, _an) -> bytes:
    """Cached on the campaign, settings and model (``key``): a page run does not rebuild the file."""
    return exports.time_histories_csv(_an.pairs(), list(runs), list(chans))


@st.cache_data(max_entries=8, show_spinner=False)
def _tables(key: str, kind: str, system: str, _frames: dict) -> bytes:
    # ``system`` (the units toggle) is part of the cache key: the frames are in its units
    return exports.tables_excel(_frames) if kind == "xlsx" else exports.tables_csv(_frames)


def export_panel(an, comparisons, key: str = "") -> None:
    """Downloads: time histories (CSV, MME), comparison tables (CSV, Excel), every figure (PNG, SVG).

    ``key`` names the campaign, settings and model the files are made of (their cache key)."""
    pairs = an.pairs()
    st.markdown("**Time histories**: test, model and residual (model - test), SI units.")
    c1, c2 = st.columns(2)
    runs = c1.multiselect("runs", list(pairs), default=list(pairs), key="ex_runs")
    names = list(dict.fromkeys(c.name for rid in runs for c in pairs[rid][0]))
    chans = c2.multiselect("channels", names, default=names, key="ex_channels")
    if runs and chans:
        d1, d2 = st.columns(2)
        d1.download_button(
            "Time histories (CSV)",
            data=_time_histories_csv(key, tuple(runs), tuple(chans), an),
            file_name="time_histories.csv",
            mime="text/csv",
            key="ex_csv",
        )
        if d2.button("Prepare the MME test (zip)", key="ex_mme_prepare"):
            st.session_state["ex_mme"] = exports.time_histories_mme(pairs, runs, chans)
        if st.session_state.get("ex_mme"):
            d2.download_button(
                "MME test (zip)", data=st.session_state["ex_mme"], file_name="time_histories_mme.zip", key="ex_mme"
            )
    system = plots.units_system()
    tables = {f"Run {rid}": an.comparison_frame(c, system)[0] for rid, c in comparisons.items()}
    if tables:
        st.markdown(f"**Comparison tables** (Tables 1-4 style, {'SI' if system == 'si' else 'lab'} units).")
        t1, t2 = st.columns(2)
        t1.download_button(
            "Tables (CSV)",
            data=_tables(key, "csv", system, tables),
            file_name="comparison.csv",
            mime="text/csv",
            key="ex_tab_csv",
        )
        t2.download_button(
            "Tables (Excel)",
            data=_tables(key, "xlsx", system, tables),
            file_name="comparison.xlsx",
            mime="application/vnd.openxmlformats-officedocument.spreadsheetml.sheet",
            key="ex_tab_xlsx",
        )
    st.markdown("**Figures**: every overlay of the campaign.")
    fmt = st.radio("format", ["png", "svg"], horizontal=True, key="ex_fig_fmt")
    if exports.static_export_available():
        if st.button(f"Render all figures as {fmt.upper()} (zip)", key="ex_fig_render"):
            with st.spinner("Rendering the figures ..."):
                figs = [
                    (f"{rid}_{ch.name}", plots.overlay_figure(ch, sim.get(ch.name) if sim is not None else None))
                    for rid, (test, sim) in pairs.items()
                    for ch in test
                ]
                st.session_state["ex_figs"] = (fmt, exports.figures_zip(figs, fmt))
        held = st.session_state.get("ex_figs")
        if held:
            st.download_button(
                f"Figures ({held[0].upper()}, zip)", data=held[1], file_name=f"figures_{held[0]}.zip", key="ex_figs"
            )
    else:
        st.info(
            "Rendering figures to files needs kaleido and Chromium on the server; each figure's own "
            f"camera button downloads it as {fmt.upper()} in the browser."
        )
        st.session_state["plot_image_format"] = fmt
