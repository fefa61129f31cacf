"""ASAM MDF 3/4 measurement files (.mf4, .mdf, .dat), read through asammdf.

Every non-master channel becomes a Channel with the Signal's unit (or the
``units`` option) and its channel group's timestamps [s] as time base, stored
as ``dt``/``t0`` when uniform.  A name that occurs in two channel groups is
named ``name@group`` (the group index); a canonical name in two groups must be
told apart with ``channel_map={"name@group": ...}`` or ``group=``.

Channels that are not numbers (text from a value table, CAN bus records,
arrays) or cannot be read (no unit, a NaN sample) are skipped with a note
unless they are needed (:class:`~correlate.io.assemble.Channels`).
"""

from __future__ import annotations

import gc
import logging
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from ..data import Run
from ..errors import InputError
from . import assemble, names

#: Options of :func:`read_mdf` beyond the common ones.
OPTIONS = ("group",)

#: numpy kinds that are numbers (bool, signed and unsigned integers, floats).
NUMERIC_KINDS = "biuf"


def _open(MDF, p: Path):
    """``(mdf, None)`` or ``(None, problem)``.

    A failed ``MDF(path)`` leaves a half-built object whose ``__del__`` raises
    AttributeError; that noise is swallowed here, while it is collected.
    """
    hook = sys.unraisablehook

    def quiet(unraisable):
        if not isinstance(unraisable.exc_value, AttributeError):
            hook(unraisable)

    sys.unraisablehook = quiet
    try:
        try:
            return MDF(p), None
        except Exception as exc:  # noqa: BLE001  asammdf raises MdfException, struct.error, ValueError ... on bad files
            problem = f"{type(exc).__name__}: {exc}"
        gc.collect()
        return None, problem
    finally:
        sys.unraisablehook = hook


def _group_labels(mdf) -> list[set[str]]:
    """What ``group=`` may name for each channel group: its index, acquisition name, comment, source."""
    labels = []
    for i, g in enumerate(mdf.groups):
        cg = g.channel_group
        found = {str(i)}
        for attr in ("acq_name", "comment"):
            value = getattr(cg, attr, None)
            if value:
                found.add(str(value))
        source = getattr(cg, "acq_source", None)
        if source is not None and getattr(source, "name", None):
            found.add(str(source.name))
        labels.append(found)
    return labels


def _selected_groups(mdf, group, source) -> set[int] | None:
    if group is None:
        return None
    labels = _group_labels(mdf)
    wanted = str(group)
    chosen = {i for i, found in enumerate(labels) if wanted in found}
    if not chosen:
        raise InputError(
            f"no channel group {group!r}",
            source=source,
            field="parameter 'group'",
            expected="a group index 0.." + str(len(labels) - 1) + " or a group's acquisition name",
        )
    return chosen


def _samples(s, source, field) -> np.ndarray:
    samples = s.samples
    if samples.dtype.names is not None:
        raise InputError(
            "a record of fields (such as a CAN bus frame), not one number a sample",
            source=source,
            field=field,
            expected="numeric samples",
        )
    if samples.dtype.kind not in NUMERIC_KINDS:
        what = "text (a value table)" if samples.dtype.kind in "SUO" else f"samples of type {samples.dtype}"
        raise InputError(f"{what}, not numbers", source=source, field=field, expected="numeric samples")
    if samples.ndim != 1:
        raise InputError(
            f"array samples of shape {samples.shape[1:]}", source=source, field=field, expected="one number a sample"
        )
    return np.asarray(samples, dtype=np.float64)


def read_mdf(path: str | Path, *, group: int | str | None = None, **options) -> Run:
    """Read an ASAM MDF file into a Run.

    Parameters
    ----------
    path : str or Path
    group : int or str, optional
        Read only this channel group (its index, or its acquisition name or comment).
    **options
        Common reader options (``channel_map``, ``units``, ``run_id`` ...).

    Returns
    -------
    Run
        ``run.meta["skipped_channels"]`` lists the channels not read and why.
    """
    p = assemble.check_exists(path)
    opts = assemble.check_options(options, OPTIONS, p, "MDF")
    if p.is_dir():
        raise InputError("is a folder, not an MDF file", source=p, expected="an .mf4 file")
    if p.stat().st_size == 0:
        raise InputError("the file is empty", source=p, expected="an MDF file")
    from asammdf import MDF

    logging.getLogger("asammdf").setLevel(logging.ERROR)
    mdf, problem = _open(MDF, p)
    if mdf is None:
        raise InputError(
            f"not a readable MDF file ({problem})", source=p, expected="a complete ASAM MDF file (truncated?)"
        )
    collected = assemble.Channels(p, opts)
    try:
        _read_signals(mdf, p, opts, _selected_groups(mdf, group, p), collected)
    finally:
        mdf.close()
    channels = collected.finish()
    return assemble.build_run(
        p.stem,
        channels,
        source=p,
        hashes={str(p.resolve()): assemble.cached_digest(p)},
        options=opts,
        fmt="mdf",
        meta=collected.meta(),
    )


def _read_signals(mdf, p: Path, opts, groups: set[int] | None, collected: assemble.Channels) -> None:
    try:
        signals = [s for s in mdf.iter_channels(skip_master=True) if groups is None or s.group_index in groups]
    except Exception as exc:  # noqa: BLE001  asammdf raises many kinds of errors on damaged data blocks
        raise InputError(
            f"cannot read the channel data ({type(exc).__name__}: {exc})",
            source=p,
            expected="a complete ASAM MDF file (truncated?)",
        ) from None
    counts = Counter(s.name for s in signals)
    timing_of_group: dict[int, tuple[int, dict]] = {}  # one master (time) channel per channel group
    for s in signals:
        field = f"channel {s.name!r} (group {s.group_index})"
        qualified = f"{s.name}@{s.group_index}"
        base, embedded = names.split_unit(s.name, only_units=True)
        repeated = counts[s.name] > 1
        original = qualified if repeated else s.name
        naming_base = f"{base}@{s.group_index}" if repeated and names.canonical(base) is None else base
        with collected.slot(original, field=field, base_name=naming_base, aliases=(qualified, s.name)):
            values = _samples(s, p, field)
            if values.size == 0:
                raise InputError("no samples", source=p, field=field, expected="samples")
            assemble.check_finite(values, source=p, where=lambda i, f=field: f"{f}, sample {i}")
            known = timing_of_group.get(s.group_index)
            if known is not None and known[0] == values.size:
                timing = known[1]
            else:
                timing = assemble.time_base(
                    np.asarray(s.timestamps, dtype=np.float64),
                    source=p,
                    where=lambda i, f=field: f"{f}, sample {i}",
                    tolerance=opts["uniform_tolerance"],
                )
                timing_of_group[s.group_index] = (values.size, timing)
            meta = {"mdf_group": s.group_index}
            if s.comment:
                meta["comment"] = s.comment
            collected.add(
                assemble.make_channel(
                    original,
                    values,
                    s.unit if s.unit else embedded,
                    timing=timing,
                    source=p,
                    field=field,
                    options=opts,
                    base_name=naming_base,
                    meta=meta,
                    aliases=(qualified, s.name),
                )
            )
