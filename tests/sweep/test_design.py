"""Designs: sizes, determinism, per-sample seeds, distributions and units."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from correlate.sweep import build_design, parse_spec, sample_seed

from .conftest import ishigami_spec, task_spec

T = "correlate.sweep.tasks:Ishigami"


def design(spec):
    return build_design(parse_spec(spec))


@pytest.mark.parametrize(
    "method,samples,expected",
    [
        ("monte-carlo", 50, 50),
        ("latin-hypercube", 50, 50),
        ("sobol", 64, 64 * (3 + 2)),  # Saltelli without second order: N (D + 2)
        ("morris", 10, 10 * (3 + 1)),  # Morris: r (D + 1)
    ],
)
def test_design_sizes(method, samples, expected):
    d = design(ishigami_spec(method=method, samples=samples))
    assert len(d) == expected
    assert d.frame["sample_id"].tolist() == list(range(expected))


def test_sobol_second_order_size():
    spec = ishigami_spec(method="sobol", samples=32)
    spec["sweep"]["sobol"] = {"second_order": True}
    assert len(design(spec)) == 32 * (2 * 3 + 2)


def test_same_seed_same_design_other_seed_other_design():
    a = design(ishigami_spec(method="latin-hypercube", samples=40, seed=5)).frame
    b = design(ishigami_spec(method="latin-hypercube", samples=40, seed=5)).frame
    c = design(ishigami_spec(method="latin-hypercube", samples=40, seed=6)).frame
    pd.testing.assert_frame_equal(a, b)
    assert not np.allclose(a["x1"], c["x1"])
    assert not (a["seed"] == c["seed"]).any()


def test_sample_seed_depends_on_master_and_index_only():
    d = design(ishigami_spec(method="monte-carlo", samples=30, seed=11)).frame
    # the same seeds from SeedSequence directly, computed independently of the design
    for i in (0, 7, 29):
        ss = np.random.SeedSequence(11, spawn_key=(0, i))
        assert d["seed"][i] == int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        assert sample_seed(11, i) == d["seed"][i]
    assert d["seed"].nunique() == 30
    assert (d["seed"] >= 0).all()


def test_latin_hypercube_has_one_point_per_stratum():
    d = design(ishigami_spec(method="latin-hypercube", samples=25))
    strata = np.floor(d.unit * 25).astype(int)
    for j in range(3):
        assert sorted(strata[:, j]) == list(range(25))


def test_values_follow_their_distribution():
    n = 4000
    inputs = {
        "n": {"distribution": "normal", "mean": 5.0, "std": 2.0},
        "t": {"distribution": "truncated-normal", "mean": 0.0, "std": 1.0, "low": -0.5, "high": 2.0},
        "l": {"distribution": "lognormal", "median": 3.0, "sigma": 0.4},
        "c": {"distribution": "choice", "values": [1.0, 2.0, 3.0], "weights": [1, 2, 1]},
        "s": {"distribution": "choice", "values": ["soft", "hard"]},
    }
    f = design(task_spec(T, inputs, method="monte-carlo", samples=n, seed=2)).frame
    # means within 4 standard errors (central limit theorem)
    assert abs(f["n"].mean() - 5.0) < 4 * 2.0 / math.sqrt(n)
    assert f["t"].between(-0.5, 2.0).all()
    tn = stats.truncnorm(-0.5, 2.0)
    assert abs(f["t"].mean() - tn.mean()) < 4 * tn.std() / math.sqrt(n)
    assert abs(np.median(np.log(f["l"])) - math.log(3.0)) < 4 * 0.4 * 1.2533 / math.sqrt(n)
    share = (f["c"] == 2.0).mean()
    assert abs(share - 0.5) < 4 * math.sqrt(0.25 / n)
    assert set(f["c"]) == {1.0, 2.0, 3.0}
    assert set(f["s"]) == {"soft", "hard"}
    # the whole sample passes a Kolmogorov-Smirnov test against the normal
    assert stats.kstest(f["n"], stats.norm(5.0, 2.0).cdf).pvalue > 1e-3


def test_units_are_converted_to_si():
    inputs = {
        "angle": {"distribution": "uniform", "low": 0.0, "high": 90.0, "unit": "deg"},
        "p": {"distribution": "normal", "mean": 1.0, "std": 0.1, "unit": "psi"},
    }
    f = design(task_spec(T, inputs, samples=500)).frame
    assert f["angle"].max() <= math.pi / 2 and f["angle"].min() >= 0.0
    assert f["angle"].max() > 0.95 * math.pi / 2
    assert abs(f["p"].mean() - 6894.757) < 4 * 689.4757 / math.sqrt(500)


def test_grid_is_crossed_with_the_random_points():
    inputs = {
        "v": {"distribution": "uniform", "low": 1.0, "high": 2.0},
        "incline": {"distribution": "grid", "values": [0.0, 30.0, 60.0], "unit": "deg"},
        "mu": {"distribution": "grid", "start": 0.2, "stop": 0.8, "num": 2},
    }
    d = design(task_spec(T, inputs, samples=5))
    f = d.frame
    assert len(f) == 5 * 3 * 2
    assert sorted(set(np.round(np.degrees(f["incline"]), 9))) == [0.0, 30.0, 60.0]
    assert sorted(set(f["mu"])) == [0.2, 0.8]
    # common random numbers: every grid point sees the same five values of v
    groups = f.groupby(["incline", "mu"])["v"].apply(list)
    assert all(g == groups.iloc[0] for g in groups)


def test_grid_method_is_the_full_factorial():
    inputs = {
        "a": {"distribution": "grid", "values": [1.0, 2.0]},
        "b": {"distribution": "grid", "values": ["x", "y", "z"]},
    }
    f = design(task_spec(T, inputs, method="grid", samples=1)).frame
    assert sorted(zip(f["a"], f["b"])) == sorted((a, b) for a in (1.0, 2.0) for b in "xyz")


def test_morris_cuts_unbounded_tails_and_keeps_bounded_ranges():
    inputs = {
        "u": {"distribution": "uniform", "low": 0.0, "high": 10.0},
        "n": {"distribution": "normal", "mean": 0.0, "std": 1.0},
    }
    spec = task_spec(T, inputs, method="morris", samples=20)
    spec["sweep"]["morris"] = {"levels": 4, "tail": 0.01}
    f = design(spec).frame
    assert sorted(set(np.round(f["u"], 9))) == pytest.approx([0.0, 10 / 3, 20 / 3, 10.0])
    assert np.isfinite(f["n"]).all()
    assert f["n"].max() == pytest.approx(stats.norm.ppf(0.99))
