"""Benchmark: the readers of files from other software against their reference libraries.

Three measurements, each side by side in one process:

1. **MME header parsing**: a test header (``<test>.mme``) with 300,000
   ``Comments`` lines (repeated keys), read by ``read_mme``; the aim is 1 s or
   less (it was quadratic: 60,000 lines took 10 s).
2. **TDMS**: a 100-channel x 1,000,000-sample file (float64, waveform timing,
   800 MB) written with npTDMS's TdmsWriter; npTDMS's own read
   (``TdmsFile.read`` and ``channel[:]`` of every channel) against
   ``correlate.io.read`` (which also checks every channel and builds Channels;
   the file's SHA-256 is deferred until provenance is asked for).
3. **MDF4**: the same data written with asammdf (one channel group);
   asammdf's own read (``MDF(path)`` and ``iter_channels()``, samples and
   timestamps of every channel) against ``correlate.io.read``.

For 2 and 3 the reads alternate (reference, ours, reference, ...) so that
both see the same page cache; the best of ``--repeat`` is reported with the
ratio, once for the default read (digest deferred) and once for a read
followed by ``source_hashes`` (what a report or a run store asks; the
in-process digest cache cleared, as in a fresh process).  The aim is a ratio
within 1.5 for the default read.  The big files
are generated in a temporary folder and deleted at the end.

Usage::

    .venv/bin/python bench/bench_readers.py [--channels 100] [--samples 1000000] [--repeat 3] [--lines 300000]
"""

from __future__ import annotations

import argparse
import gc
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from correlate.io import assemble, read, source_hashes
from correlate.io.mme import KEY_WIDTH, write_mme
from correlate.synthetic import AnalyticDrop


def bench_mme_header(folder: Path, lines: int, repeat: int) -> None:
    run = AnalyticDrop().run("hdr").select(["P1"])
    test = write_mme(folder / "hdr", run)
    mme = test / "hdr.mme"
    head = mme.read_bytes().decode("latin-1")
    comments = "".join(f"{'Comments':<{KEY_WIDTH}}:comment line {i:06d} of a long test log\r\n" for i in range(lines))
    mme.write_bytes((head + comments).encode("latin-1"))
    best = cpu = float("inf")
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        got = read(test)
        best, cpu = min(best, time.perf_counter() - t), min(cpu, time.process_time() - c)
    assert len(got.meta["comments"]) == lines
    # CPU time too: on a shared machine the wall time also counts other users' work
    print(
        f"MME header with {lines} Comments lines ({mme.stat().st_size / 1e6:.1f} MB): "
        f"read_mme best {best:.3f} s wall, {cpu:.3f} s CPU"
    )


def write_tdms(path: Path, data: np.ndarray, dt: float) -> None:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    with TdmsWriter(path) as w:
        w.write_segment(
            [RootObject({"Test number": "bench"}), GroupObject("daq")]
            + [
                ChannelObject("daq", f"P{i + 1}", row, properties={"unit_string": "Pa", "wf_increment": dt})
                for i, row in enumerate(data)
            ]
        )


def nptdms_read(path: Path) -> int:
    from nptdms import TdmsFile

    f = TdmsFile.read(path)
    arrays = [c[:] for g in f.groups() for c in g.channels()]
    return sum(a.size for a in arrays)


def write_mdf(path: Path, data: np.ndarray, dt: float) -> None:
    from asammdf import MDF, Signal

    t = np.arange(data.shape[1]) * dt
    m = MDF()
    m.append([Signal(row, t, name=f"P{i + 1}", unit="Pa") for i, row in enumerate(data)])
    m.save(path, overwrite=True)
    m.close()


def asammdf_read(path: Path) -> int:
    from asammdf import MDF

    mdf = MDF(path)
    try:
        signals = [(s.samples, s.timestamps) for s in mdf.iter_channels(skip_master=True)]
    finally:
        mdf.close()
    return sum(s.size for s, _ in signals)


def ours(path: Path, *, provenance: bool) -> int:
    assemble.clear_hash_cache()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = read(path)
    if provenance:
        assert len(source_hashes(run)) == 1
    return sum(ch.n for ch in run)


def side_by_side(label: str, path: Path, reference, ref_name: str, repeat: int) -> None:
    times = {"ref": [], "read": [], "hashed": []}
    for _ in range(repeat):
        for key, fn in (
            ("ref", reference),
            ("read", lambda p: ours(p, provenance=False)),
            ("hashed", lambda p: ours(p, provenance=True)),
        ):
            gc.collect()
            t = time.perf_counter()
            n = fn(path)
            times[key].append(time.perf_counter() - t)
            assert n > 0
    best = {k: min(v) for k, v in times.items()}
    print(
        f"{label} ({path.stat().st_size / 1e6:.0f} MB): {ref_name} {best['ref']:.3f} s; "
        f"correlate.io.read {best['read']:.3f} s ({best['read'] / best['ref']:.2f}x, digest deferred); "
        f"read + source_hashes {best['hashed']:.3f} s ({best['hashed'] / best['ref']:.2f}x, cold SHA-256)"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channels", type=int, default=100)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--lines", type=int, default=300_000)
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="bench_readers_"))
    try:
        bench_mme_header(folder, args.lines, args.repeat)
        data = np.random.default_rng(0).standard_normal((args.channels, args.samples))
        dt = 1e-5
        tdms = folder / "big.tdms"
        t = time.perf_counter()
        write_tdms(tdms, data, dt)
        print(f"wrote {tdms.name} in {time.perf_counter() - t:.1f} s")
        side_by_side(f"TDMS {args.channels} ch x {args.samples}", tdms, nptdms_read, "npTDMS", args.repeat)
        tdms.unlink()
        mdf = folder / "big.mf4"
        t = time.perf_counter()
        write_mdf(mdf, data, dt)
        print(f"wrote {mdf.name} in {time.perf_counter() - t:.1f} s")
        del data
        gc.collect()
        side_by_side(f"MDF4 {args.channels} ch x {args.samples}", mdf, asammdf_read, "asammdf", args.repeat)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
