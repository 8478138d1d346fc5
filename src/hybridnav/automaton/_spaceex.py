"""SpaceEx XML (and its ``.cfg``) of a :class:`ClosedLoopAutomaton`.

SpaceEx's language has no piecewise expression, so every location of the automaton is split
into *pieces*: the conditions of its piecewise values (``xp.where``, ``min``, ``max``, ``abs`` of
the laws and the input saturations) are decided one by one, each piece holding an ite-free flow
and, as its invariant, the conditions that select it (with the location's own invariant). Pieces
of one location are joined by transitions labelled ``piece`` whose guard is the entered piece's
conditions; each transition of the automaton leaves from every piece of its source and enters
every piece of its target, split likewise by the conditions of its guard and assignments.
A negated equality becomes the two strict inequalities; an equality of continuous variables
(the isolated point ``a = 0`` of ``sinc``) selects no piece of its own: the other piece's
expression is used there.

Flows, guards and assignments use SpaceEx's syntax (``x' == ...``, ``&``, ``^``); the functions
``sin cos tan sqrt exp log`` are written as such, ``atan2(y, x)`` and ``tanh(a)`` by name, and
``wrap_angle(a)`` as ``atan2(sin(a), cos(a))`` (equal on (-pi, pi]); ``floor`` and ``round``
(which no ported law uses in a flow) by name. SpaceEx's own engines (PHAVer, LGG, STC) analyse
affine dynamics only; the nonlinear flows here are for tools that read SpaceEx XML with
nonlinear dynamics (CORA's SpaceEx converter).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

from hybridnav.automaton._build import ClosedLoopAutomaton
from hybridnav.errors import ScenarioError
from hybridnav.laws.symbolic import BOOLEAN_OPS, Expr, apply, const, walk

__all__ = ["to_spaceex", "MAX_PIECES", "Piece"]

#: Most pieces one location or transition may split into (beyond that the export is refused:
#: JANI keeps piecewise values as they are).
MAX_PIECES = 256

_COMPARE = {"lt": "<", "le": "<=", "gt": ">", "ge": ">=", "eq": "=="}
_NEGATION = {"lt": "ge", "le": "gt", "gt": "le", "ge": "lt"}
_NAMESPACE = "http://www-verimag.imag.fr/xml-namespaces/sspaceex"


@dataclass(frozen=True)
class Piece:
    """``conditions`` (atomic comparisons, a conjunction) under which ``values`` hold."""

    conditions: tuple[Expr, ...]
    values: tuple[Expr, ...]


_FLIP = {"lt": "gt", "le": "ge", "gt": "lt", "ge": "le"}


def _compare(op: str, left: Expr, right: Expr) -> Expr:
    """``left op right`` with a ``min`` / ``max`` operand written as logic (``max(a, b) <= c`` is
    ``a <= c & b <= c``), which keeps conjunctions in one piece."""
    if op in _FLIP:
        if left.op == "neg":  # -a op c  is  a flip(op) -c
            return _compare(_FLIP[op], left.args[0], apply("neg", right))
        if right.op == "neg":
            return _compare(_FLIP[op], apply("neg", left), right.args[0])
        if left.op == "sub" and right.op == "const" and right.value == 0.0:  # a - b op 0  is  a op b
            return _compare(op, *left.args)
        for l, r, o in ((left, right, op), (right, left, _FLIP[op])):
            if l.op in ("min", "max"):
                below = o in ("lt", "le")
                conjunctive = (l.op == "max") == below
                a, b = (_compare(o, x, r) for x in l.args)
                return apply("and" if conjunctive else "or", a, b)
    return apply(op, left, right)


def _piecewise_free(e: Expr) -> Expr:
    """Comparisons of ``min`` / ``max`` as logic, then the other ``min``, ``max`` and ``abs`` as
    ``ite``."""
    logic: dict[int, Expr] = {}
    for node in walk([e]):
        args = tuple(logic[id(a)] for a in node.args)
        if node.op in ("const", "var"):
            logic[id(node)] = node
        elif node.op in _FLIP:
            logic[id(node)] = _compare(node.op, *args)
        else:
            logic[id(node)] = apply(node.op, *args)
    done: dict[int, Expr] = {}
    root = logic[id(e)]
    for node in walk([root]):
        args = tuple(done[id(a)] for a in node.args)
        if node.op == "min":
            out = apply("ite", apply("le", args[0], args[1]), args[0], args[1])
        elif node.op == "max":
            out = apply("ite", apply("ge", args[0], args[1]), args[0], args[1])
        elif node.op == "abs":
            out = apply("ite", apply("ge", args[0], 0.0), args[0], apply("neg", args[0]))
        elif node.op in ("const", "var"):
            out = node
        else:
            out = apply(node.op, *args)
        done[id(node)] = out
    return done[id(root)]


def _substitute(roots: tuple[Expr, ...], known: dict[int, bool]) -> tuple[Expr, ...]:
    """``roots`` with each condition node whose id is in ``known`` replaced by its value."""
    done: dict[int, Expr] = {}
    for node in walk(roots):
        if id(node) in known:
            done[id(node)] = const(known[id(node)])
        elif node.op in ("const", "var"):
            done[id(node)] = node
        else:
            done[id(node)] = apply(node.op, *(done[id(a)] for a in node.args))
    return tuple(done[id(r)] for r in roots)


def _implied(conditions: tuple[Expr, ...]) -> dict[int, bool]:
    """What atomic ``conditions`` (assumed true) decide: each of them, and its negation."""
    known: dict[int, bool] = {}
    for c in conditions:
        known[id(c)] = True
        if c.op in _NEGATION:
            known[id(apply(_NEGATION[c.op], *c.args))] = False
    return known


def _bound(c: Expr) -> tuple[str, str, float] | None:
    """``(variable, op, constant)`` of a condition ``variable op constant``."""
    if c.op in _COMPARE and c.args[0].op == "var" and c.args[1].op == "const":
        return c.args[0].value, c.op, float(c.args[1].value)
    return None


def _contradicts(conditions: tuple[Expr, ...], new: Expr) -> bool:
    """Whether ``new`` and ``conditions`` bound one variable to an empty set (constant bounds)."""
    b = _bound(new)
    if b is None:
        return False
    lo, lo_open, hi, hi_open = -math.inf, True, math.inf, True
    for c in (*conditions, new):
        bc = _bound(c)
        if bc is None or bc[0] != b[0]:
            continue
        _, op, k = bc
        if op in ("gt", "ge", "eq") and (k > lo or (k == lo and op == "gt")):
            lo, lo_open = k, op == "gt"
        if op in ("lt", "le", "eq") and (k < hi or (k == hi and op == "lt")):
            hi, hi_open = k, op == "lt"
    return lo > hi or (lo == hi and (lo_open or hi_open))


def _first_condition(roots: tuple[Expr, ...]) -> Expr | None:
    """The first comparison (operands first) with no piecewise value or logic inside."""
    mixed: dict[int, bool] = {}
    for node in walk(roots):
        inner = any(mixed[id(a)] or a.op == "ite" or a.op in BOOLEAN_OPS for a in node.args)
        mixed[id(node)] = inner
        if (node.op in _COMPARE or node.op == "ne") and not inner:
            return node
    return None


def pieces(roots: tuple[Expr, ...], continuous: set[str], *, what: str,
           assume: tuple[Expr, ...] = ()) -> list[Piece]:
    """The ite-free pieces of ``roots``: every condition decided, the infeasible ones (a boolean
    root folded to False) dropped; ``assume``: atomic conditions known to hold. See the module
    notes for equalities."""
    out: list[Piece] = []
    start = tuple(_piecewise_free(r) for r in roots)
    todo = [((), _substitute(start, _implied(assume)) if assume else start)]
    while todo:
        conditions, values = todo.pop()
        if any(v.op == "const" and v.value is False for v in values):
            continue
        c = _first_condition(values)
        if c is None:
            out.append(Piece(conditions, values))
            if len(out) > MAX_PIECES:
                raise ScenarioError(f"--export spaceex: {what} splits into more than {MAX_PIECES} pieces "
                                    "(SpaceEx has no piecewise expressions); --export jani keeps them")
            continue
        a, b = c.args
        if c.op in ("eq", "ne"):
            reads_continuous = any(n.op == "var" and n.value in continuous for n in walk((a, b)))
            equal = c.op == "eq"
            branches = [(apply("lt", a, b), not equal), (apply("gt", a, b), not equal)]
            if not reads_continuous:
                branches.append((apply("eq", a, b), equal))
        else:
            branches = [(c, True), (apply(_NEGATION[c.op], a, b), False)]
        for condition, value in branches:
            if _contradicts(conditions, condition):
                continue
            known = _implied((condition,))
            known[id(c)] = value
            todo.append(((*conditions, condition), _substitute(values, known)))
    return out[::-1]


# ------------------------------------------------------------------ text
def _text(e: Expr) -> str:
    out: dict[int, str] = {}
    for node in walk([e]):
        a = [out[id(x)] for x in node.args]
        op = node.op
        if op == "const":
            v = node.value
            out[id(node)] = ("true" if v else "false") if isinstance(v, bool) else _number(v)
        elif op == "var":
            out[id(node)] = node.value
        elif op in ("add", "sub", "mul", "div", "pow"):
            out[id(node)] = f"({a[0]} {dict(add='+', sub='-', mul='*', div='/', pow='^')[op]} {a[1]})"
        elif op == "neg":
            out[id(node)] = f"(-{a[0]})"
        elif op in _COMPARE:
            out[id(node)] = f"{a[0]} {_COMPARE[op]} {a[1]}"
        elif op == "wrap_angle":
            out[id(node)] = f"atan2(sin({a[0]}), cos({a[0]}))"
        elif op in ("sin", "cos", "tan", "sqrt", "exp", "log", "atan2", "tanh", "floor", "round"):
            out[id(node)] = f"{op}({', '.join(a)})"
        else:
            raise ValueError(f"no SpaceEx form for {op!r} (left after splitting into pieces)")
    return out[id(e)]


def _number(v: float) -> str:
    if math.isinf(v):
        return "1e300" if v > 0 else "(-1e300)"
    text = repr(float(v))
    return f"({text})" if v < 0 else text


def _conjunction(parts: list[str]) -> str:
    return " & ".join(parts) if parts else "true"


def to_spaceex(automaton: ClosedLoopAutomaton) -> tuple[str, str]:
    """The SpaceEx model (XML text) and configuration (``.cfg`` text) of ``automaton``."""
    a = automaton
    continuous = set(a.continuous)
    names = [v.name for v in a.variables]
    ET.register_namespace("", _NAMESPACE)
    root = ET.Element(f"{{{_NAMESPACE}}}sspaceex", {"version": "0.2", "math": "SpaceEx"})
    component = ET.SubElement(root, f"{{{_NAMESPACE}}}component", {"id": a.name})
    for v in a.variables:
        # discrete memory and uncertain gains too are variables (an interval of values at the
        # start), held by a zero derivative
        ET.SubElement(component, f"{{{_NAMESPACE}}}param", {
            "name": v.name, "type": "real", "local": "false", "d1": "1", "d2": "1", "dynamics": "any"})
    labels = sorted({e.reason for e in a.edges} | {"piece"})
    for label in labels:
        ET.SubElement(component, f"{{{_NAMESPACE}}}param", {"name": label, "type": "label", "local": "false"})

    location_ids: dict[str, list[tuple[int, Piece]]] = {}
    next_id = 1
    for loc in a.locations:
        flow_names = names  # the discrete variables hold still: their derivative is 0
        roots = tuple(loc.flow.get(n, const(0.0)) for n in flow_names) + (loc.invariant,)
        location_ids[loc.name] = []
        for piece in pieces(roots, continuous, what=f"location {loc.name}"):
            values = piece.values[:-1]
            element = ET.SubElement(component, f"{{{_NAMESPACE}}}location", {
                "id": str(next_id), "name": f"{loc.name}_{len(location_ids[loc.name])}",
                "x": str(200 * next_id), "y": "200", "width": "150", "height": "100"})
            ET.SubElement(element, f"{{{_NAMESPACE}}}invariant").text = _conjunction([_text(c) for c in piece.conditions])
            ET.SubElement(element, f"{{{_NAMESPACE}}}flow").text = _conjunction(
                [f"{n}' == {_text(f)}" for n, f in zip(flow_names, values)])
            location_ids[loc.name].append((next_id, piece))
            next_id += 1
    for group in location_ids.values():  # moving between the pieces of one location
        for source, _ in group:
            for target, piece in group:
                if source != target:
                    _transition(component, source, target, "piece", piece.conditions, {})
    for edge in a.edges:
        assigned = list(edge.assignments)
        roots = (edge.guard, *(edge.assignments[n] for n in assigned))
        for source, source_piece in location_ids[edge.source]:
            for piece in pieces(roots, continuous, what=f"transition {edge.reason} from {edge.source}",
                                assume=source_piece.conditions):
                assignments = dict(zip(assigned, piece.values[1:]))
                known = _implied((*source_piece.conditions, *piece.conditions))
                for target, target_piece in location_ids[edge.target]:
                    # without a reset the state is unchanged: skip target pieces it cannot be in
                    if not assignments and any(v.op == "const" and v.value is False for v in
                                               _substitute(target_piece.conditions, known)):
                        continue
                    _transition(component, source, target, edge.reason, piece.conditions, assignments)
    model = ET.tostring(root, encoding="unicode", xml_declaration=False)
    xml = '<?xml version="1.0" encoding="UTF-8"?>\n' + model + "\n"
    return xml, _config(a, location_ids)


def _transition(component: ET.Element, source: int, target: int, label: str, conditions: tuple[Expr, ...],
                assignments: dict[str, Expr]) -> None:
    element = ET.SubElement(component, f"{{{_NAMESPACE}}}transition", {"source": str(source), "target": str(target)})
    ET.SubElement(element, f"{{{_NAMESPACE}}}label").text = label
    ET.SubElement(element, f"{{{_NAMESPACE}}}guard").text = _conjunction([_text(c) for c in conditions])
    if assignments:
        ET.SubElement(element, f"{{{_NAMESPACE}}}assignment").text = _conjunction(
            [f"{n}' == {_text(v)}" for n, v in assignments.items()])


def _config(a: ClosedLoopAutomaton, location_ids: dict[str, list[tuple[int, Piece]]]) -> str:
    bounds = []
    for name, (lo, hi) in a.initial_bounds.items():
        bounds.append(f"{name} == {_number(lo)}" if lo == hi else f"{name} >= {_number(lo)} & {name} <= {_number(hi)}")
    continuous = set(a.continuous)
    initial_pieces = pieces(tuple(a.initial_values.values()), continuous, what="the initial set")
    alternatives = []
    for piece in initial_pieces:
        values = [f"{n} == {_text(v)}" for n, v in zip(a.initial_values, piece.values)]
        for index, _ in enumerate(location_ids[a.initial_location]):
            alternatives.append(_conjunction([f"loc({a.name})=={a.initial_location}_{index}", *bounds,
                                              *[_text(c) for c in piece.conditions], *values]))
    forbidden = [_conjunction([_text(c) for c in region.constraints]) for region in a.unsafe]
    lines = [
        f"# SpaceEx configuration of {a.name}: robot {a.robot} ({a.controller_type} on {a.model})",
        *[f"# note: {n}" for n in a.notes],
        f'system = "{a.name}"',
        'initially = "' + " | ".join(f"({alt})" for alt in alternatives) + '"',
        'forbidden = "' + " | ".join(f"({f})" for f in forbidden) + '"' if forbidden else "",
        f"time-horizon = {_number(a.horizon)}",
        'output-variables = "x, y"',
        "output-format = GEN",
        "",
    ]
    return "\n".join(line for line in lines if line is not None)
