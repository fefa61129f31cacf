"""Physical constants and fixed conventions of the workbench (one place for each)."""

from __future__ import annotations

#: Standard acceleration of gravity [m/s^2] (ISO 80000-3; the conversion of "g" in SAE J211 and ISO 6487).
G0 = 9.80665

#: Standard atmosphere [Pa] (ISO 2533 sea level), the default ambient pressure.
P_ATM = 101325.0
