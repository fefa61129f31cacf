"""Heat loss from the gas to the fabric and the ambient."""

from __future__ import annotations

from numba import njit

from ..model import Effect, Parameter, register_effect


@njit(cache=True, error_model="numpy")
def heat_loss_gas(t, y, dy, K, S, P, po, so):
    h = P[po]
    Tw = K.amb[1]
    for c in range(S.T.shape[0]):
        S.edot[c] -= h * K.ch_wall_area[c] * (S.T[c] - Tw)


class HeatLoss(Effect):
    """Convective heat loss of the gas to the bag wall at ambient temperature.

    Energy equation term: ``Q = - h A_wall (T - T_wall)`` with ``T_wall`` the
    ambient temperature and ``A_wall`` the chamber wall area.  Removes energy,
    not mass: lowers rebound, gives p-V hysteresis and a measured temperature
    below the isentropic line.
    """

    name = "heat_loss"
    source = "Wang-Nefske control volume with the usual heat-transfer extension (docs/physics.md sec. 2, 3)"
    equation = "dU/dt += -h A_wall (T - T_amb)"
    parameters = (Parameter("h", "W/m^2/K", 20.0, (0.0, 5000.0), 0.0, "log", "heat transfer coefficient gas -> wall"),)
    gas = heat_loss_gas


register_effect(HeatLoss, builtin=True)
