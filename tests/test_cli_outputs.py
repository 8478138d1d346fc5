"""`hybridnav run` outputs match CONTRACT §4 column for column; exit codes 0/3."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from hybridnav.cli import cli


def _run(args):
    return CliRunner().invoke(cli, args, catch_exceptions=False)


def test_run_writes_contract_outputs(base_scenario, write_scenario, tmp_path):
    out = tmp_path / "out"
    result = _run(["run", str(write_scenario(base_scenario)), "--out", str(out)])
    assert result.exit_code == 0, result.output
    with open(out / "trace.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "robot", "x", "y", "theta", "v", "omega", "mode"]
    assert float(rows[1][0]) == 0.0 and rows[1][1] == "r1"
    with open(out / "events.csv", newline="") as fh:
        events = list(csv.reader(fh))
    assert events[0] == ["t", "robot", "from", "to", "reason", "detail"]
    assert events[-1][2:5] == ["move_to_point", "at_goal", "goal_reached"]
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= {"hybridnav", "scenario", "scenario_sha256", "robots"}
    r1 = summary["robots"]["r1"]
    assert set(r1) >= {"reached_goal", "t_goal", "collided", "t_collision", "collision_with", "min_clearance",
                       "switches", "path_length", "final", "t_end", "stop_reason", "diagnostics"}
    assert r1["reached_goal"] is True and r1["stop_reason"] == "goal_reached"
    assert r1["switches"] == len(events) - 1
    # the last trace row is the goal state, and the run stopped there
    assert float(rows[-1][0]) == pytest.approx(r1["t_goal"])
    assert rows[-1][7] == "at_goal"
    # min clearance to the rock at (3, 3) r=0.5 along y=0: 3 - 0.5 - 0.2
    assert r1["min_clearance"] == pytest.approx(2.3, abs=1e-6)
    assert not list(out.glob(".*tmp"))


def test_every_thins_trace_but_not_metrics(base_scenario, write_scenario, tmp_path):
    file = write_scenario(base_scenario)
    _run(["run", str(file), "--out", str(tmp_path / "a")])
    _run(["run", str(file), "--out", str(tmp_path / "b"), "--every", "7"])
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert a["robots"] == b["robots"]
    na = len((tmp_path / "a" / "trace.csv").read_text().splitlines())
    nb = len((tmp_path / "b" / "trace.csv").read_text().splitlines())
    assert nb < na / 5
    last_a = (tmp_path / "a" / "trace.csv").read_text().splitlines()[-1]
    last_b = (tmp_path / "b" / "trace.csv").read_text().splitlines()[-1]
    assert last_a == last_b


def test_parquet(base_scenario, write_scenario, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    _run(["run", str(write_scenario(base_scenario)), "--out", str(tmp_path), "--format", "parquet"])
    table = pq.read_table(tmp_path / "trace.parquet")
    assert table.column_names == ["t", "robot", "x", "y", "theta", "v", "omega", "mode"]


def test_non_finite_state_exits_3_with_partial_outputs(base_scenario, write_scenario, tmp_path):
    base_scenario["robots"][0]["controller"] = {"type": "open_loop", "v": 1e308, "omega": 0.0}
    base_scenario["world"]["obstacles"] = []
    out = tmp_path / "out"
    result = _run(["run", str(write_scenario(base_scenario)), "--out", str(out)])
    assert result.exit_code == 3
    assert "t=" in result.output and "robot=r1" in result.output and "mode=open_loop" in result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failure"]["robot"] == "r1"
    assert summary["robots"]["r1"]["stop_reason"] == "numerical_failure"
    assert (out / "trace.csv").read_text().count("\n") > 1


def test_collision_detected_and_stop(base_scenario, write_scenario, tmp_path):
    base_scenario["world"]["obstacles"] = [{"segment": {"a": [2.5, -1.0], "b": [2.5, 1.0]}, "id": "wall"}]
    base_scenario["sim"]["on_collision"] = "stop"
    out = tmp_path / "out"
    assert _run(["run", str(write_scenario(base_scenario)), "--out", str(out)]).exit_code == 0
    r1 = json.loads((out / "summary.json").read_text())["robots"]["r1"]
    assert r1["collided"] is True and r1["collision_with"] == "wall"
    assert r1["stop_reason"] == "collision"
    assert r1["final"][0] < 2.5  # stopped at the wall, not tunnelled through


def test_plot(base_scenario, write_scenario, tmp_path):
    pytest.importorskip("matplotlib")
    _run(["run", str(write_scenario(base_scenario)), "--out", str(tmp_path)])
    result = _run(["plot", str(tmp_path)])
    assert result.exit_code == 0
    assert (tmp_path / "paths.png").stat().st_size > 1000


def test_plot_bad_dir(tmp_path):
    assert _run(["plot", str(tmp_path)]).exit_code == 2


def test_installed_command(base_scenario, write_scenario, tmp_path):
    exe = Path(sys.executable).parent / "hybridnav"
    if not exe.exists():
        pytest.skip("console script not installed")
    proc = subprocess.run([str(exe), "validate", str(write_scenario(base_scenario))], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def _wall_across_the_path(scenario):
    scenario["world"]["obstacles"] = [{"segment": {"a": [2.5, -1.0], "b": [2.5, 1.0]}, "id": "wall"}]
    return scenario


def test_summary_line_reports_a_collision_and_the_seed(base_scenario, write_scenario, tmp_path):
    """Driving through a wall (on_collision: continue) still reaches the goal: the line says
    COLLIDED first, and summary.json agrees with itself."""
    out = tmp_path / "out"
    result = _run(["run", str(write_scenario(_wall_across_the_path(base_scenario))), "--out", str(out),
                   "--seed", "3"])
    assert result.exit_code == 0
    line = next(line for line in result.output.splitlines() if line.startswith("r1"))
    assert line.startswith("r1 (seed 3): COLLIDED at t=") and "with wall" in line and "goal at t=" in line
    summary = json.loads((out / "summary.json").read_text())
    r1 = summary["robots"]["r1"]
    assert summary["seed"] == 3
    assert r1["collided"] is True and r1["min_clearance"] < 0 and r1["collision_with"] == "wall"
    assert 0 < r1["t_collision"] < r1["t_goal"]
    assert r1["reached_goal"] is True and r1["stop_reason"] == "goal_reached"
    assert f"COLLIDED at t={r1['t_collision']:.2f}s" in line


def test_summary_line_without_collision_says_nothing_of_it(base_scenario, write_scenario, tmp_path):
    result = _run(["run", str(write_scenario(base_scenario)), "--out", str(tmp_path / "out")])
    line = next(line for line in result.output.splitlines() if line.startswith("r1"))
    assert line.startswith("r1 (seed 0): goal at t=") and "COLLIDED" not in line


def test_sweep_report_counts_a_collided_run_as_no_success(base_scenario, tmp_path):
    from hybridnav.campaign import run_campaign, sweep_from_dict
    from hybridnav.campaign._report import summarize_store

    data = _wall_across_the_path(base_scenario)
    data["sweep"] = {"samples": 2, "vary": [{"path": "robots[0].controller.gains.K_v", "values": [1.5, 2.0]}]}
    store = tmp_path / "s.sqlite"
    run_campaign(sweep_from_dict(data), store, engine="serial", progress=False)
    summary = summarize_store(store)
    overall = summary.data["overall"]
    assert overall["success_rate"] == 0.0
    assert overall["reached_goal_rate"] == 1.0 and overall["collision_rate"] == 1.0
    header, row = [line for line in summary.text.splitlines() if "success" in line or "all runs" in line][:2]
    assert "reached goal" in header and "collided" in header
    assert row.split()[3:6] == ["0.0%", "100.0%", "100.0%"]
    assert "success: reached the goal without any contact" in summary.text


def test_runs_n_writes_every_run_with_a_run_column(base_scenario, write_scenario, tmp_path):
    file = str(write_scenario(base_scenario))
    one, three = tmp_path / "one", tmp_path / "three"
    assert _run(["run", file, "--out", str(one)]).exit_code == 0
    result = _run(["run", file, "--out", str(three), "--runs", "3"])
    assert result.exit_code == 0
    assert "r1 (3 runs, seed 0): goal reached in 3/3" in result.output
    with open(three / "trace.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "robot", "x", "y", "theta", "v", "omega", "mode", "run"]
    assert {r[8] for r in rows[1:]} == {"0", "1", "2"}
    with open(one / "trace.csv", newline="") as fh:
        single = list(csv.reader(fh))
    assert single[0] == rows[0][:8]
    assert [r[:8] for r in rows[1:] if r[8] == "0"] == single[1:]  # run 0 is the single run
    with open(three / "events.csv", newline="") as fh:
        events = list(csv.reader(fh))
    assert events[0] == ["t", "robot", "from", "to", "reason", "detail", "run"]
    summary = json.loads((three / "summary.json").read_text())
    assert [r["run"] for r in summary["runs"]] == [0, 1, 2]
    assert summary["robots"] == summary["runs"][0]["robots"]
    assert summary["robots"] == json.loads((one / "summary.json").read_text())["robots"]
    assert "runs" not in json.loads((one / "summary.json").read_text())


def test_runs_n_with_failed_runs_exits_3_with_every_run_written(base_scenario, write_scenario, tmp_path):
    base_scenario["robots"][0]["controller"] = {"type": "open_loop", "v": 1e308, "omega": 0.0}
    base_scenario["world"]["obstacles"] = []
    out = tmp_path / "out"
    result = _run(["run", str(write_scenario(base_scenario)), "--out", str(out), "--runs", "2"])
    assert result.exit_code == 3
    assert "robot=r1" in result.output and "run 0" in result.output
    summary = json.loads((out / "summary.json").read_text())
    assert [r["failure"]["robot"] for r in summary["runs"]] == ["r1", "r1"]
    assert summary["failure"]["robot"] == "r1"


def test_trace_numbers_formatted_once_per_distinct_value_read_as_repr():
    """A column that mostly repeats (a robot at rest) is formatted per distinct bit pattern:
    the text is each value's repr, -0.0, NaN and infinities included."""
    import numpy as np

    from hybridnav.io._writers import _number_texts

    rng = np.random.default_rng(0)
    special = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-300, 5e-324, 0.1 + 0.2])
    for column in (np.repeat(special, 40), rng.choice(special, 500), rng.random(300), np.arange(200.0),
                   np.repeat(rng.random(3), 100)[::-1]):
        assert _number_texts(np.ascontiguousarray(column)) == list(map(repr, column.tolist()))
    ints = np.repeat(np.arange(3), 50)
    assert _number_texts(ints) == list(map(repr, ints.tolist()))
