"""Fabric effects: elasticity (volume compliance), mass at contact, skin compliance at tendon junctions,
damping of the wrapped fabric."""

from __future__ import annotations

from numba import njit

from ..kernel import apply_contact_force, apply_force
from ..model import Effect, Parameter, register_effect


@njit(cache=True, error_model="numpy")
def elasticity_geometry(t, y, dy, K, S, P, po, so):
    f = P[po]
    for c in range(S.C.shape[0]):
        S.C[c] += f * K.ch_compliance[c]


class FabricElasticity(Effect):
    """Volume compliance of the elastic fabric: the chamber grows with gauge pressure.

    ``V = V_geom + k C_m (p - p_0)``, with the membrane compliance of a
    pressurised sphere of radius r, wall thickness t, modulus E, Poisson ratio
    nu: ``C_m = dV/dp = 3 V r (1 - nu) / (2 E t)`` (from the fabric table of the
    configuration).  Conservative: lower, later pressure peak, longer stroke.
    """

    name = "fabric_elasticity"
    source = "thin-membrane sphere (hoop strain p r (1 - nu) / (2 E t)); fabric data the AFRL report Table I"
    equation = "V += k * 3 V r (1 - nu) / (2 E t) * (p - p0)"
    parameters = (
        Parameter(
            "k", "-", 1.0, (0.0, 20.0), 0.0, "linear", "multiplier of the membrane compliance computed from the fabric"
        ),
    )
    geometry = elasticity_geometry


@njit(cache=True, error_model="numpy")
def fabric_mass_forces(t, y, dy, K, S, P, po, so):
    f = P[po]
    for k in range(K.cs_lobe.shape[0]):
        if S.cs_A[k] == 0.0:
            continue
        adot = S.cs_Adot[k]
        hdot = S.cs_hdot[k]
        if adot <= 0.0 or hdot <= 0.0:
            continue
        l = K.cs_lobe[k]
        c = K.lb_chamber[l]
        # momentum of the skin brought to rest on the surface per unit time
        Fn = f * K.ch_sigma[c] * adot * hdot
        fx = Fn * S.cs_n[k, 0]
        fy = Fn * S.cs_n[k, 1]
        fz = Fn * S.cs_n[k, 2]
        s = K.cs_surf[k]
        apply_force(S, K.lb_body[l], fx, fy, fz, S.cs_pt[k, 0], S.cs_pt[k, 1], S.cs_pt[k, 2])
        apply_force(S, K.sf_body[s], -fx, -fy, -fz, S.cs_pt[k, 0], S.cs_pt[k, 1], S.cs_pt[k, 2])
        S.sf_F[s, 0] -= fx
        S.sf_F[s, 1] -= fy
        S.sf_F[s, 2] -= fz


class FabricMass(Effect):
    """Inelastic arrest of the contact-side skin.

    Skin of areal density ``sigma = rho_fabric t`` entering the contact patch
    at the approach rate is stopped: ``F = k sigma (dA/dt) (dh/dt)`` along the
    contact normal while the patch grows and the surfaces approach.  Dissipates
    ``F dh/dt >= 0``: an early force spike, lower rebound.
    """

    name = "fabric_mass"
    source = "momentum balance of the arrested skin (docs/physics.md sec. 3); fabric density the AFRL report Table I"
    equation = "F_n += k sigma max(dA/dt, 0) max(dh/dt, 0)"
    parameters = (
        Parameter(
            "k", "-", 1.0, (0.0, 20.0), 0.0, "linear", "multiplier of the fabric areal density of the configuration"
        ),
    )
    forces = fabric_mass_forces


@njit(cache=True, error_model="numpy")
def skin_geometry(t, y, dy, K, S, P, po, so):
    r = P[po]
    f = 1.0 / (1.0 + r)
    for k in range(S.td_kf.shape[0]):
        S.td_kf[k] *= f


class SkinCompliance(Effect):
    """Series compliance of the skin where the tendons join it.

    Each tendon acts in series with a skin spring ``k_s = k_t / r``:
    ``k_eff = k_t k_s / (k_t + k_s) = k_t / (1 + r)``; the initial tension is
    kept.  Lowers the dynamic tendon peaks (the JPL paper blames its 200 %
    over-prediction on the infinitely stiff junctions).
    """

    name = "skin_compliance"
    source = "the JPL paper sec. 5 (compliant skin at tendon junctions); docs/physics.md sec. 3"
    equation = "k_tendon -> k_tendon / (1 + r)"
    parameters = (Parameter("r", "-", 3.0, (0.0, 1000.0), 0.0, "log", "tendon stiffness over skin junction stiffness"),)
    geometry = skin_geometry

    @classmethod
    def cannot_act(cls, config) -> str | None:
        return None if config.tendons else "no tendons"


@njit(cache=True, error_model="numpy")
def wrap_damping_forces(t, y, dy, K, S, P, po, so):
    beta = P[po]
    if beta == 0.0:
        return
    for k in range(K.cs_lobe.shape[0]):
        A = S.cs_A[k]
        if A == 0.0:
            continue
        s = K.cs_surf[k]
        Cm = K.ch_compliance[K.lb_chamber[K.cs_lobe[k]]]
        hw = K.sf_wrap_h[s]
        if S.cs_h[k] > hw and hw > 0.0 and K.sf_wrap_k[s] > 0.0 and Cm > 0.0:
            # stiffness-proportional (the membrane's stiffness over the patch is A^2 / C_m), growing with the
            # wrap from zero (Hunt-Crossley): no force step where the wrap begins
            apply_contact_force(K, S, k, beta * A * A / Cm * (S.cs_h[k] - hw) / hw * S.cs_hdot[k])


class FabricDamping(Effect):
    """Stiffness-proportional damping of the fabric wrapped over a surface.

    Where a surface has a wrapped skin (``wrap_depth``, ``wrap_stiffness``) and
    has sunk beyond its wrap depth, the stretched fabric adds a force along the
    contact normal proportional to the membrane's stiffness over the contact
    patch, ``k_m = A^2 / C_m`` (``C_m = 3 V r (1 - nu) / (2 E t)``, the
    membrane compliance of ``fabric_elasticity``), and to how far the fabric is
    wrapped beyond the wrap depth ``h_w`` (so that it starts from zero, as the
    Hunt-Crossley contact damping does)::

        F_n += beta (A^2 / C_m) ((h - h_w) / h_w) dh/dt      (h > h_w)

    the Rayleigh (stiffness-proportional) form of the damping the AFRL report
    put in its fabric material model "to reduce the excessive distortions
    caused by the large amounts of energy input to the bag".  Dissipates
    ``F_n dh/dt >= 0``: lower rebound, slightly longer contact; a stiffer
    fabric is damped more.  ``beta = 0`` is the model without it; contacts
    without a wrapped skin (a wall) are not affected.
    """

    name = "fabric_damping"
    source = (
        "the AFRL report (damping in the fabric material model); stiffness-proportional form chosen, "
        "onset as in Hunt and Crossley, Coefficient of restitution interpreted as damping in vibroimpact (1975)"
    )
    equation = "F_n += beta A^2 / C_m ((h - h_w)/h_w) dh/dt  (h > h_w = wrap_depth)"
    parameters = (
        Parameter("beta", "s", 0.5, (0.0, 10.0), 0.0, "linear", "damping time of the wrapped fabric (Rayleigh beta)"),
    )
    forces = wrap_damping_forces

    @classmethod
    def cannot_act(cls, config) -> str | None:
        wrapped = any(s.wrap_depth is not None for s in config.surfaces)
        return None if wrapped else "no surface with a wrapped skin (wrap_depth)"


register_effect(FabricElasticity, builtin=True)
register_effect(FabricMass, builtin=True)
register_effect(SkinCompliance, builtin=True)
register_effect(FabricDamping, builtin=True)
