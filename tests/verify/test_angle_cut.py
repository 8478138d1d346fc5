"""Wrapped angles across the cut at ±pi on intervals (``AngleUnion``) and ``move_to_pose``'s
direction choice decided on a start box whose goal lies straight behind it."""

from __future__ import annotations

import math

import numpy as np
import pytest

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


def test_start_box_behind_the_goal_is_enclosed_from_t0() -> None:
    """``002-move-to-pose`` with a start box: the direction no longer asks to split the box; the
    enclosure stops at t = 0 on the law's own jump (``beta`` across pi: both turns occur)."""
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario

    spec = {"version": 1, "name": "behind", "world": {"obstacles": []},
            "robots": [{"name": "r1", "model": "unicycle", "radius": 0.2, "start": [9.0, 5.0, 0.0],
                        "limits": {"v_max": 1.0, "accel_max": 1.0, "omega_max": math.pi},
                        "controller": {"type": "move_to_pose", "goal": [5.0, 5.0, math.pi], "goal_radius": 0.05,
                                       "heading_tol": None, "gains": {"K_rho": 3.0, "K_alpha": 8.0, "K_beta": -3.0}}}],
            "sim": {"dt": 0.01, "duration": 0.05, "integrator": "rk4"},
            "verify": {"horizon": 0.05, "initial_box": {"r1": {"x": 0.05, "y": 0.05, "theta": 0.02}}}}
    verdict = verify_scenario(scenario_from_dict(spec), n_split=1)["r1"]
    assert verdict.safe is None and "split the box" not in verdict.reason
    assert "cannot continue at t=0" in verdict.reason and "wrap_angle" in verdict.reason, verdict.reason
