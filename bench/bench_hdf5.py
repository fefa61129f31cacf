"""Benchmark: reading a large run from the HDF5 run store versus bare h5py.

Writes one run of 100 channels x 1,000,000 samples (800 MB of float64) in the
workbench layout to a temporary file in /tmp, then times, in one process and
alternating to share the page cache fairly:

- bare h5py: open the file and ``ds[()]`` every channel dataset;
- ``correlate.io.hdf5.read_run(path, run_id, hash_source=False)``: the same
  plus attributes, JSON metadata and Channel construction;
- ``read_run(path, run_id)``: with the SHA-256 of the file for provenance
  (computed in a second thread while h5py reads), cold: the in-process digest
  cache is cleared first, as in a fresh process;
- the same with the digest cache warm (a file read again in one process, as
  the streamlit app does).

Prints the best of ``--repeat`` times and the ratios to bare h5py; the aim is
a ratio within 1.5.  The temporary file is deleted at the end.

Usage::

    .venv/bin/python bench/bench_hdf5.py [--channels 100] [--samples 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from correlate.data import Channel, Run
from correlate.io import assemble, hdf5


def bare_read(path: Path) -> list[np.ndarray]:
    import h5py

    with h5py.File(path, "r") as f:
        chans = f["runs"]["bench"]["channels"]
        return [chans[k][()] for k in chans]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channels", type=int, default=100)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    rng = np.random.default_rng(0)
    fd, name = tempfile.mkstemp(prefix="bench_hdf5_", suffix=".h5", dir="/tmp")
    os.close(fd)
    path = Path(name)
    try:
        chans = [
            Channel(
                f"P{i + 1}",
                "pressure",
                rng.standard_normal(args.samples),
                dt=1e-5,
                t0=-0.02,
                meta={"location": f"bag{i + 1}"},
            )
            for i in range(args.channels)
        ]
        t = time.perf_counter()
        hdf5.write_runs(path, [Run("bench", chans)])
        t_write = time.perf_counter() - t
        del chans
        gc.collect()
        size_mb = path.stat().st_size / 1e6
        print(
            f"file {path} {size_mb:.0f} MB, {args.channels} channels x {args.samples} samples; "
            f"write_runs {t_write:.2f} s"
        )

        bare_read(path)  # warm the page cache once so every variant reads from memory
        times = {
            "bare h5py ds[()]": [],
            "read_run(hash_source=False)": [],
            "read_run (sha256, cold)": [],
            "read_run (sha256, cached)": [],
        }
        for _ in range(args.repeat):
            for label in times:
                gc.collect()
                t = time.perf_counter()
                if label.startswith("bare"):
                    out = bare_read(path)
                    n = len(out)
                elif "False" in label:
                    out = hdf5.read_run(path, "bench", hash_source=False)
                    n = len(out)
                elif "cold" in label:
                    assemble.clear_hash_cache()
                    gc.collect()
                    t = time.perf_counter()
                    out = hdf5.read_run(path, "bench")
                    n = len(out)
                else:
                    out = hdf5.read_run(path, "bench")
                    n = len(out)
                times[label].append(time.perf_counter() - t)
                assert n == args.channels
                del out
        base = min(times["bare h5py ds[()]"])
        for label, ts in times.items():
            best = min(ts)
            print(f"{label:32s} best {best:7.3f} s  ({size_mb / best:6.0f} MB/s)  ratio {best / base:5.2f}")
    finally:
        path.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
