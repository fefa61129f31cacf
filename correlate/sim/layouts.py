"""Layout generators: a few geometric parameters expanded into bodies, bags, tendons.

A configuration may hold a ``[layout]`` table; its ``kind`` names a generator
that writes the explicit ``bodies``, ``bags``, ``tendons``, ``orifices`` and
``surfaces`` entries (appended to any the file gives).  The layout parameters
are part of the parameter namespace (``config.layout.lobe_radius`` ...), so a
calibration can move a dimension and every derived position follows.

``pathfinder-tetra`` (the JPL paper, "Simulation of Airbag Impact Dynamics for Mars
Landing", secs. 2-3): a tetrahedral lander (one rigid body) with one six-lobe airbag
(one rigid body each) on each of its four faces (petals).

- Lander frame: centroid at the origin, vertex V0 up (+z), so the face
  opposite V0 (bag ``B0``) is the bottom face; bag ``Bi`` sits on the face
  opposite vertex Vi.
- Each bag: six lobes of radius ``lobe_radius`` on a ring of radius
  ``ring_radius`` in a plane parallel to its face (lobes 0, 2, 4 point at the
  face's vertices), merged into one chamber.  The lobes press on the face
  plane (a plane surface on the lander, the paper's "inward pressure resultants
  normal to the lander faces") by ``face_penetration``.
- Markers, as the paper counts them: the lander has twelve (tendon hard points),
  two on each of its six edges at ``hard_point_fraction`` of the edge from either
  end, so that each petal has six hard points, each shared with the neighbouring
  petal; each bag has four cusp markers: ``c`` on its axis on the outer side
  (where the external tendons along the six valleys meet; the bag is rigid, so
  they carry nothing of their own) and one cusp ``e<m>`` toward each edge of its
  face (``m`` = the face vertex off that edge), in the ring plane at
  ``cusp_radius`` x the face's inradius from the axis.
- Tendons (the paper's internal tendons, "that tie the cusp points on the airbags
  to six hard points on each petal"): each edge cusp to the two hard points of
  its edge, six per bag, tension only, axial stiffness ``tendon_EA``.  Numbered
  1..6 per bag by :func:`tendon_plan` from the edge shared with bag
  ``tendon_first_edge``; the tendons of ``tendon_bag`` are the channels F1..F6,
  the others F7..F24 (names ``B<i>_T<k>``).
- Rest state: each bag's six preloads are solved (:func:`rest_tensions`) so that
  the bag is in static equilibrium, force and moment, with the kernel's own forces
  at t = 0: the face pressure force, the contact forces of neighbouring bags whose
  lobes overlap (the paper eq. 2) and, with the lander held fixed (0.38-scale
  rig), the bag's weight.  The assembly starts at rest, with no starting transient.
- Gas volume: the union of the six lobes, or ``bag_volume`` (the lobes are
  the paper's contact markers; the chamber volume of eq. 8 is a separate
  property of the real bag, whose gores and valleys the spheres do not
  describe).
- Orifices join ``B0`` and each side bag (no side-to-side flow).
- ``rotation`` turns the whole assembly; ``impactor = "plate"`` adds a plate
  body moving along +z into the lowest lobe from below (lander fixed, 0.38-scale
  tests); ``impactor = "ground"`` adds the ground plane under the lowest lobe
  and gives lander and bags the impact velocity (flight drops).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SchemaError

GENERATORS = {}

#: Bag names of the pathfinder-tetra layout (bag Bi on the face opposite vertex Vi).
BAG_NAMES = ("B0", "B1", "B2", "B3")

PATHFINDER_DEFAULTS = {
    "edge": 2.5,  # tetrahedron edge [m]
    "lobe_radius": 0.9,  # [m]
    "ring_radius": 0.75,  # [m]
    "face_penetration": 0.04,  # lobes pressed into the face plane: lobe_radius - standoff [m]
    "cusp_height": 0.6,  # central cusp above the ring plane, fraction of lobe_radius
    "cusp_radius": 0.8,  # edge cusps from the bag axis, fraction of the face's inradius
    "hard_point_fraction": 0.25,  # lander hard points on each edge, fraction of the edge from either end
    "lander_mass": 330.0,
    "lander_inertia": [100.0, 100.0, 100.0],
    "lander_motion": "free",
    "bag_mass": 17.5,
    "bag_pressure": 10.62e3,
    "bag_temperature": 293.15,
    "numbers": {"B0": 4, "B1": 1, "B2": 2, "B3": 3},
    "tendon_bag": "B0",  # bag whose six tendons are F1..F6 (others F7..F24)
    "tendon_apex_first": False,  # tendon_bag's F3, F5 next to the apex vertex instead of the first edge (tendon_plan)
    "tendon_first_edge": None,  # the neighbour whose shared edge carries tendon_bag's tendons 1, 2 (default below)
    "tendon_EA": 2.0e5,  # [N]
    "tendon_damping": 0.0,
    "orifice_area": 0.05,
    "orifice_cd": 0.6,
    "rotation": None,  # {axis = [...], angle_deg = ...}
    "position": [0.0, 0.0, 0.0],
    "impactor": "ground",  # "ground" or "plate"
    "impact_speed": 15.0,
    "impact_bag": "B0",
    "plate_mass": 27.66,
    "gap": 1e-3,  # initial gap between impactor and the lowest lobe [m]
    "friction": 0.0,
    "fabric": None,  # {thickness, density, E, nu}
    "ground": None,  # extra keys of the generated ground surface: {incline_deg, downhill_azimuth_deg, rocks ...}
    "bag_volume": None,  # nominal gas volume of each bag [m^3]; default the union of its lobes
}


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _rot(axis, angle_deg):
    ax = _unit(axis)
    a = math.radians(angle_deg)
    K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def _quat(R):
    """Quaternion (w, x, y, z) of a rotation matrix."""
    tr = np.trace(R)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[0] = (R[k, j] - R[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (R[j, i] + R[i, j]) / s
    q[1 + k] = (R[k, i] + R[i, k]) / s
    return q


def tetra_vertices(edge: float) -> np.ndarray:
    """Vertices of a regular tetrahedron with centroid at the origin and V0 on +z."""
    r = edge * math.sqrt(6) / 4  # circumradius
    v = [np.array([0.0, 0.0, r])]
    z = -r / 3
    rho = math.sqrt(r * r - z * z)
    for k in range(3):
        a = math.radians(90 + 120 * k)
        v.append(np.array([rho * math.cos(a), rho * math.sin(a), z]))
    return np.array(v)


def _cap_area(h, R):
    return math.pi * h * (2 * R - h) if 0 < h < 2 * R else 0.0


_POSITIVE_KEYS = (
    "edge",
    "lobe_radius",
    "ring_radius",
    "lander_mass",
    "bag_mass",
    "bag_pressure",
    "bag_temperature",
    "tendon_EA",
    "plate_mass",
)


def _layout_values(raw: dict, source: str) -> dict:
    """The layout table over :data:`PATHFINDER_DEFAULTS`, checked (a ``SchemaError`` names the key)."""
    lay = dict(PATHFINDER_DEFAULTS)
    unknown = set(raw["layout"]) - set(lay) - {"kind"}
    if unknown:
        raise SchemaError(
            f"unknown layout key(s) {', '.join(sorted(unknown))}",
            source=source,
            field="key 'layout'",
            expected="the keys of the pathfinder-tetra layout (docs/simulator.md)",
        )
    lay.update({k: v for k, v in raw["layout"].items() if k != "kind"})
    for key in (*_POSITIVE_KEYS, "face_penetration", "hard_point_fraction", "cusp_radius", "cusp_height"):
        try:
            val = float(lay[key])
        except (TypeError, ValueError):
            raise SchemaError(f"{lay[key]!r} is not a number", source=source, field=f"key 'layout.{key}'") from None
        if key in _POSITIVE_KEYS and not val > 0:
            raise SchemaError(
                f"impossible value {val!r}", source=source, field=f"key 'layout.{key}'", expected="a positive number"
            )
    R = float(lay["lobe_radius"])
    if not 0 <= float(lay["face_penetration"]) < R:
        raise SchemaError(
            f"face_penetration {lay['face_penetration']} puts the lobes off their face",
            source=source,
            field="key 'layout.face_penetration'",
            expected=f"0 <= face_penetration < lobe_radius = {R}",
        )
    if not 0 < float(lay["hard_point_fraction"]) < 0.5:
        raise SchemaError(
            f"hard_point_fraction {lay['hard_point_fraction']} is off the edge's half",
            source=source,
            field="key 'layout.hard_point_fraction'",
            expected="a fraction of the edge in (0, 0.5)",
        )
    for key in ("tendon_bag", "tendon_first_edge", "impact_bag"):
        if lay[key] not in BAG_NAMES and not (key == "tendon_first_edge" and lay[key] is None):
            raise SchemaError(
                f"no bag {lay[key]!r}", source=source, field=f"key 'layout.{key}'", expected="B0, B1, B2 or B3"
            )
    if lay["tendon_first_edge"] == lay["tendon_bag"]:
        raise SchemaError(
            "a bag shares no edge with itself",
            source=source,
            field="key 'layout.tendon_first_edge'",
            expected=f"a bag other than tendon_bag = {lay['tendon_bag']}",
        )
    return lay


def hard_point(V: np.ndarray, a: int, b: int, fraction: float) -> np.ndarray:
    """Lander hard point on the edge V_a V_b, at ``fraction`` of the edge from V_a [m, lander frame]."""
    return V[a] + fraction * (V[b] - V[a])


def tendon_plan(i: int, first: int, apex_first: bool = False) -> list[tuple[int, int, int]]:
    """The six tendons of bag ``Bi``, numbered 1..6: (number, near vertex, far vertex of its edge).

    The face of ``Bi`` is the one opposite vertex ``Vi``; its three edges each carry two hard points
    (the JPL paper: six hard points per petal, twelve lander markers) and one cusp of the bag, tied to
    both.  Numbering (a choice the paper leaves open; it makes the mirror images about the plane
    through ``Vm`` and the middle of the first edge the pairs F1/F2, F3/F5, F4/F6): the first edge is
    the one shared with bag ``Bm`` (``m = first``), between vertices ``a < b``; F1 near ``a``, F2 near
    ``b``; F3 and F4 on edge ``a``-``Vm``, F5 and F6 on edge ``b``-``Vm``, F3 and F5 next to the first
    edge (``apex_first``: next to ``Vm``).

    Returns
    -------
    list of (number, near, far)
        The hard point of tendon ``number`` lies on edge (near, far) next to vertex ``near``.
    """
    a, b = sorted(set(range(4)) - {i, first})
    m = first
    if apex_first:
        return [(1, a, b), (2, b, a), (3, m, a), (4, a, m), (5, m, b), (6, b, m)]
    return [(1, a, b), (2, b, a), (3, a, m), (4, m, a), (5, b, m), (6, m, b)]


def _bag_frame(V, i):
    """(e1, e2, n) of bag ``Bi``: e1 toward the face's first vertex, n the face's outward normal."""
    face = [V[j] for j in range(4) if j != i]
    n = -_unit(V[i])
    cf = np.mean(face, axis=0)
    e1 = _unit(face[0] - cf)
    return e1, np.cross(n, e1), n


def _lobe_centres(V, i, s, ring):
    """Lobe centres of bag ``Bi`` in the lander frame (before the assembly rotation) [m]."""
    e1, e2, n = _bag_frame(V, i)
    cf = np.mean([V[j] for j in range(4) if j != i], axis=0)
    o = cf + s * n
    return [o + ring * (math.cos(math.radians(60 * k)) * e1 + math.sin(math.radians(60 * k)) * e2) for k in range(6)]


def _first_edge(i: int, lay: dict) -> int:
    """The neighbour ``m`` whose shared edge carries bag ``Bi``'s tendons 1 and 2.

    ``tendon_first_edge`` for ``tendon_bag``; otherwise (and by default) the bottom bag ``B0`` for a
    side bag, ``B1`` for the bottom bag.
    """
    if f"B{i}" == lay["tendon_bag"] and lay["tendon_first_edge"] is not None:
        return int(str(lay["tendon_first_edge"])[1])
    return 0 if i != 0 else 1


def _bag_geometry(V: np.ndarray, i: int, lay: dict) -> dict:
    """Bag ``Bi`` in the lander frame: origin, frame, lobe centres, cusps (bag frame) and its six tendons."""
    R = float(lay["lobe_radius"])
    s = R - float(lay["face_penetration"])  # standoff of the lobe centres from the face
    ring = float(lay["ring_radius"])
    e1, e2, n = _bag_frame(V, i)
    others = [j for j in range(4) if j != i]
    cf = np.mean(V[others], axis=0)
    origin = cf + s * n
    Rb = np.column_stack([e1, e2, n])
    inradius = float(np.linalg.norm(0.5 * (V[others[0]] + V[others[1]]) - cf))
    cusps = {"c": np.array([0.0, 0.0, float(lay["cusp_height"]) * R])}  # the valleys' junction, outer side
    for m in range(4):
        if m == i:
            continue
        edge = [j for j in others if j != m]  # the edge opposite V_m within the face
        mid = Rb.T @ (0.5 * (V[edge[0]] + V[edge[1]]) - origin)
        radial = _unit([mid[0], mid[1], 0.0])
        cusps[f"e{m}"] = float(lay["cusp_radius"]) * inradius * radial  # in the ring plane, toward the edge
    f = float(lay["hard_point_fraction"])
    first = _first_edge(i, lay)
    tendons = []
    apex_first = bool(lay["tendon_apex_first"]) and f"B{i}" == lay["tendon_bag"]
    for num, near, far in tendon_plan(i, first, apex_first):
        apex = (set(range(4)) - {i, near, far}).pop()  # the face vertex off this tendon's edge
        tendons.append(
            {"number": num, "cusp": f"e{apex}", "hard": f"h{near}{far}", "point": hard_point(V, near, far, f)}
        )
    return {
        "origin": origin,
        "frame": Rb,
        "normal": n,
        "face_centre": cf,
        "lobes": _lobe_centres(V, i, s, ring),
        "cusps": cusps,
        "tendons": tendons,
    }


def _pressure_wrench(geo: dict, i: int, geos: dict, lay: dict, pg: float) -> np.ndarray:
    """Force and moment [N, N m] about bag ``Bi``'s origin at rest, tendons excepted (lander frame).

    The kernel's own force model at t = 0 (equal pressures ``pg``): each lobe pressed into the face plane
    by ``h`` pushes out with ``pg pi h (2R - h)`` at its foot; each lobe overlapping a lobe of another bag
    is pushed off it with ``pi a^2 pg`` (the JPL paper eq. 2, corrected) at the intersection plane.
    """
    from .geometry import lens

    R = float(lay["lobe_radius"])
    h = float(lay["face_penetration"])
    o = geo["origin"]
    F = np.zeros(3)
    M = np.zeros(3)
    for c in geo["lobes"]:
        if h > 0:
            f = pg * _cap_area(h, R) * geo["normal"]
            F += f
            M += np.cross(c - (R - h) * geo["normal"] - o, f)
        for j, other in geos.items():
            if j == i:
                continue
            for c2 in other["lobes"]:
                d = float(np.linalg.norm(c - c2))
                if 1e-12 < d < 2 * R:
                    u = (c - c2) / d
                    f = math.pi * lens(d, R, R)[2] * pg * u
                    F += f
                    M += np.cross(0.5 * (c + c2) - o, f)
    return np.concatenate([F, M])


def rest_tensions(geo: dict, wrench: np.ndarray) -> tuple[np.ndarray, float]:
    """Tendon tensions [N] that hold a bag at rest against ``wrench`` (force, moment about its origin).

    Six tension-only tendons and six equilibrium equations: a bounded linear least-squares solve
    (``scipy.optimize.lsq_linear``, tensions >= 0) of ``sum_k T_k [u_k, r_k x u_k] = -wrench``.

    Returns
    -------
    tensions : ndarray
        One per entry of ``geo["tendons"]`` [N].
    residual : float
        Norm of the unbalanced force [N] (moments divided by the lobe ring's scale are counted alike).
    """
    from scipy.optimize import lsq_linear

    o, Rb = geo["origin"], geo["frame"]
    cols = []
    for t in geo["tendons"]:
        p = Rb @ geo["cusps"][t["cusp"]] + o
        u = _unit(t["point"] - p)
        cols.append(np.concatenate([u, np.cross(p - o, u)]))
    A = np.column_stack(cols)
    scale = max(float(np.max(np.abs(A[3:]))), 1e-9)  # moments to forces, for a balanced least squares
    W = np.diag([1.0, 1.0, 1.0, 1 / scale, 1 / scale, 1 / scale])
    sol = lsq_linear(W @ A, -W @ wrench, bounds=(0.0, np.inf), method="bvls")
    return sol.x, float(np.linalg.norm(W @ (A @ sol.x + wrench)))


def _bag_entries(name: str, geo: dict, tensions, numbers: dict, lay: dict, Rtot, offset) -> tuple:
    """The body, bag and tendon entries of one bag (its tendon numbers from ``numbers``)."""
    R = float(lay["lobe_radius"])
    ring = float(lay["ring_radius"])
    markers = [{"name": k, "position": np.asarray(v).tolist()} for k, v in geo["cusps"].items()]
    tendons = [
        {
            "name": f"{name}_T{t['number']}",
            "number": numbers[t["number"]],
            "start": f"{name}.{t['cusp']}",
            "end": f"lander.{t['hard']}",
            "EA": float(lay["tendon_EA"]),
            "preload": float(T),
            "damping": float(lay["tendon_damping"]),
        }
        for t, T in zip(geo["tendons"], tensions)
    ]
    m = float(lay["bag_mass"])
    inertia = m * (ring**2 + 0.4 * R**2)
    body = {
        "name": name,
        "mass": m,
        "inertia": [0.5 * inertia, 0.5 * inertia, inertia],
        "position": (offset + Rtot @ geo["origin"]).tolist(),
        "attitude": _quat(Rtot @ geo["frame"]),
        "markers": markers,
    }
    lobes = [
        {
            "name": f"L{k}",
            "center": [ring * math.cos(math.radians(60 * k)), ring * math.sin(math.radians(60 * k)), 0.0],
            "radius": R,
        }
        for k in range(6)
    ]
    bag = {
        "name": name,
        "number": int(lay["numbers"][name]),
        "body": name,
        "lobes": lobes,
        "pressure": float(lay["bag_pressure"]),
        "temperature": float(lay["bag_temperature"]),
    }
    if lay["bag_volume"] is not None:
        bag["volume"] = float(lay["bag_volume"])
    if lay["fabric"] is not None:
        bag["fabric"] = dict(lay["fabric"])
    return body, bag, tendons


def _tendon_numbers(name: str, lay: dict, counter: list) -> dict:
    """Channel number of each of a bag's tendons 1..6: F1..F6 on ``tendon_bag``, F7.. on the others."""
    if name == lay["tendon_bag"]:
        return {k: k for k in range(1, 7)}
    out = {k: counter[0] + k - 1 for k in range(1, 7)}
    counter[0] += 6
    return out


def _bags(lay: dict, V: np.ndarray, Rtot: np.ndarray, offset: np.ndarray, pg: float, gravity, source: str) -> dict:
    """Bodies, bags, tendons, face surfaces and orifices of the four bags, tendons preloaded to rest."""
    geos = {i: _bag_geometry(V, i, lay) for i in range(4)}
    g_lander = Rtot.T @ np.asarray(gravity, dtype=float)  # gravity in the lander frame [m/s^2]
    if lay["lander_motion"] != "fixed":
        g_lander = np.zeros(3)  # a free assembly falls as one: no weight in its own frame
    out = {"bodies": [], "bags": [], "tendons": [], "surfaces": [], "orifices": [], "markers": []}
    f = float(lay["hard_point_fraction"])
    for a in range(4):
        for b in range(4):
            if a != b:
                out["markers"].append({"name": f"h{a}{b}", "position": hard_point(V, a, b, f).tolist()})
    counter = [7]
    for i, geo in geos.items():
        name = f"B{i}"
        wrench = _pressure_wrench(geo, i, geos, lay, pg)
        wrench[:3] += float(lay["bag_mass"]) * g_lander
        tensions, residual = rest_tensions(geo, wrench)
        if residual > 1e-6 * max(float(np.linalg.norm(wrench)), 1.0):
            raise SchemaError(
                f"the tendons of bag {name} cannot hold it at rest (unbalanced {residual:.3g} N)",
                source=source,
                field="key 'layout'",
                expected="cusps and hard points whose tendons pull the bag onto its face",
            )
        body, bag, tendons = _bag_entries(name, geo, tensions, _tendon_numbers(name, lay, counter), lay, Rtot, offset)
        out["bodies"].append(body)
        out["bags"].append(bag)
        out["tendons"] += tendons
        out["surfaces"].append(
            {
                "name": f"face{i}",
                "kind": "plane",
                "body": "lander",
                "point": geo["face_centre"].tolist(),
                "normal": geo["normal"].tolist(),
                "bags": [name],
            }
        )
        if i > 0:
            out["orifices"].append(
                {
                    "name": f"orifice_B0_{name}",
                    "between": ["B0", name],
                    "area": float(lay["orifice_area"]),
                    "cd": float(lay["orifice_cd"]),
                }
            )
    return out


def _lowest_point(bodies: list, bags: list) -> float:
    """World z [m] of the lowest lobe bottom of the assembly."""
    lows = []
    for body, bag in zip(bodies, bags):
        q = body["attitude"]
        Rw = _quat_to_matrix(q)
        for lobe in bag["lobes"]:
            c = np.asarray(body["position"]) + Rw @ np.asarray(lobe["center"])
            lows.append(c[2] - lobe["radius"])
    return min(lows)


def _quat_to_matrix(q) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _impactor(lay: dict, parts: dict, offset: np.ndarray, source: str) -> dict:
    """The plate (0.38-scale tests) or the ground (flight drops) under the lowest lobe, and ``impact``."""
    zlow = _lowest_point(parts["bodies"][1:], parts["bags"])
    gap = float(lay["gap"])
    speed = float(lay["impact_speed"])
    if lay["impactor"] == "plate":
        parts["bodies"].append(
            {
                "name": "plate",
                "mass": float(lay["plate_mass"]),
                "motion": "axis",
                "axis": [0.0, 0.0, 1.0],
                "position": [float(offset[0]), float(offset[1]), zlow - gap],
            }
        )
        parts["surfaces"].append(
            {
                "name": "plate",
                "kind": "plane",
                "body": "plate",
                "normal": [0.0, 0.0, 1.0],
                "friction": float(lay["friction"]),
            }
        )
        return {
            "body": "plate",
            "surface": "plate",
            "bag": lay["impact_bag"],
            "payload": "lander",
            "speed": speed,
            "direction": [0.0, 0.0, 1.0],
        }
    if lay["impactor"] != "ground":
        raise SchemaError(
            f"unknown impactor {lay['impactor']!r}",
            source=source,
            field="key 'layout.impactor'",
            expected="'plate' or 'ground'",
        )
    extra = lay["ground"] or {}
    if not isinstance(extra, dict):
        raise SchemaError(
            "layout.ground must be a table of ground surface keys",
            source=source,
            field="key 'layout.ground'",
            expected="{incline_deg = 60.0, rocks = [...]}",
        )
    # the ground by its slope (level here), placed to leave `gap` below the nearest lobe, so that
    # an override of surfaces.ground.incline_deg or .rocks keeps the bags clear of it at the start
    ground = {
        "name": "ground",
        "kind": "plane",
        "body": "world",
        "point": [float(offset[0]), float(offset[1]), zlow - gap],
        "incline_deg": 0.0,
        "clearance": gap,
        "friction": float(lay["friction"]),
    }
    ground.update(extra)
    parts["surfaces"].append(ground)
    for b in parts["bodies"]:
        b["velocity"] = [0.0, 0.0, -speed]
        b.setdefault("angular_velocity", [0.0, 0.0, 0.0])  # so that config.bodies.<b>.angular_velocity.<i> works
    return {"body": "lander", "surface": "ground", "bag": lay["impact_bag"], "payload": "world"}


def pathfinder_tetra(raw: dict, source: str) -> dict:
    """Expand a ``pathfinder-tetra`` layout (module docstring) into bodies, bags, tendons and surfaces."""
    lay = _layout_values(raw, source)
    V = tetra_vertices(float(lay["edge"]))
    Rtot = np.eye(3) if lay["rotation"] is None else _rot(lay["rotation"]["axis"], lay["rotation"]["angle_deg"])
    offset = np.asarray(lay["position"], dtype=float)
    pamb = float(raw.get("ambient", {}).get("pressure", 0.0))
    pg = float(lay["bag_pressure"]) - pamb
    gravity = raw.get("gravity", [0.0, 0.0, -9.80665])  # the schema's default
    parts = _bags(lay, V, Rtot, offset, pg, gravity, source)
    lander = {
        "name": "lander",
        "mass": float(lay["lander_mass"]),
        "inertia": list(lay["lander_inertia"]),
        "position": offset.tolist(),
        "attitude": _quat(Rtot),
        "motion": lay["lander_motion"],
        "markers": parts.pop("markers"),
    }
    parts["bodies"].insert(0, lander)
    impact = _impactor(lay, parts, offset, source)
    out = dict(raw)
    for key in ("bodies", "bags", "tendons", "surfaces", "orifices"):
        out[key] = parts[key] + list(raw.get(key, []))
    out.setdefault("impact", impact)
    return out


GENERATORS["pathfinder-tetra"] = pathfinder_tetra


def expand(raw: dict, source: str) -> dict:
    """Expand ``raw["layout"]`` (if any) into the explicit configuration keys."""
    layout = raw.get("layout")
    if layout is None:
        return raw
    if not isinstance(layout, dict):
        raise SchemaError("[layout] must be a table", source=source, field="key 'layout'")
    kind = layout.get("kind")
    if kind not in GENERATORS:
        raise SchemaError(
            f"unknown layout kind {kind!r}",
            source=source,
            field="key 'layout.kind'",
            expected="one of " + ", ".join(GENERATORS),
        )
    return GENERATORS[kind](raw, source)
