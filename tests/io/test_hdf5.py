"""HDF5 run store (own layout), atomic writes, and the mapped generic reader."""

from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pytest

from correlate.constants import G0
from correlate.data import Channel, Run, Scalar
from correlate.errors import CorrelateError, InputError, ParameterError
from correlate.io import hdf5, read


def explicit_run():
    t = np.array([0.0, 1e-3, 3e-3, 7e-3])
    return Run(
        "irregular/1",
        [
            Channel("P2", "pressure", [1.0, 2.0, 3.0, 4.0], time_explicit=t, meta={"bag": 2}),
            Channel("F3", "force", [5.0, 6.0, 7.0, 8.0], time_explicit=t.copy()),
            Channel("Tgas1", "temperature", [300.0, 301.0], time_explicit=[0.0, 0.5]),
        ],
        configuration=None,
        scalars=[Scalar("stroke_tape", 0.12, "displacement", 0.005, {"by": "tape"})],
        meta={"kind": "simulated", "pipeline": [{"step": "cfc", "class": 180}], "array": np.arange(3)},
    )


def test_round_trip_uniform_and_explicit(tmp_path, drop_run):
    path = tmp_path / "store.h5"
    hdf5.write_runs(path, [drop_run, explicit_run()])
    assert hdf5.list_runs(path) == [drop_run.id, "irregular/1"]
    runs = hdf5.read_runs(path)
    a, b = runs
    assert a.names == drop_run.names and a.configuration == drop_run.configuration
    for ch in drop_run:
        got = a[ch.name]
        np.testing.assert_array_equal(got.values, ch.values)  # float64 stored exactly
        assert got.dt == ch.dt and got.t0 == ch.t0 and got.quantity == ch.quantity
        assert got.meta == ch.meta
    assert a.scalars["impact_velocity"] == drop_run.scalars["impact_velocity"]
    assert a.meta["parameters"] == drop_run.meta["parameters"]
    src = a.meta["source_files"][0]
    assert src == str(path.resolve()) and len(a.meta["source_hashes"][src]) == 64
    np.testing.assert_array_equal(b["P2"].time, [0.0, 1e-3, 3e-3, 7e-3])
    assert b["P2"].meta == {"bag": 2} and b.meta["pipeline"] == [{"step": "cfc", "class": 180}]
    assert b.meta["array"] == [0, 1, 2]
    assert b.scalars["stroke_tape"].uncertainty == 0.005
    assert b["Tgas1"].n == 2
    # channels sampled together share one time dataset
    with h5py.File(path) as f:
        assert len(f["runs"]["irregular%2F1"]["time"]) == 2


def test_read_is_a_readonly_view_without_copy(tmp_path, drop_run):
    path = hdf5.write_runs(tmp_path / "v.h5", drop_run)
    ch = hdf5.read_run(path, drop_run.id)["P1"]
    assert not ch.values.flags.writeable
    assert ch.values.base is not None and ch.values.base.flags.owndata  # a view of h5py's array


def test_read_dispatch_and_run_selection(tmp_path, drop_run):
    path = hdf5.write_runs(tmp_path / "two.h5", [drop_run, explicit_run()])
    with pytest.raises(InputError, match="holds 2 runs") as ei:
        read(path)
    assert "drop_t" in ei.value.expected
    assert read(path, run_id="irregular/1").id == "irregular/1"
    with pytest.raises(InputError, match="no run 'nope'"):
        hdf5.read_run(path, "nope")
    one = hdf5.write_runs(tmp_path / "one.h5", drop_run)
    run = read(one, channel_map={"P1": "P3"})
    assert "P3" in run and "P1" not in run


def test_update_keeps_other_runs_and_replaces_same_id(tmp_path, drop_run):
    path = tmp_path / "u.h5"
    hdf5.write_runs(path, [drop_run, explicit_run()])
    changed = drop_run.replace(channels=[drop_run["P1"].with_values(drop_run["P1"].values * 2)])
    hdf5.write_runs(path, [changed, Run("new", [drop_run["F1"]])], mode="update")
    assert hdf5.list_runs(path) == ["irregular/1", drop_run.id, "new"]
    got = hdf5.read_run(path, drop_run.id)
    assert got.names == ["P1"]
    np.testing.assert_array_equal(got["P1"].values, drop_run["P1"].values * 2)
    np.testing.assert_array_equal(hdf5.read_run(path, "irregular/1")["P2"].values, [1, 2, 3, 4])
    hdf5.write_runs(path, [Run("only", [drop_run["F1"]])])  # replace
    assert hdf5.list_runs(path) == ["only"]


@pytest.mark.parametrize("mode", ["replace", "update"])
def test_failed_write_leaves_previous_store_intact(tmp_path, drop_run, monkeypatch, digest, mode):
    path = hdf5.write_runs(tmp_path / "keep.h5", [drop_run])
    before = digest(path)
    calls = {"n": 0}
    real = hdf5._write_channel

    def failing(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError(28, "No space left on device")
        return real(*args, **kw)

    monkeypatch.setattr(hdf5, "_write_channel", failing)
    with pytest.raises(CorrelateError, match="No space left") as ei:
        hdf5.write_runs(path, [explicit_run(), drop_run], mode=mode)
    assert ei.value.source == str(path)
    assert digest(path) == before
    assert sorted(os.listdir(tmp_path)) == ["keep.h5"]  # no temporary file left behind
    assert hdf5.read_run(path, drop_run.id).names == drop_run.names


def test_unserialisable_metadata_fails_before_any_io(tmp_path, drop_run):
    path = tmp_path / "bad.h5"
    bad = drop_run.replace(meta={"callback": object()})
    with pytest.raises(ParameterError, match="cannot be stored"):
        hdf5.write_runs(path, [bad])
    assert not path.exists() and os.listdir(tmp_path) == []


def test_write_argument_errors(tmp_path, drop_run):
    with pytest.raises(ParameterError, match="mode"):
        hdf5.write_runs(tmp_path / "x.h5", [drop_run], mode="append")
    with pytest.raises(ParameterError, match="two runs"):
        hdf5.write_runs(tmp_path / "x.h5", [drop_run, drop_run])


def test_truncated_and_foreign_files(tmp_path, drop_run):
    good = hdf5.write_runs(tmp_path / "g.h5", drop_run)
    data = good.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="truncated|not a readable") as ei:
        read(cut)
    assert ei.value.source == str(cut) and "complete HDF5" in ei.value.expected
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        hdf5.read_runs(empty)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3.0)
    with pytest.raises(InputError, match="not a correlate run store") as ei:
        read(foreign)
    assert ei.value.field == "attribute 'format' of /" and "mapping" in ei.value.expected


def test_missing_attribute_is_named(tmp_path, drop_run):
    path = hdf5.write_runs(tmp_path / "m.h5", drop_run)
    with h5py.File(path, "r+") as f:
        del f["runs"]["drop_t"]["channels"]["P1"].attrs["quantity"]
    with pytest.raises(InputError, match="missing attribute 'quantity'") as ei:
        hdf5.read_runs(path)
    assert ei.value.field == "attribute 'quantity' of /runs/drop_t/channels/P1"


def test_attributes_another_tool_wrote_in_other_types_read_as_before(tmp_path, drop_run):
    # The reader takes the store's own attribute types (UTF-8 strings, float64)
    # through h5py's low-level API; fixed-length bytes, ASCII strings, integers,
    # and float32 must read as h5py itself reads them.
    path = hdf5.write_runs(tmp_path / "t.h5", drop_run)
    p1 = drop_run["P1"]
    with h5py.File(path, "r+") as f:
        a = f["runs"]["drop_t"]["channels"]["P1"].attrs
        a.create("quantity", np.bytes_(b"pressure"))  # fixed-length ASCII
        a.create("unit", "Pa", dtype=h5py.string_dtype("ascii"))
        a.create("meta", np.bytes_(json.dumps({"bag": "caf\u00e9"}, ensure_ascii=False).encode()))  # fixed-length bytes
        a.create("dt", np.float32(p1.dt))
        a.create("t0", np.int64(0))
    got = hdf5.read_run(path, "drop_t", hash_source=False)["P1"]
    assert got.quantity == "pressure" and got.meta == {"bag": "caf\u00e9"}
    assert got.dt == float(np.float32(p1.dt)) and got.t0 == 0.0
    np.testing.assert_array_equal(got.values, p1.values)
    for ch in drop_run:  # the other channels are untouched
        if ch.name != "P1":
            other = hdf5.read_run(path, "drop_t", hash_source=False)[ch.name]
            assert (other.dt, other.t0, other.quantity, other.meta) == (ch.dt, ch.t0, ch.quantity, ch.meta)
    with h5py.File(path, "r+") as f:  # an array is not a sample interval (not its first element)
        f["runs"]["drop_t"]["channels"]["P1"].attrs["dt"] = np.array([p1.dt, p1.dt])
    with pytest.raises(InputError):
        hdf5.read_run(path, "drop_t", hash_source=False)


def test_generic_reader_with_mapping(tmp_path):
    path = tmp_path / "rig.h5"
    n = 50
    t_ms = np.arange(n) * 0.1 - 1.0
    with h5py.File(path, "w") as f:
        daq = f.create_group("daq")
        daq.attrs["fs"] = 10_000.0
        daq.attrs["t_start"] = -1e-3
        daq["t"] = t_ms
        daq["t"].attrs["unit"] = "ms"
        daq["ch1"] = np.linspace(0, 10, n)
        daq["ch1"].attrs["unit"] = "g"
        daq["ch3"] = np.full(n, 100.0)
        slow = f.create_group("slow")
        slow["temp"] = np.array([20.0, 21.0])
    mapping = {
        "channels": {
            "accel_plate_z": {"path": "/daq/ch1", "time": "/daq/t"},
            "P1": {"path": "/daq/ch3", "unit": "kPa", "sample_rate_attr": "fs", "t0_attr": "t_start"},
            "Tgas1": {"path": "/slow/temp", "unit": "degC", "sample_rate": 2.0},
        },
        "run_id": "rig07",
    }
    run = read(path, mapping=mapping)
    assert run.id == "rig07" and run.names == ["accel_plate_z", "P1", "Tgas1"]
    acc = run["accel_plate_z"]
    np.testing.assert_allclose(acc.values, np.linspace(0, 10, n) * G0, rtol=1e-15)
    assert acc.dt == pytest.approx(1e-4, rel=1e-9) and acc.t0 == pytest.approx(-1e-3)
    assert acc.meta["original_name"] == "/daq/ch1" and acc.meta["original_unit"] == "g"
    p1 = run["P1"]
    assert p1.dt == pytest.approx(1e-4) and p1.t0 == -1e-3 and p1.values[0] == 1e5
    assert run["Tgas1"].dt == 0.5 and run["Tgas1"].values[1] == pytest.approx(294.15)
    assert run.meta["source_hashes"]


def test_generic_reader_errors(tmp_path):
    path = tmp_path / "rig.h5"
    with h5py.File(path, "w") as f:
        f["a"] = np.arange(3.0)
    with pytest.raises(InputError, match="no dataset '/b'") as ei:
        hdf5.read_hdf5_generic(path, {"channels": {"P1": {"path": "/b", "unit": "kPa", "sample_rate": 1}}})
    assert ei.value.field == "dataset '/b'"
    with pytest.raises(InputError, match="no time base"):
        hdf5.read_hdf5_generic(path, {"channels": {"P1": {"path": "/a", "unit": "kPa"}}})
    with pytest.raises(ParameterError, match="channels"):
        hdf5.read_hdf5_generic(path, {"P1": "/a"})


def test_names_hdf5_cannot_spell(tmp_path):
    run = Run(".", [Channel(".", "pressure", [1.0, 2.0], dt=1.0), Channel("a/b %", "force", [3.0], dt=1.0)])
    back = hdf5.read_runs(hdf5.write_runs(tmp_path / "odd.h5", run))[0]
    assert back.id == "." and back.names == [".", "a/b %"]
    np.testing.assert_array_equal(back["a/b %"].values, [3.0])


def test_generic_layout_with_a_zero_or_text_rate_is_an_error(tmp_path):
    import h5py

    from correlate.errors import InputError
    from correlate.io import read

    p = tmp_path / "bad.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("a", data=np.ones(4)).attrs["fs"] = 0.0
        f.create_dataset("b", data=np.ones(4)).attrs["fs"] = "fast"
    for path in ("/a", "/b"):
        with pytest.raises(InputError, match="no time base") as ei:
            read(p, mapping={"sample_rate_attr": "fs", "channels": {"P1": {"path": path, "unit": "kPa"}}})
        assert ei.value.source == str(p) and "positive number" in ei.value.expected


def test_store_is_sealed_when_written_and_read_takes_the_seal(tmp_path, drop_run, monkeypatch):
    import hashlib

    path = hdf5.write_runs(tmp_path / "sealed.h5", drop_run)
    data = path.read_bytes()
    # independent check: hashlib over everything after the 512-byte HDF5 user block
    want = hashlib.sha256(data[hdf5.USERBLOCK_SIZE :]).hexdigest()
    assert hdf5.stored_digest(path) == want
    assert h5py.File(path).userblock_size == hdf5.USERBLOCK_SIZE
    # the default read does not hash the file: it takes the seal
    monkeypatch.setattr(hdf5, "_digest_after_userblock", lambda p: pytest.fail("hashed on a default read"))
    monkeypatch.setattr(hdf5.assemble, "sha256_file", lambda p: pytest.fail("hashed on a default read"))
    run = hdf5.read_run(path, drop_run.id)
    assert run.meta["source_hashes"] == {str(path.resolve()): want}
    assert hdf5.read_run(path, drop_run.id, hash_source=False).meta["source_hashes"] == {}
    monkeypatch.undo()
    assert hdf5.verify_store(path) == want
    assert hdf5.read_run(path, drop_run.id, verify=True).meta["source_hashes"] == {str(path.resolve()): want}


def test_a_changed_store_fails_verification(tmp_path, drop_run):
    path = hdf5.write_runs(tmp_path / "t.h5", drop_run)
    data = bytearray(path.read_bytes())
    values = drop_run["P1"].values.tobytes()
    at = bytes(data).find(values[:64])
    assert at > hdf5.USERBLOCK_SIZE
    data[at + 3] ^= 0xFF  # one byte of the channel data changed after the store was sealed
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match="changed since it was written") as exc:
        hdf5.verify_store(path)
    assert str(path) in str(exc.value)
    with pytest.raises(InputError, match="changed since it was written"):
        hdf5.read_runs(path, verify=True)


def test_store_without_a_seal_is_hashed_on_read(tmp_path, drop_run):
    import hashlib

    path = hdf5.write_runs(tmp_path / "old.h5", drop_run)
    data = bytearray(path.read_bytes())
    data[: hdf5.USERBLOCK_SIZE] = bytes(hdf5.USERBLOCK_SIZE)  # as a store written before seals
    path.write_bytes(bytes(data))
    assert hdf5.stored_digest(path) is None
    run = hdf5.read_run(path, drop_run.id)
    assert run.meta["source_hashes"] == {str(path.resolve()): hashlib.sha256(path.read_bytes()).hexdigest()}
    with pytest.raises(InputError, match="no integrity seal"):
        hdf5.verify_store(path)
    with pytest.raises(InputError, match="no integrity seal"):
        hdf5.read_run(path, drop_run.id, verify=True)
