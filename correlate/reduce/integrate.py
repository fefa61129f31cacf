"""Acceleration -> velocity -> displacement.

Conventions
    The workbench's vertical axis z points up.  An accelerometer reads the
    specific force ``f = a - g_vec``; with ``g_vec = (0, 0, -g)`` the
    kinematic acceleration along z is ``a_z = f_z - g`` (free fall reads
    f = 0, a = -g).  Horizontal channels have ``a = f``.  A channel counts as
    vertical when ``vertical=True``, or, by default, when its
    ``meta["direction"]`` is ``"z"`` (or its name ends in ``_z``).

Integration
    Cumulative trapezoid (:func:`scipy.integrate.cumulative_trapezoid`) on
    the channel's own time axis, *pinned* at ``t_pin`` (default time zero):
    the result is shifted so that its value at ``t_pin`` (linearly
    interpolated) equals the given initial value, e.g. the light-gate impact
    velocity at first contact.  Times before ``t_pin`` are integrated
    backwards from the pin.

Drift correction (against known end conditions)
    ``known=(t1, v1)``: a linear ramp, zero at the pin, is removed so that
    the integral equals ``v1`` at ``t1`` (e.g. velocity zero when the plate
    is known to be at rest).  ``free_fall=(ta, tb)``: the mean specific
    force in a free-fall window (where it must be zero) is removed before
    integrating, which removes the linear velocity drift a sensor offset
    causes.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import cumulative_trapezoid

from ..constants import G0
from ..data import Channel
from ..errors import ParameterError, ReductionError

_NEXT = {"acceleration": "velocity", "velocity": "displacement"}
_PREFIX = {"acceleration": ("accel_", "vel_"), "velocity": ("vel_", "disp_")}


def is_vertical(channel: Channel, vertical: bool | None = None) -> bool:
    """Whether gravity acts along the channel's axis (z up)."""
    if vertical is not None:
        return bool(vertical)
    return channel.meta.get("direction") == "z" or channel.name.endswith("_z")


def _check_finite(ch: Channel) -> None:
    if not np.all(np.isfinite(ch.values)):
        i = int(np.argmax(~np.isfinite(ch.values)))
        raise ReductionError(
            f"channel {ch.name!r}: sample {i} (t = {ch.time[i]:g} s) is not finite; "
            "an integral would carry it to every later sample",
            source=ch.meta.get("source_file"),
            field="values",
            expected="finite values",
        )
    if ch.n < 2:
        raise ReductionError(
            f"channel {ch.name!r}: {ch.n} samples cannot be integrated",
            source=ch.meta.get("source_file"),
            field="values",
            expected="at least 2 samples",
        )


def _next_name(ch: Channel, name: str | None) -> str:
    if name is not None:
        return name
    old, new = _PREFIX[ch.quantity]
    if ch.name.startswith(old):
        return new + ch.name[len(old) :]
    return f"{ch.name}_{_NEXT[ch.quantity][:4]}"


def cumulative_integral(values, time, *, t_pin: float = 0.0, initial: float = 0.0) -> np.ndarray:
    """Cumulative trapezoid of ``values`` over ``time``, equal to ``initial`` at ``t_pin``.

    ``t_pin`` must lie within the time span.
    """
    t = np.asarray(time, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64)
    if not (t[0] - 1e-12 <= t_pin <= t[-1] + 1e-12):
        raise ReductionError(
            f"the integration pin t = {t_pin:g} s lies outside the record {t[0]:g}..{t[-1]:g} s",
            field="parameter 't_pin'",
            expected="a pin time inside the record",
        )
    c = cumulative_trapezoid(x, t, initial=0.0)
    return c - np.interp(t_pin, t, c) + float(initial)


def remove_linear_drift(channel: Channel, *, t_known: float, value_known: float, t_pin: float = 0.0) -> Channel:
    """Remove a linear ramp, zero at ``t_pin``, so the channel equals ``value_known`` at ``t_known``.

    Parameters
    ----------
    channel : Channel
        Typically an integrated velocity [m/s].
    t_known, value_known : float
        The known end condition (time [s], value in the channel's SI unit).
    t_pin : float
        Time [s] where the channel is already right (the integration pin).
    """
    t_known, t_pin = float(t_known), float(t_pin)
    if abs(t_known - t_pin) < 0.5 * channel.sample_interval:
        raise ParameterError(
            f"drift reference t = {t_known:g} s coincides with the pin t = {t_pin:g} s",
            field="parameter 't_known'",
            expected="a known value away from the pin",
        )
    t = channel.time
    if not (t[0] <= t_known <= t[-1]):
        raise ReductionError(
            f"channel {channel.name!r}: drift reference t = {t_known:g} s lies outside the "
            f"record {t[0]:g}..{t[-1]:g} s",
            field="parameter 't_known'",
            expected="a time inside the record",
        )
    err = float(np.interp(t_known, t, channel.values)) - float(value_known)
    slope = err / (t_known - t_pin)
    step = {
        "step": "remove_linear_drift",
        "params": {"t_known": t_known, "value_known": float(value_known), "t_pin": t_pin, "slope": slope},
    }
    return channel.with_values(channel.values - slope * (t - t_pin), step=step)


def acceleration_to_velocity(
    channel: Channel,
    *,
    v0: float = 0.0,
    t_pin: float = 0.0,
    vertical: bool | None = None,
    gravity: float = G0,
    known: tuple[float, float] | None = None,
    free_fall: tuple[float, float] | None = None,
    name: str | None = None,
) -> Channel:
    """Integrate an accelerometer channel to velocity.

    Parameters
    ----------
    channel : Channel
        Acceleration (specific force) [m/s^2].
    v0 : float
        Velocity [m/s] along the channel axis at ``t_pin`` (z up: a falling
        plate has v0 < 0).
    t_pin : float
        Pin time [s], default time zero.
    vertical : bool, optional
        Subtract gravity (z up); default from the channel direction.
    gravity : float
        [m/s^2], default standard gravity.
    known : (t1, v1), optional
        Known velocity for linear drift removal.
    free_fall : (ta, tb), optional
        Free-fall window whose mean specific force is removed first.
    name : str, optional
        Default ``accel_X -> vel_X``.

    Returns
    -------
    Channel
        Velocity [m/s] with the integration step in its history.
    """
    if channel.quantity != "acceleration":
        raise ReductionError(
            f"channel {channel.name!r} holds {channel.quantity}, not acceleration",
            field="parameter 'channel'",
            expected="an acceleration channel",
        )
    _check_finite(channel)
    vert = is_vertical(channel, vertical)
    f = channel.values
    offset = 0.0
    if free_fall is not None:
        ta, tb = float(free_fall[0]), float(free_fall[1])
        mask = (channel.time >= ta) & (channel.time < tb)
        if not mask.any():
            raise ReductionError(
                f"channel {channel.name!r}: the free-fall window {ta:g}..{tb:g} s holds no samples",
                source=channel.meta.get("source_file"),
                field="parameter 'free_fall'",
                expected="a window inside the free fall of the record",
            )
        offset = float(np.mean(f[mask]))
        f = f - offset
    a = f - gravity if vert else f
    v = cumulative_integral(a, channel.time, t_pin=t_pin, initial=v0)
    params = {
        "v0": float(v0),
        "t_pin": float(t_pin),
        "vertical": vert,
        "gravity": float(gravity) if vert else 0.0,
        "free_fall_offset": offset,
        "method": "cumulative_trapezoid",
    }
    meta = dict(channel.meta)
    meta.pop("original_unit", None)
    out = channel.replace(
        name=_next_name(channel, name),
        quantity="velocity",
        values=v,
        meta=meta,
        step={"step": "integrate", "params": params},
    )
    if known is not None:
        out = remove_linear_drift(out, t_known=known[0], value_known=known[1], t_pin=t_pin)
    return out


def velocity_to_displacement(
    channel: Channel, *, z0: float = 0.0, t_pin: float = 0.0, name: str | None = None
) -> Channel:
    """Integrate a velocity channel to displacement [m], ``z0`` at ``t_pin``."""
    if channel.quantity != "velocity":
        raise ReductionError(
            f"channel {channel.name!r} holds {channel.quantity}, not velocity",
            field="parameter 'channel'",
            expected="a velocity channel",
        )
    _check_finite(channel)
    z = cumulative_integral(channel.values, channel.time, t_pin=t_pin, initial=z0)
    meta = dict(channel.meta)
    meta.pop("original_unit", None)
    return channel.replace(
        name=_next_name(channel, name),
        quantity="displacement",
        values=z,
        meta=meta,
        step={
            "step": "integrate",
            "params": {"z0": float(z0), "t_pin": float(t_pin), "method": "cumulative_trapezoid"},
        },
    )


def integrate_motion(
    channel: Channel,
    *,
    v0: float,
    z0: float = 0.0,
    t_pin: float = 0.0,
    vertical: bool | None = None,
    gravity: float = G0,
    known: tuple[float, float] | None = None,
    free_fall: tuple[float, float] | None = None,
) -> tuple[Channel, Channel]:
    """Velocity and displacement from an accelerometer channel (see the functions above)."""
    if not math.isfinite(float(v0)):
        raise ParameterError(
            f"initial velocity {v0!r} is not finite", field="parameter 'v0'", expected="a velocity [m/s]"
        )
    vel = acceleration_to_velocity(
        channel, v0=v0, t_pin=t_pin, vertical=vertical, gravity=gravity, known=known, free_fall=free_fall
    )
    return vel, velocity_to_displacement(vel, z0=z0, t_pin=t_pin)
