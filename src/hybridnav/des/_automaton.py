"""Deterministic finite automata with controllable events: the value type of ``hybridnav.des``.

An :class:`Automaton` is plain, frozen data (names only); every engine (libFAUDES, the pure-Python
reference) converts from and to it. Validation runs once, in ``__post_init__``, and names the item
that breaks a rule.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybridnav.errors import ScenarioError

__all__ = ["Automaton", "Transition", "NAME_PATTERN"]

Transition = tuple[str, str, str]
"""One arc ``(source state, event, target state)``."""

NAME_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_.|:#\-]*$")
"""State and event names: one libFAUDES token (letter or ``_`` first, never read as an index)."""


def _check_name(name: Any, path: str) -> str:
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ScenarioError(
            f"must be a name matching {NAME_PATTERN.pattern} (letter or '_' first, no spaces); "
            f"got {name!r}",
            path=path,
        )
    return name


@dataclass(frozen=True, slots=True)
class Automaton:
    """A deterministic automaton ``G = (Q, Σ, δ, q0, Qm)`` with ``Σ = Σc ∪ Σu``.

    Parameters
    ----------
    states : tuple of str
        ``Q``, in a fixed order (indices into it are the states of a :class:`SupervisorRuntime`).
    events : tuple of str
        ``Σ``, in a fixed order.
    controllable : frozenset of str
        ``Σc ⊆ Σ``; the other events are uncontrollable.
    transitions : tuple of (str, str, str)
        ``δ`` as arcs ``(source, event, target)``; at most one arc per ``(source, event)``.
        Stored sorted by (source index, event index).
    initial : str or None
        ``q0``; ``None`` only for the empty automaton (no states, empty language), which is
        what synthesis returns when no supervisor exists.
    marked : frozenset of str
        ``Qm ⊆ Q``.
    name : str, optional
        A label for messages and ``.gen`` files.

    Raises
    ------
    ScenarioError
        Unknown state or event, duplicate name, or two arcs for one ``(source, event)``
        (nondeterminism); the message names the item.

    Examples
    --------
    >>> g = Automaton(states=("idle", "busy"), events=("start", "done"),
    ...               controllable=frozenset({"start"}),
    ...               transitions=(("idle", "start", "busy"), ("busy", "done", "idle")),
    ...               initial="idle", marked=frozenset({"idle"}), name="machine")
    >>> g.successor("idle", "start")
    'busy'
    >>> sorted(g.uncontrollable)
    ['done']
    """

    states: tuple[str, ...]
    events: tuple[str, ...]
    controllable: frozenset[str]
    transitions: tuple[Transition, ...]
    initial: str | None
    marked: frozenset[str]
    name: str = "G"
    _state_index: Mapping[str, int] = field(init=False, repr=False, compare=False, hash=False)
    _event_index: Mapping[str, int] = field(init=False, repr=False, compare=False, hash=False)
    _delta: Mapping[tuple[int, int], int] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        where = f"automaton {self.name!r}"
        states = tuple(self.states)
        events = tuple(self.events)
        state_index: dict[str, int] = {}
        for i, s in enumerate(states):
            _check_name(s, f"{where}.states[{i}]")
            if s in state_index:
                raise ScenarioError(f"duplicate state {s!r}", path=f"{where}.states[{i}]")
            state_index[s] = i
        event_index: dict[str, int] = {}
        for i, e in enumerate(events):
            _check_name(e, f"{where}.events[{i}]")
            if e in event_index:
                raise ScenarioError(f"duplicate event {e!r}", path=f"{where}.events[{i}]")
            event_index[e] = i
        controllable = frozenset(self.controllable)
        unknown = sorted(controllable - event_index.keys())
        if unknown:
            raise ScenarioError(
                f"controllable events {unknown} are not in the alphabet {list(events)}",
                path=f"{where}.controllable",
            )
        delta: dict[tuple[int, int], int] = {}
        for i, arc in enumerate(self.transitions):
            path = f"{where}.transitions[{i}]"
            if not (isinstance(arc, tuple | list) and len(arc) == 3):
                raise ScenarioError(f"must be (source, event, target); got {arc!r}", path=path)
            src, ev, dst = arc
            for role, value, table in (("source", src, state_index), ("target", dst, state_index)):
                if value not in table:
                    raise ScenarioError(
                        f"unknown {role} state {value!r} in {tuple(arc)}", path=path
                    )
            if ev not in event_index:
                raise ScenarioError(f"unknown event {ev!r} in {tuple(arc)}", path=path)
            key = (state_index[src], event_index[ev])
            if key in delta and delta[key] != state_index[dst]:
                raise ScenarioError(
                    f"nondeterministic: {src!r} --{ev}--> both {states[delta[key]]!r} and {dst!r}",
                    path=path,
                )
            delta[key] = state_index[dst]
        if states and self.initial not in state_index:
            raise ScenarioError(f"unknown initial state {self.initial!r}", path=f"{where}.initial")
        if not states and self.initial is not None:
            raise ScenarioError(
                "the empty automaton (no states) has initial=None", path=f"{where}.initial"
            )
        marked = frozenset(self.marked)
        unknown = sorted(marked - state_index.keys())
        if unknown:
            raise ScenarioError(f"unknown marked states {unknown}", path=f"{where}.marked")
        arcs = tuple((states[s], events[e], states[d]) for (s, e), d in sorted(delta.items()))
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "events", events)
        object.__setattr__(self, "controllable", controllable)
        object.__setattr__(self, "marked", marked)
        object.__setattr__(self, "transitions", arcs)
        object.__setattr__(self, "_state_index", state_index)
        object.__setattr__(self, "_event_index", event_index)
        object.__setattr__(self, "_delta", delta)

    # ------------------------------------------------------------------ queries
    @property
    def is_empty(self) -> bool:
        """True for the automaton with no states (empty generated and marked language)."""
        return not self.states

    @property
    def uncontrollable(self) -> frozenset[str]:
        """``Σu = Σ \\ Σc``."""
        return frozenset(self.events) - self.controllable

    @property
    def n_states(self) -> int:
        """Number of states ``|Q|``."""
        return len(self.states)

    @property
    def n_transitions(self) -> int:
        """Number of arcs ``|δ|``."""
        return len(self.transitions)

    def state_index(self, state: str) -> int:
        """Index of ``state`` in :attr:`states` (``ScenarioError`` if unknown)."""
        try:
            return self._state_index[state]
        except KeyError:
            raise ScenarioError(f"unknown state {state!r} in automaton {self.name!r}") from None

    def event_index(self, event: str) -> int:
        """Index of ``event`` in :attr:`events` (``ScenarioError`` if unknown)."""
        try:
            return self._event_index[event]
        except KeyError:
            raise ScenarioError(f"unknown event {event!r} in automaton {self.name!r}") from None

    def successor(self, state: str, event: str) -> str | None:
        """``δ(state, event)``, or ``None`` where undefined."""
        target = self._delta.get((self.state_index(state), self.event_index(event)))
        return None if target is None else self.states[target]

    def enabled(self, state: str) -> frozenset[str]:
        """Events with an arc out of ``state``."""
        s = self.state_index(state)
        return frozenset(self.events[e] for (src, e) in self._delta if src == s)

    def transition_table(self) -> np.ndarray:
        """Dense transition function.

        Returns
        -------
        ndarray of shape (n_states, n_events), int32
            ``table[q, e]`` is the target state index, or -1 where ``δ(q, e)`` is undefined.
        """
        table = np.full((len(self.states), len(self.events)), -1, dtype=np.int32)
        for (s, e), d in self._delta.items():
            table[s, e] = d
        return table

    def successors(self) -> list[list[tuple[int, int]]]:
        """Adjacency lists ``[[(event index, target index), ...] per state]``."""
        out: list[list[tuple[int, int]]] = [[] for _ in self.states]
        for (s, e), d in self._delta.items():
            out[s].append((e, d))
        return out

    # ------------------------------------------------------------------ builders
    @classmethod
    def build(
        cls,
        *,
        transitions: Iterable[Transition],
        initial: str,
        controllable: Iterable[str] = (),
        events: Iterable[str] = (),
        states: Iterable[str] = (),
        marked: Iterable[str] = (),
        name: str = "G",
    ) -> Automaton:
        """Build an automaton, taking states and events in order of first appearance.

        ``states`` and ``events`` list names that must come first (or that no arc mentions);
        everything an arc mentions is added after them. ``controllable`` events are added too.
        """
        state_list = list(dict.fromkeys([*states, initial]))
        event_list = list(dict.fromkeys(events))
        arcs = [tuple(a) for a in transitions]
        for src, ev, dst in arcs:
            for s in (src, dst):
                if s not in state_list:
                    state_list.append(s)
            if ev not in event_list:
                event_list.append(ev)
        for ev in controllable:
            if ev not in event_list:
                event_list.append(ev)
        return cls(
            states=tuple(state_list),
            events=tuple(event_list),
            controllable=frozenset(controllable),
            transitions=tuple(arcs),  # type: ignore[arg-type]
            initial=initial,
            marked=frozenset(marked),
            name=name,
        )

    @classmethod
    def empty(
        cls, events: Iterable[str], *, controllable: Iterable[str] = (), name: str = "empty"
    ) -> Automaton:
        """The automaton with no states over ``events`` (empty language)."""
        return cls(
            states=(),
            events=tuple(events),
            controllable=frozenset(controllable),
            transitions=(),
            initial=None,
            marked=frozenset(),
            name=name,
        )

    def restricted(self, keep: Iterable[str], *, name: str | None = None) -> Automaton:
        """The sub-automaton on the states ``keep`` (order kept); empty if it loses the initial."""
        kept = frozenset(keep)
        if self.initial not in kept:
            return Automaton.empty(
                self.events, controllable=self.controllable, name=name or self.name
            )
        return Automaton(
            states=tuple(s for s in self.states if s in kept),
            events=self.events,
            controllable=self.controllable,
            transitions=tuple(a for a in self.transitions if a[0] in kept and a[2] in kept),
            initial=self.initial,
            marked=self.marked & kept,
            name=name or self.name,
        )

    def renamed(self, name: str) -> Automaton:
        """The same automaton under another :attr:`name`."""
        return Automaton(
            states=self.states,
            events=self.events,
            controllable=self.controllable,
            transitions=self.transitions,
            initial=self.initial,
            marked=self.marked,
            name=name,
        )
