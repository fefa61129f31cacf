"""Lab units to SI: every unit the foundation issue names, checked against
the definitions of the units themselves (NIST SP 811 factors)."""

import numpy as np
import pytest

from correlate.errors import UnitError
from correlate.units import check_unit, pressure_reference, quantity_of_unit, to_display, to_si

# (unit, quantity, SI value of 1 unit) -- factors from NIST SP 811 appendix B
CASES = [
    ("g", "acceleration", 9.80665),
    ("m/s^2", "acceleration", 1.0),
    ("m/s2", "acceleration", 1.0),
    ("kPa", "pressure", 1000.0),
    ("Pa", "pressure", 1.0),
    ("bar", "pressure", 1.0e5),
    ("psi", "pressure", 6894.757293168),
    ("psia", "pressure", 6894.757293168),
    ("torr", "pressure", 101325.0 / 760.0),
    ("N", "force", 1.0),
    ("kN", "force", 1000.0),
    ("lbf", "force", 4.4482216152605),
    ("mm", "displacement", 1.0e-3),
    ("m", "displacement", 1.0),
    ("in", "displacement", 0.0254),
    ("K", "temperature", 1.0),
    ("ms", "time", 1.0e-3),
]


@pytest.mark.parametrize("unit,quantity,factor", CASES)
def test_to_si_factor(unit, quantity, factor):
    v, _si, q = to_si([1.0, 2.5], unit)
    assert q == quantity
    np.testing.assert_allclose(v, [factor, 2.5 * factor], rtol=1e-9)


def test_celsius_is_affine():
    v, si, q = to_si([0.0, 100.0], "degC")
    assert q == "temperature" and si == "K"
    np.testing.assert_allclose(v, [273.15, 373.15])


def test_g_on_mass_flow_is_gram():
    v, _si, q = to_si([1.0], "g/s")
    assert q == "mass_flow"
    np.testing.assert_allclose(v, [1e-3])


def test_pressure_reference_from_spelling():
    assert pressure_reference("psig") == "gauge"
    assert pressure_reference("psia") == "absolute"
    assert pressure_reference("kPa") is None


def test_unknown_unit_is_a_clear_error():
    with pytest.raises(UnitError, match="unknown unit 'blorp'"):
        to_si([1.0], "blorp")


def test_unit_of_wrong_quantity_is_refused():
    with pytest.raises(UnitError, match="cannot measure force"):
        check_unit("kPa", "force")
    assert quantity_of_unit("lbf") == "force"


def test_display_units_of_tables():
    v, u = to_display(9.80665 * 40.8, "acceleration")
    assert u == "g" and v == pytest.approx(40.8)
    v, u = to_display(8100.0, "pressure")
    assert u == "kPa" and v == pytest.approx(8.1)


# --- the lab-unit vocabulary -------------------------------------------------------------
# Spellings taken from real DAQ files and software defaults: NI LabVIEW / DAQmx ("Volts",
# "Deg C", "Newtons" in LVM files), SignalExpress, HBM catman, Dewesoft, DIAdem exports and
# MME files; each with the SI value of one unit from NIST SP 811 appendix B.
LBF = 0.45359237 * 9.80665  # [N], NIST SP 811 B.8
PSI = LBF / 0.0254**2  # [Pa]
REAL_SPELLINGS = [
    ("Volts", "voltage", 1.0),  # NI DAQmx default
    ("Volt", "voltage", 1.0),
    ("V", "voltage", 1.0),
    ("mV", "voltage", 1e-3),
    ("VDC", "voltage", 1.0),
    ("Newtons", "force", 1.0),  # LabVIEW LVM Y_Unit_Label
    ("Newton", "force", 1.0),
    ("N", "force", 1.0),
    ("kN", "force", 1e3),
    ("KN", "force", 1e3),
    ("lbf", "force", LBF),
    ("lbs", "force", LBF),
    ("PSI", "pressure", PSI),
    ("Psi", "pressure", PSI),
    ("psia", "pressure", PSI),
    ("PSIG", "pressure", PSI),
    ("KPA", "pressure", 1e3),
    ("kpa", "pressure", 1e3),
    ("kPa", "pressure", 1e3),
    ("MPa", "pressure", 1e6),
    ("MPA", "pressure", 1e6),
    ("mbar", "pressure", 100.0),
    ("hPa", "pressure", 100.0),
    ("bar", "pressure", 1e5),
    ("barg", "pressure", 1e5),
    ("Kelvin", "temperature", 1.0),
    ("K", "temperature", 1.0),
    ("g", "acceleration", 9.80665),
    ("G", "acceleration", 9.80665),
    ("g's", "acceleration", 9.80665),
    ("mG", "acceleration", 9.80665e-3),  # milli-g, never mega-gauss
    ("mg", "acceleration", 9.80665e-3),  # an accelerometer range, never a milligram
    ("m/s^2", "acceleration", 1.0),
    ("m/s2", "acceleration", 1.0),
    ("m/s²", "acceleration", 1.0),
    ("m/s/s", "acceleration", 1.0),
    ("m s-2", "acceleration", 1.0),
    ("m·s⁻²", "acceleration", 1.0),
    ("ft/s^2", "acceleration", 0.3048),
    ("mm", "displacement", 1e-3),
    ("MM", "displacement", 1e-3),
    ("µm", "displacement", 1e-6),  # MME, ISO-8859-1 micro sign
    ("um", "displacement", 1e-6),
    ("in", "displacement", 0.0254),
    ("inches", "displacement", 0.0254),
    ("m/s", "velocity", 1.0),
    ("km/h", "velocity", 1000.0 / 3600.0),
    ("ms", "time", 1e-3),
    ("msec", "time", 1e-3),
    ("s", "time", 1.0),
    ("sec", "time", 1.0),
    ("ml", "volume", 1e-6),  # LVM Y_Unit_Label
    ("L", "volume", 1e-3),
    ("in^3", "volume", 0.0254**3),
    ("kg/s", "mass_flow", 1.0),
    ("g/s", "mass_flow", 1e-3),
    ("deg", "angle", 3.141592653589793 / 180.0),
]


@pytest.mark.parametrize("unit,quantity,factor", REAL_SPELLINGS)
def test_real_daq_spellings(unit, quantity, factor):
    assert quantity_of_unit(unit) == quantity
    v, _si, _q = to_si([2.0], unit, quantity)
    np.testing.assert_allclose(v, [2.0 * factor], rtol=1e-12)


@pytest.mark.parametrize("unit", ["Deg C", "deg C", "degC", "°C", "ºC", "C", "Celsius", "degrees Celsius"])
def test_celsius_spellings(unit):
    v, _si, q = to_si([0.0, 100.0], unit)
    assert q == "temperature"
    np.testing.assert_allclose(v, [273.15, 373.15])


@pytest.mark.parametrize(
    "unit",
    [
        "(kPa",  # unbalanced bracket: pint's tokenizer raised TokenError
        "kPa)",
        "1/0",  # pint raised ZeroDivisionError
        "%%",  # pint read percent squared
        "kPa #x",  # pint read a comment
        "lambda",  # pint's microlitre
        "furlong",  # pint knows it, no lab does
        "gauss",
        "degC/s",  # an offset unit in a product
        "s^",
        "m^0",
        "x" * 100,
        "k\x00Pa",
        "m**",
        "()",
    ],
)
def test_refused_unit_strings_are_unit_errors(unit):
    with pytest.raises(UnitError, match="unknown unit"):
        quantity_of_unit(unit)


def test_gauge_and_absolute_spellings():
    for unit in ("psig", "PSIG", "kPag", "barg", "psi(g)"):
        assert pressure_reference(unit) == "gauge", unit
    for unit in ("psia", "PSIA", "kPaa", "bara", "psi(a)"):
        assert pressure_reference(unit) == "absolute", unit
    assert pressure_reference("psi") is None and pressure_reference("psid") is None
