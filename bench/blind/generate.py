"""Write blind campaigns: ``python bench/blind/generate.py OUT [-n N] [--seed S] [--first K]``.

Each campaign goes to ``OUT/campaigns/<name>/`` (what the workbench opens) and its truth
to ``OUT/truth/<name>.json`` (kept apart; the workbench never reads it).

A proof set-up, not the benchmark: ``--truth NAME --strength X`` hides the truth effect
``NAME`` at ``X`` times its typical strength (``TYPICAL`` in bench/blind/truth/campaigns.py)
in every campaign instead of the drawn one; everything else (bag, runs, instruments, set-up)
is the benchmark's own draw for that seed and index.  The class defaults to ``outside`` for
a truth outside the library and ``single`` for one inside it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root: bench.blind.truth

from bench.blind.truth.campaigns import TYPICAL, draw, write
from bench.blind.truth.effects import LIBRARY_NAME


def forced_truth(name: str, strength: float) -> dict:
    """The hidden truths ``{name: parameters}`` of effect ``name`` at ``strength`` times typical."""
    if name not in TYPICAL:
        raise SystemExit(f"--truth: unknown truth effect {name!r}; expected one of {', '.join(TYPICAL)}")
    if not strength > 0:
        raise SystemExit(f"--strength: {strength} given; expected a positive multiple of the typical strength")
    return {name: {k: v * strength for k, v in TYPICAL[name].items()}}


def generate_one(out: Path, seed: int, index: int, cls: str | None = None, hidden: dict | None = None) -> dict:
    """Draw, simulate and write campaign ``index``; returns its truth.

    ``hidden``: these truth effects (name -> parameters) instead of the drawn ones (a proof
    set-up); the rest of the draw is unchanged.
    """
    plan = draw(seed, index, cls, hidden=hidden)
    folder = out / "campaigns" / plan.name
    truth = write(plan, folder, seed * 1000 + index)
    (out / "truth").mkdir(parents=True, exist_ok=True)
    (out / "truth" / f"{plan.name}.json").write_text(json.dumps(truth, indent=1))
    return truth


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("-n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--cls", default=None, help="force one truth class")
    ap.add_argument("--truth", default=None, help="proof set-up: hide this truth effect in every campaign")
    ap.add_argument("--strength", type=float, default=1.0, help="with --truth: multiple of its typical strength")
    a = ap.parse_args(argv)
    hidden, cls = None, a.cls
    if a.truth is not None:
        hidden = forced_truth(a.truth, a.strength)
        inside = "single" if LIBRARY_NAME[a.truth] else "outside"
        if cls not in (None, inside):
            raise SystemExit(f"--cls: {cls!r} given with --truth {a.truth}; expected {inside!r}")
        cls = inside
    for i in range(a.first, a.first + a.n):
        t = generate_one(a.out, a.seed, i, cls, hidden)
        print(t["campaign"], t["class"], list(t["hidden"]) or t["sensor"].get("kind", "-"), f"S={t['effect_size']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
