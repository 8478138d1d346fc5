"""libFAUDES operations against the pure-Python reference, on random small automata."""

from __future__ import annotations

import re

import pytest
from des_strategies import automata, plant_and_spec
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav import des
from hybridnav.des import Automaton
from hybridnav.des import _reference as ref
from hybridnav.errors import ScenarioError

FAST = settings(max_examples=80, deadline=None)


def same_languages(a: Automaton, b: Automaton) -> bool:
    """Generated and marked languages equal, by libFAUDES and by the reference walk."""
    by_faudes = des.language_equal(a, b) and des.language_equal(a, b, marked=True)
    by_reference = ref.language_equal(a, b) and ref.language_equal(a, b, marked=True)
    assert by_faudes == by_reference
    return by_faudes


def small_factory() -> tuple[Automaton, Automaton]:
    """Two machines and a one-slot buffer (Wonham's small factory)."""
    m1 = Automaton.build(
        transitions=[("I", "s1", "W"), ("W", "f1", "I"), ("W", "b1", "D"), ("D", "r1", "I")],
        initial="I",
        marked=["I"],
        controllable=["s1", "r1"],
        name="M1",
    )
    m2 = Automaton.build(
        transitions=[("I", "s2", "W"), ("W", "f2", "I"), ("W", "b2", "D"), ("D", "r2", "I")],
        initial="I",
        marked=["I"],
        controllable=["s2", "r2"],
        name="M2",
    )
    buffer = Automaton.build(
        transitions=[("E", "f1", "F"), ("F", "s2", "E")], initial="E", marked=["E"], name="B"
    )
    return des.sync(m1, m2), buffer


def test_small_factory_known_result():
    plant, spec = small_factory()
    sup = des.supcon(plant, spec)
    assert plant.n_states == 9
    assert des.is_controllable(plant, sup) and des.is_nonblocking(sup)
    # by hand: buffer empty -> 9 machine pairs with 21 arcs (s2 disabled); buffer full -> M1 idle
    # (s1 disabled, f1 would overflow), M2 idle/working/down with 4 arcs
    assert sup.n_states == 12 and sup.n_transitions == 25
    assert not des.is_controllable(plant, des.sync(plant, spec))  # the spec alone is not
    assert same_languages(sup, ref.supcon(plant, spec))


def test_supcon_is_the_nonblocking_synthesis():
    plant = Automaton.build(
        transitions=[("a", "c1", "b"), ("b", "c1", "dead"), ("b", "c2", "a")],
        initial="a",
        marked=["a"],
        controllable=["c1", "c2"],
    )
    anything = Automaton.build(
        transitions=[("z", "c1", "z"), ("z", "c2", "z")], initial="z", marked=["z"]
    )
    sup = des.supcon(plant, anything)
    assert sup.n_states == 2 and des.is_nonblocking(sup)
    assert not des.is_nonblocking(plant)


def test_supcon_empty_when_no_supervisor():
    plant = Automaton.build(transitions=[("a", "u", "b")], initial="a", marked=["b"])
    never_u = Automaton.build(transitions=[], initial="x", events=["u"], marked=["x"])
    sup = des.supcon(plant, never_u)
    assert sup.is_empty and ref.supcon(plant, never_u).is_empty
    assert des.is_controllable(plant, sup) and des.is_nonblocking(sup)


def test_errors_name_the_problem():
    plant, spec = small_factory()
    alien = Automaton.build(transitions=[("x", "teleport", "x")], initial="x", marked=["x"])
    with pytest.raises(ScenarioError, match=re.escape("specification events ['teleport']")):
        des.supcon(plant, alien)
    with pytest.raises(ScenarioError, match="alphabets differ"):
        des.is_controllable(plant, spec)
    with pytest.raises(ScenarioError, match="at least one"):
        des.sync()


@FAST
@given(plant_and_spec())
def test_supcon_matches_reference(pair):
    plant, spec = pair
    sup = des.supcon(plant, spec)
    expected = ref.supcon(plant, spec)
    assert same_languages(sup, expected)
    assert sup.events == plant.events and sup.controllable == plant.controllable
    assert des.is_controllable(plant, sup) and ref.is_controllable(plant, sup)
    assert des.is_nonblocking(sup) and ref.is_nonblocking(sup)
    assert des.language_included(sup, des.sync(plant, spec), marked=True)


@FAST
@given(automata(prefix="g"), automata(prefix="h"), automata(prefix="k", max_states=3))
def test_sync_matches_reference(a, b, c):
    got = des.sync(a, b, c)
    expected = ref.sync(a, b, c)
    assert got.n_states == expected.n_states  # both are the accessible product
    assert set(got.states) == set(expected.states)
    assert same_languages(got, expected)


@FAST
@given(automata(max_states=6, density=0.4))
def test_reachability_operations_match_reference(a):
    for ours, theirs in (
        (des.accessible, ref.accessible),
        (des.coaccessible, ref.coaccessible),
        (des.trim, ref.trim),
    ):
        got, expected = ours(a), theirs(a)
        assert got.is_empty == expected.is_empty
        assert set(got.states) == set(expected.states)
        assert same_languages(got, expected)
    assert des.is_nonblocking(a) == ref.is_nonblocking(a)
    for s in a.states:
        assert des.reachable(a, s) == ref.reachable(a, s)
    small = des.minimize(a)
    assert small.n_states <= des.accessible(a).n_states
    assert same_languages(small, a)


@FAST
@given(automata(prefix="p", min_events=2), st.data())
def test_is_controllable_matches_reference(plant, data):
    # candidate: the plant with some arcs removed (so L(candidate) ⊆ L(plant))
    keep = data.draw(
        st.lists(st.booleans(), min_size=plant.n_transitions, max_size=plant.n_transitions)
    )
    candidate = Automaton(
        states=plant.states,
        events=plant.events,
        controllable=plant.controllable,
        transitions=tuple(t for t, k in zip(plant.transitions, keep) if k),
        initial=plant.initial,
        marked=plant.marked,
        name="candidate",
    )
    assert des.is_controllable(plant, candidate) == ref.is_controllable(plant, candidate)


@FAST
@given(automata(prefix="g", max_states=4), automata(prefix="h", max_states=4))
def test_compare_witnesses_agree_with_inclusions(a, b):
    if a.is_empty or b.is_empty:
        return
    c = des.compare(a, b)
    assert c.first_in_second == ref.language_included(a, b)
    assert c.second_in_first == ref.language_included(b, a)
    assert c.marked_first_in_second == ref.language_included(a, b, marked=True)
    only_first = [d for d in c.differences if d.only_in == "first" and d.kind == "event"]
    only_second = [d for d in c.differences if d.only_in == "second" and d.kind == "event"]
    assert c.first_in_second == (not only_first)
    assert c.second_in_first == (not only_second)
    for d in only_first:  # the witness string is really in L(a) and not in L(b)
        word = (*d.prefix, d.event)
        assert _runs(a, word) and not _runs(b, word)
    if c.equal:
        assert not c.differences


def _runs(a: Automaton, word: tuple[str, ...]) -> bool:
    q = a.initial
    for e in word:
        if e not in a.events:
            return False
        q = a.successor(q, e)
        if q is None:
            return False
    return True
