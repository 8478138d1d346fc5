"""Seeded sampling: values depend only on run and variant ids; distributions and obstacle fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav.campaign import build_variant, sample_starts, sweep_from_dict
from hybridnav.scenario import build_world


def test_a_run_gets_the_same_start_in_any_batch(sweep_dict):
    c = sweep_from_dict(sweep_dict)
    v = build_variant(c, 0)
    alone, params_alone = sample_starts(c, v, [4])
    together, params_together = sample_starts(c, v, [1, 2, 3, 4, 5])
    np.testing.assert_array_equal(alone[0], together[3])
    assert params_alone[0] == params_together[3]
    # and different runs differ
    assert not np.allclose(together[0], together[1])


def test_box_samples_stay_in_the_box_around_the_scenario_start(sweep_dict):
    sweep_dict["world"]["obstacles"] = []
    sweep_dict["sweep"]["samples"] = 2000
    c = sweep_from_dict(sweep_dict)
    poses, _ = sample_starts(c, build_variant(c, 0), list(range(2000)))
    half = np.array([0.4, 0.8, math.radians(20)])
    assert np.all(np.abs(poses[:, 0]) <= half)
    # uniform: each coordinate covers its range, mean near the centre
    assert np.all(np.abs(poses[:, 0].mean(axis=0)) < 0.05 * half / 0.2)
    assert np.all(poses[:, 0].max(axis=0) > 0.95 * half)


def test_normal_samples_have_the_given_mean_and_std(sweep_dict):
    sweep_dict["world"]["obstacles"] = []
    sweep_dict["sweep"]["samples"] = 4000
    sweep_dict["sweep"]["vary"][1] = {"path": "robots[0].start", "normal": {"mean": [0.5, -0.5, 0.1],
                                                                            "std": [0.1, 0.2, 0.05]}}
    c = sweep_from_dict(sweep_dict)
    poses, params = sample_starts(c, build_variant(c, 0), list(range(4000)))
    np.testing.assert_allclose(poses[:, 0].mean(axis=0), [0.5, -0.5, 0.1], atol=0.01)
    np.testing.assert_allclose(poses[:, 0].std(axis=0), [0.1, 0.2, 0.05], rtol=0.05)
    assert params[7]["robots[0].start"] == pytest.approx(poses[7, 0].tolist())


def test_overlapping_starts_are_drawn_again(sweep_dict):
    # a box that mostly covers the obstacle
    sweep_dict["sweep"]["vary"][1] = {"path": "robots[0].start", "box": {"center": [2.5, 0.6, 0.0],
                                                                         "half_widths": [0.6, 0.6, 0.0]}}
    sweep_dict["sweep"]["samples"] = 300
    c = sweep_from_dict(sweep_dict)
    v = build_variant(c, 0)
    poses, _ = sample_starts(c, v, list(range(300)))
    world = build_world(v.scenario.spec.world)
    clearance, _ = world.disc_clearance(poses[:, 0, :2], np.full(300, 0.2))
    assert clearance.min() >= 0
    sweep_dict["sweep"]["reject_overlapping_starts"] = False
    c2 = sweep_from_dict(sweep_dict)
    poses2, _ = sample_starts(c2, build_variant(c2, 0), list(range(300)))
    clearance2, _ = world.disc_clearance(poses2[:, 0, :2], np.full(300, 0.2))
    assert (clearance2 < 0).mean() > 0.3  # the test would notice if rejection did nothing


def test_random_obstacle_fields_are_per_variant_reproducible_and_clear(sweep_dict):
    sweep_dict["sweep"]["variants"] = 5
    sweep_dict["sweep"]["vary"].append({"random_obstacles": {"count": 8, "region": [[0.5, -2.0], [3.5, 2.0]],
                                                             "shape": "mixed", "size": [0.1, 0.25]}})
    c = sweep_from_dict(sweep_dict)
    assert c.n_variants == 10
    fields = [build_variant(c, v).params["random_obstacles"] for v in range(4)]
    assert fields[1] == build_variant(c, 1).params["random_obstacles"]
    assert fields[0] != fields[1]
    for field in fields:
        assert len(field) == 8
        assert {next(iter(k for k in o if k != "id")) for o in field} <= {"circle", "polygon"}
    v = build_variant(c, 2)
    world = build_world(v.scenario.spec.world)
    assert len(world.obstacle_ids) == 9  # the rock and eight random ones
    clear, _ = world.disc_clearance(np.array([[0.0, 0.0]]), np.array([0.2 + 0.05]))
    assert clear[0] >= 0  # the start (and margin) stays free
    goal, _ = world.signed_distance(np.array([[4.0, 0.0]]))
    assert goal[0] >= 0.05
    for o in fields[0]:
        center = o["circle"]["center"] if "circle" in o else np.mean(o["polygon"]["points"], axis=0)
        assert 0.5 <= center[0] <= 3.5 and -2.0 <= center[1] <= 2.0


def test_variant_level_random_gain_and_obstacle_move(sweep_dict):
    sweep_dict["sweep"]["variants"] = 3
    sweep_dict["sweep"]["vary"] += [
        {"path": "robots[0].controller.gains.K_h", "uniform": {"low": 2.0, "high": 6.0}},
        {"path": "world.obstacles[0].circle.center", "normal": {"std": 0.05}},
    ]
    c = sweep_from_dict(sweep_dict)
    variants = [build_variant(c, v) for v in range(6)]
    k_h = [v.params["robots[0].controller.gains.K_h"] for v in variants]
    assert all(2.0 <= k <= 6.0 for k in k_h) and len(set(k_h)) == 6
    for v in variants:
        assert v.scenario.controllers[0].gains.K_h == v.params["robots[0].controller.gains.K_h"]
        assert list(v.scenario.spec.world.obstacles[0].circle.center) == v.params["world.obstacles[0].circle.center"]
    # grid values: variants 0-2 have K_v 0.6, 3-5 have 1.2
    assert [v.params["robots[0].controller.gains.K_v"] for v in variants] == [0.6] * 3 + [1.2] * 3


def test_sensor_noise_grid_changes_the_scenario(sweep_dict):
    sweep_dict["robots"][0]["sensors"] = [{"range_ring": {"preset": "khepera3"}}]
    sweep_dict["sweep"]["vary"][0] = {"path": "robots[0].sensors[0].range_ring.noise_std", "values": [0.0, 0.01]}
    c = sweep_from_dict(sweep_dict)
    a, b = build_variant(c, 0), build_variant(c, 1)
    assert a.scenario.spec.robots[0].sensors[0].range_ring.noise_std == 0.0
    assert b.scenario.spec.robots[0].sensors[0].range_ring.noise_std == 0.01
    assert a.sha256 != b.sha256


@pytest.mark.parametrize("seed", [0, 7, 2**64 + 3, 2**130 + 11])
def test_run_streams_give_numpys_values_for_every_id(seed):
    from hybridnav.campaign._streams import RunStreams

    ids = np.array([0, 1, 9, 12345, 2**32 - 1])
    some = np.array([0, 2, 4])
    streams = RunStreams(seed, (2,), ids)
    first = streams.uniform(np.arange(5), (1, 3))
    then = streams.uniform(some, (2,))
    normal = streams.standard_normal(some, (3,))
    last = streams.uniform(some, (3,))
    for j, run_id in enumerate(ids.tolist()):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2, run_id)))
        np.testing.assert_array_equal(first[j], rng.uniform(-1.0, 1.0, size=(1, 3)))
        if j in some:
            k = some.tolist().index(j)
            np.testing.assert_array_equal(then[k], rng.uniform(-1.0, 1.0, size=2))
            np.testing.assert_array_equal(normal[k], rng.standard_normal(size=3))
            np.testing.assert_array_equal(last[k], rng.uniform(-1.0, 1.0, size=3))


def test_starts_are_the_documented_per_run_draws(sweep_dict):
    """Run r's start comes from SeedSequence(seed, spawn_key=(2, r)), drawn again while it overlaps."""
    from hybridnav.campaign._sampling import run_rng

    sweep_dict["sweep"]["vary"][1] = {"path": "robots[0].start", "box": {"center": [2.5, 0.6, 0.0],
                                                                         "half_widths": [0.6, 0.6, 0.3]}}
    sweep_dict["sweep"]["samples"] = 50
    c = sweep_from_dict(sweep_dict)
    v = build_variant(c, 1)
    run_ids = list(range(50, 100, 3))
    poses, params = sample_starts(c, v, run_ids)
    world = build_world(v.scenario.spec.world)
    half = np.array([0.6, 0.6, 0.3])
    redrawn = 0
    for j, run_id in enumerate(run_ids):
        rng = run_rng(c, run_id)
        for attempt in range(100):
            pose = np.array([2.5, 0.6, 0.0]) + rng.uniform(-1.0, 1.0, size=(1, 3))[0] * half
            if world.disc_clearance(pose[None, :2], np.array([0.2]))[0][0] >= 0:
                break
        redrawn += attempt > 0
        np.testing.assert_array_equal(poses[j, 0], pose)
        assert params[j] == {"robots[0].start": pose.tolist()}
    assert redrawn > 0  # the box covers the obstacle: some runs were drawn again
