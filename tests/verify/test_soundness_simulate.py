"""The envelope against the real simulator (``hybridnav.simulate``), for every supported type.

Dense starts are drawn from the initial box (its corners, its centre and uniform points) and run
together as one batch with ``initial_poses`` at a small ``dt`` (RK4); every recorded pose must lie
inside the envelope step containing its time, up to the simulator's own error bound, and a
``safe: true`` verdict must never meet a simulated collision.

Error bound of the simulator: RK4's local error is ``O(dt^5)`` (negligible here); the stated
bound is the switching delay — a jump is taken at the first step at which its margin holds, so
the simulated pose may follow the source mode's flow for up to one step after the continuous
crossing, and the two flows differ by at most ``2 v_bound`` in position (``2 omega_bound`` in
heading) — plus the step over which a recorded sample is compared: ``2 dt v_bound`` and
``2 dt omega_bound``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from envelope_checks import assert_poses_inside, verify_and_simulate
from hybridnav.scenario import build_world

DT = 0.002


def _tracking_near_target(v_max: float) -> dict:
    """Seed 001's regularized ``tracking_limit_cycle`` on the line ``y = 0`` with a small
    ``epsilon``: the virtual target ``P`` lies just beyond the obstacle's projection."""
    return {"type": "tracking_limit_cycle", "reference": {"line": [0.0, 1.0, 0.0]}, "speed": 0.5,
            "switching": "regularized",
            "gains": {"k1": 2.0, "k2": 2.0, "Kp": 8.0, "xi": 0.3, "epsilon": 0.02, "v_max": v_max, "K_theta": 2.0,
                      "k_theta": 2.0, "delta_P": 0.05}}


CASES = {
    "move_to_point": dict(
        controller={"type": "move_to_point", "goal": [2.0, 1.0], "goal_radius": 0.05,
                    "gains": {"K_v": 0.8, "K_h": 3.0}},
        limits={"v_max": 1.0, "omega_max": 2.0}, start=[0.0, 0.0, 0.5], half=(0.05, 0.05, 0.02),
        horizon=1.0, obstacles=[{"circle": {"center": [1.0, -1.0], "radius": 0.3}}], bound=(1.0, 2.0)),
    "move_to_point_diffdrive": dict(
        controller={"type": "move_to_point", "goal": [2.0, 1.0], "goal_radius": 0.05,
                    "gains": {"K_v": 0.3, "K_h": 2.0}},
        limits={"v_max": 1.0, "omega_max": 6.0}, model="diffdrive", wheels={"radius": 0.05, "track": 0.3, "speed_max": 100.0},
        start=[0.0, 0.0, 0.4], half=(0.03, 0.03, 0.02), horizon=1.0, obstacles=[], bound=(1.0, 6.3)),
    # the wheels saturate (v_max and omega_max ask up to 26 rad/s of a wheel): the faster wheel at its
    # limit while v = v_max, then the speed free (rho = 2, at 0.21 s), then the wheels free (from 0.25 s)
    "move_to_point_wheels": dict(
        controller={"type": "move_to_point", "goal": [2.0, 1.0], "goal_radius": 0.05,
                    "gains": {"K_v": 0.5, "K_h": 3.0}},
        limits={"v_max": 1.0, "omega_max": 2.0}, model="diffdrive",
        wheels={"radius": 0.05, "track": 0.3, "speed_max": 20.0},
        start=[0.0, 0.0, 0.3], half=(0.03, 0.03, 0.02), horizon=0.3, obstacles=[], bound=(1.0, 2.0)),
    "move_to_pose": dict(
        controller={"type": "move_to_pose", "goal": [2.0, 1.0, 0.0], "goal_radius": 0.05,
                    "heading_tol": None, "gains": {"K_rho": 1.0, "K_alpha": 4.0, "K_beta": -1.0}},
        limits={"v_max": 1.0, "omega_max": 3.0}, start=[0.0, 0.0, 0.2], half=(0.03, 0.03, 0.02),
        horizon=1.0, obstacles=[], bound=(1.0, 3.0)),
    "follow_line": dict(
        controller={"type": "follow_line", "line": [0.0, 1.0, -1.0], "speed": 0.8,
                    "gains": {"K_d": 0.5, "K_h": 1.0}},
        limits={"v_max": 1.0, "omega_max": 2.0}, start=[0.0, 0.0, 0.3], half=(0.05, 0.05, 0.02),
        horizon=2.0, obstacles=[{"polygon": {"points": [[1.0, 2.0], [2.0, 2.0], [2.0, 3.0]]}}], bound=(1.0, 2.0)),
    "follow_circle": dict(
        controller={"type": "follow_circle", "center": [0.0, 0.0], "radius": 1.0, "frequency": 0.1,
                    "gains": {"K_p": 1.0, "K_i": 0.5, "K_d": 0.0, "K_h": 3.0, "distance": 0.1}},
        limits={}, start=[0.5, 0.0, 0.0], half=(0.02, 0.02, 0.01), horizon=1.0, obstacles=[],
        bound=(3.0, 10.0)),
    "reactive_limit_cycle": dict(
        controller={"type": "reactive_limit_cycle", "goal": [10.0, 0.0], "goal_radius": 0.3,
                    "d_detect": 1.0},
        limits={"omega_max": 6.0}, start=[2.0, 0.0, 0.0], half=(0.05, 0.05, 0.02),
        horizon=0.6, obstacles=[{"polygon": {"points": [[4.6, -0.1], [5.4, -0.1], [5.4, 0.7], [4.6, 0.7]]}}],
        bound=(3.0, 6.0)),
    # the seed-000 benchmark scene (benchmarks/bench_verify.py): into avoidance at 0.42 s and back
    # to attraction at 4.39-4.60 s; speeds |v| <= K |P - T| < 4.2 m/s, |omega| < 3 m/s simulated
    "reactive_benchmark": dict(
        controller={"type": "reactive_limit_cycle", "goal": [10.0, 0.0], "goal_radius": 0.3, "d_detect": 1.0},
        limits={}, start=[2.0, 0.0, 0.0], half=(0.05, 0.05, 0.02), horizon=5.0,
        obstacles=[{"circle": {"center": [5.0, 0.3], "radius": 0.5}}], bound=(4.2, 6.0)),
    # seed 001's regularized tracking_limit_cycle from go-to-goal near its virtual target: the
    # start is within R_s of the obstacle, ahead of it and past the end point, so at t = 0 the robot
    # enters avoidance and at once go-to-goal, 0.116 m from P = (5.085, 0) (R_s + eps = 0.72 m from
    # the obstacle, just beyond its projection); it reaches e = delta_P at 0.45-0.55 s (the switch
    # to turning on the spot: the piece go_to_goal:0:cw:at_target), turns there and returns to
    # tracking the line at 0.64-0.67 s. A go-to-goal gain v_max of 1.5 makes the approach short
    "tracking_at_target": dict(
        controller=_tracking_near_target(1.5), limits={}, start=[4.98, -0.05, 0.4], half=(0.002, 0.002, 0.002),
        horizon=1.0, obstacles=[{"circle": {"center": [5.0, -0.715], "radius": 0.4}}], bound=(0.5, 8.0)),
}


#: Corke's laws over the 10 s horizon of their benchmark scenes (benchmarks/bench_verify.py
#: --types), enclosed in their charts through the saturation pieces.
LONG_CASES = {
    f"{name}_10s": dict(controller=controller, limits=limits, start=start, half=(0.05, 0.05, 0.02),
                        horizon=10.0, obstacles=[], bound=bound)
    for name, (controller, limits, start, bound) in {
        "move_to_point": ({"type": "move_to_point", "goal": [9.0, 4.0], "goal_radius": 0.01,
                           "gains": {"K_v": 0.5, "K_h": 3.0}}, {"v_max": 1.0, "omega_max": 2.0}, [0.0, 0.0, 0.3],
                          (1.0, 2.0)),
        "move_to_pose": ({"type": "move_to_pose", "goal": [9.0, 4.0, 0.0], "goal_radius": 0.01, "heading_tol": None,
                          "gains": {"K_rho": 0.5, "K_alpha": 3.0, "K_beta": -1.0}}, {"v_max": 1.0, "omega_max": 3.0},
                         [0.0, 0.0, 0.2], (1.0, 3.0)),
        "follow_line": ({"type": "follow_line", "line": [0.0, 1.0, -1.0], "speed": 0.8,
                         "gains": {"K_d": 0.5, "K_h": 1.0}}, {"v_max": 1.0, "omega_max": 2.0}, [0.0, 0.0, 0.3],
                        (1.0, 2.0)),
    }.items()  # (follow_circle's bench scene at 8 splits, its 10 s taking a minute: FOLLOW_CIRCLE_BENCH)
}

#: ``follow_circle``'s benchmark scene (the pursuit point 0.5 m ahead, the robot closing to 0.1 m
#: behind it) over the first 4 s, its sets of second order (Taylor models) through the transient.
FOLLOW_CIRCLE_BENCH = dict(
    controller={"type": "follow_circle", "center": [0.0, 0.0], "radius": 1.0, "frequency": 0.05,
                "gains": {"K_p": 1.0, "K_i": 0.5, "K_d": 0.0, "K_h": 3.0, "distance": 0.1}},
    limits={}, start=[0.5, 0.0, 0.0], half=(0.05, 0.05, 0.02), horizon=4.0, obstacles=[], bound=(3.0, 10.0))


def check_against_simulator(name: str, random: int, n_split: int | None, case: dict | None = None) -> None:
    case = case if case is not None else {**CASES, **LONG_CASES}[name]
    sc, verdict, trace = verify_and_simulate(case, DT, n_split, random)
    env = verdict.envelope
    assert env is not None and env.complete, (name, verdict.reason)
    v_bound, w_bound = case["bound"]
    tol = np.array([2 * DT * v_bound, 2 * DT * v_bound, 2 * DT * w_bound]) + 1e-9
    pose = assert_poses_inside(name, trace, env, tol)  # (runs, S, 3)
    assert verdict.safe is True, (name, verdict.reason)  # every case keeps its distance
    if verdict.safe is True:
        world = build_world(sc.spec.world)
        if not world.is_empty:
            clearance, _ = world.disc_clearance(pose[..., :2].reshape(-1, 2), 0.2)
            assert np.min(clearance) >= verdict.min_clearance_lower_bound - 1e-9
            assert np.min(clearance) > 0


@pytest.mark.parametrize("name", sorted(CASES))
def test_simulated_poses_lie_in_the_envelope(name: str) -> None:
    check_against_simulator(name, random=4, n_split=1)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_simulated_poses_lie_in_the_envelope_dense(name: str) -> None:
    check_against_simulator(name, random=200, n_split=8)


@pytest.mark.slow
def test_benchmark_scene_at_the_default_split_count() -> None:
    """The seed-000 benchmark scene as ``hybridnav verify`` encloses it (``verify.max_splits``)."""
    check_against_simulator("reactive_benchmark", random=100, n_split=None)


@pytest.mark.slow
def test_tracking_at_target_with_the_scenario_gain() -> None:
    """``tracking_at_target`` with the bundled scene's go-to-goal gain (``v_max = 0.5``) from a wider
    box: e = delta_P at about 1.6 s, back to tracking the line at 1.85-1.95 s."""
    case = {**CASES["tracking_at_target"], "controller": _tracking_near_target(0.5), "half": (0.003, 0.003, 0.003),
            "horizon": 3.0}
    check_against_simulator("tracking_at_target_gain_0.5", random=60, n_split=4, case=case)


@pytest.mark.slow
def test_follow_circle_benchmark_scene_through_its_transient() -> None:
    check_against_simulator("follow_circle_bench", random=100, n_split=8, case=FOLLOW_CIRCLE_BENCH)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(LONG_CASES))
def test_simulated_poses_lie_in_the_envelope_long_horizon(name: str) -> None:
    check_against_simulator(name, random=60, n_split=8)
