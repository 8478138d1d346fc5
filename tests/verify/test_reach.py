"""Hybrid reachability of whole systems: soundness against sampled trajectories, verdicts, outputs."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybridnav.controllers.point import MoveToPointParams, move_to_point_input
from hybridnav.laws import lower
from hybridnav.verify import (
    Box,
    Mode,
    Transition,
    VerifiableSystem,
    envelope_violations,
    reach,
    reactive_limit_cycle_system,
    verdict_document,
    verify_reactive,
    verify_system,
    write_envelope_csv,
)
from hybridnav.xp import numpy_namespace as nxp

GOAL = (10.0, 0.0)
OBSTACLE = (5.0, 0.3, 0.5)


def _scene(d_detect: float = 1.0, goal_radius: float | None = 0.3) -> VerifiableSystem:
    return reactive_limit_cycle_system(GOAL, [OBSTACLE], robot_radius=0.2, d_detect=d_detect,
                                       goal_radius=goal_radius)


@pytest.fixture(scope="module")
def through_the_switch():
    """docs/seed000_001.md §0.6 scene from (2, 0, 0) with d_detect = 1 m: attraction, then avoidance at ≈0.43 s."""
    system = _scene()
    box = Box.around([2.0, 0.0, 0.0], [0.05, 0.05, 0.02])
    return system, box, reach(system, box, 1.0, tol=1e-5)


def test_envelope_holds_sampled_trajectories_through_a_switch(through_the_switch) -> None:
    system, box, env = through_the_switch
    assert env.complete, env.reason
    assert env.modes_visited == ("attraction", "avoidance")
    assert "avoidance" in env.modes[-1] and "attraction" not in env.modes[-1]
    count, bad = envelope_violations(system, box, env, grid=3, random=6)
    assert count > 20 and not bad, bad[:3]


def test_switch_instant_is_bracketed(through_the_switch) -> None:
    """Every sampled trajectory switches while both modes are possible in the envelope."""
    from hybridnav.verify import simulate_hybrid

    system, box, env = through_the_switch
    both = np.array([("attraction" in m and "avoidance" in m) for m in env.modes])
    t_lo, t_hi = env.t0[both].min(), env.t1[both].max()
    for z0 in (box.lo, box.hi, box.center):
        traj = simulate_hybrid(system, z0, 1.0)
        (t_switch, src, dst, reason), = traj.events
        assert (src, reason) == ("attraction", "obstacle_blocking") and dst.startswith("avoidance:0:ccw")
        assert t_lo <= t_switch <= t_hi


def test_initial_jump_at_time_zero_is_enclosed() -> None:
    """With d_detect = inf the obstacle blocks from t = 0 (docs/seed000_001.md §0.7 reference run)."""
    system = _scene(d_detect=math.inf)
    box = Box.around([0.0, 0.0, 0.0], [0.03, 0.03, 0.01])
    env = reach(system, box, 0.8, tol=1e-5)
    assert env.complete, env.reason
    assert env.modes[0] == ("avoidance",)
    _, bad = envelope_violations(system, box, env, random=4)
    assert not bad, bad[:3]


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ox=st.floats(3.0, 5.0), oy=st.floats(-0.6, 0.6), ro=st.floats(0.3, 0.6),
       y0=st.floats(-0.3, 0.3), th0=st.floats(-0.3, 0.3), w=st.floats(0.005, 0.03),
       seed=st.integers(0, 1000))
def test_random_scenes_are_enclosed(ox, oy, ro, y0, th0, w, seed) -> None:
    system = reactive_limit_cycle_system(GOAL, [(ox, oy, ro)], robot_radius=0.2, d_detect=1.0,
                                         goal_radius=0.3)
    box = Box.around([1.0, y0, th0], [w, w, w / 2])
    env = reach(system, box, 1.2, tol=1e-5)
    assert env.n_steps > 0
    _, bad = envelope_violations(system, box, env, random=3, seed=seed)
    assert not bad, bad[:3]


def test_unsafe_scene_is_never_declared_safe() -> None:
    """A robot too wide for its margin clips the obstacle: safe must be False (or None)."""
    v = verify_reactive(GOAL, [(3.0, 0.0, 0.5)], Box.around([0.0, 0.0, 0.0], [0.02, 0.02, 0.01]), 3.0,
                        robot_radius=0.6, margin=-0.5, d_detect=0.2, tol=1e-5, samples=4)
    assert v.safe is False
    assert v.counterexample is not None and v.sample_min_clearance < 0
    assert v.min_clearance_lower_bound is None or v.min_clearance_lower_bound < 0


def test_safe_verdict_and_output_files(tmp_path, through_the_switch) -> None:
    v = verify_reactive(GOAL, [OBSTACLE], Box.around([2.0, 0.0, 0.0], [0.05, 0.05, 0.02]), 1.0,
                        robot_radius=0.2, d_detect=1.0, goal_radius=0.3, tol=1e-5, samples=2)
    assert v.safe is True
    assert 0 < v.min_clearance_lower_bound <= v.sample_min_clearance
    assert v.reaches_goal is False  # 1 s is too short to reach the target
    doc = verdict_document({"r1": v}, 1.0)
    text = json.dumps(doc, allow_nan=False)
    assert json.loads(text)["robots"]["r1"] == {
        "safe": True, "min_clearance_lower_bound": v.min_clearance_lower_bound,
        "reaches_goal": False, "modes_visited": ["attraction", "avoidance"], "reason": v.reason}
    assert doc["method"] == "hybrid bounding, interval Taylor order 5"
    path = tmp_path / "envelope.csv"
    write_envelope_csv(path, "r1", v.envelope)
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["robot", "t0", "t1", "x_lo", "x_hi", "y_lo", "y_hi", "theta_lo", "theta_hi", "modes"]
    assert len(rows) == v.envelope.n_steps + 1
    assert rows[1][0] == "r1" and float(rows[1][1]) == 0.0
    assert rows[-1][-1] == "avoidance" and float(rows[-1][2]) == pytest.approx(1.0)
    assert all(float(r[3]) <= float(r[4]) for r in rows[1:])


def test_reaching_the_goal_is_proved() -> None:
    """Attraction only, close to the target: every trajectory enters at_goal."""
    v = verify_reactive((1.0, 0.0), [], Box.around([0.0, 0.0, 0.0], [0.02, 0.02, 0.02]), 6.0,
                        robot_radius=0.2, goal_radius=0.1, tol=1e-5)
    assert v.reaches_goal is True and v.safe is True
    assert v.envelope.goal_time is not None and v.envelope.goal_time < 6.0
    assert v.envelope.modes[-1] == ("at_goal",)


def test_plugged_in_move_to_point_law() -> None:
    """Any xp-written law can be verified: docs/seed002.md §2.2 move-to-point, one mode."""
    def field(z, p, xp):
        params = MoveToPointParams(p["gx"], p["gy"], p["r"], p["K_v"], p["K_h"])
        v, w = lower(move_to_point_input, xp)(z, (), None, params)
        return v * xp.cos(z[2]), v * xp.sin(z[2]), w

    def reached(z, p, xp):
        return p["r"] - xp.sqrt((z[0] - p["gx"]) ** 2 + (z[1] - p["gy"]) ** 2)

    system = VerifiableSystem(("x", "y", "theta"),
                              (Mode("move_to_point", field), Mode("at_goal", lambda z, p, xp: (0.0, 0.0, 0.0))),
                              (Transition("move_to_point", "at_goal", reached, "goal_reached"),),
                              "move_to_point", {"gx": 2.0, "gy": 1.0, "K_v": 0.5, "K_h": 4.0, "r": 0.05},
                              goal_mode="at_goal")
    box = Box.around([0.0, 0.0, 0.3], [0.02, 0.02, 0.02])
    env = reach(system, box, 1.5, strategy="taylor", tol=1e-5)
    assert env.complete, env.reason
    _, bad = envelope_violations(system, box, env, random=4)
    assert not bad, bad[:3]
    v = verify_system(system, box, 1.5, strategy="taylor", tol=1e-5, samples=2)
    assert v.safe is True and v.min_clearance_lower_bound == math.inf
    assert v.reaches_goal is False  # K_v = 0.5 needs longer than 1.5 s


def test_system_and_option_validation() -> None:
    m = Mode("a", lambda z, p, xp: (0.0,))
    with pytest.raises(ValueError, match="unknown mode 'b'"):
        VerifiableSystem(("x",), (m,), (Transition("a", "b", None, "r"),), "a")
    with pytest.raises(ValueError, match="invariant exit"):
        VerifiableSystem(("x",), (m, Mode("b", m.field)), (Transition("a", "b", None, "r"),), "a")
    with pytest.raises(ValueError, match="initial_mode"):
        VerifiableSystem(("x",), (m,), (), "c")
    system = VerifiableSystem(("x",), (m,), (), "a", {"k": 1.0})
    box = Box(np.array([0.0]), np.array([1.0]))
    with pytest.raises(ValueError, match="unknown parameters"):
        reach(system, box, 1.0, params={"q": (0, 1)})
    with pytest.raises(ValueError, match="strategy"):
        reach(system, box, 1.0, strategy="euler")
    with pytest.raises(ValueError, match="coordinates"):
        reach(system, Box(np.zeros(2), np.ones(2)), 1.0)
    with pytest.raises(ValueError, match="lo <= hi"):
        Box(np.array([1.0]), np.array([0.0]))
    with pytest.raises(ValueError, match="crossing_step"):
        VerifiableSystem(("x",), (m,), (), "a", crossing_step=0.0)
    with pytest.raises(ValueError, match="crossing_step"):
        reach(system, box, 1.0, crossing_step=-1.0)


@pytest.mark.parametrize("own, given, expected", [(None, None, 0.005), (0.002, None, 0.002), (0.002, 0.004, 0.004)])
def test_crossing_steps_are_the_systems_unless_given(own, given, expected) -> None:
    """x' = 1 from [0, 0.1] jumps to b at x = 0.5: while both modes are possible the steps are at
    most the crossing step given to reach, else the system's, else CROSSING_STEP."""
    a = Mode("a", lambda z, p, xp: (1.0,))
    b = Mode("b", lambda z, p, xp: (1.0,))
    system = VerifiableSystem(("x",), (a, b), (Transition("a", "b", lambda z, p, xp: z[0] - 0.5, "r"),), "a",
                              crossing_step=own)
    env = reach(system, Box(np.array([0.0]), np.array([0.1])), 1.0, crossing_step=given)
    both = np.array([set(labels) == {"a", "b"} for labels in env.modes])
    assert env.complete and both.any()
    steps = (env.t1 - env.t0)[both]
    assert np.max(steps) <= expected * (1 + 1e-9) and np.max(steps) > 0.5 * expected


def test_sampler_semantics_match_the_simulator_rules() -> None:
    """The sampler's jumps follow the transition margins (CW when the obstacle is right)."""
    from hybridnav.verify import simulate_hybrid

    system = reactive_limit_cycle_system(GOAL, [(5.0, -0.3, 0.5)], robot_radius=0.2, d_detect=1.0)
    traj = simulate_hybrid(system, [2.0, 0.0, 0.0], 2.0)
    assert [e[2] for e in traj.events] == ["avoidance:0:cw"]
    z = traj.states(np.array([2.0]))[0]
    assert np.all(np.isfinite(z))
    assert traj.modes_at(np.array([0.1, 1.9])) == ["attraction", "avoidance:0:cw"]
    # the sampler's states agree with a plain solve_ivp of the centre law before the switch
    from scipy.integrate import solve_ivp

    from hybridnav.controllers import limit_cycle as lc

    def f(t, s):
        return lc.unicycle_field(*s, *lc.attraction_input(*s, *GOAL, 0.5, 0.15, nxp), nxp)

    ref = solve_ivp(f, (0, 0.3), [2.0, 0.0, 0.0], rtol=1e-11, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(traj.states(np.array([0.3]))[0], ref, atol=1e-8)


def test_speed_saturation_modes_are_enclosed() -> None:
    """|v| <= v_max as extra attraction modes (the bundled seed-000 scene has v_max = 0.6)."""
    system = reactive_limit_cycle_system(GOAL, [OBSTACLE], robot_radius=0.2, d_detect=1.0,
                                         goal_radius=0.005, v_max=0.6)
    box = Box.around([2.5, 0.0, 0.0], [0.03, 0.03, 0.03])
    env = reach(system, box, 2.0, tol=1e-5)
    assert env.complete, env.reason
    assert env.modes_visited == ("attraction", "avoidance")
    _, bad = envelope_violations(system, box, env, random=4)
    assert not bad, bad[:3]


def _scenario_dict(controller: dict, limits: dict | None = None) -> dict:
    robot = {"name": "r1", "model": "unicycle", "radius": 0.2, "start": [2.0, 0.0, 0.0],
             "controller": controller}
    if limits:
        robot["limits"] = limits
    return {"version": 1, "name": "verify-test",
            "world": {"obstacles": [{"circle": {"center": [5.0, 0.3], "radius": 0.5}, "id": "rock"}]},
            "robots": [robot], "sim": {"dt": 0.01, "duration": 10.0},
            "verify": {"horizon": 1.0, "initial_box": {"r1": {"x": 0.03, "y": 0.03, "theta": 0.01}},
                       "max_splits": 1}}


def test_verify_scenario_to_dir_writes_the_contract_files(tmp_path) -> None:
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario_to_dir

    sc = scenario_from_dict(_scenario_dict({"type": "reactive_limit_cycle", "goal": [10.0, 0.0],
                                            "goal_radius": 0.3, "d_detect": 1.0}, {"v_max": 0.6}))
    doc = verify_scenario_to_dir(sc, tmp_path / "out")
    r1 = doc["robots"]["r1"]
    assert r1["safe"] is True and r1["min_clearance_lower_bound"] > 0
    assert r1["reaches_goal"] is False
    assert json.loads((tmp_path / "out" / "verdict.json").read_text()) == doc
    rows = list(csv.reader((tmp_path / "out" / "envelope.csv").open()))
    assert rows[0][:3] == ["robot", "t0", "t1"] and rows[1][0] == "r1"
    assert float(rows[-1][2]) == pytest.approx(1.0)


def test_unsupported_controllers_get_a_reason(tmp_path) -> None:
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario_to_dir

    sc = scenario_from_dict(_scenario_dict({"type": "open_loop", "v": 0.4, "omega": 0.2}))
    doc = verify_scenario_to_dir(sc, tmp_path)
    assert doc["robots"]["r1"] == {"safe": None, "min_clearance_lower_bound": None,
                                   "reaches_goal": None, "modes_visited": [],
                                   "reason": "not supported: controller open_loop"}
    assert not (tmp_path / "envelope.csv").exists()


def test_top_level_verify_is_callable() -> None:
    """docs/format.md#python-api: ``hybridnav.verify(scenario)``, also after ``import hybridnav.verify``."""
    import hybridnav
    import hybridnav.verify
    from hybridnav.scenario import scenario_from_dict

    sc = scenario_from_dict(_scenario_dict({"type": "reactive_limit_cycle", "goal": [10.0, 0.0]}))
    verdicts = hybridnav.verify(sc)
    assert set(verdicts) == {"r1"} and verdicts["r1"].safe is True


def test_entry_set_spreads_by_the_rate_difference_only() -> None:
    """A jump from ``(x', y') = (1, 0)`` to ``(1, 1)`` at ``x = 1``: ``x`` moves the same in both
    modes, so from a point start it stays a point through the crossing (the time-parametrised
    crossing: the entry spreads by ``|f_b - f_a| h``, not by ``|f_b| h``), while ``y`` takes
    every value the unknown entry time allows."""
    def one(z, p, xp):
        return 1.0 + 0.0 * z[0]

    system = VerifiableSystem(
        ("x", "y"),
        (Mode("a", lambda z, p, xp: (one(z, p, xp), 0.0 * z[1])),
         Mode("b", lambda z, p, xp: (one(z, p, xp), one(z, p, xp)))),
        (Transition("a", "b", lambda z, p, xp: z[0] - 1.0, "x_passed"),),
        "a")
    box = Box(np.array([0.9, 0.0]), np.array([0.9, 0.0]))
    env = reach(system, box, 0.2, tol=1e-5)
    assert env.complete, env.reason
    assert env.modes[-1] == ("b",)
    assert env.end_hi[-1, 0] - env.end_lo[-1, 0] < 1e-9  # the a-priori box of the entry is h = 5 ms wide
    assert env.end_lo[-1, 0] <= 1.1 <= env.end_hi[-1, 0]
    assert env.end_lo[-1, 1] <= 0.1 <= env.end_hi[-1, 1]
    _, bad = envelope_violations(system, box, env, grid=2, random=0)
    assert not bad, bad[:3]


def test_a_margin_of_minus_infinity_never_fires() -> None:
    """A guard that is ``-inf`` on a box (the definition's "nearest allowed obstacle" with none
    allowed) is never taken; before, the non-finite bound counted as unknown and the jump was
    paved everywhere."""
    system = VerifiableSystem(
        ("x", "y"),
        (Mode("a", lambda z, p, xp: (1.0 + 0.0 * z[0], 0.0 * z[1])),
         Mode("b", lambda z, p, xp: (0.0 * z[0], 1.0 + 0.0 * z[1]))),
        (Transition("a", "b", lambda z, p, xp: -(math.inf + 0.0 * z[0]), "none_allowed"),),
        "a")
    env = reach(system, Box(np.array([0.0, 0.0]), np.array([0.01, 0.01])), 0.5, tol=1e-5)
    assert env.complete, env.reason
    assert env.modes_visited == ("a",) and env.diagnostics["crossings"] == 0


def test_a_chattering_stop_names_the_guards_the_margins_and_the_sets() -> None:
    """Two modes that send each other back at ``x = 1`` (one jump resets ``y``): the jumps go on
    within one step, and the reason names the guards crossed, the reset guard that may hold with
    its margin, the sets' widths, what ``describe`` reads there and the pose widths' growth."""
    system = VerifiableSystem(
        ("x", "y"),
        (Mode("a", lambda z, p, xp: (1.0 + 0.0 * z[0], 0.0 * z[1])),
         Mode("b", lambda z, p, xp: (-1.0 + 0.0 * z[0], 0.0 * z[1]))),
        (Transition("a", "b", lambda z, p, xp: z[0] - 1.0, "x_passed"),
         Transition("b", "a", lambda z, p, xp: 1.0 - z[0], "x_back", reset=lambda z, p, xp: (z[0], 0.0 * z[1]))),
        "a", describe=lambda lo, hi: f"probe over x in [{lo[0]:.3f}, {hi[0]:.3f}]")
    env = reach(system, Box(np.array([0.9, 0.2]), np.array([0.9, 0.21])), 0.5, tol=1e-5)
    assert not env.complete
    reason = env.reason
    assert "chattering is not enclosed" in reason, reason
    assert "the guards crossed: x_passed (a -> b)" in reason and "x_back (b -> a)" in reason, reason
    margin = reason.split("x_back (b -> a), margin in [")[1].split("]")[0]
    lo, hi = (float(v) for v in margin.split(","))
    assert lo <= 0.0 < hi  # the guard may hold and may not on the entry sets
    assert "the sets' widths: x " in reason and "y 0.01; at t=" in reason, reason
    assert "probe over x in [" in reason and "the enclosure's widths at t=" in reason, reason


def test_an_enclosure_that_loses_the_heading_stops_with_that_reason() -> None:
    """A heading turning at an uncertain rate in [0, 10] rad/s: once its enclosure is wider than a
    full turn (at t = 2 pi / 10) the analysis stops, incomplete, and says so; the steps before are
    kept (every width up to there below a full turn but the last)."""
    system = VerifiableSystem(("x", "y", "theta"),
                              (Mode("spin", lambda z, p, xp: (0.0 * z[0], 0.0 * z[1], p["w"] + 0.0 * z[2])),),
                              (), "spin", parameters={"w": 5.0})
    env = reach(system, Box(np.zeros(3), np.zeros(3)), 1.0, params={"w": (0.0, 10.0)})
    assert not env.complete and "the heading's enclosure is wider than a full turn" in env.reason, env.reason
    widths = env.hi[:, 2] - env.lo[:, 2]
    assert widths[-1] > 2 * np.pi and np.all(widths[:-1] <= 2 * np.pi)
    assert 2 * np.pi / 10 <= env.t1[-1] < 1.0
