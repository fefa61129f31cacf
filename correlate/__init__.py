"""correlate: test-analysis correlation and data reduction for airbag impact tests.

The public API:

- :class:`Channel`, :class:`Run`, :class:`Scalar`: one data type for measured
  and simulated data (:mod:`correlate.data`).
- :func:`read` : read any supported lab file into a Run (:mod:`correlate.io`).
- :mod:`correlate.reduce` : filters, zeroing, time zero, integration, features.
- :class:`Campaign` : a folder of runs described by a manifest.
"""

from .data import Channel, Run, Scalar
from .errors import CorrelateError

__version__ = "0.1.0"

__all__ = ["Channel", "CorrelateError", "Run", "Scalar", "__version__"]
