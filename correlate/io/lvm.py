"""NI LabVIEW Measurement files (.lvm), the text format of LabVIEW's Write To Measurement File.

A file (NI, "Specification for the LabVIEW Measurement File (.lvm)")::

    LabVIEW Measurement                 <- first line: the format tag
    Writer_Version  2                   <- file header: tag <separator> value ...
    Separator       Tab                 <- Tab or Comma
    Decimal_Separator  ,                <- LVM 2.0 (LabVIEW 8.6); "." when absent
    Multi_Headings  Yes                 <- each segment has its own header (No: the first only)
    X_Columns       No                  <- No (time from X0, Delta_X), One (one X column), Multi (one per channel)
    Time_Pref       Relative            <- Absolute: X values are seconds since 1904-01-01
    ***End_of_Header***
                                        <- then one or more segments:
    Channels        2                   <- segment header: one value per channel
    Samples         1000    1000
    Y_Unit_Label    Volts   Newtons
    X_Dimension     Time    Time
    X0              0.0     0.0
    Delta_X         1.0E-4  1.0E-4
    ***End_of_Header***
    X_Value  Load  Force  Comment       <- names row
    0.0      1.2   3.4                  <- data rows (a comment in the last column)

Special blocks (``***Start_Special***`` ... ``***End_Special***``) are
skipped.  A channel that appears in several segments (a logging loop that
appends a segment per iteration) is one channel, its segments joined in
time; ``segment=k`` reads only the k-th segment (1-based).  Each channel's
unit is its ``Y_Unit_Label`` (or the ``units`` option); a channel without one,
with an X axis that is not time, or with empty cells among its samples is
skipped with a note unless it is needed (:class:`~correlate.io.assemble.Channels`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..data import Run
from ..errors import InputError, ParameterError
from . import assemble, names
from . import text as text_io

#: Options of :func:`read_lvm` beyond the common ones.
OPTIONS = ("segment", "encoding")

TAG = "LabVIEW Measurement"
END_OF_HEADER = "***End_of_Header***"
START_SPECIAL = "***Start_Special***"
END_SPECIAL = "***End_Special***"
_SEPARATORS = {"tab": "\t", "comma": ","}
#: An X0 this large is an absolute LabVIEW time stamp [s since 1904] (Time_Pref Absolute), made relative.
ABSOLUTE_X0 = 1.0e7


@dataclasses.dataclass
class _Segment:
    """One segment: its header tags, names, data rows and the line numbers of its rows."""

    number: int
    header: dict[str, list[str]]
    header_line: int
    names: list[str] | None = None
    rows: list[list[str]] = dataclasses.field(default_factory=list)
    lines: list[int] = dataclasses.field(default_factory=list)


def _fields(line: str, sep: str) -> list[str]:
    return [f.strip() for f in line.split(sep)]


def _number(text: str, dec: str) -> float:
    """A cell as a number; an empty cell is NaN (padding or a missing value)."""
    if not text:
        return math.nan
    return float(text.replace(dec, ".") if dec != "." else text)


class _Parser:
    """Walks the lines once: file header, then segments (header, names row, data rows)."""

    def __init__(self, lines: list[str], source):
        self.lines = lines
        self.source = source
        self.i = 0
        self.file_header: dict[str, str] = {}
        self.sep = "\t"
        self.segments: list[_Segment] = []

    def error(self, problem: str, line: int, expected: str) -> InputError:
        return InputError(problem, source=self.source, field=f"line {line}", expected=expected)

    def parse(self) -> None:
        if not self.lines or not self.lines[0].lstrip("\ufeff").startswith(TAG):
            raise self.error(f"the first line is not {TAG!r}", 1, "a LabVIEW Measurement (.lvm) file")
        self.i = 1
        self._file_header()
        while self.i < len(self.lines):
            line = self.lines[self.i]
            if not line.strip():
                self.i += 1
            elif line.strip().startswith(START_SPECIAL):
                self._skip_special()
            elif self._is_data(line) and self.segments:
                # Multi_Headings No: a later segment has no header of its own
                last = self.segments[-1]
                self.segments.append(_Segment(len(self.segments) + 1, last.header, self.i + 1, last.names))
                self._data()
            else:
                self._segment()

    def _file_header(self) -> None:
        while self.i < len(self.lines):
            line = self.lines[self.i]
            self.i += 1
            if line.strip().startswith(END_OF_HEADER):
                return
            key, _, value = line.partition(self.sep)
            if key.strip():
                value = value.strip()
                if self.sep == ",":
                    value = value.rstrip(",").strip()
                self.file_header[key.strip()] = value
        raise self.error(f"no {END_OF_HEADER} after the file header", len(self.lines), "a complete file header")

    def _skip_special(self) -> None:
        start = self.i + 1
        while self.i < len(self.lines):
            if self.lines[self.i].strip().startswith(END_SPECIAL):
                self.i += 1
                return
            self.i += 1
        raise self.error(f"{START_SPECIAL} without {END_SPECIAL}", start, "a closed special block")

    def _is_data(self, line: str) -> bool:
        first = line.split(self.sep, 1)[0].strip()
        if first == "":
            return True  # X_Columns No: an empty X field
        try:
            _number(first, self.decimal)
        except ValueError:
            return False
        return True

    @property
    def decimal(self) -> str:
        return self.file_header.get("Decimal_Separator", ".") or "."

    def _segment(self) -> None:
        seg = _Segment(len(self.segments) + 1, {}, self.i + 1)
        while self.i < len(self.lines):
            line = self.lines[self.i]
            self.i += 1
            if line.strip().startswith(END_OF_HEADER):
                break
            fields = line.split(self.sep)
            if fields[0].strip():
                seg.header[fields[0].strip()] = [f.strip() for f in fields[1:]]
        else:
            raise self.error(f"segment header without {END_OF_HEADER}", seg.header_line, "a complete segment header")
        if "Channels" not in seg.header:
            raise self.error("segment header has no 'Channels' tag", seg.header_line, "Channels <number>")
        while self.i < len(self.lines) and not self.lines[self.i].strip():
            self.i += 1
        if self.i < len(self.lines) and self.lines[self.i].split(self.sep, 1)[0].strip() == "X_Value":
            seg.names = _fields(self.lines[self.i], self.sep)
            self.i += 1
        self.segments.append(seg)
        self._data()

    def _data(self) -> None:
        seg = self.segments[-1]
        while self.i < len(self.lines):
            line = self.lines[self.i]
            if not line.strip() or not self._is_data(line):
                return
            seg.rows.append(line.split(self.sep))
            seg.lines.append(self.i + 1)
            self.i += 1


def _tag(seg: _Segment, key: str, k: int) -> str | None:
    """The segment header value of ``key`` for channel ``k`` (0-based), or None."""
    values = seg.header.get(key)
    if not values or k >= len(values) or not values[k]:
        return None
    return values[k]


def _channel_count(seg: _Segment, source) -> int:
    text = _tag(seg, "Channels", 0)
    try:
        n = int(text)
    except (TypeError, ValueError):
        raise InputError(
            f"'Channels' is {text!r}", source=source, field=f"line {seg.header_line}", expected="a number of channels"
        ) from None
    if n < 0 or n > 100_000:
        raise InputError(
            f"'Channels' is {n}", source=source, field=f"line {seg.header_line}", expected="a number of channels"
        )
    return n


def _columns(x_columns: str, n: int) -> list[tuple[int | None, int]]:
    """``[(x column or None, value column)]`` per channel for the X_Columns setting."""
    if x_columns == "multi":
        return [(2 * k, 2 * k + 1) for k in range(n)]
    if x_columns == "no":
        return [(None, 1 + k) for k in range(n)]
    return [(0, 1 + k) for k in range(n)]


def _column(seg: _Segment, col: int, dec: str, source) -> np.ndarray:
    out = np.empty(len(seg.rows))
    for r, row in enumerate(seg.rows):
        cell = row[col].strip() if col < len(row) else ""
        try:
            out[r] = _number(cell, dec)
        except ValueError:
            raise InputError(
                f"text {cell[:40]!r} in a number column",
                source=source,
                field=f"line {seg.lines[r]}, column {col + 1}",
                expected="a number",
            ) from None
    return out


def _segment_channel(seg: _Segment, k: int, cols, x_columns: str, dec: str, source) -> dict[str, Any]:
    """Samples, times [s], unit and name of channel ``k`` of a segment.

    The segment header has one value per data column after its tag: with
    X_Columns Multi a channel's values stand under its X column.
    """
    x_col, v_col = cols
    h = 2 * k if x_columns == "multi" else k
    name = (seg.names[v_col] if seg.names and v_col < len(seg.names) else "") or ("Untitled" + (f" {k}" if k else ""))
    field = f"segment {seg.number}, channel {name!r} (line {seg.header_line})"
    values = _column(seg, v_col, dec, source)
    # The extent of the column: rows after the last value are padding of a
    # shorter channel.  The Samples tag is not used for it: logging VIs that
    # append rows leave it at 1 (LabVIEW's own reader ignores it too).
    filled = np.flatnonzero(~np.isnan(values))
    n = int(filled[-1]) + 1 if filled.size else 0
    values = values[:n]
    empty = np.flatnonzero(np.isnan(values))
    info = {"name": name, "field": field, "values": values, "unit": _tag(seg, "Y_Unit_Label", h), "rows": seg.lines}
    info["problem"] = None
    if n == 0:
        info["problem"] = InputError("no samples", source=source, field=field, expected="samples")
    elif empty.size:
        info["problem"] = InputError(
            "empty cell among the samples",
            source=source,
            field=f"line {seg.lines[int(empty[0])]}, channel {name!r}",
            expected="a number in every sample",
        )
    dim = (_tag(seg, "X_Dimension", h) or "Time").strip()
    if dim.lower() != "time" and info["problem"] is None:
        info["problem"] = InputError(
            f"the X axis is {dim!r}, not time", source=source, field=field, expected="X_Dimension Time"
        )
    try:
        info["time"] = _segment_times(seg, h, x_col, n, dec, source, field)
    except InputError as exc:  # refuses the file only when the channel is needed
        info["time"] = np.arange(n, dtype=np.float64)
        info["problem"] = info["problem"] or exc
    return info


def _segment_times(seg: _Segment, h: int, x_col: int | None, n: int, dec: str, source, field: str) -> np.ndarray:
    """Sample times [s]: X0 + i Delta_X without X columns, else the channel's X column."""
    if x_col is None:
        x0 = _header_number(seg, "X0", h, dec, source, field, default=0.0)
        dx = _header_number(seg, "Delta_X", h, dec, source, field, default=None)
        if dx is None or not dx > 0:
            raise InputError(
                "no positive Delta_X for a file without X columns",
                source=source,
                field=field,
                expected="Delta_X <sample interval [s]>",
            )
        return x0 + dx * np.arange(n)
    x = _column(seg, x_col, dec, source)[:n]
    if np.isnan(x).any():
        j = int(np.argmax(np.isnan(x)))
        raise InputError(
            "empty X value", source=source, field=f"line {seg.lines[j]}", expected="an X value for every sample"
        )
    return x


def _header_number(seg, key, k, dec, source, field, *, default):
    text = _tag(seg, key, k)
    if text is None:
        return default
    try:
        value = _number(text, dec)
    except ValueError:
        raise InputError(f"{key} is {text!r}", source=source, field=field, expected="a number") from None
    if not math.isfinite(value):
        raise InputError(f"{key} is {text!r}", source=source, field=field, expected="a finite number")
    return value


def _gather(parser: _Parser, segment: int | None, source) -> dict[str, list[dict]]:
    """Channel name -> its pieces, one per segment, in file order."""
    x_columns = parser.file_header.get("X_Columns", "One").strip().lower()
    if x_columns not in ("no", "one", "multi"):
        raise InputError(
            f"X_Columns is {x_columns!r}", source=source, field="key 'X_Columns'", expected="No, One or Multi"
        )
    segments = parser.segments
    if segment is not None:
        if isinstance(segment, bool) or not isinstance(segment, int) or not 1 <= segment <= len(segments):
            raise ParameterError(
                f"no segment {segment!r}",
                source=source,
                field="parameter 'segment'",
                expected=f"a segment number 1..{len(segments)}",
            )
        segments = [segments[segment - 1]]
    pieces: dict[str, list[dict]] = {}
    for seg in segments:
        n = _channel_count(seg, source)
        seen: dict[str, int] = {}
        for k, cols in enumerate(_columns(x_columns, n)):
            info = _segment_channel(seg, k, cols, x_columns, parser.decimal, source)
            if info["name"] in seen:  # the same name twice in one segment
                seen[info["name"]] += 1
                info["name"] = f"{info['name']} ({seen[info['name']]})"
            seen.setdefault(info["name"], 1)
            pieces.setdefault(info["name"], []).append(info)
    return pieces


def read_lvm(path: str | Path, *, segment: int | None = None, encoding: str | None = None, **options) -> Run:
    """Read a LabVIEW Measurement (.lvm) file into a Run.

    Parameters
    ----------
    path : str or Path
    segment : int, optional
        Read only this segment (1-based); default every segment, a channel's
        segments joined in time.
    encoding : str, optional
        Text encoding; when omitted a byte-order mark, UTF-8, windows-1252, then ISO-8859-1.
    **options
        Common reader options (``channel_map``, ``units``, ``run_id`` ...).

    Returns
    -------
    Run
        ``run.meta["lvm"]`` holds the file header; ``run.meta["skipped_channels"]``
        the channels not read and why.
    """
    p = assemble.check_exists(path)
    opts = assemble.check_options(options, OPTIONS, p, "LVM")
    if p.is_dir():
        raise InputError("is a folder, not an LVM file", source=p, expected="a .lvm file")
    raw = p.read_bytes()
    if not raw.strip():
        raise InputError("the file is empty", source=p, expected="a LabVIEW Measurement (.lvm) file")
    text, used = text_io.decode(raw, p, encoding)
    parser = _Parser(text_io.split_lines(text), p)
    _parse(parser)
    if not parser.segments:
        raise InputError("no data segment", source=p, expected="a segment header and data after the file header")
    pieces = _gather(parser, segment, p)
    collected = assemble.Channels(p, opts)
    first_x0 = None
    absolute = parser.file_header.get("Time_Pref", "").strip().lower() == "absolute"
    for name, parts in pieces.items():
        base, embedded = names.split_unit(name, only_units=True)
        with collected.slot(name, field=parts[0]["field"], base_name=base):
            for part in parts:
                if part["problem"] is not None:
                    raise part["problem"]
            t = np.concatenate([part["time"] for part in parts])
            if absolute and t.size and abs(t[0]) >= ABSOLUTE_X0:
                first_x0 = float(t[0]) if first_x0 is None else first_x0
                t = t - first_x0  # seconds since 1904 made relative to the first sample
            values = np.concatenate([part["values"] for part in parts])
            timing = assemble.time_base(
                t, source=p, where=lambda i, ps=parts: _where(ps, i), tolerance=opts["uniform_tolerance"]
            )
            unit = parts[0]["unit"] or embedded
            collected.add(
                assemble.make_channel(
                    name,
                    values,
                    unit,
                    timing=timing,
                    source=p,
                    field=parts[0]["field"] + ", Y_Unit_Label",
                    options=opts,
                    base_name=base,
                    meta={"lvm_segments": len(parts)},
                )
            )
    channels = collected.finish()
    meta = {
        "lvm": dict(parser.file_header),
        "lvm_segments": len(parser.segments),
        "encoding": used,
        **collected.meta(),
    }
    if first_x0 is not None:
        meta["lvm_absolute_start_s"] = first_x0
    return assemble.build_run(
        p.stem,
        channels,
        source=p,
        hashes={str(p.resolve()): assemble.sha256_bytes(raw)},
        options=opts,
        fmt="lvm",
        meta=meta,
    )


def _parse(parser: _Parser) -> None:
    """Parse, with the separator the file header names (Tab unless it says Comma)."""
    lines = parser.lines
    for line in lines[1:40]:  # the Separator tag is near the top; read it before splitting anything
        key, _, value = line.replace(",", "\t", 1).partition("\t")
        if key.strip() == "Separator":
            parser.sep = _SEPARATORS.get(value.strip().strip("\t,").lower(), "\t")
            break
    parser.parse()


def _where(parts: list[dict], i: int) -> str:
    """Where sample ``i`` of a channel joined from segments sits in the file."""
    for part in parts:
        if i < part["values"].size:
            return f"line {part['rows'][i]}"
        i -= part["values"].size
    return "the last line"
