"""Cross-validation: calibrate on some runs, score the others.

Shared parameters fitted on the ``fit`` runs are carried to the held-out
runs; per-run parameters of held-out runs cannot be learnt and stay at their
starting values (reported).  The held-out runs are scored before (starting
values) and after (fitted shared values): weighted SSE and per-target scores.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

from ..errors import InputError
from .calibration import CalibrationResult, calibrate
from .problem import FitProblem
from .scores import block_scores, summarise_scores


@dataclasses.dataclass
class CrossValidation:
    """Held-out prediction error before and after a calibration on the other runs."""

    fit_runs: list[str]
    test_runs: list[str]
    calibration: CalibrationResult
    sse_before: dict[str, float]  # held-out run -> weighted SSE at the starting values
    sse_after: dict[str, float]  # at the fitted shared values
    scores_before: list[dict]
    scores_after: list[dict]
    notes: list[str]

    @property
    def improvement(self) -> dict[str, float]:
        return {
            r: 1.0 - self.sse_after[r] / self.sse_before[r] if self.sse_before[r] > 0 else 0.0 for r in self.test_runs
        }

    @property
    def improved(self) -> bool:
        """Every held-out run predicted better after the fit."""
        return all(self.sse_after[r] < self.sse_before[r] for r in self.test_runs)

    def to_dict(self) -> dict:
        return {
            "fit_runs": self.fit_runs,
            "test_runs": self.test_runs,
            "sse_before": self.sse_before,
            "sse_after": self.sse_after,
            "improvement": self.improvement,
            "notes": self.notes,
            "summary_before": summarise_scores(self.scores_before),
            "summary_after": summarise_scores(self.scores_after),
            "scores_before": self.scores_before,
            "scores_after": self.scores_after,
            "calibration": self.calibration.to_dict(),
        }

    def __str__(self) -> str:
        lines = [f"Cross-validation: fitted on {', '.join(self.fit_runs)}; held out {', '.join(self.test_runs)}"]
        for r in self.test_runs:
            lines.append(
                f"  {r:<16s} weighted SSE {self.sse_before[r]:.4g} -> {self.sse_after[r]:.4g} "
                f"({100 * self.improvement[r]:+.1f} %)"
            )
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


def cross_validate(
    problem: FitProblem,
    fit_runs: Sequence[str],
    test_runs: Sequence[str] | None = None,
    *,
    progress: Callable[[int, int, str], None] | None = None,
    **calibrate_options,
) -> CrossValidation:
    """Calibrate on ``fit_runs`` and predict ``test_runs`` (default: all the others).

    Raises
    ------
    InputError
        When a run is in both sets, unknown, or no run is held out.
    """
    fit_runs = list(fit_runs)
    test_runs = [r for r in problem.run_ids if r not in fit_runs] if test_runs is None else list(test_runs)
    unknown = [r for r in fit_runs + test_runs if r not in problem.run_ids]
    if unknown:
        raise InputError(
            "unknown run(s) " + ", ".join(unknown),
            field="cross-validation",
            expected="runs among " + ", ".join(problem.run_ids),
        )
    if set(fit_runs) & set(test_runs):
        raise InputError(
            "a run is both fitted and held out: " + ", ".join(sorted(set(fit_runs) & set(test_runs))),
            field="cross-validation",
            expected="disjoint fit and test runs",
        )
    if not test_runs or not fit_runs:
        raise InputError("cross-validation needs at least one fitted and one held-out run", field="cross-validation")
    fit_problem = problem.subset(fit_runs)
    cal = calibrate(fit_problem, progress=progress, **calibrate_options)
    test_problem = problem.subset(test_runs)
    notes = []
    shared = {k: v for k, v in cal.values.items() if "[" not in k}
    per_run = [p.name for p in problem.parameters if p.per_run and p.free]
    if per_run:
        notes.append("per-run parameters of the held-out runs stay at their starting values: " + ", ".join(per_run))
    before_runs = test_problem.simulate(test_problem.values())
    after_values = dict(test_problem.values())
    after_values.update({k: v for k, v in shared.items() if k in after_values})
    after_runs = test_problem.simulate(after_values)
    sb, sa = block_scores(test_problem, before_runs), block_scores(test_problem, after_runs)

    def per_run_sse(rows):
        out = {r: 0.0 for r in test_runs}
        for row in rows:
            out[row["run"]] += row["sse"]
        return out

    return CrossValidation(fit_runs, test_runs, cal, per_run_sse(sb), per_run_sse(sa), sb, sa, notes)
