"""compare(): the paper-style table, tolerances, renderings, V&V 20 uncertainty."""

from __future__ import annotations

import csv
import io
import math

import pytest

from correlate.constants import G0
from correlate.errors import CorrelateWarning, ParameterError
from correlate.metrics import compare
from correlate.metrics.comparison import parse_tolerance
from correlate.metrics.uncertainty import channel_noise, combine_input, is_significant, validation_uncertainty
from correlate.reduce.features import drop_features
from correlate.synthetic import AnalyticDrop

from .conftest import MODEL_PARAMS, TEST_PARAMS

ORDER = [
    "velocity impact",
    "velocity rebound",
    "peak acceleration",
    "stroke",
    "pressure P1 initial",
    "pressure P1 peak",
    "tendon force F1 initial",
    "tendon force F1 peak",
    "restitution",
    "contact duration",
    "time of peak acceleration",
]


@pytest.fixture
def comparison(test_drop, model_drop):
    return compare(test_drop.run("drop01"), model_drop.run("sim01"))


def test_rows_in_the_papers_order_and_wording(comparison):
    assert [r.label for r in comparison.rows] == ORDER
    assert [r.unit for r in comparison.rows] == ["m/s", "m/s", "g", "m", "kPa", "kPa", "N", "N", "1", "ms", "ms"]


def test_deltas_are_the_feature_differences(test_drop, model_drop, comparison):
    """delta = analysis - test of the same drop_features on both runs, exactly;
    and the exact analytic differences within the sampling of the features (the
    contact threshold and the 0.1 ms samples: 2e-4 of the value)."""
    fa = drop_features(test_drop.run())
    fb = drop_features(model_drop.run())
    exact_a, exact_b = test_drop.features(), model_drop.features()
    for r in comparison.rows:
        assert r.test == fa[r.key].value and r.analysis == fb[r.key].value
        assert r.delta == fb[r.key].value - fa[r.key].value
        assert r.delta == pytest.approx(exact_b[r.key] - exact_a[r.key], abs=2e-4 * abs(exact_a[r.key]) + 1e-12)
        if r.test:
            assert r.delta_pct == pytest.approx(100 * r.delta / abs(r.test))


def test_display_units(comparison):
    """Stored SI, shown in engineering units: g, kPa, ms."""
    rec = {r["key"]: r for r in comparison.records()}
    si = {r["key"]: r for r in comparison.records("si")}
    assert rec["peak_acceleration"]["test"] == pytest.approx(si["peak_acceleration"]["test"] / G0)
    assert rec["P1.peak"]["analysis"] == pytest.approx(11.4)
    assert rec["P1.peak"]["delta"] == pytest.approx(0.4)
    assert rec["contact_duration"]["delta"] == pytest.approx(1e3 * si["contact_duration"]["delta"])
    assert si["P1.peak"]["unit"] == "Pa" and rec["P1.peak"]["unit"] == "kPa"


def test_default_tolerance_flags(comparison):
    """10 % by default: the rebound (+20 %), restitution (+20 %) and F1 peak
    (+15.4 %) are out; the 3.6 % pressure peak and the 5 % preload are in."""
    flags = {r.key: r.flag for r in comparison.rows}
    assert flags["rebound_velocity"] == "OUT" and flags["restitution"] == "OUT"
    assert flags["F1.peak"] == "OUT"
    assert flags["P1.peak"] == "ok" and flags["F1.initial"] == "ok" and flags["impact_velocity"] == "ok"
    assert {r.key for r in comparison.flagged} == {k for k, f in flags.items() if f == "OUT"}


def test_tolerance_resolution(test_drop, model_drop):
    """Key beats channel beats feature name beats quantity beats default."""
    tol = {"P1.peak": "3 %", "F1": 0.2, "initial": 0.01, "default": 0.5}
    c = compare(test_drop.run(), model_drop.run(), tol, scores=False)
    r = {x.key: x for x in c.rows}
    assert r["P1.peak"].tolerance.source == "P1.peak" and r["P1.peak"].flag == "OUT"  # 3.6 % > 3 %
    assert r["F1.peak"].tolerance.source == "F1" and r["F1.peak"].flag == "ok"  # 15 % < 20 %
    assert r["P1.initial"].tolerance.source == "initial"  # name beats quantity
    assert r["F1.initial"].tolerance.source == "F1"  # channel beats name
    assert r["stroke"].tolerance.source == "default" and r["stroke"].flag == "ok"
    assert r["rebound_velocity"].flag == "ok"  # 20 % < 50 %
    c = compare(test_drop.run(), model_drop.run(), {"pressure": "0.05 kPa"}, scores=False)
    r = c.row("P1.initial")
    assert r.tolerance.source == "pressure" and r.tolerance.limit(8100) == pytest.approx(50.0)  # absolute, Pa
    assert r.tolerance.describe("pressure") == "0.05 kPa"


def test_bad_tolerances(test_drop, model_drop):
    m, s = test_drop.run(), model_drop.run()
    with pytest.raises(ParameterError, match="fraction between 0 and 1"):
        compare(m, s, {"stroke": 10}, scores=False)
    with pytest.raises(ParameterError, match="cannot measure|unit of"):
        compare(m, s, {"P1.peak": "3 N"}, scores=False)
    with pytest.raises(ParameterError):
        compare(m, s, {"stroke": "lots"}, scores=False)
    with pytest.warns(CorrelateWarning, match="P9"):
        c = compare(m, s, {"P9": 0.1}, scores=False)
    assert any("P9" in n for n in c.notes)
    assert parse_tolerance("12.5%", "force", "F1.peak").value == pytest.approx(0.125)
    assert parse_tolerance("2 kN", "force", "F1.peak").value == pytest.approx(2000.0)


def test_renderings_agree(comparison):
    text = comparison.to_text()
    for label in ORDER:
        assert label in text
    df = comparison.to_frame()
    assert list(df.index) == ORDER
    assert not df[["test", "analysis", "delta", "delta_pct"]].isna().any().any()
    rows = list(csv.DictReader(io.StringIO(comparison.to_csv())))
    assert [r["response"] for r in rows] == ORDER
    for r, rec in zip(rows, comparison.records()):
        assert float(r["delta"]) == pytest.approx(rec["delta"], rel=1e-12)
    html = comparison.to_html()
    assert html.count("<tr>") == len(ORDER) + 1


def test_csv_file_written_whole(tmp_path, comparison):
    path = tmp_path / "table.csv"
    text = comparison.to_csv(path)
    assert path.read_text() == text
    assert not [p for p in tmp_path.iterdir() if p.name != "table.csv"]


def test_html_escapes_strings_from_files(test_drop, model_drop):
    hostile = "<script>alert('x')</script>"
    m = test_drop.run(hostile)
    s = model_drop.run("sim&<b>")
    html = compare(m, s, scores=False).to_html()
    assert "<script>" not in html and "<b>" not in html
    assert "&lt;script&gt;" in html and "sim&amp;&lt;b&gt;" in html


def test_time_history_scores_are_attached(comparison):
    assert set(comparison.scores) == {"accel_plate_z", "disp_plate_z", "P1", "F1"}
    assert next(iter(comparison.scores)) == "accel_plate_z"
    assert "whole" in comparison.scores["P1"] and "compression" in comparison.scores["P1"]
    frame = comparison.scores_frame()
    assert not frame.isna().any().any()
    assert comparison.phases.contact < comparison.phases.max_compression < comparison.phases.separation


def test_keys_and_missing(test_drop, model_drop):
    m = test_drop.run()
    s = model_drop.run().select(["accel_plate_z", "disp_plate_z", "P1"])
    c = compare(m, s, scores=False)
    assert "F1.peak" in c.missing and "F1.peak" not in [r.key for r in c.rows]
    c = compare(m, s, keys=["stroke", "P1.peak"], scores=False)
    assert [r.key for r in c.rows] == ["stroke", "P1.peak"]
    with pytest.raises(ParameterError, match="F1.peak"):
        compare(m, s, keys=["F1.peak"], scores=False)


# --- ASME V&V 20 -------------------------------------------------------------------------
def test_noise_estimate_and_propagation():
    """White noise of known sigma: the pre-impact estimate is within sampling
    error (100 samples: about 7 %), a peak carries sigma, a mean of n samples
    sigma / sqrt(n)."""
    d = AnalyticDrop(**TEST_PARAMS, noise_pressure=25.0, noise_force=4.0, noise_accel=3.0, seed=9)
    run = d.run()
    n = channel_noise(run["P1"], 0.0)
    assert n.sigma == pytest.approx(25.0, rel=0.2) and n.samples == 100
    c = compare(run, AnalyticDrop(**MODEL_PARAMS).run(), scores=False)
    r = {x.key: x for x in c.rows}
    assert r["P1.peak"].u_data == pytest.approx(25.0, rel=0.2)
    assert r["P1.initial"].u_data == pytest.approx(25.0 / math.sqrt(100), rel=0.35)
    assert r["peak_acceleration"].u_data == pytest.approx(3.0, rel=0.2)
    assert r["stroke"].u_data is not None and r["stroke"].u_data < 1e-9  # the displacement channel is clean
    assert r["impact_velocity"].u_data is None  # the light gate states no uncertainty


def test_significance_uses_k_u_val():
    """|E| > k u_val.  Same pulse on both sides, noise only on the test: the
    initial pressure differs by the mean of the noise, not significantly;
    the 400 Pa peak difference is significant against 25 Pa of noise."""
    run = AnalyticDrop(**TEST_PARAMS, noise_pressure=25.0, seed=9).run()
    c = compare(run, AnalyticDrop(**{**TEST_PARAMS, "p_peak": 11.4e3}).run(), scores=False)
    r = {x.key: x for x in c.rows}
    assert abs(r["P1.initial"].delta) < 2 * r["P1.initial"].u_val and r["P1.initial"].significant is False
    assert r["P1.peak"].significant is True
    assert is_significant(1.0, 0.5, k=2.0) is False and is_significant(1.01, 0.5) is True
    assert is_significant(1.0, None) is None


def test_input_and_numerical_uncertainty(test_drop, model_drop):
    """u_val = sqrt(u_num^2 + u_input^2 + u_D^2); u_input from sensitivities."""
    assert combine_input([(2.0, 0.1), (1.0, 0.2)]) == pytest.approx(math.sqrt(0.08))
    assert validation_uncertainty(3.0, 4.0, None) == pytest.approx(5.0)
    assert validation_uncertainty(None, None, None) is None
    c = compare(
        test_drop.run(),
        model_drop.run(),
        scores=False,
        input_uncertainty={"stroke": [(0.05, 0.2)]},
        numerical_uncertainty={"stroke": 0.003},
    )
    r = c.row("stroke")
    assert r.u_val == pytest.approx(math.sqrt(0.01**2 + 0.003**2 + r.u_data**2))
    assert r.significant is False  # 0.012 m difference inside 2 x 0.0104 m
    with pytest.raises(ParameterError):
        compare(test_drop.run(), model_drop.run(), scores=False, numerical_uncertainty={"stroke": -1})
    with pytest.raises(ParameterError):
        compare(test_drop.run(), model_drop.run(), scores=False, input_uncertainty={"stroke": "big"})
    with pytest.raises(ParameterError):
        compare(test_drop.run(), model_drop.run(), scores=False, k=0)


def test_json_ready(comparison):
    import json

    from correlate.cli import _jsonable

    d = comparison.to_dict()
    text = json.dumps(_jsonable(d))
    assert "NaN" not in text
    assert d["rows"][0]["response"] == "velocity impact"
