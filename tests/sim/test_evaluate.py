"""The model's forces and rates at a given state: closed forms of the plate-on-bag configuration."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from correlate.sim.evaluate import Evaluator, forces_at
from correlate.sim.simulate import assemble_problem

CONFIG = Path(__file__).resolve().parents[2] / "test_data" / "hidden_effect_plate_drop.toml"


def test_cap_force_and_pressure_at_a_given_state():
    prob = assemble_problem(CONFIG, "core")
    ev = Evaluator(prob)
    b = prob.body_index["plate"]
    R, h, p = 0.30, 0.02, 1.3e5
    y = prob.y0.copy()
    y[13 * b + 2] -= h  # the plate 2 cm into the bag
    y = ev.with_pressures(0.0, y, {0: p})
    snap = ev.at(0.0, y)
    A = math.pi * (2 * R * h - h * h)  # spherical cap area
    V = 4 / 3 * math.pi * R**3 - math.pi * h * h * (3 * R - h) / 3  # sphere minus the cap
    assert abs(snap["p"][0] - p) < 1e-6 * p
    assert abs(snap["V"][0] - V) < 1e-9
    assert abs(snap["F"][b, 2] - (p - 1.0e5) * A) < 1e-6 * p * A  # up on the plate
    many = forces_at(prob, [0.0, 0.0], np.stack([prob.y0, y]))
    assert many["F"].shape == (2, prob.K.b_mass.shape[0], 3)
    assert many["F"][0, b, 2] == 0.0 and many["F"][1, b, 2] == snap["F"][b, 2]
