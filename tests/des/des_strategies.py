"""Hypothesis strategies for small random deterministic automata."""

from __future__ import annotations

from hypothesis import strategies as st

from hybridnav.des import Automaton

EVENTS = ("a", "b", "c", "u", "v")
CONTROLLABLE = frozenset({"a", "b", "c"})


@st.composite
def automata(
    draw: st.DrawFn,
    *,
    events: tuple[str, ...] = EVENTS,
    min_events: int = 1,
    max_states: int = 5,
    prefix: str = "x",
    density: float = 0.5,
) -> Automaton:
    """A deterministic automaton with at most ``max_states`` states over a subset of ``events``.

    Controllability follows the global convention (a, b, c controllable; u, v not), so any two
    drawn automata can be composed.
    """
    alphabet = draw(
        st.lists(st.sampled_from(events), min_size=min_events, max_size=len(events), unique=True)
    )
    n = draw(st.integers(1, max_states))
    states = [f"{prefix}{i}" for i in range(n)]
    arcs = []
    for s in states:
        for e in alphabet:
            if draw(st.floats(0, 1)) < density:
                arcs.append((s, e, draw(st.sampled_from(states))))
    marked = draw(st.lists(st.sampled_from(states), unique=True, max_size=n))
    return Automaton(
        states=tuple(states),
        events=tuple(alphabet),
        controllable=CONTROLLABLE & frozenset(alphabet),
        transitions=tuple(arcs),
        initial=states[0],
        marked=frozenset(marked),
        name=prefix,
    )


@st.composite
def plant_and_spec(draw: st.DrawFn, *, max_states: int = 5) -> tuple[Automaton, Automaton]:
    """A plant over some events and a specification over a subset of them."""
    plant = draw(automata(max_states=max_states, prefix="p", min_events=2))
    spec_events = draw(
        st.lists(st.sampled_from(plant.events), min_size=1, max_size=len(plant.events), unique=True)
    )
    spec = draw(automata(events=tuple(spec_events), max_states=max_states, prefix="e"))
    return plant, spec
