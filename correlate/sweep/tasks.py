"""Tasks a sweep runs: the simulator adapter and synthetic test functions.

A task is any picklable callable ``task(inputs, seed)`` where ``inputs`` maps
input names to values (SI units) and ``seed`` is the sample's seed.  It returns
either a :class:`~correlate.data.Run` (reduced to the spec's outputs on the
worker) or a dict of output columns.  The sweep engine knows nothing else about
tasks; only :class:`SimulatorTask` knows the simulator.
"""

from __future__ import annotations

import importlib
import inspect
import math
from typing import Any, ClassVar

import numpy as np

from ..data import Channel, Run
from ..errors import CorrelateError, ParameterError, SchemaError, SolverError

#: Key of ``Run.meta`` whose dict is added to a sample's result columns.
EXTRA_KEY = "sweep_extra"


class SimulatorTask:
    """Simulate one configuration with the sample's inputs as overrides.

    The configuration is prepared once per worker process (:func:`correlate.sim.prepare`:
    parsed, validated and assembled with the model and the fixed overrides); every sample
    is then a run of that prepared simulator with the sample's inputs as its overrides, and
    a batch of samples is one :meth:`~correlate.sim.PreparedSimulator.run_many`.

    Parameters
    ----------
    configuration : str
        Preset name or configuration file.
    model : str, optional
        Model name (``correlate.sim.Model.named``).
    effects : list, optional
        Effects to add to the model (names or tables).
    overrides : dict, optional
        Fixed overrides applied to every sample (flat parameter names, SI).
    rocks : RockField, optional
        Draw a rock field per sample and pass it as its override (default
        ``config.surfaces.ground.rocks``).
    options : dict, optional
        Keyword arguments of ``PreparedSimulator.run`` (``t_end``, ``sample_rate``, ``run_id``).
    """

    def __init__(
        self,
        configuration: str,
        model: str | None = None,
        effects=(),
        overrides=None,
        rocks=None,
        options: dict | None = None,
    ):
        self.configuration = configuration
        self.model = model
        self.effects = list(effects or ())
        self.overrides = dict(overrides or {})
        self.rocks = rocks
        self.options = dict(options or {})
        self._model_obj = None
        self._prepared = None

    def __getstate__(self):
        state = dict(self.__dict__)
        # built again on the worker, once per process
        state["_model_obj"] = state["_prepared"] = None
        return state

    @staticmethod
    def _sim():
        """The simulator module (a seam: tests give a stand-in that records its calls)."""
        from .. import sim

        return sim

    def _model(self, sim):
        if self._model_obj is None and (self.model is not None or self.effects):
            model = sim.Model.named(self.model) if self.model is not None else sim.Model()
            for eff in self.effects:
                if isinstance(eff, str):
                    name, params = eff, {}
                else:
                    params = dict(eff)
                    name = params.pop("name", None)
                    if name is None:
                        raise SchemaError(
                            "an effect table needs a name",
                            field="key sweep.effects",
                            expected='{name = "heat_loss", h = 12.0}',
                        )
                model = model.with_effect(name, **params)
            self._model_obj = model
        return self._model_obj

    def prepared(self):
        """The prepared simulator of this task in this process (configuration, model, fixed overrides)."""
        if self._prepared is None:
            sim = self._sim()
            self._prepared = sim.prepare(self.configuration, self._model(sim), self.overrides)
        return self._prepared

    def check(self) -> None:
        """Fail early, in the calling process, when the simulator cannot run this task at all
        (unknown model or effect, a configuration or fixed override that does not validate)."""
        self.prepared()

    def sample_overrides(self, inputs: dict[str, Any], seed: int) -> tuple[dict[str, Any], dict[str, float]]:
        """(the sample's overrides, the rock-field summary columns)."""
        overrides = {k: v for k, v in inputs.items() if not k.startswith("rocks.")}
        extra: dict[str, float] = {}
        if self.rocks is not None:
            from .rocks import summarize

            rocks = self.rocks.generate(seed, {k: v for k, v in inputs.items() if k.startswith("rocks.")})
            overrides[self.rocks.override] = rocks
            extra = summarize(rocks)
        return overrides, extra

    @staticmethod
    def _finish(run, extra) -> Run:
        if not isinstance(run, Run):
            raise SolverError(f"the simulator returned {type(run).__name__}, not a Run", source="correlate.sim")
        if extra:
            run.meta[EXTRA_KEY] = {**run.meta.get(EXTRA_KEY, {}), **extra}
        return run

    def __call__(self, inputs: dict[str, Any], seed: int) -> Run:
        overrides, extra = self.sample_overrides(inputs, seed)
        return self._finish(self.prepared().run(overrides, **self.options), extra)

    def batch(self, samples: list[tuple[dict[str, Any], int]]) -> list:
        """Run a batch of (inputs, seed) samples in parallel threads; a Run or the exception per sample.

        A batch with a failing sample is run again one sample at a time, so that only that
        sample fails.
        """
        prepared = [self.sample_overrides(inputs, seed) for inputs, seed in samples]
        try:
            runs = self.prepared().run_many([ov for ov, _ in prepared], **self.options)
            return [self._finish(run, extra) for run, (_, extra) in zip(runs, prepared)]
        except CorrelateError:
            out = []
            for inputs, seed in samples:
                try:
                    out.append(self(dict(inputs), int(seed)))
                except Exception as exc:  # noqa: BLE001  recorded per sample by run_batch
                    out.append(exc)
            return out

    def __repr__(self) -> str:
        return f"SimulatorTask({self.configuration!r}, model={self.model!r})"


def load_task(path: str, kwargs: dict | None = None, source=None):
    """The task named ``"package.module:callable"``, called with ``kwargs`` if it is a class.

    Raises
    ------
    SchemaError
        When the module or attribute cannot be found.
    """
    module_name, _, attr = path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise SchemaError(
            f"cannot import the task module {module_name!r} ({exc})",
            source=source,
            field="key sweep.task",
            expected="an importable 'package.module:callable'",
        ) from None
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise SchemaError(
                f"module {module_name!r} has no {attr!r}",
                source=source,
                field="key sweep.task",
                expected="an importable 'package.module:callable'",
            )
        obj = getattr(obj, part)
    if inspect.isclass(obj):
        try:
            return obj(**(kwargs or {}))
        except TypeError as exc:
            raise SchemaError(
                f"the task {path!r} does not take these arguments: {exc}", source=source, field="key task"
            ) from None
    if kwargs:
        import functools

        return functools.partial(obj, **kwargs)
    return obj


# --- synthetic tasks ---------------------------------------------------------


class Ishigami:
    """The Ishigami function, a standard test of global sensitivity analysis.

    ``y = sin x1 + a sin^2 x2 + b x3^4 sin x1`` with ``x_i`` uniform on
    [-pi, pi] (Ishigami and Homma 1990).  Its Sobol indices are known in closed
    form (:meth:`indices`).  The seed is not used: the function is deterministic.
    """

    def __init__(self, a: float = 7.0, b: float = 0.1):
        self.a, self.b = float(a), float(b)

    def __call__(self, inputs, seed) -> dict[str, float]:
        x1, x2, x3 = inputs["x1"], inputs["x2"], inputs["x3"]
        return {"y": math.sin(x1) + self.a * math.sin(x2) ** 2 + self.b * x3**4 * math.sin(x1)}

    def indices(self) -> dict[str, dict[str, float]]:
        """Analytic first-order (S1) and total (ST) Sobol indices.

        With ``V1 = (1 + b pi^4 / 5)^2 / 2``, ``V2 = a^2 / 8``,
        ``V13 = b^2 pi^8 (1/18 - 1/50)`` and ``V = V1 + V2 + V13``:
        ``S1 = (V1, V2, 0) / V``, ``ST = (V1 + V13, V2, V13) / V``.
        """
        a, b, pi = self.a, self.b, math.pi
        v1 = 0.5 * (1 + b * pi**4 / 5) ** 2
        v2 = a * a / 8
        v13 = b * b * pi**8 * (1 / 18 - 1 / 50)
        v = v1 + v2 + v13
        return {
            "S1": {"x1": v1 / v, "x2": v2 / v, "x3": 0.0},
            "ST": {"x1": (v1 + v13) / v, "x2": v2 / v, "x3": v13 / v},
        }


class SyntheticDrop:
    """The analytic half-sine drop (:class:`correlate.synthetic.AnalyticDrop`)
    as a task: inputs ``impact.velocity`` [m/s], ``contact_duration`` [s],
    ``restitution`` [-], ``p_peak`` [Pa], ``f_peak`` [N] (any subset), noise
    seeded from the sample seed.  Returns the Run with a ``stroke`` channel
    (penetration below the first-contact point [m]).
    """

    KEYS: ClassVar[dict[str, str]] = {
        "impact.velocity": "v_impact",
        "contact_duration": "contact_duration",
        "restitution": "restitution",
        "p_peak": "p_peak",
        "f_peak": "f_peak",
    }

    def __init__(self, noise_accel: float = 0.0, sample_rate: float = 10_000.0):
        self.noise_accel = float(noise_accel)
        self.sample_rate = float(sample_rate)

    def __call__(self, inputs, seed) -> Run:
        from ..synthetic import AnalyticDrop

        unknown = sorted(set(inputs) - set(self.KEYS))
        if unknown:
            raise ParameterError(
                f"SyntheticDrop has no input {unknown[0]!r}",
                field=f"parameter '{unknown[0]}'",
                expected="one of " + ", ".join(self.KEYS),
            )
        kw = {self.KEYS[k]: float(v) for k, v in inputs.items()}
        drop = AnalyticDrop(noise_accel=self.noise_accel, sample_rate=self.sample_rate, seed=int(seed) % 2**32, **kw)
        run = drop.run(run_id="synthetic")
        z = run["disp_plate_z"]
        return run.with_channel(
            z.with_values(np.maximum(-z.values, 0.0) * (z.time >= 0), name="stroke", meta={"location": "bag1"})
        )


class VentedBagDrop:
    """A rigid impactor pressing into one vented, spherical gas bag: a small
    ODE model standing in for the simulator in benchmarks and tests.

    The impactor (mass ``impactor.mass`` [kg], speed ``impact.velocity``
    [m/s]) flattens a spherical cap of depth h off a bag of radius
    ``bag.radius`` [m] inflated to gauge pressure ``bag.pressure`` [Pa].  The
    gas is ideal with ratio of specific heats ``gas.gamma``; it leaves through
    a vent of effective area ``vent.cda`` [m^2] with the orifice law of
    docs/physics.md sec. 2, and the gas left in the bag expands isentropically, so
    ``p = p0 (rho / rho0)^gamma``.  The force is the gauge pressure on the
    contact circle, ``(p - p_amb) pi h (2R - h)``; the run ends when the
    impactor separates or after ``t_end`` [s].

    Returns a Run with ``accel_impactor_x`` [m/s^2] (specific force),
    ``stroke`` [m] and ``P1`` [Pa] (absolute), sampled every ``dt`` [s].
    """

    DEFAULTS: ClassVar[dict[str, float]] = {
        "impact.velocity": 10.0,
        "impactor.mass": 4.9,
        "bag.radius": 0.36,
        "bag.pressure": 15e3,
        "vent.cda": 0.7 * 6.284e-4,
        "gas.gamma": 1.4,
    }

    def __init__(
        self,
        p_amb: float = 1.0e5,
        t0: float = 300.0,
        r_gas: float = 296.8,
        t_end: float = 0.3,
        dt: float = 1e-4,
        rtol: float = 1e-7,
    ):
        self.p_amb, self.t0, self.r_gas = float(p_amb), float(t0), float(r_gas)
        self.t_end, self.dt, self.rtol = float(t_end), float(dt), float(rtol)

    def __call__(self, inputs, seed) -> Run:
        from scipy.integrate import solve_ivp

        unknown = sorted(set(inputs) - set(self.DEFAULTS))
        if unknown:
            raise ParameterError(
                f"VentedBagDrop has no input {unknown[0]!r}",
                field=f"parameter '{unknown[0]}'",
                expected="one of " + ", ".join(self.DEFAULTS),
            )
        p = {**self.DEFAULTS, **{k: float(v) for k, v in inputs.items()}}
        v0, mass, R, g, cda = (p["impact.velocity"], p["impactor.mass"], p["bag.radius"], p["gas.gamma"], p["vent.cda"])
        p0 = self.p_amb + p["bag.pressure"]
        if min(v0, mass, R, p["bag.pressure"], g - 1.0) <= 0 or cda < 0:
            raise ParameterError(
                "VentedBagDrop needs positive speed, mass, radius, gauge pressure and gamma > 1",
                field="parameters",
                expected="physical values",
            )
        v_bag = 4.0 / 3.0 * math.pi * R**3
        rho0 = p0 / (self.r_gas * self.t0)
        m0 = rho0 * v_bag
        q_crit = (2.0 / (g + 1.0)) ** (g / (g - 1.0))
        pa = self.p_amb

        def state(h, m):
            vol = v_bag - math.pi * h * h * (3.0 * R - h) / 3.0
            rho = m / vol
            return p0 * (rho / rho0) ** g, rho

        def rhs(t, y):
            h, w, m = y
            h = min(max(h, 0.0), R)
            pr, rho = state(h, m)
            force = (pr - pa) * math.pi * h * (2.0 * R - h)
            mdot = 0.0
            if pr > pa and cda > 0:
                q = max(pa / pr, q_crit)
                mdot = cda * math.sqrt(2 * g / (g - 1) * pr * rho) * q ** (1 / g) * math.sqrt(1 - q ** ((g - 1) / g))
            return [w, -force / mass, -mdot]

        def separated(t, y):
            return y[0] + 1e-9

        separated.terminal, separated.direction = True, -1
        t_eval = np.arange(0.0, self.t_end + 0.5 * self.dt, self.dt)
        sol = solve_ivp(
            rhs,
            (0.0, self.t_end),
            [0.0, v0, m0],
            t_eval=t_eval,
            events=separated,
            rtol=self.rtol,
            atol=[1e-9, 1e-7, 1e-9 * m0],
        )
        if not sol.success:
            raise SolverError(f"VentedBagDrop integration failed: {sol.message}")
        h = np.clip(sol.y[0], 0.0, R)
        pres = np.array([state(hh, mm)[0] for hh, mm in zip(h, sol.y[2])])
        accel = (pres - pa) * math.pi * h * (2.0 * R - h) / mass
        if not (np.all(np.isfinite(accel)) and np.all(np.isfinite(pres))):
            raise SolverError("VentedBagDrop produced non-finite values")
        common = dict(dt=self.dt, t0=0.0)
        return Run(
            "vented_bag_drop",
            [
                Channel(
                    "accel_impactor_x", "acceleration", accel, meta={"location": "impactor", "direction": "x"}, **common
                ),
                Channel("stroke", "displacement", h, meta={"location": "bag1"}, **common),
                Channel(
                    "P1",
                    "pressure",
                    pres,
                    meta={"location": "bag1", "bag": 1, "pressure_reference": "absolute"},
                    **common,
                ),
            ],
            configuration="vented-bag-drop",
            meta={"kind": "simulated"},
        )
