"""Taylor-mode automatic differentiation with interval coefficients.

A :class:`Jet` is a truncated Taylor series in time, ``a(t) = sum_n a_n t^n`` for ``n <= K``,
whose coefficients are *dual numbers*: each coefficient carries its value and its first
derivatives with respect to ``m`` chosen inputs (the initial state, for Lohner's method). All
coefficients are intervals (crival, outward rounding). Batched: a Jet holds ``B`` independent
series at once.

Storage: ``lo, hi`` arrays of shape ``(K + 1, B, D)`` with ``D = 1 + m``; ``[n, b, 0]`` is the
``n``-th coefficient of series ``b`` and ``[n, b, 1 + k]`` its derivative with respect to input
``k``.

Field code runs on Jets unchanged (operators plus the namespace functions), so the Taylor
coefficients ``f^[i]`` of an ODE solution and their Jacobians come from the same code as the
simulation (see :func:`ode_taylor`). Functions that are not smooth on the current interval
(``abs``/``min``/``max`` at a kink, ``wrap_angle`` or ``atan2`` across the branch cut) raise
:class:`~hybridnav.verify._interval.NotSmooth` when asked for derivatives; at order 1 without
dual parts (a Lie derivative) ``abs``/``min``/``max`` return the Clarke hull of the one-sided
derivatives instead, which bounds the Dini derivatives; inside :func:`clarke_jacobians` so do
order-0 Jets with dual parts (a Jacobian over a box: the hull of both sides' gradients holds
Clarke's generalized Jacobian, for which Lebourg's mean-value theorem holds).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import ival
import numpy as np

from hybridnav.verify import _kernels as kern
from hybridnav.verify._interval import (
    IVal,
    NotSmooth,
    as_ival,
    iadd,
    idiv,
    imul,
    isub,
    ival_op,
    kernels_enabled,
    sum_axis,
    wrap_angle_shift,
)

__all__ = ["Jet", "clarke_jacobians", "ode_taylor"]

_CLARKE = contextvars.ContextVar("clarke_jacobians", default=False)


@contextlib.contextmanager
def clarke_jacobians() -> Iterator[None]:
    """Within this context ``abs``/``minimum``/``maximum`` of order-0 Jets with dual parts at a
    kink give the interval hull of both sides' gradients (which holds the Clarke generalized
    Jacobian of the composed function, by Clarke's chain rule) instead of raising ``NotSmooth``:
    for Jacobians of a Lipschitz field over a box, bounding differences by Lebourg's mean-value
    theorem ``f(y) - f(x) in co df([x, y]) (y - x)``."""
    token = _CLARKE.set(True)
    try:
        yield
    finally:
        _CLARKE.reset(token)

Pair = tuple[np.ndarray, np.ndarray]


# the outward-rounded pair operations themselves (no wrapper call per operation)
_mul = imul
_add = iadd
_sub = isub
_div = idiv


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def _value_enclosure(name: str, j: Jet) -> tuple[np.ndarray, np.ndarray]:
    """crival's enclosure of ``name`` on the constant terms (B,)."""
    return ival_op(getattr(ival, name), (_c(j.lo[0, :, 0]), _c(j.hi[0, :, 0])))


def _fn(name: str, a: Pair) -> Pair:
    return ival_op(getattr(ival, name), a)


def _sl(a: Pair, k: Any) -> Pair:
    return a[0][k], a[1][k]


def _neg(a: Pair) -> Pair:
    return -a[1], -a[0]


def _cmul(a: Pair, b: Pair) -> Pair:
    """Dual products ``(a_v b_v, a_v b_g + a_g b_v)`` over the last axis (broadcasting).

    When either side has no dual part (last axis of length 1) the plain broadcast product is
    already the dual product.
    """
    if a[0].shape[-1] == 1 or b[0].shape[-1] == 1:
        return _mul(a, b)
    x = _mul(_sl(a, (..., slice(0, 1))), b)
    y = _mul(_sl(a, (..., slice(1, None))), _sl(b, (..., slice(0, 1))))
    lo, hi = x
    lo[..., 1:], hi[..., 1:] = _add(_sl(x, (..., slice(1, None))), y)
    return lo, hi


def _cdiv(a: Pair, b: Pair) -> Pair:
    """Dual quotients: value ``a_v / b_v``, derivative ``(a_g - q_v b_g) / b_v``."""
    if b[0].shape[-1] == 1:
        return _div(a, b)
    bv = _sl(b, (..., slice(0, 1)))
    q = _div(_sl(a, (..., slice(0, 1))), bv)
    qb = _mul(q, _sl(b, (..., slice(1, None))))
    num = _neg(qb) if a[0].shape[-1] == 1 else _sub(_sl(a, (..., slice(1, None))), qb)
    qg = _div(num, bv)
    shape = np.broadcast_shapes(q[0].shape[:-1], qg[0].shape[:-1])
    return (np.concatenate([np.broadcast_to(q[0], shape + (1,)), qg[0]], axis=-1),
            np.concatenate([np.broadcast_to(q[1], shape + (1,)), qg[1]], axis=-1))


def _chain(value: Pair, slope: Pair, a0: Pair) -> Pair:
    """The dual number ``(f(a_v), f'(a_v) a_g)`` from the value and slope enclosures."""
    if a0[0].shape[-1] == 1:
        return value
    g = _mul(slope, _sl(a0, (..., slice(1, None))))
    return np.concatenate([value[0], g[0]], axis=-1), np.concatenate([value[1], g[1]], axis=-1)


def _const_pair(c: Any) -> Pair:
    """A constant (float or IVal of shape () or (B,)) as ``(lo, hi)`` of shape (B,) or ()."""
    iv = as_ival(c)
    return np.asarray(iv.lo, dtype=float), np.asarray(iv.hi, dtype=float)


_CAUCHY_CACHE: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _cauchy_index(K: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index pairs ``(i, n - i)`` for ``n = 0..K`` (grouped by ``n``) and the group starts."""
    if K not in _CAUCHY_CACHE:
        ia, ib, starts = [], [], []
        for n in range(K + 1):
            starts.append(len(ia))
            for i in range(n + 1):
                ia.append(i)
                ib.append(n - i)
        _CAUCHY_CACHE[K] = (np.array(ia), np.array(ib), np.array(starts))
    return _CAUCHY_CACHE[K]


def _segment_sum(p: Pair, starts: np.ndarray) -> Pair:
    """Rigorous sums of consecutive groups along axis 0 (see :func:`sum_axis` for the bound)."""
    lo, hi = p
    counts = np.diff(np.append(starts, lo.shape[0]))
    k = (2.0 * 2.0**-53 * counts).reshape((-1,) + (1,) * (lo.ndim - 1))
    s_lo = np.add.reduceat(lo, starts, axis=0)
    s_hi = np.add.reduceat(hi, starts, axis=0)
    e_lo = k * np.add.reduceat(np.abs(lo), starts, axis=0)
    e_hi = k * np.add.reduceat(np.abs(hi), starts, axis=0)
    single = (counts == 1).reshape(k.shape)
    with np.errstate(invalid="ignore"):
        out_lo = np.where(single, s_lo, np.nextafter(s_lo - e_lo, -np.inf))
        out_hi = np.where(single, s_hi, np.nextafter(s_hi + e_hi, np.inf))
    return out_lo, out_hi


def _dot(a: Pair, b: Pair) -> Pair:
    """``sum_k a[k] * b[k]`` (dual products) along axis 0."""
    return sum_axis(*_cmul(a, b), axis=0)


class Jet:
    """A batch of truncated Taylor series with dual interval coefficients.

    Parameters
    ----------
    lo, hi : ndarray of shape (K + 1, B, D)
        Coefficient ends (see the module notes).
    """

    __slots__ = ("_sincos", "hi", "lo")
    __array_priority__ = 3000

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.lo = lo
        self.hi = hi
        self._sincos: tuple[Jet, Jet] | None = None  # sin and cos share one recurrence

    # ---- construction
    @staticmethod
    def variables(lo: np.ndarray, hi: np.ndarray, *, duals: bool) -> tuple[Jet, ...]:
        """Order-0 Jets of ``n`` inputs (each the derivative direction ``e_k`` when ``duals``).

        Parameters
        ----------
        lo, hi : ndarray of shape (B, n)
        duals : bool
            Carry derivatives with respect to the ``n`` inputs (``D = 1 + n``) or not (``D = 1``).
        """
        B, n = lo.shape
        D = 1 + n if duals else 1
        out = []
        for k in range(n):
            jl = np.zeros((1, B, D))
            jh = np.zeros((1, B, D))
            jl[0, :, 0] = lo[:, k]
            jh[0, :, 0] = hi[:, k]
            if duals:
                jl[0, :, 1 + k] = 1.0
                jh[0, :, 1 + k] = 1.0
            out.append(Jet(jl, jh))
        return tuple(out)

    @property
    def order(self) -> int:
        return self.lo.shape[0] - 1

    @property
    def batch(self) -> int:
        return self.lo.shape[1]

    @property
    def ndual(self) -> int:
        return self.lo.shape[2] - 1

    def _pair(self) -> Pair:
        return self.lo, self.hi

    def value(self) -> IVal:
        """The constant coefficient, shape (B,)."""
        return IVal.raw(self.lo[0, :, 0], self.hi[0, :, 0])

    def coefficient(self, n: int) -> IVal:
        """Coefficient ``n`` (values), shape (B,)."""
        return IVal.raw(self.lo[n, :, 0], self.hi[n, :, 0])

    def extended(self, lo_next: np.ndarray, hi_next: np.ndarray) -> Jet:
        """This series with one more coefficient ``(B, D)`` appended."""
        return Jet(np.concatenate([self.lo, lo_next[None]], axis=0),
                   np.concatenate([self.hi, hi_next[None]], axis=0))

    def truncated(self, order: int) -> Jet:
        return Jet(self.lo[: order + 1], self.hi[: order + 1])

    def derivative(self) -> Jet:
        """The time derivative (one order less): coefficients ``(n + 1) a_(n + 1)``."""
        k = np.arange(1, self.order + 1, dtype=float).reshape(-1, 1, 1)
        lo, hi = _mul(_sl(self._pair(), slice(1, None)), (k, k))
        return Jet(lo, hi)

    # ---- helpers
    def _like(self, lo: np.ndarray, hi: np.ndarray) -> Jet:
        return Jet(lo, hi)

    def _with_constant(self, c: Any, op: Callable[[Pair, Pair], Pair]) -> Jet:
        """``op`` applied to the value part of coefficient 0 and the constant ``c``."""
        lo = self.lo.copy()
        hi = self.hi.copy()
        # (the pair operations broadcast a constant of shape () against the values (B,))
        lo[0, :, 0], hi[0, :, 0] = op((self.lo[0, :, 0], self.hi[0, :, 0]), _const_pair(c))
        return Jet(lo, hi)

    def _scaled(self, c: Any, op: Callable[[Pair, Pair], Pair] = _mul) -> Jet:
        cl, ch = _const_pair(c)
        if kernels_enabled():
            olo = np.empty(self.lo.shape)
            ohi = np.empty(self.lo.shape)
            kern.jet_scale(_c(self.lo), _c(self.hi), _c(cl).reshape(-1), _c(ch).reshape(-1),
                           0 if op is _mul else 1, olo, ohi)
            return Jet(olo, ohi)
        cl = np.broadcast_to(cl, self.lo.shape[1:2])[None, :, None]
        ch = np.broadcast_to(ch, self.lo.shape[1:2])[None, :, None]
        lo, hi = op(self._pair(), (cl, ch))
        return Jet(lo, hi)

    @staticmethod
    def _is_const(o: Any) -> bool:
        """A float, an interval or a numeric array (shape () or (B,)): a constant series."""
        return isinstance(o, (IVal, int, float, np.floating, np.integer)) or \
            (isinstance(o, np.ndarray) and o.dtype.kind in "fiub")

    # ---- arithmetic
    def __add__(self, o: Any) -> Any:
        if isinstance(o, Jet):
            return Jet(*_add(self._pair(), o._pair()))
        if self._is_const(o):
            return self._with_constant(o, _add)
        return NotImplemented

    __radd__ = __add__

    def __sub__(self, o: Any) -> Any:
        if isinstance(o, Jet):
            return Jet(*_sub(self._pair(), o._pair()))
        if self._is_const(o):
            return self._with_constant(o, _sub)
        return NotImplemented

    def __rsub__(self, o: Any) -> Any:
        if self._is_const(o):
            return (-self)._with_constant(o, _add)
        return NotImplemented

    def __neg__(self) -> Jet:
        return Jet(-self.hi, -self.lo)

    def __pos__(self) -> Jet:
        return self

    def __mul__(self, o: Any) -> Any:
        if isinstance(o, Jet):
            return self._cauchy(o)
        if self._is_const(o):
            return self._scaled(o)
        return NotImplemented

    __rmul__ = __mul__

    def __truediv__(self, o: Any) -> Any:
        if isinstance(o, Jet):
            return self._divide(o)
        if self._is_const(o):
            return self._scaled(o, _div)
        return NotImplemented

    def __rtruediv__(self, o: Any) -> Any:
        if self._is_const(o):
            cl, ch = _const_pair(o)
            num = np.zeros_like(self.lo), np.zeros_like(self.hi)
            num[0][0, :, 0] = cl
            num[1][0, :, 0] = ch
            return Jet(*num)._divide(self)
        return NotImplemented

    def __pow__(self, p: int) -> Jet:
        if not isinstance(p, (int, np.integer)) or p < 0:
            raise TypeError("Jet ** p needs a non-negative integer p")
        if p == 0:
            lo = np.zeros_like(self.lo)
            lo[0, :, 0] = 1.0
            return Jet(lo, lo.copy())
        if p == 1:
            return self
        if p == 2:
            return self._square()
        half = self ** (p // 2)
        sq = half._square()
        return sq if p % 2 == 0 else sq * self

    def _cauchy(self, o: Jet) -> Jet:
        if kernels_enabled() and self.lo.shape == o.lo.shape:
            olo = np.empty(self.lo.shape)
            ohi = np.empty(self.lo.shape)
            kern.jet_mul(_c(self.lo), _c(self.hi), _c(o.lo), _c(o.hi), olo, ohi)
            return Jet(olo, ohi)
        K = min(self.order, o.order)
        ia, ib, starts = _cauchy_index(K)
        a = _sl(self._pair(), ia)
        b = _sl(o._pair(), ib)
        return Jet(*_segment_sum(_cmul(a, b), starts))

    def _square(self) -> Jet:
        """Cauchy square with the diagonal terms ``a_i^2`` squared tightly (``sqr``)."""
        K = self.order
        if kernels_enabled():
            olo = np.empty(self.lo.shape)
            ohi = np.empty(self.lo.shape)
            kern.jet_square(_c(self.lo), _c(self.hi), olo, ohi)
            return Jet(olo, ohi)
        if K == 0 and self.ndual == 0:
            return Jet(*_fn("sqr", self._pair()))
        full = self._cauchy(self)
        # replace the value part of coefficient 0 (a_0^2) by the tight square
        lo, hi = full.lo, full.hi
        lo[0, :, 0], hi[0, :, 0] = _fn("sqr", (self.lo[0, :, 0], self.hi[0, :, 0]))
        return Jet(lo, hi)

    def _divide(self, b: Jet) -> Jet:
        """``q = a / b`` by ``q_n = (a_n - sum_(k=1..n) b_k q_(n-k)) / b_0``."""
        if kernels_enabled() and self.lo.shape == b.lo.shape:
            olo = np.empty(self.lo.shape)
            ohi = np.empty(self.lo.shape)
            kern.jet_div(_c(self.lo), _c(self.hi), _c(b.lo), _c(b.hi), olo, ohi)
            return Jet(olo, ohi)
        K = min(self.order, b.order)
        a = _sl(self._pair(), slice(0, K + 1))
        b0 = _sl(b._pair(), 0)
        q_lo = np.empty_like(a[0])
        q_hi = np.empty_like(a[1])
        q_lo[0], q_hi[0] = _cdiv(_sl(a, 0), b0)
        for n in range(1, K + 1):
            s = _dot(_sl(b._pair(), slice(1, n + 1)), (q_lo[n - 1::-1], q_hi[n - 1::-1]))
            q_lo[n], q_hi[n] = _cdiv(_sub(_sl(a, n), s), b0)
        return Jet(q_lo, q_hi)

    # ---- elementary functions
    def _scaled_derivative(self) -> Pair:
        """``k a_k`` for ``k = 1..K``, shape (K, B, D)."""
        k = np.arange(1, self.order + 1, dtype=float).reshape(-1, 1, 1)
        return _mul(_sl(self._pair(), slice(1, None)), (k, k))

    def _divide_by(self, p: Pair, n: int) -> Pair:
        return p if n == 1 else _div(p, (np.full(1, float(n)), np.full(1, float(n))))

    def exp(self) -> Jet:
        if kernels_enabled():
            v = _value_enclosure("exp", self)
            olo = np.empty(self.lo.shape)
            ohi = np.empty(self.lo.shape)
            kern.jet_exp(_c(self.lo), _c(self.hi), v[0], v[1], olo, ohi)
            return Jet(olo, ohi)
        K = self.order
        a0 = _sl(self._pair(), 0)
        v = _fn("exp", _sl(a0, (..., slice(0, 1))))
        e_lo = np.empty_like(self.lo)
        e_hi = np.empty_like(self.hi)
        e_lo[0], e_hi[0] = _chain(v, v, a0)
        da = self._scaled_derivative()
        for n in range(1, K + 1):
            s = _dot(_sl(da, slice(0, n)), (e_lo[n - 1::-1], e_hi[n - 1::-1]))
            e_lo[n], e_hi[n] = self._divide_by(s, n)
        return Jet(e_lo, e_hi)

    def sincos(self) -> tuple[Jet, Jet]:
        if kernels_enabled():
            sv = _value_enclosure("sin", self)
            cv = _value_enclosure("cos", self)
            shape = self.lo.shape
            slo, shi, clo, chi = (np.empty(shape) for _ in range(4))
            kern.jet_sincos(_c(self.lo), _c(self.hi), sv[0], sv[1], cv[0], cv[1], slo, shi, clo, chi)
            return Jet(slo, shi), Jet(clo, chi)
        K = self.order
        a0 = _sl(self._pair(), 0)
        av = _sl(a0, (..., slice(0, 1)))
        sv = _fn("sin", av)
        cv = _fn("cos", av)
        # stacked [s; c] of shape (K + 1, 2, B, D)
        lo = np.empty((K + 1, 2) + self.lo.shape[1:])
        hi = np.empty_like(lo)
        lo[0, 0], hi[0, 0] = _chain(sv, cv, a0)
        lo[0, 1], hi[0, 1] = _chain(cv, _neg(sv), a0)
        if K:
            dl, dh = self._scaled_derivative()
            dl, dh = dl[:, None], dh[:, None]
            swap = [1, 0]
            for n in range(1, K + 1):
                # s_n = (1/n) sum k a_k c_(n-k);  c_n = -(1/n) sum k a_k s_(n-k)
                prev = (lo[n - 1::-1][:, swap], hi[n - 1::-1][:, swap])
                sl, sh = self._divide_by(_dot((dl[:n], dh[:n]), prev), n)
                lo[n, 0], hi[n, 0] = sl[0], sh[0]
                lo[n, 1], hi[n, 1] = -sh[1], -sl[1]
        return Jet(lo[:, 0], hi[:, 0]), Jet(lo[:, 1], hi[:, 1])

    def sin(self) -> Jet:
        if self._sincos is None:
            self._sincos = self.sincos()
        return self._sincos[0]

    def cos(self) -> Jet:
        if self._sincos is None:
            self._sincos = self.sincos()
        return self._sincos[1]

    def sqrt(self) -> Jet:
        K = self.order
        a0 = _sl(self._pair(), 0)
        av = _sl(a0, (..., slice(0, 1)))
        if (av[0] <= 0.0).any() and (K > 0 or self.ndual > 0):
            raise NotSmooth("sqrt: derivatives at an interval reaching 0")
        if kernels_enabled():
            v = _value_enclosure("sqrt", self)
            olo = np.empty(self.lo.shape)
            ohi = np.empty(self.lo.shape)
            kern.jet_sqrt(_c(self.lo), _c(self.hi), v[0], v[1], olo, ohi)
            return Jet(olo, ohi)
        sv = _fn("sqrt", av)
        s_lo = np.empty_like(self.lo)
        s_hi = np.empty_like(self.hi)
        two = (np.full(1, 2.0), np.full(1, 2.0))
        s_lo[0], s_hi[0] = _chain(sv, _div((np.ones(1), np.ones(1)), _mul(two, sv)), a0)
        s0 = (s_lo[0], s_hi[0])
        two_s0 = _mul(two, s0)
        for n in range(1, K + 1):
            num = _sl(self._pair(), n)
            if n > 1:
                num = _sub(num, _dot((s_lo[1:n], s_hi[1:n]), (s_lo[n - 1:0:-1], s_hi[n - 1:0:-1])))
            s_lo[n], s_hi[n] = _cdiv(num, two_s0)
        return Jet(s_lo, s_hi)

    def tanh(self) -> Jet:
        if kernels_enabled():
            v = _value_enclosure("tanh", self)
            olo = np.empty(self.lo.shape)
            ohi = np.empty(self.lo.shape)
            kern.jet_tanh(_c(self.lo), _c(self.hi), v[0], v[1], olo, ohi)
            return Jet(olo, ohi)
        K = self.order
        a0 = _sl(self._pair(), 0)
        tv = _fn("tanh", _sl(a0, (..., slice(0, 1))))
        one_minus = _sub((np.ones(1), np.ones(1)), _fn("sqr", tv))
        t_lo = np.empty_like(self.lo)
        t_hi = np.empty_like(self.hi)
        t_lo[0], t_hi[0] = _chain(tv, one_minus, a0)
        u_lo = np.empty_like(self.lo)  # u = 1 - t^2, known to order n - 1 at step n
        u_hi = np.empty_like(self.hi)
        da = self._scaled_derivative() if K else None
        for n in range(1, K + 1):
            m = n - 1
            u_lo[m], u_hi[m] = _neg(_dot((t_lo[: m + 1], t_hi[: m + 1]), (t_lo[m::-1], t_hi[m::-1])))
            if m == 0:
                u_lo[0][..., 0], u_hi[0][..., 0] = one_minus[0][..., 0], one_minus[1][..., 0]
            s = _dot(_sl(da, slice(0, n)), (u_lo[n - 1::-1], u_hi[n - 1::-1]))
            t_lo[n], t_hi[n] = self._divide_by(s, n)
        return Jet(t_lo, t_hi)

    def atan2_with(self, x: Jet) -> Jet:
        """``atan2(self, x)`` (self is ``y``); the derivative is ``(x y' - y x') / (x^2 + y^2)``."""
        y = self
        K = min(y.order, x.order)
        y0 = IVal.raw(y.lo[0, :, 0], y.hi[0, :, 0])
        x0 = IVal.raw(x.lo[0, :, 0], x.hi[0, :, 0])
        cut = (y0.lo <= 0.0) & (y0.hi >= 0.0) & (x0.lo <= 0.0)
        if cut.any() and (K > 0 or y.ndual > 0 or x.ndual > 0):
            raise NotSmooth("atan2: derivatives across the branch cut (x <= 0, y = 0)")
        v = ival_op(ival.atan2, (y.lo[0, :, :1], y.hi[0, :, :1]), (x.lo[0, :, :1], x.hi[0, :, :1]))
        D = max(y.lo.shape[2], x.lo.shape[2])
        h_lo = np.empty((K + 1, y.batch, D))
        h_hi = np.empty_like(h_lo)
        if D == 1:
            h_lo[0], h_hi[0] = v
        else:
            y0p, x0p = _sl(y._pair(), 0), _sl(x._pair(), 0)
            r = _add(_fn("sqr", _sl(x0p, (..., slice(0, 1)))), _fn("sqr", _sl(y0p, (..., slice(0, 1)))))
            g = _div(_sub(_mul(_sl(x0p, (..., slice(0, 1))), _sl(y0p, (..., slice(1, None)))),
                          _mul(_sl(y0p, (..., slice(0, 1))), _sl(x0p, (..., slice(1, None))))), r)
            h_lo[0] = np.concatenate([v[0], g[0]], axis=-1)
            h_hi[0] = np.concatenate([v[1], g[1]], axis=-1)
        if K:
            xt, yt = x.truncated(K - 1), y.truncated(K - 1)
            hd = (xt * y.truncated(K).derivative() - yt * x.truncated(K).derivative()) / (
                xt._square() + yt._square())
            n = np.arange(1, K + 1, dtype=float).reshape(-1, 1, 1)
            h_lo[1:], h_hi[1:] = _div(hd._pair(), (n, n))
        return Jet(h_lo, h_hi)

    def wrap_angle(self) -> Jet:
        shifted, inside = wrap_angle_shift(self.value())
        if not np.all(inside):
            raise NotSmooth("wrap_angle: the interval reaches ±pi")
        lo = self.lo.copy()
        hi = self.hi.copy()
        lo[0, :, 0], hi[0, :, 0] = shifted.lo, shifted.hi
        return Jet(lo, hi)

    def _kink(self, other_lo: np.ndarray, other_hi: np.ndarray, pick_self: np.ndarray,
              pick_other: np.ndarray, value: Pair) -> Jet:
        """Shared by abs/minimum/maximum: select per batch entry, Clarke hull where ambiguous."""
        amb = ~(pick_self | pick_other)
        ambiguous = bool(amb.any())
        clarke_duals = self.order == 0 and _CLARKE.get()
        if ambiguous and (self.order > 1 or (self.ndual > 0 and not clarke_duals)):
            raise NotSmooth("abs/minimum/maximum: derivatives at a kink")
        sel = pick_self[None, :, None]
        lo = np.where(sel, self.lo, other_lo)
        hi = np.where(sel, self.hi, other_hi)
        if ambiguous and self.order == 1:
            a = amb[None, :, None]
            lo[1:] = np.where(a, np.minimum(self.lo[1:], other_lo[1:]), lo[1:])
            hi[1:] = np.where(a, np.maximum(self.hi[1:], other_hi[1:]), hi[1:])
        if ambiguous and clarke_duals and lo.shape[2] > 1:
            a = amb[:, None]
            s_lo, s_hi, o_lo, o_hi = (np.broadcast_to(v, lo.shape)[0, :, 1:]
                                      for v in (self.lo, self.hi, other_lo, other_hi))
            lo[0, :, 1:] = np.where(a, np.minimum(s_lo, o_lo), lo[0, :, 1:])
            hi[0, :, 1:] = np.where(a, np.maximum(s_hi, o_hi), hi[0, :, 1:])
        if ambiguous:
            lo[0, :, 0] = np.where(amb, value[0], lo[0, :, 0])
            hi[0, :, 0] = np.where(amb, value[1], hi[0, :, 0])
        return Jet(lo, hi)

    def __abs__(self) -> Jet:
        v = self.value()
        pos = v.lo >= 0.0
        neg = v.hi <= 0.0
        value = (np.where(pos, v.lo, np.where(neg, -v.hi, 0.0)),
                 np.where(pos, v.hi, np.where(neg, -v.lo, np.maximum(-v.lo, v.hi))))  # exact
        return self._kink(-self.hi, -self.lo, pos, neg & ~pos, value)

    def _same(self, o: Jet) -> np.ndarray:
        """Per batch entry: the two series are the same enclosure (so either is the min/max)."""
        if o.lo.shape != self.lo.shape:
            return np.zeros(self.batch, bool)
        return ((self.lo == o.lo) & (self.hi == o.hi)).all(axis=(0, 2))

    def minimum(self, o: Any) -> Jet:
        o = self._lift(o)
        a, b = self.value(), o.value()
        value = (np.minimum(a.lo, b.lo), np.minimum(a.hi, b.hi))  # exact
        return self._kink(o.lo, o.hi, (a.hi <= b.lo) | self._same(o), b.hi < a.lo, value)

    def maximum(self, o: Any) -> Jet:
        o = self._lift(o)
        a, b = self.value(), o.value()
        value = (np.maximum(a.lo, b.lo), np.maximum(a.hi, b.hi))  # exact
        return self._kink(o.lo, o.hi, (a.lo >= b.hi) | self._same(o), b.lo > a.hi, value)

    # comparisons look at the values only (three-valued, see IBool)
    def __gt__(self, o: Any) -> Any:
        return self.value() > _value_of(o)

    def __ge__(self, o: Any) -> Any:
        return self.value() >= _value_of(o)

    def __lt__(self, o: Any) -> Any:
        return self.value() < _value_of(o)

    def __le__(self, o: Any) -> Any:
        return self.value() <= _value_of(o)

    def __eq__(self, o: Any) -> Any:  # type: ignore[override]
        return self.value() == _value_of(o)

    def __ne__(self, o: Any) -> Any:  # type: ignore[override]
        return self.value() != _value_of(o)

    __hash__ = object.__hash__

    def _lift(self, o: Any) -> Jet:
        """A constant as a Jet shaped like this one."""
        if isinstance(o, Jet):
            return o
        z = Jet(np.zeros_like(self.lo), np.zeros_like(self.hi))
        return z + o


def _value_of(o: Any) -> Any:
    return o.value() if isinstance(o, Jet) else o


Rhs = Callable[[Sequence[Any]], Sequence[Any]]


def ode_taylor(rhs: Rhs, lo: np.ndarray, hi: np.ndarray, order: int, *,
               duals: bool) -> tuple[np.ndarray, np.ndarray]:
    """Taylor coefficients of the solutions of ``z' = rhs(z)`` from the box ``[lo, hi]``.

    ``z_0 = [lo, hi]`` and ``z_(n+1) = f_n / (n + 1)``, where ``f_n`` is coefficient ``n`` of
    ``rhs`` evaluated on the series known so far: the classical recursion ``f^[n+1] =
    (1/(n+1)) (df^[n]/dz) f``, done by Taylor-mode arithmetic on the field code itself.

    Parameters
    ----------
    rhs : callable
        ``rhs(components) -> components``: the field on a tuple of ``d`` Jets (components may come
        back as constants).
    lo, hi : ndarray of shape (B, d)
        Initial boxes (points when ``lo == hi``).
    order : int
        Highest coefficient ``K``.
    duals : bool
        Also return the derivatives with respect to the initial state.

    Returns
    -------
    lo, hi : ndarray of shape (K + 1, B, d, D)
        ``[n, b, i, 0]`` encloses ``z_i^(n)(0) / n!`` over the box; ``[n, b, i, 1 + k]`` its
        derivative with respect to ``z_k(0)`` (``D = 1 + d`` with duals, else 1).
    """
    B, d = lo.shape
    z = list(Jet.variables(lo, hi, duals=duals))
    D = z[0].lo.shape[2]
    for n in range(order):
        f = rhs(tuple(z))
        nxt = []
        for i in range(d):
            fi = f[i]
            if isinstance(fi, Jet):
                cl, ch = fi.lo[n], fi.hi[n]
            else:
                cl = np.zeros((B, D))
                ch = np.zeros((B, D))
                if n == 0:
                    c = as_ival(fi)
                    cl[:, 0] = np.broadcast_to(c.lo, (B,))
                    ch[:, 0] = np.broadcast_to(c.hi, (B,))
            if n + 1 > 1:
                cl, ch = _div((cl, ch), (np.full(1, float(n + 1)), np.full(1, float(n + 1))))
            nxt.append(z[i].extended(cl, ch))
        z = nxt
    out_lo = np.stack([zi.lo for zi in z], axis=2)
    out_hi = np.stack([zi.hi for zi in z], axis=2)
    return out_lo, out_hi
