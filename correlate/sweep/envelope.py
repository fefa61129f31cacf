"""Monte Carlo landing envelopes: probability of exceeding a limit, and plots.

:func:`exceedance` gives, for a range of limits L, the estimated probability
P(Y > L) of an output Y over the sweep's samples with its Clopper-Pearson
(exact binomial) confidence interval, which stays valid for the rare-event
tail where the normal approximation fails (with k of n samples above L the
interval is ``[B(a/2; k, n-k+1), B(1-a/2; k+1, n-k)]``, B the beta quantile).

A sample that failed cannot say whether it exceeded the limit.  By default
failed samples are left out (and counted in ``frame.attrs["failed"]``);
``failed="exceed"`` counts them as exceeding every limit, the conservative
reading when a failed simulation may mean a violent landing.

The figures are plotly ``Figure`` objects for the report and the dashboard;
axes are in display units (g, kPa, N, m), values stay SI in the data.
Names from spec files are escaped before they reach plotly text.
"""

from __future__ import annotations

import html
from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..errors import ReductionError
from ..units import DISPLAY_UNIT, QUANTITY_SI, conversion
from .execute import FAILED, OK

PLOT_CONFIG = {"displaylogo": False, "responsive": True}


def _t(s) -> str:
    return html.escape(str(s), quote=False)


def clopper_pearson(k, n, conf_level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Exact binomial confidence interval of a proportion k / n."""
    from scipy.stats import beta

    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    a = 1.0 - conf_level
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(k > 0, beta.ppf(a / 2, np.maximum(k, 1e-300), n - k + 1), 0.0)
        hi = np.where(k < n, beta.ppf(1 - a / 2, k + 1, np.maximum(n - k, 1e-300)), 1.0)
    return lo, hi


def _column_unit(result, column: str, unit: str | None = None) -> tuple[str | None, str]:
    """Quantity of a result column and the unit to show it in."""
    from .outputs import column_output

    quantity = None
    if column in result.inputs:
        spec_unit = result.design.units.get(column)
        if spec_unit:
            from ..units import quantity_of_unit

            quantity = quantity_of_unit(spec_unit)
            return quantity, unit or spec_unit
    else:
        o = column_output(result.spec.outputs, column)
        if o is not None:
            quantity = o.column_quantity(column)
            unit = unit or o.unit
    if quantity is None:
        return None, unit or ""
    return quantity, unit or DISPLAY_UNIT.get(quantity, QUANTITY_SI[quantity])


def _to_unit(values, quantity, unit) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if quantity is None or not unit:
        return v
    scale, offset = conversion(QUANTITY_SI[quantity], unit)
    return v * scale + offset


def _values(result, output: str) -> tuple[np.ndarray, int]:
    frame = result.frame
    if output not in frame.columns:
        raise ReductionError(
            f"the sweep has no output {output!r}",
            source=str(result.path),
            field=f"output '{output}'",
            expected="one of " + ", ".join(result.outputs),
        )
    ok = frame["status"] == OK
    y = pd.to_numeric(frame.loc[ok, output], errors="coerce").to_numpy(dtype=float)
    y = y[np.isfinite(y)]
    n_failed = int((frame["status"] == FAILED).sum())
    return y, n_failed


def exceedance(
    result, output: str, limits: Sequence[float] | None = None, *, conf_level: float = 0.95, failed: str = "exclude"
) -> pd.DataFrame:
    """Probability that ``output`` exceeds each limit (SI units).

    Parameters
    ----------
    result : SweepResult
    output : str
        Output column.
    limits : sequence of float, optional
        Limits in SI units (default: every distinct value of the output, which
        gives the empirical survival function).
    conf_level : float
        Of the Clopper-Pearson interval.
    failed : {"exclude", "exceed"}
        How failed samples count (see the module docstring).

    Returns
    -------
    pandas.DataFrame
        ``limit`` [SI], ``p_exceed``, ``p_low``, ``p_high``, ``exceed`` (count)
        and ``n``; ``attrs`` hold ``output``, ``failed``, ``n_failed``.
    """
    if failed not in ("exclude", "exceed"):
        raise ReductionError(
            f"unknown treatment of failed samples {failed!r}",
            field="parameter 'failed'",
            expected="'exclude' or 'exceed'",
        )
    y, n_failed = _values(result, output)
    if y.size == 0:
        raise ReductionError(
            f"no successful sample has a value of {output!r}",
            source=str(result.path),
            field=f"output '{output}'",
            expected="at least one successful sample",
        )
    ys = np.sort(y)
    lim = np.unique(ys) if limits is None else np.asarray(limits, dtype=float)
    above = ys.size - np.searchsorted(ys, lim, side="right")
    n = ys.size
    if failed == "exceed":
        above = above + n_failed
        n = n + n_failed
    lo, hi = clopper_pearson(above, n, conf_level)
    frame = pd.DataFrame(
        {"limit": lim, "p_exceed": above / n, "p_low": lo, "p_high": hi, "exceed": above.astype(int), "n": int(n)}
    )
    frame.attrs.update(output=output, failed=failed, n_failed=n_failed, conf_level=conf_level)
    return frame


def probability_of_exceeding(result, output: str, limit: float, **kw) -> dict:
    """P(output > limit) (limit in SI) with its interval, as a dict."""
    row = exceedance(result, output, [limit], **kw).iloc[0]
    return {
        "output": output,
        "limit": float(limit),
        "p_exceed": float(row.p_exceed),
        "p_low": float(row.p_low),
        "p_high": float(row.p_high),
        "exceed": int(row.exceed),
        "n": int(row.n),
    }


def exceedance_figure(
    result,
    outputs: str | Sequence[str],
    *,
    limits: dict | None = None,
    unit: str | None = None,
    log_y: bool = False,
    conf_level: float = 0.95,
    failed: str = "exclude",
    title: str | None = None,
):
    """Probability of exceedance against the limit, one curve per output.

    Parameters
    ----------
    outputs : str or list of str
        Output columns of one quantity (they share the x axis).
    limits : dict, optional
        Design limit per output in SI units: drawn as a vertical line labelled
        with P(exceed) at that limit.
    unit : str, optional
        Unit of the x axis (default the display unit of the quantity).
    """
    import plotly.graph_objects as go

    outputs = [outputs] if isinstance(outputs, str) else list(outputs)
    fig = go.Figure()
    palette = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
    quantity, xunit = _column_unit(result, outputs[0], unit)
    for k, out in enumerate(outputs):
        q, _u = _column_unit(result, out, unit or xunit)
        if q != quantity:
            raise ReductionError(
                f"outputs {outputs[0]!r} and {out!r} measure different quantities",
                field="parameter 'outputs'",
                expected="outputs on one axis",
            )
        ex = exceedance(result, out, conf_level=conf_level, failed=failed)
        x = _to_unit(ex["limit"], quantity, xunit)
        colour = palette[k % len(palette)]
        fig.add_trace(
            go.Scatter(
                x=np.concatenate([x, x[::-1]]),
                y=np.concatenate([ex["p_high"], ex["p_low"][::-1]]),
                fill="toself",
                line={"width": 0},
                fillcolor=colour,
                opacity=0.15,
                hoverinfo="skip",
                showlegend=False,
                name=f"{_t(out)} {conf_level:.0%} interval",
            )
        )
        fig.add_trace(
            go.Scatter(
                x=x,
                y=ex["p_exceed"],
                mode="lines",
                line={"shape": "hv", "color": colour},
                name=_t(out),
                hovertemplate="limit %{x:.4g} " + _t(xunit) + "<br>P(exceed) %{y:.4g}<extra></extra>",
            )
        )
        if limits and out in limits:
            p = probability_of_exceeding(result, out, limits[out], conf_level=conf_level, failed=failed)
            xl = float(_to_unit([limits[out]], quantity, xunit)[0])
            fig.add_vline(
                x=xl,
                line={"dash": "dash", "color": colour},
                annotation_text=f"{_t(out)} limit {xl:.4g} {_t(xunit)}: P = {p['p_exceed']:.3g} "
                f"[{p['p_low']:.2g}, {p['p_high']:.2g}]",
            )
    label = "limit" + (f" [{_t(xunit)}]" if xunit else "")
    fig.update_layout(
        title=_t(title or f"{result.spec.title}: probability of exceedance"),
        xaxis_title=label,
        yaxis_title="P(output > limit)",
        template="plotly_white",
        yaxis={"type": "log" if log_y else "linear", "rangemode": "tozero"},
    )
    return fig


def scatter_matrix_figure(
    result,
    columns: Sequence[str] | None = None,
    *,
    color: str | None = None,
    max_points: int = 5000,
    title: str | None = None,
):
    """Scatter matrix of inputs and outputs of the successful samples (display units);
    ``color`` colours the points by one column."""
    import plotly.graph_objects as go

    ok = result.ok
    if columns is None:
        numeric = [
            c
            for c in result.inputs + result.outputs
            if c in ok and pd.api.types.is_numeric_dtype(ok[c]) and ok[c].nunique() > 1
        ]
        columns = numeric[:8]
    missing = [c for c in columns if c not in ok]
    if missing:
        raise ReductionError(
            f"the sweep has no column {missing[0]!r}",
            source=str(result.path),
            expected="one of " + ", ".join(result.inputs + result.outputs),
        )
    if len(ok) == 0:
        raise ReductionError("no successful sample to plot", source=str(result.path))
    ok = ok.iloc[:max_points]
    dims = []
    for c in columns:
        q, u = _column_unit(result, c)
        dims.append(
            {
                "label": _t(c) + (f" [{_t(u)}]" if u else ""),
                "values": _to_unit(pd.to_numeric(ok[c], errors="coerce"), q, u),
            }
        )
    marker = {"size": 4, "opacity": 0.6}
    if color is not None:
        q, u = _column_unit(result, color)
        marker.update(
            color=_to_unit(pd.to_numeric(ok[color], errors="coerce"), q, u),
            colorscale="Viridis",
            showscale=True,
            colorbar={"title": _t(color) + (f" [{_t(u)}]" if u else "")},
        )
    fig = go.Figure(
        go.Splom(
            dimensions=dims,
            marker=marker,
            diagonal_visible=False,
            showupperhalf=False,
            text=[f"sample {i}" for i in ok["sample_id"]],
        )
    )
    fig.update_layout(
        title=_t(title or f"{result.spec.title}: {len(ok)} samples"),
        template="plotly_white",
        height=max(400, 160 * len(columns)),
        width=max(500, 160 * len(columns)),
    )
    return fig


def sensitivity_figure(indices: pd.DataFrame, *, title: str | None = None):
    """Bar chart of sensitivity indices (a frame from :mod:`.sensitivity`)."""
    import plotly.graph_objects as go

    method = indices.attrs.get("method", "sobol")
    pairs = {
        "sobol": [("S1", "S1_conf", "first order S1"), ("ST", "ST_conf", "total ST")],
        "morris": [("mu_star", "mu_star_conf", "mu*"), ("sigma", None, "sigma")],
        "rbd-fast": [("S1", "S1_conf", "first order S1 (RBD-FAST)"), ("pawn", None, "PAWN median")],
    }[method]
    names = [_t(i) for i in indices.index]
    fig = go.Figure()
    for col, conf, label in pairs:
        err = {"type": "data", "array": indices[conf].to_numpy()} if conf else None
        fig.add_trace(go.Bar(x=names, y=indices[col].to_numpy(), error_y=err, name=label))
    out = indices.attrs.get("output", "output")
    fig.update_layout(
        barmode="group",
        template="plotly_white",
        xaxis_title="input",
        yaxis_title={"morris": "elementary effect"}.get(method, "index"),
        title=_t(title or f"{method.capitalize()} sensitivity of {out} ({indices.attrs.get('samples', '?')} samples)"),
    )
    return fig
