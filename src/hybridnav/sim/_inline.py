"""Law calls of the plain-Python closed loop written inline (the scalar target only).

In plain Python a call costs more than the arithmetic of a small law: the argument tuple, the
frame, the returned tuple and indexing it. :func:`inline_laws` replaces each statement
``a, b = law(args)`` or ``r = law(args)`` of the generated source whose function is straight-line
code (assignments to names, then one ``return``) by that code: its names renamed apart, its
parameters bound to the arguments (a tuple argument that the law only indexes by constants gives
its elements directly), the global names it reads bound at the module's top to new names
(``_g<k> = law.__globals__["name"]``, so the text depends on nothing but the loop's globals), and
the statement calls in the inlined code inlined in turn (the math namespace's ``clip``...).
A later ``x = r[k]`` of an inlined tuple reads its element's name. The same operations run in
the same order on the same floats, so results are bit-for-bit those of the calls.

The loop's module is generated once and cached as a file with its bytecode (see
:func:`hybridnav.sim._closed_loop.closed_loop`): this pass runs on a cache miss only.
"""

from __future__ import annotations

import ast
import builtins
import copy
import hashlib
import inspect
import textwrap
from pathlib import Path
from typing import Any

__all__ = ["inline_laws", "INLINER_DIGEST"]

#: Changes with this module's text: part of the cache key of the modules it rewrote.
INLINER_DIGEST = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]

#: Nesting of inlined calls (a law's law's math function...).
_MAX_DEPTH = 4


def inline_laws(source: str, glb: dict[str, Any], names: set[str]) -> str:
    """``source`` (a module whose functions call the laws ``names`` of ``glb``) with the
    statement calls of those laws inlined where they can be."""
    tree = ast.parse(source)
    inliner = _Inliner(glb)
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            node.body = inliner.rewrite(node.body, {name: ast.Name(name, ast.Load()) for name in names}, 0)
    first = next(i for i, node in enumerate(tree.body) if not isinstance(node, (ast.Import, ast.ImportFrom, ast.Expr)))
    tree.body[first:first] = inliner.alias_definitions()
    return ast.unparse(ast.fix_missing_locations(tree)) + "\n"


class _Inliner:
    def __init__(self, glb: dict[str, Any]):
        self.glb = glb
        self.laws: dict[int, _Law | None] = {}
        self.calls = 0
        self.aliases: dict[tuple[str, str, str | None], str] = {}  # (owner, name, attribute) -> alias
        self.values: dict[str, Any] = {}  # alias -> the object it names

    def law(self, fn: Any) -> _Law | None:
        if id(fn) not in self.laws:
            self.laws[id(fn)] = _Law.parse(fn)
        return self.laws[id(fn)]

    def alias(self, owner: str, name: str, attribute: str | None, value: Any) -> str:
        """A module-level name for ``owner.__globals__[name]`` (``.attribute``)."""
        key = (owner, name, attribute)
        if key not in self.aliases:
            self.aliases[key] = alias = f"_g{len(self.aliases)}"
            self.values[alias] = value
        return self.aliases[key]

    def alias_definitions(self) -> list[ast.stmt]:
        text = "".join(f"{alias} = {owner}.__globals__[{name!r}]" + (f".{attribute}" if attribute else "") + "\n"
                       for (owner, name, attribute), alias in self.aliases.items())
        return ast.parse(text).body

    def rewrite(self, statements: list[ast.stmt], callables: dict[str, ast.expr], depth: int) -> list[ast.stmt]:
        """``statements`` with the statement calls of ``callables`` (name -> the expression of the
        function at module level) inlined, blocks included."""
        out: list[ast.stmt] = []
        tuples: dict[str, list[str]] = {}  # a name holding an inlined tuple -> its elements' names
        for statement in statements:
            for field in ("body", "orelse"):
                block = getattr(statement, field, None)
                if isinstance(block, list) and block and isinstance(block[0], ast.stmt):
                    setattr(statement, field, self.rewrite(block, callables, depth))
            if not isinstance(statement, ast.Assign):
                tuples.clear()
                out.append(statement)
                continue
            element = _tuple_element(statement, tuples)
            for node in ast.walk(statement.targets[0]):
                if isinstance(node, ast.Name):
                    tuples.pop(node.id, None)
            if element is not None:
                out.append(element)
                continue
            call = _law_call(statement, callables)
            fn = self._function(callables[call.func.id]) if call is not None else None  # type: ignore[union-attr]
            law = self.law(fn) if fn is not None and depth < _MAX_DEPTH else None
            inlined = law.inline(statement, call, f"_l{self.calls}_", self, callables[call.func.id].id) \
                if law is not None else None  # type: ignore[union-attr]
            if inlined is None:
                out.append(statement)
                continue
            self.calls += 1
            body, elements, callees = inlined
            out.extend(self.rewrite(body, callees, depth + 1))
            if elements is not None:
                tuples[statement.targets[0].id] = elements  # type: ignore[union-attr]
        return out

    def _function(self, expr: ast.expr) -> Any:
        name = expr.id  # type: ignore[attr-defined]
        value = self.values.get(name, self.glb.get(name))
        return value if inspect.isfunction(value) else None


def _law_call(statement: ast.Assign, callables: dict[str, ast.expr]) -> ast.Call | None:
    """The call of ``statement`` when it is ``target = f(positional args)`` with ``f`` in ``callables``."""
    call = statement.value
    if len(statement.targets) != 1 or not isinstance(call, ast.Call):
        return None
    if (isinstance(call.func, ast.Name) and call.func.id in callables and not call.keywords
            and not any(isinstance(a, ast.Starred) for a in call.args)):
        target = statement.targets[0]
        if isinstance(target, ast.Name) or (isinstance(target, ast.Tuple)
                                            and all(isinstance(e, ast.Name) for e in target.elts)):
            return call
    return None


def _tuple_element(statement: ast.Assign, tuples: dict[str, list[str]]) -> ast.stmt | None:
    """``x = name[k]`` of a name holding an inlined tuple as ``x = <its k-th element's name>``."""
    value = statement.value
    if (len(statement.targets) == 1 and isinstance(statement.targets[0], ast.Name)
            and isinstance(value, ast.Subscript) and isinstance(value.value, ast.Name) and value.value.id in tuples
            and isinstance(value.slice, ast.Constant) and type(value.slice.value) is int):
        elements = tuples[value.value.id]
        if 0 <= value.slice.value < len(elements):
            return ast.Assign(targets=[ast.Name(statement.targets[0].id, ast.Store())],
                              value=ast.Name(elements[value.slice.value], ast.Load()))
    return None


class _Law:
    """A straight-line function: its parameters, its assignments and the expression it returns."""

    def __init__(self, fn: Any, params: list[str], body: list[ast.Assign], returned: ast.expr):
        self.fn, self.params, self.body, self.returned = fn, params, body, returned
        self.assigned = {n.id for s in body for n in ast.walk(s.targets[0]) if isinstance(n, ast.Name)}
        self.locals = set(params) | self.assigned

    @classmethod
    def parse(cls, fn: Any) -> _Law | None:
        """``None`` unless ``fn`` is a plain function of positional parameters whose body is
        assignments to names (or tuples of names) followed by one ``return``."""
        code = fn.__code__
        if fn.__closure__ or fn.__defaults__ or fn.__kwdefaults__ or code.co_flags & (
                inspect.CO_VARARGS | inspect.CO_VARKEYWORDS | inspect.CO_GENERATOR | inspect.CO_COROUTINE):
            return None
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
        except (OSError, TypeError, SyntaxError):  # no source (made by exec), or not a lone def
            return None
        if len(tree.body) != 1 or not isinstance(tree.body[0], ast.FunctionDef) or tree.body[0].name != code.co_name:
            return None
        definition = tree.body[0]
        args = definition.args
        if args.posonlyargs or args.kwonlyargs or args.vararg or args.kwarg or args.defaults:
            return None
        statements = list(definition.body)
        if statements and isinstance(statements[0], ast.Expr) and isinstance(statements[0].value, ast.Constant):
            statements = statements[1:]  # the docstring
        if not statements or not isinstance(statements[-1], ast.Return) or statements[-1].value is None:
            return None
        body = statements[:-1]
        if not all(isinstance(s, ast.Assign) and len(s.targets) == 1 and _names_only(s.targets[0]) for s in body):
            return None
        if any(isinstance(n, (ast.Lambda, ast.NamedExpr, ast.comprehension, ast.Yield, ast.YieldFrom, ast.Await,
                              ast.Global, ast.Nonlocal)) for s in statements for n in ast.walk(s)):
            return None
        return cls(fn, [a.arg for a in args.args], body, statements[-1].value)  # type: ignore[arg-type]

    def inline(self, statement: ast.Assign, call: ast.Call, prefix: str, inliner: _Inliner,
               owner: str) -> tuple[list[ast.stmt], list[str] | None, dict[str, ast.expr]] | None:
        """The statements replacing ``statement`` (``target = law(call args)``; ``owner`` names the
        law at module level), the names of the returned tuple's elements when the target is one
        name, and the functions the inlined code calls (by their new names); ``None`` when the call
        cannot be inlined."""
        if len(call.args) != len(self.params):
            return None
        bound: dict[str, ast.expr] = {}  # parameter -> what replaces it
        elements: dict[str, list[ast.expr]] = {}  # tuple parameter -> its elements
        prologue: list[ast.stmt] = []
        for param, arg in zip(self.params, call.args):
            if param not in self.assigned and isinstance(arg, (ast.Name, ast.Constant)):
                bound[param] = arg
            elif (param not in self.assigned and isinstance(arg, ast.Tuple) and not any(
                    isinstance(e, ast.Starred) for e in arg.elts) and self._indexed_only(param, len(arg.elts))
                  and all(isinstance(e, (ast.Name, ast.Constant)) for e in arg.elts)):
                elements[param] = list(arg.elts)
            else:  # evaluated once, in argument order
                prologue.append(ast.Assign(targets=[ast.Name(prefix + param, ast.Store())], value=arg))
        renamer = _Renamer(self, prefix, bound, elements, inliner, owner)
        try:
            body = prologue + [renamer.visit(copy.deepcopy(s)) for s in self.body]
            returned = renamer.visit(copy.deepcopy(self.returned))
        except NameError:  # a name the law does not define: left to fail as the call would
            return None
        target = statement.targets[0]
        names = None
        if isinstance(returned, ast.Tuple) and not any(isinstance(e, ast.Starred) for e in returned.elts):
            if isinstance(target, ast.Tuple) and len(target.elts) != len(returned.elts):
                return None
            temps = [f"{prefix}r{j}" for j in range(len(returned.elts))]
            body += [ast.Assign(targets=[ast.Name(t, ast.Store())], value=e) for t, e in zip(temps, returned.elts)]
            if isinstance(target, ast.Tuple):
                body += [ast.Assign(targets=[ast.Name(n.id, ast.Store())], value=ast.Name(t, ast.Load()))
                         for n, t in zip(target.elts, temps)]
            else:
                body.append(ast.Assign(targets=[ast.Name(target.id, ast.Store())],
                                       value=ast.Tuple([ast.Name(t, ast.Load()) for t in temps], ast.Load())))
                names = temps
        elif isinstance(target, ast.Tuple):
            return None
        else:
            body.append(ast.Assign(targets=[ast.Name(target.id, ast.Store())], value=returned))
        return body, names, renamer.callees

    def _indexed_only(self, param: str, size: int) -> bool:
        """Whether ``param`` is read only as ``param[k]`` with a constant ``0 <= k < size``."""
        indexed: set[int] = set()
        for node in [*self.body, self.returned]:
            for sub in ast.walk(node):
                if (isinstance(sub, ast.Subscript) and isinstance(sub.value, ast.Name) and sub.value.id == param
                        and isinstance(sub.slice, ast.Constant) and type(sub.slice.value) is int
                        and 0 <= sub.slice.value < size):
                    indexed.add(id(sub.value))
        return all(id(n) in indexed for node in [*self.body, self.returned] for n in ast.walk(node)
                   if isinstance(n, ast.Name) and n.id == param)


def _names_only(target: ast.expr) -> bool:
    return isinstance(target, ast.Name) or (isinstance(target, ast.Tuple) and all(_names_only(e) for e in target.elts))


class _Renamer(ast.NodeTransformer):
    """A law's locals renamed with a prefix, its parameters replaced, its globals read through
    module-level aliases."""

    def __init__(self, law: _Law, prefix: str, bound: dict[str, ast.expr], elements: dict[str, list[ast.expr]],
                 inliner: _Inliner, owner: str):
        self.law, self.prefix, self.bound, self.elements = law, prefix, bound, elements
        self.inliner, self.owner = inliner, owner
        self.callees: dict[str, ast.expr] = {}  # alias of a Python function the code calls -> its name

    def _global(self, name: str, attribute: str | None) -> ast.Name:
        value = self.law.fn.__globals__[name]
        if attribute is not None:
            value = getattr(value, attribute)
        alias = self.inliner.alias(self.owner, name, attribute, value)
        if inspect.isfunction(value):
            self.callees[alias] = ast.Name(alias, ast.Load())
        return ast.Name(alias, ast.Load())

    def visit_Attribute(self, node: ast.Attribute) -> Any:
        """``xp.name`` (a function or constant of the math namespace) as one name."""
        base = node.value
        if (isinstance(base, ast.Name) and base.id == "xp" and isinstance(node.ctx, ast.Load)
                and "xp" not in self.law.locals and "xp" in self.law.fn.__globals__
                and hasattr(self.law.fn.__globals__["xp"], node.attr)):
            return self._global("xp", node.attr)
        return self.generic_visit(node)

    def visit_Subscript(self, node: ast.Subscript) -> Any:
        if isinstance(node.value, ast.Name) and node.value.id in self.elements:
            return copy.deepcopy(self.elements[node.value.id][node.slice.value])  # type: ignore[attr-defined]
        return self.generic_visit(node)

    def visit_Name(self, node: ast.Name) -> Any:
        name = node.id
        if name in self.bound:
            return copy.deepcopy(self.bound[name])
        if name in self.law.locals:
            return ast.Name(self.prefix + name, node.ctx)
        if isinstance(node.ctx, ast.Load) and name in self.law.fn.__globals__:
            return self._global(name, None)
        if isinstance(node.ctx, ast.Load) and hasattr(builtins, name):
            return node
        raise NameError(name)
