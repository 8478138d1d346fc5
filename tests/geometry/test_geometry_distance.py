"""Signed distance, disc clearance and swept clearance: against shapely, the NumPy reference,
brute-force sampling, and batch == loop."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from geometry_strategies import (
    circles,
    coordinate,
    expected_signed_distance,
    polygons,
    segments,
    worlds,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.geometry import Circle, Polygon, Segment, World

points_strategy = st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=20).map(
    lambda p: np.array(p, dtype=float)
)


def _random_points(seed: int, n: int, spread: float = 8.0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-spread, spread, (n, 2))


@settings(max_examples=100, deadline=None)
@given(st.one_of(circles(), polygons(convex=True), polygons(convex=False), segments()), points_strategy)
def test_signed_distance_to_one_shape_matches_shapely(shape, points):
    world = World.from_shapes([shape])
    dist, owner = world.signed_distance(points)
    expected = np.array([expected_signed_distance(world, p)[0] for p in points])
    np.testing.assert_allclose(dist, expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(owner, 0)
    if isinstance(shape, Segment):
        assert np.all(dist >= 0)


@settings(max_examples=60, deadline=None)
@given(worlds(), points_strategy)
def test_signed_distance_to_a_scene_is_the_nearest_obstacle(world, points):
    dist, owner = world.signed_distance(points)
    if world.n_obstacles == 0:
        assert np.all(np.isinf(dist)) and np.all(owner == -1)
        return
    per_obstacle = np.array([expected_signed_distance(world, p) for p in points])
    np.testing.assert_allclose(dist, per_obstacle.min(axis=1), rtol=0, atol=1e-9)
    # the owner achieves the minimum
    np.testing.assert_allclose(per_obstacle[np.arange(len(points)), owner], dist, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(worlds(max_each=4), st.integers(0, 2**32 - 1))
def test_kernels_equal_numpy_references(world, seed):
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-8, 8, (200, 2))
    p1 = p0 + rng.normal(0, 1.0, (200, 2)) * rng.uniform(0, 1, (200, 1))
    radii = rng.uniform(0, 0.5, 200)
    dist, owner = world.signed_distance(p0)
    dist_ref, owner_ref = world.signed_distance_reference(p0)
    np.testing.assert_allclose(dist, dist_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(owner, owner_ref)
    swept, swept_owner = world.swept_disc_clearance(p0, p1, radii)
    swept_ref, swept_owner_ref = world.swept_disc_clearance_reference(p0, p1, radii)
    # to the bit: the kernel roots the least squared edge distance of a loop once, the reference
    # takes the least of the roots (the root is monotone and correctly rounded)
    np.testing.assert_array_equal(swept, swept_ref)
    np.testing.assert_array_equal(swept_owner, swept_owner_ref)


def test_signed_distance_examples():
    world = World.from_shapes(
        [
            Circle([2, 0], 0.5, id="rock"),
            Polygon([[0, 1], [1, 1], [1, 2], [0, 2]], id="box"),
            Segment([3, -1], [3, 1], id="wall"),
        ],
        bounds=((-5, -5), (10, 5)),
    )
    dist, owner = world.signed_distance([[0.5, 1.5], [2, 0], [3, 0.5], [20, 0], [-4, -4.5], [1, 1.5]])
    np.testing.assert_allclose(dist, [-0.5, -0.5, 0.0, -10.0, 0.5, 0.0])
    assert [world.obstacle_ids[i] for i in owner] == ["box", "rock", "wall", "bounds", "bounds", "box"]
    clearance, _ = world.disc_clearance([[2, 0.8], [3.25, 0]], [0.2, 0.1])
    np.testing.assert_allclose(clearance, [0.1, 0.15])
    empty = World()
    dist, owner = empty.signed_distance(np.zeros((3, 2)))
    assert np.all(np.isinf(dist)) and np.all(owner == -1)


def test_leading_shapes_are_kept():
    world = World(circles=[Circle([0, 0], 1)])
    dist, owner = world.signed_distance(np.full((4, 5, 2), 3.0))
    assert dist.shape == owner.shape == (4, 5)
    clearance, _ = world.disc_clearance(np.full((4, 5, 2), 3.0), 0.5)
    np.testing.assert_allclose(clearance, np.hypot(3, 3) - 1.5)


def test_bad_shapes_of_points_raise():
    world = World(circles=[Circle([0, 0], 1)])
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        world.signed_distance(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="radii"):
        world.disc_clearance(np.zeros((3, 2)), np.ones(4))
    with pytest.raises(ValueError, match="same shape"):
        world.swept_disc_clearance(np.zeros((3, 2)), np.zeros((4, 2)), 0.1)


def test_batch_equals_loop():
    world = World.from_shapes(
        [Circle([1, 1], 0.5), Polygon([[2, -1], [4, -1], [3, 1]]), Segment([-2, -2], [-2, 2])],
        bounds=((-6, -6), (6, 6)),
    )
    p0 = _random_points(3, 64)
    p1 = p0 + np.random.default_rng(4).normal(0, 0.5, p0.shape)
    radii = np.linspace(0.0, 0.4, 64)
    dist, owner = world.signed_distance(p0)
    swept, swept_owner = world.swept_disc_clearance(p0, p1, radii)
    for i in range(64):
        d, o = world.signed_distance(p0[i : i + 1])
        s, so = world.swept_disc_clearance(p0[i : i + 1], p1[i : i + 1], radii[i])
        assert d[0] == dist[i] and o[0] == owner[i]
        assert s[0] == swept[i] and so[0] == swept_owner[i]


# ----------------------------------------------------------------------------- swept clearance


@settings(max_examples=50, deadline=None)
@given(worlds(max_each=3), st.integers(0, 2**32 - 1))
def test_swept_clearance_is_at_most_the_endpoint_clearances(world, seed):
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-8, 8, (100, 2))
    p1 = p0 + rng.normal(0, 1.5, (100, 2))
    radii = rng.uniform(0, 0.5, 100)
    swept, _ = world.swept_disc_clearance(p0, p1, radii)
    c0, _ = world.disc_clearance(p0, radii)
    c1, _ = world.disc_clearance(p1, radii)
    assert np.all(swept <= np.minimum(c0, c1) + 1e-12)


@settings(max_examples=50, deadline=None)
@given(worlds(max_each=3), st.integers(0, 2**32 - 1))
def test_swept_clearance_is_exact_along_paths_outside_polygons(world, seed):
    """Sampling the path densely gives the same minimum (to the sampling step) unless the path
    enters a polygon or leaves the arena, where only an upper bound of 0 is promised."""
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-8, 8, (60, 2))
    p1 = p0 + rng.normal(0, 1.0, (60, 2))
    s = np.linspace(0, 1, 401)
    path = p0[:, None, :] + s[None, :, None] * (p1 - p0)[:, None, :]
    sampled, _ = world.signed_distance(path)
    swept, _ = world.swept_disc_clearance(p0, p1, 0.0)
    step = np.hypot(*(p1 - p0).T) / 400
    if world.n_obstacles == 0:
        assert np.all(np.isinf(swept))
        return
    polygon_ids = [i for i, shape in enumerate(world.shapes) if isinstance(shape, Polygon)]
    if world.has_bounds:
        polygon_ids.append(world.bounds_owner)
    _, owners = world.signed_distance(path)
    inside_closed = np.any((sampled < 0) & np.isin(owners, polygon_ids), axis=1)
    # outside polygons the swept value is the exact minimum: below every sample and within one
    # sampling step (distance is 1-Lipschitz) of the smallest
    ok = ~inside_closed
    lowest = sampled.min(axis=1)
    assert np.all(swept[ok] <= lowest[ok] + 1e-9)
    assert np.all(lowest[ok] - swept[ok] <= step[ok] + 1e-9)
    # a path through a polygon or out of the arena is reported as touching at least
    assert np.all(swept[inside_closed] <= 0.0)


@settings(max_examples=200, deadline=None)
@given(segments(), st.floats(0.01, 0.99), st.floats(0.01, 3.0), st.floats(0.01, 3.0), st.floats(0.0, 0.3))
def test_swept_clearance_catches_a_thin_wall_crossed_between_steps(wall, at, before, after, radius):
    direction = wall.b - wall.a
    normal = np.array([-direction[1], direction[0]]) / np.hypot(*direction)
    crossing = wall.a + at * direction
    p0 = crossing + before * normal
    p1 = crossing - after * normal
    world = World(segments=[wall])
    clearance, owner = world.swept_disc_clearance(p0[None], p1[None], radius)
    assert clearance[0] <= -radius + 1e-12 and owner[0] == 0
    # while the end points alone look clear
    ends, _ = world.disc_clearance(np.stack([p0, p1]), 0.0)
    assert np.all(ends > 0)


def test_swept_clearance_examples():
    world = World.from_shapes(
        [Circle([0, 0], 1.0), Polygon([[4, -1], [6, -1], [6, 1], [4, 1]])],
        bounds=((-10, -10), (10, 10)),
    )
    p0 = np.array([[-3.0, 2.0], [2.0, 0.0], [5.0, 0.0], [3.0, 3.0], [9.0, 0.0]])
    p1 = np.array([[3.0, 2.0], [7.0, 0.0], [5.5, 0.0], [3.0, 3.0], [11.0, 0.0]])
    clearance, owner = world.swept_disc_clearance(p0, p1, 0.25)
    # passes the circle at distance 2 from its centre: clearance 1 - 0.25
    # crosses the square: 0 - 0.25; starts inside it at depth 1: -1 - 0.25 (both ends);
    # a stationary disc is a plain disc clearance; leaving the arena: -1 - 0.25
    stationary, stationary_owner = world.disc_clearance(p0[3:4], 0.25)
    np.testing.assert_allclose(clearance, [0.75, -0.25, -1.25, stationary[0], -1.25])
    np.testing.assert_array_equal(owner, [0, 1, 1, stationary_owner[0], 2])


# --------------------------------------------------------------------- shapely swept cross-check


@settings(max_examples=100, deadline=None)
@given(st.one_of(circles(), segments(), polygons()), st.tuples(coordinate, coordinate), st.tuples(coordinate, coordinate))
def test_swept_clearance_outside_matches_shapely_path_distance(shape, start, end):
    """For a path that does not meet a polygon, the swept value is the distance from the path
    (a LineString) to the shape."""
    world = World.from_shapes([shape])
    p0, p1 = np.array([start]), np.array([end])
    swept, _ = world.swept_disc_clearance(p0, p1, 0.0)
    # (shapely measures a LineString of subnormal length as infinitely far)
    path = shapely.LineString([start, end]) if np.hypot(*np.subtract(end, start)) > 1e-9 else shapely.Point(start)
    if isinstance(shape, Circle):
        expected = path.distance(shapely.Point(shape.center)) - shape.radius
        np.testing.assert_allclose(swept[0], expected, atol=1e-9)
        return
    geometry = shapely.Polygon(shape.points) if isinstance(shape, Polygon) else shapely.LineString([shape.a, shape.b])
    if path.intersects(geometry):
        assert swept[0] <= 1e-12
    else:
        np.testing.assert_allclose(swept[0], path.distance(geometry), atol=1e-9)


@pytest.mark.parametrize(
    "shape",
    [
        Segment([0.0, 0.0], [1.0, 3.25372216]),
        Segment([0.0, 1.0], [1.0, 2.5]),
        Polygon([[0.0, 0.0], [1.0, 0.1], [0.3, 2.0]]),
        Polygon([[-1.3, 0.2], [4.0, -2.0], [3.7, 5.1], [1.0, 0.7], [-2.0, 3.3]]),
    ],
)
def test_queries_at_the_vertices_find_the_shape(shape):
    """Regression: a point on a vertex lies on the bounding circle of a segment; rounding must
    not cull the very obstacle that bounds the search."""
    vertices = np.stack([shape.a, shape.b]) if isinstance(shape, Segment) else shape.points
    world = World.from_shapes([shape])
    dist, owner = world.signed_distance(vertices)
    np.testing.assert_allclose(dist, 0.0, atol=1e-12)
    np.testing.assert_array_equal(owner, 0)
    away = vertices + np.array([0.0, -7.0])
    swept, owner = world.swept_disc_clearance(vertices, away, 0.0)
    np.testing.assert_allclose(swept, 0.0, atol=1e-12)
    np.testing.assert_array_equal(owner, 0)
