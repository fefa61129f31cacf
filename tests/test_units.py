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
