"""Bookkeeping of the generated closed loop: what it skips or assembles in bulk changes nothing.

- the exact swept clearance is skipped on steps whose lower bound (last clearance minus the
  distance travelled since) can neither lower ``min_clearance`` nor be a collision: the metrics
  equal those of a loop that checks every step exactly;
- the range ring is not cast at poses whose travel bound (the reach margin where last measured less
  the distance travelled since) shows that no ray can reach an obstacle: the readings there are
  the maximum ranges, and a loop that casts at every pose gives the same trace;
- events are assembled in bulk from the flushed event buffers: a buffer flushed every few events
  gives the same events, in the same order, and the same multiple-Lyapunov-function violations;
  they are decoded when first read (a campaign reads only the metrics), once, as the tuple they
  stand for;
- kernels are cached under a digest of everything they call, the math namespace and the options
  numba compiles the laws with included; the flows and guards are inlined into the robot body;
  the robot body compiles once for single robots and batches alike.
"""

from __future__ import annotations

import json
import pickle
import types

import numpy as np
import pytest

from hybridnav.laws import code_digest, law, xp
from hybridnav.scenario import scenario_from_dict
from hybridnav.sim import _closed_loop, _fast, simulate

WORLD = {"bounds": [[-0.3, -0.3], [1.3, 1.3]],
         "obstacles": [{"polygon": {"points": [[0.3, 0.2], [0.5, 0.2], [0.5, 0.45], [0.3, 0.45]]}},
                       {"polygon": {"points": [[0.6, 0.55], [0.9, 0.6], [0.75, 0.8]]}},
                       {"circle": {"center": [0.2, 0.75], "radius": 0.1}}]}

#: Starts of move_to_point robots (goal (1, 1), no avoidance): through the square, grazing the
#: circle, past the triangle, and clear of everything.
POINT_STARTS = np.array([[[0.0, 0.0, 0.0]], [[0.05, 0.75, 0.5]], [[0.95, 0.1, 1.6]], [[1.2, 0.0, 1.5]],
                         [[0.4, 0.05, 1.2]]])

#: Starts of gtg_ao_fw robots near the obstacles, headed at them.
GTG_STARTS = np.array([[[0.1, 0.3, 0.0]], [[0.45, 0.6, -1.2]], [[0.6, 0.35, 0.9]], [[0.05, 0.55, 1.2]]])


def _scenario(controller: dict, duration: float, on_collision: str = "continue", world: dict = WORLD):
    robot = {"name": "robot", "preset": "khepera3", "start": [0.0, 0.0, 0.0],
             "controller": {"goal": [1.0, 1.0], **controller}}
    return scenario_from_dict({"version": 1, "name": "bookkeeping", "world": world, "robots": [robot],
                               "sim": {"dt": 0.01, "duration": duration, "on_collision": on_collision}})


def _metrics(trace) -> str:
    return json.dumps(trace.metrics, sort_keys=True)


@pytest.fixture
def exact_clearance(monkeypatch):
    """Generate loops that compute the exact swept clearance on every step."""
    monkeypatch.setattr(_closed_loop, "_CLEARANCE_MARGIN", 1e300)  # no bound passes it
    monkeypatch.setattr(_closed_loop, "_PROGRAMS", {})


def _run(scenario, starts, **options):
    return simulate(scenario, runs=len(starts), initial_poses=starts, on_failure="mark", backend="scalar", **options)


@pytest.mark.parametrize("on_collision", ["continue", "stop"])
def test_skipped_clearance_checks_change_no_metric(on_collision, request):
    scenario = _scenario({"type": "move_to_point"}, 3.0, on_collision)
    bounded = _run(scenario, POINT_STARTS)
    request.getfixturevalue("exact_clearance")
    exact = _run(scenario, POINT_STARTS)
    collided = [m["robot"]["collided"] for m in exact.metrics]
    assert any(collided) and not all(collided)
    assert _metrics(bounded) == _metrics(exact)
    reference = simulate(scenario, runs=len(POINT_STARTS), initial_poses=POINT_STARTS, on_failure="mark",
                         backend="numpy")
    for ours, theirs in zip(bounded.metrics, reference.metrics):
        for name in ("collided", "t_collision", "collision_with"):
            assert ours["robot"][name] == theirs["robot"][name]
        assert ours["robot"]["min_clearance"] == pytest.approx(theirs["robot"]["min_clearance"], abs=1e-12)


def test_skipped_clearance_checks_change_no_metric_of_a_sensing_controller(request):
    scenario = _scenario({"type": "gtg_ao_fw"}, 1.5)
    bounded = _run(scenario, GTG_STARTS)
    request.getfixturevalue("exact_clearance")
    assert _metrics(bounded) == _metrics(_run(scenario, GTG_STARTS))


#: A larger arena than WORLD's, so that a robot can be out of its ring's reach of everything.
WIDE_WORLD = {**WORLD, "bounds": [[-1.0, -1.0], [2.5, 2.5]]}
#: gtg_ao_fw starts in WIDE_WORLD: far from everything (towards the goal, then past the triangle),
#: and near the obstacles.
WIDE_STARTS = np.array([[[2.0, 2.0, 0.3]], [[1.6, -0.4, 2.0]], [[0.1, 0.3, 0.0]], [[0.6, 0.35, 0.9]]])


def test_reach_margin_bounds_where_the_ring_reads_its_maximum():
    """Where the reach margin is positive every ray reads its maximum range, and the margin is
    1-Lipschitz in the position (the travel bound the loop skips casts by)."""
    from hybridnav.geometry import reach_margin
    from hybridnav.scenario import build_groups, build_world

    scenario = _scenario({"type": "gtg_ao_fw"}, 0.1, world=WIDE_WORLD)
    world = build_world(scenario.spec.world)
    ring = build_groups(scenario, world)[0].sensors["khepera3"]
    margin_of = _closed_loop.pure_python(reach_margin)
    reach = max(np.hypot(*ray[:2]) + r for ray, r in zip(ring.rays, ring.max_range)) + _closed_loop._RING_REACH_SLACK
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(-1.2, 2.7, 400), rng.uniform(-1.2, 2.7, 400), rng.uniform(-4, 4, 400)])
    arrays = (world.circles, world.edges, world.n_shape_edges, world.loop_bound, world.bounds, world.has_bounds)
    margins = np.array([margin_of(x, y, theta, reach, *arrays) for x, y, theta in poses])
    far = margins > 0
    assert 20 < far.sum() < 380
    np.testing.assert_array_equal(ring.measure(poses[far], world), np.broadcast_to(ring.max_range, (far.sum(), ring.n_rays)))
    steps = np.linalg.norm(poses[1:, :2] - poses[:-1, :2], axis=1)
    assert np.all(np.abs(np.diff(margins)) <= steps + 1e-12)
    assert margin_of(np.nan, 0.0, 0.0, reach, *arrays) == -np.inf


def test_skipped_ring_casts_change_no_trace(monkeypatch):
    scenario = _scenario({"type": "gtg_ao_fw"}, 1.5, world=WIDE_WORLD)
    bounded = _run(scenario, WIDE_STARTS)
    monkeypatch.setattr(_closed_loop, "_RING_MARGIN", 1e300)  # no pose is far enough: every pose is cast
    monkeypatch.setattr(_closed_loop, "_PROGRAMS", {})
    cast = _run(scenario, WIDE_STARTS)
    assert [repr(e) for e in bounded.events] == [repr(e) for e in cast.events] and len(cast.events) > 4
    assert _metrics(bounded) == _metrics(cast)
    np.testing.assert_array_equal(bounded.pose, cast.pose)
    np.testing.assert_array_equal(bounded.controller_state[0], cast.controller_state[0])


def test_events_assembled_from_many_flushes_equal_one_flush(monkeypatch):
    scenario = _scenario({"type": "gtg_ao_fw"}, 1.5)
    whole = _run(scenario, GTG_STARTS)
    # room for two events per call: the loop returns to flush after nearly every switch
    monkeypatch.setattr(_fast, "_EVENT_ROOM", 2)
    flushed = _run(scenario, GTG_STARTS)
    assert len(whole.events) > 2 * len(GTG_STARTS)
    assert [repr(e) for e in flushed.events] == [repr(e) for e in whole.events]
    assert _metrics(flushed) == _metrics(whole)
    reference = simulate(scenario, runs=len(GTG_STARTS), initial_poses=GTG_STARTS, on_failure="mark",
                         backend="numpy")
    assert [(e.run, e.t, e.source, e.target, e.reason, e.detail, e.lyapunov_key) for e in whole.events] == \
        [(e.run, e.t, e.source, e.target, e.reason, e.detail, e.lyapunov_key) for e in reference.events]
    np.testing.assert_allclose([e.lyapunov_in for e in whole.events], [e.lyapunov_in for e in reference.events],
                               rtol=1e-12, atol=1e-12)
    for ours, theirs in zip(whole.metrics, reference.metrics):
        ours, theirs = ours["robot"]["diagnostics"], theirs["robot"]["diagnostics"]
        assert [(v["t"], v["mode"], v["key"]) for v in ours["mlf_violations"]] == \
            [(v["t"], v["mode"], v["key"]) for v in theirs["mlf_violations"]]
        assert ours["mlf_satisfied"] == theirs["mlf_satisfied"]


def test_events_are_decoded_once_when_first_read(monkeypatch):
    decoded, original = [], _fast._decode_events

    def decode(*args):
        decoded.append(original(*args))
        return decoded[-1]

    monkeypatch.setattr(_fast, "_decode_events", decode)
    scenario = _scenario({"type": "gtg_ao_fw"}, 1.5)
    trace = _run(scenario, GTG_STARTS, record=False)
    assert trace.metrics[0]["robot"]["switches"] > 0 and not decoded  # metrics need no event objects
    count = len(trace.events)
    assert count == sum(m["robot"]["switches"] for m in trace.metrics)
    assert not decoded
    events = tuple(trace.events)
    assert len(decoded) == 1 and decoded[0] == events and len(events) == count
    assert trace.events == events and events == trace.events and trace.events[1:3] == events[1:3]
    assert repr(trace.events) == repr(events) == repr(pickle.loads(pickle.dumps(trace.events)))  # NaN fields
    assert [e.run for e in trace.events_of(2)] == [2] * sum(e.run == 2 for e in events)
    assert len(decoded) == 1


def _namespace(twice: bool) -> types.ModuleType:
    """A math namespace whose ``double`` is written one of two ways."""
    module = types.ModuleType("test_namespace")
    module.name = "test"
    if twice:
        module.double = lambda v: v + v
    else:
        module.double = lambda v: 2.0 * v
    return module


@law
def _doubled(x):
    return xp.double(x)


def test_the_code_digest_sees_the_math_namespace_and_the_callees():
    def lowered(namespace):
        return types.FunctionType(_doubled.__code__, {**_doubled.__globals__, "xp": namespace}, "_doubled")

    assert code_digest(lowered(_namespace(True))) == code_digest(lowered(_namespace(True)))
    assert code_digest(lowered(_namespace(True))) != code_digest(lowered(_namespace(False)))

    def caller(x):
        return _doubled(x)

    before = code_digest(caller)
    glb = {**caller.__globals__, "_doubled": lowered(_namespace(False))}
    assert code_digest(types.FunctionType(caller.__code__, glb, "caller")) != before


def test_the_code_digest_does_not_depend_on_where_the_sources_lie():
    def lowered(code):
        return types.FunctionType(code, {**_doubled.__globals__, "xp": _namespace(True)}, "_doubled")

    moved = _doubled.__code__.replace(co_filename="/elsewhere/laws.py")
    assert code_digest(lowered(moved)) == code_digest(lowered(_doubled.__code__))
    changed = _doubled.__code__.replace(co_consts=_doubled.__code__.co_consts + (1.5,))
    assert code_digest(lowered(changed)) != code_digest(lowered(_doubled.__code__))


def test_the_generated_module_is_named_by_the_options_its_laws_compile_with():
    """A law compiled inlined (numba's ``inline="always"``) or called gives another kernel: the
    generated module's name (the cache key of its compiled kernel) differs; the same options give
    the same name."""
    import numba

    source = "def run(x):\n    return law(x)\n"

    def name(**options):
        return _closed_loop._load_module(source, {"law": numba.njit(**options)(_doubled)}, to_file=False)[0].__name__

    assert name(error_model="numpy") == name(error_model="numpy")
    assert name(error_model="numpy") != name(error_model="numpy", inline="always")


def test_the_loop_inlines_its_flows_and_guards():
    """The compiled loop's mode flows and guard margins are inlined by numba into the robot body
    (a law call left out of line copies the parameter tuple from the body's frame every step)."""
    from hybridnav.scenario import build_groups, build_world

    scenario = _scenario({"type": "gtg_ao_fw"}, 0.05)
    group = build_groups(scenario, build_world(scenario.spec.world))[0]
    glb = _closed_loop.law_globals(group.controller.definition, group.model, has_world=True, target="numba")
    inlined = {name for name, fn in glb.items() if getattr(fn, "targetoptions", {}).get("inline") == "always"}
    assert {n for n in glb if n.startswith(("flow_", "margin_"))} <= inlined
    assert not {n for n in inlined if n.startswith(("reset_", "detail_", "lyap_"))}


_ONE_BODY_PROGRAM = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from test_generated_loop_bookkeeping import POINT_STARTS, _scenario
from hybridnav.sim import simulate

scenario = _scenario({"type": "move_to_point"}, 0.05)
for starts in (POINT_STARTS[:2], POINT_STARTS[:1]):
    simulate(scenario, runs=len(starts), initial_poses=starts, on_failure="mark", backend="compiled")
bodies = [module.run_one for name, module in list(sys.modules.items()) if name.startswith("closed_loop_")]
print(len(bodies), max(len(body.signatures) for body in bodies))
"""


def test_one_robot_and_a_batch_reach_one_compiled_robot_body():
    """A single robot's call and the parallel loop over robots (whose counter numba types uint64)
    call the robot body with the same index type: it compiles once, not twice. In a fresh process,
    so that no other test's robot bodies are in ``sys.modules``."""
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run([sys.executable, "-c", _ONE_BODY_PROGRAM, str(Path(__file__).parent)],
                          capture_output=True, text=True, check=True)
    bodies, most_signatures = map(int, done.stdout.split())
    assert bodies >= 1 and most_signatures == 1
