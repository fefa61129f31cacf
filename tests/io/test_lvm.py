"""LabVIEW Measurement (.lvm) reader: real files checked against lvm_read, layouts LabVIEW writes, bad input."""

from __future__ import annotations

import warnings
from pathlib import Path

import lvm_read
import numpy as np
import pytest

from correlate.constants import G0
from correlate.errors import InputError, ParameterError, UnitError
from correlate.io import detect_format, read

REAL = Path(__file__).resolve().parents[1] / "data" / "real" / "lvm_read"

#: SI value of one file unit and its offset (NIST SP 811), independent of pint.
SI = {"Newtons": (1.0, 0.0), "m/s^2": (1.0, 0.0), "Volts": (1.0, 0.0), "g": (G0, 0.0), "MPa": (1e6, 0.0),
      "ml": (1e-6, 0.0), "°C": (1.0, 273.15)}  # fmt: skip

REAL_FILES = ["short.lvm", "comments_on_some_rows.lvm", "multi_time_column.lvm", "no_decimal_separator.lvm",
              "with_comments.lvm"]  # fmt: skip


def reference(path):
    """lvm_read's reading: [(name, unit, values, times or None)] of the first segment (no pickle side files)."""
    d = lvm_read.read(str(path), read_from_pickle=False, dump_file=False)
    seg = d[0]
    names = seg["Channel names"]
    units = [u for u in seg.get("Y_Unit_Label", []) if u]
    out, k = [], 0
    for j, name in enumerate(names):
        if name in ("X_Value", "Comment") or j >= seg["data"].shape[1]:
            continue
        xs = [i for i in range(j) if names[i] == "X_Value"]  # the channel's X column: the last one before it
        x = seg["data"][:, xs[-1]] if xs else None
        out.append((name, units[k] if k < len(units) else None, seg["data"][:, j], x))
        k += 1
    return d, out


@pytest.mark.parametrize("name", REAL_FILES)
def test_real_lvm_files_match_lvm_read(name):
    path = REAL / name
    assert detect_format(path) == "lvm"
    d, ref = reference(path)
    run = read(path)
    assert len(run) == len(ref)
    for ch, (ref_name, ref_unit, ref_values, ref_x) in zip(run, ref):
        assert ch.meta["original_name"] == ref_name and ch.meta["original_unit"] == ref_unit
        scale, offset = SI[ref_unit]
        np.testing.assert_allclose(ch.values, ref_values * scale + offset, rtol=1e-15)
        if ref_x is not None:
            np.testing.assert_allclose(ch.time, ref_x, rtol=1e-12, atol=1e-15)
        else:  # X_Columns No: t = X0 + i Delta_X
            k = ref.index((ref_name, ref_unit, ref_values, ref_x))
            dt = d[0]["Delta_X"][k]
            np.testing.assert_allclose(ch.time, d[0]["X0"][k] + dt * np.arange(ch.n), rtol=1e-12, atol=1e-15)
    assert run.meta["lvm"]["Writer_Version"] == d["Writer_Version"]


def test_real_lvm_without_units_needs_the_units_option():
    path = REAL / "with_empty_fields.lvm"  # DAQ Assistant file: no Y_Unit_Label at all
    with pytest.raises(InputError, match="no usable channel: 'Dev0/Ai0' \\(no unit given") as ei:
        read(path)
    assert ei.value.source == str(path)
    with pytest.warns(UserWarning, match="skipped 5 channel"):
        run = read(path, units={"Dev0/Ai0": "V", "Dev0/Ai2": "V"})
    assert run.names == ["Dev0/Ai0", "Dev0/Ai2"]  # the empty "Untitled" channels and the unit-less one skipped
    _d, ref = reference(path)
    np.testing.assert_array_equal(run["Dev0/Ai0"].values, ref[0][2])
    assert run["Dev0/Ai0"].dt == pytest.approx(1e-3)


def lvm(path, segments, *, x_columns="No", multi="Yes", sep="\t", decimal=".", time_pref="Relative", special=""):
    """An LVM file as LabVIEW's Write To Measurement File writes it."""
    s = sep
    head = [f"LabVIEW Measurement{s}", f"Writer_Version{s}2", f"Reader_Version{s}2",
            f"Separator{s}{'Tab' if sep == chr(9) else 'Comma'}", f"Decimal_Separator{s}{decimal}",
            f"Multi_Headings{s}{multi}", f"X_Columns{s}{x_columns}", f"Time_Pref{s}{time_pref}", f"Operator{s}lab",
            f"Date{s}2024/05/02", f"Time{s}10:00:00", f"***End_of_Header***{s}", ""]  # fmt: skip
    lines = list(head)
    if special:
        lines += ["***Start_Special***", special, "***End_Special***", ""]
    for k, (names, units, x0, dx, rows) in enumerate(segments):
        if k == 0 or multi == "Yes":
            lines += [f"Channels{s}{len(names)}", "Samples" + "".join(f"{s}{len(rows)}" for _ in names),
                      "Y_Unit_Label" + "".join(f"{s}{u}" for u in units),
                      "X_Dimension" + "".join(f"{s}Time" for _ in names),
                      "X0" + "".join(f"{s}{x0}" for _ in names), "Delta_X" + "".join(f"{s}{dx}" for _ in names),
                      f"***End_of_Header***{s}", "X_Value" + "".join(f"{s}{n}" for n in names) + f"{s}Comment"]  # fmt: skip
        for row in rows:
            cells = [str(v).replace(".", decimal) for v in row]
            lines.append(s.join(cells))
        lines.append("")
    path.write_text("\r\n".join(lines), encoding="cp1252")
    return path


def test_segments_joined_in_time_and_one_segment_alone(tmp_path):
    seg1 = (["Load", "Druck"], ["kN", "bar"], 0.0, 0.001, [["", 1.0, 2.0], ["", 1.5, 2.5]])
    seg2 = (["Load", "Druck"], ["kN", "bar"], 0.002, 0.001, [["", 3.0, 4.0], ["", 3.5, 4.5]])
    p = lvm(tmp_path / "segs.lvm", [seg1, seg2], decimal=",")
    run = read(p)
    np.testing.assert_allclose(run["Load"].values, [1e3, 1.5e3, 3e3, 3.5e3])
    np.testing.assert_allclose(run["Druck"].values, [2e5, 2.5e5, 4e5, 4.5e5])
    assert run["Load"].is_uniform and run["Load"].dt == pytest.approx(1e-3) and run["Load"].t0 == 0.0
    assert run["Load"].meta["lvm_segments"] == 2
    second = read(p, segment=2)
    np.testing.assert_allclose(second["Load"].values, [3e3, 3.5e3])
    assert second["Load"].t0 == pytest.approx(0.002)
    with pytest.raises(ParameterError, match="no segment 3") as ei:
        read(p, segment=3)
    assert "1..2" in ei.value.expected


def test_multi_headings_no_and_x_columns_one_and_comma_separator(tmp_path):
    seg1 = (["P1"], ["psi"], 0, 0.1, [[0.0, 1.0], [0.1, 2.0]])
    seg2 = (["P1"], ["psi"], 0, 0.1, [[0.2, 3.0], [0.35, 4.0]])
    p = lvm(tmp_path / "one.lvm", [seg1, seg2], x_columns="One", multi="No", sep=",", special="note\tx")
    run = read(p)
    psi = 0.45359237 * G0 / 0.0254**2
    np.testing.assert_allclose(run["P1"].values, np.array([1.0, 2.0, 3.0, 4.0]) * psi, rtol=1e-14)
    np.testing.assert_allclose(run["P1"].time, [0.0, 0.1, 0.2, 0.35])


def test_absolute_time_is_made_relative(tmp_path):
    t0 = 3.7e9  # seconds since 1904: a LabVIEW time stamp
    p = lvm(tmp_path / "abs.lvm", [(["F1"], ["N"], t0, 0.5, [["", 1.0], ["", 2.0], ["", 3.0]])], time_pref="Absolute")
    run = read(p)
    assert run["F1"].t0 == 0.0 and run["F1"].dt == pytest.approx(0.5)
    assert run.meta["lvm_absolute_start_s"] == t0


def test_renamed_lvm_is_detected_by_content(tmp_path):
    src = REAL / "short.lvm"
    renamed = tmp_path / "export.txt"
    renamed.write_bytes(src.read_bytes())
    assert detect_format(renamed) == "lvm"
    assert read(renamed).names == read(src).names


# --- bad input ----------------------------------------------------------------------------
def test_not_an_lvm_file(tmp_path):
    p = tmp_path / "x.lvm"
    p.write_text("time,P1\n0,1\n")
    with pytest.raises(InputError, match="first line is not 'LabVIEW Measurement'") as ei:
        read(p)
    assert ei.value.field == "line 1"


def test_truncated_header(tmp_path):
    p = lvm(tmp_path / "t.lvm", [(["F1"], ["N"], 0, 0.5, [["", 1.0], ["", 2.0]])])
    cut = tmp_path / "cut.lvm"
    text = p.read_text(encoding="cp1252")
    cut.write_text(text[: text.index("Delta_X")], encoding="cp1252")
    with pytest.raises(InputError, match="segment header without") as ei:
        read(cut)
    assert ei.value.source == str(cut) and ei.value.expected


def test_text_in_a_needed_channel_and_a_bad_unit(tmp_path):
    p = lvm(tmp_path / "t.lvm", [(["F1", "Spare"], ["N", "V"], 0, 0.5, [["", 1.0, 1.0], ["", "x", 2.0]])])
    with pytest.raises(InputError, match="text 'x'") as ei:
        read(p)
    assert ei.value.field.startswith("line ")
    q = lvm(tmp_path / "u.lvm", [(["P1"], ["Volts"], 0, 0.5, [["", 1.0], ["", 2.0]])])
    with pytest.raises(UnitError, match="cannot measure pressure"):
        read(q)


def test_no_delta_x_without_x_columns(tmp_path):
    p = lvm(tmp_path / "t.lvm", [(["F1"], ["N"], 0, "", [["", 1.0], ["", 2.0]])])
    with pytest.raises(InputError, match="no positive Delta_X") as ei:
        read(p)  # F1 is canonical: needed
    assert ei.value.field == "segment 1, channel 'F1' (line 14)"
    q = lvm(tmp_path / "q.lvm", [(["Load"], ["N"], 0, "", [["", 1.0], ["", 2.0]])])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InputError, match="no usable channel: 'Load' \\(no positive Delta_X"):
            read(q)
