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
    return pathfinder_report(args.fit, args.predict, free=args.free, max_nfev=args.max_nfev, path=args.tables)


def render(result: dict) -> str:
    from correlate.calibrate.tables import render_cross_validation, render_report

    if "summary" in result:
        return render_cross_validation(result)
    return render_report(result)
