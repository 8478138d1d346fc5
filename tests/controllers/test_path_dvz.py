"""The ``path_following_dvz`` architecture (seed 003) through the simulator: docs/seed003.md §6
properties 9-13 on the bundled scenes, the dynamic robot, finite paths, configuration checks."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from hybridnav.controllers.dvz import DVZGains
from hybridnav.controllers.path_dvz import PathFollowingDVZConfig, PathFollowingDVZGains
from hybridnav.data import scenario_path
from hybridnav.errors import ScenarioError
from hybridnav.reproduce.p003 import CLEARANCE_TOL, PROTOTYPE, law_along, mirror_gap, run_case
from hybridnav.scenario import load_scenario, scenario_from_dict
from hybridnav.scenario._yaml import load_yaml_text
from hybridnav.sim import simulate

GAINS = DVZGains()


def bundled(name: str) -> dict:
    return load_yaml_text(scenario_path(name).read_text())


@pytest.fixture(scope="module")
def scenes() -> dict[str, dict]:
    """The five docs/seed003.md §5 prototype scenes, simulated once (compiled: one loop for the
    five, as test_path_dvz_definition.py's; its Python loop gives the same events, that file)."""
    return {label: run_case(name, backend="compiled") for label, (name, _) in PROTOTYPE.items()}


# ------------------------------------------------------------------ configuration


def test_defaults_are_the_core_gains():
    cfg = PathFollowingDVZConfig.model_validate({"type": "path_following_dvz", "path": {"line": [0, 1, 0]},
                                                 "speed": 1.0})
    assert cfg.dvz_gains() == DVZGains()  # u_d = speed = 1, u_max = 1.5 speed = 1.5
    pf = cfg.path_following_gains()
    assert (pf.k1, pf.k2, pf.k3, pf.k4, pf.gamma_term) == (1.0, 1.0, 2.0, 1.0, True)
    fast = PathFollowingDVZConfig.model_validate({"type": "path_following_dvz", "path": {"line": [0, 1, 0]},
                                                  "speed": 2.0, "gains": {"literal_Id": True, "gamma_term": False}})
    g = fast.dvz_gains()
    assert (g.u_d, g.u_max, g.literal_Id, g.gamma_term) == (2.0, 3.0, True, False)
    assert set(PathFollowingDVZGains.model_fields) - {"k3", "k4"} == {
        f for f in DVZGains.__dataclass_fields__ if f != "u_d"}


def _scene(**controller) -> dict:
    data = bundled("003-offset-obstacle")
    data["robots"][0]["controller"].update(controller)
    return data


@pytest.mark.parametrize("changes, where, message", [
    ({"gains": {"theta_a": "100 deg"}}, "controller.gains", "theta_a must lie in (0, pi/2]"),
    ({"gains": {"rho": 1.0}}, "controller.gains", "rho must be < 1"),
    ({"gains": {"corner_exit_eps": 0.5}}, "controller.gains", "corner_exit_eps must be <="),
    ({"gains": {"r_c": 3.0}}, "controller.gains", "r_c must be <= r_max"),
    ({"gains": {"min_corner_angle": "200 deg"}}, "controller.gains", "min_corner_angle must lie in (0, pi]"),
    ({"gains": {"K_rOA": -1.0}}, "controller.gains.K_rOA", "greater than 0"),
    ({"gains": {"K_rOa": 1.0}}, "controller.gains.K_rOa", "did you mean 'K_rOA'"),
    ({"speed": 0.1}, "robots[0].controller", "gains.u_min <= speed <= gains.u_max"),
    ({"speed": 1.0, "gains": {"u_max": 0.9}}, "robots[0].controller", "u_max = 0.9"),
    ({"path": {"line": [0, 1, 0], "circle": {"center": [0, 0], "radius": 2}}}, "controller.path", "exactly one"),
    ({"path": {"circle": {"center": [0, 0], "radius": 2, "direction": "up"}}}, "controller.path.circle.direction",
     "'ccw' or 'cw'"),
    ({"path": {"waypoints": [[0, 0], [5, 0], [0, 0]]}}, "controller.path", "waypoint"),
    ({"dynamic_law": "pid"}, "controller.dynamic_law", "backstepping"),
])
def test_bad_configurations_name_the_field(changes, where, message):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_scene(**changes))
    text = str(info.value)
    assert where in text and message in text, text


def test_a_zone_beyond_the_sensor_range_is_a_warning():
    scenario = scenario_from_dict(_scene(gains={"K_cx": 2.0}))
    assert any("controller.gains.K_cx" in path and "beyond the range" in msg for path, msg in scenario.warnings)
    assert not scenario_from_dict(_scene()).warnings


def test_the_belt_is_required():
    data = _scene()
    data["robots"][0].pop("sensors")
    with pytest.raises(ScenarioError, match="reads range sensors"):
        scenario_from_dict(data)
    data["robots"][0]["sensors"] = [{"range_ring": {"preset": "khepera3"}}]
    data["robots"][0]["controller"]["sensor"] = "khepera3"
    with pytest.raises(ScenarioError, match="rays from the robot centre, evenly spaced"):
        simulate(scenario_from_dict(data), duration=0.1)
    data["robots"][0]["controller"]["sensor"] = "lidar"
    with pytest.raises(ScenarioError, match="carries \\['khepera3'\\]"):
        simulate(scenario_from_dict(data), duration=0.1)


def test_the_corner_angle_must_exceed_the_ray_spacing():
    with pytest.raises(ScenarioError, match="must exceed the ray spacing 11.25 deg of sensor 'belt32'") as info:
        simulate(scenario_from_dict(_scene(gains={"min_corner_angle": "10 deg"})), duration=0.1)
    assert info.value.path == "robots[0].controller.gains.min_corner_angle"  # the full field path (loader)
    for angle in ("12 deg", math.pi):  # pi reads the raw ranges
        simulate(scenario_from_dict(_scene(gains={"min_corner_angle": angle})), duration=0.1)


# ------------------------------------------------------------------ docs/seed003.md §6 properties 9-12


def test_property_9_no_collision_and_the_prototype_clearances(scenes):
    for label, (_, reported) in PROTOTYPE.items():
        case = scenes[label]
        assert not case["metrics"]["collided"], label
        assert case["clearance"] > case["radius"], label  # centre to surface above the robot radius
        assert case["clearance"] == pytest.approx(reported, abs=CLEARANCE_TOL), label


def test_property_10_return_to_path_and_no_corner_for_an_offset_obstacle(scenes):
    for label, case in scenes.items():
        law = case["law"]
        assert abs(law["y1"][-1]) < 0.05 and abs(law["psi"][-1]) < 0.05, label
        assert abs(case["speed"][-1, 0] - GAINS.u_d) < 0.01, label  # and back at cruise speed
        assert law["y1"].min() < -0.5 or law["y1"].max() > 0.5, label  # it did go round
    offset = scenes["offset circle"]
    assert offset["metrics"]["switches"] == 0 and not (offset["mode"] == "corner").any()
    assert scenes["two circles"]["metrics"]["switches"] == 0


def test_property_11_speed_bounds_and_the_corner_law(scenes):
    corner_seen = 0
    for label, case in scenes.items():
        v, omega = case["speed"][:, 0], case["speed"][:, 1]
        assert np.all(v >= GAINS.u_min - 1e-12) and np.all(v <= GAINS.u_max + 1e-12), label
        assert np.all(np.abs(omega) <= GAINS.r_max + 1e-12), label
        corner = case["mode"] == "corner"
        corner_seen += int(corner.sum())
        np.testing.assert_allclose(np.abs(omega[corner]), GAINS.r_c, rtol=0, atol=1e-12)
        inside = corner[1:] & corner[:-1]
        assert np.all(np.diff(v)[inside] <= 0.0), label
        # the braking is u' = -K_uCORNER (u - u_min): one Euler step of it
        np.testing.assert_allclose(np.diff(v)[inside], -0.01 * GAINS.K_uCORNER * (v[:-1][inside] - GAINS.u_min),
                                   rtol=1e-9, atol=1e-12)
    assert corner_seen > 100


def test_the_simulated_commands_are_the_law_at_the_recorded_states(scenes):
    # the controller's memo of the law never hands a stale result to a flow
    for label, case in scenes.items():
        law = case["law"]
        np.testing.assert_allclose(case["speed"][:-1, 0], law["u"][:-1], rtol=0, atol=1e-12, err_msg=label)
        np.testing.assert_allclose(case["speed"][:-1, 1], law["r"][:-1], rtol=0, atol=1e-12, err_msg=label)
        np.testing.assert_allclose(np.diff(case["s"]), 0.01 * law["s_dot"][:-1], rtol=0, atol=1e-12, err_msg=label)


def test_property_12_u_trap(scenes):
    trap = scenes["U-trap"]
    assert trap["pose"][-1, 0] > 15.0 and not trap["metrics"]["collided"]  # escaped and rejoined
    assert trap["corner_time"] > 0.5
    events = trap["trace"].events_of(0)
    assert [e.reason for e in events] == ["both_sides_intruded", "one_side_clear"]
    assert (trap["law"]["s_dot"] < 0).any() and trap["backtrack"] > 0.3  # the target moves back
    assert trap["law"]["u"][trap["mode"] == "corner"].min() >= GAINS.u_min


@pytest.mark.slow  # four runs of 14 s; `reproduce 003` reports the same two gaps
def test_property_13_mirror_symmetry_holds_only_with_the_reference_desired_intrusion():
    data = bundled("003-offset-obstacle")
    data["robots"][0]["start"] = [0.0, 0.3, 0.2]  # no symmetry of its own
    assert mirror_gap(data, literal_Id=False, duration=14.0) < 1e-9
    assert mirror_gap(data, literal_Id=True, duration=14.0) > 1e-2


def test_batch_equals_single_runs_through_the_corner():
    """The compiled loop's batch (a few runs would take the Python loop, as single runs do)."""
    scenario = load_scenario(scenario_path("003-u-trap"))
    starts = np.array([[[0.0, 0.0, 0.0]], [[3.0, 0.4, -0.2]], [[2.0, -0.3, 0.1]]])
    batch = simulate(scenario, runs=3, initial_poses=starts, duration=12.0, backend="compiled")
    for run in range(3):
        single = simulate(scenario, runs=1, initial_poses=starts[run:run + 1], duration=12.0)
        np.testing.assert_allclose(single.pose[0], batch.pose[run], rtol=0, atol=1e-12)
        assert [(e.t, e.reason) for e in single.events_of(0)] == [(e.t, e.reason) for e in batch.events_of(run)]
    assert all(any(e.target == "corner" for e in batch.events_of(run)) for run in range(3))


# ------------------------------------------------------------------ dynamic robot


def test_dynamic_robot_backstepping_in_free_space():
    case = run_case("003-dynamic-robot")
    ctrl_cfg = case["scenario"].controllers[0]
    assert case["scenario"].spec.robots[0].model == "dynamic_unicycle" and ctrl_cfg.dynamic_law == "backstepping"
    assert not case["metrics"]["collided"] and case["clearance"] == pytest.approx(0.37, abs=0.03)
    law, v2 = case["law"], case["lyapunov"]
    assert v2[0] == pytest.approx(0.5)  # at rest: e_u = -u_d, V1 = 0
    free = (law["I"][1:] == 0.0) & (law["I"][:-1] == 0.0)
    assert free.sum() > 2000
    assert np.all(np.diff(v2)[free] <= 1e-12 * v2[:-1][free])  # V2 non-increasing in free space
    assert (np.diff(v2)[~free] > 0).any()  # the avoidance raises it
    assert v2[-1] < 1e-12 and abs(law["y1"][-1]) < 1e-3 and abs(case["speed"][-1, 0] - 1.0) < 1e-3
    v, u_cmd = case["speed"][:, 0], law["u"]
    assert np.all(u_cmd >= GAINS.u_min) and np.all(u_cmd <= GAINS.u_max)
    assert v.max() < GAINS.u_max


def test_dynamic_robot_with_the_velocity_loop():
    data = bundled("003-dynamic-robot")
    data["robots"][0]["controller"]["dynamic_law"] = "velocity_loop"
    data["sim"]["duration"] = 30.0
    case = run_case("", data=data)
    ctrl = simulate(scenario_from_dict(data), duration=0.01)  # builds; V1 is then the logged function
    assert ctrl.metrics[0]["robot"]["diagnostics"]["initial_lyapunov"] == pytest.approx(0.0)
    assert not case["metrics"]["collided"] and case["clearance"] == pytest.approx(0.37, abs=0.03)
    assert abs(case["law"]["y1"][-1]) < 0.05 and abs(case["law"]["psi"][-1]) < 0.05


# ------------------------------------------------------------------ paths


def test_curved_waypoint_path_stops_at_its_end():
    case = run_case("003-curved-path")
    m = case["metrics"]
    assert m["reached_goal"] and m["stop_reason"] == "goal_reached" and not m["collided"]
    assert case["mode"][-1] == "at_goal"
    assert np.hypot(*(np.array(m["final"][:2]) - (26.0, 6.0))) <= 0.1 + 1e-9
    path = case["scenario"].controllers[0].path.build()
    assert path.length - 0.2 < case["s"][-1] <= path.length  # the target is at the end, never past it


def test_circle_path_from_far_outside_heading_away():
    data = {
        "version": 1, "name": "circle",
        "robots": [{"name": "robot", "radius": 0.2, "start": [13.0, 0.0, -0.5 * math.pi],
                    "sensors": [{"range_ring": {"preset": "belt32"}}],
                    "controller": {"type": "path_following_dvz",
                                   "path": {"circle": {"center": [0.0, 0.0], "radius": 5.0}}, "speed": 1.0}}],
        "sim": {"dt": 0.01, "duration": 25.0, "integrator": "rk4", "stop": "duration"},
    }
    trace = simulate(scenario_from_dict(data))
    diagnostics = trace.metrics[0]["robot"]["diagnostics"]
    v1 = trace.lyapunov[0, 0]
    assert diagnostics["lyapunov_increases"] == 0 and v1[0] > 10.0 and v1[-1] < 1e-6
    radius = np.hypot(*trace.pose[0, 0, -1, :2])
    assert radius == pytest.approx(5.0, abs=1e-3)
    s = trace.controller_state[0][0, :, 0]
    assert np.abs(np.diff(s)).max() < 0.02 and s[-1] > 10.0  # the target moves on continuously


def test_events_and_lyapunov_logging_in_both_modes(scenes):
    case = scenes["circle on the path"]
    events = case["trace"].events_of(0)
    assert [e.target for e in events] == ["corner", "nominal"]
    assert "I_l=" in events[0].detail and "u=" in events[0].detail and "u_corner=" in events[1].detail
    assert np.isfinite(case["lyapunov"]).all()
    np.testing.assert_allclose(case["lyapunov"][case["mode"] == "corner"],
                               case["law"]["V1"][case["mode"] == "corner"], rtol=1e-12)
    assert case["metrics"]["diagnostics"]["switches_per_second"] < 0.1


def test_law_along_rebuilds_the_controller_view():
    scenario = load_scenario(scenario_path("003-obstacle-on-path"))
    trace = simulate(scenario, duration=9.0)
    law = law_along(scenario, trace)
    assert law["I"].shape == trace.t.shape and (law["I"] > 0).any() and law["I"][0] == 0.0
    np.testing.assert_allclose(trace.lyapunov[0, 0], law["V1"], rtol=1e-12, atol=1e-15)


def test_scenes_are_deterministic():
    scenario = load_scenario(scenario_path("003-wall"))
    a = simulate(scenario, duration=5.0)
    b = simulate(copy.deepcopy(scenario), duration=5.0)
    np.testing.assert_array_equal(a.pose, b.pose)
