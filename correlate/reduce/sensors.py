"""Sensor models: what an instrument does to the signal it measures.

A thermocouple lags the gas it sits in, a pressure transducer carries an offset,
an accelerometer on a compliant mount rings at the mount's resonance.  Comparing
a model's ideal signal with such a measurement leaves a structured misfit that a
diagnosis would otherwise blame on the physics.  The workbench applies the
campaign's sensor models to each *simulated* channel before it is reduced and
compared (docs/diagnosis.md, "Instruments are part of the model"):

    y = gain * H(x) + offset

with ``H`` the sensor's dynamics:

- first-order lag (``time_constant`` tau [s]): tau dy/dt + y = x, discretised
  exactly for a signal held over each sample (``y[k] = a y[k-1] + (1-a) x[k]``,
  ``a = exp(-dt / tau)``), started at rest on the first sample;
- mount resonance (``resonance_hz`` f_n, ``damping_ratio`` zeta): the
  second-order base-excited accelerometer
  ``H(s) = wn^2 (1 + 2 zeta s / wn) / (s^2 + 2 zeta wn s + wn^2)``,
  discretised by the bilinear transform with the resonance pre-warped
  (``scipy.signal.bilinear``), started at rest on the first sample.

Every model is off at its default (tau 0, no resonance, gain 1, offset 0), and
then returns the channel unchanged.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import signal

from ..data import Channel
from ..errors import SchemaError

#: Channel quantities each sensor term can be applied to (an offset or gain to any).
LAG_QUANTITIES = ("temperature", "pressure", "force")
RESONANCE_QUANTITIES = ("acceleration",)

#: Sensor parameters a fit can free, with their unit kind, bounds and off value.
#: The unit of ``offset`` is the channel's SI unit.
PARAMETERS = {
    "time_constant": {"unit": "s", "bounds": (0.0, 1.0), "off": 0.0, "description": "first-order lag time constant"},
    "offset": {"unit": "", "bounds": (-math.inf, math.inf), "off": 0.0, "description": "additive offset"},
    "gain": {"unit": "-", "bounds": (0.5, 2.0), "off": 1.0, "description": "sensitivity error (gain)"},
    "resonance_hz": {"unit": "Hz", "bounds": (1.0, 1e6), "off": None, "description": "mount resonance"},
    "damping_ratio": {"unit": "-", "bounds": (1e-3, 2.0), "off": None, "description": "mount damping ratio"},
}


@dataclasses.dataclass(frozen=True)
class SensorModel:
    """The sensor of one channel.

    Attributes
    ----------
    time_constant : float
        First-order lag tau [s]; 0 = none.
    offset : float
        Additive offset [SI unit of the channel].
    gain : float
        Sensitivity relative to the nominal one [-].
    resonance_hz : float or None
        Mount resonance f_n [Hz]; None = a rigid mount.
    damping_ratio : float
        Damping ratio of the mount resonance [-].
    """

    time_constant: float = 0.0
    offset: float = 0.0
    gain: float = 1.0
    resonance_hz: float | None = None
    damping_ratio: float = 0.05

    def with_values(self, values: dict[str, float]) -> SensorModel:
        """The model with some parameters replaced (``{"time_constant": 0.02}``)."""
        return dataclasses.replace(self, **{k: float(v) for k, v in values.items()})

    @property
    def is_identity(self) -> bool:
        return self.time_constant == 0 and self.offset == 0 and self.gain == 1 and self.resonance_hz is None

    def check(self, quantity: str, *, source, field: str) -> None:
        """Raise SchemaError when this sensor cannot be on a channel of ``quantity``."""
        if self.time_constant and quantity not in LAG_QUANTITIES:
            raise SchemaError(
                f"a first-order lag cannot be on a channel of quantity {quantity!r}",
                source=source,
                field=f"{field}.time_constant",
                expected="a lag on a " + ", ".join(LAG_QUANTITIES) + " channel",
            )
        if self.resonance_hz is not None and quantity not in RESONANCE_QUANTITIES:
            raise SchemaError(
                f"a mount resonance cannot be on a channel of quantity {quantity!r}",
                source=source,
                field=f"{field}.resonance_hz",
                expected="a resonance on an acceleration channel",
            )

    def apply(self, channel: Channel) -> Channel:
        """The channel as this sensor would measure it."""
        if self.is_identity:
            return channel
        x = np.asarray(channel.values, dtype=float)
        dt = float(channel.sample_interval)
        y = x
        if self.resonance_hz is not None:
            y = _resonance(y, dt, self.resonance_hz, self.damping_ratio)
        if self.time_constant > 0:
            y = _lag(y, dt, self.time_constant)
        y = self.gain * y + self.offset
        return channel.with_values(y, step={"step": "sensor", "params": dataclasses.asdict(self)})


def _lag(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    a = math.exp(-dt / tau)
    zi = np.array([a * x[0]])  # at rest on the first sample: y[0] = x[0]
    y, _ = signal.lfilter([1.0 - a], [1.0, -a], x, zi=zi)
    return y


def _resonance(x: np.ndarray, dt: float, f_n: float, zeta: float) -> np.ndarray:
    fs = 1.0 / dt
    if f_n >= 0.45 * fs:  # above Nyquist the record cannot show it
        return x
    wn = 2 * math.pi * f_n
    # pre-warp so that the digital resonance is at f_n
    wd = 2 * fs * math.tan(wn / (2 * fs))
    b, a = signal.bilinear([2 * zeta * wd, wd**2], [1.0, 2 * zeta * wd, wd**2], fs=fs)
    zi = signal.lfilter_zi(b, a) * x[0]
    y, _ = signal.lfilter(b, a, x, zi=zi)
    return y
