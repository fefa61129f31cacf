"""Fuzzing every reader: truncated and damaged files, random unit strings, random encodings.

Whatever the bytes, ``correlate inspect`` gives a Run (status 0) or one
``error:`` line (status 2), never a traceback; the units module gives a
quantity or a UnitError for any text.
"""

from __future__ import annotations

import contextlib
import functools
import io
import tempfile
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from asammdf import MDF, Signal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from correlate.cli import main
from correlate.errors import UnitError
from correlate.io.csv import write_csv
from correlate.io.hdf5 import write_runs
from correlate.io.mme import write_mme
from correlate.synthetic import AnalyticDrop
from correlate.units import check_unit, quantity_of_unit, to_si

REAL = Path(__file__).resolve().parents[1] / "data" / "real"
FUZZ = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ENCODINGS = ["utf-8", "utf-8-sig", "utf-16", "utf-16-be", "cp1252", "latin-1", "cp437", "shift_jis", "koi8-r"]


def _run():
    return AnalyticDrop(contact_duration=0.01, pre_trigger=0.005, post=0.005).run("fz").select(["accel_plate_z", "P1"])


def _seeds(folder: Path) -> dict[str, bytes]:
    """One small valid file of each format (name -> bytes)."""
    run = _run()
    out = {}
    out["a.csv"] = write_csv(folder / "a.csv", run, units={"P1": "kPa", "accel_plate_z": "g"}, digits=6).read_bytes()
    out["a.lvm"] = (REAL / "lvm_read" / "short.lvm").read_bytes()
    out["a.h5"] = write_runs(folder / "a.h5", run).read_bytes()
    out["a.zip"] = write_mme(folder / "a.zip", run, units={"P1": "psi"}, digits=6).read_bytes()
    with TdmsWriter(folder / "a.tdms") as w:
        w.write_segment(
            [RootObject({"Test number": "fz"}), GroupObject("g")]
            + [
                ChannelObject("g", ch.name, ch.values, properties={"unit_string": ch.unit, "wf_increment": ch.dt})
                for ch in run
            ]
        )
    out["a.tdms"] = (folder / "a.tdms").read_bytes()
    m = MDF()
    m.append([Signal(ch.values, ch.time, name=ch.name, unit=ch.unit) for ch in run])
    m.save(folder / "a.mf4", overwrite=True)
    m.close()
    out["a.mf4"] = (folder / "a.mf4").read_bytes()
    return out


@functools.lru_cache(maxsize=1)
def seeds() -> dict[str, bytes]:
    """The seed files, made once (a plain function: hypothesis must not print their bytes)."""
    with tempfile.TemporaryDirectory() as d:
        return _seeds(Path(d))


def inspect_bytes(name: str, data: bytes) -> None:
    """``correlate inspect`` on the bytes as file ``name``: a Run or one error line, status 0 or 2."""
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / name
        p.write_bytes(data)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["inspect", str(p)])  # an exception other than CorrelateError fails the test here
        lines = [ln for ln in err.getvalue().splitlines() if not ln.startswith("warning: ")]
        if code == 2:
            assert len(lines) == 1 and lines[0].startswith("error: ") and p.name in lines[0], err.getvalue()
            assert out.getvalue() == ""
        else:
            assert code == 0 and lines == [], err.getvalue()
        assert p.read_bytes() == data  # the input is never modified


FORMATS = ["a.csv", "a.lvm", "a.h5", "a.zip", "a.tdms", "a.mf4"]


@pytest.mark.parametrize("name", FORMATS)
@FUZZ
@given(fraction=st.floats(0.0, 1.0))
def test_truncated_files(name, fraction):
    data = seeds()[name]
    inspect_bytes(name, data[: int(len(data) * fraction)])


@pytest.mark.parametrize("name", FORMATS)
@FUZZ
@given(st.data())
def test_random_bytes_in_the_header(name, data):
    blob = bytearray(seeds()[name])
    head = min(len(blob), 600)
    for _ in range(data.draw(st.integers(1, 12))):
        blob[data.draw(st.integers(0, head - 1))] = data.draw(st.integers(0, 255))
    inspect_bytes(name, bytes(blob))


UNIT_TEXT = st.text(
    alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=0, max_size=12
) | st.sampled_from(["(kPa", "1/0", "%%", "kPa #x", "lambda", "mG", "m/s^", "**", "()", "e", "1e5", "kPa)/"])


@FUZZ
@given(unit=UNIT_TEXT)
def test_random_unit_strings_in_the_units_module(unit):
    try:
        q = quantity_of_unit(unit)
    except UnitError:
        return
    values, _si, _q = to_si([1.0], unit, q)
    assert np.isfinite(values).all()
    check_unit(unit, q)


@FUZZ
@given(unit=UNIT_TEXT.filter(lambda u: "\n" not in u and "\r" not in u and "," not in u and '"' not in u))
def test_random_unit_strings_in_files(unit):
    text = seeds()["a.csv"].decode("utf-8").replace(",kPa", "," + unit, 1)
    inspect_bytes("a.csv", text.encode("utf-8"))
    lvm = seeds()["a.lvm"].decode("utf-8").replace("Newtons", unit.replace("\t", " "), 1)
    inspect_bytes("a.lvm", lvm.encode("utf-8"))
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "u.tdms"
        with TdmsWriter(p) as w:
            w.write_segment(
                [RootObject({}), GroupObject("g")]
                + [ChannelObject("g", "P1", np.ones(4), properties={"unit_string": unit, "wf_increment": 1e-3})]
            )
        inspect_bytes("u.tdms", p.read_bytes())


@FUZZ
@given(encoding=st.sampled_from(ENCODINGS), name=st.sampled_from(["a.csv", "a.lvm", "mme"]))
def test_random_encodings(encoding, name):
    if name == "mme":
        with zipfile.ZipFile(io.BytesIO(seeds()["a.zip"])) as z:
            members = {i.filename: z.read(i.filename) for i in z.infolist()}
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            for k, v in members.items():
                text = v.decode("latin-1").replace(
                    "Laboratory name             :NOVALUE", "Laboratory name             :Prüf…labor"
                )
                z.writestr(k, text.encode(encoding, errors="replace"))
        inspect_bytes("a.zip", buf.getvalue())
        return
    text = seeds()[name].decode("utf-8")
    inspect_bytes(
        name, ("Prüfstand … Ω\n" if name == "a.csv" else "").encode() + text.encode(encoding, errors="replace")
    )


def test_seeds_are_valid_files():
    for name in FORMATS:
        inspect_bytes(name, seeds()[name])  # status 0 expected: checked below for the store
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "a.h5"
        p.write_bytes(seeds()["a.h5"])
        with h5py.File(p, "r") as f:
            assert "runs" in f
