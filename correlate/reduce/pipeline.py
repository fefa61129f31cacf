"""The reduction pipeline: missing samples, filter, time zero, bias removal, resampling.

:func:`reduce_run` applies the steps a :class:`ReductionSettings` describes,
in this order:

1. **CFC filter** per quantity, after the **missing samples** (NaN, e.g. MME
   ``NOVALUE``) are dealt with: interior gaps filled by linear interpolation,
   end gaps cut, or an error (:mod:`correlate.reduce.missing`; recorded as a
   ``fill_missing`` step only when a sample is missing).  The filter class
   per quantity (defaults below), SAE J211-1 or ISO 6487;
2. **time zero**: first contact found on the plate accelerometer (threshold
   5 % of peak, sustained 1 ms, backtracked to the start of the rise) and
   every channel shifted so that contact is at t = 0;
3. **bias removal** of the accelerometers from the pre-contact window
   (default -10 ms .. 0, i.e. the free fall just before contact); skipped
   for simulated runs (``run.meta["kind"] == "simulated"``), which have no
   sensor offset;
4. **resampling** to a common uniform time base, if ``resample_dt`` is set.

Filtering first makes the contact detection robust to noise; the filter is
linear, so removing the bias after it gives the same result as before it.
Every step appends ``{"step": ..., "params": ...}`` to
``run.meta["pipeline"]`` and to the history of each channel it changes, and
the settings used are stored in ``run.meta["reduction_settings"]``.

Defaults (documented choices, override them in the campaign manifest):

=====================  ==========================================================
``cfc``                acceleration 180 (integrated to velocity/displacement,
                       SAE J211-1 practice), pressure 600 (no standard class for
                       airbag pressure: the lab's choice), force 600 (load
                       cells 60-600); other quantities unfiltered
``zero_window``        (-0.010, 0.0) s, relative to the detected contact
``time_zero``          "threshold" (or "given", "meta", "trigger_channel", "none")
``resample_dt``        None (keep each channel's time base)
``missing``            "interpolate" (or "error")
=====================  ==========================================================
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from ..data import Run
from ..errors import CorrelateError, ParameterError, SchemaError
from ..units import QUANTITY_SI
from .features import FeatureSet, drop_features
from .filters import filter_run
from .missing import MISSING_POLICIES, missing_run
from .resample import resample_run
from .timezero import DEFAULT_FRACTION, DEFAULT_SUSTAIN, find_time_zero
from .zeroing import DEFAULT_WINDOW, set_time_zero, zero_run

#: Default channel frequency class per quantity.
DEFAULT_CFC: dict[str, int | None] = {"acceleration": 180, "pressure": 600, "force": 600}

_TIME_ZERO_METHODS = ("threshold", "given", "meta", "trigger_channel", "none")


@dataclasses.dataclass
class ReductionSettings:
    """How to reduce a run; plain data, so a campaign manifest can carry it.

    Attributes
    ----------
    cfc : dict
        Quantity -> channel frequency class (None = unfiltered).  In
        :meth:`from_dict` a partial table is merged onto :data:`DEFAULT_CFC`,
        and ``"none"``/``"off"``/0 mean unfiltered (TOML has no null); the flat
        spelling ``cfc_<quantity> = class`` is accepted too.
    cfc_channels : dict
        Channel name -> class, overriding ``cfc``.
    standard : str
        ``"SAE"`` (J211-1) or ``"ISO"`` (6487).
    padding : str or int
        Filter end padding (see :mod:`correlate.reduce.filters`).
    time_zero : str
        ``"threshold"``, ``"given"``, ``"meta"``, ``"trigger_channel"`` or ``"none"``.
    time_zero_channel : str, optional
        Channel for ``"threshold"`` (default the plate accelerometer) or
        ``"trigger_channel"``.
    time_zero_time : float, optional
        Time [s] for ``"given"``.
    time_zero_fraction, time_zero_sustain : float
        Threshold fraction of peak and sustain time [s].
    zero : bool
        Remove the bias of ``zero_quantities``.
    zero_window : (float, float)
        Bias window [s] relative to time zero.
    zero_quantities : list of str
    zero_missing : str
        ``"error"`` or ``"skip"`` when the window holds no samples.
    zero_simulated : bool
        Also zero simulated runs (default no).
    resample_dt : float, optional
        Common sample interval [s]; None keeps the channels' own.
    resample_window : (float, float), optional
        Limits [s] of the common time base.
    missing : str
        ``"interpolate"`` (fill interior gaps of missing samples linearly,
        cut end gaps) or ``"error"``; see :mod:`correlate.reduce.missing`.
    """

    cfc: dict = dataclasses.field(default_factory=lambda: dict(DEFAULT_CFC))
    cfc_channels: dict = dataclasses.field(default_factory=dict)
    standard: str = "SAE"
    padding: Any = "iso"
    time_zero: str = "threshold"
    time_zero_channel: str | None = None
    time_zero_time: float | None = None
    time_zero_fraction: float = DEFAULT_FRACTION
    time_zero_sustain: float = DEFAULT_SUSTAIN
    zero: bool = True
    zero_window: tuple = DEFAULT_WINDOW
    zero_quantities: tuple = ("acceleration",)
    zero_missing: str = "error"
    zero_simulated: bool = False
    resample_dt: float | None = None
    resample_window: tuple | None = None
    missing: str = "interpolate"

    def __post_init__(self):
        self.validate()

    def validate(self, source: str | None = None) -> None:
        """Raise :class:`SchemaError` for an impossible setting."""
        try:
            self._validate(source)
        except (TypeError, ValueError) as exc:
            raise SchemaError(
                f"bad reduction setting: {exc}",
                source=source,
                field="reduction",
                expected="settings as documented in correlate.reduce.pipeline",
            ) from None

    def _validate(self, source: str | None) -> None:
        def bad(key, problem, expected):
            raise SchemaError(problem, source=source, field=f"key {key!r}", expected=expected)

        for key in ("cfc", "cfc_channels"):
            value = getattr(self, key)
            if not isinstance(value, Mapping):
                bad(key, f"{key} must be a table", "quantity = class, e.g. {acceleration = 180}")
            for k, c in value.items():
                if key == "cfc" and k not in QUANTITY_SI:
                    bad(f"cfc.{k}", f"unknown quantity {k!r}", "one of " + ", ".join(QUANTITY_SI))
                if c is None:
                    continue
                if isinstance(c, bool) or not isinstance(c, (int, float)) or not (math.isfinite(c) and c > 0):
                    bad(
                        f"{key}.{k}",
                        f"channel frequency class {c!r} is not a positive number",
                        "a class such as 60, 180, 600, 1000, or none",
                    )
        if str(self.standard).upper() not in ("SAE", "ISO"):
            bad("standard", f"unknown filter standard {self.standard!r}", "'SAE' or 'ISO'")
        if self.time_zero not in _TIME_ZERO_METHODS:
            bad("time_zero", f"unknown time-zero method {self.time_zero!r}", ", ".join(_TIME_ZERO_METHODS))
        if self.time_zero == "given" and self.time_zero_time is None:
            bad("time_zero_time", "time_zero = 'given' needs time_zero_time", "a time [s]")
        if not (0 < float(self.time_zero_fraction) < 1):
            bad("time_zero_fraction", f"{self.time_zero_fraction!r} is outside (0, 1)", "e.g. 0.05")
        if not float(self.time_zero_sustain) >= 0:
            bad("time_zero_sustain", f"{self.time_zero_sustain!r} is negative", "a duration [s] >= 0")
        try:
            w0, w1 = (float(v) for v in self.zero_window)
        except (TypeError, ValueError):
            bad("zero_window", f"{self.zero_window!r} is not a (start, end) pair", "e.g. [-0.010, 0.0]")
        if not w0 < w1:
            bad("zero_window", f"{self.zero_window!r} is empty or reversed", "start < end [s]")
        if self.zero_missing not in ("error", "skip"):
            bad("zero_missing", f"{self.zero_missing!r}", "'error' or 'skip'")
        if self.missing not in MISSING_POLICIES:
            bad("missing", f"unknown missing-sample policy {self.missing!r}", " or ".join(MISSING_POLICIES))
        if self.resample_dt is not None and not (float(self.resample_dt) > 0 and math.isfinite(self.resample_dt)):
            bad("resample_dt", f"{self.resample_dt!r} is not a positive interval", "a sample interval [s]")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, *, source: str | None = None) -> ReductionSettings:
        """Settings from a plain mapping (a manifest table); unknown keys are refused."""
        if data is None:
            return cls()
        if isinstance(data, ReductionSettings):
            return data
        if not isinstance(data, Mapping):
            raise SchemaError(
                f"reduction settings must be a table, got {type(data).__name__}",
                source=source,
                field="reduction",
                expected="a table of settings",
            )
        names = {f.name for f in dataclasses.fields(cls)}
        data = dict(data)
        # flat TOML spelling: cfc_acceleration = 180 is cfc = {acceleration = 180}
        flat = {k[4:]: data.pop(k) for k in list(data) if k.startswith("cfc_") and k != "cfc_channels"}
        for q in flat:
            if q not in QUANTITY_SI:
                raise SchemaError(
                    f"unknown reduction setting 'cfc_{q}'",
                    source=source,
                    field=f"key 'cfc_{q}'",
                    expected="cfc_<quantity> with a quantity such as acceleration, pressure, force",
                )
        if flat:
            data["cfc"] = {**dict(data.get("cfc") or {}), **flat}
        unknown = [k for k in data if k not in names]
        if unknown:
            raise SchemaError(
                f"unknown reduction setting {unknown[0]!r}",
                source=source,
                field=f"key {unknown[0]!r}",
                expected="one of " + ", ".join(sorted(names)),
            )
        kwargs = dict(data)
        for key in ("cfc", "cfc_channels"):
            if isinstance(kwargs.get(key), Mapping):
                # TOML has no null: "none", "off" or 0 mean unfiltered
                kwargs[key] = {
                    k: (
                        None
                        if (isinstance(v, str) and v.lower() in ("none", "off")) or (v == 0 and not isinstance(v, str))
                        else v
                    )
                    for k, v in kwargs[key].items()
                }
        if isinstance(kwargs.get("cfc"), Mapping):
            kwargs["cfc"] = {**DEFAULT_CFC, **kwargs["cfc"]}  # a partial table overrides the defaults
        for key in ("zero_window", "resample_window", "zero_quantities"):
            if kwargs.get(key) is not None and not isinstance(kwargs[key], str):
                try:
                    kwargs[key] = tuple(kwargs[key])
                except TypeError:
                    raise SchemaError(
                        f"{key} must be a list", source=source, field=f"key {key!r}", expected="a list"
                    ) from None
        try:
            obj = cls(**kwargs)
        except SchemaError as exc:
            raise SchemaError(exc.problem, source=source, field=exc.field, expected=exc.expected) from None
        return obj

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON/TOML-friendly mapping."""
        d = dataclasses.asdict(self)
        for key in ("zero_window", "resample_window", "zero_quantities"):
            if d[key] is not None:
                d[key] = list(d[key])
        return d


# --- steps --------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Step:
    """One named reduction step: ``fn(run, **params) -> Run``."""

    name: str
    fn: Callable[..., Run]
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __call__(self, run: Run) -> Run:
        return self.fn(run, **dict(self.params))


def _filter_step(run: Run, *, cfc, cfc_channels, standard, padding, missing="interpolate") -> Run:
    # missing samples first: a filter would spread one NaN over the record (recorded only when there are any)
    run = missing_run(run, missing)
    return filter_run(run, cfc, channels=cfc_channels, standard=standard, padding=padding)


def _time_zero_step(run: Run, *, method, channel, time, fraction, sustain) -> Run:
    if method == "none":
        return run.replace(step={"step": "set_time_zero", "params": {"method": "none"}})
    tz = find_time_zero(run, method=method, channel=channel, time=time, fraction=fraction, sustain=sustain)
    out = set_time_zero(run, tz.time, how=tz.as_dict())
    out.meta["time_zero"] = tz.as_dict()
    return out


def _zero_step(run: Run, *, window, quantities, missing, simulated) -> Run:
    if run.meta.get("kind") == "simulated" and not simulated:
        return run.replace(step={"step": "remove_bias", "params": {"skipped": "simulated run"}})
    return zero_run(run, window, quantities=quantities, missing=missing)


def _resample_step(run: Run, *, dt, window) -> Run:
    return resample_run(run, dt, window=window)


class Pipeline:
    """An ordered list of steps applied to a run.

    Parameters
    ----------
    steps : iterable of Step or callable
        Each takes a Run and returns a Run (plain callables are wrapped with
        their ``__name__``).  Steps built by :meth:`from_settings` record
        themselves in ``run.meta["pipeline"]``; a plain callable should call
        ``run.replace(step=...)`` itself.
    """

    def __init__(self, steps: Iterable[Step | Callable[[Run], Run]] = ()):
        self.steps: list[Step] = []
        for s in steps:
            if isinstance(s, Step):
                self.steps.append(s)
            elif callable(s):
                self.steps.append(Step(getattr(s, "__name__", "step"), lambda run, _f=s: _f(run)))
            else:
                raise ParameterError(
                    f"pipeline step {s!r} is not callable",
                    field="parameter 'steps'",
                    expected="Step objects or functions Run -> Run",
                )

    @classmethod
    def from_settings(cls, settings: ReductionSettings | Mapping[str, Any] | None = None) -> Pipeline:
        s = ReductionSettings.from_dict(settings) if not isinstance(settings, ReductionSettings) else settings
        steps = [
            Step(
                "cfc_filter",
                _filter_step,
                {
                    "cfc": dict(s.cfc),
                    "cfc_channels": dict(s.cfc_channels),
                    "standard": s.standard,
                    "padding": s.padding,
                    "missing": s.missing,
                },
            ),
            Step(
                "time_zero",
                _time_zero_step,
                {
                    "method": s.time_zero,
                    "channel": s.time_zero_channel,
                    "time": s.time_zero_time,
                    "fraction": s.time_zero_fraction,
                    "sustain": s.time_zero_sustain,
                },
            ),
        ]
        if s.zero:
            steps.append(
                Step(
                    "remove_bias",
                    _zero_step,
                    {
                        "window": tuple(s.zero_window),
                        "quantities": tuple(s.zero_quantities),
                        "missing": s.zero_missing,
                        "simulated": s.zero_simulated,
                    },
                )
            )
        if s.resample_dt is not None:
            steps.append(Step("resample", _resample_step, {"dt": s.resample_dt, "window": s.resample_window}))
        return cls(steps)

    def apply(self, run: Run) -> Run:
        for step in self.steps:
            try:
                run = step(run)
            except CorrelateError as exc:
                if exc.source is None:
                    exc.source = f"run {run.id!r}, step {step.name!r}"
                    exc.args = (exc.message,)
                raise
        return run

    __call__ = apply

    def __repr__(self) -> str:
        return "Pipeline([" + ", ".join(s.name for s in self.steps) + "])"


def reduce_run(run: Run, settings: ReductionSettings | Mapping[str, Any] | None = None) -> Run:
    """Reduce one run with ``settings`` (a :class:`ReductionSettings` or plain dict).

    Returns a new run; the input run is not changed.  The settings are stored
    in ``meta["reduction_settings"]`` and the applied steps in
    ``meta["pipeline"]``.
    """
    s = ReductionSettings.from_dict(settings) if not isinstance(settings, ReductionSettings) else settings
    out = Pipeline.from_settings(s).apply(run)
    out.meta["reduction_settings"] = s.to_dict()
    return out


def features_table(
    runs: Iterable[Run | FeatureSet] | Mapping[str, Run | FeatureSet],
    *,
    features: Mapping[str, FeatureSet] | None = None,
    **kwargs,
):
    """A :class:`pandas.DataFrame` of drop-test features: one row per feature, one column per run.

    Parameters
    ----------
    runs : iterable of Run or FeatureSet, or mapping id -> Run/FeatureSet
        Runs get :func:`~correlate.reduce.features.drop_features` (with
        ``kwargs``) unless ``features`` already holds their feature set;
        feature sets are used as they are.
    features : mapping run id -> FeatureSet, optional
        Feature sets already computed.

    Returns
    -------
    pandas.DataFrame
        Index: feature keys (in first-seen order); columns: run ids; values in
        SI units, listed in ``frame.attrs["units"]`` (key -> unit).  A feature
        a run lacks is NaN in its column.
    """
    import pandas as pd

    known = dict(features or {})
    items = list(runs.items()) if isinstance(runs, Mapping) else [(None, r) for r in runs]
    columns: dict[str, dict[str, float]] = {}
    units: dict[str, str] = {}
    for i, (rid, r) in enumerate(items):
        key = rid or getattr(r, "id", None) or getattr(r, "run_id", None) or f"run{i}"
        if isinstance(r, Run):
            fs = known[key] if key in known else drop_features(r, **kwargs)
        else:
            fs = r
        if not isinstance(fs, FeatureSet):
            raise ParameterError(
                f"cannot tabulate a {type(r).__name__}", field="parameter 'runs'", expected="Runs or FeatureSets"
            )
        if key in columns:
            raise ParameterError(f"two runs with id {key!r}", field="parameter 'runs'", expected="unique run ids")
        columns[key] = fs.as_dict()
        for k, f in fs.items():
            units.setdefault(k, f.unit)
    frame = pd.DataFrame(columns, index=list(units), dtype=float)
    frame.index.name = "feature"
    frame.attrs["units"] = units
    return frame
