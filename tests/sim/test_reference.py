"""The fast kernel against the solve_ivp reference (Python right-hand side) and an independent 1-D ODE."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from correlate.sim import simulate
from correlate.sim.geometry import cap_area, cap_volume
from correlate.sim.reference import solve_reference
from correlate.sim.simulate import assemble_problem

from .conftest import drop_config


@pytest.mark.parametrize("name,model", [(None, "core"), ("afrl-sphere", None)])
def test_kernel_agrees_with_solve_ivp(name, model):
    cfg = drop_config() if name is None else name
    run = simulate(cfg, model)
    prob = assemble_problem(cfg, model)
    ref = solve_reference(prob, rtol=1e-8)
    f = run.meta["features"]
    b = prob.body_index[prob.config.impact.body]
    assert f["t_contact_s"] == pytest.approx(ref["t_contact"], abs=1e-6)
    assert f["t_separation_s"] == pytest.approx(ref["t_separation"], abs=2e-5)
    ax = np.array(prob.config.impact.direction, dtype=float)
    v_ref = -(ref["y_separation"][13 * b + 7 : 13 * b + 10] @ ax)
    assert f["rebound_velocity_m_s"] == pytest.approx(v_ref, rel=2e-4)


def test_drop_against_independent_ode():
    """Hand-written 1-D equations (plate on a lobe, adiabatic gas) solved by scipy."""
    R, p0, pa, T0, m, v0 = 0.5, 1.2e5, 1.0e5, 293.15, 20.0, 8.0
    cp, cv = 1005.0, 718.0
    g, Rg = cp / cv, cp - cv
    V0 = 4 / 3 * math.pi * R**3
    mg = p0 * V0 / (Rg * T0)

    def rhs(t, s):
        h, hd, U = s  # penetration, its rate, gas internal energy
        V = V0 - cap_volume(h, R)
        A = cap_area(h, R)
        p = (g - 1) * U / V
        return [hd, -(p - pa) * A / m, -p * (-A * hd)]

    sep = lambda t, s: s[0] + (1e-12 if t < 1e-6 else 0.0)
    sep.terminal, sep.direction = True, -1
    sol = solve_ivp(rhs, (0, 1), [0.0, v0, mg * cv * T0], rtol=1e-10, atol=1e-12, events=sep, dense_output=True)
    t_c = sol.t_events[0][0]
    run = simulate(drop_config(), "core")
    f = run.meta["features"]
    assert f["contact_time_s"] == pytest.approx(t_c, rel=1e-4)
    assert f["rebound_velocity_m_s"] == pytest.approx(-sol.y_events[0][0][1], rel=1e-4)
    # pressure history during contact
    t = run["P1"].time
    inside = (t > f["t_contact_s"]) & (t < f["t_separation_s"])
    s = sol.sol(t[inside] - f["t_contact_s"])
    V = V0 - np.array([cap_volume(h, R) for h in s[0]])
    p_ode = (g - 1) * s[2] / V
    assert np.max(np.abs(run["P1"].values[inside] - p_ode)) < 2e-4 * p0
