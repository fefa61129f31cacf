"""A candidate effect: a named group of parameters that are off in the current model."""

from __future__ import annotations

import dataclasses
import math

from ..errors import ParameterError
from .parameters import FitParameter


@dataclasses.dataclass(frozen=True)
class EffectCandidate:
    """An effect the model lacks, as extra parameters of the same prediction.

    Parameters
    ----------
    name : str
        Library effect name (``"heat_loss"``).
    parameters : list of FitParameter
        Its parameters.  Each must have an ``off_value`` (the value at which the
        effect vanishes; default its ``value``) inside its bounds; the
        prediction at the off values must equal the model without the effect.
    description : str
        Optional one line for reports (default: the signature table).
    kind : str
        ``"physics"`` (an effect of the model) or ``"instrument"`` (a sensor term: lag, offset),
        screened apart so that a verdict tells the instrument from the physics.
    """

    name: str
    parameters: list[FitParameter]
    description: str = ""
    kind: str = "physics"

    def __post_init__(self):
        if not self.parameters:
            raise ParameterError("an effect candidate needs at least one parameter", field=f"effect '{self.name}'")
        fixed = []
        for p in self.parameters:
            off = p.value if p.off_value is None else p.off_value
            if isinstance(off, dict) or p.per_run:
                raise ParameterError("an effect parameter must be shared by all runs", field=f"parameter '{p.name}'")
            lo, hi = p.bounds
            if not (math.isfinite(off) and lo <= off <= hi):
                raise ParameterError(
                    f"off value {off!r} outside the bounds",
                    field=f"parameter '{p.name}'",
                    expected=f"{lo:g} <= off value <= {hi:g}",
                )
            fixed.append(p.replace(value=float(off), off_value=float(off)))
        object.__setattr__(self, "parameters", fixed)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def direction(self, p: FitParameter) -> int:
        """+1 when only values above the off value are admissible, -1 below, 0 both."""
        lo, hi = p.bounds
        off = p.off_value
        tol = 1e-12 * max(1.0, abs(off))
        if off - lo <= tol:
            return +1
        if hi - off <= tol:
            return -1
        return 0

    def off_parameters(self, free: bool = False) -> list[FitParameter]:
        return [p.replace(value=p.off_value, free=free) for p in self.parameters]
