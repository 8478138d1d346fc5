"""Recording buffers reused across simulations: a batch written into a previous batch's buffers
records exactly what it records in fresh ones, and a buffer is never handed out while a trace
still uses it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridnav.scenario import scenario_from_dict
from hybridnav.sim import _buffers, simulate

RUNS = 8


@pytest.fixture(autouse=True)
def small_pool(monkeypatch):
    """Pool arrays from 1 KiB on (so small batches use it), in a pool of its own."""
    monkeypatch.setattr(_buffers, "MIN_BYTES", 1 << 10)
    monkeypatch.setattr(_buffers, "_pool", [])


def _scenario():
    return scenario_from_dict({
        "version": 1, "name": "reuse",
        "robots": [{"name": "r", "start": [0.0, 0.0, 0.0], "limits": {"v_max": 1.0, "omega_max": 2.0},
                    "controller": {"type": "move_to_point", "goal": [1.0, 1.0], "goal_radius": 0.5}}],
        "sim": {"dt": 0.01, "duration": 3.0, "stop": "goal_reached"},
    })


def _starts(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-1, 0.5, RUNS), rng.uniform(-1, 0.5, RUNS), rng.uniform(-3, 3, RUNS)])[:, None]


def _content(trace) -> tuple:
    return (trace.t.tolist(), trace.pose.tolist(), trace.speed.tolist(), trace.mode.tolist(),
            np.nan_to_num(trace.lyapunov, nan=-1.0).tolist(), trace.n_recorded.tolist(),
            [(e.run, e.t, e.source, e.target, e.detail) for e in trace.events], json.dumps(trace.metrics))


@pytest.mark.parametrize("backend", ["scalar", "compiled"])
def test_a_batch_in_reused_buffers_records_what_it_records_in_fresh_ones(backend):
    scenario = _scenario()
    fresh = _content(simulate(scenario, runs=RUNS, initial_poses=_starts(1), backend=backend))
    # a first batch of other starts (runs end at other steps) fills the buffers, then is dropped
    simulate(scenario, runs=RUNS, initial_poses=_starts(2), backend=backend)
    assert _buffers._pool, "the recording slots of this batch are pooled"
    pooled = {id(a) for a in _buffers._pool}
    again = simulate(scenario, runs=RUNS, initial_poses=_starts(1), backend=backend)
    assert again.pose.base is not None and id(again.pose.base) in pooled  # written into a reused buffer
    assert _content(again) == fresh


def test_a_buffer_a_trace_still_uses_is_not_handed_out():
    scenario = _scenario()
    first = simulate(scenario, runs=RUNS, initial_poses=_starts(1), backend="scalar")
    kept = first.pose.copy()
    second = simulate(scenario, runs=RUNS, initial_poses=_starts(2), backend="scalar")
    assert not np.shares_memory(first.pose, second.pose)
    assert np.array_equal(first.pose, kept)


def test_the_pool_keeps_at_most_its_budget_of_free_arrays(monkeypatch):
    monkeypatch.setattr(_buffers, "BUDGET", 3 * _buffers.MIN_BYTES)
    held = [_buffers.empty((_buffers.MIN_BYTES // 8,)) for _ in range(5)]  # all in use: all kept
    assert len(_buffers._pool) == 5
    oldest = id(held[0])
    del held
    kept = _buffers.empty((3, _buffers.MIN_BYTES // 8))  # no free array of this shape
    free = [a for a in _buffers._pool if a is not kept]
    assert sum(a.nbytes for a in free) <= _buffers.BUDGET
    assert oldest not in {id(a) for a in free}  # the oldest free arrays left first
    small = _buffers.empty((10,))  # too small to pool
    assert not any(a is small for a in _buffers._pool)
