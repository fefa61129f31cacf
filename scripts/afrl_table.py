"""Regenerate the AFRL table of docs/simulator.md: the report's values against the simulator's.

Usage: ``python scripts/afrl_table.py`` (prints the Markdown table).  The report's values and their
reading uncertainty are in ``test_data/afrl/paper_values.csv`` (source cited there); each model row
is simulated on the three AFRL presets.
"""

from __future__ import annotations

import csv
import pathlib

import numpy as np

from correlate.sim import simulate

ROOT = pathlib.Path(__file__).resolve().parent.parent
VALUES = ROOT / "test_data" / "afrl" / "paper_values.csv"
MODELS = ("afrl-baseline", "afrl-correlated")


def paper_values(path: pathlib.Path = VALUES) -> list[dict]:
    """Rows of the report's values (preset, quantity, unit, value, low, high, source)."""
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    return list(csv.DictReader(lines))


def measured(preset: str, model: str) -> dict[str, float]:
    """The quantities of the table for one preset and model (times [ms], volume [L], force [N])."""
    run = simulate(preset, model)
    f = run.meta["features"]
    out = {"volume1_peak_L": f["volume1_peak_L"]}
    p = run["P1"]
    out["t_P1_peak_ms"] = 1e3 * float(p.time[np.argmax(p.values)])
    if f.get("contact"):
        out["t_contact_ms"] = 1e3 * f["t_contact_s"]
    if "force_wall_peak_N" in f:
        fw = run["force_wall"]
        out["force_wall_peak_N"] = float(np.max(fw.values))
        out["t_force_wall_peak_ms"] = 1e3 * float(fw.time[np.argmax(fw.values)])
    for key in ("peak_accel_sphere_x_g", "rebound_velocity_m_s"):
        if key in f:
            out[key] = f[key]
    if "t_separation_s" in f:
        out["contact_time_ms"] = 1e3 * f["contact_time_s"]
    return out


def table() -> str:
    """The Markdown table: one row per quantity, the report's value and range, each model's value and error."""
    rows = paper_values()
    sims = {(r["preset"], m): measured(r["preset"], m) for r in rows for m in MODELS}
    head = "| preset | quantity | report (range) | " + " | ".join(MODELS) + " |"
    lines = [head, "|" + "---|" * (3 + len(MODELS))]
    for r in rows:
        paper = float(r["value"])
        cells = []
        for m in MODELS:
            v = sims[(r["preset"], m)][r["quantity"]]
            cells.append(f"{v:.4g} ({100 * (v / paper - 1):+.0f} %)")
        rng = f"{r['value']} ({r['low']}-{r['high']}) {r['unit']}"
        lines.append(f"| {r['preset']} | {r['quantity']} | {rng} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table())
