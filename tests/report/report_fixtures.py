"""Test data of the report and dashboard tests: an analytic campaign on disk, a hostile string."""

from __future__ import annotations

from correlate.synthetic import AnalyticDrop

HOSTILE = "<script>alert(1)</script>"


def write_campaign(folder, *, description="Two analytic half-sine drops", reduction=None):
    """Two AnalyticDrop runs written as CSV, with their campaign.toml (returns the folder)."""
    import tomli_w

    from correlate.io.csv import write_csv

    folder.mkdir(parents=True, exist_ok=True)
    runs = []
    for i, (v, e) in enumerate([(13.5, 0.5), (11.0, 0.4)], start=1):
        drop = AnalyticDrop(v_impact=v, restitution=e, noise_accel=0.5, seed=i)
        run = drop.run(f"drop{i:02d}")
        write_csv(folder / f"drop{i:02d}.csv", run.select(["accel_plate_z", "P1", "F1", "disp_plate_z"]))
        runs.append(run)
    manifest = {
        "campaign": {"name": "analytic test", "description": description},
        "reduction": reduction if reduction is not None else {},
        "run": [
            {
                "id": r.id,
                "configuration": "analytic-half-sine",
                "files": [f"{r.id}.csv"],
                "scalars": {"impact_velocity": {"value": r.scalars["impact_velocity"].value, "unit": "m/s"}},
            }
            for r in runs
        ],
    }
    (folder / "campaign.toml").write_text(tomli_w.dumps(manifest))
    return folder
