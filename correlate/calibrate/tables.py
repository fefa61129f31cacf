"""Calibration against the Mars Pathfinder drop tests (the JPL paper, Tables 1-4, TEST column).

The only real measurements of the project are the scalar results of the JPL
drop tests printed in Tables 1-4 of "Simulation of Airbag Impact Dynamics for
Mars Landing" (Salama et al., JPL), shipped as
``correlate/published/pathfinder_tables.csv``.  This module turns the
TEST column of one table into a :class:`~correlate.calibrate.FitProblem` of
scalar targets on the simulated features of the matching preset, fits a few
physically meaningful parameters on one table and predicts another with them
(Table 1 -> 2 at 0.38 scale, Table 3 -> 4 for the flight system), and reports
the mean absolute error against the test beside the paper's own analysis.

Targets (each row's channel numbering as in its table: P1..P4, F1..F6; a
group row such as "P2-P4" is the mean of its channels):

========================  ==========================  ===============================================
row                       simulated feature            uncertainty (1 sigma) and why
========================  ==========================  ===============================================
rebound velocity          ``rebound_velocity_m_s``     5 % (speed from film / integrated acceleration)
peak acceleration         plate z or lander resultant  5 % (accelerometer calibration + filtering class)
stroke                    ``stroke_m``                 5 % (string pot / film on a 0.3-1.1 m stroke)
initial, peak pressure    ``P<n>_initial/peak_kPa``    2 % (strain-gauge transducers, ~1 % FS at 15 kPa)
tendon force, initial     ``F<n>_initial_N``           10 % (in-line load cells; a static preload)
tendon force, peak        ``F<n>_peak_N``              10 % load cell (+) 100 % model form, see below
========================  ==========================  ===============================================

Tendon peaks carry a model-form uncertainty besides the load cell's
(:data:`MODEL_FORM_SIGMA`, added in quadrature): the JPL paper's own analysis
overshoots its tendon peaks by up to ~200 % and blames the skin at the tendon
junctions, modelled rigid; our ``skin_compliance`` is a one-number stand-in for
it, and the layout's F1..F6 are a reading of the paper's text (the figures with
the tendon positions are not in it; docs/pathfinder_calibration.md).  So the
model's tendon *peak* is uncertain by the order of
the force itself (1 sigma = 100 %).  Without this term the flight fit is run by
the six Table 3 tendon peaks (10 % sigma, errors of 73-790 % at the start) and
trades the rebound, acceleration and pressures for them.  The *initial*
(preload) forces are a static equilibrium of the face force and the bag
contacts, which the model does hold; they keep the load cell's 10 %.

The impact velocity and the initial bag pressure are test conditions: the
prediction uses the test's values (``config.layout.impact_speed``,
``config.layout.bag_pressure``; Table 2's test bags were at 8.0 kPa, its
analysis at 8.4 kPa); they are reported but not counted in the error figure.

Free parameters (shared by the fit table and the predicted table):

- ``structural_damping.c_skin`` [Pa s/m]: skin damping in contact (the JPL paper's
  "assumed values for damping"); sets the restitution.
- ``skin_compliance.r`` [-]: compliance of the skin at the tendon junctions in
  series with the tendons (the JPL paper blames its ~200 % tendon overshoot on it).
- ``fabric_elasticity.k`` [-]: multiplier of the membrane volume compliance
  (softer bag: longer stroke, lower peaks).
- ``config.layout.orifice_area`` [m^2]: the bottom-to-side orifices (the scan's
  0.5 m^2 is doubtful); sets the impacted/side-bag pressure split.
- ``config.layout.face_penetration`` [m]: how deep the lobes sit against the
  lander petals; sets the tendon preloads (the tables' initial tendon forces).
- ``merged_lobe_patch.phi`` [-]: the impacted bag's patch on the impact surface is
  ``1 - phi`` of the sum of its spheres' caps (the lobes are merged); the effect the
  workbench's loop finds missing on Table 4 (:func:`correlate.commands.pathfinder.table_loop`,
  docs/pathfinder_calibration.md).

Parameters a fit table cannot identify are held at the preset's value
(:data:`HELD`): the Table 3 bottom drop loads the bottom bag's three orifices
symmetrically, and its rows change by less than their uncertainty over the
orifice's plausible range (0.5-1.0 m^2: every row by < 1 %, see the test),
so a Table 3 fit with the orifice free lands in one of two similarly good minima
(0.16 m^2 with a very soft fabric, or 1.0 m^2) whose Table 4 predictions differ
by a factor 2 (Table 4's P1 and peak acceleration change by ~17 % over the same range).  At
0.38 scale the orifice stays free: halving it from 0.015 m^2 raises Table 1's P1 peak by ~9 %
(4 sigma).

Configuration parameters carry over to the predicted table only within one
scale (Table 1 -> 2, 3 -> 4: same hardware: orifices, bag seating, skin and
fabric; a held parameter carries its preset value, which both presets share).
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from ..constants import G0
from ..data import Run
from ..errors import InputError
from ..published import PATHFINDER_TABLES, read_commented_csv
from .calibration import calibrate
from .parameters import FitParameter
from .problem import FitProblem
from .targets import ScalarTarget

#: Preset of each table.
PRESETS = {1: "pathfinder-t1-flat", 2: "pathfinder-t2-oblique", 3: "pathfinder-t3-bottom", 4: "pathfinder-t4-side"}
#: Headline feature of the tables' "peak acceleration" per table.
ACCEL_FEATURE = {
    1: "peak_accel_plate_z_g",
    2: "peak_accel_plate_z_g",
    3: "peak_accel_lander_r_g",
    4: "peak_accel_lander_r_g",
}
#: Relative uncertainty (1 sigma) of each kind of measurement (see the module docstring).
REL_SIGMA = {"velocity": 0.05, "acceleration": 0.05, "stroke": 0.05, "pressure": 0.02, "force": 0.10}
#: Relative model-form uncertainty (1 sigma) added in quadrature to a row's measurement uncertainty,
#: by (kind, which): the tendon peaks (junction skin compliance, unknown tendon positions; module docstring).
MODEL_FORM_SIGMA = {("force", "peak"): 1.0}
#: Plausible ranges of the free parameters (physics sanity; also the fit bounds).
FREE = {
    "structural_damping.c_skin": dict(bounds=(0.0, 3000.0), scale=100.0, unit="Pa s/m"),
    "skin_compliance.r": dict(bounds=(0.0, 100.0), scale=1.0, unit="-"),
    "fabric_elasticity.k": dict(bounds=(0.0, 20.0), scale=0.5, unit="-"),
    "config.layout.orifice_area": dict(bounds=(1e-3, 1.0), scale=None, unit="m^2"),
    "config.layout.face_penetration": dict(bounds=(0.003, 0.1), scale=None, unit="m"),
    # found missing by the loop on Table 4 (docs/pathfinder_calibration.md): the merged lobes' patch
    "merged_lobe_patch.phi": dict(bounds=(0.0, 0.9), scale=0.1, unit="-"),
}
#: Starting values of the effect parameters: the baseline model's (c_skin 200) or small (effects the
#: baseline lacks start just on, since a least-squares step from the exact off value of a
#: log-scaled parameter is ill-defined).
START = {
    "structural_damping.c_skin": 200.0,
    "skin_compliance.r": 0.5,
    "fabric_elasticity.k": 0.5,
    "merged_lobe_patch.phi": 0.1,
}
#: Parameters of the effects the workbench's loop added (the model before the loop lacks them; ``table_loop``).
LOOP_ADDED = ("merged_lobe_patch.phi",)
#: Parameters a table's test cannot identify, held at the preset's value when that table is fitted (why).
HELD = {
    3: {
        "config.layout.orifice_area": "the symmetric bottom drop does not identify the orifice "
        "(every Table 3 row changes by < 0.2 sigma over 0.5-1.0 m^2)"
    }
}


def load_rows(table: int, path: Path | str | None = None) -> list[dict]:
    """The rows of one table of ``pathfinder_tables.csv`` (strings as in the file)."""
    if path is not None and not Path(path).is_file():
        raise InputError("the Pathfinder tables file is missing", source=str(path), expected="pathfinder_tables.csv")
    rows = [r for r in read_commented_csv(path) if r.get("table") == str(table)]
    if not rows:
        raise InputError(
            f"no rows of table {table}",
            source=str(path or PATHFINDER_TABLES),
            field="column 'table'",
            expected="1, 2, 3 or 4",
        )
    return rows


def _channels(response: str) -> list[str]:
    """Channel names a row refers to ("P2-P4" -> P2, P3, P4; "P3,P4" -> P3, P4)."""
    m = re.search(r"\b([PF])(\d)(?:\s*-\s*[PF]?(\d))?", response.replace(",", "-"))
    if not m:
        return []
    lo, hi = int(m.group(2)), int(m.group(3) or m.group(2))
    return [f"{m.group(1)}{i}" for i in range(lo, hi + 1)]


def _num(s: str) -> float | None:
    s = (s or "").strip()
    return float(s) if s else None


def row_items(table: int, path=None) -> list[dict]:
    """Every scalar of a table: label, kind, SI test and analysis values, feature extractor, counted in the MAE."""
    items = []
    for r in load_rows(table, path):
        resp = r["response"]
        if resp.startswith("velocity"):
            items.append(
                dict(
                    label="impact velocity",
                    kind="velocity",
                    which="initial",
                    keys=["impact_velocity_m_s"],
                    factor=1.0,
                    test=_num(r["test_initial"]),
                    analysis=_num(r["analysis_initial"]),
                    counted=False,
                )
            )
            items.append(
                dict(
                    label="rebound velocity",
                    kind="velocity",
                    which="peak",
                    keys=["rebound_velocity_m_s"],
                    factor=1.0,
                    test=_num(r["test_peak"]),
                    analysis=_num(r["analysis_peak"]),
                    counted=True,
                )
            )
        elif resp.startswith("peak acceleration"):
            items.append(
                dict(
                    label="peak acceleration",
                    kind="acceleration",
                    which="peak",
                    keys=[ACCEL_FEATURE[table]],
                    factor=G0,
                    test=_num(r["test_peak"]),
                    analysis=_num(r["analysis_peak"]),
                    counted=True,
                    unit_factor=G0,
                )
            )
        elif resp.startswith("stroke"):
            items.append(
                dict(
                    label="stroke",
                    kind="stroke",
                    which="peak",
                    keys=["stroke_m"],
                    factor=1.0,
                    test=_num(r["test_peak"]),
                    analysis=_num(r["analysis_peak"]),
                    counted=True,
                )
            )
        elif "pressure" in resp or "tendon" in resp:
            chans = _channels(resp)
            kind = "pressure" if "pressure" in resp else "force"
            unit = "kPa" if kind == "pressure" else "N"
            name = "-".join([chans[0], chans[-1]]) if len(chans) > 1 else chans[0]
            for which in ("initial", "peak"):
                items.append(
                    dict(
                        label=f"{name} {which}",
                        kind=kind,
                        which=which,
                        keys=[f"{c}_{which}_{unit}" for c in chans],
                        factor=1e3 if kind == "pressure" else 1.0,
                        test=_num(r[f"test_{which}"]),
                        analysis=_num(r[f"analysis_{which}"]),
                        counted=not (kind == "pressure" and which == "initial"),
                    )
                )
    for it in items:  # SI values (accelerations in the table are in g, pressures in kPa)
        f = it["factor"]
        it["test_si"] = None if it["test"] is None else it["test"] * f
        it["analysis_si"] = None if it["analysis"] is None else it["analysis"] * f
    return items


def row_sigma(item: dict) -> float:
    """Relative uncertainty (1 sigma) of a row: measurement (+) model form, in quadrature."""
    meas = REL_SIGMA[item["kind"]]
    form = MODEL_FORM_SIGMA.get((item["kind"], item.get("which")), 0.0)
    return (meas**2 + form**2) ** 0.5


def default_free(table: int) -> list[str]:
    """Free parameters of a fit on ``table``: every key of :data:`FREE` but those :data:`HELD` for it."""
    return [k for k in FREE if k not in HELD.get(table, {})]


def _feature(run: Run, item: dict) -> float:
    f = run.meta["features"]
    return float(sum(f[k] for k in item["keys"]) / len(item["keys"])) * item["factor"]


def test_conditions(table: int, path=None) -> dict:
    """Overrides that put the preset at the test's impact speed and initial bag pressure."""
    ov = {}
    for it in row_items(table, path):
        if it["label"] == "impact velocity" and it["test"] is not None:
            ov["config.layout.impact_speed"] = it["test"]
        if it["kind"] == "pressure" and it["which"] == "initial" and it["test"] is not None:
            ov.setdefault("config.layout.bag_pressure", it["test_si"])
    return ov


def table_problem(
    table: int, *, free: list[str] | None = None, start: dict | None = None, path=None, without=()
) -> FitProblem:
    """A FitProblem of one table's TEST column on its preset (scalar targets only).

    Parameters
    ----------
    table : int
        1-4.
    free : list of str, optional
        Free parameter names (default :func:`default_free`: every key of :data:`FREE` but those
        :data:`HELD` for this table).
    start : dict, optional
        Starting values (default :data:`START` and the preset's orifice area).
    without : sequence of str
        Parameters of :data:`FREE` left out of the problem altogether (their effect is not in the model:
        the loop's starting model, where the diagnosis offers them as candidates).
    """
    from ..sim import Model
    from .simulator import sim_predictor

    if table not in PRESETS:
        raise InputError(f"no Pathfinder table {table}", field="table", expected="1, 2, 3 or 4")
    preset = PRESETS[table]
    if free is None:
        free = default_free(table)
    rid = f"pathfinder-table{table}-test"
    items = [it for it in row_items(table, path) if it["test_si"] is not None]
    targets = []
    for it in items:
        sigma = row_sigma(it) * abs(it["test_si"])
        targets.append(
            ScalarTarget(rid, it["label"], it["test_si"], sigma, extract=(lambda run, it=it: _feature(run, it)))
        )
    from ..sim.config import get_path, read_raw

    raw, _ = read_raw(preset)
    values = dict(START)
    for key in ("orifice_area", "face_penetration"):
        values[f"config.layout.{key}"] = float(get_path(raw, f"layout.{key}"))
    for name in LOOP_ADDED:
        if name not in free:
            values[name] = 0.0  # the model before the loop: the effect off (bit for bit the model without it)
    values.update(start or {})
    params = []
    for name in FREE:
        if name in without:
            continue
        spec = FREE[name]
        v = float(values[name])
        scale = spec["scale"] if spec["scale"] is not None else 0.3 * v
        params.append(FitParameter(name, v, spec["bounds"], scale=scale, unit=spec["unit"], free=(name in free)))
    measured = {rid: Run(rid, [], meta={"source": f"the JPL paper Table {table} TEST column"})}
    model = Model.named("pathfinder-baseline")
    predict = sim_predictor({rid: preset}, model, overrides={rid: test_conditions(table, path)})
    return FitProblem(measured, targets, params, predict_run=predict, name=f"pathfinder table {table}")


def _mae(rows, col):
    errs = [abs(r[col] / r["test"] - 1) * 100 for r in rows if r["counted"] and r.get(col) is not None]
    return float(sum(errs) / len(errs)) if errs else float("nan")


def _rows(table: int, runs: dict[str, Run], path=None) -> list[dict]:
    out = []
    for it in row_items(table, path):
        if it["test"] is None:
            continue
        row = {
            "row": it["label"],
            "kind": it["kind"],
            "counted": it["counted"],
            "test": it["test"],
            "analysis": it["analysis"],
        }
        for col, run in runs.items():
            row[col] = _feature(run, it) / it["factor"]
        for col in ["analysis", *runs]:
            if row.get(col) is not None:
                row[f"{col}_err_pct"] = 100.0 * (row[col] / it["test"] - 1)
        out.append(row)
    return out


def pathfinder_report(
    fit_table: int = 1, predict_table: int = 2, *, free: list[str] | None = None, max_nfev: int | None = 40, path=None
) -> dict:
    """Fit the model on one table's TEST column and predict another; errors beside the paper's analysis.

    Parameters
    ----------
    fit_table, predict_table : int
        Tables 1-4 (the natural pairs: 1 -> 2 at 0.38 scale, 3 -> 4 flight).
    free : list of str, optional
        Free parameters (default :func:`default_free` of the fit table).
    max_nfev : int, optional
        Most residual evaluations of the fit.

    Returns
    -------
    dict (JSON-serialisable)
        ``parameters`` (start, fitted value, standard error, unit, bounds, at bound, held: why a
        parameter was not fitted, or None),
        ``fit`` and ``predict``: ``table``, ``rows`` (row, test, analysis, baseline,
        calibrated/predicted and their errors [%] against the test) and ``mae_pct``
        (mean absolute error [%] against the test of the counted rows for the paper's
        analysis, our baseline and our calibrated model), ``cost_before``,
        ``cost_after``, ``converged``, ``n_simulations``, ``wall_time_s``.
    """
    from ..sim import simulate

    t0 = time.perf_counter()
    prob = table_problem(fit_table, free=free, path=path)
    res = calibrate(prob, max_nfev=max_nfev, scores=False)
    fitted = {p.name: float(res.values[p.name]) for p in prob.parameters}
    fit_runs = {
        "baseline": simulate(PRESETS[fit_table], overrides=test_conditions(fit_table, path)),
        "calibrated": prob.simulate(res.values)[prob.run_ids[0]],
    }
    fit_rows = _rows(fit_table, fit_runs, path)
    pred = table_problem(predict_table, free=[], start=None, path=path)
    pred_values = pred.values()
    same_scale = {fit_table, predict_table} <= {1, 2} or {fit_table, predict_table} <= {3, 4}
    for k in fitted:
        if not k.startswith("config.layout.") or same_scale:
            pred_values[k] = fitted[k]  # orifice and bag seating are hardware: they carry over within one scale
    pred_runs = {
        "baseline": simulate(PRESETS[predict_table], overrides=test_conditions(predict_table, path)),
        "predicted": pred.simulate(pred_values)[pred.run_ids[0]],
    }
    pred_rows = _rows(predict_table, pred_runs, path)
    params = {}
    fitted_entries = {fp.name: fp for fp in res.parameters}
    for p in prob.parameters:
        fp = fitted_entries.get(p.name)
        if fp is not None:
            params[p.name] = {
                "start": fp.initial,
                "value": fp.value,
                "stderr": fp.stderr,
                "unit": fp.unit,
                "bounds": list(fp.bounds),
                "at_bound": fp.at_bound,
                "held": None,
            }
        else:  # not free: reported at the value the fit and the prediction used
            params[p.name] = {
                "start": p.value,
                "value": fitted[p.name],
                "stderr": None,
                "unit": p.unit,
                "bounds": list(p.bounds),
                "at_bound": None,
                "held": HELD.get(fit_table, {}).get(p.name, "held by the caller"),
            }
    return {
        "fit_table": fit_table,
        "predict_table": predict_table,
        "parameters": params,
        "fit": {
            "table": fit_table,
            "preset": PRESETS[fit_table],
            "rows": fit_rows,
            "mae_pct": {c: _mae(fit_rows, c) for c in ("analysis", "baseline", "calibrated")},
        },
        "predict": {
            "table": predict_table,
            "preset": PRESETS[predict_table],
            "rows": pred_rows,
            "mae_pct": {c: _mae(pred_rows, c) for c in ("analysis", "baseline", "predicted")},
        },
        "cost_before": float(res.cost_before),
        "cost_after": float(res.cost_after),
        "converged": bool(res.converged),
        "n_simulations": int(prob.n_simulations + pred.n_simulations),
        "wall_time_s": time.perf_counter() - t0,
    }


def render_report(rep: dict) -> str:
    """Markdown tables of a :func:`pathfinder_report` result."""
    lines = []
    for part, col in (("fit", "calibrated"), ("predict", "predicted")):
        d = rep[part]
        lines.append(f"Table {d['table']} ({'fitted' if part == 'fit' else 'predicted'}, {d['preset']})")
        lines.append("")
        lines.append(f"| row | test | paper analysis | err % | our baseline | err % | our {col} | err % |")
        lines.append("|---|---|---|---|---|---|---|---|")
        for r in d["rows"]:

            def cell(c, r=r):
                v = r.get(c)
                return ("-", "-") if v is None else (f"{v:.4g}", f"{r[c + '_err_pct']:+.1f}")

            a, b, c = cell("analysis"), cell("baseline"), cell(col)
            mark = "" if r["counted"] else " (condition)"
            lines.append(
                f"| {r['row']}{mark} | {r['test']:.4g} | {a[0]} | {a[1]} | {b[0]} | {b[1]} | {c[0]} | {c[1]} |"
            )
        m = d["mae_pct"]
        lines.append(
            f"| **MAE (counted rows)** | | | **{m['analysis']:.1f}** | | **{m['baseline']:.1f}** | | **{m[col]:.1f}** |"
        )
        lines.append("")
    lines.append(
        "Fitted parameters: "
        + ", ".join(
            f"{k} = {v['value']:.4g} {v['unit']}"
            + (f" (at {v['at_bound']} bound)" if v["at_bound"] else "")
            + (" (held)" if v.get("held") else "")
            for k, v in rep["parameters"].items()
        )
    )
    return "\n".join(lines)


#: The four cross-validation directions: fit one table, predict the other of the same scale.
DIRECTIONS = ((1, 2), (2, 1), (3, 4), (4, 3))


def cross_validation(*, max_nfev: int | None = 40, path=None) -> dict:
    """Every direction of :data:`DIRECTIONS`: :func:`pathfinder_report` of each and a summary.

    Returns
    -------
    dict (JSON-serialisable)
        ``reports``: the four :func:`pathfinder_report` results; ``summary``: one entry per direction
        with the fitted and the predicted table's MAE [%] of the paper's analysis, our baseline and our
        calibrated / predicted model; ``wall_time_s``.
    """
    import warnings

    from ..errors import CorrelateWarning

    t0 = time.perf_counter()
    reports = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CorrelateWarning)  # the best values found are reported either way
        for fit, pred in DIRECTIONS:
            reports.append(pathfinder_report(fit, pred, max_nfev=max_nfev, path=path))
    summary = [
        {
            "fit_table": r["fit_table"],
            "predict_table": r["predict_table"],
            "fit_mae_pct": r["fit"]["mae_pct"],
            "predict_mae_pct": r["predict"]["mae_pct"],
        }
        for r in reports
    ]
    return {"reports": reports, "summary": summary, "wall_time_s": time.perf_counter() - t0}


def render_cross_validation(cv: dict) -> str:
    """Markdown of a :func:`cross_validation` result: the summary, then every direction's rows."""
    lines = [
        "| direction | fitted table: paper / baseline / calibrated MAE % | "
        "predicted table: paper / baseline / predicted MAE % |",
        "|---|---|---|",
    ]
    for s in cv["summary"]:
        f, p = s["fit_mae_pct"], s["predict_mae_pct"]
        lines.append(
            f"| T{s['fit_table']} -> T{s['predict_table']} | {f['analysis']:.1f} / {f['baseline']:.1f} / "
            f"**{f['calibrated']:.1f}** | {p['analysis']:.1f} / {p['baseline']:.1f} / **{p['predicted']:.1f}** |"
        )
    lines.append("")
    lines.append(f"Four cross-validations in {cv['wall_time_s']:.1f} s.")
    for rep in cv["reports"]:
        lines += ["", f"### Fit Table {rep['fit_table']}, predict Table {rep['predict_table']}", ""]
        lines.append(render_report(rep))
    return "\n".join(lines)
