"""Benchmark: dashboard page switches after the first visit (issue 13 aim: 1 s or less).

Drives ``app.py`` with streamlit's AppTest (the script run of each page, the same code path
a browser's page switch runs, without the browser's drawing) on a copy of hidden_heat_loss
with its baseline and + heat_loss rungs: visits every page once (simulations and caches
warm up), then switches through them ``--rounds`` times and prints the median and worst
time of each page.

Usage::

    .venv/bin/python bench/bench_pages.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    from streamlit.testing.v1 import AppTest

    from correlate.app import state
    from correlate.study import Study

    with tempfile.TemporaryDirectory() as tmp:
        camp = Path(tmp) / "test_data" / "hidden_heat_loss"
        shutil.copytree(ROOT / "test_data" / "hidden_heat_loss", camp, ignore=shutil.ignore_patterns(".correlate"))
        study = Study.open(camp)
        study.calibrate(label="baseline")
        study.add_effect("heat_loss")
        os.environ.update(
            CORRELATE_TEST_DATA=str(camp.parent),
            CORRELATE_CAMPAIGN=str(camp),
            CORRELATE_WORKSPACE=str(Path(tmp) / "ws"),
        )
        at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=300).run()
        first = {}
        for name, page in state.PAGES.items():
            t = time.perf_counter()
            at.switch_page(page).run()
            first[name] = time.perf_counter() - t
        times: dict[str, list[float]] = {name: [] for name in state.PAGES}
        for _ in range(args.rounds):
            for name, page in state.PAGES.items():
                t = time.perf_counter()
                at.switch_page(page).run()
                times[name].append(time.perf_counter() - t)
    print(f"page switches, AppTest, {args.rounds} round(s) after a first visit (aim <= 1 s)")
    for name, ts in times.items():
        print(
            f"  {name:<10s} first {first[name]:6.2f} s   then median {statistics.median(ts):5.2f} s, worst {max(ts):5.2f} s"
        )


if __name__ == "__main__":
    main()
