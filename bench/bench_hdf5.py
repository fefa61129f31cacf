"""Benchmark: reading a large run from the HDF5 run store versus bare h5py.

Writes one run of 100 channels x 1,000,000 samples (800 MB of float64) in the
workbench layout to a temporary file in /tmp, then times, in one process and
alternating to share the page cache fairly:

- bare h5py: open the file and ``ds[()]`` every channel dataset;
- ``correlate.io.hdf5.read_run(path, run_id)``, the default: the same plus
  attributes, JSON metadata, Channel construction and the provenance SHA-256,
  which is the seal written into the store's user block when it was written
  (no hashing on read);
- ``read_run(path, run_id, hash_source=False)``: no digest at all;
- ``read_run(path, run_id, verify=True)``: recomputes the SHA-256 (in a
  second thread while h5py reads) and checks it against the seal.

Prints the best and the median of ``--repeat`` times (variants alternating)
and the ratios of the best times to bare h5py; the aim is a ratio within 1.3
for the default read.  The temporary file is deleted at the end.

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
from correlate.io import hdf5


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
            "read_run (default, sealed)": [],
            "read_run(hash_source=False)": [],
            "read_run(verify=True)": [],
        }
        for _ in range(args.repeat):
            for label in times:
                gc.collect()
                t = time.perf_counter()
                if label.startswith("bare"):
                    out = bare_read(path)
                elif "False" in label:
                    out = hdf5.read_run(path, "bench", hash_source=False)
                elif "verify" in label:
                    out = hdf5.read_run(path, "bench", verify=True)
                else:
                    out = hdf5.read_run(path, "bench")
                times[label].append(time.perf_counter() - t)
                assert len(out) == args.channels
                del out
        base = min(times["bare h5py ds[()]"])
        print(f"load average (1 min) {os.getloadavg()[0]:.2f}")
        for label, ts in times.items():
            best = min(ts)
            med = sorted(ts)[len(ts) // 2]
            print(
                f"{label:32s} best {best:7.3f} s  median {med:7.3f} s  ({size_mb / best:6.0f} MB/s)  "
                f"ratio {best / base:5.2f}"
            )
    finally:
        path.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
