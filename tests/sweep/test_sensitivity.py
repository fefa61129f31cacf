"""Global sensitivity against functions whose indices are known in closed form."""

from __future__ import annotations

import pytest

from correlate.errors import ReductionError
from correlate.sweep import Ishigami, SerialExecutor, run_sweep, sensitivity_figure

from .conftest import ishigami_spec, task_spec


class Linear:
    """y = 1 x1 + 2 x2 + 0 x3: for independent inputs of equal variance the
    first-order indices are a_i^2 / sum a^2 = (1/5, 4/5, 0), with no interaction."""

    def __call__(self, inputs, seed):
        return {"y": inputs["x1"] + 2.0 * inputs["x2"] + 0.0 * inputs["x3"]}


def _linear_inputs(low=0.0, high=3.0):
    return {f"x{i}": {"distribution": "uniform", "low": low, "high": high} for i in (1, 2, 3)}


def test_sobol_recovers_the_ishigami_indices(tmp_path):
    res = run_sweep(
        ishigami_spec(method="sobol", samples=4096, seed=42),
        out=tmp_path / "r",
        executor=SerialExecutor(),
        batch_size=4096,
    )
    idx = res.sobol("y")
    exact = Ishigami(7.0, 0.1).indices()
    # analytic values quoted in the literature for a = 7, b = 0.1
    assert exact["S1"] == pytest.approx({"x1": 0.3139, "x2": 0.4424, "x3": 0.0}, abs=1e-4)
    assert exact["ST"] == pytest.approx({"x1": 0.5576, "x2": 0.4424, "x3": 0.2437}, abs=1e-4)
    for name in ("x1", "x2", "x3"):
        assert idx.loc[name, "S1"] == pytest.approx(exact["S1"][name], abs=0.02)
        assert idx.loc[name, "ST"] == pytest.approx(exact["ST"][name], abs=0.02)
    assert (idx["S1_conf"] > 0).all() and (idx["ST_conf"] > 0).all()
    fig = sensitivity_figure(idx)
    assert [t.name for t in fig.data] == ["first order S1", "total ST"]


def test_sobol_needs_every_sample(tmp_path):
    spec = ishigami_spec(method="sobol", samples=16)
    res = run_sweep(spec, out=tmp_path / "r", executor=SerialExecutor(), limit=30)
    with pytest.raises(ReductionError, match="50 of 80 samples have no value"):
        res.sobol("y")


def test_sobol_refuses_another_design(tmp_path):
    res = run_sweep(ishigami_spec(method="monte-carlo", samples=16), out=tmp_path / "r", executor=SerialExecutor())
    with pytest.raises(ReductionError, match="method = 'sobol'"):
        res.sobol("y")
    with pytest.raises(ReductionError, match="no output 'z'"):
        res.sensitivity("z")


def test_morris_elementary_effects_of_a_linear_function(tmp_path):
    # the elementary effect of x_i is a_i times the change of x_i per unit coordinate (high - low = 3)
    spec = task_spec("correlate.sweep.tasks:Ishigami", _linear_inputs(), method="morris", samples=20, seed=3)
    res = run_sweep(spec, out=tmp_path / "r", executor=SerialExecutor(), task=Linear())
    idx = res.morris("y")
    assert idx.loc["x1", "mu_star"] == pytest.approx(3.0, rel=1e-9)
    assert idx.loc["x2", "mu_star"] == pytest.approx(6.0, rel=1e-9)
    assert idx.loc["x3", "mu_star"] == pytest.approx(0.0, abs=1e-12)
    assert idx["sigma"].max() == pytest.approx(0.0, abs=1e-9)  # linear: the same effect everywhere


def test_given_data_indices_from_a_latin_hypercube(tmp_path):
    spec = task_spec("correlate.sweep.tasks:Ishigami", _linear_inputs(), method="latin-hypercube", samples=1000, seed=8)
    res = run_sweep(spec, out=tmp_path / "r", executor=SerialExecutor(), task=Linear(), batch_size=1000)
    idx = res.sensitivity("y")
    assert idx.attrs["method"] == "rbd-fast"
    assert idx["S1"].to_dict() == pytest.approx({"x1": 0.2, "x2": 0.8, "x3": 0.0}, abs=0.05)
    assert idx.loc["x3", "pawn"] < idx.loc["x1", "pawn"] < idx.loc["x2", "pawn"]
