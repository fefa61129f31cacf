"""What the dashboard and the report show of a :class:`~correlate.study.Study`.

:class:`StudyView` is presentation only: tables with a CSS class per cell, the
diagnosis as ranked blocks, the ladder as rows.  Everything it shows is
computed by the study (model runs, comparisons, scores, calibration,
diagnosis, the ladder); where a view cannot be shown (runs without a campaign,
no ladder step yet, no run that could be simulated) it raises
:class:`~correlate.report.content.NotAvailable` with the reason, and the page
or report section says so.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from ..data import Run
from ..errors import CorrelateError
from ..metrics import grade
from ..study import Study
from . import verdict as verdict_mod
from .content import NotAvailable, config_unit, effect_library, table_from_rows
from .content import fmt as content_fmt


class StudyView:
    """The views of a study for the dashboard and the report.

    Parameters
    ----------
    study : Study
    """

    def __init__(self, study: Study):
        self.study = study

    # --- what the study holds ---------------------------------------------------------------
    @property
    def campaign(self):
        return self.study.campaign

    @property
    def reduced(self) -> list[Run]:
        """The measured runs, reduced."""
        return list(self.study.measured.values())

    @property
    def model(self):
        """The current model (None: each configuration's own baseline)."""
        return self.study.model

    @property
    def sim_errors(self) -> dict[str, str]:
        return self.study.sim_errors

    def pairs(self) -> dict[str, tuple[Run, Run | None]]:
        """Run id -> (test run, model run or None), every run of the campaign."""
        return self.study.pairs()

    def _no_model_runs(self) -> NotAvailable:
        why = "; ".join(f"{k}: {v}" for k, v in self.sim_errors.items()) or "no run has a model run"
        return NotAvailable("comparison", f"no run could be simulated ({why})")

    def _need_campaign(self, what: str):
        if self.campaign is None:
            raise NotAvailable(what, "the calibrate / diagnose loop works on a campaign; these runs have none")
        return self.campaign

    # --- comparison -----------------------------------------------------------------------------
    def comparisons(self) -> dict[str, Any]:
        """Run id -> :class:`correlate.metrics.Comparison` (Tables 1-4 rows and scores)."""
        out = self.study.comparisons
        if not out:
            raise self._no_model_runs()
        return out

    @staticmethod
    def comparison_frame(cmp_, units: str = "lab"):
        """The comparison table and a CSS class per cell: the delta cells of a
        row outside its tolerance are ``bad``, inside ``ok``.

        ``units`` is the dashboard's toggle: ``"lab"`` (display units: g, kPa,
        ms) or ``"si"``.
        """
        df = cmp_.to_frame("si" if units == "si" else "display")
        show = [
            c
            for c in ("unit", "test", "analysis", "delta", "delta_pct", "tolerance", "flag", "u_val", "significant")
            if c in df.columns
        ]
        frame = df[show].rename(columns={"delta_pct": "delta %"})
        flags = df["flag"].astype(str).tolist()
        css = pd.DataFrame("", index=frame.index, columns=frame.columns)
        for i, flag in enumerate(flags):
            klass = "ok" if flag.lower() == "ok" else "bad"
            for c in ("delta", "delta %", "flag"):
                if c in css.columns:
                    css.iat[i, css.columns.get_loc(c)] = klass
        return frame, css

    def score_matrix(self):
        """:func:`correlate.metrics.score_matrix` of every (test, model) pair: (run, channel, phase) x metric."""
        m = self.study.score_matrix
        if m is None:
            raise self._no_model_runs()
        return m

    def scores_frame(self):
        """Whole-window scores per run and channel with the ISO/TS 18571 grade; grade-coloured."""
        m = self.score_matrix()
        whole = m.xs("whole", level="phase") if "phase" in m.index.names else m
        keys = [
            k
            for k in (
                "iso_rating",
                "cora_rating",
                "sg_magnitude",
                "sg_phase",
                "sg_comprehensive",
                "russell_comprehensive",
                "nrmse",
                "peak_error",
            )
            if k in whole.columns
        ]
        frame = whole[keys].copy()
        if "iso_rating" in frame.columns:
            frame.insert(1, "ISO grade", [grade(float(v)) for v in frame["iso_rating"]])
        css = pd.DataFrame("", index=frame.index, columns=frame.columns)
        colour = {"excellent": "ok", "good": "ok", "fair": "warn", "poor": "bad"}
        if "ISO grade" in frame.columns:
            for i, g in enumerate(frame["ISO grade"]):
                css.iat[i, css.columns.get_loc("ISO grade")] = colour.get(g, "")
                css.iat[i, css.columns.get_loc("iso_rating")] = colour.get(g, "")
        return frame, css

    def failure_matrix(self):
        """The score matrix and the metric the failure map draws (ISO/TS 18571 rating)."""
        m = self.score_matrix()
        metric = "iso_rating" if "iso_rating" in m.columns else m.columns[0]
        return m, metric

    def verdict(self, diagnosis: dict | None = None) -> dict[str, Any]:
        """The one verdict (:func:`correlate.report.verdict.combine`): peak tolerances, per-phase
        ISO/TS 18571 grades and the diagnosis of this model (None: not made yet)."""
        comps = self.comparisons()
        out = verdict_mod.combine(comps, self.study.score_matrix, diagnosis).to_dict()
        missing = [rid for rid, (_, s) in self.pairs().items() if s is None]
        if missing:
            out["details"].append("not compared (no model run): " + ", ".join(missing))
        return out

    def error_scope(self) -> dict | None:
        """What the error covers (:func:`correlate.report.verdict.error_scope`); None when the
        campaign has no fit (no [model] table, nothing free)."""
        if self.campaign is None:
            return None
        try:
            return verdict_mod.error_scope(self.study.setup())
        except CorrelateError:
            return None

    def tolerance_of(self, channel) -> float | None:
        """No band on a time-history residual: tolerances apply to the table's responses."""
        return None

    # --- diagnosis ------------------------------------------------------------------------------
    def diagnosis(self, progress=None, *, reuse: bool = False) -> dict:
        """A fresh diagnosis of the current model (:meth:`Study.diagnose`; the ladder is unchanged).

        With ``reuse`` the diagnosis kept in the store for exactly this state
        (:meth:`Study.saved_diagnosis`) is returned when there is one.
        """
        self._need_campaign("diagnosis")
        if reuse and (kept := self.study.saved_diagnosis()) is not None:
            return kept
        return self.study.diagnose(progress=progress).to_dict()

    @staticmethod
    def ranking(result: dict) -> list[dict]:
        """One entry per candidate effect, in the score test's order, with its evidence.

        Keys: ``effect``, ``label``, ``z``, ``lm``, ``lm_eff``, ``p_value``, ``admissible``,
        ``sign`` (the one-sided sign check in words), ``step`` (Gauss-Newton step of its
        parameters), ``predicted_fraction`` (score test), ``achieved_fraction``, ``delta_bic``,
        ``accepted`` (refit, None when not refitted), ``where`` (run, target, phase, share),
        ``explanation``.
        """
        diag = result.get("diagnosis", result)
        refits = {r["name"]: r for r in diag.get("refits") or []}
        out = []
        for s in (diag.get("screen") or {}).get("scores", []):
            ref = refits.get(s["name"])
            if s.get("error"):
                sign = f"failed: {s['error']}"
            elif s.get("admissible"):
                sign = "ok"
            elif s.get("lm", 0) and s.get("z") is not None and s["z"] < 0:
                sign = "wrong sign: inadmissible"
            else:
                sign = "no effect on the residual" if not s.get("lm") else "inadmissible"
            out.append(
                {
                    "effect": s["name"],
                    "label": s["name"],
                    "z": s.get("z"),
                    "lm": s.get("lm"),
                    "lm_eff": s.get("lm_eff"),
                    "p_value": s.get("p_value"),
                    "admissible": bool(s.get("admissible")),
                    "sign": sign,
                    "step": dict(s.get("step") or {}),
                    "predicted_fraction": s.get("predicted_fraction"),
                    "achieved_fraction": None if ref is None else ref.get("drop_fraction"),
                    "delta_bic": None if ref is None else ref.get("delta_bic"),
                    "accepted": None if ref is None else bool(ref.get("accepted")),
                    "fitted": {} if ref is None else dict(ref.get("fitted") or {}),
                    "where": list(s.get("where") or []),
                    "explanation": s.get("explanation") or "",
                }
            )
        return out

    @classmethod
    def top_candidate(cls, result: dict) -> str | None:
        """The effect to add: the accepted one, else the best admissible candidate of the score test."""
        diag = result.get("diagnosis", result)
        acc = diag.get("accepted")
        if isinstance(acc, (list, tuple)):
            acc = acc[0] if acc else None
        if acc:
            return str(acc)
        adm = [r["effect"] for r in cls.ranking(result) if r["admissible"]]
        return adm[0] if adm else None

    @classmethod
    def diagnosis_blocks(cls, result: dict, *, top: int = 3) -> list[tuple]:
        """Verdict, explanation, ranking with evidence, where the top candidates help, ties, refits."""
        diag = result.get("diagnosis", result)
        screen = diag.get("screen") or {}
        blocks: list[tuple] = [
            ("text", f"Verdict: {diag.get('verdict', '-')}"),
            ("text", f"Why: {diag.get('explanation') or '-'}"),
        ]
        if diag.get("also"):
            blocks.append(("note", "May also be missing: " + ", ".join(map(str, diag["also"]))))
        rank = cls.ranking(result)
        if rank:
            pct = lambda f: None if f is None else 100.0 * f
            rows = [
                [
                    r["effect"],
                    r["z"],
                    r["lm"],
                    r["lm_eff"],
                    r["p_value"],
                    r["sign"],
                    pct(r["predicted_fraction"]),
                    pct(r["achieved_fraction"]),
                    r["delta_bic"],
                    "-" if r["accepted"] is None else ("yes" if r["accepted"] else "no"),
                    ", ".join(f"{k} = {v:.4g}" for k, v in r["step"].items()),
                ]
                for r in rank
            ]
            blocks.append(
                (
                    "table",
                    table_from_rows(
                        [
                            "effect",
                            "z",
                            "LM",
                            "LM_eff",
                            "p",
                            "sign check",
                            "predicted drop %",
                            "achieved drop %",
                            "dBIC",
                            "accepted",
                            "Gauss-Newton step",
                        ],
                        rows,
                        caption=f"score test of {len(rank)} candidate(s): n = {screen.get('n')}, n_eff = "
                        f"{_count(screen.get('n_eff'))}; achieved drop and dBIC from the refits with the model's "
                        f"parameters free",
                    ),
                    "Ranking of missing effects",
                )
            )
            where = [
                [r["effect"], w.get("run"), w.get("target"), w.get("phase"), pct(w.get("share"))]
                for r in [x for x in rank if x["admissible"]][:top]
                for w in r["where"]
            ]
            if where:
                blocks.append(
                    (
                        "table",
                        table_from_rows(["effect", "run", "channel", "phase", "share of the drop %"], where),
                        "Where the best candidates would help",
                    )
                )
            expl = [
                r["explanation"] if r["explanation"].startswith(r["effect"]) else f"{r['effect']}: {r['explanation']}"
                for r in rank
                if r["admissible"] and r["explanation"]
            ][:top]
            if expl:
                blocks.append(("list", expl, "Physical explanations"))
        ties = screen.get("ties") or []
        if ties:
            blocks.append(
                (
                    "table",
                    table_from_rows(
                        ["candidate", "look-alike", "cosine", "measurement that separates them"],
                        [[t.get("a"), t.get("b"), t.get("cosine"), t.get("separation")] for t in ties],
                    ),
                    "Ties (look-alike effects)",
                )
            )
        if diag.get("tie"):
            blocks.append(("note", "Tie in the verdict: " + " or ".join(map(str, diag["tie"]))))
        refits = diag.get("refits") or []
        if refits:
            blocks.append(
                (
                    "table",
                    table_from_rows(
                        ["effect", "SSE before", "SSE after", "drop %", "dBIC", "fitted", "accepted", "why not"],
                        [
                            [
                                r.get("name"),
                                r.get("sse_before"),
                                r.get("sse_after"),
                                None if r.get("drop_fraction") is None else 100.0 * r["drop_fraction"],
                                r.get("delta_bic"),
                                ", ".join(f"{k} = {v:.4g}" for k, v in (r.get("fitted") or {}).items()),
                                "yes" if r.get("accepted") else "no",
                                "; ".join(r.get("reasons") or []),
                            ]
                            for r in refits
                        ],
                    ),
                    "Refits of the best candidates",
                )
            )
        return blocks

    @staticmethod
    def misfit_blocks(result: dict) -> list[tuple]:
        """What the calibrated model leaves (:class:`correlate.diagnose.diagnosis.Misfit`): chi2 per
        residual, whether it is structured, and the pulls of the measured parameters."""
        diag = result.get("diagnosis", result)
        mis = diag.get("misfit") or {}
        if not mis:
            return []
        blocks: list[tuple] = []
        chi2 = mis.get("chi2_per_n")
        blocks.append(
            (
                "keyvalue",
                {
                    "weighted SSE": content_fmt(mis.get("sse")),
                    "residuals n (effective)": f"{content_fmt(mis.get('n'))} ({_count(mis.get('n_eff'))})",
                    "chi2 per residual": content_fmt(chi2) + (" (1 = noise only)" if chi2 is not None else ""),
                    "structured": "yes: the residual is far more correlated than the noise"
                    if mis.get("structured")
                    else "no",
                },
                "What the calibrated model leaves (misfit)",
            )
        )
        pulls = mis.get("pulls") or {}
        if pulls:
            limit = (diag.get("thresholds") or {}).get("pull_limit")
            blocks.append(
                (
                    "table",
                    table_from_rows(
                        ["measured parameter", "pull (fitted - measured) / uncertainty", "pulled"],
                        [
                            [k, v, "yes" if limit is not None and abs(v) > limit else "no"]
                            for k, v in sorted(pulls.items(), key=lambda kv: -abs(kv[1]))
                        ],
                        caption=None
                        if limit is None
                        else f"a pull beyond {limit:g} standard uncertainties "
                        "means the fit moved a measured value to absorb what the model lacks",
                    ),
                    "Measured-parameter pulls",
                )
            )
        return blocks

    def candidate_changes(self, candidate: dict, *, max_panels: int = 4) -> list[tuple]:
        """What a candidate would change: for the runs and channels where it helps most,
        ``(run id, test channel, current model channel, model-with-candidate channel)``.

        The candidate is added to the current model at its Gauss-Newton step (clipped to the
        parameter's bounds) and simulated with the current overrides.
        """
        if self.model is None:
            raise NotAvailable("candidate changes", "the campaign names no base model ([model] base)")
        eff = candidate["effect"]
        lib = effect_library().get(eff)
        if lib is None:
            raise NotAvailable("candidate changes", f"{eff} is not a library effect")
        bounds = {p["name"]: p["bounds"] for p in lib["parameters"]}
        values = {}
        for k, v in (candidate.get("step") or {}).items():
            lo, hi = bounds.get(k, (-float("inf"), float("inf")))
            values[k.partition(".")[2]] = min(max(float(v), lo), hi)
        cells = []
        for w in candidate.get("where") or []:
            key = (w.get("run"), w.get("target"))
            if key not in cells:
                cells.append(key)
        cells = cells[:max_panels]
        if not cells:
            return []
        cache = self.__dict__.setdefault("_candidate_runs", {})
        if eff not in cache:
            try:
                model = self.model.with_effect(eff, **values)
            except CorrelateError as exc:
                raise NotAvailable("candidate changes", exc.message) from None
            ids = [rid for rid in self.study.run_ids if rid in {c[0] for c in cells}]
            cache[eff] = self.study.model_runs(model, self.study.current_overrides(), ids)[0]
        withs = cache[eff]
        now = self.study.simulated
        meas = self.study.measured
        out = []
        for rid, ch in cells:
            if rid in meas and ch in meas[rid]:
                out.append(
                    (
                        rid,
                        meas[rid][ch],
                        now[rid][ch] if rid in now and ch in now[rid] else None,
                        withs[rid][ch] if rid in withs and ch in withs[rid] else None,
                    )
                )
        return out

    # --- the model, calibration and the ladder ------------------------------------------
    def available_effects(self) -> list[dict]:
        """Every library effect with whether the current model has it (``on``)."""
        model = self.model
        return [
            {
                **d,
                "on": bool(model is not None and model.has(name)),
                "label": name + (f"  ({d['equation']})" if d.get("equation") else ""),
            }
            for name, d in effect_library().items()
        ]

    def model_parameters_table(self):
        """The current model's parameters (``Model.parameters()``) with value, unit and bounds."""
        model = self.model
        if model is None:
            raise NotAvailable(
                "model parameters",
                "the campaign names no base model ([model] base): each configuration's own baseline is simulated",
            )
        rows = [
            [
                d["name"],
                d.get("value"),
                d.get("unit") or "",
                (d.get("bounds") or (None, None))[0],
                (d.get("bounds") or (None, None))[1],
                d.get("off_value"),
                d.get("description") or "",
            ]
            for d in model.parameters()
        ]
        return table_from_rows(
            ["parameter", "value", "unit", "lower bound", "upper bound", "off value", "description"],
            rows,
            caption=f"model {model.name}" + ("" if rows else ": no effect parameters"),
        )

    def calibrate(self, progress=None) -> dict:
        """Recalibrate the current model (:meth:`Study.calibrate`); adds a ladder step."""
        self._need_campaign("calibration")
        return self.study.calibrate(progress=progress).to_dict()

    def add_effect(self, effect: str, progress=None) -> dict:
        """Add a library effect and recalibrate (:meth:`Study.add_effect`); adds a ladder step."""
        self._need_campaign("adding an effect")
        return self.study.add_effect(effect, progress=progress).to_dict()

    def undo_to(self, index: int) -> int:
        """Restore ladder step ``index`` as a new step (:meth:`Study.undo`)."""
        self._need_campaign("undo")
        return self.study.undo(index)

    def step_summary(self, result: dict) -> str:
        """One line about a calibrate / add-effect result: the error of the step before and of this one.

        Both are the ladder's error (weighted SSE of the fit runs after each step's calibration), so
        the line agrees with the ladder table and the Diagnose page; the calibration's own starting
        cost (the new effect at its first guess) is not shown as "before".
        """
        index = result.get("ladder_step")
        try:
            steps = {s["index"]: s for s in self.ladder_steps()}
        except NotAvailable:
            steps = {}
        now = steps.get(index, {}).get("error")
        if now is None:
            now = (result.get("calibration") or {}).get("cost_after")
        prev = steps.get(index - 1) if isinstance(index, int) else None
        txt = f"ladder step {index}: weighted SSE"
        if prev is not None and prev.get("error") is not None:
            txt += f" {prev['error']:.4g} (step {prev['index']}: {prev['label']}) ->"
        return txt + (f" {now:.4g}" if now is not None else " -")

    def step_runs(self, index: int) -> dict[str, Run]:
        """Run id -> model run of ladder step ``index`` (:meth:`Study.step_model_runs`), cached per step."""
        cache = self.__dict__.setdefault("_step_runs", {})
        if index not in cache:
            try:
                cache[index] = self.study.step_model_runs(index)[0]
            except CorrelateError as exc:
                raise NotAvailable("ladder overlays", exc.message) from None
        return cache[index]

    # --- the stored ladder of models (correlate.calibrate.ladder) ---------------------
    def stored_ladder(self):
        """The campaign's ladder of models, or NotAvailable before its first step."""
        if self.campaign is None:
            raise NotAvailable("ladder", "the ladder is kept with a campaign; these runs have none")
        ladder = self.study.ladder
        if not ladder.path.exists():
            raise NotAvailable(
                "ladder",
                f"no ladder of models has been recorded for this campaign yet "
                f"({ladder.path.name} next to its store); calibrate the model first",
            )
        if not ladder.steps:
            raise NotAvailable("ladder", "the campaign's ladder has no step yet")
        return ladder

    def ladder_steps(self) -> list[dict]:
        """One entry per ladder step: label, error (weighted SSE of the fit runs), mean ISO/TS 18571
        rating, validation error (held-out runs), effects, the step it restores (undo)."""
        out = []
        for st in self.stored_ladder().steps:
            val = (st.meta.get("validation") or {}).get("summary") or {}
            out.append(
                {
                    "index": st.index,
                    "label": st.label,
                    "error": st.summary.get("sse"),
                    "iso": st.summary.get("mean_iso18571"),
                    "validation": val.get("sse"),
                    "effects": list(st.effects),
                    "restored_from": st.meta.get("restored_from"),
                }
            )
        return out

    def discovered_terms(self) -> list[list]:
        """The terms of effects the loop discovered from the data (``correlate discover --add``) in the
        current model: effect, kind, expression, coefficient, unit (empty when there are none)."""
        try:
            last = self.stored_ladder().last
        except NotAvailable:
            return []
        specs = (last.meta.get("model") or {}).get("discovered") or {}
        return [
            [eff, t.get("kind"), t.get("expression"), t.get("coefficient"), t.get("unit") or ""]
            for eff, spec in specs.items()
            for t in spec.get("terms", [])
        ]

    def current_error(self) -> float | None:
        """Weighted SSE of the ladder's last step (None before any step)."""
        try:
            steps = self.ladder_steps()
        except NotAvailable:
            return None
        return steps[-1]["error"] if steps else None

    def parameters_table(self):
        """Parameters of the latest ladder step with their standard errors and units."""
        last = self.stored_ladder().last
        rows = [
            [
                k,
                p.get("value"),
                p.get("stderr"),
                p.get("unit") or config_unit(k.split("[")[0]),
                "yes" if p.get("free") else "no",
                p.get("at_bound") or "",
            ]
            for k, p in last.parameters.items()
        ]
        approx = " (approximate)" if last.calibration.get("approximate") else ""
        return table_from_rows(
            ["parameter", "value", "std. error" + approx, "unit", "fitted", "at bound"],
            rows,
            caption=f"step {last.index}: {last.label}",
        )


def _count(value) -> str:
    """An (effective) sample count for a caption: whole number, '-' when unknown."""
    return "-" if value is None else f"{float(value):.0f}"
