"""Plotly figures shared by the dashboard and the HTML report.

One builder per kind of figure, so that the dashboard and the report draw the
same data the same way: channel time histories, test-versus-model overlays
with their residual, the failure map (run x channel x phase heatmap) and the
ladder of models (error against step).

Every axis carries its unit.  Values are stored in SI inside the workbench and
converted here, for display only, to the units a test engineer reads a
correlation table in (:data:`correlate.units.DISPLAY_UNIT`: time in ms,
acceleration in g, pressure in kPa ...).

Names that come from files (channel names, run ids) go into plotly as data;
plotly.js renders them as text, never as markup, but they are also escaped
here so that hover labels and titles cannot carry HTML.
"""

from __future__ import annotations

import contextlib
import contextvars
import html
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .data import Channel
from .units import DISPLAY_UNIT, QUANTITY_SI, conversion

#: Colours of test and model curves (colour-blind safe pair).
TEST_COLOUR = "#1f77b4"
MODEL_COLOUR = "#d62728"
RESIDUAL_COLOUR = "#7f7f7f"

#: The ``config`` passed to every figure: no link to plotly's cloud, no logo.
PLOT_CONFIG: dict[str, Any] = {"displaylogo": False, "responsive": True}


def _text(s: Any) -> str:
    """A file-supplied string made safe for plotly titles and hover text."""
    return html.escape(str(s), quote=False)


#: The unit system figures are drawn in: ``"lab"`` (ms, g, kPa: :data:`DISPLAY_UNIT`) or ``"si"``.
_UNITS: contextvars.ContextVar[str] = contextvars.ContextVar("correlate_plot_units", default="lab")
UNIT_SYSTEMS = ("lab", "si")


@contextlib.contextmanager
def use_units(system: str):
    """Draw every figure built inside the block in ``system`` (``"lab"`` or ``"si"``): the
    dashboard's units toggle, applied to every plot of a page run."""
    if system not in UNIT_SYSTEMS:
        raise ValueError(f"unit system {system!r}: expected one of {UNIT_SYSTEMS}")
    token = _UNITS.set(system)
    try:
        yield
    finally:
        _UNITS.reset(token)


def units_system() -> str:
    """The unit system in force (:func:`use_units`)."""
    return _UNITS.get()


def display_unit(quantity: str) -> str:
    """The unit a quantity is plotted in: its lab display unit, or its SI unit (:func:`use_units`)."""
    if _UNITS.get() == "si":
        return QUANTITY_SI.get(quantity, DISPLAY_UNIT.get(quantity, ""))
    return DISPLAY_UNIT.get(quantity, QUANTITY_SI.get(quantity, ""))


def time_unit() -> str:
    """The unit of every time axis: ms (lab units) or s (SI)."""
    return "s" if _UNITS.get() == "si" else "ms"


def to_display_array(values, quantity: str) -> tuple[np.ndarray, str]:
    """SI values converted to the display unit of ``quantity``.

    Returns
    -------
    values : numpy.ndarray
    unit : str
    """
    unit = display_unit(quantity)
    si = QUANTITY_SI.get(quantity, unit)
    arr = np.asarray(values, dtype=np.float64)
    if unit == si:
        return arr, unit
    scale, offset = conversion(si, unit)
    return arr * scale + offset, unit


def time_ms(t) -> np.ndarray:
    """Time [s] to the time axis' unit (:func:`time_unit`: ms, or s in SI)."""
    return np.asarray(t, dtype=np.float64) * (1.0 if _UNITS.get() == "si" else 1e3)


def axis_label(label: str, unit: str) -> str:
    """``"pressure [kPa]"``; every axis of every figure goes through this."""
    return f"{_text(label)} [{unit or '1'}]"


def _window_ms(window: Sequence[float] | None) -> list[float] | None:
    if window is None:
        return None
    lo, hi = window
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return None
    return [float(time_ms(lo)), float(time_ms(hi))]


#: Most points a trace is drawn with (longer traces are decimated for display, peaks kept).
MAX_POINTS = 4000

#: Largest distance, as a fraction of a trace's range, between a drawn (decimated) trace and any
#: sample of the full record: 0.2 % is under one pixel of a 400-pixel-high plot.
DRAW_TOLERANCE = 0.002

#: Bucket minima and maxima a decimated trace starts from (refined until within :data:`DRAW_TOLERANCE`).
MIN_POINTS = 64


def _minmax_indices(y: np.ndarray, max_points: int) -> np.ndarray:
    """Indices of each bucket's min and max (about ``max_points`` of them) and of both ends."""
    n = y.size
    buckets = max(1, max_points // 2)
    size = -(-n // buckets)  # equal buckets (the last one padded), so that one reshape finds them all
    buckets = -(-n // size)
    pad = buckets * size - n
    fin = np.isfinite(y)
    lo_y = np.concatenate([np.where(fin, y, np.inf), np.full(pad, np.inf)]).reshape(buckets, size)
    hi_y = np.concatenate([np.where(fin, y, -np.inf), np.full(pad, -np.inf)]).reshape(buckets, size)
    start = np.arange(buckets) * size
    idx = np.concatenate([start + np.argmin(lo_y, axis=1), start + np.argmax(hi_y, axis=1), [0, n - 1]])
    return np.unique(np.clip(idx, 0, n - 1))


def decimate(t, y, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """A long trace cut to at most ``max_points`` points for drawing, keeping each bucket's min and max.

    For display only (the report and the dashboard would otherwise carry every sample of
    every channel); the numbers in tables and scores come from the full records.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if y.size <= max_points or max_points < 4:
        return t, y
    keep = _minmax_indices(y, max_points)
    return t[keep], y[keep]


def drawing_error(t, y, td, yd) -> float:
    """Largest |drawn - sample| over the record: the decimated trace ``(td, yd)``, joined by
    straight lines as plotly draws it, against every sample ``(t, y)``."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if y.size == 0:
        return 0.0
    return float(np.max(np.abs(np.interp(t, np.asarray(td, float), np.asarray(yd, float)) - y)))


def _worst_of_each_run(bad: np.ndarray, err: np.ndarray) -> np.ndarray:
    """Index of the largest error in every run of consecutive ``bad`` samples."""
    idx = np.flatnonzero(bad)
    new_run = np.r_[True, np.diff(idx) > 1]
    run_id = np.cumsum(new_run) - 1
    order = np.lexsort((-err[idx], run_id))  # by run, worst first
    first = np.r_[True, np.diff(run_id[order]) > 0]
    return idx[order][first]


def decimate_within(t, y, tolerance: float = DRAW_TOLERANCE) -> tuple[np.ndarray, np.ndarray, float]:
    """The points that draw a trace within ``tolerance`` x its range of every sample.

    Starts from :data:`MIN_POINTS` bucket minima and maxima (peaks kept), then adds, in every
    stretch of samples the straight lines miss by more than the bound, the sample they miss most,
    until none is missed (a parallel Ramer-Douglas-Peucker refinement on the vertical distance).
    A noisy record keeps more points, a smooth one few; the bound always holds.

    Returns
    -------
    t, y : numpy.ndarray
        The points to draw.
    error : float
        The largest distance from the drawn trace to a sample, as a fraction of the range.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    if n <= MIN_POINTS or not np.isfinite(y).all() or not np.all(np.diff(t) > 0):
        return t, y, 0.0  # short, gapped or unordered records are drawn as they are
    span = float(np.ptp(y))
    if span == 0.0:
        return t[[0, -1]], y[[0, -1]], 0.0
    limit = tolerance * span
    keep = _minmax_indices(y, MIN_POINTS)
    while True:
        err = np.abs(np.interp(t, t[keep], y[keep]) - y)
        bad = err > limit
        if not bad.any():
            return t[keep], y[keep], float(err.max()) / span
        keep = np.union1d(keep, _worst_of_each_run(bad, err))


def _xy(t, y):
    """Time [ms] and values, decimated for drawing within :data:`DRAW_TOLERANCE` of every sample,
    as float32 (7 significant digits are plenty for a curve on a screen, and halve the size of the
    figure's JSON in the report)."""
    td, yd, _ = decimate_within(t, y)
    return time_ms(td).astype(np.float32), yd.astype(np.float32)


def channels_figure(
    channels: Iterable[Channel], *, title: str | None = None, window: Sequence[float] | None = None, height: int = 360
):
    """Time histories of channels on one plot, one y axis per quantity.

    Parameters
    ----------
    channels : iterable of Channel
        Channels to draw; they should share one quantity (the y axis takes the
        first one's unit; channels of another quantity are drawn on a second
        axis on the right).
    title : str, optional
    window : (start, end), optional
        Time window [s] shown on the x axis (the dashboard's linked window).
    """
    import plotly.graph_objects as go

    chans = list(channels)
    fig = go.Figure()
    quantities: list[str] = []
    for ch in chans:
        if ch.quantity not in quantities:
            quantities.append(ch.quantity)
    for ch in chans:
        y, unit = to_display_array(ch.values, ch.quantity)
        axis = "y" if ch.quantity == quantities[0] else "y2"
        fig.add_trace(
            go.Scatter(
                **dict(zip(("x", "y"), _xy(ch.time, y))),
                mode="lines",
                name=_text(ch.name),
                yaxis=axis,
                hovertemplate=f"%{{x:.5g}} {time_unit()}<br>%{{y:.5g}} {unit}<extra>{_text(ch.name)}</extra>",
            )
        )
    layout: dict[str, Any] = dict(
        title=_text(title) if title else None,
        height=height,
        margin=dict(l=60, r=60, t=40 if title else 10, b=40),
        xaxis=dict(title=axis_label("time", time_unit()), range=_window_ms(window)),
        legend=dict(orientation="h", y=-0.2),
    )
    if quantities:
        layout["yaxis"] = dict(title=axis_label(quantities[0], display_unit(quantities[0])))
    if len(quantities) > 1:
        layout["yaxis2"] = dict(
            title=axis_label(quantities[1], display_unit(quantities[1])), overlaying="y", side="right"
        )
    fig.update_layout(**layout)
    return fig


def residual(measured: Channel, simulated: Channel) -> tuple[np.ndarray, np.ndarray]:
    """Model minus test on the test's time base, over the time both cover.

    For display only: the model is linearly interpolated at the test's sample
    times (the metrics package does its own resampling for the scores).

    Returns
    -------
    t : numpy.ndarray
        Times [s].
    r : numpy.ndarray
        Residual in the SI unit of the channel.
    """
    t = measured.time
    sim_t = simulated.time
    if sim_t.size == 0 or t.size == 0:
        return np.empty(0), np.empty(0)
    eps = 1e-9 * max(measured.sample_interval if measured.n > 1 else 0.0, 1e-12)  # rounding of t0 + k dt
    inside = (t >= sim_t[0] - eps) & (t <= sim_t[-1] + eps)
    t = t[inside]
    return t, np.interp(t, sim_t, simulated.values) - measured.values[inside]


def overlay_figure(
    measured: Channel,
    simulated: Channel | None = None,
    *,
    title: str | None = None,
    window: Sequence[float] | None = None,
    tolerance: float | None = None,
    height: int = 420,
):
    """Test against model for one channel, with the residual below.

    Parameters
    ----------
    measured : Channel
        The test channel.
    simulated : Channel, optional
        The model's channel of the same name; without it only the test is drawn
        and the residual panel says that there is no model curve.
    window : (start, end), optional
        Time window [s] shown (linked across every figure of a page).
    tolerance : float, optional
        Tolerance band drawn around zero on the residual panel, in the SI unit
        of the channel.
    """
    fig, unit, scale = _overlay_frame(measured)
    if simulated is not None:
        overlap = _add_model_curve(
            fig,
            measured,
            simulated,
            "model",
            MODEL_COLOUR,
            "dash",
            unit,
            scale,
            residual_colour=RESIDUAL_COLOUR,
            residual_name="model - test",
        )
        if tolerance is not None and math.isfinite(tolerance) and overlap:
            tol = abs(tolerance) * scale
            for sign in (1.0, -1.0):
                fig.add_hline(y=sign * tol, line=dict(color="#2ca02c", dash="dot", width=1), row=2, col=1)
    else:
        fig.add_annotation(
            text="no model curve for this channel", xref="x2 domain", yref="y2 domain", x=0.5, y=0.5, showarrow=False
        )
    return _finish_overlay(fig, measured, unit, title=title, window=window, height=height)


def candidate_figure(
    measured: Channel,
    current: Channel | None,
    candidate: Channel | None,
    *,
    candidate_label: str = "with the candidate",
    title: str | None = None,
    window: Sequence[float] | None = None,
    height: int = 420,
):
    """What a candidate effect would change on one channel: test, current model and the model with
    the candidate, with both residuals (model - test) below.

    Parameters
    ----------
    measured : Channel
        The test channel.
    current, candidate : Channel or None
        The current model's channel and the same model with the candidate effect added.
    candidate_label : str
        Legend of the candidate curve ("+ heat_loss").
    """
    fig, unit, scale = _overlay_frame(measured)
    for ch, label, colour, dash in (
        (current, "current model", MODEL_COLOUR, "dash"),
        (candidate, _text(candidate_label), "#2ca02c", "solid"),
    ):
        if ch is not None:
            _add_model_curve(fig, measured, ch, label, colour, dash, unit, scale)
    return _finish_overlay(fig, measured, unit, title=title, window=window, height=height)


def _overlay_frame(measured: Channel):
    """Two panels (curves above, residuals below) with the test curve drawn.

    Returns the figure, the display unit and the scale that converts a
    difference from SI to it (no offset: degC - degC is a kelvin)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, row_heights=[0.68, 0.32], vertical_spacing=0.06)
    y, unit = to_display_array(measured.values, measured.quantity)
    name = _text(measured.name)
    fig.add_trace(
        go.Scatter(
            **dict(zip(("x", "y"), _xy(measured.time, y))),
            mode="lines",
            name="test",
            line=dict(color=TEST_COLOUR),
            hovertemplate=f"test %{{x:.5g}} {time_unit()}<br>%{{y:.5g}} {unit}<extra>{name}</extra>",
        ),
        row=1,
        col=1,
    )
    scale = 1.0 if unit == measured.unit else conversion(measured.unit, unit)[0]
    return fig, unit, scale


def _add_model_curve(
    fig,
    measured: Channel,
    model: Channel,
    label: str,
    colour: str,
    dash: str,
    unit: str,
    scale: float,
    *,
    residual_colour: str | None = None,
    residual_name: str | None = None,
):
    """A model curve above and its residual (model - test) below; returns the
    number of residual samples (0 when the curves do not overlap).  With a
    ``residual_name`` the residual has its own colour and legend entry, else it
    takes the curve's style and no legend entry."""
    import plotly.graph_objects as go

    name = _text(measured.name)
    ys, _ = to_display_array(model.values, model.quantity)
    fig.add_trace(
        go.Scatter(
            **dict(zip(("x", "y"), _xy(model.time, ys))),
            mode="lines",
            name=label,
            line=dict(color=colour, dash=dash),
            hovertemplate=f"{label} %{{x:.5g}} {time_unit()}<br>%{{y:.5g}} {unit}<extra>{name}</extra>",
        ),
        row=1,
        col=1,
    )
    tr, r = residual(measured, model)
    if residual_name is not None:
        line, legend, extra = dict(color=residual_colour or colour), True, name
    else:
        residual_name, line, legend, extra = f"{label} - test", dict(color=colour, dash=dash), False, label
    fig.add_trace(
        go.Scatter(
            **dict(zip(("x", "y"), _xy(tr, r * scale))),
            mode="lines",
            name=residual_name,
            line=line,
            showlegend=legend,
            hovertemplate=f"residual %{{x:.5g}} {time_unit()}<br>%{{y:.5g}} {unit}<extra>{extra}</extra>",
        ),
        row=2,
        col=1,
    )
    return int(tr.size)


def _finish_overlay(fig, measured: Channel, unit: str, *, title, window, height):
    """Axes, time window and title shared by the overlay figures."""
    fig.update_xaxes(range=_window_ms(window))
    fig.update_xaxes(title_text=axis_label("time", time_unit()), row=2, col=1)
    fig.update_yaxes(title_text=axis_label(measured.quantity, unit), row=1, col=1)
    fig.update_yaxes(title_text=axis_label("residual", unit), row=2, col=1)
    fig.update_layout(
        title=_text(title if title is not None else measured.name),
        height=height,
        margin=dict(l=60, r=20, t=40, b=40),
        legend=dict(orientation="h", y=1.08, x=1, xanchor="right"),
    )
    return fig


def failure_map_figure(
    matrix,
    *,
    metric: str | None = None,
    title: str | None = None,
    zmin: float = 0.0,
    zmax: float = 1.0,
    colorscale: str = "RdYlGn",
):
    """The failure map: a heatmap of one score over run x channel x phase.

    Parameters
    ----------
    matrix : pandas.DataFrame
        The metrics package's score matrix: index levels ``run``, ``channel``,
        ``phase`` (any order of rows), one column per metric.  A Series is
        taken as the single metric.
    metric : str, optional
        Column to draw (default the first one).
    zmin, zmax : float
        Colour range; scores such as ISO/TS 18571 R lie in [0, 1], 1 best.

    Rows of the heatmap are ``run / channel``, columns the phases, so a red
    block shows at once which run, which channel and which part of the
    impact the model misses.
    """
    import pandas as pd
    import plotly.graph_objects as go

    if isinstance(matrix, pd.Series):
        series = matrix
        metric = metric or (matrix.name if matrix.name is not None else "score")
    else:
        if metric is None:
            metric = matrix.columns[0]
        series = matrix[metric]
    frame = series.reset_index()
    levels = [c for c in frame.columns if c != series.name and c != metric]
    if len(levels) < 3 and "phase" not in levels:
        frame["phase"] = "whole"
    run_col, chan_col = levels[0], levels[1]
    phase_col = "phase" if "phase" in frame.columns else levels[2]
    frame["row"] = frame[run_col].astype(str) + " / " + frame[chan_col].astype(str)
    value_col = frame.columns[len(levels)] if series.name is None else series.name
    pivot = frame.pivot_table(index="row", columns=phase_col, values=value_col, aggfunc="first", sort=False)
    z = pivot.to_numpy(dtype=float)
    text = [["-" if not math.isfinite(v) else f"{v:.3g}" for v in row] for row in z]
    fig = go.Figure(
        go.Heatmap(
            z=np.where(np.isfinite(z), z, np.nan),
            x=[_text(c) for c in pivot.columns],
            y=[_text(r) for r in pivot.index],
            zmin=zmin,
            zmax=zmax,
            colorscale=colorscale,
            text=text,
            texttemplate="%{text}",
            colorbar=dict(title=_text(metric)),
            hovertemplate="%{y}<br>phase %{x}<br>" + _text(metric) + " = %{z:.4g}<extra></extra>",
        )
    )
    fig.update_layout(
        title=_text(title) if title else None,
        height=max(260, 28 * len(pivot.index) + 120),
        margin=dict(l=160, r=20, t=40, b=60),
        xaxis=dict(title=axis_label("phase", "-"), side="bottom"),
        yaxis=dict(title=axis_label("run / channel", "-"), autorange="reversed"),
    )
    return fig


def ladder_figure(
    steps: Sequence[Mapping[str, Any]],
    *,
    error_key: str = "error",
    error_unit: str = "1",
    title: str | None = None,
    error_label: str | None = None,
    log: bool = False,
):
    """The ladder of models: error against step.

    Parameters
    ----------
    steps : sequence of mappings
        One entry per model of the ladder, oldest first, each with a
        ``label`` (what the step did: "baseline", "+ leakage", "calibrated")
        and the error under ``error_key``; an optional ``validation`` error
        (runs not used in the fit) is drawn as a second line.
    error_key : str
    error_unit : str
        Unit of the error (``"1"`` for a normalised error or a score).
    error_label : str, optional
        Title of the error axis (default ``error_key``).
    log : bool
        Logarithmic error axis (a weighted SSE falls by orders of magnitude along a ladder).
    """
    import plotly.graph_objects as go

    labels = [_text(s.get("label", f"step {i}")) for i, s in enumerate(steps)]
    x = list(range(len(steps)))
    err = [_finite_or_none(s.get(error_key)) for s in steps]
    fig = go.Figure(
        go.Scatter(
            x=x,
            y=err,
            mode="lines+markers",
            name="fit runs",
            text=labels,
            hovertemplate="step %{x}: %{text}<br>error %{y:.4g}<extra></extra>",
        )
    )
    if any(s.get("validation") is not None for s in steps):
        val = [_finite_or_none(s.get("validation")) for s in steps]
        fig.add_trace(
            go.Scatter(
                x=x,
                y=val,
                mode="lines+markers",
                name="validation runs",
                text=labels,
                line=dict(dash="dash"),
                hovertemplate="step %{x}: %{text}<br>validation error %{y:.4g}<extra></extra>",
            )
        )
    fig.update_layout(
        title=_text(title) if title else None,
        height=340,
        margin=dict(l=60, r=20, t=40, b=80),
        xaxis=dict(title=axis_label("ladder step", "-"), tickmode="array", tickvals=x, ticktext=labels),
        yaxis=dict(
            title=axis_label(error_label or error_key, error_unit),
            **(_log_axis([*err, *(s.get("validation") for s in steps)]) if log else {"rangemode": "tozero"}),
        ),
    )
    return fig


def log_ticks(values: Iterable[Any]) -> list[float]:
    """Tick values 1, 2, 5 x 10^k that span the positive ``values`` with at least three labels.

    plotly labels only the powers of ten of a log axis, so an error that falls by less than a
    decade would get a single label; the ticks are given explicitly instead.
    """
    vals = [v for v in (_finite_or_none(x) for x in values) if v is not None and v > 0]
    if not vals:
        return []
    lo, hi = min(vals), max(vals)
    for mantissas in ((1.0,), (1.0, 3.0), (1.0, 2.0, 5.0), (1.0, 1.5, 2.0, 3.0, 5.0, 7.0)):
        ticks = [
            m * 10.0**k for k in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1) for m in mantissas
        ]
        inside = [t for t in ticks if lo / 1.5 <= t <= hi * 1.5]
        if len(inside) >= 3:
            return inside
    return inside


def _log_axis(values) -> dict[str, Any]:
    ticks = log_ticks(values)
    out: dict[str, Any] = {"type": "log"}
    if ticks:
        out.update(tickmode="array", tickvals=ticks, ticktext=[f"{t:.3g}" for t in ticks])
    return out


def _finite_or_none(v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def figure_div(fig, *, div_id: str | None = None) -> str:
    """A figure as an HTML ``<div>`` for the report, without plotly.js.

    The report embeds plotly.js once (``plotly.offline.get_plotlyjs()``);
    each figure is a div plus the script that draws it.
    """
    return fig.to_html(
        full_html=False, include_plotlyjs=False, include_mathjax=False, config=PLOT_CONFIG, div_id=div_id
    )


#: Colours of the model curves of an overlay of several models (test stays TEST_COLOUR).
CURVE_COLOURS = ("#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22")


def peak(ch: Channel) -> tuple[float, float]:
    """``(time [s], value [SI])`` of a channel's largest magnitude: the peak marker's place."""
    v = np.asarray(ch.values, dtype=float)
    if v.size == 0 or not np.isfinite(v).any():
        return math.nan, math.nan
    i = int(np.nanargmax(np.abs(v - (v[0] if ch.quantity == "pressure" else 0.0))))
    return float(ch.time[i]), float(v[i])


def overlays_figure(
    panels: Sequence[tuple[str, Sequence[tuple[str, Channel]]]],
    *,
    window: Sequence[float] | None = None,
    height_per_panel: int = 300,
):
    """Several curves per panel, panels stacked on one shared time axis (a zoom in one zooms all).

    Parameters
    ----------
    panels : sequence of (title, curves)
        One panel per channel; ``curves`` are ``(label, Channel)`` pairs of one quantity, the test
        first by convention ("drop01 test", "step 0: baseline", "step 1: + heat_loss" ...).
    window : (start, end), optional
        Time window [s].

    Each curve carries a marker at its peak (largest magnitude; for a pressure, the largest change
    from its first value); hovering shows every curve's value at the cursor's time.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    n = max(1, len(panels))
    fig = make_subplots(
        rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.08 / n, subplot_titles=[_text(t) for t, _ in panels]
    )
    for row, (_, curves) in enumerate(panels, start=1):
        unit = ""
        for k, (label, ch) in enumerate(curves):
            y, unit = to_display_array(ch.values, ch.quantity)
            colour = TEST_COLOUR if k == 0 else CURVE_COLOURS[(k - 1) % len(CURVE_COLOURS)]
            group = _text(label)
            fig.add_trace(
                go.Scatter(
                    **dict(zip(("x", "y"), _xy(ch.time, y))),
                    mode="lines",
                    name=group,
                    legendgroup=group,
                    showlegend=row == 1,
                    line=dict(color=colour, dash="solid" if k == 0 else "dash"),
                    hovertemplate=f"%{{y:.5g}} {unit}<extra>{group}</extra>",
                ),
                row=row,
                col=1,
            )
            tp, vp = peak(ch)
            if math.isfinite(tp):
                yp, _ = to_display_array([vp], ch.quantity)
                fig.add_trace(
                    go.Scatter(
                        x=[float(time_ms(tp))],
                        y=[float(yp[0])],
                        mode="markers",
                        marker=dict(color=colour, size=9, symbol="diamond"),
                        name=f"peak {group}",
                        legendgroup=group,
                        showlegend=False,
                        hovertemplate=f"peak %{{y:.5g}} {unit} at %{{x:.5g}} {time_unit()}<extra>{group}</extra>",
                    ),
                    row=row,
                    col=1,
                )
        quantity = curves[0][1].quantity if curves else ""
        fig.update_yaxes(title_text=axis_label(quantity, unit), row=row, col=1)
    fig.update_xaxes(range=_window_ms(window), showspikes=True, spikemode="across", spikesnap="cursor")
    fig.update_xaxes(title_text=axis_label("time", time_unit()), row=n, col=1)
    fig.update_layout(
        height=height_per_panel * n + 80,
        hovermode="x unified",
        margin=dict(l=60, r=20, t=40, b=40),
        legend=dict(orientation="h", y=1.02, x=1, xanchor="right", yanchor="bottom"),
    )
    return fig


def peak_rows(curves: Sequence[tuple[str, Channel]]) -> list[list[Any]]:
    """Peak readouts of an overlay's curves against the first (the test): label, peak time,
    peak value, and the differences Δt and Δvalue to the test's peak, in the display units."""
    rows = []
    ref = None
    for label, ch in curves:
        tp, vp = peak(ch)
        t_disp = float(time_ms(tp)) if math.isfinite(tp) else math.nan
        v_disp = float(to_display_array([vp], ch.quantity)[0][0]) if math.isfinite(vp) else math.nan
        if ref is None:
            ref = (t_disp, v_disp)
        rows.append([label, t_disp, v_disp, t_disp - ref[0], v_disp - ref[1]])
    return rows
