"""The scripted API: the same operations as the CLI, as Python functions.

Every CLI command is a thin wrapper over a function here (or in the package
it names), so scripts and the command line do exactly the same work.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from .campaign import Campaign
from .data import Run
from .study import Progress, Study


@dataclasses.dataclass
class ReductionResult:
    """Reduced runs of a campaign and their drop-test features."""

    campaign: Campaign
    runs: list[Run]
    features: dict[str, Any]  # run id -> FeatureSet
    store: Path | None

    def table(self):
        """Features as a pandas DataFrame: rows are feature keys, columns run ids (SI units)."""
        from .reduce.pipeline import features_table

        return features_table(self.runs, features=self.features)

    def to_dict(self) -> dict:
        from .units import to_display

        keys: list[str] = []
        units: dict[str, str] = {}
        runs_out = []
        for run in self.runs:
            fs = self.features[run.id]
            vals = {}
            for f in fs.values():
                v, u = to_display(f.value, f.quantity)
                vals[f.key] = v
                units.setdefault(f.key, u)
                if f.key not in keys:
                    keys.append(f.key)
            runs_out.append(
                {
                    "id": run.id,
                    "configuration": run.configuration,
                    "features": vals,
                    "pipeline": run.meta.get("pipeline", []),
                }
            )
        return {
            "campaign": self.campaign.name,
            "runs": runs_out,
            "feature_keys": keys,
            "units": units,
            "store": None if self.store is None else str(self.store),
        }


def reduce_campaign(path: str | Path, *, store: str | Path | None = None, write: bool = True) -> ReductionResult:
    """Read, reduce and extract the features of every run of a campaign.

    Parameters
    ----------
    path : str or Path
        Campaign folder or manifest.
    store : str or Path, optional
        Store file to write; default the campaign's own store.
    write : bool
        Write the reduced runs to the store (atomically, after every run has
        been reduced: a failure writes nothing).
    """
    from .io.hdf5 import write_runs
    from .reduce.features import drop_features

    study = Study.open(path, store=store)
    campaign = study.campaign
    reduced = list(study.measured.values())
    features = {run.id: drop_features(run) for run in reduced}
    target = None
    if write:
        target = campaign.store_path
        target.parent.mkdir(parents=True, exist_ok=True)
        write_runs(target, reduced, mode="update")
    return ReductionResult(campaign, reduced, features, target)


# --- calibration, diagnosis and the model ladder: the CLI's commands call exactly these ------------
def calibrate_campaign(
    path: str | Path,
    *,
    free: tuple[str, ...] | list[str] = (),
    model: str | None = None,
    channels: list[str] | None = None,
    store: str | Path | None = None,
    stride: int = 1,
    label: str | None = None,
    progress: Progress = None,
) -> dict:
    """Calibrate the campaign's current model and add it as a ladder step (:meth:`Study.calibrate`).

    Defaults for ``free``, ``model``, ``channels`` and the window come from the
    manifest's ``[model]`` table; runs with role ``validate`` are predicted, not fitted.
    """
    study = Study.open(path, store=store)
    res = study.calibrate(free=free, channels=channels, stride=stride, model=model, label=label, progress=progress)
    return res.to_dict()


def diagnose_campaign(
    path: str | Path,
    *,
    free: tuple[str, ...] | list[str] = (),
    channels: list[str] | None = None,
    store: str | Path | None = None,
    stride: int = 1,
    progress: Progress = None,
) -> dict:
    """Calibrate the current model and diagnose which library effect it lacks (:meth:`Study.diagnose`)."""
    study = Study.open(path, store=store)
    return study.diagnose(free=free, channels=channels, stride=stride, progress=progress).to_dict()


def discover_campaign(
    path: str | Path,
    *,
    terms: tuple[str, ...] | list[str] = (),
    add: bool = False,
    name: str | None = None,
    store: str | Path | None = None,
    progress: Progress = None,
) -> dict:
    """Discover the term the current model lacks (:meth:`Study.discover`); with ``add``, make it an
    effect, recalibrate and add a ladder step (:meth:`Study.add_discovered`)."""
    study = Study.open(path, store=store)
    found = study.discover(terms=terms, progress=progress)
    out = {**found.to_dict(), "report": str(found)}
    if add and found.verdict == "found":
        step = study.add_discovered(found, name=name, progress=progress)
        out["added"] = step.to_dict()
        out["report"] += "\n" + str(step)
    return out


def add_effect(
    path: str | Path,
    effect: str,
    *,
    free: tuple[str, ...] | list[str] = (),
    channels: list[str] | None = None,
    store: str | Path | None = None,
    stride: int = 1,
    progress: Progress = None,
) -> dict:
    """Add a library effect, recalibrate with its parameters free, add a ladder step (:meth:`Study.add_effect`)."""
    study = Study.open(path, store=store)
    return study.add_effect(effect, free=free, channels=channels, stride=stride, progress=progress).to_dict()


def show_ladder(path: str | Path, *, store: str | Path | None = None, export_csv=None, export_json=None) -> dict:
    """The campaign's ladder of models, optionally exported (:meth:`Study.ladder_summary`)."""
    return Study.open(path, store=store).ladder_summary(export_csv=export_csv, export_json=export_json)


__all__ = [
    "ReductionResult",
    "Study",
    "add_effect",
    "calibrate_campaign",
    "diagnose_campaign",
    "reduce_campaign",
    "show_ladder",
]
