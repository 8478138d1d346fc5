"""Seed 002, Egerstedt's GTG / AO / blended / follow-wall navigation (``gtg_ao_fw``).

Point-model laws against their formulas, the cached sensor summary against the plain
computation, a property test of the automaton (after every jump the target mode's entry
condition holds, resets included), docs/seed002.md §2.5 checks 5-6 on the bundled navigation scenario,
the U-trap, corridor and office worlds, the X80SV, batch == loop, the goal-enclosure check and bad
input.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from hybridnav.controllers.egerstedt import (
    AVOID_OBSTACLE,
    BLENDED,
    FOLLOW_WALL_CCW,
    FOLLOW_WALL_CW,
    GO_TO_GOAL,
    avoid_obstacle_input,
    blend_weight,
    clear_shot,
    follow_wall_input,
    go_to_goal_input,
    obstacle_distance,
    sensor_summary,
    wall_estimate,
)
from hybridnav.data import scenario_path
from hybridnav.errors import ScenarioError
from hybridnav.hybrid import AT_GOAL, Context
from hybridnav.laws import RANGE_RING
from hybridnav.reproduce.p002 import blend_weights, follow_wall_exits
from hybridnav.scenario import build_groups, build_world, load_scenario, scenario_from_dict
from hybridnav.sim import simulate
from hybridnav.worlds import goal_reachability_warnings, reachable

REASONS = {"goal_reached", "unsafe", "obstacle_cleared", "goal_closer_than_obstacle", "safe_distance",
           "at_obstacle", "progress_and_clear_shot", "obstacle_sensed"}
WALLS = (FOLLOW_WALL_CW, FOLLOW_WALL_CCW)


def _scenario(world: dict, start, goal=(1.0, 1.0), *, duration: float = 5.0, controller: dict | None = None,
              robot: dict | None = None) -> dict:
    ctrl = {"type": "gtg_ao_fw", "goal": list(goal), **(controller or {})}
    rb = {"name": "robot", "preset": "khepera3", "start": list(start), "controller": ctrl, **(robot or {})}
    return {"version": 1, "name": "gtg", "world": world, "robots": [rb], "sim": {"dt": 0.01, "duration": duration}}


# ----------------------------------------------------------------------------- references
# Plain NumPy formulas of docs/seed002.md §2.3, written independently of the laws: what the laws
# and the automaton are checked against.
def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)


def _gtg_reference(p: np.ndarray, goal: np.ndarray, v0: float, a: float) -> np.ndarray:
    """``v0 (1 - exp(-a |e|^2)) e / |e|`` for points ``p (n, 2)``."""
    e = goal - p
    r = _norm(e)
    return e * (v0 * -np.expm1(-a * r * r) / np.maximum(r, 1e-12))[:, None]


def _ao_reference(p, points, weights, fallback, c, eps) -> np.ndarray:
    """Direction of the weighted point pushes ``K(d) (p - p_i)``, ``K(d) = c / (d (d^2 + eps))``,
    size of the nearest one's push; the fallback point pushes where no weight is positive."""
    e = p[:, None, :] - points
    d = _norm(e)
    total = np.einsum("nk,nkj->nj", weights, e * (c / (np.maximum(d, 1e-12) * (d * d + eps)))[..., None])
    d_min = np.min(np.where(weights > 0, d, np.inf), axis=1)
    none = ~np.isfinite(d_min)
    ef = p - fallback
    df = _norm(ef)
    total[none] = (ef * (c / (np.maximum(df, 1e-12) * (df * df + eps)))[:, None])[none]
    d_min[none] = df[none]
    return total * ((c / (d_min * d_min + eps)) / np.maximum(_norm(total), 1e-12))[:, None]


def _seen(ctrl, x: np.ndarray, ranges: np.ndarray, z: np.ndarray) -> dict:
    """The reference perception of robots ``x (n, 3)`` with readings ``ranges (n, K)`` and memory ``z``."""
    g, ring = ctrl.gains, ctrl.ring
    points = ring.hit_points(x, ranges)
    sensed = ranges < ring.max_range
    p = x[:, :2]
    u_gtg = _gtg_reference(p, ctrl.goal, g.v0, g.a)
    u_ao = _ao_reference(p, points, sensed * 1.0, z[:, 3:5], g.c_ao, g.eps_ao)
    shot = np.sum(u_ao * u_gtg, axis=1) / np.maximum(_norm(u_ao) * _norm(u_gtg), 1e-12)
    d = _norm(points - p[:, None, :])
    obstacle = np.where(sensed.any(axis=1), np.min(np.where(sensed, d, np.inf), axis=1), _norm(p - z[:, 3:5]))
    return {"points": points, "sensed": sensed, "u_gtg": u_gtg, "u_ao": u_ao, "shot": shot, "obstacle": obstacle,
            "goal_distance": _norm(ctrl.goal - p), "delta": ranges.min(axis=1)}


def _y(x: np.ndarray, ranges: np.ndarray, params):
    """The laws' perception of robots ``x (n, 3)`` with readings ``(n, K)`` (NumPy: ``y.ranges``
    is ``(K, n)``; the ring's summary derived)."""
    from hybridnav.controllers.egerstedt import GTG_AO_FW

    return GTG_AO_FW.perceived({RANGE_RING.name: ranges.T}, x.T, params)


# ----------------------------------------------------------------------------- contexts
WORLD = {"bounds": [[-1.0, -1.0], [2.0, 2.0]],
         "obstacles": [{"polygon": {"points": [[0.3, 0.2], [0.6, 0.2], [0.6, 0.5], [0.3, 0.5]]}, "id": "box"},
                       {"polygon": {"points": [[-0.4, 0.9], [0.2, 0.9], [0.2, 0.95], [-0.4, 0.95]]}, "id": "wall"}]}


@pytest.fixture(scope="module")
def built():
    scenario = scenario_from_dict(_scenario(WORLD, (0.0, 0.0, 0.0)))
    world = build_world(scenario.spec.world)
    group = build_groups(scenario, world)[0]
    return group.controller, group.sensors["khepera3"], world


def _context(ctrl, ring, world, x, z=None, t=0.0):
    x = np.atleast_2d(np.asarray(x, float))
    ctx = Context(t=t, x=x, z=np.zeros((x.shape[0], ctrl.nz)), ranges={"khepera3": ring.measure(x, world)},
                  ray_poses={"khepera3": ring.ray_poses(x)}, world=world, dt=0.01, index=np.arange(x.shape[0]))
    return replace(ctx, z=ctrl.initial_state(x, ctx) if z is None else z)


# ----------------------------------------------------------------------------- point-model laws
def test_go_to_goal_gain_shape(built):
    ctrl, _, _ = built
    x = np.array([[0.0, 0.0, 0.0], [0.9, 1.0, 1.0], [1.0, 1.0, 2.0]])
    ux, uy = go_to_goal_input(x.T, ctrl.params)
    r = np.hypot(*(np.array([1.0, 1.0]) - x[:, :2]).T)
    np.testing.assert_allclose(np.hypot(ux, uy), 0.1 * (1 - np.exp(-25 * r * r)), atol=1e-15)
    assert ux[0] > 0 and uy[0] > 0 and ux[2] == uy[2] == 0


def test_the_sensor_summary_and_avoid_obstacle_equal_the_reference(built):
    """The laws' one pass over the rays against the plain formulas, for robots near, far from and
    inside sensing range of obstacles, and with a remembered point where nothing pushes."""
    ctrl, ring, world = built
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(-0.8, 1.8, 200), rng.uniform(-0.8, 1.8, 200), rng.uniform(-9, 9, 200)])
    ranges = ring.measure(x, world)
    z = np.zeros((200, ctrl.nz))
    z[:, 3:5] = x[:, :2] + rng.uniform(-0.3, 0.3, (200, 2))
    ref = _seen(ctrl, x, ranges, z)
    assert 0 < ref["sensed"].any(axis=1).sum() < 200  # some robots sense something, some do not
    delta, nearest, pushing, _, _ = sensor_summary(x.T, None, _y(x, ranges, ctrl.params), ctrl.params)
    np.testing.assert_array_equal(delta, ref["delta"])
    np.testing.assert_allclose(np.where(ref["sensed"].any(axis=1), nearest, 0.0),
                               np.where(ref["sensed"].any(axis=1), ref["obstacle"], 0.0), rtol=1e-12)
    assert np.array_equal(np.isfinite(pushing), ref["sensed"].any(axis=1))
    y = _y(x, ranges, ctrl.params)
    u_ao = np.column_stack(avoid_obstacle_input(x.T, z.T, y, ctrl.params))
    np.testing.assert_allclose(u_ao, ref["u_ao"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(clear_shot(x.T, z.T, y, ctrl.params), ref["shot"], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(obstacle_distance(x.T, z.T, y, ctrl.params), ref["obstacle"], rtol=1e-12)


def test_avoid_obstacle_size_is_the_nearest_push(built):
    """Two rays see points at 0.2 and 0.3 m: ``||u_AO|| = c / (0.2^2 + eps)`` (the nearest one's),
    pointing away from both; with nothing sensed the remembered point pushes."""
    ctrl, ring, _ = built
    p = ctrl.params
    ranges = np.array(ring.max_range, dtype=float)[None, :].copy()
    x = np.zeros((1, 3))
    origins = ring.ray_poses(x)[0]
    # rays 0 and 1 read what puts their points at distance 0.2 and 0.3 from the centre
    for k, d in ((0, 0.2), (1, 0.3)):
        ox, oy, angle = origins[k]
        along = ox * np.cos(angle) + oy * np.sin(angle)
        ranges[0, k] = -along + np.sqrt(along ** 2 - (ox ** 2 + oy ** 2 - d ** 2))
    z = np.zeros((1, ctrl.nz))
    ux, uy = avoid_obstacle_input(x.T, z.T, _y(x, ranges, p), p)
    assert np.hypot(ux, uy)[0] == pytest.approx(0.002 / (0.04 + 0.01))
    nothing = np.array(ring.max_range, dtype=float)[None, :]
    z[0, 3:5] = [0.0, -0.1]
    ux, uy = avoid_obstacle_input(x.T, z.T, _y(x, nothing, p), p)
    np.testing.assert_allclose([ux[0], uy[0]], [0.0, 0.002 / (0.01 + 0.01)])


@given(st.floats(0.0, 10.0), st.floats(0.01, 100.0))
def test_blend_weight_in_unit_interval_and_monotone(delta, beta):
    s = blend_weight(np.array([delta, delta + 0.1]), beta)
    assert 0.0 <= s[0] <= s[1] <= 1.0


def test_follow_wall_direction_is_geometric(built):
    """Wall x = 0 east of the robot: clockwise (wall on the right) goes north."""
    p = built[0].params
    nx, ny = np.array([-1.0]), np.array([0.0])  # from the wall to the robot
    cw = np.array(follow_wall_input(nx, ny, np.array([0.17]), -1.0, p))[:, 0]
    ccw = np.array(follow_wall_input(nx, ny, np.array([0.17]), +1.0, p))[:, 0]
    np.testing.assert_allclose(cw, [0.0, 0.1], atol=1e-15)
    np.testing.assert_allclose(ccw, [0.0, -0.1], atol=1e-15)
    # too far from the wall: turn towards it; too close: away
    far = np.array(follow_wall_input(nx, ny, np.array([0.3]), -1.0, p))[:, 0]
    near = np.array(follow_wall_input(nx, ny, np.array([0.1]), -1.0, p))[:, 0]
    assert far[0] > 0 > near[0]
    assert np.hypot(*far) == pytest.approx(0.1)


def test_wall_estimate_line_point_and_memory(built):
    """A wall x = 0.2 seen by two left rays gives the line; one ray, that point; none, the memory."""
    ctrl, ring, _ = built
    x = np.zeros((3, 3))
    x[:, 2] = -np.pi / 2  # facing south: the left rays look east
    origins = ring.ray_poses(x)
    left = np.flatnonzero(np.sin(ring.rays[:, 2]) > 1e-9)
    ranges = np.tile(np.array(ring.max_range, dtype=float), (3, 1))
    for k in left[:2]:
        ox, _, angle = origins[0, k]
        ranges[0, k] = (0.2 - ox) / np.cos(angle)
    ranges[1, left[0]] = ranges[0, left[0]]
    z = np.zeros((3, ctrl.nz))
    z[:, 3:5] = [0.0, -0.4]
    nx, ny, distance, count, _, _ = wall_estimate(x.T, z.T, _y(x, ranges, ctrl.params), ctrl.params, 1.0)
    assert count.tolist() == [2.0, 1.0, 0.0]
    np.testing.assert_allclose([nx[0], ny[0], distance[0]], [-1.0, 0.0, 0.2], atol=1e-12)  # the perpendicular foot
    point = ring.hit_points(x[1:2], ranges[1:2])[0, left[0]]
    assert distance[1] == pytest.approx(np.hypot(*point))
    np.testing.assert_allclose([nx[2], ny[2], distance[2]], [0.0, 1.0, 0.4])


# ----------------------------------------------------------------------------- automaton property
def _entry_holds(ctrl, source: str, target: str, pre: Context, post: Context) -> bool:
    """The entry condition of ``target`` when entered from ``source``, from the reference functions."""
    g = ctrl.gains
    x = pre.x[:, :2]
    ranges = pre.ranges["khepera3"]
    seen = _seen(ctrl, pre.x, ranges, pre.z)
    delta = ranges.min(axis=1)[0]
    points, sensed = seen["points"], seen["sensed"]
    goal_distance = float(seen["goal_distance"][0])
    u_gtg, u_ao = seen["u_gtg"], seen["u_ao"]
    shot = float(seen["shot"][0])
    obstacle = float(seen["obstacle"][0])
    blocking = obstacle < goal_distance - g.blocking_margin
    cw = bool(u_gtg[0, 0] * u_ao[0, 1] - u_gtg[0, 1] * u_ao[0, 0] > 0)
    side_pre, side_post = pre.z[0, 5], post.z[0, 5]
    rejoining = np.hypot(*(x[0] - pre.z[0, 6:8])) <= g.d_rejoin
    approach = source in (GO_TO_GOAL, BLENDED)
    kept = post.z[0, 2] == pre.z[0, 2]
    if target == AT_GOAL:
        return goal_distance <= ctrl.goal_radius
    if target == AVOID_OBSTACLE:
        if approach and not rejoining:  # a new obstacle episode
            return delta < g.d_unsafe and post.z[0, 2] == pytest.approx(goal_distance) and side_post == 0
        return delta < g.d_unsafe and kept and side_post == side_pre
    if target in WALLS:
        want_cw = target == FOLLOW_WALL_CW
        if approach:
            decided = side_pre < 0 if (rejoining and side_pre != 0) else cw
            ok = delta <= g.d_at_obstacle and shot <= 0 and blocking and decided == want_cw
            ok &= kept if rejoining else post.z[0, 2] == pytest.approx(goal_distance)
        else:
            decided = cw if side_pre == 0 else side_pre < 0
            ok = g.d_safe <= delta <= g.d_at_obstacle and decided == want_cw and kept
        nearest = points[0][np.argmin(np.where(sensed[0], ranges[0], np.inf))]
        return bool(ok and side_post == (-1.0 if want_cw else 1.0) and np.allclose(post.z[0, 3:5], nearest))
    if target == BLENDED:
        return delta < g.d_blend and blocking
    if target == GO_TO_GOAL:
        goal_closer = goal_distance < obstacle
        exit_recorded = np.allclose(post.z[0, 6:8], x[0])
        if source in WALLS:
            angle = pre.ray_poses["khepera3"][0, :, 2]
            towards = np.cos(angle - math.atan2(*(ctrl.goal - x[0])[::-1])) > math.cos(g.clear_shot_cone)
            way_free = towards.any() and not (towards & (ranges[0] < g.d_at_obstacle)).any()
            return bool(goal_distance < pre.z[0, 2] - g.progress_margin and shot > g.clear_shot_margin and way_free
                        and exit_recorded)
        if source == AVOID_OBSTACLE:
            return bool((delta > g.d_at_obstacle or (delta >= g.d_safe and goal_closer)) and exit_recorded)
        gone = np.hypot(*(x[0] - pre.z[0, 3:5])) > g.d_wall_max
        return bool((not sensed[0].any() and gone) or goal_closer)
    raise AssertionError(f"unknown target {target}")


def _near_the_box():
    """Positions whose body clears the box's edges by 0.005-0.18 m (where the IR ring sees it)."""
    edge = st.sampled_from([(0, 1), (0, -1), (1, 1), (1, -1)])
    return st.builds(lambda e, u, gap: ((0.45 + e[1] * (0.15 + 0.0565 + gap), 0.2 + 0.3 * u) if e[0] == 0 else
                                        (0.3 + 0.3 * u, 0.35 + e[1] * (0.15 + 0.0565 + gap))),
                     edge, st.floats(-0.2, 1.2), st.floats(0.005, 0.18))


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(xy=st.one_of(_near_the_box(), _near_the_box(), _near_the_box(),
                    st.tuples(st.floats(-0.2, 1.3), st.floats(-0.3, 1.3))),
       theta=st.floats(-math.pi, math.pi), d_tau=st.floats(0.0, 2.0),
       mem=st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4)),
       exit_offset=st.one_of(st.none(), st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4))),
       side=st.sampled_from([-1.0, 0.0, 1.0]), mode=st.integers(0, 4))
def test_every_jump_lands_in_a_mode_whose_entry_condition_holds(built, xy, theta, d_tau, mem, exit_offset, side,
                                                               mode):
    ctrl, ring, world = built
    x, y = xy
    clearance, _ = world.disc_clearance(np.array([[x, y]]), 0.0565)
    assume(clearance[0] > 0.005)
    ctx = _context(ctrl, ring, world, [x, y, theta])
    z = ctx.z.copy()
    z[0, 2], z[0, 3], z[0, 4], z[0, 5] = d_tau, x + mem[0], y + mem[1], side
    if exit_offset is not None:  # left a wall near here (or not: initial_state puts it far away)
        z[0, 6], z[0, 7] = x + exit_offset[0], y + exit_offset[1]
    ctx = replace(ctx, z=z)
    names = ctrl.automaton.mode_names
    q = names[mode]
    for _ in range(10):  # the simulator's jump loop for one robot: first firing transition, repeat
        fired = next((tr for tr in ctrl.automaton.transitions if tr.leaves(q) and tr.guard(ctx)[0]), None)
        if fired is None:
            break
        assert fired.reason in REASONS
        event(f"{q} -> {fired.target}")
        post = replace(ctx, z=fired.reset(ctx)) if fired.reset is not None else ctx
        assert _entry_holds(ctrl, q, fired.target, ctx, post), (q, fired.target, fired.reason)
        q, ctx = fired.target, post
    else:
        raise AssertionError("more than 10 jumps at one instant")


# ----------------------------------------------------------------------------- bundled navigation
@pytest.fixture(scope="module")
def navigation():
    scenario = load_scenario(scenario_path("002-navigation"))
    return scenario, simulate(scenario)


def test_navigation_reaches_the_goal_without_contact(navigation):
    """Checks 5 and 6: within delta of the goal, no contact, final point within 0.04 of (1, 1)."""
    _, trace = navigation
    m = trace.metrics[0]["robot"]
    assert m["reached_goal"] and not m["collided"] and m["min_clearance"] > 0.05
    assert np.hypot(m["final"][0] - 1.0, m["final"][1] - 1.0) <= 0.04
    assert 20.0 < m["t_goal"] < 45.0  # paper: about 35 s
    assert {e.reason for e in trace.events} <= REASONS
    modes = {trace.mode_names[0][q] for q in trace.mode[0, 0]}
    assert {GO_TO_GOAL, BLENDED, AT_GOAL} <= modes and modes & set(WALLS)


def test_navigation_leaves_the_wall_only_with_progress_and_a_clear_shot(navigation):
    _, trace = navigation
    exits = follow_wall_exits(trace)
    assert exits, "the scenario follows a wall"
    for e in exits:
        assert e["distance"] < e["d_tau"] and e["shot"] > 0, e


def test_navigation_blend_weight_stays_in_the_unit_interval(navigation):
    _, trace = navigation
    sigma = blend_weights(trace)
    assert sigma.size > 0
    assert sigma.min() >= 0.0 and sigma.max() <= 1.0


def test_recorded_jumps_satisfy_the_entry_conditions(navigation):
    """The property of the automaton test, on the recorded run (the last jump of each instant)."""
    _, trace = navigation
    from hybridnav.controllers.egerstedt import replay_perception

    last = {}
    for e in trace.events:
        last[e.t] = e
    for t, e in last.items():
        k = int(np.argmin(np.abs(trace.t - t)))
        seen = replay_perception(trace, [k])
        g = seen.gains
        if e.target in WALLS:
            assert seen.delta[0] <= g.d_at_obstacle
        elif e.target == GO_TO_GOAL and e.source in WALLS:
            assert seen.goal_distance[0] < seen.z[0, 2] and seen.shot[0] > g.clear_shot_margin
        elif e.target == BLENDED:
            assert seen.delta[0] < g.d_blend and seen.blocking[0]
        elif e.target == AT_GOAL:
            assert seen.goal_distance[0] <= seen.controller.goal_radius


def test_gtg_lyapunov_decreases_with_the_offset_point_mapping():
    """With ``p' = u`` exactly (offset point, no saturation) V = ||e||^2/2 never increases in GTG."""
    data = _scenario({"obstacles": []}, (0.0, 0.0, 2.0), (1.0, 0.5), duration=30.0,
                     controller={"mapping": "offset_point"})
    trace = simulate(scenario_from_dict(data))
    m = trace.metrics[0]["robot"]
    assert m["reached_goal"]
    assert m["diagnostics"]["lyapunov_increases"] == 0
    v = trace.lyapunov[0, 0, : int(trace.n_recorded[0]) - 1]
    assert np.all(np.diff(v) <= 1e-12) and v[0] > v[-1]


def sampled(scenario, period: float = 0.02):
    """The scenario with its controller sampled at ``1 / period`` (zero-order hold, as on the robot
    and in sim.I.am) and ``dt = period``: about four times faster to simulate."""
    data = scenario.spec.model_dump(mode="python")
    data["robots"][0]["controller"]["period"] = period
    data["sim"]["dt"] = period
    return scenario_from_dict(data)


WORLDS = ["002-u-trap", "002-corridor", "002-office", "002-navigation-x80sv"]


@pytest.mark.parametrize("name, exact", [(n, False) for n in WORLDS]
                         + [pytest.param(n, True, marks=pytest.mark.slow) for n in WORLDS])
def test_bundled_worlds_reach_the_goal_without_contact(name, exact):
    scenario = load_scenario(scenario_path(name))
    trace = simulate(scenario if exact else sampled(scenario))
    m = trace.metrics[0][trace.robot_names[0]]
    assert m["reached_goal"] and not m["collided"], m
    assert trace.failure[0] is None
    modes = {trace.mode_names[0][q] for q in trace.mode[0, 0]}
    assert modes & set(WALLS), "the obstacle needs wall following"
    for e in follow_wall_exits(trace):
        assert e["distance"] < e["d_tau"] and e["shot"] > 0, e
    assert m["switches"] / m["t_end"] < 3.0


@pytest.mark.slow
def test_offset_point_mapping_navigates_the_u_trap():
    data = load_scenario(scenario_path("002-u-trap")).spec.model_dump(mode="python")
    data["robots"][0]["controller"]["mapping"] = "offset_point"
    m = simulate(scenario_from_dict(data)).metrics[0]["robot"]
    assert m["reached_goal"] and not m["collided"]


def test_batch_of_runs_equals_single_runs():
    scenario = load_scenario(scenario_path("002-navigation"))
    poses = np.array([[[0.0, 0.0, 0.0]], [[0.2, 0.0, 0.9]], [[0.55, -0.15, 2.0]]])
    batch = simulate(scenario, runs=3, initial_poses=poses, duration=5.0, backend="scalar")
    assert len({e.reason for e in batch.events}) >= 2
    for r in range(3):
        one = simulate(scenario, runs=1, initial_poses=poses[r:r + 1], duration=5.0, backend="scalar")
        n = int(one.n_recorded[0])
        np.testing.assert_array_equal(one.pose[0, :, :n], batch.pose[r, :, :n])
        assert [(e.t, e.target, e.reason) for e in one.events] == [(e.t, e.target, e.reason) for e in batch.events_of(r)]


def test_noisy_sensors_are_deterministic_per_seed():
    data = load_scenario(scenario_path("002-navigation")).spec.model_dump(mode="python")
    data["robots"][0]["sensors"] = [{"range_ring": {"preset": "khepera3", "noise_std": 0.003}}]
    data["sim"]["duration"] = 3.0
    scenario = scenario_from_dict(data)
    a, b = simulate(scenario, seed=4), simulate(scenario, seed=4)
    np.testing.assert_array_equal(a.pose, b.pose)
    assert not np.array_equal(a.pose, simulate(scenario, seed=5).pose)


# ----------------------------------------------------------------------------- input checks
def test_goal_enclosed_by_obstacles_is_reported():
    ring = [{"polygon": {"points": pts}} for pts in (
        [[0.5, 0.5], [1.5, 0.5], [1.5, 0.55], [0.5, 0.55]], [[0.5, 1.45], [1.5, 1.45], [1.5, 1.5], [0.5, 1.5]],
        [[0.5, 0.5], [0.55, 0.5], [0.55, 1.5], [0.5, 1.5]], [[1.45, 0.5], [1.5, 0.5], [1.5, 1.5], [1.45, 1.5]])]
    closed = scenario_from_dict(_scenario({"obstacles": ring}, (0.0, 0.0, 0.0)))
    warnings = goal_reachability_warnings(closed)
    assert len(warnings) == 1 and warnings[0][0] == "robots[0].controller.goal" and "enclosed" in warnings[0][1]
    opened = ring[:3] + [{"polygon": {"points": [[1.45, 0.5], [1.5, 0.5], [1.5, 0.8], [1.45, 0.8]]}}]
    assert goal_reachability_warnings(scenario_from_dict(_scenario({"obstacles": opened}, (0.0, 0.0, 0.0)))) == []
    # a gap narrower than the body is closed for the flood fill
    assert not reachable({"obstacles": ring[:3] + [{"polygon": {"points": [[1.45, 0.5], [1.5, 0.5], [1.5, 0.9],
                                                                            [1.45, 0.9]]}},
                                                    {"polygon": {"points": [[1.45, 0.98], [1.5, 0.98], [1.5, 1.5],
                                                                            [1.45, 1.5]]}}]},
                         (0.0, 0.0), (1.0, 1.0), 0.0565)


@pytest.mark.parametrize("gains, match", [
    ({"d_unsafe": 0.1, "d_safe": 0.08}, "d_unsafe < d_safe <= d_at_obstacle"),
    ({"d_at_obstacle": 0.07}, "d_unsafe < d_safe <= d_at_obstacle"),
    ({"v0": 0.0}, "v0"),
])
def test_bad_gains_are_errors(gains, match):
    with pytest.raises(ScenarioError, match=match):
        scenario_from_dict(_scenario({"obstacles": []}, (0, 0, 0), controller={"gains": gains}))


def test_soft_problems_are_warnings():
    s = scenario_from_dict(_scenario({"obstacles": []}, (0, 0, 0), controller={"gains": {"d_unsafe": 0.1,
                                                                                        "d_safe": 0.11}}))
    assert any(p.endswith("gains.d_unsafe") and "livelock" in m for p, m in s.warnings)
    s = scenario_from_dict(_scenario({"obstacles": []}, (0, 0, 0), controller={"gains": {"heading": {"K_p": -1.0}}}))
    assert any("K_p > 0 does not hold" in m for _, m in s.warnings)
    assert scenario_from_dict(_scenario({"obstacles": []}, (0, 0, 0))).warnings == ()


def test_missing_sensor_and_weights_are_errors():
    # found by the loader, so that `validate` refuses what `run` would
    with pytest.raises(ScenarioError, match="robots\\[0\\].controller.sensor: .*reads the range sensor 'lidar'"):
        scenario_from_dict(_scenario({"obstacles": []}, (0, 0, 0), controller={"sensor": "lidar"}))
    with pytest.raises(ScenarioError, match="ao_weights has 2 entries"):
        scenario_from_dict(_scenario({"obstacles": []}, (0, 0, 0), controller={"gains": {"ao_weights": [1.0, 2.0]}}))


# ----------------------------------------------------------------------------- compiled path
FIELD = {"bounds": [[-0.3, -0.3], [1.3, 1.3]],
         "obstacles": [{"polygon": {"points": [[0.3, 0.2], [0.5, 0.2], [0.5, 0.45], [0.3, 0.45]]}},
                       {"polygon": {"points": [[0.6, 0.55], [0.9, 0.6], [0.75, 0.8]]}},
                       {"circle": {"center": [0.2, 0.75], "radius": 0.1}}]}


def _free_starts(scenario, n: int, seed: int) -> np.ndarray:
    """``(n, 1, 3)`` random poses over FIELD at least 1 cm clear of every obstacle."""
    world = build_world(scenario.spec.world)
    rng = np.random.default_rng(seed)
    cand = np.column_stack([rng.uniform(-0.2, 1.2, 4 * n), rng.uniform(-0.2, 1.2, 4 * n),
                            rng.uniform(-np.pi, np.pi, 4 * n)])
    clear, _ = world.disc_clearance(cand[:, :2], np.full(4 * n, 0.0565))
    starts = cand[clear > 0.01][:n, None, :]
    assert len(starts) == n
    return starts


def _same_runs(a, b) -> None:
    """Two traces of the same runs: identical events and modes, poses within 1e-9."""
    assert len(a.events) == len(b.events)
    for ea, eb in zip(a.events, b.events):
        assert (ea.run, ea.t, ea.source, ea.target, ea.reason, ea.detail) == \
            (eb.run, eb.t, eb.source, eb.target, eb.reason, eb.detail)
    np.testing.assert_array_equal(a.mode, b.mode)
    np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-9)


def _field_scenario(controller: dict, duration: float):
    field = {**FIELD, "obstacles": FIELD["obstacles"] + [{"circle": {"center": [1.0, 1.17], "radius": 0.05}}]}
    return scenario_from_dict(_scenario(field, (0.0, 0.0, 0.0), duration=duration, controller=controller))


@pytest.mark.slow  # the first numba compile of gtg_ao_fw's loop takes about two CPU minutes
def test_the_compiled_loop_equals_the_reference_on_every_transition():
    """The generated loop compiled by numba (range ring cast inside it) against the NumPy
    reference, for robots started all over a field of polygons and circles, one just beyond the
    goal so that the goal can be nearer than the obstacle: every transition occurs, and the
    events, modes and trajectories are the same."""
    scenario = _field_scenario({}, 4.0)
    starts = _free_starts(scenario, 150, seed=5)
    reference = simulate(scenario, runs=len(starts), initial_poses=starts, on_failure="mark", backend="numpy")
    compiled = simulate(scenario, runs=len(starts), initial_poses=starts, on_failure="mark", backend="compiled")
    automaton = build_groups(scenario, build_world(scenario.spec.world))[0].controller.automaton
    occurred = {(e.source, e.target, e.reason) for e in reference.events}
    for tr in automaton.transitions:
        for source in tr.source:
            assert any(s == source or source == "*" for s, t, r in occurred if (t, r) == (tr.target, tr.reason)), \
                f"{source} -> {tr.target} ({tr.reason}) never occurs"
    assert len(reference.events) > 300
    _same_runs(compiled, reference)


@pytest.mark.parametrize("controller", [{}, {"mapping": "offset_point"}, {"blending": False},
                                        {"gains": {"ao_weights": [1, 1, 0, 1, 1, 1, 1, 0, 1]}}],
                         ids=["pid", "offset_point", "no_blending", "ao_weights"])
def test_the_python_loop_equals_the_reference(controller):
    """The generated loop as plain Python (its ray cast too) against the NumPy reference."""
    scenario = _field_scenario(controller, 2.0)
    starts = _free_starts(scenario, 6, seed=5)
    reference = simulate(scenario, runs=len(starts), initial_poses=starts, on_failure="mark", backend="numpy")
    assert len({e.reason for e in reference.events}) >= 2
    _same_runs(simulate(scenario, runs=len(starts), initial_poses=starts, on_failure="mark", backend="scalar"),
               reference)


def test_noisy_rings_stay_on_the_reference_engine():
    from hybridnav.sim import _fast
    from hybridnav.sim._simulate import _Engine

    data = _scenario({"obstacles": []}, (0, 0, 0))
    data["robots"][0]["sensors"] = [{"range_ring": {"preset": "khepera3", "noise_std": 0.003}}]
    engine = _Engine(scenario_from_dict(data), runs=1, seed=0, every=1, record=True, on_failure="raise",
                     progress=None, duration=None, run_ids=[0], initial_poses=None)
    assert "noisy sensors" in _fast.eligible(engine)
    engine = _Engine(scenario_from_dict(_scenario({"obstacles": []}, (0, 0, 0))), runs=1, seed=0, every=1,
                     record=True, on_failure="raise", progress=None, duration=None, run_ids=[0], initial_poses=None)
    assert _fast.eligible(engine) is None


@pytest.mark.slow
@pytest.mark.parametrize("name", ["002-corridor", "002-maze-map", "002-navigation-x80sv", "002-navigation",
                                  "002-office-map", "002-office", "002-u-trap"])
def test_bundled_scenarios_run_alike_on_every_backend(name):
    scenario = load_scenario(scenario_path(name))
    reference = simulate(scenario, backend="numpy")
    _same_runs(simulate(scenario, backend="scalar"), reference)
    _same_runs(simulate(scenario, backend="compiled"), reference)


def test_switch_in_lyapunov_values_belong_to_their_events():
    """Several transitions fire in one round for different robots: each event carries the
    go-to-goal Lyapunov value 0.5 |x_g - p|^2 of its own robot at the switch."""
    scenario = scenario_from_dict(_scenario(FIELD, (0.0, 0.0, 0.0), duration=2.0))
    starts = _free_starts(scenario, 80, seed=8)
    trace = simulate(scenario, runs=len(starts), initial_poses=starts, on_failure="mark")
    into_gtg = [e for e in trace.events if e.target == GO_TO_GOAL]
    assert len({(e.t, e.reason) for e in into_gtg}) < len(into_gtg)  # shared instants
    assert len({e.reason for e in into_gtg}) >= 2
    for e in into_gtg:
        k = int(np.argmin(np.abs(trace.t - e.t)))
        p = trace.pose[e.run, 0, k, :2]
        assert e.lyapunov_in == pytest.approx(0.5 * float(np.sum((np.array([1.0, 1.0]) - p) ** 2)), rel=1e-12)


def test_auto_runs_a_small_batch_of_a_sensing_controller_on_the_reference_engine():
    """The Python loop casts rays one robot at a time; a batch too small to compile takes the
    batched NumPy engine instead (a single run still takes the Python loop)."""
    from hybridnav.sim import _fast
    from hybridnav.sim._simulate import _Engine

    scenario = load_scenario(scenario_path("002-navigation"))
    assert _fast.choose_target(_Engine(scenario, runs=4, seed=0, every=1, record=True, on_failure="raise",
                                       progress=None, duration=1.0, run_ids=None, initial_poses=None), "auto") is None
    assert _fast.choose_target(_Engine(scenario, runs=1, seed=0, every=1, record=True, on_failure="raise",
                                       progress=None, duration=1.0, run_ids=None, initial_poses=None), "auto") == "scalar"
