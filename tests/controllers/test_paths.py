"""Arc-length paths: geometry consistency, curvature continuity, projection robustness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hybridnav.errors import ScenarioError
from hybridnav.paths import CirclePath, LinePath, WaypointPath, wrap_angle

SQUARE_ISH = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 12.0], [-3.0, 0.0]]


def _finite_difference_checks(path, s, h=1e-6):
    """Max errors of dp/ds = tangent, dtheta/ds = c_c, dc_c/ds = g_c by central differences."""
    p_plus, th_plus, c_plus, _ = path.sample(s + h)
    p_minus, th_minus, c_minus, _ = path.sample(s - h)
    _, theta, _, _ = path.sample(s)
    curvature, rate = path.curvature(s), path.curvature_rate(s)
    tangent = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return (
        np.abs((p_plus - p_minus) / (2 * h) - tangent).max(),
        np.abs((th_plus - th_minus) / (2 * h) - curvature).max(),
        np.abs((c_plus - c_minus) / (2 * h) - rate).max(),
    )


# --------------------------------------------------------------------------------------- lines


def test_line_matches_contract_conventions():
    line = LinePath(1.0, -2.0, 3.0)
    n = math.hypot(1.0, -2.0)
    np.testing.assert_allclose(line.direction, np.array([-2.0, -1.0]) / n)
    foot = line.point(np.array(0.0))
    np.testing.assert_allclose(foot @ np.array([1.0, -2.0]) + 3.0, 0.0, atol=1e-15)
    np.testing.assert_allclose(foot @ line.direction, 0.0, atol=1e-15)  # foot of the origin
    rng = np.random.default_rng(0)
    q = rng.uniform(-5, 5, (50, 2))
    d = (q[:, 0] - 2.0 * q[:, 1] + 3.0) / n
    np.testing.assert_allclose(line.signed_offset(q), d, atol=1e-13)
    s = line.project(q)
    s1, y1 = line.frenet(q, s)
    np.testing.assert_allclose(s1, 0.0, atol=1e-13)
    np.testing.assert_allclose(y1, d, atol=1e-13)
    # positive offset is to the left of travel
    left = line.point(np.array([1.0]))[0] + np.array([-line.direction[1], line.direction[0]])
    assert line.signed_offset(left[None])[0] == pytest.approx(1.0)
    assert line.length == math.inf and line.clamp(np.array([1e9]))[0] == 1e9
    assert line.curvature(s).max() == 0.0 and line.curvature_rate(s).max() == 0.0


def test_line_rejects_degenerate_coefficients():
    with pytest.raises(ScenarioError, match="a = b = 0"):
        LinePath(0.0, 0.0, 1.0)
    with pytest.raises(ScenarioError, match="finite"):
        LinePath(1.0, math.nan, 0.0)


# ------------------------------------------------------------------------------------- circles


@pytest.mark.parametrize("direction, sense", [("ccw", 1.0), ("cw", -1.0)])
def test_circle_geometry(direction, sense):
    circle = CirclePath((1.0, -2.0), 5.0, direction)
    s = np.linspace(-40.0, 40.0, 801)
    errors = _finite_difference_checks(circle, s)
    assert max(errors) < 1e-8
    np.testing.assert_allclose(circle.curvature(s), sense / 5.0)
    np.testing.assert_allclose(np.hypot(*(circle.point(s) - [1.0, -2.0]).T), 5.0)
    np.testing.assert_allclose(circle.point(np.array([0.0])), [[6.0, -2.0]])
    np.testing.assert_allclose(circle.point(s + circle.length), circle.point(s), atol=1e-12)
    assert circle.periodic and circle.length == pytest.approx(10 * math.pi)


def test_circle_projection_follows_the_hint_branch():
    circle = CirclePath((0.0, 0.0), 2.0)
    q = circle.point(np.array([1.0, 5.0])) * 1.5
    hint = np.array([1.0 + 3 * circle.length + 0.2, 5.0 - circle.length])
    s = circle.project(q, hint)
    np.testing.assert_allclose(s, [1.0 + 3 * circle.length, 5.0 - circle.length], atol=1e-12)
    assert np.all((circle.project(q) >= 0) & (circle.project(q) < circle.length))
    _, y1 = circle.frenet(q, s)
    np.testing.assert_allclose(y1, -1.0, atol=1e-12)  # outside a ccw circle is to the right


@pytest.mark.parametrize("kwargs, message", [
    ({"center": (0, 0), "radius": 0.0}, "radius must be > 0"),
    ({"center": (0, 0), "radius": 1.0, "direction": "left"}, "'ccw' or 'cw'"),
    ({"center": (0,), "radius": 1.0}, r"\[x, y\]"),
])
def test_circle_rejects_bad_input(kwargs, message):
    with pytest.raises(ScenarioError, match=message):
        CirclePath(**kwargs)


# ------------------------------------------------------------------------------------ waypoints


def test_waypoint_path_geometry_is_consistent_and_curvature_continuous():
    path = WaypointPath(SQUARE_ISH, corner_radius=1.0)
    boundaries = path.piece_start
    s = np.linspace(-1.0, path.length + 1.0, 20001)
    near = np.min(np.abs(s[:, None] - boundaries[None, :]), axis=1) < 1e-5
    errors = _finite_difference_checks(path, s[~near])
    assert errors[0] < 1e-8 and errors[1] < 1e-7 and errors[2] < 1e-6
    # continuity of point, heading and curvature across every piece boundary
    for b in boundaries[1:]:
        pair = np.array([b - 1e-10, b + 1e-10])
        p, theta, c, _ = path.sample(pair)
        assert np.abs(p[1] - p[0]).max() < 1e-9
        assert abs(theta[1] - theta[0]) < 1e-9
        assert abs(c[1] - c[0]) < 1e-9
    # ends at the waypoints, corners blended at the requested sharpest radius
    np.testing.assert_allclose(path.point(np.array([0.0, path.length])), [SQUARE_ISH[0], SQUARE_ISH[-1]],
                               atol=1e-12)
    assert np.abs(path.curvature(s)).max() <= 1.0 + 1e-12
    apexes = path.piece_start[2::3]  # line, spiral in, spiral out (starts at the apex), ...
    np.testing.assert_allclose(np.abs(path.curvature(apexes)), 1.0, rtol=1e-12)
    # total turning equals the polyline's
    chords = np.diff(np.array(SQUARE_ISH), axis=0)
    turning = wrap_angle(np.diff(np.arctan2(chords[:, 1], chords[:, 0]))).sum()
    theta_end, theta_start = path.heading(np.array([path.length, 0.0]))
    assert theta_end - theta_start == pytest.approx(turning, abs=1e-12)


def test_waypoint_straight_parts_stay_on_the_segments():
    path = WaypointPath([[0, 0], [4, 0], [4, 3]], corner_radius=0.5)
    first_line = np.linspace(0.0, path.piece_start[1], 50)
    np.testing.assert_allclose(path.point(first_line)[:, 1], 0.0, atol=1e-14)
    last_line = np.linspace(path.piece_start[-1], path.length, 50)
    np.testing.assert_allclose(path.point(last_line)[:, 0], 4.0, atol=1e-12)
    # extension beyond the ends is straight; clamp limits s to [0, L]
    np.testing.assert_allclose(path.point(np.array([-2.0])), [[-2.0, 0.0]], atol=1e-14)
    np.testing.assert_allclose(path.clamp(np.array([-1.0, 1.0, 99.0])), [0.0, 1.0, path.length])


def test_short_segments_shrink_the_blends():
    path = WaypointPath([[0, 0], [1, 0], [1, 1], [0, 1]], corner_radius=5.0)
    curvature = path.curvature(np.linspace(0, path.length, 5001))
    assert np.abs(curvature).max() > 1 / 5.0  # the blend had no room for radius 5
    assert path.length < 3.0  # corners cut
    starts = path.piece_start
    np.testing.assert_allclose(np.diff(starts)[1:3], np.diff(starts)[4:6])  # both corners alike


@pytest.mark.parametrize("points, message", [
    ([[0, 0]], "shape"),
    ([[0, 0], [0, 0], [1, 0]], "coincide"),
    ([[0, 0], [1, 0], [0, 0]], "reverses"),
    ([[0, 0], [1, math.inf]], "finite"),
])
def test_waypoint_path_rejects_bad_points(points, message):
    with pytest.raises(ScenarioError, match=message):
        WaypointPath(points)


def test_waypoint_path_rejects_bad_options():
    with pytest.raises(ScenarioError, match="max_blend_fraction"):
        WaypointPath(SQUARE_ISH, max_blend_fraction=0.7)
    with pytest.raises(ScenarioError, match="corner_radius"):
        WaypointPath(SQUARE_ISH, corner_radius=-1.0)


waypoint_lists = st.lists(
    st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=2, max_size=7
).map(np.array)


def _valid_polyline(points: np.ndarray) -> bool:
    chords = np.diff(points, axis=0)
    if np.hypot(*chords.T).min() < 0.5:
        return False
    turns = wrap_angle(np.diff(np.arctan2(chords[:, 1], chords[:, 0])))
    return bool(np.all(np.abs(turns) < math.pi - 0.05))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(points=waypoint_lists, radius=st.floats(0.2, 3.0))
def test_random_waypoint_paths_have_continuous_curvature(points, radius):
    assume(_valid_polyline(points))
    path = WaypointPath(points, corner_radius=radius)
    for b in path.piece_start[1:]:
        p, theta, c, g = path.sample(np.array([b - 1e-9, b + 1e-9]))
        assert np.abs(p[1] - p[0]).max() < 1e-7
        assert abs(theta[1] - theta[0]) <= 2e-9 * np.abs(c).max() * (1 + 1e-6) + 1e-10
        # continuous: the change over the 2e-9 gap is what the (finite) curvature rate allows
        assert abs(c[1] - c[0]) <= 2e-9 * np.abs(g).max() * (1 + 1e-6) + 1e-10
    inner = np.linspace(0, path.length, 2001)
    away = np.min(np.abs(inner[:, None] - path.piece_start[None, :]), axis=1) > 1e-4
    errors = _finite_difference_checks(path, inner[away])
    assert errors[0] < 1e-6 and errors[1] < 1e-5 * max(1.0, np.abs(path.curvature(inner)).max() ** 2)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(points=waypoint_lists, seed=st.integers(0, 2**31 - 1))
def test_global_projection_is_the_closest_point(points, seed):
    assume(_valid_polyline(points))
    path = WaypointPath(points, corner_radius=1.0)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-25, 25, (40, 2))
    s = path.project(q)
    assert np.all((s >= 0.0) & (s <= path.length))
    dense = path.point(np.linspace(0.0, path.length, 20001))
    best = np.min(np.linalg.norm(q[:, None, :] - dense[None, :, :], axis=-1), axis=1)
    found = np.linalg.norm(q - path.point(s), axis=1)
    assert np.all(found <= best + 1e-9)
    s1, y1 = path.frenet(q, s)
    interior = (s > 1e-9) & (s < path.length - 1e-9)
    # first-order condition, as an error in s: s1 ~ (1 - c_c y1) * (s - s*)
    bend = np.maximum(np.abs(1.0 - path.curvature(s) * y1), 1.0)
    assert np.abs(s1[interior] / bend[interior]).max(initial=0.0) < 1e-9


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(points=waypoint_lists, seed=st.integers(0, 2**31 - 1))
def test_hinted_projection_recovers_points_on_normals(points, seed):
    assume(_valid_polyline(points))
    path = WaypointPath(points, corner_radius=1.0)
    rng = np.random.default_rng(seed)
    s_true = rng.uniform(0.0, path.length, 60)
    p, theta, curvature, _ = path.sample(s_true)
    # inside the radius of curvature the normal foot is the unique local minimum
    offset = rng.uniform(-0.4, 0.4, 60) * np.minimum(1.0, 1.0 / np.maximum(np.abs(curvature), 1e-9))
    q = p + offset[:, None] * np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
    hint = np.clip(s_true + rng.uniform(-0.3, 0.3, 60), -0.5, path.length + 0.5)
    # keep the points whose normal foot is downhill of the hint (no hill of the distance between)
    between = np.clip(hint, 0.0, path.length)[:, None] + np.linspace(0.0, 1.0, 200)[None, :] * (
        s_true - np.clip(hint, 0.0, path.length))[:, None]
    dist = np.linalg.norm(path.point(between) - q[:, None, :], axis=-1)
    downhill = np.all(np.diff(dist, axis=1) <= 1e-12, axis=1)
    assert downhill.mean() > 0.5
    np.testing.assert_allclose(path.project(q, hint)[downhill], s_true[downhill], atol=1e-8)


def test_hinted_projection_never_jumps_between_close_branches():
    # a hairpin: the two legs are 1 m apart, so a global projection jumps where they are close
    path = WaypointPath([[0, 0], [10, 0], [10, 1], [0, 1]], corner_radius=0.3)
    t = np.linspace(0.0, 1.0, 400)
    trajectory = np.stack([1.0 + 8.0 * t, 0.45 + 0.08 * np.sin(20 * t)], axis=1)  # hugs the lower leg
    s = np.empty(len(t))
    hint = path.project(trajectory[:1])
    for k, q in enumerate(trajectory):
        hint = path.project(q[None], hint)
        s[k] = hint[0]
    assert np.abs(np.diff(s)).max() < 0.1
    assert np.all(s < path.piece_start[1])  # stayed on the first leg
    global_s = path.project(trajectory)
    assert np.abs(np.diff(global_s)).max() > 5.0  # the unhinted projection does jump


def test_projection_of_a_batch_equals_the_loop():
    path = WaypointPath(SQUARE_ISH)
    rng = np.random.default_rng(3)
    q = rng.uniform(-5, 15, (30, 2))
    hint = rng.uniform(0, path.length, 30)
    batch = path.project(q, hint)
    loop = np.array([path.project(q[i:i + 1], hint[i:i + 1])[0] for i in range(30)])
    np.testing.assert_array_equal(batch, loop)
    np.testing.assert_allclose(path.signed_offset(q), path.frenet(q, path.project(q))[1])
