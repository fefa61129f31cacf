"""``correlate inspect FILE``: list the channels of a lab file."""

from __future__ import annotations

NAME = "inspect"
HELP = "list the channels of a data file (name, quantity, unit, rate, samples, duration, min/max)"
DESCRIPTION = """List the channels of any supported file (CSV, HDF5, ISO 13499 MME folder or zip,
TDMS, MDF4) in SI units, and with --features its drop-test features.

Example:
  correlate inspect test_data/analytic_drop/drop01.csv --features
"""


def add_arguments(p):
    p.add_argument("file", help="data file or MME folder")
    p.add_argument("--format", help="force the reader (csv, hdf5, mme, tdms, mdf)")
    p.add_argument("--time-column", help="name of the time column (CSV)")
    p.add_argument("--features", action="store_true", help="also print the drop-test features")


def run(args) -> dict:
    from correlate.io import read

    options = {}
    if args.format:
        options["format"] = args.format
    if args.time_column:
        options["time_column"] = args.time_column
    run_ = read(args.file, **options)
    result = {
        "file": str(args.file),
        "run": run_.id,
        "channels": run_.summary(),
        "scalars": {s.name: {"value": s.value, "unit": s.unit} for s in run_.scalars.values()},
    }
    if args.features:
        from correlate.reduce.features import drop_features

        feats = drop_features(run_)
        result["features"] = [
            {"key": f.key, "value": f.value, "unit": _unit(f.quantity), "time": f.time} for f in feats.values()
        ]
    return result


def _unit(quantity):
    from correlate.units import QUANTITY_SI

    return QUANTITY_SI.get(quantity, "")


def render(result: dict) -> str:
    from correlate.textable import format_table

    rows = [
        [
            c["name"],
            c["quantity"],
            c["unit"],
            c["original_unit"],
            c["sample_rate_hz"],
            c["samples"],
            c["duration_s"],
            c["min"],
            c["max"],
        ]
        for c in result["channels"]
    ]
    out = [
        f"{result['file']}  (run {result['run']})",
        format_table(
            ["channel", "quantity", "unit", "file unit", "rate [Hz]", "samples", "duration [s]", "min", "max"], rows
        ),
    ]
    if result["scalars"]:
        out.append("scalars: " + ", ".join(f"{k} = {v['value']:.6g} {v['unit']}" for k, v in result["scalars"].items()))
    if "features" in result:
        out.append("")
        out.append(
            format_table(
                ["feature", "value", "unit", "time [s]"],
                [[f["key"], f["value"], f["unit"], f["time"]] for f in result["features"]],
            )
        )
    return "\n".join(out)
