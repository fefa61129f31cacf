"""HDF5: the workbench's own run store, and a mapped reader for other layouts.

The own layout (documented in docs/formats.md, "HDF5 run store") holds any
number of runs, measured, reduced or simulated::

    /                               attrs format="correlate-runs", format_version=1
    /runs/<run>/                    attrs run_id, configuration, meta (JSON), scalars (JSON)
    /runs/<run>/channels/<name>     float64 [n] in SI; attrs name, quantity, unit, meta (JSON)
                                    and either dt, t0 [s] or time="<key>"
    /runs/<run>/time/<key>          float64 [n] explicit sample times [s], shared by channels

Group and dataset keys are the run id / channel name percent-encoded (a "/"
cannot be part of an HDF5 name); the real name is in the ``run_id`` / ``name``
attribute.  Groups keep their creation order, so channels come back in the
order they were written.

:func:`write_runs` replaces the file atomically: it writes a temporary file in
the same folder, flushes it to disk and renames it over the old one, so a
failed write leaves the previous store intact.

Integrity: a store is *sealed* when it is written.  The file starts with a
512-byte HDF5 user block (ignored by HDF5 readers) holding the SHA-256 of
everything after it, computed after the last byte was written.  Reading takes
that digest as the store's provenance hash (``meta["source_hashes"]``) without
hashing 800 MB again; :func:`verify_store` (or ``read_runs(..., verify=True)``)
recomputes it and raises :class:`~correlate.errors.InputError` when the file no
longer matches.  A store without a seal (written before stores were sealed) is
hashed on read as before.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import json
import math
import urllib.parse
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..data import Channel, Run, Scalar
from ..errors import CorrelateError, InputError, ParameterError, UnitError
from ..units import QUANTITY_SI, to_si
from . import assemble
from .atomic import atomic_path

FORMAT_NAME = "correlate-runs"
FORMAT_VERSION = 1

#: Options of :func:`read_hdf5` beyond the common ones.
OPTIONS = ("run_id", "mapping", "hash_source")

_SIGNATURE = b"\x89HDF\r\n\x1a\n"

#: Size of the user block that holds the seal [bytes] (HDF5: a power of two, at least 512).
USERBLOCK_SIZE = 512
_SEAL_PREFIX = b"correlate-runs sealed sha256="


def _digest_after_userblock(path: Path) -> str:
    """SHA-256 of the file after its user block (hashlib releases the GIL while it hashes)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        fh.seek(USERBLOCK_SIZE)
        while True:
            block = fh.read(1 << 22)
            if not block:
                break
            h.update(block)
    return h.hexdigest()


def _seal(path: Path) -> str:
    """Write the SHA-256 of the HDF5 data into the user block of a freshly written store."""
    digest = _digest_after_userblock(path)
    seal = _SEAL_PREFIX + digest.encode() + b"\n"
    with open(path, "r+b") as fh:
        fh.write(seal.ljust(USERBLOCK_SIZE, b"\0"))
    return digest


def stored_digest(path: str | Path) -> str | None:
    """The SHA-256 sealed into a run store when it was written (None for a store without a seal)."""
    with open(path, "rb") as fh:
        head = fh.read(USERBLOCK_SIZE)
    if not head.startswith(_SEAL_PREFIX):
        return None
    digest = head[len(_SEAL_PREFIX) : len(_SEAL_PREFIX) + 64].decode("ascii", errors="replace")
    return digest if len(digest) == 64 and all(c in "0123456789abcdef" for c in digest) else None


def verify_store(path: str | Path) -> str:
    """Recompute a sealed store's SHA-256 and compare it with its seal; returns the digest.

    Raises
    ------
    InputError
        The file has no seal, or its contents changed since it was written.
    """
    p = assemble.check_exists(path)
    want = stored_digest(p)
    if want is None:
        raise InputError("the store has no integrity seal", source=p, expected="a run store written by write_runs")
    got = _digest_after_userblock(p)
    if got != want:
        raise InputError(
            f"the file changed since it was written (SHA-256 {got[:12]}... against the sealed {want[:12]}...)",
            source=p,
            expected="an unmodified run store",
        )
    return got


def _key(name: str) -> str:
    return urllib.parse.quote(name, safe="") if name not in (".", "..") else urllib.parse.quote(name + "~")


def is_hdf5(path: str | Path) -> bool:
    """True when the file starts with the HDF5 signature (at 0 or a user-block offset)."""
    try:
        with open(path, "rb") as f:
            for offset in (0, 512, 1024, 2048, 4096):
                f.seek(offset)
                if f.read(8) == _SIGNATURE:
                    return True
    except OSError:
        return False
    return False


@contextlib.contextmanager
def _damage_reported(p: Path):
    """h5py's errors on a damaged file (a cut or overwritten block) as one InputError."""
    try:
        yield
    except CorrelateError:
        raise
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:  # h5py raises these on damaged files
        raise InputError(
            f"the file is damaged ({type(exc).__name__}: {exc})",
            source=p,
            expected="a complete HDF5 file (truncated or overwritten?)",
        ) from None


def _open(path: str | Path, mode: str = "r"):
    import h5py

    p = assemble.check_exists(path)
    if p.is_dir():
        raise InputError("is a folder, not an HDF5 file", source=p, expected="an HDF5 file")
    try:
        return h5py.File(p, mode)
    except OSError as exc:
        size = p.stat().st_size
        hint = "the file is empty" if size == 0 else f"not a readable HDF5 file ({exc})"
        raise InputError(hint, source=p, expected="a complete HDF5 file (truncated or still being written?)") from None


# --- JSON metadata -------------------------------------------------------------------
def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (set, frozenset, tuple)):
        return list(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def _to_json(obj, what: str) -> str:
    try:
        return json.dumps(obj, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{what} cannot be stored: {exc}", expected="metadata made of numbers, strings, lists and dicts"
        ) from None


def _from_json(text, source, field: str):
    if isinstance(text, bytes):
        text = text.decode("utf-8")
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"metadata is not valid JSON ({exc})", source=source, field=field, expected="a JSON object"
        ) from None


def _attr_str(value) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


# --- writing -------------------------------------------------------------------------
def _encode_run(run: Run) -> dict[str, Any]:
    """Everything to write for one run, serialised first so a bad run fails before any I/O."""
    where = f"run {run.id!r}"
    scalars = [
        {"name": s.name, "value": s.value, "quantity": s.quantity, "uncertainty": s.uncertainty, "meta": dict(s.meta)}
        for s in run.scalars.values()
    ]
    chans = []
    for ch in run:
        chans.append((ch, _to_json(dict(ch.meta), f"{where}, channel {ch.name!r} metadata")))
    assemble.source_hashes(run)  # a store is provenance: take the digests a reader deferred
    return {
        "run": run,
        "meta": _to_json(run.meta, f"{where} metadata"),
        "scalars": _to_json(scalars, f"{where} scalars"),
        "channels": chans,
    }


def _write_channel(chan_grp, time_grp, ch: Channel, meta_json: str, time_keys: dict, compression):
    # No timestamps in the object headers: the same runs give the same bytes.
    kw = {"compression": compression, "track_times": False} if compression else {"track_times": False}
    ds = chan_grp.create_dataset(_key(ch.name), data=ch.values, dtype="f8", **kw)
    ds.attrs["name"] = ch.name
    ds.attrs["quantity"] = ch.quantity
    ds.attrs["unit"] = ch.unit
    ds.attrs["meta"] = meta_json
    if ch.is_uniform:
        ds.attrs["dt"] = ch.dt
        ds.attrs["t0"] = ch.t0
    else:
        t = ch.time_explicit
        key = None
        for known, arr in time_keys.items():  # channels sampled together share one time dataset
            if arr is t or (arr.shape == t.shape and np.array_equal(arr, t)):
                key = known
                break
        if key is None:
            key = _key(ch.name)
            time_grp.create_dataset(key, data=t, dtype="f8", **kw)
            time_keys[key] = t
        ds.attrs["time"] = key


def _write_run(runs_grp, enc: dict[str, Any], compression) -> None:
    run: Run = enc["run"]
    grp = runs_grp.create_group(_key(run.id), track_order=True)
    grp.attrs["run_id"] = run.id
    if run.configuration is not None:
        grp.attrs["configuration"] = run.configuration
    grp.attrs["meta"] = enc["meta"]
    grp.attrs["scalars"] = enc["scalars"]
    chan_grp = grp.create_group("channels", track_order=True)
    time_grp = grp.create_group("time", track_order=True)
    time_keys: dict[str, np.ndarray] = {}
    for ch, meta_json in enc["channels"]:
        _write_channel(chan_grp, time_grp, ch, meta_json, time_keys, compression)


def write_runs(
    path: str | Path, runs: Run | Iterable[Run], *, mode: str = "replace", compression: str | None = None
) -> Path:
    """Write runs to an HDF5 run store, atomically.

    Parameters
    ----------
    path : str or Path
        The store file (``.h5``).
    runs : Run or iterable of Run
        Run ids must be unique.
    mode : {"replace", "update"}
        ``"replace"``: the file holds exactly ``runs`` afterwards.
        ``"update"``: runs already in the file and not among ``runs`` are kept
        (copied unchanged); runs with the same id are replaced.
    compression : str, optional
        HDF5 filter for the datasets (``"gzip"``, ``"lzf"``); none by default,
        which reads fastest.

    Returns
    -------
    Path

    Notes
    -----
    The new file is written to a temporary file in the same folder, sealed
    (the SHA-256 of its HDF5 data in its user block, see :func:`verify_store`),
    flushed (fsync) and renamed over ``path``; on any failure the previous file
    is unchanged and the temporary file removed.
    """
    import h5py

    if mode not in ("replace", "update"):
        raise ParameterError(f"unknown mode {mode!r}", field="parameter 'mode'", expected="'replace' or 'update'")
    runs = [runs] if isinstance(runs, Run) else list(runs)
    ids = set()
    for r in runs:
        if not isinstance(r, Run):
            raise ParameterError(f"{r!r} is not a Run", field="parameter 'runs'", expected="Run objects")
        if r.id in ids:
            raise ParameterError(f"two runs with id {r.id!r}", field="parameter 'runs'", expected="unique run ids")
        ids.add(r.id)
    encoded = [_encode_run(r) for r in runs]
    target = Path(path)
    keep_from = None
    if mode == "update" and target.exists():
        with _open(target) as f:
            _check_store(f, target)
            keep_from = [k for k in f["runs"] if _attr_str(f["runs"][k].attrs.get("run_id", k)) not in ids]
    with atomic_path(target, suffix=".h5.tmp") as tmp:
        with h5py.File(tmp, "w", track_order=True, userblock_size=USERBLOCK_SIZE) as out:
            out.attrs["format"] = FORMAT_NAME
            out.attrs["format_version"] = FORMAT_VERSION
            runs_grp = out.create_group("runs", track_order=True)
            if keep_from:
                with h5py.File(target, "r") as old:
                    for key in keep_from:
                        old.copy(old["runs"][key], runs_grp, name=key)
            for enc in encoded:
                _write_run(runs_grp, enc, compression)
        _seal(tmp)  # after h5py closed the file: every byte of it is in the digest
    return target


# --- reading -------------------------------------------------------------------------
def _check_store(f, source) -> None:
    fmt = f.attrs.get("format")
    if fmt is None or _attr_str(fmt) != FORMAT_NAME:
        raise InputError(
            "not a correlate run store (no format='correlate-runs' attribute)",
            source=source,
            field="attribute 'format' of /",
            expected="a file written by correlate.io.hdf5.write_runs, or read_hdf5_generic(path, mapping)",
        )
    version = int(f.attrs.get("format_version", 0))
    if version > FORMAT_VERSION:
        raise InputError(
            f"store format version {version} is newer than this reader ({FORMAT_VERSION})",
            source=source,
            field="attribute 'format_version' of /",
            expected=f"<= {FORMAT_VERSION}",
        )
    if "runs" not in f:
        raise InputError("no /runs group", source=source, field="/runs", expected="a /runs group")


def _need(attrs, key: str, source, where: str):
    if key not in attrs:
        raise InputError(
            f"missing attribute {key!r}",
            source=source,
            field=f"attribute {key!r} of {where}",
            expected="the attributes of the correlate run store layout (docs/formats.md)",
        )
    return attrs[key]


_VSTR_MTYPE = []  # h5py's memory type of a variable-length UTF-8 string, made once


def _low_level_read(ds, raw: bytes, kind: type):
    """One scalar attribute read straight into a str or float, or None when it is of another type or shape.

    HDF5 converts the stored type to the memory type or refuses (a number to
    a string, a fixed-length to a variable-length string, an array to a
    scalar), and a refusal falls back to h5py's own reading.
    """
    from h5py import h5a

    if kind is str and not _VSTR_MTYPE:
        import h5py
        from h5py import h5t

        _VSTR_MTYPE.append(h5t.py_create(h5py.string_dtype()))
    try:
        aid = h5a.open(ds.id, raw)
        if aid.shape != ():  # h5py's low-level read fills a scalar with an array's first element
            return None
        if kind is float:
            buf = np.empty((), dtype=np.float64)
            aid.read(buf)
            return float(buf)
        buf = np.empty((), dtype=object)
        aid.read(buf, mtype=_VSTR_MTYPE[0])
    except (TypeError, ValueError, OSError, RuntimeError):
        return None
    value = buf[()]
    return value.decode("utf-8", "surrogateescape") if isinstance(value, bytes) else value


def _dataset_attrs(ds, kinds: Mapping[str, type]) -> tuple[set[str], dict[str, Any]]:
    """The attribute names of a dataset, and the values of those named in ``kinds`` ({name: str or float}).

    h5py's ``ds.attrs[name]`` costs about 100 us (most of it translating the
    HDF5 type), which made up most of a large read's overhead over bare h5py:
    the run store's own attributes are read as the type they are written with,
    through the low-level API; any other type goes through ``ds.attrs[name]``,
    which gives what it always gave.
    """
    from h5py import h5a

    raw_names: list[bytes] = []
    h5a.iterate(ds.id, raw_names.append)
    names = {raw.decode("utf-8", "surrogateescape"): raw for raw in raw_names}
    values: dict[str, Any] = {}
    for name, kind in kinds.items():
        if name in names:
            value = _low_level_read(ds, names[name], kind)
            values[name] = ds.attrs[name] if value is None else value
    return set(names), values


#: The attributes of a channel dataset that the reader uses, and the type it reads them as.
_CHANNEL_ATTRS = {"quantity": str, "unit": str, "meta": str, "dt": float, "t0": float, "time": str}


def _read_group(grp, source) -> Run:
    where = grp.name
    run_id = _attr_str(_need(grp.attrs, "run_id", source, where))
    cfg = grp.attrs.get("configuration")
    meta = _from_json(grp.attrs.get("meta", "{}"), source, f"attribute 'meta' of {where}")
    scalars = []
    for s in _from_json(grp.attrs.get("scalars", "[]"), source, f"attribute 'scalars' of {where}"):
        try:
            scalars.append(Scalar(s["name"], float(s["value"]), s["quantity"], s.get("uncertainty"), s.get("meta", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"bad scalar entry {s!r} ({exc})",
                source=source,
                field=f"attribute 'scalars' of {where}",
                expected="name, value, quantity",
            ) from None
    time_grp = grp.get("time")
    times: dict[str, np.ndarray] = {}
    channels = []
    chan_grp = grp.get("channels")
    if chan_grp is None:
        raise InputError("no channels group", source=source, field=f"{where}/channels", expected="a channels group")
    chan_path = chan_grp.name
    for key in chan_grp:
        ds = chan_grp[key]
        dwhere = f"{chan_path}/{key}"
        # The attributes the reader uses, in one low-level pass; the key is the
        # percent-encoded name, so the name attribute need not be read.
        present, attrs = _dataset_attrs(ds, _CHANNEL_ATTRS)
        if "quantity" not in present:
            _need(attrs, "quantity", source, dwhere)
        name = urllib.parse.unquote(key)
        if name.endswith("~") and "name" in present:  # "." and ".." are stored as ".~", "..~"
            name = _attr_str(ds.attrs["name"])
        quantity = _attr_str(attrs["quantity"])
        unit = _attr_str(attrs["unit"]) if "unit" in present else QUANTITY_SI.get(quantity, "")
        ch_meta = _from_json(attrs["meta"], source, f"attribute 'meta' of {dwhere}") if "meta" in present else {}
        try:
            values = ds[()]
        except OSError as exc:
            raise InputError(
                f"cannot read the data ({exc})", source=source, field=dwhere, expected="a complete HDF5 file"
            ) from None
        if values.ndim != 1:
            raise InputError(
                f"dataset has shape {values.shape}", source=source, field=dwhere, expected="a one-dimensional dataset"
            )
        if values.dtype != np.float64:
            values = values.astype(np.float64)
        if quantity not in QUANTITY_SI:
            raise UnitError(
                f"unknown quantity {quantity!r}",
                source=source,
                field=f"attribute 'quantity' of {dwhere}",
                expected="one of " + ", ".join(QUANTITY_SI),
            )
        if unit != QUANTITY_SI[quantity]:  # written by another tool in a non-SI unit
            try:
                values, _, _ = to_si(values, unit, quantity)
            except UnitError as exc:
                raise UnitError(
                    exc.problem, source=source, field=f"attribute 'unit' of {dwhere}", expected=exc.expected
                ) from None
        try:
            if "dt" in present:
                ch = Channel(
                    name,
                    quantity,
                    values,
                    dt=float(attrs["dt"]),
                    t0=float(attrs["t0"]) if "t0" in present else 0.0,
                    meta=ch_meta,
                )
            else:
                tkey = _attr_str(_need(attrs, "time", source, dwhere))
                if tkey not in times:
                    if time_grp is None or tkey not in time_grp:
                        raise InputError(
                            f"time dataset {tkey!r} is missing",
                            source=source,
                            field=f"attribute 'time' of {dwhere}",
                            expected=f"{where}/time/{tkey}",
                        )
                    times[tkey] = time_grp[tkey][()].astype(np.float64, copy=False)
                ch = Channel(name, quantity, values, time_explicit=times[tkey], meta=ch_meta)
        except CorrelateError as exc:
            raise type(exc)(exc.problem, source=source, field=dwhere, expected=exc.expected) from None
        channels.append(ch)
    return Run(run_id, channels, configuration=None if cfg is None else _attr_str(cfg), scalars=scalars, meta=meta)


def _with_provenance(run: Run, source: Path, digest: str | None) -> Run:
    # The run's own provenance (the raw files it was reduced from) is kept
    # under "derived_from"; source_files names the store it was read from now.
    meta = dict(run.meta)
    if "source_files" in meta and "derived_from" not in meta:
        meta["derived_from"] = {"source_files": meta.get("source_files"), "source_hashes": meta.get("source_hashes")}
    key = str(source.resolve())
    meta["source_files"] = [key]
    meta["source_hashes"] = {key: digest} if digest is not None else {}
    meta["store_file"] = key
    return run.replace(meta=meta)


def _read(path, run_ids: list[str] | None, hash_source: bool, verify: bool = False) -> list[Run]:
    p = assemble.check_exists(path)
    sealed = _read_seal(p) if (hash_source or verify) else None
    if verify and sealed is None:
        raise InputError("the store has no integrity seal", source=p, expected="a run store written by write_runs")
    # Hash in a second thread while h5py reads (hashlib releases the GIL): only to verify a seal,
    # or for a store written before stores were sealed.
    need_hash = verify or (hash_source and sealed is None)
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=1) if need_hash else None
    fut = None
    if pool:
        fut = pool.submit(_digest_after_userblock if verify else assemble.sha256_file, p)
    try:
        runs = _read_groups(p, run_ids)
        digest = fut.result() if fut else sealed
    finally:
        if pool:
            pool.shutdown(wait=True)
    if verify and digest != sealed:
        raise InputError(
            f"the file changed since it was written (SHA-256 {digest[:12]}... against the sealed {sealed[:12]}...)",
            source=p,
            expected="an unmodified run store",
        )
    return [_with_provenance(r, p, digest if hash_source or verify else None) for r in runs]


def _read_seal(p: Path) -> str | None:
    try:
        return stored_digest(p)
    except OSError as exc:
        raise InputError(f"cannot read the file ({exc})", source=p, expected="a readable HDF5 file") from None


def _read_groups(p: Path, run_ids: list[str] | None) -> list[Run]:
    with _damage_reported(p), _open(p) as f:
        _check_store(f, p)
        grp = f["runs"]
        by_id = {_attr_str(grp[k].attrs.get("run_id", urllib.parse.unquote(k))): k for k in grp}
        if run_ids is None:
            keys = list(by_id.values())
        else:
            missing = [r for r in run_ids if r not in by_id]
            if missing:
                raise InputError(
                    f"no run {missing[0]!r} in the store",
                    source=p,
                    field=f"run {missing[0]!r}",
                    expected="one of " + (", ".join(by_id) or "(the store is empty)"),
                )
            keys = [by_id[r] for r in run_ids]
        try:
            return [_read_group(grp[k], p) for k in keys]
        except (OSError, KeyError, RuntimeError) as exc:
            raise InputError(f"the file is damaged ({exc})", source=p, expected="a complete HDF5 file") from None


def read_runs(path: str | Path, *, hash_source: bool = True, verify: bool = False) -> list[Run]:
    """All runs of a run store, in the order they were written.

    ``run.meta["source_files"]``/``["source_hashes"]`` name the store file and
    its SHA-256: the digest sealed into the store when it was written (no
    hashing on read; a store without a seal is hashed), or none with
    ``hash_source=False``.  ``verify=True`` recomputes the digest and raises
    :class:`~correlate.errors.InputError` when the file no longer matches its
    seal.  Provenance the run carried when written is kept in
    ``run.meta["derived_from"]``.
    """
    return _read(path, None, hash_source, verify)


def read_run(path: str | Path, run_id: str, *, hash_source: bool = True, verify: bool = False) -> Run:
    """One run of a run store, by id (``hash_source``, ``verify``: :func:`read_runs`)."""
    return _read(path, [run_id], hash_source, verify)[0]


def list_runs(path: str | Path) -> list[str]:
    """The run ids in a run store, in the order they were written."""
    p = assemble.check_exists(path)
    with _open(p) as f:
        _check_store(f, p)
        grp = f["runs"]
        return [_attr_str(grp[k].attrs.get("run_id", urllib.parse.unquote(k))) for k in grp]


# --- any HDF5 layout, through a mapping ------------------------------------------------
def _attr_lookup(f, ds, name: str | None):
    """An attribute on the dataset, else its parent groups up to the root."""
    if not name:
        return None
    node = ds
    while True:
        if name in node.attrs:
            return node.attrs[name]
        if node.name == "/":
            return None
        node = f[node.parent.name]


def _dataset(f, path: str, source, field: str):
    import h5py

    obj = f.get(path)
    if obj is None or not isinstance(obj, h5py.Dataset):
        raise InputError(
            f"no dataset {path!r}", source=source, field=field, expected="a dataset path that exists in the file"
        )
    if obj.ndim != 1 and not (obj.ndim == 2 and 1 in obj.shape):
        raise InputError(
            f"dataset {path!r} has shape {obj.shape}", source=source, field=field, expected="a one-dimensional dataset"
        )
    return obj


def _interval(value, *, rate: bool) -> float | None:
    """A sample interval [s] from a rate [Hz] or an interval attribute; None when it is not a positive number."""
    if value is None:
        return None
    try:
        x = float(np.asarray(value).ravel()[0])
    except (TypeError, ValueError, IndexError):
        return None
    if not (math.isfinite(x) and x > 0):
        return None
    return 1.0 / x if rate else x


def read_hdf5_generic(path: str | Path, mapping: Mapping[str, Any], **options) -> Run:
    """Read an HDF5 file of any layout, told where the data is.

    Parameters
    ----------
    path : str or Path
    mapping : dict
        ``channels``: ``{name: spec}`` where ``name`` is the channel name to
        give (canonical names are recognised) and ``spec`` is a dataset path or
        a dict with ``path`` and optionally ``unit`` (else read from the
        attribute named by ``unit_attr``), ``quantity``, ``time``,
        ``sample_rate_attr``, ``dt_attr``, ``t0_attr``, ``sample_rate`` [Hz].
        Top-level keys give defaults for all channels: ``time`` (a dataset path
        or ``{"path": ..., "unit": "ms"}``), ``unit_attr`` (default
        ``"unit"``), ``sample_rate_attr``, ``dt_attr``, ``t0_attr`` (looked up
        on the dataset, then its parent groups), ``t0`` [s], ``run_id``,
        ``configuration``.
    **options
        Common reader options (``channel_map``, ``units``, ``run_id`` ...).

    Examples
    --------
    >>> mapping = {"time": {"path": "/daq/t", "unit": "ms"},
    ...            "channels": {"P1": {"path": "/daq/ch3", "unit": "kPa"},
    ...                         "accel_plate_z": {"path": "/daq/ch1", "unit": "g"}}}
    >>> run = read_hdf5_generic("rig.h5", mapping)      # doctest: +SKIP
    """
    p = assemble.check_exists(path)
    opts = assemble.check_options(options, ("hash_source",), p, "HDF5")
    if not isinstance(mapping, Mapping) or not isinstance(mapping.get("channels"), Mapping) or not mapping["channels"]:
        raise ParameterError(
            "mapping needs a 'channels' table",
            source=p,
            field="parameter 'mapping'",
            expected="{'channels': {name: dataset path or {'path': ..., 'unit': ...}}}",
        )
    digest = assemble.sha256_file(p) if options.get("hash_source", True) else None
    channels = []
    with _damage_reported(p), _open(p) as f:

        def time_of(spec, field):
            if isinstance(spec, str):
                spec = {"path": spec}
            ds = _dataset(f, spec.get("path", ""), p, field)
            unit = spec.get("unit") or (_attr_str(_attr_lookup(f, ds, mapping.get("unit_attr", "unit")) or "")) or "s"
            raw = np.asarray(ds[()], dtype=np.float64).ravel()
            try:
                t, _, _ = to_si(raw, unit, "time")
            except UnitError as exc:
                raise UnitError(exc.problem, source=p, field=field, expected="a unit of time such as s or ms") from None
            return assemble.time_base(
                t, source=p, where=lambda i: f"{ds.name}[{i}]", tolerance=opts["uniform_tolerance"]
            )

        shared_time = None
        for name, spec in mapping["channels"].items():
            if isinstance(spec, str):
                spec = {"path": spec}
            if not isinstance(spec, Mapping) or "path" not in spec:
                raise ParameterError(
                    f"channel {name!r}: no dataset path",
                    source=p,
                    field=f"parameter 'mapping', channel {name!r}",
                    expected="{'path': '/group/dataset'}",
                )
            field = f"dataset {spec['path']!r}"
            ds = _dataset(f, spec["path"], p, field)
            try:
                values = np.asarray(ds[()], dtype=np.float64).ravel()
            except (TypeError, ValueError) as exc:
                raise InputError(f"not numeric data ({exc})", source=p, field=field, expected="numbers") from None
            assemble.check_finite(values, source=p, where=lambda i, name=ds.name: f"{name}[{i}]")
            unit = spec.get("unit")
            if unit is None:
                found = _attr_lookup(f, ds, spec.get("unit_attr", mapping.get("unit_attr", "unit")))
                unit = None if found is None else _attr_str(found)
            # Time base: an explicit time dataset, else a sample rate / interval.
            tspec = spec.get("time", mapping.get("time") if "time" in mapping else None)
            if tspec is not None:
                if "time" in spec:
                    timing = time_of(tspec, f"time of channel {name!r}")
                else:
                    if shared_time is None:
                        shared_time = time_of(tspec, "mapping 'time'")
                    timing = shared_time
                n_t = round(timing["time"].size) if "time" in timing else None
                if n_t is not None and n_t != values.size:
                    raise InputError(
                        f"{values.size} samples but {n_t} time stamps",
                        source=p,
                        field=field,
                        expected="one time stamp per sample",
                    )
            else:
                dt = None
                if spec.get("sample_rate"):
                    dt = _interval(spec["sample_rate"], rate=True)
                rate_attr = spec.get("sample_rate_attr", mapping.get("sample_rate_attr"))
                dt_attr = spec.get("dt_attr", mapping.get("dt_attr"))
                if dt is None and rate_attr:
                    dt = _interval(_attr_lookup(f, ds, rate_attr), rate=True)
                if dt is None and dt_attr:
                    dt = _interval(_attr_lookup(f, ds, dt_attr), rate=False)
                if dt is None or not (math.isfinite(dt) and dt > 0):
                    raise InputError(
                        f"no time base for channel {name!r}",
                        source=p,
                        field=field,
                        expected="mapping 'time', 'sample_rate', or an attribute named by "
                        "'sample_rate_attr'/'dt_attr' holding a positive number",
                    )
                t0_attr = spec.get("t0_attr", mapping.get("t0_attr"))
                t0 = _attr_lookup(f, ds, t0_attr) if t0_attr else None
                try:
                    t0 = float(np.asarray(t0).ravel()[0]) if t0 is not None else float(mapping.get("t0", 0.0))
                except (TypeError, ValueError, IndexError):
                    raise InputError(
                        f"time of the first sample {t0!r} is not a number",
                        source=p,
                        field=field,
                        expected="a number [s] in the attribute named by 't0_attr', or mapping 't0'",
                    ) from None
                timing = {"dt": dt, "t0": t0}
            channels.append(
                assemble.make_channel(
                    ds.name,
                    values,
                    unit,
                    timing=timing,
                    source=p,
                    field=field,
                    options=opts,
                    base_name=name,
                    default_name=name,
                    quantity=spec.get("quantity"),
                )
            )
    return assemble.build_run(
        mapping.get("run_id") or p.stem,
        channels,
        source=p,
        hashes={str(p.resolve()): digest} if digest else {},
        options=opts,
        fmt="hdf5",
        configuration=mapping.get("configuration"),
    )


def read_hdf5(
    path: str | Path,
    *,
    run_id: str | None = None,
    mapping: Mapping[str, Any] | None = None,
    hash_source: bool = True,
    **options,
) -> Run:
    """Read one run from an HDF5 file (the entry point used by :func:`correlate.io.read`).

    A run store gives the run ``run_id`` (or its only run); another layout needs
    ``mapping`` (see :func:`read_hdf5_generic`).
    """
    p = assemble.check_exists(path)
    if mapping is not None:
        return (
            read_hdf5_generic(p, mapping, run_id=run_id, **options)
            if run_id
            else read_hdf5_generic(p, mapping, **options)
        )
    opts = assemble.check_options(options, (), p, "HDF5 run store")
    if opts["units"] or opts["quantities"]:
        raise ParameterError(
            "units/quantities options do not apply to a run store (it is stored in SI)",
            source=p,
            field="parameter 'units'",
            expected="no units option",
        )
    with _damage_reported(p), _open(p) as f:
        _check_store(f, p)
        ids = [_attr_str(f["runs"][k].attrs.get("run_id", urllib.parse.unquote(k))) for k in f["runs"]]
    if run_id is None:
        if len(ids) != 1:
            raise InputError(
                f"the store holds {len(ids)} runs",
                source=p,
                field="parameter 'run_id'",
                expected="run_id= one of " + (", ".join(ids) or "(none)"),
            )
        run_id = ids[0]
    run = read_run(p, run_id, hash_source=hash_source)
    if opts["channel_map"]:
        renamed = []
        for ch in run:
            new = opts["channel_map"].get(ch.name)
            renamed.append(ch.replace(name=new) if new else ch)
        run = run.replace(channels=renamed)
    if opts.get("configuration"):
        run = run.replace(configuration=opts["configuration"])
    return run
