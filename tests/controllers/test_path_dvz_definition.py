"""``path_following_dvz`` as a definition: its backends and its derived stages (its lowerings law by
law: tests/test_check_controller.py)."""

from __future__ import annotations

import numpy as np
import pytest

from hybridnav.controllers.dvz import corner_ranges
from hybridnav.controllers.path_dvz import PathDVZController
from hybridnav.data import scenario_path
from hybridnav.laws import lower, scalar_xp
from hybridnav.scenario import build_groups, build_world, load_scenario, scenario_from_dict
from hybridnav.sim import simulate


def _agree(scenario, backends, **kwargs) -> tuple[list[tuple], object]:
    """The events of ``scenario`` simulated on each backend (identical; poses and speeds equal to
    1e-9), and the first backend's trace."""
    traces = {backend: simulate(scenario, backend=backend, **kwargs) for backend in backends}
    reference = traces[backends[0]]
    events = [(e.t, e.source, e.target, e.reason, e.detail) for e in reference.events]
    for backend, trace in traces.items():
        assert [(e.t, e.source, e.target, e.reason, e.detail) for e in trace.events] == events, backend
        np.testing.assert_allclose(trace.pose, reference.pose, rtol=0.0, atol=1e-9, err_msg=backend)
        np.testing.assert_allclose(trace.speed, reference.speed, rtol=0.0, atol=1e-9, err_msg=backend)
    return events, reference


def test_numpy_python_and_compiled_loops_agree_through_the_corner():
    """003-obstacle-on-path from 7 m: into the corner mode and out again (at 1.12 s and 1.43 s)."""
    scenario = load_scenario(scenario_path("003-obstacle-on-path"))
    events, _ = _agree(scenario, ("numpy", "scalar", "compiled"), duration=1.6,
                    initial_poses=np.array([[[7.0, 0.0, 0.0]]]))
    assert [(e[0], e[3]) for e in events] == [(1.12, "both_sides_intruded"), (1.43, "one_side_clear")]


def test_numpy_and_python_loop_agree_on_a_waypoint_path_through_the_corner():
    """003-curved-path from near its corner (at 0.83 s and 0.99 s)."""
    scenario = load_scenario(scenario_path("003-curved-path"))
    events, _ = _agree(scenario, ("numpy", "scalar"), duration=1.1, initial_poses=np.array([[[3.74, 0.015, -0.026]]]))
    assert [e[3] for e in events] == ["both_sides_intruded", "one_side_clear"]


def test_force_output_in_the_python_loop():
    """A dynamic robot with the backstepping force law (free zone) and the velocity loop (zone
    intruded from 0.1 s) on 003-dynamic-robot from 7.6 m; and on a waypoint path whose end it
    reaches, where the stopped robot brakes through the model's velocity loop."""
    scenario = load_scenario(scenario_path("003-dynamic-robot"))
    _agree(scenario, ("numpy", "scalar"), duration=0.6, initial_poses=np.array([[[7.6, 0.0, 0.0]]]))
    data = {"version": 1, "name": "dynamic-stop",
            "robots": [{"name": "robot", "model": "dynamic_unicycle", "mass": 10.0, "inertia": 0.5, "radius": 0.2,
                        "start": [0.0, 0.0, 0.0], "sensors": [{"range_ring": {"preset": "belt32"}}],
                        "controller": {"type": "path_following_dvz", "speed": 1.0, "dynamic_law": "backstepping",
                                       "path": {"waypoints": [[0.0, 0.0], [0.5, 0.1], [1.0, 0.0]]}}}],
            "sim": {"dt": 0.01, "duration": 1.6, "stop": "duration"}}
    events, trace = _agree(scenario_from_dict(data), ("numpy", "scalar"))
    assert [(e[0], e[3]) for e in events] == [(1.37, "goal_reached")]
    speed = trace.speed[0, 0, :, 0]
    assert speed[130] > 1.0 and 0.0 < speed[-1] < 0.05 and np.all(np.diff(speed[138:]) < 0.0)  # braking


@pytest.mark.slow
@pytest.mark.parametrize("name", ["003-curved-path", "003-dynamic-robot", "003-obstacle-on-path",
                                  "003-offset-obstacle", "003-two-circles", "003-u-trap", "003-wall"])
def test_every_seed_003_scenario_compiled_equals_python(name):
    """Whole scenarios: the compiled loop as the Python one (and the NumPy reference over the first 3 s)."""
    scenario = load_scenario(scenario_path(name))
    _agree(scenario, ("scalar", "compiled"))
    _agree(scenario, ("scalar", "numpy"), duration=3.0)


def test_the_belt_correction_is_corner_ranges_on_every_lowering():
    """The derived stage ``y.belt`` is :func:`corner_ranges` (NumPy columns bit-equal; Python floats)."""
    scenario = load_scenario(scenario_path("003-u-trap"))
    ctrl = build_groups(scenario, build_world(scenario.spec.world))[0].controller
    assert isinstance(ctrl, PathDVZController)
    rng = np.random.default_rng(3)
    ranges = np.where(rng.uniform(size=(20, 32)) < 0.6, rng.uniform(0.2, 3.0, (20, 32)), np.inf)
    expected = corner_ranges(ranges, ctrl.bearings, ctrl.gains.min_corner_angle, max_range=ctrl.max_range)
    assert not np.array_equal(expected, ranges)
    definition = ctrl.definition
    z = np.tile([[0.0], [1.0], [0.0], [1.0]], (1, 20))  # s, u_pf, u_oa, u_corner
    y = definition.perceived({"range_ring": ranges.T}, np.zeros((3, 20)), ctrl.params, z)
    np.testing.assert_array_equal(np.array(y.belt).T, expected)
    belt, zone = definition.derived_stages
    assert not belt.reads_state and zone.reads_state
    derive = lower(belt.derive, scalar_xp)
    for row in range(20):
        values = derive(None, None, definition.stage_types[0](ranges[row]), ctrl.params)
        np.testing.assert_allclose(values, expected[row], rtol=1e-12, atol=0.0)
