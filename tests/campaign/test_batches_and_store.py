"""Batched runs equal single simulations; results never depend on batches; the store resumes."""

from __future__ import annotations

import copy
import json
import sqlite3

import numpy as np
import pytest

from hybridnav.campaign import (
    BatchTask,
    build_variant,
    open_store,
    run_batch,
    run_campaign,
    sample_starts,
    sweep_from_dict,
)
from hybridnav.campaign._batch import METRIC_COLUMNS
from hybridnav.campaign._store import RUN_COLUMNS
from hybridnav.errors import ScenarioError
from hybridnav.sim import simulate

from campaign_helpers import store_rows


def _row(store, run_id):
    conn = sqlite3.connect(str(store))
    conn.row_factory = sqlite3.Row
    try:
        return dict(conn.execute("SELECT * FROM runs WHERE run_id = ?", (run_id,)).fetchone())
    finally:
        conn.close()


def test_store_row_is_the_single_run_simulation(sweep_dict, tmp_path):
    c = sweep_from_dict(sweep_dict)
    store = tmp_path / "s.sqlite"
    run_campaign(c, store, engine="serial", progress=False)
    run_id = 9  # variant 1 (K_v = 1.2), sample 3
    v = build_variant(c, 1)
    poses, params = sample_starts(c, v, [run_id])
    trace = simulate(v.scenario, runs=1, seed=c.seed, run_ids=[run_id], initial_poses=poses, record=False,
                     on_failure="mark")
    m = trace.metrics[0]["r1"]
    row = _row(store, run_id)
    assert row["status"] == "done" and row["variant"] == 1 and row["sample"] == 3
    assert json.loads(row["params"]) == {"robots[0].controller.gains.K_v": 1.2, **params[0]}
    assert row["scenario_sha256"] == v.scenario.sha256
    assert bool(row["reached_goal"]) == m["reached_goal"]
    assert row["t_goal"] == m["t_goal"] and row["min_clearance"] == m["min_clearance"]
    assert row["switches"] == m["switches"] and row["path_length"] == m["path_length"]
    assert json.loads(row["final"]) == m["final"] and row["final_x"] == m["final"][0]
    assert row["stop_reason"] == m["stop_reason"] and row["t_end"] == m["t_end"]
    assert json.loads(row["diagnostics"]) == json.loads(json.dumps(m["diagnostics"]))
    # every summary.json metric has a column
    assert set(m) - {"final", "diagnostics"} <= {name for name, _ in METRIC_COLUMNS}
    assert {"run_id", "params", "status"} <= set(RUN_COLUMNS)


def test_results_do_not_depend_on_the_batch_size(sweep_dict, tmp_path):
    sweep_dict["robots"][0]["sensors"] = [{"range_ring": {"preset": "khepera3", "noise_std": 0.01}}]
    sweep_dict["sweep"]["samples"] = 7
    c = sweep_from_dict(sweep_dict)
    stores = []
    for size in (1, 3, 7):
        store = tmp_path / f"b{size}.sqlite"
        result = run_campaign(c, store, engine="serial", batch_size=size, progress=False)
        assert result.batches == 2 * -(-7 // size)
        stores.append(store)
    reference = store_rows(stores[0])
    assert len(reference) == 14
    for store in stores[1:]:
        assert store_rows(store) == reference
        assert store_rows(store, "robot_runs") == store_rows(stores[0], "robot_runs")


def test_diverging_variant_is_marked_failed_and_the_rest_go_on(sweep_dict, tmp_path):
    del sweep_dict["robots"][0]["limits"]
    sweep_dict["sweep"]["vary"][0]["values"] = [1.0, 1e300]
    c = sweep_from_dict(sweep_dict)
    store = tmp_path / "s.sqlite"
    result = run_campaign(c, store, engine="serial", progress=False)
    assert (result.done, result.failed) == (6, 6)
    rows = {r[0]: r for r in store_rows(store)}
    status = RUN_COLUMNS.index("status")
    failure = RUN_COLUMNS.index("failure")
    assert [rows[i][status] for i in range(12)] == ["done"] * 6 + ["failed"] * 6
    info = json.loads(rows[8][failure])
    assert info["kind"] == "non_finite" and info["robot"] == "r1"
    assert rows[0][failure] is None


def test_interrupted_campaign_resumes_without_repeating_runs(sweep_dict, tmp_path):
    sweep_dict["sweep"]["samples"] = 8
    c = sweep_from_dict(sweep_dict)
    store = tmp_path / "s.sqlite"
    seen = []

    def stop_after_two(result):
        seen.append(result.task)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(c, store, engine="serial", batch_size=3, progress=False, on_batch=stop_after_two)
    partial = store_rows(store)
    assert [r[0] for r in partial] == list(range(6))  # two whole batches, nothing else
    simulated = []
    result = run_campaign(c, store, engine="serial", batch_size=5, progress=False,
                          on_batch=lambda r: simulated.extend(r.task.run_ids))
    assert result.skipped == 6 and result.new_runs == 10 and result.complete
    assert sorted(simulated) == list(range(6, 16))
    full = tmp_path / "full.sqlite"
    run_campaign(c, full, engine="serial", progress=False)
    assert store_rows(store) == store_rows(full)
    again = run_campaign(c, store, engine="serial", progress=False)
    assert again.new_runs == 0 and again.batches == 0


def test_a_store_is_resumed_only_by_its_own_campaign(sweep_dict, tmp_path):
    store = tmp_path / "s.sqlite"
    run_campaign(sweep_from_dict(sweep_dict), store, engine="serial", progress=False)
    other = copy.deepcopy(sweep_dict)
    other["sweep"]["seed"] = 99
    with pytest.raises(ScenarioError, match="holds another campaign"):
        open_store(store, sweep_from_dict(other))
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database at all, just text " * 100)
    with pytest.raises(ScenarioError, match="not a hybridnav sweep store"):
        open_store(junk, sweep_from_dict(sweep_dict))


def test_store_is_sqlite_in_wal_mode_with_a_primary_key(sweep_dict, tmp_path):
    store = tmp_path / "s.sqlite"
    run_campaign(sweep_from_dict(sweep_dict), store, engine="serial", progress=False)
    conn = sqlite3.connect(str(store))
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    with pytest.raises(sqlite3.IntegrityError):
        conn.execute("INSERT INTO runs (run_id, variant, sample, scenario_sha256, params, status) "
                     "VALUES (0, 0, 0, '', '{}', 'done')")
    with pytest.raises(sqlite3.IntegrityError):
        conn.execute("INSERT INTO runs (run_id, variant, sample, scenario_sha256, params, status) "
                     "VALUES (1000, 0, 0, '', '{}', 'half-done')")
    meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
    assert meta["total_runs"] == "12" and json.loads(meta["robots"]) == ["r1"]
    conn.close()


def test_several_robots_one_row_per_run_and_one_per_robot(sweep_dict, tmp_path):
    second = copy.deepcopy(sweep_dict["robots"][0])
    second.update(name="r2", start=[0.0, -1.5, 0.0])
    second["controller"] = {**second["controller"], "goal": [4.0, -1.5]}
    sweep_dict["robots"].append(second)
    sweep_dict["sweep"]["samples"] = 2
    c = sweep_from_dict(sweep_dict)
    result = run_batch(c, BatchTask(0, (0, 1)))
    assert len(result.runs) == 2 and len(result.robot_runs) == 4
    cols = {name: i + 7 for i, (name, _) in enumerate(METRIC_COLUMNS)}
    run = result.runs[0]
    robots = [r for r in result.robot_runs if r[0] == 0]
    per = {name: i + 2 for i, (name, _) in enumerate(METRIC_COLUMNS)}
    assert run[cols["switches"]] == sum(r[per["switches"]] for r in robots)
    assert run[cols["min_clearance"]] == min(r[per["min_clearance"]] for r in robots)
    assert run[cols["reached_goal"]] == int(all(r[per["reached_goal"]] for r in robots))
    assert set(json.loads(run[cols["final"]])) == {"r1", "r2"}
    assert run[cols["final_x"]] is None


class _FakeTrace:
    def __init__(self, run_ids, failed_id):
        self.robot_names = ("r1",)
        self.metrics = tuple({"r1": {"t_end": 1.0, "run": r}} for r in run_ids)
        self.failure = tuple({"kind": "zeno"} if r == failed_id else None for r in run_ids)


def test_a_batch_is_one_simulate_call_even_when_a_run_fails(monkeypatch, sweep_dict):
    """A failed run ends alone in the simulator (tests/test_simulator.py): the batch is not simulated again."""
    import hybridnav.sim as sim_module
    from hybridnav.campaign._batch import _simulate

    calls = []

    def fake(scenario, *, runs, seed, run_ids, initial_poses, record, on_failure):
        calls.append(list(run_ids))
        assert on_failure == "mark" and not record
        return _FakeTrace(list(run_ids), failed_id=5)

    monkeypatch.setattr(sim_module, "simulate", fake)
    scenario = build_variant(sweep_from_dict(sweep_dict), 0).scenario
    metrics, failures, _ = _simulate(scenario, seed=0, run_ids=list(range(8)), poses=np.zeros((8, 1, 3)))
    assert [m["r1"]["run"] for m in metrics] == list(range(8))
    assert [i for i, f in enumerate(failures) if f is not None] == [5]
    assert calls == [list(range(8))]


def _reference_robot_row(m):
    """One robot's metric columns, field by field, as the store's format defines them."""
    def dumps(value):
        return None if value is None else json.dumps(value, sort_keys=True, separators=(",", ":"))

    def truth(value):
        return None if value is None else int(bool(value))

    d = m.get("diagnostics") or {}
    final = m.get("final")
    return (truth(m.get("reached_goal")), m.get("t_goal"), truth(m.get("collided")), m.get("t_collision"),
            m.get("collision_with"), m.get("min_clearance"), m.get("switches"), m.get("path_length"),
            dumps(final), *(final if final is not None else (None, None, None)), m.get("t_end"),
            m.get("stop_reason"), d.get("switches_per_second"), d.get("min_dwell_time"),
            d.get("lyapunov_increases"), truth(d.get("mlf_satisfied")), dumps(d))


def test_metric_columns_equal_a_field_by_field_reference():
    from hybridnav.campaign._batch import robot_columns

    full = {"reached_goal": True, "t_goal": 1.5, "collided": False, "t_collision": None, "collision_with": None,
            "min_clearance": 0.25, "switches": 3, "path_length": 2.0, "final": [1.0, 2.0, -0.5], "t_end": 1.5,
            "stop_reason": "goal", "diagnostics": {"switches_per_second": 2.0, "min_dwell_time": 0.1,
                                                   "lyapunov_increases": 1, "mlf_satisfied": False,
                                                   "mlf_violations": [{"t": 0.5, "mode": "a \"},{\" b"}]}}
    hit = {**full, "reached_goal": None, "collided": True, "t_collision": 0.3, "collision_with": "wall",
           "min_clearance": -0.01, "final": None, "diagnostics": None}
    empty = {}
    metrics = [full, hit, empty, {**full, "switches": 0}]
    rows = [robot_columns(m) for m in metrics]
    assert rows == [_reference_robot_row(m) for m in metrics]
    assert all(len(row) == len(METRIC_COLUMNS) for row in rows)
    # non-finite and NumPy values in the JSON columns: strict JSON (null), as one at a time
    odd = {**full, "final": [np.float64(1.0), float("nan"), 0.0], "diagnostics": {"min_dwell_time": float("inf")}}
    row = robot_columns(odd)
    assert row[8] == "[1.0,null,0.0]" and row[-1] == '{"min_dwell_time":null}'


def test_row_json_is_json_dumps_sorted_compact_and_strict():
    import json
    import math

    import numpy as np

    from hybridnav.campaign._batch import _dumps

    values = [
        {"b": [1.0, -0.0, 1e-300, 2.5e17], "a": {"z": None, "y": True, "x": 3}, "é": "ü\n\"q\""},
        [0.24894286283592576, -0.004559749889761934, 0.0629335761486729],
        {"mlf_violations": [], "min_dwell_time": None, "robots[0].start": (0.1, 0.2, 0.3)},
        "plain \u2603", 7, 0.1,
    ]
    for value in values:
        assert _dumps(value) == json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
    # non-finite floats become null; NumPy values are converted (the slow path)
    assert _dumps({"a": math.nan, "b": [math.inf, 1.0]}) == '{"a":null,"b":[null,1.0]}'
    assert _dumps({"n": np.int64(3), "f": np.float64(0.5), "v": np.array([1.0, np.nan])}) == \
        '{"f":0.5,"n":3,"v":[1.0,null]}'
    assert _dumps(None) is None
