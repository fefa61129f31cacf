"""Benchmark of the discovery (issue 12 speed targets).

Prints, on a 3-fit-run copy of test_data/hidden_heat_loss (the model calibrated first, that step
not counted):
- the discovery itself: state reconstruction, balances, cross-validated sparse regression
  (target <= 10 s), split into its parts;
- generating and compiling the effect of a discovered term on a cold cache (empty
  CORRELATE_KERNEL_CACHE and NUMBA_CACHE_DIR, in a fresh process: the core stages compiled too;
  target <= 60 s) and on a warm one.

Run:  .venv/bin/python bench/bench_discover.py
"""

from __future__ import annotations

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
print(f"{t1 - t0:.2f} {t2 - t1:.2f}")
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


def main() -> int:
    sys.path.insert(0, str(REPO))
    from correlate.discover import balances, discover, library, reconstruct
    from correlate.study import Study

    with tempfile.TemporaryDirectory() as tmp:
        camp = Path(tmp) / "hidden_heat_loss"
        shutil.copytree(REPO / "test_data" / "hidden_heat_loss", camp, ignore=shutil.ignore_patterns(".correlate"))
        study = Study.open(camp)
        study.calibrate()  # not counted: discovery starts from a calibrated model
        study.discover()  # warm-up: imports (pysindy, sympy), the evaluator's kernel
        t0 = time.perf_counter()
        found = study.discover()
        total = time.perf_counter() - t0
        print(f"discovery on {len(found.runs)} runs: {total:.2f} s (target <= 10 s); verdict {found.verdict}")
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
        gen, comp = parts.split()
        print(f"effect generation + compilation, cold cache: {wall:.1f} s wall in a fresh process (target <= 60 s)")
        print(f"  generate the hook module {gen} s, compile the kernel with it {comp} s")
        wall, parts = compile_times(cache)
        print(f"the same, warm cache: {wall:.1f} s wall ({parts.split()[1]} s to load the kernel)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
