"""Cap and lens geometry against closed forms and independent numerical integration."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from correlate.sim.geometry import cap_area, cap_volume, lens, lens_volume


@pytest.mark.parametrize("R,h", [(1.0, 0.1), (0.9, 0.45), (0.5, 0.5), (0.3, 0.55)])
def test_cap_against_integral(R, h):
    # volume of the cap = integral of the disc areas pi (R^2 - z^2) from R - h to R
    v, _ = quad(lambda z: math.pi * (R * R - z * z), R - h, R)
    assert cap_volume(h, R) == pytest.approx(v, rel=1e-12)
    # contact circle radius^2 = R^2 - (R - h)^2
    assert cap_area(h, R) == pytest.approx(math.pi * (R * R - (R - h) ** 2), rel=1e-12)
    # the area is the derivative of the volume (energy-consistent contact force)
    dh = 1e-6
    assert (cap_volume(h + dh, R) - cap_volume(h - dh, R)) / (2 * dh) == pytest.approx(cap_area(h, R), rel=1e-8)


def test_cap_limits():
    assert cap_volume(0.0, 1.0) == 0.0 and cap_area(-0.1, 1.0) == 0.0
    assert cap_volume(2.0, 1.0) == pytest.approx(4 / 3 * math.pi)


@pytest.mark.parametrize("d", [0.3, 1.0, 1.7])
def test_equal_lobes_seed_formulas(d):
    R = 0.9
    h1, _h2, a2, _x1, dx1 = lens(d, R, R)
    # the JPL paper eq. 5: each lobe loses (pi/3)(R - d/2)^2 (2R + d/2)
    assert cap_volume(h1, R) == pytest.approx(math.pi / 3 * (R - d / 2) ** 2 * (2 * R + d / 2), rel=1e-12)
    # corrected eq. 2: F = pi (4R^2 - d^2)(p_m + p_n)/8 = pi a^2 (p_m + p_n) / 2
    pm, pn = 3000.0, 5000.0
    assert math.pi * a2 * (pm * dx1 + pn * (1 - dx1)) == pytest.approx(math.pi * (4 * R * R - d * d) * (pm + pn) / 8)


@pytest.mark.parametrize("d,R1,R2", [(0.42, 0.4, 0.1), (1.0, 0.8, 0.5), (0.35, 0.3, 0.2)])
def test_lens_against_monte_carlo_free_integral(d, R1, R2):
    # independent: integrate the overlap cross-section along the centre line
    def section(z):
        r1 = R1 * R1 - z * z
        r2 = R2 * R2 - (d - z) ** 2
        return math.pi * max(0.0, min(r1, r2)) if r1 > 0 and r2 > 0 else 0.0

    v, _ = quad(section, -R1, R1, points=[(d * d + R1 * R1 - R2 * R2) / (2 * d)], limit=200)
    assert lens_volume(d, R1, R2) == pytest.approx(v, rel=1e-5)
    # d(lens)/dd = -pi a^2
    _h1, _h2, a2, _x1, _dx1 = lens(d, R1, R2)
    e = 1e-6
    dv = (lens_volume(d + e, R1, R2) - lens_volume(d - e, R1, R2)) / (2 * e)
    assert dv == pytest.approx(-math.pi * a2, rel=1e-6)


def test_lens_no_overlap():
    assert lens_volume(1.0, 0.4, 0.5) == 0.0
    assert np.isfinite(lens(0.0, 0.3, 0.3)[2])
