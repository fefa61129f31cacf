"""``correlate compare CAMPAIGN``: test-analysis tables of every run of a campaign."""

from __future__ import annotations

NAME = "compare"
HELP = "print the test-analysis comparison table (velocities, acceleration, stroke, pressures, forces) of every run"
DESCRIPTION = """For every run of a campaign, reduce the measured run, take its simulated run,
and print the comparison table in the order of the paper's Tables 1-4: test
value, analysis value, delta, delta %, tolerance flag (tolerances from the
manifest's [tolerances] table, default 10 %) and the ASME V&V 20
significance, plus the ISO/TS 18571 rating of each shared channel.

The analysis side is the campaign's CURRENT model: the last step of its
ladder of models (after `correlate calibrate` / `add-effect`: the effects
added and every fitted value, configuration values per run included), else
the manifest's [model] base with the runs' overrides.

Example:
  correlate compare test_data/analytic_drop --json
"""


def add_arguments(p):
    p.add_argument("campaign", help="campaign folder (with campaign.toml) or the manifest file")
    p.add_argument("--no-scores", action="store_true", help="tables only, no time-history scores")


def _pairs(path):
    """(study, [(reduced measured run, current model's run)]) of every run."""
    from correlate.errors import ComparisonError
    from correlate.study import Study

    study = Study.open(path)
    measured = list(study.measured.values())
    by_id = current_model_runs(study, measured)
    pairs = []
    for m in measured:
        if m.id not in by_id:
            raise ComparisonError(
                f"no simulated run for run {m.id!r}",
                source=study.campaign.manifest_path,
                field=f"run {m.id!r}",
                expected="a simulated run for every measured run",
            )
        pairs.append((m, by_id[m.id]))
    return study, pairs


def current_model_runs(study, measured) -> dict:
    """Run id -> the run of the study's CURRENT model (:attr:`correlate.study.Study.simulated`: the last
    step of the campaign's ladder, else the manifest's starting model), reduced like the measurements."""
    from correlate.errors import ComparisonError

    for rid in study.run_ids:
        study.campaign.configuration_for(rid)  # a run without configuration: the campaign's own SchemaError
    runs = study.simulated
    if study.sim_errors:
        rid, why = next(iter(study.sim_errors.items()))
        raise ComparisonError(
            f"run {rid!r} cannot be simulated: {why}",
            source=study.campaign.manifest_path,
            field=f"run {rid!r}",
            expected="a configuration the simulator can run",
        )
    return runs


def run(args) -> dict:
    from correlate.metrics import compare

    study, pairs = _pairs(args.campaign)
    tolerances = study.tolerances
    out = []
    for m, s in pairs:
        c = compare(m, s, tolerances, metrics=["iso"], scores=not args.no_scores)
        d = c.to_dict()
        d["text"] = c.to_text()
        d["iso_ratings"] = {ch: by["whole"].values["iso_rating"] for ch, by in c.scores.items()}
        out.append(d)
    return {"campaign": study.name, "runs": out}


def render(result: dict) -> str:
    parts = [f"campaign {result['campaign']}: {len(result['runs'])} runs"]
    for r in result["runs"]:
        parts += ["", r["text"]]
        if r["iso_ratings"]:
            parts.append("ISO/TS 18571 rating: " + ", ".join(f"{k} {v:.3f}" for k, v in r["iso_ratings"].items()))
        for note in r["notes"]:
            parts.append(f"note: {note}")
    return "\n".join(parts)
