"""Conformance suite over every bundled scenario (hence every architecture that has one) and
every sensor preset: shapes, finiteness, seeded determinism, batch == loop, events == switches."""

from __future__ import annotations

import numpy as np
import pytest

from hybridnav.data import bundled_scenarios
from hybridnav.scenario import load_scenario
from hybridnav.testing import check_scenario

SCENARIOS = bundled_scenarios()


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_bundled_scenario_conforms(path):
    scenario = load_scenario(path)
    check_scenario(scenario, runs=2, duration=min(0.5, scenario.spec.sim.duration))


def test_every_controller_type_has_a_bundled_scenario():
    from hybridnav.controllers import CONTROLLERS

    used = {cfg.type for p in SCENARIOS for cfg in load_scenario(p).controllers}
    missing = sorted(t for t in CONTROLLERS if not t.startswith("test_") and t not in used)
    assert not missing, f"controller types without a bundled scenario: {missing}"


@pytest.mark.parametrize("preset", ["khepera3", "belt32", "pioneer_sonar6"])
def test_sensor_presets_batch_equals_loop(preset):
    from hybridnav.geometry import Circle, World
    from hybridnav.sensors import RangeRing

    ring = RangeRing.preset(preset)
    world = World.from_shapes([Circle(center=np.array([0.3, 0.1]), radius=0.1, id="c")], bounds=((-2, -2), (2, 2)))
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-0.5, 0.5, 6), rng.uniform(-0.5, 0.5, 6), rng.uniform(-3, 3, 6)])
    noise = rng.standard_normal((6, len(ring.rays)))
    batch = ring.measure(poses, world, noise=noise)
    assert batch.shape == (6, len(ring.rays)) and np.isfinite(batch).all()
    for i in range(6):
        np.testing.assert_array_equal(ring.measure(poses[i:i + 1], world, noise=noise[i:i + 1]), batch[i:i + 1])
