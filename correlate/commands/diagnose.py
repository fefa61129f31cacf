"""``correlate diagnose CAMPAIGN``: which physical effect is the model missing?"""

from __future__ import annotations

from correlate.commands._arguments import add_fit_arguments

NAME = "diagnose"
HELP = "rank the library effects the current model lacks (score test, refits, verdict)"
DESCRIPTION = """Calibrate the campaign's current model, screen every library effect it lacks
with the score test (projected on what recalibration can absorb), refit the top
candidates and say which effect is missing, with its evidence and a physical
explanation, or that no missing effect is found at this noise level.

Example:
  correlate diagnose test_data/hidden_heat_loss --free config.bags.bag.pressure
"""


def add_arguments(p):
    p.add_argument("campaign", help="campaign folder or manifest")
    add_fit_arguments(
        p,
        free_help="current-model parameter that recalibration may move (repeat)",
        channel_help="use only these channels",
    )


def run(args) -> dict:
    from correlate.api import diagnose_campaign
    from correlate.commands._progress import StderrProgress

    return diagnose_campaign(
        args.campaign,
        free=args.free,
        channels=args.channels,
        store=args.store,
        stride=args.stride,
        progress=StderrProgress(),
    )


def render(result: dict) -> str:
    return result["report"]
