"""BLAS threads during fits and diagnoses (correlate/calibrate/blas.py)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from correlate.calibrate import blas
from correlate.calibrate.calibration import calibrate
from correlate.diagnose.diagnosis import diagnose


def test_the_limit_holds_inside_and_the_setting_comes_back():
    outside = blas.blas_threads()
    if outside is None:
        pytest.skip("no BLAS library loaded")

    @blas.few_blas_threads
    def inner():
        return blas.blas_threads()

    @blas.few_blas_threads
    def outer():
        before = blas.blas_threads()
        nested = inner()
        return before, nested, blas.blas_threads()  # the nested call's exit keeps the limit

    assert outer() == (1, 1, 1)
    assert blas.blas_threads() == outside

    @blas.few_blas_threads
    def fails():
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        fails()
    assert blas.blas_threads() == outside


def test_concurrent_calls_restore_the_setting_once_all_have_left():
    # (what a worker thread then reads is up to OpenBLAS: a limit set from another thread after the
    # main thread's own has been restored may not apply there; the count of callers is ours)
    outside = blas.blas_threads()
    if outside is None:
        pytest.skip("no BLAS library loaded")
    inside, go = threading.Barrier(2), threading.Event()
    depths = []

    @blas.few_blas_threads
    def work(first: bool):
        inside.wait()
        if first:
            return  # leaves while the other is still inside
        go.wait(5)
        depths.append(blas._state["depth"])

    a = threading.Thread(target=work, args=(True,))
    b = threading.Thread(target=work, args=(False,))
    a.start(), b.start()
    a.join()
    go.set()
    b.join()
    assert depths == [1]
    assert blas._state["depth"] == 0 and blas._state["limit"] is None
    assert blas.blas_threads() == outside


def test_none_leaves_the_library_setting(monkeypatch):
    outside = blas.blas_threads()
    if outside is None:
        pytest.skip("no BLAS library loaded")
    monkeypatch.setattr(blas, "BLAS_THREADS", None)
    assert blas.few_blas_threads(blas.blas_threads)() == outside


def test_fits_and_diagnoses_are_wrapped_and_keep_their_signature():
    import inspect

    for fn in (calibrate, diagnose):
        assert fn.__wrapped__ is not None
        assert "problem" in inspect.signature(fn).parameters
        assert fn.__doc__ and fn.__doc__ == fn.__wrapped__.__doc__
    # the SVD inside the limit is the same as outside (one thread or two: the same small problem)
    J = np.random.default_rng(0).standard_normal((2000, 8))
    s_out = np.linalg.svd(J, compute_uv=False)
    s_in = blas.few_blas_threads(lambda: np.linalg.svd(J, compute_uv=False))()
    np.testing.assert_allclose(s_in, s_out, rtol=1e-12)
