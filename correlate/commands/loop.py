"""``correlate loop CAMPAIGN``: diagnose, add what is missing, recalibrate, repeat, until nothing more is found."""

from __future__ import annotations

NAME = "loop"
HELP = "run the whole loop: diagnose, add the missing effect, recalibrate, repeat until the diagnosis finds nothing"
DESCRIPTION = """Run the correlation loop on a campaign as an engineer would: calibrate the
baseline (when the ladder is empty), diagnose, add the effect the diagnosis
names, recalibrate, and diagnose again.  It stops when nothing more is missing,
when the diagnosis cannot tell two effects apart, when the best candidate only
partly explains the misfit, when the misfit is outside the library, when a rung makes the held-out runs (role validate) worse (that rung is
undone), or after --max-rungs rungs.  Every rung is recorded in the ladder.

Example:
  correlate loop test_data/hidden_heat_loss --max-rungs 3
"""


def add_arguments(p):
    p.add_argument("campaign", help="campaign folder or manifest")
    p.add_argument("--max-rungs", type=int, default=4, help="most effects to add (default 4)")
    p.add_argument("--store", help="store file (default: the campaign's store)")


def run(args) -> dict:
    from correlate.commands._progress import StderrProgress
    from correlate.errors import ParameterError
    from correlate.study import Study

    if args.max_rungs < 1:
        raise ParameterError(
            f"--max-rungs {args.max_rungs} is below 1", field="option '--max-rungs'", expected="1 or more"
        )
    result = Study.open(args.campaign, store=args.store).run_loop(max_rungs=args.max_rungs, progress=StderrProgress())
    return {**result.to_dict(), "report": str(result)}


def render(result: dict) -> str:
    return result["report"]
