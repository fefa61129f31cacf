"""``correlate discover CAMPAIGN``: find the term the model lacks from the data (docs/discovery.md)."""

from __future__ import annotations

NAME = "discover"
HELP = "discover the missing term from the balances' residuals; --add makes it an effect and recalibrates"
DESCRIPTION = """Reconstruct each fit run's state from its measurements and the calibrated model,
take the residual of the force and energy balances, and regress it sparsely on a
library of candidate terms (contact area, penetration, its rate, pressure, gauge
pressure, gas-wall temperature difference, their products), the threshold chosen
by leave-one-run-out cross-validation.  Prints the terms found with coefficients,
uncertainties, shares and their physical reading, or that the missing physics is
not expressible in the library of terms.

Examples:
  correlate discover test_data/hidden_heat_loss
  correlate discover CAMPAIGN --term "force: dp*A*h**2" --add
"""


def add_arguments(p):
    p.add_argument("campaign", help="campaign folder or manifest")
    p.add_argument(
        "--term",
        action="append",
        default=[],
        dest="terms",
        metavar="KIND: EXPR",
        help="extra candidate term, kind force, heat or flow (repeat), e.g. 'force: dp*A*h/R'",
    )
    p.add_argument("--add", action="store_true", help="make what is found an effect, recalibrate, add a ladder step")
    p.add_argument("--name", help="name of the effect made with --add (default: discovered_<kinds>_<hash>)")
    p.add_argument("--store", help="store file (default: the campaign's store)")


def run(args) -> dict:
    from correlate.api import discover_campaign
    from correlate.commands._progress import StderrProgress

    return discover_campaign(
        args.campaign, terms=args.terms, add=args.add, name=args.name, store=args.store, progress=StderrProgress()
    )


def render(result: dict) -> str:
    return result["report"]
