"""Fixtures of the report tests."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the helpers next to this file, in any run order

from report_fixtures import HOSTILE, write_campaign

from correlate.data import Channel
from correlate.synthetic import AnalyticDrop


@pytest.fixture
def campaign_dir(tmp_path):
    return write_campaign(tmp_path / "campaign")


@pytest.fixture
def hostile_run():
    """An analytic run whose run id, a channel name and a metadata string are HTML."""
    run = AnalyticDrop().run(HOSTILE)
    base = run["P1"]
    ch = Channel(
        HOSTILE,
        "pressure",
        np.linspace(8e3, 9e3, base.n),
        dt=base.dt,
        t0=base.t0,
        meta={"source_file": HOSTILE + ".csv"},
    )
    return run.with_channel(ch).replace(meta={**run.meta, "source_files": [HOSTILE + ".csv"]})
