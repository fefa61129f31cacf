"""The campaign builder: guesses, the manifest it writes, and the Build page driven with AppTest."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from correlate.app import builder, state
from correlate.campaign import Campaign
from correlate.errors import CorrelateError

ROOT = Path(__file__).resolve().parents[2]
HIDDEN = ROOT / "test_data" / "hidden_heat_loss"


@pytest.mark.parametrize(
    ("name", "quantity", "taken", "guess"),
    [
        ("accel_plate_z", "acceleration", (), "accel_plate_z"),  # canonical already
        ("p2", "pressure", (), "P2"),
        ("Press 1", None, (), "P1"),  # the quantity from the words of the name
        ("Bag pressure", "pressure", ("P1",), "P2"),  # numbered on when taken
        ("Acc Z", "acceleration", (), "accel_plate_z"),
        ("LVDT travel", "displacement", (), "stroke"),
        ("mystery", None, (), "mystery"),  # unknown: kept
    ],
)
def test_guess_channel(name, quantity, taken, guess):
    assert builder.guess_channel(name, quantity, taken) == guess


def test_condition_keys_follow_the_configuration():
    from correlate.sim.config import read_raw

    raw, _ = read_raw(HIDDEN / "plate_drop.toml")
    keys = builder.condition_keys(raw)
    assert keys["mass"] == "config.bodies.plate.mass" and keys["pressure"] == "config.bags.bag.pressure"
    d = builder.condition_defaults(raw)  # the values the file writes
    assert d["mass"] == 25.0 and d["speed"] == 5.0 and d["ambient_pressure"] == 1.0e5


def _folder(tmp_path, names=("drop01.csv", "drop02.csv", "drop04.csv")):
    folder = tmp_path / "raw"
    folder.mkdir()
    for n in (*names, "plate_drop.toml"):
        shutil.copy(HIDDEN / n, folder / n)
    return folder


def test_saved_manifest_is_the_campaign_the_cli_reads(tmp_path):
    from correlate.sim.config import read_raw

    folder = _folder(tmp_path)
    raw, _ = read_raw(folder / "plate_drop.toml")
    keys = builder.condition_keys(raw)
    runs = [
        builder.RunDraft(
            "drop01",
            "drop01.csv",
            "fit",
            "4.0 m/s, 10 kPa gauge",
            {"speed": 4.0, "pressure": 110000.0},
            {},
            {"impact_velocity": {"value": 4.0, "unit": "m/s", "uncertainty": 0.05, "source": "light gate"}},
        ),
        builder.RunDraft("drop02", "drop02.csv", "fit", "", {"speed": 6.0, "pressure": 110000.0}),
        builder.RunDraft("drop04", "drop04.csv", "validate", "", {"speed": 6.0, "pressure": 120000.0}),
    ]
    draft = builder.CampaignDraft(
        "built",
        "plate_drop.toml",
        runs,
        keys,
        free=["config.vents.vent.cd", "config.impact.speed"],
        channels=["accel_plate_z", "P1"],
    )
    camp = builder.save(draft, folder)
    again = Campaign.load(folder / "campaign.toml")  # what `correlate diagnose FOLDER` reads
    assert again.run_ids == camp.run_ids == ["drop01", "drop02", "drop04"]
    assert again.manifest.model.free == ["config.vents.vent.cd", "config.impact.speed"]
    assert again.run_spec("drop04").role == "validate"
    assert again.run_spec("drop02").overrides["config.impact.speed"] == 6.0
    assert again.run_spec("drop01").scalars["impact_velocity"].source == "light gate"
    assert [r.id for r in again.measured_runs()] == ["drop01", "drop02", "drop04"]
    # a draft naming a file that is not there is refused, and nothing is written
    before = (folder / "campaign.toml").read_bytes()
    bad = builder.CampaignDraft("x", "plate_drop.toml", [builder.RunDraft("a", "missing.csv")], keys)
    with pytest.raises(CorrelateError, match="missing.csv"):
        builder.save(bad, folder)
    assert (folder / "campaign.toml").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["raw"]  # no scratch folder left


def test_build_page_from_a_server_folder(app, tmp_path):
    """Build: a folder of three raw lab files and their configuration, no manifest; the saved
    campaign opens, names free parameters, and Diagnose no longer stops at "no parameter is free"."""
    folder = _folder(tmp_path)
    app.switch_page(state.PAGES["builder"]).run()
    app.radio(key="build_source").set_value("a folder on the server").run()
    app.text_input(key="build_server_folder").set_value(str(folder)).run()
    app.button(key="build_stage_folder").click().run()
    assert not app.exception and not [e.value for e in app.error], [e.value for e in app.error]
    assert app.selectbox(key="build_config").value == "plate_drop.toml"
    for rid, speed in (("drop01", 4.0), ("drop02", 6.0), ("drop04", 6.0)):
        app.number_input(key=f"build_{rid}.csv_speed").set_value(speed)
    app.number_input(key="build_drop01.csv_pressure").set_value(110000.0)
    app.selectbox(key="build_drop04.csv_role").set_value("validate")
    app.button(key="build_preview").click().run()
    assert not [e.value for e in app.error], [e.value for e in app.error]
    assert any("3 run(s)" in m.value for m in app.success)
    app.button(key="build_save").click().run()
    assert not app.exception and not [e.value for e in app.error], [e.value for e in app.error]
    opened = Path(app.session_state[state.CAMPAIGN])
    assert opened.resolve().is_relative_to((tmp_path / "workspace").resolve())  # the user's folder untouched
    assert not (folder / "campaign.toml").exists()
    camp = Campaign.load(opened)
    assert camp.manifest.model.free and camp.manifest.model.base == "core"
    assert camp.run_spec("drop01").overrides["config.impact.speed"] == 4.0
    assert camp.run_spec("drop04").role == "validate"
    # the bundled files carry a 20 ms pre-trigger at negative times: their t = 0 is the trigger
    assert camp.manifest.reduction == {"time_zero": "none"}
    assert len(app.get("download_button")) == 1


def test_time_zero_default_follows_the_records():
    # a record with its pre-trigger at negative times was put on the trigger by the recorder
    assert builder.default_time_zero([-0.02, -0.03]) == "none"
    # one record starting at 0 (or later): contact is found in the data
    assert builder.default_time_zero([-0.02, 0.0]) == "threshold"
    assert builder.default_time_zero([0.5]) == "threshold"
    assert builder.default_time_zero([]) == "threshold"
