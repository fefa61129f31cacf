"""``correlate add-effect CAMPAIGN EFFECT``: add an effect, recalibrate, add a ladder step."""

from __future__ import annotations

from correlate.commands._arguments import add_fit_arguments

NAME = "add-effect"
HELP = "add a library effect to the current model, recalibrate with its parameters free, add a ladder step"
DESCRIPTION = """Add a library effect (see `correlate diagnose`) to the campaign's current model,
recalibrate with the effect's parameters and the given parameters free, and
record the result as the next step of the model ladder.

Example:
  correlate add-effect test_data/hidden_heat_loss heat_loss --free config.vents.vent.cd
"""


def add_arguments(p):
    p.add_argument("campaign", help="campaign folder or manifest")
    p.add_argument("effect", help="library effect name, e.g. heat_loss")
    add_fit_arguments(p, free_help="further parameter to fit (repeat)")


def run(args) -> dict:
    from correlate.api import add_effect
    from correlate.commands._progress import StderrProgress

    return add_effect(
        args.campaign,
        args.effect,
        free=args.free,
        channels=args.channels,
        store=args.store,
        stride=args.stride,
        progress=StderrProgress(),
    )


def render(result: dict) -> str:
    return result["report"] + f"\n\nrecorded as ladder step {result['ladder_step']}"
