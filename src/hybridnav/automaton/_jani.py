"""JANI (model type ``"ha"``, hybrid automaton) of a :class:`ClosedLoopAutomaton`.

One automaton named after the robot: a location per mode whose ``time-progress`` condition is
the flow (``der(v) = f`` for every continuous variable) and the invariant; an edge per
transition and source mode, with the transition's reason as its action, its guard, and the
controller-state assignments. Robot state, integrated controller state and the time are
``continuous`` variables; discrete memory and uncertain gains are ``real`` (constant between
jumps). ``restrict-initial`` is the initial set; the property ``collision`` asks whether an unsafe
pose is reachable within ``verify.horizon``.

Functions outside JANI's vocabulary are written in it (features ``derived-operators`` for
``abs min max`` and ``trigonometric-functions`` for ``sin cos tan atan``):

- ``sqrt(a)`` as ``pow(a, 0.5)``, ``exp(a)`` as ``pow(e, a)``, ``log(a)`` as ``log(a, e)`` and
  ``tanh(a)`` as ``(pow(e, 2a) - 1) / (pow(e, 2a) + 1)``;
- ``atan2(y, x)`` piecewise through ``atan(y / x)`` (``+-pi`` for ``x < 0``, ``+-pi/2`` on
  ``x = 0``);
- ``wrap_angle(a)`` as ``a + 2 pi floor((pi - a) / (2 pi))`` and ``round(a)`` as
  ``floor(a + 0.5)`` (ties go up, not to even);
- infinite constants (an unset range or limit left in a guard) as ``+-1e300``.
"""

from __future__ import annotations

import json
import math
from typing import Any

from hybridnav.automaton._build import ClosedLoopAutomaton
from hybridnav.laws.symbolic import Expr, apply, const, walk

__all__ = ["to_jani", "jani_expression", "BIG"]

#: What an infinite constant is written as (JSON has no infinity).
BIG = 1.0e300

_BINARY = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "pow", "min": "min", "max": "max", "lt": "<",
           "le": "≤", "gt": ">", "ge": "≥", "eq": "=", "ne": "≠", "and": "∧", "or": "∨"}
_UNARY = {"sin": "sin", "cos": "cos", "tan": "tan", "abs": "abs", "floor": "floor", "not": "¬"}


def _number(value: float) -> float | int:
    if math.isinf(value):
        return BIG if value > 0 else -BIG
    return int(value) if value.is_integer() and abs(value) < 2**53 else value


def _rewrite(e: Expr) -> Expr:
    """``e`` in JANI's vocabulary (the encodings of the module notes), built as an expression."""
    done: dict[int, Expr] = {}
    for node in walk([e]):
        args = tuple(done[id(a)] for a in node.args)
        op = node.op
        if op in ("const", "var"):
            out = node
        elif op == "sqrt":
            out = apply("pow", args[0], 0.5)
        elif op == "exp":
            out = apply("pow", math.e, args[0])
        elif op == "tanh":
            e2 = apply("pow", math.e, 2.0 * args[0])
            out = (e2 - 1.0) / (e2 + 1.0)
        elif op == "atan2":
            out = _atan2(*args)
        elif op == "wrap_angle":
            a = args[0]
            out = a + 2.0 * math.pi * apply("floor", (math.pi - a) / (2.0 * math.pi))
        elif op == "round":
            out = apply("floor", args[0] + 0.5)
        else:
            out = apply(op, *args)
        done[id(node)] = out
    return done[id(e)]


def _atan2(y: Expr, x: Expr) -> Expr:
    base = Expr("atan", (y / x,))  # JANI's atan (no folding needed: x is not constant here)
    if x.op == "const" and y.op == "const":
        return const(math.atan2(y.value, x.value))
    negative_x = apply("ite", y >= 0.0, base + math.pi, base - math.pi)
    on_axis = apply("ite", y > 0.0, math.pi / 2, apply("ite", y < 0.0, -math.pi / 2, 0.0))
    return apply("ite", x > 0.0, base, apply("ite", x < 0.0, negative_x, on_axis))


def jani_expression(e: Expr) -> Any:
    """The JANI JSON of expression ``e`` (numbers, variable names and ``op`` objects)."""
    root = _rewrite(e)
    out: dict[int, Any] = {}
    for node in walk([root]):
        a = [out[id(x)] for x in node.args]
        op = node.op
        if op == "const":
            out[id(node)] = node.value if isinstance(node.value, bool) else _number(node.value)
        elif op == "var":
            out[id(node)] = node.value
        elif op in _BINARY:
            out[id(node)] = {"op": _BINARY[op], "left": a[0], "right": a[1]}
        elif op in _UNARY or op == "atan":
            out[id(node)] = {"op": _UNARY.get(op, op), "exp": a[0]}
        elif op == "neg":
            out[id(node)] = {"op": "-", "left": 0, "right": a[0]}
        elif op == "log":
            out[id(node)] = {"op": "log", "left": a[0], "right": _number(math.e)}
        elif op == "ite":
            out[id(node)] = {"op": "ite", "if": a[0], "then": a[1], "else": a[2]}
        else:  # pragma: no cover - _rewrite leaves only the operators above
            raise ValueError(f"no JANI form for {op!r}")
    return out[id(root)]


def _chain(op: str, parts: list[Any], empty: bool) -> Any:
    """``parts[0] op parts[1] op ...`` (``empty`` when there are none)."""
    if not parts:
        return empty
    out = parts[0]
    for p in parts[1:]:
        out = {"op": op, "left": out, "right": p}
    return out


def _conjunction(parts: list[Any]) -> Any:
    return _chain("∧", parts, True)


def _disjunction(parts: list[Any]) -> Any:
    return _chain("∨", parts, False)


def to_jani(automaton: ClosedLoopAutomaton, *, version: str = "") -> dict[str, Any]:
    """The JANI model (a JSON-ready dict) of ``automaton``."""
    a = automaton
    variables = [{"name": v.name, "type": "continuous" if v.kind == "continuous" else "real",
                  "comment": f"{v.role} {'state' if v.role != 'parameter' else 'gain (uncertain)'}"}
                 for v in a.variables]
    initial = []
    for name, (lo, hi) in a.initial_bounds.items():
        if lo == hi:
            initial.append({"op": "=", "left": name, "right": _number(lo)})
        else:
            initial.append({"op": "≥", "left": name, "right": _number(lo)})
            initial.append({"op": "≤", "left": name, "right": _number(hi)})
    initial += [{"op": "=", "left": name, "right": jani_expression(value)} for name, value in a.initial_values.items()]
    locations = []
    for loc in a.locations:
        flow = [{"op": "=", "left": {"op": "der", "var": name}, "right": jani_expression(f)}
                for name, f in loc.flow.items()]
        invariant = jani_expression(loc.invariant)
        parts = flow + ([invariant] if invariant is not True else [])
        locations.append({"name": loc.name, "time-progress": {"exp": _conjunction(parts)}})
    edges = []
    for edge in a.edges:
        destination: dict[str, Any] = {"location": edge.target}
        if edge.assignments:
            destination["assignments"] = [{"ref": name, "value": jani_expression(value)}
                                          for name, value in edge.assignments.items()]
        edges.append({"location": edge.source, "action": edge.reason, "guard": {"exp": jani_expression(edge.guard)},
                      "destinations": [destination]})
    unsafe = _disjunction([_conjunction([jani_expression(c) for c in region.constraints]) for region in a.unsafe])
    properties = []
    if a.unsafe:
        properties.append({"name": "collision", "expression": {
            "op": "filter", "fun": "∃", "states": {"op": "initial"},
            "values": {"op": "∃", "exp": {"op": "U", "left": True, "right": unsafe,
                                          "time-bounds": {"upper": _number(a.horizon)}}}}})
    reasons = sorted({e.reason for e in a.edges})
    return {
        "jani-version": 1,
        "name": a.name,
        "type": "ha",
        "features": ["derived-operators", "trigonometric-functions"],
        "metadata": {"description": (f"closed loop of robot {a.robot} ({a.controller_type} on {a.model}); "
                                     + "; ".join(a.notes)),
                     "version": version, "author": "hybridnav verify --export jani"},
        "actions": [{"name": r} for r in reasons],
        "variables": variables,
        "restrict-initial": {"exp": _conjunction(initial)},
        "properties": properties,
        "automata": [{"name": _identifier(a.robot), "locations": locations,
                      "initial-locations": [a.initial_location], "edges": edges}],
        "system": {"elements": [{"automaton": _identifier(a.robot)}]},
    }


def _identifier(text: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in text)


def dumps(model: dict[str, Any]) -> str:
    """The JANI file's text (UTF-8 JSON: JANI's operators are Unicode)."""
    return json.dumps(model, ensure_ascii=False, indent=1, allow_nan=False) + "\n"
