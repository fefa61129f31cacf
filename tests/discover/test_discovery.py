"""Discovery on proof campaigns: nothing on a null campaign, the library form of an in-library effect,
the right state dependence of an out-of-library one and the error it removes, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import C_SPEED, H_TRUE, KAPPA

from correlate.errors import InputError, SchemaError
from correlate.study import Study


def test_null_campaign_reports_nothing(null_campaign):
    d = Study.open(null_campaign).discover()
    assert d.verdict == "not_in_library"
    assert not d.found
    assert "not expressible in the library" in str(d)
    json.dumps(d.to_dict())  # plain data for the report


def test_in_library_heat_loss_gives_the_library_form(heat_campaign):
    d = Study.open(heat_campaign).discover()
    found = [f for _, f in d.found]
    assert found, str(d)
    top = found[0]
    assert (top.term.kind, top.term.text) == ("heat", "A_wall*dT")
    assert top.share > 0.9
    # the truth's coefficient (library heat_loss: dU/dt -= h A_wall (T - T_amb)) within 3 sigma and 15 %
    assert abs(top.coefficient + H_TRUE) < max(3 * top.uncertainty, 0.15 * H_TRUE), str(d)
    assert "heat_loss" in d.summary
    energy = next(b for b in d.balances if b.balance.kind == "energy")
    series = energy.series()
    assert sorted(series) == sorted(d.runs)
    one = series[d.runs[0]]
    assert one["t"].shape == one["residual"].shape == one["fitted"].shape
    # the fitted correction follows the heat loss h A_wall (T - T_amb) along the run (it carries > 90 %)
    tr = d.trajectories[0]
    closed = top.coefficient * 1.131 * (tr.fields["T"][:, 0] - 293.15)
    assert np.corrcoef(one["fitted"], closed)[0, 1] > 0.99
    assert not any(b.significant for b in d.balances if b.balance.kind == "force")


def test_darcy_leak_found_whole_beside_the_recalibrated_vent(bundled):
    # test_data/hidden_leak: dm/dt = -kappa A_wall rho (p - p_amb), kappa = 1.5e-6 m/s/Pa (its TRUTH.md);
    # the calibrated vent Cd has absorbed part of it, the nuisance column gives it back
    d = Study.open(bundled("hidden_leak")).discover()
    assert d.verdict == "found", str(d)
    (_, top), *rest = d.found
    assert (top.term.kind, top.term.text) == ("flow", "A_wall*dp*rho")
    assert top.share > 0.9 and all(f.share < 0.1 for _, f in rest)
    assert abs(top.coefficient - 1.5e-6) < max(3 * top.uncertainty, 0.1 * 1.5e-6), str(d)
    assert "Darcy" in d.summary


def test_user_term_carries_the_truth_form(bundled):
    # test_data/hidden_heat_loss: dU/dt -= C A_wall |T - T_w|^(1/3) (T - T_w), C = 350 (its TRUTH.md)
    study = Study.open(bundled("hidden_heat_loss"))
    plain = study.discover()
    extended = study.discover(terms=["heat: A_wall*dT*abs(dT)**(1/3)"])
    energy = next(b for b in extended.balances if b.balance.kind == "energy")
    top = energy.found[0]
    assert top.term.source == "--term" and top.share > 0.85, str(extended)
    assert abs(top.coefficient + 350.0) < max(3 * top.uncertainty, 0.15 * 350.0), str(extended)
    before = next(b for b in plain.balances if b.balance.kind == "energy").fit.cv_chi2
    assert energy.fit.cv_chi2 < before  # the truth's form predicts the held-out runs better


def test_in_library_cross_check_hidden_heat_loss_gives_heat_loss_form(bundled):
    # test_data/hidden_heat_loss (its TRUTH.md: expected verdict heat_loss): the plain library finds
    # the library's form A_wall dT alone, with the constant h the truth C |dT|^(1/3) amounts to
    from correlate.discover.regression import _project_out, _weighted

    study = Study.open(bundled("hidden_heat_loss"))
    d = study.discover(terms=["heat: A_wall*dT*abs(dT)**(1/3)"])
    plain = study.discover()
    energy = next(b for b in plain.balances if b.balance.kind == "energy")
    assert plain.verdict == "found" and energy.significant, str(plain)
    (top, *rest) = energy.found
    assert (top.term.kind, top.term.text) == ("heat", "A_wall*dT") and top.coefficient < 0, str(plain)
    assert top.share > 0.9 and all(f.share < 0.1 for f in rest), str(plain)
    assert "heat_loss" in plain.summary
    assert not any(b.significant for b in plain.balances if b.balance.kind == "force"), str(plain)
    # independent check: the truth's heat flow (C = 350) projected on A_wall dT in the same weighted
    # bump integrals, beside the same nuisance columns, gives the constant h it is equivalent to
    bal = next(b for b in d.balances if b.balance.kind == "energy").balance
    X, N, _, norms = _weighted(bal)
    (Xp,) = _project_out(N, X)
    lin = next(j for j, t in enumerate(bal.terms) if t.text == "A_wall*dT")
    true = next(j for j, t in enumerate(bal.terms) if t.source == "--term")
    h_equivalent = -350.0 * norms[true] * (Xp[:, lin] @ Xp[:, true]) / (Xp[:, lin] @ Xp[:, lin]) / norms[lin]
    assert abs(top.coefficient - h_equivalent) < max(3 * top.uncertainty, 0.15 * abs(h_equivalent)), (
        top.coefficient,
        h_equivalent,
    )


def test_volume_compliance_is_not_in_the_library(bundled):
    # test_data/hidden_fabric_elasticity: a stiffening volume compliance, a term of no balance's library
    d = Study.open(bundled("hidden_fabric_elasticity")).discover()
    assert d.verdict != "found", str(d)
    assert "not expressible in the library" in d.summary


def test_growing_patch_right_state_dependence_and_error_falls(patch_campaign):
    study = Study.open(patch_campaign)
    d = study.discover()
    force = next(b for b in d.balances if b.balance.kind == "force")
    assert force.significant, str(d)
    # the truth F = kappa dp A h / R: the terms carrying it have dp, A and h; spurious ones < 10 %
    truthy = sum(f.share for f in force.found if {"dp", "A", "h"} <= set(f.term.free_symbols))
    assert truthy > 0.9, str(d)
    main = force.found[0]
    if main.term.text == "A*dp*h":
        # the configuration's lobe radius R = 0.30 m: coefficient kappa / R
        assert main.coefficient == pytest.approx(KAPPA / 0.30, rel=0.05)
    elif main.term.text == "A*dp*h/R":
        assert main.coefficient == pytest.approx(KAPPA, rel=0.05)  # the truth's own form
    # independent check along the measured trajectory: the discovered force against the truth formula
    for tr in d.trajectories:
        f = tr.fields
        truth_force = KAPPA * (f["pf"][:, 0] - 1.0e5) * f["cs_A"][:, 0] * f["cs_h"][:, 0] / 0.30
        # the balance is along the impact axis (down): the contact pushes the plate up, against it
        found_force = -(force.balance.strong[tr.run_id][2] @ _coefficients(force))
        peak = np.max(np.abs(truth_force))
        assert np.max(np.abs(found_force - truth_force)) < 0.1 * peak
    assert "contact patch is larger than the spherical cap" in d.summary
    base = study.calibrate()
    step = study.add_discovered(d)
    assert step.calibration.cost_after < 0.5 * base.calibration.cost_after
    assert step.validated is True
    assert step.validation.summary["sse"] < base.validation.summary["sse"]
    # the rung survives a new session: the ladder rebuilds the discovered effect from its spec
    again = Study.open(patch_campaign)
    assert again.model.has(step.step.effects[-1])
    # with the discovered effect in the model, the force balance has nothing left to explain
    after = again.discover()
    assert not next(b for b in after.balances if b.balance.kind == "force").significant, str(after)


def test_speed_dependent_heat_transfer_right_state_dependence(speed_heat_campaign):
    # truth: dU/dt -= C u^0.8 A_wall (T - T_amb), u = |dV/dt| / (pi R^2) (tests/discover/truth.py)
    d = Study.open(speed_heat_campaign).discover()
    energy = next(b for b in d.balances if b.balance.kind == "energy")
    assert energy.significant, str(d)
    carried = sum(f.share for f in energy.found if f.term.kind == "heat" and {"dT", "u"} <= set(f.term.free_symbols))
    assert carried > 0.9, str(d)
    assert energy.found[0].coefficient < 0  # a loss
    assert "grows with the gas speed" in d.summary
    assert not any(b.significant for b in d.balances if b.balance.kind == "force")
    # the discovered heat flow against the truth's along every measured trajectory
    R = (3 * 0.113097 / (4 * np.pi)) ** (1 / 3)
    for tr in d.trajectories:
        f = tr.fields
        q_truth = -C_SPEED * (np.abs(f["dVg"][:, 0]) / (np.pi * R * R)) ** 0.8 * 1.131 * (f["T"][:, 0] - 293.15)
        q_found = energy.balance.strong[tr.run_id][2] @ _coefficients(energy)
        assert np.max(np.abs(q_found - q_truth)) < 0.35 * np.max(np.abs(q_truth))


def _coefficients(result):
    return np.array([next((f.coefficient for f in result.found if f.term is t), 0.0) for t in result.balance.terms])


def test_missing_pressure_channel_is_a_one_line_error(tmp_path):
    import truth

    from correlate.sim import Model

    folder = truth.write_campaign(tmp_path / "nop", Model.named("core"), drop={"drop02": ("P1",)})
    with pytest.raises(InputError) as exc:
        Study.open(folder).discover()
    msg = str(exc.value)
    assert "\n" not in msg
    assert "drop02.csv" in msg and "channel 'P1'" in msg


def test_user_term_that_does_not_parse(null_campaign):
    with pytest.raises(SchemaError) as exc:
        Study.open(null_campaign).discover(terms=["force: dp*A*(h"])
    msg = str(exc.value)
    assert "\n" not in msg and "--term" in msg and "dp*A*(h" in msg


def test_cli_discover_bad_term_and_json(null_campaign, capsys):
    from correlate.cli import main

    assert main(["discover", str(null_campaign), "--term", "heat: A_wall*dT**"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--term" in err[0] and "A_wall*dT**" in err[0]
    assert main(["discover", str(null_campaign), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "not_in_library"
