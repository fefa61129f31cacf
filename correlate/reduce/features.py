"""Drop-test features: impact and rebound velocity, stroke, peaks, windows.

Every feature is a :class:`Feature` in SI units; :func:`drop_features`
returns them as a :class:`FeatureSet`, keyed ``name`` for run-level features
and ``channel.name`` for channel features (``"P1.peak"``), the same keys as
:meth:`correlate.synthetic.AnalyticDrop.features`.

Sign conventions
    Speeds are positive numbers along the line of impact:
    ``impact_velocity`` > 0 is the speed *towards* the bag at first contact;
    ``rebound_velocity`` > 0 is the speed *away* from it at separation
    (negative if the body still moves into the bag);
    ``velocity_change`` = ``-d * integral(a dt)`` over the contact, the
    velocity the bag (and gravity) took out of the motion towards the bag,
    where ``d`` (+1 or -1) is the direction of travel along the channel axis
    at impact (``d = -1`` for a plate falling along z up) and ``a`` the
    kinematic acceleration (gravity removed on the vertical axis, see
    :mod:`correlate.reduce.integrate`).  In the towards-the-bag convention
    ``v(t_sep) = impact_velocity - velocity_change``, so
    ``rebound_velocity = velocity_change - impact_velocity`` and
    ``restitution = |rebound_velocity| / impact_velocity``.
    ``d`` is found from the sign of the contact pulse (the bag pushes
    against the motion).  ``stroke`` is the largest travel into the bag past
    the contact point [m] (positive = compressed).

Times
    Feature times (and ``peak_time``) are on the run's time axis;
    :func:`correlate.reduce.pipeline.reduce_run` puts time zero at first
    contact, so they are then times since contact.  ``contact_time`` and
    ``separation_time`` give the detected window.

Measured and simulated runs are treated the same way: a record starting at
first contact (no pre-trigger, no noise) has its initial values taken at
contact instead of from a pre-impact window (recorded in the feature's
``meta["method"]``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np

from ..constants import G0
from ..data import Channel, Run
from ..errors import ParameterError, ReductionError
from ..units import QUANTITY_SI
from .integrate import integrate_motion, is_vertical
from .timezero import DEFAULT_FRACTION, DEFAULT_SUSTAIN, find_pulse, pick_accel_channel

#: Default length [s] of the quiet pre-impact window for initial values.
PRE_WINDOW = 0.010
#: Default length [s] of the late window for steady-state values (end of record).
STEADY_WINDOW = 0.010
#: Window [s] before contact over which a displacement channel is fitted for the impact velocity.
FIT_WINDOW = 0.005
#: Default peak rule of channel_features by quantity (others: "auto").
PEAK_RULES = {"pressure": "max", "force": "abs"}


@dataclasses.dataclass(frozen=True)
class Feature:
    """One scalar feature of a run or channel (SI units).

    Attributes
    ----------
    name : str
        ``impact_velocity``, ``rebound_velocity``, ``restitution``, ``stroke``,
        ``peak``, ``peak_time``, ``initial``, ``steady_state``,
        ``contact_duration``, ``peak_acceleration`` ...
    channel : str or None
        Channel the feature belongs to; None for run-level features.
    value : float
        In the SI unit of ``quantity``.
    quantity : str
        Key of :data:`correlate.units.QUANTITY_SI` (``"dimensionless"`` for
        restitution).
    time : float, optional
        When it occurs [s] on the run's time axis, if meaningful.
    meta : dict
        How it was found (window, method, source).
    """

    name: str
    channel: str | None
    value: float
    quantity: str
    time: float | None = None
    meta: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.quantity not in QUANTITY_SI:
            raise ParameterError(
                f"feature {self.name!r}: unknown quantity {self.quantity!r}",
                field="quantity",
                expected="a key of QUANTITY_SI",
            )
        object.__setattr__(self, "value", float(self.value))
        if self.time is not None:
            object.__setattr__(self, "time", float(self.time))

    @property
    def key(self) -> str:
        return f"{self.channel}.{self.name}" if self.channel else self.name

    @property
    def unit(self) -> str:
        return QUANTITY_SI[self.quantity]

    def as_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "name": self.name,
            "channel": self.channel,
            "value": self.value,
            "quantity": self.quantity,
            "unit": self.unit,
            "time": self.time,
            "meta": dict(self.meta),
        }


class FeatureSet(Mapping[str, Feature]):
    """Ordered, read-only mapping ``key -> Feature``.

    Parameters
    ----------
    features : iterable of Feature
        Keys must be unique.
    run_id : str, optional
    meta : dict, optional
        How the set was found (contact detection, skipped features ...).
    """

    def __init__(
        self, features: Iterable[Feature] = (), *, run_id: str | None = None, meta: Mapping[str, Any] | None = None
    ):
        self._items: dict[str, Feature] = {}
        for f in features:
            if f.key in self._items:
                raise ParameterError(
                    f"two features with key {f.key!r}", field="features", expected="unique feature keys"
                )
            self._items[f.key] = f
        self.run_id = run_id
        self.meta: dict[str, Any] = dict(meta or {})

    def __getitem__(self, key: str) -> Feature:
        try:
            return self._items[key]
        except KeyError:
            raise KeyError(f"no feature {key!r}; there are: " + ", ".join(self._items)) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def value(self, key: str) -> float:
        return self[key].value

    def as_dict(self) -> dict[str, float]:
        """``{key: value}`` in order."""
        return {k: f.value for k, f in self._items.items()}

    def to_frame(self):
        """A :class:`pandas.DataFrame` indexed by key: name, channel, value, unit, quantity, time, method."""
        import pandas as pd

        rows = [
            {
                "key": f.key,
                "name": f.name,
                "channel": f.channel,
                "value": f.value,
                "unit": f.unit,
                "quantity": f.quantity,
                "time": f.time,
                "method": f.meta.get("method"),
            }
            for f in self._items.values()
        ]
        cols = ["key", "name", "channel", "value", "unit", "quantity", "time", "method"]
        return pd.DataFrame(rows, columns=cols).set_index("key")

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={f.value:.6g}" for k, f in self._items.items())
        return f"FeatureSet({self.run_id!r}: {body})"


# --- helpers ----------------------------------------------------------------
def _mask(t: np.ndarray, start: float, end: float, *, closed_end: bool = False) -> np.ndarray:
    tol = 1e-9 * max(1.0, abs(start), abs(end))
    if closed_end:
        return (t >= start - tol) & (t <= end + tol)
    return (t >= start - tol) & (t < end - tol)


def _window_pair(window, name: str) -> tuple[float, float]:
    try:
        a, b = float(window[0]), float(window[1])
    except (TypeError, ValueError, IndexError):
        raise ParameterError(
            f"{name} {window!r} is not a (start, end) pair",
            field=f"parameter '{name}'",
            expected="(start, end) in seconds",
        ) from None
    if not a < b:
        raise ParameterError(
            f"{name} {window!r} is empty or reversed", field=f"parameter '{name}'", expected="start < end [s]"
        )
    return a, b


def _check_channel(ch: Channel) -> None:
    if ch.n < 2:
        raise ReductionError(
            f"channel {ch.name!r}: {ch.n} samples are too few for features",
            source=ch.meta.get("source_file"),
            field="values",
            expected="at least 2 samples",
        )
    if not np.all(np.isfinite(ch.values)):
        i = int(np.argmax(~np.isfinite(ch.values)))
        raise ReductionError(
            f"channel {ch.name!r}: sample {i} (t = {ch.time[i]:g} s) is not finite",
            source=ch.meta.get("source_file"),
            field="values",
            expected="finite values",
        )


def channel_features(
    ch: Channel,
    *,
    t_impact: float,
    t_separation: float | None = None,
    pre_window: tuple[float, float] | None = None,
    steady_window: tuple[float, float] | None = None,
    peak: str | None = None,
) -> FeatureSet:
    """Initial, peak, peak time and steady state of one channel.

    Parameters
    ----------
    ch : Channel
    t_impact : float
        First contact [s].
    t_separation : float, optional
        Separation [s]; the peak is searched in ``[t_impact, t_separation]``
        (default to the end of the record).
    pre_window : (start, end), optional
        Quiet window for ``initial``; default the 10 ms before ``t_impact``.
        When it holds no sample (a record starting at contact) the value at
        ``t_impact`` is used instead.
    steady_window : (start, end), optional
        Late window for ``steady_state``; default the last 10 ms of the record.
    peak : {"auto", "max", "min", "abs"}, optional
        ``"auto"``: the largest deviation from the initial value (either sign);
        ``"max"`` / ``"min"``: the largest / smallest value; ``"abs"``: the
        largest absolute value.  Default by quantity (:data:`PEAK_RULES`):
        ``"max"`` for pressure (a bag pressure may end below its initial
        value after venting, its peak is still the maximum), ``"abs"`` for
        force (tension or compression), ``"auto"`` otherwise.

    Returns
    -------
    FeatureSet
        ``initial``, ``peak``, ``peak_time``, ``steady_state`` (those that
        can be found; ``meta["skipped"]`` lists the others with the reason).
    """
    _check_channel(ch)
    t, x = ch.time, ch.values
    t_impact = float(t_impact)
    if peak is None:
        peak = PEAK_RULES.get(ch.quantity, "auto")
    end = float(t[-1]) if t_separation is None else float(t_separation)
    feats: list[Feature] = []
    skipped: dict[str, str] = {}
    q = ch.quantity
    half = 0.5 * ch.sample_interval

    # initial: mean of a quiet pre-impact window, or the value at contact
    pw = (t_impact - PRE_WINDOW, t_impact) if pre_window is None else _window_pair(pre_window, "pre_window")
    m = _mask(t, *pw)
    initial = None
    if m.any():
        initial = float(np.mean(x[m]))
        feats.append(
            Feature(
                "initial",
                ch.name,
                initial,
                q,
                time=pw[1],
                meta={"method": "mean of pre-impact window", "window": list(pw), "samples": int(m.sum())},
            )
        )
    elif t[0] <= t_impact + half:
        initial = float(np.interp(t_impact, t, x))
        feats.append(
            Feature(
                "initial",
                ch.name,
                initial,
                q,
                time=t_impact,
                meta={"method": "value at contact (no pre-impact samples)"},
            )
        )
    else:
        skipped["initial"] = f"record starts at {t[0]:g} s, after contact at {t_impact:g} s"

    # peak within the contact window
    pm = _mask(t, t_impact, end, closed_end=True)
    if not pm.any():
        pm = np.zeros_like(pm)
        pm[int(np.argmin(np.abs(t - t_impact)))] = True
    idx = np.flatnonzero(pm)
    seg = x[idx]
    if peak == "auto":
        ref = initial if initial is not None else 0.0
        k = int(np.argmax(np.abs(seg - ref)))
    elif peak == "max":
        k = int(np.argmax(seg))
    elif peak == "min":
        k = int(np.argmin(seg))
    elif peak == "abs":
        k = int(np.argmax(np.abs(seg)))
    else:
        raise ParameterError(
            f"unknown peak rule {peak!r}", field="parameter 'peak'", expected="'auto', 'max', 'min' or 'abs'"
        )
    i = int(idx[k])
    pmeta = {"method": f"extreme ({peak}) in contact window", "window": [t_impact, end]}
    feats.append(Feature("peak", ch.name, float(x[i]), q, time=float(t[i]), meta=pmeta))
    feats.append(Feature("peak_time", ch.name, float(t[i]), "time", time=float(t[i]), meta=pmeta))

    # steady state: mean of a late window
    sw = (
        (float(t[-1]) - STEADY_WINDOW, float(t[-1]))
        if steady_window is None
        else _window_pair(steady_window, "steady_window")
    )
    sm = _mask(t, *sw, closed_end=True)
    if sm.any():
        feats.append(
            Feature(
                "steady_state",
                ch.name,
                float(np.mean(x[sm])),
                q,
                time=sw[0],
                meta={"method": "mean of late window", "window": list(sw), "samples": int(sm.sum())},
            )
        )
    else:
        skipped["steady_state"] = f"no samples in {sw[0]:g}..{sw[1]:g} s"
    return FeatureSet(feats, meta={"skipped": skipped} if skipped else {})


def _partner(run: Run, accel: Channel, prefix: str, quantity: str) -> Channel | None:
    """The vel_/disp_ channel of the same body and direction as the accelerometer."""
    if accel.name.startswith("accel_"):
        name = prefix + accel.name[len("accel_") :]
        ch = run.get(name)
        if ch is not None and ch.quantity == quantity:
            return ch
    return None


def _scalar(run: Run, name: str, quantity: str) -> float | None:
    s = run.scalars.get(name)
    if s is None:
        return None
    if s.quantity != quantity:
        raise ReductionError(
            f"run {run.id!r}: scalar {name!r} holds {s.quantity}, not {quantity}",
            field=f"scalar {name!r}",
            expected=f"a {quantity} [{QUANTITY_SI[quantity]}]",
        )
    if not math.isfinite(s.value):
        raise ReductionError(
            f"run {run.id!r}: scalar {name!r} is not finite", field=f"scalar {name!r}", expected="a finite value"
        )
    return float(s.value)


def _impact_velocity(
    run: Run, accel: Channel, t_imp: float, d: int, given, vertical: bool, gravity: float
) -> tuple[float, dict]:
    """Impact speed towards the bag [m/s] and how it was found."""
    if given is not None:
        v = float(given)
        if not math.isfinite(v):
            raise ParameterError(
                f"impact_velocity {given!r} is not finite",
                field="parameter 'impact_velocity'",
                expected="a speed [m/s]",
            )
        return abs(v), {"method": "given"}
    v = _scalar(run, "impact_velocity", "velocity")
    if v is not None:
        return abs(v), {
            "method": "scalar 'impact_velocity'",
            "source": run.scalars["impact_velocity"].meta.get("source"),
        }
    vel = _partner(run, accel, "vel_", "velocity")
    if vel is not None and vel.time[0] <= t_imp + 0.5 * vel.sample_interval and t_imp <= vel.time[-1]:
        _check_channel(vel)
        return d * float(np.interp(t_imp, vel.time, vel.values)), {"method": f"channel {vel.name!r} at contact"}
    disp = _partner(run, accel, "disp_", "displacement")
    if disp is not None and disp.time[0] <= t_imp + 0.5 * disp.sample_interval and t_imp <= disp.time[-1]:
        _check_channel(disp)
        t, z = disp.time, disp.values
        m = _mask(t, t_imp - FIT_WINDOW, t_imp, closed_end=True)
        if m.sum() >= 5:
            # free fall is a parabola: fit it and take the slope at contact
            c = np.polyfit(t[m] - t_imp, z[m], 2)
            return d * float(c[1]), {
                "method": f"quadratic fit of {disp.name!r} before contact",
                "window": [t_imp - FIT_WINDOW, t_imp],
            }
        v_t = np.gradient(z, t, edge_order=2)
        return d * float(np.interp(t_imp, t, v_t)), {"method": f"derivative of {disp.name!r} at contact"}
    h = _scalar(run, "drop_height", "displacement")
    if h is not None and vertical:
        if h < 0:
            raise ReductionError(
                f"run {run.id!r}: drop height {h:g} m is negative",
                field="scalar 'drop_height'",
                expected="a height [m] >= 0",
            )
        return math.sqrt(2.0 * gravity * h), {"method": "sqrt(2 g h) from scalar 'drop_height'"}
    release = run.meta.get("release_time")
    if release is None and "release_time" in run.scalars:
        release = run.scalars["release_time"].value
    if release is not None:
        release = float(release)
        if not (accel.time[0] <= release < t_imp):
            raise ReductionError(
                f"run {run.id!r}: release time {release:g} s is not inside the record before contact at {t_imp:g} s",
                field="meta key 'release_time'",
                expected="a release time between the record start and contact",
            )
        vel_ch, _ = integrate_motion(accel, v0=0.0, t_pin=release, vertical=vertical, gravity=gravity)
        v = float(np.interp(t_imp, vel_ch.time, vel_ch.values))
        return d * v, {"method": "integral of the free fall from release at rest", "release_time": release}
    raise ReductionError(
        f"run {run.id!r}: the impact velocity is unknown",
        field="impact_velocity",
        expected="impact_velocity=..., a scalar 'impact_velocity' (light gate), a "
        f"vel_/disp_ channel matching {accel.name!r}, a scalar 'drop_height' or a "
        "'release_time' in the run metadata",
    )


def drop_features(
    run: Run,
    *,
    accel: str | None = None,
    vertical: bool | None = None,
    impact_velocity: float | None = None,
    t_impact: float | None = None,
    t_separation: float | None = None,
    fraction: float = DEFAULT_FRACTION,
    sustain: float = DEFAULT_SUSTAIN,
    gravity: float = G0,
    stroke: str = "auto",
    channels: Iterable[str] | None = None,
    pre_window: tuple[float, float] | None = None,
    steady_window: tuple[float, float] | None = None,
) -> FeatureSet:
    """The features of a drop test (measured or simulated, the same way).

    Parameters
    ----------
    run : Run
    accel : str, optional
        Accelerometer channel (specific force); default ``accel_plate_z`` or
        the first acceleration channel along z.
    vertical : bool or None
        Remove gravity along the channel (z up).  Default None: from the
        channel, vertical when its direction is ``"z"`` (``accel_plate_z``),
        not for ``accel_sphere_x``.
    impact_velocity : float, optional
        Impact speed [m/s]; default, in this order: scalar
        ``impact_velocity`` (light gate), the matching ``vel_`` channel at
        contact, the matching ``disp_`` channel (quadratic fit of the free
        fall), scalar ``drop_height`` (sqrt(2 g h)), integral of the free fall
        from ``meta["release_time"]``.
    t_impact, t_separation : float, optional
        Contact window [s]; default found on the accelerometer by
        :func:`~correlate.reduce.timezero.find_pulse` (``fraction``, ``sustain``).
    gravity : float
        [m/s^2].
    stroke : {"auto", "channel", "displacement", "integration"}
        Source of the stroke: a ``stroke`` channel, the matching ``disp_``
        channel, or double integration of the accelerometer; ``"auto"`` takes
        the first available in that order.
    channels : iterable of str, optional
        Channels that get :func:`channel_features`; default every pressure
        and force channel.
    pre_window, steady_window : (start, end), optional
        Passed to :func:`channel_features`.

    Returns
    -------
    FeatureSet
        Run-level ``impact_velocity``, ``rebound_velocity``,
        ``velocity_change``, ``restitution``, ``stroke``,
        ``peak_acceleration``, ``peak_time``, ``contact_time``,
        ``separation_time``, ``contact_duration``, then the channel features.

    Raises
    ------
    ReductionError
        No accelerometer, no pulse, unknown impact velocity, bad data.
    """
    acc = pick_accel_channel(run, accel)
    _check_channel(acc)
    pulse = find_pulse(acc, fraction=fraction, sustain=sustain)
    t_imp = pulse.start if t_impact is None else float(t_impact)
    t_sep = pulse.end if t_separation is None else float(t_separation)
    if not t_sep > t_imp:
        raise ReductionError(
            f"run {run.id!r}: separation {t_sep:g} s is not after contact {t_imp:g} s",
            field="parameter 't_separation'",
            expected="t_separation > t_impact",
        )
    vert = is_vertical(acc, vertical)
    d = -pulse.sign  # the bag pushes against the motion
    detection = {
        "channel": acc.name,
        "contact": "given" if t_impact is not None else "threshold",
        "separation": "given" if t_separation is not None else "threshold",
        "fraction": fraction,
        "sustain": sustain,
        "band": pulse.band,
        "noise": pulse.noise,
        "direction_of_travel": d,
        **pulse.meta,
    }
    meta: dict[str, Any] = {"detection": detection, "vertical": vert, "gravity": gravity if vert else 0.0}

    v_imp, vmeta = _impact_velocity(run, acc, t_imp, d, impact_velocity, vert, gravity)
    if not v_imp > 0:
        raise ReductionError(
            f"run {run.id!r}: impact velocity {v_imp:g} m/s is not towards the bag ({vmeta['method']})",
            field="impact_velocity",
            expected="a positive impact speed",
        )
    vel, disp = integrate_motion(acc, v0=d * v_imp, t_pin=t_imp, vertical=vert, gravity=gravity)
    v_sep_axis = float(np.interp(t_sep, vel.time, vel.values))
    dv = -d * (v_sep_axis - d * v_imp)
    v_reb = dv - v_imp
    contact = {"window": [t_imp, t_sep]}
    feats = [
        Feature("impact_velocity", None, v_imp, "velocity", time=t_imp, meta=vmeta),
        Feature(
            "rebound_velocity",
            None,
            v_reb,
            "velocity",
            time=t_sep,
            meta={"method": "impact_velocity - velocity_change (towards the bag)", **contact},
        ),
        Feature(
            "velocity_change",
            None,
            dv,
            "velocity",
            time=t_sep,
            meta={"method": "integral of the kinematic acceleration over contact", **contact},
        ),
        Feature(
            "restitution",
            None,
            abs(v_reb) / v_imp,
            "dimensionless",
            time=t_sep,
            meta={"method": "|rebound_velocity| / impact_velocity"},
        ),
    ]

    # stroke: largest travel into the bag after contact
    sch = run.get("stroke")
    dch = _partner(run, acc, "disp_", "displacement")
    order = {
        "auto": ("channel", "displacement", "integration"),
        "channel": ("channel",),
        "displacement": ("displacement",),
        "integration": ("integration",),
    }
    if stroke not in order:
        raise ParameterError(
            f"unknown stroke source {stroke!r}",
            field="parameter 'stroke'",
            expected="'auto', 'channel', 'displacement' or 'integration'",
        )
    found = None
    for src in order[stroke]:
        if src == "channel" and sch is not None and sch.quantity == "displacement":
            _check_channel(sch)
            m = _mask(sch.time, t_imp, t_sep, closed_end=True)
            if m.any():
                idx = np.flatnonzero(m)
                i = int(idx[np.argmax(sch.values[idx])])
                found = (float(sch.values[i]), float(sch.time[i]), {"method": "max of channel 'stroke'"})
        elif src == "displacement" and dch is not None:
            _check_channel(dch)
            m = _mask(dch.time, t_imp, t_sep, closed_end=True)
            if m.any() and dch.time[0] <= t_imp + 0.5 * dch.sample_interval:
                z0 = float(np.interp(t_imp, dch.time, dch.values))
                idx = np.flatnonzero(m)
                travel = d * (dch.values[idx] - z0)
                k = int(np.argmax(travel))
                found = (
                    float(travel[k]),
                    float(dch.time[idx[k]]),
                    {"method": f"max travel of {dch.name!r} past the contact point"},
                )
        elif src == "integration":
            m = _mask(disp.time, t_imp, t_sep, closed_end=True)
            idx = np.flatnonzero(m)
            travel = d * disp.values[idx]
            k = int(np.argmax(travel))
            found = (
                float(travel[k]),
                float(disp.time[idx[k]]),
                {"method": "double integration of the accelerometer from contact"},
            )
        if found is not None:
            break
    if found is None:
        raise ReductionError(
            f"run {run.id!r}: no source for the stroke ({stroke!r})",
            field="parameter 'stroke'",
            expected="a 'stroke' channel, a matching disp_ channel, or stroke='integration'",
        )
    feats.append(Feature("stroke", None, found[0], "displacement", time=found[1], meta={**found[2], **contact}))

    # accelerometer peak within contact
    m = _mask(acc.time, t_imp, t_sep, closed_end=True)
    idx = np.flatnonzero(m)
    k = int(idx[np.argmax(pulse.sign * acc.values[idx])])
    pk_meta = {"method": f"extreme of {acc.name!r} in contact", "channel": acc.name, **contact}
    feats += [
        Feature("peak_acceleration", None, float(acc.values[k]), "acceleration", time=float(acc.time[k]), meta=pk_meta),
        Feature("peak_time", None, float(acc.time[k]), "time", time=float(acc.time[k]), meta=pk_meta),
        Feature("contact_time", None, t_imp, "time", time=t_imp, meta={"method": detection["contact"]}),
        Feature("separation_time", None, t_sep, "time", time=t_sep, meta={"method": detection["separation"]}),
        Feature("contact_duration", None, t_sep - t_imp, "time", time=t_imp, meta=contact),
    ]

    names = [c.name for c in run if c.quantity in ("pressure", "force")] if channels is None else list(channels)
    skipped: dict[str, Any] = {}
    for name in names:
        if name not in run:
            raise ReductionError(
                f"run {run.id!r} has no channel {name!r}",
                field="parameter 'channels'",
                expected="one of " + ", ".join(run.names),
            )
        fs = channel_features(
            run[name], t_impact=t_imp, t_separation=t_sep, pre_window=pre_window, steady_window=steady_window
        )
        feats.extend(fs.values())
        if fs.meta.get("skipped"):
            skipped[name] = fs.meta["skipped"]
    if skipped:
        meta["skipped"] = skipped
    return FeatureSet(feats, run_id=run.id, meta=meta)
