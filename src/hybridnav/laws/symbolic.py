"""The symbolic lowering: laws evaluated on expression trees.

``lower(law, symbolic_xp)`` applied to :func:`var` symbols (the state ``x0 .. x{nx-1}``, the
controller state, the time) and to a parameter tuple of floats returns each of the law's results
as an :class:`Expr`: a node of a small expression DAG whose leaves are constants and named
variables. Constants are folded as they are built (so the parameters disappear into numbers), and
nodes are hash-consed: two structurally equal expressions are the same object, which keeps the
shared sub-expressions of a law (a distance used by the flow and the guard) shared.

Vocabulary (the ``op`` of a node) and how the namespace's functions map onto it:

- arithmetic ``add sub mul div pow neg``; functions ``sin cos tan sqrt exp log tanh atan2 abs
  floor round``; ``min max`` (NaN-propagating like NumPy's ``minimum`` / ``maximum``);
- comparisons ``lt le gt ge eq ne`` and the logic ``and or not`` (``&``, ``|``, ``~`` on
  comparisons, as the laws write them on arrays), giving boolean expressions;
- ``ite(c, a, b)``: ``xp.where(c, a, b)``, a piecewise expression;
- ``wrap_angle(a)``: the angle mapped to (-pi, pi], ``a + 2 pi floor((pi - a) / (2 pi))``
  (kept as one node so that each export can write it in its target's vocabulary);
- ``xp.hypot(a, b)`` is ``sqrt(a*a + b*b)``, ``xp.clip(a, lo, hi)`` is ``min(max(a, lo), hi)``,
  ``xp.sinc(a)`` is ``ite(a == 0, 1, sin(pi a) / (pi a))`` and ``xp.unwrap_like(a, ref)`` is
  ``a + 2 pi round((ref - a) / (2 pi))`` (``round``: half to even, as NumPy's).

Folding assumes the variables finite: ``0 * e`` folds to ``0`` (the laws write ``0.0 * x[0]`` to
broadcast a constant), ``e - e`` does not fold. A Python ``if`` on a symbolic value raises
:class:`TypeError` (laws branch only through ``xp.where``).

:func:`evaluate` computes an expression on NumPy arrays (the check that this lowering agrees with
the NumPy one).
"""

from __future__ import annotations

import math
import types
import weakref
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

__all__ = ["Expr", "const", "var", "symbolic_xp", "evaluate", "variables", "is_const", "BOOLEAN_OPS",
           "walk"]

#: Operators whose value is a boolean.
BOOLEAN_OPS = frozenset({"lt", "le", "gt", "ge", "eq", "ne", "and", "or", "not"})

_TWO_PI = 2.0 * math.pi
_INTERN: weakref.WeakValueDictionary[tuple[Any, ...], Expr] = weakref.WeakValueDictionary()


class Expr:
    """A node of a symbolic expression (build with :func:`const`, :func:`var` and operators).

    Attributes
    ----------
    op : str
        ``"const"``, ``"var"`` or an operator of the module's vocabulary.
    args : tuple of Expr
        Operands (empty for leaves).
    value : float, bool or str
        The constant (``"const"``) or the variable's name (``"var"``); ``None`` otherwise.
    """

    __slots__ = ("op", "args", "value", "__weakref__")
    __array_ufunc__ = None  # NumPy scalars defer to the reflected operators below

    op: str
    args: tuple[Expr, ...]
    value: Any

    def __new__(cls, op: str, args: tuple[Expr, ...] = (), value: Any = None) -> Expr:
        key = (op, _value_key(value), tuple(id(a) for a in args))
        hit = _INTERN.get(key)
        if hit is not None:
            return hit
        node = object.__new__(cls)
        node.op, node.args, node.value = op, args, value
        _INTERN[key] = node
        return node

    # identity is structure (hash-consing): hash and dict keys by object
    __hash__ = object.__hash__

    @property
    def is_boolean(self) -> bool:
        return self.op in BOOLEAN_OPS or (self.op == "const" and isinstance(self.value, bool))

    def __bool__(self) -> bool:
        if self.op == "const":
            return bool(self.value)
        raise TypeError(f"a law branches with Python `if`/`and`/`or` on the symbolic value {self}: "
                        "write the branch as xp.where(c, a, b) (and & | for conditions)")

    def __float__(self) -> float:
        if self.op == "const":
            return float(self.value)
        raise TypeError(f"{self} is not a constant")

    def __repr__(self) -> str:
        return f"Expr({self})"

    def __str__(self) -> str:
        return to_text(self)

    # arithmetic
    def __add__(self, o: Any) -> Expr: return apply("add", self, o)
    def __radd__(self, o: Any) -> Expr: return apply("add", o, self)
    def __sub__(self, o: Any) -> Expr: return apply("sub", self, o)
    def __rsub__(self, o: Any) -> Expr: return apply("sub", o, self)
    def __mul__(self, o: Any) -> Expr: return apply("mul", self, o)
    def __rmul__(self, o: Any) -> Expr: return apply("mul", o, self)
    def __truediv__(self, o: Any) -> Expr: return apply("div", self, o)
    def __rtruediv__(self, o: Any) -> Expr: return apply("div", o, self)
    def __pow__(self, o: Any) -> Expr: return apply("pow", self, o)
    def __rpow__(self, o: Any) -> Expr: return apply("pow", o, self)
    def __neg__(self) -> Expr: return apply("neg", self)
    def __pos__(self) -> Expr: return self
    def __abs__(self) -> Expr: return apply("abs", self)

    # comparisons and logic
    def __lt__(self, o: Any) -> Expr: return apply("lt", self, o)
    def __le__(self, o: Any) -> Expr: return apply("le", self, o)
    def __gt__(self, o: Any) -> Expr: return apply("gt", self, o)
    def __ge__(self, o: Any) -> Expr: return apply("ge", self, o)
    def __eq__(self, o: Any) -> Expr: return apply("eq", self, o)  # type: ignore[override]
    def __ne__(self, o: Any) -> Expr: return apply("ne", self, o)  # type: ignore[override]
    def __and__(self, o: Any) -> Expr: return apply("and", self, o)
    def __rand__(self, o: Any) -> Expr: return apply("and", o, self)
    def __or__(self, o: Any) -> Expr: return apply("or", self, o)
    def __ror__(self, o: Any) -> Expr: return apply("or", o, self)
    def __invert__(self) -> Expr: return apply("not", self)


def _value_key(value: Any) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return (type(value).__name__, value)
    v = float(value)
    return ("float", v, math.copysign(1.0, v), v != v)  # -0.0 and 0.0 apart, NaN equal to NaN


def const(value: Any) -> Expr:
    """A constant leaf (a float, or a bool for conditions)."""
    if isinstance(value, (bool, np.bool_)):
        return Expr("const", (), bool(value))
    return Expr("const", (), float(value))


def var(name: str) -> Expr:
    """A variable leaf."""
    return Expr("var", (), str(name))


def is_const(e: Any) -> bool:
    return isinstance(e, Expr) and e.op == "const"


def _lift(v: Any) -> Expr:
    if isinstance(v, Expr):
        return v
    if isinstance(v, (bool, np.bool_, int, float, np.integer, np.floating)):
        return const(v)
    if isinstance(v, np.ndarray) and v.ndim == 0:
        return const(v.item())
    raise TypeError(f"cannot use {type(v).__name__} {v!r} in a symbolic law")


# ------------------------------------------------------------------ numeric semantics (NumPy's)
def _wrap(a: Any) -> Any:
    return -np.mod(-np.asarray(a, dtype=float) + np.pi, _TWO_PI) + np.pi


NUMERIC: Mapping[str, Any] = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.true_divide, "pow": np.power,
    "neg": np.negative, "sin": np.sin, "cos": np.cos, "tan": np.tan, "sqrt": np.sqrt, "exp": np.exp,
    "log": np.log, "tanh": np.tanh, "atan2": np.arctan2, "abs": np.abs, "floor": np.floor,
    "round": np.round, "min": np.minimum, "max": np.maximum, "ite": np.where, "lt": np.less,
    "le": np.less_equal, "gt": np.greater, "ge": np.greater_equal, "eq": np.equal, "ne": np.not_equal,
    "and": np.logical_and, "or": np.logical_or, "not": np.logical_not, "wrap_angle": _wrap,
}
"""``op -> NumPy function`` giving each operator its value."""


def _fold(op: str, args: tuple[Expr, ...]) -> Expr:
    with np.errstate(all="ignore"):
        out = NUMERIC[op](*(a.value for a in args))
    out = np.asarray(out).item()
    return const(bool(out) if op in BOOLEAN_OPS else float(out))


_COMPARISONS = frozenset({"lt", "le", "gt", "ge", "eq", "ne"})


def _finite(e: Expr) -> bool:
    """Whether ``e`` is finite wherever the variables are (no infinite constant, no division,
    logarithm or tangent that could make one)."""
    return not any((n.op == "const" and not isinstance(n.value, bool) and not math.isfinite(n.value))
                   or n.op in ("div", "log", "tan", "pow", "exp") for n in walk([e]))


def _c(e: Expr, value: float) -> bool:
    return e.op == "const" and not isinstance(e.value, bool) and e.value == value


def apply(op: str, *operands: Any) -> Expr:
    """The node ``op(operands)``, constants folded and trivial forms simplified."""
    args = tuple(_lift(a) for a in operands)
    if op not in NUMERIC:
        raise ValueError(f"unknown operator {op!r}")
    if op == "ite":
        c, a, b = args
        if c.op == "const":
            return a if c.value else b
        if a is b:
            return a
        if c.op == "not":
            return apply("ite", c.args[0], b, a)
        if a.op == "const" and isinstance(a.value, bool):  # boolean ite as logic
            return apply("or", c, b) if a.value else apply("and", apply("not", c), b)
        if b.op == "const" and isinstance(b.value, bool):
            return apply("and", c, a) if not b.value else apply("or", apply("not", c), a)
        return Expr(op, args)
    if op in _COMPARISONS:
        a, b = args
        if b.op == "const" and a.op == "ite" and (a.args[1].op == "const" or a.args[2].op == "const"):
            # push a comparison with a constant into a piecewise value with a constant piece
            return apply("ite", a.args[0], apply(op, a.args[1], b), apply(op, a.args[2], b))
        if a.op == "const" and b.op == "ite" and (b.args[1].op == "const" or b.args[2].op == "const"):
            return apply("ite", b.args[0], apply(op, a, b.args[1]), apply(op, a, b.args[2]))
        if b.op == "const" and math.isinf(b.value) and a.op != "const" and _finite(a):
            return const((op in ("lt", "le", "ne")) == (b.value > 0))
        if a.op == "const" and math.isinf(a.value) and b.op != "const" and _finite(b):
            return const((op in ("gt", "ge", "ne")) == (a.value > 0))
    if all(a.op == "const" for a in args):
        return _fold(op, args)
    if op in ("and", "or"):
        a, b = args
        absorbing = op == "or"  # or(True, .) is True, and(False, .) is False
        for x, other in ((a, b), (b, a)):
            if x.op == "const":
                return const(absorbing) if bool(x.value) == absorbing else other
        if a is b:
            return a
    elif op == "not" and args[0].op == "not":
        return args[0].args[0]
    elif op == "add":
        a, b = args
        if _c(a, 0.0):
            return b
        if _c(b, 0.0):
            return a
        if b.op == "neg":
            return apply("sub", a, b.args[0])
    elif op == "sub":
        a, b = args
        if _c(b, 0.0):
            return a
        if _c(a, 0.0):
            return apply("neg", b)
        if b.op == "neg":
            return apply("add", a, b.args[0])
    elif op == "mul":
        a, b = args
        for x, other in ((a, b), (b, a)):
            if _c(x, 0.0):
                return const(0.0)  # the variables are finite (see the module notes)
            if _c(x, 1.0):
                return other
            if _c(x, -1.0):
                return apply("neg", other)
    elif op == "div":
        a, b = args
        if _c(b, 1.0):
            return a
        if _c(a, 0.0) and b.op == "const" and b.value != 0.0:
            return const(0.0)
    elif op == "neg" and args[0].op == "neg":
        return args[0].args[0]
    elif op == "pow" and _c(args[1], 1.0):
        return args[0]
    elif op in ("min", "max"):
        a, b = args
        if a is b:
            return a
        neutral = math.inf if op == "min" else -math.inf
        for x, other in ((a, b), (b, a)):
            if _c(x, neutral):
                return other
    return Expr(op, args)


# ------------------------------------------------------------------ the namespace
def _where(c: Any, a: Any, b: Any) -> Any:
    if not isinstance(c, Expr):
        return a if bool(c) else b
    return apply("ite", c, a, b)


def _clip(a: Any, lo: Any, hi: Any) -> Expr:
    return apply("min", apply("max", a, lo), hi)


def _hypot(a: Any, b: Any) -> Expr:
    a, b = _lift(a), _lift(b)
    return apply("sqrt", a * a + b * b)


def _sinc(a: Any) -> Expr:
    a = _lift(a)
    return apply("ite", apply("eq", a, 0.0), 1.0, apply("sin", math.pi * a) / (math.pi * a))


def _unwrap_like(a: Any, ref: Any) -> Expr:
    a = _lift(a)
    return a + _TWO_PI * apply("round", (_lift(ref) - a) / _TWO_PI)


def _unary(op: str) -> Any:
    return lambda a: apply(op, a)


def _binary(op: str) -> Any:
    return lambda a, b: apply(op, a, b)


symbolic_xp = types.SimpleNamespace(
    **{name: _unary(name) for name in ("sin", "cos", "tan", "sqrt", "exp", "log", "tanh", "abs", "floor",
                                       "wrap_angle")},
    atan2=_binary("atan2"), minimum=_binary("min"), maximum=_binary("max"), where=_where, clip=_clip,
    hypot=_hypot, sinc=_sinc, unwrap_like=_unwrap_like, pi=math.pi, inf=math.inf, name="symbolic",
)
"""Expression trees: what a law lowered with it returns is an :class:`Expr` (or a tuple of them)."""


# ------------------------------------------------------------------ traversal
def walk(roots: Iterable[Expr]) -> list[Expr]:
    """Every node reachable from ``roots``, each once, operands before the nodes using them."""
    order: list[Expr] = []
    seen: set[int] = set()
    for root in roots:
        stack: list[tuple[Expr, bool]] = [(root, False)]
        while stack:
            node, expanded = stack.pop()
            if id(node) in seen:
                continue
            if expanded:
                seen.add(id(node))
                order.append(node)
                continue
            stack.append((node, True))
            stack.extend((a, False) for a in reversed(node.args) if id(a) not in seen)
    return order


def variables(*roots: Any) -> set[str]:
    """Names of the variables the expressions read."""
    return {n.value for n in walk(_lift(r) for r in roots) if n.op == "var"}


def evaluate(e: Any, env: Mapping[str, Any]) -> Any:
    """The value of ``e`` with each variable ``name`` bound to ``env[name]`` (floats or arrays of
    one shape), by NumPy's semantics."""
    e = _lift(e)
    values: dict[int, Any] = {}
    with np.errstate(all="ignore"):
        for node in walk([e]):
            if node.op == "const":
                values[id(node)] = node.value
            elif node.op == "var":
                values[id(node)] = env[node.value]
            else:
                values[id(node)] = NUMERIC[node.op](*(values[id(a)] for a in node.args))
    return values[id(e)]


_INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "^", "lt": "<", "le": "<=", "gt": ">",
          "ge": ">=", "eq": "==", "ne": "!=", "and": "&", "or": "|"}


def to_text(e: Expr) -> str:
    """A readable, fully parenthesised rendering (for messages and debugging)."""
    if e.op == "const":
        return repr(e.value)
    if e.op == "var":
        return str(e.value)
    if e.op in _INFIX:
        return f"({to_text(e.args[0])} {_INFIX[e.op]} {to_text(e.args[1])})"
    if e.op == "neg":
        return f"-{to_text(e.args[0])}"
    if e.op == "not":
        return f"!{to_text(e.args[0])}"
    return f"{e.op}({', '.join(to_text(a) for a in e.args)})"
