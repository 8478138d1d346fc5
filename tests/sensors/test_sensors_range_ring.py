"""RangeRing: ray poses, measurements, noise, hit points, presets."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.errors import ScenarioError
from hybridnav.geometry import Circle, Polygon, Segment, World
from hybridnav.sensors import (
    PRESETS,
    RangeRing,
    belt32,
    khepera3,
    lidar,
    pioneer_sonar6,
    range_ring_preset,
)

ROOM = World.from_shapes(
    [Circle([1.0, 0.5], 0.3), Polygon([[-1.5, -1], [-0.5, -1], [-1, 0]]), Segment([0, 1.5], [2, 1.5])],
    bounds=((-2, -2), (2, 2)),
)


def test_ray_poses_rotate_the_body_frame():
    ring = RangeRing(rays=[[0.1, 0.0, 0.0], [0.0, 0.2, math.pi / 2]], max_range=1.0)
    poses = np.array([[1.0, 2.0, 0.0], [1.0, 2.0, math.pi / 2]])
    world_rays = ring.ray_poses(poses)
    assert world_rays.shape == (2, 2, 3)
    np.testing.assert_allclose(world_rays[0], [[1.1, 2.0, 0.0], [1.0, 2.2, math.pi / 2]], atol=1e-15)
    np.testing.assert_allclose(
        world_rays[1], [[1.0, 2.1, math.pi / 2], [0.8, 2.0, math.pi]], atol=1e-15
    )


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([khepera3(), belt32(), pioneer_sonar6()]), st.integers(0, 2**32 - 1))
def test_compiled_ray_poses_equal_the_numpy_reference(ring, seed):
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-5, 5, (40, 2)), rng.uniform(-9, 9, 40)])
    np.testing.assert_allclose(ring.ray_poses(poses), ring.ray_poses_reference(poses), rtol=0, atol=1e-14)


def test_measure_uses_each_rays_own_origin():
    world = World(segments=[Segment([1.0, -5], [1.0, 5])])
    ring = RangeRing(rays=[[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.1, math.pi]], max_range=5.0)
    ranges = ring.measure([[0.0, 0.0, 0.0]], world)
    np.testing.assert_allclose(ranges, [[1.0, 0.7, 5.0]])


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from([khepera3(), belt32(), pioneer_sonar6(), lidar(24, math.pi, 1.5)]),
    st.integers(0, 2**32 - 1),
)
def test_measure_equals_the_numpy_reference_on_the_world_rays(ring, seed):
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-2.2, 2.2, (50, 2)), rng.uniform(-4, 4, 50)])
    discs = np.concatenate([rng.uniform(-2, 2, (50, 2, 2)), rng.uniform(-0.1, 0.3, (50, 2, 1))], axis=2)
    got = ring.measure(poses, ROOM, discs)
    world_rays = ring.ray_poses(poses)
    raw = ROOM.cast_rays_reference(world_rays[..., :2], world_rays[..., 2], ring.max_range, discs)
    want = np.clip(raw, ring.min_range, ring.max_range)
    # angles (cos/sin of theta + alpha) and rotated directions differ in the last bits
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert got.shape == (50, ring.n_rays)
    assert np.all((got >= ring.min_range) & (got <= ring.max_range))


def test_hit_points_lie_on_obstacles():
    ring = lidar(90, 2 * math.pi, 10.0)
    poses = np.array([[0.0, 0.0, 0.3], [0.5, -0.5, -2.0]])
    ranges = ring.measure(poses, ROOM)
    points = ring.hit_points(poses, ranges)
    assert points.shape == (2, 90, 2)
    dist, _ = ROOM.signed_distance(points)
    np.testing.assert_allclose(dist, 0.0, atol=1e-9)
    # pointing at the arena walls, every ray hits something: no reading at max_range
    assert np.all(ranges < 10.0)


def test_noise_is_applied_only_to_hits_and_clipped():
    ring = RangeRing(rays=[[0, 0, 0], [0, 0, math.pi]], max_range=1.0, min_range=0.1, noise_std=0.05)
    world = World(segments=[Segment([0.5, -1], [0.5, 1])])
    pose = np.zeros((1, 3))
    clean = ring.measure(pose, world)
    np.testing.assert_allclose(clean, [[0.5, 1.0]])
    np.testing.assert_allclose(ring.measure(pose, world, noise=[[2.0, 3.0]]), [[0.6, 1.0]])
    np.testing.assert_allclose(ring.measure(pose, world, noise=[[-20.0, 3.0]]), [[0.1, 1.0]])
    np.testing.assert_allclose(ring.measure(pose, world, noise=[[20.0, -3.0]]), [[1.0, 1.0]])
    quiet = dataclasses.replace(ring, noise_std=0.0)
    np.testing.assert_allclose(quiet.measure(pose, world, noise=[[2.0, 3.0]]), clean)
    with pytest.raises(ValueError, match="noise must have shape"):
        ring.measure(pose, world, noise=np.zeros((2, 2)))


def test_noise_statistics_follow_the_standard_deviation():
    ring = RangeRing(rays=[[0, 0, 0]], max_range=5.0, noise_std=0.02)
    world = World(segments=[Segment([2, -1], [2, 1])])
    draws = np.random.default_rng(0).standard_normal((20000, 1))
    readings = ring.measure(np.zeros((20000, 3)), world, noise=draws)
    assert abs(readings.mean() - 2.0) < 5e-4
    assert abs(readings.std() - 0.02) < 5e-4


def test_min_range_clips_close_and_inside_readings():
    ring = khepera3()
    world = World(circles=[Circle([0.08, 0.0], 0.02)])
    readings = ring.measure([[0.0, 0.0, 0.0]], world)
    # the two front sensors sit at x = 0.07, y = +-0.017: inside or 1-2 mm from the disc
    assert np.all(readings[0, 3:5] == 0.02)
    assert np.all(readings[0, [0, 1, 6, 7, 8]] == 0.2)


def test_batch_equals_loop():
    ring = khepera3()
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-1.8, 1.8, (40, 2)), rng.uniform(-4, 4, 40)])
    noise = rng.standard_normal((40, ring.n_rays))
    noisy = dataclasses.replace(ring, noise_std=0.01)
    batch = noisy.measure(poses, ROOM, noise=noise)
    for i in range(40):
        np.testing.assert_array_equal(noisy.measure(poses[i : i + 1], ROOM, noise=noise[i : i + 1])[0], batch[i])


def test_other_robots_are_seen():
    ring = belt32()
    discs = np.array([[[1.0, 0.0, 0.2], [0.0, 0.0, 0.0]]])  # another robot ahead; own body r = 0
    readings = ring.measure([[0.0, 0.0, 0.0]], World(), discs)
    np.testing.assert_allclose(readings[0, 0], 0.8)
    assert np.all(readings[0, 8:25] == 5.0)


def test_rings_are_frozen_and_compare_by_value():
    ring = khepera3()
    assert ring == khepera3() and hash(ring) == hash(khepera3())
    assert ring != dataclasses.replace(ring, noise_std=0.01)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ring.noise_std = 0.1  # type: ignore[misc]
    with pytest.raises(ValueError):
        ring.rays[0, 0] = 1.0


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(rays=[[0, 0]], max_range=1.0), "shape (K, 3)"),
        (dict(rays=np.zeros((0, 3)), max_range=1.0), "K >= 1"),
        (dict(rays=[[0, 0, 0]], max_range=0.0), "max_range must be finite and > 0"),
        (dict(rays=[[0, 0, 0], [0, 0, 1]], max_range=[1.0, 2.0, 3.0]), "shape (2,)"),
        (dict(rays=[[0, 0, 0]], max_range=1.0, min_range=1.0), "min_range"),
        (dict(rays=[[0, 0, 0]], max_range=1.0, noise_std=-0.1), "noise_std"),
        (dict(rays=[[0, 0, float("nan")]], max_range=1.0), "finite"),
    ],
)
def test_bad_rings_raise_scenario_errors(kwargs, fragment):
    with pytest.raises(ScenarioError) as info:
        RangeRing(**kwargs)
    assert fragment in str(info.value)


def test_bad_poses_raise():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        khepera3().measure(np.zeros((2, 2)), World())
    with pytest.raises(ValueError, match="ranges must have shape"):
        khepera3().hit_points(np.zeros((2, 3)), np.zeros((2, 4)))


# --------------------------------------------------------------------------------- presets


def test_preset_names_and_lookup():
    assert set(PRESETS) == {"khepera3", "belt32", "pioneer_sonar6", "lidar"}
    for name in PRESETS:
        ring = range_ring_preset(name)
        assert ring == RangeRing.preset(name)
        assert ring.name == name
    with pytest.raises(ScenarioError, match="did you mean 'khepera3'"):
        range_ring_preset("khepera")
    with pytest.raises(ScenarioError, match="unknown range ring preset"):
        range_ring_preset("sick")


def test_khepera3_preset_is_the_sim_i_am_ring():
    ring = khepera3()
    assert ring.rays.shape == (9, 3)
    np.testing.assert_allclose(
        ring.rays[:, :2],
        [
            [-0.038, 0.048],
            [0.019, 0.064],
            [0.050, 0.050],
            [0.070, 0.017],
            [0.070, -0.017],
            [0.050, -0.050],
            [0.019, -0.064],
            [-0.038, -0.048],
            [-0.048, 0.0],
        ],
    )
    np.testing.assert_allclose(np.degrees(ring.rays[:, 2]), [128, 75, 42, 13, -13, -42, -75, -128, 180])
    np.testing.assert_array_equal(ring.max_range, 0.2)
    assert ring.min_range == 0.02 and ring.noise_std == 0.0
    # mirror symmetric about the body x axis (sensor 9 points backwards)
    np.testing.assert_allclose(ring.rays[:8][::-1] * [1, -1, -1], ring.rays[:8])


def test_belt32_preset():
    ring = belt32()
    assert ring.rays.shape == (32, 3)
    np.testing.assert_array_equal(ring.rays[:, :2], 0.0)
    np.testing.assert_allclose(ring.rays[:, 2], 2 * np.pi * np.arange(32) / 32)
    np.testing.assert_array_equal(ring.max_range, 5.0)


def test_pioneer_sonar6_numbering_runs_from_plus_to_minus_50_degrees():
    ring = pioneer_sonar6()
    assert ring.rays.shape == (6, 3)
    np.testing.assert_allclose(np.degrees(ring.rays[:, 2]), [50, 30, 10, -10, -30, -50])
    np.testing.assert_allclose(ring.rays[2], [0.166, 0.027, math.radians(10)])
    # left sonars on the left (y > 0), all on the front of the body
    assert np.all(ring.rays[:3, 1] > 0) and np.all(ring.rays[3:, 1] < 0)
    assert np.all(ring.rays[:, 0] > 0)
    np.testing.assert_array_equal(ring.max_range, 5.0)
    # an obstacle front-left is seen by sonars 1-2 (rows 0-1), not by 5-6
    world = World(circles=[Circle([1.0, 1.0], 0.3)])
    readings = ring.measure([[0.0, 0.0, 0.0]], world)[0]
    assert readings[0] < 5.0 and readings[4] == 5.0 and readings[5] == 5.0


def test_lidar_builder():
    full = lidar(n_rays=360, max_range=8.0)
    assert full.rays.shape == (360, 3)
    np.testing.assert_allclose(np.diff(full.rays[:, 2]), 2 * np.pi / 360)
    assert full.rays[0, 2] == 0.0
    front = lidar(n_rays=5, fov=math.pi / 2, max_range=2.0, origin=(0.1, 0.0), noise_std=0.01)
    np.testing.assert_allclose(front.rays[:, 2], np.linspace(-math.pi / 4, math.pi / 4, 5))
    np.testing.assert_array_equal(front.rays[:, 0], 0.1)
    assert front.noise_std == 0.01
    np.testing.assert_array_equal(lidar(1, 1.0, 1.0).rays, [[0.0, 0.0, 0.0]])
    with pytest.raises(ScenarioError, match="n_rays"):
        lidar(0)
    with pytest.raises(ScenarioError, match="fov"):
        lidar(10, fov=7.0)
