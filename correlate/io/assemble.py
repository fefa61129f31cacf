"""Turn decoded columns into Channels and a Run, the same way for every format.

Each reader decodes its format into (name, unit, values, time) and hands them
to :func:`make_channel`; the naming rules (canonical names, the
``channel_map`` and ``units`` options), the conversion to SI, the checks of
the time base and the provenance (``source_file``, ``source_hashes``) live
here so that every format behaves alike.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import math
import os
import re
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..data import Channel, Run, Scalar
from ..errors import CorrelateError, CorrelateWarning, InputError, ParameterError, UnitError
from ..units import QUANTITY_SI, check_unit, pressure_reference, quantity_of_unit, to_si
from . import names

#: Options every reader accepts.
COMMON_OPTIONS = ("channel_map", "units", "quantities", "run_id", "configuration", "uniform_tolerance")

#: Default tolerance of the uniform-time test, as a fraction of the sample interval.
UNIFORM_TOLERANCE = 0.01

#: Unit spellings that mean "no unit" (a pure number).
_NO_UNIT = {"", "-", "1", "none", "novalue"}


# --- provenance ---------------------------------------------------------------
# Digests of files already hashed in this process, keyed by what changes when a
# file is rewritten (inode, size, modification time in ns); a rewrite misses.
_HASH_CACHE: dict[tuple, str] = {}


def _stat_key(path: Path) -> tuple:
    st = os.stat(path)
    return (str(Path(path).resolve()), st.st_ino, st.st_size, st.st_mtime_ns)


def sha256_file(path: str | Path, chunk: int = 1 << 22, *, cache: bool = True) -> str:
    """SHA-256 hex digest of a file, read in chunks [4 MiB].

    With ``cache`` a file hashed before in this process and not changed since
    (same inode, size and modification time) is not read again.
    """
    key = _stat_key(Path(path)) if cache else None
    if key is not None and key in _HASH_CACHE:
        return _HASH_CACHE[key]
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            block = f.read(chunk)
            if not block:
                break
            h.update(block)
    digest = h.hexdigest()
    if key is not None and _stat_key(Path(path)) == key:  # unchanged while it was read
        _HASH_CACHE[key] = digest
    return digest


def cached_digest(path: str | Path) -> str | None:
    """The digest of ``path`` if it was hashed in this process and has not changed since, else None."""
    return _HASH_CACHE.get(_stat_key(Path(path)))


#: What :func:`source_hashes` records for a file that changed or went away after it was read.
CHANGED_SINCE_READ = "unknown: the file changed or went away after it was read"


def source_hashes(run: Run) -> dict[str, str]:
    """The SHA-256 of every file a run was read from, computed now for those a reader left pending.

    The large binary readers (TDMS, MDF) do not hash while they read: hashing an
    800 MB file costs more than reading it.  They record each file's inode, size
    and modification time in ``meta["source_pending"]`` instead, and the digest is
    taken here, when provenance is asked for (a report, a run store).  A file
    that changed since it was read gets :data:`CHANGED_SINCE_READ`, never the
    digest of bytes that were not the ones read.  The digests found are kept in
    ``run.meta["source_hashes"]``.
    """
    pending = run.meta.get("source_pending") or {}
    if not pending:
        return dict(run.meta.get("source_hashes") or {})
    known = run.meta.setdefault("source_hashes", {})
    for path, stat in list(pending.items()):
        try:
            now = list(_stat_key(Path(path))[1:])
        except OSError:
            now = None
        known[path] = sha256_file(path) if now == list(stat) else CHANGED_SINCE_READ
        del pending[path]
    run.meta.pop("source_pending", None)
    return dict(known)


def clear_hash_cache() -> None:
    """Forget the cached file digests (benchmarks measure cold hashing)."""
    _HASH_CACHE.clear()


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def check_exists(path: str | Path) -> Path:
    """The path as a Path, or an InputError when nothing is there."""
    p = Path(path)
    if not p.exists():
        raise InputError("no such file or folder", source=p, expected="an existing data file or MME folder")
    return p


# --- options ------------------------------------------------------------------
def check_options(options: Mapping[str, Any], allowed: Iterable[str], source, fmt: str) -> dict[str, Any]:
    """Reject options a reader does not know (a typo must not pass silently)."""
    allowed = set(allowed) | set(COMMON_OPTIONS)
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ParameterError(
            f"unknown option {unknown[0]!r} for the {fmt} reader",
            source=source,
            field=f"parameter {unknown[0]!r}",
            expected="one of " + ", ".join(sorted(allowed)),
        )
    out = dict(options)
    out["channel_map"] = names.check_options_map("channel_map", options.get("channel_map"), source)
    out["units"] = names.check_options_map("units", options.get("units"), source)
    out["quantities"] = names.check_options_map("quantities", options.get("quantities"), source)
    for key, q in out["quantities"].items():
        if q not in QUANTITY_SI:
            raise ParameterError(
                f"unknown quantity {q!r} for {key!r}",
                source=source,
                field="parameter 'quantities'",
                expected="one of " + ", ".join(QUANTITY_SI),
            )
    tol = options.get("uniform_tolerance", UNIFORM_TOLERANCE)
    if not isinstance(tol, (int, float)) or not (0 <= tol < 0.5):
        raise ParameterError(
            f"uniform_tolerance {tol!r} is not a fraction of the sample interval",
            source=source,
            field="parameter 'uniform_tolerance'",
            expected="a number in [0, 0.5)",
        )
    out["uniform_tolerance"] = float(tol)
    return out


# --- time ---------------------------------------------------------------------
def time_base(
    t: np.ndarray, *, source, where: Callable[[int], str], tolerance: float = UNIFORM_TOLERANCE
) -> dict[str, Any]:
    """Check sample times [s] and return Channel keyword arguments.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s].
    source : path
        File, for error messages.
    where : callable
        ``where(i)`` names sample ``i`` in the file (``"line 12"``).
    tolerance : float
        A time base is stored as uniform (``dt``, ``t0``) when every sample is
        within ``tolerance * dt`` of ``t0 + i dt``; otherwise explicitly.

    Returns
    -------
    dict
        ``{"dt": ..., "t0": ...}`` or ``{"time": t}``.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.size == 0:
        raise InputError("no samples", source=source, expected="at least two samples")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(
            f"time value {number(t[bad[0]])} is not a number",
            source=source,
            field=where(int(bad[0])),
            expected="finite times",
        )
    if t.size == 1:
        return {"time": t}
    d = np.diff(t)
    back = np.flatnonzero(d <= 0)
    if back.size:
        i = int(back[0]) + 1
        what = "duplicate time" if d[back[0]] == 0 else "time goes backwards"
        raise InputError(
            f"{what}: {number(t[i])} s after {number(t[i - 1])} s",
            source=source,
            field=where(i),
            expected="strictly increasing time",
        )
    dt = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(t - (t[0] + dt * np.arange(t.size)))
    if float(dev.max()) <= tolerance * dt:
        return {"dt": float(dt), "t0": float(t[0])}
    return {"time": t}


# --- channels -------------------------------------------------------------------
def is_no_unit(unit: str | None) -> bool:
    return unit is not None and unit.strip().lower() in _NO_UNIT


@dataclasses.dataclass(frozen=True)
class Identity:
    """What a channel will be called, known before its samples are read.

    Attributes
    ----------
    name : str
        The channel's name in the Run.
    canonical : tuple or None
        ``(name, quantity, meta)`` when the name is canonical (:func:`names.canonical`).
    keys : tuple of str
        The names the options may use for this channel.
    mapped : bool
        The ``channel_map`` option names it.
    unit_override : str or None
        The unit the ``units`` option gives it.
    """

    name: str
    canonical: tuple | None
    keys: tuple
    mapped: bool
    unit_override: str | None

    @property
    def needed(self) -> bool:
        """A channel the workbench (or the user) asks for: a problem with it refuses the file.

        Canonical channels are the ones reductions, comparisons and
        calibrations use; a channel the user named in ``channel_map`` or
        ``units`` is one they want.  Any other channel with a problem is
        skipped with a note.
        """
        return self.canonical is not None or self.mapped or self.unit_override is not None


def identify(
    original_name: str,
    options: Mapping[str, Any],
    *,
    base_name: str | None = None,
    default_name: str | None = None,
    aliases: Sequence[str | None] = (),
) -> Identity:
    """Name a channel from the file's names and the options (see :func:`make_channel`)."""
    base = original_name.strip() if base_name is None else base_name
    keys = tuple(k for k in (original_name, base, default_name, *aliases) if k is not None)
    override = names.lookup(options.get("units", {}), *keys)
    mapped = names.lookup(options.get("channel_map", {}), *keys)
    if mapped is not None:
        found = names.canonical(mapped)
        name = found[0] if found else mapped
    else:
        found = names.canonical(base)
        if found is None and default_name is not None:
            found = names.canonical(default_name)
        name = found[0] if found else (default_name or base)
    return Identity(name, found, keys, mapped is not None, override)


class Channels:
    """The channels of one file, with the ones skipped and why.

    A reader builds each channel inside :meth:`slot`; a :class:`CorrelateError`
    raised there refuses the file when the channel is needed
    (:attr:`Identity.needed`) and otherwise skips the channel with a note
    (``run.meta["skipped_channels"]``), so that one odd channel (text, CAN
    records, no unit, a NaN sample) does not reject the numeric channels a
    user wants.
    """

    def __init__(self, source, options: Mapping[str, Any]):
        self.source = source
        self.options = options
        self.channels: list[Channel] = []
        self.skipped: list[dict[str, Any]] = []

    @contextlib.contextmanager
    def slot(self, original_name: str, *, field: str, **naming):
        """Build one channel in the block; ``naming`` as for :func:`identify`.

        Yields the channel's :class:`Identity`; the block appends the channel
        with :meth:`add`.
        """
        ident = identify(original_name, self.options, **naming)
        try:
            yield ident
        except CorrelateError as exc:
            if ident.needed:
                raise
            self.skip(original_name, field=exc.field or field, reason=exc.problem, expected=exc.expected)

    def add(self, channel: Channel) -> None:
        self.channels.append(channel)

    def skip(self, original_name: str, *, field: str | None, reason: str, expected: str | None = None) -> None:
        """Record a channel that is not read, and why."""
        self.skipped.append({"channel": original_name, "field": field, "reason": reason, "expected": expected})

    def finish(self, *, expected: str = "at least one numeric channel with samples") -> list[Channel]:
        """The channels read; an InputError when none is left, a warning listing the skipped ones."""
        if not self.channels:
            if not self.skipped:
                raise InputError("no channels with data", source=self.source, expected=expected)
            raise InputError("no usable channel: " + self.summary(limit=3), source=self.source, expected=expected)
        if self.skipped:
            warnings.warn(
                f"{self.source}: skipped {len(self.skipped)} channel(s): {self.summary(limit=5)}",
                CorrelateWarning,
                stacklevel=3,
            )
        return self.channels

    def summary(self, limit: int) -> str:
        parts = [f"{s['channel']!r} ({s['reason']})" for s in self.skipped[:limit]]
        more = len(self.skipped) - limit
        return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")

    def meta(self) -> dict[str, Any]:
        """Run metadata: ``{"skipped_channels": [...]}`` when any was skipped."""
        return {"skipped_channels": list(self.skipped)} if self.skipped else {}


def make_channel(
    original_name: str,
    values,
    unit: str | None,
    *,
    timing: Mapping[str, Any],
    source,
    field: str,
    options: Mapping[str, Any],
    base_name: str | None = None,
    default_name: str | None = None,
    quantity: str | None = None,
    meta: Mapping[str, Any] | None = None,
    aliases: Sequence[str | None] = (),
) -> Channel:
    """Build one channel: name it, find its quantity, convert it to SI.

    Parameters
    ----------
    original_name : str
        The name exactly as the file gives it (kept in ``meta["original_name"]``).
    values : array_like
        Samples in ``unit``.
    unit : str or None
        Unit as the file gives it; the ``units`` option overrides it.
    timing : dict
        ``{"dt", "t0"}`` or ``{"time"}`` [s] (from :func:`time_base`).
    source : path
        File the channel came from.
    field : str
        Where in the file (``"column 'P1 [kPa]'"``), for error messages.
    options : dict
        Checked reader options (``channel_map``, ``units``, ``quantities``).
    base_name : str, optional
        The name without unit decoration; default ``original_name``.
    default_name : str, optional
        A name the reader decoded (an MME channel code turned into
        ``accel_impactor_z``), used when neither ``channel_map`` nor the
        canonical patterns give one.
    quantity : str, optional
        A quantity the format states (an MME dimension code).
    meta : dict, optional
        Further channel metadata from the file.
    aliases : sequence of str, optional
        Other names the ``channel_map``/``units``/``quantities`` options may
        use for this channel (an MME channel code, ``"group/channel"`` in TDMS).
    """
    ident = identify(original_name, options, base_name=base_name, default_name=default_name, aliases=aliases)
    keys = ident.keys
    if ident.unit_override is not None:
        unit = ident.unit_override
    name, found = ident.name, ident.canonical
    chan_meta: dict[str, Any] = {}
    name_quantity = None
    if found is not None:
        name, name_quantity, implied = found
        chan_meta.update(implied)
    chan_meta.update(meta or {})

    forced = names.lookup(options.get("quantities", {}), *keys)
    q = forced or quantity or name_quantity
    if unit is None:
        raise UnitError(
            f"no unit given for channel {original_name!r}",
            source=source,
            field=field,
            expected="a unit in the file (a units row, a unit property), in the name such as "
            "'P1 [kPa]', or the units= option",
        )
    try:
        if is_no_unit(unit):
            if q not in (None, "dimensionless"):
                check_unit(unit, q)  # raises: a pressure needs a unit
            q = "dimensionless"
            si = np.asarray(values, dtype=np.float64)
        else:
            if q is None:
                q = quantity_of_unit(unit)
            si, _, q = to_si(values, unit, q)
    except UnitError as exc:
        if q is not None and q != "dimensionless" and "cannot measure" in exc.problem:
            problem = f"unit {unit!r} of channel {name!r} cannot measure {q}"
        else:
            problem = exc.problem
        raise UnitError(problem, source=source, field=field, expected=exc.expected) from None
    if q == "pressure":
        ref = pressure_reference(unit)
        if ref is not None:
            chan_meta["pressure_reference"] = ref
    chan_meta["original_name"] = original_name
    chan_meta["original_unit"] = unit
    chan_meta["source_file"] = str(source)
    try:
        if "dt" in timing:
            return Channel(name, q, si, dt=timing["dt"], t0=timing.get("t0", 0.0), meta=chan_meta)
        return Channel(name, q, si, time_explicit=timing["time"], meta=chan_meta)
    except CorrelateError as exc:
        raise type(exc)(exc.problem, source=source, field=field, expected=exc.expected) from None


def check_finite(values: np.ndarray, *, source, where: Callable[[int], str]) -> None:
    """Raise when a sample is NaN or infinite (``where(i)`` names sample i)."""
    # A sum propagates NaN and inf at a fraction of the cost of isfinite on
    # the whole array; only a non-finite sum needs the search.
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(np.sum(values)):
            return
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise InputError(
            f"value {number(values[bad[0]])} is not a finite number",
            source=source,
            field=where(int(bad[0])),
            expected="a finite number in every sample",
        )


def number(x) -> str:
    """A number as plain text for a message (``0.0005``, ``nan``), never a numpy repr."""
    try:
        value = float(x)
    except (TypeError, ValueError):
        return repr(x)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.10g}"


# --- runs -----------------------------------------------------------------------
def build_run(
    run_id: str,
    channels: Sequence[Channel],
    *,
    source,
    hashes: Mapping[str, str | None],
    options: Mapping[str, Any],
    fmt: str,
    configuration: str | None = None,
    scalars: Iterable[Scalar] = (),
    meta: Mapping[str, Any] | None = None,
) -> Run:
    """Assemble the Run and record provenance in its metadata.

    ``meta["source_files"]`` lists the files read and ``meta["source_hashes"]``
    maps each to its SHA-256, so that a result can be traced to the exact bytes.
    A digest given as None is deferred: the file's inode, size and modification
    time go to ``meta["source_pending"]`` and :func:`source_hashes` takes the
    digest when it is asked for.
    """
    seen: dict[str, str] = {}
    for ch in channels:
        if ch.name in seen:
            raise InputError(
                f"two channels are both named {ch.name!r} (from {seen[ch.name]!r} and "
                f"{ch.meta.get('original_name')!r})",
                source=source,
                expected="unique names; rename one with channel_map={...}",
            )
        seen[ch.name] = ch.meta.get("original_name", ch.name)
    run_meta = {"kind": "measured", "format": fmt}
    run_meta.update(meta or {})
    run_meta["source_files"] = list(hashes)
    run_meta["source_hashes"] = {k: v for k, v in hashes.items() if v is not None}
    pending = {k: list(_stat_key(Path(k))[1:]) for k, v in hashes.items() if v is None}
    if pending:
        run_meta["source_pending"] = pending
    rid = options.get("run_id") or run_id
    cfg = options.get("configuration") or configuration
    return Run(rid, channels, configuration=cfg, scalars=scalars, meta=run_meta)


_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+(?:[.,]\d*)?|[.,]\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_number_unit(text: str) -> tuple[float, str | None] | None:
    """``"13.5 m/s"`` -> ``(13.5, "m/s")``; ``"13,5"`` -> ``(13.5, None)``; else None."""
    m = _NUMBER_UNIT.match(str(text))
    if not m:
        return None
    value = float(m.group(1).replace(",", "."))
    if not math.isfinite(value):
        return None
    unit = m.group(2).strip("[]() ") or None
    return value, unit


def scalar_from_text(name: str, text: str, default_unit: str, *, quantity: str, source, field: str) -> Scalar | None:
    """A Scalar from a header value such as ``"13.5 m/s"`` (None when it is not a number)."""
    parsed = parse_number_unit(text)
    if parsed is None:
        return None
    value, unit = parsed
    try:
        return Scalar.from_unit(
            name, value, unit or default_unit, quantity=quantity, source_file=str(source), original_text=str(text)
        )
    except UnitError as exc:
        raise UnitError(exc.problem, source=source, field=field, expected=exc.expected) from None
