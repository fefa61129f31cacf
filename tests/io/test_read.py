"""`correlate.io.read`: format detection, dispatch, provenance, and agreement across formats."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

from correlate.errors import InputError, ParameterError
from correlate.io import FORMATS, assemble, detect_format, hdf5, mme, read, source_hashes
from correlate.io.csv import write_csv

FILES = {  # bundled file -> (format, relative quantisation of its numbers)
    "drop01.csv": ("csv", 5.1e-8),  # 8 significant digits
    "drop02.csv": ("csv", 5.1e-8),
    "drop01.h5": ("hdf5", 0.0),  # float64, exact
    "drop02.h5": ("hdf5", 0.0),
    "drop01_mme": ("mme", 5.1e-9),  # 9 significant digits
    "drop02_mme": ("mme", 5.1e-9),
}


def test_formats_listing():
    assert set(FORMATS) == {"csv", "lvm", "hdf5", "mme", "tdms", "mdf"}
    for spec in FORMATS.values():
        assert spec["extensions"] and spec["description"]


@pytest.mark.parametrize("name", list(FILES))
def test_detect_bundled(test_data, name):
    assert detect_format(test_data / name) == FILES[name][0]


def test_detect_by_content_not_name(tmp_path, drop_run):
    p = hdf5.write_runs(tmp_path / "store.h5", drop_run)
    renamed = tmp_path / "store.bin"
    os.replace(p, renamed)
    assert detect_format(renamed) == "hdf5"
    z = mme.write_mme(tmp_path / "t.zip", drop_run)
    assert detect_format(z) == "mme"


def test_nonexistent_path(tmp_path):
    missing = tmp_path / "nope.csv"
    with pytest.raises(InputError, match="no such file") as ei:
        read(missing)
    assert ei.value.source == str(missing) and ei.value.expected


def test_unsupported_extension(tmp_path):
    p = tmp_path / "data.xlsx"
    p.write_bytes(b"not really a spreadsheet")
    with pytest.raises(InputError, match="unsupported file type '.xlsx'") as ei:
        read(p)
    assert ".csv" in ei.value.expected and ".mf4" in ei.value.expected


def test_unknown_format_and_option(test_data):
    with pytest.raises(ParameterError, match="unknown format 'xls'"):
        read(test_data / "drop01.csv", format="xls")
    with pytest.raises(ParameterError, match="unknown option 'mapping'"):
        read(test_data / "drop01_mme", mapping={})


def exact_runs(generator):
    return {rid: drop.run(rid) for rid, drop in generator.RUNS.items()}


@pytest.mark.parametrize("name", list(FILES))
def test_bundled_files_match_the_analytic_test(test_data, generator, name):
    """Each bundled file reads back the exact analytic run within the quantisation of its format."""
    _fmt, rtol = FILES[name]
    run_id = name.split(".")[0].split("_")[0]
    exact = exact_runs(generator)[run_id]
    run = read(test_data / name)
    assert run.id == run_id
    assert run.names == exact.names
    for ch in exact:
        got = run[ch.name]
        assert got.quantity == ch.quantity
        np.testing.assert_allclose(got.values, ch.values, rtol=rtol, atol=0)
        assert got.is_uniform
        assert got.dt == pytest.approx(ch.dt, rel=1e-9)
        assert got.t0 == pytest.approx(ch.t0, rel=1e-9)
    assert run.scalars["impact_velocity"].value == pytest.approx(exact.scalars["impact_velocity"].value, rel=1e-8)
    digests = source_hashes(run)  # deferred by the TDMS and MDF readers, taken now
    assert run.meta["source_files"] == list(digests) and "source_pending" not in run.meta
    for path, digest in digests.items():
        assert os.path.isabs(path)
        data = Path(path).read_bytes()
        # a sealed run store's digest covers its HDF5 data, after the user block that holds the seal
        covered = data[hdf5.USERBLOCK_SIZE :] if _fmt == "hdf5" else data
        assert digest == hashlib.sha256(covered).hexdigest()


@pytest.mark.parametrize("name", ["a.tdms", "a.mf4"])
def test_a_deferred_digest_is_never_that_of_other_bytes(tmp_path, drop_run, name):
    """A file rewritten after it was read gets no digest: the bytes hashed would not be those read."""
    assemble.clear_hash_cache()
    copy = write_binary(tmp_path / name, drop_run)
    run = read(copy)
    assert str(copy.resolve()) in run.meta["source_pending"]
    copy.write_bytes(copy.read_bytes() + b"\0")
    assert source_hashes(run) == {str(copy.resolve()): assemble.CHANGED_SINCE_READ}


def test_readers_agree_with_each_other(test_data):
    """CSV, HDF5 and MME of one test give the same channels, SI values and time base."""
    for rid in ("drop01", "drop02"):
        runs = [read(test_data / f"{rid}.h5"), read(test_data / f"{rid}.csv"), read(test_data / f"{rid}_mme")]
        ref = runs[0]
        for other in runs[1:]:
            assert other.names == ref.names
            for name in ref.names:
                np.testing.assert_allclose(other[name].values, ref[name].values, rtol=5.1e-8, atol=0)
                assert other[name].n == ref[name].n
        # lab units were converted: the CSV said kPa, the MME said psi
        assert runs[1]["P1"].meta["original_unit"] == "kPa" and runs[2]["P1"].meta["original_unit"] == "psi"
        assert runs[1]["accel_plate_z"].meta["original_unit"] == "g"


def test_generator_reproduces_bundled_files(tmp_path, generator, test_data, digest):
    generator.generate(tmp_path)
    for name in FILES:
        assert digest(tmp_path / name) == digest(test_data / name), f"{name} is stale: rerun the generator"


def write_binary(path: Path, run) -> Path:
    """Channel P1 of ``run`` in a TDMS (npTDMS) or MDF4 (asammdf) file, by the suffix of ``path``."""
    from asammdf import MDF, Signal
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    p1 = run["P1"]
    if path.suffix == ".tdms":
        props = {"unit_string": "Pa", "wf_increment": p1.dt}
        with TdmsWriter(path) as w:
            w.write_segment([RootObject({}), GroupObject("g"), ChannelObject("g", "P1", p1.values, properties=props)])
        return path
    m = MDF()
    m.append([Signal(p1.values, p1.time, name="P1", unit="Pa")])
    m.save(path, overwrite=True)
    m.close()
    return path


def test_reading_never_modifies_input(tmp_path, drop_run, digest):
    files = [
        write_csv(tmp_path / "a.csv", drop_run, units={"P1": "kPa"}),
        hdf5.write_runs(tmp_path / "a.h5", drop_run),
        mme.write_mme(tmp_path / "a_mme", drop_run),
        mme.write_mme(tmp_path / "a.zip", drop_run),
        mme.write_mme(tmp_path / "a.tar.gz", drop_run),
    ]
    files += [write_binary(tmp_path / "a.tdms", drop_run), write_binary(tmp_path / "a.mf4", drop_run)]
    stamps = {f: (digest(f), os.stat(f).st_mtime_ns) for f in files}
    listing = sorted(os.listdir(tmp_path))
    for f in files:
        run = read(f)
        np.testing.assert_allclose(run["P1"].values, drop_run["P1"].values, rtol=5.1e-9)
    assert {f: (digest(f), os.stat(f).st_mtime_ns) for f in files} == stamps
    assert sorted(os.listdir(tmp_path)) == listing  # no side files (locks, caches, extractions)


@pytest.mark.parametrize("name", ["drop01.csv", "drop02.csv", "drop01_mme", "drop01.h5"])
def test_any_read_run_can_be_stored(tmp_path, test_data, name):
    """What a reader puts in the metadata can go into the HDF5 run store (the campaign store)."""
    run = read(test_data / name)
    store = hdf5.write_runs(tmp_path / "s.h5", run)
    back = hdf5.read_run(store, run.id)
    assert back.names == run.names
    for ch in run:
        np.testing.assert_array_equal(back[ch.name].values, ch.values)
        assert back[ch.name].meta == ch.meta
    assert back.meta["derived_from"]["source_hashes"] == run.meta["source_hashes"]
    assert back.meta["source_files"] == [str(store.resolve())]
