"""NI TDMS (npTDMS) and ASAM MDF 4 (asammdf) readers, on files made by those libraries' writers."""

from __future__ import annotations

import numpy as np
import pytest
from asammdf import MDF, Signal
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from correlate.constants import G0
from correlate.errors import InputError, UnitError
from correlate.io import detect_format, read

PSI = 0.45359237 * G0 / 0.0254**2  # [Pa]


def tdms_file(path, *, root=None, channels, group="Measurement"):
    with TdmsWriter(path) as w:
        w.write_segment(
            [RootObject(root or {}), GroupObject(group)]
            + [ChannelObject(group, name, np.asarray(data), properties=props) for name, data, props in channels]
        )
    return path


def test_tdms_waveform_timing_and_units(tmp_path):
    n = 100
    p = tdms_file(
        tmp_path / "wf.tdms",
        root={"Test number": "tdms01", "Impact velocity": "12.0 m/s"},
        channels=[
            ("Druck 1", np.linspace(1, 2, n), {"unit_string": "psi", "wf_increment": 1e-4, "wf_start_offset": -0.002}),
            ("accel_plate_z", np.ones(n), {"unit_string": "g", "wf_increment": 1e-4, "wf_start_offset": -0.002}),
        ],
    )
    assert detect_format(p) == "tdms"
    run = read(p, channel_map={"Druck 1": "P1"})
    assert run.id == "tdms01" and run.names == ["P1", "accel_plate_z"]
    np.testing.assert_allclose(run["P1"].values, np.linspace(1, 2, n) * PSI, rtol=1e-14)
    np.testing.assert_allclose(run["accel_plate_z"].values, G0, rtol=1e-15)
    assert run["P1"].dt == 1e-4 and run["P1"].t0 == -0.002
    assert run["P1"].meta["original_unit"] == "psi" and run["P1"].meta["original_name"] == "Druck 1"
    assert run.scalars["impact_velocity"].value == 12.0


def test_tdms_time_channel_in_ms(tmp_path):
    t_ms = np.array([0.0, 0.1, 0.2, 0.35])
    p = tdms_file(
        tmp_path / "tc.tdms",
        channels=[
            ("Time", t_ms, {"unit_string": "ms"}),
            ("F1 [kN]", np.array([1.0, 2.0, 3.0, 4.0]), {}),
        ],
    )
    run = read(p)
    assert run.names == ["F1"]
    np.testing.assert_allclose(run["F1"].time, t_ms * 1e-3, rtol=1e-15)
    np.testing.assert_allclose(run["F1"].values, [1e3, 2e3, 3e3, 4e3])


def test_tdms_no_time_base_and_unknown_unit(tmp_path):
    p = tdms_file(tmp_path / "nt.tdms", channels=[("P1", np.ones(4), {"unit_string": "kPa"})])
    with pytest.raises(InputError, match="no time base") as ei:
        read(p)
    assert ei.value.field == "group 'Measurement', channel 'P1'" and "wf_increment" in ei.value.expected
    q = tdms_file(tmp_path / "uu.tdms", channels=[("P1", np.ones(4), {"unit_string": "kPaQ", "wf_increment": 1.0})])
    with pytest.raises(UnitError, match="kPaQ") as ei:
        read(q)
    assert ei.value.source == str(q)


def test_tdms_truncated(tmp_path):
    p = tdms_file(
        tmp_path / "big.tdms", channels=[("P1", np.arange(5000.0), {"unit_string": "kPa", "wf_increment": 1e-4})]
    )
    data = p.read_bytes()
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="truncated") as ei:
        read(cut)
    assert ei.value.source == str(cut)


@pytest.mark.parametrize("keep", [10, 28, 40, 100])
def test_tdms_cut_in_or_right_after_the_lead_in_is_truncated(tmp_path, keep):
    p = tdms_file(tmp_path / "a.tdms", channels=[("P1", np.arange(50.0), {"unit_string": "kPa", "wf_increment": 1e-3})])
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(p.read_bytes()[:keep])
    with pytest.raises(InputError, match="truncated") as ei:
        read(cut)
    assert "no channels" not in str(ei.value)


def test_tdms_damaged_file_warnings_stay_off_stderr(tmp_path, capfd):
    p = tmp_path / "two.tdms"
    with TdmsWriter(p) as w:
        w.write_segment(
            [
                RootObject({}),
                GroupObject("g"),
                ChannelObject("g", "P1", np.arange(1000.0), properties={"unit_string": "kPa", "wf_increment": 1e-3}),
            ]
        )
        w.write_segment([ChannelObject("g", "P1", np.arange(1000.0))])
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(p.read_bytes()[:-100])  # the second segment is cut short
    with pytest.raises(InputError, match="incomplete \\(\\d+ warning\\(s\\) from npTDMS") as ei:
        read(cut)
    assert len(str(ei.value).splitlines()) == 1
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_tdms_odd_channels_skipped_and_repeated_names_told_apart(tmp_path):
    p = tmp_path / "sx.tdms"
    wf = {"wf_increment": 1e-3}
    with TdmsWriter(p) as w:
        w.write_segment(
            [
                RootObject({}),
                GroupObject("Run 1"),
                GroupObject("Run 2"),
                ChannelObject("Run 1", "Voltage", np.arange(4.0), properties={"unit_string": "Volts", **wf}),
                ChannelObject("Run 2", "Voltage", np.arange(4.0) * 2, properties={"unit_string": "Volts", **wf}),
                ChannelObject("Run 2", "Operator", np.array(["a", "b", "c", "d"]), properties=wf),
                ChannelObject("Run 2", "Spare", np.arange(4.0), properties=wf),  # no unit
            ]
        )
    with pytest.warns(UserWarning, match="skipped 2 channel"):
        run = read(p)
    assert run.names == ["Run 1/Voltage", "Run 2/Voltage"]
    np.testing.assert_array_equal(run["Run 2/Voltage"].values, np.arange(4.0) * 2)
    assert run["Run 1/Voltage"].quantity == "voltage" and run["Run 1/Voltage"].meta["original_unit"] == "Volts"
    reasons = {n["channel"]: n["reason"] for n in run.meta["skipped_channels"]}
    assert "not numeric" in reasons["Run 2/Operator"] and "no unit" in reasons["Run 2/Spare"]
    assert read(p, group="Run 1").names == ["Voltage"]


def mdf_file(path, signals):
    m = MDF()
    for group in signals:
        m.append(group)
    m.save(path, overwrite=True)
    m.close()
    return path


def test_mdf_units_uniform_and_irregular(tmp_path):
    t = np.arange(200) * 1e-4 - 0.005
    irregular = np.array([0.0, 0.1, 0.25, 0.3])
    p = mdf_file(
        tmp_path / "m.mf4",
        [
            [
                Signal(np.linspace(0, 1, 200), t, name="P2", unit="bar"),
                Signal(np.full(200, 2.0), t, name="Beschleunigung", unit="g"),
            ],
            [Signal(np.array([1.0, 2.0, 3.0, 4.0]), irregular, name="stroke", unit="mm")],
        ],
    )
    assert detect_format(p) == "mdf"
    run = read(p)
    assert run.names == ["P2", "Beschleunigung", "stroke"]
    np.testing.assert_allclose(run["P2"].values, np.linspace(0, 1, 200) * 1e5, rtol=1e-15)
    assert run["P2"].dt == pytest.approx(1e-4, rel=1e-9) and run["P2"].t0 == pytest.approx(-0.005)
    assert run["Beschleunigung"].quantity == "acceleration" and run["Beschleunigung"].values[0] == 2 * G0
    np.testing.assert_array_equal(run["stroke"].time, irregular)
    np.testing.assert_allclose(run["stroke"].values, [1e-3, 2e-3, 3e-3, 4e-3])


def test_mdf_missing_unit_and_truncated(tmp_path):
    t = np.arange(10) * 1e-3
    p = mdf_file(tmp_path / "nu.mf4", [[Signal(np.ones(10), t, name="P1", unit="")]])
    with pytest.raises(UnitError, match="no unit given") as ei:
        read(p)
    assert ei.value.field == "channel 'P1' (group 0)" and "units=" in ei.value.expected
    assert read(p, units={"P1": "kPa"})["P1"].values[0] == 1000.0
    big = mdf_file(tmp_path / "big.mf4", [[Signal(np.arange(5000.0), np.arange(5000) * 1e-4, name="P1", unit="kPa")]])
    data = big.read_bytes()
    cut = tmp_path / "cut.mf4"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="not a readable MDF") as ei:
        read(cut)
    assert ei.value.source == str(cut)


def test_tdms_same_name_in_two_groups(tmp_path):
    p = tmp_path / "two.tdms"
    with TdmsWriter(p) as w:
        w.write_segment(
            [
                RootObject({}),
                GroupObject("A"),
                GroupObject("B"),
                ChannelObject("A", "P1", np.ones(3), properties={"unit_string": "kPa", "wf_increment": 0.1}),
                ChannelObject("B", "P1", np.ones(3), properties={"unit_string": "kPa", "wf_increment": 0.1}),
            ]
        )
    with pytest.raises(InputError, match="both named 'P1'") as ei:
        read(p)
    assert "channel_map" in ei.value.expected
    assert read(p, group="B")["P1"].meta["tdms_group"] == "B"
    run = read(p, channel_map={"B/P1": "P2"})
    assert run.names == ["P1", "P2"]


def test_mdf_text_can_records_and_repeated_names(tmp_path):
    t = np.arange(10) * 1e-3
    gear = Signal(
        np.arange(10, dtype=np.uint8) % 2,
        t,
        name="Gear",
        unit="",
        conversion={"val_0": 0, "text_0": b"P", "val_1": 1, "text_1": b"R", "default": b"X"},
    )
    frames = np.rec.fromarrays([np.arange(10, dtype=np.uint32), np.arange(10, dtype=np.uint8)], names="ID,DLC")
    p = mdf_file(
        tmp_path / "can.mf4",
        [
            [Signal(np.arange(10.0), t, name="Speed", unit="km/h"), gear],
            [Signal(np.arange(10.0) * 2, t + 0.5, name="Speed", unit="km/h")],
            [Signal(frames, t, name="CAN_DataFrame")],
        ],
    )
    with pytest.warns(UserWarning, match="skipped 2 channel"):
        run = read(p)
    assert run.names == ["Speed@0", "Speed@1"]  # the same name in two groups, told apart by group
    np.testing.assert_allclose(run["Speed@1"].values, np.arange(10.0) * 2 / 3.6)
    assert run["Speed@1"].t0 == pytest.approx(0.5)
    reasons = {n["channel"]: n["reason"] for n in run.meta["skipped_channels"]}
    assert "text (a value table)" in reasons["Gear"] and "CAN bus frame" in reasons["CAN_DataFrame"]
    assert read(p, group=1, channel_map={"Speed": "vel_sled_x"}).names == ["vel_sled_x"]
    with pytest.raises(InputError, match="no channel group 'nope'") as ei:
        read(p, group="nope")
    assert ei.value.field == "parameter 'group'"
    # a canonical name repeated in two groups must be told apart by the user
    q = mdf_file(tmp_path / "p.mf4", [[Signal(np.ones(3), t[:3], name="P1", unit="kPa")]] * 2)
    with pytest.raises(InputError, match="both named 'P1'"):
        read(q)
    assert read(q, channel_map={"P1@1": "P2"}).names == ["P1", "P2"]
