"""The generated effect of discovered terms: its hooks add exactly the terms, in the protocol's places."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from correlate.discover import effect_from_spec
from correlate.errors import SchemaError
from correlate.sim import EFFECTS

SPEC = {
    "name": "discovered_test_gas",
    "terms": [
        {"kind": "heat", "expression": "A_wall*dT", "coefficient": -500.0, "unit": "W/K/m**2"},
        {"kind": "flow", "expression": "A_wall*dp*rho", "coefficient": 2e-6, "unit": "m/Pa/s"},
    ],
}


def _state(p, T, rho):
    K = SimpleNamespace(
        amb=np.array([1.0e5, 293.15, 1.19]),
        gas=np.array([1005.0, 718.0, 287.0, 1.4]),
        ch_wall_area=np.array([1.131, 2.0]),
        ch_pref=np.array([1.1e5, 1.2e5]),
    )
    S = SimpleNamespace(
        p=np.array(p),
        T=np.array(T),
        rho=np.array(rho),
        V=np.array([0.1, 0.2]),
        dVg=np.array([-0.01, 0.0]),
        edot=np.zeros(2),
        mdot=np.zeros(2),
    )
    return K, S


def test_gas_hook_adds_heat_and_an_enthalpy_carrying_outflow():
    cls = effect_from_spec(SPEC)
    assert EFFECTS[SPEC["name"]] is cls
    assert [p.off_value for p in cls.parameters] == [0.0, 0.0]
    assert cls.parameters[0].bounds == (-5000.0, 0.0) and cls.parameters[1].bounds == pytest.approx((0.0, 2e-5))
    K, S = _state([1.2e5, 0.9e5], [310.0, 280.0], [1.35, 1.1])
    P = np.array([-500.0, 2e-6])
    cls.gas.py_func(0.0, None, None, K, S, P, 0, 0)  # the hook's Python source, run on plain arrays
    for c in range(2):
        q = -500.0 * K.ch_wall_area[c] * (S.T[c] - 293.15)
        md = 2e-6 * K.ch_wall_area[c] * (S.p[c] - 1.0e5) * S.rho[c]
        h = 1005.0 * (S.T[c] if md >= 0 else 293.15)  # out at the gas's enthalpy, in at the ambient's
        assert S.mdot[c] == pytest.approx(-md, rel=1e-12)
        assert S.edot[c] == pytest.approx(q - h * md, rel=1e-12)
    # at the off value the hook adds nothing
    K, S = _state([1.2e5, 0.9e5], [310.0, 280.0], [1.35, 1.1])
    cls.gas.py_func(0.0, None, None, K, S, np.zeros(2), 0, 0)
    assert not S.edot.any() and not S.mdot.any()
    assert cls.forces is None and math.isfinite(cls.parameters[0].default)


def test_spec_with_a_bad_term_is_refused():
    with pytest.raises(SchemaError, match="discovered effect"):
        effect_from_spec(
            {"name": "discovered_bad", "terms": [{"kind": "heat", "expression": "os.system", "coefficient": 1}]}
        )
