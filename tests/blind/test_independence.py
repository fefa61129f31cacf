"""The blind benchmark's truth generator shares no effect code with the workbench's library.

Three checks: (1) no ``import`` anywhere in ``bench/blind`` (module level or inside a
function) names ``correlate.sim``, ``correlate.calibrate``, ``correlate.diagnose`` or
``correlate.reduce``; (2) importing the generator in a fresh interpreter loads none of
those packages; (3) no function object reachable from the generator's modules is defined
in them.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BLIND = REPO / "bench" / "blind"
FORBIDDEN = ("correlate.sim", "correlate.calibrate", "correlate.diagnose", "correlate.reduce")
TRUTH_MODULES = ["bench.blind.truth.physics", "bench.blind.truth.effects", "bench.blind.truth.instruments"]
TRUTH_MODULES += ["bench.blind.truth.campaigns"]


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    return names


def _forbidden(name: str) -> bool:
    return any(name == f or name.startswith(f + ".") for f in FORBIDDEN)


def test_the_scan_sees_a_forbidden_import(tmp_path):
    p = tmp_path / "bad.py"
    p.write_text("def f():\n    from correlate.sim.effects import thermal\n    import correlate.diagnose as d\n")
    assert [n for n in _imports(p) if _forbidden(n)] == [
        "correlate.sim.effects",
        "correlate.sim.effects.thermal",
        "correlate.diagnose",
    ]


def test_no_generator_module_imports_the_simulator_calibration_or_diagnosis():
    files = sorted(BLIND.rglob("*.py"))
    assert len(files) >= 6
    truth_files = [f for f in files if "truth" in f.parts]
    bad = {str(f.relative_to(REPO)): [n for n in _imports(f) if _forbidden(n)] for f in truth_files}
    assert {k: v for k, v in bad.items() if v} == {}


def test_importing_the_generator_loads_none_of_them():
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); "
        + "; ".join(f"import {m}" for m in TRUTH_MODULES)
        + "; print('\\n'.join(m for m in sys.modules if m.startswith('correlate')))"
    )
    out = subprocess.run([sys.executable, "-c", code, str(REPO)], capture_output=True, text=True, check=True).stdout
    loaded = out.split()
    assert "correlate.io.csv" in loaded  # the generator writes lab files with the workbench's writer
    assert [m for m in loaded if _forbidden(m)] == []


def test_no_function_of_the_generator_comes_from_the_library():
    sys.path.insert(0, str(REPO))
    try:
        seen = 0
        for name in TRUTH_MODULES:
            mod = importlib.import_module(name)
            for obj in vars(mod).values():
                targets = [obj] + (
                    [v for v in vars(obj).values() if inspect.isfunction(v)] if inspect.isclass(obj) else []
                )
                for f in targets:
                    if inspect.isfunction(f) or inspect.isbuiltin(f) or inspect.isclass(f):
                        seen += 1
                        assert not _forbidden(getattr(f, "__module__", "") or ""), (name, f)
        assert seen > 30
    finally:
        sys.path.remove(str(REPO))


def test_every_library_effect_that_can_act_in_the_rig_maps_to_a_truth_or_is_declared(tmp_path):
    # the library grows (wall_patch, merged_lobe_patch came during issue 11): an effect that can act
    # in the benchmark's rig must be a truth's library name or be declared as standing for none
    import tomli_w

    from bench.blind.run_benchmark import NOT_A_TRUTH
    from bench.blind.truth.campaigns import draw
    from bench.blind.truth.effects import LIBRARY_NAME
    from correlate.calibrate.simulator import effect_candidates
    from correlate.sim import Model, load_config
    from correlate.sim.model import BUILTIN_ORDER

    sys.path.insert(0, str(REPO))
    try:
        can_act = set()
        # a rig of one lobe and one of three on the impacted chamber (blind010 and blind008 of seed 11):
        # what can act depends on the rig, not on what is hidden
        for index in (8, 10):
            plan = draw(11, index)
            (tmp_path / "bag.toml").write_text(tomli_w.dumps(plan.nominal))
            config = load_config(tmp_path / "bag.toml")
            can_act |= {c.name for c in effect_candidates(Model.named("core"), configurations=[config])}
    finally:
        sys.path.remove(str(REPO))
    # the library's own effects: a user's or a discovered effect registered by another test is not the library
    can_act &= {cls.name for cls in BUILTIN_ORDER}
    mapped = {v for v in LIBRARY_NAME.values() if v} | set(NOT_A_TRUTH)
    assert can_act - mapped == set()
    assert "wall_patch" not in can_act  # a bag inflated before contact has no unfolding front
