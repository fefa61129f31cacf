"""Shared fixtures of the reader tests."""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path

import pytest

from correlate.synthetic import AnalyticDrop

REPO = Path(__file__).resolve().parents[2]
TEST_DATA = REPO / "test_data" / "analytic_drop"


def _sha256(path: Path) -> str:
    """Digest of a file, or of every file of a folder (sorted by name)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="session")
def digest():
    """``digest(path)``: SHA-256 of a file, or of all files of a folder."""
    return _sha256


@pytest.fixture(scope="session")
def test_data():
    return TEST_DATA


@pytest.fixture(scope="session")
def drop():
    """A short noisy analytic drop test (901 samples at 10 kHz)."""
    return AnalyticDrop(noise_accel=0.2, noise_pressure=5.0, noise_force=0.5, bias_accel=0.3, seed=3)


@pytest.fixture(scope="session")
def drop_run(drop):
    return drop.run("drop_t")


@pytest.fixture(scope="session")
def generator():
    """The test_data generator module (its RUNS give the exact data of the bundled files)."""
    spec = importlib.util.spec_from_file_location(
        "generate_analytic_drop", REPO / "test_data" / "generate_analytic_drop.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
