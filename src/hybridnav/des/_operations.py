"""DES operations on :class:`Automaton`, computed by libFAUDES.

Every function converts its arguments to libFAUDES generators, calls the libFAUDES function
named in its docstring, and converts the result back. ``hybridnav.des._reference`` holds
independent pure-Python versions that the tests compare against.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

from hybridnav.des import _reference
from hybridnav.des._automaton import Automaton
from hybridnav.des._faudes import call, faudes_module, from_faudes, to_faudes
from hybridnav.errors import ScenarioError

__all__ = [
    "sync",
    "supcon",
    "is_controllable",
    "is_nonblocking",
    "accessible",
    "coaccessible",
    "trim",
    "reachable",
    "minimize",
    "language_included",
    "language_equal",
    "Difference",
    "Comparison",
    "compare",
]


def _generator(a: Automaton) -> Any:
    """A plain ``faudes.Generator`` copy of ``a`` (no event attributes)."""
    fa = faudes_module()
    g = fa.Generator()
    g.Assign(to_faudes(a))
    g.Name(a.name)
    return g


def _result(g: Any, like: Automaton, name: str) -> Automaton:
    """Back from libFAUDES; an empty automaton when ``g`` lost its initial state."""
    if g.InitStatesEmpty():
        return Automaton.empty(like.events, controllable=like.controllable, name=name)
    return from_faudes(g, controllable=like.controllable, name=name)


def _canonical(a: Automaton, events: tuple[str, ...], name: str) -> Automaton:
    """``a`` with states in breadth-first order from the initial state, events in ``events`` order.

    libFAUDES numbers product states in an order that depends on its process-wide event symbol
    table (i.e. on what ran before); this makes results reproducible across processes.
    """
    if a.is_empty:
        return Automaton.empty(events, controllable=a.controllable, name=name)
    order = {e: i for i, e in enumerate(events)}
    adj = [sorted(x, key=lambda ed: order[a.events[ed[0]]]) for x in a.successors()]
    start = a.state_index(a.initial)  # type: ignore[arg-type]
    seen = {start: None}
    queue = deque([start])
    while queue:
        for _, d in adj[queue.popleft()]:
            if d not in seen:
                seen[d] = None
                queue.append(d)
    rest = [i for i in range(a.n_states) if i not in seen]
    return Automaton(
        states=tuple(a.states[i] for i in [*seen, *rest]),
        events=tuple(sorted(a.events, key=order.__getitem__)),
        controllable=a.controllable,
        transitions=a.transitions,
        initial=a.initial,
        marked=a.marked,
        name=name,
    )


def sync(*automata: Automaton, name: str | None = None) -> Automaton:
    """Synchronous composition ``G1 ‖ G2 ‖ …`` (libFAUDES ``Parallel``).

    Shared events synchronise, private events interleave; the result is the accessible part,
    states named ``a|b|…`` by libFAUDES and listed in breadth-first order from the initial state
    (events tried in the operands' order), so the result does not depend on libFAUDES's
    process-wide symbol table. An event is controllable in the result when some operand
    declares it controllable (specifications usually declare none).

    Parameters
    ----------
    *automata : Automaton
        At least one.
    name : str, optional
        Name of the result (default ``"A||B||…"``).

    Raises
    ------
    ScenarioError
        No automata.
    """
    if not automata:
        raise ScenarioError("sync needs at least one automaton")
    label = name or "||".join(a.name for a in automata)
    controllable = _reference._controllable_union(automata)
    events = tuple(dict.fromkeys(e for a in automata for e in a.events))
    like = Automaton.empty(events, controllable=controllable)
    if any(a.is_empty for a in automata):
        return Automaton.empty(events, controllable=controllable, name=label)
    result = _generator(automata[0])
    for a in automata[1:]:
        result = call("Parallel", result, _generator(a))
    return _canonical(_result(result, like, label), events, label)


def supcon(plant: Automaton, spec: Automaton, *, name: str | None = None) -> Automaton:
    """Supremal controllable nonblocking sublanguage of ``Lm(plant) ∩ Lm(spec)`` (``SupCon``).

    libFAUDES ``SupCon`` is the nonblocking synthesis (``SupConNB`` in older releases;
    ``SupConClosed`` is the prefix-closed variant). Its states are pairs ``plant|spec``.

    Parameters
    ----------
    plant : Automaton
        ``G``; its :attr:`~Automaton.controllable` events are the ones the supervisor may disable.
    spec : Automaton
        ``E``; its alphabet must be a subset of the plant's. Plant events it lacks are self-looped
        in every spec state (the specification does not restrict them).
    name : str, optional

    Returns
    -------
    Automaton
        A trim realisation of the supervisor (empty when no nonblocking controllable
        sublanguage exists), over the plant's alphabet and controllable events; states in
        breadth-first order (plant event order), as for :func:`sync`.

    Raises
    ------
    ScenarioError
        A specification event that is not in the plant.
    """
    missing = sorted(set(spec.events) - set(plant.events))
    if missing:
        raise ScenarioError(f"supcon: specification events {missing} are not in the plant")
    label = name or f"SupCon({plant.name},{spec.name})"
    if plant.is_empty or spec.is_empty:
        return Automaton.empty(plant.events, controllable=plant.controllable, name=label)
    fa = faudes_module()
    g_spec = _generator(spec)
    g_plant = to_faudes(plant)
    if set(spec.events) != set(plant.events):
        call("InvProject", g_spec, g_plant.Alphabet())
    sup = fa.Generator()
    call("SupCon", g_plant, g_spec, sup)
    return _canonical(_result(sup, plant, label), plant.events, label)


def _check_same_alphabet(plant: Automaton, other: Automaton, what: str) -> None:
    if set(plant.events) != set(other.events):
        raise ScenarioError(
            f"{what}: alphabets differ (only in {plant.name!r}: "
            f"{sorted(set(plant.events) - set(other.events))}, only in {other.name!r}: "
            f"{sorted(set(other.events) - set(plant.events))})"
        )


def is_controllable(plant: Automaton, sup: Automaton) -> bool:
    """Whether ``L(sup)`` is controllable w.r.t. ``L(plant)`` (libFAUDES ``IsControllable``).

    ``L(sup)Σu ∩ L(plant) ⊆ L(sup)``: the supervisor never disables an uncontrollable event the
    plant can execute. Both automata must have the same alphabet; the controllable events are the
    plant's.
    """
    _check_same_alphabet(plant, sup, "is_controllable")
    if sup.is_empty or plant.is_empty:
        return True
    return bool(call("IsControllable", to_faudes(plant), _generator(sup)))


def is_nonblocking(a: Automaton) -> bool:
    """Every reachable state can reach a marked state (libFAUDES ``IsNonblocking``).

    For a closed loop, pass ``sync(plant, supervisor)``.
    """
    if a.is_empty:
        return True
    return bool(call("IsNonblocking", _generator(a)))


def accessible(a: Automaton) -> Automaton:
    """The accessible part (libFAUDES ``Accessible``)."""
    if a.is_empty:
        return a
    g = _generator(a)
    call("Accessible", g)
    return _result(g, a, a.name)


def coaccessible(a: Automaton) -> Automaton:
    """The coaccessible part (libFAUDES ``Coaccessible``); empty if the initial state is lost."""
    if a.is_empty:
        return a
    g = _generator(a)
    call("Coaccessible", g)
    return _result(g, a, a.name)


def trim(a: Automaton) -> Automaton:
    """Accessible and coaccessible part (libFAUDES ``Trim``); empty if the initial state is lost."""
    if a.is_empty:
        return a
    g = _generator(a)
    call("Trim", g)
    return _result(g, a, a.name)


def minimize(a: Automaton) -> Automaton:
    """A state-minimal automaton with the same languages ``L`` and ``Lm`` (libFAUDES ``StateMin``).

    Applied to the accessible part; the merged states are called ``s1``, ``s2``, … (libFAUDES
    numbering), listed in breadth-first order.
    """
    if a.is_empty:
        return a
    g = _generator(a)
    call("Accessible", g)
    out = faudes_module().Generator()
    call("StateMin", g, out)
    out.ClearStateNames()
    return _canonical(_result(out, a, a.name), a.events, a.name)


def reachable(a: Automaton, state: str) -> bool:
    """Whether ``state`` is reachable from the initial state (libFAUDES ``AccessibleSet``)."""
    index = a.state_index(state) + 1
    if a.is_empty:
        return False
    return bool(to_faudes(a).AccessibleSet().Exists(index))


def _closed(a: Automaton) -> Any:
    """Generator of the prefix-closed language ``L(a)`` (accessible, all states marked)."""
    g = _generator(a)
    call("Accessible", g)
    call("MarkAllStates", g)
    return g


def language_included(a: Automaton, b: Automaton, *, marked: bool = False) -> bool:
    """``L(a) ⊆ L(b)``, or ``Lm(a) ⊆ Lm(b)`` with ``marked=True`` (libFAUDES ``LanguageInclusion``).

    Events only one automaton has count as never occurring in the other.
    """
    if a.is_empty:
        return True
    if b.is_empty:
        return _reference.language_included(a, b, marked=marked)
    ga, gb = (_generator(a), _generator(b)) if marked else (_closed(a), _closed(b))
    for g, other in ((ga, b), (gb, a)):
        for ev in other.events:
            g.InsEvent(ev)
    return bool(call("LanguageInclusion", ga, gb))


def language_equal(a: Automaton, b: Automaton, *, marked: bool = False) -> bool:
    """Equality of the generated (or, with ``marked=True``, marked) languages."""
    return language_included(a, b, marked=marked) and language_included(b, a, marked=marked)


# ---------------------------------------------------------------------- comparison
@dataclass(frozen=True, slots=True)
class Difference:
    """One place where two automata disagree.

    Attributes
    ----------
    kind : {"event", "marking"}
        ``"event"``: ``prefix + (event,)`` is generated by one automaton only. ``"marking"``:
        ``prefix`` is generated by both and marked by one only.
    only_in : {"first", "second"}
        The automaton that has the string (or marks it).
    prefix : tuple of str
        A shortest string (common to both) leading to the disagreement.
    event : str or None
        The event only one of them enables (``None`` for ``"marking"``).
    first_state, second_state : str
        The states the two automata are in after ``prefix``.
    """

    kind: Literal["event", "marking"]
    only_in: Literal["first", "second"]
    prefix: tuple[str, ...]
    event: str | None
    first_state: str
    second_state: str

    def __str__(self) -> str:
        where = " ".join(self.prefix) or "ε"
        if self.kind == "marking":
            return (
                f"after [{where}] ({self.first_state} / {self.second_state}): marked only in "
                f"{self.only_in}"
            )
        return (
            f"after [{where}] ({self.first_state} / {self.second_state}): {self.event} only in "
            f"{self.only_in}"
        )


@dataclass(frozen=True, slots=True)
class Comparison:
    """Language relations between two automata and where they differ.

    Attributes
    ----------
    first, second : str
        Their names.
    first_in_second, second_in_first : bool
        Inclusion of the generated languages ``L``.
    marked_first_in_second, marked_second_in_first : bool
        Inclusion of the marked languages ``Lm``.
    differences : tuple of Difference
        One shortest witness per pair of states ``(first_state, second_state)`` and event, in
        breadth-first order (empty exactly when both languages are equal).
    """

    first: str
    second: str
    first_in_second: bool
    second_in_first: bool
    marked_first_in_second: bool
    marked_second_in_first: bool
    differences: tuple[Difference, ...]

    @property
    def equal(self) -> bool:
        """Same generated and marked languages."""
        return (
            self.first_in_second
            and self.second_in_first
            and self.marked_first_in_second
            and self.marked_second_in_first
        )

    def summary(self) -> str:
        """A few lines for reports."""
        lines = [
            f"L({self.first}) ⊆ L({self.second}): {self.first_in_second}; "
            f"L({self.second}) ⊆ L({self.first}): {self.second_in_first}",
            f"Lm({self.first}) ⊆ Lm({self.second}): {self.marked_first_in_second}; "
            f"Lm({self.second}) ⊆ Lm({self.first}): {self.marked_second_in_first}",
        ]
        lines += [f"  {d}" for d in self.differences]
        return "\n".join(lines)


def compare(first: Automaton, second: Automaton) -> Comparison:
    """Compare the languages of two automata and list where they differ.

    Inclusions come from libFAUDES (``LanguageInclusion``); the witnesses from a breadth-first
    walk over pairs of states reachable by common strings, so each :class:`Difference` has a
    shortest prefix.

    Parameters
    ----------
    first, second : Automaton
        E.g. a synthesised supervisor and a hand-made one.

    Returns
    -------
    Comparison
    """
    diffs: list[Difference] = []
    if not first.is_empty and not second.is_empty:
        f_adj = [dict(x) for x in first.successors()]
        s_adj = [dict(x) for x in second.successors()]
        f_ev = {e: first.event_index(e) for e in first.events}
        s_ev = {e: second.event_index(e) for e in second.events}
        events = list(dict.fromkeys([*first.events, *second.events]))
        start = (first.state_index(first.initial), second.state_index(second.initial))  # type: ignore[arg-type]
        prefix: dict[tuple[int, int], tuple[str, ...]] = {start: ()}
        queue = deque([start])
        while queue:
            x, y = queue.popleft()
            here = prefix[(x, y)]
            fx, sy = first.states[x], second.states[y]
            if (fx in first.marked) != (sy in second.marked):
                only = "first" if fx in first.marked else "second"
                diffs.append(Difference("marking", only, here, None, fx, sy))  # type: ignore[arg-type]
            for ev in events:
                xn = f_adj[x].get(f_ev[ev]) if ev in f_ev else None
                yn = s_adj[y].get(s_ev[ev]) if ev in s_ev else None
                if xn is None and yn is None:
                    continue
                if xn is None or yn is None:
                    only = "second" if xn is None else "first"
                    diffs.append(Difference("event", only, here, ev, fx, sy))  # type: ignore[arg-type]
                    continue
                if (xn, yn) not in prefix:
                    prefix[(xn, yn)] = (*here, ev)
                    queue.append((xn, yn))
    return Comparison(
        first=first.name,
        second=second.name,
        first_in_second=language_included(first, second),
        second_in_first=language_included(second, first),
        marked_first_in_second=language_included(first, second, marked=True),
        marked_second_in_first=language_included(second, first, marked=True),
        differences=tuple(diffs),
    )
