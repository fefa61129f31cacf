"""CORA with the CORAplus 4 defaults of metrics.md sec. 4 (hand-checked cases)."""

from __future__ import annotations

import numpy as np
import pytest

from correlate.errors import ParameterError
from correlate.metrics.cora import CORAParameters, cora
from correlate.metrics.iso18571 import corridor


def _pulse(n=201, centre=100.0, width=8.0):
    k = np.arange(n, dtype=float)
    return np.exp(-(((k - centre) / width) ** 2))


def test_identity():
    x = _pulse()
    r = cora(x, x)
    assert (r.corridor, r.progression, r.size, r.phase, r.rating) == (1.0, 1.0, 1.0, 1.0, 1.0)


def test_scaled_curve_hand_case():
    """c = 1.2 x: the uncentred cross-correlation is 1 at d* = 0, so E_V = 1 and
    E_P = 1; E_G = Ix / Iy = 1 / 1.44; Z as the ISO corridor.
    CORA = 0.5 Z + 0.5 (0.5 + 0.25 / 1.44 + 0.25)."""
    x = _pulse()
    r = cora(x, 1.2 * x)
    assert r.shift == 0
    assert r.progression == pytest.approx(1.0)
    assert r.size == pytest.approx(1 / 1.44)
    z = corridor(x, 1.2 * x)
    assert r.rating == pytest.approx(0.5 * z + 0.5 * (0.5 + 0.25 / 1.44 + 0.25))


@pytest.mark.parametrize("d,expected", [(1, 1.0), (2, 1.0), (13, (24 - 13) / 22), (24, 0.0), (30, 0.0)])
def test_shifted_pulse_phase_part(d, expected):
    """A compact pulse delayed by d samples, N = 201, interval N - 1 = 200:
    D_MIN T = 2, D_MAX T = 24 samples.  K(d) = 1 and E_G = 1 at the delay;
    E_P = 1 up to 2 samples, 0 from 24, linear between: (24 - d) / 22."""
    x = _pulse()
    y = np.concatenate((np.zeros(d), x[:-d]))
    r = cora(x, y)
    assert r.shift == d
    assert r.xcorr == pytest.approx(1.0, abs=1e-9)
    assert r.size == pytest.approx(1.0, abs=1e-9)
    assert r.phase == pytest.approx(expected)


def test_progression_exponent():
    """E_V = (0.5 (K + 1))^10 with K the normalised cross-correlation: an
    orthogonal pair (sin, cos over whole periods, no shift allowed) has K = 0
    and E_V = 0.5^10."""
    k = np.arange(400)
    x, y = np.sin(2 * np.pi * k / 100), np.cos(2 * np.pi * k / 100)
    r = cora(x, y, CORAParameters(overlap_min=1.0))
    assert r.xcorr == pytest.approx(0.0, abs=1e-12)
    assert r.progression == pytest.approx(0.5**10)


def test_size_part_symmetric():
    x = _pulse()
    assert cora(x, 2 * x).size == pytest.approx(cora(2 * x, x).size)


def test_zero_curves_defined():
    z = np.zeros(100)
    r = cora(z, z)
    assert r.rating == 1.0
    r = cora(z, np.ones(100))
    assert (r.xcorr, r.size) == (0.0, 0.0)
    assert np.isfinite(r.rating)


def test_bad_parameters():
    with pytest.raises(ParameterError):
        CORAParameters(d_min=0.2, d_max=0.1)
    with pytest.raises(ParameterError):
        CORAParameters(g_v=0.9)
