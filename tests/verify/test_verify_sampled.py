"""Rate limits and sampled controllers: the envelope against ``hybridnav.simulate``.

Rate limit (``accel_max``): the automaton carries the applied speed as a component that ramps at
``±accel_max`` while it lags the command, is held at ``±v_max``, or equals the command while the
command's own rate is within the limit (the continuous-time limiter). The simulator's limiter is
per step: over each step the applied speed is the previous step's plus at most ``accel_max dt``,
so during a ramp it leads the continuous one by at most ``accel_max dt``; the stated error bound
adds ``accel_max dt t`` in position (``t`` the time) to the switching bound of the continuous
loop's soundness tests (tests/verify/test_soundness_simulate.py).

Sampled controller (``controller.period``): the command is computed every ``period`` and held;
the automaton's held command is reset at those instants, and between them the robot moves under
it exactly as the simulator's RK4 steps do (its error is ``O(dt^5)``): the bound is the
switching delay of the mode switches (taken at the first step at which a margin holds).
"""

from __future__ import annotations

import numpy as np
import pytest

from envelope_checks import assert_poses_inside, verify_and_simulate
from hybridnav.scenario import build_world
from hybridnav.verify import Box, reach, simulate_hybrid
from hybridnav.verify._integrate import LohnerSet
from hybridnav.verify._sampled import sampled_sets
from hybridnav.verify._system import Mode, VerifiableSystem

DT = 0.002

CASES = {
    # starts at rest under a command of 2.2 m/s: ramps at 1 m/s^2 for 1 s, then held at v_max
    "move_to_pose_accel": dict(
        controller={"type": "move_to_pose", "goal": [2.0, 1.0, 0.0], "goal_radius": 0.05,
                    "heading_tol": None, "gains": {"K_rho": 1.0, "K_alpha": 4.0, "K_beta": -1.0}},
        limits={"v_max": 1.0, "omega_max": 3.0, "accel_max": 1.0}, start=[0.0, 0.0, 0.2],
        half=(0.02, 0.02, 0.01), horizon=1.5, obstacles=[], bound=(1.0, 3.0), accel=1.0),
    # the seed-000 scene before the obstacle, sampled at 50 Hz (10 simulator steps per sample; at 10 Hz the
    # sampled attraction loop is unstable: its heading gain ||u|| / l1 ~ 26 rad/s per rad times 0.1 s > 2)
    "reactive_sampled": dict(
        controller={"type": "reactive_limit_cycle", "goal": [10.0, 0.0], "goal_radius": 0.3,
                    "d_detect": 1.0, "period": 0.02},
        limits={"v_max": 0.6}, start=[2.0, 0.0, 0.0], half=(0.02, 0.02, 0.01), horizon=1.0,
        obstacles=[{"circle": {"center": [5.0, 0.3], "radius": 0.5}}], bound=(0.6, 6.0), accel=0.0),
}


def check_against_simulator(name: str, random: int, n_split: int) -> object:
    """The envelope holds every simulated pose (returns it)."""
    case = CASES[name]
    sc, verdict, trace = verify_and_simulate(case, DT, n_split, random, name="sampled")
    env = verdict.envelope
    assert env is not None and env.complete, (name, verdict.reason)
    v_bound, w_bound = case["bound"]
    slew = case["accel"] * DT * case["horizon"]
    tol = np.array([2 * DT * v_bound + slew, 2 * DT * v_bound + slew, 2 * DT * w_bound]) + 1e-9
    pose = assert_poses_inside(name, trace, env, tol)
    assert verdict.safe is True, (name, verdict.reason)
    world = build_world(sc.spec.world)
    if not world.is_empty:
        clearance, _ = world.disc_clearance(pose[..., :2].reshape(-1, 2), 0.2)
        assert np.min(clearance) >= verdict.min_clearance_lower_bound - 1e-9
    return env


def _assert_ramp(env: object) -> None:
    """The applied-speed component starts at 0, ramps at accel_max = 1 and is held at v_max = 1
    (it holds the value it entered with, within one crossing step of the limit; the applied
    speed there is v_max)."""
    k = env.state_names.index("v_applied")
    lo, hi = env.at(0.5)
    assert lo[k] >= 0.45 and hi[k] <= 0.55
    lo, hi = env.at(1.4)
    assert 0.995 <= lo[k] and hi[k] <= 1.005  # (accel_max times the crossing step, 0.005 s)


@pytest.mark.parametrize("name", sorted(CASES))
def test_simulated_poses_lie_in_the_envelope(name: str) -> None:
    env = check_against_simulator(name, random=4, n_split=1)
    if name == "move_to_pose_accel":
        _assert_ramp(env)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_simulated_poses_lie_in_the_envelope_dense(name: str) -> None:
    check_against_simulator(name, random=100, n_split=8)


def test_sampling_instants_reset_the_held_input() -> None:
    """A scalar sampled loop ``x' = u``, ``u := -x`` every 0.5 s: exact at the instants, and the
    sampler agrees."""
    mode = Mode("m", lambda z, p, xp: (z[1], 0.0), sample=lambda z, p, xp: (z[0], -z[0]), bounding=False)
    system = VerifiableSystem(("x", "u"), (mode,), (), "m", period=0.5)
    env = reach(system, Box(np.array([0.9, 0.0]), np.array([1.1, 0.0])), 1.6)
    assert env.complete
    # x(k T) = 0.5^k x0 (x' = -x(kT) over each period of 0.5 s)
    for k in (1, 2, 3):
        lo, hi = env.at(0.5 * k)
        assert lo[0] <= 0.9 * 0.5 ** k and hi[0] >= 1.1 * 0.5 ** k
        assert hi[0] - lo[0] <= 0.2 * 0.5 ** k * (1 + 1e-6)
    traj = simulate_hybrid(system, [1.0, 0.0], 1.6)
    assert np.allclose(traj.states(np.array([0.25, 0.75, 1.25]))[:, 0], [0.75, 0.375, 0.1875])


def test_sampled_sets_keep_the_correlation() -> None:
    """The mean-value form of ``(x, y) -> (x, x + y)`` on a tilted set is exact, where the box
    image would double the width."""
    A = np.array([[[1.0, 0.0], [-1.0, 1.0]]])  # the set y = -x + r2
    sets = LohnerSet(np.zeros((1, 2)), A, np.array([[-1.0, -0.01]]), np.array([[1.0, 0.01]]))
    out = sampled_sets(lambda c: (c[0], c[0] + c[1]), sets)
    lo, hi = out.box()
    assert hi[0, 1] - lo[0, 1] <= 0.02 + 1e-9  # x + y = r2
    assert hi[0, 0] - lo[0, 0] <= 2.0 + 1e-9


#: The sampled seed-000 scene started 1.6 m before the obstacle: the switch into avoidance at
#: about 0.2 s, after which the enclosure of the sampled loop diverges (docs/verification.md,
#: "Rate limits and sampled controllers").
SWITCH_CASE = dict(CASES["reactive_sampled"], start=[3.4, 0.0, 0.0], horizon=0.8)


@pytest.mark.slow
def test_sampled_switch_into_avoidance_stops_with_its_reason() -> None:
    """Through the switch into avoidance the sampled loop is enclosed up to where it stops, every
    simulated pose inside; the verdict is null with the reason naming the enclosure's growth
    from before the switch."""
    sc, verdict, trace = verify_and_simulate(SWITCH_CASE, DT, 1, 4, name="sampled-switch")
    env = verdict.envelope
    assert verdict.safe is None and not env.complete
    assert "avoidance" in env.modes_visited and env.t1[-1] > 0.4
    assert "the enclosure's widths grew from (x 0.04" in verdict.reason and "before the switch into avoidance" \
        in verdict.reason, verdict.reason
    v_bound, w_bound = SWITCH_CASE["bound"]
    assert_poses_inside("sampled-switch", trace, env, np.array([2 * DT * v_bound, 2 * DT * v_bound,
                                                                2 * DT * w_bound]) + 1e-9)
