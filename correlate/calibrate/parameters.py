"""Parameters of a calibration: what may move, within which bounds, on which scale.

A :class:`FitParameter` is one physical parameter of the model (a vent
discharge area, a heat-transfer coefficient) or of a test configuration (an
inflation pressure, an impact speed).  It is either free or fixed, and either
shared by every run of the fit or given one value per run (``per_run``).  A
per-run parameter becomes one entry of the parameter vector per run, named
``"name[run_id]"``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence

from ..errors import ParameterError


def per_run_key(name: str, run_id: str) -> str:
    """Name of the vector entry of a per-run parameter for one run."""
    return f"{name}[{run_id}]"


@dataclasses.dataclass(frozen=True)
class FitParameter:
    """One parameter of a fit.

    Parameters
    ----------
    name : str
        Name in the simulator's flat parameter namespace (``"vent_cda"``,
        ``"heat_loss.h"``).
    value : float or mapping of run id to float
        Starting value (SI unit); a mapping for a per-run parameter whose runs
        start at different values.
    bounds : (float, float)
        Admissible range (``-inf``/``inf`` allowed).  The value must lie inside.
    scale : float, optional
        Typical size of a meaningful change [unit of the parameter]; sets the
        optimiser's ``x_scale`` and the finite-difference step.  Default: 10 %
        of ``|value|``, or 1 when the value is 0 and the bounds are infinite.
    free : bool
        Fitted when True, held at ``value`` when False.
    per_run : bool
        One value per run (a configuration parameter such as an inflation
        pressure) instead of one shared value.
    unit : str
        SI unit, for reports.
    off_value : float, optional
        Value at which the parameter's effect vanishes (candidate effects).
    description : str
        One line for reports.
    """

    name: str
    value: float | Mapping[str, float]
    bounds: tuple[float, float] = (-math.inf, math.inf)
    scale: float | None = None
    free: bool = True
    per_run: bool = False
    unit: str = ""
    off_value: float | None = None
    description: str = ""

    def __post_init__(self):
        lo, hi = (float(b) for b in self.bounds)
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise ParameterError(
                f"bounds {self.bounds!r} are not an interval",
                field=f"parameter '{self.name}'",
                expected="lower bound < upper bound",
            )
        object.__setattr__(self, "bounds", (lo, hi))
        if isinstance(self.value, Mapping):
            if not self.per_run:
                raise ParameterError(
                    "a value per run was given for a shared parameter",
                    field=f"parameter '{self.name}'",
                    expected="a single number, or per_run=True",
                )
            values = {str(k): float(v) for k, v in self.value.items()}
            object.__setattr__(self, "value", values)
        else:
            values = {"": float(self.value)}
            object.__setattr__(self, "value", float(self.value))
        for rid, v in values.items():
            where = f"parameter '{self.name}'" + (f" of run {rid!r}" if rid else "")
            if not math.isfinite(v):
                raise ParameterError(f"value {v!r} is not a finite number", field=where)
            if not lo <= v <= hi:
                raise ParameterError(
                    f"value {v:g} {self.unit} is outside its bounds", field=where, expected=f"{lo:g} <= value <= {hi:g}"
                )
        if self.scale is None:
            typical = max(abs(v) for v in values.values())
            if typical > 0:
                scale = 0.1 * typical
            elif math.isfinite(hi - lo):
                scale = 0.01 * (hi - lo)
            else:
                scale = 1.0
            object.__setattr__(self, "scale", scale)
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ParameterError(f"scale {self.scale!r} is not a positive number", field=f"parameter '{self.name}'")
        object.__setattr__(self, "scale", float(self.scale))

    def value_for(self, run_id: str) -> float:
        """Starting value for one run."""
        if isinstance(self.value, Mapping):
            try:
                return self.value[run_id]
            except KeyError:
                raise ParameterError(
                    f"no starting value for run {run_id!r}",
                    field=f"parameter '{self.name}'",
                    expected="a value for every run of the fit",
                ) from None
        return float(self.value)

    def replace(self, **changes) -> FitParameter:
        return dataclasses.replace(self, **changes)


@dataclasses.dataclass(frozen=True)
class VectorEntry:
    """One entry of the optimiser's vector: a shared parameter or one run of a per-run one."""

    key: str
    parameter: FitParameter
    run_id: str | None  # None for a shared parameter
    value: float

    @property
    def name(self) -> str:
        return self.parameter.name


class ParameterSet:
    """The parameters of a fit, expanded over the runs into a vector of free entries.

    Parameters
    ----------
    parameters : sequence of FitParameter
    run_ids : sequence of str
        Runs of the fit (per-run parameters get one entry each).
    """

    def __init__(self, parameters: Sequence[FitParameter], run_ids: Sequence[str]):
        seen = set()
        for p in parameters:
            if p.name in seen:
                raise ParameterError(
                    "parameter given twice", field=f"parameter '{p.name}'", expected="each parameter once"
                )
            seen.add(p.name)
        self.parameters = list(parameters)
        self.run_ids = list(run_ids)
        entries = []
        for p in self.parameters:
            if p.per_run:
                for rid in self.run_ids:
                    entries.append(VectorEntry(per_run_key(p.name, rid), p, rid, p.value_for(rid)))
            else:
                entries.append(VectorEntry(p.name, p, None, float(p.value)))
        self.entries = entries
        self.free = [e for e in entries if e.parameter.free]

    # --- the free vector ----------------------------------------------------
    @property
    def keys(self) -> list[str]:
        return [e.key for e in self.free]

    @property
    def x0(self):
        import numpy as np

        return np.array([e.value for e in self.free], dtype=float)

    @property
    def lower(self):
        import numpy as np

        return np.array([e.parameter.bounds[0] for e in self.free], dtype=float)

    @property
    def upper(self):
        import numpy as np

        return np.array([e.parameter.bounds[1] for e in self.free], dtype=float)

    @property
    def scales(self):
        import numpy as np

        return np.array([e.parameter.scale for e in self.free], dtype=float)

    def full_values(self, x=None) -> dict[str, float]:
        """Every entry (free and fixed) as ``{key: value}`` for a free vector ``x``."""
        values = {e.key: e.value for e in self.entries}
        if x is not None:
            for e, v in zip(self.free, x):
                values[e.key] = float(v)
        return values

    def for_run(self, run_id: str, values: Mapping[str, float]) -> dict[str, float]:
        """The plain ``{name: value}`` a simulator needs for one run."""
        out = {}
        for p in self.parameters:
            key = per_run_key(p.name, run_id) if p.per_run else p.name
            out[p.name] = float(values[key])
        return out

    def runs_affected(self, key: str) -> list[str]:
        """Runs whose prediction depends on vector entry ``key``."""
        for e in self.entries:
            if e.key == key:
                return self.run_ids if e.run_id is None else [e.run_id]
        raise KeyError(key)

    def check(self, values: Mapping[str, float]) -> None:
        """Raise ParameterError when a value lies outside its bounds."""
        for e in self.entries:
            v = values[e.key]
            lo, hi = e.parameter.bounds
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ParameterError(
                    f"value {v:g} {e.parameter.unit} is outside its bounds",
                    field=f"parameter '{e.key}'",
                    expected=f"{lo:g} <= value <= {hi:g}",
                )


def merge_parameters(base: Iterable[FitParameter], extra: Iterable[FitParameter]) -> list[FitParameter]:
    """``base`` with the parameters of ``extra`` added or replacing those of the same name."""
    out = {p.name: p for p in base}
    for p in extra:
        out[p.name] = p
    return list(out.values())
