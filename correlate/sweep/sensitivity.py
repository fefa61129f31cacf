"""Global sensitivity of a sweep output to its varied inputs, through SALib.

- :func:`sobol`: first-order (S1) and total (ST) Sobol indices, from a sweep
  sampled with ``method = "sobol"`` (Saltelli's scheme; Jansen/Saltelli
  estimators as :func:`SALib.analyze.sobol.analyze` implements them), with
  bootstrap confidence intervals.  S1 is the share of the output variance an
  input explains alone, ST the share it takes part in, interactions included.
- :func:`morris`: Morris elementary effects (mu*, sigma) from a sweep sampled
  with ``method = "morris"``: a cheap screening (D + 1 runs per trajectory).
  The effects are per unit of the input's quantile range (the unit-hypercube
  coordinate the sampler drew), so inputs in different units compare.
- :func:`given_data`: RBD-FAST first-order indices and the moment-independent
  PAWN index from any random design (Monte Carlo, Latin hypercube), when no
  dedicated design was run.

Each needs the output of every sample it uses: Sobol and Morris estimators are
built on the exact structure of their design, so a failed or missing sample
stops them with a clear error (run the missing samples, or drop the failing
input range); the given-data estimators just use the successful samples.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import ReductionError
from .execute import OK


def _output_values(result, output: str, *, complete: bool) -> tuple[np.ndarray, np.ndarray]:
    frame = result.frame
    if output not in frame.columns:
        raise ReductionError(
            f"the sweep has no output {output!r}",
            source=str(result.path),
            field=f"output '{output}'",
            expected="one of " + ", ".join(result.outputs),
        )
    ok = (frame["status"] == OK).to_numpy()
    y = pd.to_numeric(frame[output], errors="coerce").to_numpy(dtype=float)
    ok = ok & np.isfinite(y)
    ids = frame["sample_id"].to_numpy()
    if complete:
        n = len(result.design)
        if len(frame) != n or not ok.all():
            bad = sorted(set(range(n)) - set(ids[ok].tolist()))
            raise ReductionError(
                f"{len(bad)} of {n} samples have no value of {output!r} (first: {bad[:5]}); "
                "this analysis needs every sample of its design",
                source=str(result.path),
                field=f"output '{output}'",
                expected="a complete sweep (resume it, or see the failed samples' errors)",
            )
        return ids, y
    return ids[ok], y[ok]


def _need_method(result, method: str, fn: str):
    if result.design.method != method:
        raise ReductionError(
            f"{fn} needs a sweep sampled with method = {method!r}, this one used {result.design.method!r}",
            source=str(result.path),
            field="key sweep.method",
            expected=f"method = {method!r}" + (" (or given_data() for a random design)" if method == "sobol" else ""),
        )


def sobol(
    result, output: str, *, conf_level: float = 0.95, num_resamples: int = 200, seed: int | None = None
) -> pd.DataFrame:
    """Sobol indices of ``output`` to each varied input.

    Returns
    -------
    pandas.DataFrame
        Index: input names; columns ``S1``, ``S1_conf``, ``ST``, ``ST_conf``
        (half-widths of the ``conf_level`` bootstrap intervals).  With
        ``sobol.second_order = true`` in the spec, the second-order indices
        are in ``frame.attrs["S2"]`` (a DataFrame).
    """
    from SALib.analyze import sobol as sa_sobol

    _need_method(result, "sobol", "a Sobol analysis")
    _, y = _output_values(result, output, complete=True)
    d = result.design
    second = result.spec.sweep.sobol.second_order
    if np.ptp(y) == 0:
        raise ReductionError(
            f"output {output!r} is the same in every sample: no variance to apportion",
            source=str(result.path),
            field=f"output '{output}'",
        )
    res = sa_sobol.analyze(
        d.problem(),
        y,
        calc_second_order=second,
        num_resamples=num_resamples,
        conf_level=conf_level,
        print_to_console=False,
        seed=result.spec.sweep.seed if seed is None else seed,
    )
    frame = pd.DataFrame(
        {"S1": res["S1"], "S1_conf": res["S1_conf"], "ST": res["ST"], "ST_conf": res["ST_conf"]},
        index=pd.Index(d.random_names, name="input"),
    )
    if second:
        frame.attrs["S2"] = pd.DataFrame(res["S2"], index=d.random_names, columns=d.random_names)
    frame.attrs.update(output=output, method="sobol", samples=len(y))
    return frame


def morris(
    result, output: str, *, conf_level: float = 0.95, num_resamples: int = 200, seed: int | None = None
) -> pd.DataFrame:
    """Morris screening measures of ``output``.

    Returns
    -------
    pandas.DataFrame
        Index: input names; columns ``mu``, ``mu_star``, ``sigma``,
        ``mu_star_conf`` (output units per unit of quantile range).
    """
    from SALib.analyze import morris as sa_morris

    _need_method(result, "morris", "a Morris analysis")
    _, y = _output_values(result, output, complete=True)
    d = result.design
    res = sa_morris.analyze(
        d.problem(),
        d.unit,
        y,
        num_resamples=num_resamples,
        conf_level=conf_level,
        print_to_console=False,
        num_levels=result.spec.sweep.morris.levels,
        seed=result.spec.sweep.seed if seed is None else seed,
    )
    frame = pd.DataFrame(
        {
            "mu": np.asarray(res["mu"]),
            "mu_star": np.asarray(res["mu_star"]),
            "sigma": np.asarray(res["sigma"]),
            "mu_star_conf": np.asarray(res["mu_star_conf"]),
        },
        index=pd.Index(d.random_names, name="input"),
    )
    frame.attrs.update(output=output, method="morris", samples=len(y))
    return frame


def given_data(
    result, output: str, *, conf_level: float = 0.95, num_resamples: int = 100, seed: int | None = None
) -> pd.DataFrame:
    """Sensitivity from any random design (Monte Carlo, Latin hypercube).

    Two given-data estimators that need no dedicated design, on the successful
    samples: the first-order index ``S1`` by RBD-FAST (Tarantola et al. 2006,
    Plischke 2010; :func:`SALib.analyze.rbd_fast.analyze`) with its bootstrap
    interval ``S1_conf``, and the moment-independent PAWN index (Pianosi and
    Wagener 2015; :func:`SALib.analyze.pawn.analyze`): the median ``pawn``
    over conditioning slices of the Kolmogorov-Smirnov distance between the
    output's conditional and unconditional distributions, which also sees
    inputs that act through interactions or the tails.

    Returns a DataFrame indexed by input with ``S1``, ``S1_conf``, ``pawn``,
    ``pawn_max``.
    """
    from SALib.analyze import pawn, rbd_fast

    d = result.design
    if d.method not in ("monte-carlo", "latin-hypercube"):
        raise ReductionError(
            f"given-data sensitivity needs a random design, this sweep used {d.method!r}",
            source=str(result.path),
            field="key sweep.method",
            expected="monte-carlo or latin-hypercube (or sobol()/morris() for their designs)",
        )
    ids, y = _output_values(result, output, complete=False)
    names = d.random_names
    x = d.frame.set_index("sample_id").loc[ids, names]
    if any(x[c].dtype == object for c in names):
        raise ReductionError(
            "given-data sensitivity needs numeric inputs",
            source=str(result.path),
            expected="no choice of names among the inputs",
        )
    if len(y) < 50:
        raise ReductionError(
            f"only {len(y)} successful samples of {output!r}",
            source=str(result.path),
            expected="at least 50 for given-data sensitivity",
        )
    problem = {
        "num_vars": len(names),
        "names": names,
        "bounds": [[float(x[c].min()), float(x[c].max())] for c in names],
    }
    xa = x.to_numpy(dtype=float)
    seed = result.spec.sweep.seed if seed is None else seed
    r = rbd_fast.analyze(
        problem, xa, y, num_resamples=num_resamples, conf_level=conf_level, print_to_console=False, seed=seed
    )
    pw = pawn.analyze(problem, xa, y, S=10, print_to_console=False, seed=seed)
    frame = pd.DataFrame(
        {
            "S1": np.asarray(r["S1"], float),
            "S1_conf": np.asarray(r["S1_conf"], float),
            "pawn": np.asarray(pw["median"], float),
            "pawn_max": np.asarray(pw["maximum"], float),
        },
        index=pd.Index(names, name="input"),
    )
    frame.attrs.update(output=output, method="rbd-fast", samples=len(y))
    return frame


def sensitivity(result, output: str, **kw) -> pd.DataFrame:
    """The analysis that fits the sweep's design: Sobol, Morris or given-data (RBD-FAST, PAWN)."""
    method = result.design.method
    if method == "sobol":
        return sobol(result, output, **kw)
    if method == "morris":
        return morris(result, output, **kw)
    if method in ("monte-carlo", "latin-hypercube"):
        return given_data(result, output, **kw)
    raise ReductionError(
        f"no global sensitivity analysis for a {method!r} design",
        source=str(result.path),
        field="key sweep.method",
        expected="sobol, morris, monte-carlo or latin-hypercube",
    )
