"""Lowering: the same law source evaluated with another math namespace.

A law is a plain function that reads its mathematics from the module-level name ``xp``::

    from hybridnav.laws import law, xp

    @law
    def move_to_point(x, z, y, p):
        dx, dy = p.goal_x - x[0], p.goal_y - x[1]
        return p.K_v * xp.hypot(dx, dy), p.K_h * xp.wrap_angle(xp.atan2(dy, dx) - x[2])

Called directly it runs on NumPy (``xp`` is :data:`~hybridnav.laws.numpy_xp` at import).
:func:`lower` rebuilds the function over a copy of its globals in which ``xp`` is another
namespace, and lowers every other law it calls the same way (so helpers are written once too).
"""

from __future__ import annotations

import ast
import hashlib
import inspect
import marshal
import textwrap
import types
from collections.abc import Callable
from typing import Any

__all__ = ["law", "is_law", "lower", "code_digest"]

_MARK = "__hybridnav_law__"
_CACHE: dict[tuple[int, str], Callable[..., Any]] = {}


def law(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Mark ``fn`` as a law: lowerable, and lowered along with any law that calls it."""
    setattr(fn, _MARK, True)
    return fn


def is_law(obj: Any) -> bool:
    return callable(obj) and getattr(obj, _MARK, False) is True


def _python_function(obj: Any) -> Any:
    """The plain Python function behind a law (a numba dispatcher keeps it as ``py_func``)."""
    return getattr(obj, "py_func", obj)


def lower(fn: Callable[..., Any], namespace: Any, *, compile: Callable[[Any], Any] | None = None) -> Callable[..., Any]:
    """``fn`` with ``xp`` bound to ``namespace``, its called laws lowered likewise.

    Parameters
    ----------
    fn : callable
        A law (see :func:`law`) or any function whose globals name laws.
    namespace : object
        What ``xp`` means in the lowered code (``numpy_xp``, ``scalar_xp``, ``numba_xp()``, the
        verifier's interval namespace).
    compile : callable, optional
        Applied to each lowered function (e.g. ``numba.njit``) after its callees. Two compiles
        with different options lower apart when they carry different ``lowering_key`` attributes.

    Returns
    -------
    callable
        Cached per (function, namespace).
    """
    py = _python_function(fn)
    variant = f"+{getattr(compile, 'lowering_key', 'c')}" if compile else ""
    key = (id(py), getattr(namespace, "name", repr(id(namespace))) + variant)
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    glb = dict(py.__globals__)
    glb["xp"] = namespace
    for name in _referenced_names(py.__code__):
        value = glb.get(name)
        if value is not None and value is not py and is_law(value):
            glb[name] = lower(value, namespace, compile=compile)
    closure = py.__closure__
    code = py.__code__
    if getattr(namespace, "branches", False) and "cond" in code.co_names:
        code = _branching_code(py)
    lowered: Any = types.FunctionType(code, glb, py.__name__, py.__defaults__, closure)
    lowered.__qualname__ = py.__qualname__
    lowered.__doc__ = py.__doc__
    lowered.__module__ = py.__module__
    setattr(lowered, _MARK, True)
    if compile is not None:
        lowered = compile(lowered)
    _CACHE[key] = lowered
    return lowered


def _referenced_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _referenced_names(const)
    return names


class _CondToBranch(ast.NodeTransformer):
    """``xp.cond(c, f, g, *args)`` -> ``f(*args) if c else g(*args)``."""

    def visit_Call(self, node: ast.Call) -> Any:
        self.generic_visit(node)
        func = node.func
        if (isinstance(func, ast.Attribute) and func.attr == "cond" and isinstance(func.value, ast.Name)
                and func.value.id == "xp" and len(node.args) >= 3 and not node.keywords):
            test, if_true, if_false, *args = node.args
            return ast.copy_location(ast.IfExp(
                test=test,
                body=ast.Call(func=if_true, args=list(args), keywords=[]),
                orelse=ast.Call(func=if_false, args=list(args), keywords=[])), node)
        return node


def _branching_code(py: Any) -> types.CodeType:
    """The code of ``py`` with its ``xp.cond`` calls as conditional expressions (only the branch
    taken is evaluated), compiled from its source with its file name and line numbers."""
    lines, first = inspect.getsourcelines(py)
    tree = ast.parse(textwrap.dedent("".join(lines)))
    (definition,) = tree.body
    definition.decorator_list = []
    tree = ast.fix_missing_locations(_CondToBranch().visit(tree))
    ast.increment_lineno(tree, first - 1)
    module = compile(tree, py.__code__.co_filename, "exec")
    return next(c for c in module.co_consts if isinstance(c, types.CodeType) and c.co_name == py.__name__)


def code_digest(*functions: Any) -> str:
    """A hex digest of the bytecode of ``functions`` and of everything they call, transitively:
    the functions their globals name (a numba dispatcher's ``py_func``), the math namespace
    ``xp`` they are lowered to (every function in it) and the constants they read. A compiled
    kernel cached under a name carrying it never outlives a change of any of them. The digest does
    not depend on where the sources lie (the code's file names are left out), so two installs of
    the same sources share their generated kernels."""
    digest = hashlib.sha256()
    seen: set[int] = set()
    for fn in functions:
        _digest(fn, digest, seen)
    return digest.hexdigest()


def _digest(obj: Any, digest: Any, seen: set[int]) -> None:
    py = getattr(obj, "py_func", obj)
    if id(py) in seen:
        return
    if isinstance(py, types.ModuleType):  # a math namespace: its functions
        seen.add(id(py))
        digest.update(repr(getattr(py, "name", py.__name__)).encode())
        for name in sorted(vars(py)):
            value = vars(py)[name]
            if callable(value):
                _digest(value, digest, seen)
            elif isinstance(value, (int, float, str)):
                digest.update(repr((name, value)).encode())
        return
    code = getattr(py, "__code__", None)
    if code is None:  # a builtin (math.sin...): its name
        digest.update(repr((getattr(py, "__module__", None), getattr(py, "__qualname__", None))).encode())
        return
    seen.add(id(py))
    digest.update(marshal.dumps(_without_file_name(code)))
    glb = getattr(py, "__globals__", {})
    for name in sorted(_referenced_names(code)):
        value = glb.get(name)
        if name == "xp" or callable(value):
            _digest(value, digest, seen)
        elif isinstance(value, (int, float, str)):
            digest.update(repr((name, value)).encode())


def _without_file_name(code: types.CodeType) -> types.CodeType:
    """``code`` and the code objects nested in it with an empty ``co_filename``."""
    consts = tuple(_without_file_name(c) if isinstance(c, types.CodeType) else c for c in code.co_consts)
    return code.replace(co_filename="", co_consts=consts)
