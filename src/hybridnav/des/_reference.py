"""Pure-Python reference implementations of the DES operations.

Used **only** to cross-check the libFAUDES engine in property tests and benchmarks; the library
itself synthesises with libFAUDES (:mod:`hybridnav.des._operations`). The algorithms are the
textbook ones (Cassandras & Lafortune, *Introduction to Discrete Event Systems*, 2nd ed., §2.3
and §3.5; Wonham & Cai, *Supervisory Control of Discrete-Event Systems*, ch. 3):

* synchronous composition: breadth-first search over tuples of component states, private events
  interleave, shared events synchronise;
* supremal controllable nonblocking sublanguage ``SupCNB(Lm(S) ∩ Lm(G))``: on ``H = G ‖ S``,
  repeat { drop states where an uncontrollable event possible in ``G`` is impossible in ``H``
  (or leads to a dropped state); drop states that cannot reach a marked state } until nothing
  changes, then keep the accessible part.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from hybridnav.des._automaton import Automaton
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
    "language_included",
    "language_equal",
]


def _controllable_union(automata: Sequence[Automaton]) -> frozenset[str]:
    """Events some operand declares controllable (specifications usually declare none)."""
    return frozenset().union(*(a.controllable for a in automata))


def _product(automata: Sequence[Automaton], name: str) -> tuple[Automaton, list[tuple[int, ...]]]:
    """Accessible synchronous product and, per product state, the tuple of component indices."""
    events = list(dict.fromkeys(e for a in automata for e in a.events))
    controllable = _controllable_union(automata)
    if any(a.is_empty for a in automata):
        return Automaton.empty(events, controllable=controllable, name=name), []
    adjacency = [a.successors() for a in automata]
    ev_maps = [{e: a.event_index(e) for e in a.events} for a in automata]
    deltas = [[dict(adj[s]) for s in range(a.n_states)] for a, adj in zip(automata, adjacency)]
    start = tuple(a.state_index(a.initial) for a in automata)  # type: ignore[arg-type]
    index = {start: 0}
    order = [start]
    arcs: list[tuple[int, str, int]] = []
    queue = deque([start])
    while queue:
        x = queue.popleft()
        for ev in events:
            y = list(x)
            ok = True
            for k, a_map in enumerate(ev_maps):
                e_idx = a_map.get(ev)
                if e_idx is None:
                    continue
                nxt = deltas[k][x[k]].get(e_idx)
                if nxt is None:
                    ok = False
                    break
                y[k] = nxt
            if not ok:
                continue
            ty = tuple(y)
            if ty not in index:
                index[ty] = len(order)
                order.append(ty)
                queue.append(ty)
            arcs.append((index[x], ev, index[ty]))
    names = ["|".join(a.states[i] for a, i in zip(automata, t)) for t in order]
    if len(set(names)) != len(names):
        names = [f"{n}#{i}" for i, n in enumerate(names)]
    marked = [
        names[i]
        for i, t in enumerate(order)
        if all(a.states[j] in a.marked for a, j in zip(automata, t))
    ]
    product = Automaton(
        states=tuple(names),
        events=tuple(events),
        controllable=controllable,
        transitions=tuple((names[s], e, names[d]) for s, e, d in arcs),
        initial=names[0],
        marked=frozenset(marked),
        name=name,
    )
    return product, order


def sync(*automata: Automaton, name: str | None = None) -> Automaton:
    """Synchronous composition ``G1 ‖ G2 ‖ …`` (accessible part); state names ``a|b|…``.

    An event is controllable in the result when some operand declares it controllable.
    """
    if not automata:
        raise ScenarioError("sync needs at least one automaton")
    label = name or "||".join(a.name for a in automata)
    return _product(automata, label)[0]


def _reachable_set(a: Automaton) -> set[int]:
    if a.is_empty:
        return set()
    adj = a.successors()
    seen = {a.state_index(a.initial)}  # type: ignore[arg-type]
    queue = deque(seen)
    while queue:
        s = queue.popleft()
        for _, d in adj[s]:
            if d not in seen:
                seen.add(d)
                queue.append(d)
    return seen


def _coreachable_set(a: Automaton, alive: set[int] | None = None) -> set[int]:
    """States (within ``alive``) with a path inside ``alive`` to a marked state."""
    states = set(range(a.n_states)) if alive is None else alive
    pred: dict[int, list[int]] = {s: [] for s in states}
    for s, adj in enumerate(a.successors()):
        if s not in states:
            continue
        for _, d in adj:
            if d in states:
                pred[d].append(s)
    seen = {a.state_index(m) for m in a.marked} & states
    queue = deque(seen)
    while queue:
        s = queue.popleft()
        for p in pred[s]:
            if p not in seen:
                seen.add(p)
                queue.append(p)
    return seen


def accessible(a: Automaton) -> Automaton:
    """The accessible part (states reachable from the initial state)."""
    keep = _reachable_set(a)
    return a.restricted([a.states[i] for i in sorted(keep)])


def coaccessible(a: Automaton) -> Automaton:
    """The coaccessible part (states that can reach a marked state); empty if the initial cannot."""
    keep = _coreachable_set(a)
    return a.restricted([a.states[i] for i in sorted(keep)])


def trim(a: Automaton) -> Automaton:
    """Accessible and coaccessible part."""
    return coaccessible(accessible(a))


def reachable(a: Automaton, state: str) -> bool:
    """Whether ``state`` is reachable from the initial state."""
    return a.state_index(state) in _reachable_set(a)


def is_nonblocking(a: Automaton) -> bool:
    """Every reachable state can reach a marked state (``Lm`` closure equals ``L``)."""
    reach = _reachable_set(a)
    return reach <= _coreachable_set(a)


def _same_alphabet(plant: Automaton, other: Automaton, what: str) -> None:
    if set(plant.events) != set(other.events):
        raise ScenarioError(
            f"{what}: alphabets differ (only in plant: "
            f"{sorted(set(plant.events) - set(other.events))}, "
            f"only in {other.name!r}: {sorted(set(other.events) - set(plant.events))})"
        )


def is_controllable(plant: Automaton, sup: Automaton) -> bool:
    """Whether ``L(sup)`` is controllable w.r.t. ``L(plant)``: ``L(sup)Σu ∩ L(plant) ⊆ L(sup)``.

    Both automata must have the same alphabet; the controllable events are the plant's.
    """
    _same_alphabet(plant, sup, "is_controllable")
    if sup.is_empty or plant.is_empty:
        return True
    uncontrollable = plant.uncontrollable
    p_adj = [dict(x) for x in plant.successors()]
    s_adj = [dict(x) for x in sup.successors()]
    p_ev = {e: plant.event_index(e) for e in plant.events}
    s_ev = {e: sup.event_index(e) for e in sup.events}
    start = (sup.state_index(sup.initial), plant.state_index(plant.initial))  # type: ignore[arg-type]
    seen = {start}
    queue = deque(seen)
    while queue:
        s, p = queue.popleft()
        for ev in plant.events:
            pn = p_adj[p].get(p_ev[ev])
            sn = s_adj[s].get(s_ev[ev])
            if pn is None:
                continue
            if sn is None:
                if ev in uncontrollable:
                    return False
                continue
            if (sn, pn) not in seen:
                seen.add((sn, pn))
                queue.append((sn, pn))
    return True


def supcon(plant: Automaton, spec: Automaton) -> Automaton:
    """Supremal controllable nonblocking sublanguage of ``Lm(spec) ∩ Lm(plant)`` (trim automaton).

    ``spec``'s alphabet must be a subset of the plant's (missing events are self-looped, i.e.
    the spec does not restrict them). Returns the empty automaton when no supervisor exists.
    """
    missing = sorted(set(spec.events) - set(plant.events))
    if missing:
        raise ScenarioError(f"supcon: specification events {missing} are not in the plant")
    name = f"SupCon({plant.name},{spec.name})"
    spec_ = Automaton(
        states=spec.states,
        events=spec.events,
        controllable=frozenset(e for e in spec.events if e in plant.controllable),
        transitions=spec.transitions,
        initial=spec.initial,
        marked=spec.marked,
        name=spec.name,
    )
    product, tuples = _product([plant, spec_], name)
    if product.is_empty:
        return Automaton.empty(plant.events, controllable=plant.controllable, name=name)
    product = Automaton(  # keep the plant's event order
        states=product.states,
        events=plant.events,
        controllable=plant.controllable,
        transitions=product.transitions,
        initial=product.initial,
        marked=product.marked,
        name=name,
    )
    p_adj = [dict(x) for x in plant.successors()]
    h_adj = [dict(x) for x in product.successors()]
    unc = [plant.event_index(e) for e in plant.uncontrollable]
    h_of_p = {plant.event_index(e): product.event_index(e) for e in plant.events}
    alive = set(range(product.n_states))
    while True:
        changed = False
        for x in list(alive):
            p = tuples[x][0]
            for u in unc:
                if u in p_adj[p]:
                    nxt = h_adj[x].get(h_of_p[u])
                    if nxt is None or nxt not in alive:
                        alive.discard(x)
                        changed = True
                        break
        co = _coreachable_set(product, alive)
        if co != alive:
            alive = co
            changed = True
        if not changed:
            break
    kept = product.restricted([product.states[i] for i in sorted(alive)])
    return accessible(kept)


def _pair_walk(a: Automaton, b: Automaton) -> tuple[bool, bool]:
    """(L(a) ⊆ L(b), Lm(a) ⊆ Lm(b)) by a search over pairs of states (``b`` may be empty)."""
    if a.is_empty:
        return True, True
    if b.is_empty:
        return False, not a.marked or a.state_index(a.initial) not in _coreachable_set(a)  # type: ignore[arg-type]
    a_adj = [dict(x) for x in a.successors()]
    b_adj = [dict(x) for x in b.successors()]
    b_ev = {e: b.event_index(e) for e in b.events}
    closed_ok, marked_ok = True, True
    start = (a.state_index(a.initial), b.state_index(b.initial))  # type: ignore[arg-type]
    a_co = _coreachable_set(a)
    seen = {start}
    queue = deque(seen)
    sink = -1
    while queue:
        x, y = queue.popleft()
        if a.states[x] in a.marked and (y == sink or b.states[y] not in b.marked):
            marked_ok = False
        for e_idx, xn in a_adj[x].items():
            ev = a.events[e_idx]
            yn = sink if y == sink or ev not in b_ev else b_adj[y].get(b_ev[ev], sink)
            if yn == sink:
                closed_ok = False
                if xn not in a_co:
                    continue
            if (xn, yn) not in seen:
                seen.add((xn, yn))
                queue.append((xn, yn))
    return closed_ok, marked_ok


def language_included(a: Automaton, b: Automaton, *, marked: bool = False) -> bool:
    """``L(a) ⊆ L(b)`` (``marked=False``) or ``Lm(a) ⊆ Lm(b)`` (``marked=True``)."""
    closed_ok, marked_ok = _pair_walk(a, b)
    return marked_ok if marked else closed_ok


def language_equal(a: Automaton, b: Automaton, *, marked: bool = False) -> bool:
    """Equality of generated (``marked=False``) or marked (``marked=True``) languages."""
    return language_included(a, b, marked=marked) and language_included(b, a, marked=marked)
