"""The worked example of docs/simulator.md: a user-written effect (aerodynamic drag of the bodies)."""

import math

from numba import njit

from correlate.sim import Effect, Parameter, register_effect
from correlate.sim.kernel import apply_force


@njit(cache=True)
def drag_forces(t, y, dy, K, S, P, po, so):
    cda = P[po]  # parameter 0 of this effect: drag area Cd*A [m^2]
    rho = K.amb[2]  # ambient density [kg/m^3]
    for b in range(1, K.b_mass.shape[0]):  # body 0 is the fixed world frame
        vx, vy, vz = S.vb[b, 0], S.vb[b, 1], S.vb[b, 2]
        v = math.sqrt(vx * vx + vy * vy + vz * vz)
        f = -0.5 * rho * cda * v
        apply_force(S, b, f * vx, f * vy, f * vz, S.xb[b, 0], S.xb[b, 1], S.xb[b, 2])


class AeroDrag(Effect):
    """Aerodynamic drag of every moving body: ``F = -1/2 rho_amb CdA |v| v`` at its centre of mass."""

    name = "aero_drag"
    source = "quadratic drag (Hoerner, Fluid-Dynamic Drag, 1965)"
    equation = "F = -1/2 rho_amb CdA |v| v"
    parameters = (Parameter("cda", "m^2", 0.05, (0.0, 10.0), 0.0, "linear", "drag area Cd*A of each body"),)
    forces = drag_forces


register_effect(AeroDrag)
