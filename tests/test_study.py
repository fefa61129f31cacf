"""The Study: the campaign loop in one object; measured parameters, sensor models, their bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from correlate.calibrate import calibrate
from correlate.diagnose.diagnosis import pulls_of
from correlate.errors import SchemaError, UnitError
from correlate.study import Study

DATA = Path(__file__).resolve().parents[1] / "test_data"


def campaign_copy(tmp_path, name="no_hidden_effect", edit=None, runs=None) -> Path:
    folder = tmp_path / name
    shutil.copytree(DATA / name, folder, ignore=shutil.ignore_patterns(".correlate"))
    text = (folder / "campaign.toml").read_text()
    if runs is not None:  # keep only these runs (each [[run]] block up to the next)
        head, *blocks = text.split("[[run]]")
        text = head + "".join("[[run]]" + b for b in blocks if any(f'id = "{r}"' in b for r in runs))
    if edit is not None:
        text = edit(text)
    (folder / "campaign.toml").write_text(text)
    return folder


def tie_light_gate(text: str, value: str | None = None) -> str:
    out = text.replace('source = "light gate" }', 'source = "light gate", parameter = "config.impact.speed" }')
    if value is not None:
        out = out.replace('impact_velocity = { value = 4.000, unit = "m/s", uncertainty = 0.05', value, 1)
    return out


def test_one_rule_model_runs_are_reduced_like_the_test(tmp_path):
    study = Study.open(campaign_copy(tmp_path, runs=["drop01"]))
    sim = study.simulated["drop01"]
    steps = [s["step"] for s in sim.meta["pipeline"]]
    assert steps == [s["step"] for s in study.measured["drop01"].meta["pipeline"]]
    assert study.configurations["drop01"] is study.configurations.get("drop01")  # parsed once


def test_a_tied_scalar_is_a_prior_of_its_parameter(tmp_path):
    study = Study.open(campaign_copy(tmp_path, edit=tie_light_gate))
    assert {rid: [(p.parameter, p.value, p.sigma) for p in ps] for rid, ps in study.priors.items()} == {
        rid: [("config.impact.speed", v, 0.05)]
        for rid, v in {"drop01": 4.0, "drop02": 6.0, "drop03": 4.0, "drop04": 6.0}.items()
    }
    names = [b.name for b in study.setup().fit.blocks if b.is_scalar]
    assert names == ["prior:config.impact.speed"] * 3  # the three fit runs


def test_a_measurement_the_data_contradict_is_pulled(tmp_path):
    # the gate says 4.5 +- 0.03 m/s for a drop made at 4.0: the data, far tighter than 0.03 m/s,
    # hold the speed near 4.0, so the pull is close to (4.0 - 4.5) / 0.03 = -16.7
    edit = lambda t: tie_light_gate(t, 'impact_velocity = { value = 4.500, unit = "m/s", uncertainty = 0.03')
    study = Study.open(campaign_copy(tmp_path, edit=edit, runs=["drop01", "drop02"]))
    setup = study.setup()
    res = calibrate(setup.fit, scores=False)
    pulls = pulls_of(setup.fit, res.residual)
    assert pulls["config.impact.speed[drop01]"] == pytest.approx(-16.7, abs=2.0)
    assert abs(pulls["config.impact.speed[drop02]"]) < 3  # its gate agrees with its data


def test_a_tied_scalar_in_the_wrong_unit_is_refused(tmp_path):
    edit = lambda t: tie_light_gate(t).replace('value = 4.000, unit = "m/s"', 'value = 4.000, unit = "kPa"', 1)
    with pytest.raises(UnitError, match=r"cannot measure 'config.impact.speed'") as exc:
        _ = Study.open(campaign_copy(tmp_path, edit=edit)).priors
    assert "campaign.toml" in str(exc.value) and "run.0.scalars.impact_velocity.parameter" in str(exc.value)


def test_a_scalar_tied_to_nothing_is_refused(tmp_path):
    edit = lambda t: tie_light_gate(t).replace('parameter = "config.impact.speed"', 'parameter = "config.impact.sped"')
    with pytest.raises(SchemaError, match="config.impact.sped") as exc:
        _ = Study.open(campaign_copy(tmp_path, edit=edit)).priors
    assert "run.0.scalars.impact_velocity.parameter" in str(exc.value)


def test_a_tied_scalar_needs_its_uncertainty(tmp_path):
    edit = lambda t: tie_light_gate(t).replace("uncertainty = 0.05, ", "", 1)
    with pytest.raises(SchemaError, match="needs its uncertainty") as exc:
        Study.open(campaign_copy(tmp_path, edit=edit))
    assert "campaign.toml" in str(exc.value)


def test_an_override_with_an_uncertainty_is_a_prior(tmp_path):
    edit = lambda t: t.replace(
        '"config.bags.bag.pressure" = 110000.0 }',
        '"config.bags.bag.pressure" = { value = 110000.0, uncertainty = 200.0 } }',
        1,
    )
    study = Study.open(campaign_copy(tmp_path, edit=edit))
    assert [(p.parameter, p.value, p.sigma) for p in study.priors["drop01"]] == [
        ("config.bags.bag.pressure", 110000.0, 200.0)
    ]
    assert study.manifest_overrides("drop01")["config.bags.bag.pressure"] == 110000.0


def test_a_sensor_offset_shifts_the_model_channel(tmp_path):
    plain = Study.open(campaign_copy(tmp_path / "a", runs=["drop01"]))
    edit = lambda t: t.replace("[[run]]", "[sensors.P1]\noffset = 500.0\n\n[[run]]", 1)
    shifted = Study.open(campaign_copy(tmp_path / "b", edit=edit, runs=["drop01"]))
    a, b = plain.simulated["drop01"]["P1"].values, shifted.simulated["drop01"]["P1"].values
    # the CFC filter is linear and passes a constant: the offset survives the reduction exactly
    assert np.allclose(b - a, 500.0, atol=1e-6)


@pytest.mark.parametrize(
    "sensor,message",
    [
        ("[sensors.P1]\nresonance_hz = 2000.0\n", "mount resonance cannot be on"),
        ("[sensors.T9]\noffset = 1.0\n", "no run measures"),
    ],
)
def test_a_sensor_model_that_cannot_be_is_refused(tmp_path, sensor, message):
    edit = lambda t: t.replace("[[run]]", sensor + "\n[[run]]", 1)
    with pytest.raises(SchemaError, match=message) as exc:
        _ = Study.open(campaign_copy(tmp_path, edit=edit)).sensors
    assert "campaign.toml" in str(exc.value) and "sensors." in str(exc.value)


def test_an_offset_transducer_is_blamed_on_the_instrument(tmp_path):
    folder = campaign_copy(tmp_path, runs=["drop01", "drop02"])
    for name in ("drop01.csv", "drop02.csv"):
        _shift_column(folder / name, "P1", 1.5)  # +1.5 kPa on the pressure transducer
    d = Study.open(folder).diagnose().diagnosis
    assert d.kind == "instrument" and d.effects == ["sensor_offset:P1"], str(d)
    assert d.best.fitted["sensor.P1.offset"] == pytest.approx(1500.0, rel=0.05)


def _shift_column(path: Path, column: str, delta: float) -> None:
    lines = path.read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("Time,"))
    col = lines[header].split(",").index(column)
    for i in range(header + 2, len(lines)):
        cells = lines[i].split(",")
        cells[col] = repr(float(cells[col]) + delta)
        lines[i] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def test_a_kept_diagnosis_is_that_of_exactly_this_state(tmp_path, monkeypatch):
    """diagnose keeps its result; a report on the same state reuses it; new data or a new rung do not."""
    from correlate.report import build_report

    folder = campaign_copy(tmp_path, runs=["drop01", "drop02"])
    study = Study.open(folder)
    made = study.diagnose().to_dict()
    kept = Study.open(folder).saved_diagnosis()
    assert kept is not None and kept["diagnosis"]["verdict"] == made["diagnosis"]["verdict"]

    def no_second_diagnosis(self, **kwargs):
        raise AssertionError("the report diagnosed again although a diagnosis of this state is kept")

    with monkeypatch.context() as m:
        m.setattr(Study, "diagnose", no_second_diagnosis)
        report = build_report(Study.open(folder), tmp_path / "report.html")
    assert made["diagnosis"]["verdict"] in report.path.read_text(encoding="utf-8")
    # another argument or an edited lab file is another state
    assert Study.open(folder).saved_diagnosis(stride=7) is None
    _shift_column(folder / "drop02.csv", "P1", 0.0)  # rewritten: another modification time
    assert Study.open(folder).saved_diagnosis() is None
