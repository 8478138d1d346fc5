"""``tracking_limit_cycle`` (seed 001) in the verifier: the interval ``sinc`` of its law, its
hints, and its envelope against the real simulator (``hybridnav.simulate``).

The soundness check is the one of ``test_soundness_simulate.py`` (dense starts from the initial
box, RK4 at ``dt = 2 ms``; every recorded pose inside the envelope step containing its time, up
to ``2 dt`` times the speed and turn-rate bounds, the switching delay of the simulator), on
scenes that cross into avoidance (hard and regularized) within the horizon.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from envelope_checks import assert_poses_inside, soundness_scenario, verify_and_simulate
from hybridnav.scenario import build_world, scenario_from_dict
from hybridnav.verify._interval import IVal
from hybridnav.verify._jet import Jet
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.verify._sinc import sinc_derivatives

DT = 0.002

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(60)


def _sinc_derivative(j: int, x: float) -> float:
    """``d^j/dx^j sin(x)/x = int_0^1 s^j cos(s x + j pi/2) ds`` by Gauss-Legendre (error < 1e-14)."""
    s = 0.5 * (_NODES + 1.0)
    return float(np.sum(0.5 * _WEIGHTS * s**j * np.cos(s * x + 0.5 * j * math.pi)))


def test_sinc_derivative_enclosures_contain_sampled_values() -> None:
    rng = np.random.default_rng(0)
    lo = rng.uniform(-3.3, 3.3, 120)
    hi = lo + rng.choice([0.0, 1e-9, 1e-4, 0.1, 1.0], 120)
    lo[:6], hi[:6] = [-1e-3, 0.0, 0.0, -0.5, -2.0, 3.0], [1e-3, 0.0, 0.2, 0.0, 2.0, 3.2]
    enc_lo, enc_hi = sinc_derivatives(lo, hi, 6)
    for b in range(lo.size):
        for x in np.linspace(lo[b], hi[b], 5):
            for j in range(7):
                v = _sinc_derivative(j, x)
                assert enc_lo[j, b] - 1e-14 <= v <= enc_hi[j, b] + 1e-14, (j, lo[b], hi[b], x)
    tight = (hi - lo == 1e-4)
    assert np.all((enc_hi - enc_lo)[:, tight] < 1e-4)


def test_interval_sinc_is_numpy_sinc_on_points_and_encloses_ranges() -> None:
    y = np.array([-0.9, -0.2, 0.0, 0.05, 0.7, 1.2, 1.6])
    out = ixp.sinc(IVal(y, y))
    assert np.all(out.lo <= np.sinc(y)) and np.all(np.sinc(y) <= out.hi)
    assert np.all(out.hi - out.lo < 1e-15)
    box = ixp.sinc(IVal(np.array([-0.3, 0.1, 1.1]), np.array([0.2, 0.4, 1.5])))
    for k, (a, b) in enumerate([(-0.3, 0.2), (0.1, 0.4), (1.1, 1.5)]):
        vals = np.sinc(np.linspace(a, b, 101))
        assert box.lo[k] <= vals.min() and vals.max() <= box.hi[k]


@pytest.mark.parametrize("a0", [0.0, 1e-3, 0.4, 2.5])
def test_taylor_series_sinc_matches_the_series_of_sin_over_x(a0: float) -> None:
    """Coefficients (with dual parts) of ``sinc(a(t))``: at ``a_0`` away from 0 they meet the
    Jet quotient ``sin(a)/a``; at 0 they equal the series of ``1 - a^2/6 + a^4/120``."""
    K = 5
    lo = np.zeros((K + 1, 1, 3))
    lo[0, 0, 0], lo[1, 0, 0], lo[2, 0, 0] = a0, 0.5, -0.3
    lo[0, 0, 1] = lo[1, 0, 2] = 1.0
    hi = lo.copy()
    hi[0, 0, 0] += 1e-7
    a = Jet(lo, hi)
    got = ixp.sinc(a / math.pi)
    if a0 > 0.1:
        ref = ixp.sin(a) / a
        assert np.all(np.maximum(got.lo, ref.lo) <= np.minimum(got.hi, ref.hi))
        assert np.max(got.hi - got.lo) <= np.max(ref.hi - ref.lo) + 1e-12
    else:
        poly = 1.0 - a * a / 6.0 + (a * a) * (a * a) / 120.0 - ((a * a) * (a * a)) * (a * a) / 5040.0
        # the neglected a^8/9! term is below 1e-5 for |a| <= 1, per coefficient at most 1e-4 here
        assert np.all(got.lo <= poly.hi + 1e-4) and np.all(poly.lo - 1e-4 <= got.hi)
        assert np.max(got.hi - got.lo) < 1e-5


def _loop(switching: str, feedforward: bool = False, start=(3.9, 0.1, 0.0)):
    from hybridnav.scenario._build import build_group
    from hybridnav.verify._automaton import definition_system
    from hybridnav.verify._scenario import _hints

    case = _tracking_case(switching, list(start), 1.0)
    case["controller"]["gains"]["heading_feedforward"] = feedforward
    case["obstacles"] = case["obstacles"] + [{"circle": {"center": [9.0, 0.5], "radius": 0.3}}]
    sc = scenario_from_dict(soundness_scenario(case, DT, name="tracking-soundness", radius=0.15))
    world = build_world(sc.spec.world)
    group = build_group(sc.spec.robots[0], sc.controllers[0], world, sc.robot_names)
    lo, hi = np.array(start) - 0.01, np.array(start) + 0.01
    hints = _hints(group)
    return definition_system(group.controller.definition, group.controller.params, lo, hi, hints=hints), hints, group


@pytest.mark.parametrize("switching", ["hard", "regularized"])
@pytest.mark.parametrize("feedforward", [False, True])
def test_tracking_automaton_locations_and_charts(switching: str, feedforward: bool) -> None:
    """Two obstacles: one avoidance location per obstacle (the chart with or without the heading
    feed-forward is checked against the definition's flow when the system is built)."""
    loop, _, _ = _loop(switching, feedforward)
    names = {m.name for m in loop.system.modes}
    assert {"avoidance:0:cw", "avoidance:1:ccw"} <= names
    assert ("go_to_goal:1:ccw" in names) == (switching == "regularized")
    assert loop.system.state_names == ("x", "y", "theta", "V_in")
    # V_in starts at V_TT over the box and is read as its invariant bound
    assert loop.lo[3] <= 0.5 * 2.0 * 0.1**2 <= loop.hi[3]
    if switching == "hard":  # the tracking after each avoidance, in that avoidance's chart object
        modes = {m.name: m for m in loop.system.modes}
        for k, side in ((0, "cw"), (1, "ccw")):
            after = modes[f"tracking:after:{k}:{side}"]
            assert after.chart is modes[f"avoidance:{k}:{side}"].chart is not None
            assert after.label == "tracking"
            edges = {(t.target, t.reason) for t in loop.system.transitions if t.source == f"avoidance:{k}:{side}"}
            assert (f"tracking:after:{k}:{side}", "obstacle_cleared") in edges
        assert modes["tracking:none"].chart is None


def test_tracking_memories_hold_every_reset_value() -> None:
    """Where a guard holds, the entering and re-entering resets give listed memories (states
    near each obstacle and at each virtual target)."""
    from hybridnav.laws import numpy_xp, lower

    loop, hints, group = _loop("regularized")
    definition, params = group.controller.definition, group.controller.params
    listed = {tuple(m) for m in hints.memories} | {(-1.0, 0.0, 0.0, 0.0, 0.0, 0.0)}
    rng = np.random.default_rng(1)
    for row in params.obstacles:
        for centre in (row[:2], row[5:7]):
            n = 400
            x = (centre[0] + rng.uniform(-1.0, 1.0, n), centre[1] + rng.uniform(-1.0, 1.0, n),
                 rng.uniform(-math.pi, math.pi, n))
            for memory in listed:
                z = tuple(np.full(n, v) for v in memory) + (np.full(n, 0.01),)
                for tr in definition.all_transitions:
                    if tr.reset is None:
                        continue
                    holds = np.asarray(lower(tr.margin, numpy_xp)(x, z, None, params)) >= 0.0
                    out = lower(tr.reset, numpy_xp)(x, z, None, params)
                    given = np.stack([np.broadcast_to(np.asarray(out[c], float), (n,)) for c in range(6)], axis=1)
                    assert {tuple(r) for r in given[np.broadcast_to(holds, (n,))].tolist()} <= listed, tr.reason


def test_go_to_goal_switch_to_turning_on_the_spot_is_two_pieces() -> None:
    """Regularized: go-to-goal's ``where(e <= delta_P, ...)`` is the piece
    ``go_to_goal:<i>:<dir>:at_target`` (``v = 0``, the turn on the spot), entered from the approach
    piece by an identity jump and left only by the definition's transitions; a split hint whose
    inside piece takes the approach branch is rejected."""
    import dataclasses

    from hybridnav.verify._automaton import definition_system
    from hybridnav.xp import numpy_namespace as nxp

    loop, hints, group = _loop("regularized")
    names = {m.name for m in loop.system.modes}
    assert {"go_to_goal:0:cw", "go_to_goal:0:cw:at_target", "go_to_goal:1:ccw:at_target"} <= names
    edges = {(t.source, t.target, t.reason) for t in loop.system.transitions}
    assert ("go_to_goal:0:cw", "go_to_goal:0:cw:at_target", "at_target") in edges
    assert {r for s, _, r in edges if s == "go_to_goal:0:cw:at_target"} == {"target_reached", "new_obstacle"}
    inside = loop.system.mode("go_to_goal:0:cw:at_target")
    outside = loop.system.mode("go_to_goal:0:cw")
    p = dict(loop.system.parameters)
    px, py = p["obstacles[0,5]"], p["obstacles[0,6]"]
    near = tuple(np.array([v]) for v in (px - 0.03, py + 0.01, 0.7, 0.05))  # e = 0.032 < delta_P
    far = tuple(np.array([v]) for v in (px - 0.3, py + 0.1, 0.3, 0.05))
    assert inside.chart is None and outside.chart is not None  # (the inside piece in (x, y, theta))
    rates = inside.field(near, p, nxp)
    assert float(np.ravel(rates[0])[0]) == 0.0 == float(np.ravel(rates[1])[0])  # stopped: v = 0
    assert float(np.ravel(rates[2])[0]) != 0.0  # turning on the spot
    assert float(inside.invariant(near, p, nxp)[0]) > 0.0 > float(outside.invariant(near, p, nxp)[0])
    assert float(outside.invariant(far, p, nxp)[0]) > 0.0 > float(inside.invariant(far, p, nxp)[0])
    split = hints.splits["go_to_goal"]
    lo, hi = np.array([3.89, 0.09, -0.01]), np.array([3.91, 0.11, 0.01])
    for wrong in (dataclasses.replace(split, inside=split.outside, outside=split.inside),
                  dataclasses.replace(split, inside=split.outside, outside=split.outside)):
        with pytest.raises(ValueError, match="split hint"):
            definition_system(group.controller.definition, group.controller.params, lo, hi,
                              hints=dataclasses.replace(hints, splits={"go_to_goal": wrong}))


@pytest.mark.parametrize("switching", ["hard", "regularized"])
def test_hard_switching_locations_take_no_bounding_pairs(switching: str) -> None:
    """Hard switching's locations (tracking before and after avoidance, avoidance) are stepped
    by the Lohner method only (``Hints.lohner_only``); the regularized ones keep the bounding
    method where it applies (its go-to-goal chart excepted, as before)."""
    loop, hints, _ = _loop(switching)
    by_label: dict[str, set[bool]] = {}
    for mode in loop.system.modes:
        by_label.setdefault(mode.display, set()).add(mode.bounding)
    if switching == "hard":
        assert hints.lohner_only == {"tracking", "avoidance"}
        assert by_label == {"tracking": {False}, "avoidance": {False}}
    else:
        assert not hints.lohner_only
        assert by_label["tracking"] == {True} and by_label["avoidance"] == {True}


def test_end_point_margin_hint_is_tight_across_the_atan2_cut() -> None:
    """A box straddling y = 0 left of the obstacle: the definition's margin spans [-pi, pi] on
    intervals, the hint's stays near its true value (about -2.35)."""
    loop, _, _ = _loop("regularized")
    p = {k: IVal(v) for k, v in loop.system.parameters.items()}
    w = (IVal(4.3, 4.31), IVal(-0.01, 0.01), IVal(0.0, 0.05), IVal(0.08, 0.1))
    edge = next(tr for tr in loop.system.transitions if tr.reason == "end_point_passed" and "0:cw" in tr.source)
    m = edge.guard(w, p, ixp)
    assert -2.37 < m.lo and m.hi < -2.33


def _tracking_case(switching: str, start: list[float], horizon: float, visits: tuple[str, ...] = ("avoidance",),
                   complete: bool = True) -> dict:
    return dict(visits=visits, complete=complete,
        controller={"type": "tracking_limit_cycle", "reference": {"line": [0.0, 1.0, 0.0]}, "speed": 0.5,
                    "switching": switching,
                    "gains": {"k1": 2.0, "k2": 2.0, "Kp": 8.0, "xi": 0.3, "epsilon": 0.3, "v_max": 0.5,
                              "K_theta": 2.0, "k_theta": 2.0, "delta_P": 0.05}},
        start=start, half=(0.01, 0.01, 0.005), horizon=horizon,
        obstacles=[{"circle": {"center": [5.0, 0.0], "radius": 0.4}}], bound=(0.5, 8.0))


CASES = {
    "hard": _tracking_case("hard", [3.9, 0.1, 0.0], 1.4),
    "regularized": _tracking_case("regularized", [3.9, 0.1, 0.0], 1.4),
    # on the limit cycle at once (polar angle 1.75 rad, 0.66 m from the obstacle), past the end
    # point (0.795 rad) at about 1.3 s: avoidance, then go-to-goal in its target-polar chart; the
    # enclosure may stop in the crossing (no a-priori enclosure of an entry set at 1.29 s): the
    # poses up to there are checked
    "regularized_go_to_goal": _tracking_case("regularized", [4.8823, 0.6494, 0.179], 2.0,
                                             ("avoidance", "go_to_goal"), complete=False),
    # hard, on the limit cycle (the scenario's reference run at 9.8 s): out of avoidance at about
    # 0.19 s, grazing R_s (back in at 0.68 s, out again at 0.84 s) and away: the tracking after the
    # exit in the avoidance's chart and the chattering sets enclosed in it
    "hard_exit": {**_tracking_case("hard", [4.5283, 0.5034, 0.8685], 1.1, ("avoidance", "tracking")),
                  "half": (0.002, 0.002, 0.001)},
    # the bundled hard scene from its point start over 11 s: into avoidance (8.64 s), out (9.99 s),
    # back in (10.48 s) and out again (10.64 s), each switch transversal (|r'| >= 0.02 m/s)
    "hard_scene_point": {**_tracking_case("hard", [0.0, 0.3, 0.0], 11.0, ("avoidance", "tracking")),
                         "half": (0.0, 0.0, 0.0)},
    # the same from +-2 mm / +-2 mm / +-1 mrad: the enclosure stops at about 10.83 s (wrap_angle,
    # the widths grown in the chains within a step), after both switches of the grazing stretch
    "hard_scene_box": {**_tracking_case("hard", [0.0, 0.3, 0.0], 11.0, ("avoidance", "tracking"), complete=False),
                       "half": (0.002, 0.002, 0.001), "reaches": 10.7},
}


def check_against_simulator(name: str, random: int, n_split: int) -> None:
    case = CASES[name]
    sc, verdict, trace = verify_and_simulate(case, DT, n_split, random, name="tracking-soundness", radius=0.15)
    env = verdict.envelope
    assert env is not None and (env.complete or not case["complete"]), (name, verdict.reason)
    assert set(case["visits"]) <= set(verdict.modes_visited), verdict.modes_visited
    assert all(set(case["visits"]) <= set(trace.mode_labels(r, 0)) for r in range(trace.pose.shape[0]))
    v_bound, w_bound = case["bound"]
    tol = np.array([2 * DT * v_bound, 2 * DT * v_bound, 2 * DT * w_bound]) + 1e-9
    pose = assert_poses_inside(name, trace, env, tol)
    assert env.t1[-1] >= case.get("reaches", 0.0), (name, env.t1[-1], verdict.reason)
    if not env.complete:
        assert verdict.safe is not True
        return
    assert verdict.safe is True, (name, verdict.reason)
    clearance, _ = build_world(sc.spec.world).disc_clearance(pose[..., :2].reshape(-1, 2), 0.15)
    assert np.min(clearance) >= verdict.min_clearance_lower_bound - 1e-9


@pytest.mark.parametrize("name", ["hard", "regularized"])
def test_simulated_tracking_poses_lie_in_the_envelope(name: str) -> None:
    check_against_simulator(name, random=4, n_split=1)


def test_simulated_hard_exit_poses_lie_in_the_envelope() -> None:
    """Through the hard exit and the grazing of the shared zero level ``D_RO = R_s``: complete,
    safe, every simulated pose inside."""
    check_against_simulator("hard_exit", random=4, n_split=1)


@pytest.mark.slow
def test_simulated_hard_exit_poses_lie_in_the_envelope_dense() -> None:
    """129 starts (the box split in 4 stops the enclosure earlier, at 0.92 s: more sets share
    the 32 per location, so more are merged into boxes)."""
    check_against_simulator("hard_exit", random=120, n_split=1)


def test_simulated_hard_scene_poses_lie_in_the_envelope() -> None:
    """The bundled hard scene from its point start through the exit, the re-entry and the
    second exit (11 s, Lohner steps in every location): complete, safe, every simulated pose
    inside."""
    check_against_simulator("hard_scene_point", random=0, n_split=1)


@pytest.mark.slow
def test_simulated_hard_scene_box_poses_lie_in_the_envelope_dense() -> None:
    """From a box of +-2 mm / +-2 mm / +-1 mrad around the scene's start, 129 starts: every pose
    inside the envelope up to where it stops (at least through the second exit, 10.7 s)."""
    check_against_simulator("hard_scene_box", random=120, n_split=1)


@pytest.mark.slow
def test_simulated_go_to_goal_poses_lie_in_the_envelope() -> None:
    """The crossing into go-to-goal's chart (the verdict's 41 sampled trajectories make it slow)."""
    check_against_simulator("regularized_go_to_goal", random=4, n_split=1)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hard", "regularized"])
def test_simulated_tracking_poses_lie_in_the_envelope_dense(name: str) -> None:
    check_against_simulator(name, random=120, n_split=4)


def test_parameter_tuple_is_reused_only_for_the_same_values() -> None:
    """The laws' named tuple is rebuilt from the flat mapping unless every value is the same
    object or an equal float (the sampled trajectories' case): a changed gain, an obstacle entry
    or an interval in place of a float gives a new tuple."""
    from hybridnav.robots import ModelParams
    from hybridnav.verify._automaton import _Parameters, flat_parameters

    _, _, group = _loop("regularized")
    parameters = _Parameters(group.controller.params, ModelParams(), [])
    nominal = flat_parameters(group.controller.params)
    first = parameters.controller(dict(nominal))
    assert parameters.controller(dict(nominal)) is first
    assert first.k1 == nominal["k1"] and first.obstacles[1, 0] == nominal["obstacles[1,0]"]
    changed = parameters.controller({**nominal, "obstacles[1,0]": 9.5})
    assert changed is not first and changed.obstacles[1, 0] == 9.5 and changed.k1 == first.k1
    gain = IVal(1.9, 2.1)
    uncertain = parameters.controller({**nominal, "k1": gain})
    assert uncertain.k1 is gain
    assert parameters.controller({**nominal, "k1": gain}) is uncertain
    assert parameters.controller(dict(nominal)).k1 == nominal["k1"]
