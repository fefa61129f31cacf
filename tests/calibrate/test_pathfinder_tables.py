"""Calibration on the Pathfinder TEST columns (the JPL paper Tables 1-4): fit one table, predict the next.

The bounds are the figures of docs/pathfinder_calibration.md (current MAE against the test)
plus a small margin, so that a change that makes the calibration or the prediction worse fails.
"""

import math

import pytest

from correlate.calibrate.tables import (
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
from correlate.errors import InputError

MARGIN = 1.0  # [% points] on top of the figures reported in docs/pathfinder_calibration.md
# current figures (docs/pathfinder_calibration.md): fit MAE, predicted MAE [%]
CURRENT = {(1, 2): (12.1, 26.8), (3, 4): (51.6, 8.6)}

_reports = {}


def report(a, b):
    if (a, b) not in _reports:
        _reports[(a, b)] = pathfinder_report(a, b)
        print(render_report(_reports[(a, b)]))
    return _reports[(a, b)]


@pytest.mark.parametrize("pair", [(1, 2), (3, 4)], ids=["T1->T2", "T3->T4"])
def test_mae_does_not_get_worse(pair):
    rep = report(*pair)
    fit_now, pred_now = CURRENT[pair]
    assert rep["fit"]["mae_pct"]["calibrated"] <= fit_now + MARGIN
    assert rep["predict"]["mae_pct"]["predicted"] <= pred_now + MARGIN
    # the fit must improve on the baseline on the table it was fitted to
    assert rep["fit"]["mae_pct"]["calibrated"] < rep["fit"]["mae_pct"]["baseline"]
    assert rep["cost_after"] < rep["cost_before"]


@pytest.mark.parametrize("pair", [(1, 2), (3, 4)], ids=["T1->T2", "T3->T4"])
def test_calibration_beats_the_papers_analysis_on_the_fitted_table(pair):
    rep = report(*pair)
    assert rep["fit"]["mae_pct"]["calibrated"] < rep["fit"]["mae_pct"]["analysis"]


def test_t1_prediction_beats_the_papers_analysis():
    rep = report(1, 2)
    assert rep["predict"]["mae_pct"]["predicted"] < rep["predict"]["mae_pct"]["analysis"]


def test_t4_prediction_is_no_worse_than_the_uncalibrated_baseline():
    # the flight calibration is only worth carrying to Table 4 if it does not spoil the baseline there
    rep = report(3, 4)
    assert rep["predict"]["mae_pct"]["predicted"] <= rep["predict"]["mae_pct"]["baseline"]


@pytest.mark.parametrize("pair", [(1, 2), (3, 4)], ids=["T1->T2", "T3->T4"])
def test_fitted_values_are_physical(pair):
    rep = report(*pair)
    for name, p in rep["parameters"].items():
        lo, hi = FREE[name]["bounds"]
        assert math.isfinite(p["value"]) and lo <= p["value"] <= hi
    # skin damping below a few times the gas's acoustic impedance x 100 (rho c ~ 30-45 Pa s/m here)
    assert rep["parameters"]["structural_damping.c_skin"]["value"] < 3000
    # orifice smaller than a lander face (0.38 scale 0.77 m^2, flight 5.3 m^2)
    assert rep["parameters"]["config.layout.orifice_area"]["value"] < (0.77 if pair == (1, 2) else 5.3)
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
