"""Contact geometry of spherical lobes (the JPL paper, docs/physics.md sec. 1, corrected).

All functions are numba-compiled and also callable from Python.  Lengths [m],
areas [m^2], volumes [m^3].

- Lobe of radius R against a plane, penetration (stroke) ``h = R - d``:
  spherical cap ``V = pi h^2 (3R - h) / 3`` and contact (intersection circle)
  area ``A = pi h (2R - h)``; ``dV/dh = A`` so that the pressure force
  ``p_gauge A`` does exactly the work ``p_gauge dV`` (energy-consistent).
- Two spheres of radii R1, R2 at centre distance d < R1 + R2: the
  intersection circle lies at ``x1 = (d^2 + R1^2 - R2^2) / (2 d)`` from centre 1
  with radius ``a^2 = R1^2 - x1^2``; each sphere loses the cap beyond that
  plane.  For R1 = R2 = R each loses ``(pi/3)(R - d/2)^2 (2R + d/2)`` (the JPL paper
  eq. 5) and the contact force is ``pi (4R^2 - d^2)(p_m + p_n) / 8`` (eq. 2 with
  the lost factor 4 restored).
"""

from __future__ import annotations

import math

from numba import njit

PI = math.pi


@njit(cache=True, error_model="numpy")
def cap_volume(h, R):
    """Volume [m^3] of a spherical cap of height ``h`` [m] of a sphere of radius ``R`` [m]."""
    if h <= 0.0:
        return 0.0
    if h >= 2.0 * R:
        return 4.0 / 3.0 * PI * R**3
    return PI * h * h * (3.0 * R - h) / 3.0


@njit(cache=True, error_model="numpy")
def cap_area(h, R):
    """Base-circle area [m^2] of a spherical cap of height ``h``: ``pi h (2R - h)``."""
    if h <= 0.0 or h >= 2.0 * R:
        return 0.0
    return PI * h * (2.0 * R - h)


@njit(cache=True, error_model="numpy")
def lens(d, R1, R2):
    """Intersection of two spheres at centre distance ``d``.

    Returns
    -------
    h1, h2 : float
        Cap heights [m] cut off each sphere by the intersection plane.
    a2 : float
        Squared radius [m^2] of the intersection circle.
    x1 : float
        Distance [m] of the intersection plane from centre 1.
    dx1 : float
        d x1 / d d (share of the approach taken by sphere 1).
    """
    if d >= R1 + R2 or d <= 1e-12:
        return 0.0, 0.0, 0.0, 0.5 * d, 0.5
    x1 = (d * d + R1 * R1 - R2 * R2) / (2.0 * d)
    # one sphere inside the other: clip the plane to the smaller sphere
    if x1 > R1:
        x1 = R1
    if x1 < -R1:
        x1 = -R1
    a2 = R1 * R1 - x1 * x1
    if a2 < 0.0:
        a2 = 0.0
    h1 = R1 - x1
    h2 = R2 - (d - x1)
    if h2 < 0.0:
        h2 = 0.0
    dx1 = 0.5 - (R1 * R1 - R2 * R2) / (2.0 * d * d)
    return h1, h2, a2, x1, dx1


@njit(cache=True, error_model="numpy")
def lens_volume(d, R1, R2):
    """Volume [m^3] of the intersection of two spheres (the sum of both caps)."""
    h1, h2, _a2, _x1, _dx1 = lens(d, R1, R2)
    return cap_volume(h1, R1) + cap_volume(h2, R2)
