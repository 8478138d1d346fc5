"""Ray casting: against shapely, an independent circle formula, the NumPy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_strategies import circles, coordinate, expected_range, near_degenerate, worlds
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.geometry import Circle, Polygon, Segment, World

angle_strategy = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(
    worlds(allow_circles=False),
    st.lists(st.tuples(coordinate, coordinate, angle_strategy), min_size=1, max_size=12),
    st.floats(0.1, 15.0),
)
def test_ray_hits_match_shapely_intersections(world, rays, max_range):
    rays = np.array(rays)
    origins, angles = rays[:, :2], rays[:, 2:3]
    ranges = world.cast_rays(origins, angles, max_range)
    for got, origin, angle in zip(ranges[:, 0], origins, angles[:, 0]):
        if not near_degenerate(world, origin, angle, max_range):
            np.testing.assert_allclose(got, expected_range(world, origin, angle, max_range), atol=1e-9)


def _circle_range(origin, angle, circle: Circle, max_range: float) -> float:
    """First hit on a disc from the perpendicular foot of the centre on the ray's line."""
    u = np.array([math.cos(angle), math.sin(angle)])
    to_centre = circle.center - origin
    if np.dot(to_centre, to_centre) <= circle.radius**2:
        return 0.0
    along = float(np.dot(to_centre, u))
    across2 = float(np.dot(to_centre, to_centre) - along**2)
    if along < 0 or across2 > circle.radius**2:
        return max_range
    return min(max_range, along - math.sqrt(circle.radius**2 - across2))


@settings(max_examples=120, deadline=None)
@given(circles(), st.tuples(coordinate, coordinate), angle_strategy, st.floats(0.1, 15.0))
def test_ray_hits_on_circles_match_the_perpendicular_foot_formula(circle, origin, angle, max_range):
    world = World(circles=[circle])
    origin = np.array(origin)
    got = world.cast_rays(origin[None], [[angle]], max_range)[0, 0]
    want = _circle_range(origin, angle, circle, max_range)
    # the two formulas lose different digits near tangency: compare hit points, not ranges
    u = np.array([math.cos(angle), math.sin(angle)])
    if want < max_range and got < max_range:
        hit = origin + got * u
        assert abs(np.hypot(*(hit - circle.center)) - circle.radius) <= 1e-9 or got == 0.0
        np.testing.assert_allclose(got, want, atol=1e-6)
    else:
        # a miss on one side only happens at tangency
        offset = circle.center - origin
        across = abs(u[0] * offset[1] - u[1] * offset[0])
        assert got == want or abs(across - circle.radius) < 1e-6


@settings(max_examples=60, deadline=None)
@given(worlds(max_each=4), st.integers(0, 2**32 - 1), st.booleans())
def test_kernel_equals_numpy_reference(world, seed, per_ray_origins):
    rng = np.random.default_rng(seed)
    n, k, m = 40, 16, 3
    centres = rng.uniform(-8, 8, (n, 2))
    if per_ray_origins:
        origins = centres[:, None, :] + rng.normal(0, 0.3, (n, k, 2))
    else:
        origins = centres
    angles = rng.uniform(-4, 4, (n, k))
    max_range = rng.uniform(0.05, 6.0, k)
    discs = np.concatenate([rng.uniform(-8, 8, (n, m, 2)), rng.uniform(-0.3, 1.0, (n, m, 1))], axis=2)
    got = world.cast_rays(origins, angles, max_range, discs)
    want = world.cast_rays_reference(origins, angles, max_range, discs)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.all((got >= 0) & (got <= max_range))


def test_kernel_equals_reference_on_axis_aligned_rays_and_vertices():
    """Axis-aligned rays along and through the vertices of a grid of squares: parallel and
    collinear edges, rays through shared vertices."""
    squares = [
        Polygon([[x, y], [x + 1, y], [x + 1, y + 1], [x, y + 1]]) for x in range(-3, 3, 2) for y in range(-3, 3, 2)
    ]
    world = World.from_shapes(squares + [Segment([-4, 3.5], [4, 3.5])], bounds=((-5, -5), (5, 5)))
    grid = np.arange(-4.5, 4.6, 0.5)
    origins = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
    angles = np.tile(np.arange(8) * math.pi / 4, (len(origins), 1))
    got = world.cast_rays(origins, angles, 20.0)
    want = world.cast_rays_reference(origins, angles, 20.0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # no ray leaks out of the arena and none slips between two edges at a shared vertex
    assert np.all(got < 20.0)
    # a ray along the top edge of the square [-3, -2] x [-3, -2] from its left: hits at x = -3
    r = world.cast_rays([[-4.0, -2.0]], [[0.0]], 20.0)
    np.testing.assert_allclose(r, [[1.0]])
    # a ray grazing a square's corner diagonally
    r = world.cast_rays([[-4.0, -1.0]], [[-math.pi / 4]], 20.0)
    np.testing.assert_allclose(r, [[math.sqrt(2)]])


def test_rays_parallel_and_collinear_with_a_thin_wall():
    world = World(segments=[Segment([1, 0], [3, 0])])
    origins = np.array([[0.0, 0.0], [0.0, 1e-3], [2.0, 0.0], [4.0, 0.0], [2.0, 1.0]])
    angles = np.array([[0.0], [0.0], [0.0], [0.0], [-math.pi / 2]])
    np.testing.assert_allclose(world.cast_rays(origins, angles, 10.0)[:, 0], [1.0, 10.0, 0.0, 10.0, 1.0])
    np.testing.assert_allclose(world.cast_rays([[4.0, 0.0]], [[math.pi]], 10.0), [[1.0]])


def test_origin_inside_an_obstacle_reads_zero():
    world = World.from_shapes(
        [Circle([0, 0], 1.0), Polygon([[3, -1], [5, -1], [5, 1], [4, 0], [3, 1]])],
        bounds=((-10, -10), (10, 10)),
    )
    origins = np.array([[0.2, 0.1], [3.5, -0.5], [4.0, 0.5], [12.0, 0.0], [4.0, -0.1]])
    ranges = world.cast_rays(origins, np.zeros((5, 3)) + [0.0, 2.0, 4.0], 50.0)
    np.testing.assert_array_equal(ranges[[0, 1, 3, 4]], 0.0)
    # (4, 0.5) is in the notch of the non-convex polygon: free
    assert np.all(ranges[2] > 0)
    # far from the boundary the polygon's edges are out of range, yet the origin is inside
    big = World(polygons=[Polygon([[-50, -50], [50, -50], [50, 50], [-50, 50]])])
    np.testing.assert_array_equal(big.cast_rays([[0.0, 0.0]], [[0.0, 1.0]], 5.0), 0.0)


def test_discs_of_other_robots_are_seen_and_nonpositive_radii_ignored():
    world = World()
    origins = np.zeros((2, 2))
    angles = np.zeros((2, 2)) + [0.0, math.pi]
    discs = np.array(
        [
            [[2.0, 0.0, 0.5], [-3.0, 0.0, 1.0], [0.0, 0.0, 0.0]],  # own body left out: r = 0
            [[2.0, 0.0, -1.0], [-3.0, 0.0, 0.0], [0.0, 0.0, 0.2]],  # origin inside a disc
        ]
    )
    ranges = world.cast_rays(origins, angles, 5.0, discs)
    np.testing.assert_allclose(ranges, [[1.5, 2.0], [0.0, 0.0]])
    np.testing.assert_allclose(world.cast_rays(origins, angles, 5.0, discs[:, :0]), 5.0)


def test_no_hit_reads_max_range_per_ray():
    world = World(circles=[Circle([10, 0], 1)])
    ranges = world.cast_rays(np.zeros((3, 2)), np.zeros((3, 2)), [0.5, 20.0])
    np.testing.assert_allclose(ranges, [[0.5, 9.0]] * 3)
    assert np.isinf(World().cast_rays(np.zeros((1, 2)), [[0.0]], np.inf)[0, 0])


def test_a_360_ray_scan_inside_a_square_room():
    world = World(bounds=((-1, -1), (1, 1)))
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)[None]
    ranges = world.cast_rays([[0.0, 0.0]], angles, 5.0)[0]
    expected = 1.0 / np.maximum(np.abs(np.cos(angles[0])), np.abs(np.sin(angles[0])))
    np.testing.assert_allclose(ranges, expected, rtol=1e-12)


def test_batch_equals_loop_and_directions_equal_angles():
    rng = np.random.default_rng(7)
    world = World.from_shapes(
        [Circle([1, 1], 0.5), Polygon([[2, -1], [4, -1], [3, 1]]), Segment([-2, -2], [-2, 2])],
        bounds=((-6, -6), (6, 6)),
    )
    origins = rng.uniform(-5, 5, (30, 2))
    angles = rng.uniform(-4, 4, (30, 9))
    batch = world.cast_rays(origins, angles, 3.0)
    for i in range(30):
        np.testing.assert_array_equal(world.cast_rays(origins[i : i + 1], angles[i : i + 1], 3.0)[0], batch[i])
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=-1) * 2.5
    np.testing.assert_allclose(world.cast_rays(origins, None, 3.0, directions=directions), batch, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, error, fragment",
    [
        (dict(origins=np.zeros((2, 2)), angles=np.zeros(2), max_range=1.0), ValueError, "angles must have shape"),
        (dict(origins=np.zeros((3, 2)), angles=np.zeros((2, 4)), max_range=1.0), ValueError, "origins must have shape"),
        (dict(origins=np.zeros((2, 2)), angles=np.zeros((2, 4)), max_range=np.ones(3)), ValueError, "max_range"),
        (dict(origins=np.zeros((2, 2)), angles=np.zeros((2, 4)), max_range=-1.0), ValueError, "max_range"),
        (dict(origins=np.zeros((2, 2)), angles=np.zeros((2, 4)), max_range=1.0, discs=np.zeros((3, 2, 3))), ValueError, "discs"),
        (dict(origins=np.zeros((2, 2)), angles=None, max_range=1.0), TypeError, "exactly one"),
    ],
)
def test_bad_ray_inputs_raise(kwargs, error, fragment):
    with pytest.raises(error, match=fragment):
        World().cast_rays(**kwargs)


@settings(max_examples=40, deadline=None)
@given(worlds(max_each=4), st.integers(0, 2**32 - 1))
def test_body_rays_equal_world_rays(world, seed):
    """The fused body-frame path forms the same world rays as an explicit transform."""
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-8, 8, (40, 2)), rng.uniform(-7, 7, 40)])
    body = np.column_stack([rng.normal(0, 0.2, (12, 2)), rng.uniform(-4, 4, 12)])
    max_range = rng.uniform(0.05, 6.0, 12)
    discs = np.concatenate([rng.uniform(-8, 8, (40, 2, 2)), rng.uniform(-0.3, 1.0, (40, 2, 1))], axis=2)
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    origins = np.stack(
        [poses[:, 0:1] + c * body[:, 0] - s * body[:, 1], poses[:, 1:2] + s * body[:, 0] + c * body[:, 1]],
        axis=-1,
    )
    angles = poses[:, 2:3] + body[:, 2]
    got = world.cast_body_rays(poses, body, max_range, discs)
    want = world.cast_rays_reference(origins, angles, max_range, discs)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_bad_body_ray_inputs_raise():
    with pytest.raises(ValueError, match=r"poses must have shape \(N, 3\)"):
        World().cast_body_rays(np.zeros((2, 2)), np.zeros((3, 3)), 1.0)
    with pytest.raises(ValueError, match=r"body_rays must have shape \(K, 3\)"):
        World().cast_body_rays(np.zeros((2, 3)), np.zeros((3, 2)), 1.0)
    with pytest.raises(ValueError, match="max_range"):
        World().cast_body_rays(np.zeros((2, 3)), np.zeros((3, 3)), np.ones(2))


def test_ray_edge_hit_equals_its_numpy_reference_bit_for_bit():
    """The compiled ray-edge test and its broadcast NumPy reference on rays through
    edge ends, parallel and collinear with edges, from points on edges, and on non-finite input."""
    from hybridnav.geometry._primitives import ray_edge_hit
    from hybridnav.geometry._reference import _ray_edge_hits

    rng = np.random.default_rng(5)
    n = 600
    a = rng.integers(-2, 3, (n, 2)).astype(float)
    b = a + rng.integers(-2, 3, (n, 2))
    origins = np.where(rng.random((n, 1)) < 0.5, rng.integers(-3, 4, (n, 2)).astype(float),
                       a + rng.random((n, 1)) * (b - a))  # lattice points, or points on the edge
    angles = rng.integers(0, 8, n) * math.pi / 4 + rng.choice([0.0, 1e-13, -1e-13, 1e-9], n)
    rows = np.column_stack([origins, np.cos(angles), np.sin(angles), a, b])
    rows[:8] = [[0, 0, 1, 0, 1, 0, 2, 0], [0, 0, 1, 0, -1, 0, -2, 0], [0, 0, 1, 0, 1, 1, 1, 1],
                [math.nan, 0, 1, 0, 1, -1, 1, 1], [0, 0, math.nan, 0, 1, -1, 1, 1],
                [0, 0, 1, 0, math.inf, -1, 1, 1], [0, 1e-300, 1, 0, 1, 0, 2, 0], [0, 0, 0, 1, -1, 1e-12, 1, -1e-12]]
    got = np.array([ray_edge_hit(*row) for row in rows.tolist()])
    want = _ray_edge_hits(*rows.T)
    np.testing.assert_array_equal(got, want)
    assert np.isfinite(got).sum() > n // 10 and np.isinf(got).sum() > n // 10  # hits and misses both drawn
