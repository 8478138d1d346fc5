"""Deformable Virtual Zone avoidance and the combined law (docs/seed003.md §4, properties 6-8, 11, 13)."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from hybridnav.controllers.dvz import (
    DVZGains,
    blending,
    corner_exit_u_oa,
    corner_ranges,
    desired_intrusion,
    dvz_initial_state,
    dvz_law,
    intrusion,
    ray_bearings,
    solve_speed,
    zone_boundary,
    zone_shape,
    zone_signature,
    zone_signature_partials,
)
from hybridnav.controllers.path_following import path_following_kinematic
from hybridnav.errors import ScenarioError
from hybridnav.paths import LinePath, WaypointPath

GAINS = DVZGains()
BEARINGS = ray_bearings(32)
D_MAX = 5.0
ROBOT_RADIUS = 0.2
LINE = LinePath(0.0, 1.0, 0.0)  # the x axis, travelled towards +x


def cast_circles(x, y, theta, bearings, circles, d_max=D_MAX):
    """Exact ranges from robot centres ``(N,)`` along ``bearings (K,)`` to discs ``[(cx, cy, r)]``."""
    x, y, theta = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, theta))
    angle = theta[:, None] + np.asarray(bearings)[None, :]
    ux, uy = np.cos(angle), np.sin(angle)
    ranges = np.full(angle.shape, d_max)
    for cx, cy, radius in circles:
        fx, fy = x[:, None] - cx, y[:, None] - cy
        b = fx * ux + fy * uy
        c = fx * fx + fy * fy - radius * radius
        disc = b * b - c
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        hit = (disc >= 0.0) & (t >= 0.0)
        ranges = np.where(c <= 0.0, 0.0, np.where(hit, np.minimum(ranges, t), ranges))
    return ranges


def cast_wall(x, y, theta, bearings, wall_y, d_max=D_MAX):
    """Ranges to the horizontal wall ``Y = wall_y`` (above the robots)."""
    angle = np.atleast_1d(theta)[:, None] + np.asarray(bearings)[None, :]
    with np.errstate(divide="ignore"):
        t = (wall_y - np.atleast_1d(y)[:, None]) / np.sin(angle)
    return np.where((t > 0.0) & np.isfinite(t), np.minimum(t, d_max), d_max)


def sense(u, ranges, gains=GAINS, bearings=BEARINGS, r=0.0):
    ranges = np.atleast_2d(ranges)
    u = np.broadcast_to(np.asarray(u, dtype=float), ranges.shape[:1])
    return intrusion(u, np.broadcast_to(r, u.shape), ranges, bearings, gains, max_range=D_MAX)


# --------------------------------------------------------------------- property 6: geometry


def _random_zones(rng, n):
    c_x = rng.uniform(0.5, 4.0, n)
    c_y = rng.uniform(0.3, 2.0, n)
    rho = rng.uniform(0.0, 0.9, n)
    a_x = -rho * c_x
    a_y = rng.uniform(-0.9, 0.9, n) * c_y * np.sqrt(1 - rho**2)
    return c_x, c_y, a_x, a_y


def test_signature_lies_on_the_ellipse():
    rng = np.random.default_rng(0)
    c_x, c_y, a_x, a_y = (v[:, None] for v in _random_zones(rng, 200))
    beta = np.linspace(-math.pi, math.pi, 181)[None, :]
    d = zone_signature(beta, c_x, c_y, a_x, a_y)
    assert np.all(d > 0)
    residual = ((d * np.cos(beta) + a_x) / c_x) ** 2 + ((d * np.sin(beta) + a_y) / c_y) ** 2 - 1.0
    assert np.abs(residual).max() < 1e-9


def test_signature_reaches_and_symmetry():
    shape = zone_shape(np.array([0.2, 1.0, 1.5]), 0.0, GAINS)
    c_x, a_x = shape.c_x, shape.a_x
    front = zone_signature(0.0, c_x, shape.c_y, a_x, shape.a_y)
    back = zone_signature(math.pi, c_x, shape.c_y, a_x, shape.a_y)
    np.testing.assert_allclose(front, c_x - a_x, rtol=1e-14)
    np.testing.assert_allclose(back, c_x + a_x, rtol=1e-14)
    np.testing.assert_allclose(front, [1.56, 3.0, 4.875])  # c_x = 1 + u^2, a_x = -c_x / 2
    beta = np.linspace(0, math.pi, 91)
    u = np.linspace(0.2, 1.5, 14)
    zone = zone_boundary(u, 0.0, np.concatenate([beta, -beta]), GAINS)
    np.testing.assert_allclose(zone.d_h[:, :91], zone.d_h[:, 91:], rtol=1e-14)
    assert np.all(np.diff(zone.d_h[:, 0]) > 0)  # d_h(0) grows with u


def test_signature_partials_match_finite_differences():
    rng = np.random.default_rng(1)
    params = [v[:, None] for v in _random_zones(rng, 100)]
    beta = np.linspace(-3.0, 3.0, 61)[None, :]
    analytic = zone_signature_partials(beta, *params)
    names = ["beta", "c_x", "c_y", "a_x", "a_y"]
    h = 1e-6
    for k, name in enumerate(names):
        plus = [beta, *params]
        minus = [beta, *params]
        plus[k] = plus[k] + h
        minus[k] = minus[k] - h
        numeric = (zone_signature(*plus) - zone_signature(*minus)) / (2 * h)
        np.testing.assert_allclose(analytic[name], numeric, atol=2e-7, err_msg=name)


def test_speed_and_turn_rate_derivatives_through_the_zone_law():
    gains = replace(GAINS, K_ay=0.2)
    u = np.linspace(0.2, 1.5, 12)
    r = np.linspace(-1.0, 1.0, 12)
    beta = ray_bearings(64)
    zone = zone_boundary(u, r, beta, gains)
    h = 1e-6
    du = (zone_boundary(u + h, r, beta, gains).d_h - zone_boundary(u - h, r, beta, gains).d_h) / (2 * h)
    dr = (zone_boundary(u, r + h, beta, gains).d_h - zone_boundary(u, r - h, beta, gains).d_h) / (2 * h)
    np.testing.assert_allclose(zone.d_du, du, atol=1e-8)
    np.testing.assert_allclose(zone.d_dr, dr, atol=1e-8)
    assert np.abs(zone.d_dr).max() > 0.01


def test_default_zone_grows_with_speed_in_every_direction():
    """Why c_y = c_ymin + K_cy |u| with K_cy > 0: with a constant width, d_h shrinks with u on the
    front-lateral rays, so J_u could be negative and the implicit speed have several roots."""
    u = np.linspace(0.2, 1.5, 27)
    beta = ray_bearings(720)
    assert zone_boundary(u, 0.0, beta, GAINS).d_du.min() > 0.0
    constant_width = replace(GAINS, c_ymin=0.6, K_cy=0.0)
    assert zone_boundary(u, 0.0, beta, constant_width).d_du.min() < -0.01


# --------------------------------------------------------------------- property 7: intrusion


def test_free_zone_has_no_intrusion():
    out = sense(1.0, np.full((1, 32), D_MAX))
    for key in ("I", "I_l", "I_r", "J_u", "J_theta", "n_intruded"):
        assert out[key][0] == 0
    # readings at the sensor's range never intrude, even if the zone reaches further
    big_zone = replace(GAINS, K_cx=4.0)
    assert sense(1.5, np.full((1, 32), D_MAX), big_zone)["I"][0] == 0.0


def test_intrusion_grows_as_an_obstacle_approaches_and_is_a_barrier():
    distances = np.linspace(3.5, 0.25, 40)
    ranges = np.vstack([cast_circles(0.0, 0.0, 0.0, BEARINGS, [(d + 0.3, 0.1, 0.3)]) for d in distances])
    I = sense(np.ones(40), ranges)["I"]
    assert I[0] == 0.0 and np.all(np.diff(I[I > 0]) > 0)
    close = sense(1.0, np.where(BEARINGS == 0.0, 1e-4, D_MAX)[None, :])["I"][0]
    closer = sense(1.0, np.where(BEARINGS == 0.0, 1e-7, D_MAX)[None, :])["I"][0]
    assert close > 1e3 and closer > 1e2 * close and math.isfinite(closer)


def test_speed_sensitivity_is_non_negative_and_exact():
    rng = np.random.default_rng(4)
    n = 300
    ranges = cast_circles(np.zeros(n), np.zeros(n), rng.uniform(-math.pi, math.pi, n), BEARINGS,
                          [(1.6, 0.2, 0.5), (-0.4, 0.9, 0.3)])
    u = rng.uniform(0.2, 1.5, n)
    out = sense(u, ranges)
    assert np.all(out["J_u"] >= 0.0) and out["J_u"].max() > 0.1
    h = 1e-7
    numeric = (sense(u + h, ranges)["I"] - sense(u - h, ranges)["I"]) / (2 * h)
    # away from the kinks where a ray enters the zone, dI/du = J_u
    smooth = (sense(u + 1e-4, ranges)["n_intruded"] == sense(u - 1e-4, ranges)["n_intruded"])
    assert smooth.mean() > 0.8
    np.testing.assert_allclose(out["J_u"][smooth], numeric[smooth], rtol=1e-6, atol=1e-9)


def test_heading_sensitivity_signs():
    at_45 = [(1.2 * math.cos(math.pi / 4), 1.2 * math.sin(math.pi / 4), 0.3)]
    mirror = [(cx, -cy, r) for cx, cy, r in at_45]
    left = sense(1.0, cast_circles(0, 0, 0, BEARINGS, at_45))
    right = sense(1.0, cast_circles(0, 0, 0, BEARINGS, mirror))
    pair = sense(1.0, cast_circles(0, 0, 0, BEARINGS, at_45 + mirror))
    assert left["J_theta"][0] > 0.0 and left["I_r"][0] == 0.0 and left["I_l"][0] > 0.0
    assert right["J_theta"][0] < 0.0 and right["I_l"][0] == 0.0
    assert right["J_theta"][0] == pytest.approx(-left["J_theta"][0], rel=1e-12)
    assert abs(pair["J_theta"][0]) < 1e-12 * left["J_theta"][0]
    assert pair["I_l"][0] == pytest.approx(pair["I_r"][0], rel=1e-12)


@pytest.mark.parametrize("n_rays, tolerance", [(4096, 5e-3), (32, 0.15)])
def test_heading_sensitivity_of_a_wall_matches_a_rotation(n_rays, tolerance):
    """A wall crossing the zone has no silhouette edge inside it, so J_theta is dI/dtheta."""
    bearings = ray_bearings(n_rays)
    theta = np.array([0.3, 0.0, -0.4])
    wall_y = 0.45
    h = 1e-6

    def I_at(dtheta):
        ranges = cast_wall(np.zeros(3), np.zeros(3), theta + dtheta, bearings, wall_y)
        return sense(np.ones(3), ranges, bearings=bearings)

    out = I_at(0.0)
    numeric = (I_at(h)["I"] - I_at(-h)["I"]) / (2 * h)
    assert np.all(out["I"] > 0.0)
    np.testing.assert_allclose(out["J_theta"], numeric, rtol=tolerance)
    assert out["J_theta"][0] > 0.0  # the wall is on the left, turning left intrudes more


def test_intrusion_lowerings_equal_the_reference():
    """The law lowered to numba is the NumPy reference to the bit; on Python floats (math.hypot
    rounds differently) to the last bits."""
    rng = np.random.default_rng(7)
    n = 200
    gains = replace(GAINS, K_ay=0.3)
    ranges = cast_circles(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n), BEARINGS,
                          [(1.0, 0.0, 0.4), (0.0, 1.2, 0.5), (-1.5, -0.5, 0.6)])
    u, r = rng.uniform(0.2, 1.5, n), rng.uniform(-2, 2, n)
    reference = intrusion(u, r, ranges, BEARINGS, gains, max_range=D_MAX)
    compiled = intrusion(u, r, ranges, BEARINGS, gains, max_range=D_MAX, backend="compiled")
    scalar = intrusion(u[:40], r[:40], ranges[:40], BEARINGS, gains, max_range=D_MAX, backend="scalar")
    for key in reference:
        np.testing.assert_array_equal(compiled[key], reference[key], err_msg=key)
        np.testing.assert_allclose(scalar[key], reference[key][:40], rtol=1e-12, atol=1e-14, err_msg=key)
    assert np.abs(reference["J_r"]).max() > 0.0 and reference["n_intruded"].max() > 3
    # the zone's boundary and derivatives are those of the same laws
    zone = zone_boundary(u, r, BEARINGS, gains)
    inside = (np.maximum(ranges, 1e-6) < zone.d_h) & (ranges < D_MAX)
    weight = 2 * math.pi / 32
    np.testing.assert_allclose(reference["I"], weight * np.where(inside, zone.d_h / np.maximum(ranges, 1e-6) - 1.0,
                                                                 0.0).sum(axis=1), rtol=1e-12)
    np.testing.assert_allclose(reference["J_u"], weight * np.where(inside, zone.d_du / np.maximum(ranges, 1e-6), 0.0).sum(axis=1),
                               rtol=1e-12, atol=1e-14)


# ----------------------------------------------------- corners hidden between two rays (C14)

SPACING = 2 * math.pi / 32


def cast_polygon(bearings, vertices, d_max=D_MAX):
    """Exact ranges from the origin, heading 0, along ``bearings (K,)`` to a closed polygon."""
    start = np.asarray(vertices, dtype=float)
    edge = np.roll(start, -1, axis=0) - start
    ux, uy = np.cos(bearings)[:, None], np.sin(bearings)[:, None]
    den = ux * edge[None, :, 1] - uy * edge[None, :, 0]
    safe = np.where(den != 0.0, den, 1.0)
    t = (start[None, :, 0] * edge[None, :, 1] - start[None, :, 1] * edge[None, :, 0]) / safe
    along = (start[None, :, 0] * uy - start[None, :, 1] * ux) / safe
    hit = (den != 0.0) & (t > 0.0) & (along >= 0.0) & (along <= 1.0)
    return np.minimum(np.where(hit, t, np.inf).min(axis=1), d_max)


def corner_polygon(distance, bearing, angle, arm=0.8):
    """A convex pentagon whose vertex of interior angle ``angle`` points at the origin from
    ``distance`` along ``bearing``, with edges of length ``arm`` (no other vertex sharper)."""
    out = np.array([math.cos(bearing), math.sin(bearing)])
    vertex = distance * out
    sides = [vertex + arm * np.array([math.cos(bearing + k * angle / 2), math.sin(bearing + k * angle / 2)])
             for k in (1, -1)]
    return np.array([vertex, sides[0], sides[0] + arm * out, sides[1] + arm * out, sides[1]])


@pytest.mark.parametrize("angle_deg", [75.0, 90.0, 120.0])
def test_a_corner_between_two_rays_intrudes_at_least_as_much_as_a_dense_belt(angle_deg):
    polygon = corner_polygon(0.5, 0.5 * SPACING, math.radians(angle_deg))  # midway between rays 0 and 1
    raw = cast_polygon(BEARINGS, polygon)[None, :]
    corrected = corner_ranges(raw, BEARINGS, GAINS.min_corner_angle, max_range=D_MAX)
    dense_bearings = ray_bearings(4096)
    dense = sense(1.0, cast_polygon(dense_bearings, polygon)[None, :], bearings=dense_bearings)["I"][0]
    # both edges carry two hits: the neighbouring chords meet at the vertex, so the two rays beside
    # it read the vertex's own distance, seen along them (0.5 / cos(spacing / 2))
    seen = 0.5 / math.cos(0.5 * SPACING)
    assert np.all(raw[0, [0, 1]] > seen + 0.03)
    np.testing.assert_allclose(corrected[0, [0, 1]], seen, rtol=1e-12)
    assert sense(1.0, raw)["I"][0] < dense <= sense(1.0, corrected)["I"][0]
    assert np.all(corrected <= raw)


def test_a_corner_beside_a_missed_ray_is_brought_to_its_distance():
    """The scene that grazed a convex corner by 0.2 mm (random world 27), in the robot's frame:
    the vertex (0.19979 m) lies 0.13 deg past ray 24, whose neighbour ray 23 misses, and the edge
    ray 24 hits runs almost along it (2.3 mm further)."""
    polygon = np.array([[0.05782753, -0.20699304], [0.43071853, -0.69489064], [0.10670751, -1.09905208],
                        [-0.05968701, -1.11813431], [-0.17216088, -1.0960726], [0.0004419, -0.19979248]])
    vertex = math.hypot(*polygon[-1])
    raw = cast_polygon(BEARINGS, polygon)[None, :]
    corrected = corner_ranges(raw, BEARINGS, GAINS.min_corner_angle, max_range=D_MAX)
    assert raw[0, 23] == D_MAX and raw.min() > vertex + 2e-3
    assert vertex - 0.03 < corrected.min() <= vertex
    # a lone hit (its neighbours miss): a corner of 75 deg may hide up to the next ray, where it is
    # seen from the hit under sin(75 - 11.25) / sin(75) of the reading
    lone = np.where(np.arange(32) == 5, 1.0, D_MAX)[None, :]
    np.testing.assert_allclose(corner_ranges(lone, BEARINGS, math.radians(75.0), max_range=D_MAX)[0, 5],
                               math.sin(math.radians(75.0) - SPACING) / math.sin(math.radians(75.0)), rtol=1e-12)


def test_walls_keep_their_readings_and_circles_barely_move():
    theta = np.array([0.0, 0.3, -0.5])
    wall = cast_wall(np.zeros(3), np.zeros(3), theta, BEARINGS, 0.6)
    np.testing.assert_allclose(corner_ranges(wall, BEARINGS, GAINS.min_corner_angle, max_range=D_MAX), wall,
                               rtol=1e-12)
    distances = np.linspace(2.0, 0.25, 10)
    circles = np.vstack([cast_circles(0.0, 0.0, 0.0, BEARINGS, [(d + 1.0, 0.3, 1.0)]) for d in distances])
    factor = corner_ranges(circles, BEARINGS, GAINS.min_corner_angle, max_range=D_MAX) / circles
    # the secant triangle of a circle is second order in the spacing (chords of 0.4 m at 2 m, 0.05 m at 0.25 m)
    assert np.all(factor <= 1.0) and factor.min() > 0.94
    assert np.all(factor[distances < 1.0].min(axis=1) > 0.985)
    np.testing.assert_array_equal(factor[circles == D_MAX], 1.0)  # misses stay misses
    np.testing.assert_array_equal(corner_ranges(circles, BEARINGS, math.pi, max_range=D_MAX), circles)


def test_corner_ranges_lowerings_equal_the_reference_in_any_ray_order():
    rng = np.random.default_rng(21)
    n = 300
    theta = rng.uniform(-math.pi, math.pi, n)
    ranges = np.vstack([
        cast_circles(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), theta, BEARINGS,
                     [(1.0, 0.0, 0.4), (0.0, 1.2, 0.5), (-1.5, -0.5, 0.6)]),
        np.vstack([cast_polygon(BEARINGS, corner_polygon(rng.uniform(0.2, 1.5), rng.uniform(0, 2 * math.pi),
                                                         rng.uniform(1.2, 2.5))) for _ in range(100)]),
        rng.uniform(0.1, 6.0, (100, 32)),
    ])
    order = rng.permutation(32)
    for angle in (GAINS.min_corner_angle, math.radians(110.0), 0.3):
        reference = corner_ranges(ranges, BEARINGS, angle, max_range=D_MAX)
        compiled = corner_ranges(ranges[:, order], BEARINGS[order], angle, max_range=D_MAX, backend="compiled")
        np.testing.assert_array_equal(compiled, reference[:, order])
        scalar = corner_ranges(ranges[::10, order], BEARINGS[order], angle, max_range=D_MAX, backend="scalar")
        np.testing.assert_allclose(scalar, reference[::10, order], rtol=1e-12, atol=1e-15)
        assert np.all(reference <= np.maximum(ranges, 1e-6)) and np.mean(reference < ranges) > 0.1


def test_the_law_reads_the_corner_ranges():
    rng = np.random.default_rng(22)
    n = 20
    polygons = np.vstack([cast_polygon(BEARINGS, corner_polygon(rng.uniform(0.3, 1.0), rng.uniform(0, 2 * math.pi),
                                                                math.radians(80.0))) for _ in range(n)])
    args = [np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, 1.0), np.full(n, -0.2),
            np.full(n, 1.0), np.zeros(n, dtype=bool)]
    law = dvz_law(*args, polygons, LINE, GAINS, max_range=D_MAX)
    raw = replace(GAINS, min_corner_angle=math.pi)
    corrected = corner_ranges(polygons, BEARINGS, GAINS.min_corner_angle, max_range=D_MAX)
    same = dvz_law(*args, corrected, LINE, raw, max_range=D_MAX)
    for key in ("u", "r", "I", "J_u", "J_theta", "u_oa_dot"):
        np.testing.assert_allclose(law[key], same[key], rtol=1e-12, atol=1e-15, err_msg=key)
    assert np.any(dvz_law(*args, polygons, LINE, raw, max_range=D_MAX)["I"] < law["I"])


# ------------------------------------------------------- property 8: blending, free space


def test_blending_is_one_in_free_space_and_decreasing():
    I = np.concatenate([[0.0], np.logspace(-6, 4, 200)])
    f = blending(I, GAINS.K_I)
    assert f[0] == 1.0 and np.all((f > 0) & (f <= 1)) and np.all(np.diff(f) < 0)


def test_free_space_combined_law_is_path_following():
    rng = np.random.default_rng(8)
    n = 200
    path = WaypointPath([[0, 0], [10, 0], [14, 8], [2, 12]], corner_radius=2.0)
    x, y = rng.uniform(-2, 14, (2, n))
    theta = rng.uniform(-math.pi, math.pi, n)
    s = rng.uniform(0, path.length, n)
    u_pf = rng.uniform(0.0, GAINS.u_max, n)
    u_oa = rng.uniform(-GAINS.u_max, 0.0, n)
    free = np.full((n, 32), D_MAX)
    out = dvz_law(x, y, theta, s, u_pf, u_oa, u_pf, np.zeros(n, bool), free, path, GAINS, max_range=D_MAX)
    u = np.clip(u_oa + u_pf, GAINS.u_min, GAINS.u_max)
    np.testing.assert_array_equal(out["u"], u)
    assert np.all(out["f"] == 1.0) and np.all(out["r_oa"] == 0.0)
    u_dot = np.where(out["speed_saturated"], 0.0, out["u_pf_dot"] + out["u_oa_dot"])
    np.testing.assert_array_equal(out["u_dot"], u_dot)
    reference = path_following_kinematic(x, y, theta, s, u, u_dot, path, GAINS.path_following())
    unsaturated = np.abs(reference["r"]) < GAINS.r_max
    assert unsaturated.mean() > 0.25
    np.testing.assert_allclose(out["r"][unsaturated], reference["r"][unsaturated], rtol=1e-12, atol=1e-12)
    for key in ("s_dot", "V1", "s1", "y1", "psi", "delta"):
        np.testing.assert_allclose(out[key], reference[key], rtol=1e-12, atol=1e-12, err_msg=key)
    # in free space u_OA relaxes to 0 and u_PF drives u to u_d
    np.testing.assert_allclose(out["u_oa_dot"], np.where(u_oa < 0, -GAINS.K_uOA_release * u_oa, 0.0))
    np.testing.assert_allclose(out["u_pf_dot"], GAINS.K_uPF * (GAINS.u_d - u))


# --------------------------------------------------------- property 11: speed law, bounds


def _random_scenes(rng, n):
    theta = rng.uniform(-math.pi, math.pi, n)
    return theta, cast_circles(rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), theta, BEARINGS,
                               [(1.5, 0.3, 0.5), (0.2, -1.0, 0.3), (-1.0, 0.8, 0.4)])


def test_implicit_speed_is_solved_and_lowerings_match_the_reference():
    rng = np.random.default_rng(9)
    n = 400
    _, ranges = _random_scenes(rng, n)
    u_pf = rng.uniform(0.0, GAINS.u_max, n)
    u_oa = rng.uniform(-GAINS.u_max, 0.0, n)
    u = solve_speed(u_pf, u_oa, ranges, BEARINGS, GAINS, max_range=D_MAX)
    compiled = solve_speed(u_pf, u_oa, ranges, BEARINGS, GAINS, max_range=D_MAX, backend="compiled")
    np.testing.assert_array_equal(compiled, u)
    scalar = solve_speed(u_pf[:40], u_oa[:40], ranges[:40], BEARINGS, GAINS, max_range=D_MAX, backend="scalar")
    np.testing.assert_allclose(scalar, u[:40], atol=1e-11)
    assert np.all((u >= GAINS.u_min) & (u <= GAINS.u_max))
    f = blending(sense(u, ranges)["I"], GAINS.K_I)
    residual = u - np.clip(u_oa + f * u_pf, GAINS.u_min, GAINS.u_max)
    assert np.abs(residual).max() < 1e-10
    intruded = sense(u, ranges)["I"] > 0
    assert intruded.mean() > 0.5
    # the residual is increasing in u, so the root is unique
    grid = np.linspace(GAINS.u_min, GAINS.u_max, 60)
    g = np.array([grid_u - np.clip(u_oa + blending(sense(np.full(n, grid_u), ranges)["I"], GAINS.K_I) * u_pf,
                                   GAINS.u_min, GAINS.u_max) for grid_u in grid])
    assert np.all(np.diff(g, axis=0) > 0)


def test_lagged_zone_speed_would_flip_but_the_solved_speed_is_a_fixed_point():
    """docs/seed003.md §4.7: iterating u_{k+1} = u_OA + f(I(u_k)) u_PF oscillates; the root does not."""
    ranges = cast_circles(0.0, 0.0, 0.0, BEARINGS, [(2.2, 0.0, 0.5)])
    gains = replace(GAINS, K_I=10.0)
    u_pf, u_oa = np.array([1.5]), np.array([0.0])
    u = np.array([1.0])
    lagged = []
    for _ in range(40):
        f = blending(sense(u, ranges, gains)["I"], gains.K_I)
        u = np.clip(u_oa + f * u_pf, gains.u_min, gains.u_max)
        lagged.append(u[0])
    assert max(np.abs(np.diff(lagged[-10:]))) > 0.3  # period-2 flip
    root = solve_speed(u_pf, u_oa, ranges, BEARINGS, gains, max_range=D_MAX)
    f = blending(sense(root, ranges, gains)["I"], gains.K_I)
    assert root[0] == pytest.approx(float(np.clip(u_oa + f * u_pf, gains.u_min, gains.u_max)[0]), abs=1e-11)


def test_speed_and_turn_rate_bounds_hold_in_both_modes():
    rng = np.random.default_rng(10)
    n = 500
    theta, ranges = _random_scenes(rng, n)
    corner = rng.uniform(size=n) < 0.5
    u_corner = rng.uniform(GAINS.u_min, GAINS.u_max, n)
    out = dvz_law(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), theta, rng.uniform(-5, 5, n),
                  rng.uniform(0, GAINS.u_max, n), rng.uniform(-GAINS.u_max, 0, n), u_corner, corner, ranges,
                  LINE, GAINS, max_range=D_MAX)
    assert np.all((out["u"] >= GAINS.u_min) & (out["u"] <= GAINS.u_max))
    assert np.all(np.abs(out["r"]) <= GAINS.r_max)
    np.testing.assert_array_equal(np.abs(out["r"][corner]), GAINS.r_c)
    np.testing.assert_array_equal(out["u"][corner], u_corner[corner])
    assert np.all(out["u_corner_dot"][corner] <= 0.0)
    assert np.all(out["u_pf_dot"][corner] == 0.0) and np.all(out["u_oa_dot"][corner] == 0.0)
    assert np.all(out["u_corner_dot"][~corner] == 0.0)


def test_corner_speed_decreases_monotonically_to_u_min():
    ranges = cast_circles(0.0, 0.0, 0.0, BEARINGS, [(1.0, 0.6, 0.3), (1.0, -0.6, 0.3)])
    u_corner = np.array([1.2])
    speeds = []
    for _ in range(800):
        out = dvz_law(0.0, 0.0, 0.0, 0.0, 1.0, 0.0, u_corner, True, ranges, LINE, GAINS, max_range=D_MAX)
        speeds.append(out["u"][0])
        u_corner = u_corner + 0.01 * out["u_corner_dot"]
    assert np.all(np.diff(speeds) <= 0.0)
    assert speeds[-1] == pytest.approx(GAINS.u_min, abs=1e-3)


def test_integrated_speeds_do_not_wind_up():
    free = np.full((4, 32), D_MAX)
    out = dvz_law(np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4),
                  np.array([GAINS.u_max, 0.0, 0.5, 0.5]), np.array([-1.2, -0.2, 0.0, -GAINS.u_max]),
                  np.ones(4), np.zeros(4, bool), free, LINE, GAINS, max_range=D_MAX)
    # u_PF at u_max while u = u_max - 1.2 < u_d wants to grow: held at its bound
    assert out["u"][0] == pytest.approx(GAINS.u_max - 1.2) and out["u_pf_dot"][0] == 0.0
    blocked = cast_circles(0.0, 0.0, 0.0, BEARINGS, [(1.2, 0.0, 0.4)])
    braking = dvz_law(0.0, 0.0, 0.0, 0.0, 1.0, -GAINS.u_max, 1.0, False, blocked, LINE, GAINS, max_range=D_MAX)
    assert braking["I"][0] > 0 and braking["u_oa_dot"][0] == 0.0  # u_OA at its lower bound: held
    assert braking["u"][0] == GAINS.u_min and braking["u_dot"][0] == 0.0


# ------------------------------------------------------------------ corner mode, resets


def test_corner_guards():
    head_on = cast_circles(0.0, 0.0, 0.0, BEARINGS, [(1.2, 0.0, 0.6)])
    offset = cast_circles(0.0, 0.0, 0.0, BEARINGS, [(1.5, 0.9, 0.4)])
    common = (0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0)
    out = dvz_law(*common, False, np.vstack([head_on, offset]), LINE, GAINS, max_range=D_MAX)
    np.testing.assert_array_equal(out["corner_enter"], [True, False])
    np.testing.assert_array_equal(out["corner_exit"], [False, True])


def test_corner_exit_reset_keeps_the_speed_continuous():
    ranges = cast_circles(0.0, 0.0, 0.2, BEARINGS, [(1.5, 0.5, 0.4), (1.4, -0.9, 0.3)])
    u_corner, u_pf = np.array([0.45]), np.array([1.3])
    in_corner = dvz_law(0.0, 0.0, 0.2, 0.0, u_pf, -0.3, u_corner, True, ranges, LINE, GAINS, max_range=D_MAX)
    u_oa = corner_exit_u_oa(u_corner, in_corner["I"], u_pf, GAINS)
    assert -GAINS.u_max < u_oa[0] < 0.0
    nominal = dvz_law(0.0, 0.0, 0.2, 0.0, u_pf, u_oa, u_corner, False, ranges, LINE, GAINS, max_range=D_MAX)
    assert nominal["u"][0] == pytest.approx(u_corner[0], abs=1e-10)


def test_corner_turn_direction_follows_the_heading_error():
    ranges = cast_circles(0.0, 0.0, 0.0, BEARINGS, [(1.0, 0.6, 0.3), (1.0, -0.6, 0.3)])
    y = np.array([-1.0, 1.0, 0.0])  # heading error psi - delta of sign -, +, and exactly 0
    out = dvz_law(np.zeros(3), y, np.zeros(3), np.zeros(3), 1.0, 0.0, 1.0, True, np.repeat(ranges, 3, 0),
                  LINE, GAINS, max_range=D_MAX)
    assert np.sign(out["psi"] - out["delta"]).tolist() == [-1.0, 1.0, 0.0]
    np.testing.assert_array_equal(out["r"], [-GAINS.r_c, GAINS.r_c, GAINS.r_c])


# ---------------------------------------------------- desired intrusion and mirror symmetry


def test_desired_intrusion_sign_rule():
    error = np.array([0.5, 0.5, -0.5, -0.5, 0.3])
    J_theta = np.array([1.0, -1.0, 1.0, -1.0, 0.0])
    reference = desired_intrusion(error, J_theta, GAINS)
    # positive only where path following (which turns by -K (psi - delta)) turns towards the obstacle
    np.testing.assert_array_equal(reference > 0, [False, True, True, False, False])
    np.testing.assert_allclose(np.abs(reference[:4]), GAINS.K_d * np.tanh(GAINS.sigma_d * 0.5))
    literal = desired_intrusion(error, J_theta, replace(GAINS, literal_Id=True))
    np.testing.assert_array_equal(literal > 0, [True, True, False, False, True])


def _mirrored_ranges(ranges):
    """Readings of the mirrored scene (y -> -y): ray i sees what ray -i saw."""
    return np.roll(ranges[:, ::-1], 1, axis=1)


@pytest.mark.parametrize("literal", [False, True])
def test_mirror_symmetry_of_the_law(literal):
    gains = replace(GAINS, literal_Id=literal)
    rng = np.random.default_rng(12)
    n = 200
    x, y = rng.uniform(-1, 1, (2, n))
    theta = rng.uniform(-1.0, 1.0, n)
    s, u_pf, u_oa = rng.uniform(-1, 1, n), rng.uniform(0.5, 1.5, n), rng.uniform(-0.5, 0.0, n)
    circles = [(1.6, 0.35, 0.45)]
    ranges = cast_circles(x, y, theta, BEARINGS, circles)
    mirror_ranges = cast_circles(x, -y, -theta, BEARINGS, [(cx, -cy, r) for cx, cy, r in circles])
    np.testing.assert_allclose(mirror_ranges, _mirrored_ranges(ranges), atol=1e-12)
    args = (s, u_pf, u_oa, 1.0, False)
    out = dvz_law(x, y, theta, *args, ranges, LINE, gains, max_range=D_MAX)
    mirrored = dvz_law(x, -y, -theta, *args, mirror_ranges, LINE, gains, max_range=D_MAX)
    assert (out["I"] > 0).mean() > 0.5
    np.testing.assert_allclose(mirrored["u"], out["u"], atol=1e-10)
    if literal:
        assert np.abs(mirrored["r"] + out["r"]).max() > 1e-2  # the printed I_d breaks the symmetry
    else:
        np.testing.assert_allclose(mirrored["r"], -out["r"], atol=1e-9)
        np.testing.assert_allclose(mirrored["J_theta"], -out["J_theta"], atol=1e-9)



# ------------------------------------------------------------------ other entry points


def test_dynamic_robot_gets_a_speed_command():
    ranges = cast_circles(0.0, 0.0, 0.0, BEARINGS, [(2.0, 0.4, 0.5)])
    out = dvz_law(0.0, 0.0, 0.0, 0.0, 1.2, -0.1, 1.0, False, ranges, LINE, GAINS, max_range=D_MAX,
                  speed=np.array([0.7]), turn_rate=np.array([0.3]))
    I = sense(0.7, corner_ranges(ranges, BEARINGS, GAINS.min_corner_angle, max_range=D_MAX))["I"]
    assert out["I"][0] == pytest.approx(I[0], rel=1e-12)
    assert out["u"][0] == pytest.approx(-0.1 + blending(I, GAINS.K_I)[0] * 1.2, rel=1e-12)
    assert out["u_pf_dot"][0] == pytest.approx(GAINS.K_uPF * (GAINS.u_d - 0.7))


def test_initial_state_and_batch_equals_loop():
    path = WaypointPath([[0, 0], [6, 0], [6, 6]])
    state = dvz_initial_state(np.array([1.0, 5.5]), np.array([0.4, 3.0]), path, GAINS)
    np.testing.assert_allclose(state["s"], path.project(np.array([[1.0, 0.4], [5.5, 3.0]])))
    np.testing.assert_array_equal(state["u_pf"], GAINS.u_d)
    np.testing.assert_array_equal(state["u_oa"], 0.0)
    rng = np.random.default_rng(13)
    n = 12
    theta, ranges = _random_scenes(rng, n)
    args = [rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), theta, rng.uniform(0, 8, n),
            rng.uniform(0, 1.5, n), rng.uniform(-1.5, 0, n), rng.uniform(0.2, 1.5, n), rng.uniform(size=n) < 0.3,
            ranges]
    batch = dvz_law(*args, path, GAINS, max_range=D_MAX)
    reference = dvz_law(*args, path, GAINS, max_range=D_MAX, backend="numpy")
    scalar = dvz_law(*args, path, GAINS, max_range=D_MAX, backend="scalar")
    for i in range(n):
        one = dvz_law(*[a[i:i + 1] for a in args], path, GAINS, max_range=D_MAX)
        for key in batch:
            np.testing.assert_allclose(batch[key][i:i + 1], one[key], rtol=1e-12, atol=1e-12, err_msg=key)
    for key in batch:
        np.testing.assert_array_equal(batch[key], reference[key], err_msg=key)
        np.testing.assert_allclose(scalar[key], reference[key], rtol=1e-9, atol=1e-10, err_msg=key)


@pytest.mark.parametrize("changes, message", [
    ({"K_I": 0.0}, "K_I must be > 0"),
    ({"rho": 1.0}, "rho must be < 1"),
    ({"u_min": 1.2}, "u_min <= u_d <= u_max"),
    ({"corner_exit_eps": 0.5}, "corner_exit_eps"),
    ({"r_c": 3.0}, "r_c must be <= r_max"),
    ({"literal_Id": 1}, "true or false"),
    ({"K_cy": -0.1}, "K_cy must be >= 0"),
    ({"min_corner_angle": 0.0}, "min_corner_angle must lie in (0, pi]"),
    ({"min_corner_angle": 3.5}, "min_corner_angle must lie in (0, pi]"),
])
def test_gains_are_validated(changes, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        replace(GAINS, **changes)


# ------------------------------------------------------------- closed loop (kinematic unicycle)


def run_scene(circles, t_end, *, path=LINE, gains=GAINS, dt=0.01):
    """Euler closed loop of the combined law with guard checks at every step end."""
    x, y, theta = np.zeros(1), np.zeros(1), np.zeros(1)
    state = dvz_initial_state(x, y, path, gains)
    s, u_pf, u_oa, u_corner = state["s"], state["u_pf"], state["u_oa"], state["u_corner"]
    corner = np.zeros(1, bool)
    log = {key: [] for key in ("u", "r", "s_dot", "y1", "psi", "corner", "clearance", "V1", "s")}
    switches = 0
    for _ in range(round(t_end / dt)):
        ranges = cast_circles(x, y, theta, BEARINGS, circles)
        out = dvz_law(x, y, theta, s, u_pf, u_oa, u_corner, corner, ranges, path, gains, max_range=D_MAX)
        clearance = min(math.hypot(x[0] - cx, y[0] - cy) - r for cx, cy, r in circles)
        for key, value in (("u", out["u"]), ("r", out["r"]), ("s_dot", out["s_dot"]), ("y1", out["y1"]),
                           ("psi", out["psi"]), ("corner", corner), ("clearance", [clearance]),
                           ("V1", out["V1"]), ("s", s)):
            log[key].append(float(value[0]))
        x, y, theta = x + dt * out["u"] * np.cos(theta), y + dt * out["u"] * np.sin(theta), theta + dt * out["r"]
        s = path.clamp(s + dt * out["s_dot"])
        u_pf, u_oa = u_pf + dt * out["u_pf_dot"], u_oa + dt * out["u_oa_dot"]
        u_corner = u_corner + dt * out["u_corner_dot"]
        ranges = cast_circles(x, y, theta, BEARINGS, circles)
        guard = dvz_law(x, y, theta, s, u_pf, u_oa, u_corner, corner, ranges, path, gains, max_range=D_MAX)
        if corner[0] and guard["corner_exit"][0]:
            u_oa = corner_exit_u_oa(u_corner, guard["I"], u_pf, gains)
            corner, switches = np.zeros(1, bool), switches + 1
        elif not corner[0] and guard["corner_enter"][0]:
            u_corner = guard["u"].copy()
            corner, switches = np.ones(1, bool), switches + 1
    return {key: np.array(value) for key, value in log.items()}, switches


def test_offset_obstacle_is_avoided_without_corner_and_the_path_rejoined():
    log, switches = run_scene([(10.0, 0.5, 1.0)], 28.0)
    assert log["clearance"].min() > ROBOT_RADIUS + 0.1  # measured 0.368 m
    assert switches == 0 and not log["corner"].any()
    assert np.all((log["u"] >= GAINS.u_min) & (log["u"] <= GAINS.u_max))
    assert abs(log["y1"][-1]) < 0.05 and abs(log["psi"][-1]) < 0.05
    assert log["u"][-1] == pytest.approx(GAINS.u_d, abs=0.01)
    assert log["y1"].min() < -0.5  # it did go round


@pytest.mark.slow
def test_u_trap_is_escaped_through_corner_mode():
    trap = ([(10.0 + 0.6 * i, -1.2, 0.35) for i in range(3)] + [(11.2, -1.2 + 0.6 * j, 0.35) for j in range(1, 5)]
            + [(10.0 + 0.6 * i, 1.2, 0.35) for i in range(3)])
    log, switches = run_scene(trap, 40.0)
    assert log["clearance"].min() > ROBOT_RADIUS  # measured 0.264 m
    assert log["corner"].any() and switches <= 4
    assert (log["s_dot"] < 0).any()  # the target backtracks towards the closest point
    corner_speed = log["u"][log["corner"].astype(bool)]
    assert abs(log["y1"][-1]) < 0.05 and abs(log["psi"][-1]) < 0.05
    assert corner_speed.min() >= GAINS.u_min
