"""The results folder of a sweep: written as it goes, resumable.

Layout of ``<name>.sweep/``::

    manifest.json        what the sweep is (its spec, digest, design size, units)
    design.parquet       every sample: id, seed, input values (SI) and unit coordinates
    parts/part-000001.parquet ...
                         results of the batches, one file per finished batch

Every file is written to a temporary name in the same folder and renamed into
place (:func:`os.replace` is atomic on POSIX and Windows), so an interrupted
sweep leaves only whole files: the parts written so far hold every sample that
finished, and a later run of the same spec skips their ids.  A part holds one
row per sample: ``sample_id``, ``seed``, ``status`` ("ok" or "failed"),
``error``, ``elapsed_s``, ``worker``, the inputs and the output columns.

If a sample id appears in more than one part (a failed sample run again with
``retry_failed``) the latest part wins.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import shutil
from pathlib import Path

import pandas as pd

from ..errors import InputError, ParameterError

FORMAT = "correlate-sweep/1"
_PART = re.compile(r"^part-(\d{6,})\.parquet$")


def _atomic_write_bytes(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_parquet(frame: pd.DataFrame, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    _atomic_write_bytes(path, lambda tmp: pq.write_table(table, tmp))


def _write_json(data: dict, path: Path) -> None:
    def write(tmp):
        tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=str) + "\n", encoding="utf-8")

    _atomic_write_bytes(path, write)


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


class ResultStore:
    """The results folder of one sweep (see the module docstring)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.parts_dir = self.path / "parts"
        self.manifest_path = self.path / "manifest.json"
        self.design_path = self.path / "design.parquet"
        self._design_table = None  # (design frame, its Arrow table): converted once per sweep
        self._next_number = None  # number of the next part, once the folder has been listed

    # --- opening ------------------------------------------------------
    @classmethod
    def open(cls, path, spec, design, *, fresh: bool = False) -> ResultStore:
        """Open the folder for ``spec``: create it, or resume the same sweep.

        Raises
        ------
        ParameterError
            When the folder holds the results of a different spec (unless
            ``fresh``, which removes that sweep's files first) or is not a
            sweep folder.
        """
        store = cls(path)
        if store.path.exists() and not store.path.is_dir():
            raise ParameterError(
                "the results path is a file, not a folder",
                source=store.path,
                expected="a new or existing sweep results folder",
            )
        if store.manifest_path.exists():
            manifest = store.manifest()
            if fresh:
                store.clear()
            elif manifest.get("spec_digest") != spec.digest():
                raise ParameterError(
                    "this folder holds the results of a different sweep spec",
                    source=store.path,
                    field="manifest.json spec_digest",
                    expected="the same spec to resume, --out elsewhere, or --fresh to start over",
                )
            else:
                if manifest.get("n_samples") != len(design):
                    raise ParameterError(
                        f"stored design has {manifest.get('n_samples')} samples, spec gives {len(design)}",
                        source=store.manifest_path,
                    )
                return store
        elif store.path.exists() and any(p.name != ".DS_Store" for p in store.path.iterdir()):
            raise ParameterError(
                "the results folder exists, is not empty and has no manifest.json",
                source=store.path,
                expected="a new folder or an earlier sweep's results folder",
            )
        store._create(spec, design)
        return store

    def _create(self, spec, design) -> None:
        from .. import __version__

        self.parts_dir.mkdir(parents=True, exist_ok=True)
        frame = design.frame.merge(design.unit_frame(), on="sample_id")
        _write_parquet(frame, self.design_path)
        _write_json(
            {
                "format": FORMAT,
                "title": spec.title,
                "spec_source": spec.source,
                "spec_digest": spec.digest(),
                "spec": spec.canonical(),
                "method": design.method,
                "seed": spec.sweep.seed,
                "n_samples": len(design),
                "inputs": design.names,
                "random_inputs": design.random_names,
                "grid_inputs": design.grid_names,
                "input_units": design.units,
                "correlate_version": __version__,
                "created": _now(),
            },
            self.manifest_path,
        )

    def clear(self) -> None:
        """Remove this sweep's files (manifest, design, parts) and nothing else."""
        self._next_number = None
        for p in (self.manifest_path, self.design_path):
            if p.exists():
                p.unlink()
        if self.parts_dir.exists():
            for p in self.parts_dir.iterdir():
                if _PART.match(p.name) or p.name.startswith(".part-"):
                    p.unlink()
            if not any(self.parts_dir.iterdir()):
                shutil.rmtree(self.parts_dir)

    # --- reading ------------------------------------------------------
    def manifest(self) -> dict:
        try:
            data = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError("not a sweep results folder (no manifest.json)", source=self.path) from None
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"manifest.json cannot be read: {exc}", source=self.manifest_path) from None
        if data.get("format") != FORMAT:
            raise InputError(
                f"unknown results format {data.get('format')!r}", source=self.manifest_path, expected=FORMAT
            )
        return data

    def part_files(self) -> list[Path]:
        if not self.parts_dir.exists():
            return []
        found = [(int(m.group(1)), p) for p in self.parts_dir.iterdir() if (m := _PART.match(p.name))]
        return [p for _, p in sorted(found)]

    def load(self) -> pd.DataFrame:
        """Every stored sample (latest record per id), ordered by sample id."""
        import pyarrow.parquet as pq

        frames = []
        for p in self.part_files():
            try:
                frames.append(pq.read_table(p).to_pandas())
            except Exception as exc:  # noqa: BLE001  pyarrow raises many types on a damaged part
                raise InputError(
                    f"result part cannot be read: {exc}", source=p, expected="a Parquet file written by correlate sweep"
                ) from None
        if not frames:
            return pd.DataFrame(
                {
                    "sample_id": pd.Series([], dtype="int64"),
                    "status": pd.Series([], dtype=str),
                    "error": pd.Series([], dtype=str),
                }
            )
        frames = [f for f in frames if len(f)]
        frame = pd.concat(frames, ignore_index=True, sort=False) if frames else pd.DataFrame()
        frame = frame.drop_duplicates("sample_id", keep="last").sort_values("sample_id", kind="stable")
        return frame.reset_index(drop=True)

    def design_frame(self) -> pd.DataFrame:
        import pyarrow.parquet as pq

        return pq.read_table(self.design_path).to_pandas()

    def stored_ids(self, *, status: str | None = None) -> set[int]:
        """Ids of stored samples (optionally only those with ``status``)."""
        import pyarrow.parquet as pq

        ids: dict[int, str] = {}
        for p in self.part_files():
            t = pq.read_table(p, columns=["sample_id", "status"]).to_pydict()
            ids.update(zip(t["sample_id"], t["status"]))
        return {int(i) for i, s in ids.items() if status is None or s == status}

    # --- writing ------------------------------------------------------
    def next_part(self) -> Path:
        # the folder is listed once; later parts count on from there (one writer per folder)
        if self._next_number is None:
            files = self.part_files()
            self._next_number = int(_PART.match(files[-1].name).group(1)) + 1 if files else 1
        path = self.parts_dir / f"part-{self._next_number:06d}.parquet"
        while path.exists():  # written meanwhile by someone else: never overwrite a part
            self._next_number += 1
            path = self.parts_dir / f"part-{self._next_number:06d}.parquet"
        return path

    def _design_arrow(self, design_frame: pd.DataFrame):
        import pyarrow as pa

        if self._design_table is None or self._design_table[0] is not design_frame:
            self._design_table = (design_frame, pa.Table.from_pandas(design_frame, preserve_index=False))
        return self._design_table[1]

    def write_part(self, records: list[dict], design_frame: pd.DataFrame) -> Path:
        """Write one batch's records (joined with their seeds and inputs) atomically.

        Built as an Arrow table straight from the records (no pandas frame per
        batch: the client writes while the workers run, so its time per part
        is time taken from them on a machine with as many workers as cores).
        Columns: ``sample_id``, ``seed``, ``status``, ``error``, the design's
        inputs, then the record columns in the order they first appear; a
        column a record lacks (a failed sample's outputs) is null (NaN).
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        design = self._design_arrow(design_frame)
        # sample ids are the design's row numbers: a positional take
        rows = design.take(pa.array([int(r["sample_id"]) for r in records], type=pa.int64()))
        keys: dict[str, None] = {}
        for r in records:
            keys.update(dict.fromkeys(r))
        lead = ["sample_id", "seed", "status", "error"]
        names, arrays = [], []
        for name in lead + [c for c in rows.column_names if c not in lead] + [k for k in keys if k not in lead]:
            if name in names:
                continue
            if name in rows.column_names:
                arrays.append(rows.column(name))
            elif name in keys:
                arrays.append(pa.array([r.get(name) for r in records]))
            else:
                continue
            names.append(name)
        table = pa.Table.from_arrays(arrays, names=names)
        path = self.next_part()
        self.parts_dir.mkdir(parents=True, exist_ok=True)
        _atomic_write_bytes(path, lambda tmp: pq.write_table(table, tmp))
        self._next_number += 1
        return path

    def update_manifest(self, **fields) -> None:
        data = self.manifest()
        data.update(fields, updated=_now())
        _write_json(data, self.manifest_path)
