"""ISO/TS 13499 (MME), the crash and impact test data exchange format.

A test is a folder (often delivered as .zip or .tar.gz)::

    <test>/<test>.mme            test header: Test number, Impact velocity, Comments ...
    <test>/Channel/<test>.chn    channel list: Name of channel 001 ... = code / description
    <test>/Channel/<test>.001    one file per channel: header keys, then one value a line
    ...

Every header line is a key padded to 28 characters, a colon and the value;
``NOVALUE`` means empty; lines end in CR/LF; text is ISO-8859-1 or UTF-8.
File and folder names are matched case-insensitively.

The 16-character channel code is decoded into the quantity, the location,
the direction and the filter class the lab applied (``meta["cfc"]``), and a
canonical channel name is derived from it unless the channel's "Name of the
channel" already is one (the mapping is in docs/formats.md).  Time is implicit
(``Time of first sample`` + ``Sampling interval``) or explicit (``Reference
channel`` naming a time channel, which is not returned as a channel itself).

:func:`write_mme` writes a Run in this format (folder, .zip or .tar.gz), used
to build test data and to export to tools that read MME.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import struct
import tarfile
import warnings
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from ..data import Channel, Run
from ..errors import CorrelateWarning, InputError, ParameterError, UnitError
from ..units import QUANTITY_SI, check_unit, convert
from . import assemble, names
from . import text as text_io
from .atomic import atomic_folder, atomic_path

#: Options of :func:`read_mme` beyond the common ones.
OPTIONS = ()

KEY_WIDTH = 28
NOVALUE = "NOVALUE"

#: Physical dimension (code characters 13-14) -> quantity.
DIMENSIONS: dict[str, str] = {
    "AC": "acceleration",
    "VE": "velocity",
    "DS": "displacement",
    "FO": "force",
    "PR": "pressure",
    "TE": "temperature",
    "MO": "moment",
    "AN": "angle",
    "AV": "angular_velocity",
    "AA": "angular_acceleration",
    "EN": "energy",
    "VO": "voltage",
    "MA": "mass",
    "TI": "time",
}

#: Filter class (code character 16) -> CFC (None: unfiltered or not a CFC).
FILTER_CLASSES: dict[str, int | None] = {"0": None, "A": 1000, "B": 600, "C": 180, "D": 60, "S": None, "X": None}

#: Test object (code character 1).
TEST_OBJECTS = {"B": "barrier", "D": "dummy", "H": "impactor", "S": "sled", "T": "test rig"}

#: Main location (code characters 3-6) -> body used in canonical names.
MAIN_LOCATIONS: dict[str, str] = {
    "IMPA": "impactor",
    "SLED": "sled",
    "AIRB": "bag",
    "PLAT": "plate",
    "LAND": "lander",
    "SPHE": "sphere",
    "TEND": "tendon",
    "WALL": "wall",
    "BARR": "barrier",
    "HEAD": "head",
    "CHST": "chest",
    "PELV": "pelvis",
    "VEHC": "vehicle",
    "TRSL": "rig",
    "BASE": "base",
}
_BODY_TO_MAIN = {v: k for k, v in MAIN_LOCATIONS.items()}
_BODY_TO_MAIN["impactor"] = "IMPA"
_BODY_TO_OBJECT = {"impactor": "H", "plate": "H", "sphere": "H", "sled": "S", "barrier": "B", "wall": "B"}
_QUANTITY_TO_DIM = {q: d for d, q in DIMENSIONS.items()}
_CFC_TO_CLASS = {1000: "A", 600: "B", 180: "C", 60: "D"}

TIME_CODE = "T0TIME000000TI00"


#: What zipfile, tarfile and zlib raise on a damaged archive: a cut file, a bad header byte
#: (a member name that is not UTF-8), an unknown compression, an encrypted member.
_ARCHIVE_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    OSError,
    EOFError,
    UnicodeDecodeError,
    ValueError,
    NotImplementedError,
    RuntimeError,
    struct.error,
    zlib.error,
)


# --- the container: folder, zip or tar ----------------------------------------------------
class _Container:
    """Files of an MME test by lower-case relative path, from a folder or an archive."""

    def __init__(self, path: Path):
        self.path = path
        self.kind = "folder"
        self.files: dict[str, str] = {}  # lower-case posix path -> real name
        self.hashes: dict[str, str] = {}
        self._zip = self._tar = None
        self._data: dict[str, bytes] = {}
        name = path.name.lower()
        if path.is_dir():
            for f in sorted(path.rglob("*")):
                if f.is_file():
                    rel = f.relative_to(path).as_posix()
                    self.files[rel.lower()] = rel
        elif name.endswith(".zip") or zipfile.is_zipfile(path):
            self.kind = "zip"
            try:
                self._zip = zipfile.ZipFile(path)
                for info in self._zip.infolist():
                    if not info.is_dir():
                        self.files[info.filename.lower()] = info.filename
            except _ARCHIVE_ERRORS as exc:
                raise InputError(
                    f"not a readable zip archive ({type(exc).__name__}: {exc})",
                    source=path,
                    expected="a complete .zip file (truncated download?)",
                ) from None
            self.hashes[str(path.resolve())] = assemble.sha256_file(path)
        elif name.endswith((".tar.gz", ".tgz", ".tar", ".tar.bz2", ".tar.xz")):
            self.kind = "tar"
            try:
                with tarfile.open(path, "r:*") as tar:
                    for member in tar:
                        if member.isfile():
                            f = tar.extractfile(member)
                            self._data[member.name.lower()] = f.read()
                            self.files[member.name.lower()] = member.name
            except (tarfile.TarError, *_ARCHIVE_ERRORS) as exc:
                raise InputError(
                    f"not a readable tar archive ({type(exc).__name__}: {exc})",
                    source=path,
                    expected="a complete .tar.gz file (truncated download?)",
                ) from None
            self.hashes[str(path.resolve())] = assemble.sha256_file(path)
        else:
            raise InputError(
                "not an MME folder or archive", source=path, expected="a folder, .mme file, .zip or .tar.gz"
            )

    def display(self, key: str) -> str:
        real = self.files[key]
        return str(self.path / real) if self.kind == "folder" else f"{self.path}!{real}"

    def read(self, key: str) -> bytes:
        real = self.files[key]
        if self.kind == "folder":
            p = self.path / real
            data = p.read_bytes()
            self.hashes[str(p.resolve())] = assemble.sha256_bytes(data)
            return data
        if self.kind == "zip":
            try:
                return self._zip.read(real)
            except _ARCHIVE_ERRORS as exc:
                raise InputError(
                    f"cannot extract {real!r} ({type(exc).__name__}: {exc})",
                    source=self.path,
                    expected="a complete .zip file (truncated download?)",
                ) from None
        return self._data[key]

    def close(self):
        if self._zip is not None:
            self._zip.close()


# --- header lines --------------------------------------------------------------------------
def decode_text(data: bytes, source=None) -> str:
    """Text of an MME file: byte-order mark, UTF-8, windows-1252, then ISO-8859-1 (see :mod:`correlate.io.text`)."""
    return text_io.decode(data, source)[0]


def text_lines(data: bytes, source=None) -> list[str]:
    """Lines of an MME file, split on CR/LF only (a windows-1252 "…" is not a line break)."""
    return text_io.split_lines(decode_text(data, source))


def parse_lines(
    lines: list[str], source: str, *, stop_at_data: bool = False
) -> tuple[list[tuple[int, str, str | None]], int]:
    """``Key   :value`` lines -> [(line number, key, value or None)].

    With ``stop_at_data`` parsing stops at the first line without a colon
    (the first sample of a channel file); the index of that line is returned.
    """
    entries = []
    append = entries.append
    for i, line in enumerate(lines):  # a header may have 300,000 lines: keep the loop lean
        key, sep, value = line.partition(":")
        if not sep:
            if not line.strip():
                continue
            if stop_at_data:
                return entries, i
            raise InputError(
                f"line {line.strip()[:40]!r} is not 'key: value'",
                source=source,
                field=f"line {i + 1}",
                expected="a key padded to 28 characters, ':' and the value",
            )
        value = value.strip()
        if not value or (len(value) == 7 and value.upper() == NOVALUE):
            value = None
        append((i + 1, key.strip(), value))
    return entries, len(lines)


class _Header:
    """Key lookup, case-insensitive, remembering line numbers for errors."""

    def __init__(self, entries, source: str):
        self.source = source
        self.entries = entries
        self._first: dict[str, tuple[int, str | None]] = {}
        self._values: dict[str, list[str]] = {}  # lower-case key -> its values (not NOVALUE), in file order
        self._raw: dict[str, list] = {}  # key as written -> every value, in file order (for as_dict)
        lowered: dict[str, str] = {}
        for no, key, value in entries:  # one pass: a header may repeat a key 300,000 times
            raw = self._raw.get(key)
            if raw is None:
                raw = self._raw[key] = []
                low = lowered[key] = key.lower()
                self._first.setdefault(low, (no, value))
            raw.append(value)
            if value is not None:
                low = lowered[key]
                vals = self._values.get(low)
                if vals is None:
                    vals = self._values[low] = []
                vals.append(value)

    def get(self, key: str, default=None):
        hit = self._first.get(key.lower())
        return default if hit is None or hit[1] is None else hit[1]

    def has(self, key: str) -> bool:
        return key.lower() in self._first

    def all(self, key: str) -> list[str]:
        return list(self._values.get(key.lower(), ()))

    def line(self, key: str) -> str:
        hit = self._first.get(key.lower())
        return f"line {hit[0]}, key {key!r}" if hit else f"key {key!r}"

    def need(self, key: str, expected: str) -> str:
        value = self.get(key)
        if value is None:
            what = "required key has no value (NOVALUE)" if self.has(key) else "required key is missing"
            raise InputError(what, source=self.source, field=self.line(key), expected=expected)
        return value

    def number(self, key: str, expected: str) -> float:
        text = self.need(key, expected)
        try:
            value = float(text.replace(",", ".") if "." not in text else text)
        except ValueError:
            raise InputError(
                f"{text!r} is not a number", source=self.source, field=self.line(key), expected=expected
            ) from None
        if not math.isfinite(value):
            raise InputError(
                f"{text!r} is not a finite number", source=self.source, field=self.line(key), expected=expected
            )
        return value

    def as_dict(self) -> dict[str, Any]:
        """Keys in file order; a repeated key (Comments) gives the list of its values."""
        return {k: v[0] if len(v) == 1 else list(v) for k, v in self._raw.items()}


# --- channel codes -------------------------------------------------------------------------
def decode_code(code: str) -> dict[str, Any]:
    """Decode a 16-character ISO/TS 13499 channel code.

    Returns
    -------
    dict
        ``test_object``, ``position``, ``main_location``, ``fine_location``
        (characters 7-12), ``dimension``, ``direction``, ``filter_class``,
        ``quantity`` (or None), ``cfc`` (or None) and ``default_name``: the
        canonical channel name derived from the code (None when none fits).

    Examples
    --------
    >>> decode_code("H0IMPA000000ACZC")["default_name"]
    'accel_impactor_z'
    >>> decode_code("T1AIRB000000PR0A")["default_name"], decode_code("T1AIRB000000PR0A")["cfc"]
    ('P1', 1000)
    """
    c = code.strip().upper()
    if len(c) != 16:
        return {"code": code, "quantity": None, "cfc": None, "default_name": None, "direction": None}
    obj, pos, main, fine, dim, dirc, filt = c[0], c[1], c[2:6], c[6:12], c[12:14], c[14], c[15]
    quantity = DIMENSIONS.get(dim)
    direction = dirc.lower() if dirc in "XYZR" else None
    body = MAIN_LOCATIONS.get(main, main.lower() if main.isalpha() else None)
    number = (
        int(pos) if pos.isdigit() and pos != "0" else (int(fine[:2]) if fine[:2].isdigit() and int(fine[:2]) > 0 else 1)
    )
    name = None
    if body is not None:
        if dim == "AC" and direction:
            name = f"accel_{body}_{direction}"
        elif dim == "VE" and direction:
            name = f"vel_{body}_{direction}"
        elif dim == "DS" and direction:
            name = f"disp_{body}_{direction}"
        elif dim == "PR" and main == "AIRB":
            name = f"P{number}"
        elif dim == "TE" and main == "AIRB":
            name = f"Tgas{number}"
        elif dim == "FO" and main == "TEND":
            name = f"F{number}"
        elif dim == "FO":
            name = f"force_{body}"
    return {
        "code": c,
        "test_object": TEST_OBJECTS.get(obj, "vehicle" if obj.isdigit() else obj),
        "position": pos,
        "main_location": main,
        "fine_location": fine,
        "dimension": dim,
        "direction": direction,
        "filter_class": filt,
        "quantity": quantity,
        "cfc": FILTER_CLASSES.get(filt),
        "default_name": name,
        "body": body,
    }


def encode_code(ch: Channel) -> str:
    """A 16-character channel code for a channel with a canonical name (inverse of :func:`decode_code`)."""
    found = names.canonical(ch.name)
    meta = ch.meta
    dim = _QUANTITY_TO_DIM.get(ch.quantity, "00")
    direction = (meta.get("direction") or "0")[:1].upper()
    if direction not in "XYZR":
        direction = "0"
    cfc = meta.get("cfc")
    filt = "0" if cfc is None else _CFC_TO_CLASS.get(int(cfc), "S") if isinstance(cfc, (int, float)) else "S"
    obj, pos, main, fine = "T", "0", "0000", "000000"
    if found is not None:
        cname = found[0]
        m = re.match(r"^(accel|vel|disp)_([a-z0-9]+)_([xyzr])$", cname)
        if m:
            body = m.group(2)
            main = _BODY_TO_MAIN.get(body, (body.upper() + "0000")[:4])
            obj = _BODY_TO_OBJECT.get(body, "T")
            direction = m.group(3).upper()
        elif re.match(r"^(P|Tgas)\d+$", cname):
            k = int(re.sub(r"\D", "", cname))
            main = "AIRB"
            pos, fine = (str(k), "000000") if k <= 9 else ("0", f"{k:02d}0000")
        elif re.match(r"^F\d+$", cname):
            k = int(cname[1:])
            main = "TEND"
            pos, fine = (str(k), "000000") if k <= 9 else ("0", f"{k:02d}0000")
        elif cname.startswith("force_"):
            body = cname[6:]
            main = _BODY_TO_MAIN.get(body, (body.upper() + "0000")[:4])
            obj = _BODY_TO_OBJECT.get(body, "T")
    return f"{obj}{pos}{main}{fine}{dim}{direction}{filt}"


# --- reading -------------------------------------------------------------------------------
def _find_mme(cont: _Container, wanted: str | None) -> str:
    if wanted is not None:
        return wanted
    found = sorted((k for k in cont.files if k.endswith(".mme")), key=lambda k: (k.count("/"), k))
    if not found:
        raise InputError(
            "no .mme test header file",
            source=cont.path,
            expected="an ISO/TS 13499 test: <test>.mme and a Channel folder",
        )
    if len(found) > 1 and found[0].count("/") == found[1].count("/"):
        raise InputError(
            f"{len(found)} .mme files: {', '.join(cont.files[k] for k in found)}",
            source=cont.path,
            expected="one test per folder or archive (give the .mme file)",
        )
    return found[0]


def _read_samples(lines: list[str], start: int, source) -> tuple[np.ndarray, np.ndarray | None]:
    """The values after the header, one a line (blank lines ignored).

    Returns ``(values, missing)``: ``NOVALUE`` samples are NaN in ``values``
    and True in ``missing`` (None when every sample is there).
    """
    data = [ln for ln in lines[start:] if ln.strip()]
    try:
        return np.array(data, dtype=np.float64), None
    except ValueError:
        pass
    missing = np.array([ln.strip().upper() == NOVALUE for ln in data], dtype=bool)
    if missing.any():
        data = ["nan" if m else ln for ln, m in zip(data, missing)]
        try:
            return np.array(data, dtype=np.float64), missing
        except ValueError:
            pass
    for i in range(start, len(lines)):  # find the line to report
        ln = lines[i]
        if not ln.strip() or ln.strip().upper() == NOVALUE:
            continue
        try:
            float(ln)
        except ValueError:
            raise InputError(
                f"{ln.strip()[:40]!r} is not a number",
                source=source,
                field=f"line {i + 1}",
                expected="one sample value a line (or NOVALUE)",
            ) from None
    raise InputError("cannot read the samples", source=source, expected="one sample value a line")


def _line_of_sample(lines: list[str], start: int, index: int) -> int:
    k = -1
    for i in range(start, len(lines)):
        if lines[i].strip():
            k += 1
            if k == index:
                return i + 1
    return len(lines)


def read_mme(path: str | Path, **options) -> Run:
    """Read an ISO/TS 13499 test (folder, .mme file, .zip, .tar.gz) into a Run.

    Parameters
    ----------
    path : str or Path
        The test folder, its ``.mme`` file, or an archive holding them.
    **options
        Common reader options: ``channel_map`` (keys may be the channel code,
        the "Name of the channel" or the derived name), ``units``,
        ``quantities``, ``run_id``, ``configuration``, ``uniform_tolerance``.

    Returns
    -------
    Run
        Channels in SI; each channel's ``meta`` has ``cfc`` (the filter class
        the lab applied, None when unfiltered), ``mme_code`` and the decoded
        code fields; ``run.meta["mme"]`` holds the test header keys; the
        ``Impact velocity`` key becomes the scalar ``impact_velocity``.
        ``NOVALUE`` samples are NaN, counted in ``meta["missing_samples"]``
        (with a warning); a channel that cannot be read and is not needed
        is skipped (``run.meta["skipped_channels"]``).
    """
    p = assemble.check_exists(path)
    opts = assemble.check_options(options, OPTIONS, p, "MME")
    wanted = None
    if p.is_file() and p.suffix.lower() == ".mme":
        root = p.parent
        wanted = p.name.lower()
    else:
        root = p
    cont = _Container(root)
    try:
        return _read_container(cont, wanted, opts)
    finally:
        cont.close()


def _read_test_header(cont: _Container, mme_key: str) -> _Header:
    mme_src = cont.display(mme_key)
    entries, _ = parse_lines(text_lines(cont.read(mme_key), mme_src), mme_src)
    if not entries:
        raise InputError("the test header is empty", source=mme_src, expected="ISO/TS 13499 test header keys")
    head = _Header(entries, mme_src)
    if head.get("Data format edition number") is None:
        # pyisomme and most tools read such files; the edition changes nothing the workbench reads
        warnings.warn(
            f"{mme_src}: no 'Data format edition number'; read as ISO/TS 13499 edition 1.6",
            CorrelateWarning,
            stacklevel=4,
        )
    head.need("Test number", "the test number")
    return head


def _channel_list(cont: _Container, mme_key: str) -> tuple[str, list[tuple[int, str, str | None]]]:
    """The .chn file beside the .mme file and its 'Name of channel NNN' entries."""
    base = str(PurePosixPath(mme_key).parent)
    prefix = "" if base == "." else base + "/"
    chn_keys = sorted(
        k
        for k in cont.files
        if k.startswith(prefix + "channel/") and k.endswith(".chn") and k.count("/") == prefix.count("/") + 1
    )
    if not chn_keys:
        raise InputError(
            "no Channel/<test>.chn channel list",
            source=cont.path,
            field=f"{prefix}Channel/",
            expected="a Channel folder with a .chn file",
        )
    stem = PurePosixPath(mme_key).stem
    chn_key = next((k for k in chn_keys if PurePosixPath(k).stem == stem), chn_keys[0])
    chn_src = cont.display(chn_key)
    chn_entries, _ = parse_lines(text_lines(cont.read(chn_key), chn_src), chn_src)
    chn = _Header(chn_entries, chn_src)
    listed = [(no, k, v) for no, k, v in chn_entries if re.match(r"^name of channel\s+\d+$", k, re.I)]
    if chn.has("Number of channels"):
        n_decl = int(chn.number("Number of channels", "the number of channels"))
        if n_decl != len(listed):
            raise InputError(
                f"'Number of channels' is {n_decl} but {len(listed)} channels are listed",
                source=chn_src,
                field=chn.line("Number of channels"),
                expected="one 'Name of channel NNN' line per channel",
            )
    if not listed:
        raise InputError(
            "no channels listed",
            source=chn_src,
            field="key 'Name of channel 001'",
            expected="'Name of channel 001' ... lines",
        )
    return chn_key, listed


def _read_channel_file(cont: _Container, chn_key: str, no: int, key: str, value: str | None) -> dict[str, Any]:
    """Header, samples and code of the channel file a .chn entry names."""
    chn_src = cont.display(chn_key)
    chn_stem = PurePosixPath(cont.files[chn_key]).stem  # as spelled, for messages; keys are lower-case
    folder = str(PurePosixPath(chn_key).parent) + "/"
    num = re.search(r"(\d+)$", key).group(1)
    ch_key = f"{folder}{chn_stem}.{num}".lower()
    if ch_key not in cont.files:
        alt = [k for k in cont.files if k.startswith(folder) and re.search(rf"\.0*{int(num)}$", k)]
        if not alt:
            raise InputError(
                f"channel file {chn_stem}.{num} is missing",
                source=chn_src,
                field=f"line {no}, key {key!r}",
                expected=f"a file Channel/{chn_stem}.{num}",
            )
        ch_key = alt[0]
    src = cont.display(ch_key)
    lines = text_lines(cont.read(ch_key), src)
    ch_entries, start = parse_lines(lines, src, stop_at_data=True)
    hdr = _Header(ch_entries, src)
    code = hdr.get("Channel code") or (value.split("/")[0].strip() if value else "")
    item = {
        "num": num,
        "src": src,
        "hdr": hdr,
        "lines": lines,
        "start": start,
        "code": code,
        "listed": value,
        "stem": chn_stem,
        "values": None,
        "missing": None,
        "error": None,
    }
    try:
        values, missing = _read_samples(lines, start, src)
        if values.size == 0:
            raise InputError("no samples", source=src, field=f"line {start + 1}", expected="one sample value a line")
        if hdr.get("Number of samples") is not None:
            n_decl = int(hdr.number("Number of samples", "the number of samples"))
            if n_decl != values.size:
                raise InputError(
                    f"'Number of samples' is {n_decl} but the file holds {values.size} values",
                    source=src,
                    field=hdr.line("Number of samples"),
                    expected="as many values as 'Number of samples' says",
                )
        if not code and hdr.get("Name of the channel") is None:
            hdr.need("Channel code", "the 16-character channel code")
        item["values"], item["missing"] = values, missing
    except InputError as exc:
        item["error"] = exc  # raised or noted when the channel is built (a time base must read)
    return item


def _reference_of(item) -> str | None:
    """The time channel an explicit-time channel names, or None (implicit time)."""
    hdr = item["hdr"]
    ref = hdr.get("Reference channel")
    if ref is None or ref.strip().lower() == "implicit":
        return None
    if ref.strip().lower() == "explicit":
        return hdr.need("Reference channel name", "the name or code of the time channel")
    return ref.strip()


def _find_reference(ref: str, item, parsed: list[dict]) -> dict:
    r = ref.strip().lower()
    for other in parsed:
        labels = {
            other["code"].lower(),
            (other["hdr"].get("Name of the channel") or "").lower(),
            other["num"],
            other["num"].lstrip("0"),
            f"{other['stem']}.{other['num']}".lower(),
        } - {""}
        if r in labels:
            return other
    raise InputError(
        f"reference channel {ref!r} is not in the test",
        source=item["src"],
        field=item["hdr"].line("Reference channel"),
        expected="the code, name or number of a channel of this test",
    )


def _explicit_timing(item, t_item, opts) -> dict[str, Any]:
    """Time base from the time channel ``t_item`` [its unit, default s]."""
    if t_item["error"] is not None:
        raise t_item["error"]
    if t_item["missing"] is not None:
        k = int(np.argmax(t_item["missing"]))
        raise InputError(
            "a time sample is NOVALUE",
            source=t_item["src"],
            field=f"line {_line_of_sample(t_item['lines'], t_item['start'], k)}",
            expected="a time for every sample",
        )
    t_unit = t_item["hdr"].get("Unit") or "s"
    try:
        t_si = convert(t_item["values"], t_unit, "s")
    except UnitError as exc:
        raise UnitError(
            exc.problem,
            source=t_item["src"],
            field=t_item["hdr"].line("Unit"),
            expected="a unit of time such as s or ms",
        ) from None
    if t_si.size != item["values"].size:
        raise InputError(
            f"{item['values'].size} samples but the time channel has {t_si.size}",
            source=item["src"],
            field=item["hdr"].line("Reference channel"),
            expected="one time per sample",
        )
    return assemble.time_base(
        t_si,
        source=t_item["src"],
        tolerance=opts["uniform_tolerance"],
        where=lambda i, it=t_item: f"line {_line_of_sample(it['lines'], it['start'], i)}",
    )


def _implicit_timing(item) -> dict[str, Any]:
    hdr, src = item["hdr"], item["src"]
    dt = hdr.number("Sampling interval", "the sampling interval [s]")
    if not dt > 0:
        raise InputError(
            f"sampling interval {assemble.number(dt)} is not positive",
            source=src,
            field=hdr.line("Sampling interval"),
            expected="a positive interval [s]",
        )
    t0 = hdr.number("Time of first sample", "the time of the first sample [s]")
    return {"dt": dt, "t0": t0}


def _channel_naming(item) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(naming, meta)``: the names :func:`assemble.identify` takes, and the code's metadata."""
    hdr, code = item["hdr"], item["code"]
    dec = decode_code(code) if code else {"quantity": None, "cfc": None, "default_name": None}
    lab_name = hdr.get("Name of the channel")
    if lab_name is None and item["listed"] and "/" in item["listed"]:
        lab_name = item["listed"].split("/", 1)[1].strip() or None
    cfc = dec.get("cfc")
    cfc_key = hdr.get("Channel frequency class")
    if cfc_key is not None:
        with contextlib.suppress(ValueError):
            cfc = int(float(cfc_key))
    meta = {"cfc": cfc, "mme_code": code or None, "channel_number": item["num"]}
    for k in ("test_object", "position", "main_location", "fine_location", "dimension", "filter_class"):
        if dec.get(k) is not None:
            meta[k] = dec[k]
    if dec.get("direction"):
        meta["direction"] = dec["direction"]
    meta["mme"] = hdr.as_dict()
    # Keep the lab's name when it is canonical; else the one derived from the code.
    if lab_name is not None and names.canonical(lab_name) is not None:
        base, default = lab_name, None
    else:
        base, default = (code or lab_name), dec.get("default_name") or lab_name or code
        if dec.get("body") and dec.get("default_name") and not re.match(r"^(P|Tgas|F)\d+$", dec["default_name"]):
            meta["location"] = dec["body"]
    naming = {"base_name": base, "default_name": default, "aliases": (code, lab_name)}
    return {"original": lab_name or code, "naming": naming, "quantity": dec.get("quantity")}, meta


def _build_channel(item, time_refs: dict, opts, collected: assemble.Channels) -> None:
    info, meta = _channel_naming(item)
    hdr, src = item["hdr"], item["src"]
    with collected.slot(info["original"], field=hdr.line("Unit"), **info["naming"]):
        if item["error"] is not None:
            raise item["error"]
        values = item["values"]
        missing = item["missing"]
        where = lambda i, it=item: f"line {_line_of_sample(it['lines'], it['start'], i)}"
        assemble.check_finite(values if missing is None else np.where(missing, 0.0, values), source=src, where=where)
        if missing is not None:
            if missing.all():
                raise InputError("every sample is NOVALUE", source=src, field=where(0), expected="samples")
            meta["missing_samples"] = int(missing.sum())
            warnings.warn(
                f"{src}: {int(missing.sum())} of {values.size} samples are NOVALUE (first at {where(int(np.argmax(missing)))}); "
                "read as missing (NaN)",
                CorrelateWarning,
                stacklevel=4,
            )
        timing = (
            _explicit_timing(item, time_refs[item["num"]], opts) if item["num"] in time_refs else _implicit_timing(item)
        )
        unit = hdr.get("Unit")
        if unit is None:
            unit = ""  # NOVALUE: a pure number, unless the code says otherwise (then a UnitError)
        collected.add(
            assemble.make_channel(
                info["original"],
                values,
                unit,
                timing=timing,
                source=src,
                field=hdr.line("Unit"),
                options=opts,
                quantity=info["quantity"],
                meta=meta,
                **info["naming"],
            )
        )


def _read_container(cont: _Container, wanted: str | None, opts) -> Run:
    mme_key = _find_mme(cont, wanted)
    mme_src = cont.display(mme_key)
    head = _read_test_header(cont, mme_key)
    test_number = head.need("Test number", "the test number")
    chn_key, listed = _channel_list(cont, mme_key)
    parsed = [_read_channel_file(cont, chn_key, no, key, value) for no, key, value in listed]

    # Which channels are time bases of others (explicit time): those are not channels themselves.
    time_refs = {}
    for item in parsed:
        ref = _reference_of(item)
        if ref is not None:
            time_refs[item["num"]] = _find_reference(ref, item, parsed)
    time_nums = {t["num"] for t in time_refs.values()}

    collected = assemble.Channels(cont.path, opts)
    for item in parsed:
        if item["num"] not in time_nums:
            _build_channel(item, time_refs, opts, collected)
    channels = _resolve_duplicates(collected.finish(), cont.path)
    scalars = []
    vel = head.get("Impact velocity")
    if vel is not None:
        s = assemble.scalar_from_text(
            "impact_velocity", vel, "m/s", quantity="velocity", source=mme_src, field=head.line("Impact velocity")
        )
        if s is None:
            raise InputError(
                f"impact velocity {vel!r} is not a number",
                source=mme_src,
                field=head.line("Impact velocity"),
                expected="a speed such as '13.5' [m/s] or '48.6 km/h'",
            )
        scalars.append(s)
    meta = {
        "mme": head.as_dict(),
        "comments": head.all("Comments"),
        "test_number": test_number,
        "mme_container": cont.kind,
        **collected.meta(),
    }
    hashes = dict(cont.hashes)
    return assemble.build_run(
        test_number, channels, source=cont.path, hashes=hashes, options=opts, fmt="mme", scalars=scalars, meta=meta
    )


def _resolve_duplicates(channels: list[Channel], source) -> list[Channel]:
    """Two channels decoded to one name (two impactor accelerometers): name the later ones by code."""
    seen: set[str] = set()
    out = []
    for ch in channels:
        if ch.name in seen and ch.meta.get("mme_code") and ch.meta["mme_code"] not in seen:
            warnings.warn(
                f"{source}: channels {ch.name!r} twice; the one with code {ch.meta['mme_code']} "
                f"is named by its code (rename with channel_map)",
                CorrelateWarning,
                stacklevel=3,
            )
            ch = ch.replace(name=ch.meta["mme_code"])
        seen.add(ch.name)
        out.append(ch)
    return out


# --- writing -------------------------------------------------------------------------------
def _line(key: str, value) -> str:
    text = NOVALUE if value is None or value == "" else str(value)
    return f"{key:<{KEY_WIDTH}}:{text}"


def _encode(lines: list[str]) -> bytes:
    text = "\r\n".join(lines) + "\r\n"
    try:
        return text.encode("latin-1")
    except UnicodeEncodeError:
        return text.encode("utf-8")


def _fmt(v: float, digits: int) -> str:
    return f"{v:.{digits - 1}E}"


def write_mme(
    target: str | Path,
    run: Run,
    *,
    test_number: str | None = None,
    units: Mapping[str, str] | None = None,
    codes: Mapping[str, str] | None = None,
    digits: int = 9,
    laboratory: str | None = None,
    comments: list[str] | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a Run as an ISO/TS 13499 test: a folder, a .zip or a .tar.gz.

    Parameters
    ----------
    target : str or Path
        The test folder to create (``<target>/<test>.mme``, ``<target>/Channel/...``),
        or a ``.zip`` / ``.tar.gz`` archive holding ``<test>/...``.
    run : Run
    test_number : str, optional
        Default ``run.id``; also the file stem.
    units : dict, optional
        Unit to write each channel in (``{"P1": "psi", "accel_plate_z": "g"}``);
        default the SI unit.
    codes : dict, optional
        Channel code per channel name; default ``meta["mme_code"]`` or one
        derived from the canonical name (:func:`encode_code`).
    digits : int
        Significant digits of the samples.
    laboratory : str, optional
    comments : list of str, optional
        ``Comments`` lines of the test header (default ``run.meta["comments"]``).
    overwrite : bool
        Replace an existing target.

    Returns
    -------
    Path

    Notes
    -----
    Channels with a uniform time base are written with implicit time; each
    distinct explicit time base is written as a time channel that the others
    name in ``Reference channel name``.  The scalar ``impact_velocity`` is
    written as ``Impact velocity`` [m/s].  Writing is atomic.
    """
    test = str(test_number or run.id)
    if not re.match(r"^[A-Za-z0-9_.\-]+$", test):
        raise ParameterError(
            f"test number {test!r} cannot be a file name",
            field="parameter 'test_number'",
            expected="letters, digits, '_', '-', '.'",
        )
    if not len(run):
        raise ParameterError(f"run {run.id!r} has no channels", expected="at least one channel")
    units = dict(units or {})
    codes = dict(codes or {})
    files: dict[str, bytes] = {}

    # Channels and time channels, in file order.
    entries: list[tuple[str, str, list[str]]] = []  # (code, description, lines)
    time_codes: list[tuple[np.ndarray, str]] = []

    def time_channel_for(t: np.ndarray) -> str:
        for arr, code in time_codes:
            if arr is t or (arr.shape == t.shape and np.array_equal(arr, t)):
                return code
        code = TIME_CODE if not time_codes else f"T0TIME{len(time_codes):06d}TI00"
        time_codes.append((t, code))
        lines = _channel_header(code, "time", "s", t, None, None, 0.0, max(digits, 15))
        entries.append((code, "time", lines))
        return code

    for ch in run:
        unit = units.get(ch.name, QUANTITY_SI[ch.quantity])
        try:
            check_unit(unit, ch.quantity)
        except UnitError as exc:
            raise UnitError(
                exc.problem, field=f"parameter 'units', channel {ch.name!r}", expected=exc.expected
            ) from None
        values = convert(ch.values, ch.unit, unit)
        if not np.all(np.isfinite(values)):
            raise ParameterError(f"channel {ch.name!r} has non-finite values", expected="finite samples")
        code = codes.get(ch.name) or ch.meta.get("mme_code") or encode_code(ch)
        if len(code) != 16:
            raise ParameterError(
                f"channel code {code!r} of {ch.name!r} is not 16 characters",
                field="parameter 'codes'",
                expected="a 16-character ISO/TS 13499 code",
            )
        ref = None if ch.is_uniform else time_channel_for(ch.time_explicit)
        lines = _channel_header(code, ch.name, unit, values, ch, ref, ch.t0, digits)
        entries.append((code, ch.name, lines))

    chn = [_line("Instrumentation standard", "ISO/TS 13499"), _line("Number of channels", len(entries))]
    for i, (code, desc, lines) in enumerate(entries, start=1):
        chn.append(_line(f"Name of channel {i:03d}", f"{code} / {desc}"))
        files[f"Channel/{test}.{i:03d}"] = _encode(lines)
    files[f"Channel/{test}.chn"] = _encode(chn)

    mme = [
        _line("Data format edition number", "1.6"),
        _line("Laboratory name", laboratory),
        _line("Customer name", None),
        _line("Test number", test),
        _line("Title", run.configuration),
        _line("Test date", run.meta.get("test_date")),
        _line("Test type", run.meta.get("test_type", "drop test")),
        _line("Number of test objects", 1),
    ]
    vel = run.scalars.get("impact_velocity")
    mme.append(_line("Impact velocity", None if vel is None else repr(float(vel.value))))
    for text in (comments if comments is not None else run.meta.get("comments", [])) or []:
        for k in range(0, max(len(str(text)), 1), 80 - KEY_WIDTH - 1):
            mme.append(_line("Comments", str(text)[k : k + 80 - KEY_WIDTH - 1]))
    files[f"{test}.mme"] = _encode(mme)
    return _write_files(Path(target), test, files, overwrite)


def _channel_header(code, name, unit, values, ch: Channel | None, ref, t0, digits) -> list[str]:
    values = np.asarray(values, dtype=np.float64)
    dec = decode_code(code)
    cfc = None if ch is None else ch.meta.get("cfc")
    lines = [
        _line("Data format edition number", "1.6"),
        _line("Channel code", code),
        _line("Name of the channel", name),
        _line("Laboratory channel code", None),
        _line("Customer channel code", None),
        _line("Test object number", 1),
        _line("Location", None if ch is None else ch.meta.get("location")),
        _line("Direction", (dec.get("direction") or "").upper() or None),
        _line("Dimension", dec.get("dimension")),
        _line("Unit", unit),
        _line("Channel frequency class", cfc),
        _line("Pre-filter type", None),
        _line("Cut off frequency", None),
        _line("Channel amplitude class", None),
    ]
    if ref is None and ch is not None:
        lines += [
            _line("Reference channel", "implicit"),
            _line("Sampling interval", repr(ch.dt)),
            _line("Time of first sample", repr(float(t0))),
        ]
    elif ref is not None:
        lines += [_line("Reference channel", "explicit"), _line("Reference channel name", ref)]
    else:  # the time channel itself: its values are the times
        lines += [_line("Reference channel", None)]
    lines += [
        _line("Bit resolution", None),
        _line("Number of samples", values.size),
        _line("Data source", "correlate"),
        _line("Data status", None),
    ]
    if values.size:
        i = int(np.argmax(values))
        j = int(np.argmin(values))
        times = None if ch is None else ch.time
        lines += [
            _line("First global maximum value", _fmt(values[i], 7)),
            _line("Time of maximum value", None if times is None else _fmt(times[i], 7)),
            _line("First global minimum value", _fmt(values[j], 7)),
            _line("Time of minimum value", None if times is None else _fmt(times[j], 7)),
        ]
    lines += [_fmt(v, digits) for v in values]
    return lines


def _write_files(target: Path, test: str, files: dict[str, bytes], overwrite: bool) -> Path:
    name = target.name.lower()
    if name.endswith(".zip"):
        if target.exists() and not overwrite:
            raise InputError("already exists", source=target, expected="a new path, or overwrite=True")
        with (
            atomic_path(target, suffix=".zip.tmp") as tmp,
            zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z,
        ):
            for rel, data in files.items():
                z.writestr(f"{test}/{rel}", data)
        return target
    if name.endswith((".tar.gz", ".tgz")):
        if target.exists() and not overwrite:
            raise InputError("already exists", source=target, expected="a new path, or overwrite=True")
        import gzip

        with (
            atomic_path(target, suffix=".tar.tmp") as tmp,
            open(tmp, "wb") as raw,
            gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as gz,
            tarfile.open(fileobj=gz, mode="w") as tar,
        ):
            for rel, data in files.items():
                info = tarfile.TarInfo(f"{test}/{rel}")
                info.size = len(data)
                info.mtime = 0  # reproducible archives
                tar.addfile(info, io.BytesIO(data))
        return target
    with atomic_folder(target, overwrite=overwrite) as tmp:
        (tmp / "Channel").mkdir()
        for rel, data in files.items():
            (tmp / rel).write_bytes(data)
    return target
