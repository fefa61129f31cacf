"""Measured parameters: configuration values that are also measurements.

A light gate measures the impact speed, a gauge the inflation pressure before
the drop, a scale the payload mass.  Such a value is a datum, not a free knob
(docs/diagnosis.md, "Measured parameters"): when calibration may move it, the
fit carries the prior ``((theta - m) / u)^2`` in its objective, and a fitted
value many ``u`` from its measurement (the *pull*) is reported as evidence that
the model absorbs a missing effect into it.

A campaign ties a measurement to a parameter in two ways (docs/formats.md):

- a run scalar with ``parameter = "config.impact.speed"`` (any unit of the
  parameter's quantity, converted to SI);
- a run override given with its uncertainty,
  ``"config.bags.bag.pressure" = { value = 1.1e5, uncertainty = 300 }`` [SI].

In the fit a prior is one more residual row, a
:class:`~correlate.calibrate.ScalarTarget` on the value the simulated run was
made with (``run.meta["parameters"]``), so that calibration, its uncertainty
and the diagnosis's score test all see it like any other measurement.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from .calibrate.targets import ScalarTarget
from .errors import CorrelateError, SchemaError, UnitError
from .sim.config import get_path
from .units import QUANTITY_SI, quantity_of_unit

#: Quantity of a configuration value, by the last part of its key path.
CONFIG_QUANTITIES = {
    "speed": "velocity",
    "impact_speed": "velocity",
    "pressure": "pressure",
    "bag_pressure": "pressure",
    "temperature": "temperature",
    "mass": "mass",
    "area": "area",
    "orifice_area": "area",
    "radius": "length",
    "height": "length",
    "cd": "dimensionless",
}

#: Pull (|fitted - measured| / uncertainty) above which a measured parameter is reported as moved.
PULL_LIMIT = 3.0


@dataclasses.dataclass(frozen=True)
class Prior:
    """A parameter of one run that is also measured.

    Attributes
    ----------
    run_id : str
    parameter : str
        Flat parameter name (``"config.impact.speed"``).
    value, sigma : float
        The measurement and its standard uncertainty [SI].
    source : str
        Where it comes from (``"light gate"``, ``"scalar 'impact_velocity'"``).
    unit : str
        SI unit, for reports.
    """

    run_id: str
    parameter: str
    value: float
    sigma: float
    source: str
    unit: str = ""

    def target(self) -> ScalarTarget:
        """The prior as a residual row of the fit: the parameter value the simulated run was made with."""
        name = self.parameter
        return ScalarTarget(
            self.run_id,
            f"prior:{name}",
            self.value,
            self.sigma,
            extract=lambda run: float(run.meta["parameters"][name]),
            unit=self.unit,
        )

    def pull(self, fitted: float) -> float:
        """(fitted - measured) / uncertainty."""
        return (fitted - self.value) / self.sigma


def config_quantity(parameter: str) -> str | None:
    """The quantity of a ``config.*`` parameter from its key path, or None when unknown."""
    return CONFIG_QUANTITIES.get(parameter.rsplit(".", 1)[-1])


def tied_scalar_prior(run_id: str, name: str, scalar, spec, *, manifest: Path, index: int) -> Prior:
    """The prior of a run scalar tied to a parameter (``[run.scalars] name = {..., parameter = ...}``).

    Raises
    ------
    UnitError
        When the scalar's unit does not measure the parameter's quantity.
    """
    param = spec.parameter
    field = f"key 'run.{index}.scalars.{name}.parameter'"
    want = config_quantity(param) if param.startswith("config.") else None
    have = scalar.quantity or quantity_of_unit(spec.unit)
    if want is not None and have != want:
        raise UnitError(
            f"scalar {name!r} in {spec.unit!r} ({have}) cannot measure {param!r} ({want})",
            source=manifest,
            field=field,
            expected=f"a unit of {want}, such as {QUANTITY_SI[want]}",
        )
    return Prior(
        run_id,
        param,
        float(scalar.value),
        float(scalar.uncertainty),
        spec.source or f"scalar {name!r}",
        QUANTITY_SI.get(have, ""),
    )


def check_parameter_exists(
    prior: Prior, raw_config: dict, overrides: dict, model, *, manifest: Path, field: str
) -> None:
    """Raise SchemaError when a measured parameter names nothing the run's model or configuration has."""
    name = prior.parameter
    if name in overrides:
        return
    if name.startswith("config."):
        try:
            v = get_path(raw_config, name[len("config.") :])
        except CorrelateError:
            v = None
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            return
        raise SchemaError(
            f"the measured parameter {name!r} is not a numeric value of run {prior.run_id!r}'s configuration",
            source=manifest,
            field=field,
            expected="a 'config.<key path>' the configuration has (docs/simulator.md), e.g. config.impact.speed",
        )
    effect = name.partition(".")[0]
    if model is None or not any(d["name"] == name for d in model.parameters()):
        raise SchemaError(
            f"the measured parameter {name!r} is not a parameter of the model"
            + ("" if model is None else f" {model.name!r} (effect {effect!r})"),
            source=manifest,
            field=field,
            expected="'config.<key path>' or '<effect>.<parameter>' of an effect the model has",
        )
