"""A fixed small subset of the blind benchmark through the whole loop (Study.run_loop).

Small campaigns of the independent generator (one chamber, three 0.1 s drops): nothing
hidden must come out clean; a laminar-plus-inertial (Forchheimer) fabric leak, which the
library knows only in its Bernoulli form, must be named ``porosity_leak`` and the loop
must stop there.  The full benchmark is ``bench/blind/run_benchmark.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench.blind.run_benchmark import outcome
from bench.blind.truth.campaigns import draw, write
from correlate.study import Study

SEED = 1  # campaign 1 of seed 1 is a bag without a vent: a leak has no look-alike in a vent discharge


@pytest.mark.parametrize(
    ("index", "cls", "hidden", "added", "final"),
    [
        (0, "null", {}, [], {"none"}),
        (1, "single", {"forchheimer_leak": {"f": 3e-4}}, ["porosity_leak"], {"none", "partial", "not_in_library"}),
    ],
)
def test_loop_verdict_on_a_blind_campaign(tmp_path, index, cls, hidden, added, final):
    plan = draw(SEED, index, cls, small=True, hidden=hidden)
    assert (plan.runs[0].drop.vent is None) == bool(hidden)  # the null bag is vented, the leaking one not
    truth = write(plan, tmp_path / plan.name, SEED * 1000 + index)
    assert (truth["effect_size"] > 3.0) == bool(hidden)  # the leak is well above the detection limit
    loop = Study.open(tmp_path / plan.name).run_loop(max_rungs=2).to_dict()
    assert loop["added"] == added
    assert loop["rungs"][-1]["verdict_kind"] in final
    assert outcome(truth, loop)["right"]
