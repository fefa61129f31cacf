"""``correlate pathfinder``: calibrate on one Pathfinder table's test column, predict another."""

from __future__ import annotations

NAME = "pathfinder"
HELP = "fit the model to a Pathfinder table's test column (scalars) and predict another table"
DESCRIPTION = """Calibrate the baseline model on the TEST column of one of the Mars Pathfinder
Tables 1-4 (real drop-test results, scalars only: rebound, peak acceleration,
stroke, pressures, tendon forces), predict another table, and print the errors
against the test column beside the paper's own analysis column, row by row.

Examples:
  correlate pathfinder --fit 1 --predict 2      # 0.38 scale: flat -> oblique
  correlate pathfinder --fit 3 --predict 4      # flight system: bottom bag -> side bag
  correlate pathfinder --all                    # the four cross-validations (1->2, 2->1, 3->4, 4->3):
                                                # the tables of docs/pathfinder_calibration.md
  correlate pathfinder --loop 4                 # the workbench's loop on Table 4: calibrate, failure map,
                                                # diagnose, add the effect named, recalibrate
"""


def add_arguments(p):
    p.add_argument("--fit", type=int, default=1, choices=(1, 2, 3, 4), help="table to fit (default 1)")
    p.add_argument("--predict", type=int, default=2, choices=(1, 2, 3, 4), help="table to predict (default 2)")
    p.add_argument(
        "--free",
        action="append",
        metavar="PARAM",
        help="free parameter (repeat; default correlate.calibrate.tables.FREE less the parameters the "
        "fitted table cannot identify, correlate.calibrate.tables.HELD)",
    )
    p.add_argument(
        "--all",
        action="store_true",
        help="run the four cross-validations (T1->T2, T2->T1, T3->T4, T4->T3) and print every table",
    )
    p.add_argument(
        "--loop",
        type=int,
        choices=(1, 2, 3, 4),
        metavar="TABLE",
        help="run the loop on one table: calibrate the model without the loop's effects, failure map, "
        "diagnose, add the effect the diagnosis names and recalibrate",
    )
    p.add_argument("--max-nfev", type=int, default=40, help="most model evaluations of the fit")
    p.add_argument(
        "--tables",
        metavar="CSV",
        help="the tables file (default: the packaged Tables 1-4, correlate/published/pathfinder_tables.csv)",
    )


def run(args) -> dict:
    from correlate.calibrate.tables import cross_validation, pathfinder_report

    if args.all:
        return cross_validation(max_nfev=args.max_nfev, path=args.tables)
    if args.loop is not None:
        return table_loop(args.loop, max_nfev=args.max_nfev, path=args.tables)
    return pathfinder_report(args.fit, args.predict, free=args.free, max_nfev=args.max_nfev, path=args.tables)


def render(result: dict) -> str:
    from correlate.calibrate.tables import render_cross_validation, render_report

    if "summary" in result:
        return render_cross_validation(result)
    if "loop_table" in result:
        return render_loop(result)
    return render_report(result)


def _model_of(free) -> object:
    """The baseline model with every effect a free parameter names (as the table problem simulates it)."""
    from correlate.sim import Model

    model = Model.named("pathfinder-baseline")
    for name in free:
        effect = name.partition(".")[0]
        if not name.startswith("config.") and not model.has(effect):
            model = model.with_effect(effect)
    return model


def table_loop(table: int, *, max_nfev: int | None = 40, path=None) -> dict:
    """The workbench's loop on one Pathfinder table's test column (scalar rows).

    The steps of ``Study.run_loop`` on a campaign, driven on the table's ``FitProblem`` (a table is scalar
    rows, not a campaign of recorded runs): calibrate the model without the effects the loop added
    (:data:`correlate.calibrate.tables.LOOP_ADDED`), the failure map of the calibrated rows, the diagnosis
    over every library effect the model lacks, and, for a ``missing_effect`` verdict, the effect added
    with its parameters free and the table recalibrated.

    Returns
    -------
    dict (JSON-serialisable)
        ``loop_table``, ``model`` (effects before the loop), ``free``, ``before`` and ``after``
        (weighted SSE, MAE [%] of the counted rows, fitted values), ``failure_map`` (cells, worst
        first, and its text), ``diagnosis`` (kind, verdict, explanation, accepted effect, refits),
        ``added`` (the effect, or None), ``wall_time_s``.
    """
    import time
    import warnings

    from correlate.calibrate.calibration import calibrate
    from correlate.calibrate.failure_map import failure_map
    from correlate.calibrate.simulator import effect_candidates
    from correlate.calibrate.tables import LOOP_ADDED, _mae, _rows, default_free, table_problem
    from correlate.diagnose.diagnosis import diagnose
    from correlate.errors import CorrelateWarning

    t0 = time.perf_counter()
    free = [k for k in default_free(table) if k not in LOOP_ADDED]
    model = _model_of(free)
    prob = table_problem(table, free=free, path=path, without=LOOP_ADDED)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrelateWarning)  # a fit stopped at max_nfev: its best values
        res = calibrate(prob, max_nfev=max_nfev, scores=False)
        fmap = failure_map(prob, res.runs_after)
        diag = diagnose(prob.with_values(res.values), res, effect_candidates(model))
        rid = prob.run_ids[0]
        before = _summary(table, prob.sse(res.values), res.values, res.runs_after[rid], path, _rows, _mae)
        after, added = None, None
        if diag.kind == "missing_effect" and diag.accepted:
            added = diag.accepted
            new_free = free + [k for k in default_free(table) if k.partition(".")[0] == added]
            start = {**res.values, **next(r.fitted for r in diag.refits if r.name == added)}
            prob2 = table_problem(table, free=new_free, start=start, path=path)
            res2 = calibrate(prob2, max_nfev=max_nfev, scores=False)
            after = _summary(table, prob2.sse(res2.values), res2.values, res2.runs_after[rid], path, _rows, _mae)
    return {
        "loop_table": table,
        "model": [cls.name for cls, _ in model.effects],
        "free": free,
        "before": before,
        "failure_map": {"cells": fmap.to_dict()["cells"], "text": fmap.text()},
        "diagnosis": {
            "kind": diag.kind,
            "verdict": diag.verdict,
            "explanation": diag.explanation,
            "accepted": diag.accepted,
            "refits": [
                {"name": r.name, "drop_fraction": r.drop_fraction, "delta_bic": r.delta_bic, "accepted": r.accepted}
                for r in diag.refits
            ],
        },
        "added": added,
        "after": after,
        "wall_time_s": time.perf_counter() - t0,
    }


def _summary(table, sse, values, run, path, rows_of, mae_of) -> dict:
    rows = rows_of(table, {"model": run}, path)
    return {"sse": float(sse), "mae_pct": mae_of(rows, "model"), "values": {k: float(v) for k, v in values.items()}}


def render_loop(result: dict) -> str:
    """Text of a :func:`table_loop` result: each step and its figures."""
    d = result["diagnosis"]
    lines = [
        f"Loop on Table {result['loop_table']}; model: {', '.join(result['model'])}; free: {', '.join(result['free'])}",
        f"1. calibrated: weighted SSE {result['before']['sse']:.4g}, MAE {result['before']['mae_pct']:.1f} %",
        "2. " + result["failure_map"]["text"].replace("\n", "\n   "),
        f"3. diagnosis: {d['kind']}: {d['verdict']}",
        "   " + d["explanation"],
    ]
    for r in d["refits"]:
        lines.append(
            f"   refit {r['name']}: error -{100 * r['drop_fraction']:.0f} %, dBIC {r['delta_bic']:.1f}, "
            f"{'accepted' if r['accepted'] else 'not accepted'}"
        )
    if result["added"]:
        a = result["after"]
        fitted = ", ".join(f"{k} = {v:.4g}" for k, v in a["values"].items() if k.startswith(result["added"]))
        lines.append(
            f"4. added {result['added']} ({fitted}) and recalibrated: weighted SSE {a['sse']:.4g}, "
            f"MAE {a['mae_pct']:.1f} %"
        )
    else:
        lines.append("4. nothing added")
    return "\n".join(lines)
