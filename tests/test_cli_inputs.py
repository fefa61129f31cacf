"""Bad input through ``correlate inspect``, and the ``inspect`` / ``reduce``
commands on the bundled analytic campaign.

Every bad file must give exit status 2, one ``error:`` line that names the
file, no traceback, and leave the file as it was.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from correlate.cli import main
from correlate.constants import G0
from correlate.io.mme import write_mme
from correlate.synthetic import AnalyticDrop

REPO = Path(__file__).resolve().parents[1]
ANALYTIC = REPO / "test_data" / "analytic_drop"

HEADER = "time [s],P1 [kPa]\n"


def _csv(tmp, name, text):
    p = tmp / name
    p.write_text(text)
    return p


def _bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    """name -> (path, a phrase the error must contain)."""
    files = {
        "empty": (_csv(tmp, "empty.csv", ""), "empty"),
        "no time column": (_csv(tmp, "notime.csv", "P1 [kPa],P2 [kPa]\n1,2\n3,4\n"), "time"),
        "non-monotonic time": (_csv(tmp, "back.csv", HEADER + "0.0,1\n0.2,2\n0.1,3\n"), "line"),
        "duplicate time": (_csv(tmp, "dup.csv", HEADER + "0.0,1\n0.1,2\n0.1,3\n"), "line"),
        "text in a number column": (_csv(tmp, "text.csv", HEADER + "0.0,1\n0.1,abc\n0.2,3\n"), "line"),
        "NaN in a number column": (_csv(tmp, "nan.csv", HEADER + "0.0,1\n0.1,nan\n0.2,3\n"), "line"),
        "unknown unit": (_csv(tmp, "unit.csv", "time [s],P1 [blorps]\n0,1\n0.1,2\n"), "unit"),
        "mismatched column lengths": (_csv(tmp, "short.csv", HEADER + "0.0,1\n0.1\n0.2,3\n"), "line"),
    }
    # truncated HDF5: a valid store cut in half
    good = tmp / "good.h5"
    with h5py.File(good, "w") as f:
        f.create_dataset("x", data=np.arange(100000.0))
    cut = tmp / "truncated.h5"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    files["truncated HDF5"] = (cut, "")
    # truncated zip of an MME test
    run = AnalyticDrop().run("t1")
    mme_zip = tmp / "t1.zip"
    write_mme(mme_zip, run, test_number="t1")
    cutzip = tmp / "truncated.zip"
    cutzip.write_bytes(mme_zip.read_bytes()[: mme_zip.stat().st_size // 2])
    files["truncated zip"] = (cutzip, "")
    # MME header missing a required channel key
    folder = tmp / "t2"
    write_mme(folder, run, test_number="t2")
    chan = sorted((folder / "Channel").glob("*.001"))[0]
    lines = chan.read_text(encoding="latin-1").splitlines(keepends=True)
    chan.write_text("".join(l for l in lines if not l.lower().startswith("sampling interval")), encoding="latin-1")
    files["MME header missing keys"] = (folder, "Sampling interval")
    return files


def _digest(p: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p.rglob("*")) if p.is_dir() else [p]:
        if f.is_file():
            h.update(f.read_bytes())
    return h.hexdigest()


BAD_NAMES = [
    "empty",
    "no time column",
    "non-monotonic time",
    "duplicate time",
    "text in a number column",
    "NaN in a number column",
    "unknown unit",
    "mismatched column lengths",
    "truncated HDF5",
    "truncated zip",
    "MME header missing keys",
]


@pytest.mark.parametrize("case", BAD_NAMES)
def test_inspect_bad_input(tmp_path, case):
    path, phrase = _bad_files(tmp_path)[case]
    before = _digest(path)
    proc = subprocess.run(
        [sys.executable, "-m", "correlate.cli", "inspect", str(path)], capture_output=True, text=True, cwd=tmp_path
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    err = proc.stderr.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    assert path.name in err
    assert phrase.lower() in err.lower()
    assert _digest(path) == before  # the input is never modified
    assert proc.stdout == ""  # nothing half-printed


def test_inspect_lists_channels_and_features(capsys):
    """drop01 is AnalyticDrop(seed=1, noise, bias): its features are exact up to
    the noise and the CFC filtering (tolerances as in tests/reduce)."""
    assert main(["inspect", str(ANALYTIC / "drop01.csv"), "--features", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    names = [c["name"] for c in out["channels"]]
    assert {"accel_plate_z", "P1", "F1", "disp_plate_z"} <= set(names)
    acc = next(c for c in out["channels"] if c["name"] == "accel_plate_z")
    assert acc["unit"] == "m/s^2" and acc["original_unit"] == "g"
    assert acc["sample_rate_hz"] == pytest.approx(10_000.0)
    feats = {f["key"]: f["value"] for f in out["features"]}
    exact = AnalyticDrop().features()
    assert feats["impact_velocity"] == pytest.approx(exact["impact_velocity"], rel=1e-3)
    assert feats["rebound_velocity"] == pytest.approx(exact["rebound_velocity"], rel=0.02)
    assert feats["stroke"] == pytest.approx(exact["stroke"], rel=0.02)


def test_reduce_writes_store_atomically(tmp_path, capsys):
    camp = tmp_path / "analytic"
    shutil.copytree(ANALYTIC, camp, ignore=shutil.ignore_patterns(".correlate"))
    before = {p.name: _digest(p) for p in camp.iterdir()}
    assert main(["reduce", str(camp)]) == 0
    text = capsys.readouterr().out
    assert "stroke" in text and "drop01" in text and "drop02" in text
    store = camp / ".correlate" / "store.h5"
    from correlate.io.hdf5 import list_runs, read_run

    assert sorted(list_runs(store)) == ["drop01", "drop02"]
    reduced = read_run(store, "drop01")
    assert reduced.meta.get("pipeline"), "the reduction steps are recorded with the run"
    # a failing reduction (a manifest naming a missing file) leaves the store untouched
    good_store = store.read_bytes()
    manifest = camp / "campaign.toml"
    manifest.write_text(manifest.read_text().replace('files = ["drop01.csv"]', 'files = ["gone.csv"]'))
    assert main(["reduce", str(camp)]) == 2
    assert store.read_bytes() == good_store
    assert {p.name: _digest(p) for p in camp.iterdir() if p.name not in ("campaign.toml", ".correlate")} == {
        k: v for k, v in before.items() if k not in ("campaign.toml", ".correlate")
    }


# --- inspect: the options a manifest has, the skipped channels, the feature convention ------------
def _tdms_two_groups(path):
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    wf = {"wf_increment": 1e-3}
    with TdmsWriter(path) as w:
        w.write_segment(
            [
                RootObject({}),
                GroupObject("Run 1"),
                GroupObject("Run 2"),
                ChannelObject("Run 1", "Druck", np.ones(5), properties=wf),
                ChannelObject("Run 2", "Druck", 2 * np.ones(5), properties=wf),
                ChannelObject("Run 2", "Note", np.array(["a"] * 5), properties=wf),
            ]
        )
    return path


def test_inspect_units_channel_map_and_group(tmp_path, capsys):
    p = _tdms_two_groups(tmp_path / "rig.tdms")
    argv = ["inspect", str(p), "--group", "Run 2", "--units", "Druck=bar", "--channel-map", "Druck=P2", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    (ch,) = out["channels"]
    assert ch["name"] == "P2" and ch["original_unit"] == "bar" and ch["max"] == pytest.approx(2e5)
    assert [s["channel"] for s in out["skipped"]] == ["Note"] and "not numeric" in out["skipped"][0]["reason"]
    # the human-readable table lists the skipped channel and why
    assert main(["inspect", str(p), "--group", "Run 2", "--units", "Druck=bar"]) == 0
    text = capsys.readouterr().out
    assert "skipped channel" in text and "Note" in text and "not numeric" in text


@pytest.mark.parametrize(
    "argv, phrase",
    [
        (["--units", "Druck"], "is not NAME=UNIT"),
        (["--channel-map", "=P1"], "is not FILE=NAME"),
        (["--group", "Run 9"], "no group 'Run 9'"),
        (["--units", "Druck=(kPa"], "unknown unit '(kPa'"),
    ],
)
def test_inspect_bad_options_are_one_line_errors(tmp_path, argv, phrase):
    p = _tdms_two_groups(tmp_path / "rig.tdms")
    proc = subprocess.run(
        [sys.executable, "-m", "correlate.cli", "inspect", str(p), *argv], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    err = proc.stderr.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1 and phrase in err, err


def test_feature_convention_is_stated_and_chosen(tmp_path, capsys):
    """One pulse under two names: the canonical accel_plate_z (vertical, gravity removed) and a lab
    name without a direction (kinematic).  Their velocity changes differ by g times the contact
    duration (the integral of g over the pulse); --gravity makes them agree."""
    from correlate.io.csv import write_csv

    drop = AnalyticDrop()
    run = drop.run("d1").select(["accel_plate_z"])
    canonical = write_csv(tmp_path / "canonical.csv", run, units={"accel_plate_z": "g"})
    lab = tmp_path / "lab.csv"
    lab.write_text(canonical.read_text().replace("accel_plate_z", "Beschleunigung"))

    def features(path, *extra):
        assert main(["inspect", str(path), "--features", "--json", *extra]) == 0
        out = json.loads(capsys.readouterr().out)
        return {f["key"]: f["value"] for f in out["features"]}, out["feature_convention"]

    f_can, conv_can = features(canonical)
    f_lab, conv_lab = features(lab)
    assert conv_can["gravity_removed"] and conv_can["gravity"] == pytest.approx(G0)
    assert not conv_lab["gravity_removed"] and "no vertical direction" in conv_lab["chosen_by"]
    duration = f_can["contact_duration"]
    assert abs(f_lab["velocity_change"] - f_can["velocity_change"]) == pytest.approx(G0 * duration, rel=1e-6)
    f_chosen, conv_chosen = features(lab, "--gravity", "remove")
    assert conv_chosen["gravity_removed"] and conv_chosen["chosen_by"] == "--gravity remove"
    assert f_chosen["velocity_change"] == pytest.approx(f_can["velocity_change"], rel=1e-12)
    assert main(["inspect", str(lab), "--features"]) == 0
    assert "kinematic acceleration" in capsys.readouterr().out
