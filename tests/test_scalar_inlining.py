"""The plain-Python closed loop with its law calls inlined (:mod:`hybridnav.sim._inline`): the
same numbers as the calls, bit for bit; what cannot be inlined stays a call; the rewritten module
is cached as a file, so a later process neither inlines nor compiles it again."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hybridnav.scenario import scenario_from_dict
from hybridnav.sim import _closed_loop, _inline, simulate
from hybridnav.sim._inline import inline_laws

ROBOTS = {
    "move_to_point": {"type": "move_to_point", "goal": [1.0, 1.0], "gains": {"K_v": 2.0}},
    "move_to_pose": {"type": "move_to_pose", "goal": [1.0, 1.0, 0.5]},
    "follow_circle": {"type": "follow_circle", "center": [0.0, 0.0], "radius": 1.0, "frequency": 0.1},
    "follow_line": {"type": "follow_line", "line": [1.0, -2.0, 4.0], "speed": 0.5},
}


def _scenario(controller: dict, **robot) -> object:
    entry = {"name": "r", "start": [0.0, 0.0, 0.3], "limits": {"v_max": 0.6, "omega_max": 2.0, "accel_max": 3.0},
             "controller": controller, **robot}
    return scenario_from_dict({"version": 1, "name": "inline", "robots": [entry],
                               "sim": {"dt": 0.01, "duration": 3.0, "integrator": "rk4"}})


def _outputs(trace) -> tuple:
    return (trace.pose.tobytes(), trace.speed.tobytes(), trace.mode.tobytes(),
            json.dumps(trace.metrics, sort_keys=True), [(e.t, e.source, e.target, e.reason, e.detail) for e in trace.events])


@pytest.fixture
def fresh_loops(monkeypatch, tmp_path):
    """Generated loops made anew, cached in an empty directory."""
    monkeypatch.setenv("HYBRIDNAV_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(_closed_loop, "_PROGRAMS", {})


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("model", ["unicycle", "diffdrive"])
def test_inlined_loop_gives_the_numbers_of_the_calls(name, model, fresh_loops, monkeypatch):
    extra = {"model": model, "wheels": {"radius": 0.03, "track": 0.2, "speed_max": 15.0}} if model == "diffdrive" else {}
    scenario = _scenario(ROBOTS[name], **extra)
    inlined = simulate(scenario, backend="scalar")
    monkeypatch.setattr(_closed_loop, "_PROGRAMS", {})
    monkeypatch.setattr(_inline, "INLINER_DIGEST", "calls")  # another cache key: the module of the calls
    monkeypatch.setattr(_inline, "inline_laws", lambda text, glb, laws: text)
    called = simulate(scenario, backend="scalar")
    assert _outputs(inlined) == _outputs(called)


def test_a_cached_loop_is_loaded_without_inlining_again(fresh_loops, monkeypatch, tmp_path):
    scenario = _scenario(ROBOTS["move_to_point"])
    first = simulate(scenario, backend="scalar")
    files = sorted(p.name for p in (tmp_path / "kernels").glob("scalar_loop_*.py"))
    assert len(files) == 1
    monkeypatch.setattr(_closed_loop, "_PROGRAMS", {})
    monkeypatch.setattr(_inline, "inline_laws", lambda *args: pytest.fail("inlined again"))
    assert _outputs(simulate(scenario, backend="scalar")) == _outputs(first)
    assert sorted(p.name for p in (tmp_path / "kernels").glob("scalar_loop_*.py")) == files


def _clip(a, lo, hi):
    a = lo if lo > a else a
    return hi if hi < a else a


def _limits(v, w, m):
    v = _clip(v, -m[0], m[0])
    return v, _clip(w, -m[1], m[1])


def _pose_step(x, v, w, dt):
    """Straight-line: a tuple parameter read by index."""
    return x[0] + v * math.cos(x[2]) * dt, x[1] + v * math.sin(x[2]) * dt, x[2] + w * dt


def _looping(x):
    total = 0.0
    for value in x:
        total += value
    return total


LOOP = '''
import math


def run(x0, x1, x2, v, w, m, dt, n, out):
    for _ in range(n):
        ua0, ua1 = limits(v * 2.0, w - 0.5, m)
        d = pose_step((x0, x1, x2), ua0, ua1, dt)
        x0 = d[0]
        x1 = d[1]
        x2 = d[2]
        s = looping((x0, x1))
    out.append((x0, x1, x2, s, d))
'''


def test_inline_laws_binds_parameters_renames_apart_and_keeps_what_it_cannot_inline():
    glb = {"limits": _limits, "pose_step": _pose_step, "looping": _looping}
    text = inline_laws(LOOP, glb, set(glb))
    assert "limits(" not in text and "pose_step(" not in text and "_g0(" not in text  # all inlined, clip too
    assert "looping((x0, x1))" in text  # a loop in the law: still a call
    assert "x[0]" not in text  # the tuple's elements read directly
    for v in (0.7, math.nan):  # a NaN goes through clip as through the calls
        results = []
        for source in (LOOP, text):
            namespace = dict(glb)
            exec(compile(source, "<loop>", "exec"), namespace)
            out: list = []
            namespace["run"](0.1, -0.2, 0.3, v, 0.4, (1.0, 0.3), 0.01, 50, out)
            results.append(repr(out))
        assert results[0] == results[1]
