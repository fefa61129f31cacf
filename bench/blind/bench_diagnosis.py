"""Issue 11's speed target: one full diagnosis of a 3-run, 4-chamber blind campaign.

    .venv/bin/python bench/blind/bench_diagnosis.py [--index 28] [--seed 11] [--repeat 1] [--profile N]
    [--blas-threads library|N] [--json]

The target (issue 11): "full diagnosis of a 3-run, 4-chamber campaign with 9 candidates in 5 s or
less on these machines, including refits of all admissible candidates".  The campaign is drawn by
the independent truth generator (:mod:`bench.blind.truth`) from ``(seed, index)``; the default,
seed 11 index 28 (``blind028``), has 4 chambers (the impacted one of 3 lobes), 3 runs (2 fit, 1
held out), a hidden skin arrest (library name ``fabric_mass``) and the user set-up the generator
drew for it (speed tied to the light gate, gauge pressures measured, the orifice Cd free).

Stages, each timed apart (wall and process CPU):

- ``generate``: the generator writes the campaign (not the workbench's work);
- ``baseline``: ``Study.calibrate(label="baseline")``, the loop's first step;
- ``diagnosis``: ``Study.diagnose()``, what each rung of ``Study.run_loop`` runs: the
  recalibration of the current model on the fit runs, the screen of every candidate, the finite-step
  probes, the refit of every admissible candidate and the held-out check.  **The target is this
  stage.**

For the diagnosis it reports the simulations (integrations of one run, counted at
``correlate.sim.prepared.run_problem``) and the CPU time inside them, the candidates, the refits,
the verdict and the load average.  Under load (2 cores shared by several sessions) the process CPU
time is the better figure: the wall time includes other processes' turns.  ``--profile N`` prints
the diagnosis's N most expensive functions (cProfile, by cumulative time); ``--repeat K`` repeats the
diagnosis (it does not change the ladder, so each repetition does the same work);
``--blas-threads library`` runs the fits with the BLAS's own thread count (as before
:mod:`correlate.calibrate.blas`), for side-by-side figures.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root: bench.blind.truth

TARGET_S = 5.0  # issue 11: one full diagnosis, 3 runs, 4 chambers, 9 candidates


class SimulationMeter:
    """Counts the integrations of one run and the process CPU they take (wraps ``run_problem``)."""

    def __init__(self):
        import correlate.sim.prepared as prepared

        self._module = prepared
        self._inner = prepared.run_problem
        self.count = 0
        self.cpu = 0.0
        self.wall = 0.0

        def counted(*args, **kwargs):
            # thread CPU: the batches may run in threads (BATCH_THREADS); one thread by default
            c0, t0 = time.thread_time(), time.perf_counter()
            try:
                return self._inner(*args, **kwargs)
            finally:
                self.count += 1
                self.cpu += time.thread_time() - c0
                self.wall += time.perf_counter() - t0

        prepared.run_problem = counted

    def reset(self) -> None:
        self.count, self.cpu, self.wall = 0, 0.0, 0.0

    def close(self) -> None:
        self._module.run_problem = self._inner


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def bench(seed: int, index: int, repeat: int = 1, profile: int = 0) -> dict:
    from bench.blind.generate import generate_one
    from correlate.study import Study

    meter = SimulationMeter()
    import correlate.calibrate.blas as blas

    out: dict = {"seed": seed, "index": index, "target_s": TARGET_S, "load_average_start": os.getloadavg()}
    out["blas_threads"] = blas.BLAS_THREADS if blas.BLAS_THREADS else "library"
    with tempfile.TemporaryDirectory(prefix="bench-diagnosis-") as tmp:
        tmp = Path(tmp)
        truth, wall, cpu = _timed(lambda: generate_one(tmp, seed, index))
        out["campaign"] = {
            k: truth[k] for k in ("campaign", "class", "hidden", "library_names", "chambers", "lobes", "effect_size")
        }
        out["campaign"]["runs"] = {run: v["role"] for run, v in truth["runs"].items()}
        out["campaign"]["setup"] = truth["setup"]
        out["generate"] = {"wall_s": wall, "cpu_s": cpu}
        study = Study.open(tmp / "campaigns" / truth["campaign"], store=tmp / "store.h5")
        # the kernel's compilation (numba cache) before any timing: one simulation of every run
        study.setup().fit.simulate()
        meter.reset()
        step, wall, cpu = _timed(lambda: study.calibrate(label="baseline"))
        out["baseline"] = {
            "wall_s": wall,
            "cpu_s": cpu,
            "simulations": meter.count,
            "sim_cpu_s": meter.cpu,
            "chi2_n": step.calibration.cost_after / max(step.calibration.n, 1),
            "free": len(study.setup().free),
        }
        out["diagnosis"] = []
        for k in range(repeat):
            meter.reset()
            prof = cProfile.Profile() if profile and k == 0 else None
            if prof:
                prof.enable()
            res, wall, cpu = _timed(study.diagnose)
            if prof:
                prof.disable()
                s = io.StringIO()
                pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(profile)
                out["profile"] = s.getvalue()
            d = res.diagnosis
            out["diagnosis"].append(
                {
                    "wall_s": wall,
                    "cpu_s": cpu,
                    "simulations": meter.count,
                    "sim_cpu_s": meter.cpu,
                    "sim_wall_s": meter.wall,
                    "recalibration_simulations": res.calibration.n_simulations,
                    "diagnosis_simulations": d.n_simulations,
                    "candidates": len(d.screen.scores),
                    "candidate_names": [c.name for c in d.screen.scores],
                    "refits": len(d.refits),
                    "refit_names": [r.name for r in d.refits],
                    "verdict_kind": d.kind,
                    "effects": list(d.effects),
                    "accepted": d.accepted,
                    "load_average": os.getloadavg(),
                    "profiled": bool(prof),
                }
            )
    meter.close()
    out["load_average_end"] = os.getloadavg()
    return out


def _report(r: dict) -> str:
    c = r["campaign"]
    lines = [
        f"campaign {c['campaign']} (seed {r['seed']}, index {r['index']}): {c['class']} {list(c['hidden'])} "
        f"-> library {c['library_names']}, {c['chambers']} chambers / {c['lobes']} lobes, runs {c['runs']}, "
        f"S = {c['effect_size']:.2f}",
        f"load average at the start {r['load_average_start']}, at the end {r['load_average_end']}; "
        f"BLAS threads in the fits: {r['blas_threads']}",
        f"generate  {r['generate']['wall_s']:7.2f} s wall {r['generate']['cpu_s']:7.2f} s CPU (the generator)",
        "baseline  {wall_s:7.2f} s wall {cpu_s:7.2f} s CPU, {simulations} simulations ({sim_cpu_s:.2f} s CPU in "
        "them), {free} free, chi2/n {chi2_n:.2f}".format(**r["baseline"]),
    ]
    for d in r["diagnosis"]:
        lines.append(
            "diagnosis {wall_s:7.2f} s wall {cpu_s:7.2f} s CPU, {simulations} simulations ({sim_cpu_s:.2f} s CPU, "
            "{sim_wall_s:.2f} s wall in them; recalibration {recalibration_simulations}, diagnosis "
            "{diagnosis_simulations}), {candidates} candidates, {refits} refits, verdict {verdict_kind} {effects}, "
            "load {load_average}".format(**d)
            + (" (profiled)" if d["profiled"] else "")
        )
    best = min(d["cpu_s"] for d in r["diagnosis"] if not d["profiled"]) if len(r["diagnosis"]) > 1 else None
    cpu = best if best is not None else r["diagnosis"][0]["cpu_s"]
    lines.append(
        f"target {r['target_s']:g} s: diagnosis CPU {cpu:.2f} s -> {'met' if cpu <= r['target_s'] else 'NOT met'}"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--index", type=int, default=28, help="campaign index (default 28: 4 chambers, 3 runs)")
    ap.add_argument("--repeat", type=int, default=1, help="diagnoses to run one after the other")
    ap.add_argument("--profile", type=int, default=0, help="print the N most expensive functions of the first")
    ap.add_argument(
        "--blas-threads",
        default=None,
        help="BLAS threads in the fits (blas.BLAS_THREADS; 'library': the BLAS's own setting)",
    )
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.blas_threads is not None:
        import correlate.calibrate.blas as blas

        blas.BLAS_THREADS = None if a.blas_threads == "library" else int(a.blas_threads)
    r = bench(a.seed, a.index, a.repeat, a.profile)
    if a.json:
        print(json.dumps(r, indent=1, default=str))
    else:
        print(_report(r))
        if "profile" in r:
            print(r["profile"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
