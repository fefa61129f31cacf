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
    p, v = run["P1"], run["volume1"]
    out["t_P1_peak_ms"] = 1e3 * float(p.time[np.argmax(p.values)])
    out["t_volume1_peak_ms"] = 1e3 * float(v.time[np.argmax(v.values)])
    if f.get("contact"):
        out["t_contact_ms"] = 1e3 * f["t_contact_s"]
    if "force_wall_peak_N" in f:
        fw = run["force_wall"]
        out["force_wall_peak_N"] = float(np.max(fw.values))
        out["t_force_wall_peak_ms"] = 1e3 * float(fw.time[np.argmax(fw.values)])
        slap = (fw.time >= 0.012) & (fw.time <= 0.020)
        out["force_wall_mean_12_20ms_N"] = float(np.mean(fw.values[slap]))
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
    head = "| preset | quantity | report (range) | target | " + " | ".join(MODELS) + " |"
    lines = [head, "|" + "---|" * (4 + len(MODELS))]
    for r in rows:
        paper = float(r["value"])
        cells = []
        for m in MODELS:
            v = sims[(r["preset"], m)][r["quantity"]]
            cells.append(f"{v:.4g} ({100 * (v / paper - 1):+.0f} %)")
        rng = f"{r['value']} ({r['low']}-{r['high']}) {r['unit']}"
        target = "within 15 %" if r["target"] == "yes" else "reported"
        lines.append(f"| {r['preset']} | {r['quantity']} | {rng} | {target} | " + " | ".join(cells) + " |")
    lines.append(cold_gas_row())
    return "\n".join(lines)


def cold_gas_row() -> str:
    """The report's 600 K case in words: rebound significantly lower than at 700 K, still in contact at 120 ms."""
    cells = []
    for m in MODELS:
        f = {
            T: simulate("afrl-sphere", m, overrides={"config.inflators.inflator.temperature": T}).meta["features"]
            for T in (600.0, 700.0)
        }
        sep = f[600.0].get("t_separation_s")
        when = f"separates at {1e3 * sep:.0f} ms" if sep is not None else "in contact at the end"
        cells.append(
            f"rebound {f[600.0]['rebound_velocity_m_s']:.2f} (700 K: {f[700.0]['rebound_velocity_m_s']:.2f}) m/s, {when}"
        )
    report = "rebound significantly lower than at 700 K; still in contact at 120 ms"
    return f"| afrl-sphere | input gas 600 K | {report} | reported | " + " | ".join(cells) + " |"


if __name__ == "__main__":
    print(table())
