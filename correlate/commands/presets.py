"""``correlate presets``: list the shipped simulator configurations."""

from __future__ import annotations

NAME = "presets"
HELP = "list the shipped simulator configurations (seed test set-ups)"
DESCRIPTION = """List the configurations shipped with the simulator, by name, with their
one-line descriptions.  Simulate one with `correlate simulate NAME`.

Example:
  correlate presets
"""


def add_arguments(p):
    p.add_argument("--models", action="store_true", help="also list the named models and the effect library")


def run(args) -> dict:
    from correlate.sim import describe_presets

    out = {"presets": describe_presets()}
    if args.models:
        from correlate.sim.effects import NAMED_MODELS
        from correlate.sim.model import EFFECTS

        out["models"] = [{"name": k, "description": v[0]} for k, v in NAMED_MODELS.items()]
        out["effects"] = [
            {"name": k, "equation": c.equation, "source": c.source, "parameters": [p.name for p in c.parameters]}
            for k, c in sorted(EFFECTS.items())
        ]
    return out


def render(result) -> str:
    width = max(len(p["name"]) for p in result["presets"])
    lines = [f"{p['name']:<{width}}  {p['description']}" for p in result["presets"]]
    if "models" in result:
        lines += ["", "models:"] + [f"  {m['name']}: {m['description']}" for m in result["models"]]
        lines += ["", "effects:"] + [
            f"  {e['name']}({', '.join(e['parameters'])}): {e['equation']}" for e in result["effects"]
        ]
    return "\n".join(lines)
