"""The 4-chamber drop of issue 15 and the same physics as a plain-Python right-hand side for solve_ivp.

A 60 kg plate, free to move along z only, falls at 8 m/s onto four spherical
lobes fixed to the ground, each its own chamber (air, 1.15 bar in 1 bar), with
radii 0.30, 0.28, 0.26 and 0.24 m so that they are pressed unequally, joined in a
ring by four orifices (cd 0.6, 20 cm^2).  0.25 s are simulated and sampled at
10 kHz (2,500 samples); gravity on.  The state of the hand-written model is the
10 states ``[z, vz, m1, U1, ..., m4, U4]``.

Equations (docs/simulator.md, "Equations (core)"): per lobe under the plate,
penetration ``h = R - (z - z_c)``; cap volume ``pi h^2 (3R - h)/3`` and area
``A = pi h (2R - h)``; chamber volume ``V = V0 - cap``, ``dV/dt = A vz``;
``p = (g - 1) U / V``; orifice mass flow from the kernel's own orifice law (its
Python form); ``dm/dt`` the net inflow, ``dU/dt = sum cp T_up mdot - p dV/dt``;
plate ``m dvz/dt = sum (p - p_amb) A - m g``.
"""

from __future__ import annotations

import math

import numpy as np

from correlate.sim.gasflow import orifice_mdot

RADII = (0.30, 0.28, 0.26, 0.24)
CENTRES = ((0.0, 0.0), (0.7, 0.0), (0.7, 0.7), (0.0, 0.7))
RING = ((0, 1), (1, 2), (2, 3), (3, 0))
P0, PAMB, T0 = 1.15e5, 1.0e5, 293.15
MASS, SPEED, Z0 = 60.0, 8.0, 0.31
CP, CV = 1005.0, 718.0
CDA = 0.6 * 20e-4
T_END, FS = 0.25, 10_000.0
G = 9.80665


def config(rtol: float = 1e-7) -> dict:
    """The drop as a simulator configuration (raw dict)."""
    return {
        "name": "four-chamber-drop",
        "ambient": {"pressure": PAMB, "temperature": T0},
        "gas": {"name": "air"},
        "gravity": [0.0, 0.0, -G],
        "bodies": [
            {"name": "plate", "mass": MASS, "motion": "axis", "axis": [0, 0, 1], "position": [0.0, 0.0, Z0]},
        ],
        "bags": [
            {
                "name": f"b{i + 1}",
                "number": i + 1,
                "body": "world",
                "pressure": P0,
                "temperature": T0,
                "lobes": [{"name": "l", "center": [x, y, 0.0], "radius": r}],
            }
            for i, (r, (x, y)) in enumerate(zip(RADII, CENTRES))
        ],
        "orifices": [
            {"name": f"o{a + 1}{b + 1}", "between": [f"b{a + 1}", f"b{b + 1}"], "area": 20e-4, "cd": 0.6}
            for a, b in RING
        ],
        "surfaces": [{"name": "plate", "kind": "plane", "body": "plate", "normal": [0, 0, -1]}],
        "impact": {"body": "plate", "surface": "plate", "bag": "b1", "speed": SPEED, "direction": [0, 0, -1]},
        "end": {"t_end": T_END, "rebound": False},
        "output": {"sample_rate": FS},
        "solver": {"rtol": rtol},
        "channels": [
            {"name": "accel_plate_z", "kind": "specific_force", "body": "plate", "axis": [0, 0, 1], "frame": "world"},
            {"name": "vel_plate_z", "kind": "velocity", "body": "plate", "axis": [0, 0, 1], "frame": "world"},
            *({"name": f"P{i + 1}", "kind": "pressure", "bag": f"b{i + 1}"} for i in range(4)),
        ],
    }


_orifice = orifice_mdot.py_func  # the kernel's orifice law, as plain Python


def _initial_state() -> np.ndarray:
    y = [Z0, -SPEED]
    for r in RADII:
        h = r - Z0
        v0 = 4.0 / 3.0 * math.pi * r**3 - (math.pi * h * h * (3 * r - h) / 3 if h > 0 else 0.0)
        m = P0 * v0 / ((CP - CV) * T0)
        y += [m, m * CV * T0]
    return np.array(y)


def rhs(t, y):
    """The 10-state right-hand side in plain Python."""
    z, vz = y[0], y[1]
    g = CP / CV
    p, T, rho, A = [0.0] * 4, [0.0] * 4, [0.0] * 4, [0.0] * 4
    dy = [vz, -G] + [0.0] * 8
    for i, r in enumerate(RADII):
        m, U = y[2 + 2 * i], y[3 + 2 * i]
        V = 4.0 / 3.0 * math.pi * r**3
        h = r - z
        if h > 0.0:
            V -= math.pi * h * h * (3 * r - h) / 3
            A[i] = math.pi * h * (2 * r - h)
        p[i] = (g - 1.0) * U / V
        T[i] = U / (m * CV)
        rho[i] = m / V
        dy[3 + 2 * i] -= p[i] * A[i] * vz  # - p dV/dt with dV/dt = A vz
        dy[1] += (p[i] - PAMB) * A[i] / MASS
    for a, b in RING:
        if p[a] >= p[b]:
            md, hh = _orifice(CDA, p[a], rho[a], p[b], g), CP * T[a]
        else:
            md, hh = -_orifice(CDA, p[b], rho[b], p[a], g), CP * T[b]
        dy[2 + 2 * a] -= md
        dy[2 + 2 * b] += md
        dy[3 + 2 * a] -= hh * md
        dy[3 + 2 * b] += hh * md
    return dy


def solve_python(rtol: float = 1e-7, method: str = "RK45") -> dict:
    """solve_ivp with the Python right-hand side, sampled at the simulator's output times."""
    from scipy.integrate import solve_ivp

    y0 = _initial_state()
    atol = np.array(
        [1e-6, 1e-5] + [1e-7 * y0[2 + 2 * i] if k == 0 else 1e-7 * y0[3 + 2 * i] for i in range(4) for k in (0, 1)]
    )
    n = int(math.floor(T_END * FS + 1e-9)) + 1
    ts = np.arange(n) / FS
    sol = solve_ivp(rhs, (0.0, T_END), y0, method=method, rtol=rtol, atol=atol, t_eval=ts, max_step=1e-3)
    if not sol.success:
        raise RuntimeError(sol.message)
    acc = np.array([rhs(t, sol.y[:, k])[1] + G for k, t in enumerate(sol.t)])
    return {"t": sol.t, "vz": sol.y[1], "acc": acc, "nfev": sol.nfev}
