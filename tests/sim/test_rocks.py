"""Rock fields and inclines on plane surfaces (issue 7).

Independent checks: the lens volume and intersection-circle radius of two
spheres in their textbook closed forms (not the kernel's cap decomposition),
Newton's second law along an incline (friction off: exactly g sin(theta);
friction on: the impulse theorem along and normal to the slope), and
bit-for-bit identity of a rock-free field with the plain ground.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from correlate.errors import ParameterError, SchemaError, SolverError
from correlate.sim import kernel as kn
from correlate.sim import load_config, simulate
from correlate.sim.simulate import assemble_problem

G = 9.80665


def ball_config(rocks=(), position=(0.0, 0.0, 0.6), velocity=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, -G), **ground):
    """A 10 kg rigid ball carrying one spherical lobe (R = 0.5 m, air at 1.2 bar in 1 bar) over a plane."""
    surf = {"name": "ground", "kind": "plane", "incline_deg": 0.0, "rocks": [dict(r) for r in rocks]}
    surf.update(ground)
    return {
        "name": "rock-ball",
        "ambient": {"pressure": 1.0e5, "temperature": 293.15},
        "gas": {"name": "air"},
        "gravity": list(gravity),
        "bodies": [
            {
                "name": "ball",
                "mass": 10.0,
                "inertia": [1.0, 1.0, 1.0],
                "position": list(position),
                "velocity": list(velocity),
            }
        ],
        "bags": [
            {
                "name": "bag",
                "body": "ball",
                "lobes": [{"center": [0, 0, 0], "radius": 0.5}],
                "pressure": 1.2e5,
                "temperature": 293.15,
            }
        ],
        "surfaces": [surf],
        "end": {"t_end": 0.2, "rebound": False},
        "output": {"sample_rate": 2000.0},
        "channels": [
            {"name": "P1", "kind": "pressure", "bag": "bag"},
            {"name": "volume1", "kind": "volume", "bag": "bag"},
            {"name": "force_ground", "kind": "surface_force", "surface": "ground"},
        ],
    }


def lens_volume_closed_form(d, R, r):
    """Volume of the intersection of spheres R and r at centre distance d (Weisstein, MathWorld 'Sphere-Sphere
    Intersection')."""
    return math.pi * (R + r - d) ** 2 * (d * d + 2 * d * r - 3 * r * r + 2 * d * R + 6 * r * R - 3 * R * R) / (12 * d)


def circle_radius_closed_form(d, R, r):
    return math.sqrt((-d + r - R) * (-d - r + R) * (-d + r + R) * (d + r + R)) / (2 * d)


def evaluate_state(prob):
    """Run the right-hand-side stages once on the initial state; returns the workspace arrays."""
    S, Sr = prob.workspace()
    y = prob.y0.copy()
    dy = np.zeros_like(y)
    kn.stage_kinematics(0.0, y, prob.Kr, Sr)
    kn.stage_geometry(0.0, y, prob.Kr, Sr)
    kn.stage_gas_state(0.0, y, prob.Kr, Sr)
    kn.stage_flows(0.0, y, dy, prob.Kr, Sr)
    kn.stage_forces(0.0, y, prob.Kr, Sr)
    return S


@pytest.mark.parametrize("height", [0.25, 0.4])  # a hemisphere and a sphere partly buried
def test_single_rock_under_a_lobe_gives_the_lens_volume_and_a_force_along_the_centre_line(height):
    r = 0.25
    rock = {"x": 0.3, "y": -0.2, "radius": r, "height": height}
    # azimuth 90 deg: x of the rock frame is world +y, y is world -x
    rock_world = np.array([0.2, 0.3, height - r])
    centre = np.array([rock_world[0] + 0.15, rock_world[1] + 0.12, 0.56])
    assert centre[2] > 0.5  # the lobe clears the plane: only the rock touches it
    prob = assemble_problem(ball_config([rock], position=tuple(centre), downhill_azimuth_deg=90.0), "core")
    S = evaluate_state(prob)
    d = float(np.linalg.norm(centre - rock_world))
    V_sphere = 4.0 / 3.0 * math.pi * 0.5**3
    assert S.Vg[0] == pytest.approx(V_sphere - lens_volume_closed_form(d, 0.5, r), rel=1e-12)
    a = circle_radius_closed_form(d, 0.5, r)
    u = (centre - rock_world) / d
    F = (1.2e5 - 1.0e5) * math.pi * a * a  # the initial pressure is the bag's (gas filled at this volume)
    assert S.p[0] == pytest.approx(1.2e5, rel=1e-12)
    assert S.F[1] == pytest.approx(F * u, rel=1e-10, abs=1e-9 * F)
    assert np.abs(S.Tq[1]).max() < 1e-9 * F  # along the centre line: no moment about the ball's centre
    assert S.sf_F[0] == pytest.approx(-F * u, rel=1e-10, abs=1e-9 * F)  # the reaction is the ground's


def test_rock_volume_rate_is_the_derivative_of_the_lens_volume():
    """dVg/dt = -pi a^2 d(d)/dt for a lobe moving toward a rock (the force does the work the gas loses)."""
    rock = {"x": 0.0, "y": 0.0, "radius": 0.3}
    v = np.array([0.4, -0.3, -1.0])
    prob = assemble_problem(ball_config([rock], position=(0.2, 0.1, 0.62), velocity=tuple(v)), "core")
    S = evaluate_state(prob)
    c = np.array([0.2, 0.1, 0.62])
    d = float(np.linalg.norm(c))
    dd = float(v @ c / d)
    eps = 1e-6
    dV = (lens_volume_closed_form(d + eps, 0.5, 0.3) - lens_volume_closed_form(d - eps, 0.5, 0.3)) / (2 * eps)
    assert S.dVg[0] == pytest.approx(-dV * dd, rel=1e-6)


def test_rock_free_field_is_the_flat_ground_bit_for_bit():
    base = simulate("pathfinder-t3-bottom")
    empty = simulate("pathfinder-t3-bottom", overrides={"config.surfaces.ground.rocks": []})
    # rocks far away exercise the broad phase and the contact slots without touching anything
    far = simulate(
        "pathfinder-t3-bottom",
        overrides={"config.surfaces.ground.rocks": [{"x": 80.0 + i, "y": 3.0 * i, "radius": 0.3} for i in range(20)]},
    )
    for run in (empty, far):
        assert run.names == base.names
        for name in base.names:
            assert np.array_equal(run[name].values, base[name].values), name
    # the level incline is the plane with normal +z exactly
    cfg = load_config("pathfinder-t3-bottom")
    assert cfg.surfaces[-1].plane_frame()[0] == (0.0, 0.0, 1.0)


def test_rocks_change_a_landing_on_them():
    """A rock right under the impact point stiffens the first contact (sanity of the full solve)."""
    ov = {"config.end.t_end": 0.3, "config.surfaces.ground.friction": 0.0}
    flat = simulate("pathfinder-flight-incline-rocks", overrides={**ov, "config.surfaces.ground.rocks": []})
    rocky = simulate("pathfinder-flight-incline-rocks", overrides=ov)
    assert np.isfinite(rocky["accel_lander_r"].values).all()
    assert rocky.meta["features"]["peak_accel_lander_r_g"] != flat.meta["features"]["peak_accel_lander_r_g"]
    # the bags start clear of the tilted ground and its rocks (the plane is placed by 'clearance')
    assert rocky.meta["features"]["t_contact_s"] > 0


def slide_config(theta, mu, v_eps=None):
    """The ball resting on an incline (lobe 2 cm into it), sliding down at 5 m/s."""
    th = math.radians(theta)
    n = np.array([math.sin(th), 0.0, math.cos(th)])
    down = np.array([math.cos(th), 0.0, -math.sin(th)])
    cfg = ball_config(position=tuple(0.48 * n), velocity=tuple(5.0 * down), incline_deg=theta, friction=mu)
    cfg["end"]["t_end"] = 0.3
    cfg["channels"] += [
        {"name": "vel_ball_t", "kind": "velocity", "body": "ball", "axis": down.tolist(), "frame": "world"},
        {"name": "vel_ball_n", "kind": "velocity", "body": "ball", "axis": n.tolist(), "frame": "world"},
    ]
    return cfg


@pytest.mark.parametrize("theta", [30.0, 60.0])
def test_incline_angle_gives_g_sin_theta_along_the_slope_without_friction(theta):
    run = simulate(slide_config(theta, 0.0), "core")
    vt = run["vel_ball_t"]
    t = vt.time
    assert vt.values - 5.0 == pytest.approx(G * math.sin(math.radians(theta)) * t, abs=1e-6)
    assert run["force_ground"].values.max() > 0  # it really was in contact with the slope


def test_incline_friction_slows_the_slide_by_mu_times_the_normal_impulse():
    theta, mu = 30.0, 0.3
    from correlate.sim import Model

    model = Model.named("core").with_effect("ground_friction", v_eps=1e-3)
    run = simulate(slide_config(theta, mu), model)
    T = run["vel_ball_t"].time[-1]
    dvt = run["vel_ball_t"].values[-1] - run["vel_ball_t"].values[0]
    dvn = run["vel_ball_n"].values[-1] - run["vel_ball_n"].values[0]
    th = math.radians(theta)
    normal_impulse = dvn + G * math.cos(th) * T  # per unit mass: m dv_n = int F_n dt - m g cos(theta) T
    assert normal_impulse > 0.5 * G * math.cos(th) * T  # mostly in contact
    assert dvt == pytest.approx(G * math.sin(th) * T - mu * normal_impulse, rel=1e-3)
    frictionless = simulate(slide_config(theta, 0.0), model)
    assert dvt < frictionless["vel_ball_t"].values[-1] - 5.0


@pytest.mark.parametrize(
    "rock, match",
    [
        ({"x": 0.0, "y": 0.0, "radius": -0.1}, r"rocks\[0\]\.radius"),
        ({"x": 0.0, "y": 0.0, "radius": 0.0}, r"rocks\[0\]\.radius"),
        ({"x": 0.0, "y": 0.0, "radius": 0.2, "height": 0.5}, "exceeds the rock's diameter"),
        ({"x": float("nan"), "y": 0.0, "radius": 0.2}, r"rocks\[0\]\.x"),
        ({"x": 0.0, "radius": 0.2}, r"rocks\[0\]\.y.*missing"),
        ({"x": 0.0, "y": 0.0, "radius": 0.2, "mass": 3.0}, "unknown key"),
    ],
)
def test_bad_rock_specs_are_clear_schema_errors(rock, match):
    with pytest.raises(SchemaError, match=match) as info:
        load_config(ball_config([rock]))
    assert "surfaces['ground']" in str(info.value)


def test_bad_incline_specs_are_clear_schema_errors():
    with pytest.raises(SchemaError, match="incline_deg"):
        load_config(ball_config(incline_deg=90.0))
    with pytest.raises(SchemaError, match="either 'normal' or 'incline_deg'"):
        load_config(ball_config(normal=[0.0, 0.0, 1.0]))
    cfg = ball_config()
    cfg["surfaces"].append({"name": "ball2", "kind": "sphere", "radius": 0.3, "rocks": [{"x": 0, "y": 0, "radius": 1}]})
    with pytest.raises(SchemaError, match="belong to a plane"):
        load_config(cfg)
    with pytest.raises(ParameterError, match="component 2 cannot be set alone"):
        load_config(ball_config(), {"config.bodies.ball.attitude.2": 0.5})


def test_more_rocks_under_a_lobe_than_slots_is_a_solver_error():
    rocks = [{"x": 0.1 * i, "y": 0.0, "radius": 0.2} for i in range(-1, 2)]
    cfg = ball_config(rocks, position=(0.0, 0.0, 0.55), max_rock_contacts=2)
    with pytest.raises(SolverError, match="max_rock_contacts"):
        simulate(cfg, "core")
    run = simulate(ball_config(rocks, position=(0.0, 0.0, 0.55), max_rock_contacts=3), "core")
    assert np.isfinite(run["P1"].values).all()
