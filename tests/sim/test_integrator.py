"""The step loop's stiff method: ROS34PW2's tableau, the switch to it, and what it conserves."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from correlate.sim import integrator as ig
from correlate.sim import simulate

from .test_invariants import CP_AIR, CV_AIR, two_chambers


def _w_step(f, dfdt, jac, t, y, h):
    """One ROS34PW2 step in numpy with the kernel's constants (transformed form, integrator.py)."""
    a = [[], [ig._RA21], [ig._RA31, ig._RA32], [ig._RA41, ig._RA42, ig._RA43]]
    c = [[], [ig._RC21], [ig._RC31, ig._RC32], [ig._RC41, ig._RC42, ig._RC43]]
    ti = [0.0, ig._RT2, ig._RT3, ig._RT4]
    gi = [ig._RG1, ig._RG2, ig._RG3, ig._RG4]
    w = np.eye(y.size) / (h * ig._RG) - jac
    u = []
    for i in range(4):
        yi = y + sum(a[i][j] * u[j] for j in range(i))
        r = f(t + ti[i] * h, yi) + sum(c[i][j] * u[j] for j in range(i)) / h + h * gi[i] * dfdt(t, y)
        u.append(np.linalg.solve(w, r))
    m = (ig._RM1, ig._RM2, ig._RM3, ig._RM4)
    e = (ig._RE1, ig._RE2, ig._RE3, ig._RE4)
    return y + sum(mi * ui for mi, ui in zip(m, u)), sum(ei * ui for ei, ui in zip(e, u))


@pytest.mark.parametrize("w_factor", [1.0, 0.3, 0.0])
def test_ros34pw2_is_third_order_with_any_matrix(w_factor):
    """A W-method: order 3 whatever matrix stands for the Jacobian (so it can be reused), error estimate order 2."""

    def f(t, y):
        return np.array([-y[1] + np.sin(t) * y[0], y[0] - 0.5 * y[1] ** 2 + np.cos(t)])

    def dfdt(t, y):
        return np.array([np.cos(t) * y[0], -np.sin(t)])

    def jac(t, y):
        return w_factor * np.array([[np.sin(t), -1.0], [1.0, -y[1]]])

    def solve(n):
        y, h, est = np.array([1.0, 0.5]), 1.0 / n, 0.0
        for k in range(n):
            y, e = _w_step(f, dfdt, jac(k * h, y), k * h, y, h)
            est = max(est, float(np.max(np.abs(e))))
        return y, est

    ref = solve_ivp(f, (0.0, 1.0), [1.0, 0.5], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    err = [np.max(np.abs(solve(n)[0] - ref)) for n in (20, 40, 80)]
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all((orders > 2.8) & (orders < 3.3))
    local = [solve(n)[1] for n in (20, 40, 80)]  # local error estimate: O(h^3)
    assert np.all(np.log2(np.array(local[:-1]) / np.array(local[1:])) > 2.7)


def test_tableau_is_stiffly_accurate():
    # the last stage is at t + h and its weights are the solution's (L-stable, no f_t term in it)
    assert abs(ig._RT4 - 1.0) < 1e-15
    assert abs(ig._RG4) < 1e-14


def stiff(cfg):
    """The configuration with the stiff switch on ([solver] stiff, off by default)."""
    return {**cfg, "solver": {**cfg.get("solver", {}), "stiff": True}}


def test_switch_is_off_by_default():
    run = simulate(two_chambers(2e-2), "core")
    assert run.meta["solver"]["stiff_steps"] == 0 and run.meta["solver"]["jacobians"] == 0
    assert simulate(stiff(two_chambers(2e-2)), "core").meta["solver"]["stiff_steps"] > 0


def test_stiff_equalisation_switches_and_conserves():
    """Two chambers equalising through a large orifice: stiff once the pressures are close."""
    run = simulate(stiff(two_chambers(2e-2)), "core")
    solver = run.meta["solver"]
    assert solver["stiff_steps"] > 0 and solver["jacobians"] > 0
    # total mass and internal energy are linear invariants: a Rosenbrock-W step keeps them exactly
    # (its Jacobian by differences keeps them to rounding)
    m = run["mass1"].values + run["mass2"].values
    assert np.max(np.abs(m / m[0] - 1)) < 1e-12
    U = CV_AIR * (run["mass1"].values * run["Tgas1"].values + run["mass2"].values * run["Tgas2"].values)
    assert np.max(np.abs(U / U[0] - 1)) < 1e-10
    p1, p2 = run["P1"].values, run["P2"].values
    p_eq = (CP_AIR / CV_AIR - 1) * U[0] / 0.3
    assert p1[-1] == pytest.approx(p_eq, rel=1e-5) and p2[-1] == pytest.approx(p_eq, rel=1e-5)


def test_equalisation_steps_not_limited_by_stability():
    cfg = stiff(two_chambers(2e-2))
    run = simulate(cfg, "core")
    tight = simulate({**cfg, "solver": {"rtol": 1e-11, "stiff": True}}, "core")
    assert tight.meta["solver"]["stiff_steps"] == 0  # steps this small are not limited by stability
    # the explicit method alone needed 6240 steps for this at rtol 1e-6; hmax (1 ms) allows 500
    assert run.meta["solver"]["steps"] < 600
    # before the stiff method takes over (pressures apart by more than 1 kPa) the two agree
    t = run["P1"].time
    dp = np.abs(tight["P1"].values - tight["P2"].values)
    during = t < t[np.argmax(dp < 1e3)]
    assert np.count_nonzero(during) > 10
    rtol = 1e-6  # the configuration's default tolerance (config.py: solver.rtol)
    for name in ("P1", "P2", "mass1", "Tgas2"):
        a, b = run[name].values[during], tight[name].values[during]
        assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < 100 * rtol


def test_folded_bag_phase_with_the_stiff_method_matches_a_tight_solution():
    """The AFRL sphere: the folds hold the bag front (a viscous time constant of microseconds)."""
    run = simulate("afrl-sphere", overrides={"config.solver.stiff": True})
    assert run.meta["solver"]["stiff_steps"] > 0
    tight = simulate("afrl-sphere", overrides={"config.solver.rtol": 1e-10, "config.solver.stiff": True})
    f, g = run.meta["features"], tight.meta["features"]
    rtol = 1e-6  # the preset's tolerance
    for key in ("rebound_velocity_m_s", "peak_accel_sphere_x_g", "stroke_m", "P1_peak_kPa", "t_separation_s"):
        assert f[key] == pytest.approx(g[key], rel=100 * rtol)


@pytest.mark.parametrize("name", ["drop", "rich"])
def test_cubic_samples_match_the_samples_of_the_right_hand_side(name):
    # [output] cubic_samples: the samples of smooth steps from the cubic through four rows; the
    # reference is the default path, a right-hand side at every sample's Hermite state
    from .conftest import drop_config, rich_config

    cfg = drop_config() if name == "drop" else rich_config()
    for b in cfg["bodies"]:
        b.setdefault("velocity", [0.0, 0.0, -6.0])  # the rich configuration falls onto its plate
    cfg.setdefault("output", {})["sample_rate"] = 50_000.0  # many samples per step
    plain = simulate(cfg, "core")
    cfg["output"]["cubic_samples"] = True
    cubic = simulate(cfg, "core")
    # the same steps: the option touches only the samples
    assert cubic.meta["solver"]["steps"] == plain.meta["solver"]["steps"]
    assert cubic.meta["solver"]["sample_evaluations"] < 0.7 * plain.meta["solver"]["sample_evaluations"]
    for ch in plain.names:
        a, b = plain[ch].values, cubic[ch].values
        scale = max(np.max(np.abs(a)), 1e-30)
        # below the integration error at the default rtol (the presets' channels: 4e-6 to 2e-5 of
        # their peak against rtol 1e-11, docs/simulator.md "Cubic samples")
        assert np.max(np.abs(a - b)) <= 1e-5 * scale, ch
        # a quantity constant over a step stays that constant exactly (zero flows, frozen volumes)
        assert np.array_equal(a == a[0], b == b[0]) or not np.all(a == a[0]), ch
