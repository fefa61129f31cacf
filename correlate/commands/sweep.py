"""``correlate sweep SPEC``: run or resume a parameter sweep / Monte Carlo envelope."""

from __future__ import annotations

import re
import sys

NAME = "sweep"
HELP = "run (or resume) a sweep of simulations: Monte Carlo envelopes, grids, Sobol/Morris sensitivity"
DESCRIPTION = """Run every sample of a sweep spec (TOML, see docs/sweeps.md) on a local Dask
cluster (default), an existing Dask scheduler (--scheduler) or in this process
(--serial).  Results go to SPEC_NAME.sweep/ beside the spec (or --out), one
Parquet part per finished batch: run the same command again after an
interruption and only the missing samples run.  A failed sample is recorded
with its error; the sweep goes on.

Examples:
  correlate sweep landing.toml
  correlate sweep landing.toml --workers 8 --exceed peak_accel=50g
  correlate sweep landing.toml --scheduler tcp://head:8786
  correlate sweep sobol.toml --sensitivity peak_accel --plot sobol.html
"""


def add_arguments(p):
    p.add_argument("spec", help="sweep spec file (TOML)")
    p.add_argument("--out", help="results folder (default: SPEC_NAME.sweep beside the spec)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="address of a running Dask scheduler (tcp://host:8786)")
    where.add_argument("--serial", action="store_true", help="run in this process, one sample after another")
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=30.0,
        metavar="SECONDS",
        help="how long to wait for the scheduler and its first worker (default 30 s)",
    )
    p.add_argument("--workers", type=int, help="workers of the local Dask cluster (default: CPU count)")
    p.add_argument("--threads-per-worker", type=int, default=1, help="threads per local worker (default 1)")
    p.add_argument("--batch-size", type=int, help="samples per Dask task (default: from the sweep size)")
    p.add_argument("--max-samples", type=int, help="run at most this many of the missing samples")
    p.add_argument("--fresh", action="store_true", help="discard this sweep's stored results and start over")
    p.add_argument("--retry-failed", action="store_true", help="run the stored failed samples again")
    p.add_argument("--no-run", action="store_true", help="do not run anything: analyse the stored results")
    p.add_argument(
        "--sensitivity",
        action="append",
        default=[],
        metavar="OUTPUT",
        help="global sensitivity of OUTPUT (Sobol, Morris or RBD-FAST/PAWN, from the design); repeatable",
    )
    p.add_argument(
        "--exceed",
        action="append",
        default=[],
        metavar="OUTPUT=LIMIT",
        help="probability that OUTPUT exceeds LIMIT (with unit, e.g. peak_accel=50g); repeatable",
    )
    p.add_argument("--plot", metavar="FILE.html", help="write envelope, scatter-matrix and sensitivity figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _parse_limit(text: str, result):
    from correlate.errors import ParameterError
    from correlate.sweep.outputs import column_output
    from correlate.units import QUANTITY_SI, check_unit, to_si

    name, sep, value = text.partition("=")
    if not sep:
        raise ParameterError(f"{text!r} is not OUTPUT=LIMIT", field="option --exceed", expected="e.g. peak_accel=50g")
    name = name.strip()
    if name not in result.outputs:
        raise ParameterError(
            f"the sweep has no output {name!r}", field="option --exceed", expected="one of " + ", ".join(result.outputs)
        )
    m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*", value)
    if not m:
        raise ParameterError(
            f"limit {value!r} is not a number with an optional unit",
            field="option --exceed",
            expected="e.g. 50g, 20kN, 0.3 m",
        )
    number, unit = float(m.group(1)), m.group(2)
    o = column_output(result.spec.outputs, name)
    quantity = o.column_quantity(name) if o is not None else None
    if unit:
        if quantity is not None:
            check_unit(unit, quantity)
        si, _, _ = to_si([number], unit, quantity)
        return name, float(si[0])
    if quantity is not None and QUANTITY_SI[quantity] not in ("1",):
        raise ParameterError(
            f"limit {value!r} of {name!r} has no unit",
            field="option --exceed",
            expected=f"a unit of {quantity}, e.g. {number:g} {QUANTITY_SI[quantity]}",
        )
    return name, number


def run(args) -> dict:
    from correlate.errors import ParameterError
    from correlate.sweep import (
        DaskExecutor,
        SerialExecutor,
        TextProgress,
        exceedance_figure,
        load_spec,
        load_sweep,
        probability_of_exceeding,
        run_sweep,
        scatter_matrix_figure,
        sensitivity,
        sensitivity_figure,
    )
    from correlate.sweep.engine import default_results_path

    for opt in ("workers", "batch_size", "threads_per_worker"):
        v = getattr(args, opt)
        if v is not None and v < 1:
            raise ParameterError(f"{v}", field=f"option --{opt.replace('_', '-')}", expected="at least 1")
    if not args.connect_timeout > 0:
        raise ParameterError(f"{args.connect_timeout}", field="option --connect-timeout", expected="seconds > 0")
    if args.max_samples is not None and args.max_samples < 0:
        raise ParameterError(f"{args.max_samples}", field="option --max-samples", expected="a count >= 0")
    spec = load_spec(args.spec)
    out = args.out or default_results_path(spec)
    if args.no_run:
        result = load_sweep(out)
    else:
        if args.serial:
            executor = SerialExecutor()
        else:
            executor = DaskExecutor(
                args.scheduler,
                n_workers=args.workers,
                threads_per_worker=args.threads_per_worker,
                timeout=args.connect_timeout,
            )
        progress = None if args.no_progress or args.json else TextProgress(sys.stderr)
        result = run_sweep(
            spec,
            out=out,
            executor=executor,
            batch_size=args.batch_size,
            progress=progress,
            fresh=args.fresh,
            retry_failed=args.retry_failed,
            limit=args.max_samples,
        )
    summary = result.summary()
    summary["display"] = _display_stats(result, summary["outputs"])
    summary["exceedance"] = []
    limits = {}
    for text in args.exceed:
        name, limit = _parse_limit(text, result)
        limits[name] = limit
        entry = probability_of_exceeding(result, name, limit)
        entry["limit_text"] = text.partition("=")[2].strip()
        summary["exceedance"].append(entry)
    summary["sensitivity"] = {}
    figures = []
    for name in args.sensitivity:
        idx = sensitivity(result, name)
        summary["sensitivity"][name] = {
            "method": idx.attrs["method"],
            "samples": idx.attrs["samples"],
            "indices": {k: {c: float(v) for c, v in row.items()} for k, row in idx.iterrows()},
        }
        figures.append(sensitivity_figure(idx))
    if args.plot:
        for name in limits or summary["outputs"]:
            figures.insert(0, exceedance_figure(result, name, limits={name: limits[name]} if name in limits else None))
        if result.ok.shape[0] > 1:
            figures.append(scatter_matrix_figure(result))
        summary["plot"] = _write_figures(figures, args.plot)
    return summary


def _display_stats(result, stats: dict) -> dict:
    """Output statistics converted from SI to the unit the plots use (g, kPa ...)."""
    from correlate.sweep.envelope import _column_unit
    from correlate.units import QUANTITY_SI, conversion

    out = {}
    for col, st in stats.items():
        quantity, unit = _column_unit(result, col)
        scale, offset = conversion(QUANTITY_SI[quantity], unit) if quantity and unit else (1.0, 0.0)
        row = {k: v * scale + (0.0 if k == "std" else offset) for k, v in st.items()}
        row["unit"] = unit or (QUANTITY_SI[quantity] if quantity else "")
        out[col] = row
    return out


def _write_figures(figures, path) -> str:
    """All figures in one self-contained HTML page (plotly.js once), written atomically."""
    import html
    import os
    from pathlib import Path

    from correlate.errors import InputError

    path = Path(path)
    parts = []
    for k, fig in enumerate(figures):
        parts.append(fig.to_html(full_html=False, include_plotlyjs=(k == 0), config={"displaylogo": False}))
    text = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
        + html.escape(path.stem)
        + "</title></head><body>"
        + "\n".join(parts)
        + "</body></html>"
    )
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"cannot write the figures: {exc}", source=path) from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return str(path)


def render(r: dict) -> str:
    from correlate.textable import format_table

    lines = [
        f"sweep {r['title']}: {r['samples']} samples ({r['method']}), {r['ok']} ok, {r['failed']} failed, "
        f"{r['missing']} missing; ran {r['ran']} now, {r['skipped']} were stored"
    ]
    if r.get("rate_per_s"):
        lines[0] += f" ({r['rate_per_s']:.1f} runs/s on {r['executor'].get('workers', '?')} workers)"
    lines.append(f"results: {r['path']}")
    rows = [
        [col, st["unit"]] + [st[k] for k in ("mean", "std", "min", "p50", "p99", "max")]
        for col, st in r.get("display", {}).items()
    ]
    if rows:
        lines.append(format_table(["output", "unit", "mean", "std", "min", "median", "p99", "max"], rows))
    for e in r.get("exceedance", []):
        lines.append(
            f"P({e['output']} > {e['limit_text']}) = {e['p_exceed']:.4g}  "
            f"(95 % interval {e['p_low']:.3g} .. {e['p_high']:.3g}; {e['exceed']} of {e['n']})"
        )
    for name, s in r.get("sensitivity", {}).items():
        idx = s["indices"]
        cols = list(next(iter(idx.values())).keys()) if idx else []
        lines.append(f"{s['method']} sensitivity of {name} ({s['samples']} samples):")
        lines.append(format_table(["input"] + cols, [[k] + [v[c] for c in cols] for k, v in idx.items()], digits=3))
    for e in r.get("errors", []):
        lines.append(f"failed ({e['samples']} samples): {e['error']}")
    if r.get("plot"):
        lines.append(f"figures written to {r['plot']}")
    return "\n".join(lines)
