"""The model ladder: every model tried on a campaign, in order, with the effect added at each step.

Kept as JSON next to the campaign's store (``<store folder>/ladder.json``).
Every write replaces the file atomically (temporary file in the same folder,
then rename), so the file is always either the previous ladder or the new
one.  A failed step is recorded in ``attempts`` and never replaces or removes
a step; a ladder file that cannot be read is reported and never overwritten.

File layout::

    {"schema": "correlate.ladder/1", "campaign": "...",
     "steps": [{"index": 0, "label": "baseline", "effect_added": null, "effects": [],
                "parameters": {name: {"value", "stderr", "unit", "free"}},
                "calibration": {...summary...}, "scores": [per run and target rows],
                "summary": {"sse", "mean_nrmse", "mean_iso18571"}, "diagnosis": {...} | null,
                "created": ISO time, "meta": {...}}, ...],
     "attempts": [{"label", "effect_added", "error", "created"}]}
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import math
import os
import tempfile
from pathlib import Path

from ..errors import InputError, SchemaError
from .scores import summarise_scores

SCHEMA = "correlate.ladder/1"
LADDER_FILE = "ladder.json"


def ladder_path(store_path: str | Path) -> Path:
    """``<store folder>/ladder.json`` for a campaign store file (or folder)."""
    p = Path(store_path)
    folder = p if p.is_dir() or p.suffix == "" else p.parent
    return folder / LADDER_FILE


def _clean(obj):
    """JSON-safe copy: NaN/inf -> None, numpy scalars -> float."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        try:
            obj = obj.item()
        except (ValueError, AttributeError):
            return str(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    return str(obj)


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


@dataclasses.dataclass
class LadderStep:
    """One model of the ladder."""

    index: int
    label: str
    effect_added: str | None
    effects: list[str]
    parameters: dict[str, dict]
    calibration: dict
    scores: list[dict]
    summary: dict
    diagnosis: dict | None = None
    created: str = ""
    meta: dict = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict:
        return _clean(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, d: dict, source: Path | None = None) -> LadderStep:
        try:
            return cls(
                index=int(d["index"]),
                label=str(d["label"]),
                effect_added=d.get("effect_added"),
                effects=list(d.get("effects", [])),
                parameters=dict(d.get("parameters", {})),
                calibration=dict(d.get("calibration", {})),
                scores=list(d.get("scores", [])),
                summary=dict(d.get("summary", {})),
                diagnosis=d.get("diagnosis"),
                created=str(d.get("created", "")),
                meta=dict(d.get("meta", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SchemaError(
                f"a ladder step is malformed ({exc})",
                source=source,
                field="steps",
                expected="the layout of docs/calibration.md (Ladder)",
            ) from None

    @classmethod
    def from_calibration(
        cls,
        result,
        *,
        label: str,
        effects: list[str],
        effect_added: str | None = None,
        diagnosis=None,
        meta: dict | None = None,
    ) -> LadderStep:
        """A step from a CalibrationResult (and optionally the Diagnosis that suggested it)."""
        params = {}
        fitted = {p.key: p for p in result.parameters}
        for k, v in result.values.items():
            fp = fitted.get(k)
            params[k] = {
                "value": v,
                "stderr": None if fp is None else fp.stderr,
                "unit": "" if fp is None else fp.unit,
                "free": fp is not None,
                "at_bound": None if fp is None else fp.at_bound,
            }
        cal = {
            k: v
            for k, v in result.to_dict().items()
            if k
            in (
                "cost_before",
                "cost_after",
                "improvement",
                "n",
                "n_eff",
                "rho",
                "rho_noise",
                "n_eff_source",
                "gamma",
                "not_identifiable",
                "at_bound",
                "approximate",
                "converged",
                "status",
                "n_simulations",
                "elapsed_s",
                "warnings",
            )
        }
        return cls(
            index=-1,
            label=label,
            effect_added=effect_added,
            effects=list(effects),
            parameters=params,
            calibration=cal,
            scores=list(result.scores_after),
            summary=summarise_scores(result.scores_after),
            diagnosis=None if diagnosis is None else diagnosis.to_dict(),
            meta=dict(meta or {}),
        )


class Ladder:
    """The ladder file of a campaign.

    Parameters
    ----------
    path : str or Path
        The ladder file (use :func:`ladder_path` to find it from a store).
    campaign : str
        Campaign name written into a new file.
    """

    def __init__(self, path: str | Path, campaign: str = ""):
        self.path = Path(path)
        self.campaign = campaign
        self.steps: list[LadderStep] = []
        self.attempts: list[dict] = []
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        try:
            raw = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SchemaError(
                f"the ladder file cannot be read ({exc}); it is left as it is",
                source=self.path,
                expected="a ladder written by correlate (JSON)",
            ) from None
        if not isinstance(raw, dict) or raw.get("schema") != SCHEMA:
            raise SchemaError(
                "not a correlate ladder file; it is left as it is", source=self.path, field="schema", expected=SCHEMA
            )
        self.campaign = raw.get("campaign", self.campaign)
        self.steps = [LadderStep.from_dict(d, self.path) for d in raw.get("steps", [])]
        self.attempts = list(raw.get("attempts", []))

    # --- writing ---------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA,
            "campaign": self.campaign,
            "steps": [s.to_dict() for s in self.steps],
            "attempts": _clean(self.attempts),
        }

    def _write(self) -> None:
        folder = self.path.parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the store folder ({exc})", source=folder) from None
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise

    def append(self, step: LadderStep) -> LadderStep:
        """Add a step at the end and write the ladder (atomically); returns the stored step."""
        if not isinstance(step, LadderStep):
            raise InputError("only a LadderStep can be added to the ladder", field="step")
        step = dataclasses.replace(step, index=len(self.steps), created=step.created or _now())
        step.to_dict()  # fails here, before anything is written, if the step is not serialisable
        self.steps.append(step)
        try:
            self._write()
        except BaseException:
            self.steps.pop()
            raise
        return step

    def record_failure(self, label: str, error: str, *, effect_added: str | None = None) -> None:
        """Note a step that failed; the steps are untouched."""
        self.attempts.append({"label": label, "effect_added": effect_added, "error": str(error), "created": _now()})
        try:
            self._write()
        except BaseException:
            self.attempts.pop()
            raise

    # --- reading -----------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.steps)

    def __getitem__(self, i: int) -> LadderStep:
        return self.steps[i]

    @property
    def last(self) -> LadderStep | None:
        return self.steps[-1] if self.steps else None

    def table(self):
        """One row per step: index, label, effect added, weighted SSE, mean NRMSE, mean ISO rating, simulations."""
        import pandas as pd

        return pd.DataFrame(
            [
                {
                    "step": s.index,
                    "label": s.label,
                    "effect_added": s.effect_added,
                    "effects": "+".join(s.effects) or "-",
                    "sse": s.summary.get("sse"),
                    "mean_nrmse": s.summary.get("mean_nrmse"),
                    "mean_iso18571": s.summary.get("mean_iso18571"),
                    "converged": s.calibration.get("converged"),
                    "n_simulations": s.calibration.get("n_simulations"),
                }
                for s in self.steps
            ]
        )

    def scores_table(self):
        """One row per step, run and target."""
        import pandas as pd

        rows = []
        for s in self.steps:
            for r in s.scores:
                rows.append({"step": s.index, "label": s.label, "effect_added": s.effect_added, **r})
        return pd.DataFrame(rows)

    def export_json(self, path: str | Path) -> Path:
        path = Path(path)
        from ..io.atomic import atomic_path

        with atomic_path(path) as tmp:
            Path(tmp).write_text(json.dumps(self.to_dict(), indent=1, allow_nan=False), encoding="utf-8")
        return path

    def export_csv(self, path: str | Path) -> Path:
        """Per step, run and target scores as CSV (written atomically)."""
        path = Path(path)
        from ..io.atomic import atomic_path

        with atomic_path(path) as tmp:
            self.scores_table().to_csv(tmp, index=False)
        return path

    def figure(self):
        """Plotly figure: weighted error (log axis) and mean ISO/TS 18571 rating against step."""
        import plotly.graph_objects as go
        from plotly.subplots import make_subplots

        t = self.table()
        labels = [f"{i}: {lab}" for i, lab in zip(t["step"], t["label"])] if len(t) else []
        fig = make_subplots(specs=[[{"secondary_y": True}]])
        fig.add_trace(
            go.Scatter(x=labels, y=list(t["sse"]) if len(t) else [], mode="lines+markers", name="weighted SSE"),
            secondary_y=False,
        )
        if len(t) and t["mean_iso18571"].notna().any():
            fig.add_trace(
                go.Scatter(x=labels, y=list(t["mean_iso18571"]), mode="lines+markers", name="mean ISO/TS 18571 rating"),
                secondary_y=True,
            )
        fig.update_yaxes(title_text="weighted SSE [-]", type="log", secondary_y=False)
        fig.update_yaxes(title_text="ISO/TS 18571 rating [-]", range=[0, 1], secondary_y=True)
        fig.update_layout(title=f"Model ladder {self.campaign}".strip(), xaxis_title="step (effect added)")
        return fig

    def __str__(self) -> str:
        lines = [f"Model ladder {self.campaign} ({len(self.steps)} step(s)) - {self.path}"]
        for s in self.steps:
            iso = s.summary.get("mean_iso18571")
            lines.append(
                f"  {s.index}: {s.label:<28s} +{s.effect_added or '-':<22s} SSE {s.summary.get('sse', 0):.4g}"
                + (f"  ISO {iso:.3f}" if iso is not None else "")
            )
        for a in self.attempts:
            lines.append(f"  failed: {a['label']} ({a['error']})")
        return "\n".join(lines)
