from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import truth

from correlate.sim import Model

KAPPA = 0.6  # truth patch growth factor: F_n += kappa dp A h / R
H_TRUE = 600.0  # [W/m^2/K] truth heat transfer coefficient of the in-library campaign


@pytest.fixture(scope="session")
def patch_campaign(tmp_path_factory) -> Path:
    model = Model.named("core").with_effect(truth.GrowingContactPatch, kappa=KAPPA)
    return truth.write_campaign(tmp_path_factory.mktemp("discover") / "patch", model)


@pytest.fixture(scope="session")
def heat_campaign(tmp_path_factory) -> Path:
    model = Model.named("core").with_effect("heat_loss", h=H_TRUE)
    return truth.write_campaign(tmp_path_factory.mktemp("discover") / "heat", model, seed=21)


@pytest.fixture()
def null_campaign(tmp_path) -> Path:
    src = truth.TEST_DATA / "no_hidden_effect"
    dst = tmp_path / "no_hidden_effect"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".correlate"))
    return dst
