"""Build the self-contained HTML correlation report of a campaign.

The report is one HTML file that opens offline: plotly.js is embedded once,
gzip-compressed and base64-encoded (:func:`plotly_bundle`), and decompressed in
the page by the browser's ``DecompressionStream``; every figure is a ``<div>``
with its JSON beside it, drawn once plotly.js is loaded, and no file, font or
script is fetched from the network.  It is rendered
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

import base64
import dataclasses
import datetime as _dt
import functools
import gzip
import re
from collections.abc import Mapping, Sequence
from importlib import resources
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


#: The vendored partial bundle (correlate/report/vendor/README.md) and the plotly.js version it is.
PLOTLY_PARTIAL = "plotly-cartesian.min.js.gz"
PLOTLY_PARTIAL_VERSION = "4.1.1"


def plotly_js_version(source: str) -> str | None:
    """The version a plotly.js bundle states in its banner (``plotly.js ... v4.1.1``)."""
    m = re.search(r"plotly\.js[^\n]*? v(\d+\.\d+\.\d+)", source[:400])
    return m.group(1) if m else None


@functools.lru_cache(maxsize=1)
def plotly_bundle() -> dict[str, str]:
    """plotly.js as the report embeds it: gzip-compressed, base64-encoded.

    The vendored cartesian bundle when it is the version the installed plotly package ships
    (every trace type the report draws, a third of the full bundle), else that package's full
    bundle compressed here.

    Returns
    -------
    dict
        ``name``, ``version``, ``base64`` (the gzip bytes), ``bytes`` (uncompressed size).
    """
    import plotly.offline

    full = plotly.offline.get_plotlyjs()
    version = plotly_js_version(full)
    if version == PLOTLY_PARTIAL_VERSION:
        gz = resources.files("correlate.report").joinpath("vendor", PLOTLY_PARTIAL).read_bytes()
        name, size = "plotly.js cartesian (vendored)", len(gzip.decompress(gz))
    else:
        raw = full.encode("utf-8")
        gz, name, size = gzip.compress(raw, 9, mtime=0), "plotly.js (full bundle of the plotly package)", len(raw)
    return {"name": name, "version": version or "", "base64": base64.b64encode(gz).decode("ascii"), "bytes": str(size)}


@functools.lru_cache(maxsize=1)
def figure_template() -> str:
    """The JSON of the plotly template every figure of the report is drawn with (embedded once)."""
    import json

    import plotly.graph_objects as go

    text = json.dumps(json.loads(go.Figure().to_json())["layout"].get("template", {}), separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def render_html(title: str, sections: Sequence[Section], *, generated: str | None = None) -> str:
    """The report as one HTML string (plotly.js embedded once, compressed; :func:`plotly_bundle`)."""
    from markupsafe import Markup

    env = _environment()
    template = env.get_template(TEMPLATE)
    bundle = plotly_bundle()
    return template.render(
        title=title,
        sections=list(sections),
        plotly=bundle,
        plotly_b64=Markup(bundle["base64"]),  # base64: no character that could end the element
        figure_template=Markup(figure_template()),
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
