"""``correlate compare CAMPAIGN``.

On a bundled campaign the command simulates every run with the campaign's
current model (the ladder's last step, else the manifest's starting model);
its own part (reduce, pair, compare, render) is also tested with a stand-in
``current_model_runs`` that returns analytic model runs, whose deltas are
known exactly.
"""

from __future__ import annotations

import json

import pytest
import tomli_w

from correlate.campaign import Campaign
from correlate.cli import main
from correlate.io.csv import write_csv
from correlate.synthetic import AnalyticDrop

from .conftest import MODEL_PARAMS, TEST_PARAMS


@pytest.fixture
def campaign(tmp_path):
    folder = tmp_path / "camp"
    folder.mkdir()
    runs = []
    for i, v in enumerate((13.5, 11.0), start=1):
        r = AnalyticDrop(**{**TEST_PARAMS, "v_impact": v}).run(f"drop{i:02d}")
        write_csv(folder / f"{r.id}.csv", r)
        runs.append(r)
    manifest = {
        "campaign": {"name": "metrics test"},
        "tolerances": {"stroke": 0.05},
        "run": [
            {
                "id": r.id,
                "files": [f"{r.id}.csv"],
                "scalars": {"impact_velocity": {"value": r.scalars["impact_velocity"].value, "unit": "m/s"}},
            }
            for r in runs
        ],
    }
    (folder / "campaign.toml").write_text(tomli_w.dumps(manifest))
    return folder


def test_unknown_configuration_is_one_line_error(campaign, capsys):
    """The analytic stand-in campaign names no simulable configuration."""
    assert main(["compare", str(campaign)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "configuration" in err and "Traceback" not in err


def test_bundled_campaign_is_simulated_and_compared(capsys):
    """The model of no_hidden_effect is the one that made its data: every ISO
    rating of the fitted channels is at least 'good' (> 0.80, metrics.md sec. 3)."""
    from pathlib import Path

    folder = Path(__file__).parents[2] / "test_data" / "no_hidden_effect"
    assert main(["compare", str(folder), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["measured"] for r in out["runs"]] == Campaign.load(folder).run_ids
    for r in out["runs"]:
        assert r["iso_ratings"]["accel_plate_z"] > 0.80
        assert any(row["key"] == "peak_acceleration" for row in r["rows"])


def test_compare_uses_the_current_model_of_the_ladder(tmp_path, capsys):
    """After a calibration the analysis side is the ladder's last step: the model's impact
    velocity of each fit run is the fitted config.impact.speed[run], not the manifest's."""
    import shutil
    from pathlib import Path

    from correlate.api import calibrate_campaign, show_ladder

    folder = tmp_path / "hidden_heat_loss"
    shutil.copytree(Path(__file__).parents[2] / "test_data" / "hidden_heat_loss", folder)
    assert main(["compare", str(folder), "--json"]) == 0
    before = {r["measured"]: r for r in json.loads(capsys.readouterr().out)["runs"]}
    calibrate_campaign(folder)
    fitted = show_ladder(folder)["ladder"]["steps"][-1]["parameters"]
    assert main(["compare", str(folder), "--json"]) == 0
    after = {r["measured"]: r for r in json.loads(capsys.readouterr().out)["runs"]}
    spec = {rid: Campaign.load(folder).run_spec(rid) for rid in after}
    for rid, r in after.items():
        rows = {row["key"]: row for row in r["rows"]}
        v_model = rows["impact_velocity"]["analysis"]
        key = f"config.impact.speed[{rid}]"
        if key in fitted:  # fit run: the fitted velocity
            assert v_model == pytest.approx(fitted[key]["value"], rel=1e-3)
        else:  # held-out run: its own override
            assert v_model == pytest.approx(spec[rid].overrides["config.impact.speed"], rel=1e-3)
        b = {row["key"]: row for row in before[rid]["rows"]}["impact_velocity"]["analysis"]
        assert b == pytest.approx(spec[rid].overrides["config.impact.speed"], rel=1e-3)


def test_tables_with_stand_in_simulation(campaign, capsys, monkeypatch):
    import correlate.commands.compare as cmd

    def current_model_runs(camp, measured):
        return {
            rid: AnalyticDrop(**{**MODEL_PARAMS, "v_impact": v}).run(f"sim_{rid}")
            for rid, v in zip(camp.run_ids, (13.5, 11.0))
        }

    monkeypatch.setattr(cmd, "current_model_runs", current_model_runs)
    assert main(["compare", str(campaign), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["measured"] for r in out["runs"]] == ["drop01", "drop02"]
    rows = {r["key"]: r for r in out["runs"][0]["rows"]}
    assert rows["stroke"]["tolerance"] == "5 %"  # from the manifest
    assert rows["rebound_velocity"]["flag"] == "OUT"  # 0.6 vs 0.5 restitution
    assert main(["compare", str(campaign)]) == 0
    text = capsys.readouterr().out
    assert "velocity rebound" in text and "ISO/TS 18571 rating" in text
