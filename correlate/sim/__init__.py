"""The built-in reduced-order airbag impact simulator.

- :func:`simulate` (config or preset name, model) -> :class:`~correlate.data.Run`
- :func:`prepare` (config, model) -> :class:`PreparedSimulator`: parse, validate and
  assemble once; ``sim.run(overrides)``, ``sim.run_many(list_of_overrides)`` (threads)
- :func:`load_config`, :func:`list_presets` (configurations: TOML, :mod:`.config`)
- :class:`Model`, :class:`Effect`, :class:`Parameter` (:mod:`.model`; built-in
  effects in :mod:`.effects`)

See docs/simulator.md for the configuration reference, the effect library and
the protocol for writing an effect.
"""

from . import effects  # noqa: F401  (registers the built-in effect library)
from .config import Config, describe_presets, list_presets, load_config
from .model import EFFECTS, Effect, Model, Parameter, register_effect
from .prepared import PreparedSimulator, prepare, simulate

__all__ = [
    "EFFECTS",
    "Config",
    "Effect",
    "Model",
    "Parameter",
    "PreparedSimulator",
    "describe_presets",
    "list_presets",
    "load_config",
    "prepare",
    "register_effect",
    "simulate",
]
