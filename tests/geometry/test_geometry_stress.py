"""Long randomized comparisons of the compiled kernels with the NumPy references (slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav.geometry import Circle, Polygon, Segment, World, polygon_problem


def _random_world(rng: np.random.Generator, n_shapes: int) -> World:
    shapes = []
    while len(shapes) < n_shapes:
        kind = rng.integers(3)
        centre = rng.uniform(-8, 8, 2)
        if kind == 0:
            shapes.append(Circle(centre, rng.uniform(0.05, 1.5)))
        elif kind == 1:
            n = int(rng.integers(3, 12))
            angles = np.sort(rng.uniform(0, 2 * math.pi, n))
            radii = rng.uniform(0.1, 2.0, n)
            points = centre + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
            # snap some vertices to a grid to get axis-aligned edges and shared coordinates
            if rng.random() < 0.5:
                points = np.round(points * 4) / 4
            if polygon_problem(points) is None:
                shapes.append(Polygon(points))
        else:
            a = centre
            b = centre + rng.normal(0, 2, 2)
            if rng.random() < 0.5:
                a, b = np.round(a * 4) / 4, np.round(b * 4) / 4
            if not np.array_equal(a, b):
                shapes.append(Segment(a, b))
    bounds = ((-9.0, -9.0), (9.0, 9.0)) if rng.random() < 0.7 else None
    return World.from_shapes(shapes, bounds=bounds)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(40))
def test_kernels_equal_references_on_large_random_scenes(seed):
    rng = np.random.default_rng(seed)
    world = _random_world(rng, int(rng.integers(1, 30)))
    n, k, m = 300, 24, 4
    origins = rng.uniform(-10, 10, (n, k, 2))
    if seed % 2:
        origins = np.round(origins * 4) / 4  # origins on vertices and edges
    angles = rng.uniform(-4, 4, (n, k))
    if seed % 3 == 0:
        angles = rng.integers(0, 8, (n, k)) * (math.pi / 4)  # axis-aligned and diagonal rays
    max_range = rng.uniform(0.05, 20.0, k)
    discs = np.concatenate([rng.uniform(-10, 10, (n, m, 2)), rng.uniform(-0.5, 1.5, (n, m, 1))], axis=2)
    np.testing.assert_allclose(
        world.cast_rays(origins, angles, max_range, discs),
        world.cast_rays_reference(origins, angles, max_range, discs),
        rtol=0,
        atol=1e-12,
    )
    points = origins[:, 0, :]
    ends = points + rng.normal(0, 1.0, points.shape) * (seed % 4 != 0)
    radii = rng.uniform(0, 0.5, n)
    for got, want in (
        (world.signed_distance(points), world.signed_distance_reference(points)),
        (world.swept_disc_clearance(points, ends, radii), world.swept_disc_clearance_reference(points, ends, radii)),
    ):
        np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(got[1], want[1])
