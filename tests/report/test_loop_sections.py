"""The report's diagnosis, ladder, parameters and comparison sections after the calibrate / diagnose
loop ran on a copy of a bundled hidden-effect campaign: every number equals the API's
(correlate.api.show_ladder, diagnose_campaign; the current model's fitted values)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from report_html import scan

from correlate import api
from correlate.report import build_report

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def looped(tmp_path_factory):
    """hidden_heat_loss copied, calibrated (step 0) and given heat_loss (step 1); its report."""
    folder = tmp_path_factory.mktemp("loop") / "hidden_heat_loss"
    shutil.copytree(ROOT / "test_data" / "hidden_heat_loss", folder)
    api.calibrate_campaign(folder)
    api.add_effect(folder, "heat_loss")
    out = folder.parent / "report.html"
    build_report(folder, out)
    diag = api.diagnose_campaign(folder)  # the same diagnosis the report made of the current model
    return folder, scan(out.read_text(encoding="utf-8")), diag


def _table(doc, section, title):
    for t in doc.tables:
        if t["section"] == section and t["title"] == title:
            return t
    raise AssertionError(
        f"no table {title!r} in {section!r}: "
        + ", ".join(str(t["title"]) for t in doc.tables if t["section"] == section)
    )


def _cols(table):
    return {h: i for i, h in enumerate(table["headers"])}


def _num(cell):
    return None if cell["value"] is None else float(cell["value"])


def test_ladder_section_equals_show_ladder(looped):
    folder, doc, _ = looped
    steps = api.show_ladder(folder)["ladder"]["steps"]
    assert doc.sections["ladder"]["available"] == "yes"
    table = _table(doc, "ladder", "Steps")
    col = _cols(table)
    assert (
        [r[col["model"]]["text"] for r in table["rows"]] == [s["label"] for s in steps] == ["baseline", "+ heat_loss"]
    )
    for row, s in zip(table["rows"], steps):
        assert _num(row[col["weighted SSE"]]) == s["summary"]["sse"]
        assert _num(row[col["mean ISO rating"]]) == s["summary"]["mean_iso18571"]
        assert _num(row[col["validation SSE"]]) == s["meta"]["validation"]["summary"]["sse"]
    # the hidden effect added: the weighted error of the fit runs falls
    assert steps[1]["summary"]["sse"] < steps[0]["summary"]["sse"]


def test_parameters_section_is_the_last_step(looped):
    folder, doc, _ = looped
    last = api.show_ladder(folder)["ladder"]["steps"][-1]
    table = _table(doc, "parameters", "Fitted parameters of the current step")
    col = _cols(table)
    got = {r[0]["text"]: _num(r[col["value"]]) for r in table["rows"]}
    assert got == {k: p["value"] for k, p in last["parameters"].items()}
    assert "heat_loss.h" in got
    model = _table(doc, "parameters", "Parameters of the current model (units and bounds)")
    mc = _cols(model)
    row = next(r for r in model["rows"] if r[0]["text"] == "heat_loss.h")
    assert row[mc["unit"]]["text"] == "W/m^2/K"
    assert _num(row[mc["value"]]) == pytest.approx(last["parameters"]["heat_loss.h"]["value"], rel=1e-12)


def test_diagnosis_section_equals_diagnose_campaign(looped):
    _, doc, diag = looped
    d = diag["diagnosis"]
    assert doc.sections["diagnosis"]["available"] == "yes"
    body = "".join(doc.sections["diagnosis"]["text"])
    assert f"Verdict: {d['verdict']}" in body
    assert "(ladder step 1: + heat_loss)" in body
    table = _table(doc, "diagnosis", "Ranking of missing effects")
    col = _cols(table)
    scores = d["screen"]["scores"]
    assert [r[0]["text"] for r in table["rows"]] == [s["name"] for s in scores]
    assert "heat_loss" not in [s["name"] for s in scores]  # the model has it now
    refits = {r["name"]: r for r in d["refits"]}
    for row, s in zip(table["rows"], scores):
        for key, header in (("z", "z"), ("lm", "LM"), ("lm_eff", "LM_eff"), ("p_value", "p")):
            want = s.get(key)
            got = _num(row[col[header]])
            assert (got is None) if want is None else got == pytest.approx(want, rel=1e-9), (s["name"], key)
        assert _num(row[col["predicted drop %"]]) == pytest.approx(100 * s["predicted_fraction"], rel=1e-9)
        if s["name"] in refits:
            assert _num(row[col["achieved drop %"]]) == pytest.approx(
                100 * refits[s["name"]]["drop_fraction"], rel=1e-9
            )
        assert row[col["sign check"]]["text"] == ("ok" if s["admissible"] else row[col["sign check"]]["text"])
    ties = d["screen"].get("ties") or []
    if ties:
        tt = _table(doc, "diagnosis", "Ties (look-alike effects)")
        assert [_num(r[2]) for r in tt["rows"]] == pytest.approx([t["cosine"] for t in ties], rel=1e-9)


def test_comparison_is_against_the_current_model(looped):
    """The Tables 1-4 analysis column is the current model: each fit run's impact velocity is its
    fitted config.impact.speed[run] of the last ladder step."""
    folder, doc, _ = looped
    last = api.show_ladder(folder)["ladder"]["steps"][-1]["parameters"]
    n = 0
    for rid in ("drop01", "drop02", "drop04"):
        table = _table(doc, "comparison", f"Run {rid}: test against model")
        col = _cols(table)
        row = next(r for r in table["rows"] if r[0]["text"] == "velocity impact")
        assert _num(row[col["analysis"]]) == pytest.approx(last[f"config.impact.speed[{rid}]"]["value"], rel=1e-3)
        n += 1
    assert n == 3
    assert "ladder step 1: + heat_loss" in "".join(doc.sections["comparison"]["text"])
