"""The phases of a drop test, split from the measured run's own events.

Four phases (:data:`correlate.metrics.phases.PHASES`, written here by their
labels): ``pre impact`` (before first contact), ``compression`` (first contact
to maximum compression), ``restitution`` (maximum compression to separation)
and ``after separation``.  The events come from the measured run
only, so that test and model errors are always binned the same way.

Event detection: one rule for the whole workbench, that of
:func:`correlate.metrics.phases.detect_phases` (contact and separation by the
reduction's threshold rule on the main acceleration channel; maximum
compression from the stroke or displacement channel, the velocity integrated
from the light-gate impact velocity, or the pulse peak).  Without an
accelerometer, the largest pressure or force pulse by the same rule.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..data import Run
from ..errors import ReductionError
from ..metrics.phases import PHASE_LABELS, detect_phases
from ..metrics.phases import PHASES as PHASE_KEYS
from ..reduce.timezero import find_pulse

#: The phases as the calibration's tables and failure maps name them (labels of the one definition).
PHASES = tuple(PHASE_LABELS[k] for k in PHASE_KEYS)

#: Fraction of the peak that marks contact and separation.
THRESHOLD = 0.05


@dataclasses.dataclass(frozen=True)
class PhaseEvents:
    """Event times [s] of one run: first contact, maximum compression, separation."""

    contact: float
    max_compression: float
    separation: float
    source: str = ""

    def phase_of(self, t) -> np.ndarray:
        """Phase index (into :data:`PHASES`) of each time in ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        return np.searchsorted(np.array([self.contact, self.max_compression, self.separation]), t, side="right")

    def windows(self) -> dict[str, tuple[float, float]]:
        """Phase name -> (start, end) [s]."""
        inf = float("inf")
        edges = [-inf, self.contact, self.max_compression, self.separation, inf]
        return {name: (edges[i], edges[i + 1]) for i, name in enumerate(PHASES)}

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def find_events(run: Run) -> PhaseEvents:
    """Contact, maximum compression and separation times of a measured run.

    The workbench has one rule for these events: the drop-test phases of
    :func:`correlate.metrics.phases.detect_phases` (the reduction's contact
    rule on the main acceleration channel).  A run without an acceleration
    channel falls back to the largest pressure or force pulse, found by the
    same rule (:func:`correlate.reduce.timezero.find_pulse`), with maximum
    compression at its peak.

    Raises
    ------
    ReductionError
        When the run has no acceleration, pressure or force channel with a pulse.
    """
    from ..errors import ComparisonError

    if any(c.quantity == "acceleration" and c.n > 10 for c in run):
        try:
            ph = detect_phases(run)
            return PhaseEvents(ph.contact, ph.max_compression, ph.separation, source=ph.channel)
        except ComparisonError:
            pass  # no pulse on the accelerometers: try the pressures and forces
    best = None
    for ch in run:
        if ch.quantity not in ("pressure", "force") or ch.n <= 10:
            continue
        try:
            pulse = find_pulse(ch, fraction=THRESHOLD)
        except ReductionError:
            continue
        amp = abs(pulse.peak - pulse.baseline)
        if best is None or amp > best[1]:
            best = (pulse, amp)
    if best is None:
        raise ReductionError(
            f"run {run.id!r} has no acceleration, pressure or force pulse to find its phases in",
            field="channels",
            expected="an accel_*, P* or F* channel",
        )
    pulse = best[0]
    t_max = min(max(pulse.peak_time, pulse.start), pulse.end)
    return PhaseEvents(pulse.start, t_max, pulse.end, source=pulse.channel)
