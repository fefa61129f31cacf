"""Models: explicit, named, immutable sets of effects with parameters.

An :class:`Effect` is a piece of physics beyond the core equations (gas network,
contact geometry, rigid bodies, tendons).  It owns its :class:`Parameter`
objects, states its equation in its docstring, names its ``source`` and adds
terms to the mass, energy, volume and force balances through numba-compiled
hooks that read and write the shared workspace ``S`` (never another effect).
The protocol is documented in docs/simulator.md; :mod:`correlate.sim.effects`
holds the built-in library.

A :class:`Model` is a tuple of (effect, parameter values).  ``with_effect``,
``without_effect`` and ``with_params`` return new models; ``parameters()``
lists every parameter (``"effect.param"``) with unit, bounds, scale and the
*off value* at which the effect reproduces the model without it exactly.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from ..errors import ParameterError


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter of an effect (or of a configuration).

    Parameters
    ----------
    name : str
        Short name, unique within its effect.
    unit : str
        Unit of the value ("W/m^2/K", "-", "m^2" ...), SI.
    default : float
        Value used when the effect is added without this parameter.
    bounds : (float, float)
        Physically admissible range (inclusive); values outside raise ParameterError.
    off_value : float or None
        Value at which the effect does nothing (the model without the effect is
        reproduced exactly); None for parameters that shape an effect but
        cannot switch it off.
    scale : {"linear", "log"}
        How calibration should step it.
    description : str
    """

    name: str
    unit: str
    default: float
    bounds: tuple[float, float]
    off_value: float | None = None
    scale: str = "linear"
    description: str = ""

    def check(self, value: float, where: str) -> float:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParameterError(
                f"value {value!r} is not a number",
                source=where,
                field=f"parameter '{self.name}'",
                expected=f"a number in {self.unit}",
            ) from None
        lo, hi = self.bounds
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ParameterError(
                f"value {v!r} is outside its bounds",
                source=where,
                field=f"parameter '{self.name}'",
                expected=f"{lo} <= value <= {hi} [{self.unit}]",
            )
        return v


class Effect:
    """Base class of effects.  Subclasses set the class attributes below.

    Attributes
    ----------
    name : str
        Registry name ("heat_loss").
    source : str
        Where the physics comes from (seed section or literature).
    equation : str
        The term added, in one line.
    parameters : tuple of Parameter
    geometry, gas, forces : numba function or None
        Hooks with the fixed signature ``hook(t, y, dy, K, S, P, po, so)``:
        ``P[po + i]`` is the value of ``parameters[i]``; ``y[so:]``/``dy[so:]``
        are the effect's own states (if ``n_states`` > 0).  ``geometry`` runs
        after the contact geometry (may set the compliance ``S.C``, tendon
        stiffness and damping factors), ``gas`` after the pressures are known
        (may add ``S.mdot``/``S.edot``, discharge factors, the pressure the
        forces use ``S.pf``), ``forces`` after the core forces (may call
        :func:`correlate.sim.kernel.apply_force`).
    """

    name: ClassVar[str] = ""
    source: ClassVar[str] = ""
    equation: ClassVar[str] = ""
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    geometry: ClassVar[Any] = None
    gas: ClassVar[Any] = None
    forces: ClassVar[Any] = None

    @classmethod
    def n_states(cls, kd) -> int:
        """Number of extra states for the assembled kernel data ``kd``."""
        return 0

    @classmethod
    def initial_states(cls, kd, values: np.ndarray, y0: np.ndarray) -> np.ndarray:
        return np.zeros(cls.n_states(kd))

    @classmethod
    def state_atol(cls, kd, y0: np.ndarray) -> np.ndarray:
        return np.full(cls.n_states(kd), 1e-6)

    @classmethod
    def cannot_act(cls, config) -> str | None:
        """Why the effect cannot act in ``config`` (a validated Config), or None when it can.

        The diagnosis leaves out a candidate that cannot act in any run's
        configuration (a fold resistance without a deploying bag): its probe
        would cost simulations and could only score zero.
        """
        return None

    @classmethod
    def hooks(cls) -> dict[str, Any]:
        return {ph: getattr(cls, ph) for ph in ("geometry", "gas", "forces") if getattr(cls, ph) is not None}

    @classmethod
    def parameter(cls, name: str) -> Parameter:
        for p in cls.parameters:
            if p.name == name:
                return p
        raise ParameterError(
            f"effect {cls.name!r} has no parameter {name!r}",
            source=cls.name,
            field=f"parameter '{cls.name}.{name}'",
            expected="one of " + ", ".join(p.name for p in cls.parameters),
        )


#: name -> Effect subclass (built-ins register on import of correlate.sim.effects)
EFFECTS: dict[str, type[Effect]] = {}
#: built-in effect classes in the fixed library order of the shared kernel
BUILTIN_ORDER: list[type[Effect]] = []


def register_effect(cls: type[Effect], *, builtin: bool = False) -> type[Effect]:
    """Make an effect available by name (``Model.with_effect("name")``)."""
    if not cls.name or not cls.name.isidentifier():
        raise ParameterError(f"effect class {cls.__name__} needs an identifier 'name'", source=cls.__module__)
    names = [p.name for p in cls.parameters]
    if len(set(names)) != len(names):
        raise ParameterError(f"effect {cls.name!r} has two parameters of one name", source=cls.__module__)
    EFFECTS[cls.name] = cls
    if builtin and cls not in BUILTIN_ORDER:
        BUILTIN_ORDER.append(cls)
    return cls


def _resolve(effect) -> type[Effect]:
    from . import effects as _builtin  # noqa: F401  (registers the library)

    if isinstance(effect, str):
        if effect not in EFFECTS:
            raise ParameterError(
                f"no effect named {effect!r}", source="model", expected="one of " + ", ".join(sorted(EFFECTS))
            )
        return EFFECTS[effect]
    if isinstance(effect, type) and issubclass(effect, Effect):
        return effect
    if isinstance(effect, Effect):
        return type(effect)
    raise ParameterError(f"{effect!r} is not an effect", source="model", expected="an effect name or Effect class")


@dataclasses.dataclass(frozen=True)
class Model:
    """An immutable, named set of effects with parameter values.

    Build with :meth:`named` or ``Model("mine").with_effect("heat_loss", h=15)``.
    """

    name: str = "core"
    effects: tuple[tuple[type[Effect], tuple[float, ...]], ...] = ()
    description: str = ""

    # --- construction -------------------------------------------------
    @classmethod
    def named(cls, name: str) -> Model:
        """A named model: ``"pathfinder-baseline"``, ``"afrl-baseline"``, ``"core"`` ..."""
        from .effects import NAMED_MODELS

        if name not in NAMED_MODELS:
            raise ParameterError(
                f"no model named {name!r}", source="model", expected="one of " + ", ".join(NAMED_MODELS)
            )
        desc, items = NAMED_MODELS[name]
        m = cls(name, (), desc)
        for eff, params in items:
            m = m.with_effect(eff, **params)
        return dataclasses.replace(m, name=name)

    def _index(self, name: str) -> int | None:
        for i, (cls, _) in enumerate(self.effects):
            if cls.name == name:
                return i
        return None

    def has(self, name: str) -> bool:
        return self._index(name) is not None

    def with_effect(self, effect, **params) -> Model:
        """A model with ``effect`` added (or replaced), parameters at their defaults unless given."""
        cls = _resolve(effect)
        for key in params:
            cls.parameter(key)
        values = tuple(p.check(params.get(p.name, p.default), f"effect {cls.name!r}") for p in cls.parameters)
        items = [e for e in self.effects if e[0].name != cls.name]
        idx = self._index(cls.name)
        if idx is None:
            items.append((cls, values))
        else:
            items.insert(idx, (cls, values))
        return dataclasses.replace(self, name=self._derived_name(), effects=tuple(items))

    def without_effect(self, name: str) -> Model:
        if self._index(name) is None:
            raise ParameterError(
                f"model {self.name!r} has no effect {name!r}",
                source="model",
                expected="one of " + ", ".join(c.name for c, _ in self.effects),
            )
        return dataclasses.replace(
            self, name=self._derived_name(), effects=tuple(e for e in self.effects if e[0].name != name)
        )

    def with_params(self, **values) -> Model:
        """Set ``"effect.param"`` values (keyword form: ``with_params(**{"heat_loss.h": 12})``)."""
        items = list(self.effects)
        for key, v in values.items():
            eff, _, pname = key.partition(".")
            idx = self._index(eff)
            if idx is None:
                raise ParameterError(
                    f"model {self.name!r} has no effect {eff!r}",
                    source="model",
                    field=f"parameter '{key}'",
                    expected="one of " + ", ".join(c.name for c, _ in self.effects),
                )
            cls, vals = items[idx]
            p = cls.parameter(pname)
            vals = list(vals)
            vals[cls.parameters.index(p)] = p.check(v, f"effect {eff!r}")
            items[idx] = (cls, tuple(vals))
        return dataclasses.replace(self, effects=tuple(items))

    def _derived_name(self) -> str:
        return self.name if self.name.endswith("*") else self.name + "*"

    # --- inspection -----------------------------------------------------
    def value(self, key: str) -> float:
        eff, _, pname = key.partition(".")
        idx = self._index(eff)
        if idx is None:
            raise ParameterError(f"model has no effect {eff!r}", source="model", field=f"parameter '{key}'")
        cls, vals = self.effects[idx]
        return vals[cls.parameters.index(cls.parameter(pname))]

    def parameters(self) -> list[dict[str, Any]]:
        """Every effect parameter: name ("effect.param"), unit, value, default, bounds,
        off_value, scale, description, source."""
        out = []
        for cls, vals in self.effects:
            for p, v in zip(cls.parameters, vals):
                out.append(
                    {
                        "name": f"{cls.name}.{p.name}",
                        "unit": p.unit,
                        "value": v,
                        "default": p.default,
                        "bounds": p.bounds,
                        "off_value": p.off_value,
                        "scale": p.scale,
                        "description": p.description,
                        "source": cls.source,
                    }
                )
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-able summary (stored in Run.meta)."""
        return {
            "name": self.name,
            "effects": {cls.name: dict(zip((p.name for p in cls.parameters), vals)) for cls, vals in self.effects},
        }

    def describe(self, print_it: bool = False) -> str:
        lines = [f"model {self.name!r}" + (f": {self.description}" if self.description else "")]
        lines.append(
            "core: uniform-pressure chambers (mass and energy states, ideal gas), compressible "
            "orifices and vents, inflators, spherical-lobe contact (cap, lens), rigid 6-DOF bodies, "
            "tension-only tendons"
        )
        if not self.effects:
            lines.append("effects: none")
        for cls, vals in self.effects:
            lines.append(f"- {cls.name}: {cls.equation}")
            lines.append(f"    source: {cls.source}")
            for p, v in zip(cls.parameters, vals):
                lines.append(
                    f"    {p.name} = {v:g} {p.unit}  (bounds {p.bounds[0]:g}..{p.bounds[1]:g}, "
                    f"off {p.off_value}, {p.scale}) {p.description}"
                )
        text = "\n".join(lines)
        if print_it:
            print(text)
        return text

    def __repr__(self) -> str:
        return f"Model({self.name!r}, effects=[{', '.join(c.name for c, _ in self.effects)}])"
