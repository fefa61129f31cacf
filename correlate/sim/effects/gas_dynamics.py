"""Gas dynamics beyond the uniform-pressure chamber: acoustic lag, pressure-dependent discharge."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model import Effect, Parameter, register_effect


@njit(cache=True, error_model="numpy")
def inertia_gas(t, y, dy, K, S, P, po, so):
    f = P[po]
    g = K.gas[3]
    Rg = K.gas[2]
    for c in range(S.p.shape[0]):
        if f == 0.0:
            dy[so + c] = 0.0
            continue
        tau = f * K.ch_length[c] / math.sqrt(g * Rg * S.T[c])
        dy[so + c] = (S.p[c] - y[so + c]) / tau
        S.pf[c] = y[so + c]


class GasInertia(Effect):
    """Non-uniform pressure: the pressure loading the contacts lags the mean pressure.

    One state per chamber, ``dp_c/dt = (p - p_c) / tau`` with the acoustic time
    ``tau = k L / c`` (L the chamber length, c = sqrt(g R T)); contact and
    deployment forces use ``p_c``.  Gives an early spike/phase lag and some
    hysteresis; ``k = 0`` is the uniform-pressure model.
    """

    name = "gas_inertia"
    source = "acoustic time L/c of the chamber (docs/physics.md sec. 3)"
    equation = "dp_c/dt = (p - p_c) c / (k L); contact forces use p_c"
    parameters = (Parameter("k", "-", 0.5, (0.0, 10.0), 0.0, "linear", "lag time in units of the acoustic time L/c"),)
    gas = inertia_gas

    @classmethod
    def n_states(cls, kd) -> int:
        return kd.ch_V0.shape[0]

    @classmethod
    def initial_states(cls, kd, values, y0):
        return np.asarray(kd.ch_pref, dtype=np.float64).copy()

    @classmethod
    def state_atol(cls, kd, y0):
        return np.asarray(kd.ch_pref, dtype=np.float64) * 1e-7


@njit(cache=True, error_model="numpy")
def cd_gas(t, y, dy, K, S, P, po, so):
    k = P[po]
    for i in range(K.or_a.shape[0]):
        pa = S.p[K.or_a[i]]
        pb = S.p[K.or_b[i]]
        r = pa / pb if pa < pb else pb / pa
        S.or_cdf[i] *= 1.0 + k * (1.0 - r)
    for i in range(K.vt_chamber.shape[0]):
        pc = S.p[K.vt_chamber[i]]
        pamb = K.amb[0]
        r = pc / pamb if pc < pamb else pamb / pc
        S.vt_cdf[i] *= 1.0 + k * (1.0 - r)


class PressureDependentCd(Effect):
    """Discharge coefficient rising with the pressure drop (sharp-edged orifice).

    ``Cd(r) = Cd (1 + k (1 - r))``, ``r = p_down / p_up`` (Perry 1949: about
    0.6 at small drops, 0.8+ at high pressure ratios).  Applies to orifices and
    vents; ``k = 0`` is the constant-Cd model.
    """

    name = "pressure_dependent_cd"
    source = "Perry, J. A., Critical flow through sharp-edged orifices, Trans. ASME 1949 (the JPL paper ref. 3)"
    equation = "Cd -> Cd (1 + k (1 - p_d/p_u))"
    parameters = (Parameter("k", "-", 0.3, (0.0, 2.0), 0.0, "linear", "slope of Cd over 1 - pressure ratio"),)
    gas = cd_gas


register_effect(GasInertia, builtin=True)
register_effect(PressureDependentCd, builtin=True)
