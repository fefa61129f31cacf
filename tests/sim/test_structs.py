"""The kernel structures borrow their arrays; the kernel's table lookup is numpy's interpolation."""

import gc
import weakref

import numpy as np
import pytest

from correlate.sim import kernel as kn
from correlate.sim.simulate import assemble_problem
from correlate.sim.structs import WS_FIELDS, make_kernel_data, make_workspace, workspace_arrays

from .conftest import drop_config


def test_structure_keeps_its_borrowed_arrays_alive_and_shares_them():
    prob = assemble_problem(drop_config(), "core")
    # structures made from temporary copies: only their handles hold the arrays
    K = make_kernel_data(*[np.array(a, copy=True) for a in prob.K])
    S = make_workspace(*[np.array(a, copy=True) for a in workspace_arrays(prob.K)])
    gc.collect()
    y = prob.y0.copy()
    kn.stage_kinematics(0.0, y, K, S)
    kn.stage_geometry(0.0, y, K, S)
    kn.stage_gas_state(0.0, y, K, S)
    # the kernel wrote into the numpy arrays the handle holds: p V = (g - 1) U
    p = S._arrays[WS_FIELDS.index("p")]
    V = S._arrays[WS_FIELDS.index("V")]
    g = prob.K.gas[3]
    U = y[kn.chamber_offset(prob.K.b_mass.shape[0], 0) + kn.CH_U]
    assert p[0] == pytest.approx((g - 1.0) * U / V[0], rel=1e-14)
    assert p[0] == pytest.approx(1.2e5, rel=1e-12)  # the configured initial pressure


def test_arrays_live_exactly_as_long_as_the_structure():
    prob = assemble_problem(drop_config(), "core")
    arrays = [np.array(a, copy=True) for a in workspace_arrays(prob.K)]
    refs = [weakref.ref(a) for a in arrays]
    S = make_workspace(*arrays)
    del arrays
    gc.collect()
    assert all(r() is not None for r in refs)  # the handle holds what the structure borrows
    del S
    gc.collect()
    assert all(r() is None for r in refs)  # and releases it with the structure


@pytest.mark.parametrize("seed", range(3))
def test_table_lookup_is_numpy_interp(seed):
    rng = np.random.default_rng(seed)
    xs = np.sort(rng.uniform(0.0, 1.0, 12))
    xs[5] = xs[4]  # a step in the table (repeated time)
    ys = rng.normal(size=12)
    # two tables in one flat array, as the kernel data holds them
    flat_x = np.concatenate([rng.uniform(size=3), xs])
    flat_y = np.concatenate([rng.normal(size=3), ys])
    for t in [-0.5, xs[0], xs[4], xs[-1], 1.5, *rng.uniform(0.0, 1.0, 40)]:
        assert kn._table(float(t), flat_x, flat_y, 3, 12) == np.interp(t, xs, ys)
