"""Start-up: a run imports only what it needs (the controllers it names, no plugins, no numba),
and the scalar closed loop runs on Python numbers."""

from __future__ import annotations

import os
import pkgutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import hybridnav.controllers
from hybridnav.controllers import BUILTIN_MODULES, CONTROLLERS, ControllerConfig, register_controller
from hybridnav.sim._closed_loop import _on_python_lists


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=dict(os.environ), timeout=300)


def test_builtin_modules_names_every_registered_builtin_type_and_its_module():
    for info in pkgutil.iter_modules(hybridnav.controllers.__path__):
        if not info.name.startswith("_"):
            __import__(f"hybridnav.controllers.{info.name}")
    builtin = {name: cls.__module__.removeprefix("hybridnav.controllers.") for name, cls in CONTROLLERS.items()
               if cls.__module__.startswith("hybridnav.controllers.")}
    assert builtin == BUILTIN_MODULES


def test_loading_a_scenario_imports_only_its_controller_module_and_no_plugin():
    done = _python("""
        import sys
        import importlib.metadata
        calls = []
        real = importlib.metadata.entry_points
        importlib.metadata.entry_points = lambda **kw: calls.append(kw) or real(**kw)
        from hybridnav.scenario import load_scenario
        load_scenario({"version": 1, "name": "s", "robots": [{"name": "r", "start": [0, 0, 0],
                       "controller": {"type": "move_to_point", "goal": [1, 1]}}], "sim": {"dt": 0.01, "duration": 1}})
        print(sorted(m for m in sys.modules if m.startswith("hybridnav.controllers.")))
        print([kw for kw in calls if kw.get("group") == "hybridnav.controllers"])
    """)
    assert done.returncode == 0, done.stderr
    modules, plugin_scans = done.stdout.strip().splitlines()
    assert modules == "['hybridnav.controllers._registry', 'hybridnav.controllers.point']"
    assert plugin_scans == "[]"


def test_unknown_type_lists_every_builtin_type():
    from hybridnav.errors import ScenarioError
    from hybridnav.scenario import scenario_from_dict

    with pytest.raises(ScenarioError) as info:
        scenario_from_dict({"version": 1, "name": "s", "robots": [{"name": "r", "start": [0, 0, 0],
                            "controller": {"type": "move_to_pont", "goal": [1, 1]}}], "sim": {"dt": 0.01, "duration": 1}})
    text = str(info.value)
    assert "did you mean 'move_to_point'" in text
    assert all(name in text for name in BUILTIN_MODULES)


def test_a_builtin_type_cannot_be_taken_by_another_module():
    class Impostor(ControllerConfig):
        type: __import__("typing").Literal["move_to_pose"]

    with pytest.raises(TypeError, match="registered twice"):
        register_controller(Impostor)
    assert CONTROLLERS["move_to_pose"].__module__ == "hybridnav.controllers.pose"


def test_python_lists_rewrite_turns_tuple_subscripts_into_nested_ones():
    source = "a = M[i, q * n + min(max(int(k), 0), n - 1)]\nb = RX[i, s - 1, 2]  # RX[i, 0]\nn = ZT.shape[1]\nc = f((x, y), [1, 2])\n"
    out = _on_python_lists(source)
    assert out == ("a = M[i][ q * n + min(max(int(k), 0), n - 1)]\nb = RX[i][ s - 1][ 2]  # RX[i, 0]\n"
                   "n = len(ZT[0])\nc = f((x, y), [1, 2])\n")
    M = np.arange(12.0).reshape(2, 6).tolist()
    RX = np.zeros((2, 3, 3)).tolist()
    RX[1][0][2] = 7.0
    ZT = np.zeros((2, 4)).tolist()
    names = {"M": M, "RX": RX, "ZT": ZT, "i": 1, "q": 1, "n": 3, "k": 1.0, "s": 1, "x": 0, "y": 0, "f": lambda *a: a}
    exec(out, names)
    assert (names["a"], names["b"], names["n"]) == (10.0, 7.0, 4)


def test_a_run_builds_the_schemas_of_the_models_it_validates_only():
    done = _python("""
        from hybridnav.scenario import load_scenario
        from hybridnav.scenario._schema import CircleSpec, ScenarioSpec
        before = ScenarioSpec.__pydantic_complete__
        load_scenario({"version": 1, "name": "s", "robots": [{"name": "r", "start": [0, 0, 0],
                       "controller": {"type": "move_to_point", "goal": [1, 1]}}], "sim": {"dt": 0.01, "duration": 1}})
        print(before, ScenarioSpec.__pydantic_complete__, CircleSpec.__pydantic_complete__)
    """)
    assert done.returncode == 0, done.stderr
    # built at the first validation, not at import; a model never validated on its own stays unbuilt
    assert done.stdout.split() == ["False", "True", "False"]
