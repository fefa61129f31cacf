"""BLAS threads of the fits' dense linear algebra.

The calibrations and diagnoses solve small least-squares problems on tall matrices (about 10,000
residual rows by 10-15 parameters: the SVD of every trust-region step, the screen's projections).
On such matrices OpenBLAS's threads gain nothing, and when the cores are busy with other work
their spin-waiting costs a multiple of the work itself: one blind 3-run, 4-chamber diagnosis
took 13-14 s of process CPU with two BLAS threads and 6 s with one, the same 790 simulations and
verdict (bench/blind/bench_diagnosis.py, docs/blind_benchmark.md).

The limit is process-wide.  OpenBLAS applies it reliably when set from the main thread (the
command line, the benchmarks, a worker process); set from another thread after an earlier limit
was restored it may not apply there, which costs speed, not results.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Any, TypeVar

#: BLAS threads while a fit or a diagnosis runs (None: leave the library's own setting).
BLAS_THREADS: int | None = 1

F = TypeVar("F", bound=Callable[..., Any])

_lock = threading.Lock()
_state: dict[str, Any] = {"controller": None, "depth": 0, "limit": None}


def _controller():
    # built once: finding the loaded BLAS libraries costs about 1 ms, a limit through the
    # controller about 20 us
    if _state["controller"] is None:
        from threadpoolctl import ThreadpoolController

        _state["controller"] = ThreadpoolController()
    return _state["controller"]


def _enter() -> None:
    with _lock:
        _state["depth"] += 1
        if _state["depth"] == 1 and BLAS_THREADS is not None:
            _state["limit"] = _controller().limit(limits=BLAS_THREADS, user_api="blas")


def _exit() -> None:
    with _lock:
        _state["depth"] -= 1
        if _state["depth"] == 0 and _state["limit"] is not None:
            # the outermost call restores the setting (nested and concurrent calls share one limit)
            _state["limit"].restore_original_limits()
            _state["limit"] = None


def few_blas_threads(fn: F) -> F:
    """Decorator: run ``fn`` with :data:`BLAS_THREADS` BLAS threads, restoring the setting after.

    Parameters
    ----------
    fn : callable

    Returns
    -------
    callable
        ``fn`` wrapped; calls may nest and run in several threads at once.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        _enter()
        try:
            return fn(*args, **kwargs)
        finally:
            _exit()

    return wrapper  # type: ignore[return-value]


def blas_threads() -> int | None:
    """The BLAS threads in effect now (the largest over the loaded BLAS libraries; None without one)."""
    info = [i["num_threads"] for i in _controller().info() if i.get("user_api") == "blas"]
    return max(info) if info else None
