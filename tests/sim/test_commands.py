"""`correlate presets` and `correlate simulate` through the CLI frame."""

import json

import pytest

from correlate.cli import main


def test_presets_lists_shipped_configurations(capsys):
    assert main(["presets", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    names = {p["name"] for p in out["presets"]}
    assert {"pathfinder-t3-bottom", "afrl-sphere"} <= names
    assert main(["presets", "--models"]) == 0
    assert "heat_loss" in capsys.readouterr().out


def test_simulate_writes_store_and_prints_features(tmp_path, capsys):
    store = tmp_path / "s.h5"
    rc = main(["simulate", "afrl-sphere", "--set", "config.vents.vent.area=9.426e-4", "--store", str(store), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["store"] == str(store) and store.exists()
    assert out["features"]["contact"] and "P1_peak_kPa" in out["features"]
    from correlate.io.hdf5 import read_run

    run = read_run(store, out["run"])
    assert run.meta["kind"] == "simulated" and "accel_sphere_x" in run.names
    rc = main(["simulate", "pathfinder-t3-bottom", "--store", str(store)])
    text = capsys.readouterr().out
    assert rc == 0 and "velocity impact / rebound" in text and "F1" in text and "P4" in text


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "no-such-preset"],
        ["simulate", "afrl-sphere", "--set", "config.vents.nope.area=1", "--no-store"],
        ["simulate", "afrl-sphere", "--set", "heat_loss.h=1", "--no-store"],
        ["simulate", "afrl-sphere", "--set", "oops", "--no-store"],
    ],
)
def test_bad_input_is_one_line_error(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
