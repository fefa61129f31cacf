"""``correlate simulate NAME|FILE``: run the built-in simulator and store the Run."""

from __future__ import annotations

NAME = "simulate"
HELP = "simulate a preset or configuration file, store the Run and print its headline features"
DESCRIPTION = """Simulate a shipped preset (see `correlate presets`) or a TOML configuration
file with a named model, write the simulated Run to a run store (HDF5) and print
the headline features: impact and rebound velocity, peak acceleration, stroke,
initial and peak pressure per bag, initial and peak force per tendon, contact time,
with the channel names the paper's tables use.

Parameters (one flat namespace, see docs/simulator.md):
  --set config.impact.speed=14       any numeric configuration value (key path)
  --set config.vents.vent.area=9.4e-4
  --set heat_loss.h=25               an effect parameter of the model

Examples:
  correlate simulate pathfinder-t3-bottom
  correlate simulate afrl-sphere --model afrl-baseline --set config.vents.vent.area=9.426e-4
  correlate simulate my_setup.toml --store runs.h5 --json
"""


def add_arguments(p):
    p.add_argument("config", help="preset name or configuration file (TOML)")
    p.add_argument("--model", help="named model (default: the configuration's baseline)")
    p.add_argument(
        "--set", dest="params", action="append", default=[], metavar="PARAM=VALUE", help="set a parameter (repeatable)"
    )
    p.add_argument(
        "--with",
        dest="with_effects",
        action="append",
        default=[],
        metavar="EFFECT",
        help="add an effect at its default parameters (repeatable)",
    )
    p.add_argument("--store", default="./correlate_store.h5", help="run store to write (default ./correlate_store.h5)")
    p.add_argument("--run-id", help="identifier of the stored run (default sim-<configuration>)")
    p.add_argument("--t-end", type=float, help="end time [s]")
    p.add_argument("--sample-rate", type=float, help="output sample rate [Hz]")
    p.add_argument("--no-store", action="store_true", help="do not write the run store")


def parse_params(items) -> dict:
    from correlate.errors import ParameterError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"cannot read {item!r}", source="--set", expected="PARAM=VALUE")
        try:
            out[key] = float(value)
        except ValueError:
            raise ParameterError(
                f"value {value!r} is not a number",
                source="--set",
                field=f"parameter '{key}'",
                expected="a number in SI units",
            ) from None
    return out


def run(args) -> dict:
    from correlate.sim import Model, simulate

    overrides = parse_params(args.params)
    model = None
    if args.model or args.with_effects:
        from correlate.sim.config import load_config
        from correlate.sim.prepared import default_model

        model = Model.named(args.model) if args.model else default_model(load_config(args.config))
        for eff in args.with_effects:
            model = model.with_effect(eff)
    run_ = simulate(
        args.config, model, overrides=overrides, t_end=args.t_end, sample_rate=args.sample_rate, run_id=args.run_id
    )
    result = {
        "run": run_.id,
        "configuration": run_.configuration,
        "model": run_.meta["model"]["name"],
        "channels": run_.names,
        "features": run_.meta["features"],
        "solver": run_.meta["solver"],
    }
    if not args.no_store:
        from correlate.io.hdf5 import write_runs

        write_runs(args.store, [run_], mode="update")
        result["store"] = str(args.store)
    return result


def render(result) -> str:
    f = result["features"]
    lines = [f"run {result['run']}: configuration {result['configuration']}, model {result['model']}"]

    def row(label, value, unit):
        lines.append(f"  {label:<28} {value} {unit}".rstrip())

    if "impact_velocity_m_s" in f:
        reb = f.get("rebound_velocity_m_s")
        row(
            "velocity impact / rebound",
            f"{f['impact_velocity_m_s']:.2f} / " + (f"{reb:.2f}" if reb is not None else "-"),
            "m/s" + ("" if f.get("separated") else " (no separation)"),
        )
    for k, v in f.items():
        if k.startswith("peak_") and k.endswith("_g"):
            row(f"peak {k[5:-2]}", f"{v:.2f}", "g")
    if "stroke_m" in f:
        row("stroke", f"{f['stroke_m']:.3f}", "m")
    names = sorted({k[: -len("_initial_kPa")] for k in f if k.endswith("_initial_kPa")})
    for n in names:
        row(f"pressure {n} initial / peak", f"{f[n + '_initial_kPa']:.2f} / {f[n + '_peak_kPa']:.2f}", "kPa")
    names = sorted({k[: -len("_initial_N")] for k in f if k.endswith("_initial_N")}, key=lambda s: (len(s), s))
    for n in names:
        row(f"force {n} initial / peak", f"{f[n + '_initial_N']:.0f} / {f[n + '_peak_N']:.0f}", "N")
    for k, v in f.items():
        if k.endswith("_peak_L"):
            row(f"peak {k[:-7]}", f"{v:.1f}", "L")
    if "contact_time_s" in f:
        row("contact time", f"{1e3 * f['contact_time_s']:.1f}", "ms")
    s = result["solver"]
    lines.append(f"  solver: {s['steps']} steps, {s['rhs_evaluations']} evaluations, {1e3 * s['wall_time_s']:.1f} ms")
    if "store" in result:
        lines.append(f"  stored in {result['store']}")
    return "\n".join(lines)
