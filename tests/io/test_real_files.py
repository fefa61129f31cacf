"""Real files written by other software (tests/data/real/, sources and licences in SOURCES.md).

Each file's values are checked against an independent reading: the reference
library that reads the format where it can be installed beside the workbench
(lvm_read for LabVIEW LVM), else the closed form the file was generated from
(pyisomme's MME encoding fixtures, whose generator states its formulas).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from correlate.constants import G0
from correlate.errors import CorrelateWarning
from correlate.io import detect_format, read

REAL = Path(__file__).resolve().parents[1] / "data" / "real"

# --- pyisomme's MME fixtures, one per text encoding -----------------------------------------
# The fixture generator (pyisomme data/tests/generate_fixtures.py) writes 20 samples at 10 kHz from
# t = -0.5 ms: head acceleration 42 sin(pi t / 2 ms) g for t >= 0, chest deflection
# 1.4e4 (t / 2 ms)^2 um with sample 12 dropped (NOVALUE), both printed with 7 significant digits.
T_MME = -0.0005 + 1e-4 * np.arange(20)
HEAD_G = np.where(T_MME < -1e-12, 0.0, 42.0 * np.sin(np.pi * T_MME / 0.0020))
CHEST_UM = np.where(T_MME < -1e-12, 0.0, 1.4e4 * (T_MME / 0.0020) ** 2)
CUSTOMERS = {
    "ascii": "NHTSA / Office of Vehicle Safety Compliance",
    "iso-8859-1": "Société Automobile Française S.A.",
    "windows-1252": "Renault S.A. — Direction de la Sécurité",
    "utf-8": "トヨタ自動車株式会社 (Toyota Motor Corp.)",
}
COMMENTS = {
    "windows-1252": ["Prüfkosten 25.000 €; Bericht „Nr. 4711“ …", "Sensorik: Kistler™ – Drift ±0,5 % nachgeprüft"],
    "utf-8": [
        "Δv = 56,3 km/h → Pulsdauer 78 ms; Prüftemperatur 22 °C",
        "Brückenimpedanz 50 Ω; Meßunsicherheit ±0,5 % …",
    ],
}


def read_quietly(path, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = read(path, **options)
    return run, [str(w.message) for w in caught if issubclass(w.category, CorrelateWarning)]


@pytest.mark.parametrize("variant", list(CUSTOMERS))
def test_pyisomme_encoding_fixtures(variant):
    folder = REAL / "pyisomme" / variant
    assert detect_format(folder) == "mme"
    run, notes = read_quietly(folder)
    assert run.id == "test" and run.names == ["accel_head_x", "disp_chest_x"]
    # header text decoded in the file's own encoding (windows-1252 before ISO-8859-1, BOM for UTF-8)
    assert run.meta["mme"]["Customer name"] == CUSTOMERS[variant]
    assert len(run.meta["comments"]) == 2  # "…" (0x85 in windows-1252) did not split a line
    if variant in COMMENTS:
        assert run.meta["comments"] == COMMENTS[variant]
    # the test header has no 'Data format edition number': read with a warning
    assert any("Data format edition number" in n for n in notes)

    head = run["accel_head_x"]  # explicit time: channel 001 (11TIRS000000TIRP) is its time base
    assert head.quantity == "acceleration" and head.meta["cfc"] == 1000 and head.meta["original_unit"] == "g"
    assert head.is_uniform and head.dt == pytest.approx(1e-4, rel=1e-9) and head.t0 == pytest.approx(-5e-4)
    np.testing.assert_allclose(head.values, HEAD_G * G0, rtol=5e-7, atol=1e-9)

    chest = run["disp_chest_x"]  # implicit time, one NOVALUE sample
    assert chest.quantity == "displacement" and chest.meta["cfc"] == 600
    assert chest.meta["missing_samples"] == 1 and math.isnan(chest.values[12])
    keep = np.arange(20) != 12
    np.testing.assert_allclose(chest.values[keep], CHEST_UM[keep] * 1e-6, rtol=5e-7, atol=1e-15)
    assert any("NOVALUE" in n and "test.003" in n for n in notes)


def test_pyisomme_fixture_as_mme_file_and_zip(tmp_path):
    import zipfile

    folder = REAL / "pyisomme" / "windows-1252"
    z = tmp_path / "test.zip"
    with zipfile.ZipFile(z, "w") as zf:  # one folder inside the zip, as NHTSA delivers tests
        for f in folder.rglob("*"):
            if f.is_file():
                zf.write(f, "test/" + f.relative_to(folder).as_posix())
    a, _ = read_quietly(folder / "test.mme")
    b, _ = read_quietly(z)
    for name in a.names:
        np.testing.assert_array_equal(a[name].values, b[name].values)
    assert b.meta["mme"]["Customer name"] == CUSTOMERS["windows-1252"]
