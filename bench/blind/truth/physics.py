"""The truth model of the blind benchmark: a payload dropped onto a multi-chamber bag.

Independent of ``correlate.sim``: its own state, its own equations, its own integrator
(``scipy.integrate.solve_ivp`` on the hand-written right-hand side :func:`derivatives`).
Nothing here imports the workbench's simulator, calibration or diagnosis.

Set-up
------
A rigid plate (mass ``M`` [kg]) guided along the vertical falls onto a bag resting on a
rigid floor.  The bag has 1-4 chambers.  Chamber 0 (the impacted chamber) is made of
1-3 spherical lobes resting on the floor; each side chamber is one sphere beside it,
joined to chamber 0 by an orifice; chamber 0 may carry a vent to the ambient (a vacuum
chamber: the ambient pressure may be a few hundred pascals).  The plate face is at height
``z`` [m]; lobe ``k`` of radius ``R_k`` centred at ``R_k`` above the floor is pressed by
``h_k = max(0, 2 R_k - z)``.

State ``[z, vz, m_0, T_0, ..., m_{C-1}, T_{C-1}, extra...]``: gas mass [kg] and
temperature [K] of each chamber (the workbench integrates internal energy instead), plus
the states of the effects that need them (a wall temperature, a contact-pressure wave).

Core equations (effects off; the physics any control-volume airbag model shares)
-------------------------------------------------------------------------------
- Spherical cap under a plane: volume ``pi h^2 (3R - h) / 3``, area ``pi h (2R - h)``.
- Ideal gas ``p V = m R_g T``; chamber volume ``V = V_0 - sum caps`` (times the
  elastic factor of the fabric when that effect is on).
- Energy, written for the temperature: ``m cv dT/dt = sum_in mdot (cp T_up - cv T)
  - sum_out mdot R_g T - p dV/dt + Q`` (outflow carries ``cp T``, and ``cv T`` of it is
  the mass term, which leaves ``R_g T``).
- Isentropic nozzle flow, choked below the critical pressure ratio, for orifices and
  vents (Cd A sqrt(2 g/(g-1) p_u rho_u) Q^(1/g) sqrt(1 - Q^((g-1)/g))).
- Plate: ``M dvz/dt = sum_k (p_c - p_amb) A_k + F_effects - M g``.

The forms of the effects are in :mod:`.effects`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from . import effects as fx

G0 = 9.80665  # standard gravity [m/s^2]
AIR_CP, AIR_CV = 1005.0, 718.0  # [J/kg/K]


@dataclass
class Chamber:
    """One chamber: its lobes (radii [m], horizontal centres [m]) and its initial gas state."""

    radii: list[float]
    centres: list[tuple[float, float]]
    pressure: float  # initial absolute pressure [Pa] at the start of the record
    temperature: float  # initial gas temperature [K]

    @property
    def volume(self) -> float:
        """Nominal volume [m^3]: the lobes are separate spheres sharing one gas."""
        return sum(4.0 / 3.0 * math.pi * r**3 for r in self.radii)

    @property
    def wall_area(self) -> float:
        """Wall area [m^2]."""
        return sum(4.0 * math.pi * r**2 for r in self.radii)


@dataclass
class Drop:
    """One drop test as the truth sees it (true values, not the nominal ones)."""

    mass: float  # plate mass [kg]
    speed: float  # plate speed at first contact [m/s]
    chambers: list[Chamber]
    orifices: list[tuple[int, int, float, float]]  # (chamber a, chamber b, area [m^2], cd)
    vent: tuple[float, float] | None  # (area [m^2], cd) of the vent of chamber 0
    p_amb: float  # ambient pressure [Pa]
    T_amb: float  # ambient (and wall) temperature [K]
    fabric: dict  # thickness [m], density [kg/m^3], E [Pa], nu [-]
    t_pre: float  # pre-trigger free fall [s]
    t_post: float  # recorded after contact [s]
    effects: dict[str, dict] = field(default_factory=dict)  # truth effect name -> parameters
    gravity: float = G0

    @property
    def z_contact(self) -> float:
        """Plate height [m] at first contact: the top of the highest lobe."""
        return max(2.0 * r for c in self.chambers for r in c.radii)


class Layout:
    """Index bookkeeping of the state vector and per-lobe arrays of a :class:`Drop`."""

    def __init__(self, d: Drop):
        self.n_ch = len(d.chambers)
        self.lobe_R = np.array([r for c in d.chambers for r in c.radii])
        self.lobe_ch = np.array([i for i, c in enumerate(d.chambers) for _ in c.radii])
        self.V0 = np.array([c.volume for c in d.chambers])
        self.A_wall = np.array([c.wall_area for c in d.chambers])
        self.R_max = np.array([max(c.radii) for c in d.chambers])
        self.p0 = np.array([c.pressure for c in d.chambers])
        self.extra = {}
        n = 2 + 2 * self.n_ch
        for name in fx.STATEFUL:
            if name in d.effects:
                k = fx.STATEFUL[name](self.n_ch)
                self.extra[name] = slice(n, n + k)
                n += k
        self.n = n


def _cap(h, R):
    """Volume [m^3] and area [m^2] of the spherical cap of height ``h`` of a sphere of radius ``R``."""
    return math.pi * h * h * (3.0 * R - h) / 3.0, math.pi * h * (2.0 * R - h)


def nozzle_flow(cda, pu, rhou, pd, gamma):
    """Isentropic nozzle mass flow [kg/s] from upstream (pu [Pa], rhou [kg/m^3]) to pd [Pa] (>= 0)."""
    q_crit = (2.0 / (gamma + 1.0)) ** (gamma / (gamma - 1.0))
    q = np.clip(pd / pu, q_crit, 1.0)
    x = 1.0 - q ** ((gamma - 1.0) / gamma)
    # smooth sqrt near equal pressures: finite slope (not stiff); changes the flow only below ~4e-5 p_u of drop
    s = x / np.sqrt(x + 1e-5)
    return cda * np.sqrt(2.0 * gamma / (gamma - 1.0) * pu * rhou) * q ** (1.0 / gamma) * s


def _two_way(cda, pa, rhoa, Ta, pb, rhob, Tb, gamma):
    """Mass flow a -> b [kg/s] (negative when b -> a) and the upstream temperature [K]."""
    fwd = pa >= pb
    pu, pd = np.where(fwd, pa, pb), np.where(fwd, pb, pa)
    rhou = np.where(fwd, rhoa, rhob)
    md = nozzle_flow(cda, pu, rhou, pd, gamma)
    return np.where(fwd, md, -md), np.where(fwd, Ta, Tb)


class State:
    """Everything derived from ``(t, y)``: geometry, gas, flows, forces (arrays over time when y is 2-D)."""

    def __init__(self, d: Drop, lay: Layout, t, y):
        self.d, self.lay, self.t, self.y = d, lay, t, y
        g = AIR_CP / AIR_CV
        Rg = AIR_CP - AIR_CV
        self.gamma, self.Rg = g, Rg
        z, vz = y[0], y[1]
        self.z, self.vz = z, vz
        C = lay.n_ch
        self.m = np.array([y[2 + 2 * c] for c in range(C)])
        self.T = np.array([y[3 + 2 * c] for c in range(C)])
        self._geometry()
        self._gas()

    def _geometry(self):
        d, lay = self.d, self.lay
        shape = np.shape(self.z)
        C = lay.n_ch
        self.Vg = np.array([np.full(shape, v) for v in lay.V0], dtype=float)
        self.dVg = np.zeros((C, *shape))  # dVg/dt [m^3/s]
        self.h = []  # per lobe penetration [m]
        self.A = []  # per lobe contact area [m^2]
        self.hdot = -self.vz
        for R, c in zip(lay.lobe_R, lay.lobe_ch):
            h = np.maximum(0.0, 2.0 * R - self.z)
            V, A = _cap(h, R)
            if "patch_growth" in d.effects:
                V, A = fx.patch_growth(d.effects["patch_growth"], h, R, V, A)
            self.Vg[c] = self.Vg[c] - V
            self.dVg[c] = self.dVg[c] - A * self.hdot
            self.h.append(h)
            self.A.append(A)

    def _gas(self):
        d, lay = self.d, self.lay
        m, T = self.m, self.T
        if "fabric_cubic" in d.effects:
            self.f_el, self.df_el = fx.fabric_cubic_factor(d, lay, m, T, self.Vg, self.Rg)
        else:
            self.f_el, self.df_el = np.ones_like(self.Vg), np.zeros_like(self.Vg)
        self.V = self.Vg * self.f_el
        self.p = m * self.Rg * T / self.V
        self.rho = m / self.V


def _flows(s: State):
    """Mass [kg/s] and enthalpy [W] rates into each chamber; heat [W]."""
    d, lay = s.d, s.lay
    C = lay.n_ch
    shape = np.shape(s.z)
    mdot = np.zeros((C, *shape))
    hin = np.zeros((C, *shape))  # sum_in mdot (cp T_up - cv T) - sum_out mdot R T  [W]
    heat = np.zeros((C, *shape))

    def transfer(a, md, Tup, b=None):
        # md > 0: from a to b (or to the ambient when b is None)
        mdot[a] -= md
        out_a = np.where(md > 0, md * s.Rg * s.T[a], md * (AIR_CP * Tup - AIR_CV * s.T[a]))
        hin[a] -= out_a
        if b is not None:
            mdot[b] += md
            into_b = np.where(md > 0, md * (AIR_CP * Tup - AIR_CV * s.T[b]), md * s.Rg * s.T[b])
            hin[b] += into_b

    for a, b, area, cd in d.orifices:
        cd_eff = fx.orifice_cd(d, cd, s.p[a], s.p[b])
        md, Tup = _two_way(cd_eff * area, s.p[a], s.rho[a], s.T[a], s.p[b], s.rho[b], s.T[b], s.gamma)
        transfer(a, md, Tup, b)
    if d.vent is not None:
        area, cd = d.vent
        rho_amb = d.p_amb / (s.Rg * d.T_amb)
        cd_eff = fx.orifice_cd(d, cd, s.p[0], np.full(shape, d.p_amb))
        md, Tup = _two_way(cd_eff * area, s.p[0], s.rho[0], s.T[0], np.full(shape, d.p_amb), rho_amb, d.T_amb, s.gamma)
        transfer(0, md, Tup)
    for c in range(C):
        leak = fx.leaks(d, lay, s, c)
        if leak is not None:
            transfer(c, leak, s.T[c])
        heat[c] = fx.heat(d, lay, s, c)
    return mdot, hin, heat


def derivatives(t, y, d: Drop, lay: Layout):
    """Right-hand side ``dy/dt`` and the plate's specific force [m/s^2] (accelerometer, up positive)."""
    s = State(d, lay, t, y)
    mdot, hin, heat = _flows(s)
    dy = [s.vz, None]
    # per chamber: m cv dT/dt = hin + Q - p dV/dt;  dV = f dVg + Vg f' dp;  dp V + p dV = Rg (T dm + m dT)
    for c in range(lay.n_ch):
        m, T, p, V = s.m[c], s.T[c], s.p[c], s.V[c]
        a0 = hin[c] + heat[c]
        f, fp, Vg = s.f_el[c], s.df_el[c], s.Vg[c]
        # unknowns dT, dV, dp: solve the 3x3 linear system by substitution
        # dp = (Rg (T dm + m dT) - p dV) / V ; dV = f dVg + Vg fp dp
        # m cv dT = a0 - p dV
        # eliminate: dV = f dVg + Vg fp (Rg T dm + Rg m dT - p dV) / V
        #   => dV (1 + Vg fp p / V) = f dVg + Vg fp Rg (T dm + m dT) / V
        k = Vg * fp / V
        # dT = (a0 - p dV) / (m cv); substitute into dV
        # dV (1 + k p) = f dVg + k Rg T dm + k Rg m (a0 - p dV) / (m cv)
        dV = (f * s.dVg[c] + k * s.Rg * T * mdot[c] + k * s.Rg * a0 / AIR_CV) / (1.0 + k * p + k * s.Rg * p / AIR_CV)
        dT = (a0 - p * dV) / (m * AIR_CV)
        dy += [mdot[c], dT]
    force = np.zeros_like(s.z)
    p_contact = fx.contact_pressure(d, lay, s, y)
    for i, (A, c) in enumerate(zip(s.A, lay.lobe_ch)):
        force = force + (p_contact[c] - d.p_amb) * A
        force = force + fx.contact_force(d, lay, s, i)
    sf = force / d.mass
    dy[1] = sf - d.gravity
    extra = fx.extra_derivatives(d, lay, s, y)
    out = np.array([np.broadcast_to(v, np.shape(s.z)) for v in dy] + list(extra))
    return out, sf, s


def initial_state(d: Drop, lay: Layout) -> np.ndarray:
    """State at the start of the record (``t = -t_pre``), the plate in free fall above the bag."""
    tp = d.t_pre
    # free fall: the plate is slower at the start of the record and reaches z_contact at t = 0
    z0 = d.z_contact + d.speed * tp - 0.5 * d.gravity * tp * tp
    v0 = -(d.speed - d.gravity * tp)
    y = [z0, v0]
    Rg = AIR_CP - AIR_CV
    for c in d.chambers:
        y += [c.pressure * c.volume / (Rg * c.temperature), c.temperature]
    y = np.array(y + [0.0] * (lay.n - len(y)))
    for name, sl in lay.extra.items():
        y[sl] = fx.initial_extra(name, d, lay)
    return y


def simulate(d: Drop, fs: float = 40_000.0, rtol: float = 1e-7, max_step: float = 1e-3) -> dict:
    """Integrate the drop and sample it at ``fs`` [Hz] from ``-t_pre`` to ``t_post``.

    Returns a dict of arrays: ``t`` [s], ``z`` [m], ``vz`` [m/s], ``sf`` (plate specific
    force [m/s^2]), ``stroke`` [m], ``p`` (chambers x samples) [Pa], ``T`` [K], ``m`` [kg],
    ``V`` [m^3], and ``energy`` (plate kinetic + potential + gas internal energy [J]).
    """
    lay = Layout(d)
    y0 = initial_state(d, lay)
    scale = np.abs(y0) + 1e-3
    scale[0:2] = [1e-3, 1e-2]

    def rhs(t, y):
        return derivatives(t, y, d, lay)[0]

    n = int(round((d.t_pre + d.t_post) * fs)) + 1
    ts = -d.t_pre + np.arange(n) / fs
    sol = solve_ivp(
        rhs,
        (ts[0], ts[-1]),
        y0,
        method="DOP853",
        rtol=rtol,
        atol=scale * rtol,
        t_eval=ts,
        max_step=max_step,
        dense_output=False,
    )
    if not sol.success:
        raise RuntimeError(f"truth integration failed: {sol.message}")
    _, sf, s = derivatives(sol.t, sol.y, d, lay)
    stroke = (d.z_contact - s.z) * (sol.t >= 0.0)  # string potentiometer from first contact
    # plate kinetic + potential, gas internal energy, and the work against the ambient (p_amb V)
    energy = 0.5 * d.mass * s.vz**2 + d.mass * d.gravity * s.z + np.sum(s.m * AIR_CV * s.T + d.p_amb * s.V, axis=0)
    return {
        "t": sol.t,
        "z": s.z,
        "vz": s.vz,
        "sf": sf,
        "stroke": stroke,
        "p": s.p,
        "T": s.T,
        "m": s.m,
        "V": s.V,
        "energy": energy,
        "nfev": sol.nfev,
    }
