"""CSV reader: DAQ export dialects, units, time detection and bad input."""

from __future__ import annotations

import numpy as np
import pytest

# Unit definitions, independent of pint (NIST SP 811, ISO 80000-3).
from correlate.constants import G0
from correlate.errors import CorrelateError, InputError, ParameterError, UnitError
from correlate.io import read
from correlate.io.csv import read_csv, write_csv

LBF = 0.45359237 * G0  # pound-force [N]
PSI = LBF / 0.0254**2  # [Pa]


def put(tmp_path, name, text, encoding="utf-8"):
    p = tmp_path / name
    p.write_bytes(text.encode(encoding))
    return p


def test_semicolon_decimal_comma_metadata_and_units_row(tmp_path):
    p = put(
        tmp_path,
        "drop.csv",
        "Test number;drop07\r\n"
        "Impact velocity;13,5 m/s\r\n"
        "Operator: A. Tester\r\n"
        "\r\n"
        "Time;accel_plate_z;Druck 1;F1\r\n"
        "ms;g;kPa;lbf\r\n"
        "0,0;1,0;8,1;100\r\n"
        "0,1;2,0;8,2;101\r\n"
        "0,2;-1,5;8,3;102\r\n",
    )
    run = read(p)
    assert run.id == "drop07"
    assert run.names == ["accel_plate_z", "Druck 1", "F1"]
    acc = run["accel_plate_z"]
    assert acc.quantity == "acceleration"
    np.testing.assert_allclose(acc.values, np.array([1.0, 2.0, -1.5]) * G0, rtol=1e-15)
    np.testing.assert_allclose(run["Druck 1"].values, [8100.0, 8200.0, 8300.0], rtol=1e-15)
    np.testing.assert_allclose(run["F1"].values, np.array([100, 101, 102]) * LBF, rtol=1e-15)
    assert acc.is_uniform and acc.dt == pytest.approx(1e-4, rel=1e-12) and acc.t0 == 0.0
    assert acc.meta["original_unit"] == "g" and acc.meta["original_name"] == "accel_plate_z"
    assert acc.meta["source_file"] == str(p)
    assert acc.meta["location"] == "plate" and acc.meta["direction"] == "z"
    assert run.meta["header"]["Operator"] == "A. Tester"
    assert run.scalars["impact_velocity"].value == pytest.approx(13.5)
    assert run.meta["csv"]["delimiter"] == ";" and run.meta["csv"]["decimal"] == ","


def test_comma_units_in_names_and_canonical_names(tmp_path):
    p = put(
        tmp_path,
        "a.csv",
        "Time [s],p1 [psi],ACCEL_Lander_X (m/s^2),Tgas1 [degC]\n0,1,0,20\n0.001,2,1,21\n0.002,3,2,22\n",
    )
    run = read(p)
    assert run.names == ["P1", "accel_lander_x", "Tgas1"]
    np.testing.assert_allclose(run["P1"].values, np.array([1, 2, 3]) * PSI, rtol=1e-14)
    np.testing.assert_allclose(run["Tgas1"].values, np.array([20, 21, 22]) + 273.15, rtol=1e-15)
    assert run["P1"].meta["bag"] == 1
    assert run["P1"].meta["original_name"] == "p1 [psi]"
    assert run["P1"].dt == pytest.approx(1e-3, rel=1e-12)


def test_tab_delimiter_and_zeit_column(tmp_path):
    p = put(tmp_path, "b.tsv", "Zeit\tF2\nms\tkN\n0\t1\n0.5\t2\n1.0\t3\n")
    run = read(p)
    assert run["F2"].dt == pytest.approx(0.5e-3, rel=1e-12)
    np.testing.assert_allclose(run["F2"].values, [1000.0, 2000.0, 3000.0])


def test_time_column_option_and_channel_map_and_units_option(tmp_path):
    p = put(tmp_path, "c.csv", "sample clock,ch1,ch2\n0,1,2\n1,2,3\n2,3,4\n")
    run = read(
        p,
        time_column="sample clock",
        channel_map={"ch1": "P2", "ch2": "stroke"},
        units={"sample clock": "ms", "ch1": "bar", "ch2": "mm"},
    )
    assert run.names == ["P2", "stroke"]
    np.testing.assert_allclose(run["P2"].values, [1e5, 2e5, 3e5])
    np.testing.assert_allclose(run["stroke"].values, [2e-3, 3e-3, 4e-3])
    assert run["P2"].dt == pytest.approx(1e-3)
    assert run["P2"].meta["original_name"] == "ch1"
    # by index too
    assert read(p, time_column=0, units={"sample clock": "s", "ch1": "Pa", "ch2": "m"})["ch1"].n == 3


def test_units_option_overrides_file_unit(tmp_path):
    p = put(tmp_path, "d.csv", "t [s],P1 [kPa]\n0,1\n1,2\n")
    assert read(p, units={"P1 [kPa]": "psi"})["P1"].values[0] == pytest.approx(PSI)


def test_irregular_time_is_explicit_and_uniform_within_tolerance(tmp_path):
    p = put(tmp_path, "e.csv", "time,P1\ns,Pa\n0,1\n0.001,1\n0.003,1\n0.004,1\n")
    ch = read(p)["P1"]
    assert not ch.is_uniform
    np.testing.assert_array_equal(ch.time, [0, 0.001, 0.003, 0.004])
    # jitter of 0.2 % of dt (under the 1 % tolerance) is uniform
    q = put(tmp_path, "f.csv", "time,P1\ns,Pa\n0,1\n0.001002,1\n0.002,1\n0.003,1\n")
    assert read(q)["P1"].is_uniform
    assert not read(q, uniform_tolerance=0.001)["P1"].is_uniform


def test_latin1_file(tmp_path):
    p = put(tmp_path, "g.csv", "Zeit;Temperatur\ns;°C\n0;20\n1;21\n", encoding="latin-1")
    ch = read(p)["Temperatur"]
    assert ch.quantity == "temperature"
    assert ch.values[0] == pytest.approx(293.15)


def test_time_without_unit_warns_and_is_seconds(tmp_path):
    p = put(tmp_path, "h.csv", "time,P1 [Pa]\n0,1\n0.5,2\n")
    with pytest.warns(UserWarning, match="no unit"):
        run = read(p)
    assert run["P1"].dt == 0.5


def test_write_read_round_trip(tmp_path, drop_run):
    units = {"accel_plate_z": "g", "P1": "kPa", "F1": "N", "disp_plate_z": "mm"}
    for delim, dec in ((";", ","), (",", "."), ("\t", ".")):
        p = write_csv(
            tmp_path / f"rt{ord(delim)}.csv",
            drop_run,
            units=units,
            time_unit="ms",
            digits=10,
            delimiter=delim,
            decimal=dec,
        )
        run = read(p)
        assert run.id == drop_run.id and run.names == drop_run.names
        for ch in drop_run:
            # 10 significant digits: relative error <= 5e-10 (plus a few ulp)
            np.testing.assert_allclose(run[ch.name].values, ch.values, rtol=5.1e-10, atol=0)
            assert run[ch.name].dt == pytest.approx(ch.dt, rel=1e-9)
            assert run[ch.name].t0 == pytest.approx(ch.t0, abs=1e-12)
        assert run.scalars["impact_velocity"].value == pytest.approx(drop_run.scalars["impact_velocity"].value)


# --- bad input ----------------------------------------------------------------------------
def check(exc: CorrelateError, path, field_part: str):
    assert exc.source == str(path)
    assert field_part in (exc.field or "")
    assert exc.expected
    assert str(path) in str(exc)


def test_empty_file(tmp_path):
    p = put(tmp_path, "empty.csv", "\n\n  \n")
    with pytest.raises(InputError, match="empty") as ei:
        read(p)
    assert ei.value.source == str(p) and ei.value.expected


def test_no_time_column(tmp_path):
    p = put(tmp_path, "nt.csv", "Meta: 1\nP1,P2\nkPa,kPa\n1,2\n3,4\n")
    with pytest.raises(InputError, match="no time column") as ei:
        read(p)
    check(ei.value, p, "line 2")


def test_unknown_time_column_option(tmp_path):
    p = put(tmp_path, "nt2.csv", "time,P1\ns,kPa\n0,1\n1,2\n")
    with pytest.raises(InputError, match="'clock'") as ei:
        read(p, time_column="clock")
    check(ei.value, p, "line 1")


@pytest.mark.parametrize(
    "rows, line, word",
    [
        ("0,1\n0.1,2\n0.05,3\n", 5, "backwards"),
        ("0,1\n0.1,2\n0.1,3\n", 5, "duplicate"),
    ],
)
def test_non_monotonic_and_duplicate_time(tmp_path, rows, line, word):
    p = put(tmp_path, "nm.csv", "time,P1\ns,kPa\n" + rows)
    with pytest.raises(InputError, match=word) as ei:
        read(p)
    check(ei.value, p, f"line {line}")
    assert "increasing" in ei.value.expected


@pytest.mark.parametrize(
    "cell, word", [("NaN", "NaN"), ("", "empty field"), ("abc", "text 'abc'"), ("1.2.3", "text '1.2.3'")]
)
def test_nan_empty_or_text_in_numeric_column(tmp_path, cell, word):
    p = put(tmp_path, "nan.csv", f"# header\ntime,P1,F1\ns,kPa,N\n0,1,1\n0.1,{cell},2\n0.2,3,3\n")
    with pytest.raises(InputError, match=word) as ei:
        read(p)
    check(ei.value, p, "line 5, column 'P1'")
    assert ei.value.expected == "a finite number" or ei.value.expected == "a number"


def test_text_in_time_column_names_line(tmp_path):
    p = put(tmp_path, "tt.csv", "time;P1\nms;kPa\n0,0;1\nx;2\n0,2;3\n")
    with pytest.raises(InputError) as ei:
        read(p)
    check(ei.value, p, "line 4, column 'time'")


def test_unknown_unit(tmp_path):
    p = put(tmp_path, "uu.csv", "time [s],P1 [kPaX]\n0,1\n1,2\n")
    with pytest.raises(UnitError, match="kPaX") as ei:
        read(p)
    check(ei.value, p, "column 'P1 [kPaX]'")


def test_unit_that_does_not_fit_the_canonical_name(tmp_path):
    p = put(tmp_path, "uq.csv", "time,P1,F1\ns,g,N\n0,1,1\n1,2,2\n")
    with pytest.raises(UnitError, match="cannot measure pressure") as ei:
        read(p)
    check(ei.value, p, "line 2, column 'P1'")


def test_missing_unit(tmp_path):
    p = put(tmp_path, "mu.csv", "time [s],P1\n0,1\n1,2\n")
    with pytest.raises(UnitError, match="no unit") as ei:
        read(p)
    check(ei.value, p, "column 'P1'")


def test_mismatched_column_count(tmp_path):
    p = put(tmp_path, "mc.csv", "time,P1,F1\ns,kPa,N\n0,1,1\n0.1,2\n0.2,3,3\n")
    with pytest.raises(InputError, match="2 fields where the names row has 3") as ei:
        read(p)
    check(ei.value, p, "line 4")


def test_only_names_row(tmp_path):
    p = put(tmp_path, "on.csv", "time,P1\ns,kPa\n")
    with pytest.raises(InputError, match="no data") as ei:
        read(p)
    check(ei.value, p, "line 1")


def test_bad_options(tmp_path):
    p = put(tmp_path, "bo.csv", "time,P1\ns,kPa\n0,1\n1,2\n")
    with pytest.raises(ParameterError, match="unknown option 'time_col'"):
        read(p, time_col="time")
    with pytest.raises(ParameterError, match="delimiter"):
        read_csv(p, delimiter="|")
    with pytest.raises(ParameterError, match="channel_map"):
        read(p, channel_map=["P1"])


def test_duplicate_names_after_mapping(tmp_path):
    p = put(tmp_path, "dn.csv", "time,a,b\ns,kPa,kPa\n0,1,1\n1,2,2\n")
    with pytest.raises(InputError, match="both named 'P1'") as ei:
        read(p, channel_map={"a": "P1", "b": "P1"})
    assert "channel_map" in ei.value.expected


def test_whitespace_delimited_txt(tmp_path):
    p = put(tmp_path, "w.txt", "Time   P1      F1\ns      kPa     N\n0.0    1.0     2.0\n0.5    1.5     2.5\n")
    run = read(p)
    assert run["P1"].values[1] == 1500.0 and run["F1"].dt == 0.5


def test_line_numbers_count_blank_lines(tmp_path):
    p = put(tmp_path, "bl.csv", "time,P1\ns,kPa\n0,1\n\n0.1,2\n\n0.2,x\n")
    with pytest.raises(InputError) as ei:
        read(p)
    check(ei.value, p, "line 7, column 'P1'")


def test_too_many_fields(tmp_path):
    p = put(tmp_path, "tm.csv", "time,P1\ns,kPa\n0,1\n0.1,2\n0.2,3,4\n0.3,4\n")
    with pytest.raises(InputError, match="3 fields where the names row has 2") as ei:
        read(p)
    check(ei.value, p, "line 5")


def test_unknown_unit_in_units_row(tmp_path):
    p = put(tmp_path, "ur.csv", "Test: 1\ntime,P1,F1\nms,kPaX,N\n0,1,1\n1,2,2\n")
    with pytest.raises(UnitError, match="kPaX") as ei:
        read(p)
    check(ei.value, p, "line 3, column 'P1'")


# --- files from other software -------------------------------------------------------------
@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-8-sig", "cp1252"])
def test_encodings(tmp_path, encoding):
    text = "Prüfung: Fall … 3\r\nZeit;Druck 1;F1\r\nms;kPa;N\r\n0;1;2\r\n1;2;3\r\n"
    run = read(put(tmp_path, "enc.csv", text, encoding=encoding))
    assert run.meta["header"]["Prüfung"] == "Fall … 3"  # windows-1252 0x85 is "…", not a line break
    np.testing.assert_allclose(run["Druck 1"].values, [1000.0, 2000.0])
    assert run["F1"].dt == pytest.approx(1e-3)


def test_doubled_quotes_in_names_are_unescaped(tmp_path):
    p = put(tmp_path, "q.csv", 'time,"""x""",P1\ns,kPa,kPa\n0,1,2\n1,2,3\n')
    assert read(p).names == ['"x"', "P1"]
    q = put(tmp_path, "q.txt", 'time """a"" b" P1\ns kPa kPa\n0 1 2\n1 2 3\n')
    assert read(q).names == ['"a" b', "P1"]


def test_odd_column_is_skipped_with_a_note(tmp_path):
    p = put(tmp_path, "odd.csv", "time,Status,Spare,P1\ns,,V,kPa\n0,ok,1,1\n0.1,ok,nan,2\n0.2,fail,3,3\n")
    with pytest.warns(UserWarning, match="skipped 2 channel"):
        run = read(p)
    assert run.names == ["P1"]
    notes = {n["channel"]: n for n in run.meta["skipped_channels"]}
    assert "text 'ok'" in notes["Status"]["reason"] and notes["Status"]["field"] == "line 3, column 'Status'"
    assert "'nan'" in notes["Spare"]["reason"] and notes["Spare"]["field"] == "line 4, column 'Spare'"


def test_nothing_usable_left_is_an_error(tmp_path):
    p = put(tmp_path, "none.csv", "time,Status,Note\ns,,\n0,ok,a\n0.1,ok,b\n")
    with pytest.raises(InputError, match="no usable channel: 'Status' \\(text 'ok'") as ei:
        read(p)
    assert ei.value.source == str(p) and ei.value.expected


def test_channel_map_makes_a_channel_needed(tmp_path):
    p = put(tmp_path, "need.csv", "time,Spare,P1\ns,V,kPa\n0,1,1\n0.1,x,2\n")
    with pytest.raises(InputError, match="text 'x' in numeric column 'Spare'"):
        read(p, channel_map={"Spare": "force_wall"})
