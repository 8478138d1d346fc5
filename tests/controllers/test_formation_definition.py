"""formation_follower as one definition: the supervisor's cycle tables, the sonar case law against
the discrete-event module's rule, the lowerings on real perceptions, the engine backends on the
bundled scenarios, and a wrong table lookup caught by the conformance check."""

from __future__ import annotations

import types

import numpy as np
import pytest

from hybridnav.controllers.formation import (
    FORMATION_FOLLOWER,
    sonar_case,
    supervisor_runtime,
    supervisor_tables,
)
from hybridnav.data import scenario_path
from hybridnav.des.formation import MODES
from hybridnav.des.formation import sonar_case as des_sonar_case
from hybridnav.laws import scalar_xp
from hybridnav.scenario import load_scenario
from hybridnav.sim import simulate
from hybridnav.testing import check_lowerings, example_parameters, example_perception


@pytest.mark.parametrize("automaton, search", [("synthesized", "circle"), ("reconstructed", "rotate")])
def test_cycle_table_is_the_runtime_cycle(automaton, search):
    """Every slot of a state the supervisor rests in holds what SupervisorRuntime.advance does."""
    rt = supervisor_runtime(automaton, np.radians(20.0), search)
    tables = supervisor_tables(automaton, np.radians(20.0), search)
    slots = np.array([s for s, text in enumerate(tables.texts) if text])  # cycles from the states it rests in
    assert slots.size % 14 == 0 and slots.size >= 14 * 5
    q, case, valid = slots // 16, (slots // 2) % 8, slots % 2
    after, _ = rt.advance(q, case, valid.astype(bool))
    np.testing.assert_array_equal(tables.cycle_next[slots], after)
    ref = rt.reference(after)
    np.testing.assert_array_equal(tables.state_mode[after], ref["mode_index"])
    np.testing.assert_array_equal(tables.state_offset[after], ref["bearing_offset_rad"])
    assert all(tables.texts[s].startswith(rt.state_labels[i] + " -") for s, i in zip(slots, q))
    assert not tables.cycle_next.flags.writeable
    assert FORMATION_FOLLOWER.mode_names == MODES


def test_sonar_case_law_is_the_des_rule_away_from_the_leader():
    """With the leader in sight but far from every ray, the law's case is sonar_case's, with
    case 1 for 'nothing detected'; with the leader out of range it is case 7 (or 6)."""
    rng = np.random.default_rng(3)
    n = 400
    p = example_parameters("formation_follower")
    x = np.zeros((n, 3))
    ranges = np.where(rng.random((n, 6)) < 0.4, rng.uniform(0.2, 1.5, (n, 6)), 5.0)
    for far, visible in ((3.0, True), (9.0, False)):
        leader = np.zeros((n, 7))
        leader[:, 0] = -far  # behind the front sonars
        y = FORMATION_FOLLOWER.perceived({"range_ring": ranges.T, "leader": leader.T, "time": 0.0})
        case, valid, nearest, sonar = sonar_case(x.T, y, p)
        expected = des_sonar_case(ranges, detect_range=p.detect_range, min_distance=p.sphere,
                                  leader_visible=np.full(n, visible))
        if visible:
            expected = np.where(expected == 7, 1, expected)
        np.testing.assert_array_equal(case, expected)
        np.testing.assert_array_equal(nearest, ranges.min(axis=1))
        np.testing.assert_array_equal(sonar, ranges.argmin(axis=1) + 1)
        assert (valid == 1.0).all()


def test_bad_readings_stop_the_follower_with_a_sonar_error():
    """A NaN reading is not valid; the supervisor's cycle then rests in q2: mode stopped,
    reason sonar_error."""
    p = example_parameters("formation_follower")
    ranges = np.full((1, 6), 5.0)
    ranges[0, 2] = np.nan
    leader = np.array([[-1.0, 0.5, 0.0, 0.3, 0.0, 0.0, 0.0]])
    z = np.array([[0.0, 0.0, float(p.initial_state), 0.0, 1.0, 0.0]])
    x = np.zeros((1, 3))
    y = FORMATION_FOLLOWER.perceived({"range_ring": ranges.T, "leader": leader.T, "time": 0.0})
    margins = {tr.reason: float(np.asarray(tr.margin(x.T, z.T, y, p))[0]) for tr in FORMATION_FOLLOWER.all_transitions}
    assert margins["sonar_error"] > 0 and margins["obstacle_in_sphere"] < 0
    check_lowerings(FORMATION_FOLLOWER, p, x, z, ranges=ranges, leader=leader, namespaces=[scalar_xp])


def test_guards_hold_only_at_sample_instants():
    p = example_parameters("formation_follower")
    x = np.zeros((4, 3))
    z = np.tile([0.0, 0.0, float(p.initial_state), 0.0, 1.0, 0.0], (4, 1))
    seen = example_perception("formation_follower", x)
    times = np.array([0.0, p.period * 7, p.period * 7.5, p.period * 3 + 1e-3])
    error = next(tr for tr in FORMATION_FOLLOWER.all_transitions if tr.reason == "sonar_error")
    for t, live in zip(times, (True, True, False, False)):
        ranges = seen["ranges"].copy()
        ranges[:, 0] = np.nan
        y = FORMATION_FOLLOWER.perceived({"range_ring": ranges.T, "leader": seen["leader"].T, "time": t})
        assert (error.margin(x.T, z.T, y, p) > 0).all() == live


def test_a_wrong_table_lookup_is_caught():
    """check_lowerings fails when the scalar namespace reads the next entry of a table."""
    def next_entry(table, index):
        return table[min(int(index) + 1, len(table) - 1)]

    wrong = types.SimpleNamespace(**{**vars(scalar_xp), "take": next_entry, "name": "wrong-take"})
    p = example_parameters("formation_follower")
    x = np.column_stack([np.linspace(-1, 1, 16), np.zeros(16), np.zeros(16)])
    z = np.tile([0.1, 0.0, float(p.initial_state), 0.0, 1.0, 0.0], (16, 1))
    with pytest.raises(AssertionError, match="differs"):
        check_lowerings(FORMATION_FOLLOWER, p, x, z, **example_perception("formation_follower", x), namespaces=[wrong])


@pytest.mark.parametrize("name, duration", [("004-case-1", 4.0), ("004-obstacle", 13.5)])
def test_backends_agree_on_bundled_scenarios(name, duration):
    """numpy and scalar backends give the same events and poses (robots that interact run the
    NumPy engine on both)."""
    scenario = load_scenario(scenario_path(name))
    a = simulate(scenario, backend="numpy", duration=duration)
    b = simulate(scenario, backend="scalar", duration=duration)
    assert [(e.t, e.robot, e.reason, e.detail) for e in a.events] == [(e.t, e.robot, e.reason, e.detail) for e in b.events]
    np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-9)
