"""Compressible flow through an orifice or vent (docs/physics.md sec. 2).

Upstream state (p_u, T_u, rho_u), downstream pressure p_d,
``Q = max(p_d / p_u, Q_crit)`` with ``Q_crit = (2 / (g + 1))^(g / (g - 1))``::

    mdot = Cd A sqrt(2 g / (g - 1) p_u rho_u) Q^(1/g) sqrt(1 - Q^((g - 1)/g))

which is the sonic/subsonic pair of the JPL paper eqs. 3-4 in one expression.
Flow runs from the higher to the lower pressure (both directions).

The square root has an infinite slope at equal pressures, which would make the
equations non-Lipschitz when two chambers equalise.  Below
``x0 = 1e-6`` of its argument the square root is replaced by the C1 quadratic
``(3/2) x / sqrt(x0) - (1/2) x^2 / x0^(3/2)`` (same value and slope at x0);
this changes the flow only when the pressures differ by less than about
``3.5e-6`` of their value.
"""

from __future__ import annotations

import math

from numba import njit

SQRT_X0 = 1e-6  # regularisation threshold of the square-root argument


@njit(cache=True, error_model="numpy")
def _soft_sqrt(x):
    if x >= SQRT_X0:
        return math.sqrt(x)
    if x <= 0.0:
        return 0.0
    s0 = math.sqrt(SQRT_X0)
    return 1.5 * x / s0 - 0.5 * x * x / (SQRT_X0 * s0)


@njit(cache=True, error_model="numpy")
def critical_ratio(g):
    """Critical (choking) pressure ratio ``(2 / (g + 1))^(g / (g - 1))`` of a gas with heat-capacity ratio ``g``."""
    return (2.0 / (g + 1.0)) ** (g / (g - 1.0))


@njit(cache=True, error_model="numpy")
def orifice_mdot_q(cda, pu, rhou, pd, g, qcrit):
    """:func:`orifice_mdot` with the critical pressure ratio ``qcrit`` (:func:`critical_ratio` of ``g``) given.

    One power per call: ``Q^((g - 1)/g) = Q / Q^(1/g)`` (a power costs more than the rest of the
    expression; the kernel computes ``qcrit`` once per evaluation for all orifices and vents).
    """
    if pd >= pu or cda <= 0.0:
        return 0.0
    q = pd / pu
    if q < qcrit:
        q = qcrit
    r = q ** (1.0 / g)
    x = 1.0 - q / r
    return cda * math.sqrt(2.0 * g / (g - 1.0) * pu * rhou) * r * _soft_sqrt(x)


@njit(cache=True, error_model="numpy")
def orifice_mdot(cda, pu, rhou, pd, g):
    """Mass flow [kg/s] from upstream (pu [Pa], rhou [kg/m^3]) to downstream pd [Pa].

    ``cda`` is the effective area Cd*A [m^2]; ``g`` the ratio of specific heats.
    Returns 0 when pd >= pu (call with the roles swapped for reverse flow).
    """
    return orifice_mdot_q(cda, pu, rhou, pd, g, critical_ratio(g))
