"""A verdict in bounded time: ``verify.cpu_budget`` / ``--cpu-budget`` stop the enclosure with a
null verdict naming the time it reached; the sampled trajectories of a ring-reading controller run
by ``hybridnav.simulate`` (one batch) agree with the verifier's own ``solve_ivp`` sampler."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from hybridnav.cli import cli
from hybridnav.data import scenario_path
from hybridnav.scenario import load_scenario, scenario_from_dict
from hybridnav.verify import verify_scenario

#: a Corke law that verifies in about a second without a budget (tests/verify/test_verify_cli.py)
MOVE_TO_POINT = {
    "version": 1, "name": "mtp",
    "world": {"obstacles": [{"circle": {"center": [1.0, -1.0], "radius": 0.3}}]},
    "robots": [{"name": "r1", "model": "unicycle", "radius": 0.2, "start": [0, 0, 0.5],
                "limits": {"v_max": 1.0, "omega_max": 2.0},
                "controller": {"type": "move_to_point", "goal": [2.0, 1.0], "gains": {"K_v": 0.8, "K_h": 3.0}}}],
    "verify": {"horizon": 0.5, "initial_box": {"r1": {"x": 0.02, "y": 0.02, "theta": 0.01}}},
}


def _budget_reason(reason: str) -> float:
    match = re.search(r"budget exhausted at t=([0-9.e+-]+): ([0-9.e+-]+) s CPU spent, the enclosure covers "
                      r"\[0, ([0-9.e+-]+)\] s of 0.5 s", reason)
    assert match, reason
    return float(match.group(1))


def test_the_scenario_budget_stops_the_enclosure_with_a_null_verdict():
    doc = dict(MOVE_TO_POINT, verify=dict(MOVE_TO_POINT["verify"], cpu_budget=1e-6))
    verdict = verify_scenario(scenario_from_dict(doc))["r1"]
    assert verdict.safe is None and verdict.min_clearance_lower_bound is None
    assert _budget_reason(verdict.reason) < 0.5
    assert verdict.envelope is not None and not verdict.envelope.complete
    # a budget large enough changes nothing
    doc["verify"]["cpu_budget"] = 1e4
    assert verify_scenario(scenario_from_dict(doc))["r1"].safe is True


def test_the_cli_budget_overrides_the_scenario(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(dict(MOVE_TO_POINT, verify=dict(MOVE_TO_POINT["verify"], cpu_budget=1e4))))
    result = CliRunner().invoke(cli, ["verify", str(path), "--out", str(tmp_path / "out"), "--cpu-budget", "1e-6"])
    assert result.exit_code == 0, result.output
    robot = json.loads((tmp_path / "out" / "verdict.json").read_text())["robots"]["r1"]
    assert robot["safe"] is None
    _budget_reason(robot["reason"])
    assert not (tmp_path / "out" / "envelope.csv").exists()  # the enclosure is incomplete


@pytest.mark.parametrize("value", [0, -1, "many"])
def test_a_bad_budget_is_a_clear_error(tmp_path, value):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(dict(MOVE_TO_POINT, verify=dict(MOVE_TO_POINT["verify"], cpu_budget=value))))
    result = CliRunner().invoke(cli, ["verify", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert "verify.cpu_budget" in result.output and "Traceback" not in result.output
    result = CliRunner().invoke(cli, ["verify", str(scenario_path("002-follow-line")), "--out", str(tmp_path / "o2"),
                                      "--cpu-budget", "0"])
    assert result.exit_code == 2 and "--cpu-budget" in result.output


def _compare_samplers(offsets: np.ndarray, horizon: float) -> None:
    """002-navigation from its start plus ``offsets (M, 3)``: the clearances of the simulator's
    runs (RK4, dt = 2 ms, every step) and of ``solve_ivp`` on the verifier's system (every 5 ms)
    agree within the distance the body moves (at most v0 = 0.1 m/s) in 5 ms, twice."""
    from hybridnav.scenario import build_group, build_world
    from hybridnav.verify._automaton import definition_system
    from hybridnav.verify._ranges import controller_ranges
    from hybridnav.verify._scenario import _hints, simulator_sampler
    from hybridnav.verify._simulate import simulate_hybrid
    from hybridnav.verify._verdict import _sample_clearance

    scenario = load_scenario(scenario_path("002-navigation"))
    world = build_world(scenario.spec.world)
    robot = scenario.spec.robots[0]
    group = build_group(robot, scenario.controllers[0], world, scenario.robot_names)
    poses = np.asarray(robot.start, float) + offsets
    loop = definition_system(group.controller.definition, group.controller.params, poses.min(axis=0),
                             poses.max(axis=0), model=robot.model, model_params=group.model.params,
                             hints=_hints(group), ranges=controller_ranges(group.controller, world))
    clearance, reached, failed = simulator_sampler(scenario, 0, horizon)(poses)
    assert not failed.any() and not reached.any()
    times = np.linspace(0.0, horizon, int(round(horizon * 200)) + 1)
    radius = float(group.model.radius)
    for pose, c in zip(poses, clearance):
        traj = simulate_hybrid(loop.system, loop.lift(pose[None], {})[0], horizon)
        assert abs(_sample_clearance(traj, world, radius, times) - c) < 2 * 0.005 * 0.1, pose


def test_simulator_samples_agree_with_the_solve_ivp_sampler():
    """Go-to-goal from two starts over 0.5 s."""
    _compare_samplers(np.array([[0.0, 0.0, 0.0], [0.01, -0.01, 0.02]]), 0.5)


@pytest.mark.slow
def test_simulator_samples_agree_with_the_solve_ivp_sampler_through_blended():
    """41 starts in the 5 mm / 5 mm / 5 mrad box over 2.5 s: go-to-goal and the switch into
    blended (from about 1.85 s)."""
    rng = np.random.default_rng(2)
    corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
    unit = np.concatenate([np.zeros((1, 3)), corners, rng.uniform(-1, 1, (32, 3))])
    _compare_samplers(unit * 0.005, 2.5)


def test_a_gtg_verdict_in_its_budget_samples_with_the_simulator():
    """002-navigation (over 1 s) with a budget spent at once: null naming t = 0, and the one
    sampled trajectory of its point start is the simulator's run over the horizon (RK4, dt = 2 ms)."""
    import hybridnav

    data = load_scenario(scenario_path("002-navigation")).spec.model_dump(mode="python")
    data["verify"] = {"horizon": 1.0, "cpu_budget": 1e-6}
    verdict = next(iter(verify_scenario(scenario_from_dict(data)).values()))
    assert verdict.safe is None and verdict.reason.startswith("enclosure incomplete: budget exhausted at t=0:")
    assert verdict.details["samples"] == 1
    data["sim"].update({"dt": 0.002, "duration": 1.0, "stop": "duration"})
    trace = hybridnav.simulate(scenario_from_dict(data))
    assert verdict.sample_min_clearance == next(iter(trace.metrics[0].values()))["min_clearance"]


def test_the_default_budget_and_unbounded():
    from hybridnav.scenario._schema import DEFAULT_CPU_BUDGET

    assert scenario_from_dict(MOVE_TO_POINT).spec.verify.cpu_budget == DEFAULT_CPU_BUDGET == 600.0
    doc = dict(MOVE_TO_POINT, verify=dict(MOVE_TO_POINT["verify"], cpu_budget=None))
    assert scenario_from_dict(doc).spec.verify.cpu_budget is None
