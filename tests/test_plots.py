"""Figure builders shared by the dashboard and the report: units on every axis, residuals, failure map."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from correlate import plots
from correlate.constants import G0
from correlate.data import Channel


def _axes_titles(fig):
    lay = fig.to_plotly_json()["layout"]
    return {
        k: (v.get("title") or {}).get("text")
        for k, v in lay.items()
        if k.startswith(("xaxis", "yaxis")) and isinstance(v, dict)
    }


def _accel(values, t0=0.0, dt=1e-3, name="accel_plate_z"):
    return Channel(name, "acceleration", np.asarray(values, float), dt=dt, t0=t0)


def test_overlay_units_and_residual():
    t = np.arange(100) * 1e-3
    test = _accel(G0 * np.sin(40 * t))
    model = _accel(G0 * np.sin(40 * t) + 0.5 * G0)  # half a g above the test everywhere
    fig = plots.overlay_figure(test, model)
    titles = _axes_titles(fig)
    assert titles["xaxis2"] == "time [ms]"
    assert titles["yaxis"] == "acceleration [g]" and titles["yaxis2"] == "residual [g]"
    data = fig.data
    # curves in g (1 g = 9.80665 m/s^2, ISO 80000-3) and time in ms
    assert np.max(np.asarray(data[0].y, float)) == pytest.approx(
        np.max(np.sin(40 * t)), rel=1e-6
    )  # drawn as float32 (plots._xy)
    assert np.asarray(data[0].x, float)[-1] == pytest.approx(99.0)
    assert np.allclose(np.asarray(data[2].y, float), 0.5, rtol=1e-6)  # float32


def test_residual_only_where_both_exist():
    test = _accel(np.zeros(50), t0=-0.01)  # -10 ms .. 39 ms
    model = _accel(np.ones(20), t0=0.0)  # 0 .. 19 ms
    t, r = plots.residual(test, model)
    assert t[0] == pytest.approx(0.0) and t[-1] == pytest.approx(0.019)
    assert np.all(r == 1.0)


def test_temperature_residual_has_no_offset():
    a = Channel("Tgas1", "temperature", np.full(10, 300.0), dt=1e-3)
    b = Channel("Tgas1", "temperature", np.full(10, 310.0), dt=1e-3)
    fig = plots.overlay_figure(a, b)
    assert np.allclose(np.asarray(fig.data[2].y, float), 10.0)  # 10 K difference


def test_channels_figure_two_quantities_two_axes():
    p = Channel("P1", "pressure", np.full(5, 1e5), dt=1e-3)
    f = Channel("F1", "force", np.full(5, 10.0), dt=1e-3)
    titles = _axes_titles(plots.channels_figure([p, f], window=(0.0, 0.004)))
    assert titles == {"xaxis": "time [ms]", "yaxis": "pressure [kPa]", "yaxis2": "force [N]"}


def test_failure_map_layout():
    idx = pd.MultiIndex.from_tuples(
        [("r1", "P1", "whole"), ("r1", "P1", "compression"), ("r2", "F1", "whole")], names=["run", "channel", "phase"]
    )
    m = pd.DataFrame({"iso_rating": [0.9, 0.4, 0.7]}, index=idx)
    fig = plots.failure_map_figure(m, metric="iso_rating")
    heat = fig.data[0]
    assert list(heat.y) == ["r1 / P1", "r2 / F1"] and list(heat.x) == ["whole", "compression"]
    z = np.asarray(heat.z, float)
    assert z[0, 0] == 0.9 and z[0, 1] == 0.4 and z[1, 0] == 0.7 and np.isnan(z[1, 1])
    assert all("[" in t for t in _axes_titles(fig).values())


def test_ladder_figure():
    steps = [{"label": "baseline", "error": 4.0}, {"label": "+ leakage", "error": 1.5, "validation": 1.7}]
    fig = plots.ladder_figure(steps, error_unit="1")
    assert list(fig.data[0].y) == [4.0, 1.5] and list(fig.data[1].y) == [None, 1.7]
    assert _axes_titles(fig) == {"xaxis": "ladder step [-]", "yaxis": "error [1]"}


def test_names_from_files_are_escaped():
    ch = Channel("<b>x</b>", "pressure", np.ones(3), dt=1e-3)
    fig = plots.channels_figure([ch], title="<i>t</i>")
    assert fig.data[0].name == "&lt;b&gt;x&lt;/b&gt;" and fig.layout.title.text == "&lt;i&gt;t&lt;/i&gt;"


def test_decimate_keeps_extremes_and_bounds_the_size():
    """A long trace is cut to at most MAX_POINTS points with its global min and max kept."""
    from correlate import plots

    t = np.linspace(0.0, 1.0, 200_001)
    y = np.sin(2 * np.pi * 7 * t) + 0.1 * np.cos(2 * np.pi * 3000 * t)
    td, yd = plots.decimate(t, y, 4000)
    assert td.size <= 4002 and td[0] == t[0] and td[-1] == t[-1]
    assert yd.max() == y.max() and yd.min() == y.min()
    assert np.all(np.diff(td) > 0)
    short_t, _short_y = plots.decimate(t[:100], y[:100], 4000)
    assert short_t.size == 100


def test_candidate_figure_draws_test_current_and_candidate():
    from correlate import plots
    from correlate.data import Channel

    t = np.linspace(0, 0.1, 1001)
    test = Channel("P1", "pressure", 1e5 + 1e4 * np.sin(30 * t), dt=1e-4, t0=0.0)
    now = test.with_values(test.values + 500.0)
    cand = test.with_values(test.values + 100.0)
    fig = plots.candidate_figure(test, now, cand, candidate_label="+ heat_loss")
    names = [d.name for d in fig.data]
    assert names[:2] == ["test", "current model"] and "+ heat_loss" in names
    # residuals (model - test) in kPa: 0.5 and 0.1 kPa
    res = [np.asarray(d.y, float) for d in fig.data if d.name.endswith("- test")]
    assert np.allclose(res[0], 0.5, rtol=1e-5) and np.allclose(res[1], 0.1, rtol=1e-4)
