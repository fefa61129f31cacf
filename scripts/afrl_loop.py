"""The workbench's loop on the AFRL report's values: compare, diagnose, add, recalibrate.

Usage: ``python scripts/afrl_loop.py`` (prints each step; docs/afrl_calibration.md records its output).

The test is the report's stated values marked as targets in ``test_data/afrl/paper_values.csv`` (each a
scalar target on one preset's simulated run, its 1-sigma the half width of its reading range).  The loop
is the one :class:`correlate.study.Study` runs on a campaign's channels, here on these scalars with the
same building blocks: :func:`correlate.calibrate.calibrate` (weighted least squares of the free
parameters), :func:`correlate.diagnose.diagnose` (score test of every library effect the model lacks,
refits, verdict), then the winner added and everything refitted.
"""

from __future__ import annotations

import csv
import pathlib

import numpy as np

from correlate.calibrate import FitProblem, calibrate
from correlate.calibrate.simulator import effect_candidates, effect_parameter, model_parameters, sim_predictor
from correlate.calibrate.targets import ScalarTarget
from correlate.data import Run
from correlate.diagnose import diagnose
from correlate.sim import Model

ROOT = pathlib.Path(__file__).resolve().parent.parent
VALUES = ROOT / "test_data" / "afrl" / "paper_values.csv"
#: parameters the loop fits from the start: the wall patch's spreading time (step 2) and the fabric's
#: compliance multiplier (the one value of the report's fabric the reduced model cannot take as given)
FREE = ["wall_patch.tau", "fabric_elasticity.k"]


def _quantity(run: Run, q: str) -> float:
    """One quantity of the table in the CSV's unit (ms, L, N, g, m/s)."""
    f = run.meta["features"]
    if q == "t_force_wall_peak_ms":
        fw = run["force_wall"]
        return 1e3 * float(fw.time[np.argmax(fw.values)])
    if q == "force_wall_peak_N":
        return float(np.max(run["force_wall"].values))
    if q.endswith("_ms"):
        return 1e3 * f[q[: -len("_ms")] + "_s"]
    return float(f[q])


def targets() -> list[ScalarTarget]:
    """The report's target values as scalar targets (1 sigma: half the reading range)."""
    lines = [ln for ln in VALUES.read_text().splitlines() if ln and not ln.startswith("#")]
    out = []
    for r in csv.DictReader(lines):
        if r["target"] != "yes":
            continue
        sigma = 0.5 * (float(r["high"]) - float(r["low"]))
        out.append(
            ScalarTarget(
                r["preset"],
                r["quantity"],
                float(r["value"]),
                sigma,
                extract=lambda run, q=r["quantity"]: _quantity(run, q),
                unit=r["unit"],
            )
        )
    return out


def problem(model: Model, free: list[str]) -> FitProblem:
    """FitProblem of the report's values on the three presets, ``free`` of the model's parameters fitted."""
    tg = targets()
    runs = sorted({t.run_id for t in tg})
    params = [p.replace(free=p.name in free) for p in model_parameters(model)]
    measured = {rid: Run(rid, [], meta={"source": "the AFRL report's stated values"}) for rid in runs}
    predict = sim_predictor({rid: rid for rid in runs}, model)
    return FitProblem(measured, tg, params, predict_run=predict, name="AFRL report values")


def show(prob: FitProblem, values: dict) -> str:
    """Each target: report value against the model at ``values``."""
    runs = prob.simulate(values)
    lines = []
    for t in prob.targets:
        v = t.extract(runs[t.run_id])
        lines.append(
            f"  {t.label:40s} report {t.value:8.4g}  model {v:8.4g} {t.unit:4s} ({100 * (v / t.value - 1):+.0f} %)"
        )
    return "\n".join(lines)


def main() -> None:
    model = Model.named("afrl-baseline")
    prob = problem(model, FREE)
    cal = calibrate(prob, scores=False)
    print("== calibrate afrl-baseline (free: " + ", ".join(FREE) + ")")
    print(cal)
    print(show(prob, cal.values))
    print("\n== diagnose: every library effect afrl-baseline lacks")
    diag = diagnose(prob, cal, effect_candidates(model))
    print(diag)
    # the engineer's step: the screen's two admissible leaders, each added and everything refitted
    # (the diagnosis accepts an effect only on the evidence of many samples; seven numbers are not)
    leaders = [sc.name for sc in diag.screen.scores if sc.admissible and sc.predicted_drop > 0.02][:2]
    for name in [diag.accepted] if diag.accepted else leaders:
        added = model.with_effect(name)
        new_free = FREE + [p.name for p in model_parameters(added) if p.name.startswith(name + ".") and _switch(p.name)]
        prob2 = problem(added, new_free)
        cal2 = calibrate(prob2, scores=False, max_nfev=60)
        print(f"\n== add {name}, recalibrate (free: " + ", ".join(new_free) + ")")
        print(cal2)
        print(show(prob2, cal2.values))


def _switch(name: str) -> bool:
    """Whether an effect parameter switches its effect (has an off value), i.e. is the candidate's own."""
    eff, _, p = name.partition(".")
    return effect_parameter(eff, p).off_value is not None


if __name__ == "__main__":
    main()
