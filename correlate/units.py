"""Physical quantities, their SI units, and conversion of lab units to SI.

Conversion goes through :mod:`pint`; this module only maps the spellings labs
write in file headers ("G", "m/s2", "psia", "deg C") onto pint's names and
records which physical quantity each SI unit belongs to.

Every channel inside the workbench is stored in the SI unit of its quantity
(``QUANTITY_SI``); the unit the file gave is kept in the channel metadata as
``original_unit``.
"""

from __future__ import annotations

import functools
import re

import numpy as np

from .errors import UnitError

#: The physical quantities a channel can hold and the SI unit each is stored in.
QUANTITY_SI: dict[str, str] = {
    "acceleration": "m/s^2",
    "velocity": "m/s",
    "displacement": "m",
    "force": "N",
    "pressure": "Pa",
    "temperature": "K",
    "mass_flow": "kg/s",
    "mass": "kg",
    "volume": "m^3",
    "area": "m^2",
    "energy": "J",
    "time": "s",
    "angle": "rad",
    "angular_velocity": "rad/s",
    "angular_acceleration": "rad/s^2",
    "moment": "N*m",
    "voltage": "V",
    "dimensionless": "1",
}

#: Lab spellings mapped to pint expressions.  Only spelling: the factors come
#: from pint's definitions.  Keys are compared after lower-casing and removing
#: spaces, so "Deg C", "degC" and "deg c" are one entry.
_SPELLINGS: dict[str, str] = {
    "g": "standard_gravity",  # in a test lab "g" on an accelerometer is g0, never gram
    "gs": "standard_gravity",
    "g's": "standard_gravity",
    "gn": "standard_gravity",
    "g0": "standard_gravity",
    "m/s2": "m/s**2",
    "m/s^2": "m/s**2",
    "m/s²": "m/s**2",
    "m/sec^2": "m/s**2",
    "ft/s2": "ft/s**2",
    "ft/s^2": "ft/s**2",
    "psia": "psi",  # absolute: the reference is recorded separately
    "psig": "psi",  # gauge: the reference is recorded separately
    "psid": "psi",
    "kpaa": "kPa",
    "kpag": "kPa",
    "mbar": "millibar",
    "torr": "torr",
    "mmhg": "mmHg",
    "degc": "degC",
    "°c": "degC",
    "deg c": "degC",
    "celsius": "degC",
    "degf": "degF",
    "°f": "degF",
    "k": "kelvin",
    "in": "inch",
    "inch": "inch",
    "inches": "inch",
    "ft": "foot",
    "kn": "kilonewton",
    "lbf": "lbf",
    "lb": "lbf",  # on a load cell "lb" is pound-force
    "kgf": "kilogram_force",
    "m/s": "m/s",
    "mps": "m/s",
    "km/h": "km/hour",
    "kph": "km/hour",
    "mph": "mile/hour",
    "ft/s": "ft/s",
    "s": "second",
    "sec": "second",
    "ms": "millisecond",
    "us": "microsecond",
    "µs": "microsecond",
    "deg": "degree",
    "°": "degree",
    "rad": "radian",
    "deg/s": "degree/second",
    "rad/s": "radian/second",
    "rpm": "revolution/minute",
    "kg/s": "kg/s",
    "g/s": "gram/second",  # mass flow: here "g" is gram
    "l": "liter",
    "liter": "liter",
    "litre": "liter",
    "nm": "newton*meter",  # torque, not nanometre, on a test channel
    "n.m": "newton*meter",
    "n*m": "newton*meter",
    "-": "dimensionless",
    "1": "dimensionless",
    "": "dimensionless",
    "none": "dimensionless",
    "novalue": "dimensionless",
}

#: Pressure units that state the reference in their name.
_GAUGE_SPELLINGS = {"psig", "kpag"}
_ABSOLUTE_SPELLINGS = {"psia", "kpaa"}


@functools.lru_cache(maxsize=1)
def registry():
    """The shared pint unit registry (built once; pint is slow to start)."""
    import pint

    return pint.UnitRegistry(autoconvert_offset_to_baseunit=True)


def _pint_name(unit: str) -> str:
    key = re.sub(r"\s+", " ", unit.strip()).lower()
    if key in _SPELLINGS:
        return _SPELLINGS[key]
    squashed = key.replace(" ", "")
    if squashed in _SPELLINGS:
        return _SPELLINGS[squashed]
    return unit.strip().replace("^", "**").replace("²", "**2").replace("³", "**3")


def pressure_reference(unit: str) -> str | None:
    """``"gauge"`` or ``"absolute"`` when the unit spelling says so, else None."""
    key = unit.strip().lower()
    if key in _GAUGE_SPELLINGS:
        return "gauge"
    if key in _ABSOLUTE_SPELLINGS:
        return "absolute"
    return None


@functools.lru_cache(maxsize=512)
def _parse(unit: str):
    import pint

    ureg = registry()
    try:
        return ureg.Unit(_pint_name(unit))
    except (
        pint.errors.UndefinedUnitError,
        pint.errors.DefinitionSyntaxError,
        AttributeError,
        TypeError,
        ValueError,
        AssertionError,
    ) as exc:
        raise UnitError(
            f"unknown unit {unit!r}", expected="a unit such as g, m/s^2, kPa, psi, torr, N, lbf, mm, in, K or degC"
        ) from exc


def quantity_of_unit(unit: str) -> str:
    """The physical quantity a unit measures.

    Raises
    ------
    UnitError
        When the unit is unknown or measures none of ``QUANTITY_SI``.
    """
    u = _parse(unit)
    ureg = registry()
    if u.dimensionless:
        # pint treats angles as dimensionless: tell them apart by the unit itself
        angular = {"radian", "degree", "revolution", "turn", "arcminute", "arcsecond", "gradian"}
        return "angle" if any(str(name) in angular for name in u._units) else "dimensionless"
    for quantity, si in QUANTITY_SI.items():
        if quantity in ("dimensionless", "moment", "energy"):
            continue  # ambiguous with angle / each other: checked below
        if u.dimensionality == ureg.Unit(_pint_name(si)).dimensionality:
            return quantity
    if u.dimensionality == ureg.Unit("J").dimensionality:
        return "energy"
    if u.dimensionless:
        return "dimensionless"
    raise UnitError(
        f"unit {unit!r} measures no quantity the workbench knows", expected="one of " + ", ".join(QUANTITY_SI)
    )


def check_unit(unit: str, quantity: str) -> None:
    """Raise :class:`UnitError` unless ``unit`` can measure ``quantity``."""
    if quantity not in QUANTITY_SI:
        raise UnitError(f"unknown quantity {quantity!r}", expected="one of " + ", ".join(QUANTITY_SI))
    u = _parse(unit)
    si = _parse(QUANTITY_SI[quantity])
    if u.dimensionality != si.dimensionality:
        raise UnitError(
            f"unit {unit!r} cannot measure {quantity}", expected=f"a unit of {quantity} such as {QUANTITY_SI[quantity]}"
        )


def to_si(values, unit: str, quantity: str | None = None) -> tuple[np.ndarray, str, str]:
    """Convert values from a lab unit to the SI unit of their quantity.

    Parameters
    ----------
    values : array_like
        Samples in ``unit``.
    unit : str
        The unit as the file spells it ("g", "kPa", "psia", "degC" ...).
    quantity : str, optional
        The physical quantity; found from the unit when omitted.

    Returns
    -------
    values_si : numpy.ndarray of float64
    si_unit : str
        The SI unit, as in ``QUANTITY_SI``.
    quantity : str

    Raises
    ------
    UnitError
        When the unit is unknown or does not measure ``quantity``.
    """
    if quantity is None:
        quantity = quantity_of_unit(unit)
    check_unit(unit, quantity)
    si = QUANTITY_SI[quantity]
    arr = np.asarray(values, dtype=np.float64)
    scale, offset = conversion(unit, si)
    if scale == 1.0 and offset == 0.0:
        return arr, si, quantity
    return arr * scale + offset, si, quantity


@functools.lru_cache(maxsize=512)
def conversion(unit: str, target: str) -> tuple[float, float]:
    """Return ``(scale, offset)`` with ``target = scale * value + offset``.

    Affine (not only linear) so that degC and degF convert correctly; found by
    converting two points through pint.
    """
    ureg = registry()
    src, dst = _parse(unit), _parse(target)
    if src.dimensionality != dst.dimensionality:
        raise UnitError(f"cannot convert {unit!r} to {target!r}", expected=f"a unit of the same dimension as {target}")
    zero = ureg.Quantity(0.0, src).to(dst).magnitude
    one = ureg.Quantity(1.0, src).to(dst).magnitude
    return float(one - zero), float(zero)


def convert(values, unit: str, target: str) -> np.ndarray:
    """Convert values between any two units of one dimension."""
    scale, offset = conversion(unit, target)
    return np.asarray(values, dtype=np.float64) * scale + offset


#: Units a test engineer reads a correlation table in (the JPL paper, Tables 1-4).
#: Values are stored in SI; only tables and plots convert to these.
DISPLAY_UNIT: dict[str, str] = {
    "acceleration": "g",
    "velocity": "m/s",
    "displacement": "m",
    "force": "N",
    "pressure": "kPa",
    "temperature": "K",
    "time": "ms",
    "mass_flow": "kg/s",
    "volume": "L",
    "dimensionless": "1",
}


def to_display(value, quantity: str) -> tuple[float, str]:
    """A value in SI converted to the display unit of its quantity."""
    unit = DISPLAY_UNIT.get(quantity)
    if unit is None or value is None:
        return value, QUANTITY_SI.get(quantity, "")
    scale, offset = conversion(QUANTITY_SI[quantity], unit)
    return float(value) * scale + offset, unit
