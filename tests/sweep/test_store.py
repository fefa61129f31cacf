"""The results folder: parts written from records, numbering, reading back."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from correlate.sweep.store import ResultStore


def _design(n=6):
    return pd.DataFrame(
        {
            "sample_id": np.arange(n),
            "seed": 100 + np.arange(n),
            "x": np.linspace(0.0, 1.0, n),
            "material": ["a", "b", "c"] * (n // 3),
        }
    )


def test_part_joins_design_inputs_and_leaves_a_failed_samples_outputs_empty(tmp_path):
    store = ResultStore(tmp_path / "r")
    design = _design()
    # the failed record comes first: the output columns it lacks must still appear, empty for it
    store.write_part(
        [
            {"sample_id": 4, "status": "failed", "error": "ValueError: boom", "elapsed_s": 0.5, "worker": "h:1"},
            {"sample_id": 1, "status": "ok", "error": "", "y": 2.5, "elapsed_s": 0.25, "worker": "h:2"},
        ],
        design,
    )
    frame = store.load()
    assert frame.columns[:4].tolist() == ["sample_id", "seed", "status", "error"]
    assert frame["sample_id"].tolist() == [1, 4]
    assert frame["seed"].tolist() == [101, 104]  # the design's seeds of those rows
    assert frame["x"].tolist() == [0.2, 0.8] and frame["material"].tolist() == ["b", "b"]
    assert frame["y"].iloc[0] == 2.5 and math.isnan(frame["y"].iloc[1])
    assert frame["status"].tolist() == ["ok", "failed"] and frame["error"].iloc[1] == "ValueError: boom"


def test_parts_are_numbered_on_and_restart_after_clear(tmp_path):
    store = ResultStore(tmp_path / "r")
    design = _design()
    rec = [{"sample_id": 0, "status": "ok", "error": "", "y": 1.0, "elapsed_s": 0.0, "worker": ""}]
    paths = [store.write_part([dict(rec[0], sample_id=i)], design) for i in range(3)]
    assert [p.name for p in paths] == ["part-000001.parquet", "part-000002.parquet", "part-000003.parquet"]
    # a second store object on the same folder (a resumed sweep) counts on from what is there
    assert ResultStore(tmp_path / "r").write_part(rec, design).name == "part-000004.parquet"
    # a part that appeared meanwhile is never overwritten
    assert store.write_part(rec, design).name == "part-000005.parquet"
    store.clear()
    assert store.write_part(rec, design).name == "part-000001.parquet"
    assert store.load()["sample_id"].tolist() == [0]
