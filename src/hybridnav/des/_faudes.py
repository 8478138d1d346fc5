"""The bridge to libFAUDES (PyPI ``faudes``): conversion, ``.gen`` files, errors.

libFAUDES keeps one global event symbol table per process; generators refer to events by index
into it. Conversions here always go by name, so nothing depends on that table's order.
"""

from __future__ import annotations

import os
from types import ModuleType
from typing import Any

from hybridnav.des._automaton import Automaton
from hybridnav.errors import DependencyNotInstalled, HybridnavError, ScenarioError

__all__ = ["faudes_module", "to_faudes", "from_faudes", "read_gen", "write_gen", "call"]

_FAUDES: ModuleType | None = None


def faudes_module() -> ModuleType:
    """Import libFAUDES once, quietly.

    Raises
    ------
    DependencyNotInstalled
        When the ``faudes`` package is missing (``pip install 'hybridnav[des]'``).
    """
    global _FAUDES
    if _FAUDES is None:
        try:
            import faudes
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise DependencyNotInstalled("faudes", "des", "supervisor synthesis") from exc
        faudes.Verbosity(0)
        _FAUDES = faudes
    return _FAUDES


def call(function: str, *args: Any) -> Any:
    """Call ``faudes.<function>(*args)``, turning libFAUDES exceptions into ``HybridnavError``."""
    fa = faudes_module()
    try:
        return getattr(fa, function)(*args)
    except Exception as exc:  # libFAUDES raises plain Exception with its own message
        raise HybridnavError(f"libFAUDES {function} failed: {exc}") from exc


def to_faudes(automaton: Automaton) -> Any:
    """Convert to a ``faudes.System`` (a generator with controllability attributes).

    Parameters
    ----------
    automaton : Automaton

    Returns
    -------
    faudes.System
        States and events inserted in the automaton's order, so state indices are
        ``1 + automaton.state_index(name)``.
    """
    fa = faudes_module()
    g = fa.System()
    g.Name(automaton.name)
    for s in automaton.states:
        g.InsState(s)
    for e in automaton.events:
        if e in automaton.controllable:
            g.InsControllableEvent(e)
        else:
            g.InsUncontrollableEvent(e)
    for src, ev, dst in automaton.transitions:
        g.SetTransition(src, ev, dst)
    g.SetInitState(automaton.initial)
    for s in automaton.states:
        if s in automaton.marked:
            g.SetMarkedState(s)
    return g


def _state_label(g: Any, index: int) -> str:
    name = g.StateName(index)
    return name if name else f"s{index}"


def from_faudes(
    g: Any, *, controllable: frozenset[str] | None = None, name: str | None = None
) -> Automaton:
    """Convert a ``faudes.Generator`` or ``faudes.System`` to an :class:`Automaton`.

    Parameters
    ----------
    g : faudes.Generator or faudes.System
        Must be deterministic with exactly one initial state.
    controllable : frozenset of str, optional
        The controllable events; by default read from ``g`` when it is a ``System``
        (a plain ``Generator`` then has none).
    name : str, optional
        Defaults to ``g.Name()``.

    Notes
    -----
    Unnamed states (libFAUDES switches names off in large products) are called ``s<index>``.
    """
    fa = faudes_module()
    label = name if name is not None else (g.Name() or "G")
    states: list[str] = []
    index_to_name: dict[int, str] = {}
    it = g.StatesBegin()
    while it != g.StatesEnd():
        q = it.Index()
        index_to_name[q] = _state_label(g, q)
        states.append(index_to_name[q])
        it.Inc()
    events: list[str] = []
    eit = g.AlphabetBegin()
    while eit != g.AlphabetEnd():
        events.append(g.EventName(eit.Index()))
        eit.Inc()
    arcs: list[tuple[str, str, str]] = []
    tit = g.TransRelBegin()
    while tit != g.TransRelEnd():
        arcs.append((index_to_name[tit.X1()], g.EventName(tit.Ev()), index_to_name[tit.X2()]))
        tit.Inc()
    initial: list[str] = []
    sit = g.InitStatesBegin()
    while sit != g.InitStatesEnd():
        initial.append(index_to_name[sit.Index()])
        sit.Inc()
    marked: list[str] = []
    sit = g.MarkedStatesBegin()
    while sit != g.MarkedStatesEnd():
        marked.append(index_to_name[sit.Index()])
        sit.Inc()
    if len(initial) != 1:
        raise ScenarioError(
            f"generator {label!r} has {len(initial)} initial states; an Automaton needs exactly one"
        )
    if controllable is None:
        controllable = frozenset()
        if isinstance(g, fa.System):
            cit = g.ControllableEvents()
            controllable = frozenset(e for e in events if cit.Exists(e))
    return Automaton(
        states=tuple(states),
        events=tuple(events),
        controllable=frozenset(controllable) & frozenset(events),
        transitions=tuple(arcs),
        initial=initial[0],
        marked=frozenset(marked),
        name=label,
    )


def read_gen(path: str | os.PathLike[str]) -> Automaton:
    """Read an automaton from a libFAUDES ``.gen`` file.

    Parameters
    ----------
    path : str or path-like
        A file written by libFAUDES (``Generator`` or ``System``; ``+C+`` marks controllable
        events).

    Raises
    ------
    ScenarioError
        The file is missing, is not a generator, or is nondeterministic.
    """
    fa = faudes_module()
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ScenarioError("no such file", file=path)
    try:
        g = fa.System(path)
    except Exception as exc:
        raise ScenarioError(f"not a libFAUDES generator: {exc}", file=path) from exc
    if not g.IsDeterministic():
        raise ScenarioError("generator is nondeterministic", file=path)
    try:
        return from_faudes(g)
    except ScenarioError as exc:
        raise ScenarioError(exc.message, path=exc.path, file=path) from exc


def write_gen(automaton: Automaton, path: str | os.PathLike[str]) -> None:
    """Write ``automaton`` as a libFAUDES ``System`` ``.gen`` file (controllable events ``+C+``)."""
    to_faudes(automaton).Write(os.fspath(path))
