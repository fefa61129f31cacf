"""Generate the bundled analytic drop campaign in test_data/analytic_drop/.

Two drop tests of a rigid plate on an airbag with a half-sine specific-force
pulse (:class:`correlate.synthetic.AnalyticDrop`), whose reduced features are
known in closed form.  Each is written in three formats, as a lab would hand
them over, so that the readers can be checked against each other and against
the exact values:

========  =========================================================================
run       parameters
========  =========================================================================
drop01    AnalyticDrop defaults (v_impact 13.5 m/s, T_c 40 ms, restitution 0.5),
          noise: accel 0.2 m/s^2, pressure 5 Pa, force 0.5 N; accel bias 0.3 m/s^2; seed 1
drop02    v_impact 10 m/s, restitution 0.4, same noise and bias; seed 2
========  =========================================================================

Files per run (10 kHz, 20 ms pre-trigger + 40 ms contact + 30 ms after = 901 samples):

- ``<run>.csv``: DAQ-style CSV in lab units (time in ms, accel in g, pressure
  in kPa, force in N, displacement in mm) with a metadata header and a units
  row; drop01 uses ``;`` with decimal comma, drop02 ``,`` with decimal point;
  8 significant digits.
- ``<run>.h5``: the workbench's HDF5 run store (SI, float64, exact).
- ``<run>_mme/``: an ISO/TS 13499 folder; pressure in psi, accel in g,
  displacement in mm, force in N; 9 significant digits.

The output is deterministic (fixed seeds, no timestamps in the files):
running this script again reproduces the same bytes.  Run it from the
repository root::

    .venv/bin/python test_data/generate_analytic_drop.py
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from correlate.io.csv import write_csv
from correlate.io.hdf5 import write_runs
from correlate.io.mme import write_mme
from correlate.synthetic import AnalyticDrop

OUT = HERE / "analytic_drop"

NOISE = dict(noise_accel=0.2, noise_pressure=5.0, noise_force=0.5, bias_accel=0.3)

#: run id -> the analytic test it samples.
RUNS = {
    "drop01": AnalyticDrop(**NOISE, seed=1),
    "drop02": AnalyticDrop(v_impact=10.0, restitution=0.4, **NOISE, seed=2),
}

CSV_UNITS = {"accel_plate_z": "g", "P1": "kPa", "F1": "N", "disp_plate_z": "mm"}
MME_UNITS = {"accel_plate_z": "g", "P1": "psi", "F1": "N", "disp_plate_z": "mm"}
CSV_STYLE = {"drop01": {"delimiter": ";", "decimal": ","}, "drop02": {"delimiter": ",", "decimal": "."}}


def generate(out: Path = OUT) -> list[Path]:
    """Write every file; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for run_id, drop in RUNS.items():
        run = drop.run(run_id)
        header = {
            "Laboratory": "correlate analytic generator",
            "Sample rate": f"{drop.sample_rate:g} Hz",
            "Comment": "time zero at first contact",
        }
        csv_path = write_csv(
            out / f"{run_id}.csv", run, units=CSV_UNITS, time_unit="ms", digits=8, header=header, **CSV_STYLE[run_id]
        )
        h5_path = write_runs(out / f"{run_id}.h5", [run])
        mme_path = write_mme(
            out / f"{run_id}_mme",
            run,
            test_number=run_id,
            units=MME_UNITS,
            laboratory="correlate analytic generator",
            comments=[
                "Time zero: first contact of plate and bag",
                "Analytic half-sine pulse, correlate.synthetic.AnalyticDrop",
            ],
            overwrite=True,
        )
        written += [csv_path, h5_path, mme_path]
    return written


def main() -> int:
    for p in generate():
        size = sum(f.stat().st_size for f in p.rglob("*")) if p.is_dir() else p.stat().st_size
        print(f"{p.relative_to(HERE.parent)}  {size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
