"""The effect/model API: off values reproduce the model without the effect exactly; smoothness;
effects change what they should; a user-written effect runs through the same kernel."""

import time

import numpy as np
import pytest

from correlate.errors import ParameterError
from correlate.sim import EFFECTS, Model, simulate

from .conftest import rich_config
from .user_effect_example import AeroDrag  # noqa: F401  (registers aero_drag)

BUILTINS = [
    "heat_loss",
    "porosity_leak",
    "fabric_elasticity",
    "fabric_mass",
    "skin_compliance",
    "structural_damping",
    "gas_inertia",
    "pressure_dependent_cd",
    "ground_friction",
    "merged_lobe_patch",
]


def _rich():
    cfg = rich_config()
    for b in cfg["bodies"]:
        b["velocity"] = [0.0, 0.0, -6.0]
    return cfg


def _values(run):
    return {n: run[n].values for n in run.names}


@pytest.fixture(scope="module")
def base_run():
    return simulate(_rich(), Model.named("core"))


def test_library_is_complete():
    assert set(BUILTINS) <= set(EFFECTS)
    for name in BUILTINS:
        cls = EFFECTS[name]
        assert cls.__doc__ and cls.source and cls.equation
        assert all(p.unit and p.bounds[0] <= p.default <= p.bounds[1] for p in cls.parameters)


@pytest.mark.parametrize("name", BUILTINS)
def test_effect_at_off_value_is_exactly_the_model_without_it(name, base_run):
    cls = EFFECTS[name]
    off = {p.name: p.off_value for p in cls.parameters if p.off_value is not None}
    run = simulate(_rich(), Model.named("core").with_effect(name, **off))
    a, b = _values(base_run), _values(run)
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), f"{name} at its off value changes {k}"


@pytest.mark.parametrize("name", BUILTINS)
def test_effect_at_default_changes_the_result(name, base_run):
    run = simulate(_rich(), Model.named("core").with_effect(name))
    a, b = _values(base_run), _values(run)
    n = min(len(a["P1"]), len(b["P1"]))
    assert any(not np.array_equal(a[k][:n], b[k][:n]) for k in a), f"{name} at its default does nothing"


def test_output_is_smooth_in_an_effect_parameter():
    cfg = _rich()
    # impulse of the pressure over the first 60 ms (fixed samples: no event-time quantisation)
    reb = [
        float(np.sum(simulate(cfg, Model.named("core").with_effect("heat_loss", h=h))["P1"].values[:600]))
        for h in (100.0, 110.0, 120.0)
    ]
    d1, d2 = reb[1] - reb[0], reb[2] - reb[1]
    assert d1 != 0 and abs(d2 - d1) < 0.05 * abs(d1)  # finite differences behave (no jumps)


def test_model_api():
    m = Model.named("pathfinder-baseline")
    m2 = m.with_effect("heat_loss", h=15.0)
    assert m.has("ground_friction") and not m.has("heat_loss") and m2.has("heat_loss")
    assert m2.value("heat_loss.h") == 15.0
    assert m2.with_params(**{"heat_loss.h": 30.0}).value("heat_loss.h") == 30.0
    assert not m2.without_effect("heat_loss").has("heat_loss")
    names = [p["name"] for p in m2.parameters()]
    assert "heat_loss.h" in names and "ground_friction.s" in names
    for p in m2.parameters():
        assert {"unit", "bounds", "off_value", "scale", "default", "source"} <= set(p)
    text = m2.describe()
    assert "heat_loss" in text and "W/m^2/K" in text
    with pytest.raises(ParameterError):
        m.with_effect("heat_loss", h=-1.0)
    with pytest.raises(ParameterError):
        m.with_effect("no_such_effect")
    with pytest.raises(ParameterError):
        m.with_params(**{"heat_loss.h": 1.0})
    with pytest.raises(ParameterError):
        Model.named("no-such-model")


def test_overrides_reach_effect_and_config_parameters():
    cfg = _rich()
    a = simulate(cfg, Model.named("core").with_effect("heat_loss"), overrides={"heat_loss.h": 500.0})
    b = simulate(cfg, Model.named("core").with_effect("heat_loss", h=500.0))
    assert np.array_equal(a["P1"].values, b["P1"].values)
    c = simulate(cfg, "core", overrides={"config.vents.v1.area": 2e-3})
    d = simulate(cfg, "core")
    assert c.meta["features"]["P1_peak_kPa"] < d.meta["features"]["P1_peak_kPa"]


def test_user_effect_runs_like_a_builtin():
    from .conftest import drop_config

    cfg = drop_config()
    base = simulate(cfg, "core")
    off = simulate(cfg, Model.named("core").with_effect("aero_drag", cda=0.0))
    assert np.array_equal(base["vel_plate_z"].values, off["vel_plate_z"].values)
    on = simulate(cfg, Model.named("core").with_effect("aero_drag", cda=0.5))
    f = on.meta["features"]
    assert f["rebound_velocity_m_s"] < f["impact_velocity_m_s"] * 0.999

    # same speed as built-in effects once compiled
    def best(model):
        ts = []
        for _ in range(5):
            t0 = time.perf_counter()
            simulate(cfg, model)
            ts.append(time.perf_counter() - t0)
        return min(ts)

    t_user = best(Model.named("core").with_effect("aero_drag", cda=0.5))
    t_builtin = best(Model.named("core").with_effect("heat_loss", h=20.0))
    assert t_user < 3.0 * t_builtin + 0.005
