"""The one data type for measured and simulated data.

A :class:`Run` is one drop test, or one simulation of it: named
:class:`Channel` objects (time histories in SI units with their metadata),
:class:`Scalar` measurements (an impact velocity from a light gate, a stroke
read off a tape) and free metadata.  Readers return Runs, the simulator returns
Runs, and every reduction, comparison, plot and report takes Runs, so that
test and model are always handled the same way.

Channels are immutable: every processing step returns a new channel and
appends what it did to ``meta["history"]``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np

from .errors import InputError, UnitError
from .units import QUANTITY_SI, check_unit, conversion, convert, to_si

#: Metadata keys with a fixed meaning (others are free).
CHANNEL_META_KEYS = (
    "location",  # body the sensor sits on: "plate", "lander", "bag1", "sphere" ...
    "bag",  # bag number (1-based) for bag channels
    "lobe",  # lobe number within the bag
    "tendon",  # tendon number
    "direction",  # "x", "y", "z", "r" (resultant)
    "cfc",  # channel filter class applied (None = unfiltered)
    "source_file",  # file the channel was read from
    "original_unit",  # unit as the file gave it
    "original_name",  # name as the file gave it
    "pressure_reference",  # "absolute" or "gauge"
    "history",  # list of processing steps applied, oldest first
)


def _readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view (no copy), leaving the caller's array writeable."""
    view = np.ascontiguousarray(a, dtype=np.float64).view()
    view.flags.writeable = False
    return view


@dataclasses.dataclass(frozen=True, eq=False)
class Channel:
    """One time history in SI units.

    Parameters
    ----------
    name : str
        Canonical channel name (see docs/formats.md), e.g. ``"accel_plate_z"``,
        ``"P1"``, ``"F3"``, ``"stroke"``.
    quantity : str
        Physical quantity, a key of :data:`correlate.units.QUANTITY_SI`.
    values : numpy.ndarray
        Samples in the SI unit of ``quantity``.
    dt : float, optional
        Sample interval [s] of a uniform time base.
    t0 : float
        Time of the first sample [s] of a uniform time base.
    time : numpy.ndarray, optional
        Explicit, strictly increasing sample times [s]; give either this or ``dt``.
    meta : dict
        Metadata; see :data:`CHANNEL_META_KEYS` for the keys with a fixed meaning.
    """

    name: str
    quantity: str
    values: np.ndarray
    dt: float | None = None
    t0: float = 0.0
    time_explicit: np.ndarray | None = None
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.quantity not in QUANTITY_SI:
            raise UnitError(
                f"channel {self.name!r}: unknown quantity {self.quantity!r}",
                expected="one of " + ", ".join(QUANTITY_SI),
            )
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim != 1:
            raise InputError(f"channel {self.name!r}: values must be one-dimensional, got shape {values.shape}")
        object.__setattr__(self, "values", _readonly(values))
        if (self.dt is None) == (self.time_explicit is None):
            raise InputError(f"channel {self.name!r}: give either a sample interval dt or explicit times")
        if self.dt is not None:
            dt = float(self.dt)
            if not (math.isfinite(dt) and dt > 0):
                raise InputError(f"channel {self.name!r}: sample interval {self.dt!r} is not a positive number")
            object.__setattr__(self, "dt", dt)
            object.__setattr__(self, "t0", float(self.t0))
        else:
            t = np.asarray(self.time_explicit, dtype=np.float64)
            if t.shape != values.shape:
                raise InputError(
                    f"channel {self.name!r}: {t.size} time stamps for {values.size} samples",
                    expected="one time stamp per sample",
                )
            if t.size > 1 and not np.all(np.diff(t) > 0):
                raise InputError(
                    f"channel {self.name!r}: time is not strictly increasing",
                    expected="monotonic time without duplicates",
                )
            object.__setattr__(self, "time_explicit", _readonly(t))
            object.__setattr__(self, "t0", float(t[0]) if t.size else 0.0)
        object.__setattr__(self, "meta", dict(self.meta))

    # --- construction -------------------------------------------------
    @classmethod
    def from_unit(
        cls,
        name: str,
        values,
        unit: str,
        *,
        quantity: str | None = None,
        dt: float | None = None,
        t0: float = 0.0,
        time=None,
        **meta,
    ) -> Channel:
        """Build a channel from values in any unit; they are converted to SI.

        The given unit is kept as ``meta["original_unit"]``.
        """
        si_values, _, quantity = to_si(values, unit, quantity)
        meta.setdefault("original_unit", unit)
        return cls(
            name,
            quantity,
            si_values,
            dt=dt,
            t0=t0,
            time_explicit=None if time is None else np.asarray(time, dtype=np.float64),
            meta=meta,
        )

    # --- time base ----------------------------------------------------
    @property
    def unit(self) -> str:
        """SI unit of the values."""
        return QUANTITY_SI[self.quantity]

    @property
    def n(self) -> int:
        return int(self.values.size)

    @property
    def is_uniform(self) -> bool:
        return self.dt is not None

    @property
    def time(self) -> np.ndarray:
        """Sample times [s] (computed for a uniform time base)."""
        if self.time_explicit is not None:
            return self.time_explicit
        t = self.t0 + self.dt * np.arange(self.n, dtype=np.float64)
        t.flags.writeable = False
        return t

    @property
    def sample_interval(self) -> float:
        """Sample interval [s]; the median interval of an explicit time base."""
        if self.dt is not None:
            return self.dt
        if self.n < 2:
            return float("nan")
        return float(np.median(np.diff(self.time_explicit)))

    @property
    def sample_rate(self) -> float:
        """Sample rate [Hz]."""
        return 1.0 / self.sample_interval

    @property
    def duration(self) -> float:
        """Time from first to last sample [s]."""
        if self.n < 2:
            return 0.0
        return float(self.time[-1] - self.time[0])

    @property
    def t_end(self) -> float:
        return float(self.time[-1]) if self.n else self.t0

    # --- derived channels ---------------------------------------------
    def replace(self, *, step: Mapping[str, Any] | None = None, **changes) -> Channel:
        """A copy with fields changed; ``step`` is appended to the history."""
        meta = dict(changes.pop("meta", self.meta))
        if step is not None:
            meta["history"] = list(meta.get("history", [])) + [dict(step)]
        if "time_explicit" in changes and changes["time_explicit"] is not None:
            changes.setdefault("dt", None)
        if changes.get("dt") is not None:
            changes.setdefault("time_explicit", None)
        return dataclasses.replace(self, meta=meta, **changes)

    def with_values(self, values, *, step: Mapping[str, Any] | None = None, **changes) -> Channel:
        """Same time base and metadata, new values (same quantity unless given)."""
        return self.replace(values=np.asarray(values, dtype=np.float64), step=step, **changes)

    def in_unit(self, unit: str) -> np.ndarray:
        """The values converted to another unit of the same quantity."""
        check_unit(unit, self.quantity)
        return convert(self.values, self.unit, unit)

    def window(self, start: float | None = None, end: float | None = None) -> Channel:
        """The samples with ``start <= t <= end`` [s] (a view, not a copy)."""
        t = self.time
        i0 = 0 if start is None else int(np.searchsorted(t, start - 1e-12 * max(1.0, abs(start)), "left"))
        i1 = self.n if end is None else int(np.searchsorted(t, end + 1e-12 * max(1.0, abs(end)), "right"))
        if self.is_uniform:
            return dataclasses.replace(self, values=self.values[i0:i1], t0=self.t0 + i0 * self.dt)
        return dataclasses.replace(self, values=self.values[i0:i1], time_explicit=self.time_explicit[i0:i1])

    def value_at(self, t) -> np.ndarray:
        """Linear interpolation of the values at times ``t`` [s]."""
        return np.interp(t, self.time, self.values)

    def summary(self) -> dict[str, Any]:
        """Name, quantity, unit, rate, samples, duration, min and max."""
        finite = self.values[np.isfinite(self.values)]
        return {
            "name": self.name,
            "quantity": self.quantity,
            "unit": self.unit,
            "original_unit": self.meta.get("original_unit", self.unit),
            "sample_rate_hz": self.sample_rate if self.n > 1 else None,
            "samples": self.n,
            "duration_s": self.duration,
            "t_start_s": float(self.time[0]) if self.n else None,
            "min": float(finite.min()) if finite.size else None,
            "max": float(finite.max()) if finite.size else None,
            "location": self.meta.get("location"),
            "cfc": self.meta.get("cfc"),
        }

    #: The columns of a channel summary table: (key of :meth:`summary`, heading).
    SUMMARY_COLUMNS = (
        ("name", "channel"),
        ("quantity", "quantity"),
        ("unit", "unit (SI)"),
        ("original_unit", "file unit"),
        ("sample_rate_hz", "rate [Hz]"),
        ("samples", "samples"),
        ("duration_s", "duration [s]"),
        ("min", "min (SI)"),
        ("max", "max (SI)"),
    )

    @classmethod
    def summary_table(cls, summaries) -> tuple[list[str], list[list[Any]]]:
        """Headings and rows of a channel table from :meth:`summary` dictionaries."""
        headings = [heading for _, heading in cls.SUMMARY_COLUMNS]
        return headings, [[s[key] for key, _ in cls.SUMMARY_COLUMNS] for s in summaries]

    def __repr__(self) -> str:
        base = f"dt={self.dt:g} s" if self.is_uniform else "explicit time"
        return f"Channel({self.name!r}, {self.quantity} [{self.unit}], n={self.n}, {base})"


@dataclasses.dataclass(frozen=True)
class Scalar:
    """A single measured or computed number with its unit (SI)."""

    name: str
    value: float
    quantity: str
    uncertainty: float | None = None
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @classmethod
    def from_unit(
        cls,
        name: str,
        value: float,
        unit: str,
        *,
        uncertainty: float | None = None,
        quantity: str | None = None,
        **meta,
    ) -> Scalar:
        v, _, quantity = to_si([value], unit, quantity)
        u = None
        if uncertainty is not None:
            scale, _ = conversion(unit, QUANTITY_SI[quantity])
            u = abs(float(uncertainty) * scale)
        meta.setdefault("original_unit", unit)
        return cls(name, float(v[0]), quantity, u, meta)

    @property
    def unit(self) -> str:
        return QUANTITY_SI[self.quantity]


class Run:
    """One test, or one simulation of a test: named channels plus scalars.

    Parameters
    ----------
    run_id : str
        Identifier of the test ("drop01") or simulation.
    channels : iterable of Channel
        Channel names must be unique.
    configuration : str, optional
        Name of the test configuration this run belongs to (a preset name or a
        configuration file).
    scalars : iterable of Scalar, optional
    meta : dict, optional
        Free metadata.  ``meta["kind"]`` is ``"measured"`` or ``"simulated"``;
        ``meta["source_files"]`` lists what the run was read from;
        ``meta["pipeline"]`` lists the reduction steps applied.
    """

    def __init__(
        self,
        run_id: str,
        channels: Iterable[Channel] = (),
        *,
        configuration: str | None = None,
        scalars: Iterable[Scalar] = (),
        meta: Mapping[str, Any] | None = None,
    ):
        self.id = str(run_id)
        self.configuration = configuration
        self._channels: dict[str, Channel] = {}
        for ch in channels:
            if ch.name in self._channels:
                raise InputError(f"run {self.id!r}: two channels named {ch.name!r}", expected="unique channel names")
            self._channels[ch.name] = ch
        self.scalars: dict[str, Scalar] = {s.name: s for s in scalars}
        self.meta: dict[str, Any] = dict(meta or {})

    # mapping-like access
    def __getitem__(self, name: str) -> Channel:
        try:
            return self._channels[name]
        except KeyError:
            raise KeyError(f"run {self.id!r} has no channel {name!r}; it has: " + ", ".join(self._channels)) from None

    def __contains__(self, name: object) -> bool:
        return name in self._channels

    def __iter__(self) -> Iterator[Channel]:
        return iter(self._channels.values())

    def __len__(self) -> int:
        return len(self._channels)

    @property
    def names(self) -> list[str]:
        return list(self._channels)

    @property
    def channels(self) -> dict[str, Channel]:
        return dict(self._channels)

    def get(self, name: str, default=None):
        return self._channels.get(name, default)

    def by_quantity(self, quantity: str) -> list[Channel]:
        return [c for c in self if c.quantity == quantity]

    # derived runs
    def replace(
        self, *, channels: Iterable[Channel] | None = None, step: Mapping[str, Any] | None = None, **changes
    ) -> Run:
        """A new run; ``step`` is appended to ``meta["pipeline"]``."""
        meta = dict(changes.pop("meta", self.meta))
        if step is not None:
            meta["pipeline"] = list(meta.get("pipeline", [])) + [dict(step)]
        return Run(
            changes.pop("run_id", self.id),
            self._channels.values() if channels is None else channels,
            configuration=changes.pop("configuration", self.configuration),
            scalars=changes.pop("scalars", self.scalars.values()),
            meta=meta,
        )

    def with_channel(self, channel: Channel) -> Run:
        """A new run with ``channel`` added, or replacing the one of its name."""
        chans = dict(self._channels)
        chans[channel.name] = channel
        return self.replace(channels=chans.values())

    def with_scalar(self, scalar: Scalar) -> Run:
        scalars = dict(self.scalars)
        scalars[scalar.name] = scalar
        return self.replace(scalars=scalars.values())

    def select(self, names: Iterable[str]) -> Run:
        """A run with only the named channels, in the order given."""
        return self.replace(channels=[self[n] for n in names])

    def map_channels(self, fn, *, step: Mapping[str, Any] | None = None, names: Iterable[str] | None = None) -> Run:
        """Apply ``fn(channel) -> channel`` to every (or the named) channel."""
        wanted = set(self._channels if names is None else names)
        return self.replace(channels=[fn(c) if c.name in wanted else c for c in self], step=step)

    def summary(self) -> list[dict[str, Any]]:
        return [c.summary() for c in self]

    def __repr__(self) -> str:
        return (
            f"Run({self.id!r}, configuration={self.configuration!r}, "
            f"channels=[{', '.join(self._channels)}], scalars=[{', '.join(self.scalars)}])"
        )
