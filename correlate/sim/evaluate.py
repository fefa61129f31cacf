"""The model's forces and rates at a given state (no integration).

The discovery of a missing term (:mod:`correlate.discover`) compares a measured
trajectory with what the model says *at the measured state*: the force the
model puts on each body, the pressure rate and the mass and energy flows of
each chamber.  :class:`Evaluator` runs the compiled right-hand side of a
problem (:func:`correlate.sim.codegen.kernel_for`: the core stages and the
model's effect hooks, in their fixed order) once per state and copies the
workspace fields it is asked for.

>>> ev = Evaluator(assemble_problem("plate-drop"))          # doctest: +SKIP
>>> snap = ev.at(0.0, ev.problem.y0)                        # doctest: +SKIP
>>> snap["F"]                                               # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import kernel as kn
from .assemble import Problem
from .codegen import kernel_for

#: workspace fields copied by default: body forces [N] (gravity excluded), chamber pressure [Pa],
#: temperature [K], density [kg/m^3], volume and geometric volume [m^3], its rate [m^3/s], compliance
#: [m^3/Pa], mass [kg/s] and energy [W] flows, pressure rate [Pa/s], the pressure the forces use [Pa];
#: per contact its area [m^2], penetration [m], penetration rate [m/s], area rate [m^2/s], normal force [N];
#: vent and orifice mass flows [kg/s]
FIELDS = (
    "F",
    "p",
    "T",
    "rho",
    "V",
    "Vg",
    "dVg",
    "C",
    "mdot",
    "edot",
    "dp",
    "pf",
    "cs_A",
    "cs_h",
    "cs_hdot",
    "cs_Adot",
    "cs_n",
    "cs_Fn",
    "vt_mdot",
    "or_mdot",
)


class Evaluator:
    """The right-hand side of one assembled problem, evaluated at given states.

    Parameters
    ----------
    problem : Problem
        An assembled problem (:func:`correlate.sim.simulate.assemble_problem`).
    """

    def __init__(self, problem: Problem):
        self.problem = problem
        self.kernel = kernel_for(problem.library)
        self._arrays, self._S = problem.workspace()
        self._dy = np.zeros_like(problem.y0)

    @property
    def n_bodies(self) -> int:
        return int(self.problem.K.b_mass.shape[0])

    def chamber_slice(self, c: int) -> tuple[int, int]:
        """Indices in ``y`` of chamber ``c``'s gas mass [kg] and internal energy [J]."""
        o = kn.NB_STATE * self.n_bodies + kn.NC_STATE * c
        return o + kn.CH_M, o + kn.CH_U

    def body_offset(self, b: int) -> int:
        """Index in ``y`` of body ``b``'s first state."""
        return kn.NB_STATE * b

    def at(self, t: float, y: np.ndarray, fields: Sequence[str] = FIELDS) -> dict[str, np.ndarray]:
        """The workspace fields (copies) and the state rate ``"dy"`` at time ``t`` [s] and state ``y``."""
        y = np.ascontiguousarray(y, dtype=np.float64)
        self._dy[:] = 0.0
        self.kernel.rhs_at(float(t), y, self._dy, self.problem.Kr, self._S, self.problem.P)
        out = {f: np.array(getattr(self._arrays, f)) for f in fields}
        out["dy"] = self._dy.copy()
        return out

    def with_pressures(self, t: float, y: np.ndarray, pressures: dict[int, float]) -> np.ndarray:
        """``y`` with the internal energy of each chamber ``c`` in ``pressures`` set so that the
        kernel's gas state has that pressure [Pa] (``p V = (g - 1) U``, the volume from the geometry
        and compliance at this state)."""
        y = np.array(y, dtype=np.float64)
        snap = self.at(t, y, ("Vg", "C"))
        g = float(self.problem.K.gas[3])
        pref = np.asarray(self.problem.K.ch_pref, dtype=float)
        for c, p in pressures.items():
            V = snap["Vg"][c] + snap["C"][c] * (p - pref[c])
            y[self.chamber_slice(c)[1]] = p * V / (g - 1.0)
        return y


def forces_at(problem: Problem, times: np.ndarray, states: np.ndarray, fields: Sequence[str] = FIELDS) -> dict:
    """The model's forces and rates along a sequence of states.

    Parameters
    ----------
    problem : Problem
        The assembled problem (configuration and model).
    times : (n,) array
        Times [s].
    states : (n, len(y)) array
        States (layout of :mod:`correlate.sim.kernel`).
    fields : sequence of str
        Workspace fields to return (default :data:`FIELDS`).

    Returns
    -------
    dict
        Field name -> array stacked over the states (first axis: time); ``"dy"`` the state rates.
    """
    ev = Evaluator(problem)
    snaps = [ev.at(t, y, fields) for t, y in zip(np.asarray(times, dtype=float), np.asarray(states, dtype=float))]
    return {k: np.stack([s[k] for s in snaps]) for k in (*fields, "dy")}
