"""The metrics layer: time-history scores, test-analysis tables, validation uncertainty.

- :func:`score_channels`, :func:`score_pair` -> :class:`ChannelScores`: ISO/TS 18571,
  CORA, Sprague-Geers, Geers 1984, Russell, NRMSE, peak shift of one curve pair
  (:mod:`~correlate.metrics.scores`; the parts live in ``iso18571``, ``cora``,
  ``geers``, ``pointwise``, with ``dtw`` and ``shift`` as their kernels).
- :func:`detect_phases`, :func:`score_phases`: the same scores per impact phase.
- :func:`compare` -> :class:`Comparison`: the paper's Tables 1-4 for a measured
  and a simulated run, with tolerances and ASME V&V 20 uncertainty.
- :func:`score_matrix`: (run, channel, phase) x metric DataFrame of a campaign.

Definitions and every choice the standards leave open: docs/metrics.md.
"""

from . import cora, iso18571  # the modules (their rating functions share the names)
from .comparison import Comparison, ComparisonRow, Tolerance, compare
from .cora import CORAParameters
from .geers import geers_1984, russell, sprague_geers
from .iso18571 import ISOParameters, grade
from .matrix import score_matrix
from .phases import PHASES, Phases, detect_phases, score_phases
from .scores import ALL_METRICS, GROUPS, ChannelScores, metric_keys, score_channels, score_pair
from .timebase import Aligned, align

__all__ = [
    "ALL_METRICS",
    "GROUPS",
    "PHASES",
    "Aligned",
    "CORAParameters",
    "ChannelScores",
    "Comparison",
    "ComparisonRow",
    "ISOParameters",
    "Phases",
    "Tolerance",
    "align",
    "compare",
    "cora",
    "detect_phases",
    "geers_1984",
    "grade",
    "iso18571",
    "metric_keys",
    "russell",
    "score_channels",
    "score_matrix",
    "score_pair",
    "score_phases",
    "sprague_geers",
]
