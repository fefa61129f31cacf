"""The bundled landing-envelope spec (issue 7): a small Monte Carlo sweep of the real simulator
over impact velocity, incline angle, heading, spin, inflation pressure, friction and rock field."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from correlate.sweep import run_sweep
from correlate.sweep.execute import SerialExecutor
from correlate.sweep.spec import load_spec, parse_spec

SPEC = Path(__file__).resolve().parents[2] / "test_data" / "sweeps" / "landing_envelope.toml"
G = 9.80665


def small(samples, **inputs):
    data = tomllib.loads(SPEC.read_text(encoding="utf-8"))
    data["sweep"]["samples"] = samples
    data["inputs"].update(inputs)
    return parse_spec(data, source=SPEC)


def test_bundled_spec_loads_with_rocks_on_the_incline():
    spec = load_spec(SPEC)
    assert spec.rocks is not None and spec.rocks.override == "config.surfaces.ground.rocks"
    assert {
        "config.layout.impact_speed",
        "config.surfaces.ground.incline_deg",
        "config.layout.bag_pressure",
        "config.surfaces.ground.friction",
        "config.bodies.lander.angular_velocity.2",
        "rocks.density",
    } <= set(spec.varied())


def test_small_envelope_runs_ok_with_finite_physically_sane_outputs(tmp_path):
    res = run_sweep(small(8), out=tmp_path / "env", executor=SerialExecutor())
    f = res.frame
    assert (f["status"] == "ok").all(), f["error"].tolist()
    outputs = [c for c in f.columns if c.split(".")[0] in ("peak_accel", "peak_pressure", "tendon", "bounces", "rest")]
    assert np.isfinite(f[outputs].to_numpy(dtype=float)).all()
    # a 330 kg lander on airbags at 18-28 m/s: between the 15 m/s flat landing (~26 g, Table 3) and 100 g
    assert f["peak_accel"].between(10 * G, 100 * G).all()
    p0 = f["config.layout.bag_pressure"]
    for c in [c for c in f.columns if c.startswith("peak_pressure.")]:
        assert (f[c] > p0).all()  # the impact compresses the gas above its inflation pressure
    assert (f["bounces"] >= 0).all() and (f["bounces"] == f["bounces"].round()).all()
    assert (f["rest.distance"] > 0).all()
    assert (f["rest.z"] < 0).all()  # the lander ends up lower: down the slope
    assert (f["rocks.count"] > 0).any()


def test_peak_acceleration_rises_with_impact_velocity_on_average(tmp_path):
    """Nested design: the same 4 random landings (rocks, slope, spin ...) at 18 and 26 m/s."""
    spec = small(4, **{"config.layout.impact_speed": {"distribution": "grid", "values": [18.0, 26.0]}})
    f = run_sweep(spec, out=tmp_path / "grid", executor=SerialExecutor()).frame
    assert (f["status"] == "ok").all(), f["error"].tolist()
    slow = f[f["config.layout.impact_speed"] == 18.0]["peak_accel"].to_numpy()
    fast = f[f["config.layout.impact_speed"] == 26.0]["peak_accel"].to_numpy()
    assert len(slow) == len(fast) == 4
    assert fast.mean() > slow.mean()
