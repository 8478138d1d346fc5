"""``hybridnav verify --export``: the closed-loop automaton as JANI (read back with momba) and as
SpaceEx XML, with every written expression evaluated against the symbolic one."""

from __future__ import annotations

import json
import math
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hybridnav.automaton import closed_loop_automaton, to_jani, to_spaceex
from hybridnav.automaton._jani import dumps, jani_expression
from hybridnav.automaton._spaceex import pieces
from hybridnav.cli import cli
from hybridnav.errors import ScenarioError
from hybridnav.laws.symbolic import evaluate, symbolic_xp, var
from hybridnav.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
EXPORTED = ["000-reactive-limit-cycle", "001-tracking-hard", "001-tracking-regularized", "002-move-to-point",
            "002-follow-line", "002-follow-circle"]
SX = "{http://www-verimag.imag.fr/xml-namespaces/sspaceex}"


#: Types with no bundled scenario that exports (move_to_pose's has rate limits), as mappings.
MAPPINGS = {
    "move-to-pose": {
        "version": 1, "name": "move-to-pose",
        "robots": [{"name": "robot", "model": "unicycle", "start": [0.0, 0.0, 0.0], "limits": {"omega_max": 2.0},
                    "controller": {"type": "move_to_pose", "goal": [2.0, 1.5, 0.5]}}],
    },
    "open-loop": {
        "version": 1, "name": "open-loop",
        "robots": [{"name": "robot", "model": "dynamic_unicycle", "start": [0.0, 0.0, 0.0],
                    "controller": {"type": "open_loop", "v": [[0.0, 0.3], [0.5, -0.2]], "omega": 0.4}}],
    },
}
EXPORTED += list(MAPPINGS)


def _automaton(name: str, index: int = 0):
    source = MAPPINGS.get(name, SCENARIOS / f"{name}.yaml")
    return closed_loop_automaton(load_scenario(source), index)


def _env(automaton, rng, n=300):
    ranges = {"x": (-1.0, 11.0), "y": (-2.0, 2.0), "theta": (-4.0, 4.0), "t": (0.0, 2.0)}
    env = {}
    for v in automaton.variables:
        lo, hi = ranges.get(v.name, (-1.0, 1.0))
        env[v.name] = rng.uniform(lo, hi, n)
    for name in ("obstacle",):
        if name in env:
            env[name] = rng.choice([-1.0, 0.0], n)
    if "direction" in env:
        env["direction"] = rng.choice([-1.0, 1.0], n)
    return env


# ------------------------------------------------------------------ a JANI expression evaluator
_JANI_BINARY = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.true_divide, "pow": np.power,
                "min": np.minimum, "max": np.maximum, "<": np.less, "≤": np.less_equal, ">": np.greater,
                "≥": np.greater_equal, "=": np.equal, "≠": np.not_equal, "∧": np.logical_and, "∨": np.logical_or,
                "log": lambda a, b: np.log(a) / np.log(b)}
_JANI_UNARY = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "atan": np.arctan, "abs": np.abs, "floor": np.floor,
               "¬": np.logical_not}


def jani_eval(e, env):
    if isinstance(e, (bool, int, float)):
        return e
    if isinstance(e, str):
        return env[e]
    op = e["op"]
    if op in _JANI_BINARY:
        return _JANI_BINARY[op](jani_eval(e["left"], env), jani_eval(e["right"], env))
    if op in _JANI_UNARY:
        return _JANI_UNARY[op](jani_eval(e["exp"], env))
    if op == "ite":
        return np.where(jani_eval(e["if"], env), jani_eval(e["then"], env), jani_eval(e["else"], env))
    raise AssertionError(f"unexpected JANI operator {op}")


def test_jani_encodings_evaluate_as_the_expressions():
    rng = np.random.default_rng(0)
    a, b = var("a"), var("b")
    env = {"a": rng.uniform(-9, 9, 2000), "b": rng.uniform(-9, 9, 2000)}
    env["b"][:20] = 0.0  # atan2 on the axis
    for e in (symbolic_xp.atan2(a, b), symbolic_xp.wrap_angle(a), symbolic_xp.tanh(0.3 * a), symbolic_xp.sqrt(a * a),
              symbolic_xp.exp(0.1 * b), symbolic_xp.sinc(b), symbolic_xp.clip(a, -1.0, 2.0), abs(b),
              symbolic_xp.log(a * a + 1.0)):
        with np.errstate(all="ignore"):
            np.testing.assert_allclose(jani_eval(jani_expression(e), env), evaluate(e, env), rtol=1e-9, atol=1e-9,
                                       err_msg=str(e))


@pytest.mark.parametrize("name", EXPORTED)
def test_jani_flows_guards_and_resets_evaluate_as_the_definition(name):
    automaton = _automaton(name)
    model = to_jani(automaton)
    env = _env(automaton, np.random.default_rng(1))
    jani_locations = {loc["name"]: loc for loc in model["automata"][0]["locations"]}
    for loc in automaton.locations:
        flow = _flow_terms(jani_locations[loc.name]["time-progress"]["exp"])
        assert set(flow) == set(loc.flow)
        for var_name, expression in loc.flow.items():
            with np.errstate(all="ignore"):
                np.testing.assert_allclose(np.broadcast_to(jani_eval(flow[var_name], env), (300,)),
                                           np.broadcast_to(evaluate(expression, env), (300,)), rtol=1e-9, atol=1e-9,
                                           err_msg=f"{name}: der({var_name}) in {loc.name}")
    for edge, jani_edge in zip(automaton.edges, model["automata"][0]["edges"]):
        with np.errstate(all="ignore"):
            np.testing.assert_array_equal(jani_eval(jani_edge["guard"]["exp"], env), evaluate(edge.guard, env))
        for assignment in jani_edge["destinations"][0].get("assignments", []):
            with np.errstate(all="ignore"):
                np.testing.assert_allclose(jani_eval(assignment["value"], env),
                                           evaluate(edge.assignments[assignment["ref"]], env), rtol=1e-9, atol=1e-9)


def _flow_terms(e):
    if isinstance(e, dict) and e.get("op") == "∧":
        return {**_flow_terms(e["left"]), **_flow_terms(e["right"])}
    if isinstance(e, dict) and e.get("op") == "=" and isinstance(e["left"], dict) and e["left"].get("op") == "der":
        return {e["left"]["var"]: e["right"]}
    return {}


@pytest.mark.parametrize("name", EXPORTED)
def test_jani_round_trips_through_momba(name):
    momba_jani = pytest.importorskip("momba.jani")
    automaton = _automaton(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an unknown field would be a warning
        network = momba_jani.load_model(dumps(to_jani(automaton)))
    assert network.ctx.model_type.name == "HA"
    (jani_automaton,) = network.ctx.automata
    assert {loc.name for loc in jani_automaton.locations} == {loc.name for loc in automaton.locations}
    assert [loc.name for loc in jani_automaton.initial_locations] == [automaton.initial_location]
    assert len(jani_automaton.edges) == len(automaton.edges)
    assert ({(e.location.name, e.destinations[0].location.name) for e in jani_automaton.edges}
            == {(e.source, e.target) for e in automaton.edges})
    declared = {d.identifier: type(d.typ).__name__ for d in network.ctx.global_scope.variable_declarations}
    assert declared == {v.name: "ContinuousType" if v.kind == "continuous" else "RealType"
                        for v in automaton.variables}
    assert network.initial_restriction is not None
    assert ("collision" in network.ctx.properties) == bool(automaton.unsafe)


def test_reactive_automaton_structure():
    automaton = _automaton("000-reactive-limit-cycle")
    assert [loc.name for loc in automaton.locations] == ["attraction", "avoidance", "at_goal"]
    assert {(e.source, e.target, e.reason) for e in automaton.edges} == {
        ("attraction", "at_goal", "goal_reached"), ("avoidance", "at_goal", "goal_reached"),
        ("avoidance", "attraction", "obstacle_cleared"), ("attraction", "avoidance", "obstacle_blocking")}
    assert automaton.variable("obstacle").kind == "discrete" and automaton.variable("x").kind == "continuous"
    blocking = next(e for e in automaton.edges if e.reason == "obstacle_blocking")
    assert set(blocking.assignments) == {"obstacle", "direction"}
    assert automaton.initial_bounds["x"] == (-0.05, 0.05)
    assert automaton.initial_values["obstacle"].value == -1.0
    at_goal = automaton.locations[2]
    assert all(f.op == "const" and f.value == 0.0 for f in at_goal.flow.values())
    (rock,) = automaton.unsafe
    assert rock.obstacle == "rock" and rock.exact
    # v_max = 0.6 saturates the attraction speed: far from the goal the flow's speed is 0.6
    env = {"x": np.array([0.0]), "y": np.array([0.0]), "theta": np.array([0.0]), "obstacle": np.array([-1.0]),
           "direction": np.array([0.0])}
    assert np.asarray(evaluate(automaton.locations[0].flow["x"], env)).item() == pytest.approx(0.6)


@pytest.mark.parametrize("name", EXPORTED)
def test_spaceex_pieces_cover_each_location_exactly(name):
    """At every random state the pieces whose conditions hold give the location's flow."""
    automaton = _automaton(name)
    env = _env(automaton, np.random.default_rng(2), n=200)
    continuous = set(automaton.continuous)
    for loc in automaton.locations:
        names = list(loc.flow)
        split = pieces(tuple(loc.flow[n] for n in names), continuous, what=loc.name)
        expected = [np.broadcast_to(evaluate(loc.flow[n], env), (200,)) for n in names]
        covered = np.zeros(200, bool)
        for piece in split:
            holds = np.ones(200, bool)
            for c in piece.conditions:
                holds &= np.broadcast_to(evaluate(c, env), (200,))
            covered |= holds
            for n, value, want in zip(names, piece.values, expected):
                got = np.broadcast_to(evaluate(value, env), (200,))
                np.testing.assert_allclose(got[holds], want[holds], rtol=1e-9, atol=1e-9, err_msg=f"{loc.name} {n}")
        assert covered.all()


def test_spaceex_xml_and_cfg_structure():
    automaton = _automaton("000-reactive-limit-cycle")
    xml, cfg = to_spaceex(automaton)
    root = ET.fromstring(xml)
    assert root.tag == f"{SX}sspaceex"
    (component,) = root.findall(f"{SX}component")
    params = {p.get("name"): p.get("type") for p in component.findall(f"{SX}param")}
    assert {"x", "y", "theta", "obstacle", "direction"} <= set(params) and params["obstacle_blocking"] == "label"
    locations = component.findall(f"{SX}location")
    ids = {loc.get("id") for loc in locations}
    modes = {loc.get("name").rsplit("_", 1)[0] for loc in locations}
    assert modes == {"attraction", "avoidance", "at_goal"}
    for loc in locations:
        flow = loc.find(f"{SX}flow").text
        assert "x' ==" in flow and "theta' ==" in flow and "ite" not in flow and "min(" not in flow
        assert loc.find(f"{SX}invariant") is not None
    transitions = component.findall(f"{SX}transition")
    labels = {t.find(f"{SX}label").text for t in transitions}
    assert {"goal_reached", "obstacle_blocking", "obstacle_cleared"} <= labels
    for t in transitions:
        assert t.get("source") in ids and t.get("target") in ids and t.find(f"{SX}guard") is not None
    blocking = next(t for t in transitions if t.find(f"{SX}label").text == "obstacle_blocking")
    assert "obstacle' ==" in blocking.find(f"{SX}assignment").text
    settings = dict(line.split(" = ", 1) for line in cfg.splitlines() if " = " in line and not line.startswith("#"))
    assert settings["system"] == f'"{automaton.name}"'
    assert "x >= (-0.05) & x <= 0.05" in settings["initially"] and "obstacle == (-1.0)" in settings["initially"]
    assert "(x - 5.0)" in settings["forbidden"]


def test_cli_export_writes_models_and_refuses_what_it_cannot(tmp_path):
    runner = CliRunner()
    out = tmp_path / "jani"
    result = runner.invoke(cli, ["verify", str(SCENARIOS / "002-move-to-point.yaml"), "--export", "jani", "--out", str(out)])
    assert result.exit_code == 0, result.output
    model = json.loads((out / "robot.jani").read_text(encoding="utf-8"))
    assert model["type"] == "ha" and json.loads((out / "manifest.json").read_text())["files"]
    result = runner.invoke(cli, ["verify", str(SCENARIOS / "002-follow-line.yaml"), "--export", "spaceex", "--out",
                                 str(tmp_path / "sx")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "sx" / "robot.xml").is_file() and (tmp_path / "sx" / "robot.cfg").is_file()
    refused = runner.invoke(cli, ["verify", str(SCENARIOS / "002-navigation.yaml"), "--export", "jani", "--out",
                                  str(tmp_path / "nav")])
    assert refused.exit_code == 2
    # a definition whose laws read a range ring (measured numerically): refused, naming the stage
    assert "gtg_ao_fw" in refused.output and "robots[0].controller" in refused.output
    assert "range_ring" in refused.output
    assert "Traceback" not in refused.output and not (tmp_path / "nav" / "robot.jani").exists()
    both = runner.invoke(cli, ["verify", str(SCENARIOS / "002-move-to-point.yaml"), "--export", "jani",
                               "--fail-on", "unsafe", "--out", str(tmp_path / "x")])
    assert both.exit_code == 2


def test_uncertain_gains_become_parameters():
    scenario = load_scenario({
        "version": 1, "name": "point-gains",
        "robots": [{"name": "r1", "model": "diffdrive", "start": [0.0, 0.0, 0.0],
                    "wheels": {"radius": 0.021, "track": 0.0885, "speed_max": 14.95},
                    "controller": {"type": "move_to_point", "goal": [2.0, 1.0], "gains": {"K_v": 0.5}}}],
        "verify": {"initial_box": {"r1": {"x": 0.1, "y": 0.1, "theta": 0.05}}, "parameters": {"r1": {"K_v": [0.4, 0.6]}}},
    })
    automaton = closed_loop_automaton(scenario, 0)
    assert automaton.variable("K_v").role == "parameter" and automaton.initial_bounds["K_v"] == (0.4, 0.6)
    flow = automaton.locations[0].flow["x"]
    far = {"x": np.array([-50.0]), "y": np.array([1.0]), "theta": np.array([0.0]), "K_v": np.array([0.4])}
    near = dict(far, x=np.array([1.9]), y=np.array([1.0]))
    # wheel-speed saturation: far away the speed is R * w_max, whatever K_v
    assert np.asarray(evaluate(flow, far)).item() == pytest.approx(0.021 * 14.95)
    assert np.asarray(evaluate(flow, near)).item() == pytest.approx(0.4 * math.hypot(0.1, 0.0))


def test_waypoint_tracking_is_refused_with_the_reason():
    scenario = load_scenario({
        "version": 1, "name": "waypoints",
        "robots": [{"name": "robot", "model": "unicycle", "start": [0.0, 0.0, 0.0],
                    "controller": {"type": "tracking_limit_cycle", "speed": 0.5, "switching": "hard",
                                   "reference": {"waypoints": [[0.0, 0.0], [3.0, 0.0], [3.0, 3.0]]}}}],
    })
    with pytest.raises(ScenarioError, match="perception") as err:
        closed_loop_automaton(scenario, 0)
    assert err.value.path == "robots[0].controller"
