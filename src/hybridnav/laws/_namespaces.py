"""The math namespaces a law is lowered to: NumPy arrays, Python floats, compiled scalars.

A law reads every mathematical function from the module-level name ``xp`` (see
:mod:`hybridnav.laws`). The functions here are the whole vocabulary:

``sin cos tan sqrt exp expm1 log tanh atan2 hypot abs floor minimum maximum clip where sinc
fresnel wrap_angle unwrap_like cond all take buffer``, and the constants ``pi`` and ``inf``.

``fresnel(x)`` returns the Fresnel integrals ``(S(x), C(x))`` (``int_0^x sin(pi t^2/2) dt`` and
the cosine one), as :func:`scipy.special.fresnel`: SciPy on arrays; on floats the Cephes
rational approximations written in Python (:func:`_fresnel`), which numba compiles too: equal to
SciPy's to the last bit for ``x^2 < 2.5625`` (every clothoid of a waypoint path), within 1e-11
up to ``|x| = 18000`` and 1e-5 beyond (SciPy reduces the large arguments more carefully).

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

``buffer(n, like)`` is a fresh container of ``n`` zeros that the law fills item by item
(``b[k] = value``, ``k`` an integer) and may return: a result of a fixed size that is not a
tuple, e.g. one value per ray of a ring. On NumPy each item is a column shaped like ``like``
(the array ``(n, *like.shape)``), on Python floats a list, compiled an array ``(n,)``. Only
floats go in (a condition as ``where(c, 1.0, 0.0)``). The verifier's interval namespace has no
``buffer`` (the laws that use one are not verified).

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


def _np_buffer(n: int, like: Any) -> np.ndarray:
    return np.zeros((n, *np.shape(like)))


def _np_fresnel(x: Any) -> tuple[Any, Any]:
    from scipy.special import fresnel  # imported on first use: scipy.special costs 0.3 s at start-up

    return fresnel(x)


numpy_xp = types.SimpleNamespace(
    sin=np.sin, cos=np.cos, tan=np.tan, sqrt=np.sqrt, exp=np.exp, expm1=np.expm1, log=np.log, tanh=np.tanh,
    atan2=np.arctan2, hypot=np.hypot, abs=np.abs, floor=np.floor, minimum=np.minimum,
    maximum=np.maximum, clip=np.clip, where=_np_where, sinc=np.sinc, wrap_angle=wrap_angle,
    unwrap_like=unwrap_like, cond=_np_cond, all=np.all, take=_np_take, fresnel=_np_fresnel, buffer=_np_buffer,
    pi=math.pi, inf=math.inf, name="numpy",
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


def _buffer(n, like):
    return [0.0] * n


def _array_buffer(n, like):
    # compiled: an array (a list of floats would be a reflected list, slow to pass around)
    return np.zeros(n)


# Cephes ``fresnl`` (S. L. Moshier), the approximations scipy.special.fresnel evaluates: rational
# functions of x^4 below x^2 = 2.5625, the auxiliary functions f, g of 1/(pi x^2)^2 above it.
_FRESNEL_SN = (-2.99181919401019853726e3, 7.08840045257738576863e5, -6.29741486205862506537e7,
               2.54890880573376359104e9, -4.42979518059697779103e10, 3.18016297876567817986e11)
_FRESNEL_SD = (1.0, 2.81376268889994315696e2, 4.55847810806532581675e4, 5.17343888770096400730e6,
               4.19320245898111231129e8, 2.24411795645340920940e10, 6.07366389490084639049e11)
_FRESNEL_CN = (-4.98843114573573548651e-8, 9.50428062829859605134e-6, -6.45191435683965050962e-4,
               1.88843319396703850064e-2, -2.05525900955013891793e-1, 9.99999999999999998822e-1)
_FRESNEL_CD = (3.99982968972495980367e-12, 9.15439215774657478799e-10, 1.25001862479598821474e-7,
               1.22262789024179030997e-5, 8.68029542941784300606e-4, 4.12142090722199792936e-2,
               1.00000000000000000118e0)
_FRESNEL_FN = (4.21543555043677546506e-1, 1.43407919780758885261e-1, 1.15220955073585758835e-2,
               3.45017939782574027900e-4, 4.63613749287867322088e-6, 3.05568983790257605827e-8,
               1.02304514164907233465e-10, 1.72010743268161828879e-13, 1.34283276233062758925e-16,
               3.76329711269987889006e-20)
_FRESNEL_FD = (1.0, 7.51586398353378947175e-1, 1.16888925859191382142e-1, 6.44051526508858611005e-3,
               1.55934409164153020873e-4, 1.84627567348930545870e-6, 1.12699224763999035261e-8,
               3.60140029589371370404e-11, 5.88754533621578410010e-14, 4.52001434074129701496e-17,
               1.25443237090011264384e-20)
_FRESNEL_GN = (5.04442073643383265887e-1, 1.97102833525523411709e-1, 1.87648584092575249293e-2,
               6.84079380915393090172e-4, 1.15138826111884280931e-5, 9.82852443688422223854e-8,
               4.45344415861750144738e-10, 1.08268041139020870318e-12, 1.37555460633261799868e-15,
               8.36354435630677421531e-19, 1.86958710162783235106e-22)
_FRESNEL_GD = (1.0, 1.47495759925128324529e0, 3.37748989120019970451e-1, 2.53603741420338795122e-2,
               8.14679107184306179049e-4, 1.27545075667729118702e-5, 1.04314589657571990585e-7,
               4.60680728146520428211e-10, 1.10273215066240270757e-12, 1.38796531259578871258e-15,
               8.39158816283118707363e-19, 1.86958710162783236342e-22)


def _polynomial(t, coefficients):
    value = coefficients[0]
    for k in range(1, len(coefficients)):
        value = value * t + coefficients[k]
    return value


def _fresnel(xxa):
    x = abs(xxa)
    x2 = x * x
    if x2 < 2.5625:
        t = x2 * x2
        ss = x * x2 * _polynomial(t, _FRESNEL_SN) / _polynomial(t, _FRESNEL_SD)
        cc = x * _polynomial(t, _FRESNEL_CN) / _polynomial(t, _FRESNEL_CD)
    elif x > 36974.0:  # the terms past 1/2 are below the double precision
        cc = 0.5
        ss = 0.5
    else:
        t = math.pi * x2
        u = 1.0 / (t * t)
        t = 1.0 / t
        f = 1.0 - u * _polynomial(u, _FRESNEL_FN) / _polynomial(u, _FRESNEL_FD)
        g = t * _polynomial(u, _FRESNEL_GN) / _polynomial(u, _FRESNEL_GD)
        t = 0.5 * math.pi * x2
        c = math.cos(t)
        s = math.sin(t)
        t = math.pi * x
        cc = 0.5 + (f * s - g * c) / t
        ss = 0.5 - (f * c + g * s) / t
    if xxa < 0.0:
        return -ss, -cc
    return ss, cc


_SCALAR_FUNCTIONS = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "sqrt": math.sqrt, "exp": math.exp, "expm1": math.expm1,
    "log": math.log, "tanh": math.tanh, "atan2": math.atan2, "hypot": math.hypot, "abs": _abs,
    "floor": _floor, "minimum": _minimum, "maximum": _maximum, "clip": _clip, "where": _where,
    "sinc": _sinc, "wrap_angle": _wrap_angle, "unwrap_like": _unwrap_like, "cond": _cond, "all": _all,
    "take": _take, "fresnel": _fresnel, "buffer": _buffer,
}

#: The compiled namespace's own versions of scalar functions (where a Python list would not do).
_NUMBA_FUNCTIONS = {"buffer": _array_buffer}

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
        helpers = {"_minimum": _minimum, "_maximum": _maximum, "_round_half_even": _round_half_even,
                   "_polynomial": _polynomial}
        for name, fn in (*helpers.items(), *{**_SCALAR_FUNCTIONS, **_NUMBA_FUNCTIONS}.items()):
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

