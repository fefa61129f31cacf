"""Build the self-contained HTML correlation report of a campaign.

The report is one HTML file that opens offline: plotly.js is embedded once
(:func:`plotly.offline.get_plotlyjs`), every figure is a ``<div>`` drawn by
it, and no file, font or script is fetched from the network.  It is rendered
by Jinja2 with autoescaping, so every string that came from a file (a channel
name, a run id, a manifest description) appears as text, never as markup.
It is written atomically: a failure while building leaves an existing report
as it was.

Sections, in order: summary and verdict; configuration and provenance;
channels; reduction (features); comparison tables (Tables 1-4 style);
overlays and residuals; time-history scores and grades; failure map;
diagnosis; ladder of models; parameters with uncertainties.  A section whose
API is not in the workbench yet says so plainly.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..campaign import Campaign
from ..data import Run
from ..errors import InputError
from ..io.atomic import atomic_write_bytes
from ..study import Study
from . import sections as _sections
from .content import Block, NotAvailable, Section

TEMPLATE = "report.html.j2"


@dataclasses.dataclass
class ReportResult:
    """What :func:`build_report` wrote."""

    path: Path
    title: str
    sections: list[Section]
    size: int

    def to_dict(self) -> dict:
        return {
            "report": str(self.path),
            "title": self.title,
            "bytes": self.size,
            "sections": [
                {"key": s.key, "title": s.title, "available": s.available, "reason": s.reason} for s in self.sections
            ],
        }


def _environment():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("correlate.report", "templates"),
        autoescape=True,  # every {{ }} is escaped; only figure divs are marked safe, in sections.py
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return env


def render_html(title: str, sections: Sequence[Section], *, generated: str | None = None) -> str:
    """The report as one HTML string (plotly.js embedded once)."""
    import plotly.offline

    plotly_js = plotly.offline.get_plotlyjs()
    if "</script" in plotly_js.lower():  # would end the script element early
        plotly_js = plotly_js.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")
    from markupsafe import Markup

    env = _environment()
    template = env.get_template(TEMPLATE)
    return template.render(
        title=title,
        sections=list(sections),
        plotly_js=Markup(plotly_js),
        generated=generated or _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
    )


def collect(study: Study, *, diagnosis: Mapping[str, Any] | None = None) -> list[Section]:
    """Gather every section of a study (see :mod:`correlate.report.sections`)."""
    ctx = _sections.Context(study, diagnosis=None if diagnosis is None else dict(diagnosis))
    return _sections.all_sections(ctx)


def build_report(
    source: str | Path | Campaign | Study | None = None,
    output: str | Path | None = None,
    *,
    runs: Sequence[Run] | None = None,
    settings: Mapping[str, Any] | None = None,
    simulated: Mapping[str, Run] | None = None,
    title: str | None = None,
    diagnosis: Mapping[str, Any] | None = None,
) -> ReportResult:
    """Build the HTML report of a study (a campaign, or given runs) and write it atomically.

    Parameters
    ----------
    source : Study, Campaign or path, optional
        The study to report, or a campaign (folder, manifest or loaded) to open as one: its
        runs are read, reduced with the manifest's settings (or ``settings``) and compared
        with the current model.
    output : path
        The HTML file to write.  Its folder must exist.  The file appears only
        once the whole report has been rendered (temporary file, then
        ``os.replace``).
    runs : sequence of Run, optional
        Runs to report instead of a campaign's files.
    settings : mapping, optional
        Reduction settings overriding the manifest's.
    simulated : mapping of run id to Run, optional
        Model runs to compare with (another solver's output); default: each
        run's configuration simulated with the campaign's current model (the last step of its
        ladder of models, with the step's fitted configuration values).
    title : str, optional
    diagnosis : mapping, optional
        A diagnosis already made (:meth:`correlate.study.DiagnosisResult.to_dict`); default: the
        current model is diagnosed afresh for the diagnosis section.

    Returns
    -------
    ReportResult

    Raises
    ------
    CorrelateError
        For any user error in the data; nothing is written then.
    """
    if output is None:
        raise InputError("no output file given", expected="a path such as reports/NAME.html")
    output = Path(output)
    if output.suffix.lower() not in (".html", ".htm"):
        raise InputError("the report must be an .html file", source=output, expected="a path ending in .html")
    if not output.parent.is_dir():
        raise InputError(
            "the folder of the report does not exist",
            source=output.parent,
            expected="an existing folder (create it first)",
        )
    if isinstance(source, Study):
        study = source
    elif source is not None:
        camp = source if isinstance(source, Campaign) else Campaign.load(source)
        study = Study(camp, runs=runs, simulated=simulated, reduction=settings)
    elif runs:
        study = Study.from_runs(runs, simulated=simulated, reduction=settings)
    else:
        raise InputError("nothing to report", expected="a campaign folder or some runs")
    sections = collect(study, diagnosis=diagnosis)
    if title is None:
        title = f"Correlation report: {study.name}" if study.campaign is not None else "Correlation report"
    text = render_html(title, sections)
    atomic_write_bytes(output, text.encode("utf-8"))
    return ReportResult(output, title, sections, len(text.encode("utf-8")))


__all__ = ["Block", "NotAvailable", "ReportResult", "Section", "build_report", "collect", "render_html"]
