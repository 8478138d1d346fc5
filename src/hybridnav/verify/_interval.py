"""Interval arrays on crival (``ival``): IEEE 1788 intervals over NumPy arrays, correctly rounded.

:class:`IVal` wraps ``ival.Interval`` so that it mixes with Python floats and with the Taylor
series of :mod:`hybridnav.verify._jet` under the arithmetic operators (``ival.Interval`` raises on
unknown operands instead of returning ``NotImplemented``). Every operation goes through crival,
which rounds each end outward (tightly); the few helpers written here (sums along an axis, the
midpoint) say how they stay rigorous.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from typing import Any, Self

import ival
import numpy as np

__all__ = [
    "PI",
    "TWO_PI",
    "IBool",
    "IVal",
    "NotSmooth",
    "as_ival",
    "backend",
    "iadd",
    "idiv",
    "imul",
    "isqr",
    "isub",
]

_new = object.__new__

_BACKEND = {"kernels": True}


class backend:
    """Context manager choosing the basic-operation backend: the compiled kernels (default) or
    crival for everything (the reference the tests compare with).

    >>> with backend(kernels=False):
    ...     pass
    """

    def __init__(self, *, kernels: bool):
        self.kernels = kernels
        self.saved = _BACKEND["kernels"]

    def __enter__(self) -> Self:
        _BACKEND["kernels"] = self.kernels
        return self

    def __exit__(self, *exc: object) -> None:
        _BACKEND["kernels"] = self.saved


def kernels_enabled() -> bool:
    return _BACKEND["kernels"]
_U = 2.0**-53  # unit roundoff of binary64


class NotSmooth(ArithmeticError):
    """A Taylor series or derivative was asked of a function that is not smooth on the interval
    (``abs``/``min``/``max`` at a kink, ``wrap_angle`` across ±pi, a division by an interval
    holding 0)."""


def _iv(lo: Any, hi: Any) -> ival.Interval:
    """An ``ival.Interval`` on two float64 arrays (or floats) without checks."""
    obj = _new(ival.Interval)
    obj.lo, obj.hi = lo, hi
    return obj


def ival_op(fn: Any, *args: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Apply a crival function to ``(lo, hi)`` pairs; returns ``(lo, hi)`` as arrays.

    crival's elementwise functions (``ival.sin``, ``ival.atan2``, ...) on float64 arrays of one
    shape are called in its C library directly (:func:`_direct`), the others through crival."""
    direct = _DIRECT.get(fn)
    if direct is None:
        direct = _DIRECT[fn] = _direct(fn)
    if direct:
        out = _call_direct(direct, args)
        if out is not None:
            return out
    r = fn(*(_iv(lo, hi) for lo, hi in args))
    return np.asarray(r.lo, dtype=float), np.asarray(r.hi, dtype=float)


_DIRECT: dict[Any, Any] = {}  # crival function -> its C function (False: none)
_addressof = ctypes.addressof
_from_buffer = ctypes.c_char.from_buffer


def _direct(fn: Any) -> Any:
    """The C function of crival's elementwise function ``fn`` (``ival_<name>(lo, hi, [lo2, hi2,]
    out_lo, out_hi, n)`` on double arrays, which crival's Python function calls with the same
    arrays), or ``False`` where ``fn`` is not one."""
    name = getattr(fn, "__name__", None)
    arity = 1 if name in _CRIVAL_UNARY else 2 if name in _CRIVAL_BINARY else 0
    # crival makes each of them from one template (ival.sin's and ival.atan2's code)
    template = ival.sin if arity == 1 else ival.atan2
    if not arity or getattr(ival, name, None) is not fn or getattr(fn, "__code__", None) is not template.__code__:
        return False
    cf = getattr(_crival_library(), "ival_" + name, None)
    if cf is None:
        return False
    cf.argtypes = [ctypes.c_void_p] * (2 * arity + 2) + [ctypes.c_size_t]
    cf.restype = None
    return cf


_CRIVAL_UNARY = frozenset({"sin", "cos", "tan", "exp", "expm1", "log", "log1p", "sqrt", "tanh", "atan",
                           "asin", "acos", "sinh", "cosh", "sqr", "recip", "cbrt"})
_CRIVAL_BINARY = frozenset({"atan2", "hypot", "min", "max"})
_LIBRARY: list[Any] = []


def _crival_library() -> Any:
    """crival's C library, loaded by ctypes (its own handle: crival's function objects are left
    as they are)."""
    if not _LIBRARY:
        _LIBRARY.append(ctypes.CDLL(ival.library_path))
    return _LIBRARY[0]


def _address(a: np.ndarray) -> int:
    try:
        return _addressof(_from_buffer(a))
    except TypeError:  # a read-only array
        return a.ctypes.data


def _call_direct(cf: Any, args: Sequence[tuple[Any, Any]]) -> tuple[np.ndarray, np.ndarray] | None:
    """``cf`` on the pairs when every end is a C-contiguous float64 array of one shape (else
    ``None``: crival's own path broadcasts)."""
    shape = None
    for lo, hi in args:
        for a in (lo, hi):
            if type(a) is not _ND or a.dtype is not _F64 or not a.flags.c_contiguous:
                return None
            if shape is None:
                shape = a.shape
            elif a.shape != shape:
                return None
    olo = np.empty(shape)
    ohi = np.empty(shape)
    if olo.size:
        cf(*[_address(a) for pair in args for a in pair], _addressof(_from_buffer(olo)),
           _addressof(_from_buffer(ohi)), olo.size)
    return olo, ohi


_F64 = np.dtype(np.float64)
_OPS = {"add": (0, ival.Interval.__add__), "sub": (1, ival.Interval.__sub__),
        "mul": (2, ival.Interval.__mul__), "div": (3, ival.Interval.__truediv__)}


_ELEMENTWISE: list[Any] = [None]  # the compiled kernel's numba dispatcher, loaded on first use


def _elementwise() -> Any:
    """The numba dispatcher of :func:`~hybridnav.verify._kernels.elementwise` (called directly:
    the lazy kernel's wrapper would add a Python call to every interval operation)."""
    from hybridnav._numba import Kernel, compiled
    from hybridnav.verify import _kernels

    kernel = _kernels.elementwise
    _ELEMENTWISE[0] = compiled(kernel) if isinstance(kernel, Kernel) else kernel
    return _ELEMENTWISE[0]


_ND = np.ndarray


def _flat(x: np.ndarray) -> np.ndarray:
    """``x`` as a contiguous 1-D float64 array (a view of it when it is contiguous float64)."""
    return x.ravel() if x.dtype is _F64 else np.ascontiguousarray(x, dtype=float).reshape(-1)


def _pair_op(name: str, a: tuple[np.ndarray, np.ndarray],
             b: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    code, fn = _OPS[name]
    return _pair_code(code, fn, a, b)


def _pair_code(code: int, fn: Any, a: tuple[np.ndarray, np.ndarray],
               b: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The elementwise kernel's operation ``code`` (crival's ``fn`` without the kernels)."""
    if not _BACKEND["kernels"]:
        return ival_op(fn, a, b)
    elementwise = _ELEMENTWISE[0] or _elementwise()
    alo, ahi = a
    blo, bhi = b
    if type(alo) is not _ND or type(ahi) is not _ND:
        alo, ahi = np.asarray(alo, dtype=float), np.asarray(ahi, dtype=float)
    if type(blo) is not _ND or type(bhi) is not _ND:
        blo, bhi = np.asarray(blo, dtype=float), np.asarray(bhi, dtype=float)
    sa, sb = alo.shape, blo.shape
    # the kernel broadcasts a side holding a single value; other shapes are broadcast here
    if sa == sb or (blo.size == 1 and len(sa) >= len(sb)):
        shape = sa
    elif alo.size == 1 and len(sb) >= len(sa):
        shape = sb
    else:
        shape = np.broadcast_shapes(sa, sb)
        if sa != shape and alo.size != 1:
            alo, ahi = np.broadcast_to(alo, shape), np.broadcast_to(ahi, shape)
        if sb != shape and blo.size != 1:
            blo, bhi = np.broadcast_to(blo, shape), np.broadcast_to(bhi, shape)
    olo = np.empty(shape)
    ohi = np.empty(shape)
    f64 = _F64  # (_flat inlined: one call less per operand)
    elementwise(code, alo.ravel() if alo.dtype is f64 else _flat(alo), ahi.ravel() if ahi.dtype is f64 else _flat(ahi),
                blo.ravel() if blo.dtype is f64 else _flat(blo), bhi.ravel() if bhi.dtype is f64 else _flat(bhi),
                olo if len(shape) == 1 else olo.reshape(-1), ohi if len(shape) == 1 else ohi.reshape(-1))
    return olo, ohi


_ADD, _SUB, _MUL, _DIV = (_OPS[k] for k in ("add", "sub", "mul", "div"))


def iadd(a, b):
    """Outward-rounded ``a + b`` on ``(lo, hi)`` pairs (broadcasting)."""
    return _pair_code(0, _ADD[1], a, b)


def isub(a, b):
    """Outward-rounded ``a - b`` on ``(lo, hi)`` pairs (broadcasting)."""
    return _pair_code(1, _SUB[1], a, b)


def imul(a, b):
    """Outward-rounded ``a * b`` on ``(lo, hi)`` pairs (broadcasting)."""
    return _pair_code(2, _MUL[1], a, b)


def idiv(a, b):
    """Outward-rounded ``a / b`` on ``(lo, hi)`` pairs (entire where ``b`` holds 0)."""
    return _pair_code(3, _DIV[1], a, b)


def isqr(a):
    """Tight outward-rounded ``a^2`` on a ``(lo, hi)`` pair."""
    if not _BACKEND["kernels"]:
        return ival_op(ival.sqr, a)
    elementwise = _ELEMENTWISE[0] or _elementwise()
    alo = np.ascontiguousarray(a[0], dtype=float)
    ahi = np.ascontiguousarray(a[1], dtype=float)
    olo = np.empty(alo.shape)
    ohi = np.empty(alo.shape)
    elementwise(4, alo.reshape(-1), ahi.reshape(-1), alo.reshape(-1)[:1], ahi.reshape(-1)[:1],
                olo.reshape(-1), ohi.reshape(-1))
    return olo, ohi


def sum_axis(lo: np.ndarray, hi: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Rigorous outward sum of intervals along ``axis``.

    The float sum ``s`` of ``n`` terms (NumPy's pairwise or recursive summation, round to nearest)
    is within ``gamma_(n-1) * sum |x_i|`` of the exact sum (Higham, *Accuracy and Stability*, §4.2;
    additions are exact on underflow). The bound is widened by a factor 2 and each end moved one
    more ulp outward, so the result encloses the exact sum of every choice of terms.
    """
    n = lo.shape[axis]
    if n == 1:
        return np.take(lo, 0, axis=axis), np.take(hi, 0, axis=axis)
    k = 2.0 * n * _U
    s_lo = np.sum(lo, axis=axis)
    s_hi = np.sum(hi, axis=axis)
    e_lo = k * np.sum(np.abs(lo), axis=axis)
    e_hi = k * np.sum(np.abs(hi), axis=axis)
    with np.errstate(invalid="ignore"):
        return (np.nextafter(s_lo - e_lo, -np.inf), np.nextafter(s_hi + e_hi, np.inf))


class IVal:
    """An array of intervals ``[lo, hi]`` (float64 arrays of one shape, or floats).

    Parameters
    ----------
    lo, hi : float or array_like
        Ends; ``hi`` defaults to ``lo`` (a point). Not rounded: give doubles (decimal data belong
        in the model as the doubles the simulator uses).
    """

    __slots__ = ("hi", "lo")
    __array_priority__ = 2000

    def __init__(self, lo: Any, hi: Any = None):
        lo_a = np.asarray(lo, dtype=float)
        hi_a = lo_a if hi is None else np.asarray(hi, dtype=float)
        lo_a, hi_a = np.broadcast_arrays(lo_a, hi_a)
        if np.any(~(lo_a <= hi_a)):
            raise ValueError("IVal: every interval needs lo <= hi (no NaN)")
        self.lo = np.array(lo_a, dtype=float)
        self.hi = np.array(hi_a, dtype=float)

    @classmethod
    def raw(cls, lo: np.ndarray, hi: np.ndarray) -> IVal:
        """Wrap two arrays without copying or checking."""
        obj = _new(cls)
        obj.lo, obj.hi = lo, hi
        return obj

    # ---- shape and measures
    @property
    def shape(self) -> tuple[int, ...]:
        return np.shape(self.lo)

    def __len__(self) -> int:
        return len(self.lo)

    def __getitem__(self, k: Any) -> IVal:
        return IVal.raw(self.lo[k], self.hi[k])

    @property
    def mid(self) -> np.ndarray:
        """A float inside each interval (``lo + (hi - lo) / 2`` clipped into ``[lo, hi]``)."""
        with np.errstate(invalid="ignore", over="ignore"):
            m = 0.5 * self.lo + 0.5 * self.hi
        return np.clip(np.where(np.isfinite(m), m, 0.0), self.lo, self.hi)

    @property
    def wid(self) -> np.ndarray:
        """Width, rounded up."""
        return np.nextafter(self.hi - self.lo, np.inf)

    @property
    def rad(self) -> np.ndarray:
        """Half-width, rounded up."""
        return np.nextafter(0.5 * (self.hi - self.lo), np.inf)

    @property
    def mag(self) -> np.ndarray:
        """``max |x|`` over the interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def __repr__(self) -> str:
        return f"IVal(lo={self.lo!r}, hi={self.hi!r})"

    # ---- arithmetic through crival
    def _bin(self, name: str, other: Any, swap: bool = False) -> Any:
        if isinstance(other, IVal):
            o = other
        elif isinstance(other, (int, float, np.floating, np.integer, np.ndarray)):
            o = IVal.raw(np.asarray(other, dtype=float), np.asarray(other, dtype=float))
        else:
            return NotImplemented
        a, b = (o, self) if swap else (self, o)
        code, fn = _OPS[name]
        lo, hi = _pair_code(code, fn, (a.lo, a.hi), (b.lo, b.hi))
        return IVal.raw(lo, hi)

    def __add__(self, o: Any) -> Any:
        return self._bin("add", o)

    def __radd__(self, o: Any) -> Any:
        return self._bin("add", o, True)

    def __sub__(self, o: Any) -> Any:
        return self._bin("sub", o)

    def __rsub__(self, o: Any) -> Any:
        return self._bin("sub", o, True)

    def __mul__(self, o: Any) -> Any:
        return self._bin("mul", o)

    def __rmul__(self, o: Any) -> Any:
        return self._bin("mul", o, True)

    def __truediv__(self, o: Any) -> Any:
        return self._bin("div", o)

    def __rtruediv__(self, o: Any) -> Any:
        return self._bin("div", o, True)

    def __neg__(self) -> IVal:
        return IVal.raw(-self.hi, -self.lo)

    def __pos__(self) -> IVal:
        return self

    def __abs__(self) -> IVal:
        lo, hi = ival_op(ival.Interval.__abs__, (self.lo, self.hi))
        return IVal.raw(lo, hi)

    def __pow__(self, p: int) -> IVal:
        if not isinstance(p, (int, np.integer)) or p < 0:
            raise TypeError("IVal ** p needs a non-negative integer p")
        if p == 2:
            return IVal.raw(*isqr((self.lo, self.hi)))
        lo, hi = ival_op(lambda x: ival.pown(x, int(p)), (self.lo, self.hi))
        return IVal.raw(lo, hi)

    # ---- set operations
    def hull(self, o: IVal) -> IVal:
        return IVal.raw(np.minimum(self.lo, o.lo), np.maximum(self.hi, o.hi))

    def intersect(self, o: IVal) -> IVal:
        """Intersection; NaN ends where it is empty."""
        lo = np.maximum(self.lo, o.lo)
        hi = np.minimum(self.hi, o.hi)
        bad = lo > hi
        return IVal.raw(np.where(bad, np.nan, lo), np.where(bad, np.nan, hi))

    def subset_of(self, o: IVal) -> np.ndarray:
        return (self.lo >= o.lo) & (self.hi <= o.hi)

    # ---- comparisons: three-valued (see IBool)
    def _cmp(self, other: Any, strict: bool, flip: bool) -> IBool:
        """``self > other`` (``>=`` unless ``strict``), or ``other > self`` when ``flip``."""
        o = as_ival(other.value() if hasattr(other, "value") and not isinstance(other, IVal) else other)
        a, b = (o, self) if flip else (self, o)
        if strict:
            return IBool(a.lo > b.hi, a.hi > b.lo)
        return IBool(a.lo >= b.hi, a.hi >= b.lo)

    def __gt__(self, o: Any) -> IBool:
        return self._cmp(o, True, False)

    def __ge__(self, o: Any) -> IBool:
        return self._cmp(o, False, False)

    def __lt__(self, o: Any) -> IBool:
        return self._cmp(o, True, True)

    def __le__(self, o: Any) -> IBool:
        return self._cmp(o, False, True)

    def __eq__(self, o: Any) -> IBool:  # type: ignore[override]
        o = as_ival(o)
        return IBool((self.lo == self.hi) & (o.lo == o.hi) & (self.lo == o.lo),
                     (self.lo <= o.hi) & (o.lo <= self.hi))

    def __ne__(self, o: Any) -> IBool:  # type: ignore[override]
        return ~(self == o)

    __hash__ = object.__hash__


class IBool:
    """A three-valued comparison result over interval arrays: ``must`` where it holds for every
    point of the intervals, ``may`` where it holds for some (``must`` implies ``may``).

    ``&``, ``|``, ``~`` combine soundly; ``bool()`` is refused (a law must not branch on an
    interval: use ``xp.where``, which takes the hull of both branches where undecided).
    """

    __slots__ = ("may", "must")
    __array_ufunc__ = None  # ``ndarray & IBool``: NumPy defers to ``IBool.__rand__``

    def __init__(self, must: Any, may: Any):
        self.must = np.asarray(must, dtype=bool)
        self.may = np.asarray(may, dtype=bool) | self.must

    @staticmethod
    def of(c: Any) -> IBool:
        return c if isinstance(c, IBool) else IBool(c, c)

    @property
    def decided(self) -> np.ndarray:
        return self.must | ~self.may

    def __and__(self, o: Any) -> IBool:
        o = IBool.of(o)
        return IBool(self.must & o.must, self.may & o.may)

    __rand__ = __and__

    def __or__(self, o: Any) -> IBool:
        o = IBool.of(o)
        return IBool(self.must | o.must, self.may | o.may)

    __ror__ = __or__

    def __invert__(self) -> IBool:
        return IBool(~self.may, ~self.must)

    def __bool__(self) -> bool:
        raise TypeError("an interval comparison has no single truth value: use xp.where")

    def __repr__(self) -> str:
        return f"IBool(must={self.must!r}, may={self.may!r})"


def as_ival(x: Any) -> IVal:
    """``x`` as an :class:`IVal` (a float becomes the point interval)."""
    if isinstance(x, IVal):
        return x
    a = np.asarray(x, dtype=float)
    return IVal.raw(a, a)


_PI_HI = math.nextafter(math.pi, math.inf)
PI = IVal.raw(np.asarray(math.pi), np.asarray(_PI_HI))
"""An enclosure of pi (``math.pi`` is the double just below it)."""
TWO_PI = IVal.raw(np.asarray(2.0 * math.pi), np.asarray(2.0 * _PI_HI))
"""An enclosure of 2 pi."""


def unary(name: str, x: IVal) -> IVal:
    """crival's ``name`` (``sin``, ``cos``, ``exp``, ``sqrt``, ``tanh``, ``atan``...) elementwise."""
    lo, hi = ival_op(getattr(ival, name), (x.lo, x.hi))
    return IVal.raw(lo, hi)


def binary(name: str, x: IVal, y: IVal) -> IVal:
    """crival's ``name`` (``atan2``, ``min``, ``max``) elementwise."""
    lo, hi = ival_op(getattr(ival, name), (x.lo, x.hi), (y.lo, y.hi))
    return IVal.raw(lo, hi)


def wrap_angle_shift(x: IVal) -> tuple[IVal, np.ndarray]:
    """``x - 2 pi k`` with ``k = round(mid / 2 pi)``, and whether that lies inside (-pi, pi).

    Returns
    -------
    shifted : IVal
    inside : ndarray of bool
        Where the shifted interval is certainly inside (-pi, pi) (then it is ``wrap_angle(x)``).
    """
    inside = (x.lo > -math.pi) & (x.hi < math.pi)
    if np.all(inside):  # k = 0 (the common case: no shift to compute)
        return x, inside
    k = np.round(x.mid / (2.0 * math.pi))
    shifted = x - TWO_PI * IVal.raw(k, k)
    inside = (shifted.lo > -math.pi) & (shifted.hi < math.pi)
    return shifted, inside


def components(lo: np.ndarray, hi: np.ndarray) -> tuple[IVal, ...]:
    """The columns of boxes ``lo, hi (N, d)`` as ``d`` intervals of shape ``(N,)``."""
    # contiguous columns: the kernels take them without a copy at every operation
    return tuple(IVal.raw(np.ascontiguousarray(lo[:, k]), np.ascontiguousarray(hi[:, k]))
                 for k in range(lo.shape[1]))


def stack_bounds(comps: Sequence[Any], N: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``lo, hi (N, d)`` of ``d`` components (intervals or floats, broadcast to ``(N,)``)."""
    lo = np.empty((N, len(comps)))
    hi = np.empty((N, len(comps)))
    for k, c in enumerate(comps):
        c = c if isinstance(c, IVal) else IVal.raw(np.asarray(c, float), np.asarray(c, float))
        lo[:, k] = np.broadcast_to(c.lo, (N,))
        hi[:, k] = np.broadcast_to(c.hi, (N,))
    return lo, hi
