"""Shared small configurations for the simulator tests (SI units throughout)."""

from __future__ import annotations

import copy

import pytest


def drop_config(**changes) -> dict:
    """A rigid plate (axis-constrained) dropped flat onto one spherical lobe fixed to the ground.

    R = 0.5 m, air at 1.2 bar in 1 bar ambient, 20 kg plate at 8 m/s, no gravity.
    """
    cfg = {
        "name": "test-drop",
        "ambient": {"pressure": 1.0e5, "temperature": 293.15},
        "gas": {"name": "air"},
        "gravity": [0.0, 0.0, 0.0],
        "bodies": [{"name": "plate", "mass": 20.0, "motion": "axis", "axis": [0, 0, 1], "position": [0, 0, 1.001]}],
        "bags": [
            {
                "name": "bag",
                "body": "world",
                "lobes": [{"center": [0, 0, 0.5], "radius": 0.5}],
                "pressure": 1.2e5,
                "temperature": 293.15,
                "fabric": {"thickness": 0.35e-3, "density": 1000.0, "E": 1.0e8, "nu": 0.4},
            }
        ],
        "surfaces": [{"name": "plate", "kind": "plane", "body": "plate", "normal": [0, 0, -1]}],
        "impact": {"body": "plate", "surface": "plate", "bag": "bag", "speed": 8.0, "direction": [0, 0, -1]},
        "end": {"t_end": 0.3, "post": 0.0},
        "output": {"sample_rate": 20000.0},
        "channels": [
            {"name": "accel_plate_z", "kind": "specific_force", "body": "plate", "axis": [0, 0, 1]},
            {"name": "vel_plate_z", "kind": "velocity", "body": "plate", "axis": [0, 0, 1], "frame": "world"},
            {"name": "disp_plate_z", "kind": "displacement", "body": "plate", "axis": [0, 0, 1], "frame": "world"},
            {"name": "P1", "kind": "pressure", "bag": "bag"},
            {"name": "Tgas1", "kind": "temperature", "bag": "bag"},
            {"name": "volume1", "kind": "volume", "bag": "bag"},
            {"name": "mass1", "kind": "gas_mass", "bag": "bag"},
            {"name": "stroke", "kind": "stroke"},
        ],
    }
    for key, value in changes.items():
        cfg[key] = value
    return copy.deepcopy(cfg)


def rich_config() -> dict:
    """Two bags, tendons, an orifice, a vent, friction on an oblique plate: exercises every effect."""
    return {
        "name": "test-rich",
        "ambient": {"pressure": 1.0e4, "temperature": 293.15},
        "gas": {"name": "nitrogen"},
        "gravity": [0.0, 0.0, -9.80665],
        "bodies": [
            {
                "name": "pay",
                "mass": 30.0,
                "inertia": [2.0, 2.0, 2.0],
                "position": [0, 0, 1.0],
                "markers": [{"name": "a", "position": [0.3, 0, 0]}, {"name": "b", "position": [-0.3, 0, 0]}],
            },
            {
                "name": "bagb",
                "mass": 2.0,
                "inertia": [0.2, 0.2, 0.2],
                "position": [0, 0, 0.6],
                "markers": [{"name": "a", "position": [0.3, 0, 0.1]}, {"name": "b", "position": [-0.3, 0, 0.1]}],
            },
        ],
        "bags": [
            {
                "name": "main",
                "number": 1,
                "body": "bagb",
                "lobes": [{"center": [0.2, 0, 0], "radius": 0.3}, {"center": [-0.2, 0, 0], "radius": 0.3}],
                "pressure": 2.0e4,
                "temperature": 293.15,
                "fabric": {"thickness": 0.5e-3, "density": 1200.0, "E": 5.0e8, "nu": 0.3},
            },
            {
                "name": "aux",
                "number": 2,
                "volume": 0.2,
                "pressure": 2.0e4,
                "temperature": 293.15,
                "fabric": {"thickness": 0.5e-3, "density": 1200.0, "E": 5.0e8, "nu": 0.3},
            },
        ],
        "tendons": [
            {"name": "t1", "number": 1, "start": "pay.a", "end": "bagb.a", "EA": 2.0e5, "preload": 100.0},
            {"name": "t2", "number": 2, "start": "pay.b", "end": "bagb.b", "EA": 2.0e5, "preload": 100.0},
        ],
        "orifices": [{"name": "o1", "between": ["main", "aux"], "area": 2e-3, "cd": 0.6}],
        "vents": [{"name": "v1", "bag": "main", "area": 5e-4, "cd": 0.7, "open_time": 0.005}],
        "surfaces": [
            {"name": "ground", "kind": "plane", "point": [0, 0, 0.2995], "normal": [0.1, 0, 1.0], "friction": 0.5}
        ],
        "impact": {"body": "pay", "surface": "ground", "bag": "main", "payload": "world"},
        "end": {"t_end": 0.15, "post": 0.0},
        "output": {"sample_rate": 10000.0},
        "channels": [
            {"name": "accel_pay_z", "kind": "specific_force", "body": "pay", "axis": [0, 0, 1]},
            {"name": "vel_pay_x", "kind": "velocity", "body": "pay", "axis": [1, 0, 0], "frame": "world"},
            {"name": "P1", "kind": "pressure", "bag": "main"},
            {"name": "P2", "kind": "pressure", "bag": "aux"},
            {"name": "F1", "kind": "tendon_force", "tendon": "t1"},
            {"name": "F2", "kind": "tendon_force", "tendon": "t2"},
            {"name": "stroke", "kind": "stroke"},
        ],
        # bodies start moving down at 6 m/s
    }


@pytest.fixture
def drop():
    return drop_config()


@pytest.fixture
def rich():
    cfg = rich_config()
    for b in cfg["bodies"]:
        b["velocity"] = [0.0, 0.0, -6.0]
    return cfg
