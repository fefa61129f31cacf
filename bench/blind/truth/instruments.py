"""The lab's instrument chain, applied to the truth simulation (independent of correlate.reduce).

- accelerometer on the plate: second-order mount resonance (``f_m`` [Hz], damping
  ``zeta``), a bias [m/s^2], the recorder's anti-alias filter, white noise;
- chamber pressure transducers (absolute): anti-alias filter, white noise, and an
  offset [Pa] when the campaign hides a transducer offset;
- thermocouple in chamber 0: first-order lag (``tau`` [s]) from the start of the
  record, white noise;
- string potentiometer stroke: white noise;
- recorder: 8-pole Butterworth at 0.4 of the recorder rate (zero phase), sampled at
  ``fs_daq`` [Hz].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal


@dataclass
class Instruments:
    """Instrument parameters of one campaign (SI units)."""

    fs_daq: float = 10_000.0  # recorder rate [Hz]
    mount_hz: float = 3500.0  # accelerometer mount resonance [Hz]
    mount_zeta: float = 0.04  # its damping ratio [-]
    accel_bias: float = 3.0  # [m/s^2]
    accel_noise: float = 2.0  # [m/s^2] rms
    pressure_noise: float = 100.0  # [Pa] rms
    stroke_noise: float = 3e-4  # [m] rms
    temperature_noise: float = 0.2  # [K] rms
    tc_tau: float = 0.005  # thermocouple time constant [s]
    offsets: dict[str, float] = field(default_factory=dict)  # channel -> transducer offset [SI]


def _mount(y, fs, f_hz, zeta):
    w = 2.0 * np.pi * f_hz
    b, a = signal.bilinear([w * w], [1.0, 2.0 * zeta * w, w * w], fs=fs)
    return signal.lfilter(b, a, y, zi=signal.lfilter_zi(b, a) * y[0])[0]


def _lag(y, fs, tau):
    """First-order lag ``tau dy_m/dt = y - y_m`` started at rest on ``y[0]`` (exact for piecewise constant input)."""
    if tau <= 0.0:
        return y.copy()
    a = np.exp(-1.0 / (fs * tau))
    return signal.lfilter([1.0 - a], [1.0, -a], y, zi=[a * y[0]])[0]


def record(sim: dict, ins: Instruments, rng: np.random.Generator, *, temperature: bool) -> dict[str, np.ndarray]:
    """Recorded channels [SI] on the recorder's time base ``t`` (returned under ``"t"``).

    ``sim`` is :func:`.physics.simulate`'s output at a rate that is an integer multiple of
    ``ins.fs_daq``.  Also returns the noise-free recorded signals under ``"clean:<name>"``.
    """
    t = sim["t"]
    fs = 1.0 / (t[1] - t[0])
    q = int(round(fs / ins.fs_daq))
    sos = signal.butter(8, 0.4 * ins.fs_daq, fs=fs, output="sos")
    out = {"t": t[::q]}

    def chain(name, y, noise):
        y = signal.sosfiltfilt(sos, y)[::q]
        out["clean:" + name] = y
        out[name] = y + noise * rng.standard_normal(y.size)

    chain("accel_plate_z", _mount(sim["sf"], fs, ins.mount_hz, ins.mount_zeta) + ins.accel_bias, ins.accel_noise)
    for c in range(sim["p"].shape[0]):
        name = f"P{c + 1}"
        chain(name, sim["p"][c] + ins.offsets.get(name, 0.0), ins.pressure_noise)
    chain("stroke", sim["stroke"], ins.stroke_noise)
    if temperature:
        chain("Tgas1", _lag(sim["T"][0], fs, ins.tc_tau) + ins.offsets.get("Tgas1", 0.0), ins.temperature_noise)
    return out
