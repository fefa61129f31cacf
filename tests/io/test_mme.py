"""ISO/TS 13499 (MME) reader and writer."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

from correlate.constants import G0
from correlate.data import Channel, Run
from correlate.errors import InputError, UnitError
from correlate.io import mme, read

PSI = 0.45359237 * G0 / 0.0254**2  # [Pa], from the pound and the inch


def line(key, value):
    return f"{key:<28}:{value}"


def write_lab_test(
    folder, *, encoding="latin-1", upper=False, channel_keys=None, mme_keys=None, samples=None, extra_channel=None
):
    """A hand-written MME folder as a lab delivers it (lab names, not canonical names)."""
    folder.mkdir()
    ch_dir = folder / ("CHANNEL" if upper else "Channel")
    ch_dir.mkdir()
    stem = "LAB123"
    mme_lines = (
        mme_keys
        if mme_keys is not None
        else [
            line("Data format edition number", "1.6"),
            line("Laboratory name", "Prüflabor"),
            line("Test number", "LAB123"),
            line("Impact velocity", "48.6 km/h"),
            line("Comments", "Time zero: first contact"),
            line("Comments", "second comment line"),
        ]
    )
    (folder / (f"{stem}.MME" if upper else f"{stem}.mme")).write_bytes("\r\n".join(mme_lines).encode(encoding))
    values = samples if samples is not None else ["1.0", "2.0", "-3.5E+00", "4"]
    chans = [
        ("H0IMPA000000ACZC", "Impactor accel Z", "g", "C", values),
        ("T1AIRB000000PR0A", "Bag pressure", "psi", "A", ["1", "2", "3", "4"]),
        ("T0TEND000000FO00", "Tendon load", "kN", "0", ["0.5", "0.5", "0.5", "0.5"]),
        ("T0AIRB000000TE00", "Gas temp", "°C", "0", ["20", "21", "22", "23"]),
    ]
    if extra_channel:
        chans.append(extra_channel)
    chn = [line("Instrumentation standard", "ISO/TS 13499"), line("Number of channels", len(chans))]
    for i, (code, desc, unit, _filt, vals) in enumerate(chans, start=1):
        chn.append(line(f"Name of channel {i:03d}", f"{code} / {desc}"))
        keys = [
            line("Data format edition number", "1.6"),
            line("Channel code", code),
            line("Name of the channel", desc),
            line("Laboratory channel code", "NOVALUE"),
            line("Unit", unit),
            line("Channel frequency class", "NOVALUE"),
            line("Reference channel", "implicit"),
            line("Sampling interval", "0.0001"),
            line("Time of first sample", "-0.0001"),
            line("Number of samples", len(vals)),
        ]
        if channel_keys and i == 1:
            keys = channel_keys(keys)
        name = f"{stem}.{i:03d}"
        (ch_dir / name).write_bytes("\r\n".join(keys + list(vals)).encode(encoding))
    (ch_dir / (f"{stem}.CHN" if upper else f"{stem}.chn")).write_bytes("\r\n".join(chn).encode(encoding))
    return folder


def test_lab_folder_decoded(tmp_path):
    run = read(write_lab_test(tmp_path / "LAB123"))
    assert run.id == "LAB123"
    assert run.names == ["accel_impactor_z", "P1", "F1", "Tgas1"]
    acc = run["accel_impactor_z"]
    np.testing.assert_allclose(acc.values, np.array([1.0, 2.0, -3.5, 4.0]) * G0, rtol=1e-15)
    assert acc.dt == 1e-4 and acc.t0 == -1e-4
    assert acc.meta["cfc"] == 180 and acc.meta["mme_code"] == "H0IMPA000000ACZC"
    assert acc.meta["direction"] == "z" and acc.meta["location"] == "impactor"
    assert acc.meta["original_name"] == "Impactor accel Z"
    assert run["P1"].meta["cfc"] == 1000 and run["P1"].meta["bag"] == 1
    np.testing.assert_allclose(run["P1"].values, np.array([1, 2, 3, 4]) * PSI, rtol=1e-14)
    assert run["F1"].meta["cfc"] is None and run["F1"].values[0] == 500.0
    assert run["Tgas1"].values[0] == pytest.approx(293.15)  # ISO-8859-1 "°C"
    assert run.scalars["impact_velocity"].value == pytest.approx(48.6 / 3.6)
    assert run.meta["comments"] == ["Time zero: first contact", "second comment line"]
    assert run.meta["mme"]["Laboratory name"] == "Prüflabor"
    assert len(run.meta["source_files"]) == 6 and all(len(h) == 64 for h in run.meta["source_hashes"].values())


def test_names_matched_case_insensitively_and_utf8(tmp_path):
    run = read(write_lab_test(tmp_path / "T", upper=True, encoding="utf-8"))
    assert run["Tgas1"].values[0] == pytest.approx(293.15)
    assert run.meta["mme"]["Laboratory name"] == "Prüflabor"


def test_channel_map_by_code_and_by_lab_name(tmp_path):
    folder = write_lab_test(tmp_path / "T")
    run = read(folder, channel_map={"H0IMPA000000ACZC": "accel_plate_z", "Bag pressure": "P2"})
    assert "accel_plate_z" in run and "P2" in run


def test_explicit_time_channel(tmp_path):
    def explicit(keys):
        keys = [k for k in keys if not k.startswith(("Sampling interval", "Time of first"))]
        return [line("Reference channel", "explicit") if k.startswith("Reference channel") else k for k in keys] + [
            line("Reference channel name", "T0TIME000000TI00")
        ]

    extra = ("T0TIME000000TI00", "Time", "ms", "0", ["0", "0.1", "0.3", "0.4"])
    run = read(write_lab_test(tmp_path / "T", channel_keys=explicit, extra_channel=extra))
    acc = run["accel_impactor_z"]
    assert not acc.is_uniform
    np.testing.assert_allclose(acc.time, [0, 1e-4, 3e-4, 4e-4], rtol=1e-12)
    assert "Time" not in run.names and len(run) == 4  # the time channel is a time base, not a channel


def test_decode_code_table():
    d = mme.decode_code("H0IMPA000000ACZC")
    assert (d["quantity"], d["direction"], d["cfc"], d["default_name"]) == (
        "acceleration",
        "z",
        180,
        "accel_impactor_z",
    )
    assert mme.decode_code("S0SLED000000VEXB")["default_name"] == "vel_sled_x"
    assert mme.decode_code("S0SLED000000VEXB")["cfc"] == 600
    assert mme.decode_code("T3AIRB000000PR0D")["default_name"] == "P3"
    assert mme.decode_code("T3AIRB000000PR0D")["cfc"] == 60
    assert mme.decode_code("T0AIRB020000TE00")["default_name"] == "Tgas2"
    assert mme.decode_code("T6TEND000000FO0S")["default_name"] == "F6"
    assert mme.decode_code("B0WALL000000FOX0")["default_name"] == "force_wall"
    assert mme.decode_code("H0IMPA000000DSZ0")["default_name"] == "disp_impactor_z"
    assert mme.decode_code("short")["default_name"] is None


def test_encode_decode_inverse():
    for name, q, meta in [
        ("accel_plate_z", "acceleration", {"cfc": 180}),
        ("P2", "pressure", {}),
        ("F5", "force", {"cfc": 60}),
        ("Tgas1", "temperature", {}),
        ("vel_sled_x", "velocity", {"cfc": 1000}),
        ("force_wall", "force", {}),
    ]:
        ch = Channel(name, q, [1.0, 2.0], dt=1e-3, meta=meta)
        code = mme.encode_code(ch)
        dec = mme.decode_code(code)
        assert len(code) == 16 and dec["quantity"] == q and dec["cfc"] == meta.get("cfc")
        assert dec["default_name"] == name


@pytest.mark.parametrize("suffix", ["", ".zip", ".tar.gz"])
def test_writer_round_trip(tmp_path, drop_run, suffix):
    target = tmp_path / f"drop{suffix}"
    mme.write_mme(target, drop_run, units={"P1": "psi", "accel_plate_z": "g", "disp_plate_z": "mm"})
    run = read(target)
    assert run.id == drop_run.id and run.names == drop_run.names
    for ch in drop_run:
        # 9 significant digits written: relative error <= 5e-9
        np.testing.assert_allclose(run[ch.name].values, ch.values, rtol=5.1e-9, atol=0)
        assert run[ch.name].dt == ch.dt and run[ch.name].t0 == ch.t0
    assert run["P1"].meta["original_unit"] == "psi"
    assert run.scalars["impact_velocity"].value == drop_run.scalars["impact_velocity"].value
    if suffix:
        assert list(run.meta["source_hashes"]) == [str(target.resolve())]


def test_writer_explicit_time_and_cfc(tmp_path):
    t = np.array([0.0, 1e-4, 2.5e-4, 4e-4])
    run = Run(
        "x1",
        [
            Channel("accel_sphere_x", "acceleration", [1.0, 2.0, 3.0, 4.0], time_explicit=t, meta={"cfc": 180}),
            Channel("P1", "pressure", [1e5, 1e5, 1e5, 1e5], time_explicit=t),
        ],
    )
    back = read(mme.write_mme(tmp_path / "x1", run))
    np.testing.assert_array_equal(back["accel_sphere_x"].time, t)
    assert back["accel_sphere_x"].meta["cfc"] == 180
    assert back.names == ["accel_sphere_x", "P1"]
    with open(tmp_path / "x1" / "Channel" / "x1.chn", "rb") as f:
        text = f.read()
    assert b"\r\n" in text and b"Name of channel 003" in text  # two channels plus one time channel


def test_writer_refuses_to_overwrite(tmp_path, drop_run):
    target = mme.write_mme(tmp_path / "d", drop_run)
    with pytest.raises(InputError, match="already exists"):
        mme.write_mme(target, drop_run)
    mme.write_mme(target, drop_run, overwrite=True)
    assert read(target).id == drop_run.id


def test_mme_file_path_and_zip_with_other_folders(tmp_path, drop_run):
    folder = mme.write_mme(tmp_path / "d", drop_run)
    assert read(folder / f"{drop_run.id}.mme").names == drop_run.names
    (folder / "Photo").mkdir()
    (folder / "Photo" / "x.jpg").write_bytes(b"\xff\xd8")
    z = tmp_path / "flat.zip"
    with zipfile.ZipFile(z, "w") as zf:  # files at the root of the archive
        for f in folder.rglob("*"):
            if f.is_file():
                zf.write(f, f.relative_to(folder).as_posix().upper())
    assert read(z).names == drop_run.names


# --- bad input ----------------------------------------------------------------------------
def test_header_missing_test_number(tmp_path):
    folder = write_lab_test(
        tmp_path / "T", mme_keys=[line("Data format edition number", "1.6"), line("Laboratory name", "x")]
    )
    with pytest.raises(InputError, match="key 'Test number': required key is missing") as ei:
        read(folder)
    assert ei.value.source.endswith("LAB123.mme") and ei.value.field == "key 'Test number'"
    assert ei.value.expected
    assert str(ei.value).count("Test number") == 1  # the key is named once


def test_channel_missing_sampling_interval(tmp_path):
    folder = write_lab_test(tmp_path / "T", channel_keys=lambda keys: [k for k in keys if not k.startswith("Sampling")])
    with pytest.raises(InputError, match="key 'Sampling interval': required key is missing") as ei:
        read(folder)
    assert ei.value.source.endswith("LAB123.001")


def test_novalue_sampling_interval(tmp_path):
    folder = write_lab_test(
        tmp_path / "T",
        channel_keys=lambda keys: [
            line("Sampling interval", "NOVALUE") if k.startswith("Sampling") else k for k in keys
        ],
    )
    with pytest.raises(InputError, match="NOVALUE"):
        read(folder)


def test_bad_sample_names_line(tmp_path):
    folder = write_lab_test(tmp_path / "T", samples=["1.0", "2.0", "oops", "4"])
    with pytest.raises(InputError, match="'oops' is not a number") as ei:
        read(folder)
    assert ei.value.source.endswith("LAB123.001")
    assert ei.value.field == "line 13"  # 10 header lines, then samples on lines 11-14


def test_sample_count_mismatch(tmp_path):
    folder = write_lab_test(
        tmp_path / "T",
        channel_keys=lambda keys: [
            line("Number of samples", "5") if k.startswith("Number of samples") else k for k in keys
        ],
    )
    with pytest.raises(InputError, match="'Number of samples' is 5 but the file holds 4") as ei:
        read(folder)
    assert ei.value.field == "line 10, key 'Number of samples'"


def test_unknown_unit_in_channel(tmp_path):
    folder = write_lab_test(
        tmp_path / "T",
        channel_keys=lambda keys: [line("Unit", "furlong/fortnight^3") if k.startswith("Unit") else k for k in keys],
    )
    with pytest.raises(UnitError) as ei:
        read(folder)
    assert ei.value.source.endswith("LAB123.001") and "Unit" in ei.value.field


def test_missing_channel_file(tmp_path):
    folder = write_lab_test(tmp_path / "T")
    (folder / "Channel" / "LAB123.002").unlink()
    with pytest.raises(InputError, match="LAB123.002 is missing") as ei:
        read(folder)
    assert ei.value.field == "line 4, key 'Name of channel 002'"


def test_truncated_zip_and_tar(tmp_path, drop_run):
    for suffix in (".zip", ".tar.gz"):
        good = mme.write_mme(tmp_path / f"d{suffix}", drop_run)
        data = good.read_bytes()
        cut = tmp_path / f"cut{suffix}"
        cut.write_bytes(data[: len(data) // 2])
        with pytest.raises(InputError, match="not a readable") as ei:
            read(cut)
        assert ei.value.source == str(cut) and "truncated" in ei.value.expected


def test_folder_without_mme(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no ISO/TS 13499"):
        read(tmp_path / "empty")
    folder = write_lab_test(tmp_path / "T")
    shutil.rmtree(folder / "Channel")
    with pytest.raises(InputError, match="no Channel"):
        read(folder)


def test_two_channels_decoding_to_one_name(tmp_path):
    extra = ("H0IMPA000100ACZC", "Second impactor accel", "g", "C", ["1", "1", "1", "1"])
    with pytest.warns(UserWarning, match="named by its code"):
        run = read(write_lab_test(tmp_path / "T", extra_channel=extra))
    assert "accel_impactor_z" in run and "H0IMPA000100ACZC" in run


def test_utf16_with_bom(tmp_path):
    run = read(write_lab_test(tmp_path / "T", encoding="utf-16"))
    assert run.names == ["accel_impactor_z", "P1", "F1", "Tgas1"]
    assert run.meta["mme"]["Laboratory name"] == "Prüflabor"


def test_repeated_header_keys_kept_in_order():
    entries, _ = mme.parse_lines([line("Comments", f"c{i}") for i in range(5)] + [line("Test number", "x")], "t.mme")
    d = mme._Header(entries, "t.mme").as_dict()
    assert d["Comments"] == ["c0", "c1", "c2", "c3", "c4"] and d["Test number"] == "x"


def test_odd_channel_is_skipped_with_a_note(tmp_path):
    # a lab channel the workbench does not name (a voltage with a made-up unit) must not reject the test
    extra = ("T0TRIG000000VO00", "Trigger", "Volt-ish", "0", ["0", "5", "5", "0"])
    with pytest.warns(UserWarning, match="skipped 1 channel"):
        run = read(write_lab_test(tmp_path / "T", extra_channel=extra))
    assert run.names == ["accel_impactor_z", "P1", "F1", "Tgas1"]
    (note,) = run.meta["skipped_channels"]
    assert note["channel"] == "Trigger" and "Volt-ish" in note["reason"] and "Unit" in note["field"]


def test_needed_channel_with_a_bad_unit_still_refuses(tmp_path):
    folder = write_lab_test(
        tmp_path / "T",
        channel_keys=lambda keys: [line("Unit", "kPa") if k.startswith("Unit") else k for k in keys],
    )
    with pytest.raises(UnitError, match="cannot measure acceleration") as ei:
        read(folder)  # accel_impactor_z in kPa: a canonical channel, so the test is refused
    assert ei.value.source.endswith("LAB123.001")


def test_novalue_sample_is_missing_not_an_error(tmp_path):
    folder = write_lab_test(tmp_path / "T", samples=["1.0", "NOVALUE", "-3.5E+00", "4"])
    with pytest.warns(UserWarning, match="1 of 4 samples are NOVALUE"):
        run = read(folder)
    acc = run["accel_impactor_z"]
    assert acc.meta["missing_samples"] == 1 and np.isnan(acc.values[1])
    np.testing.assert_allclose(acc.values[[0, 2, 3]], np.array([1.0, -3.5, 4.0]) * G0)
