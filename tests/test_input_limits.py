"""Hostile and oversized input: every bound of docs/limits.md gives exit 2 naming the field and
the limit, quickly and with a short message; validate rejects everything run would."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner

from hybridnav import ScenarioError
from hybridnav.cli import cli
from hybridnav.scenario import scenario_from_dict
from hybridnav.limits import LIMITS, short_repr

BASE_TEXT = """\
version: 1
name: t
world:
  obstacles:
    - circle: {center: [3.0, 3.0], radius: 0.5}
      id: rock
robots:
  - name: r1
    radius: 0.2
    start: [0.0, 0.0, 0.0]
    controller: {type: move_to_point, goal: [5.0, 0.0]}
sim: {dt: 0.01, duration: 1.0}
"""

#: a message naming the problem fits on a screen, whatever the input
MAX_MESSAGE_CHARS = 2000
#: Bounds that must be checked without building the huge input: a hang (not a speed) guard.
HANG_GUARD = pytest.mark.timeout(120)


def _invoke(*args: str) -> Any:
    return CliRunner().invoke(cli, list(args))


def _validate_text(tmp_path: Path, text: str) -> Any:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return _invoke("validate", str(path))


def _base() -> dict[str, Any]:
    return yaml.safe_load(BASE_TEXT)


def _assert_bad_input(result: Any, *fragments: str) -> None:
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "internal error" not in result.output
    assert len(result.output) < MAX_MESSAGE_CHARS
    for fragment in fragments:
        assert fragment in result.output, result.output


def _bomb(levels: int) -> str:
    lines = ['x-bomb:', '  a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"  a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]")
    return "\n".join(lines) + "\n" + BASE_TEXT.replace("name: t", f"name: t\ndescription: *a{levels}")


# ------------------------------------------------------------------------------------ YAML level
YAML_CASES = [
    ("deep nesting", BASE_TEXT.replace("name: t", "name: t\ndescription: " + "[" * 2000 + "]" * 2000),
     ("nest",)),
    ("deep mappings", BASE_TEXT.replace("name: t", "name: t\ndescription: " + "{a: " * 600 + "1" + "}" * 600),
     ("nest",)),
    ("nesting just over the limit", BASE_TEXT.replace("name: t", "name: t\ndescription: " + "[" * 65 + "]" * 65),
     ("nested more than 64 levels", "yaml_depth", LIMITS["yaml_depth"].env)),
    ("sequence key", BASE_TEXT.replace("name: t", "name: t\n? [1, 2]\n: 3"), ("line 3", "a key must be text, not a sequence")),
    ("mapping key", BASE_TEXT.replace("name: t", "name: t\n? {a: 1}\n: 3"), ("a key must be text, not a mapping",)),
    ("number key", BASE_TEXT.replace("sim: {dt: 0.01", "sim: {1: 0.01"), ("a key must be text; got 1",)),
    ("alias bomb", _bomb(8), ("yaml_nodes", LIMITS["yaml_nodes"].env)),
    ("recursive alias", BASE_TEXT.replace("name: t", "name: t\ndescription: &a [*a]"), ("recursive",)),
    ("python tag", BASE_TEXT.replace("name: t", "name: !!python/object/apply:os.system ['echo PWNED']"),
     ("could not determine a constructor",)),
    ("raw NUL", BASE_TEXT.replace("name: t", "name: t\x00"), ("not valid YAML",)),
    ("huge number", BASE_TEXT.replace("radius: 0.2", "radius: 1e400"), ("robots[0].radius", "finite")),
    ("NUL escape in a name", BASE_TEXT.replace("name: r1", 'name: "r\\0x"'), ("robots[0].name", "control characters")),
    ("escape character in an id", BASE_TEXT.replace("id: rock", 'id: "ro\\eck"'),
     ("world.obstacles[0].id", "control characters")),
    ("bell in the scenario name", BASE_TEXT.replace("name: t", 'name: "t\\a"'), ("name", "control characters")),
    ("control character in the description", BASE_TEXT.replace("name: t", 'name: t\ndescription: "a\\x1bb"'),
     ("description", "control characters")),
    ("obstacle centre 9.2e18", BASE_TEXT.replace("[3.0, 3.0]", "[9.2e18, 0.0]"),
     ("world.obstacles[0].circle.center[0]", "coordinate", LIMITS["coordinate"].env)),
    ("goal 1e308", BASE_TEXT.replace("goal: [5.0, 0.0]", "goal: [1e308, 1e308]"),
     ("robots[0].controller.goal[0]", "coordinate")),
]


@HANG_GUARD
@pytest.mark.parametrize("text,fragments", [c[1:] for c in YAML_CASES], ids=[c[0] for c in YAML_CASES])
def test_hostile_yaml_is_bad_input(tmp_path, text, fragments):
    result = _validate_text(tmp_path, text)
    _assert_bad_input(result, "s.yaml", *fragments)
    assert "PWNED" not in result.output


def test_a_tab_and_line_breaks_in_a_description_are_fine(tmp_path):
    result = _validate_text(tmp_path, BASE_TEXT.replace("name: t", 'name: t\ndescription: "two\\tcolumns\\nand lines"'))
    assert result.exit_code == 0, result.output


def test_an_endless_file_is_read_up_to_the_byte_limit():
    result = _invoke("validate", "/dev/zero")
    _assert_bad_input(result, "/dev/zero", "larger than", LIMITS["file_bytes"].env)


def test_a_file_over_the_byte_limit(tmp_path, monkeypatch):
    monkeypatch.setenv(LIMITS["file_bytes"].env, "100")
    _assert_bad_input(_validate_text(tmp_path, BASE_TEXT), "larger than 100 bytes")


# ------------------------------------------------------------------------------- element counts
def _with(change) -> dict[str, Any]:
    data = _base()
    change(data)
    return data


COUNT_CASES = [
    ("count 30000", lambda d: d["robots"][0].update(count=30000), "robots", "robots = 2000"),
    ("count 1000000", lambda d: d["robots"][0].update(count=1_000_000), "robots", "robots = 2000"),
    ("count 3e6 written as a float", lambda d: d["robots"][0].update(count=3e6), "robots", "robots = 2000"),
    ("200000 circles", lambda d: d["world"].update(obstacles=[
        {"circle": {"center": [10 + i * 1e-3, 10.0], "radius": 1e-4}} for i in range(200_000)]),
     "world.obstacles", "obstacles = 10000"),
    ("polygon of 5000 points", lambda d: d["world"]["obstacles"].append({"polygon": {"points": [
        [20 + i, 20 + (i % 2)] for i in range(5000)]}}), "world.obstacles[1].polygon.points", "polygon_points"),
    ("5000 rays", lambda d: d["robots"][0].update(sensors=[{"range_ring": {
        "rays": [[0, 0, 0.001 * i] for i in range(5000)], "max_range": 1.0}}]),
     "robots[0].sensors[0].range_ring.rays", "rays = 1000"),
    ("zeno_switches 1e9", lambda d: d["sim"].update(zeno_switches=10**9), "sim", "zeno_switches = 10000"),
    ("max_jumps_per_instant 1e9", lambda d: d["sim"].update(max_jumps_per_instant=10**9), "sim", "jumps_per_instant"),
    ("5e7 steps", lambda d: d["sim"].update(duration=5e5), "sim", "robot_steps"),
    ("steps times robots", lambda d: (d["sim"].update(duration=500.0), d["robots"][0].update(
        count=200, start_box={"x": 50, "y": 50})), "sim.duration", "robot_steps"),
]


@HANG_GUARD
@pytest.mark.parametrize("change,field,fragment", [c[1:] for c in COUNT_CASES], ids=[c[0] for c in COUNT_CASES])
def test_counts_above_their_limit_name_field_and_limit(change, field, fragment):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_with(change), source="big.yaml")
    message = str(info.value)
    assert f"{field}: " in message and fragment in message and "HYBRIDNAV_LIMIT_" in message, message
    assert len(message) < MAX_MESSAGE_CHARS


def test_a_limit_is_raised_with_its_environment_variable(monkeypatch):
    data = _with(lambda d: d["robots"][0].update(count=3, start_box={"x": 5.0, "y": 5.0}))
    monkeypatch.setenv(LIMITS["robots"].env, "2")
    with pytest.raises(ScenarioError, match="robots = 2 "):
        scenario_from_dict(copy.deepcopy(data))
    monkeypatch.setenv(LIMITS["robots"].env, "3")
    assert len(scenario_from_dict(data).robot_names) == 3


def test_a_bad_limit_variable_is_bad_input(tmp_path, monkeypatch):
    monkeypatch.setenv(LIMITS["robots"].env, "lots")
    _assert_bad_input(_validate_text(tmp_path, BASE_TEXT), LIMITS["robots"].env, "whole number")


@HANG_GUARD
def test_names_are_checked_for_uniqueness_in_linear_time():
    data = _with(lambda d: d["robots"][0].update(count=2000, start_box={"x": 500.0, "y": 500.0}))
    data["sim"]["duration"] = 0.01
    scenario_from_dict(data)


def test_messages_stay_short_for_huge_values():
    data = _with(lambda d: d["robots"][0].update(name="a," * 200_000))
    data["robots"][0]["controller"]["gains"] = {"K_v": list(range(100_000))}
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    assert len(str(info.value)) < MAX_MESSAGE_CHARS
    assert "robots[0].name" in str(info.value)


def test_short_repr_never_builds_the_whole_repr():
    shared: list[Any] = ["x"] * 10
    for _ in range(30):  # 10**30 leaves if expanded
        shared = [shared] * 10
    text = short_repr(shared)
    assert len(text) <= 80 and text.startswith("[[")


# ----------------------------------------------------------------- flood fill within the limits
@HANG_GUARD
def test_a_far_goal_is_checked_on_a_coarser_grid(tmp_path):
    result = _validate_text(tmp_path, BASE_TEXT.replace("goal: [5.0, 0.0]", "goal: [300.0, 300.0]"))
    assert result.exit_code == 0, result.output
    assert "coarser grid" in result.output


def test_a_world_too_large_for_the_flood_fill_is_not_checked(tmp_path):
    result = _validate_text(tmp_path, BASE_TEXT.replace("goal: [5.0, 0.0]", "goal: [9000000.0, 9000000.0]"))
    assert result.exit_code == 0, result.output
    assert "was not checked" in result.output and "flood_fill_cells" in result.output


# --------------------------------------------------- what run rejects, validate rejects first
DVZ = {"type": "path_following_dvz", "path": {"line": [0.0, 1.0, 0.0]}, "speed": 1.0}

RUN_REJECTS = [
    ("period not a multiple of dt", lambda d: d["robots"][0]["controller"].update(period=0.015),
     "robots[0].controller.period", "whole multiple of sim.dt"),
    ("exact integrator with the dynamic model", lambda d: (d["robots"][0].update(model="dynamic_unicycle"),
                                                            d["sim"].update(integrator="exact")),
     "sim.integrator", "'exact' needs a kinematic model"),
    ("gtg_ao_fw without its sensor", lambda d: d["robots"][0].update(
        controller={"type": "gtg_ao_fw", "goal": [5.0, 0.0]}, sensors=[{"range_ring": {"preset": "belt32"}}]),
     "robots[0].controller.sensor", "'khepera3'"),
    ("DVZ without its sensor", lambda d: d["robots"][0].update(
        controller=DVZ, sensors=[{"range_ring": {"preset": "khepera3", "name": "front"}}]),
     "robots[0].controller.sensor", "'belt32'"),
    ("DVZ reading a ring of the wrong layout", lambda d: d["robots"][0].update(
        controller={**DVZ, "sensor": "khepera3"}, sensors=[{"range_ring": {"preset": "khepera3"}}]),
     "robots[0].controller.sensor", "evenly spaced"),
    ("formation follower without its sonar", lambda d: d["robots"].append({
        "name": "f", "radius": 0.2, "start": [-2.0, -2.0, 0.0], "sensors": [{"range_ring": {"preset": "belt32"}}],
        "controller": {"type": "formation_follower", "leader": "r1", "distance": 1.0, "bearing": "135 deg"}}),
     "robots[1].controller.sensor", "pioneer_sonar6"),
]


@pytest.mark.parametrize("change,field,fragment", [c[1:] for c in RUN_REJECTS], ids=[c[0] for c in RUN_REJECTS])
def test_validate_rejects_what_run_would(tmp_path, change, field, fragment):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_with(change)))
    result = _invoke("validate", str(path))
    _assert_bad_input(result, f"{path}: {field}: ", fragment)


# ------------------------------------------------------------------------------------ warnings
def _validate_data(tmp_path: Path, data: dict[str, Any]) -> Any:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return _invoke("validate", str(path))


def test_warns_when_copies_start_overlapping_each_other(tmp_path):
    result = _validate_data(tmp_path, _with(lambda d: d["robots"][0].update(count=200, start_box={"x": 0.5, "y": 0.5})))
    assert result.exit_code == 0, result.output
    assert "robots[0].start_box: copies may start overlapping each other" in result.output


def test_no_warning_for_copies_spread_widely(tmp_path):
    data = _with(lambda d: d["robots"][0].update(count=3, start_box={"x": 40.0, "y": 40.0}))
    data["world"]["obstacles"][0]["circle"]["center"] = [300.0, 300.0]
    result = _validate_data(tmp_path, data)
    assert result.exit_code == 0 and "overlapping" not in result.output, result.output


def test_warns_when_a_start_box_reaches_an_obstacle(tmp_path):
    result = _validate_data(tmp_path, _with(lambda d: d["robots"][0].update(count=2, start_box={"x": 3.0, "y": 3.0})))
    assert "robots[0].start_box: copies drawn from start_box may start overlapping obstacle 'rock'" in result.output


def test_warns_when_two_entries_start_overlapping(tmp_path):
    data = _base()
    data["robots"].append({**copy.deepcopy(data["robots"][0]), "name": "r2", "start": [0.3, 0.0, 0.0]})
    result = _validate_data(tmp_path, data)
    assert "robots[1].start: may start overlapping robots[0] ('r1')" in result.output


def test_warns_when_start_box_has_no_effect(tmp_path):
    result = _validate_data(tmp_path, _with(lambda d: d["robots"][0].update(start_box={"x": 1.0})))
    assert result.exit_code == 0
    assert "robots[0].start_box: has no effect with count: 1" in result.output


def test_every_limit_is_documented_with_its_default_and_variable():
    text = (Path(__file__).resolve().parents[1] / "docs" / "limits.md").read_text()
    for entry in LIMITS.values():
        row = f"| `{entry.name}` | {entry.default:,} | `{entry.env}` |".replace(",", " ")
        assert row in text, row
    assert "docs/limits.md" in (Path(__file__).resolve().parents[1] / "README.md").read_text()


@pytest.mark.parametrize("libyaml", [True, False], ids=["libyaml", "pure-python"])
@pytest.mark.parametrize("text,fragment", [
    ("a: " + "[" * 65 + "]" * 65, "nested more than 64 levels"),
    ("a: " + "[" * 5000 + "]" * 5000, "nest"),
    (_bomb(8), "yaml_nodes"),
    ("a: &r [*r]", "recursive"),
    ("? [1, 2]\n: 3", "a key must be text"),
    ("1: one", "a key must be text; got 1"),
    ("a: 1\na: 2", "duplicate key 'a'"),
], ids=["depth", "very deep", "bomb", "recursive", "sequence key", "number key", "duplicate"])
def test_both_yaml_parsers_apply_the_bounds(monkeypatch, libyaml, text, fragment):
    from hybridnav.scenario import _yaml

    if libyaml and _yaml._CParser is None:
        pytest.skip("LibYAML is not installed")
    if not libyaml:
        monkeypatch.setattr(_yaml, "_CParser", None)
    with pytest.raises(_yaml.YamlProblem, match=None) as info:
        _yaml.load_yaml_text(text)
    assert fragment in str(info.value)


@pytest.mark.parametrize("libyaml", [True, False], ids=["libyaml", "pure-python"])
def test_both_yaml_parsers_read_numbers_alike(monkeypatch, libyaml):
    from hybridnav.scenario import _yaml

    if not libyaml:
        monkeypatch.setattr(_yaml, "_CParser", None)
    assert _yaml.load_yaml_text("a: 1e-3\nb: [1, 2.5, .inf]\nc: yes\nd: 0x10") == {
        "a": 1e-3, "b": [1, 2.5, float("inf")], "c": True, "d": 16}
