"""score_matrix: one (run, channel, phase) x metric DataFrame for a campaign."""

from __future__ import annotations

import numpy as np
import pytest

from correlate.errors import CorrelateWarning, ParameterError
from correlate.metrics import PHASES, metric_keys, score_channels, score_matrix
from correlate.synthetic import AnalyticDrop

from .conftest import MODEL_PARAMS, TEST_PARAMS


def _pairs():
    out = []
    for i, v in enumerate((13.5, 10.0)):
        m = AnalyticDrop(**{**TEST_PARAMS, "v_impact": v}).run(f"drop0{i + 1}")
        s = AnalyticDrop(**{**MODEL_PARAMS, "v_impact": v}).run(f"sim0{i + 1}")
        out.append((m, s))
    return out


def test_shape_index_and_values():
    pairs = _pairs()
    with pytest.warns(CorrelateWarning, match="2 row"):
        df = score_matrix(pairs)
    assert df.index.names == ["run", "channel", "phase"]
    assert list(df.columns) == list(metric_keys())
    assert not df.isna().any().any()
    assert set(df.index.get_level_values("run")) == {"drop01", "drop02"}
    phases = [k[2] for k in df.index if k[:2] == ("drop01", "P1")]
    assert phases == ["whole"] + list(PHASES)
    # noise-free test accelerometer is exactly 0 after separation while the longer
    # model pulse is not: Sprague-Geers is infinite there, that row is left out
    skipped = [(d["run"], d["channel"], d["phase"]) for d in df.attrs["skipped"]]
    assert skipped == [("drop01", "accel_plate_z", "after_separation"), ("drop02", "accel_plate_z", "after_separation")]
    assert ("drop01", "accel_plate_z", "compression") in df.index
    # the "whole" rows are score_channels of the pair
    m, s = pairs[1]
    assert df.loc[("drop02", "F1", "whole"), "iso_rating"] == pytest.approx(
        score_channels(m["F1"], s["F1"])["iso_rating"]
    )
    assert set(df.attrs["phases"]) == {"drop01", "drop02"}


def test_channels_metrics_and_whole_only():
    df = score_matrix(_pairs(), metrics=["iso"], channels=["P1"], phases=False)
    assert list(df.columns) == list(metric_keys("iso"))
    assert set(df.index.get_level_values("phase")) == {"whole"}
    assert len(df) == 2


def test_skipped_rows_are_listed_never_nan():
    m, s = _pairs()[0]
    shifted = s.replace(channels=[c.replace(t0=c.t0 + 10.0) if c.name == "F1" else c for c in s])
    with pytest.warns(CorrelateWarning, match="not scored"):
        df = score_matrix([(m, shifted)], channels=["P1", "F1", "P7"])
    assert not df.isna().any().any()
    reasons = {(d["channel"], d["phase"]): d["reason"] for d in df.attrs["skipped"]}
    assert "do not overlap" in reasons[("F1", None)]
    assert "missing" in reasons[("P7", None)]
    assert set(df.index.get_level_values("channel")) == {"P1"}


def test_bad_pairs():
    pairs = _pairs()
    with pytest.raises(ParameterError, match="appears in two pairs"):
        score_matrix([pairs[0], pairs[0]])
    with pytest.raises(ParameterError, match="pair"):
        score_matrix([pairs[0][0]])
    with pytest.raises(ParameterError, match="not a Run"):
        score_matrix([(pairs[0][0], np.zeros(3))])
