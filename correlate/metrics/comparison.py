"""Test-analysis comparison tables (the paper's Tables 1-4) and the scores behind them.

:func:`compare` applies the same feature extraction
(:func:`correlate.reduce.features.drop_features`) to a measured and a
simulated run and lays the features out one response per row, in the order
and wording of the paper's tables:

    velocity impact, velocity rebound, peak acceleration, stroke,
    pressure P1 initial, pressure P1 peak, ... pressure P4 peak,
    tendon force F1 initial, tendon force F1 peak, ... ,
    restitution, contact duration, time of peak acceleration

Each row holds the test value, the analysis value, ``delta = analysis -
test``, ``delta % = 100 delta / |test|`` (None when the test value is 0), the
tolerance and a flag (``ok`` when ``|delta| <= tolerance``, else ``OUT``), and
the ASME V&V 20 validation uncertainty with the significance of the
difference (:mod:`correlate.metrics.uncertainty`).  Values are stored in SI
and shown in engineering units (m/s, g, m, kPa, N, ms).

Tolerances (``tolerances=``) map a feature key (``"P1.peak"``), a channel
(``"P1"``), a feature name (``"peak"``, ``"stroke"``), a quantity
(``"pressure"``) or ``"default"`` to a relative fraction (``0.1``), a
percentage string (``"10 %"``) or an absolute amount with a unit
(``"0.5 kPa"``, ``"20 N"``); the most specific match wins.  The default is
10 % for every row.

The comparison also holds the time-history scores of every channel both runs
share (whole window and each impact phase, :mod:`correlate.metrics.phases`),
found on the time axes as the runs give them: reduce both runs the same way
(time zero at first contact) before comparing.
"""

from __future__ import annotations

import csv
import dataclasses
import html
import io
import math
import re
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..data import Run
from ..errors import ComparisonError, CorrelateError, CorrelateWarning, ParameterError
from ..units import DISPLAY_UNIT, QUANTITY_SI, conversion, to_display, to_si
from .phases import Phases, score_phases
from .scores import ChannelScores, resolve_metrics
from .uncertainty import (
    DEFAULT_K,
    check_uncertainty_map,
    feature_data_uncertainty,
    is_significant,
    validation_uncertainty,
)

#: Tolerance of every row unless the user sets one: 10 % of the test value.
DEFAULT_TOLERANCE = 0.10

#: Run-level rows, in table order, with their wording.
RUN_ROWS_HEAD = (
    ("impact_velocity", "velocity impact"),
    ("rebound_velocity", "velocity rebound"),
    ("peak_acceleration", "peak acceleration"),
    ("stroke", "stroke"),
)
RUN_ROWS_TAIL = (
    ("restitution", "restitution"),
    ("contact_duration", "contact duration"),
    ("peak_time", "time of peak acceleration"),
)
#: Channel features shown by default, in order.
CHANNEL_ROWS = ("initial", "peak")


def _natural(name: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def _channel_label(channel: str, quantity: str) -> str:
    if quantity == "pressure":
        return f"pressure {channel}"
    if quantity == "force":
        return f"tendon force {channel}" if re.fullmatch(r"F\d+", channel) else f"force {channel}"
    return f"{quantity} {channel}"


def row_label(key: str, quantity: str, channel_quantity: str | None = None) -> str:
    """The wording of a row for a feature key ("P1.peak" -> "pressure P1 peak").

    ``quantity`` is the feature's, ``channel_quantity`` that of its channel
    (they differ for a peak time).
    """
    for k, label in RUN_ROWS_HEAD + RUN_ROWS_TAIL:
        if key == k:
            return label
    if "." in key:
        ch, name = key.split(".", 1)
        return f"{_channel_label(ch, channel_quantity or quantity)} {name.replace('_', ' ')}"
    return key.replace("_", " ")


def default_keys(test_features, analysis_features) -> list[str]:
    """Feature keys of the default table, in the paper's order."""
    common = [k for k in test_features if k in analysis_features]
    keys = [k for k, _ in RUN_ROWS_HEAD if k in common]
    chans: dict[str, str] = {}
    for k in common:
        f = test_features[k]
        if f.channel is not None and f.quantity in ("pressure", "force"):
            chans.setdefault(f.channel, f.quantity)
    order = sorted(
        chans, key=lambda c: (0 if chans[c] == "pressure" else 1, 0 if re.fullmatch(r"[PF]\d+", c) else 1, _natural(c))
    )
    for c in order:
        keys += [f"{c}.{n}" for n in CHANNEL_ROWS if f"{c}.{n}" in common]
    keys += [k for k, _ in RUN_ROWS_TAIL if k in common]
    return keys


# --- tolerances -----------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Tolerance:
    """A relative (fraction of |test|) or absolute (SI) tolerance."""

    value: float
    relative: bool
    source: str = "default"

    def limit(self, test_value: float) -> float:
        """Largest accepted |delta| [SI]."""
        return self.value * abs(test_value) if self.relative else self.value

    def describe(self, quantity: str) -> str:
        if self.relative:
            return f"{100 * self.value:g} %"
        scale, _ = _display_scale(quantity)
        return f"{self.value * scale:g} {DISPLAY_UNIT.get(quantity, QUANTITY_SI[quantity])}"


def parse_tolerance(spec, quantity: str, key: str, source: str = "user") -> Tolerance:
    """A tolerance from ``0.1``, ``"10 %"`` or ``"0.5 kPa"`` for a row of ``quantity``."""
    field = f"tolerance {source!r}"
    if isinstance(spec, bool):
        raise ParameterError(
            f"tolerance {spec!r} for {key!r}",
            field=field,
            expected="a fraction (0.1), a percentage ('10 %') or an amount ('0.5 kPa')",
        )
    if isinstance(spec, (int, float)):
        v = float(spec)
        if not (math.isfinite(v) and 0 <= v <= 1):
            raise ParameterError(
                f"relative tolerance {spec!r} for {key!r}",
                field=field,
                expected="a fraction between 0 and 1 (0.1 = 10 %), or a string such as '15 %'",
            )
        return Tolerance(v, True, source)
    if isinstance(spec, str):
        text = spec.strip()
        m = re.fullmatch(r"([0-9.eE+-]+)\s*%", text)
        if m:
            try:
                v = float(m.group(1)) / 100.0
            except ValueError:
                v = float("nan")
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(
                    f"tolerance {spec!r} for {key!r}", field=field, expected="a non-negative percentage such as '10 %'"
                )
            return Tolerance(v, True, source)
        m = re.fullmatch(r"([0-9.eE+-]+)\s*(.+)", text)
        if m:
            try:
                amount = float(m.group(1))
            except ValueError:
                amount = float("nan")
            if math.isfinite(amount) and amount >= 0:
                try:
                    si, _, _ = to_si([amount], m.group(2), quantity)
                except CorrelateError as exc:
                    raise ParameterError(
                        f"tolerance {spec!r} for {key!r}: {exc.problem}",
                        field=field,
                        expected=f"an amount in a unit of {quantity} such as "
                        f"'1 {DISPLAY_UNIT.get(quantity, QUANTITY_SI[quantity])}'",
                    ) from None
                return Tolerance(abs(float(si[0]) - float(to_si([0.0], m.group(2), quantity)[0][0])), False, source)
    raise ParameterError(
        f"tolerance {spec!r} for {key!r}",
        field=field,
        expected="a fraction (0.1), a percentage ('10 %') or an amount with a unit ('0.5 kPa')",
    )


def resolve_tolerance(tolerances: Mapping[str, Any], feature) -> Tolerance:
    """Most specific tolerance for a feature: key, channel, name, quantity, default."""
    for name in (feature.key, feature.channel, feature.name, feature.quantity, "default"):
        if name is not None and name in tolerances:
            return parse_tolerance(tolerances[name], feature.quantity, feature.key, source=name)
    return Tolerance(DEFAULT_TOLERANCE, True, "default")


def _display_scale(quantity: str) -> tuple[float, str]:
    unit = DISPLAY_UNIT.get(quantity, QUANTITY_SI[quantity])
    scale, _ = conversion(QUANTITY_SI[quantity], unit) if unit != QUANTITY_SI[quantity] else (1.0, 0.0)
    return scale, unit


# --- rows -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ComparisonRow:
    """One response: test and analysis values [SI], tolerance, uncertainty."""

    key: str
    label: str
    quantity: str
    test: float
    analysis: float
    tolerance: Tolerance
    u_data: float | None = None
    u_input: float | None = None
    u_num: float | None = None
    k: float = DEFAULT_K
    note: str = ""

    @property
    def delta(self) -> float:
        """analysis - test [SI]: the comparison error E = S - D."""
        return self.analysis - self.test

    @property
    def delta_pct(self) -> float | None:
        """100 delta / |test|; None when the test value is 0."""
        return None if self.test == 0 else 100.0 * self.delta / abs(self.test)

    @property
    def within(self) -> bool:
        lim = self.tolerance.limit(self.test)
        return abs(self.delta) <= lim * (1 + 1e-12) + 1e-300

    @property
    def flag(self) -> str:
        return "ok" if self.within else "OUT"

    @property
    def u_val(self) -> float | None:
        return validation_uncertainty(self.u_data, self.u_input, self.u_num)

    @property
    def significant(self) -> bool | None:
        """|E| > k u_val (None when no uncertainty is known)."""
        return is_significant(self.delta, self.u_val, self.k)

    @property
    def unit(self) -> str:
        return _display_scale(self.quantity)[1]

    def record(self, units: str = "display") -> dict[str, Any]:
        """The row as a flat dict, values in display or SI units."""
        if units == "si":
            conv = lambda v: v
            dconv = conv
            unit = QUANTITY_SI[self.quantity]
        elif units == "display":
            conv = lambda v: None if v is None else to_display(v, self.quantity)[0]
            scale = _display_scale(self.quantity)[0]
            dconv = lambda v: None if v is None else v * scale
            unit = self.unit
        else:
            raise ParameterError(f"units {units!r}", field="parameter 'units'", expected="'display' or 'si'")
        return {
            "key": self.key,
            "response": self.label,
            "unit": unit,
            "test": conv(self.test),
            "analysis": conv(self.analysis),
            "delta": dconv(self.delta),
            "delta_pct": self.delta_pct,
            "tolerance": self.tolerance.describe(self.quantity),
            "flag": self.flag,
            "u_data": dconv(self.u_data),
            "u_val": dconv(self.u_val),
            "k": self.k,
            "significant": self.significant,
            "note": self.note,
        }


COLUMNS = ("response", "unit", "test", "analysis", "delta", "delta_pct", "tolerance", "flag", "u_val", "significant")
_HEAD = {
    "response": "response",
    "unit": "unit",
    "test": "test",
    "analysis": "analysis",
    "delta": "delta",
    "delta_pct": "delta %",
    "tolerance": "tolerance",
    "flag": "flag",
    "u_val": "u_val",
    "significant": "significant",
}


@dataclasses.dataclass
class Comparison:
    """A measured and a simulated run side by side.

    Attributes
    ----------
    measured_id, simulated_id : str
    rows : list of ComparisonRow
        In table order.
    scores : dict
        channel -> {"whole" / phase name -> ChannelScores}.
    phases : Phases or None
        Impact phases of the measured run.
    test_features, analysis_features : FeatureSet
    missing : dict
        Feature key -> why it has no row (only one side has it).
    notes : list of str
        Channels that could not be scored and why, unused tolerance keys.
    """

    measured_id: str
    simulated_id: str
    rows: list[ComparisonRow]
    scores: dict[str, dict[str, ChannelScores]]
    phases: Phases | None
    test_features: Any
    analysis_features: Any
    missing: dict[str, str] = dataclasses.field(default_factory=dict)
    notes: list[str] = dataclasses.field(default_factory=list)

    def row(self, key: str) -> ComparisonRow:
        for r in self.rows:
            if r.key == key:
                return r
        raise KeyError(f"no row {key!r}; rows: " + ", ".join(r.key for r in self.rows))

    @property
    def flagged(self) -> list[ComparisonRow]:
        """Rows outside their tolerance."""
        return [r for r in self.rows if not r.within]

    # --- renderings ------------------------------------------------------------
    def records(self, units: str = "display") -> list[dict[str, Any]]:
        return [r.record(units) for r in self.rows]

    def to_frame(self, units: str = "display"):
        """The table as a pandas DataFrame indexed by response (display units
        by default; ``units="si"`` for SI).  Unknown values are ``<NA>``."""
        import pandas as pd

        recs = self.records(units)
        df = pd.DataFrame(recs, columns=["key"] + list(COLUMNS) + ["u_data", "k", "note"])
        for c in ("test", "analysis", "delta", "delta_pct", "u_val", "u_data", "k"):
            df[c] = pd.array([r[c] for r in recs], dtype="Float64")
        df["significant"] = pd.array([r["significant"] for r in recs], dtype="boolean")
        df.attrs.update(measured=self.measured_id, simulated=self.simulated_id, units=units)
        return df.set_index("response")

    def to_text(self, digits: int = 4) -> str:
        """The table as aligned text (display units)."""
        from ..textable import format_table

        rows = []
        for r in self.records():
            sig = r["significant"]
            rows.append(
                [
                    r["response"],
                    r["unit"],
                    r["test"],
                    r["analysis"],
                    r["delta"],
                    None if r["delta_pct"] is None else round(r["delta_pct"], 1),
                    r["tolerance"],
                    r["flag"],
                    r["u_val"],
                    "-" if sig is None else ("yes" if sig else "no"),
                ]
            )
        head = f"test {self.measured_id}  vs  analysis {self.simulated_id}"
        out = [head, format_table([_HEAD[c] for c in COLUMNS], rows, digits=digits)]
        if self.missing:
            out.append("not compared: " + "; ".join(f"{k} ({v})" for k, v in self.missing.items()))
        return "\n".join(out)

    def to_html(self, digits: int = 4) -> str:
        """The table as an HTML fragment; every string is escaped."""
        from ..textable import format_value

        e = html.escape
        parts = [
            '<table class="correlate-comparison">',
            f"<caption>test {e(self.measured_id)} vs analysis {e(self.simulated_id)}</caption>",
            "<thead><tr>" + "".join(f"<th>{e(_HEAD[c])}</th>" for c in COLUMNS) + "</tr></thead>",
            "<tbody>",
        ]
        for r in self.records():
            cells = []
            for c in COLUMNS:
                v = r[c]
                if c == "significant":
                    v = "-" if v is None else ("yes" if v else "no")
                txt = format_value(v, digits) if not isinstance(v, str) else v
                cls = f' class="{e(r["flag"])}"' if c == "flag" else ""
                cells.append(f"<td{cls}>{e(txt)}</td>")
            parts.append("<tr>" + "".join(cells) + "</tr>")
        parts.append("</tbody></table>")
        return "\n".join(parts)

    def to_csv(self, path: str | Path | None = None, units: str = "display") -> str:
        """The table as CSV text (key, response, unit, values ...); written
        atomically to ``path`` when given."""
        buf = io.StringIO()
        cols = [
            "key",
            "response",
            "unit",
            "test",
            "analysis",
            "delta",
            "delta_pct",
            "tolerance",
            "flag",
            "u_data",
            "u_val",
            "k",
            "significant",
        ]
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(cols)
        for r in self.records(units):
            w.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
        text = buf.getvalue()
        if path is not None:
            from ..io.atomic import atomic_write_bytes

            atomic_write_bytes(path, text.encode("utf-8"))
        return text

    def scores_frame(self):
        """Time-history scores: rows (channel, phase), columns metric keys."""
        import pandas as pd

        index, data = [], []
        for ch, by_phase in self.scores.items():
            for ph, s in by_phase.items():
                index.append((ch, ph))
                data.append(dict(s.values))
        if not index:
            return pd.DataFrame(index=pd.MultiIndex.from_tuples([], names=["channel", "phase"]))
        return pd.DataFrame(data, index=pd.MultiIndex.from_tuples(index, names=["channel", "phase"]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: rows in display and SI units, scores, phases."""
        return {
            "measured": self.measured_id,
            "simulated": self.simulated_id,
            "rows": self.records("display"),
            "rows_si": self.records("si"),
            "scores": {ch: {ph: s.to_dict() for ph, s in d.items()} for ch, d in self.scores.items()},
            "phases": None if self.phases is None else self.phases.to_dict(),
            "missing": dict(self.missing),
            "notes": list(self.notes),
        }


def phases_from_features(fs) -> Phases | None:
    """Impact phases from drop_features: contact, time of max stroke, separation."""
    try:
        c, s = fs["contact_time"].value, fs["separation_time"].value
        m = fs["stroke"].time
    except KeyError:
        return None
    if m is None:
        m = fs["peak_time"].value if "peak_time" in fs else 0.5 * (c + s)
    m = min(max(m, c), s)
    det = fs.meta.get("detection", {})
    return Phases(
        contact=c,
        max_compression=m,
        separation=s,
        channel=str(det.get("channel", "")),
        method={
            "contact": "drop_features",
            "max_compression": "time of max stroke (drop_features)",
            "separation": "drop_features",
        },
    )


def _channel_order(names: Iterable[str], run: Run) -> list[str]:
    def rank(n):
        q = run[n].quantity
        group = {"acceleration": 0, "velocity": 1, "displacement": 2, "pressure": 3, "force": 4}.get(q, 5)
        return (group, _natural(n))

    return sorted(names, key=rank)


def compare(
    measured_run: Run,
    simulated_run: Run,
    tolerances: Mapping[str, Any] | None = None,
    *,
    input_uncertainty: Mapping[str, Any] | None = None,
    numerical_uncertainty: Mapping[str, float] | None = None,
    k: float = DEFAULT_K,
    keys: Iterable[str] | None = None,
    scores: bool = True,
    metrics=None,
    phases: bool = True,
    window: tuple[float | None, float | None] | None = None,
    feature_options: Mapping[str, Any] | None = None,
) -> Comparison:
    """Compare a measured and a simulated run.

    Parameters
    ----------
    measured_run, simulated_run : Run
        On one time axis (both reduced the same way).
    tolerances : mapping, optional
        See the module text; default 10 % for every row.
    input_uncertainty : mapping, optional
        Feature key -> u_input [SI], or a list of ``(dS/dx_i, u_xi)`` pairs.
    numerical_uncertainty : mapping, optional
        Feature key -> u_num [SI].
    k : float
        Coverage factor of the significance test |E| > k u_val.
    keys : iterable of str, optional
        Feature keys to tabulate, in order (default: the paper's rows).
    scores : bool
        Also score the time histories of the channels both runs share.
    metrics : optional
        Metric groups for the scores (default all).
    phases : bool
        Split the scores by impact phase (from the measured run).
    window : (start, end), optional
        Window [s] of the time-history scores.
    feature_options : mapping, optional
        Keyword arguments of ``drop_features``, applied to both runs.

    Returns
    -------
    Comparison

    Raises
    ------
    ReductionError
        When the features of either run cannot be found.
    ParameterError
        Bad tolerances or uncertainties.
    """
    from ..reduce.features import drop_features

    if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
        raise ParameterError(f"coverage factor k = {k!r}", field="parameter 'k'", expected="a positive number")
    tolerances = dict(tolerances or {})
    u_in = check_uncertainty_map(input_uncertainty, "input_uncertainty")
    u_num = check_uncertainty_map(numerical_uncertainty, "numerical_uncertainty")
    opts = dict(feature_options or {})
    fs_t = drop_features(measured_run, **opts)
    fs_a = drop_features(simulated_run, **opts)
    if keys is None:
        keys = default_keys(fs_t, fs_a)
    else:
        keys = list(keys)
        for key in keys:
            if key not in fs_t or key not in fs_a:
                side = "measured" if key not in fs_t else "simulated"
                raise ParameterError(
                    f"feature {key!r} is not found in the {side} run",
                    field="parameter 'keys'",
                    expected="keys both runs have: " + ", ".join(x for x in fs_t if x in fs_a),
                )
    missing = {}
    for key in fs_t:
        if key not in fs_a:
            missing[key] = "only in the test"
    for key in fs_a:
        if key not in fs_t:
            missing[key] = "only in the analysis"
    u_d = feature_data_uncertainty(measured_run, fs_t)
    rows = []
    used = set()
    for key in keys:
        f = fs_t[key]
        tol = resolve_tolerance(tolerances, f)
        used.add(tol.source)
        ud = u_d.get(key)
        chq = measured_run[f.channel].quantity if f.channel in measured_run else None
        rows.append(
            ComparisonRow(
                key=key,
                label=row_label(key, f.quantity, chq),
                quantity=f.quantity,
                test=f.value,
                analysis=fs_a[key].value,
                tolerance=tol,
                u_data=None if ud is None else ud.value,
                u_input=u_in.get(key),
                u_num=u_num.get(key),
                k=float(k),
                note="" if ud is None else ud.note,
            )
        )
    notes = []
    unused = [t for t in tolerances if t not in used]
    if unused:
        msg = "tolerances not used by any row: " + ", ".join(unused)
        notes.append(msg)
        warnings.warn(msg, CorrelateWarning, stacklevel=2)
    for name, src in (("input_uncertainty", u_in), ("numerical_uncertainty", u_num)):
        extra = [x for x in src if x not in keys]
        if extra:
            notes.append(f"{name} given for keys without a row: " + ", ".join(extra))
    ph = phases_from_features(fs_t) if phases else None
    score_map: dict[str, dict[str, ChannelScores]] = {}
    if scores:
        resolve_metrics(metrics)
        common = [n for n in measured_run.names if n in simulated_run]
        for name in _channel_order(common, measured_run):
            try:
                if ph is not None:
                    score_map[name] = score_phases(
                        measured_run[name], simulated_run[name], ph, metrics, window=window, skipped=notes
                    )
                else:
                    from .scores import score_channels

                    score_map[name] = {
                        "whole": score_channels(measured_run[name], simulated_run[name], window, metrics)
                    }
            except ComparisonError as exc:
                notes.append(f"channel {name!r} not scored: {exc.message}")
    return Comparison(
        measured_id=measured_run.id,
        simulated_id=simulated_run.id,
        rows=rows,
        scores=score_map,
        phases=ph,
        test_features=fs_t,
        analysis_features=fs_a,
        missing=missing,
        notes=notes,
    )
