"""An analytic drop pulse whose reduced features are known in closed form.

Used to build the bundled analytic campaign and to check readers, reduction
and feature extraction against exact values before any simulator is involved.

The test: a rigid plate falls on an airbag (z axis up).  Before first contact
at ``t = 0`` it is in free fall at ``-v_impact``; during contact
(``0 <= t <= T_c``) the bag pushes with a half-sine specific force

    f(t) = A sin(pi t / T_c)                               [m/s^2]

and after separation it is in free flight again.  An accelerometer reads the
specific force f (0 in free fall), so the kinematic acceleration is f - g.
Integrating from ``v(0) = -v_impact``, ``z(0) = 0``:

    v(t) = -v_impact + (A T_c / pi) (1 - cos(pi t / T_c)) - g t
    z(t) = -v_impact t + (A T_c / pi) (t - (T_c / pi) sin(pi t / T_c)) - g t^2 / 2

The rebound velocity is v(T_c) = -v_impact + 2 A T_c / pi - g T_c; the stroke
is -z(t*) at the time t* where v(t*) = 0.  Given v_impact, T_c and the
restitution e, A follows from v(T_c) = e v_impact.

Bag pressure and tendon force follow the same half sine on top of their
initial (inflation, preload) values:

    p(t) = p0 + (p_peak - p0) sin(pi t / T_c)   during contact, p0 outside
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import brentq

from .constants import G0
from .data import Channel, Run, Scalar
from .units import to_si


@dataclasses.dataclass(frozen=True)
class AnalyticDrop:
    """Parameters of the analytic drop pulse (SI units).

    Attributes
    ----------
    v_impact : float
        Impact speed [m/s] (positive; the plate moves down).
    contact_duration : float
        Contact time T_c [s].
    restitution : float
        Rebound speed over impact speed.
    p0, p_peak : float
        Initial and peak bag pressure [Pa] (absolute).
    f0, f_peak : float
        Initial (preload) and peak tendon force [N].
    pre_trigger : float
        Free-fall time recorded before first contact [s].
    post : float
        Time recorded after separation [s].
    sample_rate : float
        [Hz].
    noise_accel, noise_pressure, noise_force : float
        Standard deviation of white noise added to each channel (SI units).
    bias_accel : float
        Constant offset of the accelerometer [m/s^2] (removed by zeroing).
    seed : int
        Seed of the noise generator.
    """

    v_impact: float = 13.5
    contact_duration: float = 0.040
    restitution: float = 0.5
    p0: float = 8.1e3
    p_peak: float = 11.0e3
    f0: float = 400.0
    f_peak: float = 520.0
    pre_trigger: float = 0.020
    post: float = 0.030
    sample_rate: float = 10_000.0
    noise_accel: float = 0.0
    noise_pressure: float = 0.0
    noise_force: float = 0.0
    bias_accel: float = 0.0
    seed: int = 0

    # --- exact features -------------------------------------------------
    @property
    def amplitude(self) -> float:
        """Peak specific force A [m/s^2]."""
        tc = self.contact_duration
        v_reb = self.restitution * self.v_impact
        return (v_reb + self.v_impact + G0 * tc) * math.pi / (2.0 * tc)

    def velocity(self, t):
        """Vertical velocity v(t) [m/s] during contact (z up)."""
        tc, a = self.contact_duration, self.amplitude
        t = np.asarray(t, dtype=float)
        return -self.v_impact + a * tc / math.pi * (1.0 - np.cos(math.pi * t / tc)) - G0 * t

    def position(self, t):
        """Vertical position z(t) [m] during contact, 0 at first contact."""
        tc, a = self.contact_duration, self.amplitude
        t = np.asarray(t, dtype=float)
        return -self.v_impact * t + a * tc / math.pi * (t - tc / math.pi * np.sin(math.pi * t / tc)) - 0.5 * G0 * t * t

    @property
    def rebound_velocity(self) -> float:
        """Upward speed at separation [m/s]."""
        return float(self.velocity(self.contact_duration))

    @property
    def time_of_max_stroke(self) -> float:
        return float(brentq(self.velocity, 0.0, self.contact_duration, xtol=1e-14))

    @property
    def stroke(self) -> float:
        """Maximum penetration below the contact point [m]."""
        return float(-self.position(self.time_of_max_stroke))

    @property
    def peak_acceleration(self) -> float:
        """Peak specific force [m/s^2], at T_c / 2."""
        return self.amplitude

    def features(self) -> dict[str, float]:
        """The exact drop-test features of the noise-free pulse (SI units)."""
        return {
            "impact_velocity": self.v_impact,
            "rebound_velocity": self.rebound_velocity,
            "restitution": self.restitution,
            "stroke": self.stroke,
            "peak_acceleration": self.peak_acceleration,
            "peak_time": self.contact_duration / 2.0,
            "contact_duration": self.contact_duration,
            "P1.initial": self.p0,
            "P1.peak": self.p_peak,
            "F1.initial": self.f0,
            "F1.peak": self.f_peak,
        }

    # --- sampled channels ------------------------------------------------
    def time(self) -> np.ndarray:
        dt = 1.0 / self.sample_rate
        n_pre = int(round(self.pre_trigger / dt))
        n = n_pre + int(round((self.contact_duration + self.post) / dt)) + 1
        return (np.arange(n) - n_pre) * dt

    def _half_sine(self, t):
        tc = self.contact_duration
        inside = (t >= 0.0) & (t <= tc)
        return np.where(inside, np.sin(math.pi * np.clip(t, 0.0, tc) / tc), 0.0)

    def run(self, run_id: str = "analytic_drop", configuration: str | None = "analytic-half-sine") -> Run:
        """The sampled test as a Run: ``accel_plate_z`` [m/s^2], ``P1`` [Pa],
        ``F1`` [N], ``disp_plate_z`` [m] (plate position, 0 at first contact),
        and the light-gate impact velocity as a scalar."""
        rng = np.random.default_rng(self.seed)
        t = self.time()
        dt = 1.0 / self.sample_rate
        shape = self._half_sine(t)
        accel = self.amplitude * shape + self.bias_accel + self.noise_accel * rng.standard_normal(t.size)
        pressure = self.p0 + (self.p_peak - self.p0) * shape + self.noise_pressure * rng.standard_normal(t.size)
        force = self.f0 + (self.f_peak - self.f0) * shape + self.noise_force * rng.standard_normal(t.size)
        tc = self.contact_duration
        z = np.where(t < 0.0, -self.v_impact * t - 0.5 * G0 * t * t, 0.0)
        inside = (t >= 0) & (t <= tc)
        z[inside] = self.position(t[inside])
        after = t > tc
        ta = t[after] - tc
        z[after] = float(self.position(tc)) + self.rebound_velocity * ta - 0.5 * G0 * ta * ta
        common = dict(dt=dt, t0=float(t[0]))
        chans = [
            Channel("accel_plate_z", "acceleration", accel, meta={"location": "plate", "direction": "z"}, **common),
            Channel(
                "P1",
                "pressure",
                pressure,
                meta={"location": "bag1", "bag": 1, "pressure_reference": "absolute"},
                **common,
            ),
            Channel("F1", "force", force, meta={"location": "tendon1", "tendon": 1}, **common),
            Channel("disp_plate_z", "displacement", z, meta={"location": "plate", "direction": "z"}, **common),
        ]
        v, _, _ = to_si([self.v_impact], "m/s")
        scalars = [Scalar("impact_velocity", float(v[0]), "velocity", meta={"source": "light gate"})]
        return Run(
            run_id,
            chans,
            configuration=configuration,
            scalars=scalars,
            meta={
                "kind": "measured",
                "generator": "correlate.synthetic.AnalyticDrop",
                "parameters": dataclasses.asdict(self),
            },
        )
