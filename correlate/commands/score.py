"""``correlate score TEST_FILE MODEL_FILE``: objective time-history scores of two curves."""

from __future__ import annotations

NAME = "score"
HELP = "score model curves against test curves (ISO/TS 18571, CORA, Sprague-Geers, Geers, Russell, NRMSE)"
DESCRIPTION = """Score the curves of a model file against those of a test file, on a common
time base over their overlap (or --window), with every metric of
docs/metrics.md: ISO/TS 18571 (corridor, phase, magnitude, slope, rating and
grade), CORA, Sprague-Geers, Geers 1984, Russell, normalised RMS error and
peak time shift.  Files are any format `correlate inspect` reads.

Without --channel every channel both files share is scored; two files of one
channel each are scored against each other whatever their names.

Examples:
  correlate score drop01.csv sim01.h5 --channel accel_plate_z
  correlate score test.csv model.csv --channel P1 --model-channel P1_sim --window 0 0.06 --json
"""


def add_arguments(p):
    p.add_argument("test_file", help="measured data file (the reference curves)")
    p.add_argument("model_file", help="simulated / model data file")
    p.add_argument("--channel", help="test channel to score (default: every channel both files share)")
    p.add_argument("--model-channel", help="model channel to score against --channel (default: the same name)")
    p.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"), help="time window [s]")
    p.add_argument(
        "--metrics",
        help="comma-separated metric groups: iso, cora, sprague_geers, geers, russell, nrmse, peak (default: all)",
    )
    p.add_argument("--dt", type=float, help="common sample interval [s] (default: the test channel's)")


def _pairs(test_run, model_run, channel, model_channel, test_path, model_path):
    from correlate.errors import ComparisonError

    if model_channel and not channel:
        raise ComparisonError(
            "--model-channel needs --channel",
            field="option '--model-channel'",
            expected="--channel NAME --model-channel NAME",
        )
    if channel:
        mc = model_channel or channel
        for run, name, side, path in ((test_run, channel, "test", test_path), (model_run, mc, "model", model_path)):
            if name not in run:
                raise ComparisonError(
                    f"the {side} file has no channel {name!r}",
                    source=path,
                    field=f"channel {name!r}",
                    expected="one of " + ", ".join(run.names),
                )
        return [(channel, mc)]
    common = [n for n in test_run.names if n in model_run]
    if common:
        return [(n, n) for n in common]
    if len(test_run) == 1 and len(model_run) == 1:
        return [(test_run.names[0], model_run.names[0])]
    raise ComparisonError(
        "the files share no channel name",
        source=model_path,
        field="channels",
        expected="--channel NAME --model-channel NAME; test has "
        + ", ".join(test_run.names)
        + "; model has "
        + ", ".join(model_run.names),
    )


def run(args) -> dict:
    from correlate.io import read
    from correlate.metrics import score_channels

    test_run = read(args.test_file)
    model_run = read(args.model_file)
    window = tuple(args.window) if args.window else None
    results = []
    for tname, mname in _pairs(
        test_run, model_run, args.channel, args.model_channel, str(args.test_file), str(args.model_file)
    ):
        s = score_channels(test_run[tname], model_run[mname], window, args.metrics, dt=args.dt)
        results.append({**s.to_dict(), "unit": test_run[tname].unit})
    return {"test_file": str(args.test_file), "model_file": str(args.model_file), "channels": results}


def render(result: dict) -> str:
    from correlate.metrics.scores import TIME_KEYS
    from correlate.textable import format_table

    chans = result["channels"]
    out = [f"test {result['test_file']}  vs  model {result['model_file']}"]
    for c in chans:
        name = (
            c["test_channel"]
            if c["test_channel"] == c["model_channel"]
            else f"{c['test_channel']} vs {c['model_channel']}"
        )
        out.append(
            f"{name}: {c['samples']} samples, dt = {c['dt_s']:g} s, window "
            f"[{c['window_s'][0]:g}, {c['window_s'][1]:g}] s"
            + (f"; ISO/TS 18571 grade {c['iso_grade']}" if c.get("iso_grade") else "")
        )
        for note in c["notes"]:
            out.append(f"  note: {note}")
    keys = list(chans[0]["scores"]) if chans else []
    heads = ["metric"] + [c["test_channel"] for c in chans]
    rows = []
    for k in keys:
        label = f"{k} [ms]" if k in TIME_KEYS else k
        rows.append([label] + [(c["scores"][k] * 1e3 if k in TIME_KEYS else c["scores"][k]) for c in chans])
    out.append(format_table(heads, rows, digits=4))
    return "\n".join(out)
