"""The automated HTML correlation report (``correlate report CAMPAIGN -o reports/NAME.html``).

:func:`build_report` gathers every section from the workbench's API
(:mod:`correlate.report.sections`), renders them with Jinja2 (autoescaped)
into one self-contained HTML file that opens offline, and writes it
atomically.
"""

from .builder import Block, ReportResult, Section, build_report, collect, render_html
from .content import NotAvailable

__all__ = ["Block", "NotAvailable", "ReportResult", "Section", "build_report", "collect", "render_html"]
