"""Random rock fields on the landing ground.

A rock field is drawn anew for every sample of a sweep from that sample's seed,
so the same seed always gives the same rocks, on any executor.  The field is a
list of rocks ``{"x": ..., "y": ..., "radius": ...}`` [m] with positions in the
plane of the ground (x down the slope of an inclined ground, y across it,
origin at the nominal impact point).  Whether a rock is a sphere resting on the
ground or a buried hemisphere is the simulator's business; the sweep only
draws where rocks are and how big.

Two ways to say how many rocks of which size:

``model = "density"`` (default)
    ``density`` rocks per square metre, diameters from a distribution
    (``diameter = {distribution = "lognormal", median = 0.2, sigma = 0.5}``)
    truncated to [``min_diameter``, ``max_diameter``].

``model = "golombek-rapp"``
    The rock size-frequency model fitted to the Viking and Pathfinder landing
    sites (Golombek and Rapp 1997, J. Geophys. Res. 102(E2) 4117-4129): the
    fraction of the ground covered by rocks of diameter D or larger is
    ``F_k(D) = k exp(-q D)`` with ``q = 1.79 + 0.152 / k`` [1/m], where the
    rock abundance ``k`` is the fraction covered by rocks of all sizes (about
    0.07 at typical Mars sites, 0.2 at the Pathfinder site's rockiest parts).
    Differentiating, the number of rocks per square metre per unit diameter is
    ``n(D) = 4 k q exp(-q D) / (pi D^2)``; the count in
    [``min_diameter``, ``max_diameter``] and the diameter distribution follow
    from it.

The number of rocks in the ``area`` patch is Poisson distributed and their
positions are uniform over the patch (rocks may overlap: a field of independent
rocks, as the size-frequency models assume).
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..errors import ParameterError
from .distributions import LogNormal, Normal, TruncatedNormal, Uniform

_Continuous = Annotated[Uniform | Normal | TruncatedNormal | LogNormal, Field(discriminator="distribution")]
_Bounded = Annotated[Uniform | TruncatedNormal, Field(discriminator="distribution")]

#: Seed-sequence spawn key of the rock stream of a sample (the simulator gets
#: the sample seed itself; rocks use an independent child stream of it).
ROCK_STREAM = 1

#: A rock field with more rocks than this is refused (a typing slip in the
#: density, not a landing site).
MAX_ROCKS = 20_000


def golombek_rapp_q(k: float) -> float:
    """Exponent q(k) = 1.79 + 0.152 / k [1/m] of the Golombek-Rapp model."""
    return 1.79 + 0.152 / k


class RockField(BaseModel):
    """The ``[rocks]`` table of a sweep spec (lengths in ``unit``, default m).

    ``density`` [1/m^2] (model "density") and ``abundance`` [-] (model
    "golombek-rapp") may be a number or a distribution table; a distribution
    makes them a varied input of the sweep named ``rocks.density`` or
    ``rocks.abundance``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    model: str = Field(default="density", pattern="^(density|golombek-rapp)$")
    #: Override name the rock list is passed to the simulator as.
    override: str = Field(default="config.surfaces.ground.rocks", min_length=1)
    unit: str = "m"
    area: tuple[float, float] = (10.0, 10.0)
    center: tuple[float, float] = (0.0, 0.0)
    density: float | _Continuous | None = None
    abundance: float | _Bounded | None = None
    diameter: _Continuous | None = None
    min_diameter: float = Field(default=0.1, gt=0)
    max_diameter: float = Field(default=2.0, gt=0)

    @model_validator(mode="after")
    def _check(self):
        if not all(a > 0 and math.isfinite(a) for a in self.area):
            raise ValueError(f"area {list(self.area)} must be two positive lengths")
        if not self.max_diameter > self.min_diameter:
            raise ValueError(f"max_diameter ({self.max_diameter}) must exceed min_diameter ({self.min_diameter})")
        if self.model == "density":
            if self.density is None or self.diameter is None:
                raise ValueError('model "density" needs density [rocks/m^2] and a diameter distribution')
            if self.abundance is not None:
                raise ValueError('abundance belongs to model "golombek-rapp", not "density"')
            if isinstance(self.density, float) and self.density < 0:
                raise ValueError("density must not be negative")
        else:
            if self.abundance is None:
                raise ValueError('model "golombek-rapp" needs the rock abundance k (0 < k < 1)')
            if self.density is not None or self.diameter is not None:
                raise ValueError('model "golombek-rapp" derives density and diameters from abundance')
            if isinstance(self.abundance, float) and not 0 < self.abundance < 1:
                raise ValueError("abundance must be between 0 and 1")
        return self

    # --- varied inputs ------------------------------------------------
    def varied(self) -> dict:
        """The rock parameters given as distributions, by input name."""
        out = {}
        for key in ("density", "abundance"):
            v = getattr(self, key)
            if v is not None and not isinstance(v, float):
                out[f"rocks.{key}"] = v
        return out

    # --- drawing ------------------------------------------------------
    def _scale(self) -> float:
        from ..units import to_si

        return float(to_si([1.0], self.unit, "displacement")[0][0])

    def generate(self, seed: int, values: dict | None = None) -> list[dict]:
        """Draw the rocks of one sample.

        Parameters
        ----------
        seed : int
            The sample seed; the rocks use the child stream ``ROCK_STREAM`` of it.
        values : dict, optional
            Values of the varied rock parameters (``rocks.density`` [1/m^2],
            ``rocks.abundance`` [-]) for this sample.

        Returns
        -------
        list of dict
            ``{"x", "y", "radius"}`` [m] per rock.
        """
        values = values or {}
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(ROCK_STREAM,)))
        s = self._scale()
        dmin, dmax = self.min_diameter * s, self.max_diameter * s
        area = self.area[0] * self.area[1] * s * s
        if self.model == "density":
            density = float(values.get("rocks.density", self.density))
            if not (math.isfinite(density) and density >= 0):
                raise ParameterError(
                    f"rock density {density} is not a non-negative number",
                    field="parameter 'rocks.density'",
                    expected="rocks per square metre >= 0",
                )
            mean_count = density * area
            # inverse-CDF sampling of the diameter distribution truncated to [dmin, dmax]
            dist = self.diameter._frozen()
            c_lo, c_hi = dist.cdf(dmin / s), dist.cdf(dmax / s)
            if not c_hi > c_lo:
                raise ParameterError(
                    "the diameter distribution has no probability between min_diameter and max_diameter",
                    field="key 'rocks.diameter'",
                    expected="a distribution overlapping [min_diameter, max_diameter]",
                )

            def draw(n):
                return dist.ppf(c_lo + (c_hi - c_lo) * rng.random(n)) * s
        else:
            k = float(values.get("rocks.abundance", self.abundance))
            if not 0 < k < 1:
                raise ParameterError(
                    f"rock abundance {k} is outside (0, 1)", field="parameter 'rocks.abundance'", expected="0 < k < 1"
                )
            d, cdf, per_m2 = _golombek_rapp_table(k, dmin, dmax)
            mean_count = per_m2 * area

            def draw(n):
                return np.interp(rng.random(n), cdf, d)

        if mean_count > MAX_ROCKS:
            raise ParameterError(
                f"the rock field would hold about {mean_count:.0f} rocks",
                field="key 'rocks'",
                expected=f"at most {MAX_ROCKS} rocks in the area",
            )
        n = int(rng.poisson(mean_count))
        diam = draw(n)
        x = (self.center[0] + (rng.random(n) - 0.5) * self.area[0]) * s
        y = (self.center[1] + (rng.random(n) - 0.5) * self.area[1]) * s
        return [{"x": float(a), "y": float(b), "radius": float(0.5 * dd)} for a, b, dd in zip(x, y, diam)]


def _golombek_rapp_table(k: float, dmin: float, dmax: float, n: int = 2049):
    """Diameters, their cumulative distribution and the number of rocks per m^2
    with diameter in [dmin, dmax] [m] for abundance k."""
    from scipy.integrate import cumulative_trapezoid

    q = golombek_rapp_q(k)
    d = np.geomspace(dmin, dmax, n)
    pdf = 4.0 * k * q * np.exp(-q * d) / (math.pi * d * d)
    cum = cumulative_trapezoid(pdf, d, initial=0.0)
    return d, cum / cum[-1], float(cum[-1])


def summarize(rocks: list[dict]) -> dict[str, float]:
    """Count and largest radius [m] of a rock field, kept with the sample's results."""
    if not rocks:
        return {"rocks.count": 0.0, "rocks.max_radius": 0.0}
    r = np.array([rk["radius"] for rk in rocks])
    return {"rocks.count": float(r.size), "rocks.max_radius": float(r.max())}
