"""The ``correlate`` command line.

Each sub-command lives in a module of :mod:`correlate.commands` that defines

- ``NAME`` (the sub-command), ``HELP`` (one line),
- ``add_arguments(parser)`` to declare its options, and
- ``run(args) -> dict`` that does the work through the Python API and returns
  a JSON-serialisable result, plus optionally ``render(result) -> str`` for the
  human-readable output (default: the result printed as key/value lines).

The CLI adds ``--json`` to every command.  A :class:`~correlate.errors.CorrelateError`
is printed as one line on stderr (``error: FILE: FIELD: problem (expected ...)``)
and the exit code is 2; no traceback is shown for user errors.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
import warnings

import numpy as np

from . import __version__
from .errors import CorrelateError, CorrelateWarning

#: Sub-command modules, in the order ``--help`` lists them.
COMMAND_MODULES = [
    "inspect",
    "reduce",
    "presets",
    "simulate",
    "score",
    "compare",
    "calibrate",
    "diagnose",
    "discover",
    "add_effect",
    "loop",
    "ladder",
    "pathfinder",
    "sweep",
    "report",
]


def _jsonable(obj):
    """Make numpy scalars, arrays and non-finite floats JSON-safe."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _default_render(result) -> str:
    if isinstance(result, dict):
        return "\n".join(f"{k}: {v}" for k, v in result.items())
    return str(result)


def _load_commands():
    modules = []
    for name in COMMAND_MODULES:
        try:
            modules.append(importlib.import_module(f"correlate.commands.{name}"))
        except ModuleNotFoundError as exc:
            if exc.name != f"correlate.commands.{name}":
                raise
    return modules


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    parser = argparse.ArgumentParser(
        prog="correlate",
        description="Test-analysis correlation and data reduction for airbag impact tests.",
    )
    parser.add_argument("--version", action="version", version=f"correlate {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    modules = {}
    for mod in _load_commands():
        p = sub.add_parser(
            mod.NAME,
            help=mod.HELP,
            description=getattr(mod, "DESCRIPTION", mod.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.add_argument("--json", action="store_true", help="print the result as JSON for scripts")
        mod.add_arguments(p)
        modules[mod.NAME] = mod
    return parser, modules


def main(argv: list[str] | None = None) -> int:
    parser, modules = build_parser()
    args = parser.parse_args(argv)
    mod = modules[args.command]
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CorrelateWarning)
            result = mod.run(args)
    except CorrelateError as exc:
        if args.json:
            print(json.dumps(_jsonable(exc.to_dict())))
        print(f"error: {exc.message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    notes = [str(w.message) for w in caught if issubclass(w.category, CorrelateWarning)]
    for w in caught:
        if not issubclass(w.category, CorrelateWarning):
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)
    if args.json:
        out = result if isinstance(result, dict) else {"result": result}
        if notes:
            out = {**out, "warnings": notes}
        text = json.dumps(_jsonable(out), indent=2)
    else:
        text = getattr(mod, "render", _default_render)(result)
    return _print_output(text)


def _print_output(text: str) -> int:
    """Print the command's output; a reader that closed the pipe early (``| head``) is not an error."""
    if not text:
        return 0
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:
        # the reader is gone: point stdout at /dev/null so that the interpreter's final flush is quiet
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
