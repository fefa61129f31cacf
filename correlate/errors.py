"""Errors raised for user mistakes.

Every error a user can cause (a malformed file, a wrong unit, an impossible
parameter, a diverging solve) is a :class:`CorrelateError`.  Its message names
the source (file or object), the field (line, key, column or parameter) and
what was expected, so that the CLI can print it without a traceback.
"""

from __future__ import annotations

from pathlib import Path


class CorrelateError(Exception):
    """Base class of every error a user of the workbench can cause.

    Parameters
    ----------
    problem : str
        What is wrong, in one sentence.
    source : str or Path, optional
        The file (or object) the problem was found in.
    field : str, optional
        Where in the source: ``"line 12"``, ``"key 'Sampling interval'"``,
        ``"column 'P1'"``, ``"parameter 'mass'"``.
    expected : str, optional
        What would have been accepted.
    """

    def __init__(
        self, problem: str, *, source: str | Path | None = None, field: str | None = None, expected: str | None = None
    ):
        self.problem = problem
        self.source = None if source is None else str(source)
        self.field = field
        self.expected = expected
        super().__init__(self.message)

    @property
    def message(self) -> str:
        where = ": ".join(p for p in (self.source, self.field) if p)
        text = f"{where}: {self.problem}" if where else self.problem
        if self.expected:
            text += f" (expected {self.expected})"
        return text

    def __str__(self) -> str:
        return self.message

    def to_dict(self) -> dict:
        """Machine-readable form for ``--json`` output."""
        return {
            "error": type(self).__name__,
            "problem": self.problem,
            "source": self.source,
            "field": self.field,
            "expected": self.expected,
            "message": self.message,
        }


class InputError(CorrelateError):
    """A data file cannot be read as the format it claims to be."""


class UnitError(CorrelateError):
    """A unit is unknown or does not fit the physical quantity."""


class SchemaError(CorrelateError):
    """A manifest, configuration or spec file breaks its schema."""


class ParameterError(CorrelateError):
    """A parameter value is impossible or outside its bounds."""


class SolverError(CorrelateError):
    """A simulation diverged, went stiff beyond recovery, or produced NaN."""


class ReductionError(CorrelateError):
    """A reduction step cannot be applied to the data it was given."""


class ComparisonError(CorrelateError):
    """Two runs or channels cannot be compared as asked."""


class CorrelateWarning(UserWarning):
    """A warning about the data that does not stop the work (for example a
    sample rate below the one a filter class calls for)."""
