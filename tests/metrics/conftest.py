"""Shared curves and runs of the metrics tests."""

from __future__ import annotations

import numpy as np
import pytest

from correlate.synthetic import AnalyticDrop

#: A "test" and a "model" parameter set of the analytic drop (two different pulses).
TEST_PARAMS = dict(
    v_impact=13.5, contact_duration=0.040, restitution=0.5, p0=8.1e3, p_peak=11.0e3, f0=400.0, f_peak=520.0
)
MODEL_PARAMS = dict(
    v_impact=13.5, contact_duration=0.044, restitution=0.6, p0=8.1e3, p_peak=11.4e3, f0=420.0, f_peak=600.0
)


@pytest.fixture
def test_drop():
    return AnalyticDrop(**TEST_PARAMS)


@pytest.fixture
def model_drop():
    return AnalyticDrop(**MODEL_PARAMS)


def whole_periods(n_per_period: int = 1000, periods: int = 2):
    """t over whole periods of sin(2 pi t), endpoint excluded (the sample mean is then exact)."""
    return np.arange(n_per_period * periods) / n_per_period
