"""Cached calls into the workbench for the dashboard.

Every cached function is keyed on its inputs only: the campaign folder, the
fingerprint of its files (path, size, mtime of each, so an edited file is
re-read), the settings as canonical JSON and the ladder file's state (the
current model).  Nothing is cached on session state, so two sessions with the
same inputs share the work and a change of any input recomputes.
"""

from __future__ import annotations

import json
from typing import Any

import streamlit as st

from ..calibrate import ladder_path
from ..campaign import Campaign
from ..data import Run
from ..report import content
from ..report.analysis import StudyView
from ..study import Study


def key_of(camp: Campaign) -> tuple[str, tuple]:
    """``(folder, fingerprint)`` of a campaign: the cache key of its data."""
    return str(camp.root), camp.fingerprint()


@st.cache_data(show_spinner="Reading the lab files ...", max_entries=16)
def measured(path: str, fingerprint: tuple) -> list[Run]:
    """The campaign's runs as read from its files."""
    return Campaign.load(path).measured_runs()


@st.cache_resource(show_spinner="Reducing the runs ...", max_entries=32)
def study(path: str, fingerprint: tuple, settings_json: str) -> Study:
    """The campaign's study with the given reduction settings (JSON): its runs read and reduced once.

    A study's cached model views follow its ladder (:meth:`Study.model` reads it fresh, and a
    step taken through the study drops them), so one study serves every model of the campaign.
    """
    return Study(Campaign.load(path), runs=measured(path, fingerprint), reduction=json.loads(settings_json))


def reduced(path: str, fingerprint: tuple, settings_json: str) -> list[Run]:
    """The runs reduced with the given settings (JSON)."""
    return list(study(path, fingerprint, settings_json).measured.values())


@st.cache_data(show_spinner="Extracting features ...", max_entries=32)
def features_table(
    path: str, fingerprint: tuple, settings_json: str, units: str = "lab"
) -> tuple[list[str], list[list[Any]]]:
    """Feature table (headers, rows) of the reduced runs, in display units (``units``: lab or si)."""
    from .. import plots

    with plots.use_units(units):
        return content.features_rows(content.features(reduced(path, fingerprint, settings_json)))


def model_key(camp: Campaign) -> str:
    """The current model's cache key: the ladder file's path, mtime and size as JSON.

    Every view of the current model (Compare, Diagnose plots, Model) is cached on it, so a
    ladder step (calibrate, add effect, undo; from this page, another session or the CLI)
    recomputes the views on the next run of the page.
    """
    path = ladder_path(camp.store_path)
    try:
        st_ = path.stat()
        return json.dumps([str(path), st_.st_mtime_ns, st_.st_size])
    except OSError:
        return json.dumps([str(path), -1, -1])


@st.cache_resource(show_spinner="Simulating the current model ...", max_entries=16)
def analysis(path: str, fingerprint: tuple, settings_json: str, model_key: str = "") -> StudyView:
    """The views of the campaign's current model (runs, comparisons, scores, ladder), computed lazily.

    ``model_key`` (:func:`model_key`) changes with every ladder step, so a new step recomputes.
    """
    return StudyView(study(path, fingerprint, settings_json).fork())
