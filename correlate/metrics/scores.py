"""Every time-history score of one test / model channel pair.

:func:`score_channels` aligns two channels (:func:`correlate.metrics.timebase.align`)
and computes the chosen metric groups; :func:`score_pair` does the same for
bare arrays.  The result, :class:`ChannelScores`, holds one flat mapping of
metric key -> float (never NaN: degenerate curves get the defined values of
each metric's module, or the call raises :class:`~correlate.errors.ComparisonError`).

Metric groups and their keys (1 = perfect for the ISO and CORA scores,
0 = perfect for the error measures):

========== ===========================================================================
group      keys
========== ===========================================================================
iso        iso_corridor, iso_phase, iso_magnitude, iso_slope, iso_rating, iso_shift [s]
cora       cora_corridor, cora_progression, cora_size, cora_phase, cora_rating, cora_shift [s]
sprague_geers  sg_magnitude, sg_phase, sg_comprehensive
geers      geers_magnitude, geers_phase, geers_comprehensive
russell    russell_magnitude, russell_phase, russell_comprehensive
nrmse      nrmse, bias
peak       peak_time_shift [s], peak_error
========== ===========================================================================
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ..data import Channel
from ..errors import ComparisonError, ParameterError
from . import cora as _cora
from . import geers as _geers
from . import iso18571 as _iso
from . import pointwise as _pw
from .timebase import MIN_SAMPLES, Aligned, align, aligned_arrays

#: Metric groups and the keys each one fills, in display order.
GROUPS: dict[str, tuple[str, ...]] = {
    "iso": ("iso_corridor", "iso_phase", "iso_magnitude", "iso_slope", "iso_rating", "iso_shift"),
    "cora": ("cora_corridor", "cora_progression", "cora_size", "cora_phase", "cora_rating", "cora_shift"),
    "sprague_geers": ("sg_magnitude", "sg_phase", "sg_comprehensive"),
    "geers": ("geers_magnitude", "geers_phase", "geers_comprehensive"),
    "russell": ("russell_magnitude", "russell_phase", "russell_comprehensive"),
    "nrmse": ("nrmse", "bias"),
    "peak": ("peak_time_shift", "peak_error"),
}

ALL_METRICS: tuple[str, ...] = tuple(GROUPS)

#: Keys whose values are times [s]; every other key is dimensionless.
TIME_KEYS = frozenset({"iso_shift", "cora_shift", "peak_time_shift"})


def resolve_metrics(metrics: str | Iterable[str] | None) -> tuple[str, ...]:
    """Metric groups from a name, a list of names, or None / "all"."""
    if metrics is None or metrics == "all":
        return ALL_METRICS
    if isinstance(metrics, str):
        metrics = [m.strip() for m in metrics.split(",") if m.strip()]
    out = []
    for m in metrics:
        if m == "all":
            return ALL_METRICS
        if m not in GROUPS:
            raise ParameterError(
                f"unknown metric group {m!r}",
                field="parameter 'metrics'",
                expected="some of " + ", ".join(GROUPS) + " or 'all'",
            )
        if m not in out:
            out.append(m)
    if not out:
        raise ParameterError(
            "no metric group chosen", field="parameter 'metrics'", expected="some of " + ", ".join(GROUPS)
        )
    return tuple(out)


def metric_keys(metrics: str | Iterable[str] | None = None) -> tuple[str, ...]:
    """The value keys the given metric groups produce, in display order."""
    return tuple(k for g in resolve_metrics(metrics) for k in GROUPS[g])


@dataclasses.dataclass(frozen=True)
class ChannelScores:
    """The scores of one channel pair over one window.

    Attributes
    ----------
    test_channel, model_channel : str
    quantity : str
    window : (float, float)
        First and last common sample time [s].
    n : int
        Common samples.
    dt : float
        Common sample interval [s].
    values : dict
        Metric key -> float (see the module table).
    phase : str
        "whole", or the impact phase the window covers.
    resampled : (bool, bool)
        Whether test / model were interpolated onto the common base.
    notes : tuple of str
    """

    test_channel: str
    model_channel: str
    quantity: str
    window: tuple[float, float]
    n: int
    dt: float
    values: Mapping[str, float]
    phase: str = "whole"
    resampled: tuple[bool, bool] = (False, False)
    notes: tuple[str, ...] = ()

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    @property
    def iso_grade(self) -> str | None:
        """The ISO/TS 18571 grade of ``iso_rating`` (None without the iso group)."""
        r = self.values.get("iso_rating")
        return None if r is None else _iso.grade(r)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (times in s)."""
        return {
            "test_channel": self.test_channel,
            "model_channel": self.model_channel,
            "quantity": self.quantity,
            "phase": self.phase,
            "window_s": list(self.window),
            "samples": self.n,
            "dt_s": self.dt,
            "resampled": list(self.resampled),
            "scores": dict(self.values),
            "iso_grade": self.iso_grade,
            "notes": list(self.notes),
        }


def score_aligned(
    al: Aligned,
    metrics=None,
    *,
    iso: _iso.ISOParameters = _iso.DEFAULT,
    cora: _cora.CORAParameters = _cora.DEFAULT,
    norm: float | None = None,
    phase: str = "whole",
    notes: Iterable[str] = (),
) -> ChannelScores:
    """Scores of two curves already on one time base.

    ``norm`` replaces max |test| as the scale of the corridors, the NRMSE and
    the bias (the per-phase scores pass the whole window's scale).
    """
    groups = resolve_metrics(metrics)
    y_t, y_m, name = al.test, al.model, al.test_name
    v: dict[str, float] = {}
    for g in groups:
        if g == "iso":
            r = _iso.iso18571(y_t, y_m, al.dt, iso, norm=norm)
            v.update(
                iso_corridor=r.corridor,
                iso_phase=r.phase,
                iso_magnitude=r.magnitude,
                iso_slope=r.slope,
                iso_rating=r.rating,
                iso_shift=r.shift * al.dt,
            )
        elif g == "cora":
            r = _cora.cora(y_t, y_m, cora, norm=norm)
            v.update(
                cora_corridor=r.corridor,
                cora_progression=r.progression,
                cora_size=r.size,
                cora_phase=r.phase,
                cora_rating=r.rating,
                cora_shift=r.shift * al.dt,
            )
        elif g == "sprague_geers":
            r = _geers.sprague_geers(y_t, y_m, name=name)
            v.update(sg_magnitude=r.magnitude, sg_phase=r.phase, sg_comprehensive=r.comprehensive)
        elif g == "geers":
            r = _geers.geers_1984(y_t, y_m, name=name)
            v.update(geers_magnitude=r.magnitude, geers_phase=r.phase, geers_comprehensive=r.comprehensive)
        elif g == "russell":
            r = _geers.russell(y_t, y_m, name=name)
            v.update(russell_magnitude=r.magnitude, russell_phase=r.phase, russell_comprehensive=r.comprehensive)
        elif g == "nrmse":
            v.update(nrmse=_pw.nrmse(y_t, y_m, norm=norm, name=name), bias=_pw.bias(y_t, y_m, norm=norm, name=name))
        elif g == "peak":
            r = _pw.peak(al.time, y_t, y_m, norm=norm, name=name)
            v.update(peak_time_shift=r.time_shift, peak_error=r.error)
    v = {k: float(x) for k, x in v.items()}
    bad = [k for k, x in v.items() if not np.isfinite(x)]
    if bad:  # every metric defines its degenerate cases; this is a guard, not a path
        raise ComparisonError(
            f"scores {', '.join(bad)} came out non-finite", field=f"channel {name!r}", expected="finite curves"
        )
    return ChannelScores(
        test_channel=al.test_name,
        model_channel=al.model_name,
        quantity=al.quantity,
        window=al.window,
        n=al.n,
        dt=al.dt,
        values=v,
        phase=phase,
        resampled=al.resampled,
        notes=tuple(notes),
    )


def score_channels(
    test: Channel,
    model: Channel,
    window: tuple[float | None, float | None] | None = None,
    metrics=None,
    *,
    dt: float | None = None,
    iso: _iso.ISOParameters = _iso.DEFAULT,
    cora: _cora.CORAParameters = _cora.DEFAULT,
    min_samples: int = MIN_SAMPLES,
) -> ChannelScores:
    """Every chosen time-history score of a test and a model channel.

    Parameters
    ----------
    test, model : Channel
        Measured (reference) and computed channel of one quantity.
    window : (float or None, float or None), optional
        Time window [s]; default the overlap of the two channels.
    metrics : str or list of str, optional
        Metric groups (see :data:`GROUPS`); default all.
    dt : float, optional
        Common sample interval [s]; default the test channel's.
    iso, cora : parameter sets, optional

    Raises
    ------
    ComparisonError
        The channels cannot be put on one base (see ``align``) or a chosen
        measure is undefined for them (a curve identically zero).
    """
    al = align(test, model, window, dt=dt, min_samples=min_samples)
    notes = []
    if al.resampled[1]:
        notes.append(f"model channel {model.name!r} interpolated onto the test time base")
    if al.resampled[0]:
        notes.append(f"test channel {test.name!r} interpolated onto a dt = {al.dt:g} s base")
    return score_aligned(al, metrics, iso=iso, cora=cora, notes=notes)


def score_pair(
    t,
    y_test,
    y_model,
    window: tuple[float | None, float | None] | None = None,
    metrics=None,
    *,
    name: str = "signal",
    iso: _iso.ISOParameters = _iso.DEFAULT,
    cora: _cora.CORAParameters = _cora.DEFAULT,
) -> ChannelScores:
    """Scores of two sample arrays on one time base ``t`` [s]."""
    al = aligned_arrays(t, y_test, y_model, window=window, name=name)
    return score_aligned(al, metrics, iso=iso, cora=cora)
