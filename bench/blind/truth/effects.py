"""Truth forms of the effects hidden in the blind benchmark's campaigns.

Each form is what a real bag would more plausibly do than the workbench's library term
(``correlate.sim.effects``), written independently of it.  The library term each is meant
to be found as (or none: outside the library) is :data:`LIBRARY_NAME`.

=====================  ====================================================  ======================================
truth effect           truth form                                            library term (its form)
=====================  ====================================================  ======================================
``wall_heating``       ``Q = -h A_w (T - T_w)``, the fabric wall warms:      ``heat_loss`` (``T_w`` = ambient, fixed)
                       ``c_w dT_w/dt = h (T - T_w) - h_o (T_w - T_amb)``
``forchheimer_leak``   pore speed from ``dp = a u + rho u^2 / 2``            ``porosity_leak`` (Bernoulli only,
                       (laminar + inertial), ``mdot = f A_w rho u``          ``u = sqrt(2 dp / rho)``)
``fabric_cubic``       membrane strain ``e = k dp r (1 - nu) / (2 E t)``,    ``fabric_elasticity`` (linear
                       ``V = V_g ((1 + e(p)) / (1 + e(p_0)))^3``             compliance ``C (p - p_0)``)
``skin_arrest``        skin entering the patch at the cap's surface rate     ``fabric_mass`` (``sigma dA/dt dh/dt``,
                       ``2 pi R dh/dt`` is stopped: ``F = k sigma 2 pi R     projected area)
                       (dh/dt)^2`` while compressing
``rim_damping``        dissipation at the rim of the patch:                  ``structural_damping`` (``c_skin A dh/dt``,
                       ``F = c 2 pi a dh/dt``, ``a`` the patch radius        per contact area)
``acoustic_lag``       the pressure on the patch follows the mean pressure   ``gas_inertia`` (first-order lag,
                       as a damped oscillator, ``w = c / (k L)``, zeta 0.6   ``tau = k L / c``)
``cd_sqrt``            ``Cd -> Cd (1 + k sqrt(1 - p_d / p_u))``              ``pressure_dependent_cd`` (linear in
                                                                             ``1 - p_d / p_u``)
``patch_growth``       the patch grows faster than the cap: ``A = A_cap      none (outside the library)
                       (1 + b h / R)``, volume lost ``int A dh``
``pressure_porosity``  pores open with pressure: ``mdot = f (dp/dp_0)^3      none (the library's porous area is
                       A_w sqrt(2 rho dp)``                                  constant)
``speed_heat``         convection growing with gas speed: ``h = C u^0.8``,   none (the library's ``h`` is constant)
                       ``u = |dV/dt| / (pi R^2)``
=====================  ====================================================  ======================================
"""

from __future__ import annotations

import math

import numpy as np

#: truth effect -> the library effect it should be found as (None: outside the library)
LIBRARY_NAME = {
    "wall_heating": "heat_loss",
    "forchheimer_leak": "porosity_leak",
    "fabric_cubic": "fabric_elasticity",
    "skin_arrest": "fabric_mass",
    "rim_damping": "structural_damping",
    "acoustic_lag": "gas_inertia",
    "cd_sqrt": "pressure_dependent_cd",
    "patch_growth": None,
    "pressure_porosity": None,
    "speed_heat": None,
}

WALL_HEAT_CAPACITY = 1300.0  # specific heat of coated fabric [J/kg/K]
H_OUTSIDE = 5.0  # wall to surroundings, radiation in a vacuum chamber [W/m^2/K]
ACOUSTIC_ZETA = 0.6  # damping ratio of the patch pressure wave [-]

#: effects with states of their own -> number of states for C chambers
STATEFUL = {"wall_heating": lambda C: C, "acoustic_lag": lambda C: 2 * C}


def patch_growth(par: dict, h, R, V, A):
    """Contact patch ``A_cap (1 + b h / R)`` and the volume it displaces, ``int_0^h A dh`` [m^3]."""
    b = par["b"]
    A2 = A * (1.0 + b * h / R)
    V2 = V + b * math.pi / R * (2.0 * R * h**3 / 3.0 - h**4 / 4.0)
    return V2, A2


def _strain(d, lay, c, p):
    fab = d.fabric
    k = d.effects["fabric_cubic"]["k"]
    return k * (p - d.p_amb) * lay.R_max[c] * (1.0 - fab["nu"]) / (2.0 * fab["E"] * fab["thickness"])


def fabric_cubic_factor(d, lay, m, T, Vg, Rg):
    """Elastic volume factor ``f(p)`` and ``df/dp`` [1/Pa] per chamber, with ``p V_g f(p) = m Rg T``."""
    f_all, fp_all = [], []
    for c in range(lay.n_ch):
        e0 = _strain(d, lay, c, lay.p0[c])
        p = m[c] * Rg * T[c] / Vg[c]
        de = _strain(d, lay, c, d.p_amb + 1.0) - _strain(d, lay, c, d.p_amb)  # de/dp
        for _ in range(6):  # Newton on g(p) = p f(p) Vg - m Rg T
            f = ((1.0 + _strain(d, lay, c, p)) / (1.0 + e0)) ** 3
            fp = 3.0 * (1.0 + _strain(d, lay, c, p)) ** 2 / (1.0 + e0) ** 3 * de
            g = p * f * Vg[c] - m[c] * Rg * T[c]
            p = p - g / ((f + p * fp) * Vg[c])
        f = ((1.0 + _strain(d, lay, c, p)) / (1.0 + e0)) ** 3
        fp = 3.0 * (1.0 + _strain(d, lay, c, p)) ** 2 / (1.0 + e0) ** 3 * de
        f_all.append(f)
        fp_all.append(fp)
    return np.array(f_all), np.array(fp_all)


def orifice_cd(d, cd, pa, pb):
    """Discharge coefficient of an orifice or vent between pressures ``pa`` and ``pb`` [Pa]."""
    if "cd_sqrt" not in d.effects:
        return cd
    k = d.effects["cd_sqrt"]["k"]
    r = np.minimum(pa, pb) / np.maximum(pa, pb)
    return np.minimum(cd * (1.0 + k * np.sqrt(1.0 - r + 1e-6)), 1.0)


def leaks(d, lay, s, c):
    """Mass flow [kg/s] leaking from chamber ``c`` through the fabric, or None."""
    out = None
    dp = np.maximum(s.p[c] - d.p_amb, 0.0)
    rho = s.rho[c]
    if "forchheimer_leak" in d.effects:
        par = d.effects["forchheimer_leak"]
        a = par["a"]  # laminar coefficient [Pa s/m]
        u = (-a + np.sqrt(a * a + 2.0 * rho * dp)) / rho
        out = par["f"] * lay.A_wall[c] * rho * u
    if "pressure_porosity" in d.effects:
        par = d.effects["pressure_porosity"]
        dp0 = lay.p0[c] - d.p_amb
        md = par["f"] * (dp / dp0) ** 3 * lay.A_wall[c] * np.sqrt(2.0 * rho * dp)
        out = md if out is None else out + md
    return out


def heat(d, lay, s, c):
    """Heat [W] into the gas of chamber ``c`` (negative: lost)."""
    q = np.zeros_like(s.z)
    if "wall_heating" in d.effects:
        Tw = s.y[lay.extra["wall_heating"]][c]
        q = q - d.effects["wall_heating"]["h"] * lay.A_wall[c] * (s.T[c] - Tw)
    if "speed_heat" in d.effects:
        u = np.abs(s.dVg[c]) / (math.pi * lay.R_max[c] ** 2)
        h = d.effects["speed_heat"]["C"] * u**0.8
        q = q - h * lay.A_wall[c] * (s.T[c] - d.T_amb)
    return q


def contact_pressure(d, lay, s, y):
    """Pressure [Pa] acting on the contact patches of each chamber."""
    if "acoustic_lag" not in d.effects:
        return s.p
    return y[lay.extra["acoustic_lag"]][: lay.n_ch]


def contact_force(d, lay, s, i):
    """Force [N] on the plate (up positive) from lobe ``i`` beyond the pressure force."""
    h, hdot = s.h[i], s.hdot
    R = lay.lobe_R[i]
    F = np.zeros_like(s.z)
    touching = h > 0.0
    if "skin_arrest" in d.effects:
        sigma = d.fabric["density"] * d.fabric["thickness"]
        k = d.effects["skin_arrest"]["k"]
        F = F + np.where(touching & (hdot > 0.0), k * sigma * 2.0 * math.pi * R * hdot * hdot, 0.0)
    if "rim_damping" in d.effects:
        a = np.sqrt(np.maximum(h * (2.0 * R - h), 0.0))
        F = F + np.where(touching, d.effects["rim_damping"]["c"] * 2.0 * math.pi * a * hdot, 0.0)
    return F


def extra_derivatives(d, lay, s, y) -> list:
    """Time derivatives of the effects' own states, in the layout's order."""
    rows = []
    for name, sl in lay.extra.items():
        if name == "wall_heating":
            h = d.effects[name]["h"]
            cw = d.fabric["density"] * d.fabric["thickness"] * WALL_HEAT_CAPACITY
            Tw = y[sl]
            rows += [(h * (s.T[c] - Tw[c]) - H_OUTSIDE * (Tw[c] - d.T_amb)) / cw for c in range(lay.n_ch)]
        elif name == "acoustic_lag":
            k = d.effects[name]["k"]
            st = y[sl]
            pc, q = st[: lay.n_ch], st[lay.n_ch :]
            w = [np.sqrt(s.gamma * s.Rg * s.T[c]) / (k * 2.0 * lay.R_max[c]) for c in range(lay.n_ch)]
            rows += [q[c] for c in range(lay.n_ch)]
            rows += [w[c] ** 2 * (s.p[c] - pc[c]) - 2.0 * ACOUSTIC_ZETA * w[c] * q[c] for c in range(lay.n_ch)]
    return rows


def initial_extra(name, d, lay) -> np.ndarray:
    """Initial values of an effect's states."""
    if name == "wall_heating":
        return np.array([c.temperature for c in d.chambers])
    if name == "acoustic_lag":
        return np.concatenate([lay.p0, np.zeros(lay.n_ch)])
    raise KeyError(name)
