"""Bad scenario input: exit code 2 and a message naming the file, field path, rule and value."""

from __future__ import annotations

import math
import re

import pytest
from click.testing import CliRunner

from hybridnav import ScenarioError, load_scenario
from hybridnav.cli import cli
from hybridnav.scenario import scenario_from_dict


def _set(d, path, value):
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[int(k)] if k.isdigit() else d[k]
    last = keys[-1]
    if value is DELETE:
        del d[last]
    elif last.isdigit():
        d[int(last)] = value
    else:
        d[last] = value


DELETE = object()

# (change: path -> value, expected field path, expected message fragment)
BAD = [
    ("robots.0.raduis", 0.3, "robots[0].raduis", "unknown key 'raduis'; did you mean 'radius'?"),
    ("robots.0.radius", "big", "robots[0].radius", "got 'big'"),
    ("robots.0.radius", -0.2, "robots[0].radius", "greater than 0"),
    ("robots.0.radius", float("nan"), "robots[0].radius", "finite"),
    ("robots.0.start", [0.0, float("inf"), 0.0], "robots[0].start[1]", "finite"),
    ("sim.dt", -0.01, "sim.dt", "greater than 0"),
    ("sim.integrater", "rk4", "sim.integrater", "did you mean 'integrator'?"),
    ("sim.integrator", "rk5", "sim.integrator", "'euler', 'rk4' or 'exact'"),
    ("world.obstacles.0", {"polygon": {"points": [[0, 0], [1, 1], [2, 2]]}}, "world.obstacles[0].polygon.points", "area"),
    ("world.obstacles.0", {"polygon": {"points": [[0, 0], [2, 2], [2, 0], [0, 2]]}}, "world.obstacles[0].polygon.points", "intersect"),
    ("world.obstacles.0", {"circle": {"center": [0, 0], "radius": 1.0}}, "robots[0].start", "overlaps obstacle '0'"),
    ("world.obstacles.0", {"circle": {"center": [5, 0], "radius": 1.0}, "id": "wall"}, "robots[0].controller.goal", "inside obstacle 'wall'"),
    ("world.obstacles.0", {"circle": {"center": [5, 0], "radius": 1.0}, "polygon": {"points": [[0, 0], [1, 0], [0, 1]]}}, "world.obstacles[0]", "exactly one"),
    ("robots.0.controller.type", "move_to_pont", "robots[0].controller.type", "did you mean 'move_to_point'"),
    ("robots.0.controller.gains", {"K_v": -1}, "robots[0].controller.gains.K_v", "greater than 0"),
    ("robots.0.controller.gains", {"Kv": 1}, "robots[0].controller.gains.Kv", "did you mean 'K_v'?"),
    ("robots.0.controller.goal", [1.0], "robots[0].controller.goal", ""),
    ("robots.0.model", "tank", "robots[0].model", "'unicycle', 'diffdrive' or 'dynamic_unicycle'"),
    ("robots.0.model", "diffdrive", "robots[0].wheels", "needs 'wheels'"),
    ("robots.0.start", [0, 0, "90 degrees"], "robots[0].start[2]", "'90 deg'"),
    ("version", 2, "version", "1"),
    ("robots", [], "robots", "at least 1"),
    ("robots.0.controller", DELETE, "robots[0].controller", "required key is missing"),
]


@pytest.mark.parametrize("path,value,field,fragment", BAD, ids=[b[0] + "=" + repr(b[1])[:20] for b in BAD])
def test_bad_input_names_field_and_exits_2(base_scenario, write_scenario, path, value, field, fragment):
    _set(base_scenario, path, value)
    file = write_scenario(base_scenario)
    with pytest.raises(ScenarioError) as info:
        load_scenario(file)
    text = str(info.value)
    assert str(file) in text
    assert field in text
    assert fragment in text
    result = CliRunner().invoke(cli, ["validate", str(file)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert field in result.output


def test_duplicate_robot_names(base_scenario, write_scenario):
    base_scenario["robots"].append(dict(base_scenario["robots"][0], start=[0.0, 1.0, 0.0]))
    with pytest.raises(ScenarioError, match=re.escape("robots[1].name: robot names must be unique; 'r1' appears twice")):
        load_scenario(write_scenario(base_scenario))


def test_several_problems_reported_at_once(base_scenario, write_scenario):
    base_scenario["sim"]["dt"] = -1
    base_scenario["robots"][0]["radius"] = -1
    with pytest.raises(ScenarioError) as info:
        load_scenario(write_scenario(base_scenario))
    assert "2 problems" in str(info.value)
    assert "sim.dt" in str(info.value) and "robots[0].radius" in str(info.value)


@pytest.mark.parametrize("text,fragment", [
    ("", "is empty"),
    ("just a string", "must be a mapping"),
    ("version: 1\nname: [unclosed\n", "not valid YAML"),
    ("version: 1\nversion: 1\n", "duplicate key 'version'"),
])
def test_empty_or_non_yaml(write_scenario, text, fragment):
    file = write_scenario(text)
    with pytest.raises(ScenarioError, match=re.escape(fragment)):
        load_scenario(file)
    assert CliRunner().invoke(cli, ["validate", str(file)]).exit_code == 2


def test_binary_file(tmp_path):
    file = tmp_path / "bin.yaml"
    file.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_scenario(file)


def test_missing_file(tmp_path):
    result = CliRunner().invoke(cli, ["validate", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2
    assert "no such file" in result.output


def test_numbers_and_angles(write_scenario):
    file = write_scenario("""
version: 1
name: angles
robots:
  - name: r1
    start: [0, 0, 90 deg]
    controller: {type: move_to_point, goal: [1, 1], goal_radius: 5e-2}
sim: {dt: 1e-2, duration: 1}
""")
    scenario = load_scenario(file)
    assert scenario.spec.sim.dt == pytest.approx(0.01)
    assert scenario.controllers[0].goal_radius == pytest.approx(0.05)
    assert scenario.spec.robots[0].start[2] == pytest.approx(math.pi / 2)


def test_degrees_warning(base_scenario):
    base_scenario["robots"][0]["start"] = [0, 0, 90]
    scenario = scenario_from_dict(base_scenario)
    assert any("probably degrees" in m for _, m in scenario.warnings)


def test_defaults_filled(base_scenario):
    del base_scenario["robots"][0]["controller"]["gains"]
    scenario = scenario_from_dict(base_scenario)
    gains = scenario.controllers[0].gains
    assert (gains.K_v, gains.K_h) == (0.5, 4.0)
    assert scenario.spec.sim.integrator == "rk4"


def test_validate_ok(write_scenario, base_scenario):
    result = CliRunner().invoke(cli, ["validate", str(write_scenario(base_scenario))])
    assert result.exit_code == 0
    assert "ok:" in result.output


def test_period_must_be_multiple_of_dt(base_scenario):
    from hybridnav import simulate

    base_scenario["robots"][0]["controller"]["period"] = 0.015
    with pytest.raises(ScenarioError, match=re.escape("robots[0].controller.period")):
        simulate(scenario_from_dict(base_scenario))


def test_enclosed_goal_is_a_warning(write_scenario, base_scenario):
    base_scenario["world"]["obstacles"] = [
        {"segment": {"a": [4.0, -1.0], "b": [6.0, -1.0]}}, {"segment": {"a": [6.0, -1.0], "b": [6.0, 1.0]}},
        {"segment": {"a": [6.0, 1.0], "b": [4.0, 1.0]}}, {"segment": {"a": [4.0, 1.0], "b": [4.0, -1.0]}}]
    result = CliRunner().invoke(cli, ["validate", str(write_scenario(base_scenario))])
    assert result.exit_code == 0, result.output
    assert "robots[0].controller.goal" in result.output and "enclosed" in result.output
