"""Layout generators: a few geometric parameters expanded into bodies, bags, tendons.

A configuration may hold a ``[layout]`` table; its ``kind`` names a generator
that writes the explicit ``bodies``, ``bags``, ``tendons``, ``orifices`` and
``surfaces`` entries (appended to any the file gives).  The layout parameters
are part of the parameter namespace (``config.layout.lobe_radius`` ...), so a
calibration can move a dimension and every derived position follows.

``pathfinder-tetra`` (the JPL paper sec. 3): a tetrahedral lander (one rigid body)
with one six-lobe airbag (one rigid body each) on each of its four faces.

- Lander frame: centroid at the origin, vertex V0 up (+z), so the face
  opposite V0 (bag ``B0``) is the bottom face; bag ``Bi`` sits on the face
  opposite vertex Vi.
- Each bag: six lobes of radius ``lobe_radius`` on a ring of radius
  ``ring_radius`` in a plane parallel to its face (lobes 0, 2, 4 point at the
  face's vertices), merged into one chamber.  The lobes press on the face
  plane (a plane surface on the lander, the JPL paper's "inward pressure resultants
  normal to the lander faces") with the initial penetration
  ``face_penetration``.
- Markers (the JPL paper: cusp points where the tendons join): a central cusp on
  the bag's outer side and three cusps toward the face vertices; the lander has
  three hard points per face, half-way from the face centroid to its vertices.
- Tendons per bag: central cusp to each hard point (bag tendons 1-3) and each
  vertex cusp to its hard point (4-6); tension only, axial stiffness
  ``tendon_EA``.  Preloads put each bag in static equilibrium with its face
  pressure force (``tendon_split`` of it carried by tendons 1-3) plus the
  normal resultant of the contact forces of neighbouring bags whose lobes
  overlap at t = 0 (``preload_bag_contact``), so that the assembly starts in
  static equilibrium instead of with a starting transient.
- Gas volume: the union of the six lobes, or ``bag_volume`` (the lobes are
  the JPL paper's contact markers; the chamber volume of eq. 8 is a separate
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

PATHFINDER_DEFAULTS = {
    "edge": 2.5,  # tetrahedron edge [m]
    "lobe_radius": 0.9,  # [m]
    "ring_radius": 0.75,  # [m]
    "face_penetration": 0.04,  # lobes pressed into the face plane: lobe_radius - standoff [m]
    "cusp_height": 0.6,  # central cusp above the ring plane, fraction of lobe_radius
    "cusp_radius": 0.8,  # vertex cusps: fraction of the hard-point radius
    "lander_mass": 330.0,
    "lander_inertia": [100.0, 100.0, 100.0],
    "lander_motion": "free",
    "bag_mass": 17.5,
    "bag_pressure": 10.62e3,
    "bag_temperature": 293.15,
    "numbers": {"B0": 4, "B1": 1, "B2": 2, "B3": 3},
    "tendon_bag": "B0",  # bag whose six tendons are F1..F6 (others F7..F24)
    "tendon_EA": 2.0e5,  # [N]
    "tendon_split": 0.5,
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
    "preload_bag_contact": True,
    "ground": None,  # extra keys of the generated ground surface: {incline_deg, downhill_azimuth_deg, rocks ...}
    "bag_volume": None,  # nominal gas volume of each bag [m^3]; default the union of its lobes  # tendon preloads also balance the initial bag-to-bag contact forces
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


def pathfinder_tetra(raw: dict, source: str) -> dict:  # noqa: C901  (to split: issue 10)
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
    for key in (
        "edge",
        "lobe_radius",
        "ring_radius",
        "lander_mass",
        "bag_mass",
        "bag_pressure",
        "bag_temperature",
        "tendon_EA",
        "plate_mass",
    ):
        try:
            val = float(lay[key])
        except (TypeError, ValueError):
            raise SchemaError(f"{lay[key]!r} is not a number", source=source, field=f"key 'layout.{key}'") from None
        if not val > 0:
            raise SchemaError(
                f"impossible value {val!r}", source=source, field=f"key 'layout.{key}'", expected="a positive number"
            )
    R = float(lay["lobe_radius"])
    s = R - float(lay["face_penetration"])  # standoff of the lobe centres from the face
    if not 0 < s <= R:
        raise SchemaError(
            f"face_penetration {lay['face_penetration']} puts the lobes off their face",
            source=source,
            field="key 'layout.face_penetration'",
            expected=f"0 <= face_penetration < lobe_radius = {R}",
        )
    if not 0 <= float(lay["tendon_split"]) <= 1:
        raise SchemaError("tendon_split must lie in [0, 1]", source=source, field="key 'layout.tendon_split'")
    edge = float(lay["edge"])
    V = tetra_vertices(edge)
    Rtot = np.eye(3) if lay["rotation"] is None else _rot(lay["rotation"]["axis"], lay["rotation"]["angle_deg"])
    origin = np.asarray(lay["position"], dtype=float)
    pamb = float(raw.get("ambient", {}).get("pressure", 0.0))
    pg = float(lay["bag_pressure"]) - pamb

    lander_markers, bodies, bags, tendons, surfaces, orifices = [], [], [], [], [], []
    tnum = 7
    for i in range(4):
        name = f"B{i}"
        face = [V[j] for j in range(4) if j != i]
        n = -_unit(V[i])  # outward normal of the face opposite V_i
        cf = np.mean(face, axis=0)
        e1 = _unit(face[0] - cf)
        e2 = np.cross(n, e1)
        Rb = np.column_stack([e1, e2, n])  # bag frame in the lander frame
        bag_origin = cf + s * n
        # lander hard points and face plane
        hard = []
        for j, vert in enumerate(face):
            hp = cf + 0.5 * (vert - cf)
            lander_markers.append({"name": f"{name}h{j}", "position": hp.tolist()})
            hard.append(hp)
        surfaces.append(
            {
                "name": f"face{i}",
                "kind": "plane",
                "body": "lander",
                "point": cf.tolist(),
                "normal": n.tolist(),
                "bags": [name],
            }
        )
        rho = float(lay["ring_radius"])
        lobes = []
        for k in range(6):
            th = math.radians(60 * k)
            lobes.append({"name": f"L{k}", "center": [rho * math.cos(th), rho * math.sin(th), 0.0], "radius": R})
        # cusps: central (outer side) and toward the face vertices
        r_h = 0.5 * edge / math.sqrt(3)
        markers = [{"name": "c", "position": [0.0, 0.0, float(lay["cusp_height"]) * R]}]
        for j in range(3):
            th = math.radians(120 * j)
            rc = float(lay["cusp_radius"]) * r_h
            markers.append({"name": f"s{j}", "position": [rc * math.cos(th), rc * math.sin(th), 0.0]})
        # static equilibrium with the face pressure force and the initial bag-to-bag contact forces
        F_face = pg * 6 * _cap_area(R - s, R)
        if lay["preload_bag_contact"]:
            F_face += _bag_contact_normal_force(V, i, s, R, float(lay["ring_radius"]), pg)

        def pos_w(p, Rb=Rb, bag_origin=bag_origin):  # bag frame -> lander frame
            return Rb @ np.asarray(p) + bag_origin

        tdirs_c, tdirs_s = [], []
        for j in range(3):
            tdirs_c.append(_unit(hard[j] - pos_w(markers[0]["position"])))
            tdirs_s.append(_unit(hard[j] - pos_w(markers[1 + j]["position"])))
        comp_c = sum(float(-d @ n) for d in tdirs_c)
        comp_s = sum(float(-d @ n) for d in tdirs_s)
        split = float(lay["tendon_split"])
        if comp_c <= 0 or comp_s <= 0:
            raise SchemaError(
                "tendons do not pull the bag toward its face with this geometry",
                source=source,
                field="key 'layout'",
                expected="cusp_height > 0 and cusps beyond the face plane",
            )
        T_c = F_face * split / comp_c
        T_s = F_face * (1 - split) / comp_s
        for j in range(3):
            for grp, T in (("c", T_c), (f"s{j}", T_s)):
                num = None
                if name == lay["tendon_bag"]:
                    num = 1 + j if grp == "c" else 4 + j
                else:
                    num = tnum
                    tnum += 1
                tendons.append(
                    {
                        "name": f"{name}_{grp}_h{j}",
                        "number": num,
                        "start": f"{name}.{grp}",
                        "end": f"lander.{name}h{j}",
                        "EA": float(lay["tendon_EA"]),
                        "preload": max(T, 0.0),
                        "damping": float(lay["tendon_damping"]),
                    }
                )
        m = float(lay["bag_mass"])
        inertia = m * (rho**2 + 0.4 * R**2)
        bag_body = {
            "name": name,
            "mass": m,
            "inertia": [0.5 * inertia, 0.5 * inertia, inertia],
            "position": (origin + Rtot @ bag_origin).tolist(),
            "attitude": _quat(Rtot @ Rb),
            "markers": markers,
        }
        bodies.append(bag_body)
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
        bags.append(bag)
        if i > 0:
            orifices.append(
                {
                    "name": f"orifice_B0_{name}",
                    "between": ["B0", name],
                    "area": float(lay["orifice_area"]),
                    "cd": float(lay["orifice_cd"]),
                }
            )
    lander = {
        "name": "lander",
        "mass": float(lay["lander_mass"]),
        "inertia": list(lay["lander_inertia"]),
        "position": origin.tolist(),
        "attitude": _quat(Rtot),
        "motion": lay["lander_motion"],
        "markers": lander_markers,
    }
    bodies.insert(0, lander)

    # impactor under the lowest lobe (world z)
    lows = []
    for b, bag in zip(bodies[1:], bags):
        Rw = Rtot @ np.column_stack(_bag_frame(V, int(b["name"][1])))
        for lobe in bag["lobes"]:
            c = np.asarray(b["position"]) + Rw @ np.asarray(lobe["center"])
            lows.append(c[2] - R)
    zlow = min(lows)
    gap = float(lay["gap"])
    speed = float(lay["impact_speed"])
    if lay["impactor"] == "plate":
        bodies.append(
            {
                "name": "plate",
                "mass": float(lay["plate_mass"]),
                "motion": "axis",
                "axis": [0.0, 0.0, 1.0],
                "position": [float(origin[0]), float(origin[1]), zlow - gap],
            }
        )
        surfaces.append(
            {
                "name": "plate",
                "kind": "plane",
                "body": "plate",
                "normal": [0.0, 0.0, 1.0],
                "friction": float(lay["friction"]),
            }
        )
        impact = {
            "body": "plate",
            "surface": "plate",
            "bag": lay["impact_bag"],
            "payload": "lander",
            "speed": speed,
            "direction": [0.0, 0.0, 1.0],
        }
    elif lay["impactor"] == "ground":
        # the ground by its slope (level here), placed to leave `gap` below the nearest lobe, so that
        # an override of surfaces.ground.incline_deg or .rocks keeps the bags clear of it at the start
        surfaces.append(
            {
                "name": "ground",
                "kind": "plane",
                "body": "world",
                "point": [float(origin[0]), float(origin[1]), zlow - gap],
                "incline_deg": 0.0,
                "clearance": gap,
                "friction": float(lay["friction"]),
            }
        )
        extra = lay["ground"] or {}
        if not isinstance(extra, dict):
            raise SchemaError(
                "layout.ground must be a table of ground surface keys",
                source=source,
                field="key 'layout.ground'",
                expected="{incline_deg = 60.0, rocks = [...]}",
            )
        surfaces[-1].update(extra)
        for b in bodies:
            b["velocity"] = [0.0, 0.0, -speed]
            b.setdefault("angular_velocity", [0.0, 0.0, 0.0])  # so that config.bodies.<b>.angular_velocity.<i> works
        impact = {"body": "lander", "surface": "ground", "bag": lay["impact_bag"], "payload": "world"}
    else:
        raise SchemaError(
            f"unknown impactor {lay['impactor']!r}",
            source=source,
            field="key 'layout.impactor'",
            expected="'plate' or 'ground'",
        )
    out = dict(raw)
    out["bodies"] = bodies + list(raw.get("bodies", []))
    out["bags"] = bags + list(raw.get("bags", []))
    out["tendons"] = tendons + list(raw.get("tendons", []))
    out["surfaces"] = surfaces + list(raw.get("surfaces", []))
    out["orifices"] = orifices + list(raw.get("orifices", []))
    out.setdefault("impact", impact)
    return out


def _lobe_centres(V, i, s, R, ring):
    """Lobe centres of bag ``Bi`` in the lander frame (before the assembly rotation)."""
    e1, e2, n = _bag_frame(V, i)
    cf = np.mean([V[j] for j in range(4) if j != i], axis=0)
    o = cf + s * n
    return [o + ring * (math.cos(math.radians(60 * k)) * e1 + math.sin(math.radians(60 * k)) * e2) for k in range(6)]


def _bag_contact_normal_force(V, i, s, R, ring, pg):
    """Outward (along bag ``Bi``'s face normal) resultant of the initial lobe-lobe contact forces on ``Bi`` [N].

    Neighbouring bags whose lobes overlap at t = 0 press on each other with
    ``pi a^2 p_g`` (the JPL paper eq. 2, corrected; equal pressures) along the line
    of centres.  By the three-fold and mirror symmetry of a face the in-plane
    parts and the moments cancel, so the tendons need only carry this normal
    component in addition to the face force for the bag to start at rest.
    """
    from .geometry import lens

    n = _bag_frame(V, i)[2]
    mine = _lobe_centres(V, i, s, R, ring)
    total = 0.0
    for j in range(4):
        if j == i:
            continue
        for c2 in _lobe_centres(V, j, s, R, ring):
            for c1 in mine:
                dvec = c1 - c2
                d = float(np.linalg.norm(dvec))
                if d < 2 * R:
                    a2 = lens(d, R, R)[2]
                    total += math.pi * a2 * pg * float(dvec @ n) / d
    return total


def _bag_frame(V, i):
    face = [V[j] for j in range(4) if j != i]
    n = -_unit(V[i])
    cf = np.mean(face, axis=0)
    e1 = _unit(face[0] - cf)
    return e1, np.cross(n, e1), n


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
