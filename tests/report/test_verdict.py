"""One verdict from the peak tolerances, the per-phase ISO/TS 18571 grades and the diagnosis (issue 13, defect 1)."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest
from report_html import scan

from correlate.report import build_report
from correlate.report.verdict import combine, diagnosis_phrase, phase_cells


@dataclasses.dataclass
class Row:
    label: str
    within: bool
    delta_pct: float = 0.0

    def record(self):
        return {"delta_pct": self.delta_pct, "tolerance": 0.05}


@dataclasses.dataclass
class Comparison:
    rows: list


def matrix(ratings: dict) -> pd.DataFrame:
    idx = pd.MultiIndex.from_tuples(list(ratings), names=["run", "channel", "phase"])
    return pd.DataFrame({"iso_rating": list(ratings.values())}, index=idx)


ALL_WITHIN = {"drop01": Comparison([Row("peak accel", True), Row("peak P1", True)])}
#: 0.55 is "poor" by ISO/TS 18571's grade limits (fair needs R > 0.58)
AFTER_SEPARATION_FAILS = matrix(
    {
        ("drop01", "P1", "whole"): 0.97,
        ("drop01", "P1", "compression"): 0.98,
        ("drop01", "P1", "after_separation"): 0.55,
    }
)
MISSING_HEAT_LOSS = {"diagnosis": {"verdict_kind": "missing_effect", "effects": ["heat_loss"], "verdict": "x"}}


def test_green_peaks_do_not_hide_a_failing_phase_or_a_missing_effect():
    v = combine(ALL_WITHIN, AFTER_SEPARATION_FAILS, MISSING_HEAT_LOSS)
    assert v.correlates is False and v.css == "fail"
    assert "peaks within tolerance (2 of 2)" in v.text
    assert "P1 after separation (ISO 0.55, drop01) fails" in v.text
    assert "heat_loss missing" in v.text
    assert "correlates:" not in v.text


def test_correlates_only_when_all_three_agree():
    good = matrix({("drop01", "P1", "compression"): 0.96, ("drop01", "P1", "after_separation"): 0.81})
    none = {"diagnosis": {"verdict_kind": "none", "effects": [], "verdict": "nothing missing"}}
    v = combine(ALL_WITHIN, good, none)
    assert v.correlates is True and v.css == "pass" and v.text.startswith("The model correlates")
    # a peak outside tolerance alone fails it
    off = {"drop01": Comparison([Row("peak accel", True), Row("peak P1", False, 12.0)])}
    v = combine(off, good, none)
    assert v.correlates is False and "1 of 2 peak responses are outside tolerance" in v.text
    # without a diagnosis the verdict stays open, and says so
    v = combine(ALL_WITHIN, good, None)
    assert v.correlates is None and v.css == "open" and "not been run" in v.text


@pytest.mark.parametrize(
    ("kind", "effects", "phrase"),
    [
        ("partial", ["heat_loss"], "heat_loss only partly explains"),
        ("not_in_library", [], "no library effect explains"),
        ("tie", ["heat_loss", "leakage"], "heat_loss or leakage"),
        ("instrument", ["sensor_lag:Tgas1"], "instrument artefact (sensor_lag:Tgas1)"),
    ],
)
def test_every_diagnosis_kind_fails_the_verdict_in_words(kind, effects, phrase):
    d = {"verdict_kind": kind, "effects": effects}
    assert phrase in diagnosis_phrase(d)[1]
    assert combine(ALL_WITHIN, None, d).correlates is False


def test_phase_cells_prefer_the_phases_to_the_whole_window():
    cells = phase_cells(AFTER_SEPARATION_FAILS)
    assert [c["phase"] for c in cells] == ["after_separation", "compression"]


def test_report_summary_agrees_with_its_diagnosis(tmp_path):
    """The summary names what the diagnosis section finds (the contradiction of issue 13)."""
    from correlate.synthetic import AnalyticDrop

    test = AnalyticDrop(noise_accel=0.3, seed=1).run("drop01")
    model = AnalyticDrop(restitution=0.5).run("drop01")  # the same pulse: peaks within tolerance
    model.meta["kind"] = "simulated"
    out = tmp_path / "r.html"
    build_report(runs=[test], simulated={"drop01": model}, output=out, diagnosis=MISSING_HEAT_LOSS)
    doc = scan(out.read_text())
    summary = "".join(doc.sections["summary"]["text"])
    assert "heat_loss missing" in summary and "does not correlate" in summary


def test_report_states_the_test_conditions(tmp_path):
    """Defect 8: run descriptions, scalar sources, the reduction steps applied (CFC 600 is one),
    and the unit of every fitted configuration parameter (a speed is in m/s, a pressure in Pa)."""
    import shutil
    from pathlib import Path

    from report_html import scan

    from correlate.study import Study

    camp = tmp_path / "hhl"
    src = Path(__file__).resolve().parents[2] / "test_data" / "hidden_heat_loss"
    shutil.copytree(src, camp, ignore=shutil.ignore_patterns(".correlate"))
    study = Study.open(camp)
    study.calibrate()
    out = tmp_path / "r.html"
    build_report(study, out, diagnosis={"diagnosis": {"verdict_kind": "none", "verdict": "nothing missing"}})
    doc = scan(out.read_text())
    tables = {(t["section"], t["title"]): t for t in doc.tables}
    runs = tables[("test_matrix", "Runs and test conditions")]
    col = {h: i for i, h in enumerate(runs["headers"])}
    row = {r[0]["text"]: r for r in runs["rows"]}["drop03"]
    assert row[col["description"]]["text"] == "4.0 m/s, 20 kPa gauge"  # the manifest's words
    assert row[col["role"]]["text"] == "validate"
    assert float(row[col["config.impact.speed [m/s]"]]["value"]) == 4.0
    assert float(row[col["config.bags.bag.pressure [Pa]"]]["value"]) == 120000.0
    scalars = tables[("test_matrix", "Measured scalars and their sources")]
    assert {r[-1]["text"] for r in scalars["rows"]} == {"light gate"}
    prov = tables[("provenance", "Runs")]
    steps = prov["rows"][0][prov["headers"].index("reduction steps")]["text"]
    assert "cfc_filter" in steps and not steps.startswith("0")
    params = tables[("parameters", "Fitted parameters of the current step")]
    units = {r[0]["text"]: r[params["headers"].index("unit")]["text"] for r in params["rows"]}
    assert units["config.impact.speed[drop01]"] == "m/s" and units["config.vents.vent.cd"] == "1"
    assert any(t["title"] == "Sign-off" or s == "signoff" for (s, _), t in tables.items())
