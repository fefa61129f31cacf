"""Proof campaigns for the discovery: truth effects written against the user-effect protocol.

Like test_data/hidden_truth.py, these effects exist only to make "measured" data; the workbench
never imports them.  Both truths are outside the library: the lobe's contact patch is larger than
the spherical cap by a share that grows with penetration, ``F_n += kappa (p - p_amb) A_cap h / R``,
and a heat transfer coefficient that grows with the gas speed (:class:`OutsideTruth`).  The campaigns reuse the instrumentation of
test_data/generate_hidden_effect.py (mount resonance, bias, noise, anti-alias filter, lab units).
"""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

from numba import njit

from correlate.io.csv import write_csv
from correlate.sim import Effect, Model, Parameter
from correlate.sim.kernel import apply_contact_force

TEST_DATA = Path(__file__).resolve().parents[2] / "test_data"
sys.path.insert(0, str(TEST_DATA))

import generate_hidden_effect as gen  # noqa: E402  (the instrumentation model of the hidden campaigns)


@njit(cache=True)
def patch_forces(t, y, dy, K, S, P, po, so):
    kappa = P[po]
    pa = K.amb[0]
    for k in range(K.cs_lobe.shape[0]):
        A = S.cs_A[k]
        if A == 0.0:
            continue
        l = K.cs_lobe[k]
        c = K.lb_chamber[l]
        apply_contact_force(K, S, k, kappa * (S.pf[c] - pa) * A * S.cs_h[k] / K.lb_R[l])


@njit(cache=True)
def speed_heat_gas(t, y, dy, K, S, P, po, so):
    C = P[po + 1]
    Tw = K.amb[1]
    for c in range(S.T.shape[0]):
        # convection growing with the gas speed, u = |dV/dt| / (pi R^2), h = C u^0.8
        R = (3.0 * K.ch_V0[c] / (4.0 * math.pi)) ** (1.0 / 3.0)
        u = abs(S.dVg[c]) / (math.pi * R * R)
        S.edot[c] -= C * u**0.8 * K.ch_wall_area[c] * (S.T[c] - Tw)


class OutsideTruth(Effect):
    """Two physics outside the library, in one effect (one kernel to compile for both campaigns):

    - a contact patch larger than the cap, the excess growing with penetration:
      ``F_n += kappa (p - p_amb) A_cap h / R``;
    - convection growing with the gas speed: ``dU/dt -= C u^0.8 A_wall (T - T_amb)``,
      ``u = |dV/dt| / (pi R^2)``, ``R`` the radius of the bag's nominal sphere.
    """

    name = "truth_outside"
    source = "truth forms for the discovery tests"
    equation = "F_n += kappa (p - p_amb) A_cap h / R; dU/dt -= C u^0.8 A_wall (T - T_amb)"
    parameters = (
        Parameter("kappa", "-", 0.0, (0.0, 10.0), 0.0, "linear", "patch growth factor"),
        Parameter("C", "W s^0.8/m^2.8/K", 0.0, (0.0, 1e5), 0.0, "linear", "convection constant"),
    )
    forces = patch_forces
    gas = speed_heat_gas


#: run id -> (nominal speed [m/s], true/nominal speed, inflation pressure abs [Pa], role, extra, description)
RUNS = {
    "drop01": (4.0, 0.988, 1.10e5, "fit", {}, ""),
    "drop02": (6.0, 0.985, 1.10e5, "fit", {}, ""),
    "drop04": (6.0, 0.990, 1.20e5, "fit", {}, ""),
    "drop03": (4.0, 0.982, 1.20e5, "validate", {}, ""),
}


def write_campaign(folder: Path, model: Model, *, seed: int = 7, drop: dict | None = None) -> Path:
    """A plate-drop campaign measured with ``model`` (the truth) into ``folder``; ``drop`` maps a run
    id to channels left out of its file (bad input)."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    config = folder / gen.CONFIG
    shutil.copyfile(TEST_DATA / "hidden_effect_plate_drop.toml", config)
    manifest = gen.MANIFEST.format(name=folder.name)
    for i, (rid, spec) in enumerate(RUNS.items()):
        run = gen.measured_run(rid, model, config, seed=seed + i, spec=spec)
        left_out = (drop or {}).get(rid, ())
        if left_out:
            run = run.replace(channels=[c for c in run if c.name not in left_out])
        write_csv(folder / f"{rid}.csv", run, units=gen.UNITS, time_unit="ms", digits=7)
        v, _, p0, role, extra, _ = spec
        manifest += gen.RUN_TOML.format(
            rid=rid, file=f"{rid}.csv", role=role, v=v, description=rid, overrides=gen._overrides_toml(v, p0, extra)
        )
    (folder / "campaign.toml").write_text(manifest)
    return folder
