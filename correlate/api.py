"""The scripted API: the same operations as the CLI, as Python functions.

Every CLI command is a thin wrapper over a function here (or in the package
it names), so scripts and the command line do exactly the same work.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

# Calibration, diagnosis and the model ladder (the CLI's commands call exactly these).
from .calibrate.workflow import add_effect, calibrate_campaign, diagnose_campaign, show_ladder
from .campaign import Campaign
from .data import Run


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
    from .reduce.pipeline import reduce_run

    campaign = Campaign.load(path, store=store)
    settings = campaign.reduction_settings
    reduced, features = [], {}
    for run_id in campaign.run_ids:
        run = reduce_run(campaign.read_run(run_id), settings)
        reduced.append(run)
        features[run.id] = drop_features(run)
    target = None
    if write:
        target = campaign.store_path
        target.parent.mkdir(parents=True, exist_ok=True)
        write_runs(target, reduced, mode="update")
    return ReductionResult(campaign, reduced, features, target)


__all__ = [
    "ReductionResult",
    "add_effect",
    "calibrate_campaign",
    "diagnose_campaign",
    "reduce_campaign",
    "show_ladder",
]
