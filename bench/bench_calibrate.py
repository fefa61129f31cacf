"""Benchmark of calibration and diagnosis (issue 5 targets).

- calibrating 5 parameters over 4 runs: <= 30 s
- screening 8 candidate effects: <= 10 s
- full diagnosis with refits: <= 60 s

Section 1 runs on the real simulator (correlate.sim) with the campaign
test_data/hidden_heat_loss (plate-on-bag drop, 4 runs, 10 kHz, 150 ms, accel + P1;
free: the shared vent Cd and the 4 impact velocities = 5 parameters; the 9 library
effects the core model lacks as candidates).  Section 2 is the toy drop
simulator (correlate.calibrate.toy).  Reports wall time and the number of
simulations of each stage (numba compilation is done before the timings).

    .venv/bin/python bench/bench_calibrate.py [--json]
"""

from __future__ import annotations

import json
import sys
import time


def bench_toy() -> dict:
    from correlate.calibrate.toy import toy_campaign, toy_candidates, toy_problem, toy_simulate

    toy_simulate()  # compile (numba cache) outside the timings
    measured, settings = toy_campaign({"truth.heat_loss_k": 20.0}, seed=1)
    prob = toy_problem(measured, settings)
    return {"simulator": "toy (correlate.calibrate.toy)", **_time_stages(prob, toy_candidates())}


def bench_real(campaign: str = "hidden_heat_loss") -> dict:
    import tempfile
    from pathlib import Path

    from correlate.calibrate.simulator import effect_candidates
    from correlate.study import Study

    path = Path(__file__).resolve().parents[1] / "test_data" / campaign
    with tempfile.TemporaryDirectory() as tmp:
        study = Study.open(path, store=Path(tmp) / "bench_calibrate_store.h5")
        setup = study.setup(stride=1)
        prob = setup.fit
        prob.simulate()  # compile outside the timings
        return {
            "simulator": f"correlate.sim, campaign test_data/{campaign} (fit runs, stride 1)",
            **_time_stages(prob, effect_candidates(setup.model)),
        }


def _time_stages(prob, cands) -> dict:
    """Time calibrate, screen and the full diagnosis on one problem; the
    simulation counts are those each stage itself made."""
    from correlate.calibrate import calibrate
    from correlate.diagnose import diagnose, screen

    out = {}
    t = time.perf_counter()
    res = calibrate(prob)
    out["calibrate"] = {
        "seconds": time.perf_counter() - t,
        "simulations": res.n_simulations,
        "parameters": len(res.parameters),
        "runs": len(prob.run_ids),
        "target_s": 30,
        "converged": res.converged,
    }
    fitted = prob.with_values(res.values)
    t = time.perf_counter()
    scr = screen(fitted, res, cands)
    out["screen"] = {
        "seconds": time.perf_counter() - t,
        "simulations": scr.n_simulations,
        "candidates": len(cands),
        "target_s": 10,
        "top": scr.ranked()[0].name,
    }
    t = time.perf_counter()
    d = diagnose(fitted, res, cands)
    out["diagnose"] = {
        "seconds": time.perf_counter() - t,
        "simulations": d.n_simulations,
        "target_s": 60,
        "accepted": d.accepted,
    }
    return out


def _table(out: dict) -> str:
    lines = [
        f"simulator: {out['simulator']}",
        f"  {'stage':<10s} {'time [s]':>9s} {'target':>8s} {'status':>9s} {'sims':>6s}  detail",
    ]
    for k in ("calibrate", "screen", "diagnose"):
        r = out[k]
        ok = "OK" if r["seconds"] <= r["target_s"] else "TOO SLOW"
        detail = {
            "calibrate": f"{r.get('parameters')} parameters, {r.get('runs')} runs, converged {r.get('converged')}",
            "screen": f"{r.get('candidates')} candidates, top {r.get('top')}",
            "diagnose": f"accepted {r.get('accepted')}",
        }[k]
        lines.append(
            f"  {k:<10s} {r['seconds']:9.2f} {'<= ' + str(r['target_s']):>8s} {ok:>9s} {r['simulations']:6d}  {detail}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = {}
    out["real"] = bench_real()
    out["toy"] = bench_toy()
    if "--json" in argv:
        print(json.dumps(out, indent=1, default=str))
    else:
        print("\n\n".join(_table(v) for v in out.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
