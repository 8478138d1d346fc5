"""Discrete-event systems: automata, composition and supervisor synthesis (libFAUDES bridge).

The value type is :class:`Automaton` (frozen, names only). Operations run in libFAUDES
(``pip install 'hybridnav[des]'``); :mod:`hybridnav.des._reference` has pure-Python versions used
only to cross-check it. The follower supervisor of seed 004 (Cernega & Solea) and its batch
runtime live in :mod:`hybridnav.des.formation`.

>>> from hybridnav.des import Automaton, supcon, is_controllable
>>> machine = Automaton.build(transitions=[("idle", "start", "busy"), ("busy", "done", "idle"),
...                                        ("busy", "fail", "down"), ("down", "fix", "idle")],
...                           initial="idle", marked=["idle"], controllable=["start", "fix"])
>>> at_most_one_failure = Automaton.build(
...     transitions=[("ok", "start", "ok"), ("ok", "done", "ok"), ("ok", "fail", "failed"),
...                  ("failed", "fix", "failed"), ("failed", "done", "failed")],
...     initial="ok", marked=["ok", "failed"])
>>> sup = supcon(machine, at_most_one_failure)
>>> is_controllable(machine, sup), sup.n_states
(True, 4)
"""

from hybridnav.des._automaton import NAME_PATTERN, Automaton, Transition
from hybridnav.des._faudes import from_faudes, read_gen, to_faudes, write_gen
from hybridnav.des._operations import (
    Comparison,
    Difference,
    accessible,
    coaccessible,
    compare,
    is_controllable,
    is_nonblocking,
    language_equal,
    language_included,
    minimize,
    reachable,
    supcon,
    sync,
    trim,
)

__all__ = [
    "NAME_PATTERN",
    "Automaton",
    "Transition",
    "Comparison",
    "Difference",
    "accessible",
    "coaccessible",
    "compare",
    "from_faudes",
    "is_controllable",
    "is_nonblocking",
    "language_equal",
    "language_included",
    "minimize",
    "read_gen",
    "reachable",
    "supcon",
    "sync",
    "to_faudes",
    "trim",
    "write_gen",
]
