"""Canonical channel names: recognise them in file headers and read their meaning.

Every reader maps the names a file uses onto the workbench's canonical names
(docs/formats.md, "Canonical channel names") where it can, so that a channel
called ``"p1"`` in a CSV, ``"P1"`` in a TDMS file and ``"P1"`` in an MME file
all become ``P1`` [Pa].  A canonical name also tells the physical quantity and
where the sensor sits (``meta["location"]``, ``"bag"``, ``"tendon"``,
``"direction"``).

Names that match no pattern are kept as the file gives them (stripped of a
unit in brackets); the user can rename them with the ``channel_map`` option.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from ..errors import ParameterError

#: Directions a canonical name can end in.
DIRECTIONS = ("x", "y", "z", "r")

# (pattern, quantity, canonical prefix); matched case-insensitively against
# the whole (unit-stripped) name.
_BODY = r"([a-z][a-z0-9]*)"
_PATTERNS: list[tuple[re.Pattern, str, str]] = [
    (re.compile(rf"^accel_{_BODY}_([xyzr])$", re.I), "acceleration", "accel"),
    (re.compile(rf"^vel_{_BODY}_([xyzr])$", re.I), "velocity", "vel"),
    (re.compile(rf"^disp_{_BODY}_([xyzr])$", re.I), "displacement", "disp"),
    (re.compile(r"^P([1-9][0-9]*)$", re.I), "pressure", "P"),
    (re.compile(r"^Tgas([1-9][0-9]*)$", re.I), "temperature", "Tgas"),
    (re.compile(r"^F([1-9][0-9]*)$", re.I), "force", "F"),
    (re.compile(r"^force_([a-z][a-z0-9_]*)$", re.I), "force", "force"),
    (re.compile(r"^stroke$", re.I), "displacement", "stroke"),
    (re.compile(r"^volume([1-9][0-9]*)$", re.I), "volume", "volume"),
    (re.compile(r"^mdot_([a-z][a-z0-9_]*)$", re.I), "mass_flow", "mdot"),
]

#: Names a time column goes by (compared lower-case, unit stripped).
TIME_NAMES = (
    "time",
    "t",
    "zeit",
    "temps",
    "tiempo",
    "tempo",
    "time_s",
    "time_ms",
    "t_s",
    "t_ms",
    "timestamp",
    "timestamps",
    "relative time",
    "x_time",
)

_UNIT_IN_NAME = re.compile(r"^\s*(?P<name>.*?)\s*(?:\[(?P<u1>[^\]]*)\]|\((?P<u2>[^)]*)\))\s*$")


def split_unit(header: str, *, only_units: bool = False) -> tuple[str, str | None]:
    """Split ``"P1 [kPa]"`` or ``"P1 (kPa)"`` into ``("P1", "kPa")``.

    Returns ``(header.strip(), None)`` when the header holds no unit.  With
    ``only_units`` the brackets are split off only when they hold a unit the
    workbench knows, so that ``"Excitation (Trigger)"`` keeps its name (for
    formats that carry the unit elsewhere: LVM, TDMS, MDF).
    """
    m = _UNIT_IN_NAME.match(header)
    if not m or not m.group("name"):
        return header.strip(), None
    unit = (m.group("u1") if m.group("u1") is not None else m.group("u2")).strip()
    if only_units:
        from ..errors import UnitError
        from ..units import quantity_of_unit

        try:
            quantity_of_unit(unit)
        except UnitError:
            return header.strip(), None
    return m.group("name"), unit


def is_time_name(name: str) -> bool:
    """True when a (unit-stripped) column name denotes time."""
    return name.strip().lower() in TIME_NAMES


def canonical(name: str) -> tuple[str, str, dict[str, Any]] | None:
    """The canonical form of a name, its quantity and the metadata it implies.

    Parameters
    ----------
    name : str
        A channel name without unit (``"p1"``, ``"Accel_Plate_Z"``, ``"F3"``).

    Returns
    -------
    (canonical_name, quantity, meta) or None
        None when the name matches no canonical pattern.

    Examples
    --------
    >>> canonical("p2")
    ('P2', 'pressure', {'location': 'bag2', 'bag': 2})
    >>> canonical("accel_plate_z")[2]
    {'location': 'plate', 'direction': 'z'}
    """
    text = name.strip()
    for pattern, quantity, prefix in _PATTERNS:
        m = pattern.match(text)
        if not m:
            continue
        if prefix in ("accel", "vel", "disp"):
            body, direction = m.group(1).lower(), m.group(2).lower()
            return f"{prefix}_{body}_{direction}", quantity, {"location": body, "direction": direction}
        if prefix in ("P", "Tgas"):
            k = int(m.group(1))
            return f"{prefix}{k}", quantity, {"location": f"bag{k}", "bag": k}
        if prefix == "F":
            k = int(m.group(1))
            return f"F{k}", quantity, {"location": f"tendon{k}", "tendon": k}
        if prefix in ("force", "mdot"):
            where = m.group(1).lower()
            return f"{prefix}_{where}", quantity, {"location": where}
        if prefix == "volume":
            k = int(m.group(1))
            return f"volume{k}", quantity, {"location": f"bag{k}", "bag": k}
        return prefix, quantity, {}
    return None


def check_options_map(option: str, value, source) -> dict[str, str]:
    """Validate a ``{file name -> something}`` option such as ``channel_map``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping) or not all(isinstance(k, str) and isinstance(v, str) for k, v in value.items()):
        raise ParameterError(
            f"option {option!r} must map names to strings, got {value!r}",
            source=source,
            field=f"parameter {option!r}",
            expected="a dict such as {'Druck 1': 'P1'}",
        )
    return dict(value)


def lookup(table: Mapping[str, str], *keys: str | None) -> str | None:
    """The first entry of ``table`` found under any of ``keys`` (exact, then case-insensitive)."""
    for key in keys:
        if key is not None and key in table:
            return table[key]
    lowered = {k.lower(): v for k, v in table.items()}
    for key in keys:
        if key is not None and key.lower() in lowered:
            return lowered[key.lower()]
    return None
