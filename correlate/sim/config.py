"""The simulation configuration: a validated TOML schema.

A configuration file describes one test set-up: the gas, the ambient, rigid
bodies with their markers, airbags (lobes on a body, or an explicit chamber
volume, or a deploying bag), tendons, orifices, vents, inflators, surfaces
(ground, plates at any angle, inclines, rigid spheres), the impact, the end of
the simulation and the instrument channels.  See docs/simulator.md for the
reference of every key.  All values are SI (m, kg, s, Pa, K, N) unless a key
says otherwise (``angle_deg``).

Loading goes: TOML -> overrides applied (``config.<path>`` names) -> layout
generators expanded (:mod:`correlate.sim.layouts`) -> pydantic validation
(``extra="forbid"``) -> cross-checks.  Every failure is a
:class:`~correlate.errors.SchemaError` naming the file, the key path and what
was expected.
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from ..errors import ParameterError, SchemaError

Vec3 = tuple[float, float, float]

#: Built-in gases: cp, cv [J/kg/K].  Nitrogen as in the AFRL report Table II; air from
#: standard tables (cp 1005, cv 718).
GASES = {
    "nitrogen": (1038.0, 741.0),
    "air": (1005.0, 718.0),
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Gas(_Strict):
    """Ideal gas with constant specific heats: a built-in name or cp and cv (or R and gamma)."""

    name: str = "nitrogen"
    cp: float | None = Field(None, gt=0)
    cv: float | None = Field(None, gt=0)
    R: float | None = Field(None, gt=0)
    gamma: float | None = Field(None, gt=1)

    @model_validator(mode="after")
    def _props(self):
        self.properties()
        return self

    def properties(self) -> tuple[float, float, float, float]:
        """(cp, cv, R, gamma)."""
        if self.cp is not None and self.cv is not None:
            cp, cv = self.cp, self.cv
        elif self.R is not None and self.gamma is not None:
            cv = self.R / (self.gamma - 1.0)
            cp = cv + self.R
        elif self.name.lower() in GASES:
            cp, cv = GASES[self.name.lower()]
        else:
            raise ValueError(f"unknown gas {self.name!r}: give cp and cv, or R and gamma, or one of {', '.join(GASES)}")
        if not cp > cv:
            raise ValueError(f"cp ({cp}) must exceed cv ({cv})")
        return cp, cv, cp - cv, cp / cv


class Ambient(_Strict):
    pressure: float = Field(gt=0, description="ambient pressure [Pa]")
    temperature: float = Field(293.15, gt=0, description="ambient temperature [K]")


class Marker(_Strict):
    name: str
    position: Vec3  # body frame [m]


class Rotation(_Strict):
    axis: Vec3
    angle_deg: float

    @field_validator("axis")
    @classmethod
    def _nonzero(cls, v):
        if math.hypot(*v) == 0:
            raise ValueError("rotation axis must not be the zero vector")
        return v


class Body(_Strict):
    name: str
    mass: float = Field(gt=0)
    inertia: Vec3 | None = None  # principal moments [kg m^2] in the body frame
    position: Vec3 = (0.0, 0.0, 0.0)
    velocity: Vec3 = (0.0, 0.0, 0.0)
    attitude: tuple[float, float, float, float] | None = None  # quaternion w, x, y, z
    rotation: Rotation | None = None
    angular_velocity: Vec3 = (0.0, 0.0, 0.0)  # body frame [rad/s]
    motion: Literal["free", "fixed", "axis"] = "free"
    axis: Vec3 | None = None  # world direction for motion = "axis"
    markers: list[Marker] = []

    @model_validator(mode="after")
    def _check(self):
        if self.inertia is not None and min(self.inertia) <= 0:
            raise ValueError("inertia moments must be positive")
        if self.motion == "free" and self.inertia is None:
            raise ValueError("a free body needs its principal moments of inertia 'inertia'")
        if self.motion == "axis" and (self.axis is None or math.hypot(*self.axis) == 0):
            raise ValueError("motion = 'axis' needs a non-zero 'axis' direction")
        if self.attitude is not None and self.rotation is not None:
            raise ValueError("give either 'attitude' (quaternion) or 'rotation', not both")
        if self.attitude is not None and math.sqrt(sum(a * a for a in self.attitude)) == 0:
            raise ValueError("attitude quaternion must not be zero")
        return self


class Lobe(_Strict):
    name: str | None = None
    center: Vec3  # in the frame of the bag's body [m]
    radius: float = Field(gt=0)


class Fabric(_Strict):
    thickness: float = Field(gt=0, description="[m]")
    density: float = Field(gt=0, description="[kg/m^3]")
    E: float = Field(gt=0, description="Young's modulus [Pa]")
    nu: float = Field(0.3, ge=0, lt=0.5)


class Deploy(_Strict):
    """A bag that unfolds along an axis, held at the design depth by the fabric (tension-only tether of
    stiffness E t 2 pi r / depth).  ``shape = "prism"``: V = V_fold + A_f s with A_f = (V_design - V_fold) / depth;
    ``"dome"``: V = V_fold + (V_design - V_fold) xi (2 - xi), xi = s / depth (the front area dV/ds falls from
    2 A_f at the start to zero at the design depth, as the front of a pillow-shaped bag rounds out)."""

    base: str = "world"
    front: str
    axis: Vec3
    depth: float = Field(gt=0)
    volume_design: float = Field(gt=0)
    volume_folded: float = Field(gt=0)
    front_mass_fraction: float = Field(0.5, gt=0, le=1)
    damping: float = Field(0.0, ge=0, description="mass-weighted damping of the front [1/s]")
    tether_stiffness: float | None = Field(None, gt=0, description="[N/m]; default from the fabric")
    shape: Literal["prism", "dome"] = "prism"

    @model_validator(mode="after")
    def _check(self):
        if self.volume_folded >= self.volume_design:
            raise ValueError("volume_folded must be smaller than volume_design")
        return self


class Bag(_Strict):
    name: str
    number: int | None = Field(None, ge=1)  # P<number>, Tgas<number> channel numbering
    body: str | None = None  # body the lobes are attached to
    lobes: list[Lobe] = []
    volume: float | None = Field(None, gt=0)  # nominal chamber volume [m^3]
    wall_area: float | None = Field(None, gt=0)  # [m^2]
    pressure: float = Field(gt=0)  # initial absolute pressure [Pa]
    temperature: float = Field(gt=0)  # initial gas temperature [K]
    fabric: Fabric | None = None
    deploy: Deploy | None = None

    @model_validator(mode="after")
    def _check(self):
        if self.deploy is None:
            if self.volume is None and not self.lobes:
                raise ValueError("a bag needs lobes, an explicit 'volume' or a 'deploy' law")
            if self.lobes and self.body is None:
                raise ValueError("a bag with lobes needs the 'body' they are attached to")
            if self.volume is not None:
                for i, lobe in enumerate(self.lobes):
                    if 4.0 / 3.0 * math.pi * lobe.radius**3 > self.volume * (1 + 1e-9):
                        raise ValueError(
                            f"lobe {i} (radius {lobe.radius} m) is larger than the bag (volume {self.volume} m^3)"
                        )
        elif self.volume is not None:
            raise ValueError("a deploying bag takes its volume from 'deploy', not 'volume'")
        return self


class Tendon(_Strict):
    name: str
    number: int | None = Field(None, ge=1)  # F<number> channel numbering
    start: str  # "body.marker"
    end: str
    EA: float | None = Field(None, gt=0)  # axial stiffness [N]; k = EA / rest_length
    stiffness: float | None = Field(None, gt=0)  # [N/m]
    rest_length: float | None = Field(None, gt=0)  # [m]
    preload: float | None = Field(None, ge=0)  # initial tension [N]
    damping: float = Field(0.0, ge=0)  # [N s/m]

    @model_validator(mode="after")
    def _check(self):
        if (self.EA is None) == (self.stiffness is None):
            raise ValueError("give exactly one of 'EA' and 'stiffness'")
        if (self.rest_length is None) == (self.preload is None):
            raise ValueError("give exactly one of 'rest_length' and 'preload'")
        return self


class Orifice(_Strict):
    name: str
    between: tuple[str, str]
    area: float = Field(ge=0)
    cd: float = Field(0.6, gt=0, le=1)


class Vent(_Strict):
    name: str
    bag: str
    area: float = Field(ge=0)
    cd: float = Field(0.7, gt=0, le=1)
    open_pressure: float | None = Field(None, gt=0)  # absolute [Pa]
    open_time: float | None = None  # [s]
    ramp: float = Field(1e-3, ge=0)  # opening time [s]


class Inflator(_Strict):
    name: str
    bag: str
    time: list[float]
    mass_flow: list[float]  # [kg/s]
    temperature: list[float] | float  # gas temperature [K]

    @model_validator(mode="after")
    def _check(self):
        if len(self.time) < 2 or len(self.time) != len(self.mass_flow):
            raise ValueError("'time' and 'mass_flow' need the same length (at least 2)")
        if any(b <= a for a, b in zip(self.time, self.time[1:])):
            raise ValueError("'time' must be strictly increasing")
        if min(self.mass_flow) < 0:
            raise ValueError("'mass_flow' must not be negative")
        temps = self.temperature if isinstance(self.temperature, list) else [self.temperature]
        if isinstance(self.temperature, list) and len(self.temperature) != len(self.time):
            raise ValueError("'temperature' table needs one value per time")
        if min(temps) <= 0:
            raise ValueError("'temperature' must be positive [K]")
        return self


class Rock(BaseModel):
    """One rock of a rock field on a plane surface (lengths [m]).

    A rigid sphere of ``radius`` whose top stands ``height`` above the plane
    (default ``radius``: a hemisphere, centre on the plane; ``2 radius``: a
    whole sphere resting on it; less than ``radius``: a sphere buried
    deeper).  ``x``, ``y`` locate it in the plane from the surface's
    ``point``: x down the slope (``downhill_azimuth_deg`` on a level plane), y
    across it (``normal x downhill``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    x: float
    y: float
    radius: float = Field(gt=0)
    height: float | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _check(self):
        if self.height is not None and self.height > 2.0 * self.radius:
            raise ValueError(
                f"height {self.height} m exceeds the rock's diameter {2.0 * self.radius} m "
                "(a rock cannot float above the ground)"
            )
        return self

    @property
    def top(self) -> float:
        """Height of the rock's top above the plane [m]."""
        return self.radius if self.height is None else self.height


class Surface(_Strict):
    name: str
    kind: Literal["plane", "sphere"]
    body: str = "world"
    point: Vec3 = (0.0, 0.0, 0.0)  # body frame: a point of the plane, or the sphere centre
    normal: Vec3 | None = None  # plane normal (body frame), pointing toward the bags
    # a plane by its slope instead of its normal: tilted incline_deg from the body frame's x-y plane,
    # falling toward the direction at downhill_azimuth_deg from +x (about +z)
    incline_deg: float | None = Field(None, ge=0, lt=90)
    downhill_azimuth_deg: float = 0.0
    radius: float | None = Field(None, gt=0)  # sphere radius
    friction: float = Field(0.0, ge=0)  # Coulomb coefficient (used by the ground_friction effect)
    bags: list[str] | None = None  # bags whose lobes touch this surface (default: all)
    # skin wrapping the surface: beyond this penetration depth [m] the fabric (tension
    # wrap_stiffness [N/m]) carries the surface instead of letting it sink into the lobe
    wrap_depth: float | None = Field(None, gt=0)
    wrap_stiffness: float = Field(0.0, ge=0)
    # place the plane (moved along the body frame's z) so that the nearest lobe or rock is this far
    # from the bags at the start [m]: keeps an incline or a rock field from cutting into the bags
    clearance: float | None = Field(None, ge=0)
    rocks: list[Rock] = []  # rigid rocks on a plane (see Rock)
    max_rock_contacts: int = Field(16, ge=1, le=256)  # rocks one lobe may touch at once

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "plane":
            if self.normal is not None and self.incline_deg is not None:
                raise ValueError("give either 'normal' or 'incline_deg' for a plane, not both")
            if self.incline_deg is None and (self.normal is None or math.hypot(*self.normal) == 0):
                raise ValueError("a plane needs a non-zero 'normal' or an 'incline_deg'")
            if not math.isfinite(self.downhill_azimuth_deg):
                raise ValueError("downhill_azimuth_deg must be a finite angle [deg]")
        else:
            if self.radius is None:
                raise ValueError("a sphere needs a 'radius'")
            if self.incline_deg is not None or self.rocks or self.clearance is not None:
                raise ValueError("'incline_deg', 'rocks' and 'clearance' belong to a plane, not a sphere")
        if self.rocks and self.body != "world":
            raise ValueError("rocks lie on a plane of the fixed 'world' frame (surface body must be 'world')")
        return self

    def plane_frame(self):
        """(normal, downhill, across) unit vectors of a plane in its body frame.

        ``downhill`` is the steepest descent along the plane (the body frame's
        -z projected on it); on a level plane the direction at
        ``downhill_azimuth_deg``; ``across = normal x downhill``.
        """
        phi = math.radians(self.downhill_azimuth_deg)
        if self.incline_deg is not None:
            th = math.radians(self.incline_deg)
            n = (math.sin(th) * math.cos(phi), math.sin(th) * math.sin(phi), math.cos(th))
            d = (math.cos(th) * math.cos(phi), math.cos(th) * math.sin(phi), -math.sin(th))
        else:
            nn = math.sqrt(sum(c * c for c in self.normal))
            n = tuple(c / nn for c in self.normal)
            down = (-n[2] * n[0], -n[2] * n[1], -1.0 + n[2] * n[2])  # -z minus its normal part
            dl = math.sqrt(sum(c * c for c in down))
            if dl < 1e-9:  # level: the azimuth direction projected on the plane
                a = (math.cos(phi), math.sin(phi), 0.0)
                an = sum(x * y for x, y in zip(a, n))
                down = tuple(x - an * y for x, y in zip(a, n))
                dl = math.sqrt(sum(c * c for c in down))
            d = tuple(c / dl for c in down)
        c = (n[1] * d[2] - n[2] * d[1], n[2] * d[0] - n[0] * d[2], n[0] * d[1] - n[1] * d[0])
        return n, d, c


class Impact(_Strict):
    """Which body hits which bag through which surface (defines events and headline features)."""

    body: str  # the moving body whose impact/rebound velocity is reported
    surface: str  # the surface whose contact with the bag is the impact
    bag: str  # the impacted bag (stroke, "impacted bag" pressure)
    payload: str | None = None  # body the stroke is measured against (default: the bag's body)
    speed: float | None = Field(None, ge=0)  # sets the body's velocity along 'direction' [m/s]
    direction: Vec3 | None = None  # world direction of travel of 'body'
    # time [s] simulated before contact: 'body' starts that long before reaching its configured position
    # and velocity, in free fall (a drop test's pre-trigger record); the output starts at t = -lead
    lead: float = Field(0.0, ge=0, le=10.0)

    @model_validator(mode="after")
    def _check(self):
        if self.speed is not None and self.direction is None:
            raise ValueError("'speed' needs the 'direction' of travel")
        if self.direction is not None and math.hypot(*self.direction) == 0:
            raise ValueError("'direction' must not be the zero vector")
        return self


class End(_Strict):
    t_end: float = Field(gt=0)  # [s]
    rebound: bool = True  # stop when the rebound is complete (separation + post)
    post: float = Field(0.002, ge=0)  # time simulated after separation [s]


class Output(_Strict):
    sample_rate: float = Field(10000.0, gt=0)  # [Hz]
    # samples from a cubic through four rows per step (docs/simulator.md, "Cubic samples")
    cubic_samples: bool = False


ChannelKind = Literal[
    "specific_force",
    "velocity",
    "displacement",
    "pressure",
    "temperature",
    "volume",
    "gas_mass",
    "tendon_force",
    "surface_force",
    "stroke",
    "vent_mass_flow",
]


class OutChannel(_Strict):
    name: str
    kind: ChannelKind
    body: str | None = None
    bag: str | None = None
    tendon: str | None = None
    surface: str | None = None
    vent: str | None = None
    axis: Vec3 | None = None  # measuring direction; None = resultant magnitude
    frame: Literal["body", "world"] = "body"
    reference: Literal["absolute", "gauge"] = "absolute"


class Solver(_Strict):
    rtol: float = Field(1e-6, gt=0, lt=1)
    hmax: float | None = Field(None, gt=0)  # [s]; default: half the output interval... or 1 ms
    max_steps: int = Field(500_000, gt=0)
    max_wall_time: float = Field(30.0, gt=0)  # [s]
    # stiff phases switched to the Rosenbrock-W method (docs/simulator.md).  Off by default: where it
    # switches depends on the parameters, so outputs move at the tolerance's level in steps as a
    # parameter moves, which the diagnosis's finite-difference sensitivities pick up (on the blind
    # benchmark, 4 of 15 right in-library verdicts turned into ties or partials with it on)
    stiff: bool = False


class Contact(_Strict):
    bag_bag: bool = True  # lobe-lobe contact between lobes of different bags


class Config(_Strict):
    name: str
    description: str = ""
    gas: Gas = Gas()
    ambient: Ambient
    gravity: Vec3 = (0.0, 0.0, -9.80665)
    bodies: list[Body] = []
    bags: list[Bag]
    tendons: list[Tendon] = []
    orifices: list[Orifice] = []
    vents: list[Vent] = []
    inflators: list[Inflator] = []
    surfaces: list[Surface] = []
    impact: Impact | None = None
    end: End
    output: Output = Output()
    channels: list[OutChannel] = []
    solver: Solver = Solver()
    contact: Contact = Contact()
    layout: dict[str, Any] | None = None  # generator input (already expanded)
    source: str | None = None  # file it was read from
    _raw: dict | None = PrivateAttr(default=None)  # raw dict before overrides and expansion

    @model_validator(mode="after")
    def _references(self):
        """Names are unique per list and every reference names an existing entry."""
        _unique_names(self)
        bodies, markers = _body_names(self)
        bags = {b.name for b in self.bags}
        _check_bag_bodies(self, bodies)
        _check_tendon_markers(self, markers)
        _check_gas_network(self, bags)
        _check_surfaces(self, bodies, bags)
        _check_impact(self, bodies, bags)
        _check_channels(self, bodies, bags)
        return self

    # convenient look-ups
    def bag(self, name: str) -> Bag:
        return next(b for b in self.bags if b.name == name)

    def body(self, name: str) -> Body:
        return next(b for b in self.bodies if b.name == name)


def _unique_names(cfg: Config) -> None:
    for kind, items in (
        ("bodies", cfg.bodies),
        ("bags", cfg.bags),
        ("tendons", cfg.tendons),
        ("orifices", cfg.orifices),
        ("vents", cfg.vents),
        ("inflators", cfg.inflators),
        ("surfaces", cfg.surfaces),
        ("channels", cfg.channels),
    ):
        seen = set()
        for it in items:
            if it.name in seen:
                raise ValueError(f"{kind}: two entries named {it.name!r}")
            seen.add(it.name)


def _body_names(cfg: Config) -> tuple[set, dict]:
    """(body names with "world", marker names of each body)."""
    bodies = {"world"}
    markers = {}
    for b in cfg.bodies:
        if b.name == "world":
            raise ValueError("bodies: 'world' is reserved for the fixed frame")
        bodies.add(b.name)
        markers[b.name] = {m.name for m in b.markers}
    return bodies, markers


def _check_bag_bodies(cfg: Config, bodies: set) -> None:
    for b in cfg.bags:
        if b.body is not None and b.body not in bodies:
            raise ValueError(f"bags.{b.name}.body: no body named {b.body!r}")
        if b.deploy is not None:
            for key in ("base", "front"):
                if getattr(b.deploy, key) not in bodies:
                    raise ValueError(f"bags.{b.name}.deploy.{key}: no body named {getattr(b.deploy, key)!r}")


def _check_tendon_markers(cfg: Config, markers: dict) -> None:
    for t in cfg.tendons:
        for key in ("start", "end"):
            ref = getattr(t, key)
            body, _, mk = ref.partition(".")
            if body not in markers or mk not in markers[body]:
                raise ValueError(f"tendons.{t.name}.{key}: no marker {ref!r} (expected 'body.marker')")


def _check_gas_network(cfg: Config, bags: set) -> None:
    for o in cfg.orifices:
        for ref in o.between:
            if ref not in bags:
                raise ValueError(f"orifices.{o.name}.between: no bag named {ref!r}")
        if o.between[0] == o.between[1]:
            raise ValueError(f"orifices.{o.name}.between: an orifice joins two different bags")
    for v in (*cfg.vents, *cfg.inflators):
        if v.bag not in bags:
            raise ValueError(f"{v.name}.bag: no bag named {v.bag!r}")


def _check_surfaces(cfg: Config, bodies: set, bags: set) -> None:
    for s in cfg.surfaces:
        if s.body not in bodies:
            raise ValueError(f"surfaces.{s.name}.body: no body named {s.body!r}")
        for b in s.bags or ():
            if b not in bags:
                raise ValueError(f"surfaces.{s.name}.bags: no bag named {b!r}")


def _check_impact(cfg: Config, bodies: set, bags: set) -> None:
    imp = cfg.impact
    if imp is None:
        return
    if imp.body not in bodies:
        raise ValueError(f"impact.body: no body named {imp.body!r}")
    if imp.surface not in {s.name for s in cfg.surfaces}:
        raise ValueError(f"impact.surface: no surface named {imp.surface!r}")
    if imp.bag not in bags:
        raise ValueError(f"impact.bag: no bag named {imp.bag!r}")
    if imp.payload is not None and imp.payload not in bodies:
        raise ValueError(f"impact.payload: no body named {imp.payload!r}")


def _check_channels(cfg: Config, bodies: set, bags: set) -> None:
    tendons = {t.name for t in cfg.tendons}
    surfaces = {s.name for s in cfg.surfaces}
    vents = {v.name for v in cfg.vents}
    need_of_kind = {
        "specific_force": ("body", bodies),
        "velocity": ("body", bodies),
        "displacement": ("body", bodies),
        "pressure": ("bag", bags),
        "temperature": ("bag", bags),
        "volume": ("bag", bags),
        "gas_mass": ("bag", bags),
        "tendon_force": ("tendon", tendons),
        "surface_force": ("surface", surfaces),
        "vent_mass_flow": ("vent", vents),
    }
    for c in cfg.channels:
        need = need_of_kind.get(c.kind)
        if need is not None:
            key, names = need
            if getattr(c, key) not in names:
                raise ValueError(f"channels.{c.name}.{key}: {getattr(c, key)!r} is not a known {key}")
        if c.kind == "stroke" and cfg.impact is None:
            raise ValueError(f"channels.{c.name}: a stroke channel needs an [impact] table")


# --------------------------------------------------------------------------
# loading, overrides
# --------------------------------------------------------------------------


def _preset_dir():
    return resources.files("correlate") / "presets"


def list_presets() -> list[str]:
    """Names of the shipped configurations (``simulate(name)`` takes them)."""
    return [p["name"] for p in describe_presets()]


def describe_presets() -> list[dict[str, str]]:
    """The shipped configurations: name and one-line description."""
    out = []
    for entry in sorted(_preset_dir().iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            raw = tomllib.loads(entry.read_text(encoding="utf-8"))
            out.append({"name": entry.name[:-5], "description": str(raw.get("description", "")).strip()})
    return out


def read_raw(path_or_name) -> tuple[dict, str]:
    """``(raw TOML table, source name)`` of a configuration file, preset name or dict, before validation."""
    if isinstance(path_or_name, dict):
        return copy.deepcopy(path_or_name), str(path_or_name.get("name", "<dict>"))
    text_source = str(path_or_name)
    p = Path(text_source)
    if p.suffix.lower() == ".toml" or p.exists():
        if not p.is_file():
            raise SchemaError(
                "configuration file not found",
                source=p,
                expected="a TOML configuration file or a preset name (see `correlate presets`)",
            )
        text = p.read_text(encoding="utf-8")
        source = str(p)
    else:
        entry = _preset_dir() / f"{text_source}.toml"
        if not entry.is_file():
            names = ", ".join(list_presets())
            raise SchemaError(
                f"no preset or file named {text_source!r}",
                source=text_source,
                expected=f"a configuration file or one of: {names}",
            )
        text = entry.read_text(encoding="utf-8")
        source = f"preset:{text_source}"
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SchemaError(f"not valid TOML: {exc}", source=source, expected="TOML syntax") from None
    return raw, source


def _split_path(path: str) -> list[str]:
    return [p for p in path.split(".") if p != ""]


_LIST_KEYS = {"bodies", "bags", "tendons", "orifices", "vents", "inflators", "surfaces", "channels", "lobes", "markers"}


def set_path(raw: dict, path: str, value, *, source: str = "overrides") -> None:
    """Set ``value`` at a dotted key path of a raw configuration dict.

    List entries are addressed by their ``name`` (``vents.vent1.area``) or by
    index (``bags.0.pressure``); vector components by index
    (``bodies.plate.velocity.2``).
    """
    parts = _split_path(path)
    if not parts:
        raise ParameterError("empty parameter name", source=source, expected="config.<key path>")
    node: Any = raw
    for i, key in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            idx = None
            if key.lstrip("-").isdigit():
                idx = int(key)
                if not -len(node) <= idx < len(node):
                    raise ParameterError(
                        f"index {idx} out of range",
                        source=source,
                        field=f"parameter 'config.{path}'",
                        expected=f"an index below {len(node)}",
                    )
            else:
                for j, item in enumerate(node):
                    if isinstance(item, dict) and item.get("name") == key:
                        idx = j
                        break
            if idx is None:
                names = [str(it.get("name")) for it in node if isinstance(it, dict)]
                raise ParameterError(
                    f"no entry named {key!r}",
                    source=source,
                    field=f"parameter 'config.{path}'",
                    expected="one of " + ", ".join(names) if names else "an index",
                )
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if last:
                node[key] = value
            else:
                if key not in node:
                    if parts[i + 1].lstrip("-").isdigit() and key not in _LIST_KEYS:
                        raise ParameterError(
                            f"the configuration does not give {key!r}, so its component "
                            f"{parts[i + 1]} cannot be set alone",
                            source=source,
                            field=f"parameter 'config.{path}'",
                            expected=f"the whole vector 'config.{'.'.join(parts[: i + 1])}'",
                        )
                    if key in _LIST_KEYS:
                        raise ParameterError(
                            f"the configuration has no {key!r} entries",
                            source=source,
                            field=f"parameter 'config.{path}'",
                            expected=f"an existing entry of '{key}'",
                        )
                    node[key] = {}
                node = node[key]
        else:
            raise ParameterError(
                f"cannot set a key below a value ({'.'.join(parts[:i])} is a number)",
                source=source,
                field=f"parameter 'config.{path}'",
            )


def get_path(raw: dict, path: str):
    node: Any = raw
    for key in _split_path(path):
        if isinstance(node, list):
            if key.lstrip("-").isdigit():
                node = node[int(key)]
            else:
                node = next((it for it in node if isinstance(it, dict) and it.get("name") == key), None)
        elif isinstance(node, dict):
            node = node.get(key)
        else:
            return None
        if node is None:
            return None
    return node


def _loc_text(raw: dict, loc) -> str:
    """Key path of a pydantic error location, with list entries named when they have a name."""
    parts = []
    node: Any = raw
    for item in loc:
        if isinstance(item, int) and isinstance(node, list):
            name = node[item].get("name") if item < len(node) and isinstance(node[item], dict) else None
            parts.append(f"[{item}]" if name is None else f"[{name!r}]")
            node = node[item] if item < len(node) else None
        else:
            parts.append(("." if parts else "") + str(item))
            node = node.get(item) if isinstance(node, dict) else None
    return "".join(parts)


def validate(raw: dict, source: str) -> Config:
    """Validate an expanded raw dict into a :class:`Config` (SchemaError on failure)."""
    raw = dict(raw)
    raw["source"] = source
    try:
        return Config.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = _loc_text(raw, err["loc"])
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        expected = None
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
            expected = "only the keys documented in docs/simulator.md"
        elif err["type"] == "missing":
            msg = "required key is missing"
        elif "ctx" in err and err["type"] in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            expected = msg.lower()
            msg = f"impossible value {err.get('input')!r}"
        more = len(exc.errors()) - 1
        if more:
            msg += f" (and {more} more problem{'s' if more > 1 else ''})"
        raise SchemaError(msg, source=source, field=f"key '{loc}'" if loc else None, expected=expected) from None


_LEAVES = (str, int, float, bool, type(None))


def _copy_raw(node):
    """A deep copy of a raw configuration (TOML tables, arrays, scalars).

    Several times faster than ``copy.deepcopy`` on these trees, which matters because every
    simulated variant of a fit loads its configuration (a blind 4-chamber diagnosis: 720 loads,
    two deep copies each, about a tenth of its CPU).  Leaves other than the TOML scalars
    (a tuple, an array in a dict given by a caller) are copied by ``copy.deepcopy``.
    """
    if isinstance(node, dict):
        return {k: _copy_raw(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_copy_raw(v) for v in node]
    if isinstance(node, _LEAVES):
        return node
    return copy.deepcopy(node)


def load_config(path_or_name, overrides: dict[str, Any] | None = None) -> Config:
    """Read, override, expand and validate a configuration.

    Parameters
    ----------
    path_or_name : str, Path or dict
        A TOML file, a preset name (``list_presets()``) or a raw dict.
    overrides : dict, optional
        ``{"config.<key path>": value}`` (the ``config.`` prefix is optional);
        see :func:`set_path` for the path syntax.
    """
    from .layouts import expand

    if isinstance(path_or_name, Config):
        if not overrides:
            return path_or_name
        if path_or_name._raw is None:
            raise ParameterError(
                "this configuration object was not made by load_config",
                source=path_or_name.name,
                expected="a file, preset name or raw dict",
            )
        # a configuration's raw form is never changed (only copied from), so the variant keeps the
        # same one: every run's overrides are applied to it afresh (one copy per call, not two)
        original = path_or_name._raw
        raw = _copy_raw(original)
        source = path_or_name.source or path_or_name.name
    else:
        raw, source = read_raw(path_or_name)
        original = _copy_raw(raw)
    layout_over, other_over = {}, {}
    for key, value in (overrides or {}).items():
        k = key[len("config.") :] if key.startswith("config.") else key
        (layout_over if k.startswith("layout.") else other_over)[k] = value
    for k, v in layout_over.items():
        if raw.get("layout") is None:
            raise ParameterError(
                "this configuration has no [layout] table", source=source, field=f"parameter 'config.{k}'"
            )
        set_path(raw, k, v, source=source)
    raw = expand(raw, source)
    for k, v in other_over.items():
        set_path(raw, k, v, source=source)
    cfg = validate(raw, source)
    cfg._raw = original
    return cfg
