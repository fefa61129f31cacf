"""ASAM MDF 3/4 measurement files (.mf4, .mdf, .dat), read through asammdf.

Every non-master channel becomes a Channel with the Signal's unit (or the
``units`` option) and the Signal's timestamps [s] as time base, stored as
``dt``/``t0`` when uniform.  The same name in two channel groups must be told
apart with ``channel_map={"name@group": ...}`` (the group index after "@").
"""

from __future__ import annotations

import gc
import logging
import sys
from pathlib import Path

import numpy as np

from ..data import Run
from ..errors import InputError
from . import assemble, names

#: Options of :func:`read_mdf` beyond the common ones.
OPTIONS = ()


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


def read_mdf(path: str | Path, **options) -> Run:
    """Read an ASAM MDF file into a Run.

    Parameters
    ----------
    path : str or Path
    **options
        Common reader options (``channel_map``, ``units``, ``run_id`` ...).
    """
    p = assemble.check_exists(path)
    opts = assemble.check_options(options, OPTIONS, p, "MDF")
    if p.is_dir():
        raise InputError("is a folder, not an MDF file", source=p, expected="an .mf4 file")
    if p.stat().st_size == 0:
        raise InputError("the file is empty", source=p, expected="an MDF file")
    digest = assemble.sha256_file(p)
    from asammdf import MDF

    logging.getLogger("asammdf").setLevel(logging.ERROR)
    mdf, problem = _open(MDF, p)
    if mdf is None:
        raise InputError(
            f"not a readable MDF file ({problem})", source=p, expected="a complete ASAM MDF file (truncated?)"
        )
    channels = []
    try:
        counts: dict[str, int] = {}
        signals = list(mdf.iter_channels(skip_master=True))
        for s in signals:
            counts[s.name] = counts.get(s.name, 0) + 1
        for s in signals:
            field = f"channel {s.name!r} (group {s.group_index})"
            try:
                values = np.asarray(s.samples, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(
                    f"samples of type {s.samples.dtype} are not numeric",
                    source=p,
                    field=field,
                    expected="numeric samples",
                ) from None
            if values.ndim != 1 or values.size == 0:
                continue
            assemble.check_finite(values, source=p, where=lambda i, f=field: f"{f}, sample {i}")
            t = np.asarray(s.timestamps, dtype=np.float64)
            timing = assemble.time_base(
                t, source=p, where=lambda i, f=field: f"{f}, sample {i}", tolerance=opts["uniform_tolerance"]
            )
            base, embedded = names.split_unit(s.name)
            unit = s.unit if s.unit else embedded
            original = s.name if counts[s.name] == 1 else f"{s.name}@{s.group_index}"
            meta = {"mdf_group": s.group_index}
            if s.comment:
                meta["comment"] = s.comment
            channels.append(
                assemble.make_channel(
                    original,
                    values,
                    unit,
                    timing=timing,
                    source=p,
                    field=field,
                    options=opts,
                    base_name=base,
                    meta=meta,
                    aliases=(f"{s.name}@{s.group_index}", s.name),
                )
            )
    finally:
        mdf.close()
    if not channels:
        raise InputError("no channels with data", source=p, expected="at least one channel with samples")
    return assemble.build_run(p.stem, channels, source=p, hashes={str(p.resolve()): digest}, options=opts, fmt="mdf")
