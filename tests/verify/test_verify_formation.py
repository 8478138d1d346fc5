"""``formation_follower`` verified behind a leader with a speed box, against ``hybridnav.simulate``;
bounded sensor noise and additive disturbances (``verify.noise``, ``verify.disturbance``).

Error bound of the simulator: none beyond rounding. The follower's controller is sampled and
held, the ``exact`` integrator moves both robots exactly under constant speeds over each step,
so every simulated pose at a sample instant lies inside the enclosure of that instant (widened
by 1e-9 m for the engine's own rounding), and every pose in between inside the period's box.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner

import hybridnav
from hybridnav.cli import cli
from hybridnav.data import scenario_path
from hybridnav.scenario import scenario_from_dict
from hybridnav.verify import verify_scenario
from hybridnav.verify._interval import IVal
from hybridnav.verify._namespace import interval_namespace as ixp

ROUNDING = 1e-9


def _pair(dt: float = 0.1, verify: dict | None = None, leader: dict | None = None, follower_start=(-1.0, -1.0, 0.0),
          horizon: float = 2.0, bearing_deg: float = 135.0):
    doc = {"version": 1, "name": "pair", "world": {"obstacles": []},
           "robots": [{"name": "leader", "model": "diffdrive", "preset": "pioneer3dx", "start": [0.0, 0.0, 0.0],
                       "controller": leader or {"type": "open_loop", "v": 0.4, "omega": 0.1}},
                      {"name": "follower", "model": "diffdrive", "preset": "pioneer3dx", "start": list(follower_start),
                       "controller": {"type": "formation_follower", "leader": "leader", "distance": 1.0,
                                      "bearing": math.radians(bearing_deg), "period": 0.1}}],
           "sim": {"dt": dt, "duration": horizon, "integrator": "exact", "stop": "duration"},
           "verify": {"horizon": horizon, **(verify or {})}}
    return scenario_from_dict(doc)


def _inside(trace, envelope, robot: str, period: float, run: int = 0) -> None:
    m = trace.robot_index(robot)
    n = int(trace.n_recorded[run])
    for k in range(n):
        t = float(trace.t[k])
        if t > envelope.t1[-1] + 1e-12:
            break
        pose = trace.pose[run, m, k, :3]
        step = min(int(math.floor(t / period + 1e-9)), envelope.n_steps - 1)
        lo, hi = envelope.lo[step], envelope.hi[step]
        assert np.all(pose >= lo - ROUNDING) and np.all(pose <= hi + ROUNDING), (t, pose, lo, hi)
        on_sample = abs(t / period - round(t / period)) < 1e-9
        if on_sample and 0 < round(t / period) <= envelope.n_steps:
            end_lo, end_hi = envelope.end_lo[round(t / period) - 1], envelope.end_hi[round(t / period) - 1]
            assert np.all(pose >= end_lo - ROUNDING) and np.all(pose <= end_hi + ROUNDING), (t, pose)


@pytest.mark.parametrize("dt, horizon", [(0.1, 2.0), pytest.param(0.05, 20.0, marks=pytest.mark.slow),
                                         pytest.param(0.1, 20.0, marks=pytest.mark.slow)])
def test_follower_enclosure_contains_the_simulated_follower(dt, horizon):
    """Case I behind its circling leader; with dt = period / 2 the leader moves two steps per
    sample and the perceived acceleration is the engine's finite difference over dt."""
    scenario = _pair(dt, horizon=horizon)
    verdict = verify_scenario(scenario)["follower"]
    assert verdict.safe is True, verdict.reason
    env = verdict.envelope
    assert env.complete and env.n_steps == round(horizon / 0.1)
    formation = verdict.details["formation"]
    assert formation["band_entered_at"] is not None and formation["band_entered_at"] < 2.0
    trace = hybridnav.simulate(scenario)
    _inside(trace, env, "follower", 0.1)
    # the proved clearance to the leader is a lower bound of the simulated one
    lead = trace.pose[0, trace.robot_index("leader"), :, :2]
    foll = trace.pose[0, trace.robot_index("follower"), :, :2]
    simulated = np.min(np.hypot(*(lead - foll).T)) - 2 * 0.25
    assert formation["leader_clearance_lower_bound"] <= simulated + 1e-9


@pytest.mark.parametrize("half", [0.0, 1e-3])
def test_a_follower_within_the_sphere_is_enclosed_through_the_stop_branch(half):
    """The follower starts 0.85 m straight behind its leader: its front sonars read the leader's
    body within the sensitivity sphere, case 6, and the supervisor stops it (surely at 0 s,
    possibly at 0.1 s, both branches enclosed); then it tracks. From the point start it is proved
    safe over 2 s; from a start box of half-widths 1e-3 the enclosure stops earlier with its
    reason. Every simulated pose (centre, corners) inside the envelope."""
    start = np.array([-0.85, 0.0, 0.0])
    scenario = _pair(follower_start=start, bearing_deg=180.0,
                     verify={"initial_box": {"follower": {"x": half, "y": half, "theta": half}}})
    v = verify_scenario(scenario)["follower"]
    env = v.envelope
    assert env.modes[0] == ("stopped",) and "stopped" in env.modes[1] and env.modes[2] == ("tracking",), env.modes
    if half == 0.0:
        assert v.safe is True and env.complete, v.reason
    runs = 1 if half == 0.0 else 9
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float)
    picks = np.concatenate([np.zeros((1, 3)), corners])[:runs]
    poses = np.stack([np.zeros((runs, 3)), start + picks * half], axis=1)  # (runs, robots, 3)
    trace = hybridnav.simulate(scenario, runs=runs, initial_poses=poses)
    follower = trace.robot_index("follower")
    assert np.all(trace.pose[:, follower, 1, :3] == poses[:, 1])  # the simulated followers stopped too
    for run in range(runs):
        _inside(trace, env, "follower", 0.1, run)


@pytest.mark.slow
def test_bundled_formation_scenarios_have_a_verdict_or_the_reason():
    for name in ("004-case-1", "004-case-2"):
        v = hybridnav.verify(scenario_path(name))
        assert v["follower"].safe is True, (name, v["follower"].reason)
        assert v["follower"].to_dict()["formation"]["distance_error_bound"] < 0.01
    wedge = hybridnav.verify(scenario_path("004-wedge-4"))
    assert all(r.safe is True for n, r in wedge.items() if n != "leader"), wedge
    convoy = hybridnav.verify(scenario_path("004-convoy-5"))
    assert all(convoy[n].safe is True for n in ("f1", "f2", "f3", "f4")), convoy
    assert convoy["f3"].to_dict()["formation"]["bearing_offsets_deg"] == [-40.0, 0.0]
    # f5 stops late in its reaching transient; f4 is proved clear of f5's enclosure (met with the
    # reach of its speed bounds) and of the body within those bounds after it
    assert convoy["f5"].safe is None and convoy["f5"].envelope.n_steps >= 45, convoy["f5"].reason
    obstacle = hybridnav.verify(scenario_path("004-obstacle"))  # the walker is still far within 5 s
    assert obstacle["follower"].safe is True
    assert all(obstacle[n].safe is True for n in ("leader", "walker")), obstacle  # open loop
    assert obstacle["follower"].to_dict()["formation"]["robot_clearance_lower_bound"] > 2.0


def _bundled(name: str, horizon: float, **verify):
    import yaml

    doc = yaml.safe_load(scenario_path(name).read_text())
    doc["verify"] = {"horizon": horizon, **verify}
    doc["sim"]["duration"] = horizon
    return scenario_from_dict(doc)


def test_a_wedge_is_verified_follower_by_follower_and_holds_its_simulated_robots():
    """004-wedge-4: the outer followers' leaders are the inner ones, whose enclosures (their
    applied speeds per period) are the outer ones' leader motion; every simulated follower pose
    inside its envelope, the proved clearance between bodies below the simulated one."""
    scenario = _bundled("004-wedge-4", 2.0)
    verdicts = verify_scenario(scenario)
    trace = hybridnav.simulate(scenario)
    followers = ("left1", "right1", "left2", "right2")
    assert verdicts["left2"].to_dict()["formation"]["leader_box"]["source"] == "the enclosure of 'left1'"
    for name in followers:
        v = verdicts[name]
        assert v.safe is True and v.envelope.complete, (name, v.reason)
        _inside(trace, v.envelope, name, 0.1)
        me = trace.pose[0, trace.robot_index(name), :, :2]
        simulated = min(np.min(np.hypot(*(me - trace.pose[0, trace.robot_index(o), :, :2]).T)) - 2 * 0.25
                        for o in ("leader", *followers) if o != name)
        assert v.min_clearance_lower_bound <= simulated + 1e-9


def _convoy_holds_its_simulated_robots(scenario, verdicts, runs: int = 1, poses=None) -> None:
    """Every simulated follower pose inside its envelope up to where it stops; the proved
    clearance to the other bodies below the simulated one."""
    trace = hybridnav.simulate(scenario, runs=runs, initial_poses=poses)
    followers = ("f1", "f2", "f3", "f4", "f5")
    for run in range(runs):
        for name in followers:
            v = verdicts[name]
            _inside(trace, v.envelope, name, 0.1, run)
            if v.min_clearance_lower_bound is not None:
                me = trace.pose[run, trace.robot_index(name), :, :2]
                simulated = min(np.min(np.hypot(*(me - trace.pose[run, trace.robot_index(o), :, :2]).T)) - 2 * 0.25
                                for o in ("leader", *followers) if o != name)
                assert v.min_clearance_lower_bound <= simulated + 1e-9


def test_a_convoy_follower_takes_the_bearing_offset_of_the_robot_its_sonar_sees():
    """004-convoy-5: f3 turns back towards f4 in the reaching transient (simulated: heading -1.9
    rad at 1 s, sonar 6's ray 0.2 m from f4's centre); its sonar surely reads f4 there, the
    supervisor rests in the -2 alpha bearing offset (case 5) at 1.0 and 1.1 s, and the
    enclosure follows that branch past 1 s; every simulated pose inside the envelopes."""
    scenario = _bundled("004-convoy-5", 2.0)
    verdicts = verify_scenario(scenario)
    f3 = verdicts["f3"].to_dict()["formation"]
    assert verdicts["f3"].envelope.n_steps == 20, verdicts["f3"].reason
    assert f3["bearing_offsets_deg"] == [-40.0, 0.0], f3
    for name in ("f1", "f2", "f3", "f4", "f5"):
        assert verdicts[name].safe is True and verdicts[name].envelope.n_steps == 20, (name, verdicts[name].reason)
    _convoy_holds_its_simulated_robots(scenario, verdicts)


@pytest.mark.parametrize("horizon, starts", [(1.5, 5), pytest.param(5.0, 30, marks=pytest.mark.slow)])
def test_a_convoy_from_a_start_box_holds_its_simulated_robots(horizon, starts):
    """004-convoy-5 with f3 (the follower that takes the offset branch) starting in a box of
    half-widths 1e-6 m, 1e-6 m, 1e-6 rad: centre, corners and random starts simulated; every
    pose inside its envelope up to where each enclosure stops, the proved clearances below the
    simulated ones. Over 1.5 s f1..f3 are proved safe through the branch (f4, f5 stop in the
    reaching transient, their sets widening behind a widened leader)."""
    half = np.array([1e-6, 1e-6, 1e-6])
    scenario = _bundled("004-convoy-5", horizon, initial_box={"f3": dict(zip(("x", "y", "theta"), half))})
    verdicts = verify_scenario(scenario)
    offsets = verdicts["f3"].to_dict()["formation"]["bearing_offsets_deg"]
    assert -40.0 in offsets, offsets  # later, the pieces of the widened sets may take other offsets too
    if horizon < 2.0:
        assert offsets == [-40.0, 0.0], offsets
        assert all(verdicts[n].safe is True for n in ("f1", "f2", "f3")), verdicts
    starts_of = {r.name: np.array(r.start, float) for r in scenario.spec.robots}
    rng = np.random.default_rng(5)
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float)
    picks = np.concatenate([np.zeros((1, 3)), corners, rng.uniform(-1, 1, (max(starts - 9, 0), 3))])
    names = [r.name for r in scenario.spec.robots]
    poses = np.stack([np.stack([starts_of[n] for n in names]) for _ in range(starts)])  # (runs, robots, 3)
    poses[:, names.index("f3")] += picks[:starts] * half
    _convoy_holds_its_simulated_robots(scenario, verdicts, runs=starts, poses=poses)


@pytest.mark.parametrize("horizon, starts, splits", [(3.0, 9, 4), pytest.param(5.0, 30, 32, marks=pytest.mark.slow)])
def test_the_convoy_tail_from_start_boxes_holds_its_simulated_robots(horizon, starts, splits):
    """004-convoy-5 with the tail followers f4, f5 in start boxes of half-widths 1e-9 m, 1e-9 m,
    1e-9 rad: their leaders' motion is the joint set's, so their reaching transients are
    enclosed past 2.6 s (where f5 stopped with its leader's speeds as boxes drawn every period);
    every simulated pose from the centre, corners and random starts of both boxes inside its
    envelope up to where each enclosure stops, the proved clearances below the simulated ones
    (over 5 s f4 proved safe, f5 enclosed past 4.5 s)."""
    half = np.array([1e-9, 1e-9, 1e-9])
    tail = ("f4", "f5")
    scenario = _bundled("004-convoy-5", horizon, max_splits=splits,
                        initial_box={n: dict(zip(("x", "y", "theta"), half)) for n in tail})
    verdicts = verify_scenario(scenario)
    assert all(verdicts[n].safe is True for n in ("f1", "f2", "f3")), verdicts
    assert all(verdicts[n].envelope.n_steps >= 30 for n in tail), verdicts
    if horizon >= 5.0:  # f4 clear of f5's enclosure, met with the reach of its speed bounds
        assert verdicts["f4"].safe is True and verdicts["f5"].envelope.n_steps >= 45, verdicts
    names = [r.name for r in scenario.spec.robots]
    rng = np.random.default_rng(11)
    picks = np.concatenate([np.zeros((1, 6)), rng.choice([-1.0, 1.0], (8, 6)),  # centre, corners, random
                            rng.uniform(-1, 1, (max(starts - 9, 0), 6))])
    poses = np.stack([np.array([r.start for r in scenario.spec.robots], float) for _ in range(starts)])
    for k, n in enumerate(tail):
        poses[:, names.index(n)] += picks[:starts, 3 * k:3 * k + 3] * half
    _convoy_holds_its_simulated_robots(scenario, verdicts, runs=starts, poses=poses)


def test_a_followers_track_is_met_with_the_reach_of_its_speed_bounds():
    """_within_reach: unicycle runs with speeds within the bounds (20 per-step draws, 10 periods of
    10 substeps) stay inside the track of blown-up boxes met with the reach from boxes around the
    runs' samples (2 mm); the met boxes are no wider than either."""
    from hybridnav.verify._formation import Track, _within_reach

    rng = np.random.default_rng(3)
    ts, periods, sub, v_max, w_max = 0.1, 10, 10, 0.7, 2.0
    reach = np.array([v_max * ts, v_max * ts, w_max * ts])
    runs = []
    for _ in range(20):
        pose, poses = np.array([0.0, 0.0, 0.3]), []
        for _ in range(periods * sub):
            v, w = rng.uniform(-v_max, v_max), rng.uniform(-w_max, w_max)
            poses.append(pose.copy())
            pose = pose + (ts / sub) * np.array([v * math.cos(pose[2]), v * math.sin(pose[2]), w])
        poses.append(pose)  # (the Euler steps: |dx|, |dy| <= v ts / sub, |dtheta| <= w ts / sub)
        runs.append(np.array(poses))
    runs = np.array(runs)  # (20, periods * sub + 1, 3)
    samples = runs[:, ::sub]  # (20, periods + 1, 3)
    read = [(np.min(samples[:, k], axis=0) - 2e-3, np.max(samples[:, k], axis=0) + 2e-3) for k in range(periods)]
    wide = np.full((periods + 1, 3), 5.0)
    track = Track(-wide, wide, -wide[:-1], wide[:-1], 0.25)
    met = _within_reach(track, read, reach)
    for k in range(periods):
        over = runs[:, k * sub:(k + 1) * sub + 1].reshape(-1, 3)
        assert np.all(over >= met.period_lo[k]) and np.all(over <= met.period_hi[k]), k
        assert np.all(samples[:, k + 1] >= met.sample_lo[k + 1]) and np.all(samples[:, k + 1] <= met.sample_hi[k + 1])
        assert np.all(met.period_hi[k] - met.period_lo[k] <= read[k][1] - read[k][0] + 2 * reach + 1e-12)
    assert np.all(met.sample_lo >= track.sample_lo) and np.all(met.sample_hi <= track.sample_hi)


@pytest.mark.slow
def test_the_convoy_over_its_horizon_holds_its_simulated_robots():
    """004-convoy-5 over its 5 s: f1..f4 proved safe (f4 against f5's enclosure, met with the reach
    of f5's speed bounds, and the body within them after f5 stops late in its reaching transient);
    every simulated pose inside its envelope, every proved clearance (the open-loop leader's too)
    below the simulated one."""
    scenario = _bundled("004-convoy-5", 5.0)
    verdicts = verify_scenario(scenario)
    assert all(verdicts[n].safe is True for n in ("leader", "f1", "f2", "f3", "f4")), verdicts
    assert verdicts["f5"].envelope.n_steps >= 45, verdicts["f5"].reason
    _convoy_holds_its_simulated_robots(scenario, verdicts)
    trace = hybridnav.simulate(scenario)
    me = trace.pose[0, trace.robot_index("leader"), :, :2]
    simulated = min(np.min(np.hypot(*(me - trace.pose[0, trace.robot_index(o), :, :2]).T)) - 2 * 0.25
                    for o in ("f1", "f2", "f3", "f4", "f5"))
    assert verdicts["leader"].min_clearance_lower_bound <= simulated + 1e-9


@pytest.mark.parametrize("horizon, starts", [(2.0, 9), pytest.param(5.0, 60, marks=pytest.mark.slow)])
def test_a_start_box_is_carried_through_the_reaching_transient(horizon, starts):
    """004-case-1 from a box of half-widths 1e-5 m, 1e-5 m, 1e-5 rad: the centre, corners and
    random starts simulated, every pose inside the envelope."""
    half = np.array([1e-5, 1e-5, 1e-5])
    scenario = _bundled("004-case-1", horizon, initial_box={"follower": dict(zip(("x", "y", "theta"), half))})
    v = verify_scenario(scenario)["follower"]
    assert v.safe is True and v.envelope.complete, v.reason
    centre = np.array([-1.0, -1.0, 0.0])
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float)
    rng = np.random.default_rng(3)
    picks = np.concatenate([np.zeros((1, 3)), corners, rng.uniform(-1, 1, (max(starts - 9, 0), 3))])[:starts]
    poses = np.stack([np.zeros((starts, 3)), centre + picks * half], axis=1)  # (runs, robots, 3)
    trace = hybridnav.simulate(scenario, runs=starts, initial_poses=poses)
    for run in range(starts):
        _inside(trace, v.envelope, "follower", 0.1, run)


def test_open_loop_robots_are_verified_against_the_world_and_the_other_robots():
    """A walker (open loop) crossing ahead of the pair, started in a box: its verdict (its pose
    boxes moved by its table's speeds) and the circling leader's are safe, every simulated walker
    pose (centre and corners) lies inside its envelope, and each proved clearance is below the
    simulated one. Driven into a post the leader is not proved safe, and says why."""
    half = 0.02
    doc = _pair(horizon=3.0).spec.model_dump(mode="json", exclude_none=True)
    doc["robots"].append({"name": "walker", "model": "diffdrive", "preset": "pioneer3dx", "start": [2.5, 2.0, -1.5],
                          "controller": {"type": "open_loop", "v": [[0.0, 0.0], [1.0, 0.3]], "omega": 0.05}})
    doc["verify"]["initial_box"] = {"walker": {"x": half, "y": half, "theta": half}}
    scenario = scenario_from_dict(doc)
    verdicts = verify_scenario(scenario)
    walker, leader = verdicts["walker"], verdicts["leader"]
    assert walker.safe is True and leader.safe is True and walker.envelope.complete, (walker.reason, leader.reason)
    assert walker.details["open_loop"]["speeds"] == "the open_loop table of 'walker'"
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float)
    picks = np.concatenate([np.zeros((1, 3)), corners]) * half
    starts = np.array([r.start for r in scenario.spec.robots], float)
    poses = np.repeat(starts[None], 9, axis=0)  # (runs, robots, 3)
    poses[:, 2] += picks
    trace = hybridnav.simulate(scenario, runs=9, initial_poses=poses)
    for run in range(9):
        _inside(trace, walker.envelope, "walker", 0.1, run)
    xy = trace.pose[:, :, :, :2]
    for name, verdict in (("walker", walker), ("leader", leader)):
        me = trace.robot_index(name)
        gaps = [np.min(np.hypot(*(xy[:, me] - xy[:, j]).reshape(-1, 2).T)) - 0.5 for j in range(3) if j != me]
        assert 0.0 < verdict.min_clearance_lower_bound <= min(gaps) + 1e-9, name

    doc = _pair(horizon=3.0).spec.model_dump(mode="json", exclude_none=True)
    doc["world"] = {"obstacles": [{"circle": {"center": [0.8, 0.0], "radius": 0.2}}]}
    v = verify_scenario(scenario_from_dict(doc))["leader"]
    assert v.safe is None and "is not positive" in v.reason and "open_loop table" in v.reason, v.reason


def test_a_disturbance_bound_widens_the_speeds_of_a_robot_not_enclosed():
    from hybridnav.scenario import build_group, build_world
    from hybridnav.verify._formation import robot_speeds

    scenario = _pair(verify={"disturbance": {"leader": {"v": 0.05, "omega": 0.01}}})
    group = build_group(scenario.spec.robots[0], scenario.controllers[0], build_world(scenario.spec.world),
                        scenario.robot_names)
    speeds = robot_speeds(scenario, 0, group, 20, 0.1)
    assert np.allclose(speeds.lo[1:], [0.35, 0.09]) and np.allclose(speeds.hi[1:], [0.45, 0.11])
    assert speeds.source.endswith("and its disturbance bound")


def test_an_open_loop_table_bounds_each_step_and_both_rows_at_a_switch():
    from hybridnav.verify._formation import _table_steps

    lo, hi = _table_steps([[0.0, 0.0], [8.0, 0.05]], 100, 0.1)
    assert (lo[79], hi[79]) == (0.0, 0.0) and (lo[80], hi[80]) == (0.0, 0.05) and (lo[81], hi[81]) == (0.05, 0.05)
    lo, hi = _table_steps(0.4, 3, 0.1)
    assert np.all(lo == 0.4) and np.all(hi == 0.4)


def test_sonar_noise_beyond_the_echo_tolerance_stops_the_proof():
    """Noise the law cannot tell from the leader's echo: the leader's body (about 0.65 m from the
    front sonars at the slot) may then count as an obstacle within detect_range."""
    verdict = verify_scenario(_pair(verify={"noise": {"follower": {"pioneer_sonar6": 0.05}}}))["follower"]
    assert verdict.safe is None and "sonar" in verdict.reason and "detect_range" in verdict.reason


def test_initial_box_beyond_the_reaching_transient_gives_the_reason():
    verdict = verify_scenario(_pair(verify={"initial_box": {"follower": {"x": 0.01, "y": 0.01}}}))["follower"]
    assert verdict.safe is None and verdict.reason.startswith("at t = ")


def test_disturbance_widens_a_continuous_loop_and_contains_disturbed_runs():
    """follow_line with a constant disturbance on (v, omega): the enclosure holds runs of the
    definition's flow (the verifier's own sampler) with constant disturbances at the corners."""
    from scipy.integrate import solve_ivp

    from hybridnav.scenario import build_group, build_world
    from hybridnav.verify._automaton import DISTURBANCES, definition_system
    from hybridnav.xp import numpy_namespace

    doc = {"version": 1, "name": "line", "robots": [
        {"name": "r", "model": "unicycle", "start": [0.0, 0.0, 0.3],
         "controller": {"type": "follow_line", "line": [0.0, 1.0, -1.0], "speed": 0.8}}],
        "verify": {"horizon": 1.0, "disturbance": {"r": {"v": 0.05, "omega": 0.1}}}}
    scenario = scenario_from_dict(doc)
    verdict = verify_scenario(scenario)["r"]
    env = verdict.envelope
    assert env.complete
    group = build_group(scenario.spec.robots[0], scenario.controllers[0], build_world(scenario.spec.world),
                        scenario.robot_names)
    loop = definition_system(group.controller.definition, group.controller.params, [0, 0, 0.3], [0, 0, 0.3],
                             disturbance=(0.05, 0.1))
    mode = loop.system.modes[0]
    field = mode.output_field or mode.field
    for dv in (-0.05, 0.05):
        for dw in (-0.1, 0.1):
            p = {**loop.system.parameters, DISTURBANCES[0]: dv, DISTURBANCES[1]: dw}
            sol = solve_ivp(lambda t, w: np.array(field(tuple(w), p, numpy_namespace), float), (0, 1.0),
                            [0.0, 0.0, 0.3], rtol=1e-10, atol=1e-12, dense_output=True)
            end = sol.y[:, -1]
            assert np.all(end >= env.end_lo[-1] - 1e-7) and np.all(end <= env.end_hi[-1] + 1e-7)
    undisturbed = verify_scenario(scenario_from_dict({**doc, "verify": {"horizon": 1.0}}))["r"].envelope
    assert np.all(env.end_hi[-1] - env.end_lo[-1] > undisturbed.end_hi[-1] - undisturbed.end_lo[-1])


def test_bad_verify_bounds_name_the_field(tmp_path):
    import yaml

    doc = yaml.safe_load(scenario_path("004-case-1").read_text())
    doc["verify"] = {"leader": {"follower": {"v": [0.5, 0.3], "omega": [0.0, 0.1]}}}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(cli, ["verify", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "verify.leader.follower.v" in result.output and "lower end above upper end" in result.output


def test_interval_take_and_floor_hold_the_sampled_values():
    rng = np.random.default_rng(5)
    table = rng.normal(size=12)
    for _ in range(50):
        a, b = np.sort(rng.uniform(0, 11.99, 2))
        got = ixp.take(table, IVal.raw(np.asarray(a), np.asarray(b)))
        fl = ixp.floor(IVal.raw(np.asarray(a), np.asarray(b)))
        for x in np.linspace(a, b, 17):
            assert got.lo <= table[int(x)] <= got.hi
            assert fl.lo <= math.floor(x) <= fl.hi
    assert ixp.take(table, 3.0) == table[3]


def test_a_disturbance_moves_a_stopped_robot_and_drops_field_charts():
    """Under a disturbance the at_goal location drifts by it, and the reactive law's charts (given
    as fields of the undisturbed flow) are not used: their locations are enclosed in pose
    coordinates."""
    from hybridnav.scenario import build_group, build_world
    from hybridnav.verify._automaton import DISTURBANCES, definition_system
    from hybridnav.verify._scenario import _hints
    from hybridnav.xp import numpy_namespace

    import yaml

    scenario = scenario_from_dict(yaml.safe_load(scenario_path("000-reactive-limit-cycle").read_text()))
    world = build_world(scenario.spec.world)
    group = build_group(scenario.spec.robots[0], scenario.controllers[0], world, scenario.robot_names)
    start = list(scenario.spec.robots[0].start)
    plain = definition_system(group.controller.definition, group.controller.params, start, start,
                              hints=_hints(group))
    disturbed = definition_system(group.controller.definition, group.controller.params, start, start,
                                  hints=_hints(group), disturbance=(0.05, 0.1))
    assert any(m.chart is not None for m in plain.system.modes)
    assert all(m.chart is None for m in disturbed.system.modes)
    at_goal = next(m for m in disturbed.system.modes if m.label == "at_goal")
    p = {**disturbed.system.parameters, DISTURBANCES[0]: 0.05, DISTURBANCES[1]: 0.1}
    dx, dy, dtheta = np.asarray(at_goal.field((1.0, 2.0, 0.0), p, numpy_namespace), float)[:3]
    assert (dx, dy, dtheta) == (0.05, 0.0, 0.1)


def test_a_noise_bound_on_a_ring_the_verifier_reads_noise_free_is_refused():
    import yaml

    doc = yaml.safe_load(scenario_path("002-u-trap").read_text())
    doc["verify"] = {"horizon": 0.2, "noise": {doc["robots"][0]["name"]: {"khepera3": 0.01}}}
    verdict = verify_scenario(scenario_from_dict(doc))[doc["robots"][0]["name"]]
    assert verdict.safe is None and "noise bound on the sensors ['khepera3']" in verdict.reason
