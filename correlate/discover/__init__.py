"""Discover the term a model lacks from the data, and make it an effect.

- :mod:`.terms`: the library of candidate terms (from the configuration; user terms parsed safely);
- :mod:`.balances`: the state reconstructed from the measurements and the calibrated model, the
  residual of each balance (force on the impact body, energy of each chamber) in weak form, with
  its uncertainty;
- :mod:`.regression`: sparse regression (PySINDy STLSQ), the threshold by leave-one-run-out
  cross-validation, coefficients with uncertainties;
- :mod:`.discovery`: the result (:class:`Discovery`): terms, coefficients, shares, the physical
  reading, or "not expressible in the library of terms";
- :mod:`.effect`: a discovered term as a user effect (generated numba hooks, parameters with units,
  bounds and the off value 0).

:meth:`correlate.study.Study.discover` and :meth:`correlate.study.Study.add_discovered` run these
on a campaign; docs/discovery.md explains the method.
"""

from .balances import Balance, Trajectory, reconstruct
from .discovery import BalanceResult, Discovery, FoundTerm, discover
from .effect import effect_from_spec, spec_of
from .terms import Term, default_library, library, parse_term

__all__ = [
    "Balance",
    "BalanceResult",
    "Discovery",
    "FoundTerm",
    "Term",
    "Trajectory",
    "default_library",
    "discover",
    "effect_from_spec",
    "library",
    "parse_term",
    "reconstruct",
    "spec_of",
]
