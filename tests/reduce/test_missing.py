"""Missing samples (NaN, MME NOVALUE) through the reduction and the comparison."""

from __future__ import annotations

import numpy as np
import pytest

from correlate.data import Channel, Run
from correlate.errors import ComparisonError, ReductionError
from correlate.metrics.timebase import check_finite
from correlate.reduce import reduce_run
from correlate.reduce.missing import fill_missing, missing_run
from correlate.synthetic import AnalyticDrop


def test_interior_gap_is_linear_and_end_gaps_are_cut():
    x = np.array([np.nan, 1.0, 2.0, np.nan, np.nan, 8.0, 9.0, np.nan])
    ch = Channel("P1", "pressure", x, dt=0.5, t0=-1.0)
    out = fill_missing(ch)
    # between (t=0.0, 2.0) and (t=1.5, 8.0): 2 + 6 (t - 0) / 1.5 at t = 0.5, 1.0
    np.testing.assert_allclose(out.values, [1.0, 2.0, 4.0, 6.0, 8.0, 9.0])
    assert out.t0 == -0.5 and out.dt == 0.5 and out.n == 6
    assert out.meta["missing_filled"] == {"samples": 2, "spans": [[0.5, 1.0]], "cut": 2}
    assert out.meta["history"][-1]["step"] == "fill_missing"
    assert fill_missing(Channel("F1", "force", [1.0, 2.0], dt=1.0)).values.tolist() == [1.0, 2.0]


def test_nothing_left_or_an_infinite_sample_is_an_error():
    with pytest.raises(ReductionError, match="1 of 3 samples are there"):
        fill_missing(Channel("P1", "pressure", [np.nan, 1.0, np.nan], dt=1.0))
    with pytest.raises(ReductionError, match="infinite"):
        fill_missing(Channel("P1", "pressure", [np.nan, np.inf, 1.0, 2.0], dt=1.0))


def _drop_with_gap():
    run = AnalyticDrop().run("gap")
    acc = run["accel_plate_z"]
    i = int(np.argmax(acc.values))  # a dropout at the peak of the pulse
    values = acc.values.copy()
    values[i - 1 : i + 2] = np.nan
    return run, run.with_channel(acc.with_values(values)), slice(i - 1, i + 2)


def test_reduction_interpolates_like_np_interp_then_filters():
    _full, gappy, _gap = _drop_with_gap()
    acc = gappy["accel_plate_z"]
    ok = ~np.isnan(acc.values)
    by_hand = acc.with_values(np.interp(acc.time, acc.time[ok], acc.values[ok]))  # independent fill
    a = reduce_run(gappy)
    b = reduce_run(gappy.with_channel(by_hand))
    np.testing.assert_allclose(a["accel_plate_z"].values, b["accel_plate_z"].values, rtol=0, atol=1e-9)
    assert next(s["step"] for s in a.meta["pipeline"]) == "fill_missing"
    assert next(s["step"] for s in b.meta["pipeline"]) != "fill_missing"  # complete data: no extra step
    assert a["accel_plate_z"].meta["missing_filled"]["samples"] == 3
    assert np.isfinite(a["accel_plate_z"].values).all()


def test_reduction_can_refuse_missing_samples():
    _full, gappy, _gap = _drop_with_gap()
    with pytest.raises(ReductionError, match="3 missing sample\\(s\\)") as ei:
        reduce_run(gappy, {"missing": "error"})
    assert "interpolate" in ei.value.expected
    with pytest.raises(ReductionError):
        missing_run(gappy, "guess")


def test_comparison_refuses_missing_samples_in_the_scored_window():
    _full, gappy, gap = _drop_with_gap()
    acc = gappy["accel_plate_z"]
    t_gap = float(acc.time[gap.start])
    with pytest.raises(ComparisonError, match="NaN at t = ") as ei:
        check_finite(acc, "test", float(acc.time[0]), float(acc.time[-1]))
    assert "3 bad samples" in ei.value.problem and f"{t_gap:.6g}" in ei.value.problem
    check_finite(acc, "test", float(acc.time[0]), t_gap - 2 * acc.dt)  # a window before the gap is scored
    reduced = reduce_run(Run("g", [acc]))
    check_finite(reduced["accel_plate_z"], "test", float(reduced["accel_plate_z"].time[0]), 0.01)
