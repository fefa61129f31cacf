"""Sensor models against their closed forms: first-order lag, mount resonance, offset and gain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from correlate.data import Channel
from correlate.errors import SchemaError
from correlate.reduce.sensors import SensorModel

DT = 1e-4


def step_channel(quantity="temperature", n=20000):
    x = np.where(np.arange(n) * DT >= 0.1, 1.0, 0.0)
    return Channel("T1", quantity, x, dt=DT)


def test_off_values_return_the_channel_unchanged():
    ch = step_channel()
    assert SensorModel().apply(ch) is ch


def test_lag_step_response_is_one_minus_exp():
    tau = 0.02
    y = SensorModel(time_constant=tau).apply(step_channel()).values
    t = np.arange(y.size) * DT - 0.1
    # exact discretisation of tau y' + y = x for a signal held over each sample
    on = t >= 0
    k = np.round(t[on] / DT)
    expected = 1.0 - np.exp(-(k + 1) * DT / tau)
    assert np.max(np.abs(y[on] - expected)) < 1e-12
    assert np.all(y[~on] == 0)
    i = np.searchsorted(t, tau)
    assert y[i] == pytest.approx(1 - math.exp(-1), abs=2 * DT / tau)


def test_resonance_gain_at_dc_and_at_the_resonance():
    f_n, zeta = 500.0, 0.05
    n = 40000
    t = np.arange(n) * DT
    model = SensorModel(resonance_hz=f_n, damping_ratio=zeta)
    for f, expected in ((20.0, 1.0), (f_n, math.sqrt(1 + 4 * zeta**2) / (2 * zeta))):
        x = np.sin(2 * math.pi * f * t)
        y = model.apply(Channel("accel_plate_z", "acceleration", x, dt=DT)).values
        tail = slice(n // 2, None)  # steady state
        amp = np.sqrt(2 * np.mean(y[tail] ** 2))
        # |H(j w)| of the base-excited accelerometer, within the bilinear transform's error
        rel = 0.02 if f == f_n else 1e-3
        assert amp == pytest.approx(expected * (1 if f == f_n else abs(_h(f, f_n, zeta))), rel=rel)


def _h(f, f_n, zeta):
    s = 2j * math.pi * f
    wn = 2 * math.pi * f_n
    return (2 * zeta * wn * s + wn**2) / (s**2 + 2 * zeta * wn * s + wn**2)


def test_offset_and_gain():
    ch = Channel("P1", "pressure", np.array([1.0e5, 1.1e5, 1.2e5]), dt=DT)
    y = SensorModel(offset=250.0, gain=1.01).apply(ch).values
    assert np.allclose(y, 1.01 * ch.values + 250.0)


@pytest.mark.parametrize(
    "model,quantity", [(SensorModel(time_constant=0.01), "acceleration"), (SensorModel(resonance_hz=1e3), "pressure")]
)
def test_a_sensor_a_channel_cannot_carry_is_refused(model, quantity):
    with pytest.raises(SchemaError, match="cannot be on a channel"):
        model.check(quantity, source="campaign.toml", field="key 'sensors.X'")
