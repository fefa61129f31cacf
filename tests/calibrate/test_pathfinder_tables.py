"""Calibration on the Pathfinder TEST columns (the JPL paper Tables 1-4): fit one table, predict the other.

The claims are physical claims about published data, not frozen figures: calibrated on a table's test
column, the model beats the paper's own analysis on that table (tendon rows included), and carried to
the other table of the same scale it predicts better than the uncalibrated baseline, in all four
directions.
"""

import math
import warnings

import pytest

from correlate.calibrate.tables import (
    DIRECTIONS,
    FREE,
    HELD,
    MODEL_FORM_SIGMA,
    PRESETS,
    REL_SIGMA,
    _feature,
    default_free,
    pathfinder_report,
    render_report,
    row_items,
    row_sigma,
    table_problem,
)
from correlate.calibrate.tables import test_conditions as conditions_of
from correlate.errors import CorrelateWarning, InputError

IDS = [f"T{a}->T{b}" for a, b in DIRECTIONS]
_reports = {}


def report(a, b):
    if (a, b) not in _reports:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CorrelateWarning)  # a fit stopped at max_nfev reports its best values
            _reports[(a, b)] = pathfinder_report(a, b)
        print(render_report(_reports[(a, b)]))
    return _reports[(a, b)]


@pytest.mark.parametrize("pair", DIRECTIONS, ids=IDS)
def test_calibration_beats_the_papers_analysis_on_the_fitted_table(pair):
    rep = report(*pair)
    fit = rep["fit"]
    assert fit["mae_pct"]["calibrated"] < fit["mae_pct"]["analysis"]
    assert rep["cost_after"] < rep["cost_before"]
    if pair[0] in (1, 2, 3):  # the tables that list tendon forces: they are counted
        assert any(r["kind"] == "force" and r["counted"] for r in fit["rows"])


@pytest.mark.parametrize("pair", DIRECTIONS, ids=IDS)
def test_prediction_improves_on_the_baseline(pair):
    rep = report(*pair)
    pred = rep["predict"]["mae_pct"]
    assert pred["predicted"] < pred["baseline"]


@pytest.mark.parametrize("pair", DIRECTIONS, ids=IDS)
def test_fitted_values_are_physical(pair):
    rep = report(*pair)
    for name, p in rep["parameters"].items():
        lo, hi = p["bounds"]
        assert name in FREE and math.isfinite(p["value"]) and lo <= p["value"] <= hi
    # skin damping below a few times the gas's acoustic impedance x 100 (rho c ~ 30-45 Pa s/m here)
    assert rep["parameters"]["structural_damping.c_skin"]["value"] < 3000
    # orifice smaller than a lander face (0.38 scale 0.77 m^2, flight 5.3 m^2)
    assert rep["parameters"]["config.layout.orifice_area"]["value"] < (0.77 if pair[0] in (1, 2) else 5.3)
    assert rep["parameters"]["config.layout.face_penetration"]["value"] > 0


def test_held_parameters_stay_at_the_preset_and_are_reported():
    rep = report(3, 4)
    for name in HELD[3]:
        p = rep["parameters"][name]
        assert p["held"] and p["stderr"] is None and p["value"] == p["start"]
    assert set(default_free(3)) == set(FREE) - set(HELD[3])
    assert default_free(1) == list(FREE)


def test_table3_does_not_identify_the_orifice_but_table4_depends_on_it():
    # the reason for HELD[3]: over the orifice's plausible flight range every counted Table 3 row moves by
    # less than a fifth of its uncertainty, while Table 4's impacted-bag rows move by several sigma
    from correlate.sim import Model, simulate

    model = Model.named("pathfinder-baseline")
    lo, hi = 0.5, 1.0  # [m^2] the scan's 0.5 m^2 and the preset's upper end

    def shifts(table):
        runs = [
            simulate(PRESETS[table], model, overrides={**conditions_of(table), "config.layout.orifice_area": a})
            for a in (lo, hi)
        ]
        out = {}
        for it in row_items(table):
            if it["test"] is None or not it["counted"]:
                continue
            a, b = (_feature(r, it) for r in runs)
            out[it["label"]] = abs(b - a) / (row_sigma(it) * abs(it["test_si"]))  # [sigma]
        return out

    t3, t4 = shifts(3), shifts(4)
    assert max(t3.values()) < 0.2, t3
    assert t4["P1 peak"] > 3 and t4["peak acceleration"] > 3, t4


def test_row_uncertainties():
    items = {it["label"]: it for it in row_items(3)}
    # a tendon peak: load cell and model form in quadrature; larger than either
    peak = row_sigma(items["F4 peak"])
    assert peak == pytest.approx(math.hypot(REL_SIGMA["force"], MODEL_FORM_SIGMA[("force", "peak")]))
    assert peak > REL_SIGMA["force"] and peak >= MODEL_FORM_SIGMA[("force", "peak")]
    # measurements without a model-form term keep the instrument's uncertainty
    assert row_sigma(items["P4 peak"]) == REL_SIGMA["pressure"]
    assert row_sigma(items["stroke"]) == REL_SIGMA["stroke"]
    t1 = {it["label"]: it for it in row_items(1)}
    assert row_sigma(t1["F1 initial"]) == REL_SIGMA["force"]  # a static preload: no junction dynamics
    # the problem's targets use them
    prob = table_problem(3)
    by_name = {t.name: t for t in prob.targets}
    assert by_name["F4 peak"].sigma == pytest.approx(peak * items["F4 peak"]["test_si"])


def test_rows_follow_the_table_numbering():
    labels = [it["label"] for it in row_items(1)]
    assert "P2-P4 peak" in labels and "F4 peak" in labels and "rebound velocity" in labels
    t4 = [it for it in row_items(4) if it["label"] == "P4 peak"]
    assert t4 and t4[0]["test"] is None  # the test value is missing in the source: not a target
    prob = table_problem(4)
    assert all(t.name != "P4 peak" for t in prob.targets)


def test_bad_table_is_a_clear_error():
    with pytest.raises(InputError, match="table"):
        table_problem(7)


def test_the_loop_on_table4_finds_the_merged_lobe_patch():
    # the workbench's own steps on Table 4: calibrate without the loop's effects, failure map, diagnosis,
    # add the effect named; the stroke and the impacted-bag pressure are both too low before it
    from correlate.commands.pathfinder import render_loop, table_loop

    loop = table_loop(4)
    print(render_loop(loop))
    cells = {c["target"]: c for c in loop["failure_map"]["cells"]}
    assert cells["stroke"]["mean_error"] < 0 and cells["P1 peak"]["mean_error"] < 0
    assert loop["diagnosis"]["kind"] == "missing_effect" and loop["added"] == "merged_lobe_patch"
    paper = report(4, 3)["fit"]["mae_pct"]["analysis"]
    assert loop["after"]["mae_pct"] < min(paper, loop["before"]["mae_pct"])
    assert loop["after"]["sse"] < loop["before"]["sse"]
