"""NI TDMS files (LabVIEW, DIAdem, NI DAQ systems), read through npTDMS.

Each channel of each group becomes a Channel.  Its unit is the channel
property ``unit_string`` (or a unit in the name, ``"P1 [kPa]"``, or the
``units`` option).  Its time base is the waveform timing
(``wf_increment`` [s], ``wf_start_offset`` [s]) or, for channels without it,
a time channel of the same group (found by name, or ``time_channel=``) whose
values are times in its own ``unit_string`` (default s) or timestamps.
A channel name that occurs in two groups must be told apart with ``group=``
or ``channel_map={"group/channel": ...}``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..data import Run
from ..errors import InputError, UnitError
from ..units import to_si
from . import assemble, names

#: Options of :func:`read_tdms` beyond the common ones.
OPTIONS = ("group", "time_channel")

_RUN_ID_KEYS = ("run_id", "test number", "test", "test_number")
_VELOCITY_KEYS = ("impact velocity", "impact_velocity", "v_impact")


def _prop(props, keys):
    lowered = {str(k).lower(): k for k in props}
    for k in keys:
        if k in lowered:
            return lowered[k], props[lowered[k]]
    return None


def _time_values(ch, source, field, tolerance):
    data = ch[:]
    if np.issubdtype(data.dtype, np.datetime64):
        t = (data - data[0]).astype("timedelta64[ns]").astype(np.float64) * 1e-9
        unit = "s"
    else:
        unit = str(ch.properties.get("unit_string", "") or "s")
        try:
            t, _, _ = to_si(np.asarray(data, dtype=np.float64), unit, "time")
        except UnitError as exc:
            raise UnitError(
                exc.problem, source=source, field=field, expected="a unit of time such as s or ms"
            ) from None
    return assemble.time_base(t, source=source, where=lambda i: f"{field}, sample {i}", tolerance=tolerance)


class _Warnings(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record):
        msg = record.getMessage()
        if "less data than expected" in msg or "not a multiple of the chunk size" in msg:
            self.messages.append(msg)


def read_tdms(path: str | Path, *, group: str | None = None, time_channel: str | None = None, **options) -> Run:  # noqa: C901  (to split: issue 10)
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
    """
    from nptdms import TdmsFile

    p = assemble.check_exists(path)
    opts = assemble.check_options(options, OPTIONS, p, "TDMS")
    if p.is_dir():
        raise InputError("is a folder, not a TDMS file", source=p, expected="a .tdms file")
    digest = assemble.sha256_file(p)
    if p.stat().st_size == 0:
        raise InputError("the file is empty", source=p, expected="a TDMS file")
    # npTDMS reads a truncated file as far as it goes and only logs a warning:
    # listen for it, a cut-off test must not pass as a short one.
    heard = _Warnings()
    log = logging.getLogger("nptdms")
    log.addHandler(heard)
    try:
        tdms = TdmsFile.read(p)
    except Exception as exc:  # noqa: BLE001  npTDMS raises ValueError, KeyError, struct.error, EOFError ... on bad files
        raise InputError(
            f"not a readable TDMS file ({type(exc).__name__}: {exc})",
            source=p,
            expected="a complete TDMS file (truncated?)",
        ) from None
    finally:
        log.removeHandler(heard)
    if heard.messages:
        raise InputError(
            f"the file is incomplete ({heard.messages[0]})",
            source=p,
            expected="a complete TDMS file (truncated or still being written?)",
        )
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
    channels = []
    for g in groups:
        chans = g.channels()
        t_chan = None
        for c in chans:
            base, _ = names.split_unit(c.name)
            if (time_channel is not None and c.name == time_channel) or (
                time_channel is None and names.is_time_name(base) and "wf_increment" not in c.properties
            ):
                t_chan = c
                break
        if time_channel is not None and t_chan is None and len(groups) == 1:
            raise InputError(
                f"no time channel {time_channel!r} in group {g.name!r}",
                source=p,
                field="parameter 'time_channel'",
                expected="one of " + ", ".join(c.name for c in chans),
            )
        shared = None
        for c in chans:
            if c is t_chan:
                continue
            field = f"group {g.name!r}, channel {c.name!r}"
            try:
                values = np.asarray(c[:], dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(
                    f"channel data of type {c.dtype} is not numeric", source=p, field=field, expected="numeric samples"
                ) from None
            if values.size == 0:
                continue  # empty placeholder channels are common in TDMS exports
            assemble.check_finite(values, source=p, where=lambda i, f=field: f"{f}, sample {i}")
            props = c.properties
            if "wf_increment" in props:
                dt = float(props["wf_increment"])
                xunit = str(props.get("wf_xunit_string", "s") or "s")
                try:
                    scale = float(to_si([1.0], xunit, "time")[0][0])
                except UnitError as exc:
                    raise UnitError(
                        exc.problem, source=p, field=f"{field}, property 'wf_xunit_string'", expected="a unit of time"
                    ) from None
                if not dt > 0:
                    raise InputError(
                        f"wf_increment {dt!r} is not positive",
                        source=p,
                        field=f"{field}, property 'wf_increment'",
                        expected="a positive interval [s]",
                    )
                timing = {"dt": dt * scale, "t0": float(props.get("wf_start_offset", 0.0)) * scale}
            elif t_chan is not None:
                if shared is None:
                    shared = _time_values(
                        t_chan, p, f"group {g.name!r}, channel {t_chan.name!r}", opts["uniform_tolerance"]
                    )
                timing = shared
                n_t = len(t_chan)
                if n_t != values.size:
                    raise InputError(
                        f"{values.size} samples but time channel {t_chan.name!r} has {n_t}",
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
            base, embedded = names.split_unit(c.name)
            unit = props.get("unit_string") or embedded
            meta = {"tdms_group": g.name}
            if "wf_start_time" in props:
                meta["start_time"] = str(props["wf_start_time"])
            original = c.name if len(groups) == 1 else f"{g.name}/{c.name}"
            channels.append(
                assemble.make_channel(
                    original,
                    values,
                    None if unit is None else str(unit),
                    timing=timing,
                    source=p,
                    field=field,
                    options=opts,
                    base_name=base,
                    meta=meta,
                    aliases=(f"{g.name}/{c.name}", f"{g.name}/{base}", c.name),
                )
            )
    if not channels:
        raise InputError("no channels with data", source=p, expected="at least one channel with samples")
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
    meta = {"tdms_properties": {str(k): str(v) for k, v in root.items()}}
    return assemble.build_run(
        run_id,
        channels,
        source=p,
        hashes={str(p.resolve()): digest},
        options=opts,
        fmt="tdms",
        scalars=scalars,
        meta=meta,
    )
