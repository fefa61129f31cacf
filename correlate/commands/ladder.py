"""``correlate ladder CAMPAIGN``: the models tried on a campaign, in order."""

from __future__ import annotations

NAME = "ladder"
HELP = "show (and export) the campaign's ladder of models and their errors"
DESCRIPTION = """Show every model tried on a campaign, in order, with the effect added at each
step and its error, and optionally export it.

Example:
  correlate ladder test_data/hidden_heat_loss --csv ladder.csv
"""


def add_arguments(p):
    p.add_argument("campaign", help="campaign folder or manifest")
    p.add_argument("--store", help="store file (default: the campaign's store)")
    p.add_argument("--csv", dest="export_csv", metavar="FILE", help="export the ladder as CSV")
    p.add_argument("--export-json", dest="export_json", metavar="FILE", help="export the ladder as JSON")


def run(args) -> dict:
    from correlate.api import show_ladder

    return show_ladder(args.campaign, store=args.store, export_csv=args.export_csv, export_json=args.export_json)


def render(result: dict) -> str:
    return result["report"]
