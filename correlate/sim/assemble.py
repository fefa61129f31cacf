"""Turn a validated configuration and a model into kernel arrays.

``assemble(config, model)`` returns a :class:`Problem`: the kernel data ``K``
(a namedtuple of arrays with the fields of :data:`correlate.sim.structs.KD_SPEC`,
and its numba structure ``Kr``), the initial state ``y0``, absolute
tolerances, the effect parameter vector ``P`` and the index maps needed to turn
output rows into named channels (``Problem.workspace()`` gives a fresh
workspace ``S``).  Each part of the configuration is turned into its kernel
fields by one function below (bodies, markers, chambers, surfaces, contact
pairs, tendons, gas network, effects), in that order.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import SchemaError
from . import kernel as kn
from .config import Config
from .geometry import lens
from .model import BUILTIN_ORDER, Model
from .structs import KernelData, make_kernel_data, make_workspace, workspace_arrays

_trapz = getattr(np, "trapezoid", None) or np.trapz


def _f(a, shape=None):
    a = np.asarray(a, dtype=np.float64)
    if shape is not None:
        a = a.reshape(shape)
    return np.ascontiguousarray(a)


def _i(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.int64).reshape(-1))


def quat_from(body) -> np.ndarray:
    if body.attitude is not None:
        q = np.asarray(body.attitude, dtype=float)
        return q / np.linalg.norm(q)
    if body.rotation is not None:
        ax = np.asarray(body.rotation.axis, dtype=float)
        ax = ax / np.linalg.norm(ax)
        half = math.radians(body.rotation.angle_deg) / 2.0
        return np.array([math.cos(half), *(math.sin(half) * ax)])
    return np.array([1.0, 0.0, 0.0, 0.0])


def rotmat(q) -> np.ndarray:
    R = np.empty((3, 3))
    kn.quat_to_R(float(q[0]), float(q[1]), float(q[2]), float(q[3]), R)
    return R


def workspace(K: KernelData):
    """A fresh workspace: (namedtuple of the numpy arrays, numba structure sharing them)."""
    S = workspace_arrays(K)
    return S, make_workspace(*S)


@dataclasses.dataclass
class Problem:
    config: Config
    model: Model
    library: tuple
    K: KernelData
    Kr: object  # the numba structure of K
    y0: np.ndarray
    atol: np.ndarray
    P: np.ndarray
    body_index: dict
    bag_index: dict
    tendon_index: dict
    surface_index: dict
    vent_index: dict
    orifice_index: dict
    inflator_index: dict
    obs_offsets: dict
    n_obs: int
    parts: dict = dataclasses.field(default_factory=dict, repr=False)  # per part of K (reassemble reuses them)

    def workspace(self):
        """(namedtuple of arrays, numba structure) of a fresh workspace."""
        return workspace(self.K)


def obs_layout(nb, nc, nt, ns, nv, no, ni) -> tuple[dict, int]:
    off = {}
    j = 0
    off["body"] = j
    j += kn.OBS_BODY * nb
    off["chamber"] = j
    j += kn.OBS_CHAMBER * nc
    off["tendon"] = j
    j += nt
    off["surface"] = j
    j += 3 * ns
    off["vent"] = j
    j += nv
    off["orifice"] = j
    j += no
    off["inflator"] = j
    j += ni
    off["gap"] = j
    j += 1
    return off, j


def _err(cfg: Config, field: str, problem: str, expected: str | None = None):
    raise SchemaError(problem, source=cfg.source or cfg.name, field=f"key '{field}'", expected=expected)


def _placement(cfg, s, point, n, rel, rocks, body_index, lb_body, lb_bag, lb_R, lobe_world, bag_index, Rs, pos):
    """Shift [m] along the body frame's z that leaves the nearest lobe ``s.clearance`` from plane s.

    Both the plane (signed distance of each lobe sphere) and its rocks (distance of the lobe and
    rock spheres, a quadratic in the shift) are considered.  A shift below 1 nm is returned as 0,
    so that a plane already placed keeps its exact point.
    """
    b = body_index[s.body]
    Rb = Rs[b]
    ob = np.asarray(pos[b], dtype=float)
    nw = Rb @ n
    u = Rb @ np.array([0.0, 0.0, 1.0])
    un = float(u @ nw)
    allowed = {bag_index[x] for x in s.bags} if s.bags is not None else None
    pw = ob + Rb @ point
    best = np.inf
    for li, xl in enumerate(lobe_world):
        if lb_body[li] == b or (allowed is not None and lb_bag[li] not in allowed):
            continue
        gap = float((xl - pw) @ nw) - lb_R[li]
        best = min(best, (gap - s.clearance) / un)
        for j, (_, _, r, _) in enumerate(rocks):
            w = xl - (pw + Rb @ rel[j])
            D = lb_R[li] + r + s.clearance
            wu = float(w @ u)
            disc = wu * wu - float(w @ w) + D * D
            if disc >= 0.0:
                best = min(best, wu - math.sqrt(disc))
    if not np.isfinite(best) or abs(best) < 1e-9:
        return 0.0
    return best


@dataclasses.dataclass
class _Bodies:
    """Rigid bodies in kernel order (index 0: the fixed world frame) and their initial state."""

    index: dict
    masses: list
    inertias: list
    modes: list
    axes: list
    pos: list
    vel: list
    quats: list
    omegas: list
    Rs: list


def _front_masses(cfg: Config) -> dict[str, float]:
    """Mass [kg] of each deploying bag's front body: its share of the fabric."""
    front_mass = {}
    for bag in cfg.bags:
        if bag.deploy is not None and bag.fabric is not None:
            if bag.wall_area is None:
                _err(
                    cfg,
                    f"bags.{bag.name}.wall_area",
                    "a deploying bag with a fabric needs its wall area",
                    "wall_area [m^2]",
                )
            front_mass[bag.deploy.front] = (
                bag.deploy.front_mass_fraction * bag.fabric.density * bag.fabric.thickness * bag.wall_area
            )
    return front_mass


def _initial_velocity(cfg: Config, b, axis) -> np.ndarray:
    """Initial velocity [m/s] of body ``b``: the impact speed overrides it; constraints project it."""
    v = np.asarray(b.velocity, dtype=float)
    if cfg.impact is not None and cfg.impact.body == b.name and cfg.impact.speed is not None:
        d = np.asarray(cfg.impact.direction, dtype=float)
        v = cfg.impact.speed * d / np.linalg.norm(d)
    if b.motion == "fixed":
        v = np.zeros(3)
    elif b.motion == "axis":
        v = (v @ axis) * axis
    return v


def _before_contact(cfg: Config, b, axis, x_c: np.ndarray, v_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of the impact body ``lead`` seconds before it reaches (x_c, v_c) in free fall.

    x(-L) = x_c - v_c L + g L^2 / 2,  v(-L) = v_c - g L, with g the gravity along the body's
    freedom (projected on its axis for motion = "axis"; none for a fixed body).
    """
    g = np.asarray(cfg.gravity, dtype=float)
    if b.motion == "fixed":
        return x_c, v_c
    if b.motion == "axis":
        g = (g @ axis) * axis
    lead = float(cfg.impact.lead)
    return x_c - v_c * lead + 0.5 * g * lead**2, v_c - g * lead


def _bodies(cfg: Config) -> _Bodies:
    bodies = _Bodies(
        index={"world": 0},
        masses=[1.0],
        inertias=[(1.0, 1.0, 1.0)],
        modes=[1],
        axes=[(0, 0, 1.0)],
        pos=[(0, 0, 0.0)],
        vel=[(0, 0, 0.0)],
        quats=[(1.0, 0, 0, 0)],
        omegas=[(0, 0, 0.0)],
        Rs=[],
    )
    front_mass = _front_masses(cfg)
    for b in cfg.bodies:
        bodies.index[b.name] = len(bodies.masses)
        bodies.masses.append(front_mass.get(b.name, b.mass))
        bodies.inertias.append(b.inertia if b.inertia is not None else (1.0, 1.0, 1.0))
        bodies.modes.append({"free": 0, "fixed": 1, "axis": 2}[b.motion])
        ax = np.asarray(b.axis if b.axis is not None else (0, 0, 1.0), dtype=float)
        bodies.axes.append(ax / np.linalg.norm(ax))
        v0 = _initial_velocity(cfg, b, bodies.axes[-1])
        x0 = np.asarray(b.position, dtype=float)
        if cfg.impact is not None and cfg.impact.body == b.name and cfg.impact.lead > 0:
            x0, v0 = _before_contact(cfg, b, bodies.axes[-1], x0, v0)
        bodies.pos.append(x0)
        bodies.vel.append(v0)
        bodies.quats.append(quat_from(b))
        bodies.omegas.append(b.angular_velocity if b.motion == "free" else (0.0, 0.0, 0.0))
    bodies.Rs = [rotmat(q) for q in bodies.quats]
    return bodies


def _body_fields(bodies: _Bodies) -> dict:
    nb = len(bodies.masses)
    return {
        "b_mass": _f(bodies.masses),
        "b_inertia": _f(bodies.inertias, (nb, 3)),
        "b_mode": _i(bodies.modes),
        "b_axis": _f(bodies.axes, (nb, 3)),
    }


def _markers(cfg: Config, bodies: _Bodies) -> tuple[dict, dict]:
    """(marker index by "body.marker", kernel fields)."""
    marker_index, mk_body, mk_local = {}, [], []
    for b in cfg.bodies:
        for m in b.markers:
            marker_index[f"{b.name}.{m.name}"] = len(mk_body)
            mk_body.append(bodies.index[b.name])
            mk_local.append(m.position)
    return marker_index, {"mk_body": _i(mk_body), "mk_local": _f(mk_local, (len(mk_body), 3))}


def _lobe_union(bag) -> tuple[float, float]:
    """Volume [m^3] and surface area [m^2] of the union of a bag's lobe spheres (pairwise lenses removed)."""
    radii = [lobe.radius for lobe in bag.lobes]
    V_l = sum(4.0 / 3.0 * math.pi * r**3 for r in radii)
    A_l = sum(4.0 * math.pi * r**2 for r in radii)
    centres = [np.asarray(lobe.center, dtype=float) for lobe in bag.lobes]
    for i in range(len(centres)):
        for j in range(i + 1, len(centres)):
            d = float(np.linalg.norm(centres[i] - centres[j]))
            h1, h2, a2, _x1, _dx1 = lens(d, radii[i], radii[j])
            if a2 > 0:
                V_l -= math.pi * h1**2 * (3 * radii[i] - h1) / 3 + math.pi * h2**2 * (3 * radii[j] - h2) / 3
                A_l -= 2 * math.pi * radii[i] * h1 + 2 * math.pi * radii[j] * h2
    return V_l, A_l


def _deploying_chamber(cfg: Config, bag, c: int, bodies: _Bodies, dp: dict) -> tuple[float, float, float, float, float]:
    """Append a deploying bag's deployment law to ``dp``; (V0, nominal volume, wall area, effective radius, length)."""
    d = bag.deploy
    Vnom = d.volume_design
    wall = bag.wall_area if bag.wall_area is not None else 2.0 * math.pi * (3 * Vnom / (4 * math.pi)) ** (2 / 3)
    r_eff = math.sqrt(wall / (2 * math.pi))
    dp["chamber"].append(c)
    dp["base"].append(bodies.index[d.base])
    dp["front"].append(bodies.index[d.front])
    ax = np.asarray(d.axis, dtype=float)
    dp["axis"].append(ax / np.linalg.norm(ax))
    dp["depth"].append(d.depth)
    dp["Vd"].append(d.volume_design)
    dp["Vf"].append(d.volume_folded)
    dp["damp"].append(d.damping)
    dp["shape"].append(1 if d.shape == "dome" else 0)
    if d.tether_stiffness is not None:
        dp["tether"].append(d.tether_stiffness)
    elif bag.fabric is not None:
        # axial stretch of the side wall: E t (circumference) / depth
        dp["tether"].append(bag.fabric.E * bag.fabric.thickness * 2 * math.pi * r_eff / d.depth)
    else:
        _err(
            cfg,
            f"bags.{bag.name}.deploy.tether_stiffness",
            "a deploying bag needs a fabric table or a tether stiffness",
            "tether_stiffness [N/m]",
        )
    return 0.0, Vnom, wall, r_eff, d.depth


def _fixed_chamber(bag) -> tuple[float, float, float, float, float]:
    """(V0, nominal volume, wall area, effective radius, length) of a bag of fixed nominal volume."""
    radii = [lobe.radius for lobe in bag.lobes]
    centres = [np.asarray(lobe.center, dtype=float) for lobe in bag.lobes]
    V_l, A_l = _lobe_union(bag)
    V0 = bag.volume if bag.volume is not None else V_l
    wall = (
        bag.wall_area
        if bag.wall_area is not None
        else (A_l if radii else 4 * math.pi * (3 * V0 / (4 * math.pi)) ** (2 / 3))
    )
    r_eff = float(np.mean(radii)) if radii else (3 * V0 / (4 * math.pi)) ** (1 / 3)
    if radii and len(centres) > 1:
        span = max(float(np.linalg.norm(a - b)) for a in centres for b in centres)
        length = span + 2 * max(radii)
    else:
        length = 2 * r_eff
    return V0, V0, wall, r_eff, length


def _chambers(cfg: Config, bodies: _Bodies) -> tuple[dict, list, list, dict]:
    """(bag index, lobe bag of each lobe, initial gas temperature of each chamber, kernel fields)."""
    bag_index = {bag.name: i for i, bag in enumerate(cfg.bags)}
    lb_body, lb_local, lb_R, lb_ch, lb_bag = [], [], [], [], []
    ch_V0, ch_wall, ch_pref, ch_comp, ch_sigma, ch_len, ch_T0 = [], [], [], [], [], [], []
    dp = {k: [] for k in ("chamber", "base", "front", "axis", "depth", "Vd", "Vf", "damp", "tether", "shape")}
    for c, bag in enumerate(cfg.bags):
        for lobe in bag.lobes:
            lb_body.append(bodies.index[bag.body])
            lb_local.append(lobe.center)
            lb_R.append(lobe.radius)
            lb_ch.append(c)
            lb_bag.append(c)
        if bag.deploy is not None:
            V0, Vnom, wall, r_eff, length = _deploying_chamber(cfg, bag, c, bodies, dp)
        else:
            V0, Vnom, wall, r_eff, length = _fixed_chamber(bag)
        ch_V0.append(V0)
        ch_wall.append(wall)
        ch_pref.append(bag.pressure)
        ch_T0.append(bag.temperature)
        if bag.fabric is not None:
            f = bag.fabric
            ch_comp.append(3.0 * Vnom * r_eff * (1 - f.nu) / (2.0 * f.E * f.thickness))
            ch_sigma.append(f.density * f.thickness)
        else:
            ch_comp.append(0.0)
            ch_sigma.append(0.0)
        ch_len.append(length)
    fields = {
        "lb_body": _i(lb_body),
        "lb_local": _f(lb_local, (len(lb_body), 3)),
        "lb_R": _f(lb_R),
        "lb_chamber": _i(lb_ch),
        "ch_V0": _f(ch_V0),
        "ch_wall_area": _f(ch_wall),
        "ch_pref": _f(ch_pref),
        "ch_compliance": _f(ch_comp),
        "ch_sigma": _f(ch_sigma),
        "ch_length": _f(ch_len),
        "dp_chamber": _i(dp["chamber"]),
        "dp_base": _i(dp["base"]),
        "dp_front": _i(dp["front"]),
        "dp_axis": _f(dp["axis"], (len(dp["chamber"]), 3)),
        "dp_depth": _f(dp["depth"]),
        "dp_Vdesign": _f(dp["Vd"]),
        "dp_Vfold": _f(dp["Vf"]),
        "dp_damping": _f(dp["damp"]),
        "dp_tether": _f(dp["tether"]),
        "dp_shape": _i(dp["shape"]),
    }
    return bag_index, lb_bag, ch_T0, fields


def _surfaces(cfg: Config, bodies: _Bodies, bag_index: dict, lobes: dict, lb_bag: list) -> tuple[dict, dict]:
    """(surface index, kernel fields of the surfaces and their rock fields)."""
    lb_body, lb_local, lb_R = list(lobes["lb_body"]), list(lobes["lb_local"]), list(lobes["lb_R"])
    pos, Rs = bodies.pos, bodies.Rs
    surface_index = {s.name: i for i, s in enumerate(cfg.surfaces)}
    sf_kind, sf_body, sf_point, sf_normal, sf_R, sf_mu, sf_wh, sf_wk = [], [], [], [], [], [], [], []
    sf_dir, rk_c, rk_R, rk_u, sf_rk_off, sf_rk_n, sf_rk_Rmax, sf_rk_top = [], [], [], [], [], [], [], []
    lobe_world = [
        np.asarray(pos[b], dtype=float) + Rs[b] @ np.asarray(loc, dtype=float) for b, loc in zip(lb_body, lb_local)
    ]
    for s in cfg.surfaces:
        sf_kind.append(0 if s.kind == "plane" else 1)
        sf_body.append(bodies.index[s.body])
        point = np.asarray(s.point, dtype=float)
        sf_R.append(s.radius or 0.0)
        sf_mu.append(s.friction)
        sf_wh.append(s.wrap_depth if s.wrap_depth is not None else np.inf)
        sf_wk.append(s.wrap_stiffness if s.wrap_depth is not None else 0.0)
        if s.kind != "plane":
            sf_normal.append(
                (0.0, 0.0, 1.0) if s.normal is None else np.asarray(s.normal, dtype=float) / np.linalg.norm(s.normal)
            )
            sf_dir.append((1.0, 0.0, 0.0))
            sf_point.append(point)
            sf_rk_off.append(len(rk_R))
            sf_rk_n.append(0)
            sf_rk_Rmax.append(0.0)
            sf_rk_top.append(0.0)
            continue
        n, dn, cr = (np.asarray(v, dtype=float) for v in s.plane_frame())
        sf_normal.append(n)
        sf_dir.append(dn)
        rocks = [(r.x, r.y, r.radius, r.top) for r in s.rocks]
        rel = np.array(
            [[x * dn[i] + y * cr[i] + (top - r) * n[i] for i in range(3)] for x, y, r, top in rocks]
        ).reshape(-1, 3)
        if s.clearance is not None:
            point = point + _placement(
                cfg, s, point, n, rel, rocks, bodies.index, lb_body, lb_bag, lb_R, lobe_world, bag_index, Rs, pos
            ) * np.array([0.0, 0.0, 1.0])
        sf_point.append(point)
        b = bodies.index[s.body]
        order = np.argsort([x for x, _, _, _ in rocks], kind="stable")
        sf_rk_off.append(len(rk_R))
        sf_rk_n.append(len(rocks))
        for j in order:
            x, _y, r, _top = rocks[j]
            rk_c.append(np.asarray(pos[b], dtype=float) + Rs[b] @ (point + rel[j]))
            rk_R.append(r)
            rk_u.append(x)
        sf_rk_Rmax.append(max((r for _, _, r, _ in rocks), default=0.0))
        sf_rk_top.append(max((top for _, _, _, top in rocks), default=0.0))
    fields = {
        "sf_kind": _i(sf_kind),
        "sf_body": _i(sf_body),
        "sf_point": _f(sf_point, (len(sf_kind), 3)),
        "sf_normal": _f(sf_normal, (len(sf_kind), 3)),
        "sf_R": _f(sf_R),
        "sf_mu": _f(sf_mu),
        "sf_wrap_h": _f(sf_wh),
        "sf_wrap_k": _f(sf_wk),
        "sf_dir": _f(sf_dir, (len(sf_kind), 3)),
        "rk_c": _f(rk_c, (len(rk_R), 3)),
        "rk_R": _f(rk_R),
        "rk_u": _f(rk_u),
        "sf_rk_off": _i(sf_rk_off),
        "sf_rk_n": _i(sf_rk_n),
        "sf_rk_Rmax": _f(sf_rk_Rmax),
        "sf_rk_top": _f(sf_rk_top),
    }
    return surface_index, fields


def _contact_pairs(cfg: Config, bag_index: dict, surface_index: dict, lb_body, lb_bag, sf_body) -> dict:
    """Lobe-surface contact candidates, rock contact slots and lobe-lobe pairs (kernel fields)."""
    nc = len(cfg.bags)
    cs_lobe, cs_surf, cs_event = [], [], []
    imp_bag = bag_index[cfg.impact.bag] if cfg.impact is not None else -1
    imp_surf = surface_index[cfg.impact.surface] if cfg.impact is not None else -1
    for si, s in enumerate(cfg.surfaces):
        allowed = {bag_index[b] for b in s.bags} if s.bags is not None else set(range(nc))
        for li in range(len(lb_body)):
            if lb_bag[li] in allowed and lb_body[li] != sf_body[si]:
                cs_lobe.append(li)
                cs_surf.append(si)
                cs_event.append(1 if (si == imp_surf and lb_bag[li] == imp_bag) else 0)
    # rock contact slots: one block of max_rock_contacts entries per (lobe, rock surface), after the
    # fixed lobe-surface pairs; the kernel fills them each evaluation with the rocks in contact
    rb_lobe, rb_surf, rb_cs0, rb_M = [], [], [], []
    for si, s in enumerate(cfg.surfaces):
        if not s.rocks:
            continue
        allowed = {bag_index[b] for b in s.bags} if s.bags is not None else set(range(nc))
        M = min(s.max_rock_contacts, len(s.rocks))
        for li in range(len(lb_body)):
            if lb_bag[li] in allowed and lb_body[li] != sf_body[si]:
                rb_lobe.append(li)
                rb_surf.append(si)
                rb_cs0.append(len(cs_lobe))
                rb_M.append(M)
                ev = 1 if (si == imp_surf and lb_bag[li] == imp_bag) else 0
                cs_lobe.extend([li] * M)
                cs_surf.extend([si] * M)
                cs_event.extend([ev] * M)
    cl_i, cl_j = [], []
    if cfg.contact.bag_bag:
        for i in range(len(lb_body)):
            for j in range(i + 1, len(lb_body)):
                if lb_bag[i] != lb_bag[j] and lb_body[i] != lb_body[j]:
                    cl_i.append(i)
                    cl_j.append(j)
    return {
        "cs_lobe": _i(cs_lobe),
        "cs_surf": _i(cs_surf),
        "cs_event": _i(cs_event),
        "cl_i": _i(cl_i),
        "cl_j": _i(cl_j),
        "rb_lobe": _i(rb_lobe),
        "rb_surf": _i(rb_surf),
        "rb_cs0": _i(rb_cs0),
        "rb_M": _i(rb_M),
    }


def _tendons(cfg: Config, bodies: _Bodies, marker_index: dict, markers: dict) -> tuple[dict, dict]:
    """(tendon index, kernel fields): stiffness, initial tension and length, damping, effective mass."""
    mk_body, mk_local = markers["mk_body"], markers["mk_local"]
    pos, Rs = bodies.pos, bodies.Rs
    tendon_index = {t.name: i for i, t in enumerate(cfg.tendons)}
    td = {k: [] for k in ("m1", "m2", "k", "T0", "l0", "c", "meff")}

    def world(mi):
        b = mk_body[mi]
        return np.asarray(pos[b], dtype=float) + Rs[b] @ np.asarray(mk_local[mi], dtype=float)

    for t in cfg.tendons:
        m1, m2 = marker_index[t.start], marker_index[t.end]
        L = float(np.linalg.norm(world(m2) - world(m1)))
        if L <= 0:
            _err(cfg, f"tendons.{t.name}", "the tendon's two marker points coincide", "distinct end points")
        if t.EA is not None:
            l0 = t.rest_length if t.rest_length is not None else L / (1.0 + t.preload / t.EA)
            k = t.EA / l0
        else:
            k = t.stiffness
            l0 = t.rest_length if t.rest_length is not None else L - t.preload / k
        if l0 <= 0:
            _err(
                cfg,
                f"tendons.{t.name}.preload",
                "the preload would need a rest length <= 0",
                "a smaller preload or a larger stiffness",
            )
        td["m1"].append(m1)
        td["m2"].append(m2)
        td["k"].append(k)
        td["T0"].append(k * (L - l0))
        td["l0"].append(L)  # reference length: tension = T0 + k (l - L_init)
        td["c"].append(t.damping)
        ms = [bodies.masses[mk_body[m]] for m in (m1, m2) if bodies.modes[mk_body[m]] != 1]
        td["meff"].append(min(ms) if ms else 1.0)
    fields = {f"td_{k}": (_i(v) if k in ("m1", "m2") else _f(v)) for k, v in td.items()}
    return tendon_index, fields


def _gas_network(cfg: Config, bag_index: dict) -> tuple[dict, dict, dict, dict]:
    """(orifice, vent, inflator indices, kernel fields of orifices, vents and inflators)."""
    orifice_index = {o.name: i for i, o in enumerate(cfg.orifices)}
    or_a = [bag_index[o.between[0]] for o in cfg.orifices]
    or_b = [bag_index[o.between[1]] for o in cfg.orifices]
    or_cda = [o.cd * o.area for o in cfg.orifices]
    vent_index = {v.name: i for i, v in enumerate(cfg.vents)}
    vt_ch, vt_cda, vt_po, vt_to, vt_ramp = [], [], [], [], []
    for v in cfg.vents:
        vt_ch.append(bag_index[v.bag])
        vt_cda.append(v.cd * v.area)
        vt_po.append(v.open_pressure if v.open_pressure is not None else 0.0)
        if v.open_time is not None:
            vt_to.append(v.open_time)
        elif v.open_pressure is not None:
            vt_to.append(np.inf)
        else:
            vt_to.append(-np.inf)  # always open
        vt_ramp.append(v.ramp if (v.open_time is not None or v.open_pressure is not None) else 0.0)
    inflator_index = {f.name: i for i, f in enumerate(cfg.inflators)}
    if_ch, if_off, if_n, if_t, if_md, if_T = [], [], [], [], [], []
    for f in cfg.inflators:
        if_ch.append(bag_index[f.bag])
        if_off.append(len(if_t))
        if_n.append(len(f.time))
        if_t.extend(f.time)
        if_md.extend(f.mass_flow)
        temps = f.temperature if isinstance(f.temperature, list) else [f.temperature] * len(f.time)
        if_T.extend(temps)
    fields = {
        "or_a": _i(or_a),
        "or_b": _i(or_b),
        "or_cda": _f(or_cda),
        "vt_chamber": _i(vt_ch),
        "vt_cda": _f(vt_cda),
        "vt_popen": _f(vt_po),
        "vt_topen0": _f(vt_to),
        "vt_ramp": _f(vt_ramp),
        "if_chamber": _i(if_ch),
        "if_off": _i(if_off),
        "if_n": _i(if_n),
        "if_t": _f(if_t),
        "if_mdot": _f(if_md),
        "if_T": _f(if_T),
    }
    return orifice_index, vent_index, inflator_index, fields


def effect_library(model: Model, library=None) -> tuple:
    """The effect classes a kernel is generated for: the built-ins, then the model's user effects."""
    if library is not None:
        return tuple(library)
    return tuple(BUILTIN_ORDER) + tuple(c for c, _ in model.effects if c not in BUILTIN_ORDER)


def _effect_parameters(model: Model, library: tuple) -> tuple[dict, np.ndarray]:
    """(kernel fields of the effect switches and offsets, parameter vector P)."""
    active = {cls: vals for cls, vals in model.effects}
    eff_active, eff_poff, P = [], [], []
    for cls in library:
        eff_active.append(1 if cls in active else 0)
        eff_poff.append(len(P))
        vals = active.get(cls)
        if vals is None:
            vals = [p.off_value if p.off_value is not None else p.default for p in cls.parameters]
        P.extend(vals)
    P.append(0.0)  # never empty
    fields = {"eff_active": _i(eff_active), "eff_poff": _i(eff_poff), "eff_soff": _i(np.zeros(len(library)))}
    return fields, _f(P)


def _body_states(bodies: _Bodies) -> np.ndarray:
    nb = len(bodies.masses)
    ybody = np.zeros(kn.NB_STATE * nb)
    for b in range(nb):
        o = kn.NB_STATE * b
        ybody[o + kn.BODY_X : o + kn.BODY_X + 3] = bodies.pos[b]
        ybody[o + kn.BODY_Q : o + kn.BODY_Q + 4] = bodies.quats[b]
        ybody[o + kn.BODY_V : o + kn.BODY_V + 3] = bodies.vel[b]
        ybody[o + kn.BODY_W : o + kn.BODY_W + 3] = bodies.omegas[b]
    return ybody


def _gas_states(cfg: Config, K: KernelData, ybody: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(per chamber [m, U] from the initial geometric volume, gas-mass scale [kg] of each chamber)."""
    _cp, cv, Rg, _gamma = cfg.gas.properties()
    nc = len(cfg.bags)
    S, Sr = workspace(K)
    Kr0 = make_kernel_data(*K)
    ytmp = np.concatenate([ybody, np.ones(kn.NC_STATE * nc)])
    kn.stage_kinematics(0.0, ytmp, Kr0, Sr)
    kn.stage_geometry(0.0, ytmp, Kr0, Sr)
    Vg0 = S.Vg.copy()
    ygas = np.zeros(kn.NC_STATE * nc)
    mref = np.zeros(nc)
    for c, bag in enumerate(cfg.bags):
        if not Vg0[c] > 0:
            _err(
                cfg,
                f"bags.{bag.name}",
                f"the initial chamber volume is {Vg0[c]:.4g} m^3",
                "lobes that do not overlap the surfaces so deeply that no volume is left",
            )
        m0 = bag.pressure * Vg0[c] / (Rg * bag.temperature)
        ygas[kn.NC_STATE * c + kn.CH_M] = m0
        ygas[kn.NC_STATE * c + kn.CH_U] = m0 * cv * bag.temperature
        added = 0.0
        for f in cfg.inflators:
            if f.bag == bag.name:
                added += float(_trapz(f.mass_flow, f.time))
        mref[c] = max(m0, added)
    return ygas, mref


def _effect_states(model: Model, library: tuple, K: KernelData, y_partial: np.ndarray) -> tuple[list, list, list]:
    """(state offset of each library effect, initial states and absolute tolerances of the active ones)."""
    active = {cls: vals for cls, vals in model.effects}
    soff, yeff, aeff = [], [], []
    base = y_partial.shape[0]
    for cls in library:
        soff.append(base + sum(len(a) for a in yeff))
        if cls in active:
            n = cls.n_states(K)
            if n:
                yeff.append(np.asarray(cls.initial_states(K, np.asarray(active[cls]), y_partial), dtype=float))
                aeff.append(np.asarray(cls.state_atol(K, y_partial), dtype=float))
    return soff, yeff, aeff


def _tolerances(cfg: Config, y0: np.ndarray, nb: int, mref, ch_T0, aeff) -> np.ndarray:
    """Absolute tolerances: 1 um, 1e-7 attitude, 10 um/s, 1e-5 rad/s; gas to 1e-7 of its scale."""
    cv = cfg.gas.properties()[1]
    atol = np.empty_like(y0)
    for b in range(nb):
        o = kn.NB_STATE * b
        atol[o + kn.BODY_X : o + kn.BODY_X + 3] = 1e-6
        atol[o + kn.BODY_Q : o + kn.BODY_Q + 4] = 1e-7
        atol[o + kn.BODY_V : o + kn.BODY_V + 3] = 1e-5
        atol[o + kn.BODY_W : o + kn.BODY_W + 3] = 1e-5
    for c in range(len(cfg.bags)):
        o = kn.NB_STATE * nb + kn.NC_STATE * c
        atol[o + kn.CH_M] = 1e-7 * mref[c]
        atol[o + kn.CH_U] = 1e-7 * mref[c] * cv * max(ch_T0[c], 300.0)
    base = kn.NB_STATE * nb + kn.NC_STATE * len(cfg.bags)
    if aeff:
        atol[base:] = np.concatenate(aeff)
    return atol


def _global_fields(cfg: Config) -> dict:
    cp, cv, Rg, gam = cfg.gas.properties()
    pamb, Tamb = cfg.ambient.pressure, cfg.ambient.temperature
    return {
        "gas": _f([cp, cv, Rg, gam]),
        "amb": _f([pamb, Tamb, pamb / (Rg * Tamb)]),
        "grav": _f(cfg.gravity),
    }


#: The configuration sections each part of the kernel data reads (directly or through the parts it uses).
PART_SECTIONS = {
    "bodies": frozenset({"bodies", "bags", "impact", "gravity"}),
    "markers": frozenset({"bodies"}),
    "chambers": frozenset({"bags", "bodies"}),
    "surfaces": frozenset({"surfaces", "bags", "bodies"}),
    "pairs": frozenset({"surfaces", "bags", "bodies", "impact", "contact"}),
    "tendons": frozenset({"tendons", "bodies", "bags"}),
    "gas_network": frozenset({"orifices", "vents", "inflators", "bags"}),
    "globals": frozenset({"gas", "ambient", "gravity"}),
}


def _build_parts(cfg: Config, previous: dict | None = None, changed: frozenset | None = None) -> dict:
    """The kernel-data parts of a configuration; with ``previous`` parts of a configuration that differs
    from this one only in the sections ``changed``, the parts that read none of them are reused."""

    def need(part):
        return previous is None or bool(PART_SECTIONS[part] & changed)

    parts = dict(previous or {})
    if need("bodies"):
        parts["bodies"] = _bodies(cfg)
    bodies = parts["bodies"]
    if need("markers"):
        parts["markers"] = _markers(cfg, bodies)
    if need("chambers"):
        parts["chambers"] = _chambers(cfg, bodies)
    bag_index, lb_bag, _ch_T0, chambers = parts["chambers"]
    if need("surfaces"):
        parts["surfaces"] = _surfaces(cfg, bodies, bag_index, chambers, lb_bag)
    surface_index, surfaces = parts["surfaces"]
    if need("pairs"):
        parts["pairs"] = _contact_pairs(cfg, bag_index, surface_index, chambers["lb_body"], lb_bag, surfaces["sf_body"])
    if need("tendons"):
        parts["tendons"] = _tendons(cfg, bodies, *parts["markers"])
    if need("gas_network"):
        parts["gas_network"] = _gas_network(cfg, bag_index)
    if need("globals"):
        parts["globals"] = _global_fields(cfg)
    return parts


def _problem(cfg: Config, model: Model, library: tuple, parts: dict) -> Problem:
    """The problem of assembled parts: kernel data, initial state, tolerances, index maps."""
    bodies = parts["bodies"]
    nb = len(bodies.masses)
    _marker_index, markers = parts["markers"]
    bag_index, _lb_bag, ch_T0, chambers = parts["chambers"]
    surface_index, surfaces = parts["surfaces"]
    tendon_index, tendons = parts["tendons"]
    orifice_index, vent_index, inflator_index, gas_network = parts["gas_network"]
    effects, P = _effect_parameters(model, library)
    K = KernelData(
        **_body_fields(bodies),
        **markers,
        **chambers,
        **surfaces,
        **parts["pairs"],
        **tendons,
        **gas_network,
        **parts["globals"],
        **effects,
    )

    # initial state: bodies, then gas from the initial geometric volume, then effect states
    ybody = _body_states(bodies)
    ygas, mref = _gas_states(cfg, K, ybody)
    soff, yeff, aeff = _effect_states(model, library, K, np.concatenate([ybody, ygas]))
    K = K._replace(eff_soff=_i(soff))
    y0 = np.concatenate([ybody, ygas, *yeff]) if yeff else np.concatenate([ybody, ygas])
    atol = _tolerances(cfg, y0, nb, mref, ch_T0, aeff)

    obs_off, n_obs = obs_layout(
        nb, len(cfg.bags), len(cfg.tendons), len(cfg.surfaces), len(cfg.vents), len(cfg.orifices), len(cfg.inflators)
    )
    return Problem(
        cfg,
        model,
        library,
        K,
        make_kernel_data(*K),
        y0,
        atol,
        P,
        bodies.index,
        bag_index,
        tendon_index,
        surface_index,
        vent_index,
        orifice_index,
        inflator_index,
        obs_off,
        n_obs,
        parts,
    )


def assemble(cfg: Config, model: Model, library=None) -> Problem:
    """Kernel data, initial state and tolerances of a validated configuration and a model.

    Parameters
    ----------
    cfg : Config
        A validated configuration.
    model : Model
        The effects and their parameter values.
    library : sequence of Effect classes, optional
        The effect library of the kernel (default: :func:`effect_library`).

    Raises
    ------
    SchemaError
        A configuration that validates but cannot be built (coincident tendon ends, a preload that
        needs a negative rest length, a chamber with no volume left at the start ...).
    """
    from . import effects as _effects  # noqa: F401

    library = effect_library(model, library)
    return _problem(cfg, model, library, _build_parts(cfg))


def _same_structure(a: Problem, b: Problem) -> bool:
    """Whether two problems have kernel arrays of the same shapes and the same named entries."""
    if any(x.shape != y.shape for x, y in zip(a.K, b.K)) or a.y0.shape != b.y0.shape:
        return False
    maps = ("body_index", "bag_index", "tendon_index", "surface_index", "vent_index", "orifice_index")
    return all(getattr(a, m) == getattr(b, m) for m in maps) and a.inflator_index == b.inflator_index


def _effect_structure(model: Model) -> tuple:
    return tuple(cls for cls, _ in model.effects)


def reassemble(prob: Problem, cfg: Config, model: Model) -> tuple[Problem, str]:
    """The problem of ``prob`` for another configuration (and parameter values): (problem, how).

    ``how`` is ``"partial"`` when only values changed: the parts of the kernel data that read no
    changed section of the configuration are reused (:data:`PART_SECTIONS`), the rest rebuilt.
    It is ``"full"`` when the structure changed (a layout key, or any array shape or entry name):
    then everything is assembled again.  Either way the result equals ``assemble(cfg, model)``.
    """
    changed = frozenset(f for f in type(cfg).model_fields if getattr(cfg, f) != getattr(prob.config, f))
    if "layout" in changed or _effect_structure(model) != _effect_structure(prob.model):
        return assemble(cfg, model), "full"
    new = _problem(cfg, model, prob.library, _build_parts(cfg, prob.parts, changed))
    if not _same_structure(prob, new):
        return assemble(cfg, model), "full"
    return new, "partial"


def with_effect_values(prob: Problem, model: Model) -> Problem:
    """``prob`` with the effect parameter values of ``model`` (the same effects): only the parameter
    vector and the effects' initial states change; the kernel data is shared."""
    if _effect_structure(model) != _effect_structure(prob.model):
        return assemble(prob.config, model, prob.library)
    _fields, P = _effect_parameters(model, prob.library)
    nbase = kn.NB_STATE * prob.K.b_mass.shape[0] + kn.NC_STATE * prob.K.ch_V0.shape[0]
    y_partial = prob.y0[:nbase]
    _soff, yeff, _aeff = _effect_states(model, prob.library, prob.K, y_partial)
    y0 = np.concatenate([y_partial, *yeff]) if yeff else y_partial.copy()
    return dataclasses.replace(prob, model=model, P=P, y0=y0)
