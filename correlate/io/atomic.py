"""Atomic file writes: a file is either the old one or the complete new one.

Write to a temporary file in the target's folder (same file system, so the
rename is atomic), flush it to disk, then ``os.replace`` it over the target.
If anything fails before the rename the temporary file is removed and the
previous file is untouched.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from ..errors import CorrelateError, InputError


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable; not all platforms allow opening a folder.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(target: str | Path, suffix: str = ".tmp"):
    """Yield a temporary path next to ``target``; on success it replaces ``target``.

    Examples
    --------
    >>> with atomic_path("store.h5") as tmp:            # doctest: +SKIP
    ...     with h5py.File(tmp, "w") as f: ...
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise InputError("the folder does not exist", source=folder, expected="an existing folder to write into")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        fsync_file(tmp)
        if target.exists():
            shutil.copymode(target, tmp)
        else:
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
        _fsync_dir(folder)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, CorrelateError):
            raise InputError(
                f"could not write the file: {exc}", source=target, expected="a writable folder with free space"
            ) from exc
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(target: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``target`` atomically; returns the path."""
    target = Path(target)
    with atomic_path(target) as tmp, open(tmp, "wb") as f:
        f.write(data)
    return target


@contextlib.contextmanager
def atomic_folder(target: str | Path, *, overwrite: bool = False):
    """Yield a temporary folder next to ``target``; on success it becomes ``target``.

    An existing ``target`` is replaced only with ``overwrite=True`` (it is
    renamed aside first and removed after the new folder is in place).
    """
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("the folder does not exist", source=parent, expected="an existing folder to write into")
    if target.exists() and not overwrite:
        raise InputError("already exists", source=target, expected="a new path, or overwrite=True")
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private; the result is an ordinary folder
    try:
        yield tmp
        old = None
        if target.exists():
            # Two renames: a folder cannot be replaced by another in one step.
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.replace(target, old)
        try:
            os.replace(tmp, target)
        except OSError:
            if old is not None:
                os.replace(old, target)
            raise
        _fsync_dir(parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError):
            raise InputError(
                f"could not write the folder: {exc}", source=target, expected="a writable folder with free space"
            ) from exc
        raise
