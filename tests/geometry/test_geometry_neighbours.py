"""DiscGrid (neighbour grid) against the dense robot-robot functions it replaces."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_strategies import crowd_centres, dense_discs
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.geometry import (
    Circle,
    DiscGrid,
    Polygon,
    World,
    pairwise_disc_clearance,
    swept_pairwise_disc_clearance,
)
from hybridnav.sensors import khepera3

ROOM = World.from_shapes(
    [Circle([1.0, 0.5], 0.3), Polygon([[-1.5, -1], [-0.5, -1], [-1, 0]])], bounds=((-3, -3), (3, 3))
)


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 3), st.integers(1, 40), st.floats(0.05, 20.0), st.booleans(), st.integers(0, 2**32 - 1))
def test_nearest_equals_the_dense_clearance(runs, m, spread, lattice, seed):
    rng = np.random.default_rng(seed)
    centres = crowd_centres(rng, runs, m, spread, lattice)
    radii = rng.uniform(0.0, 0.3, m) if seed % 2 else 0.1
    clearance, other = DiscGrid(centres, radii).nearest()
    want, want_other = pairwise_disc_clearance(centres, radii)
    np.testing.assert_array_equal(clearance, want)
    np.testing.assert_array_equal(other, want_other)


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 3), st.integers(1, 40), st.floats(0.05, 20.0), st.floats(0.0, 3.0), st.booleans(),
       st.integers(0, 2**32 - 1))
def test_swept_nearest_equals_the_dense_swept_clearance(runs, m, spread, step, lattice, seed):
    rng = np.random.default_rng(seed)
    starts = crowd_centres(rng, runs, m, spread, lattice)
    ends = starts + rng.normal(0.0, step, starts.shape) * (rng.random((runs, m, 1)) < 0.7)
    radii = rng.uniform(0.0, 0.3, m)
    clearance, other = DiscGrid(starts, radii).nearest(ends)
    want, want_other = swept_pairwise_disc_clearance(starts, ends, radii)
    np.testing.assert_array_equal(clearance, want)
    np.testing.assert_array_equal(other, want_other)


def test_a_given_cell_size_changes_nothing_but_the_grid():
    rng = np.random.default_rng(1)
    centres = rng.uniform(0, 10, (2, 200, 2))
    want = pairwise_disc_clearance(centres, 0.05)
    for cell in (0.01, 0.3, 50.0):
        grid = DiscGrid(centres, 0.05, cell=cell)
        got = grid.nearest()
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def test_the_grid_has_about_one_cell_per_robot():
    rng = np.random.default_rng(2)
    for spread, m in ((1000.0, 500), (1.0, 500), (0.0, 20)):
        grid = DiscGrid(rng.uniform(0, spread, (3, m, 2)), 0.05)
        nx, ny = grid.shape
        assert nx * ny <= 3 * m + 1
        assert grid.cell_start.shape == (3 * nx * ny + 1,) and grid.order.shape == (3 * m,)


def test_runs_do_not_see_each_other():
    centres = np.array([[[0.0, 0.0], [5.0, 0.0]], [[0.1, 0.0], [9.0, 0.0]]])
    clearance, other = DiscGrid(centres, 0.0).nearest()
    np.testing.assert_array_equal(clearance, [[5.0, 5.0], [8.9, 8.9]])
    np.testing.assert_array_equal(other, [[1, 0], [1, 0]])


def test_non_finite_centres_do_not_break_the_other_runs():
    centres = np.array([[[0.0, 0.0], [np.nan, 0.0]], [[0.0, 0.0], [3.0, 4.0]]])
    clearance, other = DiscGrid(centres, 0.5).nearest()
    np.testing.assert_array_equal(clearance[1], [4.0, 4.0])
    np.testing.assert_array_equal(other[1], [1, 0])


def test_bad_shapes_are_reported():
    with pytest.raises(ValueError, match=r"centers must have shape \(R, M, 2\)"):
        DiscGrid(np.zeros((3, 2)), 0.1)
    with pytest.raises(ValueError, match="radii must be a scalar or have shape"):
        DiscGrid(np.zeros((1, 3, 2)), [0.1, 0.2])
    with pytest.raises(ValueError, match="ends must have shape"):
        DiscGrid(np.zeros((1, 3, 2)), 0.1).nearest(np.zeros((1, 2, 2)))
    with pytest.raises(ValueError, match="member in"):
        DiscGrid(np.zeros((1, 3, 2)), 0.1).seen_by([0], [3])


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 3), st.integers(1, 40), st.floats(0.1, 3.0), st.booleans(), st.integers(0, 2**32 - 1))
def test_range_ring_readings_through_the_grid_equal_thedense_discs(runs, m, spread, lattice, seed):
    rng = np.random.default_rng(seed)
    centres = crowd_centres(rng, runs, m, spread, lattice)
    radii = rng.uniform(0.02, 0.1, m)
    ring = khepera3()
    # the rays leave from poses near (not at) the indexed centres, as at an integrator stage
    poses = np.column_stack([centres.reshape(-1, 2) + rng.normal(0, 0.01, (runs * m, 2)),
                             rng.uniform(-np.pi, np.pi, runs * m)])
    seen = DiscGrid(centres, radii).seen_by(np.repeat(np.arange(runs), m), np.tile(np.arange(m), runs))
    got = ring.measure(poses, ROOM, discs=seen)
    want = ring.measure(poses, ROOM, discs=dense_discs(centres, radii))
    np.testing.assert_array_equal(got, want)
    world_rays = ring.ray_poses(poses)
    reference = ROOM.cast_rays_reference(world_rays[..., :2], world_rays[..., 2], ring.max_range,
                                         dense_discs(centres, radii))
    np.testing.assert_allclose(got, np.clip(reference, ring.min_range, ring.max_range), rtol=0, atol=1e-12)


def test_a_robot_ahead_is_seen_through_the_grid_and_its_own_body_is_not():
    ring = khepera3()
    centres = np.array([[[0.0, 0.0], [0.15, 0.0], [5.0, 5.0]]])
    seen = DiscGrid(centres, 0.05).seen_by([0, 0], [0, 2])
    poses = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 0.0]])
    readings = ring.measure(poses, World(), discs=seen)
    forward = int(np.argmin(np.abs(ring.rays[:, 2])))
    assert readings[0, forward] < ring.max_range[forward]
    np.testing.assert_array_equal(readings[1], ring.max_range)
    with pytest.raises(ValueError, match="seen by 2 robots, but poses has 1"):
        ring.measure(poses[:1], World(), discs=seen)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 3), st.integers(1, 30), st.floats(0.05, 20.0), st.floats(0.0, 3.0), st.booleans(),
       st.integers(0, 2**32 - 1))
def test_the_nearest_disc_through_a_grid_of_the_step_ends_equals_the_dense_swept_clearance(runs, m, spread, step,
                                                                                          lattice, seed):
    """``nearest_disc_one`` (as the step-outer loop's ``collide`` calls it, the grid indexing the
    bodies at the step's end) gives what the dense swept clearance gives, row by row."""
    from hybridnav.geometry import nearest_disc_one
    from hybridnav.sim._closed_loop import pure_python

    rng = np.random.default_rng(seed)
    starts = crowd_centres(rng, runs, m, spread, lattice)
    ends = starts + rng.normal(0.0, step, starts.shape) * (rng.random((runs, m, 1)) < 0.7)
    radii = rng.uniform(0.0, 0.3, m)
    grid = DiscGrid(ends, radii)
    flat_starts = starts.reshape(-1, 2)
    travel = 2.0 * float(np.hypot(*(grid.centers - flat_starts).T).max())
    nearest = pure_python(nearest_disc_one)
    got = [nearest(d, flat_starts, grid.centers, grid.centers, travel, grid.radii, float(radii.max()), m,
                   grid.origin[0], grid.origin[1], grid.cell, *grid.shape, grid.cell_start, grid.order)
           for d in range(runs * m)]
    want, want_other = swept_pairwise_disc_clearance(starts, ends, radii)
    np.testing.assert_array_equal(np.array([g for g, _ in got]).reshape(runs, m), want)
    np.testing.assert_array_equal(np.array([j for _, j in got]).reshape(runs, m), want_other)
