"""The reconstructed motion of the impact body: the accelerometer's remaining zero offset is fitted to
the stroke with the impact speed and the start position, so the contact starts where it did."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from correlate.discover.balances import _motion


def _drop(b: float, seed: int = 5):
    """A plate moving down at 6 m/s onto a stop that decelerates it as a half sine (peak 400 m/s^2 for
    40 ms), then in free flight: the exact motion, the accelerometer's specific force with an offset
    ``-b`` left in it (white noise 0.5 m/s^2) and a string potentiometer with 0.3 mm noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 0.15, 1e-4)
    g, v0, a0, T = -9.80665, -6.0, 400.0, 0.04
    w = np.pi / T
    on = t < T
    # contact force (up) per unit mass: a0 sin(w t) while in contact; specific force = that
    sf = np.where(on, a0 * np.sin(w * t), 0.0)
    # exact integrals of sf + g: velocity and position
    v_on = v0 + g * t + a0 / w * (1.0 - np.cos(w * t))
    s_on = v0 * t + 0.5 * g * t**2 + a0 / w * (t - np.sin(w * t) / w)
    vT = v0 + g * T + 2.0 * a0 / w
    sT = v0 * T + 0.5 * g * T**2 + a0 / w * T
    tau = t - T
    vel = np.where(on, v_on, vT + g * tau)
    pos = np.where(on, s_on, sT + vT * tau + 0.5 * g * tau**2)
    measured = sf - b + 0.5 * rng.standard_normal(t.size)
    stroke = pos + 3e-4 * rng.standard_normal(t.size)
    return t, g, measured, stroke, vel, pos


@pytest.mark.parametrize("b", [0.0, 0.7, -0.5])
def test_the_accelerometer_offset_is_fitted_to_the_stroke(b):
    t, g, measured, stroke, vel, pos = _drop(b)
    v, s, offset = _motion(measured, g, t, -5.0, stroke)
    # the offset the reduction left, recovered from the stroke; the bounds are 4 standard errors (200
    # noise draws: 0.019 m/s^2 on the offset from the doubly integrated accelerometer noise, 27 um at
    # contact, a largest error along the run of 30 um (median) in position and 1.6 mm/s in velocity)
    assert offset == pytest.approx(b, abs=0.08)
    assert abs(s[0] - pos[0]) < 1.2e-4
    assert np.max(np.abs(s - pos)) < 1.5e-4
    assert np.max(np.abs(v - vel)) < 6e-3


def test_a_line_alone_misplaces_the_contact_by_the_offsets_parabola():
    # the cause of blind040's false discovery: b t^2 / 2 fitted by a line leaves b T^2 / 12 at t = 0
    t, g, measured, stroke, _, pos = _drop(0.7)
    dv = cumulative_trapezoid(measured + g, t, initial=0.0)
    ds = cumulative_trapezoid(dv, t, initial=0.0)
    X = np.column_stack([np.ones_like(t), t])
    (s0, _), *_ = np.linalg.lstsq(X, stroke - ds, rcond=None)
    T = t[-1]
    expected = 0.7 * T**2 / 12.0  # the parabola's misfit at the start of the window [m]
    assert abs(abs(s0 - pos[0]) - expected) < 0.2 * expected
    _, s, _ = _motion(measured, g, t, -5.0, stroke)
    assert abs(s[0] - pos[0]) < 0.1 * expected  # 0.13 mm: 5 standard errors of the fit
