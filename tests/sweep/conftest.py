"""Shared spec builders for the sweep tests."""

from __future__ import annotations

import math

import pytest

PI = math.pi


def ishigami_spec(method="sobol", samples=64, seed=7, **sweep):
    """A spec dict sweeping the Ishigami function over its standard domain [-pi, pi]^3."""
    return {
        "sweep": {
            "task": "correlate.sweep.tasks:Ishigami",
            "method": method,
            "samples": samples,
            "seed": seed,
            **sweep,
        },
        "task": {"a": 7.0, "b": 0.1},
        "inputs": {f"x{i}": {"distribution": "uniform", "low": -PI, "high": PI} for i in (1, 2, 3)},
    }


def task_spec(task, inputs, method="monte-carlo", samples=20, seed=1, **sweep):
    return {"sweep": {"task": task, "method": method, "samples": samples, "seed": seed, **sweep}, "inputs": inputs}


@pytest.fixture
def ishigami():
    return ishigami_spec
