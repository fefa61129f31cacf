"""Contact patch of merged lobes: a bag's patch on the impact surface smaller than the sum of its spheres' caps."""

from __future__ import annotations

from numba import njit

from ..geometry import cap_volume
from ..model import Effect, Parameter, register_effect


@njit(cache=True, error_model="numpy")
def merged_patch_geometry(t, y, dy, K, S, P, po, so):
    phi = P[po]
    keep = 1.0 - phi
    ncs = K.cs_lobe.shape[0]
    impact = -1  # the impact surface: that of the contacts which count for the impact events
    for k in range(ncs):
        if K.cs_event[k] != 0:
            impact = K.cs_surf[k]
            break
    for k in range(ncs):
        # every bag's lobes on the impact plane (not the lander faces; a rock's lens is left as it is)
        if K.cs_surf[k] != impact or S.cs_A[k] == 0.0 or K.sf_kind[impact] != 0 or S.cs_rock[k] >= 0:
            continue
        l = K.cs_lobe[k]
        c = K.lb_chamber[l]
        A = S.cs_A[k]
        # give back the share phi of the cap's volume loss and of its rate: the work p dV stays F dh
        S.Vg[c] += phi * cap_volume(S.cs_h[k], K.lb_R[l])
        S.dVg[c] += phi * A * S.cs_hdot[k]
        S.cs_A[k] = keep * A
        S.cs_Adot[k] *= keep
        S.cs_dVdh[k] *= keep


class MergedLobePatch(Effect):
    """A bag's contact patch on the impact surface is smaller than the sum of its spherical lobes' caps.

    The reduced-order model presses each lobe, a sphere of radius ``R``, into the
    impact surface: cap area ``A = pi h (2R - h)``, volume ``pi h^2 (3R - h) / 3``
    (the JPL paper, "Simulation of Airbag Impact Dynamics for Mars Landing", eq. 6
    and its ground reaction ``R_n = p A``).  The real bag's six lobes are merged
    into one envelope: where neighbouring lobes' caps would overlap, the fabric
    spans one flattened patch, so the area on the surface grows more slowly with
    the stroke than the sum of the caps.  The effect scales the patch of every
    lobe on the impact plane (ground or plate; not the lander faces) by ``1 - phi`` and its volume
    loss alike (rock contacts keep their lens), so that the work of the gas, ``p dV = p (1 - phi) A dh``, is the
    work of the reaction ``F dh``: a longer stroke at a higher pressure for the
    same arrest (the signature Table 4 shows: stroke and impacted-bag pressure
    both too low in the model).
    """

    name = "merged_lobe_patch"
    source = (
        "the JPL paper eqs. 6 and the ground reaction (cap area and volume of a lobe on the ground), "
        "with the lobes' merged envelope; docs/pathfinder_calibration.md"
    )
    equation = "A_contact = (1 - phi) pi h (2R - h); dV_contact = (1 - phi) pi h^2 (3R - h) / 3 (impact surface)"
    parameters = (
        Parameter(
            "phi",
            "-",
            0.2,
            (0.0, 0.9),
            0.0,
            "linear",
            "share of the spheres' cap area the merged patch lacks on the impact plane",
        ),
    )
    geometry = merged_patch_geometry

    @classmethod
    def cannot_act(cls, config) -> str | None:
        if config.impact is None:
            return "no impact ([impact])"
        surface = next((s for s in config.surfaces if s.name == config.impact.surface), None)
        if surface is None or surface.kind != "plane":
            return "the impact surface is not a plane"
        # lobes merge into one envelope only where a bag has neighbouring lobes: one lobe's patch is its cap
        touching = [b for b in config.bags if surface.bags is None or b.name in surface.bags]
        if not any(len(b.lobes) >= 2 for b in touching):
            return "no bag with two or more lobes on the impact surface"
        return None


register_effect(MergedLobePatch, builtin=True)
