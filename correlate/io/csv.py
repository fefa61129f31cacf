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


def _decode(raw: bytes, encoding: str | None, source) -> str:
    if encoding:
        try:
            return raw.decode(encoding)
        except (UnicodeDecodeError, LookupError) as exc:
            raise InputError(
                f"cannot decode as {encoding}: {exc}",
                source=source,
                expected="the encoding= option naming the file's encoding",
            ) from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")  # DAQ software on Windows writes ISO-8859-1/cp1252


def _split(line: str, delim: str | None) -> list[str]:
    if delim is None:
        return line.split()
    if '"' not in line:
        return line.split(delim)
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
        key, value = key.strip().strip('"'), value.strip().strip('"')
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


def read_csv(  # noqa: C901  (to split: issue 10)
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
        Text encoding; UTF-8, then ISO-8859-1 when omitted.
    **options
        Common reader options: ``channel_map`` ({file name: canonical name}),
        ``units`` ({file name: unit}), ``quantities``, ``run_id``,
        ``configuration``, ``uniform_tolerance``.

    Returns
    -------
    Run
        One channel per column except time, in SI units; the metadata lines in
        ``run.meta["header"]``.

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
    text = _decode(raw, encoding, p)
    if "\n" not in text and "\r" in text:  # old Mac line ends
        text = text.replace("\r", "\n")
    if not text.strip():
        raise InputError("the file is empty", source=p, expected="a names row and data lines")

    # Only the header and the last lines are handled line by line in Python;
    # the data block goes to pandas' C parser as one string (a DAQ file can
    # have millions of lines).  Line numbers are worked out when reporting.
    chunk = text[-200_000:]
    tail_lines = chunk.splitlines()[(1 if len(chunk) < len(text) else 0) :]
    tail = [ln for ln in tail_lines if ln.strip()][-50:]

    if delimiter is not None:
        if delimiter not in (",", ";", "\t", " "):
            raise ParameterError(
                f"unsupported delimiter {delimiter!r}",
                source=p,
                field="parameter 'delimiter'",
                expected="',', ';', '\\t' or ' '",
            )
        delim = None if delimiter == " " else delimiter
    else:
        delim = _sniff_delimiter(tail)
    if decimal is not None and decimal not in (".", ","):
        raise ParameterError(
            f"unsupported decimal mark {decimal!r}", source=p, field="parameter 'decimal'", expected="'.' or ','"
        )
    dec = decimal or _sniff_decimal(tail, delim)
    if dec == "," and delim == ",":
        raise ParameterError(
            "decimal comma with comma delimiter",
            source=p,
            field="parameter 'decimal'",
            expected="a ';' or tab delimiter for decimal-comma files",
        )
    ncols = Counter(len(_split(ln, delim)) for ln in tail).most_common(1)[0][0]
    if ncols < 2:
        raise InputError(
            f"the data lines have a single field (delimiter {_delim_name(delim)})",
            source=p,
            expected="a time column and at least one channel, separated by ',', ';' or tab",
        )

    def text_only(fields) -> bool:
        return len(fields) == ncols and not any(_is_number(f) for f in fields if f.strip())

    # Header lines up to the first all-numeric line: (line number, text, fields, offset after the line).
    head_lines: list[tuple[int, str, list[str], int]] = []
    pos, no = 0, 0
    while pos < len(text):
        nl = text.find("\n", pos)
        end = len(text) if nl < 0 else nl
        ln = text[pos:end].rstrip("\r")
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
    # The names (or units) row is the last text-only row above the data; lines
    # after it that are not all-numeric are data too (and reported if bad).
    head_idx = next((k for k in range(len(head_lines) - 1, -1, -1) if text_only(head_lines[k][2])), None)
    if head_idx is None:
        first = head_lines[0][0] if head_lines else 1
        raise InputError(
            "no names row before the data", source=p, field=f"line {first}", expected=f"a row of {ncols} column names"
        )
    units_row = None
    names_idx = head_idx
    if head_idx > 0 and text_only(head_lines[head_idx - 1][2]) and _looks_like_units(head_lines[head_idx][2]):
        units_row = [c.strip().strip("[]()").strip() for c in head_lines[head_idx][2]]
        names_idx = head_idx - 1
    names_line = head_lines[names_idx][0]
    header_names = [h.strip().strip('"') for h in head_lines[names_idx][2]]
    header = _parse_metadata([(n, ln) for n, ln, _, _ in head_lines[:names_idx]], delim)
    units_line = head_lines[head_idx][0]
    data_first_line = units_line + 1
    data_text = text[head_lines[head_idx][3] :]
    if not data_text.strip():
        raise InputError(
            "no data lines after the names row",
            source=p,
            field=f"line {names_line}",
            expected="one line of numbers per sample",
        )
    data_raw = None  # the data lines, split only when an error must be located

    def raw_lines() -> list[str]:
        nonlocal data_raw
        if data_raw is None:
            data_raw = data_text.split("\n")
        return data_raw

    def line_of(row: int) -> int:
        """File line number of data row ``row`` (blank lines are skipped rows)."""
        if no_blank:
            return data_first_line + row
        k = -1
        for i, ln in enumerate(raw_lines()):
            if ln.strip():
                k += 1
                if k == row:
                    return data_first_line + i
        return data_first_line + len(raw_lines())

    def field_count_error(line_number: int, ln: str) -> InputError:
        return InputError(
            f"{len(_split(ln.rstrip(chr(13)), delim))} fields where the names row has {ncols}",
            source=p,
            field=f"line {line_number}",
            expected=f"{ncols} fields separated by {_delim_name(delim)} on every line",
        )

    import pandas as pd

    try:
        with warnings.catch_warnings():
            # mixed types mean text in a numeric column: reported below with its line
            warnings.simplefilter("ignore", pd.errors.DtypeWarning)
            frame = pd.read_csv(
                io.StringIO(data_text),
                sep=delim if delim else r"\s+",
                header=None,
                names=list(range(ncols)),
                decimal=dec,
                skipinitialspace=True,
                engine="c" if delim else "python",
                skip_blank_lines=True,
            )
    except (ValueError, pd.errors.ParserError) as exc:
        # Too many fields on a line: find it (pandas counts lines its own way).
        for i, ln in enumerate(raw_lines()):
            if ln.strip() and len(_split(ln.rstrip("\r"), delim)) != ncols:
                raise field_count_error(data_first_line + i, ln) from None
        raise InputError(
            f"cannot parse the data: {exc}",
            source=p,
            field=f"line {data_first_line}",
            expected="numbers separated by the delimiter",
        ) from None
    stripped = data_text.rstrip()
    no_blank = len(frame) == stripped.count("\n") + 1
    if len(frame) == 0:
        raise InputError(
            "no data lines after the names row",
            source=p,
            field=f"line {names_line}",
            expected="one line of numbers per sample",
        )

    def cell(row: int, col: int) -> str:
        ln = raw_lines()[line_of(row) - data_first_line].rstrip("\r")
        fields = _split(ln, delim)
        if len(fields) != ncols:
            raise field_count_error(line_of(row), ln)
        return fields[col].strip()

    # Drop empty trailing columns (a delimiter at the end of every line).
    keep = [j for j in range(ncols) if header_names[j] or frame[j].notna().any()]
    columns: dict[int, np.ndarray] = {}
    for j in keep:
        col_name = header_names[j] or f"column {j + 1}"
        s = frame[j]
        if not pd.api.types.is_numeric_dtype(s.dtype):
            text_vals = s.astype(str).str.strip()
            if dec == ",":
                text_vals = text_vals.str.replace(",", ".", regex=False)
            num = pd.to_numeric(text_vals, errors="coerce")
            bad = np.flatnonzero(num.isna().to_numpy() & s.notna().to_numpy())
            if bad.size:
                r = int(bad[0])
                raise InputError(
                    f"text {cell(r, j)!r} in numeric column {col_name!r}",
                    source=p,
                    field=f"line {line_of(r)}, column {col_name!r}",
                    expected="a number",
                )
            values = num.to_numpy(dtype=np.float64)
        else:
            values = s.to_numpy(dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            r = int(bad[0])
            c = cell(r, j)
            what = "empty field" if not c else f"value {c!r}"
            raise InputError(
                f"{what} in column {col_name!r}",
                source=p,
                field=f"line {line_of(r)}, column {col_name!r}",
                expected="a finite number",
            )
        columns[j] = values

    # Names and units of each column.
    bases, units = {}, {}
    for j in keep:
        base, embedded = names.split_unit(header_names[j])
        bases[j] = base or f"column {j + 1}"
        unit = units_row[j] if units_row is not None else embedded
        if units_row is not None and not unit and embedded:
            unit = embedded
        units[j] = unit

    # Time column.
    t_idx = None
    if time_column is not None:
        if isinstance(time_column, int) and not isinstance(time_column, bool):
            if 0 <= time_column < ncols:
                t_idx = time_column
        else:
            wanted = str(time_column).strip().lower()
            for j in keep:
                if wanted in (header_names[j].lower(), bases[j].lower()):
                    t_idx = j
                    break
        if t_idx is None:
            raise InputError(
                f"no column {time_column!r} for time",
                source=p,
                field=f"line {names_line}",
                expected="time_column naming one of: " + ", ".join(header_names[j] for j in keep),
            )
    else:
        for j in keep:
            if names.is_time_name(bases[j]):
                t_idx = j
                break
        if t_idx is None:
            raise InputError(
                "no time column",
                source=p,
                field=f"line {names_line}",
                expected="a column named time, t, Time [s], Zeit ... or the time_column= option",
            )
    t_name = header_names[t_idx]
    t_unit = names.lookup(opts["units"], t_name, bases[t_idx]) or units[t_idx]
    if not t_unit:
        guess = "ms" if bases[t_idx].lower().endswith("_ms") else "s"
        warnings.warn(f"{p}: time column {t_name!r} has no unit; taken as {guess}", CorrelateWarning, stacklevel=2)
        t_unit = guess
    try:
        t_si, _, _ = to_si(columns[t_idx], t_unit, "time")
    except UnitError as exc:
        raise UnitError(
            f"time unit {t_unit!r}: {exc.problem}",
            source=p,
            field=f"column {t_name!r}",
            expected="a unit of time such as s or ms",
        ) from None
    timing = assemble.time_base(
        t_si, source=p, where=lambda i: f"line {line_of(i)}, column {t_name!r}", tolerance=opts["uniform_tolerance"]
    )

    channels = []
    for j in keep:
        if j == t_idx:
            continue
        unit_field = (
            f"line {units_line}, column {header_names[j]!r}"
            if units_row is not None
            else f"line {names_line}, column {header_names[j]!r}"
        )
        channels.append(
            assemble.make_channel(
                header_names[j],
                columns[j],
                units[j],
                timing=timing,
                source=p,
                field=unit_field,
                options=opts,
                base_name=bases[j],
            )
        )
    if not channels:
        raise InputError(
            "only a time column, no channels",
            source=p,
            field=f"line {names_line}",
            expected="at least one data column besides time",
        )

    run_id = p.stem
    found = _header_value(header, _RUN_ID_KEYS)
    if found and found[1].strip():
        run_id = found[1].strip()
    cfg = _header_value(header, _CONFIG_KEYS)
    scalars = []
    vel = _header_value(header, _VELOCITY_KEYS)
    if vel:
        s = assemble.scalar_from_text(
            "impact_velocity", vel[1], "m/s", quantity="velocity", source=p, field=f"key {vel[0]!r}"
        )
        if s is not None:
            scalars.append(s)
    meta = {
        "header": header,
        "csv": {
            "delimiter": delim or " ",
            "decimal": dec,
            "names_line": names_line,
            "units_line": units_line if units_row is not None else None,
            "time_column": t_name,
            "time_unit": t_unit,
        },
    }
    return assemble.build_run(
        run_id,
        channels,
        source=p,
        hashes={str(p.resolve()): digest},
        options=opts,
        fmt="csv",
        configuration=cfg[1] if cfg else None,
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
