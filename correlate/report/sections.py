"""The sections of the correlation report, each gathered from the workbench's API.

:class:`Context` holds the campaign and computes, once and on demand, what
several sections share (the measured runs, the reduced runs, the model runs,
the comparisons).  Every section function takes the context and returns a
:class:`~correlate.report.builder.Section`; when the API it needs is missing
(:class:`~correlate.report.content.NotAvailable`) the section is returned
marked unavailable with the reason, and the report says so.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import itertools
import json
from collections.abc import Callable
from typing import Any

from markupsafe import Markup

from .. import plots
from ..campaign import Campaign
from ..data import Channel, Run
from ..errors import CorrelateError
from ..study import Study
from . import content
from .analysis import StudyView
from .content import NotAvailable, Section, table_from_frame, table_from_rows


@dataclasses.dataclass
class Context:
    """The study a report shows, what its sections share, and the report's own options.

    Attributes
    ----------
    study : Study
    window : (float, float), optional
        Time window [s] of the figures.
    diagnosis : dict, optional
        A diagnosis already made (:meth:`DiagnosisResult.to_dict`); default: diagnose the current model.
    """

    study: Study
    window: tuple[float, float] | None = None
    diagnosis: dict | None = None

    @property
    def campaign(self) -> Campaign | None:
        return self.study.campaign

    @property
    def reduction_settings(self) -> dict[str, Any]:
        if self.campaign is not None:
            return self.campaign.reduction_settings
        return self.study.reduction.to_dict()

    @property
    def measured(self) -> list[Run]:
        return self.study.raw_runs

    @property
    def reduced(self) -> list[Run]:
        return list(self.study.measured.values())

    @functools.cached_property
    def features(self) -> dict[str, Any]:
        return content.features(self.reduced)

    @functools.cached_property
    def analysis(self) -> StudyView:
        return StudyView(self.study)

    @functools.cached_property
    def diagnosed(self) -> tuple[dict | None, str | None]:
        """``(diagnosis, reason)``: the diagnosis every section shows (given, else the one kept for
        this exact state by an earlier ``diagnose``, else made once here),
        or None and the one-line reason it cannot be made (no campaign, nothing free ...)."""
        if self.diagnosis is not None:
            return self.diagnosis, None
        try:
            return self.analysis.diagnosis(reuse=True), None
        except NotAvailable as exc:
            return None, f"Not available yet: {exc.reason}."
        except CorrelateError as exc:
            return None, f"Not available for this campaign: {exc.message}"

    def runs_for_display(self) -> list[Run]:
        return self.reduced


def _section(key: str, title: str, *, loop: bool = False, page: bool = False):
    """Decorator: build a Section, turning NotAvailable into an unavailable section.

    ``loop`` sections (diagnosis, ladder) also turn a user error of the calibrate / diagnose
    loop (a campaign without a [model] table, nothing free to fit ...) into an unavailable
    section with the one-line message, so the rest of the report is still written.
    """

    def wrap(fn: Callable[[Context, Any], None]):
        @functools.wraps(fn)
        def inner(ctx: Context):
            sec = Section(key, title, page=page)
            try:
                fn(ctx, sec)
            except NotAvailable as exc:
                return Section(key, title, available=False, reason=f"Not available yet: {exc.reason}.", page=page)
            except CorrelateError as exc:
                if not loop:
                    raise
                return Section(
                    key, title, available=False, reason=f"Not available for this campaign: {exc.message}", page=page
                )
            return sec

        inner.key = key
        inner.title = title
        return inner

    return wrap


_FIGURE_IDS = itertools.count(1)

#: Characters written as JSON escapes inside a figure's script element: none can end the element
#: or start markup, whatever a channel name holds.
_JSON_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026"}


def figure_json(fig) -> str:
    """A figure's ``{"data", "layout"}`` JSON, safe inside a ``<script type="application/json">``,
    without its template (the report's loader applies the one default template to every figure)."""
    spec = json.loads(fig.to_json(validate=False, pretty=False, engine="json"))
    # the default template (8 kB) is embedded once in the page (builder.figure_template), not per figure
    spec.get("layout", {}).pop("template", None)
    text = json.dumps(spec, separators=(",", ":"), allow_nan=False)
    for ch, esc in _JSON_ESCAPES.items():
        text = text.replace(ch, esc)
    return text


def figure(fig) -> Markup:
    """A plotly figure as a report div and its JSON; the report's loader draws it once plotly.js is
    decompressed (names were escaped in plots, the JSON here)."""
    div = f"fig-{next(_FIGURE_IDS)}"
    return Markup(
        f'<div class="figure-plot" id="{div}"></div>'
        f'<script type="application/json" id="{div}-json">{figure_json(fig)}</script>'
    )


# --- sections --------------------------------------------------------------------
@_section("summary", "Summary and verdict")
def summary(ctx: Context, sec) -> None:
    camp = ctx.campaign
    facts = {}
    if camp is not None:
        facts["campaign"] = camp.name
        if camp.manifest.campaign.description:
            facts["description"] = camp.manifest.campaign.description
        if camp.manifest.campaign.laboratory:
            facts["laboratory"] = camp.manifest.campaign.laboratory
    runs = ctx.measured
    facts["runs"] = ", ".join(r.id for r in runs)
    facts["channels"] = str(sum(len(r) for r in runs))
    sec.add("keyvalue", facts)
    diag, why = ctx.diagnosed
    try:
        verdict = ctx.analysis.verdict(diag)
    except NotAvailable as exc:
        sec.add("note", f"Verdict not available: {exc.reason}.")
    else:
        sec.add("verdict", verdict)
        if diag is None and why:
            sec.add("note", f"Diagnosis: {why}")
    scope = ctx.analysis.error_scope()
    error = ctx.analysis.current_error()
    if scope is not None:
        now = f"current error {error:.4g} (ladder step {ctx.analysis.ladder_steps()[-1]['index']}); " if error else ""
        sec.add("note", now + scope["text"] + ".")


@_section("test_matrix", "Test matrix", page=True)
def test_matrix(ctx: Context, sec) -> None:
    rows = content.test_matrix(ctx.campaign, ctx.reduced)
    keys = list(dict.fromkeys(k for r in rows for k in r["conditions"]))
    sec.add(
        "text",
        "Every run with its role (fit: calibrated on; validate: held out and predicted), its "
        "configuration, the test conditions the manifest sets (configuration overrides, SI units) "
        "and its description.",
    )
    sec.add(
        "table",
        table_from_rows(
            ["run", "role", "configuration", *[content.with_unit(k) for k in keys], "description"],
            [
                [r["id"], r["role"], r["configuration"], *[r["conditions"].get(k) for k in keys], r["description"]]
                for r in rows
            ],
        ),
        "Runs and test conditions",
    )
    scalars = [[r["id"], *s] for r in rows for s in r["scalars"]]
    if scalars:
        sec.add(
            "table",
            table_from_rows(["run", "scalar", "value", "unit", "uncertainty", "source"], scalars),
            "Measured scalars and their sources",
        )


@_section("provenance", "Configuration and data provenance")
def provenance(ctx: Context, sec) -> None:
    # the reduced runs: their metadata holds the reduction steps applied (CFC filters, time zero ...)
    prov = content.provenance(ctx.campaign, ctx.reduced, ctx.reduction_settings)
    if prov["campaign"]:
        sec.add("keyvalue", {k: v for k, v in prov["campaign"].items() if v}, "Campaign")
    sec.add(
        "table",
        table_from_rows(
            ["run", "file", "size [bytes]", "sha256"],
            [[f["run"], f["path"], f["size"], f["sha256"]] for f in prov["files"]],
        ),
        "Files (SHA-256 of the bytes read)",
    )
    if prov["runs"]:
        sec.add(
            "table",
            table_from_rows(
                ["run", "configuration", "role", "channels", "reduction steps"],
                [
                    [r["id"], r["configuration"], r["role"], r["channels"], _steps_text(r["pipeline"])]
                    for r in prov["runs"]
                ],
            ),
            "Runs",
        )
    red = prov["reduction"]
    sec.add(
        "keyvalue",
        {str(k): _plain(v) for k, v in red.items()} if red else {"(none)": "manifest gives no settings"},
        "Reduction settings",
    )
    if prov["tolerances"]:
        sec.add("keyvalue", {k: _plain(v) for k, v in prov["tolerances"].items()}, "Tolerances")
    if prov["model"]:
        sec.add("keyvalue", {k: _plain(v) for k, v in prov["model"].items()}, "Model settings (manifest)")
    sec.add("keyvalue", prov["software"], "Software versions")


@_section("channels", "Channels")
def channels(ctx: Context, sec) -> None:
    runs = ctx.runs_for_display()
    for run in runs:
        headings, rows = Channel.summary_table(content.channel_rows(run))
        sec.add(
            "table",
            table_from_rows(headings, rows),
            f"Run {run.id}",
        )
        for q in dict.fromkeys(c.quantity for c in run):
            sec.add(
                "figure",
                figure(
                    plots.channels_figure(
                        [c for c in run if c.quantity == q], title=f"{run.id}: {q}", window=ctx.window
                    )
                ),
            )


@_section("reduction", "Reduction and drop-test features")
def reduction(ctx: Context, sec) -> None:
    feats = ctx.features
    headers, rows = content.features_rows(feats)
    sec.add("text", "Features of every reduced run (correlate.reduce.drop_features), in display units.")
    sec.add("table", table_from_rows(headers, rows), "Drop-test features")
    pipelines = {r.id: r.meta.get("pipeline", []) for r in ctx.reduced}
    for rid, steps in pipelines.items():
        if steps:
            sec.add("list", [_step_text(s) for s in steps], f"Reduction steps of {rid}")


@_section("comparison", "Comparison tables (Tables 1-4 style)")
def comparison(ctx: Context, sec) -> None:
    an = ctx.analysis
    sec.add(
        "text",
        "Test and analysis values of every response (display units), delta = analysis - test, "
        "and the tolerance; green within tolerance, red outside (correlate.metrics.compare).",
    )
    if not ctx.study.simulated_given:
        sec.add(
            "note",
            "Analysis = the " + _current_model_text(ctx) + ", simulated with each run's overrides "
            "and the step's fitted configuration values.",
        )
    for run_id, cmp_ in an.comparisons().items():
        frame, css = an.comparison_frame(cmp_)
        sec.add("table", table_from_frame(frame, css=css), f"Run {run_id}: test against model")
        if cmp_.missing:
            sec.add("note", "Not compared: " + "; ".join(f"{k} ({v})" for k, v in cmp_.missing.items()))
    for run_id, why in an.sim_errors.items():
        sec.add("note", f"Run {run_id} has no model run: {why}")


@_section("overlays", "Overlays and residuals")
def overlays(ctx: Context, sec) -> None:
    an = ctx.analysis
    pairs = {k: v for k, v in an.pairs().items() if v[1] is not None}
    if not pairs:
        raise an._no_model_runs()
    for run_id, (measured, simulated) in pairs.items():
        for ch in measured:
            sim = simulated.get(ch.name) if simulated is not None else None
            sec.add("figure", figure(plots.overlay_figure(ch, sim, title=f"{run_id}: {ch.name}", window=ctx.window)))


@_section("scores", "Time-history scores and grades")
def scores(ctx: Context, sec) -> None:
    an = ctx.analysis
    frame, css = an.scores_frame()
    sec.add(
        "text",
        "Whole-window time-history scores (correlate.metrics.score_matrix): ISO/TS 18571 rating "
        "with its grade (excellent > 0.94, good > 0.80, fair > 0.58, else poor), CORA, "
        "Sprague-Geers, Russell, normalised RMS error and peak error.",
    )
    sec.add("table", table_from_frame(frame, css=css), "Scores per run and channel")


@_section("failure_map", "Failure map")
def failure_map(ctx: Context, sec) -> None:
    an = ctx.analysis
    matrix, metric = an.failure_matrix()
    sec.add("text", f"{metric} for every run, channel and phase of the impact: red is where the model fails.")
    sec.add("figure", figure(plots.failure_map_figure(matrix, metric=metric)))


def _current_model_text(ctx: Context) -> str:
    an = ctx.analysis
    try:
        steps = an.ladder_steps()
    except NotAvailable:
        steps = []
    model = an.model
    name = model.name if model is not None else "each configuration's own baseline"
    if steps:
        return f"current model: {name} (ladder step {steps[-1]['index']}: {steps[-1]['label']})"
    return f"current model: {name} (no ladder step yet: the manifest's starting model)"


@_section("diagnosis", "Diagnosis: which effect is missing", loop=True)
def diagnosis(ctx: Context, sec) -> None:
    an = ctx.analysis
    result, why = ctx.diagnosed
    if result is None:
        sec.available, sec.reason = False, why
        return
    sec.add(
        "text",
        "Diagnosis of the " + _current_model_text(ctx) + ", recalibrated on the fit runs "
        "(correlate.study.Study.diagnose): score test of every library effect the model "
        "lacks, refits of the best, verdict.",
    )
    for block in an.diagnosis_blocks(result):
        sec.add(*block)
    for block in an.misfit_blocks(result):
        sec.add(*block)
    top = an.top_candidate(result)
    cand = next((r for r in an.ranking(result) if r["effect"] == top and r["admissible"]), None)
    if cand is not None and an.model is not None and not an.model.has(top):
        for rid, meas, now, with_ in an.candidate_changes(cand):
            step = ", ".join(f"{k} = {v:.4g}" for k, v in cand["step"].items())
            sec.add(
                "figure",
                figure(
                    plots.candidate_figure(
                        meas,
                        now,
                        with_,
                        candidate_label=f"+ {top} ({step})",
                        title=f"{rid}: {meas.name} with {top}",
                        window=ctx.window,
                    )
                ),
            )


@_section("ladder", "Ladder of models", loop=True)
def ladder(ctx: Context, sec) -> None:
    an = ctx.analysis
    steps = an.ladder_steps()
    sec.add(
        "text",
        "Every model tried on the campaign (correlate.study.Study; ladder.json next to the "
        "store), oldest first; error = weighted SSE of the fit runs after the step's calibration, "
        "validation = the same for the held-out runs (role validate), predicted.",
    )
    sec.add("figure", figure(plots.ladder_figure(steps, error_key="error", error_label="weighted SSE", log=True)))
    sec.add(
        "table",
        table_from_rows(
            ["step", "model", "effects", "weighted SSE", "mean ISO rating", "validation SSE"],
            [
                [s["index"], s["label"], "+".join(s["effects"]) or "-", s["error"], s.get("iso"), s.get("validation")]
                for s in steps
            ],
        ),
        "Steps",
    )
    found = an.discovered_terms()
    if found:
        sec.add(
            "table",
            table_from_rows(["effect", "balance", "term", "coefficient", "unit"], found),
            "Terms discovered from the data (in the current model)",
        )


@_section("parameters", "Parameters with uncertainties")
def parameters(ctx: Context, sec) -> None:
    an = ctx.analysis
    sec.add("table", an.parameters_table(), "Fitted parameters of the current step")
    with contextlib.suppress(NotAvailable):
        sec.add("table", an.model_parameters_table(), "Parameters of the current model (units and bounds)")


@_section("signoff", "Sign-off", page=True)
def signoff(ctx: Context, sec) -> None:
    sec.add(
        "text",
        "The verdict above and the numbers of this report were checked against the test data "
        "listed in the provenance section.",
    )
    sec.add("signoff", ["prepared by", "checked by", "approved by"])


SECTIONS = [
    summary,
    test_matrix,
    provenance,
    channels,
    reduction,
    comparison,
    overlays,
    scores,
    failure_map,
    diagnosis,
    ladder,
    parameters,
    signoff,
]


def all_sections(ctx: Context):
    return [fn(ctx) for fn in SECTIONS]


def _plain(v) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{k} = {_plain(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple)):
        return ", ".join(_plain(x) for x in v)
    return content.fmt(v) if isinstance(v, float) else str(v)


def _steps_text(steps) -> str:
    """The reduction steps of a run, by name ("cfc_filter, set_time_zero, remove_bias"), or "none"."""
    names = [str(s.get("step") or s.get("name") or s) if isinstance(s, dict) else str(s) for s in steps or []]
    return f"{len(names)}: " + ", ".join(names) if names else "none"


def _step_text(step) -> str:
    if isinstance(step, dict):
        name = step.get("step") or step.get("name") or step.get("op") or ""
        rest = {k: v for k, v in step.items() if k not in ("step", "name", "op")}
        return f"{name}: {_plain(rest)}" if rest else str(name)
    return str(step)
