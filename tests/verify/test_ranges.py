"""The range-ring enclosure against the simulator's ray casting (``RangeRing.measure``).

Hypothesis draws worlds (polygons, circles, segments, arena walls), rings and boxes of poses;
every reading the simulator gives at poses sampled in the box (corners included) must lie in the
interval reading, and on Taylor series the reading's value and gradient must match the
simulator's where the enclosure says it is smooth.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybridnav.geometry import Circle, Polygon, Segment, World
from hybridnav.sensors import RangeRing, range_ring_preset
from hybridnav.verify._interval import IVal, NotSmooth
from hybridnav.verify._jet import Jet
from hybridnav.verify._ranges import ring_geometry, ring_readings

coord = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def worlds(draw):
    shapes = []
    for _ in range(draw(st.integers(0, 2))):  # convex quadrilaterals and triangles
        cx, cy = draw(coord), draw(coord)
        n = draw(st.integers(3, 4))
        start = draw(st.floats(0.0, 2 * math.pi))
        radii = [draw(st.floats(0.05, 0.4)) for _ in range(n)]
        angles = start + np.arange(n) * 2 * math.pi / n
        shapes.append(Polygon(np.stack([cx + np.array(radii) * np.cos(angles),
                                        cy + np.array(radii) * np.sin(angles)], axis=1)))
    for _ in range(draw(st.integers(0, 2))):
        shapes.append(Circle((draw(coord), draw(coord)), draw(st.floats(0.03, 0.4))))
    if draw(st.booleans()):
        a = (draw(coord), draw(coord))
        b = (a[0] + draw(st.floats(0.05, 0.8)), a[1] + draw(st.floats(-0.8, 0.8)))
        shapes.append(Segment(a, b))
    bounds = [[-1.3, -1.2], [1.4, 1.3]] if draw(st.booleans()) else None
    return World.from_shapes(shapes, bounds=bounds)


@st.composite
def rings(draw):
    if draw(st.booleans()):
        return range_ring_preset("khepera3")
    k = draw(st.integers(1, 5))
    rays = [[draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05)), draw(st.floats(-math.pi, math.pi))]
            for _ in range(k)]
    return RangeRing(np.array(rays), max_range=draw(st.floats(0.1, 1.5)), min_range=draw(st.sampled_from([0.0, 0.02])))


@st.composite
def boxes(draw):
    centre = np.array([draw(coord), draw(coord), draw(st.floats(-4.0, 4.0))])
    half = np.array([draw(st.floats(0.0, 0.05)), draw(st.floats(0.0, 0.05)), draw(st.floats(0.0, 0.2))])
    return centre - half, centre + half


def _samples(lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator, n: int = 48) -> np.ndarray:
    corners = np.array([[lo[0], lo[1], lo[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], lo[2]],
                        [hi[0], lo[1], hi[2]], 0.5 * (lo + hi)])
    return np.concatenate([corners, lo + rng.uniform(size=(n, 3)) * (hi - lo)])


def _box(lo: np.ndarray, hi: np.ndarray) -> tuple[IVal, ...]:
    return tuple(IVal.raw(np.array([lo[k]]), np.array([hi[k]])) for k in range(3))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(worlds(), rings(), boxes(), st.integers(0, 2**31 - 1))
def test_interval_reading_contains_every_simulated_reading(world, ring, box, seed):
    lo, hi = box
    geometry = ring_geometry(ring, world)
    readings = ring_readings(geometry, *_box(lo, hi))
    poses = _samples(lo, hi, np.random.default_rng(seed))
    measured = ring.measure(poses, world)
    for k in range(ring.n_rays):
        assert readings[k].lo[0] <= measured[:, k].min() and measured[:, k].max() <= readings[k].hi[0], (k, readings[k])


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(worlds(), rings(), boxes())
def test_taylor_reading_is_the_simulated_reading_where_smooth(world, ring, box):
    lo, hi = box
    centre = (0.5 * (lo + hi))[None]
    geometry = ring_geometry(ring, world)
    jets = Jet.variables(centre, centre, duals=True)
    readings = ring_readings(geometry, *jets)
    measured = ring.measure(centre, world)[0]
    h = 1e-7
    for k in range(ring.n_rays):
        value = readings[k].value()
        assert value.lo[0] - 1e-9 <= measured[k] <= value.hi[0] + 1e-9
        grad = readings[k].lo[0, 0, 1:]
        if not np.all(np.isfinite(grad)):
            continue  # undecided at this pose: no derivatives claimed
        plus = ring.measure(centre + h * np.eye(3), world)[:, k]
        minus = ring.measure(centre - h * np.eye(3), world)[:, k]
        if np.ptp(np.concatenate([plus, minus, [measured[k]]])) > 1e-3:
            continue  # a jump within the finite-difference stencil
        np.testing.assert_allclose(grad, (plus - minus) / (2 * h), atol=1e-5, rtol=1e-4)


def test_taylor_reading_without_derivatives_where_the_hit_switches():
    world = World.from_shapes([Polygon([[0.3, -0.5], [0.6, -0.5], [0.6, 0.5], [0.3, 0.5]])])
    ring = RangeRing(np.array([[0.0, 0.0, 0.0]]), max_range=1.0)
    geometry = ring_geometry(ring, world)
    # the ray points at the corner (0.3, 0.5) from boxes around the origin: hit or miss
    theta = math.atan2(0.5, 0.3)
    lo = np.array([[0.0, 0.0, theta - 0.01]])
    hi = np.array([[0.0, 0.0, theta + 0.01]])
    (reading,) = ring_readings(geometry, *_box(lo[0], hi[0]))
    assert reading.hi[0] == 1.0 and reading.lo[0] < math.hypot(0.3, 0.5)
    order0 = Jet.variables(lo, hi, duals=True)
    (jet,) = ring_readings(geometry, *order0)
    assert np.all(np.isnan(jet.lo[0, 0, 1:]))
    order2 = tuple(Jet(np.concatenate([j.lo, np.zeros_like(j.lo), np.zeros_like(j.lo)]),
                       np.concatenate([j.hi, np.zeros_like(j.hi), np.zeros_like(j.hi)])) for j in order0)
    with pytest.raises(NotSmooth):
        ring_readings(geometry, *order2)


def test_a_sure_miss_reads_exactly_the_maximum_range():
    world = World.from_shapes([Circle((5.0, 5.0), 0.2)])
    ring = range_ring_preset("khepera3")
    readings = ring_readings(ring_geometry(ring, world), *_box(np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.1, 0.3])))
    for k, r in enumerate(readings):
        assert r.lo[0] == r.hi[0] == ring.max_range[k]


def test_numpy_readings_are_the_simulators():
    world = World.from_shapes([Circle((0.15, 0.0), 0.05)], bounds=[[-1, -1], [1, 1]])
    ring = range_ring_preset("khepera3")
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.02, 0.3]])
    readings = ring_readings(ring_geometry(ring, world), poses[:, 0], poses[:, 1], poses[:, 2])
    np.testing.assert_array_equal(np.stack(readings, axis=1), ring.measure(poses, world))


def test_a_noisy_ring_is_refused():
    ring = dataclasses.replace(range_ring_preset("khepera3"), noise_std=0.005)
    with pytest.raises(ValueError, match="noisy"):
        ring_geometry(ring, World.from_shapes([]))


# --------------------------------------------------------------------------------------------
# leaving out the primitives out of reach


def _equal(a, b) -> bool:
    return np.array_equal(a.lo, b.lo, equal_nan=True) and np.array_equal(a.hi, b.hi, equal_nan=True)


def _batch(centres: np.ndarray, half: np.ndarray) -> tuple[IVal, ...]:
    return tuple(IVal.raw(centres[:, k] - half[:, k], centres[:, k] + half[:, k]) for k in range(3))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(worlds(), rings(), st.lists(boxes(), min_size=1, max_size=3))
def test_culled_readings_are_the_unculled_ones(world, ring, box_list):
    geometry = ring_geometry(ring, world)
    lo = np.array([b[0] for b in box_list])
    hi = np.array([b[1] for b in box_list])
    iv = tuple(IVal.raw(lo[:, k], hi[:, k]) for k in range(3))
    for culled, full in zip(ring_readings(geometry, *iv), ring_readings(geometry, *iv, cull=False)):
        assert _equal(culled, full)


def _office_map():
    from hybridnav.data import scenario_path
    from hybridnav.scenario import build_world, load_scenario

    world = build_world(load_scenario(scenario_path("002-office-map")).spec.world)
    return world, ring_geometry(range_ring_preset("khepera3"), world)


def _office_poses(world, ring, rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses (n, 3) in the office's free space, half of them sensing a wall."""
    lo, hi = np.array([0.05, 0.05]), np.array([2.95, 1.95])
    poses = []
    while len(poses) < n:
        pose = np.concatenate([lo + rng.uniform(size=2) * (hi - lo), [rng.uniform(-math.pi, math.pi)]])
        reading = ring.measure(pose[None], world)[0]
        if np.any(reading == 0.0):
            continue
        if len(poses) % 2 == 0 or np.any(reading < ring.max_range):
            poses.append(pose)
    return np.array(poses)


def test_culling_in_a_map_drops_walls_and_keeps_the_readings():
    """On boxes in the office map (76 wall edges): the culled readings are the unculled ones,
    on intervals and on Taylor series (order 1 and 2), hold every simulated reading in the box,
    and most edges are left out."""
    from hybridnav.verify._ranges import _reachable, _ring_frame

    world, geometry = _office_map()
    ring = range_ring_preset("khepera3")
    rng = np.random.default_rng(7)
    centres = _office_poses(world, ring, rng, 24)
    half = rng.uniform(size=centres.shape) * np.array([0.02, 0.02, 0.1])
    dropped = []
    for c, h in zip(centres, half):
        iv = _batch(c[None], h[None])
        culled = ring_readings(geometry, *iv)
        for a, b in zip(culled, ring_readings(geometry, *iv, cull=False)):
            assert _equal(a, b)
        samples = _samples(c - h, c + h, rng, 16)
        measured = ring.measure(samples, world)
        for k, r in enumerate(culled):
            assert np.all(r.lo[0] <= measured[:, k]) and np.all(measured[:, k] <= r.hi[0])
        for order in (1, 2):
            jets = Jet.variables((c - h)[None], (c + h)[None], duals=True)
            if order == 2:
                jets = tuple(Jet(np.concatenate([j.lo, np.zeros_like(j.lo)]),
                                 np.concatenate([j.hi, np.zeros_like(j.hi)])) for j in jets)
            outcomes = []
            for cull in (True, False):
                try:
                    outcomes.append(ring_readings(geometry, *jets, cull=cull))
                except NotSmooth:
                    outcomes.append(None)
            assert (outcomes[0] is None) == (outcomes[1] is None)
            if outcomes[0] is not None:
                assert all(_equal(a, b) for a, b in zip(*outcomes))
        ox, oy, _, _ = (IVal.raw(v.lo.reshape(-1, 1), v.hi.reshape(-1, 1)) for v in _ring_frame(geometry, *iv))
        dropped.append(1.0 - _reachable(geometry, ox, oy)[0].mean())
    assert np.mean(dropped) > 0.8
