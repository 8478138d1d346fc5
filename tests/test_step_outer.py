"""Robots that interact through the step-outer generated loop: the reference engine's traces.

Formations (followers perceive their leader's state and see the other robots with their sonars),
swarms whose range rings see each other, robot-robot collisions. The scalar lowering calls the C
library's ``atan2``, ``tanh``, ``exp``, ... where NumPy has its own implementations, which differ in
the last bit for some arguments: the default comparison allows for that (identical events and
modes, states within 1e-9); with NumPy's functions in the scalar namespace the loop gives the
reference engine's results bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav import load_scenario
from hybridnav.geometry import _obstacle_grid
from hybridnav.laws import scalar_xp
from hybridnav.scenario import scenario_from_dict
from hybridnav.sim import _fast, _simulate, simulate
from hybridnav.sim._simulate import _Engine

#: The bundled formations (the longer ones in the slow suite).
FORMATIONS = ["004-case-1", "004-case-2", "004-obstacle",
              pytest.param("004-convoy-5", marks=pytest.mark.slow), pytest.param("004-wedge-4", marks=pytest.mark.slow)]


def _engine(scenario, runs: int = 1):
    return _Engine(scenario, runs=runs, seed=0, every=1, record=True, on_failure="raise", progress=None,
                   duration=None, run_ids=list(range(runs)), initial_poses=None)


def _close(a, b) -> None:
    """The same runs to the last bits of the libraries' functions: identical events and modes,
    states and metrics within 1e-9."""
    assert [(e.run, e.t, e.robot, e.source, e.target, e.reason, e.detail, e.lyapunov_key) for e in a.events] == \
        [(e.run, e.t, e.robot, e.source, e.target, e.reason, e.detail, e.lyapunov_key) for e in b.events]
    np.testing.assert_allclose([e.lyapunov_in for e in a.events], [e.lyapunov_in for e in b.events], rtol=1e-9)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.mode, b.mode)
    np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.speed, b.speed, rtol=0, atol=1e-9)
    for za, zb in zip(a.controller_state, b.controller_state):
        np.testing.assert_allclose(za, zb, rtol=1e-9, atol=1e-9)
    for run in range(len(a.metrics)):
        assert _rounded(a.summary(run)) == _rounded(b.summary(run))


def _rounded(value):
    """A summary with its floats to 9 significant digits (NaN kept comparable)."""
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    if isinstance(value, float):
        return "nan" if math.isnan(value) else float(f"{value:.9g}")
    return value


@pytest.mark.parametrize("name", FORMATIONS)
def test_bundled_formations_take_the_step_outer_loop_with_the_reference_results(name):
    scenario = load_scenario(f"scenarios/{name}.yaml")
    assert _fast.eligible(_engine(scenario)) is None
    reference = simulate(scenario, backend="numpy")
    step_outer = simulate(scenario, backend="scalar")
    _close(step_outer, reference)


def test_with_numpys_functions_the_step_outer_loop_is_the_reference_engine_bit_for_bit(monkeypatch):
    """Only the libraries' last bits differ: with NumPy's own transcendental functions in the
    scalar namespace, a formation with an obstacle and a crossing robot gives the identical trace
    (snapshot per step, the leader's finite differences, sonars seeing the other robots)."""
    for name, fn in (("atan2", np.arctan2), ("tanh", np.tanh), ("exp", np.exp), ("hypot", np.hypot),
                     ("tan", np.tan), ("log", np.log), ("expm1", np.expm1)):
        monkeypatch.setattr(scalar_xp, name, lambda *a, _f=fn: float(_f(*a)))
    scenario = load_scenario("scenarios/004-obstacle.yaml")
    reference = simulate(scenario, backend="numpy")
    step_outer = simulate(scenario, backend="scalar")
    assert repr(step_outer.events) == repr(reference.events)
    for field in ("t", "pose", "speed", "mode", "lyapunov", "n_recorded"):
        np.testing.assert_array_equal(getattr(step_outer, field), getattr(reference, field))
    for za, zb in zip(step_outer.controller_state, reference.controller_state):
        np.testing.assert_array_equal(za, zb)
    assert repr(step_outer.summary(0)) == repr(reference.summary(0))
    assert {e.reason for e in reference.events} >= {"obstacle_in_sphere", "sphere_clear"}


def _swarm(count: int, duration: float, integrator: str, noise: float = 0.0):
    """gtg_ao_fw Khepera IIIs with IR rings started close together among squares: they see and
    touch each other."""
    squares = [
        {"polygon": {"points": [[x, y], [x + 0.1, y], [x + 0.1, y + 0.1], [x, y + 0.1]]}, "id": f"sq{i}"}
        for i, (x, y) in enumerate([(0.3, 0.2), (-0.2, 0.5), (0.6, 0.7)])
    ]
    robot = {"name": "k", "preset": "khepera3", "count": count, "start": [0.0, 0.0, 0.0],
             "start_box": {"x": 0.45, "y": 0.45, "theta": 3.1}, "controller": {"type": "gtg_ao_fw", "goal": [1.0, 1.0]}}
    if noise:
        robot["sensors"] = [{"range_ring": {"preset": "khepera3", "noise_std": noise}}]
    return scenario_from_dict({
        "version": 1, "name": "swarm", "world": {"bounds": [[-1.0, -1.0], [1.5, 1.5]], "obstacles": squares},
        "robots": [robot],
        "sim": {"dt": 0.01, "duration": duration, "integrator": integrator, "stop": "duration"},
    })


@pytest.mark.parametrize(("integrator", "grid_from"), [("euler", 2), ("rk4", 10**9)])
def test_robots_whose_rings_see_each_other_take_the_step_outer_loop(monkeypatch, integrator, grid_from):
    """Twelve robots in each of two runs: rings cast against the other bodies (through the
    neighbour grid or every body), robot-robot collisions, the reference's events and states."""
    monkeypatch.setattr(_simulate, "GRID_FROM_ROBOTS", grid_from)
    scenario = _swarm(12, 0.6, integrator)
    reference = simulate(scenario, runs=2, seed=4, backend="numpy", on_failure="mark")
    step_outer = simulate(scenario, runs=2, seed=4, backend="scalar", on_failure="mark")
    _close(step_outer, reference)
    assert {e.reason for e in reference.events} >= {"obstacle_sensed"}
    touched = [name for run in range(2) for name, robot in reference.summary(run)["robots"].items()
               if str(robot["collision_with"]).startswith("k_")]
    assert touched  # robot-robot collisions, named as the engine names them


def test_the_run_stops_at_a_robot_robot_collision():
    """With ``on_collision: stop`` a collision between two robots ends their run, for both."""
    scenario = _swarm(12, 0.6, "euler")
    data = scenario.spec.model_dump(mode="json", exclude_none=True)
    data["sim"]["on_collision"] = "stop"
    scenario = scenario_from_dict(data)
    reference = simulate(scenario, runs=2, seed=4, backend="numpy", on_failure="mark")
    step_outer = simulate(scenario, runs=2, seed=4, backend="scalar", on_failure="mark")
    _close(step_outer, reference)
    assert [reference.summary(run)["robots"]["k_0"]["stop_reason"] for run in range(2)] == ["collision"] * 2


def test_noisy_rings_among_interacting_robots_stay_on_the_reference_engine():
    engine = _engine(_swarm(3, 0.1, "euler", noise=0.003))
    assert "noisy sensors" in _fast.eligible(engine)
    assert _fast.eligible(_engine(_swarm(3, 0.1, "euler"))) is None


def test_auto_keeps_a_small_formation_on_the_reference_engine_and_compiles_a_crowd():
    """Casting rays robot by robot in Python is slower than the NumPy engine's batched casts: a
    few sensing robots stay there; enough robot-steps to pay for a compile take the compiled loop."""
    assert _fast.choose_target(_engine(load_scenario("scenarios/004-convoy-5.yaml")), "auto") is None
    assert _fast.choose_target(_engine(_swarm(200, 10.0, "euler")), "auto") == "numba"


@pytest.mark.slow  # the first numba compile of gtg_ao_fw's phase functions takes minutes
def test_the_compiled_step_outer_loop_gives_the_reference_traces(monkeypatch):
    """Forty robots seeing each other through the neighbour grid, compiled (robots in parallel),
    their rings cast against the world's obstacles from its obstacle grid and by a full scan."""
    monkeypatch.setattr(_simulate, "GRID_FROM_ROBOTS", 32)
    scenario = _swarm(40, 0.5, "euler")
    reference = simulate(scenario, runs=2, seed=4, backend="numpy", on_failure="mark")
    for from_obstacles in (1, 10**9):
        monkeypatch.setattr(_obstacle_grid, "GRID_FROM_OBSTACLES", from_obstacles)
        compiled = simulate(scenario, runs=2, seed=4, backend="compiled", on_failure="mark")
        _close(compiled, reference)
    assert {e.reason for e in reference.events} >= {"obstacle_sensed"}


def test_the_ring_summary_is_kept_from_the_end_of_a_step_for_the_next_start():
    """gtg_ao_fw's derived stages (the ring's and the goal's summaries: 5 and 3 numbers) are
    stored at the end of ``settle`` and read back in ``advance``, not evaluated there again."""
    from hybridnav.sim._fast import _ring_arrays
    from hybridnav.sim._step_outer import derived_widths, generate_step_outer_source

    engine = _engine(_swarm(4, 0.1, "euler"))
    st = engine.params.groups[0]
    ctrl = st.controller
    widths = derived_widths(ctrl.definition, st.model.nx, ctrl.params, _ring_arrays(st.group, ctrl, engine.world)[2])
    assert widths == (5, 3)
    source = generate_step_outer_source(ctrl.definition, nx=st.model.nx, integrator="euler", hold=0, has_world=True,
                                        force_model=False, parallel=False, widths=widths)
    advance = source[source.index("def advance_chunk"):source.index("def advance(")]
    settle = source[source.index("def settle_chunk"):source.index("def settle(")]
    assert "derive_" not in advance and "YRD1 = (YDK[i, 5], YDK[i, 6], YDK[i, 7], )" in advance
    assert "YDK[i, 7] = YRD1[2]" in settle


def test_robots_of_several_groups_stop_when_each_reached_its_goal():
    """Three groups (one robot each) with their own goals and ``stop: goal_reached``: the run ends
    when the last one is there, as in the reference engine."""
    robots = [{"name": f"k{j}", "preset": "khepera3", "start": [0.0, 0.5 * j, 0.0],
               "controller": {"type": "gtg_ao_fw", "goal": [0.3 + 0.1 * j, 0.5 * j], "goal_radius": 0.15}}
              for j in range(3)]
    scenario = scenario_from_dict({"version": 1, "name": "goals", "world": {"bounds": [[-1, -1], [2, 2]]},
                                   "robots": robots, "sim": {"dt": 0.01, "duration": 5.0, "stop": "goal_reached"}})
    reference = simulate(scenario, backend="numpy")
    step_outer = simulate(scenario, backend="scalar")
    _close(step_outer, reference)
    assert step_outer.t[-1] < 5.0
    assert {robot["stop_reason"] for robot in step_outer.summary(0)["robots"].values()} == {"goal_reached"}


@pytest.mark.parametrize("target", ["numba", "scalar"])
def test_the_largest_travel_is_twice_the_largest_finite_hypot_bit_for_bit(target):
    """The bound on how much closer two bodies come over a step (``hypot`` only near the largest
    squared move) is twice the largest finite ``math.hypot`` of all moves, also where moves tie to
    the last bits, overflow when squared, underflow, or are not finite."""
    from hybridnav.sim._step_outer import bookkeeping

    travel = bookkeeping(target).largest_travel
    rng = np.random.default_rng(3)

    def reference(starts, ends):
        moves = [math.hypot(e[0] - s[0], e[1] - s[1]) for s, e in zip(starts.tolist(), ends.tolist())]
        return 2.0 * max((m for m in moves if math.isfinite(m)), default=0.0)

    crowd = rng.uniform(-20.0, 20.0, (500, 2))
    origin = np.zeros((500, 2))
    tied = rng.uniform(-0.02, 0.02, (500, 2))
    tied[7], tied[9] = [0.3, 0.4], [0.4, 0.3]
    tied[8] = np.nextafter(tied[7], 1.0)  # moves a few ulps apart
    wild = rng.uniform(-0.02, 0.02, (500, 2))
    wild[3], wild[4], wild[5] = [np.nan, 0.0], [np.inf, 1.0], [1e200, 0.0]  # (1e200: its square overflows)
    cases = [(crowd, crowd + rng.uniform(-0.02, 0.02, (500, 2))),  # a step of a crowd
             (crowd, crowd.copy()),  # nobody moves
             (origin, rng.uniform(0.5, 1.0, (500, 2)) * 1e-161),  # squares underflow
             (origin, rng.uniform(0.5, 1.0, (500, 2)) * 3e-154),  # squares near the smallest normal number
             (origin[:2], np.array([[3.51e-162, 0.0], [2.81e-162, 1.72e-162]])),  # the shorter move's square rounds larger
             (origin, tied), (crowd, crowd + wild), (np.zeros((0, 2)), np.zeros((0, 2)))]
    for starts, ends in cases:
        assert travel(starts, ends) == reference(starts, ends)
