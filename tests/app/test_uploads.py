"""Uploads: no file leaves the workspace whatever its name; types, sizes and zips are checked."""

from __future__ import annotations

import io
import stat
import zipfile

import pytest

from correlate.app import uploads
from correlate.errors import InputError


@pytest.mark.parametrize(
    "name, expected",
    [
        ("../../etc/passwd.csv", "passwd.csv"),
        ("..\\..\\windows\\system32\\x.csv", "x.csv"),
        ("/abs/path/run.h5", "run.h5"),
        ("C:\\data\\run 1 (final).csv", "run_1_final_.csv"),
        ("..", "upload"),
        (".hidden.csv", "hidden.csv"),
        ("a\0b.csv", "ab.csv"),
        ("<script>alert(1)</script>.csv", "script_.csv"),
    ],
)
def test_safe_name(name, expected):
    assert uploads.safe_name(name) == expected


def test_safe_name_is_always_a_plain_component(tmp_path):
    for name in ["../x", "x/../../y", "....//....//z", "\\\\server\\share\\f", "~/.ssh/id"]:
        safe = uploads.safe_name(name)
        assert "/" not in safe and "\\" not in safe and not safe.startswith(".")
        assert (tmp_path / safe).resolve().parent == tmp_path.resolve()


def test_save_writes_only_inside(tmp_path):
    ws = tmp_path / "ws"
    written = uploads.save_uploads([("../../escape.csv", b"time,a\n0,1\n")], ws)
    assert written == [(ws / "escape.csv").resolve()]
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["escape.csv", "ws"]


def test_refused_type_and_size_write_nothing(tmp_path, monkeypatch):
    ws = tmp_path / "ws"
    with pytest.raises(InputError, match=r"\.exe.*expected one of \.csv"):
        uploads.save_uploads([("ok.csv", b"1"), ("bad.exe", b"MZ")], ws)
    assert not any(ws.iterdir())
    monkeypatch.setattr(uploads, "MAX_FILE_BYTES", 10)
    with pytest.raises(InputError, match="at most"):
        uploads.save_uploads([("big.csv", b"x" * 11)], ws)
    assert not any(ws.iterdir())


def test_duplicate_names_refused(tmp_path):
    with pytest.raises(InputError, match="same name"):
        uploads.save_uploads([("a/run.csv", b"1"), ("b/run.csv", b"2")], tmp_path)


def _zip(members):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data, *mode in members:
            info = zipfile.ZipInfo(name)
            if mode:
                info.external_attr = mode[0] << 16
            zf.writestr(info, data)
    return buf.getvalue()


def test_zip_unpacked_inside(tmp_path):
    data = _zip([("test1/test1.mme", b"Data format edition number  :1.6\r\n"), ("test1/Channel/test1.001", b"1\r\n")])
    out = uploads.save_uploads([("test1.zip", data)], tmp_path)
    assert out == [tmp_path / "test1"]
    assert (tmp_path / "test1" / "test1" / "Channel" / "test1.001").read_bytes() == b"1\r\n"


@pytest.mark.parametrize(
    "member, message",
    [
        ("../evil.txt", "climbs out"),
        ("a/../../evil.txt", "climbs out"),
        ("/etc/evil.txt", "absolute"),
        ("C:/evil.txt", "absolute"),
    ],
)
def test_zip_slip_refused(tmp_path, member, message):
    ws = tmp_path / "ws"
    with pytest.raises(InputError, match=message):
        uploads.save_uploads([("x.zip", _zip([("ok.txt", b"1"), (member, b"2")]))], ws)
    assert not any(ws.iterdir()) and not (tmp_path / "evil.txt").exists()


def test_zip_symlink_refused(tmp_path):
    data = _zip([("link", b"/etc/passwd", stat.S_IFLNK | 0o777)])
    with pytest.raises(InputError, match="symbolic link"):
        uploads.save_uploads([("x.zip", data)], tmp_path)


def test_zip_bomb_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(uploads, "MAX_TOTAL_BYTES", 1000)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("zeros.bin", b"\0" * 100_000)
    assert len(buf.getvalue()) < 1000
    with pytest.raises(InputError, match="unpacks to"):
        uploads.save_uploads([("x.zip", buf.getvalue())], tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_not_a_zip(tmp_path):
    with pytest.raises(InputError, match="not a valid zip"):
        uploads.save_uploads([("x.zip", b"PK nope")], tmp_path)


def test_session_workspace_under_root(tmp_path, monkeypatch):
    monkeypatch.setenv("CORRELATE_WORKSPACE", str(tmp_path / "root"))
    ws = uploads.session_workspace("../../abc")
    assert ws.parent == tmp_path / "root" and ws.name == "abc" and ws.is_dir()
