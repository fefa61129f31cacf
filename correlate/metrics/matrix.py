"""Campaign summary: every run, every channel, every phase, one score matrix.

:func:`score_matrix` scores each (measured, simulated) pair on every channel
both runs share, over the whole window and each impact phase of the
measured run, and stacks the results into one :class:`pandas.DataFrame`:

- index: MultiIndex ``(run, channel, phase)``, phase ``"whole"`` first then
  ``pre_impact``, ``compression``, ``restitution``, ``after_separation``;
- columns: the metric keys of :data:`correlate.metrics.scores.GROUPS`.

Every cell is a finite number.  A row that cannot be scored (a phase too
short, a measure undefined on it, a channel pair on no common time base) is
left out; ``df.attrs["skipped"]`` lists each with the reason, and a
:class:`~correlate.errors.CorrelateWarning` says how many.
``df.attrs["phases"]`` holds the phase boundaries used per run.

Phases come from the measured run: from drop_features (contact, time of
maximum stroke, separation) when it can reduce the run, else from
:func:`correlate.metrics.phases.detect_phases`; when neither works only the
whole window is scored.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence

from ..data import Run
from ..errors import ComparisonError, CorrelateError, CorrelateWarning, ParameterError
from .phases import PHASES, Phases, detect_phases, score_phases
from .scores import metric_keys, score_channels


def run_phases(run: Run) -> tuple[Phases | None, str | None]:
    """Impact phases of a measured run, and why there are none."""
    try:
        from ..reduce.features import drop_features
        from .comparison import phases_from_features

        ph = phases_from_features(drop_features(run))
        if ph is not None:
            return ph, None
    except (CorrelateError, ImportError):
        pass
    try:
        return detect_phases(run), None
    except CorrelateError as exc:
        return None, exc.problem


def score_matrix(
    pairs: Sequence[tuple[Run, Run]],
    metrics=None,
    *,
    channels: Iterable[str] | None = None,
    phases: bool = True,
    window: tuple[float | None, float | None] | None = None,
    dt: float | None = None,
):
    """The score matrix of a campaign.

    Parameters
    ----------
    pairs : sequence of (Run, Run)
        (measured run, simulated run) per test; the measured run's id names
        the rows and must be unique.
    metrics : optional
        Metric groups (default all).
    channels : iterable of str, optional
        Channels to score (default every channel both runs of a pair share).
    phases : bool
        Also score each impact phase.
    window : (start, end), optional
        Scoring window [s] for every pair.
    dt : float, optional
        Common sample interval [s] (default each test channel's).

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    cols = list(metric_keys(metrics))
    seen = set()
    rows, index, skipped, phase_info = [], [], [], {}
    for pair in pairs:
        try:
            measured, simulated = pair
        except (TypeError, ValueError):
            raise ParameterError(
                f"{pair!r} is not a (measured run, simulated run) pair",
                field="parameter 'pairs'",
                expected="a list of (Run, Run)",
            ) from None
        if not isinstance(measured, Run) or not isinstance(simulated, Run):
            raise ParameterError(
                "a pair holds something that is not a Run", field="parameter 'pairs'", expected="a list of (Run, Run)"
            )
        rid = measured.id
        if rid in seen:
            raise ParameterError(
                f"run id {rid!r} appears in two pairs", field="parameter 'pairs'", expected="one pair per measured run"
            )
        seen.add(rid)
        ph, why = run_phases(measured) if phases else (None, None)
        phase_info[rid] = None if ph is None else ph.to_dict()
        if phases and ph is None:
            skipped.append(
                {
                    "run": rid,
                    "channel": None,
                    "phase": None,
                    "reason": f"no impact phases ({why}); only whole windows scored",
                }
            )
        names = [n for n in measured.names if n in simulated] if channels is None else list(channels)
        for name in names:
            if name not in measured or name not in simulated:
                skipped.append(
                    {
                        "run": rid,
                        "channel": name,
                        "phase": None,
                        "reason": "channel missing in the "
                        + ("measured" if name not in measured else "simulated")
                        + " run",
                    }
                )
                continue
            notes: list[str] = []
            try:
                if ph is not None:
                    by_phase = score_phases(
                        measured[name], simulated[name], ph, metrics, window=window, dt=dt, skipped=notes
                    )
                else:
                    by_phase = {"whole": score_channels(measured[name], simulated[name], window, metrics, dt=dt)}
            except ComparisonError as exc:
                skipped.append({"run": rid, "channel": name, "phase": None, "reason": exc.message})
                continue
            for note in notes:
                phase = next((p for p in PHASES if f"phase {p}:" in note), None)
                skipped.append({"run": rid, "channel": name, "phase": phase, "reason": note})
            for phase in ("whole",) + PHASES:
                if phase in by_phase:
                    index.append((rid, name, phase))
                    rows.append([by_phase[phase].values[c] for c in cols])
    mi = pd.MultiIndex.from_tuples(index, names=["run", "channel", "phase"])
    df = pd.DataFrame(rows, index=mi, columns=cols, dtype=float)
    df.attrs["skipped"] = skipped
    df.attrs["phases"] = phase_info
    if skipped:
        warnings.warn(
            f"score matrix: {len(skipped)} row(s) or channel(s) not scored; see df.attrs['skipped']",
            CorrelateWarning,
            stacklevel=2,
        )
    return df
