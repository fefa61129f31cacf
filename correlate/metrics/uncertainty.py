"""Validation uncertainty of scalar features (ASME V&V 20).

For a feature with simulated value S and measured value D the comparison
error is ``E = S - D`` and

    u_val = sqrt(u_num^2 + u_input^2 + u_D^2),   u_input^2 = sum (dS/dx_i u_xi)^2

The model error lies in ``E +/- k u_val``; a difference is called
*significant* only when ``|E| > k u_val`` (default ``k = 2``, about 95 %
coverage for a normal distribution).  u_num and u_input come from the caller
(mesh / time-step studies, input sensitivities); u_D is estimated here from
the measured run's own noise.

Measurement noise: the standard deviation ``sigma`` (of the residual of a
quadratic fit, which takes out the free-fall trend of a displacement or
velocity; ddof = 3) and lag-1 autocorrelation ``rho`` of each channel over
its pre-impact window
(``PRE_WINDOW`` before first contact, the window drop_features takes the
initial values from), and propagated to each feature:

===================  ======================================================
feature              u_D
===================  ======================================================
peak of a channel    sigma (one sample of the noise)
initial / steady     sigma / sqrt(n_eff),  n_eff = n (1 - rho) / (1 + rho)
peak_acceleration    sigma of the accelerometer
velocity_change      sigma dt sqrt(n_c (1 + rho) / (1 - rho)) (sum of n_c contact samples)
impact_velocity      the scalar's stated uncertainty (light gate), else unknown
rebound_velocity     sqrt(u_dv^2 + u_impact^2)
restitution          e sqrt((u_reb / v_reb)^2 + (u_impact / v_impact)^2)
stroke               sigma of the stroke / displacement channel; from double
                     integration sigma dt^2 sqrt(n^3 / 3 (1 + rho) / (1 - rho))
times (peak, contact)  dt / sqrt(12) (sampling); a duration sqrt(2) dt / sqrt(12)
===================  ======================================================

White (or AR(1)) noise is assumed; drift, calibration and filter effects are
not in u_D.  A feature whose u_D cannot be estimated gets ``None`` and a note.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..data import Channel, Run
from ..errors import ParameterError

#: Coverage factor k of the significance test |E| > k u_val.
DEFAULT_K = 2.0
#: Length [s] of the pre-impact noise window (as drop_features' initial values).
PRE_WINDOW = 0.010
#: Fewest samples for a noise estimate.
MIN_NOISE_SAMPLES = 8


@dataclasses.dataclass(frozen=True)
class Noise:
    """Noise of one channel over its pre-impact window."""

    sigma: float  # [SI unit of the channel]
    rho: float  # lag-1 autocorrelation, clipped to [0, 0.99]
    samples: int
    dt: float  # [s]

    def n_eff(self, n: int) -> float:
        """Effective number of independent samples among ``n``."""
        return float(min(n, max(1.0, n * (1.0 - self.rho) / (1.0 + self.rho))))

    def var_factor(self) -> float:
        """Variance of a sum of n samples over n sigma^2, (1 + rho) / (1 - rho)."""
        return (1.0 + self.rho) / (1.0 - self.rho)


def channel_noise(ch: Channel, t_contact: float, window: float = PRE_WINDOW) -> Noise | None:
    """Noise of ``ch`` over ``[t_contact - window, t_contact)``; None with fewer
    than :data:`MIN_NOISE_SAMPLES` finite samples there."""
    t = ch.time
    m = (t >= t_contact - window) & (t < t_contact) & np.isfinite(ch.values)
    x = ch.values[m]
    if x.size < MIN_NOISE_SAMPLES:
        return None
    # a quadratic removes the free-fall trend of a displacement (linear for a
    # velocity, constant elsewhere), leaving the noise
    tt = t[m] - t_contact
    x = x - np.polyval(np.polyfit(tt, x, 2), tt)
    sigma = float(np.sqrt(np.dot(x, x) / (x.size - 3)))
    rho = 0.0
    if sigma > 0:
        rho = float(np.dot(x[1:], x[:-1]) / np.dot(x, x))
        rho = min(max(rho, 0.0), 0.99)
    return Noise(sigma=sigma, rho=rho, samples=int(x.size), dt=float(ch.sample_interval))


@dataclasses.dataclass(frozen=True)
class DataUncertainty:
    value: float | None
    note: str


def feature_data_uncertainty(run: Run, features) -> dict[str, DataUncertainty]:
    """u_D [SI unit of each feature] of every feature of a measured run.

    Parameters
    ----------
    run : Run
        The measured run the features came from.
    features : FeatureSet
        Its :func:`~correlate.reduce.features.drop_features`.
    """
    ctx = _NoiseSources(run, features)
    for key, f in features.items():
        if f.channel is not None:
            _channel_feature(ctx, key, f)
        else:
            _timing_or_peak(ctx, key, f)
    u_imp = _impact_velocity(ctx)
    _rebound(ctx, u_imp)
    _stroke(ctx)
    for key in features:
        if key not in ctx.out:
            ctx.put(key, None, "no propagation rule")
    return ctx.out


#: Standard deviation of a uniform quantisation of one sample interval, in sample intervals.
_QUANT = 1.0 / math.sqrt(12.0)


class _NoiseSources:
    """The noise of each channel of a run over its pre-impact window, and the results gathered."""

    def __init__(self, run: Run, features):
        self.run = run
        self.features = features
        self.t_c = features["contact_time"].value if "contact_time" in features else None
        self._noise: dict[str, Noise | None] = {}
        self.acc_name = features.meta.get("detection", {}).get("channel") if hasattr(features, "meta") else None
        self.acc = self.noise(self.acc_name)
        self.dt_acc = run[self.acc_name].sample_interval if self.acc_name in run else None
        self.out: dict[str, DataUncertainty] = {}

    def noise(self, name: str | None) -> Noise | None:
        if name is None or name not in self.run or self.t_c is None:
            return None
        if name not in self._noise:
            self._noise[name] = channel_noise(self.run[name], self.t_c)
        return self._noise[name]

    def put(self, key: str, value, note: str) -> None:
        self.out[key] = DataUncertainty(None if value is None else float(value), note)


def _channel_feature(ctx: _NoiseSources, key: str, f) -> None:
    """A feature of one channel: its peak, peak time, initial or steady-state value."""
    n = ctx.noise(f.channel)
    if f.name in ("peak_time",):
        ctx.put(key, ctx.run[f.channel].sample_interval * _QUANT, "sampling interval / sqrt(12)")
    elif n is None:
        ctx.put(key, None, f"no pre-impact window on {f.channel!r} to estimate the noise")
    elif f.name == "peak":
        ctx.put(key, n.sigma, f"noise std of {f.channel!r}")
    elif f.name in ("initial", "steady_state"):
        count = int(f.meta.get("samples") or n.samples)
        ctx.put(key, n.sigma / math.sqrt(n.n_eff(count)), f"noise std / sqrt(n_eff), n = {count}")
    else:
        ctx.put(key, None, "no propagation rule")


def _timing_or_peak(ctx: _NoiseSources, key: str, f) -> None:
    """A run-level time (threshold crossings) or the peak acceleration."""
    name = f.name
    if name in ("peak_time", "contact_time", "separation_time"):
        ctx.put(key, None if ctx.dt_acc is None else ctx.dt_acc * _QUANT, "sampling interval / sqrt(12)")
    elif name == "contact_duration":
        ctx.put(
            key,
            None if ctx.dt_acc is None else math.sqrt(2.0) * ctx.dt_acc * _QUANT,
            "two threshold times, each sampling interval / sqrt(12)",
        )
    elif name == "peak_acceleration":
        acc = ctx.acc
        ctx.put(
            key,
            None if acc is None else acc.sigma,
            f"noise std of {ctx.acc_name!r}" if acc is not None else "no pre-impact accelerometer window",
        )


def _impact_velocity(ctx: _NoiseSources) -> float | None:
    """The light gate's stated uncertainty, when the impact velocity came from it."""
    features = ctx.features
    if "impact_velocity" not in features:
        return None
    s = ctx.run.scalars.get("impact_velocity")
    method = features["impact_velocity"].meta.get("method", "")
    if "scalar" in method and s is not None and s.uncertainty is not None:
        ctx.put("impact_velocity", float(s.uncertainty), "stated uncertainty of scalar 'impact_velocity'")
        return float(s.uncertainty)
    ctx.put("impact_velocity", None, f"impact velocity ({method or 'unknown method'}) has no stated uncertainty")
    return None


def _rebound(ctx: _NoiseSources, u_imp: float | None) -> None:
    """Velocity change (integrated accelerometer noise), rebound velocity and restitution."""
    features, acc, t_c = ctx.features, ctx.acc, ctx.t_c
    u_dv = None
    if "velocity_change" in features and acc is not None and t_c is not None and "separation_time" in features:
        n_c = max(1, int(round((features["separation_time"].value - t_c) / acc.dt)))
        u_dv = acc.sigma * acc.dt * math.sqrt(n_c * acc.var_factor())
        ctx.put("velocity_change", u_dv, f"accelerometer noise integrated over {n_c} contact samples")
    if "rebound_velocity" in features:
        if u_dv is None:
            ctx.put("rebound_velocity", None, "no accelerometer noise estimate")
        else:
            note = "velocity change and impact velocity uncertainties combined"
            if u_imp is None:
                note = "velocity change only (impact velocity uncertainty unknown)"
            ctx.put("rebound_velocity", math.hypot(u_dv, u_imp or 0.0), note)
    if "restitution" in features and "rebound_velocity" in features and "impact_velocity" in features:
        ur = ctx.out["rebound_velocity"].value
        if ur is None:
            ctx.put("restitution", None, "rebound velocity uncertainty unknown")
        else:
            e = features["restitution"].value
            vr, vi = features["rebound_velocity"].value, features["impact_velocity"].value
            rel = (ur / vr) ** 2 if vr else 0.0
            rel += (u_imp / vi) ** 2 if (u_imp and vi) else 0.0
            ctx.put("restitution", abs(e) * math.sqrt(rel), "propagated from rebound and impact velocity")


def _stroke(ctx: _NoiseSources) -> None:
    """The stroke: noise of its displacement channel, else the accelerometer noise integrated twice."""
    if "stroke" not in ctx.features:
        return
    f = ctx.features["stroke"]
    method = f.meta.get("method", "")
    src = None
    if "'stroke'" in method:
        src = "stroke"
    else:
        for c in ctx.run.names:
            if c.startswith("disp_") and repr(c) in method:
                src = c
    acc, t_c = ctx.acc, ctx.t_c
    if src is not None:
        n = ctx.noise(src)
        ctx.put(
            "stroke",
            None if n is None else n.sigma,
            f"noise std of {src!r}" if n is not None else f"no pre-impact window on {src!r}",
        )
    elif acc is not None and f.time is not None and t_c is not None:
        n = max(1, int(round((f.time - t_c) / acc.dt)))
        ctx.put(
            "stroke",
            acc.sigma * acc.dt**2 * math.sqrt(n**3 / 3.0 * acc.var_factor()),
            f"accelerometer noise integrated twice over {n} samples",
        )
    else:
        ctx.put("stroke", None, "no noise estimate for the stroke source")


def combine_input(spec) -> float:
    """u_input from a number, or from ``[(dS/dx_i, u_xi), ...]``: sqrt(sum (s u)^2)."""
    if isinstance(spec, (int, float)):
        u = float(spec)
    elif isinstance(spec, Sequence) and not isinstance(spec, str):
        try:
            u = math.sqrt(sum((float(s) * float(ux)) ** 2 for s, ux in spec))
        except (TypeError, ValueError):
            raise ParameterError(
                f"input uncertainty {spec!r}",
                field="parameter 'input_uncertainty'",
                expected="a number or a list of (sensitivity dS/dx, u_x) pairs",
            ) from None
    else:
        raise ParameterError(
            f"input uncertainty {spec!r}",
            field="parameter 'input_uncertainty'",
            expected="a number or a list of (sensitivity dS/dx, u_x) pairs",
        )
    if not (math.isfinite(u) and u >= 0):
        raise ParameterError(
            f"input uncertainty {spec!r} gives {u}",
            field="parameter 'input_uncertainty'",
            expected="a finite, non-negative uncertainty",
        )
    return u


def validation_uncertainty(u_d: float | None, u_input: float | None = None, u_num: float | None = None) -> float | None:
    """sqrt(u_num^2 + u_input^2 + u_D^2) of the parts that are known; None if none is."""
    parts = [u for u in (u_d, u_input, u_num) if u is not None]
    if not parts:
        return None
    return float(math.sqrt(sum(u * u for u in parts)))


def is_significant(error: float, u_val: float | None, k: float = DEFAULT_K) -> bool | None:
    """|E| > k u_val; None when u_val is unknown."""
    if u_val is None:
        return None
    return bool(abs(error) > k * u_val)


def check_uncertainty_map(values: Mapping | None, name: str) -> dict[str, float]:
    """A ``{feature key: u [SI]}`` mapping, checked."""
    out = {}
    for key, v in (values or {}).items():
        if name == "input_uncertainty":
            out[str(key)] = combine_input(v)
            continue
        try:
            u = float(v)
        except (TypeError, ValueError):
            raise ParameterError(
                f"{name} of {key!r} is {v!r}", field=f"parameter {name!r}", expected="a number [SI unit of the feature]"
            ) from None
        if not (math.isfinite(u) and u >= 0):
            raise ParameterError(
                f"{name} of {key!r} is {v!r}",
                field=f"parameter {name!r}",
                expected="a finite, non-negative uncertainty",
            )
        out[str(key)] = u
    return out
