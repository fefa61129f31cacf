"""Exceedance probabilities, their exact binomial intervals, and the figures."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binomtest

from correlate.errors import ReductionError
from correlate.sweep import (
    SerialExecutor,
    exceedance,
    exceedance_figure,
    probability_of_exceeding,
    run_sweep,
    scatter_matrix_figure,
)
from correlate.sweep.envelope import clopper_pearson

from .conftest import task_spec


class Pulse:
    """Returns a 'peak acceleration' equal to the input x [m/s^2]; fails for x > 95."""

    def __call__(self, inputs, seed):
        if inputs["x"] > 95.0:
            raise RuntimeError("diverged")
        return {"peak_accel": inputs["x"]}


@pytest.fixture
def result(tmp_path):
    spec = task_spec(
        "correlate.sweep.tasks:Ishigami",
        {"x": {"distribution": "uniform", "low": 0.0, "high": 100.0, "unit": "m/s^2"}},
        method="latin-hypercube",
        samples=400,
        seed=2,
    )
    spec["outputs"] = [{"name": "peak_accel", "feature": "scalar", "scalar": "unused", "quantity": "acceleration"}]
    return run_sweep(spec, out=tmp_path / "r", executor=SerialExecutor(), task=Pulse(), batch_size=400)


def test_clopper_pearson_matches_scipy_exact_interval():
    for k, n in [(0, 50), (3, 50), (25, 50), (50, 50), (1, 1000)]:
        lo, hi = clopper_pearson(k, n, 0.95)
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        assert float(lo) == pytest.approx(ci.low, abs=1e-12)
        assert float(hi) == pytest.approx(ci.high, abs=1e-12)


def test_exceedance_of_a_uniform_output(result):
    ok = result.ok["peak_accel"].to_numpy()
    assert len(ok) == 380  # Latin hypercube: exactly 20 of 400 strata lie above 95
    ex = exceedance(result, "peak_accel", [10.0, 50.0, 90.0])
    counts = [(ok > L).sum() for L in (10.0, 50.0, 90.0)]
    assert ex["exceed"].tolist() == counts
    assert ex["p_exceed"].tolist() == pytest.approx([c / 380 for c in counts])
    # P(X > L | X <= 95) for X uniform on [0, 100] lies inside every interval
    for L, lo, hi in zip(ex["limit"], ex["p_low"], ex["p_high"]):
        assert lo <= (95.0 - L) / 95.0 <= hi
    assert ex.attrs["n_failed"] == 20


def test_failed_samples_can_count_as_exceeding(result):
    p = probability_of_exceeding(result, "peak_accel", 99.0, failed="exceed")
    assert p["exceed"] == 20 and p["n"] == 400
    assert probability_of_exceeding(result, "peak_accel", 99.0)["exceed"] == 0


def test_default_limits_give_the_empirical_survival_function(result):
    ex = exceedance(result, "peak_accel")
    assert np.all(np.diff(ex["limit"]) > 0)
    assert np.all(np.diff(ex["p_exceed"]) <= 0)
    assert ex["p_exceed"].iloc[-1] == 0.0


def test_exceedance_figure_in_display_units(result):
    fig = exceedance_figure(result, "peak_accel", limits={"peak_accel": 9.80665 * 5})
    assert fig.layout.xaxis.title.text == "limit [g]"
    curve = fig.data[1]
    assert max(curve.x) == pytest.approx(result.ok["peak_accel"].max() / 9.80665)
    assert "P = " in fig.layout.annotations[0].text


def test_scatter_matrix_of_inputs_and_outputs(result):
    fig = scatter_matrix_figure(result, color="peak_accel")
    labels = [d.label for d in fig.data[0].dimensions]
    assert labels == ["x [m/s^2]", "peak_accel [g]"]
    with pytest.raises(ReductionError, match="no column"):
        scatter_matrix_figure(result, ["nope"])


def test_unknown_output_is_a_clear_error(result):
    with pytest.raises(ReductionError, match="no output 'stroke'"):
        exceedance(result, "stroke")
