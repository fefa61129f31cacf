"""What a calibration fits: measured channels on windows, and scalar measurements.

Every target carries its own uncertainty ``sigma`` in the unit of what it
measures, so that the residual ``(y - f) / sigma`` is dimensionless and
channels of different units (Pa, m/s^2, N) can be stacked into one objective.

The noise of a measured channel is estimated from the channel itself
(:func:`estimate_noise`):

1. the standard deviation of the pre-trigger window (``t < 0``, at least 20
   samples), after removing its linear trend; else
2. the high-pass residual: the median absolute second difference
   ``d_i = y_{i-1} - 2 y_i + y_{i+1}``, which for white noise of standard
   deviation s has standard deviation ``sqrt(6) s``; the MAD is turned into a
   standard deviation with the normal factor 1.4826.

A floor of 1e-4 of the channel's range keeps noise-free (synthetic) channels
from getting infinite weight.

The *correlation* of the noise (:func:`noise_correlation_time`) comes from the
same pre-trigger window, where the model is not involved: the recorded noise
after the reduction's filters (CFC 600 makes 10 kHz white noise correlated
over about five samples).  An autoregressive model (Yule-Walker on the pooled
autocovariance of the segments, order by AIC) gives the integrated
autocorrelation time ``tau = sum_k rho_k = S(0) / var``, the factor by which
the variance of a smooth linear functional of the noise (a score ``zp' r``,
a mean) exceeds its white-noise value; ``n_eff = n / tau``.  Estimating it
from the residuals of the calibrated model instead would count the systematic
signature of a missing effect as "noise" and make every test blind exactly
when the effect is large (docs/diagnosis.md, pitfalls; docs/calibration.md).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ..data import Channel, Run
from ..errors import ComparisonError, CorrelateError, ParameterError
from ..reduce.features import drop_features

#: Fraction of a channel's range used as the smallest noise estimate.
NOISE_FLOOR = 1e-4
#: Samples the pre-trigger window needs before it is trusted for the noise estimate.
MIN_PRETRIGGER = 20
#: Highest autoregressive order of the noise-correlation model.
AR_MAX_ORDER = 8
#: Samples skipped at the start of a record (filter start-up transients of the reduction).
SKIP_START = 5


def estimate_noise(channel: Channel, *, pre_trigger_end: float = 0.0) -> tuple[float, str]:
    """Noise standard deviation of a measured channel (SI unit) and how it was found.

    Parameters
    ----------
    channel : Channel
    pre_trigger_end : float
        End [s] of the quiet window before first contact.

    Returns
    -------
    sigma : float
    method : str
        ``"pre-trigger"`` or ``"high-pass"``.
    """
    y = np.asarray(channel.values, dtype=float)
    finite = y[np.isfinite(y)]
    if finite.size < 5:
        raise ComparisonError(
            f"channel {channel.name!r} has fewer than 5 finite samples",
            field=f"channel '{channel.name}'",
            expected="a measured time history",
        )
    span = float(np.ptp(finite))
    if span == 0.0:
        raise ComparisonError(
            f"channel {channel.name!r} is constant: its noise cannot be estimated",
            field=f"channel '{channel.name}'",
            expected="a measured channel, or a target with sigma",
        )
    floor = NOISE_FLOOR * max(span, float(np.max(np.abs(finite))), np.finfo(float).tiny)
    t = channel.time
    pre = (t < pre_trigger_end) & np.isfinite(y)
    if np.count_nonzero(pre) >= MIN_PRETRIGGER:
        tp, yp = t[pre], y[pre]
        coef = np.polyfit(tp - tp.mean(), yp, 1)
        sigma = float(np.std(yp - np.polyval(coef, tp - tp.mean()), ddof=2))
        return max(sigma, floor), "pre-trigger"
    d2 = finite[:-2] - 2.0 * finite[1:-1] + finite[2:]
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    sigma = 1.4826 * mad / math.sqrt(6.0)
    return max(sigma, floor), "high-pass"


def pre_trigger_segment(channel: Channel, *, pre_trigger_end: float = 0.0) -> np.ndarray | None:
    """The quiet samples before ``pre_trigger_end`` [s] (start-up samples skipped), or None when too few."""
    y = np.asarray(channel.values, dtype=float)
    t = channel.time
    idx = np.flatnonzero((t < pre_trigger_end) & np.isfinite(y))[SKIP_START:]
    if idx.size < MIN_PRETRIGGER:
        return None
    return y[idx]


def noise_correlation_time(segments, *, stride: int = 1, max_order: int = AR_MAX_ORDER) -> tuple[float, float]:
    """Integrated autocorrelation time of a noise process from noise-only segments.

    Parameters
    ----------
    segments : sequence of 1-D arrays
        Noise-only records of one channel (e.g. the pre-trigger windows of the runs), each
        in samples at the channel's rate.
    stride : int
        The fit uses every ``stride``-th sample: the segments are thinned the same way
        (every phase of the thinning is used).
    max_order : int
        Highest AR order tried.

    Returns
    -------
    tau : float
        ``sum_k rho_k`` over all lags (>= 1 is not enforced: a negatively correlated noise gives
        tau < 1; floored at 0.2) in samples of the thinned series.
    rho1 : float
        Lag-1 autocorrelation of the thinned noise.
    """
    from scipy.linalg import solve_toeplitz

    stride = max(int(stride), 1)
    segs = []
    for s in segments:
        s = np.asarray(s, dtype=float)
        for j in range(stride):
            part = s[j::stride]
            if part.size >= 4:
                segs.append(part - part.mean())
    n = sum(s.size for s in segs)
    if n < MIN_PRETRIGGER:
        raise ComparisonError(
            f"{n} noise samples are too few for the noise correlation",
            field="segments",
            expected=f"at least {MIN_PRETRIGGER} samples",
        )
    K = int(min(max_order, max(1, min(s.size for s in segs) // 4)))
    # biased (1/n) autocovariance: positive definite, so the Yule-Walker system is stable
    c = np.zeros(K + 1)
    for s in segs:
        for k in range(min(K, s.size - 1) + 1):
            c[k] += float(s[: s.size - k] @ s[k:])
    c /= n
    if not c[0] > 0:
        return 1.0, 0.0
    best = (0.0, np.zeros(0), c[0])  # order 0: white noise
    best_aic = n * math.log(c[0])
    for p in range(1, K + 1):
        try:
            phi = solve_toeplitz(c[:p], c[1 : p + 1])
        except np.linalg.LinAlgError:
            break
        s2 = float(c[0] - phi @ c[1 : p + 1])
        if not s2 > 0:
            break
        aic = n * math.log(s2) + 2 * p
        if aic < best_aic:
            best_aic, best = aic, (float(p), phi, s2)
    _, phi, s2 = best
    denom = (1.0 - float(np.sum(phi))) ** 2
    tau = s2 / denom / c[0] if denom > 1e-12 else math.inf
    return float(min(max(tau, 0.2), 1e6)), float(c[1] / c[0]) if K >= 1 else 0.0


@dataclasses.dataclass(frozen=True)
class ChannelTarget:
    """One measured time history of one run, fitted on a window.

    Parameters
    ----------
    run_id : str
    channel : str
        Canonical channel name, present in the measured and simulated runs.
    window : (float, float), optional
        Start and end [s]; default the whole measured channel.
    sigma : float, optional
        Noise standard deviation (SI unit of the channel); estimated from the
        measured channel when not given.
    weight : float
        Extra relative weight (1 = as the noise says).
    stride : int
        Use every ``stride``-th measured sample (thins 10 kHz+ data for speed;
        the autocorrelation correction accounts for what is left).
    """

    run_id: str
    channel: str
    window: tuple[float, float] | None = None
    sigma: float | None = None
    weight: float = 1.0
    stride: int = 1

    @property
    def label(self) -> str:
        return f"{self.run_id}/{self.channel}"

    def __post_init__(self):
        if self.sigma is not None and not (math.isfinite(self.sigma) and self.sigma > 0):
            raise ParameterError(f"sigma {self.sigma!r} is not a positive number", field=f"target '{self.label}'")
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise ParameterError(f"weight {self.weight!r} is not a positive number", field=f"target '{self.label}'")
        if int(self.stride) < 1:
            raise ParameterError(f"stride {self.stride!r} is below 1", field=f"target '{self.label}'")


def _channel_op(op: str) -> Callable[[Channel], float]:
    def peak(ch):
        return float(np.max(ch.values))

    def minimum(ch):
        return float(np.min(ch.values))

    def absmax(ch):
        return float(np.max(np.abs(ch.values)))

    def initial(ch):
        pre = ch.time < 0.0
        vals = ch.values[pre] if np.count_nonzero(pre) >= 3 else ch.values[: max(3, ch.n // 50)]
        return float(np.mean(vals))

    def final(ch):
        return float(np.mean(ch.values[-max(3, ch.n // 50) :]))

    def peak_time(ch):
        return float(ch.time[int(np.argmax(ch.values))])

    ops = {
        "peak": peak,
        "max": peak,
        "min": minimum,
        "absmax": absmax,
        "initial": initial,
        "final": final,
        "peak_time": peak_time,
    }
    return ops[op]


CHANNEL_OPS = ("peak", "max", "min", "absmax", "initial", "final", "peak_time")

#: Feature names of the reduction (correlate.reduce) mapped to a channel operation used when the reduction
#: package is not available.
_FEATURE_FALLBACKS = {
    "peak_acceleration": ("accel_", "absmax"),
    "stroke": ("stroke", "peak"),
}


def extract_scalar(run: Run, key: str) -> float:
    """The value of scalar ``key`` in a (simulated or measured) run [SI].

    Looks, in order, for a run scalar of that name, a ``"<channel>.<op>"``
    expression (op one of :data:`CHANNEL_OPS`, e.g. ``"P1.peak"``,
    ``"F3.peak"``, ``"P1.initial"``), a drop-test feature of
    ``correlate.reduce.features.drop_features`` (``"rebound_velocity"``,
    ``"stroke"``, ``"peak_acceleration"``...), and simple fallbacks for the
    stroke (peak of ``stroke``) and peak acceleration (largest ``accel_*``).
    """
    if key in run.scalars:
        return float(run.scalars[key].value)
    if "." in key:
        chan, op = key.rsplit(".", 1)
        if op in CHANNEL_OPS and chan in run:
            return _channel_op(op)(run[chan])
    if key == "rebound_velocity":
        for name in ("vel_plate_z", "vel_lander_z", "vel_sphere_x"):
            if name in run:
                return float(np.max(run[name].values))
    try:
        feats = drop_features(run)
    except CorrelateError:  # a run the drop reduction cannot read (no pulse): try the fallbacks below
        feats = None
    for fk in feats or ():
        feat = feats[fk]
        if key in (feat.key, getattr(feat, "name", None)):
            return float(feat.value)
    if key in _FEATURE_FALLBACKS:
        prefix, op = _FEATURE_FALLBACKS[key]
        chans = [c for c in run if c.name.startswith(prefix)]
        if chans:
            return max(_channel_op(op)(c) for c in chans)
    raise ComparisonError(
        f"run {run.id!r} has no scalar, channel feature or drop feature {key!r}",
        field=f"target '{key}'",
        expected="a run scalar, '<channel>.<op>' or a drop feature",
    )


@dataclasses.dataclass(frozen=True)
class ScalarTarget:
    """One measured number of one run (peak acceleration, stroke, rebound speed, peak pressure...).

    Parameters
    ----------
    run_id : str
    name : str
        Key understood by :func:`extract_scalar` (``"P1.peak"``, ``"stroke"``,
        ``"rebound_velocity"``), or any label when ``extract`` is given.
    value : float
        Measured value [SI].
    sigma : float
        Its uncertainty (standard deviation) [SI].
    extract : callable, optional
        ``extract(run) -> float``; default :func:`extract_scalar` with ``name``.
    unit : str
        For reports.
    """

    run_id: str
    name: str
    value: float
    sigma: float
    extract: Callable[[Run], float] | None = None
    unit: str = ""
    weight: float = 1.0

    @property
    def label(self) -> str:
        return f"{self.run_id}/{self.name}"

    def __post_init__(self):
        if not math.isfinite(self.value):
            raise ParameterError(f"value {self.value!r} is not a finite number", field=f"target '{self.label}'")
        if not (math.isfinite(self.sigma) and self.sigma > 0):
            raise ParameterError(
                f"uncertainty {self.sigma!r} is not a positive number",
                field=f"target '{self.label}'",
                expected="a positive standard deviation",
            )

    def evaluate(self, run: Run) -> float:
        fn = self.extract or (lambda r: extract_scalar(r, self.name))
        v = float(fn(run))
        if not math.isfinite(v):
            raise ComparisonError(
                f"scalar {self.name!r} of the simulated run {run.id!r} is not finite", field=f"target '{self.label}'"
            )
        return v
