"""``correlate inspect FILE``: list the channels of a lab file."""

from __future__ import annotations

from correlate.errors import ParameterError

NAME = "inspect"
HELP = "list the channels of a data file (name, quantity, unit, rate, samples, duration, min/max)"
DESCRIPTION = """List the channels of any supported file (CSV, LabVIEW LVM, HDF5, ISO 13499 MME
folder or zip, TDMS, MDF4) in SI units, the channels skipped and why, and with
--features its drop-test features.

The options that a campaign manifest gives a file can be given here too:
--units NAME=UNIT (a missing or wrong unit), --channel-map FILE=NAME (a
canonical name for a lab name), --group (one TDMS group, MDF channel group or
LVM segment).  Both may be repeated.

Feature convention (--gravity): an accelerometer reads specific force, which
is -g in free fall on a vertical axis.  "auto" removes gravity when the
channel is vertical (direction z: accel_<body>_z, or an MME code along Z) and
not otherwise; "remove" and "keep" say it outright.  The output names the
convention used: the velocity change differs by g times the pulse duration
between the two.

Example:
  correlate inspect test_data/analytic_drop/drop01.csv --features
  correlate inspect rig07.tdms --group "Run 2" --channel-map "Run 2/Accel=accel_plate_z" --units "Druck=bar"
"""

#: --gravity choices -> the ``vertical`` argument of drop_features.
GRAVITY = {"auto": None, "remove": True, "keep": False}


def add_arguments(p):
    p.add_argument("file", help="data file or MME folder")
    p.add_argument("--format", help="force the reader (csv, lvm, hdf5, mme, tdms, mdf)")
    p.add_argument("--time-column", help="name of the time column (CSV)")
    p.add_argument(
        "--units",
        action="append",
        default=[],
        metavar="NAME=UNIT",
        help="unit of a channel as named in the file (repeatable), e.g. --units 'Druck 1=bar'",
    )
    p.add_argument(
        "--channel-map",
        action="append",
        default=[],
        metavar="FILE=NAME",
        help="canonical name for a channel named FILE in the file (repeatable), e.g. --channel-map 'Ch 3=P1'",
    )
    p.add_argument("--group", help="read one TDMS group, MDF channel group (index or name) or LVM segment (number)")
    p.add_argument("--features", action="store_true", help="also print the drop-test features")
    p.add_argument(
        "--gravity",
        choices=sorted(GRAVITY),
        default="auto",
        help="features: remove gravity from the accelerometer (specific force on a vertical axis), keep it, "
        "or decide from the channel direction (default auto)",
    )
    p.add_argument(
        "--accel", help="features: the accelerometer channel (default accel_plate_z, else the first along z)"
    )


def _pairs(values: list[str], option: str, left: str, right: str) -> dict[str, str]:
    out = {}
    for text in values:
        key, sep, value = text.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise ParameterError(
                f"{text!r} is not {left}={right}",
                field=f"option '{option}'",
                expected=f"{left}={right}, e.g. {option} 'Druck 1=bar'" if option == "--units" else f"{left}={right}",
            )
        out[key.strip()] = value.strip()
    return out


def _group_option(path, fmt: str | None, group: str) -> dict:
    from correlate.io import detect_format

    fmt = fmt or detect_format(path)
    if fmt == "lvm":
        try:
            return {"segment": int(group)}
        except ValueError:
            raise ParameterError(
                f"LVM segment {group!r} is not a number", field="option '--group'", expected="a segment number 1, 2 ..."
            ) from None
    if fmt == "mdf":
        return {"group": int(group) if group.isdigit() else group}
    if fmt == "tdms":
        return {"group": group}
    raise ParameterError(
        f"a {fmt} file has no groups", field="option '--group'", expected="--group with a TDMS, MDF or LVM file"
    )


def run(args) -> dict:
    from correlate.io import read

    options = {}
    if args.format:
        options["format"] = args.format
    if args.time_column:
        options["time_column"] = args.time_column
    units = _pairs(args.units, "--units", "NAME", "UNIT")
    channel_map = _pairs(args.channel_map, "--channel-map", "FILE", "NAME")
    if units:
        options["units"] = units
    if channel_map:
        options["channel_map"] = channel_map
    if args.group is not None:
        options.update(_group_option(args.file, args.format, args.group))
    run_ = read(args.file, **options)
    result = {
        "file": str(args.file),
        "run": run_.id,
        "channels": run_.summary(),
        "skipped": list(run_.meta.get("skipped_channels", [])),
        "scalars": {s.name: {"value": s.value, "unit": s.unit} for s in run_.scalars.values()},
    }
    if args.features:
        result.update(_features(run_, args))
    return result


def _features(run_, args) -> dict:
    from correlate.reduce.features import drop_features
    from correlate.reduce.integrate import is_vertical
    from correlate.reduce.timezero import pick_accel_channel

    acc = pick_accel_channel(run_, args.accel)
    vertical = GRAVITY[args.gravity]
    removed = is_vertical(acc, vertical)
    feats = drop_features(run_, accel=acc.name, vertical=vertical)
    gravity = feats.meta.get("gravity", 0.0)
    if args.gravity == "auto":
        why = (
            f"auto: channel {acc.name!r} is along z (vertical)"
            if removed
            else f"auto: channel {acc.name!r} has no vertical direction"
        )
    else:
        why = f"--gravity {args.gravity}"
    convention = {
        "accelerometer": acc.name,
        "gravity_removed": removed,
        "gravity": gravity,
        "reading": "specific force on a vertical axis (z up): gravity removed before integrating"
        if removed
        else "kinematic acceleration: integrated as read, no gravity removed",
        "chosen_by": why,
    }
    return {
        "features": [
            {"key": f.key, "value": f.value, "unit": _unit(f.quantity), "time": f.time} for f in feats.values()
        ],
        "feature_convention": convention,
    }


def _unit(quantity):
    from correlate.units import QUANTITY_SI

    return QUANTITY_SI.get(quantity, "")


def render(result: dict) -> str:
    from correlate.data import Channel
    from correlate.textable import format_table

    headings, rows = Channel.summary_table(result["channels"])
    out = [f"{result['file']}  (run {result['run']})", format_table(headings, rows)]
    if result.get("skipped"):
        out.append("")
        out.append(
            format_table(
                ["skipped channel", "where", "why"],
                [[s["channel"], s.get("field") or "", s["reason"]] for s in result["skipped"]],
            )
        )
    if result["scalars"]:
        out.append("scalars: " + ", ".join(f"{k} = {v['value']:.6g} {v['unit']}" for k, v in result["scalars"].items()))
    if "features" in result:
        conv = result["feature_convention"]
        out.append("")
        out.append(
            f"features from {conv['accelerometer']!r} read as {conv['reading']}"
            + (f" (g = {conv['gravity']:.5f} m/s^2)" if conv["gravity_removed"] else "")
            + f" [{conv['chosen_by']}; choose with --gravity remove|keep]"
        )
        out.append(
            format_table(
                ["feature", "value", "unit", "time [s]"],
                [[f["key"], f["value"], f["unit"], f["time"]] for f in result["features"]],
            )
        )
    return "\n".join(out)
