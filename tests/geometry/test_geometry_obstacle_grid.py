"""ObstacleGrid (a uniform grid over a world's obstacles) against the full scan it replaces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_strategies import crowd_centres, dense_discs
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.geometry import Circle, DiscGrid, Polygon, Segment, World
from hybridnav.geometry._kernels import cast_body_rays_among_one
from hybridnav.geometry._obstacle_grid import (
    ObstacleGrid,
    candidates_reference,
    cast_body_rays_gridded_one,
    ring_reach,
)


def _world(rng, n: int, spread: float, bounded: bool) -> World:
    """``n`` random circles, squares and segments (sizes from tiny to a tenth of the spread)."""
    shapes = []
    for j in range(n):
        x, y = rng.uniform(-spread, spread, 2)
        size = spread * 10.0 ** rng.uniform(-3, -1)
        kind = j % 3
        if kind == 0:
            shapes.append(Circle([x, y], size))
        elif kind == 1:
            shapes.append(Polygon([[x, y], [x + size, y], [x + size, y + size], [x, y + size]]))
        else:
            angle = rng.uniform(0, 2 * math.pi)
            shapes.append(Segment([x, y], [x + size * math.cos(angle), y + size * math.sin(angle)]))
    bounds = ((-1.2 * spread, -1.2 * spread), (1.2 * spread, 1.2 * spread)) if bounded else None
    return World.from_shapes(shapes, bounds=bounds)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 60), st.floats(0.5, 50.0), st.floats(0.0, 5.0), st.one_of(st.none(), st.floats(0.01, 20.0)),
       st.integers(0, 2**32 - 1))
def test_the_grid_finds_the_obstacles_the_full_scan_keeps(n, spread, reach, cell, seed):
    """Queries of the grid's reach and below from its cells, of more (and at non-finite centres)
    by the full scan: the same obstacles, in the same order."""
    rng = np.random.default_rng(seed)
    world = _world(rng, n, spread, bounded=False)
    grid = ObstacleGrid(world.circles, world.loop_bound, reach=reach, cell=cell)
    centres = np.concatenate([rng.uniform(-1.5 * spread, 1.5 * spread, (40, 2)),
                              [[1e9, 0.0], [-1e9, 1e9], [math.nan, 0.0], [math.inf, 0.0]]])
    for centre in centres:
        for r in (reach, reach * rng.uniform(0, 1), 2.0 * reach + 0.1):
            got = grid.candidates(centre, r, world.circles, world.loop_bound)
            np.testing.assert_array_equal(got, candidates_reference(centre, r, world.circles, world.loop_bound))


def test_an_obstacle_touched_at_the_query_circle_is_found():
    """A query circle meeting a bounding circle exactly (on a cell boundary, at the grid's edge)
    finds it."""
    world = World.from_shapes([Circle([1.0, 0.0], 0.5), Circle([3.0, 0.0], 0.5), Circle([5.0, 0.0], 0.5)])
    for cell in (None, 1.0, 0.25):
        grid = ObstacleGrid(world.circles, world.loop_bound, reach=0.5, cell=cell)
        for x in np.linspace(-0.5, 6.5, 141):
            for y in (0.0, 1.0, 1.0 + 1e-12, -1.0, -1.0 - 1e-12):
                got = grid.candidates([x, y], 0.5, world.circles, world.loop_bound)
                np.testing.assert_array_equal(got, candidates_reference([x, y], 0.5, world.circles, world.loop_bound))


def test_a_bad_reach_is_reported():
    with pytest.raises(ValueError, match="reach must be finite and >= 0"):
        ObstacleGrid(np.zeros((0, 3)), np.zeros((0, 3)), reach=-1.0)


def _cast_inputs(world: World):
    arrays = (world.circles, world.edges, world.n_shape_edges, world.loop_start, world.loop_stop, world.loop_closed,
              world.loop_bound, world.bounds, world.has_bounds)
    work = (np.empty((5, 9)), np.empty(world.circles.shape[0], np.int64), np.empty(world.loop_start.shape[0], np.int64))
    return arrays, work


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_gridded_cast_reads_the_full_scan_bit_for_bit(seed):
    """The ring of robots among obstacles, other robots and the arena walls (inside, near and
    beyond them): the readings of ``cast_body_rays_among_one``, with the grid and without."""
    rng = np.random.default_rng(seed)
    spread = 6.0
    world = _world(rng, 90, spread, bounded=True)
    angles = np.linspace(-math.pi, math.pi, 9, endpoint=False)
    body_rays = np.column_stack([0.06 * np.cos(angles), 0.06 * np.sin(angles), angles])
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    max_range = np.full(9, 0.4)
    robots = rng.uniform(-1.3 * spread, 1.3 * spread, (1, 300, 2))
    bodies = DiscGrid(robots, 0.06)
    near = (bodies.centers, bodies.radii, np.array([*bodies.origin, bodies.cell, 0.06]),
            np.array([300, *bodies.shape], np.int64), bodies.cell_start, bodies.order)
    grid = ObstacleGrid.of_world(world, ring_reach(body_rays, max_range))
    arrays, work = _cast_inputs(world)
    discs = np.empty((3, 300))
    poses = np.column_stack([robots[0], rng.uniform(-math.pi, math.pi, 300)])
    for member, (px, py, theta) in enumerate(poses.tolist()):
        want = np.empty((1, 9))
        cast_body_rays_among_one(px, py, theta, body_rays, directions, max_range, 0.02, *arrays, *work, want, 0,
                                 member, *near, discs)
        for use in (True, False):
            got = np.empty((1, 9))
            cast_body_rays_gridded_one(px, py, theta, body_rays, directions, max_range, 0.02, *arrays, *work, got, 0,
                                       member, (*near, bodies.sorted_centers, use, *grid.arrays()), discs)
            np.testing.assert_array_equal(got, want)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 3), st.integers(1, 60), st.floats(0.1, 3.0), st.booleans(), st.booleans(),
       st.integers(0, 2**32 - 1))
def test_the_gridded_cast_among_robots_reads_the_dense_discs_and_the_numpy_reference(runs, m, spread, lattice,
                                                                                     obstacle_grid, seed):
    """Crowds (bodies overlapping, on a lattice: many equal ranges; rays starting inside another
    body) among obstacles and walls: the step-outer cast reads the batched kernel's readings with
    the dense ``(N, M, 3)`` discs bit for bit, and the NumPy reference's within rounding."""
    from hybridnav.sensors import khepera3

    rng = np.random.default_rng(seed)
    world = World.from_shapes([Circle([1.0, 0.5], 0.3), Polygon([[-1.5, -1], [-0.5, -1], [-1, 0]]),
                               Segment([0.5, -1.5], [1.5, -0.5])], bounds=((-2.5, -2.5), (2.5, 2.5)))
    ring = khepera3()
    centres = crowd_centres(rng, runs, m, spread, lattice)
    radii = rng.uniform(0.0, 0.1, m) * (rng.random(m) < 0.9)  # (some bodies of radius 0: seen by nobody)
    poses = np.column_stack([centres.reshape(-1, 2) + rng.normal(0, 0.01, (runs * m, 2)),
                             rng.uniform(-np.pi, np.pi, runs * m)])
    bodies = DiscGrid(centres, radii)
    rays = np.ascontiguousarray(ring.rays)
    directions = np.column_stack([np.cos(rays[:, 2]), np.sin(rays[:, 2])])
    max_range = np.asarray(ring.max_range, dtype=float)
    grid = ObstacleGrid.of_world(world, ring_reach(rays, max_range))
    near = (bodies.centers, bodies.radii, np.array([*bodies.origin, bodies.cell, radii.max()]),
            np.array([m, *bodies.shape], np.int64), bodies.cell_start, bodies.order, bodies.sorted_centers,
            obstacle_grid, *grid.arrays())
    arrays, work = _cast_inputs(world)
    got = np.empty((runs * m, ring.n_rays))
    out, discs = np.empty((1, ring.n_rays)), np.empty((3, m))
    for d, (px, py, theta) in enumerate(poses.tolist()):
        cast_body_rays_gridded_one(px, py, theta, rays, directions, max_range, ring.min_range, *arrays, *work, out,
                                   d // m, d % m, near, discs)
        got[d] = out[0]
    dense = dense_discs(centres, radii)
    np.testing.assert_array_equal(got, ring.measure(poses, world, discs=dense))
    world_rays = ring.ray_poses(poses)
    reference = world.cast_rays_reference(world_rays[..., :2], world_rays[..., 2], ring.max_range, dense)
    np.testing.assert_allclose(got, np.clip(reference, ring.min_range, ring.max_range), rtol=0, atol=1e-12)
