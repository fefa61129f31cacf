from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import truth

from correlate.sim import EFFECTS, Model

KAPPA = 0.6  # truth patch growth factor: F_n += kappa dp A h / R
H_TRUE = 600.0  # [W/m^2/K] truth heat transfer coefficient of the in-library campaign
C_SPEED = 400.0  # [W s^0.8/m^2.8/K] truth constant of the speed-dependent convection


@pytest.fixture(autouse=True)
def _forget_discovered_effects():
    """Drop the discovered effects a test registered: the registry is the process's, and a later
    test's diagnosis (tests/blind's loop) would take them as library candidates."""
    before = set(EFFECTS)
    yield
    for name in set(EFFECTS) - before:
        if hasattr(EFFECTS[name], "discovered_spec"):
            del EFFECTS[name]


@pytest.fixture(scope="session")
def patch_campaign(tmp_path_factory) -> Path:
    model = Model.named("core").with_effect(truth.OutsideTruth, kappa=KAPPA, C=0.0)
    return truth.write_campaign(tmp_path_factory.mktemp("discover") / "patch", model)


@pytest.fixture(scope="session")
def speed_heat_campaign(tmp_path_factory) -> Path:
    model = Model.named("core").with_effect(truth.OutsideTruth, kappa=0.0, C=C_SPEED)
    return truth.write_campaign(tmp_path_factory.mktemp("discover") / "speed_heat", model, seed=33)


@pytest.fixture(scope="session")
def heat_campaign(tmp_path_factory) -> Path:
    model = Model.named("core").with_effect("heat_loss", h=H_TRUE)
    return truth.write_campaign(tmp_path_factory.mktemp("discover") / "heat", model, seed=21)


def _bundled(name: str, tmp_path: Path) -> Path:
    """A copy of a bundled campaign (its store is written next to the copy, never into test_data)."""
    dst = tmp_path / name
    shutil.copytree(truth.TEST_DATA / name, dst, ignore=shutil.ignore_patterns(".correlate"))
    return dst


@pytest.fixture()
def null_campaign(tmp_path) -> Path:
    return _bundled("no_hidden_effect", tmp_path)


@pytest.fixture()
def bundled(tmp_path):
    return lambda name: _bundled(name, tmp_path)
