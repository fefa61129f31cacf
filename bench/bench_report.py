"""Benchmark: build time and size of the HTML report of a 4-run campaign.

Copies the bundled hidden_heat_loss campaign (4 runs, 3 channels each) to a
temporary folder, records its calibrated baseline and the + heat_loss rung (so
that the ladder, parameters and validation sections are filled), diagnoses the
current model once, and then times, side by side in this process:

- ``build_report(study, diagnosis=...)``: the report as the dashboard builds it,
  with the session's diagnosis (best of ``--repeat``);
- ``build_report(study)``: the report as ``correlate report`` builds it, diagnosing
  the current model itself (once).

It prints the size of each, the part of it that is the embedded plotly.js
(gzip + base64) and the figures' JSON.  Aims (issue 13): built in 5 s or less,
2 MB (2,000,000 bytes) or less.

Usage::

    .venv/bin/python bench/bench_report.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import re
import shutil
import tempfile
import time
from pathlib import Path

from correlate.report import build_report
from correlate.report.builder import plotly_bundle
from correlate.study import Study

ROOT = Path(__file__).resolve().parents[1]


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        camp = Path(tmp) / "hidden_heat_loss"
        shutil.copytree(ROOT / "test_data" / "hidden_heat_loss", camp, ignore=shutil.ignore_patterns(".correlate"))
        study = Study.open(camp)
        t_loop, _ = timed(lambda: (study.calibrate(label="baseline"), study.add_effect("heat_loss")))
        t_diag, diag = timed(lambda: Study.open(camp).diagnose().to_dict())
        plotly_bundle()  # read once (it is cached for the process, as in the dashboard's server)
        out = Path(tmp) / "report.html"
        times = []
        for _ in range(args.repeat):
            t, res = timed(lambda: build_report(Study.open(camp), out, diagnosis=diag))
            times.append(t)
        text = out.read_text(encoding="utf-8")
        bundle = len(plotly_bundle()["base64"])
        figs = sum(
            len(m) for m in re.findall(r'<script type="application/json" id="fig-[0-9]+-json">(.*?)</script>', text)
        )
        t_cli, res_cli = timed(lambda: build_report(camp, Path(tmp) / "cli.html"))
    print(
        f"campaign: hidden_heat_loss, 4 runs; calibrate + add heat_loss took {t_loop:.2f} s; diagnosis {t_diag:.2f} s"
    )
    print(
        f"report with the session's diagnosis: best {min(times):.2f} s, median {sorted(times)[len(times) // 2]:.2f} s "
        f"(aim <= 5 s); {res.size:,} bytes (aim <= 2,000,000)"
    )
    print(
        f"  of which plotly.js (gzip + base64, {plotly_bundle()['name']}): {bundle:,} bytes; figures' JSON {figs:,} bytes"
    )
    print(f"report diagnosing the model itself (correlate report): {t_cli:.2f} s; {res_cli.size:,} bytes")


if __name__ == "__main__":
    main()
