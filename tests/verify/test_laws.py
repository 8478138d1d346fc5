"""Seed-000 control laws (hybridnav.controllers.limit_cycle) and the NumPy namespace."""

from __future__ import annotations

import numpy as np
import pytest

from hybridnav.controllers import limit_cycle as lc
from hybridnav.xp import numpy_namespace as xp
from hybridnav.xp import unwrap_like, wrap_angle

RNG = np.random.default_rng(20240601)
GOAL = (10.0, 0.0)
OBST = (5.0, 0.3, 0.5)


def _states(n: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return RNG.uniform(-2, 12, n), RNG.uniform(-4, 4, n), RNG.uniform(-12, 12, n)


def test_wrap_angle_range_and_values() -> None:
    a = np.array([np.pi, -np.pi, 3 * np.pi, 0.5, -7.0])
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(w[:2], [np.pi, np.pi])
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)


def test_unwrap_like_picks_the_nearest_branch() -> None:
    a = np.array([3.0, -3.0, 0.1])
    ref = np.array([-3.3, 9.4, 0.0])
    out = unwrap_like(a, ref)
    np.testing.assert_allclose(out, [3.0 - 2 * np.pi, -3.0 + 4 * np.pi, 0.1])


def test_attraction_closed_loop_is_linear_in_offset_point() -> None:
    """docs/seed000_001.md §0.2: dP/dt = -K (P - T), so V1 = d^2/2 has dV1/dt = -K d^2."""
    x, y, th = _states()
    K, l1 = 0.5, 0.15
    v, w = lc.attraction_input(x, y, th, *GOAL, K, l1, xp)
    dx, dy, dth = lc.unicycle_field(x, y, th, v, w, xp)
    # offset-point velocity (docs/seed000_001.md §0.1 with (l1, 0))
    dxp = dx - w * l1 * np.sin(th)
    dyp = dy + w * l1 * np.cos(th)
    xp_, yp_ = lc.offset_point(x, y, th, l1, xp)
    np.testing.assert_allclose(dxp, -K * (xp_ - GOAL[0]), atol=1e-12)
    np.testing.assert_allclose(dyp, -K * (yp_ - GOAL[1]), atol=1e-12)
    # the hand-simplified form the verifier integrates is the same field
    f = lc.attraction_field_offset(xp_, yp_, th, *GOAL, K, l1, xp)
    np.testing.assert_allclose(f[0], dxp, atol=1e-12)
    np.testing.assert_allclose(f[1], dyp, atol=1e-12)
    np.testing.assert_allclose(f[2], dth, atol=1e-10)


def test_centre_form_of_attraction_matches_spec() -> None:
    """docs/seed000_001.md §0.2 centre-coordinate formulas."""
    x, y, th = _states()
    K, l1 = 0.7, 0.2
    v, w = lc.attraction_input(x, y, th, *GOAL, K, l1, xp)
    v_spec = -K * ((x - GOAL[0]) * np.cos(th) + (y - GOAL[1]) * np.sin(th) + l1)
    w_spec = -(K / l1) * ((y - GOAL[1]) * np.cos(th) - (x - GOAL[0]) * np.sin(th))
    np.testing.assert_allclose(v, v_spec, atol=1e-12)
    np.testing.assert_allclose(w, w_spec, atol=1e-10)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_limit_cycle_field_and_jacobian(direction: float) -> None:
    xs, ys = RNG.uniform(-2, 2, 200), RNG.uniform(-2, 2, 200)
    Rc = 1.1
    # on the circle the field is tangent; clockwise turns negatively about the centre
    t = np.linspace(0, 2 * np.pi, 50)
    c1, c2 = lc.limit_cycle_field(Rc * np.cos(t), Rc * np.sin(t), Rc, direction, xp)
    np.testing.assert_allclose(c1 * np.cos(t) + c2 * np.sin(t), 0.0, atol=1e-12)
    assert np.all(np.sign(np.cos(t) * c2 - np.sin(t) * c1) == -direction)
    J = lc.limit_cycle_jacobian(xs, ys, Rc, direction, xp)
    h = 1e-6
    for k, (a, b) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        dx = h if b == 0 else 0.0
        dy = h if b == 1 else 0.0
        fp = lc.limit_cycle_field(xs + dx, ys + dy, Rc, direction, xp)[a]
        fm = lc.limit_cycle_field(xs - dx, ys - dy, Rc, direction, xp)[a]
        np.testing.assert_allclose(J[k], (fp - fm) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_heading_error_equals_wrapped_difference(direction: float) -> None:
    x, y, th = _states()
    F1, F2 = lc.limit_cycle_field(x - OBST[0], y - OBST[1], 1.0, direction, xp)
    e = lc.heading_error(F1, F2, th, xp)
    ref = wrap_angle(np.arctan2(F2, F1) - th)
    np.testing.assert_allclose(np.cos(e - ref), 1.0, atol=1e-12)
    assert np.all(e > -np.pi) and np.all(e <= np.pi)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_avoidance_heading_error_decays_exponentially(direction: float) -> None:
    """docs/seed000_001.md §0.7 check 2: d(theta_e)/dt = -K_p theta_e under the avoidance law."""
    x, y, th = _states()
    ox, oy, Rc, va, Kp = OBST[0], OBST[1], 1.0, 0.4, 4.0
    v, w = lc.avoidance_input(x, y, th, ox, oy, Rc, direction, va, Kp, xp)
    dx, dy, dth = lc.unicycle_field(x, y, th, v, w, xp)
    h = 1e-6

    def err(s: float) -> np.ndarray:
        F1, F2 = lc.limit_cycle_field(x + s * dx - ox, y + s * dy - oy, Rc, direction, xp)
        return lc.heading_error(F1, F2, th + s * dth, xp)

    e0 = err(0.0)
    ok = np.abs(e0) < 3.0
    rate = (err(h) - err(-h)) / (2 * h)
    np.testing.assert_allclose(rate[ok], -Kp * e0[ok], atol=1e-5)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_polar_form_is_the_push_forward_of_the_centre_loop(direction: float) -> None:
    x, y, th = _states()
    ox, oy, Rc, va, Kp = OBST[0], OBST[1], 1.0, 0.4, 4.0
    r, phi, te = lc.to_limit_cycle_coordinates(x, y, th, ox, oy, Rc, direction, xp)
    X, Y, TH = lc.from_limit_cycle_coordinates(r, phi, te, ox, oy, Rc, direction, xp)
    np.testing.assert_allclose(X, x, atol=1e-12)
    np.testing.assert_allclose(Y, y, atol=1e-12)
    np.testing.assert_allclose(TH, th, atol=1e-12)  # theta stays unwrapped
    v, w = lc.avoidance_input(x, y, th, ox, oy, Rc, direction, va, Kp, xp)
    f = np.array(lc.unicycle_field(x, y, th, v, w, xp))
    h = 1e-6
    up = np.array(lc.to_limit_cycle_coordinates(*(np.array([x, y, th]) + h * f), ox, oy, Rc, direction, xp))
    dn = np.array(lc.to_limit_cycle_coordinates(*(np.array([x, y, th]) - h * f), ox, oy, Rc, direction, xp))
    fd = (up - dn) / (2 * h)
    fp = np.array(lc.avoidance_field_polar(r, phi, te, Rc, direction, va, Kp, xp))
    ok = np.abs(te) < 3.0
    np.testing.assert_allclose(fp[:, ok], fd[:, ok], atol=1e-6)


def test_geometry_of_action_selection() -> None:
    # robot at the origin, target on +x: obstacle above the line is left (ccw), below right (cw)
    x = np.zeros(3)
    y = np.zeros(3)
    ox = np.array([5.0, 5.0, 5.0])
    oy = np.array([0.3, -0.3, 0.0])
    side = lc.side_of_line(x, y, 10.0, 0.0, ox, oy, xp)
    np.testing.assert_allclose(side, [3.0, -3.0, 0.0])
    np.testing.assert_allclose(lc.perpendicular_distance(x, y, 10.0, 0.0, ox, oy, xp), [0.3, 0.3, 0.0])
    np.testing.assert_allclose(lc.projection_fraction(x, y, 10.0, 0.0, ox, oy, xp), 0.5)
    assert lc.influence_radius(0.2, 0.5, 0.3) == pytest.approx(1.0)


def test_blocking_margin_sign_matches_the_rules() -> None:
    RI = 1.0
    cases = [  # (x, y, d_detect, blocks)
        (0.0, 0.0, np.inf, True),      # on the line, far: the bare D_PRO rule
        (0.0, 0.0, 1.0, False),        # too far to be detected
        (3.6, 0.0, 1.0, True),         # detected (D_RO - R_O = 0.93)
        (0.0, 4.0, np.inf, False),     # D_PRO > R_I
        (6.0, 0.0, np.inf, False),     # obstacle behind the robot
    ]
    for x, y, dd, blocks in cases:
        m = lc.blocking_margin(np.array([x]), np.array([y]), *GOAL, *OBST, RI, dd, xp)
        assert (m[0] > 0) == blocks, (x, y, dd)


def test_action_selection_takes_the_nearest_blocking_one() -> None:
    """The reset entering avoidance: the nearest blocking obstacle, clockwise when its centre is
    right of (or on) the line robot -> target."""
    from hybridnav.controllers.reactive import ReactiveParams, enter_avoidance

    circles = [(6.0, 0.2, 0.5), (3.0, -0.2, 0.4), (2.0, 5.0, 0.5)]
    obstacles = np.array([(cx, cy, r, lc.influence_radius(0.2, r, 0.3)) for cx, cy, r in circles])
    p = ReactiveParams(10.0, 0.0, 0.05, 0.5, 0.15, 4.0, 0.4, np.inf, obstacles)
    x = np.array([[0.0, 4.0, 0.0], [0.0, 0.0, -4.0], [0.0, 0.0, 0.0]])
    idx, direction = enter_avoidance(x, None, None, p)
    assert list(idx) == [1, 0, -1]
    assert list(direction) == [1.0, -1.0, 0.0]


def test_batch_equals_loop() -> None:
    x, y, th = _states(20)
    batch = np.array(lc.avoidance_input(x, y, th, 5.0, 0.3, 1.0, -1.0, 0.4, 4.0, xp)[1])
    loop = np.array([lc.avoidance_input(x[i:i + 1], y[i:i + 1], th[i:i + 1], 5.0, 0.3, 1.0, -1.0,
                                        0.4, 4.0, xp)[1][0] for i in range(20)])
    np.testing.assert_array_equal(batch, loop)


def test_goal_polar_chart_of_attraction_is_the_push_forward_of_the_centre_loop() -> None:
    """The verifier's attraction chart ``(rho, beta, theta)`` (offset point in polar coordinates
    about the target): round trip, and the hand-written field equals the push-forward of the
    centre-coordinate law (``drho/dt = -K rho``, ``dbeta/dt = 0``)."""
    from hybridnav.verify._reactive import _CHARTS

    _GOAL_POLAR, _attraction_goal_polar = _CHARTS["goal_polar"].chart, _CHARTS["goal_polar"].field

    x, y, th = _states()
    p = {"goal_x": GOAL[0], "goal_y": GOAL[1], "K": 0.5, "l1": 0.15}
    w = np.array(_GOAL_POLAR.to_chart((x, y, th), p, xp))
    z = np.array(_GOAL_POLAR.from_chart(tuple(w), p, xp))
    np.testing.assert_allclose(z, np.array([x, y, th]), atol=1e-9)
    assert np.all(np.abs(w[1] - th) <= np.pi + 1e-12)  # beta on the branch nearest theta
    v, om = lc.attraction_input(x, y, th, *GOAL, p["K"], p["l1"], xp)
    f = np.array(lc.unicycle_field(x, y, th, v, om, xp))
    h = 1e-6
    up = np.array(_GOAL_POLAR.to_chart(tuple(np.array([x, y, th]) + h * f), p, xp))
    dn = np.array(_GOAL_POLAR.to_chart(tuple(np.array([x, y, th]) - h * f), p, xp))
    fd = (up - dn) / (2 * h)
    fp = np.array(np.broadcast_arrays(*_attraction_goal_polar(tuple(w), p, xp)))
    ok = (w[0] > 0.5) & (np.abs(np.abs(w[1] - th) - np.pi) > 0.1)
    np.testing.assert_allclose(fp[:, ok], fd[:, ok], atol=1e-5)


def test_goal_polar_chart_encloses_boxes_across_the_atan2_cut() -> None:
    """Interval image of a box whose direction to the target straddles ±pi stays tight (the
    angle is taken from both branch cuts) and holds every point of the box."""
    from hybridnav.verify import IVal, interval_namespace
    from hybridnav.verify._reactive import _CHARTS

    _GOAL_POLAR = _CHARTS["goal_polar"].chart

    p = {"goal_x": 0.0, "goal_y": 0.0, "l1": 0.15}
    lo = np.array([5.0, -0.05, np.pi - 0.02])
    hi = np.array([5.1, 0.05, np.pi + 0.02])
    box = tuple(IVal(lo[k], hi[k]) for k in range(3))
    rho, beta, th = _GOAL_POLAR.to_chart(box, p, interval_namespace)
    assert beta.hi - beta.lo < 0.05
    pts = RNG.uniform(lo, hi, (2000, 3))
    w = np.array(_GOAL_POLAR.to_chart(tuple(pts.T), p, xp))
    assert np.all((w[1] >= beta.lo) & (w[1] <= beta.hi))
    assert np.all((w[0] >= rho.lo) & (w[0] <= rho.hi))
