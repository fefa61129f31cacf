"""Noise correlation time from noise-only segments (the pre-trigger) - targets.noise_correlation_time."""

import numpy as np
import pytest

from correlate.calibrate.targets import noise_correlation_time
from correlate.errors import ComparisonError
from correlate.reduce.filters import cfc_filter


def _long_run_tau(y: np.ndarray, lags: int = 60) -> float:
    # independent check: sum of the sample autocorrelation of a long record over all lags
    y = y - y.mean()
    v = float(y @ y)
    return 1.0 + 2.0 * sum(float(y[:-k] @ y[k:]) / v for k in range(1, lags))


def test_white_noise_has_tau_one():
    rng = np.random.default_rng(0)
    tau, rho1 = noise_correlation_time([rng.standard_normal(200) for _ in range(3)])
    assert 0.6 < tau < 1.6 and abs(rho1) < 0.2


def test_cfc600_filtered_noise_matches_the_long_record():
    rng = np.random.default_rng(1)
    truth = _long_run_tau(cfc_filter(rng.standard_normal(400_000), 600, dt=1e-4))
    # three pre-trigger windows of 180 samples, as in the drop campaigns
    segs = [cfc_filter(rng.standard_normal(2000), 600, dt=1e-4)[5:185] for _ in range(3)]
    tau, rho1 = noise_correlation_time(segs)
    assert 0.5 * truth < tau < 1.6 * truth, (tau, truth)
    assert rho1 > 0.8  # strongly correlated from sample to sample, yet tau is only ~5


def test_stride_thins_the_correlation():
    rng = np.random.default_rng(2)
    segs = [cfc_filter(rng.standard_normal(2000), 600, dt=1e-4)[5:400] for _ in range(3)]
    tau1, _ = noise_correlation_time(segs)
    tau10, _ = noise_correlation_time(segs, stride=10)
    assert tau10 < 0.5 * tau1 and tau10 < 1.6


def test_too_few_samples_is_an_error():
    with pytest.raises(ComparisonError):
        noise_correlation_time([np.arange(5.0)])
