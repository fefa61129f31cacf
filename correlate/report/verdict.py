"""One verdict on a model, and one definition of its error, for every page and the report.

The summary of a correlation combines three kinds of evidence that can disagree:

1. the peak and steady-state responses of Tables 1-4 against their tolerances
   (:func:`correlate.metrics.compare`);
2. the time histories, graded per impact phase by ISO/TS 18571 (a model can
   match every peak and still miss the pressure after separation);
3. the diagnosis (:meth:`correlate.study.Study.diagnose`): whether the score
   test finds a library effect missing, a partial or out-of-library misfit, a
   tie or an instrument artefact.

:func:`combine` turns them into one :class:`Verdict`: the model correlates only
when all three agree, and the sentence names what fails ("peaks within
tolerance, but accel_plate_z after separation fails (ISO 0.53, drop03) and the
diagnosis finds heat_loss missing").  The dashboard pages and the report all
show this one verdict.

:func:`error_scope` says once what "the error" is: the weighted SSE of the fit
runs' residuals (each divided by its channel's noise standard deviation) over
the fitted channels and measured scalars, the same number the calibration
minimises, the ladder records and the diagnosis starts from.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..metrics import grade

#: ISO/TS 18571 grade at or below which a phase fails ("poor": rating <= 0.58).
FAILING_GRADE = "poor"

#: What each diagnosis verdict kind means for the summary (None: nothing missing).
DIAGNOSIS_PHRASES = {
    "missing_effect": "the diagnosis finds {effects} missing",
    "instrument": "the diagnosis finds an instrument artefact ({effects})",
    "partial": "the diagnosis finds {effects} only partly explains the misfit",
    "not_in_library": "the diagnosis finds a structured misfit no library effect explains",
    "tie": "the diagnosis finds {effects} missing but cannot tell them apart (tie)",
    "none": None,
}


@dataclasses.dataclass
class Verdict:
    """The one verdict on the current model.

    Attributes
    ----------
    correlates : bool or None
        True when peaks, phase grades and diagnosis all pass; None when the
        diagnosis has not been made (peaks and grades may still fail).
    text : str
        One sentence, the same on every page and in the report.
    css : str
        ``pass``, ``fail`` or ``open`` (no diagnosis yet).
    details : list of str
        The failing responses and phases, the diagnosis verdict in its own words.
    peaks : dict
        ``total``, ``within``, ``outside`` (list of ``run: response`` strings).
    phases : list of dict
        Failing (run, channel, phase, iso) cells, worst first.
    weakest : dict or None
        The lowest-rated cell (run, channel, phase, iso), failing or not.
    diagnosis_kind : str or None
        The diagnosis verdict kind, None when not made.
    """

    correlates: bool | None
    text: str
    css: str
    details: list[str]
    peaks: dict
    phases: list[dict]
    weakest: dict | None
    diagnosis_kind: str | None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def peak_summary(comparisons: Mapping[str, Any]) -> dict:
    """How many Tables 1-4 responses lie within tolerance (from the Comparison flags)."""
    rows = [(rid, r) for rid, c in comparisons.items() for r in c.rows]
    out = []
    for rid, r in rows:
        if r.within:
            continue
        rec = r.record()
        if rec.get("delta_pct") is not None:
            out.append(f"{rid}: {r.label} off by {rec['delta_pct']:.1f} % (tolerance {rec['tolerance']})")
        else:
            out.append(f"{rid}: {r.label} outside tolerance")
    return {"total": len(rows), "within": len(rows) - len(out), "outside": out, "runs": len(comparisons)}


def phase_cells(matrix, metric: str = "iso_rating") -> list[dict]:
    """The ISO/TS 18571 rating of every (run, channel, phase) cell, worst first.

    The impact phases are used when the matrix has them; the whole window only
    for channels that have no phase rows.
    """
    if matrix is None or metric not in getattr(matrix, "columns", ()):
        return []
    cells = []
    for key, value in matrix[metric].items():
        run, channel, phase = (tuple(key) + ("whole",) * 3)[:3]
        v = float(value)
        if math.isfinite(v):
            cells.append({"run": str(run), "channel": str(channel), "phase": str(phase), "iso": v})
    with_phases = {(c["run"], c["channel"]) for c in cells if c["phase"] != "whole"}
    cells = [c for c in cells if c["phase"] != "whole" or (c["run"], c["channel"]) not in with_phases]
    return sorted(cells, key=lambda c: c["iso"])


def _phase_name(phase: str) -> str:
    return {"whole": "over the whole record"}.get(phase, phase.replace("_", " "))


def _cell_text(c: dict) -> str:
    return f"{c['channel']} {_phase_name(c['phase'])} (ISO {c['iso']:.2f}, {c['run']})"


def diagnosis_phrase(diagnosis: Mapping[str, Any] | None) -> tuple[str | None, str | None]:
    """``(kind, phrase)`` of a diagnosis dict (:meth:`DiagnosisResult.to_dict`); phrase None when nothing is missing."""
    if diagnosis is None:
        return None, None
    diag = diagnosis.get("diagnosis", diagnosis)
    kind = diag.get("verdict_kind") or ("missing_effect" if diag.get("accepted") else "none")
    effects = list(diag.get("effects") or ([diag["accepted"]] if diag.get("accepted") else []) or diag.get("tie") or [])
    template = DIAGNOSIS_PHRASES.get(kind, "the diagnosis says {kind}")
    if template is None:
        return kind, None
    names = " or ".join(effects) if kind == "tie" else ", ".join(effects)
    return kind, template.format(effects=names or "an effect", kind=kind)


def combine(comparisons: Mapping[str, Any], matrix, diagnosis: Mapping[str, Any] | None) -> Verdict:
    """The one verdict from the peak tolerances, the per-phase ISO/TS 18571 grades and the diagnosis.

    Parameters
    ----------
    comparisons : mapping run id -> Comparison
    matrix : pandas.DataFrame or None
        The score matrix (:attr:`correlate.study.Study.score_matrix`).
    diagnosis : mapping, optional
        The diagnosis of the same model (:meth:`DiagnosisResult.to_dict`); None when not made yet.
    """
    peaks = peak_summary(comparisons)
    cells = phase_cells(matrix)
    failing = [c for c in cells if grade(c["iso"]) == FAILING_GRADE]
    kind, diag_text = diagnosis_phrase(diagnosis)
    good, bad = [], []
    if peaks["outside"]:
        bad.append(f"{len(peaks['outside'])} of {peaks['total']} peak responses are outside tolerance")
    else:
        good.append(f"peaks within tolerance ({peaks['within']} of {peaks['total']})")
    if failing:
        more = f" and {len(failing) - 1} more phase(s)" if len(failing) > 1 else ""
        bad.append(f"{_cell_text(failing[0])} fails{more}")
    elif cells:
        good.append(f"every phase at least fair, the lowest {_cell_text(cells[0])}")
    if diag_text:
        bad.append(diag_text)
    elif kind == "none":
        good.append("the diagnosis finds nothing missing")
    passed = not bad
    if kind is None:
        correlates, css = (None, "open") if passed else (False, "fail")
        tail = "; the diagnosis has not been run on this model yet"
    else:
        correlates, css, tail = passed, ("pass" if passed else "fail"), ""
    head = ", ".join(good)
    if bad:
        text = (head + ", but " if head else "") + " and ".join(bad)
    else:
        text = head
    text = text[0].upper() + text[1:] + tail + "."
    if correlates:
        text = "The model correlates: " + text[0].lower() + text[1:]
    elif correlates is False:
        text = "The model does not correlate yet: " + text[0].lower() + text[1:]
    details = list(peaks["outside"][:12]) + [f"{_cell_text(c)}: {grade(c['iso'])}" for c in failing[:12]]
    if diagnosis is not None:
        diag = diagnosis.get("diagnosis", diagnosis)
        if diag.get("verdict"):
            details.append(f"diagnosis: {diag['verdict']}")
    return Verdict(correlates, text, css, details, peaks, failing, cells[0] if cells else None, kind)


def error_scope(setup) -> dict:
    """What "the error" covers: the runs, channels and scalars of a fit (:meth:`Study.setup`).

    Returns
    -------
    dict
        ``runs`` (fit run ids), ``held_out`` (validation run ids), ``channels``, ``scalars``
        and ``text``, the sentence every page and the report print beside the number.
    """
    blocks = list(setup.fit.blocks)
    runs = list(dict.fromkeys(b.run_id for b in blocks))
    channels = list(dict.fromkeys(b.name for b in blocks if not b.is_scalar))
    scalars = list(dict.fromkeys(b.name for b in blocks if b.is_scalar))
    text = (
        "error = weighted SSE (each residual divided by its channel's noise standard deviation, squared and "
        f"summed) of the fit runs {', '.join(runs) or '-'} over the channels {', '.join(channels) or '-'}"
        + (f" and the measured scalars {', '.join(scalars)}" if scalars else "")
        + (f"; the held-out runs {', '.join(setup.held)} are predicted, not fitted" if setup.held else "")
    )
    return {"runs": runs, "held_out": list(setup.held), "channels": channels, "scalars": scalars, "text": text}
