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


OBSTACLE_SCENARIO = {
    "version": 1, "name": "rock",
    "world": {"obstacles": [{"circle": {"center": [2.5, 0.6], "radius": 0.3}, "id": "rock"},
                            {"polygon": {"points": [[1, -1], [2, -1], [2, -0.5]]}, "id": "wedge"},
                            {"segment": {"a": [0, 2], "b": [3, 2]}, "id": "wall"}],
              "bounds": [[-5, -5], [5, 5]]},
    "robots": [{"name": "r", "radius": 0.2, "start": [0.0, 0.0, 0.0],
                "controller": {"type": "move_to_point", "goal": [4.0, 0.0], "goal_radius": 0.05}}],
    "sim": {"dt": 0.05, "duration": 2.0},
}


def test_a_one_run_serial_sweep_among_obstacles_loads_no_numba_no_process_pool_and_one_blas_thread(tmp_path):
    import json

    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({**OBSTACLE_SCENARIO, "sweep": {"seed": 1, "samples": 1, "vary": [
        {"path": "robots[0].start", "box": {"half_widths": [0.2, 0.2, 0.1]}}]}}))
    env = {name: value for name, value in os.environ.items() if name != "OPENBLAS_NUM_THREADS"}
    code = f"""
        import os, sys
        from hybridnav.cli import main
        try:
            main(["sweep", "run", {str(sweep)!r}, "--engine", "serial", "--quiet",
                  "--out", {str(tmp_path / "s.sqlite")!r}])
        except SystemExit as exc:
            assert exc.code in (0, None), exc.code
        print("numba" in sys.modules, "concurrent.futures" in sys.modules, os.environ.get("OPENBLAS_NUM_THREADS"))
    """
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    # the start checks measure with NumPy, the thread limit waits for numba, the pool for a local engine
    assert done.stdout.splitlines()[-1].split() == ["False", "False", "1"]


def test_start_clearance_gives_the_kernels_values_without_loading_it(monkeypatch):
    from hybridnav.scenario import build_world, scenario_from_dict, start_clearance

    world = build_world(scenario_from_dict(OBSTACLE_SCENARIO).spec.world)
    points = np.random.default_rng(0).uniform(-6, 6, (2000, 2))
    expected = world.disc_clearance(points, 0.2)  # the compiled kernel
    monkeypatch.delitem(sys.modules, "numba")
    clearance, owner = start_clearance(world, points, 0.2)
    np.testing.assert_array_equal(clearance, expected[0])
    np.testing.assert_array_equal(owner, expected[1])


def test_a_scenario_builds_its_world_and_robots_once_and_pickles_without_them():
    import dataclasses
    import pickle

    from hybridnav import simulate
    from hybridnav.scenario import scenario_from_dict

    scenario = scenario_from_dict(OBSTACLE_SCENARIO)
    world, groups = scenario.built()
    assert scenario.built()[0] is world and scenario.built()[1] is groups  # validation built them
    again = pickle.loads(pickle.dumps(scenario))
    assert again == scenario and again._built == {} and dataclasses.replace(scenario)._built == {}
    first, second, copied = (simulate(s) for s in (scenario, scenario, again))
    assert first.metrics == second.metrics == copied.metrics
    np.testing.assert_array_equal(first.pose, copied.pose)


def test_a_run_imports_no_reader_bag_writer_or_stepwise_facade_and_builds_no_schema_at_import(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("version: 1\nname: s\nrobots:\n  - name: r\n    start: [0, 0, 0]\n"
                        "    controller: {type: move_to_point, goal: [1, 1]}\nsim: {dt: 0.01, duration: 1}\n")
    done = _python(f"""
        import sys
        import hybridnav.scenario._schema as schema
        print(sorted(name for name in dir(schema) if name.endswith("Spec")
                     and getattr(getattr(schema, name), "__pydantic_complete__", False)))
        from hybridnav.cli import main
        try:
            main(["run", {str(scenario)!r}, "--out", {str(tmp_path / "out")!r}])
        except SystemExit as exc:
            assert not exc.code, exc.code
        print(sorted(m for m in ("hybridnav.io._readers", "hybridnav.io._rosbag", "hybridnav.sim._simulation",
                                 "traceback", "numba") if m in sys.modules))
    """)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert (lines[0], lines[-1]) == ("[]", "[]")  # no validator built at import; none of those imported


def test_the_console_script_ends_a_run_after_its_exit_handlers_and_flushed_streams(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("version: 1\nname: s\nrobots:\n  - name: r\n    start: [0, 0, 0]\n"
                        "    controller: {type: move_to_point, goal: [1, 1]}\nsim: {dt: 0.01, duration: 1}\n")
    code = """
        import atexit, os, sys
        class Teardown:
            def __del__(self, write=os.write):
                write(1, b"torn down\\n")
        keep = Teardown()  # freed by the interpreter's teardown only
        atexit.register(lambda: print("exit handler ran", flush=True))
        sys.argv[1:] = {args!r}
        from hybridnav.cli import main
        main()
    """
    good = _python(code.format(args=["run", str(scenario), "--out", str(tmp_path / "out")]))
    assert good.returncode == 0, good.stderr
    assert good.stdout.splitlines()[-2:] == [f"wrote {tmp_path / 'out'}", "exit handler ran"]
    assert (tmp_path / "out" / "manifest.json").exists()
    # a failed command exits as usual, teardown included; so does main() given its arguments
    bad = _python(code.format(args=["run", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "out2")]))
    assert bad.returncode == 2 and bad.stdout.splitlines() == ["exit handler ran", "torn down"], bad.stdout
    given = _python(code.replace("main()", "main(sys.argv[1:])").format(
        args=["run", str(scenario), "--out", str(tmp_path / "out3")]))
    assert given.returncode == 0 and given.stdout.splitlines()[-2:] == ["exit handler ran", "torn down"]


def test_a_command_run_in_process_leaves_the_garbage_collector_on_and_nothing_frozen(tmp_path):
    import gc

    from hybridnav.cli import main

    scenario = tmp_path / "s.yaml"
    scenario.write_text("version: 1\nname: s\nrobots:\n  - name: r\n    start: [0, 0, 0]\n"
                        "    controller: {type: move_to_point, goal: [1, 1]}\nsim: {dt: 0.01, duration: 1}\n")
    frozen = gc.get_freeze_count()
    with pytest.raises(SystemExit) as info:
        main(["run", str(scenario), "--out", str(tmp_path / "out")])
    assert info.value.code == 0
    assert gc.isenabled() and gc.get_freeze_count() == frozen
