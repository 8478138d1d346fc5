"""`hybridnav verify` end to end: verdict.json per docs/format.md#output-files, supervisor checks for formations."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner

import hybridnav
from hybridnav.cli import cli
from hybridnav.data import scenario_path


def test_formation_verdict_reports_the_supervisor(tmp_path):
    result = CliRunner().invoke(cli, ["verify", str(scenario_path("004-case-1")), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "verdict.json").read_text())
    sup = doc["supervisors"]["follower"]
    assert sup["controllable"] is True and sup["nonblocking"] is True and sup["forbidden_reachable"] is False
    assert sup["states"] > 0 and sup["transitions"] > 0
    # the follower is enclosed behind its open-loop leader, the leader's boxes moved by its table's speeds
    follower, leader = doc["robots"]["follower"], doc["robots"]["leader"]
    assert follower["safe"] is True and follower["min_clearance_lower_bound"] > 0
    assert follower["formation"]["band_entered_at"] is not None
    assert leader["safe"] is True and leader["min_clearance_lower_bound"] > 0
    # both bounds below the simulated clearance over the verified horizon (the two bounds themselves
    # are not ordered: the follower's reads its own enclosure of the leader, the leader's its boxes)
    trace = hybridnav.simulate(scenario_path("004-case-1"))
    within = np.asarray(trace.t) <= doc["horizon"] + 1e-9
    gap = trace.pose[0, trace.robot_index("follower"), within, :2] - trace.pose[0, trace.robot_index("leader"), within, :2]
    simulated = float(np.min(np.hypot(gap[:, 0], gap[:, 1]))) - 2 * 0.25
    assert max(leader["min_clearance_lower_bound"], follower["min_clearance_lower_bound"]) <= simulated + 1e-9
    assert leader["open_loop"]["speeds"] == "the open_loop table of 'leader'"
    assert leader["open_loop"]["robot_clearance_lower_bound"] == leader["min_clearance_lower_bound"]  # empty world
    assert (tmp_path / "envelope.csv").exists()


def test_fail_on_unsafe_exits_4_when_not_proven(tmp_path):
    """004-case-1 with its leader started in a box of 2 cm: the follower's enclosure stops at 0.5 s."""
    import yaml

    doc = yaml.safe_load(scenario_path("004-case-1").read_text())
    doc["verify"] = {"horizon": 1.0, "initial_box": {"leader": {"x": 0.02, "y": 0.02, "theta": 0.02}}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(cli, ["verify", str(path), "--out", str(tmp_path / "out"), "--fail-on", "unsafe"])
    assert result.exit_code == 4, result.output


def test_nothing_verifiable_exits_2(tmp_path):
    """docs/format.md: ``verify`` exits 2 only when nothing in the scenario can be verified."""
    import yaml

    doc = {"version": 1, "name": "open-loop", "robots": [{"name": "r1", "model": "unicycle", "start": [0, 0, 0],
                                                          "controller": {"type": "open_loop", "v": 0.4, "omega": 0.2}}]}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(cli, ["verify", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert "nothing in the scenario can be verified" in result.output and "open_loop" in result.output


def test_move_to_point_is_verified_end_to_end(tmp_path):
    """A Corke law through the CLI: a proved verdict and the envelope file."""
    import yaml

    doc = {"version": 1, "name": "mtp", "world": {"obstacles": [{"circle": {"center": [1.0, -1.0], "radius": 0.3}}]},
           "robots": [{"name": "r1", "model": "unicycle", "radius": 0.2, "start": [0, 0, 0.5],
                       "limits": {"v_max": 1.0, "omega_max": 2.0},
                       "controller": {"type": "move_to_point", "goal": [2.0, 1.0], "gains": {"K_v": 0.8, "K_h": 3.0}}}],
           "verify": {"horizon": 0.5, "initial_box": {"r1": {"x": 0.02, "y": 0.02, "theta": 0.01}}}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(cli, ["verify", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    verdict = json.loads((tmp_path / "out" / "verdict.json").read_text())["robots"]["r1"]
    assert verdict["safe"] is True and verdict["min_clearance_lower_bound"] > 0
    header = (tmp_path / "out" / "envelope.csv").read_text().splitlines()[0]
    assert header == "robot,t0,t1,x_lo,x_hi,y_lo,y_hi,theta_lo,theta_hi,modes"
