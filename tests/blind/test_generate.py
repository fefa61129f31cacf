"""The generator's proof set-up (``--truth NAME --strength X``) leaves the benchmark's draw alone."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench.blind.generate import forced_truth, main
from bench.blind.truth.campaigns import TYPICAL, draw


def test_a_forced_truth_changes_the_hidden_effect_and_nothing_else():
    drawn = draw(11, 1, "outside")
    forced = draw(11, 1, "outside", hidden=forced_truth("speed_heat", 15.0))
    assert forced.hidden == {"speed_heat": {"C": 15.0 * TYPICAL["speed_heat"]["C"]}}
    assert drawn.hidden.keys() == {"speed_heat"} and drawn.hidden["speed_heat"]["C"] < forced.hidden["speed_heat"]["C"]
    # the bag, the instruments, the set-up and the runs are the same draw
    assert forced.nominal == drawn.nominal and forced.setup == drawn.setup
    assert forced.instruments == drawn.instruments
    assert [(r.run_id, r.role, r.gate_speed, r.gauge_pressure) for r in forced.runs] == [
        (r.run_id, r.role, r.gate_speed, r.gauge_pressure) for r in drawn.runs
    ]
    assert [r.drop.effects for r in forced.runs] == [forced.hidden] * len(forced.runs)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--truth", "speed_hat"], "unknown truth effect"),
        (["--truth", "speed_heat", "--strength", "0"], "positive multiple"),
        (["--truth", "speed_heat", "--cls", "null"], "expected 'outside'"),
        (["--truth", "wall_heating", "--cls", "outside"], "expected 'single'"),
    ],
)
def test_bad_proof_options_say_what_is_expected(tmp_path, argv, message):
    with pytest.raises(SystemExit, match=message):
        main([str(tmp_path), "-n", "1", *argv])
