"""Small pieces every dashboard page uses: error display, tables, the time window."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence

import streamlit as st

from ..data import Run
from ..errors import CorrelateError
from ..report.content import NotAvailable, Table
from . import state, uploads

#: Background colours of table cells by their CSS class (as in the report).
CELL_COLOURS = {"ok": "#dff0d8", "warn": "#fcf3cf", "bad": "#f8d7da"}


class Guard:
    """Result of :func:`user_errors`: ``ok`` is False when an error was shown."""

    ok = True


@contextlib.contextmanager
def user_errors(what: str | None = None):
    """Show a user error or a missing API in the page instead of a traceback.

    A :class:`~correlate.errors.CorrelateError` is shown with ``st.error`` in
    the same one-line form the CLI prints; a
    :class:`~correlate.report.content.NotAvailable` with ``st.info``.
    Anything else is a bug and propagates.
    """
    g = Guard()
    try:
        yield g
    except CorrelateError as exc:
        g.ok = False
        st.error(f"error: {uploads.scrub_paths(exc.message)}")
    except NotAvailable as exc:
        g.ok = False
        st.info(f"{what or exc.what.capitalize()}: not available yet. {exc.reason}.")


def require_campaign():
    """The open campaign, or a hint to open one and stop the page."""
    with user_errors() as g:
        camp = state.current_campaign()
    if not g.ok:
        st.stop()
    if camp is None:
        st.info("No campaign is open: choose one on the Campaign page.")
        st.page_link(state.PAGES["campaign"], label="Go to the Campaign page")
        st.stop()
    return camp


def open_analysis(what: str):
    """The open campaign, the key of its current model and its analysis (cached
    on the campaign's files, the reduction settings and the current model), or
    stop the page with the reason; ``what`` names the work in error messages."""
    from . import compute

    camp = require_campaign()
    path, fp = compute.key_of(camp)
    mkey = compute.model_key(camp)
    an = None
    with user_errors(what):
        an = compute.analysis(path, fp, state.settings_key(), mkey)
    if an is None:
        st.stop()
    return camp, mkey, an


def table_frame(table: Table):
    """A content Table as a styled pandas DataFrame (cells coloured by class)."""
    import pandas as pd

    seen: dict[str, int] = {}
    headers = []
    for h in table.headers:  # st.dataframe needs unique column names
        n = seen.get(h, 0)
        seen[h] = n + 1
        headers.append(h if n == 0 else f"{h} ({n + 1})")
    frame = pd.DataFrame([[c.text for c in row] for row in table.rows], columns=headers)
    css = pd.DataFrame([[c.css for c in row] for row in table.rows], columns=headers)
    return frame.style.apply(
        lambda _: css.map(lambda k: f"background-color: {CELL_COLOURS[k]}" if k in CELL_COLOURS else ""), axis=None
    )


def show_table(table: Table, *, key: str | None = None):
    if table.caption:
        st.caption(table.caption)
    st.dataframe(table_frame(table), hide_index=True, key=key)


def window_control(runs: Sequence[Run]):
    """The shared time window (sidebar slider, [ms]); every plot of every page uses it."""
    times = [(float(c.time[0]), float(c.time[-1])) for r in runs for c in r if c.n > 1]
    if not times:
        return None
    lo = min(t[0] for t in times) * 1e3
    hi = max(t[1] for t in times) * 1e3
    lo, hi = round(lo, 3), round(hi, 3)
    current = st.session_state.get(state.WINDOW)
    if not current or current[0] < lo or current[1] > hi or current[0] >= current[1]:
        current = (lo, hi)
        st.session_state[state.WINDOW] = current
    # The widget's own key is dropped by streamlit on pages that do not draw it; the value
    # lives under WINDOW and is copied back, so the window survives every page change.
    widget = "_" + state.WINDOW + "_widget"
    if tuple(st.session_state.get(widget, ())) != tuple(current):
        st.session_state[widget] = tuple(current)

    def _copy():
        st.session_state[state.WINDOW] = tuple(st.session_state[widget])

    st.sidebar.slider(
        "time window [ms]",
        min_value=lo,
        max_value=hi,
        key=widget,
        on_change=_copy,
        help="Shared by every plot of every page.",
    )
    return state.window_s()


def plot(fig, *, key: str | None = None):
    """A figure; its camera button downloads it in the format chosen on the Export tab (PNG or SVG)."""
    fmt = st.session_state.get("plot_image_format", "png")
    st.plotly_chart(fig, key=key, config={"displaylogo": False, "toImageButtonOptions": {"format": fmt}})


def session_diagnosis(model_key: str) -> dict | None:
    """The session's last diagnosis when it was made for the current model (``model_key``), else None."""
    held = st.session_state.get(state.DIAGNOSIS)
    if held and held.get("model_key") == model_key:
        return held["result"]
    return None


def verdict_banner(an, model_key: str) -> dict | None:
    """The one verdict (:func:`correlate.report.verdict.combine`) at the top of a page, coloured by
    its outcome; the same sentence as every other page and the report."""
    with user_errors("Verdict") as g:
        v = an.verdict(session_diagnosis(model_key))
    if not g.ok:
        return None
    # st.error is kept for user errors: a failing model is a warning, not a fault of the page
    show = {"pass": st.success, "fail": st.warning}.get(v["css"], st.info)
    show(f"Verdict: {v['text']}")
    return v


def error_caption(an) -> None:
    """What "error" means on this page: the runs and channels the weighted SSE covers."""
    scope = an.error_scope()
    if scope is not None:
        st.caption(scope["text"].capitalize() + ".")


def next_step(text: str, page: str, label: str) -> None:
    """A next-step hint with a link to the page that takes it."""
    st.info(f"Next step: {text}")
    st.page_link(state.PAGES[page], label=label)


def setup_hint(camp) -> bool:
    """Where the loop cannot run for want of a [model] table (uploads without a manifest): say what is
    missing and link to the Build page, which writes it.  Returns whether the hint was shown."""
    ms = camp.manifest.model
    missing = [w for w, bad in (("a base model", ms.base is None), ("free parameters", not ms.free)) if bad]
    if not missing:
        return False
    st.warning(
        f"This campaign names no {' and no '.join(missing)} ([model] table of campaign.toml), so there "
        "is nothing to calibrate or diagnose yet. Build the campaign from its files: choose the "
        "configuration, the free parameters and the fitted channels."
    )
    st.page_link(state.PAGES["builder"], label="Go to the Build page")
    return True
