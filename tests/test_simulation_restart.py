"""hybridnav.Simulation.restart: some runs of a batch start again, the others go on untouched."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav import ScenarioError, Simulation
from hybridnav.scenario import scenario_from_dict

RAYS = [[0.0, 0.0, round(k * math.pi / 4, 6)] for k in range(8)]


def _sensing(duration=3.0):
    """gtg_ao_fw sampled every 2 steps, with noisy ranges: per-run noise streams and hold phases."""
    return scenario_from_dict({
        "version": 1, "name": "restart",
        "world": {"obstacles": [{"circle": {"center": [0.45, 0.05], "radius": 0.2}, "id": "post"}]},
        "robots": [{"name": "r", "radius": 0.15, "limits": {"v_max": 0.5, "omega_max": 2.0}, "start": [0.0, 0.0, 0.0],
                    "sensors": [{"range_ring": {"rays": RAYS, "max_range": 1.5, "noise_std": 0.02, "name": "ring"}}],
                    "controller": {"type": "gtg_ao_fw", "goal": [1.0, 0.0], "goal_radius": 0.1, "sensor": "ring",
                                   "period": 0.1}}],
        "sim": {"dt": 0.05, "duration": duration},
    })


def _rows(state, runs):
    return np.concatenate([state.pose[runs].reshape(len(runs), -1), state.speed[runs].reshape(len(runs), -1),
                           state.mode[runs]], axis=1)


def _follow(sim, steps, runs):
    return np.array([_rows(sim.step(1), runs) for _ in range(steps)])


def test_a_restarted_run_equals_a_fresh_run_and_the_others_go_on():
    scenario = _sensing()
    batch, untouched = Simulation(scenario, runs=3, record=False), Simulation(scenario, runs=3, record=False)
    batch.reset(seed=1)
    untouched.reset(seed=1)
    _follow(batch, 7, [0])  # an odd step: the restarted run samples its controller out of phase
    _follow(untouched, 7, [0])
    state = batch.restart([1], seeds=[5])
    assert state.elapsed.tolist() == [0.35, 0.0, 0.35] and state.t == 0.35 and not state.done.any()
    fresh = Simulation(scenario, record=False)
    fresh.reset(seed=5)
    got = _follow(batch, 30, [0, 1, 2])
    np.testing.assert_array_equal(got[:, 1], _follow(fresh, 30, [0])[:, 0])
    np.testing.assert_array_equal(got[:, [0, 2]], _follow(untouched, 30, [0, 2]))
    assert batch.state.elapsed.tolist() == [1.85, 1.5, 1.85]
    assert not np.array_equal(got[:, 0], got[:, 1])  # another seed, other noise, another path


def test_restarted_copies_draw_their_start_poses_and_see_each_other():
    scenario = scenario_from_dict({
        "version": 1, "name": "restart-copies",
        "robots": [{"name": "r", "count": 2, "start": [0.0, 0.0, 0.0], "start_box": {"x": 0.5, "y": 0.5, "theta": 1.0},
                    "controller": {"type": "move_to_point", "goal": [2.0, 0.0]}}],
        "sim": {"dt": 0.05, "duration": 2.0},
    })
    batch = Simulation(scenario, runs=2, record=False)
    batch.reset(seed=0)
    batch.step(5)
    start = batch.restart([0], seeds=[11]).pose[0]
    fresh = Simulation(scenario, record=False)
    np.testing.assert_array_equal(start, fresh.reset(seed=11).pose[0])
    np.testing.assert_array_equal(_follow(batch, 12, [0]), _follow(fresh, 12, [0]))


def test_each_run_ends_at_its_own_duration():
    batch = Simulation(_sensing(duration=1.0), runs=2, record=False)
    batch.reset(seed=0)
    batch.step(10)
    batch.restart([0], seeds=[0])
    state = batch.step(10)
    assert state.done.tolist() == [False, True] and state.elapsed.tolist() == [0.5, 1.0]
    state = batch.step(10)
    assert state.done.tolist() == [True, True] and state.elapsed.tolist() == [1.0, 1.0] and state.t == 1.5


def test_refusals():
    batch = Simulation(_sensing(), runs=2, record=False)
    with pytest.raises(RuntimeError, match="reset"):
        batch.restart([0])
    batch.reset(seed=0)
    for runs in ([2], [0, 0], [[0]], [0.5]):
        with pytest.raises(ScenarioError, match="distinct run indices"):
            batch.restart(runs)
    with pytest.raises(ScenarioError, match="one seed per run"):
        batch.restart([0, 1], seeds=[1])
    batch.restart([1])
    with pytest.raises(RuntimeError, match="no trace"):
        batch.trace()
    timed = scenario_from_dict({
        "version": 1, "name": "timed",
        "robots": [{"name": "r", "start": [0.0, 0.0, 0.0],
                    "controller": {"type": "open_loop", "v": 0.2, "omega": 0.1}}],
        "sim": {"dt": 0.05, "duration": 1.0},
    })
    sim = Simulation(timed, runs=2)
    sim.reset()
    with pytest.raises(ScenarioError, match="read.*the time"):
        sim.restart([0])


def test_the_instant_a_run_starts_reads_the_sensors_once(monkeypatch):
    """reset() and restart() take one reading per robot group for the initial modes and the
    guards of that instant (not one for each)."""
    from hybridnav.sensors import RangeRing

    calls = []
    measure = RangeRing.measure
    monkeypatch.setattr(RangeRing, "measure", lambda self, *a, **k: calls.append(1) or measure(self, *a, **k))
    sim = Simulation(_sensing(), runs=2, record=False)
    sim.reset(seed=1)
    assert len(calls) == 1
    sim.step(3)
    calls.clear()
    sim.restart([0], seeds=[4])
    assert len(calls) == 1
