"""Benchmark of the sweep engine: throughput on 1 and 2 Dask workers, scaling
efficiency, and the overhead per run against a plain loop.

    .venv/bin/python bench/bench_sweep.py            # 1000 runs per configuration
    .venv/bin/python bench/bench_sweep.py --n 200    # quicker
    .venv/bin/python bench/bench_sweep.py --only afrl-sphere   # one configuration

For each configuration (the AFRL sphere impact and the Pathfinder Table 3
bottom-bag drop) it times

- ``loop``: the task called in a plain Python loop, outputs computed, nothing stored
  (the same work per sample as a worker does: the same task object, which
  parses its configuration once, and the same output reduction);
- ``serial``: :func:`run_sweep` with the in-process executor (adds design,
  per-batch Parquet parts and the manifest);
- ``dask-1`` / ``dask-2``: :func:`run_sweep` on an embedded LocalCluster of 1 and 2
  single-threaded worker processes, batches of several samples per Dask task.
  The cluster is started and warmed (modules imported, numba kernels compiled)
  before the clock starts: the time is that of the sweep, not of starting Python.

Scaling efficiency = throughput(2 workers) / (2 x throughput(1 worker)).
Overhead per run = (wall(dask-1) - wall(loop)) / n.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from correlate.sweep import DaskExecutor, SerialExecutor, parse_spec, run_sweep
from correlate.sweep.engine import make_task
from correlate.sweep.outputs import evaluate


def specs(n: int) -> list[tuple[str, dict, str]]:
    out = []
    cases = [
        (
            "afrl-sphere",
            {"config.impact.speed": {"distribution": "uniform", "low": 9.0, "high": 11.0}},
            [
                {"name": "peak_accel", "feature": "peak", "channel": "accel_sphere_x"},
                {"name": "stroke", "feature": "stroke"},
            ],
        ),
        (
            "pathfinder-t3-bottom",
            {"config.layout.impact_speed": {"distribution": "uniform", "low": 12.0, "high": 15.0}},
            [{"name": "stroke", "feature": "stroke"}, {"name": "peak_pressure", "feature": "peak_pressure"}],
        ),
    ]
    for name, sim_inputs, sim_outputs in cases:
        spec = {
            "sweep": {"configuration": name, "method": "latin-hypercube", "samples": n, "seed": 1},
            "inputs": sim_inputs,
            "outputs": sim_outputs,
        }
        out.append((name, spec, "simulator"))
    return out


def time_loop(spec, repeat: int = 1) -> float:
    from correlate.data import Run
    from correlate.sweep import build_design

    s = parse_spec(spec)
    d = build_design(s)
    task = make_task(s)
    items = [(d.inputs(i), int(d.frame["seed"][i])) for i in range(len(d))]
    task(*items[0])  # warm (imports, compilation)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for inputs, seed in items:
            r = task(inputs, seed)
            if isinstance(r, Run):
                evaluate(r, s.outputs)
        best = min(best, time.perf_counter() - t0)
    return best


def time_sweep(spec, executor, tmp: Path, label: str, batch_size=None, repeat: int = 1) -> tuple[float, int]:
    s = parse_spec(spec)
    # warm the workers with a tiny sweep of the same task
    warm = dict(spec, sweep=dict(spec["sweep"], samples=8, seed=99))
    run_sweep(warm, out=tmp / f"{label}-warm", executor=executor, batch_size=2)
    wall = float("inf")
    for k in range(repeat):
        t0 = time.perf_counter()
        res = run_sweep(s, out=tmp / f"{label}-{k}", executor=executor, batch_size=batch_size)
        wall = min(wall, time.perf_counter() - t0)
    return wall, len(res.failed)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="runs per configuration (default 1000)")
    ap.add_argument(
        "--repeat",
        type=int,
        default=2,
        help="time each mode this many times and keep the fastest (default 2: other load on "
        "the machine only ever slows a run down)",
    )
    ap.add_argument("--batch-size", type=int, default=None, help="samples per Dask task (default: automatic)")
    ap.add_argument("--only", default=None, help="run only this configuration (e.g. afrl-sphere)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    rows = []
    try:
        for name, spec, kind in specs(args.n):
            if args.only and name != args.only:
                continue
            n = args.n
            t_loop = time_loop(spec, args.repeat)
            t_serial, f_serial = time_sweep(spec, SerialExecutor(), tmp / name, "serial", args.batch_size, args.repeat)
            walls = {}
            for w in (1, 2):
                with DaskExecutor(n_workers=w, threads_per_worker=1, processes=True) as ex:
                    walls[w], _ = time_sweep(spec, ex, tmp / name, f"dask{w}", args.batch_size, args.repeat)
            thr1, thr2 = n / walls[1], n / walls[2]
            rows.append(
                {
                    "configuration": name,
                    "task": kind,
                    "n": n,
                    "loop_s": t_loop,
                    "serial_s": t_serial,
                    "dask1_s": walls[1],
                    "dask2_s": walls[2],
                    "thr_loop": n / t_loop,
                    "thr1": thr1,
                    "thr2": thr2,
                    "efficiency": thr2 / (2 * thr1),
                    "overhead_ms": 1e3 * (walls[1] - t_loop) / n,
                    "serial_overhead_ms": 1e3 * (t_serial - t_loop) / n,
                    "failed": f_serial,
                }
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(
        f"\nsweep benchmark on {os.cpu_count()} CPUs, {args.n} runs per configuration, best of {args.repeat}; "
        f"load average at the end {os.getloadavg()[0]:.1f}\n"
    )
    head = (
        f"{'configuration':<22} {'loop':>9} {'serial':>9} {'1 worker':>9} {'2 workers':>10} "
        f"{'eff.':>6} {'overhead/run':>13} {'per run':>8}"
    )
    print(head)
    print(f"{'':<22} {'runs/s':>9} {'runs/s':>9} {'runs/s':>9} {'runs/s':>10} {'':>6} {'(1 worker)':>13} {'(loop)':>8}")
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['configuration']:<22} {r['thr_loop']:9.1f} {r['n'] / r['serial_s']:9.1f} {r['thr1']:9.1f} "
            f"{r['thr2']:10.1f} {100 * r['efficiency']:5.0f}% {r['overhead_ms']:10.2f} ms "
            f"{1e3 * r['loop_s'] / r['n']:5.2f} ms"
        )
    print()
    for r in rows:
        print(
            f"{r['configuration']}: {r['task']}; serial-executor overhead {r['serial_overhead_ms']:.2f} ms/run; "
            f"failed samples {r['failed']}"
        )
    print(
        "\nefficiency = throughput(2 workers) / (2 x throughput(1 worker)); overhead = (wall(1 worker) - "
        "wall(loop)) / n"
    )


if __name__ == "__main__":
    main()
