"""``correlate score``: two files, every metric, errors as one line with exit code 2."""

from __future__ import annotations

import json

import pytest

from correlate.cli import main
from correlate.io.csv import write_csv
from correlate.metrics import metric_keys, score_channels
from correlate.synthetic import AnalyticDrop

from .conftest import MODEL_PARAMS, TEST_PARAMS


@pytest.fixture
def files(tmp_path):
    a = AnalyticDrop(**TEST_PARAMS).run("drop01")
    b = AnalyticDrop(**MODEL_PARAMS).run("sim01")
    pa, pb = tmp_path / "test.csv", tmp_path / "model.csv"
    write_csv(pa, a)
    write_csv(pb, b)
    return pa, pb, a, b


def test_json_every_common_channel(files, capsys):
    pa, pb, a, b = files
    assert main(["score", str(pa), str(pb), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    names = [c["test_channel"] for c in out["channels"]]
    assert set(names) == set(a.names)
    p1 = next(c for c in out["channels"] if c["test_channel"] == "P1")
    assert list(p1["scores"]) == list(metric_keys())
    assert p1["scores"]["iso_rating"] == pytest.approx(score_channels(a["P1"], b["P1"])["iso_rating"], abs=1e-6)


def test_text_one_channel_with_window(files, capsys):
    pa, pb, _, _ = files
    assert main(["score", str(pa), str(pb), "--channel", "F1", "--window", "0", "0.04"]) == 0
    out = capsys.readouterr().out
    assert "F1: 401 samples" in out and "iso_rating" in out and "peak_time_shift [ms]" in out


def test_model_channel_other_name(tmp_path, capsys):
    a = AnalyticDrop(**TEST_PARAMS).run()
    b = AnalyticDrop(**MODEL_PARAMS).run()
    b = b.replace(channels=[c.replace(name="F1_sim") if c.name == "F1" else c for c in b])
    pa, pb = tmp_path / "a.csv", tmp_path / "b.csv"
    write_csv(pa, a.select(["F1"]))
    write_csv(pb, b.select(["F1_sim"]))
    assert main(["score", str(pa), str(pb), "--channel", "F1", "--model-channel", "F1_sim", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["channels"][0]["model_channel"] == "F1_sim"
    # one channel each: scored against each other without --channel
    assert main(["score", str(pa), str(pb), "--json", "--metrics", "iso"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out["channels"][0]["scores"]) == list(metric_keys("iso"))


@pytest.mark.parametrize(
    "extra,message",
    [
        (["--channel", "P9"], "no channel 'P9'"),
        (["--window", "0.5", "0.6"], "reaches outside"),
        (["--metrics", "nope"], "unknown metric group"),
        (["--model-channel", "P1"], "needs --channel"),
    ],
)
def test_errors_are_one_line(files, capsys, extra, message):
    pa, pb, _, _ = files
    assert main(["score", str(pa), str(pb)] + extra) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("error:") and "Traceback" not in err


def test_missing_file(files, capsys, tmp_path):
    pa, _, _, _ = files
    assert main(["score", str(pa), str(tmp_path / "none.csv")]) == 2
    assert "none.csv" in capsys.readouterr().err
