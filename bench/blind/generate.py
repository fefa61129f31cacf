"""Write blind campaigns: ``python bench/blind/generate.py OUT [-n N] [--seed S] [--first K]``.

Each campaign goes to ``OUT/campaigns/<name>/`` (what the workbench opens) and its truth
to ``OUT/truth/<name>.json`` (kept apart; the workbench never reads it).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root: bench.blind.truth

from bench.blind.truth.campaigns import draw, write


def generate_one(out: Path, seed: int, index: int, cls: str | None = None) -> dict:
    """Draw, simulate and write campaign ``index``; returns its truth."""
    plan = draw(seed, index, cls)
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
    a = ap.parse_args(argv)
    for i in range(a.first, a.first + a.n):
        t = generate_one(a.out, a.seed, i, a.cls)
        print(t["campaign"], t["class"], list(t["hidden"]) or t["sensor"].get("kind", "-"), f"S={t['effect_size']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
