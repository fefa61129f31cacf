"""Rock fields: reproducible from the seed, right number and sizes of rocks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from correlate.errors import ParameterError
from correlate.sweep.rocks import RockField, golombek_rapp_q


def field(**kw):
    base = {
        "density": 0.2,
        "diameter": {"distribution": "lognormal", "median": 0.3, "sigma": 0.5},
        "min_diameter": 0.1,
        "max_diameter": 1.0,
        "area": (20.0, 10.0),
    }
    base.update(kw)
    return RockField.model_validate(base)


def test_same_seed_same_rocks_other_seed_other_rocks():
    f = field()
    assert f.generate(123) == f.generate(123)
    assert f.generate(123) != f.generate(124)


def test_rocks_lie_in_the_area_with_diameters_in_range():
    f = field(center=(5.0, 0.0))
    rocks = [r for s in range(20) for r in f.generate(s)]
    x = np.array([r["x"] for r in rocks])
    y = np.array([r["y"] for r in rocks])
    d = 2 * np.array([r["radius"] for r in rocks])
    assert x.min() >= -5.0 and x.max() <= 15.0
    assert y.min() >= -5.0 and y.max() <= 5.0
    assert d.min() >= 0.1 and d.max() <= 1.0


def test_count_is_poisson_with_mean_density_times_area():
    f = field(density=0.05)
    counts = np.array([len(f.generate(s)) for s in range(400)])
    mean = 0.05 * 200.0
    # mean of 400 Poisson(10) counts: standard error sqrt(10/400)
    assert abs(counts.mean() - mean) < 4 * math.sqrt(mean / 400)
    assert abs(counts.var(ddof=1) - mean) < 0.3 * mean  # Poisson: variance = mean


def test_lengths_in_the_spec_unit():
    # density stays per square metre; area and diameters are read in cm
    rocks = field(
        unit="cm",
        area=(2000.0, 1000.0),
        min_diameter=10.0,
        max_diameter=100.0,
        diameter={"distribution": "lognormal", "median": 30.0, "sigma": 0.5},
    ).generate(3)
    d = 2 * np.array([r["radius"] for r in rocks])
    assert len(rocks) > 10
    assert d.min() >= 0.1 and d.max() <= 1.0
    assert max(abs(r["x"]) for r in rocks) <= 10.0


def test_golombek_rapp_covers_the_model_area_fraction():
    # F_k(D) = k exp(-q D): rocks with D in [a, b] cover k (exp(-q a) - exp(-q b)) of the ground
    k, a, b = 0.15, 0.1, 2.0
    f = RockField.model_validate(
        {"model": "golombek-rapp", "abundance": k, "min_diameter": a, "max_diameter": b, "area": (30.0, 30.0)}
    )
    q = golombek_rapp_q(k)
    expected = k * (math.exp(-q * a) - math.exp(-q * b))
    covered = []
    for s in range(60):
        rocks = f.generate(s)
        covered.append(sum(math.pi * r["radius"] ** 2 for r in rocks) / 900.0)
    covered = np.array(covered)
    assert abs(covered.mean() - expected) < 4 * covered.std(ddof=1) / math.sqrt(covered.size)


def test_varied_density_comes_from_the_sample_values():
    f = field(density={"distribution": "uniform", "low": 0.0, "high": 1.0})
    assert list(f.varied()) == ["rocks.density"]
    assert f.generate(5, {"rocks.density": 0.0}) == []
    assert len(f.generate(5, {"rocks.density": 0.5})) > 0


def test_absurd_density_is_refused():
    with pytest.raises(ParameterError, match="rocks"):
        field(density=1e4, area=(100.0, 100.0)).generate(1)
