"""``path_following_dvz`` as a definition: its backends and its belt stage (its lowerings law by law:
tests/test_check_controller.py)."""

from __future__ import annotations

import numpy as np

from hybridnav.controllers.dvz import corner_ranges
from hybridnav.controllers.path_dvz import PathDVZController
from hybridnav.data import scenario_path
from hybridnav.laws import lower, scalar_xp
from hybridnav.scenario import build_groups, build_world, load_scenario
from hybridnav.sim import simulate


def test_numpy_and_python_loop_agree_through_the_corner():
    """Into the corner mode and out again (at 4.73 s and 4.88 s) on a waypoint path."""
    scenario = load_scenario(scenario_path("003-curved-path"))
    reference = simulate(scenario, duration=5.0, backend="numpy")
    python = simulate(scenario, duration=5.0, backend="scalar")
    events = [(e.t, e.source, e.target, e.reason, e.detail) for e in reference.events]
    assert [e[3] for e in events] == ["both_sides_intruded", "one_side_clear"]
    assert events == [(e.t, e.source, e.target, e.reason, e.detail) for e in python.events]
    np.testing.assert_allclose(python.pose, reference.pose, rtol=0.0, atol=1e-9)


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
