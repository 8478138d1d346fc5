"""``gtg_ao_fw`` (seed 002) with its IR ring: the envelope and the interval readings against
``hybridnav.simulate``.

The scene is 002-navigation's (Khepera III, the block across the diagonal) from a small box
around its start. Dense starts run together in the real simulator (RK4, ``dt = 2 ms``); every
recorded pose must lie in the envelope step containing its time, up to the simulator's error
bound (tests/verify/test_soundness_simulate.py: ``2 dt`` times the speed bound ``v0 = 0.1 m/s``
in position and times a turn-rate bound of 20 rad/s in heading), and the ring's interval readings
over that step's box (widened by the same bound) must contain the simulator's readings at the
pose. The default test covers go-to-goal (0.8 s); the slow ones go on through the switch into
the blended mode at ~1.95 s until the enclosure stops (the part it encloses is checked), and
from near the block into blended, whose flow takes first-order steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from envelope_checks import assert_poses_inside, step_boxes
import hybridnav
from hybridnav.data import scenario_path
from hybridnav.scenario import build_world, load_scenario, scenario_from_dict
from hybridnav.sensors import range_ring_preset
from hybridnav.verify import verify_scenario
from hybridnav.verify._interval import IVal
from hybridnav.verify._ranges import ring_geometry, ring_readings

DT = 0.002
START = np.array([0.0, 0.0, 0.0])
SPEED, TURN = 0.1, 20.0


#: the pose of the simulated run at 1.7 s, 0.25 s before it switches into the blended mode
NEAR_BLOCK = np.array([0.1256, 0.1062, 0.7963])


def _scene(horizon: float, half: tuple[float, float, float], start: np.ndarray = START) -> object:
    data = load_scenario(scenario_path("002-navigation")).spec.model_dump(mode="python")
    name = data["robots"][0]["name"]
    data["robots"][0]["start"] = [float(v) for v in start]
    data["sim"].update({"dt": DT, "duration": horizon, "stop": "duration", "integrator": "rk4"})
    data["verify"] = {"horizon": horizon, "initial_box": {name: dict(zip(("x", "y", "theta"), half))}}
    return scenario_from_dict(data)


def _starts(start: np.ndarray, half: np.ndarray, random: int) -> np.ndarray:
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float)
    rng = np.random.default_rng(3)
    return np.concatenate([start[None], start + corners * half, start + rng.uniform(-1, 1, (random, 3)) * half])


def check(horizon: float, half: tuple[float, float, float], random: int, start: np.ndarray = START,
          modes: tuple[str, ...] = ()) -> object:
    """Verify the scene from the box and check the simulator against the envelope; returns the
    verdict."""
    scenario = _scene(horizon, half, start)
    verdict = next(iter(verify_scenario(scenario, n_split=1).values()))
    env = verdict.envelope
    assert env is not None and env.n_steps > 0, verdict.reason
    assert set(modes) <= set(verdict.modes_visited), (verdict.modes_visited, verdict.reason)
    starts = _starts(start, np.asarray(half), random)
    trace = hybridnav.simulate(scenario, runs=starts.shape[0], initial_poses=starts[:, None, :])
    tol = np.array([2 * DT * SPEED, 2 * DT * SPEED, 2 * DT * TURN]) + 1e-9
    step, pose, lo, hi = step_boxes(trace, env, tol)  # pose (runs, S, 3)
    assert_poses_inside("gtg", trace, env, tol)
    # the readings: interval readings over each step's box contain the simulator's at its poses
    world = build_world(scenario.spec.world)
    ring = range_ring_preset("khepera3")
    geometry = ring_geometry(ring, world)
    rows = np.arange(0, step.size, 10)
    boxes = tuple(IVal.raw(lo[rows, k], hi[rows, k]) for k in range(3))
    readings = ring_readings(geometry, *boxes)
    for r in range(pose.shape[0]):
        measured = ring.measure(pose[r, rows], world)
        for k, reading in enumerate(readings):
            assert np.all((reading.lo <= measured[:, k]) & (measured[:, k] <= reading.hi)), (r, k)
    if verdict.safe is True:
        clearance, _ = world.disc_clearance(pose[..., :2].reshape(-1, 2), 0.0565)
        assert np.min(clearance) >= verdict.min_clearance_lower_bound - 1e-9
    return verdict


def test_go_to_goal_envelope_and_readings_contain_the_simulator():
    check(0.8, (0.005, 0.005, 0.005), random=4)


@pytest.mark.slow
def test_through_the_blended_switch_the_envelope_contains_the_simulator():
    check(2.5, (0.01, 0.01, 0.01), random=60)


@pytest.mark.slow  # ~290 s wall at load 20-30: over the default suite's budget
def test_blended_first_order_envelope_contains_the_simulator():
    """Into the blended mode (its flow reads the ring through min/max and switching readings:
    first-order steps) from near the block."""
    check(0.3, (0.001, 0.001, 0.001), random=2, start=NEAR_BLOCK, modes=("go_to_goal", "blended"))


@pytest.mark.slow
def test_blended_and_follow_wall_envelope_contains_the_simulator():
    check(2.0, (0.005, 0.005, 0.005), random=60, start=NEAR_BLOCK, modes=("go_to_goal", "blended"))
