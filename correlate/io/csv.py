"""CSV and text files as data acquisition systems export them.

A DAQ export looks like::

    Test number;drop07                 <- metadata lines (key: value or key<sep>value)
    Impact velocity;13,5 m/s
    Time;accel_plate_z;Druck 1         <- names row
    ms;g;kPa                           <- optional units row
    -20,0;0,01;8,10                    <- data
    ...

What is detected (each can also be given as an option):

- the delimiter (``,`` ``;`` tab or white space), from the data lines;
- a decimal comma (``1,25``) when the delimiter is not a comma;
- the names row (the last text-only row before the data) and a units row
  under it, or units inside the names (``"P1 [kPa]"``, ``"P1 (kPa)"``);
- the time column, by name (time, t, Time [s], Zeit, ...) or ``time_column=``;
  its unit (s, ms, us) gives the scale;
- a uniform time base (stored as ``dt``/``t0``) or an irregular one (stored
  explicitly).

Every problem is reported with the file and the line number (and the column
for a bad value).  The data block is parsed by pandas' C parser; the checks
that name lines are done on the raw lines around it.
"""

from __future__ import annotations

import csv as _csv
import dataclasses
import io
import math
import re
import warnings
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from ..data import Run
from ..errors import CorrelateWarning, InputError, ParameterError, UnitError
from ..units import quantity_of_unit, to_si
from . import assemble, names
from . import text as text_io

#: Options of :func:`read_csv` beyond the common ones.
OPTIONS = ("time_column", "delimiter", "decimal", "encoding")

_DELIMITERS = ("\t", ";", ",")
_DECIMAL_COMMA = re.compile(r"^\s*[-+]?\d*,\d+(?:[eE][-+]?\d+)?\s*$")
_NUMBER = re.compile(r"^\s*[-+]?(?:\d+(?:[.,]\d*)?|[.,]\d+)(?:[eE][-+]?\d+)?\s*$|^\s*[-+]?(?:nan|inf)\s*$", re.I)

#: Header keys that give the run id, the configuration, the impact velocity.
_RUN_ID_KEYS = (
    "run_id",
    "run id",
    "run",
    "test number",
    "test no",
    "test",
    "test id",
    "test name",
    "versuch",
    "versuchsnummer",
)
_CONFIG_KEYS = ("configuration", "config")
_VELOCITY_KEYS = ("impact velocity", "impact speed", "v_impact", "aufprallgeschwindigkeit")


def _delim_name(d: str | None) -> str:
    return {"\t": "tab", None: "white space"}.get(d, repr(d))


def _split(line: str, delim: str | None) -> list[str]:
    """Fields of a line; quoted fields (with doubled quotes inside) through the csv module."""
    if '"' not in line:
        return line.split() if delim is None else line.split(delim)
    if delim is None:
        return [f for f in next(_csv.reader([line.strip()], delimiter=" ", skipinitialspace=True)) if f != ""]
    return next(_csv.reader([line], delimiter=delim))


def _is_number(s: str) -> bool:
    return bool(_NUMBER.match(s))


def _sniff_delimiter(tail: list[str]) -> str | None:
    """The delimiter that splits the most trailing lines into one steady field count.

    Counted from the end of the file, where the data is: a metadata header
    above it may use other separators.  Ties go to tab, then ``;``, then ``,``
    (a ``;`` file with decimal commas has as many commas, but not steadily).
    """
    best, best_len = None, 0
    for d in _DELIMITERS:
        counts = [line.count(d) for line in tail]
        if not counts or counts[-1] == 0:
            continue
        n = 0
        for c in reversed(counts):
            if c != counts[-1]:
                break
            n += 1
        if n > best_len:
            best, best_len = d, n
    return best


def _sniff_decimal(tail: list[str], delim: str | None) -> str:
    if delim == ",":
        return "."
    for line in tail:
        if any(_DECIMAL_COMMA.match(f) for f in _split(line, delim)):
            return ","
    return "."


def _is_unit_cell(cell: str) -> bool:
    text = cell.strip().strip("[]()").strip()
    if assemble.is_no_unit(text):
        return True
    try:
        quantity_of_unit(text)
    except UnitError:
        return False
    return True


def _looks_like_units(cells: list[str]) -> bool:
    """A units row: at least half of its non-empty cells are units (a misspelt
    unit must still be read as a unit, so that it is reported as one)."""
    filled = [c for c in cells if c.strip()]
    if not filled:
        return True
    if any(c.strip().startswith("[") and c.strip().endswith("]") for c in filled):
        return True
    return 2 * sum(_is_unit_cell(c) for c in filled) >= len(filled)


def _parse_metadata(lines: list[tuple[int, str]], delim: str | None) -> dict[str, Any]:
    """``key: value`` or ``key<delim>value`` lines; other text goes to "comments"."""
    meta: dict[str, Any] = {}
    comments: list[str] = []
    for _, line in lines:
        text = line.strip().lstrip("#").strip()
        if not text:
            continue
        key = value = None
        head, sep, rest = text.partition(":")
        if sep and (delim is None or delim not in head):
            key, value = head, rest
        else:
            fields = [f.strip() for f in _split(text, delim)]
            while len(fields) > 1 and not fields[-1]:
                fields.pop()
            if len(fields) >= 2:
                key, value = fields[0], (delim or " ").join(fields[1:])
        if key is None or not key.strip():
            comments.append(text)
            continue
        key, value = _unquote(key), _unquote(value)
        if key in meta:
            value = f"{meta[key]}\n{value}"
        meta[key] = value
    if comments:
        meta["comments"] = comments
    return meta


def _header_value(meta: dict[str, Any], keys) -> tuple[str, str] | None:
    lowered = {k.lower(): k for k in meta}
    for k in keys:
        if k in lowered:
            return lowered[k], meta[lowered[k]]
    return None


def _unquote(cell: str) -> str:
    """A cell without its enclosing quotes, doubled quotes unescaped (``\"\"\"x\"`` -> ``\"x``)."""
    text = cell.strip()
    if len(text) >= 2 and text[0] == text[-1] == '"':
        return text[1:-1].replace('""', '"')
    return text


@dataclasses.dataclass
class _Layout:
    """How the file's fields are laid out (found from its last lines, or given as options)."""

    delim: str | None  # None: white space
    dec: str
    ncols: int


@dataclasses.dataclass
class _Header:
    """The lines above the data: metadata, the names row, the units row, and where the data start."""

    names: list[str]
    units_row: list[str] | None
    names_line: int
    units_line: int
    data_text: str
    meta: dict[str, Any]


def _layout(text: str, delimiter, decimal, source) -> _Layout:
    # Only the header and the last lines are handled line by line in Python;
    # the data block goes to pandas' C parser as one string.
    chunk = text[-200_000:]
    tail_lines = chunk.split("\n")[(1 if len(chunk) < len(text) else 0) :]
    tail = [ln for ln in tail_lines if ln.strip()][-50:]
    if delimiter is not None:
        if delimiter not in (",", ";", "\t", " "):
            raise ParameterError(
                f"unsupported delimiter {delimiter!r}",
                source=source,
                field="parameter 'delimiter'",
                expected="',', ';', '\\t' or ' '",
            )
        delim = None if delimiter == " " else delimiter
    else:
        delim = _sniff_delimiter(tail)
    if decimal is not None and decimal not in (".", ","):
        raise ParameterError(
            f"unsupported decimal mark {decimal!r}", source=source, field="parameter 'decimal'", expected="'.' or ','"
        )
    dec = decimal or _sniff_decimal(tail, delim)
    if dec == "," and delim == ",":
        raise ParameterError(
            "decimal comma with comma delimiter",
            source=source,
            field="parameter 'decimal'",
            expected="a ';' or tab delimiter for decimal-comma files",
        )
    ncols = Counter(len(_split(ln, delim)) for ln in tail).most_common(1)[0][0]
    if ncols < 2:
        raise InputError(
            f"the data lines have a single field (delimiter {_delim_name(delim)})",
            source=source,
            expected="a time column and at least one channel, separated by ',', ';' or tab",
        )
    return _Layout(delim, dec, ncols)


def _header(text: str, lay: _Layout, source) -> _Header:
    """Header lines up to the first all-numeric line; the names row is the last text-only one."""
    delim, ncols = lay.delim, lay.ncols

    def text_only(fields) -> bool:
        return len(fields) == ncols and not any(_is_number(f) for f in fields if f.strip())

    head_lines: list[tuple[int, str, list[str], int]] = []  # (line number, text, fields, offset after it)
    pos, no = 0, 0
    while pos < len(text):
        nl = text.find("\n", pos)
        end = len(text) if nl < 0 else nl
        ln = text[pos:end]
        no += 1
        pos = end + 1
        if not ln.strip():
            continue
        fields = _split(ln, delim)
        if (
            len(fields) == ncols
            and any(f.strip() for f in fields)
            and all(_is_number(f) or not f.strip() for f in fields)
        ):
            break
        head_lines.append((no, ln, fields, pos))
    head_idx = next((k for k in range(len(head_lines) - 1, -1, -1) if text_only(head_lines[k][2])), None)
    if head_idx is None:
        first = head_lines[0][0] if head_lines else 1
        raise InputError(
            "no names row before the data",
            source=source,
            field=f"line {first}",
            expected=f"a row of {ncols} column names",
        )
    units_row = None
    names_idx = head_idx
    if head_idx > 0 and text_only(head_lines[head_idx - 1][2]) and _looks_like_units(head_lines[head_idx][2]):
        units_row = [_unquote(c).strip("[]()").strip() for c in head_lines[head_idx][2]]
        names_idx = head_idx - 1
    names_line = head_lines[names_idx][0]
    cells = head_lines[names_idx][2]
    header_names = [c.strip() if '"' in head_lines[names_idx][1] else _unquote(c) for c in cells]
    meta = _parse_metadata([(n, ln) for n, ln, _, _ in head_lines[:names_idx]], delim)
    data_text = text[head_lines[head_idx][3] :]
    if not data_text.strip():
        raise InputError(
            "no data lines after the names row",
            source=source,
            field=f"line {names_line}",
            expected="one line of numbers per sample",
        )
    return _Header(header_names, units_row, names_line, head_lines[head_idx][0], data_text, meta)


class _DataLines:
    """File line numbers and cells of the data rows, worked out only when an error must be located."""

    def __init__(self, data_text: str, first_line: int, lay: _Layout, source, n_rows: int | None = None):
        self.data_text = data_text
        self.first_line = first_line
        self.lay = lay
        self.source = source
        self._raw: list[str] | None = None
        stripped = data_text.rstrip()
        self.no_blank = n_rows is not None and n_rows == stripped.count("\n") + 1

    def raw(self) -> list[str]:
        if self._raw is None:
            self._raw = self.data_text.split("\n")
        return self._raw

    def line_of(self, row: int) -> int:
        """File line number of data row ``row`` (blank lines are skipped rows)."""
        if self.no_blank:
            return self.first_line + row
        k = -1
        for i, ln in enumerate(self.raw()):
            if ln.strip():
                k += 1
                if k == row:
                    return self.first_line + i
        return self.first_line + len(self.raw())

    def field_count_error(self, line_number: int, ln: str) -> InputError:
        ncols = self.lay.ncols
        return InputError(
            f"{len(_split(ln, self.lay.delim))} fields where the names row has {ncols}",
            source=self.source,
            field=f"line {line_number}",
            expected=f"{ncols} fields separated by {_delim_name(self.lay.delim)} on every line",
        )

    def first_bad_field_count(self) -> InputError | None:
        for i, ln in enumerate(self.raw()):
            if ln.strip() and len(_split(ln, self.lay.delim)) != self.lay.ncols:
                return self.field_count_error(self.first_line + i, ln)
        return None

    def cell(self, row: int, col: int) -> str:
        ln = self.raw()[self.line_of(row) - self.first_line]
        fields = _split(ln, self.lay.delim)
        if len(fields) != self.lay.ncols:
            raise self.field_count_error(self.line_of(row), ln)
        return fields[col].strip()


def _parse_block(hdr: _Header, lay: _Layout, source):
    """The data block through pandas' C parser; ``(frame, lines)``."""
    import pandas as pd

    first = hdr.units_line + 1
    try:
        with warnings.catch_warnings():
            # mixed types mean text in a numeric column: reported below with its line
            warnings.simplefilter("ignore", pd.errors.DtypeWarning)
            frame = pd.read_csv(
                io.StringIO(hdr.data_text),
                sep=lay.delim if lay.delim else r"\s+",
                header=None,
                names=list(range(lay.ncols)),
                decimal=lay.dec,
                skipinitialspace=True,
                engine="c" if lay.delim else "python",
                skip_blank_lines=True,
            )
    except (ValueError, pd.errors.ParserError) as exc:
        # Too many fields on a line: find it (pandas counts lines its own way).
        bad = _DataLines(hdr.data_text, first, lay, source).first_bad_field_count()
        if bad is not None:
            raise bad from None
        raise InputError(
            f"cannot parse the data: {exc}",
            source=source,
            field=f"line {first}",
            expected="numbers separated by the delimiter",
        ) from None
    if len(frame) == 0:
        raise InputError(
            "no data lines after the names row",
            source=source,
            field=f"line {hdr.names_line}",
            expected="one line of numbers per sample",
        )
    return frame, _DataLines(hdr.data_text, first, lay, source, n_rows=len(frame))


def _numeric_column(series, col_name: str, dec: str, lines: _DataLines, j: int, source) -> np.ndarray:
    """One column as float64; text, empty or non-finite cells are InputErrors naming their line."""
    import pandas as pd

    if not pd.api.types.is_numeric_dtype(series.dtype):
        text_vals = series.astype(str).str.strip()
        if dec == ",":
            text_vals = text_vals.str.replace(",", ".", regex=False)
        num = pd.to_numeric(text_vals, errors="coerce")
        bad = np.flatnonzero(num.isna().to_numpy() & series.notna().to_numpy())
        if bad.size:
            r = int(bad[0])
            raise InputError(
                f"text {lines.cell(r, j)!r} in numeric column {col_name!r}",
                source=source,
                field=f"line {lines.line_of(r)}, column {col_name!r}",
                expected="a number",
            )
        values = num.to_numpy(dtype=np.float64)
    else:
        values = series.to_numpy(dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        r = int(bad[0])
        c = lines.cell(r, j)
        what = "empty field" if not c else f"value {c!r}"
        raise InputError(
            f"{what} in column {col_name!r}",
            source=source,
            field=f"line {lines.line_of(r)}, column {col_name!r}",
            expected="a finite number",
        )
    return values


def _time_index(time_column, hdr: _Header, bases: dict[int, str], keep: list[int], ncols: int, source) -> int:
    """The index of the time column: ``time_column`` (name or index), else the first time name."""
    if time_column is None:
        for j in keep:
            if names.is_time_name(bases[j]):
                return j
        raise InputError(
            "no time column",
            source=source,
            field=f"line {hdr.names_line}",
            expected="a column named time, t, Time [s], Zeit ... or the time_column= option",
        )
    if isinstance(time_column, int) and not isinstance(time_column, bool):
        if 0 <= time_column < ncols:
            return time_column
    else:
        wanted = str(time_column).strip().lower()
        for j in keep:
            if wanted in (hdr.names[j].lower(), bases[j].lower()):
                return j
    raise InputError(
        f"no column {time_column!r} for time",
        source=source,
        field=f"line {hdr.names_line}",
        expected="time_column naming one of: " + ", ".join(hdr.names[j] for j in keep),
    )


def _timing(values: np.ndarray, name: str, base: str, unit: str | None, opts, lines: _DataLines, source):
    """Time base of the time column [its unit: s when it has none, with a warning]."""
    if not unit:
        guess = "ms" if base.lower().endswith("_ms") else "s"
        warnings.warn(f"{source}: time column {name!r} has no unit; taken as {guess}", CorrelateWarning, stacklevel=4)
        unit = guess
    try:
        t_si, _, _ = to_si(values, unit, "time")
    except UnitError as exc:
        raise UnitError(
            f"time unit {unit!r}: {exc.problem}",
            source=source,
            field=f"column {name!r}",
            expected="a unit of time such as s or ms",
        ) from None
    timing = assemble.time_base(
        t_si,
        source=source,
        where=lambda i: f"line {lines.line_of(i)}, column {name!r}",
        tolerance=opts["uniform_tolerance"],
    )
    return timing, unit


def _run_fields(header: dict[str, Any], stem: str, source):
    """Run id, configuration and the impact-velocity scalar from the metadata lines."""
    run_id = stem
    found = _header_value(header, _RUN_ID_KEYS)
    if found and found[1].strip():
        run_id = found[1].strip()
    cfg = _header_value(header, _CONFIG_KEYS)
    scalars = []
    vel = _header_value(header, _VELOCITY_KEYS)
    if vel:
        s = assemble.scalar_from_text(
            "impact_velocity", vel[1], "m/s", quantity="velocity", source=source, field=f"key {vel[0]!r}"
        )
        if s is not None:
            scalars.append(s)
    return run_id, (cfg[1] if cfg else None), scalars


def read_csv(
    path: str | Path,
    *,
    time_column: str | int | None = None,
    delimiter: str | None = None,
    decimal: str | None = None,
    encoding: str | None = None,
    **options,
) -> Run:
    """Read a DAQ CSV/TSV/TXT export into a Run.

    Parameters
    ----------
    path : str or Path
        The file.
    time_column : str or int, optional
        Name (as in the names row, with or without its unit) or 0-based index
        of the time column; found by name when omitted.
    delimiter : str, optional
        ``","``, ``";"``, ``"\\t"`` or ``" "`` (white space); sniffed when omitted.
    decimal : str, optional
        ``"."`` or ``","``; sniffed when omitted.
    encoding : str, optional
        Text encoding; when omitted a byte-order mark, UTF-8, windows-1252,
        then ISO-8859-1 (:mod:`correlate.io.text`).
    **options
        Common reader options: ``channel_map`` ({file name: canonical name}),
        ``units`` ({file name: unit}), ``quantities``, ``run_id``,
        ``configuration``, ``uniform_tolerance``.

    Returns
    -------
    Run
        One channel per column except time, in SI units; the metadata lines in
        ``run.meta["header"]``.  A column that cannot be read (text, an empty
        or NaN cell, no unit) and is not needed (see
        :class:`~correlate.io.assemble.Channels`) is skipped with a note in
        ``run.meta["skipped_channels"]``.

    Raises
    ------
    InputError, UnitError
        Naming the file, the line (and column) and what was expected.
    """
    p = assemble.check_exists(path)
    opts = assemble.check_options(options, OPTIONS, p, "CSV")
    if p.is_dir():
        raise InputError("is a folder, not a CSV file", source=p, expected="a CSV or text file")
    raw = p.read_bytes()
    digest = assemble.sha256_bytes(raw)
    text, used_encoding = text_io.decode(raw, p, encoding)
    text = text_io.normalise_line_ends(text)
    if not text.strip():
        raise InputError("the file is empty", source=p, expected="a names row and data lines")
    lay = _layout(text, delimiter, decimal, p)
    hdr = _header(text, lay, p)
    frame, lines = _parse_block(hdr, lay, p)

    # Drop empty trailing columns (a delimiter at the end of every line).
    keep = [j for j in range(lay.ncols) if hdr.names[j] or frame[j].notna().any()]
    bases, units = {}, {}
    for j in keep:
        base, embedded = names.split_unit(hdr.names[j])
        bases[j] = base or f"column {j + 1}"
        unit = hdr.units_row[j] if hdr.units_row is not None else embedded
        if hdr.units_row is not None and not unit and embedded:
            unit = embedded
        units[j] = unit
    t_idx = _time_index(time_column, hdr, bases, keep, lay.ncols, p)
    t_name = hdr.names[t_idx]
    t_values = _numeric_column(frame[t_idx], t_name, lay.dec, lines, t_idx, p)
    t_unit = names.lookup(opts["units"], t_name, bases[t_idx]) or units[t_idx]
    timing, t_unit = _timing(t_values, t_name, bases[t_idx], t_unit, opts, lines, p)

    collected = assemble.Channels(p, opts)
    unit_line = hdr.units_line if hdr.units_row is not None else hdr.names_line
    for j in keep:
        if j == t_idx:
            continue
        col_name = hdr.names[j] or f"column {j + 1}"
        field = f"line {unit_line}, column {hdr.names[j]!r}"
        with collected.slot(hdr.names[j], field=field, base_name=bases[j]):
            values = _numeric_column(frame[j], col_name, lay.dec, lines, j, p)
            collected.add(
                assemble.make_channel(
                    hdr.names[j],
                    values,
                    units[j],
                    timing=timing,
                    source=p,
                    field=field,
                    options=opts,
                    base_name=bases[j],
                )
            )
    if len(keep) < 2:
        raise InputError(
            "only a time column, no channels",
            source=p,
            field=f"line {hdr.names_line}",
            expected="at least one data column besides time",
        )
    channels = collected.finish(expected="at least one numeric data column besides time")
    run_id, configuration, scalars = _run_fields(hdr.meta, p.stem, p)
    meta = {
        "header": hdr.meta,
        "csv": {
            "delimiter": lay.delim or " ",
            "decimal": lay.dec,
            "encoding": used_encoding,
            "names_line": hdr.names_line,
            "units_line": hdr.units_line if hdr.units_row is not None else None,
            "time_column": t_name,
            "time_unit": t_unit,
        },
        **collected.meta(),
    }
    return assemble.build_run(
        run_id,
        channels,
        source=p,
        hashes={str(p.resolve()): digest},
        options=opts,
        fmt="csv",
        configuration=configuration,
        scalars=scalars,
        meta=meta,
    )


def write_csv(
    path: str | Path,
    run: Run,
    *,
    units: dict[str, str] | None = None,
    time_unit: str = "s",
    delimiter: str = ",",
    decimal: str = ".",
    digits: int = 9,
    header: dict[str, Any] | None = None,
) -> Path:
    """Write a run as a DAQ-style CSV (metadata lines, names row, units row).

    All channels must share one time base.  Values are written with ``digits``
    significant digits in the unit ``units[name]`` (default SI).  The file is
    written to a temporary file and renamed, so a failure leaves no partial file.

    Parameters
    ----------
    path : str or Path
    run : Run
    units : dict, optional
        Unit to write each channel in, e.g. ``{"accel_plate_z": "g", "P1": "kPa"}``.
    time_unit : str
        ``"s"`` or ``"ms"`` ...
    delimiter, decimal : str
        ``";"`` with ``","`` writes a decimal-comma file.
    digits : int
        Significant digits.
    header : dict, optional
        Metadata lines ``key<delimiter>value`` written first (the run id is
        always written as ``Test number``).
    """
    from ..units import QUANTITY_SI, check_unit, convert
    from .atomic import atomic_write_bytes

    if decimal == "," and delimiter == ",":
        raise ParameterError(
            "decimal comma with comma delimiter", field="parameter 'decimal'", expected="delimiter ';' or tab"
        )
    chans = list(run)
    if not chans:
        raise ParameterError(f"run {run.id!r} has no channels", expected="at least one channel")
    t = chans[0].time
    for c in chans[1:]:
        if c.n != chans[0].n or not np.allclose(c.time, t, rtol=0, atol=1e-12):
            raise ParameterError(
                f"channel {c.name!r} has another time base than {chans[0].name!r}",
                expected="channels sampled at the same times (resample first)",
            )
    units = dict(units or {})
    cols, unit_row = [convert(t, "s", time_unit)], [time_unit]
    for c in chans:
        u = units.get(c.name, QUANTITY_SI[c.quantity])
        check_unit(u, c.quantity)
        cols.append(convert(c.values, c.unit, u))
        unit_row.append(u)
    fmt = f"%.{digits}g"
    out = io.StringIO()
    meta = {"Test number": run.id}
    if run.configuration:
        meta["Configuration"] = run.configuration
    vel = run.scalars.get("impact_velocity")
    if vel is not None:
        text = f"{fmt % vel.value} m/s"
        meta["Impact velocity"] = text.replace(".", ",") if decimal == "," else text
    meta.update(header or {})
    for k, v in meta.items():
        out.write(f"{k}{delimiter}{v}\n")
    out.write(delimiter.join(["Time"] + [c.name for c in chans]) + "\n")
    out.write(delimiter.join(unit_row) + "\n")
    table = np.column_stack(cols)
    for row in table:
        line = delimiter.join(fmt % v for v in row)
        if decimal == ",":
            line = line.replace(".", ",")
        out.write(line + "\n")
    if not all(math.isfinite(v) for v in table.ravel()):
        raise ParameterError(f"run {run.id!r} has non-finite values", expected="finite samples")
    return atomic_write_bytes(Path(path), out.getvalue().encode("utf-8"))
