"""Which physical effect is missing: score test, refits and a verdict (docs/diagnosis.md)."""

from ..calibrate.candidates import EffectCandidate
from .diagnosis import NO_EFFECT, Diagnosis, Refit, diagnose, refit
from .score_test import CandidateScore, Screen, explain, find_ties, screen
from .signatures import SEPARATIONS, SIGNATURES, separation, signature

__all__ = [
    "NO_EFFECT",
    "SEPARATIONS",
    "SIGNATURES",
    "CandidateScore",
    "Diagnosis",
    "EffectCandidate",
    "Refit",
    "Screen",
    "diagnose",
    "explain",
    "find_ties",
    "refit",
    "screen",
    "separation",
    "signature",
]
