"""Calibration: fit model and configuration parameters to measured runs.

The numerical core (:class:`FitProblem`, :func:`calibrate`, cross-validation,
failure map, ladder) does not depend on any simulator; adapters for
:mod:`correlate.sim` live in :mod:`correlate.calibrate.simulator`.
"""

from .calibration import CalibrationResult, FittedParameter, calibrate, evaluate
from .crossval import CrossValidation, cross_validate
from .failure_map import FailureMap, failure_map
from .ladder import Ladder, LadderStep, ladder_path
from .parameters import FitParameter
from .phases import PHASES, PhaseEvents, find_events
from .problem import FitProblem
from .targets import ChannelTarget, ScalarTarget, estimate_noise, extract_scalar

__all__ = [
    "PHASES",
    "CalibrationResult",
    "ChannelTarget",
    "CrossValidation",
    "FailureMap",
    "FitParameter",
    "FitProblem",
    "FittedParameter",
    "Ladder",
    "LadderStep",
    "PhaseEvents",
    "ScalarTarget",
    "calibrate",
    "cross_validate",
    "estimate_noise",
    "evaluate",
    "extract_scalar",
    "failure_map",
    "find_events",
    "ladder_path",
]
