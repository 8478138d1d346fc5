"""The math namespaces a law is lowered to: NumPy arrays, Python floats, compiled scalars.

A law reads every mathematical function from the module-level name ``xp`` (see
:mod:`hybridnav.laws`). The functions here are the whole vocabulary:

``sin cos tan sqrt exp expm1 log tanh atan2 hypot abs floor minimum maximum clip where sinc
wrap_angle unwrap_like cond all take``, and the constants ``pi`` and ``inf``.

``where(c, a, b)`` is the conditional: on arrays it selects elementwise (both branches are
evaluated, so write them so both are finite), on floats it is ``a if c else b``; the interval
namespace of the verifier takes the hull of both branches where ``c`` is undecided.

``cond(c, if_true, if_false, *args)`` is ``where`` over the results of two laws called with
``args`` (each returning a value or a tuple of values of the same structure), for branches worth
skipping: on arrays both are evaluated and selected elementwise; in laws lowered to floats
(:data:`scalar_xp`, :func:`numba_xp`: namespaces with ``branches = True``) :func:`~hybridnav.laws.lower`
rewrites the call to ``if_true(*args) if c else if_false(*args)``, so only the branch taken runs.

``all(c)`` (every row of ``c`` holds; on floats ``bool(c)``) serves one purpose: an iteration
that freezes the rows it has finished may stop early, ``if xp.all(done): break``, when stopping
changes nothing. The interval namespace has no ``all`` (such iterations are not verified).

``take(table, index)`` reads a read-only 1-D parameter table (e.g. a transition table of a
discrete-event supervisor) at an integral index, given as a float (or an array of them on
NumPy); the caller keeps the index within the table. The verifier's interval namespace gives the
hull of the entries over the index interval.

- :data:`numpy_xp`: batched evaluation on arrays of shape ``(n,)`` (the reference);
- :data:`scalar_xp`: plain Python floats through :mod:`math` (no compiled code);
- :func:`numba_xp`: the same scalar functions compiled by numba (made on first use), so that
  laws lowered with it inline into generated kernels.
"""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np

__all__ = ["numpy_xp", "scalar_xp", "numba_xp", "wrap_angle", "unwrap_like"]

_TWO_PI = 2.0 * math.pi


def wrap_angle(a: Any) -> Any:
    """Angles mapped to (-pi, pi]: ``-((-a + pi) mod 2 pi - pi)`` (arrays or floats)."""
    return -np.mod(-np.asarray(a, dtype=float) + np.pi, _TWO_PI) + np.pi


def unwrap_like(a: Any, ref: Any) -> Any:
    """``a + 2 pi k`` with the integer ``k`` that brings it nearest ``ref`` (arrays or floats)."""
    a = np.asarray(a, dtype=float)
    return a + _TWO_PI * np.round((np.asarray(ref, dtype=float) - a) / _TWO_PI)


def _np_where(c: Any, a: Any, b: Any) -> Any:
    return np.where(c, a, b)


def _np_cond(c: Any, if_true: Any, if_false: Any, *args: Any) -> Any:
    a, b = if_true(*args), if_false(*args)
    if isinstance(a, tuple):
        return tuple(np.where(c, x, y) for x, y in zip(a, b))
    return np.where(c, a, b)


def _np_take(table: np.ndarray, index: Any) -> Any:
    return table[np.asarray(index).astype(np.intp)]


numpy_xp = types.SimpleNamespace(
    sin=np.sin, cos=np.cos, tan=np.tan, sqrt=np.sqrt, exp=np.exp, expm1=np.expm1, log=np.log, tanh=np.tanh,
    atan2=np.arctan2, hypot=np.hypot, abs=np.abs, floor=np.floor, minimum=np.minimum,
    maximum=np.maximum, clip=np.clip, where=_np_where, sinc=np.sinc, wrap_angle=wrap_angle,
    unwrap_like=unwrap_like, cond=_np_cond, all=np.all, take=_np_take, pi=math.pi, inf=math.inf, name="numpy",
)
"""NumPy: laws evaluated on arrays of shape ``(n,)``, elementwise."""


# ---------------------------------------------------------------- scalar (Python floats)
# Written once in plain Python; numba compiles these same functions for ``numba_xp``.

def _minimum(a, b):
    if a != a:  # NaN propagates as in numpy.minimum
        return a
    if b != b:
        return b
    return a if a <= b else b


def _maximum(a, b):
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


def _clip(a, lo, hi):
    # min(max(a, lo), hi) without the two calls; a NaN in ``a`` comes through, as numpy.clip
    a = lo if lo > a else a
    return hi if hi < a else a


def _where(c, a, b):
    return a if c else b


def _cond(c, if_true, if_false, *args):
    return if_true(*args) if c else if_false(*args)


def _sinc(x):
    y = math.pi * (1.0e-20 if x == 0.0 else x)  # as numpy.sinc
    return math.sin(y) / y


def _wrap_angle(a):
    return -((-a + math.pi) % _TWO_PI) + math.pi


def _unwrap_like(a, ref):
    return a + _TWO_PI * _round_half_even((ref - a) / _TWO_PI)


def _round_half_even(x):
    r = math.floor(x + 0.5)
    if r - x == 0.5 and r % 2.0 != 0.0:  # a tie: numpy.round goes to even
        r -= 1.0
    return r


def _abs(a):
    return abs(a)


def _all(c):
    return bool(c)


def _take(table, index):
    return table[int(index)]


def _floor(a):
    return float(math.floor(a))


_SCALAR_FUNCTIONS = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "sqrt": math.sqrt, "exp": math.exp, "expm1": math.expm1,
    "log": math.log, "tanh": math.tanh, "atan2": math.atan2, "hypot": math.hypot, "abs": _abs,
    "floor": _floor, "minimum": _minimum, "maximum": _maximum, "clip": _clip, "where": _where,
    "sinc": _sinc, "wrap_angle": _wrap_angle, "unwrap_like": _unwrap_like, "cond": _cond, "all": _all,
    "take": _take,
}

scalar_xp = types.SimpleNamespace(**_SCALAR_FUNCTIONS, pi=math.pi, inf=math.inf, name="scalar", branches=True)
"""Python floats through :mod:`math`: single runs without compiled code."""

_NUMBA_XP: types.ModuleType | None = None


def numba_xp() -> types.ModuleType:
    """The scalar functions compiled by numba, as a module (numba reads module attributes at
    compile time, so lowered laws call them directly). Imports numba on first call."""
    global _NUMBA_XP
    if _NUMBA_XP is None:
        import numba

        module = types.ModuleType("hybridnav_numba_xp")
        compiled: dict[str, Any] = {}
        # helpers first, so that the functions calling them see compiled versions
        helpers = {"_minimum": _minimum, "_maximum": _maximum, "_round_half_even": _round_half_even}
        for name, fn in (*helpers.items(), *_SCALAR_FUNCTIONS.items()):
            if getattr(fn, "__module__", None) == "math":
                setattr(module, name, fn)  # numba knows the math module's functions
                continue
            glb = {**fn.__globals__, **compiled}
            rebuilt = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__)
            compiled[fn.__name__] = numba.njit(error_model="numpy")(rebuilt)
            setattr(module, name, compiled[fn.__name__])
        module.pi = math.pi
        module.inf = math.inf
        module.name = "numba"
        module.branches = True
        _NUMBA_XP = module
    return _NUMBA_XP

