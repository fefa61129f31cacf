"""The calibrate / diagnose loop run from a page, with a progress bar fed by the loop's callback.

Long work never freezes the page without telling: every call of the loop
(:class:`correlate.study.Study` through :class:`correlate.report.analysis.StudyView`)
gets a ``progress(done, total, message)`` callback that moves an
``st.progress`` bar.  The ladder file changes with every step, and the
cached views are keyed on it (:func:`correlate.app.compute.model_key`), so the
next run of a page shows the new model.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import streamlit as st


def progress_bar(text: str) -> tuple[Any, Callable[[int, int, str], None]]:
    """An ``st.progress`` bar and the ``progress(done, total, message)`` callback that moves it."""
    bar = st.progress(0.0, text=text)

    def progress(done: int, total: int, message: str = "") -> None:
        frac = min(1.0, max(0.0, done / total)) if total else 0.0
        bar.progress(frac, text=f"{text} {message} ({done}/{total})".strip())

    return bar, progress


def run(label: str, done_label: str, fn: Callable[..., Any], *args, **kwargs) -> Any:
    """Call ``fn(*args, progress=..., **kwargs)`` under a progress bar; the bar ends at ``done_label``."""
    bar, progress = progress_bar(label)
    out = fn(*args, progress=progress, **kwargs)
    bar.progress(1.0, text=done_label)
    return out
