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
import unicodedata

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

# --- the lab-unit vocabulary ---------------------------------------------------------
# A unit string is never handed to pint as it is: pint's parser evaluates
# expressions (a stray bracket raises a tokenizer error, "1/0" divides by zero)
# and knows thousands of names a DAQ never writes ("lambda" is a microlitre,
# "G" a gauss).  Each string is tokenised here against a small grammar, each
# name is looked up in the vocabulary below, and pint only sees the vetted
# names it defines.  Only spelling is decided here: the factors are pint's.
#
# Case rules, in the order they are tried for each name:
#   1. _SYMBOLS: lab spellings whose case carries meaning, matched exactly
#      ("g" and "G" are standard gravity on an accelerometer, never gram or
#      gauss; "mg" / "mG" milli-g; "kg" kilogram; "Nm" newton metre).
#   2. An SI prefix (case-sensitive: m milli, M mega) on a symbol of
#      _PREFIXED ("kPa", "mm", "ms", "mbar", "mV").
#   3. _WORDS, compared lower-case: unit words and their plurals ("Volts",
#      "Newton", "Kelvin") and spellings DAQ software writes in one case
#      ("KPA", "kpa", "PSI", "MPA", "KN").  Lower-casing is only used through
#      this table, so "mG" can never become a mega-anything.

#: Unit names a pint registry gets beyond its own (milli-g and micro-g).
_DEFINITIONS = ("milli_g0 = 1e-3 * standard_gravity", "micro_g0 = 1e-6 * standard_gravity")

_G0 = "standard_gravity"

#: Case-sensitive lab symbols -> pint names.
_SYMBOLS: dict[str, str] = {
    "g": _G0,
    "G": _G0,
    "gs": _G0,
    "Gs": _G0,
    "g's": _G0,
    "G's": _G0,
    "gn": _G0,
    "g0": _G0,
    "mg": "milli_g0",  # an accelerometer range, never a milligram
    "mG": "milli_g0",  # never milli-gauss
    "µg": "micro_g0",
    "μg": "micro_g0",
    "ug": "micro_g0",
    "µG": "micro_g0",
    "uG": "micro_g0",
    "kg": "kilogram",
    "psi": "psi",
    "psia": "psi",  # the reference (absolute, gauge) is recorded by pressure_reference()
    "psig": "psi",
    "psid": "psi",
    "ksi": "ksi",
    "kPaa": "kilopascal",
    "kPag": "kilopascal",
    "bara": "bar",
    "barg": "bar",
    "mbara": "millibar",
    "mbarg": "millibar",
    "atm": "atmosphere",
    "torr": "torr",
    "Torr": "torr",
    "mmHg": "mmHg",
    "inHg": "inch_Hg",
    "inH2O": "inch_H2O",
    "mmH2O": "millimeter_H2O",
    "cmH2O": "centimeter_H2O",
    "°C": "degC",
    "ºC": "degC",
    "℃": "degC",
    "degC": "degC",
    "C": "degC",  # a temperature channel's "C"; no test channel is in coulomb
    "°F": "degF",
    "ºF": "degF",
    "degF": "degF",
    "F": "degF",
    "°K": "kelvin",
    "°": "degree",
    "º": "degree",
    "deg": "degree",
    "rpm": "revolutions_per_minute",
    "min": "minute",
    "h": "hour",
    "hr": "hour",
    "sec": "second",
    "msec": "millisecond",
    "usec": "microsecond",
    "µsec": "microsecond",
    "S": "second",  # a DAQ's capital S on a time axis; no channel here is in siemens
    "in": "inch",
    "ft": "foot",
    "lbf": "force_pound",
    "lb": "force_pound",  # on a load cell "lb" is pound-force
    "lbs": "force_pound",
    "kip": "kip",
    "kgf": "force_kilogram",
    "Nm": "newton * meter",  # torque, not nanometre, on a test channel
    "kNm": "kilonewton * meter",
    "mps": "meter / second",
    "kph": "kilometer / hour",
    "kmh": "kilometer / hour",
    "mph": "mile / hour",
    "fps": "foot / second",
    "cc": "cubic_centimeter",
    "%": "percent",
    "Ω": "ohm",
    "ohm": "ohm",
}

#: Symbols that take an SI prefix (case-sensitive) -> pint names.
_PREFIXED: dict[str, str] = {
    "m": "meter",
    "s": "second",
    "Pa": "pascal",
    "N": "newton",
    "V": "volt",
    "A": "ampere",
    "K": "kelvin",
    "Hz": "hertz",
    "J": "joule",
    "W": "watt",
    "bar": "bar",
    "L": "liter",
    "l": "liter",
    "rad": "radian",
}

#: SI prefixes -> pint prefixes; centi and deci only on metres and litres.
_PREFIXES: dict[str, str] = {
    "p": "pico",
    "n": "nano",
    "µ": "micro",
    "μ": "micro",
    "u": "micro",
    "m": "milli",
    "c": "centi",
    "d": "deci",
    "h": "hecto",
    "k": "kilo",
    "M": "mega",
    "G": "giga",
}
_SMALL_PREFIX_BASES = {"c": ("m", "L", "l"), "d": ("m", "L", "l"), "h": ("Pa",)}

#: Unit words and one-case spellings, compared lower-case -> pint names.
_WORDS: dict[str, str] = {
    **{w: "volt" for w in ("v", "volt", "volts", "vdc", "vac")},
    **{w: "millivolt" for w in ("mv", "millivolt", "millivolts", "mvdc")},
    **{w: "kilovolt" for w in ("kv", "kilovolt", "kilovolts")},
    **{w: "newton" for w in ("n", "newton", "newtons")},
    **{w: "kilonewton" for w in ("kn", "kilonewton", "kilonewtons")},
    **{w: "kelvin" for w in ("k", "kelvin", "kelvins")},
    **{w: "pascal" for w in ("pa", "pascal", "pascals")},
    **{w: "hectopascal" for w in ("hpa",)},
    **{w: "kilopascal" for w in ("kpa", "kilopascal", "kilopascals", "kpaa", "kpag")},
    **{w: "megapascal" for w in ("mpa", "megapascal", "megapascals")},
    **{w: "psi" for w in ("psi", "psia", "psig", "psid")},
    **{w: "bar" for w in ("bar", "bars", "bara", "barg")},
    **{w: "millibar" for w in ("mbar", "millibar", "millibars", "mbara", "mbarg")},
    **{w: "torr" for w in ("torr",)},
    **{w: "mmHg" for w in ("mmhg",)},
    **{w: "inch_H2O" for w in ("inh2o",)},
    **{w: "meter" for w in ("m", "meter", "meters", "metre", "metres")},
    **{w: "millimeter" for w in ("mm", "millimeter", "millimeters", "millimetre", "millimetres")},
    **{w: "centimeter" for w in ("cm", "centimeter", "centimeters", "centimetre", "centimetres")},
    **{w: "micrometer" for w in ("micrometer", "micrometers", "micrometre", "micrometres", "micron", "microns")},
    **{w: "kilometer" for w in ("km", "kilometer", "kilometers", "kilometre", "kilometres")},
    **{w: "inch" for w in ("in", "inch", "inches")},
    **{w: "foot" for w in ("ft", "foot", "feet")},
    **{w: "second" for w in ("s", "sec", "secs", "second", "seconds")},
    **{w: "millisecond" for w in ("ms", "msec", "msecs", "millisecond", "milliseconds")},
    **{w: "microsecond" for w in ("us", "µs", "μs", "usec", "microsecond", "microseconds")},
    **{w: "minute" for w in ("minute", "minutes")},
    **{w: "hour" for w in ("hour", "hours")},
    **{w: "hertz" for w in ("hz", "hertz")},
    **{w: "kilohertz" for w in ("khz", "kilohertz")},
    **{w: "degree" for w in ("deg", "degree", "degrees")},
    **{w: "radian" for w in ("rad", "radian", "radians")},
    **{w: "degC" for w in ("degc", "°c", "celsius", "degreec", "degreesc", "degreecelsius", "degreescelsius")},
    **{w: "degF" for w in ("degf", "°f", "fahrenheit", "degreef", "degreesf", "degreefahrenheit")},
    **{w: "joule" for w in ("j", "joule", "joules")},
    **{w: "kilojoule" for w in ("kj", "kilojoule", "kilojoules")},
    **{w: "gram" for w in ("gram", "grams", "gramme", "grammes")},
    **{w: "kilogram" for w in ("kg", "kilogram", "kilograms", "kilogramme", "kilogrammes")},
    **{w: "force_pound" for w in ("lb", "lbs", "lbf", "pound", "pounds", "pound-force", "poundforce")},
    **{w: "liter" for w in ("l", "liter", "liters", "litre", "litres")},
    **{w: "milliliter" for w in ("ml", "milliliter", "milliliters", "millilitre", "millilitres")},
    **{w: "revolutions_per_minute" for w in ("rpm",)},
    **{w: _G0 for w in ("g", "gs", "g's", "gee", "gees")},
    **{w: "milli_g0" for w in ("mg",)},
    **{w: "percent" for w in ("percent", "pct")},
}

#: Whole strings (lower-case, white space removed) that the grammar would read
#: another way: "g/s" is a mass flow (gram), "psi(g)" a gauge pressure.
_PHRASES: dict[str, str] = {
    "g/s": "gram / second",
    "g/min": "gram / minute",
    "u/min": "revolutions_per_minute",  # German "Umdrehungen pro Minute"
    "km/h": "kilometer / hour",
    "km/hr": "kilometer / hour",
    "psi(g)": "psi",
    "psi(a)": "psi",
    "kpa(g)": "kilopascal",
    "kpa(a)": "kilopascal",
    "bar(g)": "bar",
    "bar(a)": "bar",
    **{k: "degC" for k in ("degc", "°c", "ºc", "degreec", "degreesc", "degreecelsius", "degreescelsius")},
    **{k: "degF" for k in ("degf", "°f", "ºf", "degreef", "degreesf", "degreefahrenheit", "degreesfahrenheit")},
    **{k: "dimensionless" for k in ("", "-", "1", "none", "novalue")},
}

#: Pressure spellings that state their reference (lower-case, white space removed).
_GAUGE_SPELLINGS = {"psig", "kpag", "barg", "mbarg", "psi(g)", "kpa(g)", "bar(g)"}
_ABSOLUTE_SPELLINGS = {"psia", "kpaa", "bara", "mbara", "psi(a)", "kpa(a)", "bar(a)"}

#: Longest unit string accepted [characters]; a header cell longer than this is not a unit.
MAX_UNIT_LENGTH = 48

_OFFSET_UNITS = {"degC", "degF"}
_TOKEN = re.compile(
    r"(?P<space>\s+)"
    r"|(?P<pow>\*\*|\^)"
    r"|(?P<op>[*/·⋅×.\-])"
    r"|(?P<open>[(\[])|(?P<close>[)\]])"
    r"|(?P<sup>[⁻]?[¹²³⁴])"
    r"|(?P<int>[+-]?\d+)"
    r"|(?P<name>(?:mm|cm|in)H2O|[^\W\d_¹²³⁴⁻]+(?:'s)?|[°º℃%Ω'µμ]+[^\W\d_¹²³⁴⁻]*)",
)
_SUPERSCRIPTS = {"¹": 1, "²": 2, "³": 3, "⁴": 4}


def _vocabulary_name(name: str) -> str | None:
    """The pint name of one unit name of the vocabulary, or None (case rules above)."""
    if name in _SYMBOLS:
        return _SYMBOLS[name]
    for base in sorted(_PREFIXED, key=len, reverse=True):
        if name.endswith(base):
            prefix = name[: -len(base)]
            if not prefix:
                return _PREFIXED[base]
            if prefix in _PREFIXES and base in _SMALL_PREFIX_BASES.get(prefix, (base,)):
                return _PREFIXES[prefix] + _PREFIXED[base]
    return _WORDS.get(name.lower())


class _UnitSyntax(Exception):
    """A unit string outside the grammar (turned into a UnitError by the caller)."""


class _Expression:
    """Recursive-descent reader of a unit expression: products, quotients, powers, brackets.

    ``expr := term (("*" | "·" | "." | "-" | " " ) term | "/" term)*``,
    ``term := "(" expr ")" [power] | "1" | name [power]``, ``power := ("^" | "**") int | digits | superscript``.
    """

    def __init__(self, text: str):
        self.tokens: list[tuple[str, str]] = []
        pos = 0
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if m is None:
                raise _UnitSyntax(f"unexpected character {text[pos]!r}")
            self.tokens.append((m.lastgroup, m.group()))
            pos = m.end()
        self.i = 0
        self.names: list[tuple[str, int]] = []  # (pint name, net exponent sign) for the offset-unit check

    def peek(self, skip_space: bool = True) -> tuple[str, str] | None:
        j = self.i
        while skip_space and j < len(self.tokens) and self.tokens[j][0] == "space":
            j += 1
        return self.tokens[j] if j < len(self.tokens) else None

    def take(self) -> tuple[str, str]:
        while self.tokens[self.i][0] == "space":
            self.i += 1
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def parse(self, ureg):
        unit = self.expr(ureg)
        if self.peek() is not None:
            raise _UnitSyntax(f"unexpected {self.peek()[1]!r}")
        return unit

    def expr(self, ureg):
        unit = self.term(ureg)
        while True:
            nxt = self.peek()
            if nxt is None or nxt[0] == "close":
                return unit
            if nxt[0] == "op":
                self.take()
                if nxt[1] == "/":
                    unit = unit / self.term(ureg)
                else:
                    unit = unit * self.term(ureg)
            elif self.i < len(self.tokens) and self.tokens[self.i][0] == "space":
                unit = unit * self.term(ureg)  # "N m": a space is a product
            else:
                raise _UnitSyntax(f"{nxt[1]!r} follows a unit without an operator")

    def term(self, ureg):
        if self.peek() is None:
            raise _UnitSyntax("a unit is missing")
        kind, text = self.take()
        if kind == "open":
            unit = self.expr(ureg)
            if self.peek() is None or self.peek()[0] != "close":
                raise _UnitSyntax("unbalanced bracket")
            self.take()
        elif kind == "int" and text == "1":
            unit = ureg.Unit("dimensionless")
        elif kind == "name":
            pint_name = _vocabulary_name(text)
            if pint_name is None:
                raise _UnitSyntax(f"unknown unit name {text!r}")
            unit = ureg.Unit(pint_name)
            self.names.append((pint_name, 1))
        else:
            raise _UnitSyntax(f"unexpected {text!r}")
        return unit ** self.power()

    def power(self) -> int:
        nxt = self.peek(skip_space=False)
        if nxt is None:
            return 1
        kind, text = nxt
        if kind == "pow":
            self.take()
            sign = 1
            got = self.peek(skip_space=False)
            if got is not None and got[1] in ("-", "+"):  # "s^-2": the tokenizer reads "-" as an operator
                self.take()
                sign = -1 if got[1] == "-" else 1
                got = self.peek(skip_space=False)
            if got is None or got[0] != "int":
                raise _UnitSyntax("a power needs a whole number")
            self.take()
            return self._check_power(sign * int(got[1]))
        if kind == "int":
            self.take()
            return self._check_power(int(text))
        after = self.tokens[self.i + 1] if self.i + 1 < len(self.tokens) else None
        if kind == "op" and text == "-" and after is not None and after[0] == "int":  # SI style "m s-2"
            self.take()
            self.take()
            return self._check_power(-int(after[1]))
        if kind == "sup":
            self.take()
            return self._check_power(-_SUPERSCRIPTS[text[-1]] if text.startswith("⁻") else _SUPERSCRIPTS[text])
        return 1

    @staticmethod
    def _check_power(p: int) -> int:
        if p == 0 or abs(p) > 4:
            raise _UnitSyntax(f"power {p} is not a unit power")
        return p


def _pint_expression(unit: str):
    """The pint Unit of a lab unit string (see the case rules above)."""
    ureg = registry()
    text = unicodedata.normalize("NFC", unit).strip()
    if len(text) > MAX_UNIT_LENGTH:
        raise _UnitSyntax(f"longer than {MAX_UNIT_LENGTH} characters")
    if any(unicodedata.category(ch).startswith("C") for ch in text):
        raise _UnitSyntax("control characters")
    key = re.sub(r"\s+", "", text).lower()
    if key in _PHRASES:
        return ureg.Unit(_PHRASES[key])
    spaced = re.sub(r"\s+", " ", text)
    reader = _Expression(spaced)
    result = reader.parse(ureg)
    offsets = [n for n, _ in reader.names if n in _OFFSET_UNITS]
    if offsets and (len(reader.names) > 1 or result != ureg.Unit(offsets[0])):
        raise _UnitSyntax(f"{offsets[0]} has an offset and cannot be combined with other units")
    return result


def pressure_reference(unit: str) -> str | None:
    """``"gauge"`` or ``"absolute"`` when the unit spelling says so, else None."""
    key = re.sub(r"\s+", "", str(unit)).lower()
    if key in _GAUGE_SPELLINGS:
        return "gauge"
    if key in _ABSOLUTE_SPELLINGS:
        return "absolute"
    return None


_EXAMPLES = "a unit such as g, m/s^2, kPa, psi, bar, N, kN, lbf, mm, in, V, K or degC"


@functools.lru_cache(maxsize=1024)
def _parse(unit: str):
    if not isinstance(unit, str):
        raise UnitError(f"unit {unit!r} is not text", expected=_EXAMPLES)
    try:
        return _pint_expression(unit)
    except _UnitSyntax as exc:
        raise UnitError(f"unknown unit {unit!r} ({exc})", expected=_EXAMPLES) from None


@functools.lru_cache(maxsize=1)
def registry():
    """The shared pint unit registry (built once; pint is slow to start)."""
    import pint

    ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    for definition in _DEFINITIONS:
        ureg.define(definition)
    return ureg


def quantity_of_unit(unit: str) -> str:
    """The physical quantity a unit measures.

    Raises
    ------
    UnitError
        When the unit is unknown or measures none of ``QUANTITY_SI``.
    """
    u = _parse(unit)
    if u.dimensionless:
        # pint treats angles as dimensionless: tell them apart by the unit itself
        angular = {"radian", "degree", "revolution", "turn", "arcminute", "arcsecond", "gradian"}
        return "angle" if any(str(name) in angular for name in u._units) else "dimensionless"
    for quantity, si in QUANTITY_SI.items():
        if quantity in ("dimensionless", "moment", "energy"):
            continue  # ambiguous with angle / each other: checked below
        if u.dimensionality == _parse(si).dimensionality:
            return quantity
    if u.dimensionality == _parse("J").dimensionality:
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
