"""Automaton validation, queries and the libFAUDES bridge (.gen files, missing dependency)."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest
from des_strategies import automata
from hypothesis import given, settings

from hybridnav.des import Automaton, read_gen, write_gen
from hybridnav.des import _faudes as bridge
from hybridnav.errors import DependencyNotInstalled, ScenarioError


def machine(**changes) -> Automaton:
    fields = dict(
        states=("idle", "busy", "down"),
        events=("start", "done", "fail", "fix"),
        controllable=frozenset({"start", "fix"}),
        transitions=(
            ("idle", "start", "busy"),
            ("busy", "done", "idle"),
            ("busy", "fail", "down"),
            ("down", "fix", "idle"),
        ),
        initial="idle",
        marked=frozenset({"idle"}),
        name="machine",
    )
    fields.update(changes)
    return Automaton(**fields)


def test_queries():
    g = machine()
    assert g.successor("busy", "fail") == "down"
    assert g.successor("idle", "done") is None
    assert g.enabled("busy") == {"done", "fail"}
    assert g.uncontrollable == {"done", "fail"}
    table = g.transition_table()
    assert table.shape == (3, 4) and table.dtype == np.int32
    assert table[0, 0] == 1 and table[0, 1] == -1
    assert (table >= 0).sum() == g.n_transitions == 4


def test_transitions_are_stored_sorted_and_lists_are_accepted():
    g = machine(transitions=[["down", "fix", "idle"], ("idle", "start", "busy")], marked={"idle"})
    assert g.transitions == (("idle", "start", "busy"), ("down", "fix", "idle"))
    assert isinstance(g.marked, frozenset)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"transitions": (("idle", "start", "nowhere"),)},
            "transitions[0]: unknown target state 'nowhere'",
        ),
        (
            {"transitions": (("limbo", "start", "busy"),)},
            "transitions[0]: unknown source state 'limbo'",
        ),
        ({"transitions": (("idle", "jump", "busy"),)}, "transitions[0]: unknown event 'jump'"),
        (
            {"transitions": (("idle", "start", "busy"), ("idle", "start", "down"))},
            "transitions[1]: nondeterministic: 'idle' --start--> both 'busy' and 'down'",
        ),
        ({"states": ("idle", "busy", "idle")}, "states[2]: duplicate state 'idle'"),
        ({"events": ("start", "done", "fail", "fix", "done")}, "events[4]: duplicate event 'done'"),
        ({"controllable": frozenset({"start", "reset"})}, "controllable events ['reset']"),
        ({"initial": "off"}, "unknown initial state 'off'"),
        ({"marked": frozenset({"idle", "gone"})}, "unknown marked states ['gone']"),
        ({"states": ("idle", "busy", "down 2")}, "states[2]: must be a name"),
        ({"states": ("idle", "busy", "3")}, "states[2]: must be a name"),
        ({"transitions": (("idle", "start"),)}, "transitions[0]: must be (source, event, target)"),
    ],
)
def test_validation_names_the_item(changes, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        machine(**changes)


def test_unknown_names_in_queries():
    with pytest.raises(ScenarioError, match="unknown state 'nope'"):
        machine().successor("nope", "start")
    with pytest.raises(ScenarioError, match="unknown event 'nope'"):
        machine().event_index("nope")


def test_build_orders_states_and_events_by_first_appearance():
    g = Automaton.build(
        transitions=[("a", "x", "b"), ("b", "y", "c")],
        initial="a",
        controllable=["x", "z"],
        marked=["c"],
    )
    assert g.states == ("a", "b", "c")
    assert g.events == ("x", "y", "z")
    assert g.controllable == {"x", "z"}


def test_empty_automaton_and_restriction():
    e = Automaton.empty(("a", "b"), controllable=("a",))
    assert e.is_empty and e.initial is None and e.transition_table().shape == (0, 2)
    with pytest.raises(ScenarioError, match="initial=None"):
        Automaton(
            states=(),
            events=(),
            controllable=frozenset(),
            transitions=(),
            initial="q",
            marked=frozenset(),
        )
    g = machine()
    assert g.restricted(["busy", "down"]).is_empty
    r = g.restricted(["idle", "busy"])
    assert r.states == ("idle", "busy") and r.transitions == (
        ("idle", "start", "busy"),
        ("busy", "done", "idle"),
    )


def _same(a: Automaton, b: Automaton) -> bool:
    return (
        a.states == b.states
        and set(a.events) == set(b.events)
        and a.controllable == b.controllable
        and set(a.transitions) == set(b.transitions)
        and a.initial == b.initial
        and a.marked == b.marked
        and a.name == b.name
    )


def test_gen_round_trip_and_format(tmp_path):
    g = machine()
    path = tmp_path / "machine.gen"
    write_gen(g, path)
    text = path.read_text()
    assert '<Generator name="machine" ftype="System">' in text
    assert re.search(r"start\s+\+C\+", text) and not re.search(r"done\s+\+C\+", text)
    assert _same(read_gen(path), g)


@settings(max_examples=60, deadline=None)
@given(automata(max_states=6))
def test_gen_round_trip_random(tmp_path_factory, a):
    path = tmp_path_factory.mktemp("gen") / "a.gen"
    write_gen(a, path)
    assert _same(read_gen(path), a)


def test_read_gen_errors(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        read_gen(tmp_path / "missing.gen")
    bad = tmp_path / "bad.gen"
    bad.write_text("this is not a generator")
    with pytest.raises(ScenarioError, match="not a libFAUDES generator"):
        read_gen(bad)
    nondet = tmp_path / "nondet.gen"
    nondet.write_text(
        '<Generator name="n">\n<Alphabet> a </Alphabet>\n<States> x y z </States>\n'
        "<TransRel>\nx a y\nx a z\n</TransRel>\n<InitStates> x </InitStates>\n"
        "<MarkedStates> </MarkedStates>\n</Generator>\n"
    )
    with pytest.raises(ScenarioError, match="nondeterministic"):
        read_gen(nondet)


def test_missing_faudes_raises_dependency_not_installed(monkeypatch):
    monkeypatch.setattr(bridge, "_FAUDES", None)
    monkeypatch.setitem(sys.modules, "faudes", None)
    with pytest.raises(
        DependencyNotInstalled, match=re.escape("pip install 'hybridnav[des]'")
    ) as info:
        write_gen(machine(), "unused.gen")
    assert info.value.package == "faudes" and "supervisor synthesis" in str(info.value)
