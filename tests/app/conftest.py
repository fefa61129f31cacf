"""Fixtures of the dashboard tests: a bundled-campaign folder and a fresh AppTest."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
APP = ROOT / "app.py"


def _fixtures():
    spec = importlib.util.spec_from_file_location(
        "report_fixtures_for_app", ROOT / "tests" / "report" / "report_fixtures.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


FIXTURES = _fixtures()


@pytest.fixture
def bundled(tmp_path, monkeypatch):
    """A test_data-like folder with one analytic campaign; the dashboard opens it by default."""
    root = tmp_path / "test_data"
    FIXTURES.write_campaign(root / "analytic")
    monkeypatch.setenv("CORRELATE_TEST_DATA", str(root))
    monkeypatch.delenv("CORRELATE_CAMPAIGN", raising=False)
    monkeypatch.setenv("CORRELATE_WORKSPACE", str(tmp_path / "workspace"))
    return root


@pytest.fixture
def app(bundled):
    from streamlit.testing.v1 import AppTest

    at = AppTest.from_file(str(APP), default_timeout=60)
    at.run()
    assert not at.exception, at.exception
    return at
