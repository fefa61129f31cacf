"""Uploaded files: type and size checks, safe names, a per-session workspace.

Nothing a browser sends can write outside the session's workspace folder:
every name is reduced to its last path component and to a safe character set,
the resolved target is checked to lie inside the workspace, and a zip archive
(an MME test folder is often delivered zipped) is unpacked member by member
with the same rules, without symlinks and with a cap on the unpacked size.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import tempfile
import unicodedata
import zipfile
from collections.abc import Iterable
from pathlib import Path, PurePosixPath, PureWindowsPath

from ..errors import InputError

#: File types the dashboard accepts (lower-case suffixes without the dot).
ALLOWED_TYPES = ("csv", "txt", "h5", "hdf5", "tdms", "mf4", "mdf", "toml", "zip")
#: Largest single upload [bytes].
MAX_FILE_BYTES = 100 * 1024 * 1024
#: Largest total of one upload batch, and of the files unpacked from one zip [bytes].
MAX_TOTAL_BYTES = 300 * 1024 * 1024
#: Most members a zip may hold.
MAX_ZIP_MEMBERS = 2000

_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def workspace_root() -> Path:
    """Folder under which every session gets its workspace.

    ``$CORRELATE_WORKSPACE`` when set, else ``<system temp>/correlate-workspace``.
    """
    root = os.environ.get("CORRELATE_WORKSPACE")
    return Path(root) if root else Path(tempfile.gettempdir()) / "correlate-workspace"


def session_workspace(session_id: str) -> Path:
    """The workspace folder of one dashboard session (created on first use)."""
    sid = safe_name(session_id, default="session")
    root = workspace_root()
    root.mkdir(parents=True, exist_ok=True)
    ws = root / sid
    ws.mkdir(exist_ok=True)
    return ws


def safe_name(name: str, *, default: str = "upload") -> str:
    """A file name that cannot leave its folder.

    The last component of the name (taken with both ``/`` and ``\\`` as
    separators), NFKC-normalised, with every character outside
    ``A-Z a-z 0-9 . _ -`` replaced by ``_``, no leading dots (no hidden files,
    no ``..``), at most 120 characters.  ``default`` when nothing is left.
    """
    name = unicodedata.normalize("NFKC", str(name)).replace("\0", "")
    name = PureWindowsPath(PurePosixPath(name.replace("\\", "/")).name).name
    name = _SAFE.sub("_", name).lstrip(".")
    if len(name) > 120:
        stem, dot, suffix = name.rpartition(".")
        name = (stem[:110] + dot + suffix[:9]) if dot else name[:120]
    return name or default


def suffix_of(name: str) -> str:
    return name.rsplit(".", 1)[-1].lower() if "." in name else ""


def check_upload(name: str, size: int) -> None:
    """Refuse a file of a type the workbench does not read, or too large."""
    kind = suffix_of(name)
    if kind not in ALLOWED_TYPES:
        raise InputError(
            f"file type '.{kind}' is not accepted" if kind else "the file has no type suffix",
            source=name,
            expected="one of " + ", ".join("." + t for t in ALLOWED_TYPES),
        )
    if size > MAX_FILE_BYTES:
        raise InputError(
            f"file is {size / 1e6:.1f} MB", source=name, expected=f"at most {MAX_FILE_BYTES / 1e6:.0f} MB per file"
        )


def _inside(folder: Path, target: Path) -> Path:
    folder_r, target_r = folder.resolve(), target.resolve()
    if not target_r.is_relative_to(folder_r) or target_r == folder_r:
        raise InputError(
            "the file name points outside the workspace", source=str(target.name), expected="a plain file name"
        )
    return target_r


def save_uploads(files: Iterable[tuple[str, bytes]], folder: Path) -> list[Path]:
    """Check and write uploaded ``(name, data)`` pairs into ``folder``.

    Every file is checked before any is written, so a refused batch writes
    nothing.  Zip archives are unpacked into a folder named after them.

    Returns
    -------
    list of Path
        What was written (files, and one folder per zip).

    Raises
    ------
    InputError
        For a refused type or size, a name that would leave the folder, a
        zip with unsafe members or too large once unpacked.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    items = [(safe_name(n), n, d) for n, d in files]
    total = 0
    seen = set()
    for safe, original, data in items:
        check_upload(original, len(data))
        total += len(data)
        if safe in seen:
            raise InputError("two uploaded files have the same name", source=original, expected="distinct file names")
        seen.add(safe)
        _inside(folder, folder / safe)
    if total > MAX_TOTAL_BYTES:
        raise InputError(
            f"the upload is {total / 1e6:.1f} MB in all", expected=f"at most {MAX_TOTAL_BYTES / 1e6:.0f} MB"
        )
    for safe, original, data in items:
        if suffix_of(safe) == "zip":
            _check_zip(data, original)
    written = []
    for safe, original, data in items:
        target = _inside(folder, folder / safe)
        if suffix_of(safe) == "zip":
            written.append(
                _unzip(data, folder / safe[: -len(".zip")] if len(safe) > 4 else folder / "archive", original)
            )
        else:
            tmp = target.with_name(f".{target.name}.part")
            tmp.write_bytes(data)
            os.replace(tmp, target)
            written.append(target)
    return written


def _member_parts(info: zipfile.ZipInfo, original: str) -> list[str]:
    name = info.filename.replace("\\", "/")
    if name.startswith("/") or re.match(r"^[A-Za-z]:", name):
        raise InputError(
            f"zip member {info.filename!r} has an absolute path", source=original, expected="relative member names"
        )
    parts = [p for p in name.split("/") if p not in ("", ".")]
    if any(p == ".." for p in parts):
        raise InputError(
            f"zip member {info.filename!r} climbs out of the archive",
            source=original,
            expected="member names without '..'",
        )
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        raise InputError(
            f"zip member {info.filename!r} is a symbolic link", source=original, expected="plain files only"
        )
    return [safe_name(p) for p in parts]


def _check_zip(data: bytes, original: str) -> None:
    import io

    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile:
        raise InputError("not a valid zip archive", source=original, expected="a .zip file") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_ZIP_MEMBERS:
            raise InputError(
                f"the archive holds {len(infos)} members", source=original, expected=f"at most {MAX_ZIP_MEMBERS}"
            )
        size = 0
        for info in infos:
            _member_parts(info, original)
            size += info.file_size
        if size > MAX_TOTAL_BYTES:
            raise InputError(
                f"the archive unpacks to {size / 1e6:.1f} MB",
                source=original,
                expected=f"at most {MAX_TOTAL_BYTES / 1e6:.0f} MB",
            )


def _unzip(data: bytes, dest: Path, original: str) -> Path:
    import io

    dest_parent = dest.parent
    staging = Path(tempfile.mkdtemp(prefix=".unzip-", dir=dest_parent))
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            budget = MAX_TOTAL_BYTES
            for info in zf.infolist():
                parts = _member_parts(info, original)
                if not parts or info.is_dir():
                    continue
                target = _inside(staging, staging.joinpath(*parts))
                target.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, open(target, "wb") as out:
                    while True:  # copy in blocks and count: the header's size may lie
                        block = src.read(1 << 20)
                        if not block:
                            break
                        budget -= len(block)
                        if budget < 0:
                            raise InputError(
                                "the archive unpacks to more than it declares",
                                source=original,
                                expected=f"at most {MAX_TOTAL_BYTES / 1e6:.0f} MB",
                            )
                        out.write(block)
        if dest.exists():
            shutil.rmtree(dest) if dest.is_dir() else dest.unlink()
        os.replace(staging, dest)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return dest


# --- a campaign from uploads ----------------------------------------------------------------
def scrub_paths(text: str) -> str:
    """A message without the server's workspace folders: ``<workspace>/<session>/upload-3/drop01.csv``
    becomes ``drop01.csv`` (the user's own file name), whatever the session id."""
    for root in {str(workspace_root()), str(workspace_root().resolve())}:
        text = re.sub(re.escape(root) + r"(?:[/\\][^/\\\s:'\"]+)*[/\\]", "", text)
        text = text.replace(root, "the workspace")
    return text


def _generated_manifest(written: list[Path], configuration: str | None) -> dict:
    """A manifest of one run per uploaded data file (the configuration typed in the page, if any)."""
    from ..errors import InputError

    data = [p for p in written if p.suffix.lower() != ".toml"]  # a .toml is a configuration
    if not data:
        raise InputError("no data file among the uploads", expected="at least one lab file")
    stems = [p.stem for p in data]
    name = "uploaded " + ", ".join(stems[:3]) + (f" (+{len(stems) - 3})" if len(stems) > 3 else "")
    return {
        "campaign": {"name": name},
        "run": [
            {"id": safe_name(p.stem), "files": [p.name], **({"configuration": configuration} if configuration else {})}
            for p in data
        ],
    }


def stage_campaign(files: Iterable[tuple[str, bytes]], workspace: Path, configuration: str | None = None):
    """Write uploads into a new folder of the workspace and read the campaign they make, completely.

    The folder is new for every upload (``upload-<n>``), so the campaign that is open (an earlier
    upload included) is never touched; a manifest is generated when none was uploaded (one run
    per data file).  Every run is read before the campaign is returned: a file that does not read
    fails here, the folder is removed, and the caller keeps the campaign it had.

    Returns
    -------
    Campaign
        The staged campaign, every file read once.
    """
    import shutil

    import tomli_w

    from ..campaign import MANIFEST_NAME, Campaign

    workspace = Path(workspace)
    n = 1 + max((int(p.name.split("-")[1]) for p in workspace.glob("upload-*") if p.name[7:].isdigit()), default=0)
    folder = workspace / f"upload-{n}"
    try:
        written = save_uploads(files, folder)
        manifest = folder / MANIFEST_NAME
        if not manifest.exists():
            manifest.write_text(tomli_w.dumps(_generated_manifest(written, configuration)))
        camp = Campaign.load(folder)
        camp.measured_runs()  # read completely now: a bad file must not replace the open campaign
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return camp


def forget_uploads(workspace: Path, keep: Path | None) -> None:
    """Remove the workspace's earlier upload folders, all but ``keep`` (the open campaign's)."""
    import shutil

    keep_r = Path(keep).resolve() if keep is not None else None
    for p in Path(workspace).glob("upload*"):
        if p.is_dir() and p.resolve() != keep_r:
            shutil.rmtree(p, ignore_errors=True)
