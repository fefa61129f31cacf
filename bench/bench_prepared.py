"""Benchmark of issue 15: prepared simulators, the kernel, batched runs (side by side, one process).

1. The 4-chamber drop (bench/four_chamber.py: 10 states, 0.25 s, 2,500 samples):
   ``prepare(...).run()`` and the whole ``simulate(config)`` call against
   ``scipy.integrate.solve_ivp`` (RK45) with the same physics as a plain-Python
   right-hand side, both at rtol 1e-7; accuracy of both against the kernel at
   rtol 1e-11 (matched accuracy).
2. Where the time of one ``simulate()`` call goes: configuration (read and
   validate), assembly, kernel, channels and features.
3. Table 3 (pathfinder-t3-bottom, 30 DOF, 24 lobes) and the AFRL sphere:
   ``simulate(name)`` and a prepared run.
4. Batched runs: a finite-difference Jacobian of 5 parameters over 3 runs
   (15 perturbed runs of the AFRL sphere, 3 impact speeds), ``run_many`` per
   run against one run at a time.
5. Where the kernel's time goes (``--stages``): thread CPU time of one
   right-hand-side evaluation and of each core stage and active effect hook,
   each called in a compiled loop at a mid-contact state of the three cases,
   and where the steps of the 4-chamber drop are spent (before and after the
   separation).

Every figure is the median of ``--repeat`` repetitions, alternating the
variants inside each repetition so that they share the machine's load.  Wall
time is what a user waits; the thread CPU time (``time.thread_time``) is also
printed for single-threaded figures because it is much less disturbed by other
processes on a loaded machine.  The batch speed-up is a wall-time ratio and
needs idle cores: the load average is printed next to it.

    .venv/bin/python bench/bench_prepared.py [--repeat 7] [--json] [--stages]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import four_chamber

from correlate.sim import kernel as kn
from correlate.sim import prepare, simulate
from correlate.sim.config import load_config
from correlate.sim.prepared import run_batch
from correlate.sim.simulate import assemble, build_channels, headline, impact_axis, integrate


def timed(fn):
    """(wall [s], thread CPU [s], result) of one call."""
    w0, c0 = time.perf_counter(), time.thread_time()
    out = fn()
    return time.perf_counter() - w0, time.thread_time() - c0, out


def medians(variants: dict, repeat: int) -> dict:
    """Median wall and CPU time of each variant, the variants alternating inside each repetition."""
    walls = {k: [] for k in variants}
    cpus = {k: [] for k in variants}
    for _ in range(repeat):
        for k, fn in variants.items():
            w, c, _ = timed(fn)
            walls[k].append(w)
            cpus[k].append(c)
    return {k: (statistics.median(walls[k]), statistics.median(cpus[k])) for k in variants}


def four_chamber_drop(repeat: int) -> dict:
    cfg = four_chamber.config(rtol=1e-7)
    sim = prepare(cfg, "core")
    sim.run()  # load the kernel
    # the opt-in stiff switch ([solver] stiff, docs/simulator.md), side by side with the default
    sim_stiff = prepare({**cfg, "solver": {**cfg["solver"], "stiff": True}}, "core")
    run_stiff = sim_stiff.run()
    tight = prepare(four_chamber.config(rtol=1e-11), "core").run()
    ref_v = tight["vel_plate_z"].values
    ref_a = tight["accel_plate_z"].values
    run = sim.run()
    py = four_chamber.solve_python(rtol=1e-7)
    acc_scale = float(np.max(np.abs(ref_a)))
    err = {
        "kernel_rtol1e-7": {
            "velocity_max_abs_m_s": float(np.max(np.abs(run["vel_plate_z"].values - ref_v))),
            "acceleration_max_rel": float(np.max(np.abs(run["accel_plate_z"].values - ref_a)) / acc_scale),
        },
        "kernel_rtol1e-7_stiff": {
            "velocity_max_abs_m_s": float(np.max(np.abs(run_stiff["vel_plate_z"].values - ref_v))),
            "acceleration_max_rel": float(np.max(np.abs(run_stiff["accel_plate_z"].values - ref_a)) / acc_scale),
        },
        "solve_ivp_RK45_rtol1e-7": {
            "velocity_max_abs_m_s": float(np.max(np.abs(py["vz"] - ref_v))),
            "acceleration_max_rel": float(np.max(np.abs(py["acc"] - ref_a)) / acc_scale),
        },
    }
    t = medians(
        {
            "prepared run": sim.run,
            "prepared run, [solver] stiff": sim_stiff.run,
            "simulate(config)": lambda: simulate(cfg, "core"),
            "solve_ivp + Python RHS": lambda: four_chamber.solve_python(rtol=1e-7),
        },
        max(3, repeat // 2),
    )
    base = t["solve_ivp + Python RHS"]
    return {
        "times_s": {k: {"wall": w, "cpu": c} for k, (w, c) in t.items()},
        "speedup_prepared_wall": base[0] / t["prepared run"][0],
        "speedup_prepared_cpu": base[1] / t["prepared run"][1],
        "speedup_whole_call_wall": base[0] / t["simulate(config)"][0],
        "speedup_prepared_stiff_wall": base[0] / t["prepared run, [solver] stiff"][0],
        "steps_stiff": run_stiff.meta["solver"]["steps"],
        "rhs_evaluations_stiff": run_stiff.meta["solver"]["rhs_evaluations"],
        "steps": run.meta["solver"]["steps"],
        "rhs_evaluations": run.meta["solver"]["rhs_evaluations"],
        "solve_ivp_nfev": int(py["nfev"]),
        "accuracy_against_kernel_rtol1e-11": err,
    }


def breakdown(name, repeat: int) -> dict:
    """Median time of the parts of one simulate() call."""
    parts = {"configuration": [], "assembly": [], "kernel": [], "channels+features": []}
    sim = prepare(name)
    for _ in range(repeat):
        w, _, cfg = timed(lambda: load_config(name))
        parts["configuration"].append(w)
        w, _, prob = timed(lambda cfg=cfg: assemble(cfg, sim.model))
        parts["assembly"].append(w)
        w, _, res = timed(lambda prob=prob: integrate(prob))
        parts["kernel"].append(w)

        def finish(prob=prob, res=res):
            chans = build_channels(prob, *res[:4])
            return headline(prob, *res[:4], chans)

        w, _, _ = timed(finish)
        parts["channels+features"].append(w)
    return {k: statistics.median(v) for k, v in parts.items()}


def presets(repeat: int) -> dict:
    out = {}
    for name in ("pathfinder-t3-bottom", "afrl-sphere"):
        sim = prepare(name)
        sim.run()
        t = medians({"simulate(name)": lambda name=name: simulate(name), "prepared run": sim.run}, repeat)
        out[name] = {k: {"wall": w, "cpu": c} for k, (w, c) in t.items()}
        out[name]["breakdown_wall_s"] = breakdown(name, repeat)
    return out


def batched(repeat: int) -> dict:
    """A forward-difference Jacobian: 5 parameters x 3 runs = 15 perturbed runs, batched per run."""
    base = {"fabric_elasticity.k": 1.0, "fabric_mass.k": 1.0}
    steps = [
        {"fabric_elasticity.k": 1.01},
        {"fabric_mass.k": 1.01},
        {"config.vents.vent.area": 9.5e-4},
        {"config.vents.vent.cd": 0.71},
        {"config.bodies.sphere.mass": 4.95},
    ]
    sims = [prepare("afrl-sphere", overrides={"config.impact.speed": v, **base}) for v in (9.0, 10.0, 11.0)]
    for s in sims:
        s.run_many(steps)

    def one_at_a_time():
        return [[s.run(o) for o in steps] for s in sims]

    def batch():
        return [s.run_many(steps) for s in sims]

    def all_in_one():  # the 15 variants of the 3 runs in one batch
        runs = run_batch([(s, o) for s in sims for o in steps])
        return [runs[i * len(steps) : (i + 1) * len(steps)] for i in range(len(sims))]

    a, b, c = one_at_a_time(), batch(), all_in_one()
    same = all(
        np.array_equal(x[ch].values, y[ch].values) and np.array_equal(x[ch].values, z[ch].values)
        for ra, rb, rc in zip(a, b, c)
        for x, y, z in zip(ra, rb, rc)
        for ch in x.names
    )
    t = medians({"one at a time": one_at_a_time, "run_many": batch, "run_batch": all_in_one}, repeat)
    return {
        "wall_s": {k: w for k, (w, _) in t.items()},
        "speedup": t["one at a time"][0] / t["run_many"][0],
        "speedup_run_batch": t["one at a time"][0] / t["run_batch"][0],
        "identical_results": bool(same),
        "cpus": len(os.sched_getaffinity(0)),
        "load_average_1min": os.getloadavg()[0],
    }


def _state_at(sim, t_stop: float):
    """(t, y, workspace) of the prepared problem integrated to ``t_stop`` [s]."""
    prob, cfg = sim.problem, sim.problem.config
    _, S = prob.workspace()
    y = prob.y0.copy()
    ev = np.zeros(kn.EV_SIZE)
    lead = float(cfg.impact.lead) if cfg.impact is not None else 0.0
    eb = prob.body_index[cfg.impact.body]
    ep = prob.body_index[cfg.impact.payload or cfg.bag(cfg.impact.bag).body or "world"]
    _, t, *_ = sim.kernel.integrate(
        y, np.zeros_like(y), -lead, t_stop, 1e-5, prob.Kr, S, prob.P, cfg.solver.rtol, prob.atol, 1e-3, 10**6,
        np.array([t_stop]), np.zeros((1, prob.n_obs)), 0, ev, np.full((2, y.size), np.nan), 0.0, False, eb, ep,
        impact_axis(prob),
    )  # fmt: skip
    return t, y, S


def _stage_loops(sim):
    """name -> compiled loop ``loop(n, t, y, dy, K, S, P)`` calling one stage or hook n times."""
    from numba import njit

    def loop_of(call):
        @njit
        def loop(n, t, y, dy, K, S, P):
            for _ in range(n):
                call(t, y, dy, K, S, P)

        return loop

    rhs = sim.kernel.rhs

    @njit
    def whole(t, y, dy, K, S, P):
        rhs(t, y, dy, K, S, P)

    @njit
    def kinematics(t, y, dy, K, S, P):
        kn.stage_kinematics(t, y, K, S)

    @njit
    def geometry(t, y, dy, K, S, P):
        kn.stage_geometry(t, y, K, S)

    @njit
    def gas_state(t, y, dy, K, S, P):
        kn.stage_gas_state(t, y, K, S)

    @njit
    def flows(t, y, dy, K, S, P):
        kn.stage_flows(t, y, dy, K, S)

    @njit
    def forces(t, y, dy, K, S, P):
        kn.stage_forces(t, y, K, S)

    @njit
    def dynamics(t, y, dy, K, S, P):
        kn.stage_dynamics(t, y, dy, K, S)

    calls = {"rhs": whole, "kinematics": kinematics, "geometry": geometry, "gas_state": gas_state}
    calls.update(flows=flows, forces=forces, dynamics=dynamics)
    K = sim.problem.K
    for i, cls in enumerate(sim.problem.library):
        if not K.eff_active[i]:
            continue
        for phase, fn in cls.hooks().items():

            def hook_call(fn=fn, po=int(K.eff_poff[i]), so=int(K.eff_soff[i])):
                @njit
                def call(t, y, dy, K, S, P):
                    fn(t, y, dy, K, S, P, po, so)

                return call

            calls[f"{cls.name}.{phase}"] = hook_call()
    return {name: loop_of(c) for name, c in calls.items()}


def stage_profile(repeat: int, n: int = 20000) -> dict:
    """Thread CPU time [us] of one evaluation of the rhs, each stage and each active hook, mid-contact."""
    sims = {
        "4-chamber drop": prepare(four_chamber.config(rtol=1e-7), "core"),
        "pathfinder-t3-bottom": prepare("pathfinder-t3-bottom"),
        "afrl-sphere": prepare("afrl-sphere"),
    }
    out = {}
    for name, sim in sims.items():
        run = sim.run()
        f = run.meta["features"]
        t, y, S = _state_at(sim, f["t_contact_s"] + 0.5 * f.get("contact_time_s", 0.01))
        prob = sim.problem
        dy = np.zeros_like(y)
        loops = _stage_loops(sim)
        cpu = {k: [] for k in loops}
        for loop in loops.values():
            loop(10, t, y, dy, prob.Kr, S, prob.P)
        for _ in range(repeat):
            for k, loop in loops.items():
                c0 = time.thread_time()
                loop(n, t, y, dy, prob.Kr, S, prob.P)
                cpu[k].append((time.thread_time() - c0) / n * 1e6)
        solver = run.meta["solver"]
        out[name] = {
            "us_per_call": {k: statistics.median(v) for k, v in cpu.items()},
            "steps": solver["steps"],
            "rhs_evaluations": solver["rhs_evaluations"],
            "samples": next(iter(run)).n,
        }
    sim = sims["4-chamber drop"]
    t_sep = sim.run().meta["features"]["t_separation_s"]
    before = sim.run(t_end=t_sep).meta["solver"]["steps"]
    out["4-chamber drop"]["steps_until_separation"] = before
    out["4-chamber drop"]["t_separation_s"] = t_sep
    return out


def print_stages(prof: dict) -> None:
    for name, r in prof.items():
        print(f"\n{name}: {r['steps']} steps, {r['rhs_evaluations']} rhs evaluations + {r['samples']} samples")
        if "steps_until_separation" in r:
            print(f"  steps until the separation at {r['t_separation_s'] * 1e3:.1f} ms: {r['steps_until_separation']}")
        for k, v in r["us_per_call"].items():
            print(f"  {k:<34} {v:7.3f} us")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--stages", action="store_true", help="only the per-stage profile of the kernel")
    args = ap.parse_args(argv)
    if args.stages:
        load0 = os.getloadavg()[0]
        prof = stage_profile(args.repeat)
        if args.json:
            print(json.dumps({"load_average_start": load0, "load_average_end": os.getloadavg()[0], **prof}, indent=2))
        else:
            print(f"load average (1 min) at start {load0:.2f}, at end {os.getloadavg()[0]:.2f}")
            print_stages(prof)
        return 0
    out = {
        "load_average_start": os.getloadavg()[0],
        "four_chamber_drop": four_chamber_drop(args.repeat),
        "presets": presets(args.repeat),
        "jacobian_5x3": batched(args.repeat),
        "load_average_end": os.getloadavg()[0],
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    fc = out["four_chamber_drop"]
    print(f"load average (1 min) at start {out['load_average_start']:.2f}, at end {out['load_average_end']:.2f}")
    print("\n4-chamber drop (10 states, 0.25 s, 2,500 samples), rtol 1e-7, medians")
    for k, v in fc["times_s"].items():
        print(f"  {k:<30} wall {v['wall'] * 1e3:9.2f} ms   cpu {v['cpu'] * 1e3:9.2f} ms")
    print(
        f"  speed-up against solve_ivp: prepared {fc['speedup_prepared_wall']:.0f}x wall "
        f"({fc['speedup_prepared_cpu']:.0f}x cpu), whole simulate() call {fc['speedup_whole_call_wall']:.0f}x wall"
    )
    print(f"  kernel {fc['steps']} steps, {fc['rhs_evaluations']} rhs evaluations; solve_ivp {fc['solve_ivp_nfev']}")
    print(
        f"  with [solver] stiff: {fc['steps_stiff']} steps, {fc['rhs_evaluations_stiff']} rhs evaluations, "
        f"prepared {fc['speedup_prepared_stiff_wall']:.0f}x wall against solve_ivp"
    )
    for k, e in fc["accuracy_against_kernel_rtol1e-11"].items():
        print(
            f"  error of {k}: velocity {e['velocity_max_abs_m_s']:.2e} m/s, "
            f"acceleration {e['acceleration_max_rel']:.2e} of its peak"
        )
    for name, r in out["presets"].items():
        print(f"\n{name}, medians")
        for k in ("simulate(name)", "prepared run"):
            print(f"  {k:<30} wall {r[k]['wall'] * 1e3:9.2f} ms   cpu {r[k]['cpu'] * 1e3:9.2f} ms")
        print("  one simulate() call: " + ", ".join(f"{k} {v * 1e3:.2f} ms" for k, v in r["breakdown_wall_s"].items()))
    j = out["jacobian_5x3"]
    print(
        f"\nJacobian 5 parameters x 3 runs (AFRL sphere): one at a time {j['wall_s']['one at a time'] * 1e3:.1f} ms, "
        f"run_many {j['wall_s']['run_many'] * 1e3:.1f} ms: {j['speedup']:.2f}x, all 15 in one run_batch "
        f"{j['wall_s']['run_batch'] * 1e3:.1f} ms: {j['speedup_run_batch']:.2f}x on {j['cpus']} cpus "
        f"(load average {j['load_average_1min']:.2f}); identical results: {j['identical_results']}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
