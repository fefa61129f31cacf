"""The pathfinder-tetra layout against the JPL paper's description of the lander, bags and tendons.

"Simulation of Airbag Impact Dynamics for Mars Landing" (Salama et al., JPL), sec. 3: the lander is
defined by twelve markers to which the tendons of all four airbags are connected; each airbag has
four cusp markers where the tendons join; internal tendons tie the cusps to six hard points on each
petal; before impact the system is in quasi-static equilibrium.
"""

from collections import Counter

import numpy as np
import pytest

from correlate.errors import SchemaError
from correlate.sim import simulate
from correlate.sim.assemble import quat_from, rotmat
from correlate.sim.config import load_config
from correlate.sim.layouts import tendon_plan

PRESETS = ["pathfinder-t1-flat", "pathfinder-t2-oblique", "pathfinder-t3-bottom", "pathfinder-t4-side"]


def _markers(cfg, body):
    return {m.name for m in cfg.body(body).markers}


def test_marker_and_tendon_counts_are_the_papers():
    cfg = load_config("pathfinder-t3-bottom")
    hard = _markers(cfg, "lander")
    assert len(hard) == 12  # "twelve markers, to which tendons of all four airbags are connected"
    for i in range(4):
        assert len(_markers(cfg, f"B{i}")) == 4  # "four markers at the cusp points"
    ends = Counter(t.end for t in cfg.tendons)
    assert len(cfg.tendons) == 24 and len(ends) == 12
    for end, n in ends.items():
        # each hard point sits on an edge, shared by the two petals that meet there
        bags = {t.start.split(".")[0] for t in cfg.tendons if t.end == end}
        assert n == 2 and len(bags) == 2, end
    for i in range(4):
        mine = {t.end for t in cfg.tendons if t.start.startswith(f"B{i}.")}
        assert len(mine) == 6  # "six hard points on each petal"


def test_tendon_plan_pairs_are_mirror_images():
    # F1/F2, F3/F5, F4/F6 swap under the exchange of the first edge's two vertices a <-> b
    for i in range(4):
        for first in set(range(4)) - {i}:
            for apex_first in (False, True):
                plan = {num: (near, far) for num, near, far in tendon_plan(i, first, apex_first)}
                a, b = plan[1]
                swap = {a: b, b: a}
                for p, q in ((1, 2), (3, 5), (4, 6)):
                    near, far = plan[p]
                    assert plan[q] == (swap.get(near, near), swap.get(far, far))
                assert len({frozenset(v) for v in plan.values()}) == 3  # three edges, two tendons each


@pytest.mark.parametrize("preset", PRESETS)
def test_rest_state_is_at_rest(preset):
    # the impactor well away: the tendon forces must not swing before contact (< 5 % of the peak),
    # the kernel's own forces checking the layout's solved equilibrium
    gap = 0.1 if "t1" in preset or "t2" in preset else 0.3  # [m]: 7-20 ms of approach
    run = simulate(preset, overrides={"config.layout.gap": gap})
    f = run.meta["features"]
    t_contact = f["t_contact_s"]
    assert t_contact > 0.5 * gap / f["impact_velocity_m_s"]
    for k in range(1, 7):
        ch = run[f"F{k}"]
        before = ch.values[ch.time < t_contact]
        assert before.size > 20
        swing = float(before.max() - before.min())
        assert swing < 0.05 * f[f"F{k}_peak_N"], (k, swing)


def test_initial_tendon_loads_in_the_papers_range():
    # Table 1: test 300-400 N, analysis 308-540 N, from the same inflation pressure (8.1 kPa)
    f = simulate("pathfinder-t1-flat").meta["features"]
    for k in (1, 2, 4):
        assert 300 <= f[f"F{k}_initial_N"] <= 540


def test_neighbouring_bags_barely_touch_at_rest():
    # plausible mutual contact: the lobes of neighbouring bags (squeezed together along the lander edges)
    # overlap by less than a quarter of their radius (0.38 scale, 5.4 cm of 26; the earlier ring put 8 cm)
    cfg = load_config("pathfinder-t1-flat")
    centres = {}
    for bag in cfg.bags:
        body = cfg.body(bag.body)
        Rm = rotmat(quat_from(body))
        centres[bag.name] = [np.asarray(body.position) + Rm @ np.asarray(lobe.center) for lobe in bag.lobes]
    R = cfg.bags[0].lobes[0].radius
    overlap = max(
        2 * R - float(np.linalg.norm(c1 - c2))
        for a in centres
        for b in centres
        if a < b
        for c1 in centres[a]
        for c2 in centres[b]
    )
    assert 0 < overlap < 0.25 * R


def test_side_bag_tendons_come_in_mirror_pairs():
    # Table 3's instrumented bag is a side bag (preset): an upright landing is mirror symmetric about
    # the plane through the top vertex and the middle of the bag's bottom edge
    f = simulate("pathfinder-t3-bottom").meta["features"]
    for p, q in ((1, 2), (3, 5), (4, 6)):
        assert f[f"F{p}_peak_N"] == pytest.approx(f[f"F{q}_peak_N"], rel=1e-3)


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("hard_point_fraction", 0.7, "layout.hard_point_fraction"),
        ("tendon_first_edge", "B1", "layout.tendon_first_edge"),
        ("tendon_bag", "B7", "layout.tendon_bag"),
        ("face_penetration", 0.9, "layout.face_penetration"),
        ("hard_point_fraction", "a quarter", "layout.hard_point_fraction"),
    ],
)
def test_bad_layout_values_name_the_key(key, value, field):
    with pytest.raises(SchemaError, match=field.replace(".", r"\.")):
        load_config("pathfinder-t4-side", {f"config.layout.{key}": value})
