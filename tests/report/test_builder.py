"""The HTML report: self-contained, escaped, complete, numbers from the API, written atomically."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from report_fixtures import HOSTILE, write_campaign
from report_html import array, figure_jsons, figures, scan, script_tags

from correlate.campaign import Campaign
from correlate.cli import main
from correlate.errors import InputError
from correlate.reduce import drop_features, reduce_run
from correlate.report import build_report
from correlate.report import sections as report_sections

URL = re.compile(r"(?:https?:)?//[A-Za-z0-9.-]+\.[A-Za-z]{2,}", re.I)


@pytest.fixture
def report_of_runs(tmp_path, hostile_run):
    out = tmp_path / "hostile.html"
    build_report(runs=[hostile_run], output=out)
    return out.read_text(encoding="utf-8")


# --- self-contained -------------------------------------------------------------------
def test_plotly_embedded_once_compressed_and_nothing_fetched(report_of_runs):
    import base64
    import gzip

    import plotly.offline

    from correlate.report.builder import plotly_js_version

    doc = scan(report_of_runs)
    bundles = [body for (tag, a), body in script_tags(doc) if a.get("id") == "plotly-bundle"]
    assert len(bundles) == 1
    js = gzip.decompress(base64.b64decode(bundles[0])).decode("utf-8")
    # the embedded bundle is plotly.js of the version the plotly package ships (a partial bundle:
    # it defines the Plotly object and the trace types the report draws)
    assert plotly_js_version(js) == plotly_js_version(plotly.offline.get_plotlyjs())
    assert "window.Plotly" in js
    for trace in ("scatter", "heatmap"):
        assert f'moduleType:"trace",name:"{trace}"' in js.replace(" ", "")
    # nothing is loaded from elsewhere: no external script, stylesheet, image, frame or font
    for tag, attrs in doc.tags:
        assert tag not in ("link", "img", "iframe", "object", "embed", "base"), tag
        for key in ("src", "href", "data", "action", "poster"):
            if key in attrs:
                assert attrs[key].startswith("#"), (tag, key, attrs[key])
    # outside the compressed bundle there is no URL at all, not even an inert one
    rest = report_of_runs.replace(bundles[0], "")
    assert not URL.search(rest), URL.search(rest)
    assert "@import" not in rest and "url(" not in rest


def test_figures_are_divs_with_their_json(report_of_runs):
    doc = scan(report_of_runs)
    divs = [a["id"] for t, a in doc.tags if t == "div" and "figure-plot" in a.get("class", "")]
    jsons = [a["id"] for (t, a), _ in script_tags(doc) if a.get("id", "").endswith("-json")]
    assert len(divs) >= 1 and jsons == [d + "-json" for d in divs]
    for data, layout in figures(doc):  # every figure parses and has traces; the template is shared
        assert data and "template" not in layout


def test_traces_are_drawn_within_the_stated_bound():
    """The decimated trace, joined by straight lines as plotly draws it, lies within DRAW_TOLERANCE
    of the range from every sample (checked by interpolating the drawn points independently), for
    a smooth record (few points kept), a noisy one and a one-sample spike."""
    from correlate import plots

    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 0.2, 20001)
    smooth = np.sin(2 * np.pi * 12 * t) * np.exp(-8 * t)
    spiky = smooth.copy()
    spiky[12000] = 3.0  # must survive, and so must its neighbours' level
    noisy = smooth + 0.01 * rng.standard_normal(t.size)
    kept = {}
    for name, y in (("smooth", smooth), ("spiky", spiky), ("noisy", noisy)):
        td, yd, err = plots.decimate_within(t, y)
        bound = plots.DRAW_TOLERANCE * np.ptp(y)
        assert np.max(np.abs(np.interp(t, td, yd) - y)) <= bound * (1 + 1e-12), name
        assert err <= plots.DRAW_TOLERANCE
        kept[name] = td.size
    assert kept["smooth"] < t.size / 20 and kept["spiky"] < t.size / 20
    assert kept["noisy"] < t.size


# --- escaping -------------------------------------------------------------------------
def test_hostile_strings_are_text(report_of_runs):
    doc = scan(report_of_runs)
    # the hostile name is shown (as text) in the channel table and as the run id
    assert HOSTILE in "".join(doc.text)
    assert report_of_runs.count("&lt;script&gt;alert(1)&lt;/script&gt;") >= 2
    # and no such raw tag exists anywhere, in the markup or inside a figure's JSON
    assert "<script>alert" not in report_of_runs
    assert sum(1 for t, _ in doc.tags if t == "script") == len(doc.scripts)
    # a script holding the name is a figure's JSON, where it is a string without < or >
    jsons = set(figure_jsons(doc))
    holding = [s for s in doc.scripts if "alert(1)" in s]
    assert holding and all(s in jsons and "<" not in s and ">" not in s for s in holding)
    for s in doc.scripts:  # no script body can close its element early
        assert "</script" not in s.lower()


def test_hostile_manifest_strings_are_text(tmp_path):
    folder = write_campaign(tmp_path / "c", description='<img src=x onerror="alert(2)"> & <b>bold</b>')
    out = tmp_path / "r.html"
    build_report(folder, out)
    text = out.read_text()
    assert "<img src=x" not in text and "<b>bold</b>" not in text
    assert "&lt;img src=x onerror=&#34;alert(2)&#34;&gt; &amp; &lt;b&gt;bold&lt;/b&gt;" in text


# --- sections -------------------------------------------------------------------------
def test_every_section_is_present(report_of_runs):
    doc = scan(report_of_runs)
    keys = [fn.key for fn in report_sections.SECTIONS]
    assert list(doc.sections) == keys
    for key, sec in doc.sections.items():
        body = "".join(sec["text"])
        if sec["available"] == "no":
            # a missing API is said plainly, never silently empty
            assert "Not available yet" in body, key
        else:
            assert body.strip(), key
    assert doc.sections["provenance"]["available"] == "yes"
    assert doc.sections["channels"]["available"] == "yes"


def test_provenance_names_files_hashes_settings_versions(tmp_path, campaign_dir):
    import hashlib

    import numpy
    import plotly

    out = tmp_path / "r.html"
    build_report(campaign_dir, out)
    doc = scan(out.read_text())
    prov = "".join(doc.sections["provenance"]["text"])
    for name in ("campaign.toml", "drop01.csv", "drop02.csv"):
        digest = hashlib.sha256((campaign_dir / name).read_bytes()).hexdigest()
        assert name in prov and digest in prov
    assert f"numpy{numpy.__version__}" in prov.replace(" ", "")
    assert f"plotly{plotly.__version__}" in prov.replace(" ", "")
    assert "Reduction settings" in prov


# --- numbers equal the API's ------------------------------------------------------------
def _table(doc, section, title):
    for t in doc.tables:
        if t["section"] == section and t["title"] == title:
            return t
    raise AssertionError(
        f"no table {title!r} in section {section!r}: "
        + ", ".join(str(t["title"]) for t in doc.tables if t["section"] == section)
    )


def test_channel_numbers_equal_the_api(tmp_path, hostile_run):
    out = tmp_path / "r.html"
    res = build_report(runs=[hostile_run], output=out)
    doc = scan(out.read_text())
    shown = res.sections[[s.key for s in res.sections].index("channels")]
    table = _table(doc, "channels", f"Run {hostile_run.id}")
    col = {h: i for i, h in enumerate(table["headers"])}
    # the channels table shows the reduced runs (default settings: no campaign)
    runs = [reduce_run(hostile_run, {})]
    expected = {c["name"]: c for c in runs[0].summary()}
    assert [r[0]["text"] for r in table["rows"]] == list(expected)
    for row in table["rows"]:
        want = expected[row[0]["text"]]
        for key, header in (
            ("min", "min (SI)"),
            ("max", "max (SI)"),
            ("samples", "samples"),
            ("duration_s", "duration [s]"),
        ):
            assert float(row[col[header]]["value"]) == pytest.approx(want[key], rel=0, abs=0)
    assert shown.available


def test_feature_numbers_equal_the_api(tmp_path, campaign_dir):
    from correlate.reduce import reduce_run
    from correlate.units import to_display

    out = tmp_path / "r.html"
    build_report(campaign_dir, out)
    doc = scan(out.read_text())
    table = _table(doc, "reduction", "Drop-test features")
    camp = Campaign.load(campaign_dir)
    runs = [reduce_run(camp.read_run(rid), camp.reduction_settings) for rid in camp.run_ids]
    col = {h: i for i, h in enumerate(table["headers"])}
    rows = {r[0]["text"]: r for r in table["rows"]}
    n = 0
    for run in runs:
        for f in drop_features(run).values():
            v, unit = to_display(f.value, f.quantity)
            cell = rows[f.key][col[run.id]]
            assert rows[f.key][1]["text"] == unit
            if v is None or not math.isfinite(v):
                assert cell["value"] is None
            else:
                assert float(cell["value"]) == v
                n += 1
    assert n >= 10
    # and the impact speed of run 1 is the one the analytic pulse was made with (13.5 m/s)
    assert float(rows["impact_velocity"][col["drop01"]]["value"]) == pytest.approx(13.5, rel=2e-3)


# --- atomic write -------------------------------------------------------------------------
def test_failure_mid_build_leaves_existing_report(tmp_path, hostile_run, monkeypatch):
    out = tmp_path / "r.html"
    out.write_text("previous report")

    def broken(ctx):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(report_sections, "SECTIONS", report_sections.SECTIONS[:3] + [broken])
    with pytest.raises(RuntimeError):
        build_report(runs=[hostile_run], output=out)
    assert out.read_text() == "previous report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]


def test_failure_while_writing_leaves_existing_report(tmp_path, hostile_run, monkeypatch):
    import correlate.report.builder as builder

    out = tmp_path / "r.html"
    out.write_text("previous report")
    real = builder.render_html

    def half(*a, **k):  # the render succeeds, then encoding the text fails half-way through the write
        text = real(*a, **k)
        return text[: len(text) // 2] + "\udcff"  # a lone surrogate: utf-8 encoding raises

    monkeypatch.setattr(builder, "render_html", half)
    with pytest.raises(UnicodeEncodeError):
        build_report(runs=[hostile_run], output=out)
    assert out.read_text() == "previous report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]


# --- bad input and the CLI -------------------------------------------------------------------
def test_bad_output_paths(tmp_path, hostile_run):
    with pytest.raises(InputError, match="expected a path ending in .html"):
        build_report(runs=[hostile_run], output=tmp_path / "r.pdf")
    with pytest.raises(InputError, match="does not exist"):
        build_report(runs=[hostile_run], output=tmp_path / "missing" / "r.html")
    with pytest.raises(InputError, match="nothing to report"):
        build_report(output=tmp_path / "r.html")
    assert list(tmp_path.iterdir()) == []


def test_cli_writes_report(tmp_path, campaign_dir, capsys):
    out = tmp_path / "cli.html"
    assert main(["report", str(campaign_dir), "-o", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["report"] == str(out) and out.stat().st_size == result["bytes"]
    assert [s["key"] for s in result["sections"]] == [fn.key for fn in report_sections.SECTIONS]


def test_cli_user_error_is_one_line(tmp_path, capsys):
    (tmp_path / "campaign.toml").write_text("[campaign]\nname = 'x'\n[[run]]\nid = 'a'\nfiles = ['nope.csv']\n")
    out = tmp_path / "r.html"
    assert main(["report", str(tmp_path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.csv" in err[0] and "run.0.files.0" in err[0]
    assert not out.exists()


# --- comparison, scores, failure map: numbers equal the metrics API's ----------------------------
@pytest.fixture
def test_and_model():
    """An analytic test and a 'model' that rebounds less (restitution 0.45 instead of 0.5) and peaks
    higher in pressure: given as the model runs, so these sections do not need the simulator."""
    from correlate.synthetic import AnalyticDrop

    test = AnalyticDrop(noise_accel=0.3, seed=1).run("drop01")
    model = AnalyticDrop(restitution=0.45, p_peak=11.5e3).run("drop01")
    model.meta["kind"] = "simulated"
    return test, model


def test_comparison_numbers_equal_the_api(tmp_path, test_and_model):
    from correlate.metrics import compare
    from correlate.reduce import reduce_run

    test, model = test_and_model
    out = tmp_path / "r.html"
    build_report(runs=[test], simulated={"drop01": model}, output=out)
    doc = scan(out.read_text())
    table = _table(doc, "comparison", "Run drop01: test against model")
    cmp_ = compare(reduce_run(test, {}), reduce_run(model, {}))
    frame = cmp_.to_frame()
    col = {h: i for i, h in enumerate(table["headers"])}
    assert [r[0]["text"] for r in table["rows"]] == list(frame.index)
    for row, (_, want) in zip(table["rows"], frame.iterrows()):
        for c in ("test", "analysis", "delta"):
            assert float(row[col[c]]["value"]) == float(want[c])
        assert row[col["flag"]]["text"] == want["flag"]
    # the restitution row: 0.45 against 0.5 is the -10 % the model was built with
    rest = next(r for r in table["rows"] if r[0]["text"] == "restitution")
    assert float(rest[col["delta %"]]["value"]) == pytest.approx(-10.0, abs=0.2)
    # the verdict counts the API's flags
    summary = "".join(doc.sections["summary"]["text"])
    n_in = sum(1 for r in cmp_.rows if r.within)
    n_out = len(cmp_.rows) - n_in
    want = (
        f"peaks within tolerance ({n_in} of {len(cmp_.rows)})"
        if not n_out
        else f"{n_out} of {len(cmp_.rows)} peak responses are outside tolerance"
    )
    assert want in summary


def test_scores_and_failure_map_equal_the_api(tmp_path, test_and_model):
    from correlate.metrics import grade, score_matrix
    from correlate.reduce import reduce_run

    test, model = test_and_model
    out = tmp_path / "r.html"
    build_report(runs=[test], simulated={"drop01": model}, output=out)
    text = out.read_text()
    doc = scan(text)
    m = score_matrix([(reduce_run(test, {}), reduce_run(model, {}))])
    table = _table(doc, "scores", "Scores per run and channel")
    col = {h: i for i, h in enumerate(table["headers"])}
    whole = m.xs("whole", level="phase")
    assert len(table["rows"]) == len(whole)
    for row in table["rows"]:
        want = whole.loc[(row[col["run"]]["text"], row[col["channel"]]["text"])]
        assert float(row[col["iso_rating"]]["value"]) == float(want["iso_rating"])
        assert row[col["ISO grade"]]["text"] == grade(float(want["iso_rating"]))
    # the failure map heatmap holds the matrix's ISO ratings, run / channel x phase
    heat = next(d[0] for d, _ in figures(doc) if d and d[0]["type"] == "heatmap")
    z = array(heat["z"])
    for i, label in enumerate(heat["y"]):
        run_id, channel = label.split(" / ")
        for j, phase in enumerate(heat["x"]):
            key = (run_id, channel, phase)
            if key in m.index:
                assert z[i, j] == float(m.loc[key, "iso_rating"])
            else:
                assert np.isnan(z[i, j])


def test_ladder_and_parameters_equal_the_stored_ladder(tmp_path, campaign_dir):
    from correlate.calibrate.ladder import Ladder, LadderStep, ladder_path

    camp = Campaign.load(campaign_dir)
    lad = Ladder(ladder_path(camp.store_path), camp.name)
    for label, sse, h in (("baseline", 41.5, None), ("+ heat_loss", 7.25, 12.5)):
        params = {"bag.k": {"value": 1.25, "stderr": 0.05, "unit": "-", "free": True}}
        if h is not None:
            params["heat_loss.h"] = {"value": h, "stderr": 1.5, "unit": "W/m^2/K", "free": True}
        lad.append(
            LadderStep(
                index=-1,
                label=label,
                effect_added=None,
                effects=[],
                parameters=params,
                calibration={"approximate": False},
                scores=[],
                summary={"sse": sse},
            )
        )
    out = tmp_path / "r.html"
    build_report(campaign_dir, out)
    doc = scan(out.read_text())
    assert doc.sections["ladder"]["available"] == "yes"
    table = _table(doc, "ladder", "Steps")
    col = {h: i for i, h in enumerate(table["headers"])}
    assert [r[col["model"]]["text"] for r in table["rows"]] == ["baseline", "+ heat_loss"]
    assert [float(r[col["weighted SSE"]]["value"]) for r in table["rows"]] == [41.5, 7.25]
    params = _table(doc, "parameters", "Fitted parameters of the current step")
    got = {r[0]["text"]: (float(r[1]["value"]), float(r[2]["value"]), r[3]["text"]) for r in params["rows"]}
    assert got == {"bag.k": (1.25, 0.05, "-"), "heat_loss.h": (12.5, 1.5, "W/m^2/K")}
