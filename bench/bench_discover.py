"""Benchmark of the discovery (issue 12 speed targets).

Prints, on a 3-fit-run copy of test_data/hidden_heat_loss (the model calibrated first, that step
not counted):
- the discovery itself: state reconstruction, balances, cross-validated sparse regression
  (target <= 10 s), split into its parts;
- generating and compiling the effect of a discovered term on a cold cache (empty
  CORRELATE_KERNEL_CACHE and NUMBA_CACHE_DIR, in a fresh process: the core stages compiled too;
  target <= 60 s) and on a warm one.

With ``--blind DIR`` (a folder written by ``bench/blind/generate.py DIR --cls outside``, or with
``--truth NAME --strength X`` for a proof at a forced strength), the proof
on the blind benchmark's out-of-library campaigns instead: for each campaign, the discovery, whether
the terms carrying the truth's state dependence carry the fit (spurious ones under 10 %), and, when
something was found, the weighted error of the fit runs and of the held-out runs before and after
the discovered effect is added and recalibrated.  Campaigns of the other classes (``--cls null``,
``--cls single``: nothing hidden, or a library effect) get the discovery only, as a cross-check:
its verdict, the terms and each balance's held-out chi-square against the gain a discovery needs.
The truth files are read only here, after the discovery, to score it.

Run:  .venv/bin/python bench/bench_discover.py [--blind DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

COMPILE = """
import time, sys
t0 = time.perf_counter()
from correlate.discover import effect_from_spec
from correlate.sim import Model
from correlate.sim.codegen import kernel_for
from correlate.sim.assemble import assemble
from correlate.sim import load_config
spec = {"name": "discovered_bench", "terms": [{"kind": "force", "expression": "A*dp*h", "coefficient": 2.0,
        "unit": "N/m**3/Pa"}, {"kind": "heat", "expression": "A_wall*dT", "coefficient": -600.0, "unit": "W/K/m**2"}]}
eff = effect_from_spec(spec)
t1 = time.perf_counter()
model = Model.named("core").with_effect(eff.name)
prob = assemble(load_config(sys.argv[1]), model)
kernel_for(prob.library).rhs
t2 = time.perf_counter()
print(f"{t1 - t0:.2f} {t2 - t1:.2f} {time.process_time():.2f}")
"""


def compile_times(cache: str) -> tuple[float, float]:
    # both caches empty: the generated kernels' and numba's own (the core stages' compiled code)
    env = {
        **os.environ,
        "CORRELATE_KERNEL_CACHE": cache,
        "NUMBA_CACHE_DIR": str(Path(cache) / "numba"),
        "PYTHONPATH": str(REPO),
    }
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", COMPILE, str(REPO / "test_data" / "hidden_effect_plate_drop.toml")],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - t0
    return wall, out.stdout.strip()


#: outside-the-library truth -> (kind of term that must carry it, symbols it must contain)
TRUTH_SIGNATURE = {
    "patch_growth": ("force", {"dp", "A", "h"}),
    "pressure_porosity": ("flow", {"dp", "dp0"}),
    "speed_heat": ("heat", {"dT", "u"}),
}


def blind(folder: Path) -> int:
    """The proof on blind out-of-library campaigns (module docstring)."""
    sys.path.insert(0, str(REPO))
    from correlate.study import Study

    for camp in sorted((folder / "campaigns").iterdir()):
        truth = json.loads((folder / "truth" / f"{camp.name}.json").read_text())
        work = Path(tempfile.mkdtemp()) / camp.name
        shutil.copytree(camp, work, ignore=shutil.ignore_patterns(".correlate"))
        study = Study.open(work)
        t0 = time.perf_counter()
        found = study.discover()
        took = time.perf_counter() - t0
        if truth["class"] != "outside":
            # cross-check (null and in-library truths): the discovery only, its verdict and terms
            hidden = ", ".join(truth["hidden"]) or "nothing"
            print(f"{camp.name}: class {truth['class']}, truth {hidden}, effect size {truth['effect_size']:.2f}")
            print(f"  discovery {took:.1f} s, verdict {found.verdict}")
            for b in found.balances:
                d = b.to_dict()
                terms = ", ".join(f"{f.term.name} ({f.share:.2f})" for f in b.found) or "-"
                print(
                    f"    {b.balance.name}: held-out chi2 {d['chi2_held_out_without']:.4g} without a term, "
                    f"{d['chi2_held_out']:.4g} with {terms}; gain required {d['gain_required']:.4g}, {d['n']} bumps"
                )
            continue
        (name,) = truth["outside"]
        kind, need = TRUTH_SIGNATURE[name]
        carried = sum(f.share for b, f in found.found if f.term.kind == kind and need <= set(f.term.free_symbols))
        print(f"{camp.name}: truth {name} {truth['hidden'][name]}, effect size {truth['effect_size']:.2f}")
        print(f"  discovery {took:.1f} s, verdict {found.verdict}; share carried by the truth's form {carried:.2f}")
        for b, f in found.found:
            print(
                f"    {b.balance.name}: {f.term.name} {f.coefficient:+.3g} ± {f.uncertainty:.2g}, share {f.share:.2f}"
            )
        if found.verdict == "not_in_library":
            continue
        base = study.calibrate() if any(q.free for q in study.setup().fit.parameters) else None
        before = study.setup()
        sse_fit = before.fit.sse(dict(before.fit.values()))
        sse_held = (
            before.full.subset(before.held).sse(dict(before.full.subset(before.held).values())) if before.held else None
        )
        step = study.add_discovered(found)
        after_fit = step.calibration.cost_after
        held = step.validation.summary["sse"] if step.validation is not None else None
        print(
            f"  weighted SSE fit runs {sse_fit:.4g} -> {after_fit:.4g} ({100 * (1 - after_fit / sse_fit):.0f} % lower)"
            + (f"; held-out {sse_held:.4g} -> {held:.4g}" if held is not None and sse_held is not None else "")
            + ("" if base is None else "  (baseline recalibrated first)")
        )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description="discovery benchmark")
    ap.add_argument("--blind", type=Path, help="folder of blind campaigns (bench/blind/generate.py --cls outside)")
    args = ap.parse_args()
    if args.blind is not None:
        return blind(args.blind)
    sys.path.insert(0, str(REPO))
    from correlate.discover import balances, discover, library, reconstruct
    from correlate.study import Study

    with tempfile.TemporaryDirectory() as tmp:
        camp = Path(tmp) / "hidden_heat_loss"
        shutil.copytree(REPO / "test_data" / "hidden_heat_loss", camp, ignore=shutil.ignore_patterns(".correlate"))
        study = Study.open(camp)
        study.calibrate()  # not counted: discovery starts from a calibrated model
        study.discover()  # warm-up: imports (pysindy, sympy), the evaluator's kernel
        t0, c0 = time.perf_counter(), time.process_time()
        found = study.discover()
        total, cpu = time.perf_counter() - t0, time.process_time() - c0
        print(
            f"discovery on {len(found.runs)} runs: {total:.2f} s wall, {cpu:.2f} s CPU (target <= 10 s); "
            f"verdict {found.verdict}"
        )
        # the parts, on the same data
        model, ov = study.model, study.current_overrides()
        raw = {r.id: r for r in study.raw_runs}
        t0 = time.perf_counter()
        trs = [
            reconstruct(study.configurations[r], model, ov[r], study.measured[r], raw[r], (0.0, 0.149))
            for r in found.runs
        ]
        t1 = time.perf_counter()
        terms = library(study.configurations[found.runs[0]])
        bals = balances.balances(trs, terms)
        t2 = time.perf_counter()
        discover(trs, terms)
        t3 = time.perf_counter()
        print(f"  reconstruction {t1 - t0:.2f} s, balances {t2 - t1:.2f} s, balances + regression {t3 - t2:.2f} s")
        print(f"  {len(bals)} balances, {len(terms)} candidate terms, {sum(b.residual.size for b in bals)} bumps")
    with tempfile.TemporaryDirectory() as cache:
        wall, parts = compile_times(cache)
        gen, comp, cpu = parts.split()
        print(
            f"effect generation + compilation, cold cache: {wall:.1f} s wall, {cpu} s CPU in a fresh process "
            "(target <= 60 s)"
        )
        print(f"  import and generate the hook module {gen} s, compile the kernel with it {comp} s (wall)")
        wall, parts = compile_times(cache)
        print(f"the same, warm cache: {wall:.1f} s wall ({parts.split()[1]} s to load the kernel)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
