"""The full loop on the hidden-effect campaigns of test_data/ (generate_hidden_effect.py).

calibrate_campaign (baseline) -> diagnose_campaign -> add_effect(true effect) -> ladder,
through the campaign API with the manifests' own defaults ([model] base/free/channels/window),
each with its own store in a temporary folder (test_data is never written).

Where the thresholds come from:

- weighted error per residual (chi2 / n): a model that is right up to the noise gives about 1
  (noise sigma from the pre-trigger window); no_hidden_effect checks that independently. A
  starting model "fails visibly" when it is above 2 (twice the noise variance).
- "the error falls by at least half": the brief's acceptance criterion.
- physically plausible effect parameters: see each PLAUSIBLE entry.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

from correlate.api import add_effect, calibrate_campaign, diagnose_campaign, show_ladder
from correlate.diagnose import NO_EFFECT

DATA = Path(__file__).resolve().parents[2] / "test_data"

#: campaign -> (true library effect, look-alikes the diagnosis may tie it with, parameter, (lo, hi), why)
HIDDEN = {
    "hidden_heat_loss": (
        "heat_loss",
        set(),
        "heat_loss.h",
        (300.0, 2000.0),
        "convective h of gas in an impacted bag; the truth C |dT|^(1/3), C = 350, dT 5-25 K, is 600-1030 W/m^2/K",
    ),
    "hidden_leak": (
        "porosity_leak",
        {"pressure_dependent_cd"},
        "porosity_leak.area_fraction",
        (5e-5, 5e-4),
        "Darcy truth kappa sqrt(rho dp / 2) = 1.5e-4 at 15 kPa (1e-4 .. 2e-4 over 7-30 kPa)",
    ),
    "hidden_fabric_elasticity": (
        "fabric_elasticity",
        set(),
        "fabric_elasticity.k",
        (0.3, 1.0),
        "truth k = 1 at dp = 0 stiffening to 1 / (1 + dp/p_s) = 0.4 at a 30 kPa "
        "pressure rise: a linear fit lies between",
    ),
}

#: campaign -> (channel, phase or None for the whole window) where the effect acts (docs/physics.md sec. 3):
#: heat loss and leakage show after separation (plateau vs decay), elasticity in the pulse itself
#: runs: where it is rated (the leak shows most in drop05, the run with the vent taped shut)
AFFECTED = {
    "hidden_heat_loss": ("P1", "after separation", {"drop01", "drop02", "drop04"}),
    "hidden_leak": ("P1", None, {"drop05"}),
    "hidden_fabric_elasticity": ("accel_plate_z", None, {"drop01", "drop02", "drop04"}),
}


def _chi2_per_residual(cal: dict) -> float:
    return cal["cost_after"] * 2.0 / cal["n"] if "cost_after" in cal and cal.get("n") else math.nan


def _loop(name: str, tmp: Path) -> dict:
    src = DATA / name
    store = tmp / name / "store.h5"
    base = calibrate_campaign(src, store=store)
    diag = diagnose_campaign(src, store=store)
    out = {"base": base, "diag": diag}
    if name in HIDDEN:
        out["added"] = add_effect(src, HIDDEN[name][0], store=store)
    out["ladder"] = show_ladder(src, store=store)["ladder"]
    return out


@pytest.fixture(scope="module")
def loops(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hidden")
    return {name: _loop(name, tmp) for name in [*HIDDEN, "no_hidden_effect"]}


def _sse(step: dict) -> float:
    return step["summary"]["sse"]


def _iso(step: dict) -> float:
    return step["summary"]["mean_iso18571"]


def _rating(cal: dict, channel: str, phase: str | None, runs=None) -> float:
    """Mean ISO/TS 18571 rating of one channel (whole window or one phase) over the fitted runs."""
    vals = []
    for row in cal["scores_after"]:
        if row["target"] != channel or (runs is not None and row["run"] not in runs):
            continue
        vals.append(row["iso18571"] if phase is None else row["iso18571_phases"][phase])
    assert vals, (channel, phase)
    return sum(vals) / len(vals)


def test_manifests_do_not_leak_the_truth():
    for name in [*HIDDEN, "no_hidden_effect"]:
        # the folder and campaign name say what is hidden (for humans); nothing else may
        text = (DATA / name / "campaign.toml").read_text().replace(f'name = "{name}"', "")
        assert "hidden_truth" not in text
        for eff in ("heat_loss", "porosity_leak", "fabric_elasticity", "truth_"):
            assert eff not in text


def test_correct_model_fits_to_the_noise(loops):
    # independent check of the chi2 threshold: the right model leaves about noise (chi2/n ~ 1)
    steps = loops["no_hidden_effect"]["ladder"]["steps"]
    chi2 = _sse(steps[0]) / steps[0]["calibration"]["n"]
    assert 0.7 < chi2 < 1.5


@pytest.mark.parametrize("name", list(HIDDEN))
def test_starting_model_fails_visibly(loops, name):
    steps = loops[name]["ladder"]["steps"]
    chi2 = _sse(steps[0]) / steps[0]["calibration"]["n"]
    assert chi2 > 2.0, f"{name}: baseline chi2/n = {chi2:.2f}"


@pytest.mark.parametrize("name", list(HIDDEN))
def test_diagnosis_names_the_true_effect(loops, name):
    effect, lookalikes, *_ = HIDDEN[name]
    d = loops[name]["diag"]["diagnosis"]
    ranked = [s["name"] for s in d["screen"]["scores"]]
    accepted = d["accepted"]
    named = [accepted] + list(d["tie"])
    assert effect in named, f"{name}: verdict {d['verdict']!r}"
    # first, or a named look-alike first with the true effect tied to it
    assert accepted == effect or (accepted in lookalikes and effect in d["tie"]), d["verdict"]
    assert ranked.index(effect) <= len(lookalikes)


@pytest.mark.parametrize("name", list(HIDDEN))
def test_adding_the_effect_halves_the_error_and_raises_the_rating(loops, name):
    steps = loops[name]["ladder"]["steps"]
    assert len(steps) == 2 and steps[1]["effect_added"] == HIDDEN[name][0]
    assert _sse(steps[1]) <= 0.5 * _sse(steps[0]), (_sse(steps[0]), _sse(steps[1]))
    assert _iso(steps[1]) > _iso(steps[0]), (_iso(steps[0]), _iso(steps[1]))


@pytest.mark.parametrize("name", list(HIDDEN))
def test_iso_rating_of_the_affected_channel_fails_then_recovers(loops, name):
    # ceiling: the rating the right model reaches on the same set-up with noise only
    # (no_hidden_effect, same generator, runs drop01/02/04); a visible failure is below it by more
    # than twice the ceiling's run-to-run spread (and at least 0.03)
    channel, phase, runs = AFFECTED[name]
    ref = loops["no_hidden_effect"]["base"]["calibration"]
    ceil_runs = [_rating(ref, channel, phase, {r}) for r in ("drop01", "drop02", "drop04")]
    ceiling = sum(ceil_runs) / len(ceil_runs)
    margin = max(0.03, 2.0 * (max(ceil_runs) - min(ceil_runs)))
    before = _rating(loops[name]["base"]["calibration"], channel, phase, runs)
    after = _rating(loops[name]["added"]["calibration"], channel, phase, runs)
    where = f"{name} {channel} {phase or 'whole window'} ({', '.join(sorted(runs))})"
    assert before <= ceiling - margin, f"{where}: baseline {before:.3f}, ceiling {ceiling:.3f}, margin {margin:.3f}"
    # adding the effect recovers at least half of the gap to the ceiling
    assert after >= before + 0.5 * (ceiling - before), f"{where}: {before:.3f} -> {after:.3f} (ceiling {ceiling:.3f})"


def test_leak_is_separated_from_its_lookalike_by_the_sealed_vent_run(loops):
    # drop05 (vent taped shut) has no vent flow: pressure_dependent_cd cannot act there, the leak can
    d = loops["hidden_leak"]["diag"]["diagnosis"]
    assert d["accepted"] == "porosity_leak" and "pressure_dependent_cd" not in d["tie"], d["verdict"]
    where = d["screen"]["scores"][0]["where"]
    assert where[0]["run"] == "drop05", where


@pytest.mark.parametrize("name", [*HIDDEN, "no_hidden_effect"])
def test_effective_sample_size_comes_from_the_noise(loops, name):
    # the noise (pre-trigger) is the same in every campaign; the misfit is not: n_eff / n must not
    # collapse with the misfit (as a residual-based estimate does, rho -> 1)
    ref = loops["no_hidden_effect"]["base"]["calibration"]
    cal = loops[name]["base"]["calibration"]
    assert cal["n_eff_source"] == "pre-trigger noise"
    ratio, ref_ratio = cal["n_eff"] / cal["n"], ref["n_eff"] / ref["n"]
    assert 0.5 * ref_ratio < ratio < 2.0 * ref_ratio
    # CFC 600 on 10 kHz data correlates white noise over about 5 samples (n / n_eff ~ 5)
    assert 2.0 < cal["n"] / cal["n_eff"] < 10.0
    if name in HIDDEN:
        assert cal["structured_misfit"] and cal["rho"] > cal["rho_noise"]


@pytest.mark.parametrize("name", list(HIDDEN))
def test_fitted_effect_parameter_is_plausible(loops, name):
    _, _, key, (lo, hi), why = HIDDEN[name]
    value = loops[name]["ladder"]["steps"][1]["parameters"][key]["value"]
    assert lo <= value <= hi, f"{key} = {value:g} outside {lo:g}..{hi:g} ({why})"


@pytest.mark.parametrize("name", list(HIDDEN))
def test_held_out_run_improves(loops, name):
    steps = loops[name]["ladder"]["steps"]
    before, after = steps[0]["meta"]["validation"], steps[1]["meta"]["validation"]
    assert before["runs"] == ["drop03"] == after["runs"]
    # the held-out run (never fitted) is predicted better: weighted error down, ISO up (on hidden_leak
    # the drop is smaller, about 30 %: the Darcy truth is not the library's Bernoulli leak)
    assert after["summary"]["sse"] < before["summary"]["sse"], (before["summary"], after["summary"])
    assert after["summary"]["mean_iso18571"] > before["summary"]["mean_iso18571"]


def test_no_effect_accepted_without_a_hidden_effect(loops):
    d = loops["no_hidden_effect"]["diag"]["diagnosis"]
    assert d["accepted"] is None
    assert d["verdict"] == NO_EFFECT


@pytest.mark.parametrize("seed", [101, 202, 303])
def test_no_effect_accepted_with_other_noise_seeds(tmp_path, seed):
    # the false-positive guard repeated on other noise realisations of the no-effect campaign
    import sys

    sys.path.insert(0, str(DATA))
    import generate_hidden_effect as gen

    folder = gen.generate(tmp_path, ["no_hidden_effect"], seed_offset=seed)[0]
    store = tmp_path / "store.h5"
    base = calibrate_campaign(folder, store=store)
    chi2 = base["calibration"]["cost_after"] / base["calibration"]["n"]
    assert 0.7 < chi2 < 1.5
    d = diagnose_campaign(folder, store=store)["diagnosis"]
    assert d["accepted"] is None, d["verdict"]


def test_campaign_data_are_not_written(loops):
    # the loops used temporary stores: the campaign folders hold no derived data
    for name in [*HIDDEN, "no_hidden_effect"]:
        assert not any(p.suffix == ".h5" for p in (DATA / name).iterdir())


def test_model_table_errors_name_the_key(tmp_path):
    from correlate.errors import SchemaError

    camp = tmp_path / "bad"
    shutil.copytree(DATA / "no_hidden_effect", camp, ignore=shutil.ignore_patterns(".correlate"))
    text = (camp / "campaign.toml").read_text().replace("window = [0.0, 0.149]", "window = [0.2, 0.1]")
    (camp / "campaign.toml").write_text(text)
    with pytest.raises(SchemaError) as exc:
        calibrate_campaign(camp)
    assert "model.window" in str(exc.value) and "campaign.toml" in str(exc.value)
    text = text.replace("window = [0.2, 0.1]", "windw = [0.0, 0.1]")
    (camp / "campaign.toml").write_text(text)
    with pytest.raises(SchemaError) as exc:
        calibrate_campaign(camp)
    assert "model.windw" in str(exc.value)


def test_the_loop_adds_the_hidden_effect_and_stops(tmp_path):
    # the leak's truth form (linear Darcy flow) differs from the library's (orifice flow): after the
    # leak, what is left is that difference, which the loop must not absorb into more effects
    from correlate.study import Study

    folder = tmp_path / "hidden_leak"
    shutil.copytree(DATA / "hidden_leak", folder, ignore=shutil.ignore_patterns(".correlate"))
    result = Study.open(folder).run_loop(max_rungs=3)
    assert result.added == ["porosity_leak"], str(result)
    assert result.rungs[-1]["verdict_kind"] in ("none", "partial", "not_in_library"), str(result)
