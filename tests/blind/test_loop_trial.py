"""The loop's rungs on trial (Study.run_loop): a ``partial`` verdict that leaves structure is added on
trial, confirmed by a later rung that leaves what the noise explains, else undone.

The diagnoses and recalibrations are scripted (each rung's verdict and the chi2/n after it), so the
ladder logic is checked without simulating; the verdicts themselves are tested in
tests/diagnose/test_verdicts.py and on the benchmark's campaigns.
"""

from __future__ import annotations

import types

from correlate.study import Study


class _Ladder:
    def __init__(self):
        self.steps = [0]

    @property
    def last(self):
        return types.SimpleNamespace(index=len(self.steps) - 1)


class _Scripted:
    """Just what Study.run_loop uses, with scripted diagnoses ``(kind, name, leaves, chi2 after adding)``."""

    run_loop = Study.run_loop
    _loop_end = Study._loop_end

    def __init__(self, script):
        self.script = list(script)
        self.ladder = _Ladder()
        self.undone_to = []
        self._chi2 = None

    def diagnose(self, progress=None):
        kind, name, leaves, chi2 = self.script.pop(0)
        self._chi2 = chi2
        d = types.SimpleNamespace(
            kind=kind,
            effects=[name] if name else [],
            verdict=f"{kind}: {name}",
            explanation="scripted",
            leaves_structure=leaves,
            accepted=name,
        )
        return types.SimpleNamespace(diagnosis=d)

    def add_effect(self, name, progress=None):
        self.ladder.steps.append(name)
        problem = types.SimpleNamespace(blocks=[])  # no measured value tied: nothing pulled
        cal = types.SimpleNamespace(cost_after=self._chi2 * 100.0, n=100, problem=problem, residual=None)
        return types.SimpleNamespace(
            step=types.SimpleNamespace(index=len(self.ladder.steps) - 1), validated=None, calibration=cal
        )

    def undo(self, index):
        self.undone_to.append(index)
        self.ladder.steps.append(f"undo {index}")
        return len(self.ladder.steps) - 1

    def ladder_summary(self):
        return {"ladder": {}}


def test_a_pair_found_one_after_the_other_is_confirmed():
    loop = _Scripted([("partial", "a", True, 30.0), ("missing_effect", "b", False, 1.5)]).run_loop()
    assert loop.added == ["a", "b"]
    assert loop.rungs[0]["trial"] and "confirmed" in loop.rungs[0]
    assert loop.rungs[-1]["verdict_kind"] == "none"  # the stop rule: chi2/n 1.5 <= 2


def test_a_trial_rung_no_later_rung_confirms_is_undone():
    study = _Scripted([("partial", "a", True, 10.0), ("not_in_library", None, False, None)])
    loop = study.run_loop()
    assert loop.added == [] and study.undone_to == [0]  # back to the baseline
    assert loop.rungs[-1]["verdict_kind"] == "partial" and loop.rungs[-1]["effects"] == ["a"]
    assert "undone" in loop.stopped


def test_a_trial_rung_that_leaves_noise_confirms_itself():
    loop = _Scripted([("partial", "a", True, 1.4)]).run_loop()
    assert loop.added == ["a"] and loop.rungs[-1]["verdict_kind"] == "none"


def test_a_plain_partial_is_not_added():
    loop = _Scripted([("partial", "a", False, None)]).run_loop()
    assert loop.added == [] and len(loop.rungs) == 1
