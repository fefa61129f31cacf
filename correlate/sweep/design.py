"""The design of a sweep: which input values every sample runs with, and its seed.

Sampling methods draw unit-hypercube points; each varied input maps its unit
coordinate to a value through its inverse CDF (see :mod:`.distributions`).

``monte-carlo``
    Independent uniform points from a seeded numpy generator.
``latin-hypercube``
    :class:`scipy.stats.qmc.LatinHypercube` (one point in each of ``samples``
    equal-probability strata of every input).
``sobol``
    Saltelli's extension of the Sobol sequence (:func:`SALib.sample.sobol.sample`):
    ``samples * (D + 2)`` runs, or ``samples * (2 D + 2)`` with second-order
    indices, for D inputs; analysed by :func:`correlate.sweep.sensitivity.sobol`.
``morris``
    ``samples`` one-at-a-time trajectories on a ``levels``-level grid
    (:func:`SALib.sample.morris.sample`): ``samples * (D + 1)`` runs.
``grid``
    The full factorial of the grid inputs, each point repeated ``samples`` times.

Grid inputs combined with a random method give a nested design: every grid
point is run with the same ``samples`` random points (common random numbers,
so differences between grid points are not blurred by sampling noise).

Every sample has an integer id (its index in the design) and a seed derived
from the master seed and the id alone (``numpy.random.SeedSequence(seed,
spawn_key=(0, id))``), so a sample's result does not depend on which worker
runs it, on the batch it is in, or on the order batches finish.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pandas as pd

from ..errors import ParameterError
from .distributions import Grid
from .spec import SweepSpec

#: Spawn keys of the master seed's streams.
_SAMPLE_STREAM = 0
_DESIGN_STREAM = 1

#: A design larger than this is refused (a typing slip in ``samples``).
MAX_SAMPLES = 10_000_000


def sample_seed(master: int, sample_id: int) -> int:
    """The seed of one sample (a non-negative 63-bit integer)."""
    ss = np.random.SeedSequence(int(master), spawn_key=(_SAMPLE_STREAM, int(sample_id)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def sample_seeds(master: int, n: int) -> np.ndarray:
    """Seeds of samples 0 .. n-1 (int64)."""
    return np.fromiter((sample_seed(master, i) for i in range(n)), dtype=np.int64, count=n)


@dataclasses.dataclass
class Design:
    """The samples of a sweep.

    Attributes
    ----------
    frame : pandas.DataFrame
        ``sample_id``, ``seed`` and one column per varied input, in SI units.
    unit : numpy.ndarray
        Unit-hypercube coordinates (n, D) of the random (non-grid) inputs,
        as the sampler drew them (the Morris analysis works on these).
    random_names, grid_names : list of str
        Varied inputs drawn by the sampler and crossed as grids.
    units : dict
        The unit the spec gave for each input (values are converted to SI).
    method : str
    """

    frame: pd.DataFrame
    unit: np.ndarray
    random_names: list[str]
    grid_names: list[str]
    units: dict[str, str | None]
    method: str
    spec: SweepSpec

    @property
    def names(self) -> list[str]:
        return self.random_names + self.grid_names

    def __len__(self) -> int:
        return len(self.frame)

    def problem(self) -> dict:
        """The SALib problem over the unit hypercube of the random inputs."""
        return {
            "num_vars": len(self.random_names),
            "names": list(self.random_names),
            "bounds": [[0.0, 1.0]] * len(self.random_names),
        }

    def unit_frame(self) -> pd.DataFrame:
        """The unit coordinates as columns ``u:<name>`` with ``sample_id``."""
        cols = {f"u:{n}": self.unit[:, j] for j, n in enumerate(self.random_names)}
        return pd.DataFrame({"sample_id": self.frame["sample_id"].to_numpy(), **cols})

    def inputs(self, i: int) -> dict:
        """The input values of sample ``i`` (SI units; plain Python numbers)."""
        row = self.frame.iloc[i]
        return {n: (row[n].item() if hasattr(row[n], "item") else row[n]) for n in self.names}


def _to_si(values: np.ndarray, unit: str | None) -> np.ndarray:
    if unit is None or values.dtype == object:
        return values
    from ..units import to_si

    return to_si(values, unit)[0]


def _unit_points(spec: SweepSpec, d: int, names: list[str]) -> np.ndarray:
    s = spec.sweep
    rng = np.random.default_rng(np.random.SeedSequence(s.seed, spawn_key=(_DESIGN_STREAM,)))
    if s.method in ("monte-carlo", "grid"):
        return rng.random((s.samples, d))
    if s.method == "latin-hypercube":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=d, seed=rng).random(s.samples)
    problem = {"num_vars": d, "names": names, "bounds": [[0.0, 1.0]] * d}
    if s.method == "sobol":
        import warnings

        from SALib.sample import sobol

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SALib's advice on N; the spec already checked it
            return sobol.sample(problem, s.samples, calc_second_order=s.sobol.second_order, seed=s.seed)
    if s.method == "morris":
        from SALib.sample import morris

        return morris.sample(problem, s.samples, num_levels=s.morris.levels, seed=s.seed)
    raise ParameterError(f"unknown sampling method {s.method!r}")  # pragma: no cover - the spec checks it


def build_design(spec: SweepSpec) -> Design:
    """The full design of a spec (deterministic in the spec and its seed)."""
    s = spec.sweep
    varied = spec.varied()
    grid_names = [k for k, v in varied.items() if isinstance(v, Grid)]
    random_names = [k for k in varied if k not in grid_names]
    d = len(random_names)
    n_random = {
        "sobol": s.samples * ((2 * d + 2) if s.sobol.second_order else (d + 2)),
        "morris": s.samples * (d + 1),
    }.get(s.method, s.samples)
    n_grid = int(np.prod([len(varied[g].points()) for g in grid_names])) if grid_names else 1
    total = n_random * n_grid
    if total > MAX_SAMPLES:
        raise ParameterError(
            f"the design has {total} samples",
            source=spec.source,
            field="key sweep.samples",
            expected=f"at most {MAX_SAMPLES}",
        )
    u = _unit_points(spec, d, random_names) if d else np.zeros((n_random, 0))
    if s.method == "morris":
        # Morris levels include the quantiles 0 and 1: an unbounded distribution
        # is cut at the tail quantiles instead of going to infinity
        tail = s.morris.tail
        u_values = u.copy()
        for j, name in enumerate(random_names):
            if not varied[name].bounded:
                u_values[:, j] = tail + (1.0 - 2.0 * tail) * u[:, j]
    else:
        u_values = u
    columns: dict[str, np.ndarray] = {}
    for j, name in enumerate(random_names):
        dist = varied[name]
        columns[name] = np.tile(_to_si(dist.ppf(u_values[:, j]), dist.unit), n_grid)
    if grid_names:
        points = [_to_si(varied[g].points(), varied[g].unit) for g in grid_names]
        combos = list(itertools.product(*[range(len(p)) for p in points]))
        for k, g in enumerate(grid_names):
            idx = np.repeat([c[k] for c in combos], n_random)
            columns[g] = points[k][idx]
    frame = pd.DataFrame(
        {"sample_id": np.arange(total, dtype=np.int64), "seed": sample_seeds(s.seed, total), **columns}
    )
    return Design(
        frame=frame,
        unit=np.tile(u, (n_grid, 1)),
        random_names=random_names,
        grid_names=grid_names,
        units={k: v.unit for k, v in varied.items()},
        method=s.method,
        spec=spec,
    )
