"""Spec validation: every problem is a SchemaError naming the file and the key path."""

from __future__ import annotations

import copy

import pytest

from correlate.errors import SchemaError
from correlate.sweep import load_spec, parse_spec

from .conftest import ishigami_spec

GOOD_TOML = """
[sweep]
name = "landing"
configuration = "pathfinder-t3-bottom"
model = "pathfinder-baseline"
method = "latin-hypercube"
samples = 16
seed = 3

[overrides]
"config.ambient.pressure" = 600.0

[inputs."config.impact.speed"]
distribution = "truncated-normal"
mean = 20.0
std = 2.0
low = 15.0
high = 28.0
unit = "m/s"

[inputs."config.surfaces.ground.friction"]
distribution = "choice"
values = [0.3, 0.5, 0.8]
weights = [1, 2, 1]

[inputs."incline"]
distribution = "grid"
values = [0.0, 30.0, 60.0]
unit = "deg"

[rocks]
density = { distribution = "uniform", low = 0.0, high = 0.5 }
diameter = { distribution = "lognormal", median = 0.2, sigma = 0.5 }
min_diameter = 0.1
max_diameter = 0.6

[[outputs]]
name = "peak_accel"
feature = "peak_acceleration"
body = "lander"
unit = "g"

[[outputs]]
name = "tendon"
feature = "max_tendon_force"
"""


def write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_good_spec_loads_with_every_part(tmp_path):
    spec = load_spec(write(tmp_path, GOOD_TOML))
    assert spec.title == "landing"
    assert list(spec.varied()) == ["config.impact.speed", "config.surfaces.ground.friction", "incline", "rocks.density"]
    assert spec.rocks.override == "config.surfaces.ground.rocks"
    assert [o.name for o in spec.outputs] == ["peak_accel", "tendon"]


def test_digest_ignores_execution_settings_but_not_the_seed(tmp_path):
    a = parse_spec(ishigami_spec(batch_size=10, name="one"))
    b = parse_spec(ishigami_spec(batch_size=99, name="two"))
    c = parse_spec(ishigami_spec(seed=8))
    assert a.digest() == b.digest()
    assert a.digest() != c.digest()


BAD = [
    # (mutation of the Ishigami spec, key path expected in the message, words expected)
    (lambda d: d["sweep"].update(bogus=1), "sweep.bogus", "unknown key"),
    (lambda d: d["inputs"]["x1"].update(distribution="normall"), "inputs.x1", "unknown distribution 'normall'"),
    (lambda d: d["inputs"]["x1"].pop("distribution"), "inputs.x1", "needs a distribution key"),
    (
        lambda d: d["inputs"].update({"v.z": {"distribution": "normal", "mean": 1.0, "std": -1.0}}),
        'inputs."v.z".std',
        "greater than 0",
    ),
    (lambda d: d["inputs"]["x1"].update(low=4.0), "inputs.x1", "must be greater than low"),
    (lambda d: d["inputs"]["x1"].update(unit="furlongz"), "inputs.x1.unit", "unknown unit"),
    (lambda d: d["sweep"].update(samples=100), "sweep", "power of 2"),
    (lambda d: d["sweep"].update(samples=0), "sweep.samples", "greater than or equal to 1"),
    (lambda d: d["sweep"].update(method="quasi"), "sweep.method", "monte-carlo"),
    (lambda d: d["inputs"].update(x4={"distribution": "grid", "values": [1.0, 2.0]}), None, "cannot take the grid"),
    (lambda d: d["sweep"].update(configuration="afrl-sphere"), None, "either configuration"),
    (lambda d: d["inputs"].clear(), None, "at least one input"),
    (lambda d: d.update(overrides={"config.impact.speed": 3.0}), None, "[overrides] only applies to the simulator"),
    (
        lambda d: d["inputs"].update(x4={"distribution": "choice", "values": [1.0, 2.0], "weights": [1.0]}),
        "inputs.x4",
        "2 values",
    ),
    (lambda d: d.update(rocks={"density": 0.1}), "rocks", "diameter distribution"),
    (lambda d: d.update(rocks={"model": "golombek-rapp", "abundance": 1.5}), "rocks", "between 0 and 1"),
    (lambda d: d.update(outputs=[{"name": "a", "feature": "peak"}]), "outputs[0]", "needs a channel"),
    (
        lambda d: d.update(outputs=[{"name": "y", "feature": "stroke", "unit": "kPa"}]),
        "outputs[0]",
        "cannot measure displacement",
    ),
]


@pytest.mark.parametrize("mutate,key,words", BAD)
def test_bad_spec_names_file_key_and_problem(mutate, key, words):
    data = copy.deepcopy(ishigami_spec(method="sobol", samples=64))
    mutate(data)
    with pytest.raises(SchemaError) as err:
        parse_spec(data, source="bad.toml")
    msg = str(err.value)
    assert msg.startswith("bad.toml: ")
    if key is not None:
        assert f"key {key}:" in msg
    assert words in msg


def test_simulator_spec_needs_outputs(tmp_path):
    text = GOOD_TOML.split("[[outputs]]")[0]
    with pytest.raises(SchemaError, match="at least one \\[\\[outputs\\]\\]"):
        load_spec(write(tmp_path, text))


def test_toml_syntax_error_gives_the_line(tmp_path):
    p = write(tmp_path, "[sweep]\nsamples = = 3\n")
    with pytest.raises(SchemaError) as err:
        load_spec(p)
    assert err.value.source == str(p)
    assert err.value.field == "line 2"


def test_missing_spec_file(tmp_path):
    with pytest.raises(SchemaError, match="not found"):
        load_spec(tmp_path / "nope.toml")


def test_configuration_file_is_found_beside_the_spec(tmp_path):
    (tmp_path / "cfg.toml").write_text("name = 'x'\n", encoding="utf-8")
    text = GOOD_TOML.replace('configuration = "pathfinder-t3-bottom"', 'configuration = "cfg.toml"')
    spec = load_spec(write(tmp_path, text))
    assert spec.sweep.configuration == str((tmp_path / "cfg.toml").resolve())


def test_input_file_is_not_modified(tmp_path):
    p = write(tmp_path, GOOD_TOML)
    before = p.read_bytes()
    load_spec(p)
    assert p.read_bytes() == before


# --- a sweep around a campaign's current model (correlate.study.Study) ---------------------------
def _campaign_spec(folder, run="drop01", **extra):
    return {
        "sweep": {"campaign": str(folder), "run": run, "method": "monte-carlo", "samples": 2, "seed": 1, **extra},
        "inputs": {"config.impact.speed": {"distribution": "uniform", "low": 3.5, "high": 4.5}},
        "outputs": [{"name": "stroke", "feature": "stroke"}],
    }


def test_a_campaign_sweep_takes_the_current_model(tmp_path):
    import shutil
    from pathlib import Path

    from correlate.sweep import parse_spec

    src = Path(__file__).resolve().parents[2] / "test_data" / "hidden_heat_loss"
    folder = tmp_path / "camp"
    shutil.copytree(src, folder, ignore=shutil.ignore_patterns(".correlate"))
    spec = parse_spec(_campaign_spec(folder))
    assert spec.sweep.configuration.endswith("plate_drop.toml") and spec.sweep.model == "core"
    assert spec.overrides["config.bags.bag.pressure"] == 110000.0  # drop01's own override
    # a run the campaign does not have, and a campaign sweep with a model of its own, are refused
    with pytest.raises(SchemaError, match="no run 'drop99'"):
        parse_spec(_campaign_spec(folder, run="drop99"))
    with pytest.raises(SchemaError, match="current model"):
        parse_spec(_campaign_spec(folder, model="core"))
