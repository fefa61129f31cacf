"""NI TDMS files (LabVIEW, SignalExpress, DIAdem, NI DAQ systems), read through npTDMS.

Each channel of each group becomes a Channel.  Its unit is the channel
property ``unit_string`` (or a unit in the name, ``"P1 [kPa]"``, or the
``units`` option).  Its time base is the waveform timing
(``wf_increment`` [s], ``wf_start_offset`` [s]) or, for channels without it,
a time channel of the same group (found by name, or ``time_channel=``) whose
values are times in its own ``unit_string`` (default s) or timestamps.

A channel name that occurs in two groups is named ``group/channel`` (a
canonical name in two groups must be told apart with ``group=`` or
``channel_map={"group/channel": ...}``).  Channels that cannot be read
(strings, timestamps, no unit, a NaN sample) are skipped with a note unless
they are needed (:class:`~correlate.io.assemble.Channels`).

npTDMS reads a damaged file as far as it can and logs warnings: they are
captured (none reach stderr); a truncated file is an error, other warnings
are summarised in one :class:`~correlate.errors.CorrelateWarning`.
"""

from __future__ import annotations

import contextlib
import logging
import struct
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

from ..data import Run
from ..errors import CorrelateWarning, InputError, UnitError
from ..units import to_si
from . import assemble, names

#: Options of :func:`read_tdms` beyond the common ones.
OPTIONS = ("group", "time_channel")

_RUN_ID_KEYS = ("run_id", "test number", "test", "test_number")
_VELOCITY_KEYS = ("impact velocity", "impact_velocity", "v_impact")

#: Bytes of a segment's lead-in: tag, table-of-contents mask, version, next-segment and raw-data offsets.
LEAD_IN = 28
_TOC_BIG_ENDIAN = 1 << 6
#: Words in npTDMS warnings that mean the file ends early.
_TRUNCATION_WORDS = ("incomplete", "less data than expected", "not a multiple of the chunk size", "truncated")


def _prop(props, keys):
    lowered = {str(k).lower(): k for k in props}
    for k in keys:
        if k in lowered:
            return lowered[k], props[lowered[k]]
    return None


class _Heard(logging.Handler):
    """Collects npTDMS's log records while a file is read."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def _captured_nptdms_log():
    """npTDMS gives each module logger a console handler: detach it, listen instead."""
    from nptdms.log import log_manager

    heard = _Heard()
    console = log_manager.console_handler
    loggers = list(log_manager.loggers.values()) + [logging.getLogger("nptdms")]
    for log in loggers:
        log.removeHandler(console)
        log.addHandler(heard)
    try:
        yield heard
    finally:
        for log in loggers:
            log.removeHandler(heard)
            if log.name in log_manager.loggers:
                log.addHandler(console)


def _check_lead_in(p: Path, size: int) -> None:
    """Refuse a file whose first segment is cut short (npTDMS would read it as empty)."""
    with open(p, "rb") as f:
        head = f.read(LEAD_IN)
    if head[:4] != b"TDSm":
        raise InputError("not a TDMS file (no 'TDSm' tag)", source=p, expected="a TDMS file")
    if len(head) < LEAD_IN:
        raise InputError(
            f"truncated: the file ends inside the first segment's lead-in ({size} of {LEAD_IN} bytes)",
            source=p,
            expected="a complete TDMS file (truncated download or still being written?)",
        )
    (toc,) = struct.unpack("<I", head[4:8])
    order = ">" if toc & _TOC_BIG_ENDIAN else "<"
    _version, next_offset, _raw_offset = struct.unpack(order + "IQQ", head[8:28])
    if next_offset != 0xFFFFFFFFFFFFFFFF and LEAD_IN + next_offset > size:
        raise InputError(
            f"truncated: the first segment declares {LEAD_IN + next_offset} bytes but the file holds {size}",
            source=p,
            expected="a complete TDMS file (truncated download or still being written?)",
        )


def _open_tdms(p: Path):
    """The TdmsFile, with npTDMS's warnings captured: an error when the file ends early."""
    from nptdms import TdmsFile

    with _captured_nptdms_log() as heard:
        try:
            tdms = TdmsFile.read(p)
        except Exception as exc:  # noqa: BLE001  npTDMS raises ValueError, KeyError, struct.error, EOFError ... on bad files
            raise InputError(
                f"not a readable TDMS file ({type(exc).__name__}: {exc})",
                source=p,
                expected="a complete TDMS file (truncated?)",
            ) from None
    if heard.messages:
        counts = Counter(heard.messages)
        first = heard.messages[0]
        summary = f"{len(heard.messages)} warning(s) from npTDMS, first: {first}"
        if len(counts) > 1:
            summary += f" ({len(counts)} kinds)"
        if any(w in m.lower() for m in counts for w in _TRUNCATION_WORDS):
            raise InputError(
                f"the file is incomplete ({summary})",
                source=p,
                expected="a complete TDMS file (truncated or still being written?)",
            )
        warnings.warn(f"{p}: {summary}", CorrelateWarning, stacklevel=4)
    return tdms


def _time_values(ch, source, field, tolerance):
    data = ch[:]
    if np.issubdtype(data.dtype, np.datetime64):
        t = (data - data[0]).astype("timedelta64[ns]").astype(np.float64) * 1e-9
        unit = "s"
    else:
        unit = str(ch.properties.get("unit_string", "") or "s")
        try:
            t, _, _ = to_si(np.asarray(data, dtype=np.float64), unit, "time")
        except (TypeError, ValueError):
            raise InputError(
                f"time channel data of type {data.dtype} is not numeric", source=source, field=field, expected="times"
            ) from None
        except UnitError as exc:
            raise UnitError(
                exc.problem, source=source, field=field, expected="a unit of time such as s or ms"
            ) from None
    return assemble.time_base(t, source=source, where=lambda i: f"{field}, sample {i}", tolerance=tolerance)


def _time_channel(g, time_channel, source, single_group: bool):
    """The group's time channel: ``time_channel`` by name, else one named like time without waveform timing."""
    chans = g.channels()
    for c in chans:
        base, _ = names.split_unit(c.name, only_units=True)
        if (time_channel is not None and c.name == time_channel) or (
            time_channel is None and names.is_time_name(base) and "wf_increment" not in c.properties
        ):
            return c
    if time_channel is not None and single_group:
        raise InputError(
            f"no time channel {time_channel!r} in group {g.name!r}",
            source=source,
            field="parameter 'time_channel'",
            expected="one of " + ", ".join(c.name for c in chans),
        )
    return None


def _waveform_timing(props, source, field) -> dict:
    dt = float(props["wf_increment"])
    xunit = str(props.get("wf_xunit_string", "s") or "s")
    try:
        scale = float(to_si([1.0], xunit, "time")[0][0])
    except UnitError as exc:
        raise UnitError(
            exc.problem, source=source, field=f"{field}, property 'wf_xunit_string'", expected="a unit of time"
        ) from None
    if not dt > 0:
        raise InputError(
            f"wf_increment {assemble.number(dt)} is not positive",
            source=source,
            field=f"{field}, property 'wf_increment'",
            expected="a positive interval [s]",
        )
    return {"dt": dt * scale, "t0": float(props.get("wf_start_offset", 0.0)) * scale}


def _samples(c, source, field) -> np.ndarray:
    data = c[:]
    if data.dtype.kind not in "biuf":  # strings (also numeric-looking ones), timestamps, complex
        raise InputError(
            f"channel data of type {data.dtype} is not numeric", source=source, field=field, expected="numeric samples"
        )
    values = np.asarray(data, dtype=np.float64)
    if values.ndim != 1:
        raise InputError(f"channel data has shape {values.shape}", source=source, field=field, expected="1-D samples")
    return values


def _repeated_names(groups) -> set[str]:
    counts = Counter(c.name for g in groups for c in g.channels())
    return {n for n, k in counts.items() if k > 1}


def _read_group(g, p: Path, opts, time_channel, repeated: set[str], single: bool, collected) -> None:
    t_chan = _time_channel(g, time_channel, p, single)
    shared = None
    for c in g.channels():
        if c is t_chan:
            continue
        field = f"group {g.name!r}, channel {c.name!r}"
        if len(c) == 0:
            collected.skip(c.name if single else f"{g.name}/{c.name}", field=field, reason="no samples")
            continue  # empty placeholder channels are common in TDMS exports
        base, embedded = names.split_unit(c.name, only_units=True)
        qualified = f"{g.name}/{c.name}"
        original = c.name if single else qualified
        # A name in two groups is told apart by its group (unless it is canonical: then the user says which).
        naming_base = f"{g.name}/{base}" if c.name in repeated and names.canonical(base) is None else base
        aliases = (qualified, f"{g.name}/{base}", c.name)
        with collected.slot(original, field=field, base_name=naming_base, aliases=aliases):
            values = _samples(c, p, field)
            assemble.check_finite(values, source=p, where=lambda i, f=field: f"{f}, sample {i}")
            props = c.properties
            if "wf_increment" in props:
                timing = _waveform_timing(props, p, field)
            elif t_chan is not None:
                if shared is None:
                    shared = _time_values(
                        t_chan, p, f"group {g.name!r}, channel {t_chan.name!r}", opts["uniform_tolerance"]
                    )
                timing = shared
                if len(t_chan) != values.size:
                    raise InputError(
                        f"{values.size} samples but time channel {t_chan.name!r} has {len(t_chan)}",
                        source=p,
                        field=field,
                        expected="one time per sample",
                    )
            else:
                raise InputError(
                    "no time base",
                    source=p,
                    field=field,
                    expected="waveform properties wf_increment/wf_start_offset, a time channel in the "
                    "group, or time_channel=",
                )
            unit = props.get("unit_string") or embedded
            meta = {"tdms_group": g.name}
            if "wf_start_time" in props:
                meta["start_time"] = str(props["wf_start_time"])
            collected.add(
                assemble.make_channel(
                    original,
                    values,
                    None if unit is None else str(unit),
                    timing=timing,
                    source=p,
                    field=field,
                    options=opts,
                    base_name=naming_base,
                    meta=meta,
                    aliases=aliases,
                )
            )


def read_tdms(path: str | Path, *, group: str | None = None, time_channel: str | None = None, **options) -> Run:
    """Read an NI TDMS file into a Run.

    Parameters
    ----------
    path : str or Path
    group : str, optional
        Read only this group.
    time_channel : str, optional
        Name of the time channel for channels without waveform timing.
    **options
        Common reader options (``channel_map`` keys may be ``"channel"`` or
        ``"group/channel"``; ``units``; ``run_id`` ...).

    Returns
    -------
    Run
        ``run.meta["skipped_channels"]`` lists the channels not read and why.
    """
    p = assemble.check_exists(path)
    opts = assemble.check_options(options, OPTIONS, p, "TDMS")
    if p.is_dir():
        raise InputError("is a folder, not a TDMS file", source=p, expected="a .tdms file")
    size = p.stat().st_size
    if size == 0:
        raise InputError("the file is empty", source=p, expected="a TDMS file")
    _check_lead_in(p, size)
    tdms = _open_tdms(p)
    groups = tdms.groups()
    if group is not None:
        groups = [g for g in groups if g.name == group]
        if not groups:
            raise InputError(
                f"no group {group!r}",
                source=p,
                field="parameter 'group'",
                expected="one of " + ", ".join(g.name for g in tdms.groups()),
            )
    collected = assemble.Channels(p, opts)
    repeated = _repeated_names(groups)
    for g in groups:
        _read_group(g, p, opts, time_channel, repeated, len(groups) == 1, collected)
    channels = collected.finish()
    root = dict(tdms.properties)
    run_id = p.stem
    found = _prop(root, _RUN_ID_KEYS)
    if found:
        run_id = str(found[1])
    scalars = []
    vel = _prop(root, _VELOCITY_KEYS)
    if vel:
        s = assemble.scalar_from_text(
            "impact_velocity", str(vel[1]), "m/s", quantity="velocity", source=p, field=f"property {vel[0]!r}"
        )
        if s is not None:
            scalars.append(s)
    meta = {"tdms_properties": {str(k): str(v) for k, v in root.items()}, **collected.meta()}
    return assemble.build_run(
        run_id,
        channels,
        source=p,
        hashes={str(p.resolve()): assemble.cached_digest(p)},
        options=opts,
        fmt="tdms",
        scalars=scalars,
        meta=meta,
    )
