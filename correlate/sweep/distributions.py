"""Distributions of the varied inputs of a sweep, as spec models.

Every sampling method draws points in the unit hypercube (Monte Carlo, Latin
hypercube, Saltelli's Sobol sequence, Morris trajectories); each input maps its
unit coordinate ``u`` to a value through the inverse of its cumulative
distribution (``ppf``).  This keeps one code path for all methods and lets the
sensitivity analyses work on the unit coordinates the samplers produced.

Values are drawn in the unit the spec gives (``unit = "deg"``) and converted to
SI afterwards: an affine change of unit maps a random variable exactly, so the
conversion never distorts a distribution.

The distributions are frozen :mod:`scipy.stats` distributions; only the discrete
choice and the grid are written here.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

#: Unit coordinates are kept this far from 0 and 1 so that an unbounded
#: distribution never maps a (probability ~1e-16) draw of exactly 0 to -inf.
U_EPS = 1e-12


class _Dist(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    #: Unit of the numbers in this table; values are converted to SI.
    unit: str | None = None

    #: True for a distribution over a finite set of values (choice, grid).
    discrete: ClassVar[bool] = False

    def _frozen(self):  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def ppf(self, u) -> np.ndarray:
        """Values (in the spec's unit) at unit coordinates ``u`` in [0, 1]."""
        u = np.clip(np.asarray(u, dtype=float), U_EPS, 1.0 - U_EPS)
        return np.asarray(self._frozen().ppf(u), dtype=float)

    @property
    def bounded(self) -> bool:
        """True when the support is finite at both ends."""
        lo, hi = self._frozen().support()
        return bool(math.isfinite(lo) and math.isfinite(hi))

    def describe(self) -> str:
        fields = self.model_dump(exclude_none=True)
        return ", ".join(f"{k}={v}" for k, v in fields.items())


class Uniform(_Dist):
    """Uniform between ``low`` and ``high``."""

    distribution: Literal["uniform"]
    low: float
    high: float

    @model_validator(mode="after")
    def _check(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ValueError(f"high ({self.high}) must be greater than low ({self.low})")
        return self

    def _frozen(self):
        from scipy import stats

        return stats.uniform(loc=self.low, scale=self.high - self.low)


class Normal(_Dist):
    """Normal with ``mean`` and standard deviation ``std``."""

    distribution: Literal["normal"]
    mean: float
    std: float = Field(gt=0)

    def _frozen(self):
        from scipy import stats

        return stats.norm(loc=self.mean, scale=self.std)


class TruncatedNormal(_Dist):
    """Normal of ``mean`` and ``std`` restricted to [``low``, ``high``]
    (either bound may be omitted)."""

    distribution: Literal["truncated-normal"]
    mean: float
    std: float = Field(gt=0)
    low: float | None = None
    high: float | None = None

    @model_validator(mode="after")
    def _check(self):
        if self.low is None and self.high is None:
            raise ValueError("a truncated normal needs low, high or both")
        if self.low is not None and self.high is not None and not self.high > self.low:
            raise ValueError(f"high ({self.high}) must be greater than low ({self.low})")
        return self

    def _frozen(self):
        from scipy import stats

        a = -np.inf if self.low is None else (self.low - self.mean) / self.std
        b = np.inf if self.high is None else (self.high - self.mean) / self.std
        return stats.truncnorm(a, b, loc=self.mean, scale=self.std)


class LogNormal(_Dist):
    """Log-normal: ``ln(x)`` is normal with mean ``ln(median)`` and standard
    deviation ``sigma``."""

    distribution: Literal["lognormal"]
    median: float = Field(gt=0)
    sigma: float = Field(gt=0)

    def _frozen(self):
        from scipy import stats

        return stats.lognorm(s=self.sigma, scale=self.median)


class Choice(_Dist):
    """One of ``values`` (numbers or names), with optional ``weights``."""

    distribution: Literal["choice"]
    values: list[float] | list[str] = Field(min_length=1)
    weights: list[float] | None = None

    discrete: ClassVar[bool] = True

    @model_validator(mode="after")
    def _check(self):
        if self.weights is not None:
            if len(self.weights) != len(self.values):
                raise ValueError(f"{len(self.weights)} weights for {len(self.values)} values")
            if any((not math.isfinite(w)) or w < 0 for w in self.weights) or sum(self.weights) <= 0:
                raise ValueError("weights must be non-negative with a positive sum")
        if self.unit is not None and any(isinstance(v, str) for v in self.values):
            raise ValueError("a unit only applies to numeric values")
        return self

    @property
    def bounded(self) -> bool:
        return True

    def ppf(self, u):
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        w = np.ones(len(self.values)) if self.weights is None else np.asarray(self.weights, float)
        edges = np.cumsum(w) / w.sum()
        idx = np.minimum(np.searchsorted(edges, u, side="right"), len(self.values) - 1)
        return np.asarray(self.values, dtype=object if isinstance(self.values[0], str) else float)[idx]


class Grid(_Dist):
    """A full-factorial axis: every one of ``values`` (or ``num`` points from
    ``start`` to ``stop``) is combined with every point of the other grids."""

    distribution: Literal["grid"]
    values: list[float] | list[str] | None = None
    start: float | None = None
    stop: float | None = None
    num: int | None = Field(default=None, ge=1)

    discrete: ClassVar[bool] = True

    @model_validator(mode="after")
    def _check(self):
        ranged = (self.start, self.stop, self.num)
        if self.values is None and any(v is None for v in ranged):
            raise ValueError("a grid needs values = [...] or start, stop and num")
        if self.values is not None and any(v is not None for v in ranged):
            raise ValueError("give either values or start/stop/num, not both")
        if self.values is not None and len(self.values) == 0:
            raise ValueError("a grid needs at least one value")
        return self

    def points(self) -> np.ndarray:
        if self.values is not None:
            return np.asarray(self.values, dtype=object if isinstance(self.values[0], str) else float)
        return np.linspace(self.start, self.stop, self.num)

    @property
    def bounded(self) -> bool:
        return True

    def ppf(self, u):
        pts = self.points()
        idx = np.minimum((np.clip(np.asarray(u, float), 0, 1) * len(pts)).astype(int), len(pts) - 1)
        return pts[idx]


Distribution = Annotated[
    Uniform | Normal | TruncatedNormal | LogNormal | Choice | Grid, Field(discriminator="distribution")
]

#: The tags a spec may use, for error messages.
DISTRIBUTION_NAMES = ("uniform", "normal", "truncated-normal", "lognormal", "choice", "grid")
