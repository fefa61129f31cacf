"""The outputs a sweep keeps from each simulated Run.

A sweep of thousands of simulations cannot keep every time history: each
sample is reduced, on the worker, to a few numbers (the ``[[outputs]]`` tables
of the spec).  Every number is in SI units.

Features
--------
``peak_acceleration``
    Largest magnitude of ``channel`` (or of the resultant of
    ``accel_<body>_x/y/z``) [m/s^2].
``stroke``
    Largest value of the ``stroke`` channel (or ``channel``) [m].
``peak_pressure``
    Largest value of each bag pressure ``P1``, ``P2`` ... (or of ``channels``)
    [Pa]; one column ``<name>.P1`` per bag.
``max_tendon_force``
    Largest tendon force over ``F1``, ``F2`` ... (or ``channels``) [N].
``bounce_count``
    Contact phases after the first: the number of times ``channel`` (default
    ``stroke``) rises above ``threshold`` (default 2 % of its peak), minus one.
``final_position``
    Last value of ``disp_<body>_x/y/z`` (columns ``<name>.x`` ...) and the
    distance between the first and last position (``<name>.distance``) [m].
``peak``, ``min``, ``final``
    Largest, smallest, last value of ``channel``.
``scalar``
    The run's scalar named ``scalar``.
"""

from __future__ import annotations

import re
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..errors import ReductionError

FEATURES = (
    "peak_acceleration",
    "stroke",
    "peak_pressure",
    "max_tendon_force",
    "bounce_count",
    "final_position",
    "peak",
    "min",
    "final",
    "scalar",
)

_FEATURE_QUANTITY = {
    "peak_acceleration": "acceleration",
    "stroke": "displacement",
    "peak_pressure": "pressure",
    "max_tendon_force": "force",
    "bounce_count": "dimensionless",
    "final_position": "displacement",
}

_PREFIX_QUANTITY = (
    ("accel_", "acceleration"),
    ("vel_", "velocity"),
    ("disp_", "displacement"),
    ("stroke", "displacement"),
    ("force_", "force"),
    ("Tgas", "temperature"),
    ("volume", "volume"),
    ("mdot_", "mass_flow"),
)


class Output(BaseModel):
    """One ``[[outputs]]`` table of a sweep spec."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, pattern=r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
    feature: Literal[FEATURES]  # type: ignore[valid-type]
    channel: str | None = None
    channels: list[str] | None = None
    body: str | None = None
    scalar: str | None = None
    threshold: float | None = Field(default=None, gt=0)
    #: Physical quantity of the column, when the feature does not tell.
    quantity: str | None = None
    #: Unit the plots show the output in (stored values are always SI).
    unit: str | None = None

    @model_validator(mode="after")
    def _check(self):
        f = self.feature
        if f in ("peak", "min", "final") and self.channel is None:
            raise ValueError(f"feature {f!r} needs a channel")
        if f == "peak_acceleration" and (self.channel is None) == (self.body is None):
            raise ValueError("feature 'peak_acceleration' needs a channel or a body (not both)")
        if f == "final_position" and self.body is None and not self.channels:
            raise ValueError("feature 'final_position' needs a body or channels")
        if f == "scalar" and self.scalar is None:
            raise ValueError("feature 'scalar' needs the scalar's name")
        if self.quantity is not None:
            from ..units import QUANTITY_SI

            if self.quantity not in QUANTITY_SI:
                raise ValueError(f"unknown quantity {self.quantity!r}")
        if self.unit is not None:
            from ..errors import CorrelateError
            from ..units import check_unit

            try:
                check_unit(self.unit, self.column_quantity(self.name) or "dimensionless")
            except CorrelateError as exc:
                raise ValueError(exc.problem) from None
        return self

    def column_quantity(self, column: str) -> str | None:
        """Physical quantity of one of this output's columns (None if unknown)."""
        if self.quantity is not None:
            return self.quantity
        if self.feature in _FEATURE_QUANTITY:
            return _FEATURE_QUANTITY[self.feature]
        ch = self.channel or ""
        for prefix, q in _PREFIX_QUANTITY:
            if ch.startswith(prefix):
                return q
        if re.fullmatch(r"P\d+", ch):
            return "pressure"
        if re.fullmatch(r"F\d+", ch):
            return "force"
        return None


def _channel(run, name: str, output: Output):
    if name not in run:
        raise ReductionError(
            f"simulated run has no channel {name!r} for output {output.name!r}",
            source=run.id,
            field=f"output '{output.name}'",
            expected="one of " + ", ".join(run.names),
        )
    v = run[name].values
    if v.size == 0:
        raise ReductionError(f"channel {name!r} is empty", source=run.id, field=f"output '{output.name}'")
    return v


def _numbered(run, prefix: str, output: Output) -> list[str]:
    if output.channels:
        return list(output.channels)
    names = sorted((n for n in run.names if re.fullmatch(prefix + r"\d+", n)), key=lambda n: int(n[1:]))
    if not names:
        raise ReductionError(
            f"simulated run has no {prefix}1, {prefix}2 ... channels for output {output.name!r}",
            source=run.id,
            field=f"output '{output.name}'",
            expected="one of " + ", ".join(run.names),
        )
    return names


def contact_phases(values: np.ndarray, threshold: float) -> int:
    """Number of separate intervals in which ``values`` exceed ``threshold``."""
    above = np.asarray(values) > threshold
    if not above.any():
        return 0
    return int(above[0]) + int(np.count_nonzero(above[1:] & ~above[:-1]))


def evaluate(run, outputs: list[Output]) -> dict[str, float]:
    """The output columns of one simulated run (SI units).

    Raises
    ------
    ReductionError
        When the run lacks a channel an output needs.
    """
    out: dict[str, float] = {}
    for o in outputs:
        f = o.feature
        if f == "peak_acceleration":
            if o.channel is not None:
                out[o.name] = float(np.max(np.abs(_channel(run, o.channel, o))))
            else:
                axes = [f"accel_{o.body}_{d}" for d in "xyz" if f"accel_{o.body}_{d}" in run]
                if not axes:
                    raise ReductionError(
                        f"simulated run has no accel_{o.body}_x/y/z channel for output {o.name!r}",
                        source=run.id,
                        field=f"output '{o.name}'",
                        expected="one of " + ", ".join(run.names),
                    )
                mag = np.sqrt(sum(_channel(run, a, o) ** 2 for a in axes))
                out[o.name] = float(mag.max())
        elif f == "stroke":
            out[o.name] = float(np.max(_channel(run, o.channel or "stroke", o)))
        elif f == "peak_pressure":
            for name in _numbered(run, "P", o):
                out[f"{o.name}.{name}"] = float(np.max(_channel(run, name, o)))
        elif f == "max_tendon_force":
            out[o.name] = float(max(np.max(_channel(run, n, o)) for n in _numbered(run, "F", o)))
        elif f == "bounce_count":
            v = _channel(run, o.channel or "stroke", o)
            thr = o.threshold if o.threshold is not None else 0.02 * float(np.max(v))
            out[o.name] = float(max(contact_phases(v, thr) - 1, 0)) if thr > 0 else 0.0
        elif f == "final_position":
            names = (
                list(o.channels) if o.channels else [f"disp_{o.body}_{d}" for d in "xyz" if f"disp_{o.body}_{d}" in run]
            )
            if not names:
                raise ReductionError(
                    f"simulated run has no disp_{o.body}_x/y/z channel for output {o.name!r}",
                    source=run.id,
                    field=f"output '{o.name}'",
                    expected="one of " + ", ".join(run.names),
                )
            moved = 0.0
            for name in names:
                v = _channel(run, name, o)
                suffix = name.rsplit("_", 1)[-1] if not o.channels else name
                out[f"{o.name}.{suffix}"] = float(v[-1])
                moved += float(v[-1] - v[0]) ** 2
            out[f"{o.name}.distance"] = moved**0.5
        elif f == "peak":
            out[o.name] = float(np.max(_channel(run, o.channel, o)))
        elif f == "min":
            out[o.name] = float(np.min(_channel(run, o.channel, o)))
        elif f == "final":
            out[o.name] = float(_channel(run, o.channel, o)[-1])
        elif f == "scalar":
            if o.scalar not in run.scalars:
                raise ReductionError(
                    f"simulated run has no scalar {o.scalar!r} for output {o.name!r}",
                    source=run.id,
                    field=f"output '{o.name}'",
                    expected="one of " + (", ".join(run.scalars) or "(no scalars)"),
                )
            out[o.name] = float(run.scalars[o.scalar].value)
    return out


def column_output(outputs: list[Output], column: str) -> Output | None:
    """The output a result column belongs to."""
    for o in outputs:
        if column == o.name or column.startswith(o.name + "."):
            return o
    return None
