"""Configuration schema: impossible values and broken references give clear errors."""

import pytest

from correlate.errors import CorrelateError, ParameterError, SchemaError, SolverError
from correlate.sim import list_presets, load_config, simulate

from .conftest import drop_config


def _bad(mutate, match, error=SchemaError):
    cfg = drop_config()
    mutate(cfg)
    with pytest.raises(error) as exc:
        load_config(cfg)
    assert match in exc.value.message, exc.value.message
    return exc.value


def test_negative_mass_names_the_key():
    err = _bad(lambda c: c["bodies"][0].__setitem__("mass", -2.0), "bodies['plate'].mass")
    assert "greater than 0" in err.message


def test_zero_volume_and_lobe_larger_than_bag():
    _bad(lambda c: c["bags"][0].__setitem__("volume", 0.0), "bags['bag'].volume")
    _bad(lambda c: c["bags"][0].__setitem__("volume", 0.1), "larger than the bag")


def test_unknown_and_missing_keys():
    _bad(lambda c: c["bags"][0].__setitem__("presure", 1e5), "unknown key")
    _bad(lambda c: c["bags"][0].pop("pressure"), "required key is missing")


def test_broken_references():
    _bad(lambda c: c["impact"].__setitem__("bag", "nope"), "no bag named 'nope'")
    _bad(lambda c: c["surfaces"][0].__setitem__("body", "ghost"), "no body named 'ghost'")


def test_tendon_and_inflator_checks():
    def add_tendon(c):
        c["bodies"][0]["markers"] = [{"name": "m", "position": [0, 0, 0]}]
        c["tendons"] = [{"name": "t", "start": "plate.m", "end": "plate.x", "EA": 1e5, "preload": 10.0}]

    _bad(add_tendon, "no marker 'plate.x'")

    def add_inflator(c):
        c["inflators"] = [
            {"name": "i", "bag": "bag", "time": [0.0, 0.01, 0.005], "mass_flow": [0, 1, 0], "temperature": 600.0}
        ]

    _bad(add_inflator, "strictly increasing")


def test_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[ambient\npressure = 1\n")
    with pytest.raises(SchemaError) as exc:
        load_config(bad)
    assert str(bad) in exc.value.message and "TOML" in exc.value.message
    with pytest.raises(SchemaError):
        load_config("no-such-preset")
    with pytest.raises(SchemaError):
        load_config(tmp_path / "missing.toml")


def test_bad_overrides():
    with pytest.raises(ParameterError):
        load_config(drop_config(), {"config.vents.nope.area": 1.0})
    with pytest.raises(ParameterError):
        simulate(drop_config(), "core", overrides={"area": 1.0})
    with pytest.raises(SchemaError):
        load_config(drop_config(), {"config.bodies.plate.mass": -1.0})


def test_diverging_solve_is_a_solver_error():
    # a heavy plate crushes a bag that vents through a large hole: the gas volume collapses
    cfg = drop_config()
    cfg["bodies"][0]["mass"] = 5.0e4
    cfg["vents"] = [{"name": "hole", "bag": "bag", "area": 0.05}]
    cfg["solver"] = {"max_steps": 20000}
    with pytest.raises(SolverError) as exc:
        simulate(cfg, "core")
    assert "volume" in exc.value.message or "steps" in exc.value.message
    cfg = drop_config()
    cfg["solver"] = {"max_steps": 5}
    with pytest.raises(SolverError):
        simulate(cfg, "core")


def test_errors_are_correlate_errors_for_every_preset_loading():
    names = list_presets()
    assert {
        "pathfinder-t1-flat",
        "pathfinder-t2-oblique",
        "pathfinder-t3-bottom",
        "pathfinder-t4-side",
        "afrl-inflation",
        "afrl-wall",
        "afrl-sphere",
    } <= set(names)
    for n in names:
        cfg = load_config(n)
        assert cfg.name == n
    with pytest.raises(CorrelateError):
        load_config("pathfinder-t3-bottom", {"config.layout.lobe_radius": -1.0})
