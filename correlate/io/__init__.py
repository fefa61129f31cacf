"""Readers and writers of lab data files.

:func:`read` opens any supported file as a :class:`~correlate.data.Run` in SI
units with canonical channel names; :func:`detect_format` tells which reader
it would use.  The formats (docs/formats.md, "Data file formats"):

=======  =====================================================  =======================
name     files                                                  module
=======  =====================================================  =======================
csv      .csv .tsv .txt .asc (DAQ exports)                      :mod:`correlate.io.csv`
lvm      .lvm (LabVIEW Measurement text)                        :mod:`correlate.io.lvm`
hdf5     .h5 .hdf5 (run store, or any layout with ``mapping``)  :mod:`correlate.io.hdf5`
mme      ISO/TS 13499 folder, .mme, .zip, .tar.gz               :mod:`correlate.io.mme`
tdms     .tdms (NI)                                             :mod:`correlate.io.tdms`
mdf      .mf4 .mdf .dat (ASAM MDF)                              :mod:`correlate.io.mdf`
=======  =====================================================  =======================

Every reader accepts the options ``channel_map`` ({name in file: canonical
name}), ``units`` ({name in file: unit}), ``quantities``, ``run_id``,
``configuration`` and ``uniform_tolerance``, plus its own (see each reader).
Every run records ``meta["source_files"]`` and the SHA-256 of each in
``meta["source_hashes"]`` (the TDMS and MDF readers defer it until
:func:`source_hashes` asks, as a report or a run store does: hashing a large
binary file costs more than reading it); every channel records ``original_name``,
``original_unit`` and ``source_file``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..data import Run
from ..errors import CorrelateError, InputError, ParameterError
from . import assemble
from .assemble import source_hashes

#: The supported formats: name -> extensions and description.
FORMATS: dict[str, dict[str, Any]] = {
    "csv": {
        "extensions": [".csv", ".tsv", ".txt", ".asc", ".dat"],
        "description": "DAQ text export: metadata lines, names row, optional units row; , ; or tab; decimal comma",
    },
    "lvm": {
        "extensions": [".lvm"],
        "description": "NI LabVIEW Measurement text file: file header, segments with channel headers, comments",
    },
    "hdf5": {
        "extensions": [".h5", ".hdf5", ".hdf", ".he5"],
        "description": "correlate run store (own layout), or any layout through mapping=",
    },
    "mme": {
        "extensions": [".mme", ".zip", ".tar.gz", ".tgz", ".tar", "(folder)"],
        "description": "ISO/TS 13499 test folder, its .mme file, or a .zip/.tar.gz of it",
    },
    "tdms": {
        "extensions": [".tdms"],
        "description": "NI TDMS (npTDMS): unit_string, waveform timing or a time channel",
    },
    "mdf": {
        "extensions": [".mf4", ".mdf", ".mf3", ".dat"],
        "description": "ASAM MDF 3/4 (asammdf): Signal units and timestamps",
    },
}

_MAGIC = [
    (b"\x89HDF\r\n\x1a\n", "hdf5"),
    (b"TDSm", "tdms"),
    (b"MDF     ", "mdf"),
    (b"UnFinMF ", "mdf"),
    (b"PK\x03\x04", "mme"),
    (b"PK\x05\x06", "mme"),
    (b"\x1f\x8b", "mme"),
    (b"LabVIEW Measurement", "lvm"),
    (b"\xef\xbb\xbfLabVIEW Measurement", "lvm"),
]
_TEXT_EXT = (".csv", ".tsv", ".txt", ".asc", ".dat")


def _has_mme(folder: Path) -> bool:
    for depth in ("*", "*/*"):
        for f in folder.glob(depth):
            if f.is_file() and f.suffix.lower() == ".mme":
                return True
    return False


def detect_format(path: str | Path) -> str:
    """The format name (a key of :data:`FORMATS`) of a file or folder.

    Binary formats are recognised by their first bytes (so a misnamed file is
    still read right); text by its extension.

    Raises
    ------
    InputError
        When the path does not exist or the format is not supported.
    """
    p = assemble.check_exists(path)
    if p.is_dir():
        if _has_mme(p):
            return "mme"
        raise InputError(
            "folder holds no ISO/TS 13499 .mme file", source=p, expected="an MME test folder, or a data file"
        )
    name = p.name.lower()
    try:
        with open(p, "rb") as f:
            head = f.read(32)
    except OSError as exc:
        raise InputError(f"cannot open the file ({exc.strerror})", source=p, expected="a readable file") from None
    for magic, fmt in _MAGIC:
        if head.startswith(magic):
            return fmt
    if is_hdf5_at_offset(p):
        return "hdf5"
    if name.endswith(_TEXT_EXT):
        return "csv"
    if name.endswith(".mme"):
        return "mme"
    for fmt, spec in FORMATS.items():
        if any(name.endswith(ext) for ext in spec["extensions"] if ext.startswith(".")):
            return fmt
    ext = "".join(p.suffixes[-2:]) if name.endswith(".gz") else p.suffix
    raise InputError(
        f"unsupported file type {ext or '(no extension)'!r}",
        source=p,
        expected="one of " + ", ".join(sorted({e for s in FORMATS.values() for e in s["extensions"]})),
    )


def is_hdf5_at_offset(p: Path) -> bool:
    from .hdf5 import is_hdf5

    return is_hdf5(p)


def read(path: str | Path, format: str | None = None, **options) -> Run:
    """Read a lab data file (or MME folder) into a Run.

    Parameters
    ----------
    path : str or Path
    format : str, optional
        A key of :data:`FORMATS`; detected from the file when omitted.
    **options
        Reader options: ``channel_map``, ``units``, ``quantities``, ``run_id``,
        ``configuration``, ``uniform_tolerance`` for every format; ``time_column``,
        ``delimiter``, ``decimal``, ``encoding`` (csv); ``run_id``, ``mapping``,
        ``hash_source`` (hdf5); ``group``, ``time_channel`` (tdms); ``group`` (mdf);
        ``segment``, ``encoding`` (lvm).

    Returns
    -------
    Run
        Channels in SI with canonical names where they could be decoded.

    Raises
    ------
    CorrelateError
        InputError, UnitError or ParameterError naming the file, the line or
        key, and what was expected.
    """
    p = Path(path)
    fmt = format if format is not None else detect_format(p)
    if fmt not in FORMATS:
        raise ParameterError(
            f"unknown format {fmt!r}", source=p, field="parameter 'format'", expected="one of " + ", ".join(FORMATS)
        )
    try:
        if fmt == "csv":
            from .csv import read_csv

            return read_csv(p, **options)
        if fmt == "hdf5":
            from .hdf5 import read_hdf5

            return read_hdf5(p, **options)
        if fmt == "mme":
            from .mme import read_mme

            return read_mme(p, **options)
        if fmt == "tdms":
            from .tdms import read_tdms

            return read_tdms(p, **options)
        if fmt == "lvm":
            from .lvm import read_lvm

            return read_lvm(p, **options)
        from .mdf import read_mdf

        return read_mdf(p, **options)
    except CorrelateError:
        raise
    except TypeError as exc:
        if "unexpected keyword" in str(exc):  # an option that reader does not take
            raise ParameterError(str(exc), source=p, expected=f"options of the {fmt} reader") from None
        raise
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", source=p, expected="a readable file") from None


__all__ = ["FORMATS", "detect_format", "read", "source_hashes"]
