"""``correlate calibrate CAMPAIGN``: calibrate the current model on a campaign."""

from __future__ import annotations

from correlate.commands._arguments import add_fit_arguments

NAME = "calibrate"
HELP = "calibrate the campaign's current model (free parameters by name) and add a ladder step"
DESCRIPTION = """Fit the chosen parameters of the campaign's current model (the last ladder step,
or the named model for the first step) to every run of the campaign, print the
calibration report (values, standard errors, correlations, identifiability) and
record the result as a step of the campaign's model ladder.

Example:
  correlate calibrate test_data/hidden_heat_loss --free config.vents.vent.cd --free config.vents.vent.area
"""


def add_arguments(p):
    p.add_argument("campaign", help="campaign folder or manifest")
    add_fit_arguments(
        p,
        free_help="parameter to fit (repeat); effect parameters as effect.param, configuration ones as config.*",
    )
    p.add_argument("--model", help="model name for the first ladder step (default: the campaign's model)")
    p.add_argument("--label", help="label of the ladder step")


def run(args) -> dict:
    from correlate.api import calibrate_campaign
    from correlate.commands._progress import StderrProgress

    return calibrate_campaign(
        args.campaign,
        free=args.free,
        model=args.model,
        channels=args.channels,
        store=args.store,
        stride=args.stride,
        label=args.label,
        progress=StderrProgress(),
    )


def render(result: dict) -> str:
    return result["report"] + f"\n\nrecorded as ladder step {result['ladder_step']}"
