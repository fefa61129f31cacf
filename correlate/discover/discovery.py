"""The result of a discovery: the terms found in each balance, in numbers and in words.

:func:`discover` reconstructs every run (:func:`correlate.discover.balances.reconstruct`),
builds the balances, fits each (:func:`correlate.discover.regression.fit_balance`)
and returns a :class:`Discovery`.  When no balance has a significant sparse fit
its verdict says so: the missing physics, if any, is not expressible in the
library of terms (or is below the noise).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from .balances import Balance, Trajectory, balances
from .regression import Fit, fit_balance, required_gain
from .terms import SYMBOLS, Term

#: a kept term carrying less than this share of its balance's fitted term is reported as minor
MINOR_SHARE = 0.10
#: held-out share of the residual a significant fit must explain for the verdict "found" (else "partial")
FOUND_SHARE = 0.5


@dataclasses.dataclass
class FoundTerm:
    """One term of a significant fit.

    Attributes
    ----------
    term : Term
    coefficient : float
        In :attr:`unit`.
    uncertainty : float
        Standard uncertainty: the larger of the least-squares one (scaled by the reduced chi-square)
        and the leave-one-run-out jackknife (the spread across runs).
    unit : str
        Unit of the coefficient.
    share : float
        Share of the fitted correction this term carries (its squared weighted contribution over the
        sum of all kept terms').
    """

    term: Term
    coefficient: float
    uncertainty: float
    unit: str
    share: float

    def to_dict(self) -> dict:
        return {
            "kind": self.term.kind,
            "expression": self.term.text,
            "source": self.term.source,
            "coefficient": self.coefficient,
            "uncertainty": self.uncertainty,
            "unit": self.unit,
            "share": self.share,
        }


@dataclasses.dataclass
class BalanceResult:
    """The fit of one balance and what it means."""

    balance: Balance
    fit: Fit
    found: list

    @property
    def significant(self) -> bool:
        return self.fit.significant

    def series(self) -> dict:
        """Run id -> ``{"t", "residual", "fitted"}``: the pointwise residual of the balance [N] or [W]
        and the sum of the terms found along the run (for plots; the energy residual there is the
        differentiated pressure, noisier than the weak form the fit used)."""
        coef = np.zeros(len(self.balance.terms))
        for f in self.found:
            coef[self.balance.terms.index(f.term)] = f.coefficient
        return {
            rid: {"t": t, "residual": r, "fitted": theta @ coef} for rid, (t, r, theta) in self.balance.strong.items()
        }

    def reading(self) -> str:
        """The physical reading of the fit, in words."""
        b = self.balance
        if not self.significant:
            return f"{b.name}: nothing beyond the noise across runs"
        parts = [reading_of(f, b) for f in self.found if f.share >= MINOR_SHARE]
        return f"{b.name}: " + "; ".join(parts)

    def to_dict(self) -> dict:
        f = self.fit
        return {
            "balance": self.balance.name,
            "kind": self.balance.kind,
            "unit": self.balance.unit,
            "significant": self.significant,
            "terms": [t.to_dict() for t in self.found],
            "share_explained": f.share,
            "share_explained_held_out": f.cv_share,
            "chi2_held_out": f.cv_chi2,
            "chi2_held_out_without": f.cv_null,
            "gain_required": required_gain(f.cv_null, max(len(f.support), 1), f.n),
            "runs": {r: {"chi2": m, "chi2_without": z} for r, (m, z) in f.cv_runs.items()},
            "threshold": f.threshold,
            "n": f.n,
            "library_size": len(self.balance.terms),
            "reading": self.reading(),
        }


def _has(term: Term, *names: str) -> bool:
    return all(n in term.free_symbols for n in names)


def reading_of(found: FoundTerm, balance: Balance) -> str:
    """One kept term in words: its formula with coefficient and a physical reading where one is known."""
    t, c = found.term, found.coefficient
    num = f"{c:.3g} ± {found.uncertainty:.2g} {found.unit}"
    if t.kind == "force":
        what = "extra" if c > 0 else "missing"
        text = f"{what} contact force proportional to {_words(t)} ({num})"
        if _has(t, "dp", "A") and any(s in t.free_symbols for s in ("h", "hdot")):
            text += ": the contact patch is larger than the spherical cap and the excess grows with penetration"
        elif _has(t, "dp", "A") and len(t.free_symbols) == 2:
            text += ": the pressure acts on a contact patch larger than the cap by a constant factor"
        elif t.free_symbols == ["A", "hdot"] or t.free_symbols == ["hdot"]:
            text += ": a viscous force of the skin in contact (the library's structural_damping c_skin form)"
        return text
    if t.kind == "heat":
        if t.text == "A_wall*dT":
            direction = "loss to" if c < 0 else "gain from"
            return (
                f"heat {direction} the wall proportional to A_wall (T - T_amb), h = {abs(c):.3g} ± "
                f"{found.uncertainty:.2g} W/m^2/K (the library's heat_loss form)"
            )
        text = f"heat flow into the gas proportional to {_words(t)} ({num})"
        if c < 0 and {"dT", "u"} <= set(t.free_symbols):
            text += ": a heat loss whose coefficient grows with the gas speed (forced convection)"
        return text
    form = "a gas outflow (leak)" if c > 0 else "a gas inflow"
    text = f"{form} proportional to {_words(t)} ({num})"
    if t.text == "sqrt(2)*A_wall*sqrt(rho)*sqrt(Abs(dp))*sign(dp)":
        text += ": a Bernoulli leak through the fabric (the library's porosity_leak form)"
    elif t.text == "A_wall*dp*rho":
        text += ": a laminar (Darcy) leak through the fabric"
    return text


def _words(t: Term) -> str:
    names = SYMBOLS[t.balance]
    syms = ", ".join(f"{s} = {names[s][1]}" for s in t.free_symbols)
    return f"{t.text} [{syms}]"


@dataclasses.dataclass
class Discovery:
    """What a discovery found (or that it found nothing).

    Attributes
    ----------
    campaign : str
    model : str
        Name of the model the residuals are taken against.
    runs : list of str
        The runs cross-validated against each other.
    balances : list of BalanceResult
    """

    campaign: str
    model: str
    runs: list
    balances: list
    trajectories: list = dataclasses.field(default_factory=list, repr=False)

    @property
    def found(self) -> list[tuple[BalanceResult, FoundTerm]]:
        """Every kept term of every significant balance."""
        return [(b, f) for b in self.balances if b.significant for f in b.found]

    @property
    def verdict(self) -> str:
        """``"found"`` (a significant fit explaining at least half of its held-out residual),
        ``"partial"`` (significant, explaining less) or ``"not_in_library"``."""
        sig = [b for b in self.balances if b.significant]
        if not sig:
            return "not_in_library"
        return "found" if any(b.fit.cv_share >= FOUND_SHARE for b in sig) else "partial"

    @property
    def summary(self) -> str:
        v = self.verdict
        if v == "found":
            return "; ".join(b.reading() for b in self.balances if b.significant)
        if v == "partial":
            parts = [
                f"{b.reading()} explains only {100 * b.fit.cv_share:.0f} % of the held-out residual"
                for b in self.balances
                if b.significant
            ]
            return (
                "; ".join(parts) + ": most of what the model lacks is not expressible in the library of terms "
                "(the terms found may be a stand-in for it; extend the library with --term)"
            )
        return (
            "no sparse combination of the library's terms explains the residual of any balance better than "
            "noise across runs: what the model lacks, if anything, is not expressible in the library of terms"
        )

    def to_dict(self) -> dict:
        return {
            "campaign": self.campaign,
            "model": self.model,
            "runs": list(self.runs),
            "verdict": self.verdict,
            "summary": self.summary,
            "balances": [b.to_dict() for b in self.balances],
        }

    def __str__(self) -> str:
        lines = [f"discovery on {self.campaign} (model {self.model}, runs {', '.join(self.runs)}): {self.verdict}"]
        for b in self.balances:
            d = b.to_dict()
            shares = (
                f"explains {100 * d['share_explained']:.0f} % in sample, "
                f"{100 * d['share_explained_held_out']:.0f} % held out; "
                if b.significant
                else ""
            )
            lines.append(f"- {b.reading()}  [{shares}{d['library_size']} terms tried]")
            for f in b.found:
                lines.append(
                    f"    {f.term.kind}: {f.coefficient:+.4g} ± {f.uncertainty:.2g} {f.unit} x {f.term.text}"
                    f"  (share {100 * f.share:.0f} %)"
                )
        if self.verdict != "found":
            lines.append(self.summary)
        return "\n".join(lines)


def _found_terms(balance: Balance, fit: Fit) -> list[FoundTerm]:
    if not fit.support:
        return []
    w = 1.0 / balance.sigma
    contrib = np.array([np.sum((balance.theta[:, j] * fit.coefficients[j] * w) ** 2) for j in fit.support])
    total = float(contrib.sum()) or 1.0
    out = []
    for k, j in enumerate(fit.support):
        term = balance.terms[j]
        unc = max(math.sqrt(max(fit.covariance[k, k], 0.0)), float(fit.jackknife[k]))
        out.append(FoundTerm(term, float(fit.coefficients[j]), unc, term.coefficient_unit(), float(contrib[k] / total)))
    return sorted(out, key=lambda f: -f.share)


def discover(
    trajectories: Sequence[Trajectory], terms: Sequence[Term], *, campaign: str = "runs", model: str = "model"
) -> Discovery:
    """Fit every balance of the reconstructed runs on the candidate terms.

    Raises
    ------
    InputError
        Fewer than two runs: a term found in one run cannot be told from a fit to that run.
    """
    if len(trajectories) < 2:
        raise InputError(
            f"discovery needs at least two runs to cross-validate, {campaign!r} gives {len(trajectories)}",
            source=campaign,
            field="runs",
            expected="two or more runs with role 'fit'",
        )
    results = []
    for bal in balances(trajectories, terms):
        fit = fit_balance(bal)
        results.append(BalanceResult(bal, fit, _found_terms(bal, fit) if fit.significant else []))
    return Discovery(campaign, model, [t.run_id for t in trajectories], results, list(trajectories))
