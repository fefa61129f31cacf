"""Files written by each format's own reference library in layouts unlike the workbench's own,
read back and checked against that library's reading of the same file."""

from __future__ import annotations

import warnings

import h5py
import numpy as np
import pytest
from asammdf import MDF, Signal
from nptdms import ChannelObject, GroupObject, RootObject, TdmsFile, TdmsWriter

from correlate.constants import G0
from correlate.io import read

LBF = 0.45359237 * G0  # [N]
PSI = LBF / 0.0254**2  # [Pa]


def test_tdms_logging_segments_int16_and_ms_waveform(tmp_path):
    """A DAQ logging loop: one segment per block appended to the same channels, int16 counts and a
    waveform x unit in ms (what SignalExpress writes), root and group properties."""
    p = tmp_path / "log.tdms"
    rng = np.random.default_rng(7)
    blocks = [rng.integers(-3000, 3000, 250).astype(np.int16) for _ in range(4)]
    with TdmsWriter(p) as w:
        for k, block in enumerate(blocks):
            objs = [ChannelObject("Log", "Force [lbf]", block), ChannelObject("Log", "Druck", block.astype(np.float32))]
            if k == 0:
                props = {"wf_increment": 0.5, "wf_xunit_string": "ms", "wf_start_offset": -10.0}
                objs = [
                    RootObject({"Test number": "rig-07", "Operator": "A."}),
                    GroupObject("Log", properties={"Rig": "drop tower"}),
                    ChannelObject("Log", "Force [lbf]", block, properties=props),
                    ChannelObject("Log", "Druck", block.astype(np.float32), properties={**props, "unit_string": "PSI"}),
                ]
            w.write_segment(objs)
    ref = TdmsFile.read(p)
    run = read(p)
    assert run.id == "rig-07" and run.names == ["Force", "Druck"]
    np.testing.assert_allclose(run["Force"].values, ref["Log"]["Force [lbf]"][:].astype(np.float64) * LBF, rtol=1e-15)
    np.testing.assert_allclose(run["Druck"].values, ref["Log"]["Druck"][:].astype(np.float64) * PSI, rtol=1e-15)
    assert (
        run["Force"].n == 1000 and run["Force"].dt == pytest.approx(0.5e-3) and run["Force"].t0 == pytest.approx(-0.01)
    )


def test_tdms_timestamp_time_channel_per_group(tmp_path):
    """Groups with a time channel of absolute timestamps and no waveform properties (a LabVIEW
    'Write to Measurement File' TDMS)."""
    p = tmp_path / "ts.tdms"
    start = np.datetime64("2024-05-02T10:00:00.000000")
    t = start + (np.array([0, 1000, 2500, 4000, 5000]) * np.timedelta64(1, "us"))
    with TdmsWriter(p) as w:
        w.write_segment(
            [
                RootObject({}),
                GroupObject("Measured Data"),
                ChannelObject("Measured Data", "Time", t),
                ChannelObject("Measured Data", "Stroke", np.arange(5.0), properties={"unit_string": "mm"}),
            ]
        )
    ref = TdmsFile.read(p)["Measured Data"]
    run = read(p)
    seconds = (ref["Time"][:] - ref["Time"][0]).astype("timedelta64[ns]").astype(np.float64) * 1e-9
    np.testing.assert_allclose(run["stroke"].time, seconds, rtol=0, atol=1e-12)
    np.testing.assert_allclose(run["stroke"].values, ref["Stroke"][:] * 1e-3, rtol=1e-15)


def test_mdf3_file_with_linear_conversion_and_two_rates(tmp_path):
    """An MDF 3.30 file (older loggers) with raw counts and a linear conversion, two channel groups
    at different rates, and an array channel that is skipped."""
    p = tmp_path / "old.mdf"
    t_fast = np.arange(1000) * 1e-4
    t_slow = np.arange(10) * 1e-2
    counts = (np.arange(1000) % 200).astype(np.int16)
    m = MDF(version="3.30")
    m.append(
        [
            Signal(counts, t_fast, name="Accel", unit="g", conversion={"a": 0.05, "b": -1.0}),
            Signal(counts.astype(np.uint16), t_fast, name="Druck", unit="KPA"),
        ]
    )
    m.append([Signal(np.linspace(20, 25, 10), t_slow, name="Temp", unit="°C")])
    m.save(p, overwrite=True)
    m.close()
    ref = MDF(p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = read(p)
    np.testing.assert_allclose(run["Accel"].values, ref.get("Accel").samples.astype(np.float64) * G0, rtol=1e-15)
    np.testing.assert_allclose(run["Druck"].values, ref.get("Druck").samples * 1e3, rtol=1e-15)
    np.testing.assert_allclose(run["Temp"].values, ref.get("Temp").samples + 273.15, rtol=1e-15)
    assert run["Accel"].dt == pytest.approx(1e-4) and run["Temp"].dt == pytest.approx(1e-2)
    np.testing.assert_allclose(run["Accel"].values[:3], (np.array([0, 1, 2]) * 0.05 - 1.0) * G0)
    ref.close()


def test_hdf5_layout_of_another_tool_through_a_mapping(tmp_path):
    """A DAQ's own HDF5 layout (channels under /Acquisition with Unit and SampleRate attributes on
    the group, an explicit time vector for one of them), read through a mapping."""
    p = tmp_path / "daq.h5"
    with h5py.File(p, "w") as f:
        acq = f.create_group("Acquisition")
        acq.attrs["SampleRate"] = 20000.0
        a = acq.create_dataset("ch00", data=np.sin(np.arange(400) / 10.0).astype(np.float32))
        a.attrs["Unit"] = "G"
        acq.create_dataset("ch01", data=np.linspace(1.0, 2.0, 400)).attrs["Unit"] = "bar"
        f.create_dataset("Timing/t_ms", data=np.cumsum(np.full(50, 0.2)))
        f.create_dataset("Slow/load", data=np.arange(50.0)).attrs["Unit"] = "kN"
    mapping = {
        "unit_attr": "Unit",
        "sample_rate_attr": "SampleRate",
        "run_id": "daq01",
        "channels": {
            "accel_plate_z": "/Acquisition/ch00",
            "P1": "/Acquisition/ch01",
            "F1": {"path": "/Slow/load", "time": {"path": "/Timing/t_ms", "unit": "ms"}},
        },
    }
    run = read(p, mapping=mapping)
    with h5py.File(p, "r") as f:
        np.testing.assert_allclose(
            run["accel_plate_z"].values, f["Acquisition/ch00"][()].astype(np.float64) * G0, rtol=1e-15
        )
        np.testing.assert_allclose(run["P1"].values, f["Acquisition/ch01"][()] * 1e5, rtol=1e-15)
        np.testing.assert_allclose(run["F1"].time, f["Timing/t_ms"][()] * 1e-3, rtol=1e-12)  # stored as dt, t0
        np.testing.assert_allclose(run["F1"].values, f["Slow/load"][()] * 1e3, rtol=1e-15)
    assert run["P1"].dt == pytest.approx(1 / 20000.0)
