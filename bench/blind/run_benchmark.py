"""The blind benchmark of issue 11: generate campaigns, run the loop as a user would, score the verdicts.

    python bench/blind/run_benchmark.py [-n 60] [--seed 11] [--out DIR] [--workers 2] [--keep] [--only 14,21]

For each index it draws a campaign with the independent truth generator
(:mod:`bench.blind.truth`), writes it to a scratch folder (the truth to a separate
``truth/`` folder the workbench never sees), runs ``Study.run_loop`` (what
``correlate loop --json`` runs) and maps the verdicts to the truth.  Writes
``DIR/results.json`` (every campaign: truth, rungs, outcome, timings) and
``DIR/results.md`` (confusion matrix, targets, timings, every wrong verdict).

Scoring (see docs/blind_benchmark.md):

- ``effect_size`` S: RMS over the fitted channels of the fit runs (after contact) of the
  noise-free difference the hidden truth makes, in units of each channel's noise.
  Detection limit, stated before running: ``S >= 1`` (DETECTION_LIMIT).
- right: null -> nothing added and the verdict ``none``; single / pair -> exactly the
  library names of the hidden effects added (the loop then stopped by itself); outside ->
  nothing added, verdict ``partial`` or ``not_in_library``; sensor -> the instrument term
  of the right channel (``sensor_lag:Tgas1``, ``sensor_offset:P1``) added, nothing else.
- confident wrong name: an effect or instrument term added that is not in the truth.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root: bench.blind.truth

DETECTION_LIMIT = 1.0  # effect size S [noise rms] above which an in-library effect must be found
VERDICT_COLUMNS = ["missing_effect:right", "missing_effect:wrong", "instrument:right", "instrument:wrong"]
VERDICT_COLUMNS += ["partial", "tie", "not_in_library", "none"]


def _instrument_truth(sensor: dict) -> str | None:
    """The workbench's instrument candidate for a hidden sensor artefact (``sensor_lag:Tgas1``)."""
    if not sensor:
        return None
    return ("sensor_lag:" if sensor["kind"] == "thermocouple_lag" else "sensor_offset:") + sensor["channel"]


def _is_truth(name: str, truth: dict) -> bool:
    """Whether an added effect or instrument term is part of the campaign's truth."""
    if name.startswith("sensor_"):
        return name == _instrument_truth(truth["sensor"])
    return name in truth["library_names"]


def outcome(truth: dict, loop: dict) -> dict:
    """Right / wrong of one campaign's loop against its truth."""
    added = list(loop["added"])
    rungs = loop["rungs"]
    final = rungs[-1]["verdict_kind"] if rungs else "error"
    wrong = [a for a in added if not _is_truth(a, truth)]
    cls = truth["class"]
    if cls == "null":
        right = not added and final == "none"
    elif cls in ("single", "pair"):
        right = sorted(added) == truth["library_names"] and final not in ("missing_effect", "instrument")
    elif cls == "outside":
        right = not added and final in ("partial", "not_in_library")
    else:
        right = added == [_instrument_truth(truth["sensor"])] and final not in ("missing_effect", "instrument")
    first = rungs[0] if rungs else {"verdict_kind": "error", "effects": []}
    col = first["verdict_kind"]
    if first.get("added") and "undone" not in first:  # a rung added on trial and confirmed counts as named
        col = "instrument" if first["added"].startswith("sensor_") else "missing_effect"
    if col in ("missing_effect", "instrument"):
        col += ":right" if first.get("added") and _is_truth(first["added"], truth) else ":wrong"
    # names added on trial and undone by the loop (not in its answer, but reported)
    tried = [r["added"] for r in rungs if r.get("trial") and "undone" in r]
    return {"right": bool(right), "wrong_names": wrong, "final": final, "first": col, "added": added, "tried": tried}


def run_one(args: tuple) -> dict:
    """Generate campaign ``index``, run the loop on it, score it (one worker process)."""
    seed, index, scratch, keep = args
    from bench.blind.generate import generate_one
    from correlate.study import Study

    scratch = Path(scratch)
    t0, c0 = time.perf_counter(), time.process_time()
    truth = generate_one(scratch, seed, index)
    t1, c1 = time.perf_counter(), time.process_time()
    folder = scratch / "campaigns" / truth["campaign"]
    try:
        loop = Study.open(folder).run_loop(max_rungs=4).to_dict()
        loop.pop("ladder", None)
        error = None
    except Exception as exc:  # noqa: BLE001  (a crash is a benchmark result, reported per campaign)
        loop, error = {"rungs": [], "added": [], "stopped": f"error: {exc}"}, f"{type(exc).__name__}: {exc}"
    t2, c2 = time.perf_counter(), time.process_time()
    if not keep:
        shutil.rmtree(folder, ignore_errors=True)
    res = {"truth": truth, "loop": loop, "error": error}
    res["outcome"] = outcome(truth, loop)
    res["timing"] = {"generate_s": t1 - t0, "loop_s": t2 - t1, "generate_cpu_s": c1 - c0, "loop_cpu_s": c2 - c1}
    return res


def row_label(truth: dict) -> str:
    """Confusion-matrix row of a campaign."""
    cls = truth["class"]
    if cls == "single":
        lim = "above" if truth["effect_size"] >= DETECTION_LIMIT else "below"
        return f"single {truth['library_names'][0]} ({lim} limit)"
    if cls == "pair":
        return "pair " + " + ".join(truth["library_names"])
    if cls == "outside":
        return f"outside {truth['outside'][0]}"
    if cls == "sensor":
        return f"sensor {truth['sensor']['kind']}"
    return "null"


def targets(results: list[dict]) -> dict:
    """The issue's targets on this benchmark."""
    single_above = [
        r for r in results if r["truth"]["class"] == "single" and r["truth"]["effect_size"] >= DETECTION_LIMIT
    ]
    nulls = [r for r in results if r["truth"]["class"] == "null"]
    pairs = [r for r in results if r["truth"]["class"] == "pair"]
    hard = [
        r
        for r in results
        if r["truth"]["class"] in ("outside", "null", "sensor") or r["truth"]["effect_size"] < DETECTION_LIMIT
    ]

    def frac(rs):
        return sum(r["outcome"]["right"] for r in rs) / len(rs) if rs else None

    wrong_names = [r for r in results if r["outcome"]["wrong_names"]]
    return {
        "in_library_above_limit_right": {"value": frac(single_above), "n": len(single_above), "target": 0.95},
        "nulls_clean": {"value": frac(nulls), "n": len(nulls), "target": 0.98},
        "pairs_both_found_and_stopped": {"value": frac(pairs), "n": len(pairs), "target": 1.0},
        "confident_wrong_names": {
            "value": len(wrong_names),
            "in_ambiguous_or_outside": sum(1 for r in hard if r["outcome"]["wrong_names"]),
            "campaigns": [r["truth"]["campaign"] for r in wrong_names],
            "target": 0,
        },
        # added on trial by the loop, then undone (not in the answer): reported, not counted as named
        "wrong_names_tried_and_undone": {
            "value": sum(
                1 for r in results if any(not _is_truth(a, r["truth"]) for a in r["outcome"].get("tried", []))
            ),
            "target": None,
        },
    }


def confusion(results: list[dict]) -> dict:
    """{row: Counter(first-rung verdict column)}."""
    m = defaultdict(Counter)
    for r in results:
        m[row_label(r["truth"])][r["outcome"]["first"]] += 1
    return {k: dict(v) for k, v in sorted(m.items())}


def _fmt(v):
    return "-" if v is None else (f"{v:.0%}" if isinstance(v, float) else str(v))


def markdown(results: list[dict], summary: dict) -> str:
    """The report: matrix, loop outcomes, targets, timings, every wrong verdict."""
    lines = [f"# Blind benchmark: {len(results)} campaigns, seed {summary['seed']}, {summary['workers']} workers", ""]
    lines += ["## First-rung verdict against the truth", ""]
    lines.append("| truth | n | " + " | ".join(VERDICT_COLUMNS) + " | loop right |")
    lines.append("|---|---|" + "---|" * (len(VERDICT_COLUMNS) + 1))
    by_row = defaultdict(list)
    for r in results:
        by_row[row_label(r["truth"])].append(r)
    for row, cnt in summary["confusion"].items():
        rs = by_row[row]
        cells = [str(cnt.get(c, "")) for c in VERDICT_COLUMNS]
        lines.append(f"| {row} | {len(rs)} | " + " | ".join(cells) + f" | {sum(x['outcome']['right'] for x in rs)} |")
    lines += ["", "## Targets", "", "| target | reached | n | goal |", "|---|---|---|---|"]
    for k, t in summary["targets"].items():
        lines.append(f"| {k} | {_fmt(t['value'])} | {t.get('n', '')} | {_fmt(t['target'])} |")
    tm = summary["timing"]
    lines += [
        "",
        "## Timings",
        "",
        f"wall {tm['wall_s']:.0f} s for {len(results)} campaigns with {summary['workers']} workers; per campaign "
        f"generation median {tm['generate_median_s']:.1f} s, loop median {tm['loop_median_s']:.1f} s "
        f"(CPU {tm['loop_cpu_median_s']:.1f} s), loop max {tm['loop_max_s']:.1f} s.",
        "",
        "## Every campaign",
        "",
        "Rungs: `+` added, `+?` added on trial and confirmed by a later rung, `+-` added and undone.",
        "",
        "| campaign | truth | S | set-up | rungs | final | right |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        t, o = r["truth"], r["outcome"]
        what = ", ".join(t["hidden"]) or t["sensor"].get("kind", "-")
        su = t["setup"]
        setup = f"{t['chambers']}ch/{t['lobes']}l, speed {su['speed']}, fit {'+'.join(su['channels'])}"
        rungs = "; ".join(f"{x['verdict_kind']}({','.join(x['effects'])})" + _mark(x) for x in r["loop"]["rungs"])
        lines.append(
            f"| {t['campaign']} | {t['class']}: {what} | {t['effect_size']:.2f} | {setup} | {rungs or r['error']} | {o['final']} | {'yes' if o['right'] else 'NO'} |"
        )
    return "\n".join(lines) + "\n"


def _mark(rung: dict) -> str:
    """``+`` added, ``+?`` added on trial and confirmed, ``+-`` added on trial and undone (or undone)."""
    if "added" not in rung:
        return ""
    if "undone" in rung:
        return "+-"
    return "+?" if rung.get("trial") else "+"


def summarize(results: list[dict], seed: int, workers: int, wall: float) -> dict:
    import numpy as np

    gen = [r["timing"]["generate_s"] for r in results]
    loop = [r["timing"]["loop_s"] for r in results]
    cpu = [r["timing"]["loop_cpu_s"] for r in results]
    return {
        "seed": seed,
        "workers": workers,
        "n": len(results),
        "detection_limit": DETECTION_LIMIT,
        "confusion": confusion(results),
        "targets": targets(results),
        "timing": {
            "wall_s": wall,
            "generate_median_s": float(np.median(gen)),
            "loop_median_s": float(np.median(loop)),
            "loop_cpu_median_s": float(np.median(cpu)),
            "loop_max_s": float(np.max(loop)),
            "load_average": os.getloadavg(),
        },
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=60, help="number of campaigns (default 60)")
    ap.add_argument("--seed", type=int, default=11, help="generator seed (default 11)")
    ap.add_argument("--out", type=Path, default=Path("bench/blind/results"), help="where results.json/.md go")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--first", type=int, default=0, help="first campaign index (default 0)")
    ap.add_argument(
        "--only",
        type=lambda s: [int(x) for x in s.split(",") if x.strip()],
        default=None,
        help="only these campaign indices, comma-separated (e.g. 14,21,22: iterate on failing campaigns)",
    )
    ap.add_argument("--keep", action="store_true", help="keep the campaign folders (under OUT/scratch)")
    ap.add_argument("--summarize", action="store_true", help="only rebuild results.json/.md from OUT/campaigns.jsonl")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    if a.summarize:
        return _summarize_log(a)
    scratch = a.out / "scratch" if a.keep else Path(tempfile.mkdtemp(prefix="blind-"))
    # campaigns run in a spread order (7 i mod n: 7 is prime to 60), so that a run stopped early
    # still covers every truth class; the results are reported by index
    order = a.only or (
        [a.first + (7 * k) % a.n for k in range(a.n)] if math.gcd(7, a.n) == 1 else list(range(a.first, a.first + a.n))
    )
    jobs = [(a.seed, i, str(scratch), a.keep) for i in order]
    t0 = time.perf_counter()
    results = []
    log = (a.out / "campaigns.jsonl").open("w")
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        for res in ex.map(run_one, jobs):
            log.write(json.dumps(res, default=str) + "\n")
            log.flush()
            o = res["outcome"]
            print(
                f"{res['truth']['campaign']} {row_label(res['truth'])}: {o['first']} -> {o['final']} added {o['added']} {'ok' if o['right'] else 'WRONG'}",
                flush=True,
            )
            results.append(res)
    wall = time.perf_counter() - t0
    log.close()
    if not a.keep:
        shutil.rmtree(scratch, ignore_errors=True)
    _write(a.out, sorted(results, key=lambda r: r["truth"]["campaign"]), a.seed, a.workers, wall)
    return 0


def _write(out: Path, results: list[dict], seed: int, workers: int, wall: float | None) -> None:
    summary = summarize(results, seed, workers, wall if wall is not None else math.nan)
    (out / "results.json").write_text(json.dumps({"summary": summary, "campaigns": results}, indent=1, default=str))
    (out / "results.md").write_text(markdown(results, summary))
    print(json.dumps(summary["targets"], indent=1))


def _summarize_log(a) -> int:
    """Results of the campaigns finished so far (a run stopped early), from OUT/campaigns.jsonl."""
    lines = (a.out / "campaigns.jsonl").read_text().splitlines()
    results = sorted((json.loads(x) for x in lines if x.strip()), key=lambda r: r["truth"]["campaign"])
    for r in results:  # scored again: the scoring may be newer than the log
        r["outcome"] = outcome(r["truth"], r["loop"])
    _write(a.out, results, a.seed, a.workers, None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
