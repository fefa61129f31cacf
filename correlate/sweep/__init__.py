"""Sweeps, global sensitivity and Monte Carlo landing envelopes.

A sweep runs thousands of simulations of one configuration with varied inputs
(impact velocity, angle, spin, inflation pressure, friction, rock fields ...),
on one machine or on a Dask cluster, keeps a few outputs of each, and writes
them incrementally so that an interrupted sweep resumes where it stopped.

- :func:`load_spec` / :class:`SweepSpec`: the TOML spec (docs/sweeps.md).
- :func:`build_design`: the samples (inputs and per-sample seeds).
- :func:`run_sweep`: run or resume; :func:`load_sweep`: open stored results.
- :class:`SerialExecutor`, :class:`DaskExecutor`: where batches run.
- :mod:`.sensitivity`: Sobol, Morris and given-data (RBD-FAST, PAWN) indices through SALib.
- :mod:`.envelope`: probability of exceedance and plotly figures.
- :mod:`.tasks`: the simulator adapter and synthetic tasks.
"""

from .design import Design, build_design, sample_seed
from .engine import Progress, SweepResult, TextProgress, format_progress, load_sweep, run_sweep
from .envelope import exceedance, exceedance_figure, probability_of_exceeding, scatter_matrix_figure, sensitivity_figure
from .execute import DaskExecutor, SerialExecutor, run_batch
from .sensitivity import given_data, morris, sensitivity, sobol
from .spec import SweepSpec, load_spec, parse_spec
from .tasks import Ishigami, SimulatorTask, SyntheticDrop, VentedBagDrop

__all__ = [
    "DaskExecutor",
    "Design",
    "Ishigami",
    "Progress",
    "SerialExecutor",
    "SimulatorTask",
    "SweepResult",
    "SweepSpec",
    "SyntheticDrop",
    "TextProgress",
    "VentedBagDrop",
    "build_design",
    "exceedance",
    "exceedance_figure",
    "format_progress",
    "given_data",
    "load_spec",
    "load_sweep",
    "morris",
    "parse_spec",
    "probability_of_exceeding",
    "run_batch",
    "run_sweep",
    "sample_seed",
    "scatter_matrix_figure",
    "sensitivity",
    "sensitivity_figure",
    "sobol",
]
