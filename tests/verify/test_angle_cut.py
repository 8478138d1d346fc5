"""Wrapped angles across the cut at ±pi on intervals (``AngleUnion``), ``move_to_pose``'s
direction choice decided on a start box whose goal lies straight behind it, and its law's jump at
``beta = ±pi`` as two pieces: starts on it, beside it and boxes across it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envelope_checks import assert_poses_inside, box_starts
from hybridnav.controllers.pose import goal_ahead_direction, initial_direction
from hybridnav.laws import lower
from hybridnav.verify._interval import IBool, IVal
from hybridnav.verify._namespace import AngleUnion
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.xp import wrap_angle

RNG = np.random.default_rng(5)


def _inside(u: AngleUnion, values: np.ndarray) -> np.ndarray:
    """Whether each value (one column per interval of ``u``) lies in one of its two pieces."""
    return ((u.a.lo <= values) & (values <= u.a.hi)) | ((u.b.lo <= values) & (values <= u.b.hi))


def _box(lo: list[float], hi: list[float]) -> tuple[IVal, ...]:
    return tuple(IVal(np.array([a]), np.array([b])) for a, b in zip(lo, hi))


def test_atan2_and_wrap_across_the_cut_keep_both_ends() -> None:
    """atan2 of a box across its cut and the wrapped heading error: every sampled value in one of
    the two pieces, each piece a thin interval at one end of the circle (hull as before)."""
    y = IVal(np.array([-0.05, 0.0, -0.3]), np.array([0.05, 0.0, 0.0]))
    x = IVal(np.array([-4.05, -4.0, -1.0]), np.array([-3.95, -4.0, -0.5]))
    th = IVal(np.array([-0.02, 0.0, 0.1]), np.array([0.02, 0.0, 0.3]))
    a = ixp.atan2(y, x)
    alpha = ixp.wrap_angle(a - th)
    assert isinstance(a, AngleUnion) and isinstance(alpha, AngleUnion)
    np.testing.assert_allclose(a.lo, -math.pi) and np.testing.assert_allclose(a.hi, math.pi)
    n = 4000
    ys = y.lo + RNG.uniform(0, 1, (n, 1)) * (y.hi - y.lo)
    ys[:4] = np.array([y.lo, y.hi, 0.0 * y.lo, -0.0 * y.lo])[:, :]
    xs = x.lo + RNG.uniform(0, 1, (n, 1)) * (x.hi - x.lo)
    ts = th.lo + RNG.uniform(0, 1, (n, 1)) * (th.hi - th.lo)
    assert np.all(_inside(a, np.arctan2(ys, xs)))
    assert np.all(_inside(alpha, wrap_angle(np.arctan2(ys, xs) - ts)))
    assert np.all(alpha.a.hi - alpha.a.lo < 0.6) and np.all(alpha.b.hi - alpha.b.lo < 0.6)
    # |alpha| and the comparisons read the pieces: decided (the goal is behind)
    mag = ixp.abs(alpha)
    assert np.all(mag.lo > math.pi / 2) and np.all(mag.hi <= math.pi + 1e-15)
    assert np.all((alpha == math.pi / 2).must == False) and np.all(~(alpha == math.pi / 2).may)  # noqa: E712
    both = (alpha > -math.pi / 2) & (alpha <= math.pi / 2)  # undecided as two separate tests
    assert isinstance(both, IBool) and not np.any(both.decided)


def test_wrap_angle_union_regroups_pieces() -> None:
    """A piece that itself reaches ±pi after a shift: the four parts regrouped at the two ends."""
    u = AngleUnion.of(IVal(np.array([3.0]), np.array([math.pi])), IVal(np.array([-math.pi]), np.array([-3.0])))
    w = ixp.wrap_angle(u + 0.1)  # [3.1, pi + 0.1] | [-pi + 0.1, -2.9]
    vals = np.concatenate([np.linspace(3.0, math.pi, 50), np.linspace(-math.pi, -3.0, 50)]) + 0.1
    assert np.all(_inside(w, wrap_angle(vals)[:, None]))
    assert float(w.a.lo[0]) > 3.1 - 1e-12 and float(w.b.hi[0]) < -2.89


def test_direction_choice_decided_across_the_cut() -> None:
    """The 002 start box (9, 5, 0) +- (0.05, 0.05, 0.02), goal (5, 5): the goal is straight behind,
    ``alpha`` wraps over the box and the law's test ``|alpha| <= pi / 2`` is decided: reverse; a
    box with the goal ahead: forward; a box across ``alpha = pi / 2``: undecided (both values)."""
    law = lower(goal_ahead_direction, ixp)
    assert np.asarray(law(_box([8.95, 4.95, -0.02], [9.05, 5.05, 0.02]), 5.0, 5.0)).item() == -1.0
    assert np.asarray(law(_box([8.95, 4.95, 3.12], [9.05, 5.05, 3.16]), 5.0, 5.0)).item() == 1.0
    out = law(_box([8.95, 4.95, 1.5], [9.05, 5.05, 1.65]), 5.0, 5.0)
    assert isinstance(out, IVal) and out.lo.item() == -1.0 and out.hi.item() == 1.0
    # the simulator's choice at starts sampled in the first box agrees
    n = 2000
    pts = np.array([8.95, 4.95, -0.02]) + RNG.uniform(0, 1, (n, 3)) * np.array([0.1, 0.1, 0.04])
    assert np.all(initial_direction(pts[:, 0], pts[:, 1], pts[:, 2], 5.0, 5.0) == -1.0)


@pytest.mark.parametrize("alpha", [0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi, 1.0, -2.0,
                                   math.nextafter(math.pi / 2, 0), math.nextafter(-math.pi / 2, 0)])
def test_direction_law_as_before_on_floats(alpha: float) -> None:
    """``|alpha| < pi / 2 or alpha == pi / 2`` is ``-pi / 2 < alpha <= pi / 2`` on doubles."""
    theta = np.array([0.0, 0.3, -2.0, 1e-9])
    bearing = wrap_angle(theta + alpha)
    gx, gy = 2.0 * np.cos(bearing), 2.0 * np.sin(bearing)
    got = np.array([initial_direction(0.0, 0.0, t, float(a), float(b)) for t, a, b in zip(theta, gx, gy)])
    a = wrap_angle(np.arctan2(gy, gx) - theta)
    np.testing.assert_array_equal(got, np.where((a > -math.pi / 2) & (a <= math.pi / 2), 1.0, -1.0))


def _behind_scene(start: list[float], half: tuple[float, float, float], horizon: float, dt: float) -> dict:
    """``002-move-to-pose``'s robot (the goal straight behind it, its goal heading opposite: the
    start on the law's jump ``beta = pi``) from ``start`` with the initial box ``half``."""
    return {"version": 1, "name": "behind", "world": {"obstacles": []},
            "robots": [{"name": "r1", "model": "unicycle", "radius": 0.2, "start": start,
                        "limits": {"v_max": 1.0, "accel_max": 1.0, "omega_max": math.pi},
                        "controller": {"type": "move_to_pose", "goal": [5.0, 5.0, math.pi], "goal_radius": 0.05,
                                       "heading_tol": None, "gains": {"K_rho": 3.0, "K_alpha": 8.0, "K_beta": -3.0}}}],
            "sim": {"dt": dt, "duration": horizon, "integrator": "rk4", "stop": "duration"},
            "verify": {"horizon": horizon, "initial_box": {"r1": dict(zip(("x", "y", "theta"), half))}}}


def test_the_jumps_sides_are_decided_in_exact_arithmetic() -> None:
    """The cut ``b = theta* + flip - phi = pi`` lies 2.4e-16 rad below the bearing of the 002 start
    (9, 5): the start is wholly on its upper side (``b < pi``: the simulator's ``beta = +pi``, the
    turn at ``-omega_max``), with a negative bound on the margin of the jump; 1e-9 m lower it is
    below; a box around it is across. The cut's doubles bracket it and are neighbours."""
    from fractions import Fraction

    from hybridnav.verify._corke import _PI, _beta_jump_split

    coordinate, sides, cuts = _beta_jump_split((5.0, 5.0, math.pi)).cut((-1.0,))
    params = {"goal_x": (5.0, 5.0), "goal_y": (5.0, 5.0), "goal_theta": (math.pi, math.pi)}
    lo = np.array([[9.0, 5.0, 0.0], [9.0, 5.0 - 1e-9, 0.0], [8.95, 4.95, -0.02], [9.0, 5.0 + 1e-9, 0.3]])
    hi = np.array([[9.0, 5.0, 0.0], [9.0, 5.0 - 1e-9, 0.0], [9.05, 5.05, 0.02], [9.0, 5.0 + 1e-9, 0.3]])
    side, bound = sides(lo, hi, params)
    np.testing.assert_array_equal(side, [1, -1, 0, 1])
    assert -1e-15 < bound[0] < 0.0 and bound[1] < 0.0 and bound[3] < bound[0]
    below, above = cuts(np.array([3.1]), np.array([3.2]), params)
    cut = 2 * Fraction(math.pi) - _PI
    assert coordinate == 2 and Fraction(float(above[0])) <= cut <= Fraction(float(below[0]))
    assert math.nextafter(float(above[0]), math.inf) == below[0]


@pytest.mark.parametrize("start, turn", [([9.0, 5.0, 0.0], -1), ([8.5, 5.0, -0.01], -1), ([9.0, 5.0 + 1e-9, 0.0], -1),
                                         ([9.0, 5.0 - 1e-9, 0.0], 1), ([9.0, 5.0 - 1e-3, -0.01], 1)])
def test_starts_on_the_jump_and_beside_it_turn_their_sides_way(start: list[float], turn: int) -> None:
    """Point starts exactly on the cut (``y = 5``: the simulator's ``wrap_angle`` gives ``beta =
    pi``, as exact arithmetic does) and just beside it: the enclosure is complete over 0.5 s in
    the turn of the start's side only (the heading's envelope at 0.5 s on that side of 0), and the
    simulated run (dt 1 ms) stays inside."""
    import hybridnav
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario

    sc = scenario_from_dict(_behind_scene(start, (0.0, 0.0, 0.0), 0.5, 0.001))
    verdict = verify_scenario(sc)["r1"]
    env = verdict.envelope
    assert verdict.safe is True and env.complete, verdict.reason
    lo, hi = env.at(0.5)
    assert (hi[2] < start[2] - 0.2) if turn < 0 else (lo[2] > start[2] + 0.2), (lo, hi)
    assert_poses_inside(str(start), hybridnav.simulate(sc), env, np.array([2e-3, 2e-3, 5e-3]))


def test_start_box_across_the_jump_holds_both_turns() -> None:
    """``002-move-to-pose`` with a start box across the jump: each part starts on its side and
    both turns are enclosed over 0.05 s (safe); simulated starts on both sides, exactly on the cut
    (``y = 5``) and at the box's corners stay inside."""
    import hybridnav
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario

    sc = scenario_from_dict(_behind_scene([9.0, 5.0, 0.0], (0.05, 0.05, 0.02), 0.05, 0.001))
    verdict = verify_scenario(sc, n_split=1)["r1"]
    assert verdict.safe is True and verdict.envelope.complete, verdict.reason
    starts = np.array([8.95, 4.95, -0.02]) + RNG.uniform(0, 1, (40, 3)) * np.array([0.1, 0.1, 0.04])
    starts[:10, 1] = 5.0  # on the cut
    starts[10:14, 1] = 5.0 + np.array([-1e-9, 1e-9, -1e-12, 1e-12])
    corners = np.array([[x, y, t] for x in (8.95, 9.05) for y in (4.95, 5.05) for t in (-0.02, 0.02)])
    starts = np.concatenate([starts, corners])
    trace = hybridnav.simulate(sc, runs=starts.shape[0], initial_poses=starts[:, None, :])
    pose = assert_poses_inside("box across the jump", trace, verdict.envelope, np.array([2e-3, 2e-3, 5e-3]))
    assert pose[:, -1, 2].min() < -0.1 and pose[:, -1, 2].max() > 0.1  # both turns occur


@pytest.mark.parametrize("centre, turn", [([9.0, 5.006, -0.01], -1), ([9.0, 4.994, 0.01], 1)])
def test_start_box_beside_the_jump_turns_one_way(centre: list[float], turn: int) -> None:
    """A start box wholly on one side of the jump, 1.5 mrad of ``b`` from it, heading error away
    from it: it starts in its side's piece and only that turn is enclosed over 0.5 s; simulated
    starts (centre, corners, uniform) stay inside."""
    import hybridnav
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario

    half = (0.005, 0.005, 0.005)
    sc = scenario_from_dict(_behind_scene(centre, half, 0.5, 0.001))
    verdict = verify_scenario(sc, n_split=4)["r1"]
    env = verdict.envelope
    assert verdict.safe is True and env.complete, verdict.reason
    lo, hi = env.at(0.5)
    assert (hi[2] < centre[2] - 0.2) if turn < 0 else (lo[2] > centre[2] + 0.2), (lo, hi)
    starts = box_starts({"start": centre, "half": half}, 24, np.random.default_rng(3))
    trace = hybridnav.simulate(sc, runs=starts.shape[0], initial_poses=starts[:, None, :])
    assert_poses_inside(str(centre), trace, env, np.array([2e-3, 2e-3, 5e-3]))
