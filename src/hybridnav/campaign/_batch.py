"""Batches: the unit of work an engine runs (worker side).

A batch is a set of runs of one variant. They are simulated together in one vectorised
``simulate(..., runs=B, run_ids=..., initial_poses=..., record=False, on_failure="mark")`` call;
each run draws its randomness from its own id, so its result never depends on the batch it was in.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.campaign._sampling import cached_variant, sample_starts
from hybridnav.campaign._spec import Campaign

__all__ = ["BatchTask", "BatchResult", "METRIC_COLUMNS", "plan_batches", "run_batch", "default_batch_size"]

#: Columns of the ``runs`` and ``robot_runs`` tables holding summary.json metrics, with SQL types.
METRIC_COLUMNS: tuple[tuple[str, str], ...] = (
    ("reached_goal", "INTEGER"),
    ("t_goal", "REAL"),
    ("collided", "INTEGER"),
    ("t_collision", "REAL"),
    ("collision_with", "TEXT"),
    ("min_clearance", "REAL"),
    ("switches", "INTEGER"),
    ("path_length", "REAL"),
    ("final", "TEXT"),
    ("final_x", "REAL"),
    ("final_y", "REAL"),
    ("final_theta", "REAL"),
    ("t_end", "REAL"),
    ("stop_reason", "TEXT"),
    ("switches_per_second", "REAL"),
    ("min_dwell_time", "REAL"),
    ("lyapunov_increases", "INTEGER"),
    ("mlf_satisfied", "INTEGER"),
    ("diagnostics", "TEXT"),
)


@dataclass(frozen=True)
class BatchTask:
    """Runs ``run_ids`` (ascending) of variant ``variant``."""

    variant: int
    run_ids: tuple[int, ...]

    @property
    def key(self) -> str:
        return f"v{self.variant}-r{self.run_ids[0]}-{self.run_ids[-1]}-n{len(self.run_ids)}"


@dataclass(frozen=True)
class BatchResult:
    """Rows ready for the store.

    Attributes
    ----------
    runs : list of tuple
        ``(run_id, variant, sample, scenario_sha256, params, status, failure, *metric columns)``.
    robot_runs : list of tuple
        ``(run_id, robot, *metric columns)``, one per robot of each run (empty for one robot).
    seconds : float
        Worker time spent on the batch.
    robot_steps : int
        Simulated robot-steps (for throughput figures).
    """

    task: BatchTask
    runs: list[tuple[Any, ...]]
    robot_runs: list[tuple[Any, ...]]
    seconds: float
    robot_steps: int


def default_batch_size(campaign: Campaign, workers: int) -> int:
    """Runs per batch: large enough to amortise the simulator's per-step overhead, small enough to
    keep every worker busy and lose little on an interruption."""
    per_variant = campaign.runs_per_variant
    robots = max(1, sum(campaign.robot_counts))
    cap = max(1, 4096 // robots)
    if campaign.n_variants >= 2 * workers:
        return min(per_variant, cap)
    # few variants: split each into several batches per worker
    share = math.ceil(per_variant * campaign.n_variants / (4 * max(1, workers)))
    return max(1, min(per_variant, cap, max(share, 64)))


def plan_batches(campaign: Campaign, batch_size: int, skip: set[int] | frozenset[int] = frozenset()) -> list[BatchTask]:
    """Every batch of the campaign, in run order, leaving out the run ids in ``skip``.

    Parameters
    ----------
    batch_size : int
        At most this many runs per batch; batches never mix variants.
    skip : set of int
        Runs already in the store (resuming).
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    tasks: list[BatchTask] = []
    per = campaign.runs_per_variant
    for variant in range(campaign.n_variants):
        first = variant * per
        if skip:
            ids = [r for r in range(first, first + per) if r not in skip]
        else:
            ids = list(range(first, first + per))
        for k in range(0, len(ids), batch_size):
            tasks.append(BatchTask(variant=variant, run_ids=tuple(ids[k:k + batch_size])))
    return tasks


def _strict(value: Any) -> Any:
    """Non-finite floats to ``None`` (strict JSON), NumPy scalars and arrays to Python, recursively."""
    if isinstance(value, dict):
        return {str(k): _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_strict(v) for v in value]
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


#: what ``json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)`` uses, made once
_ENCODER = json.JSONEncoder(sort_keys=True, separators=(",", ":"), allow_nan=False)


def _chunk_encoder() -> Any:
    """``_ENCODER``'s C encoder, made once (``JSONEncoder.encode`` makes one per call: a third of
    the time of encoding a run's metrics), without the check for circular references (the rows
    hold plain data); ``_ENCODER.encode`` without the C accelerator."""
    from json import encoder

    if encoder.c_make_encoder is None:
        return None
    chunks = encoder.c_make_encoder(None, _ENCODER.default, encoder.encode_basestring_ascii, None, ":", ",",
                                    True, False, False)
    return lambda value: "".join(chunks(value, 0))


_ENCODE = _chunk_encoder() or _ENCODER.encode


def _dumps(value: Any) -> str | None:
    """Strict, compact, key-sorted JSON (NaN and infinity become null)."""
    if value is None:
        return None
    try:  # the simulator's metrics are plain finite Python values: the fast path
        return _ENCODE(value)
    except (TypeError, ValueError):
        return _ENCODER.encode(_strict(value))


def _bool(value: Any) -> int | None:
    return None if value is None else int(bool(value))


def robot_columns(m: dict[str, Any]) -> tuple[Any, ...]:
    """One robot's summary.json entry as the metric columns (``METRIC_COLUMNS`` order)."""
    d = m.get("diagnostics") or {}
    final = m.get("final")
    return (
        _bool(m.get("reached_goal")), m.get("t_goal"), _bool(m.get("collided")), m.get("t_collision"),
        m.get("collision_with"), m.get("min_clearance"), m.get("switches"), m.get("path_length"),
        _dumps(final), *(final if final is not None else (None, None, None)),
        m.get("t_end"), m.get("stop_reason"), d.get("switches_per_second"), d.get("min_dwell_time"),
        d.get("lyapunov_increases"), _bool(d.get("mlf_satisfied")), _dumps(d),
    )


def _min(values: list[Any]) -> Any:
    vals = [v for v in values if v is not None]
    return min(vals) if vals else None


def run_columns(metrics: dict[str, dict[str, Any]]) -> tuple[Any, ...]:
    """A run's metric columns: the robot's own for one robot; for several, a summary over robots.

    Several robots: ``reached_goal`` = every robot with a goal reached it, ``t_goal`` = the last
    one's time, ``collided`` = any collided, ``t_collision``/``min_clearance``/``min_dwell_time`` =
    smallest, ``switches``/``path_length``/``switches_per_second``/``lyapunov_increases`` = sums,
    ``mlf_satisfied`` = all; ``final`` and ``diagnostics`` hold each robot's by name
    (``final_x``... are NULL). Per-robot values are in the ``robot_runs`` table.
    """
    if len(metrics) == 1:
        return robot_columns(next(iter(metrics.values())))
    ms = list(metrics.values())
    goals = [m["reached_goal"] for m in ms if m.get("reached_goal") is not None]
    reached = all(goals) if goals else None
    t_goal = max(m["t_goal"] for m in ms if m.get("t_goal") is not None) if reached else None
    first_hit = min(((m["t_collision"], m["collision_with"]) for m in ms if m.get("t_collision") is not None),
                    default=(None, None), key=lambda p: p[0])
    diags = {name: m.get("diagnostics") or {} for name, m in metrics.items()}
    return (
        _bool(reached), t_goal, int(any(m.get("collided") for m in ms)), first_hit[0], first_hit[1],
        _min([m.get("min_clearance") for m in ms]), sum(int(m.get("switches") or 0) for m in ms),
        float(sum(m.get("path_length") or 0.0 for m in ms)),
        _dumps({name: m.get("final") for name, m in metrics.items()}), None, None, None,
        ms[0].get("t_end"), ms[0].get("stop_reason"),
        float(sum(d.get("switches_per_second") or 0.0 for d in diags.values())),
        _min([d.get("min_dwell_time") for d in diags.values()]),
        sum(int(d.get("lyapunov_increases") or 0) for d in diags.values()),
        int(all(d.get("mlf_satisfied", True) for d in diags.values())), _dumps(diags),
    )


def _simulate(scenario: Any, *, seed: int, run_ids: list[int], poses: np.ndarray | None,
              ) -> tuple[list[dict[str, Any]], list[dict[str, Any] | None], int]:
    """Simulate a batch in one call; per run its metrics and failure, in ``run_ids`` order, and the
    robot-steps simulated. A run that fails (non-finite state, Zeno) ends alone: the others go on
    as in any other batch."""
    from hybridnav.sim import simulate

    trace = simulate(scenario, runs=len(run_ids), seed=seed, run_ids=run_ids, initial_poses=poses,
                     record=False, on_failure="mark")
    sim = scenario.spec.sim
    steps = int(round(sim.duration / sim.dt))
    robot_steps = sum(min(steps, int(round(m_t / sim.dt)))
                      for m_t in (next(iter(m.values()))["t_end"] for m in trace.metrics)) * len(trace.robot_names)
    return list(trace.metrics), list(trace.failure), robot_steps


def limit_threads(n: int | None = 1) -> int | None:
    """Set the compiled kernels' thread count for the calling thread (``None``: numba's default);
    return the previous one (``None`` while numba is not loaded: it is not loaded for this, the
    count applies when a kernel loads it).

    Engines parallelise over processes: one kernel thread per worker, since nested thread pools
    on a busy machine turn each short kernel call into a wait for a time slice.
    """
    from hybridnav import _numba

    return _numba.limit_threads(n)


def run_batch(campaign: Campaign, task: BatchTask) -> BatchResult:
    """Simulate one batch and return its store rows."""
    import time

    start = time.perf_counter()
    variant = cached_variant(campaign, task.variant)
    run_ids = list(task.run_ids)
    per = campaign.runs_per_variant
    samples = [r % per for r in run_ids]
    if variant.error is not None:
        failure = _dumps({"kind": "invalid_variant", "message": variant.error})
        empty = (None,) * len(METRIC_COLUMNS)
        rows = [(r, task.variant, s, "", _dumps(variant.params), "failed", failure, *empty)
                for r, s in zip(run_ids, samples)]
        return BatchResult(task, rows, [], time.perf_counter() - start, 0)
    poses, start_params = sample_starts(campaign, variant, run_ids)
    metrics, failures, robot_steps = _simulate(variant.scenario, seed=campaign.seed, run_ids=run_ids, poses=poses)
    rows = []
    robot_rows = []
    for r, s, m, f, sp in zip(run_ids, samples, metrics, failures, start_params):
        status = "failed" if f is not None else "done"  # params: every key is a factor's (JSON sorts them)
        rows.append((r, task.variant, s, variant.sha256, _dumps({**variant.params, **sp}), status, _dumps(f),
                     *run_columns(m)))
        if len(m) > 1:  # with one robot the run's columns are the robot's (robot_runs is a view)
            for name, rm in m.items():
                robot_rows.append((r, name, *robot_columns(rm)))
    return BatchResult(task, rows, robot_rows, time.perf_counter() - start, robot_steps)
