"""Taylor models of degree 2, batched, as truncated Taylor series in time.

A Taylor model (TM) of a quantity on a set is a polynomial ``p(s)`` of degree <= 2 in the set's
normalised coordinates ``s in [-1, 1]^m`` plus an interval remainder ``[r]``: the quantity at the
point of the set with coordinates ``s`` lies in ``p(s) + [r]``. Unlike an interval (or a
mean-value form) it carries the second-order dependence on the set's coordinates exactly, so its
excess over the true range is of third order in the set's size.

:class:`TaylorModel` holds a batch of ``N`` such models for each of the ``K + 1`` coefficients
of a truncated Taylor series in time (``a(t) = sum_n a_n t^n``): coefficients ``c`` of shape
``(N, K + 1, M)`` (``M = 1 + m (m + 3) / 2`` monomials) and remainder ends ``r_lo, r_hi`` of
shape ``(N, K + 1)``. A plain TM has ``K = 0``. Field code runs on it unchanged (operators and the
interval namespace's functions dispatch on it), which gives the Taylor coefficients of an ODE
solution from a TM of its initial state (:func:`ode_taylor_models`), as :func:`~._jet.ode_taylor`
does on intervals.

Monomials are ordered by their highest variable: ``1, s_0, s_0^2, s_1, s_0 s_1, s_1^2, s_2, ...``
(those of the first ``m' < m`` variables come first, so a model in fewer variables pads with
zeros). Coefficient arithmetic is in floating point with every rounding error bounded (``(n + 2)
u`` times the absolute sum of ``n`` terms, ``u = 2^-53``, plus an underflow term) and added to the
remainder, which is carried in outward-rounded interval arithmetic; terms of degree 3 and 4 of a
product are bounded over the unit box into the remainder. Elementary functions of a model ``u =
u_0 + q`` (``u_0`` its constant coefficient) are their Taylor polynomial of degree 2 about ``u_0``
(derivatives enclosed at the point ``u_0``) plus the Lagrange term ``g'''([u]) [q]^3 / 6`` over
the model's range; their time coefficients follow the usual recurrences.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hybridnav.verify._interval import PI, TWO_PI, IBool, IVal, NotSmooth, as_ival, iadd, idiv, imul, isub, \
    sum_axis, unary
from hybridnav.verify._tm_kernels import product_sums

__all__ = ["TaylorModel", "n_monomials", "ode_taylor_models", "poly_range"]

Pair = tuple[np.ndarray, np.ndarray]

#: Products of models through the compiled kernel (:mod:`._tm_kernels`); ``False``: the NumPy
#: reference (:func:`_product_sums`).
COMPILED = True

_U = 2.0 ** -53
_TINY = 1e-300  # bounds the underflow of the products and sums of one operation


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, np.inf)


def _err(abs_sum: np.ndarray, terms: int) -> np.ndarray:
    """A bound of the rounding error of a float sum of ``terms`` products whose absolute values
    sum to ``abs_sum`` (computed in floating point itself)."""
    return _up(abs_sum * ((terms + 2) * _U * 1.001) + terms * _TINY)


# ---------------------------------------------------------------------------------------------
# monomials


@functools.lru_cache(maxsize=None)
def _layout(m: int) -> tuple[np.ndarray, ...]:
    """Tables for ``m`` variables: exponents (M, m); ``sym`` (M,) monomials ranging over [-1, 1],
    ``pos`` (M,) over [0, 1] (even, non-constant); ``keep`` (M, M, M) the product table of the
    kept monomials; ``over_sym``, ``over_pos`` (M, M) the products of degree 3-4 by their range."""
    exps = [np.zeros(m, int)]
    for j in range(m):
        e = np.zeros(m, int)
        e[j] = 1
        exps.append(e)
        for i in range(j + 1):
            e = np.zeros(m, int)
            e[i] += 1
            e[j] += 1
            exps.append(e)
    E = np.array(exps, dtype=int).reshape(len(exps), m)
    M = E.shape[0]
    index = {tuple(e): k for k, e in enumerate(E)}
    deg = E.sum(axis=1)
    even = np.all(E % 2 == 0, axis=1)
    sym = ~even
    pos = even & (deg > 0)
    keep = np.zeros((M, M, M))
    over_sym = np.zeros((M, M))
    over_pos = np.zeros((M, M))
    for a in range(M):
        for b in range(M):
            e = E[a] + E[b]
            if e.sum() <= 2:
                keep[a, b, index[tuple(e)]] = 1.0
            elif np.all(e % 2 == 0):
                over_pos[a, b] = 1.0
            else:
                over_sym[a, b] = 1.0
    return E, sym, pos, keep, over_sym, over_pos


def n_monomials(m: int) -> int:
    return 1 + m * (m + 3) // 2


@functools.lru_cache(maxsize=None)
def _pairs(K1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pairs ``(k, l)`` of time coefficients with ``k + l < K1`` and the (P, K1) matrix
    summing them into ``n = k + l``."""
    ks, ls = zip(*[(k, l) for k in range(K1) for l in range(K1 - k)])
    ks_a, ls_a = np.array(ks), np.array(ls)
    to_n = np.zeros((ks_a.size, K1))
    to_n[np.arange(ks_a.size), ks_a + ls_a] = 1.0
    return ks_a, ls_a, to_n


def _product_sums(a: np.ndarray, b: np.ndarray, m: int) -> tuple[np.ndarray, ...]:
    """The sums of :func:`~._tm_kernels.product_sums` (same arguments and results) in NumPy:
    the reference the compiled kernel is tested against."""
    N, K1, M = a.shape
    _, _, _, keep, over_sym, over_pos = _layout(m)
    ks, ls, to_n = _pairs(K1)
    P = ks.size
    # products of every pair of time coefficients k + l < K1, summed per n = k + l
    Qp = a[:, ks, :, None] * b[:, ls, None, :]  # (N, P, M, M)
    Ap = np.abs(a)[:, ks, :, None] * np.abs(b)[:, ls, None, :]
    if P > 1:
        Q = (Qp.reshape(N, P, M * M).transpose(0, 2, 1) @ to_n).transpose(0, 2, 1)  # (N, K1, M*M)
        absQ = (Ap.reshape(N, P, M * M).transpose(0, 2, 1) @ to_n).transpose(0, 2, 1)
    else:
        Q, absQ = Qp.reshape(N, 1, M * M), Ap.reshape(N, 1, M * M)
    keep2 = keep.reshape(M * M, M)
    o_sym = np.abs(Q) @ over_sym.reshape(-1)
    o_hi = np.maximum(Q, 0.0) @ over_pos.reshape(-1)
    o_lo = np.minimum(Q, 0.0) @ over_pos.reshape(-1)
    o_abs = absQ @ (over_sym + over_pos).reshape(-1)
    return Q @ keep2, absQ @ keep2, o_sym, o_hi, o_lo, o_abs


@functools.lru_cache(maxsize=None)
def _pair_classes(m: int) -> tuple[np.ndarray, np.ndarray]:
    """(M, M) int64 tables of the monomial pairs for :func:`~._tm_kernels.product_sums`: the
    class (0 kept, 1 degree 3-4 over [-1, 1], 2 over [0, 1]) and the kept product's index."""
    _, _, _, keep, over_sym, _ = _layout(m)
    kept = keep.any(axis=2)
    kind = np.where(kept, 0, np.where(over_sym > 0.0, 1, 2)).astype(np.int64)
    target = np.where(kept, np.argmax(keep, axis=2), -1).astype(np.int64)
    return kind, target


def poly_range(c: np.ndarray, m: int) -> Pair:
    """Enclosure of the range of polynomials ``c`` (..., M) over ``[-1, 1]^m``, shape (...)."""
    sym, pos = _masks(m)
    const = c[..., 0]
    a = np.abs(c)
    s = a @ sym
    p_hi = np.maximum(c, 0.0) @ pos
    p_lo = np.minimum(c, 0.0) @ pos
    err = _err(np.abs(const) + s + p_hi - p_lo, c.shape[-1] + 2)
    return np.nextafter(const - s + p_lo - err, -np.inf), _up(const + s + p_hi + err)


@functools.lru_cache(maxsize=None)
def _masks(m: int) -> tuple[np.ndarray, np.ndarray]:
    """(M,) float masks of the monomials ranging over [-1, 1] and over [0, 1]."""
    _, sym, pos, *_ = _layout(m)
    return sym.astype(float), pos.astype(float)


# ---------------------------------------------------------------------------------------------
# the model


class TaylorModel:
    """A batch of truncated time series of Taylor models (see the module notes).

    Parameters
    ----------
    c : ndarray of shape (N, K + 1, M)
        Coefficients (time coefficient, monomial).
    r_lo, r_hi : ndarray of shape (N, K + 1)
        Remainder ends.
    m : int
        Number of variables.
    """

    __slots__ = ("_range", "_sincos", "c", "m", "r_hi", "r_lo")
    __array_priority__ = 3500

    def __init__(self, c: np.ndarray, r_lo: np.ndarray, r_hi: np.ndarray, m: int):
        self.c, self.r_lo, self.r_hi, self.m = c, r_lo, r_hi, m
        self._sincos: tuple[TaylorModel, TaylorModel] | None = None
        self._range: Pair | None = None  # (models are not changed once made)

    # ---- construction and views
    @staticmethod
    def affine(center: np.ndarray, L: np.ndarray, err: np.ndarray | None = None) -> tuple[TaylorModel, ...]:
        """The components ``center_i + sum_j L_ij s_j`` (``center`` (N, d), ``L`` (N, d, m)) as
        plain models, with remainders ``[-err, err]`` (``err`` (N, d), default 0)."""
        N, d, m = L.shape
        M = n_monomials(m)
        lin = np.array([1 + j * (j + 3) // 2 for j in range(m)], dtype=int)  # index of s_j
        out = []
        for i in range(d):
            c = np.zeros((N, 1, M))
            c[:, 0, 0] = center[:, i]
            c[:, 0, lin] = L[:, i, :]
            e = np.zeros((N, 1)) if err is None else err[:, i:i + 1]
            out.append(TaylorModel(c, -e, e.copy(), m))
        return tuple(out)

    @property
    def batch(self) -> int:
        return self.c.shape[0]

    @property
    def order(self) -> int:
        return self.c.shape[1] - 1

    def coefficient(self, n: int) -> TaylorModel:
        """Time coefficient ``n`` as a plain model."""
        return TaylorModel(self.c[:, n:n + 1], self.r_lo[:, n:n + 1], self.r_hi[:, n:n + 1], self.m)

    def extended(self, nxt: TaylorModel) -> TaylorModel:
        """This series with the plain model ``nxt`` appended as its next coefficient."""
        return TaylorModel(np.concatenate([self.c, nxt.c], axis=1), np.concatenate([self.r_lo, nxt.r_lo], axis=1),
                           np.concatenate([self.r_hi, nxt.r_hi], axis=1), self.m)

    @staticmethod
    def series(coefs: Sequence[TaylorModel]) -> TaylorModel:
        """Plain models as the coefficients of one series."""
        out = coefs[0]
        for c in coefs[1:]:
            out = out.extended(c)
        return out

    def poly_range(self) -> Pair:
        """Range of the polynomial part per time coefficient, (N, K + 1) ends."""
        if self._range is None:
            self._range = poly_range(self.c, self.m)
        return self._range

    def bounds(self) -> Pair:
        """Enclosure of the values (polynomial range plus remainder), (N, K + 1) ends."""
        return iadd(self.poly_range(), (self.r_lo, self.r_hi))

    def value(self) -> IVal:
        """Enclosure of the constant time coefficient over the set, shape (N,)."""
        lo, hi = self.bounds()
        return IVal.raw(lo[:, 0], hi[:, 0])

    def _lift(self, o: Any) -> TaylorModel:
        """A constant (float, or interval of shape () or (N,)) as a model shaped like this one."""
        if isinstance(o, TaylorModel):
            return o
        z = TaylorModel(np.zeros((self.batch, 1, self.c.shape[2])), np.zeros((self.batch, 1)),
                        np.zeros((self.batch, 1)), self.m)
        return z + o

    def _padded(self, K1: int, m: int) -> TaylorModel:
        M = n_monomials(m)
        if self.c.shape[1] == K1 and self.m == m:
            return self
        N, k1, M0 = self.c.shape
        c = np.zeros((N, K1, M))
        c[:, :k1, :M0] = self.c
        r_lo = np.zeros((N, K1))
        r_hi = np.zeros((N, K1))
        r_lo[:, :k1], r_hi[:, :k1] = self.r_lo, self.r_hi
        return TaylorModel(c, r_lo, r_hi, m)

    def _aligned(self, o: TaylorModel) -> tuple[TaylorModel, TaylorModel]:
        K1 = max(self.c.shape[1], o.c.shape[1])
        m = max(self.m, o.m)
        return self._padded(K1, m), o._padded(K1, m)

    # ---- arithmetic
    def _with_error(self, c: np.ndarray, rem: Pair, err: np.ndarray) -> TaylorModel:
        """Coefficients ``c`` with the remainder ``rem`` widened by ``sum err`` over the monomials."""
        e = _up(np.sum(err, axis=-1) * (1.0 + 4.0 * c.shape[-1] * _U) + _TINY)
        lo, hi = iadd(rem, (-e, e))
        return TaylorModel(c, lo, hi, self.m)

    def __add__(self, o: Any) -> TaylorModel:
        if isinstance(o, TaylorModel):
            a, b = self._aligned(o)
            c = a.c + b.c
            return a._with_error(c, iadd((a.r_lo, a.r_hi), (b.r_lo, b.r_hi)), _U * np.abs(c))
        if isinstance(o, IVal) or np.ndim(o) > 0:
            k = as_ival(o)
            mid = np.asarray(k.mid, float)
            c = self.c.copy()
            c[:, 0, 0] = c[:, 0, 0] + mid
            off = isub((np.atleast_1d(np.asarray(k.lo, float)), np.atleast_1d(np.asarray(k.hi, float))),
                       (np.atleast_1d(mid), np.atleast_1d(mid)))
            r_lo, r_hi = self.r_lo.copy(), self.r_hi.copy()
            r_lo[:, 0], r_hi[:, 0] = iadd((r_lo[:, 0], r_hi[:, 0]), off)
            err = np.zeros_like(c)
            err[:, 0, 0] = _U * np.abs(c[:, 0, 0])
            return self._with_error(c, (r_lo, r_hi), err)
        k = float(o)
        c = self.c.copy()
        c[:, 0, 0] = c[:, 0, 0] + k
        err = np.zeros_like(c)
        err[:, 0, 0] = _U * np.abs(c[:, 0, 0])
        return self._with_error(c, (self.r_lo, self.r_hi), err)

    __radd__ = __add__

    def __neg__(self) -> TaylorModel:
        return TaylorModel(-self.c, -self.r_hi, -self.r_lo, self.m)

    def __pos__(self) -> TaylorModel:
        return self

    def __sub__(self, o: Any) -> TaylorModel:
        return self + (-o)

    def __rsub__(self, o: Any) -> TaylorModel:
        return (-self) + o

    def _scaled(self, k: float) -> TaylorModel:
        c = self.c * k
        rem = imul((self.r_lo, self.r_hi), (np.full(1, k), np.full(1, k)))
        return self._with_error(c, rem, _U * np.abs(c))

    def __mul__(self, o: Any) -> TaylorModel:
        if isinstance(o, TaylorModel):
            return self._times(o)
        if isinstance(o, IVal) or np.ndim(o) > 0:
            o = as_ival(o)
            mid = np.asarray(o.mid, float)
            off = _column(isub((np.atleast_1d(np.asarray(o.lo, float)), np.atleast_1d(np.asarray(o.hi, float))),
                               (np.atleast_1d(mid), np.atleast_1d(mid))))
            base = self._scaled_by(mid)
            lo, hi = iadd((base.r_lo, base.r_hi), imul(self.bounds(), off))
            return TaylorModel(base.c, lo, hi, self.m)
        return self._scaled(float(o))

    __rmul__ = __mul__

    def _scaled_by(self, k: np.ndarray) -> TaylorModel:
        """By a float per batch entry (shape () or (N,))."""
        if np.ndim(k) == 0:
            return self._scaled(float(k))
        kk = np.asarray(k, float)
        c = self.c * kk[:, None, None]
        rem = imul((self.r_lo, self.r_hi), (kk[:, None], kk[:, None]))
        return self._with_error(c, rem, _U * np.abs(c))

    def _times(self, o: TaylorModel) -> TaylorModel:
        a, b = self._aligned(o)
        N, K1, M = a.c.shape
        ks, ls, _ = _pairs(K1)
        P = ks.size
        if COMPILED:
            kind, target = _pair_classes(a.m)
            c, c_abs, o_sym, o_hi, o_lo, o_abs = product_sums(np.ascontiguousarray(a.c), np.ascontiguousarray(b.c),
                                                              kind, target)
        else:
            c, c_abs, o_sym, o_hi, o_lo, o_abs = _product_sums(a.c, b.c, a.m)
        terms = K1 * M * M
        err = _err(c_abs, terms)
        # degree 3-4 terms over the unit box, and their own rounding
        o_err = _err(o_abs, terms)
        over = (np.nextafter(o_lo - o_sym - o_err, -np.inf), _up(o_hi + o_sym + o_err))
        # remainders: B(p_a) r_b + r_a (B(p_b) + r_b), Cauchy-summed
        rem = over
        if np.any(a.r_lo) or np.any(a.r_hi) or np.any(b.r_lo) or np.any(b.r_hi):
            pa = a.poly_range()
            bb = b.bounds()
            t1 = imul((pa[0][:, ks], pa[1][:, ks]), (b.r_lo[:, ls], b.r_hi[:, ls]))
            t2 = imul((a.r_lo[:, ks], a.r_hi[:, ks]), (bb[0][:, ls], bb[1][:, ls]))
            tl, th = iadd(t1, t2)  # (N, P)
            if P > 1:
                r_lo = np.empty((N, K1))
                r_hi = np.empty((N, K1))
                for n in range(K1):
                    sel = np.flatnonzero(ks + ls == n)
                    r_lo[:, n], r_hi[:, n] = sum_axis(tl[:, sel], th[:, sel], axis=1)
            else:
                r_lo, r_hi = tl, th
            rem = iadd((r_lo, r_hi), over)
        return a._with_error(c, rem, err)

    def _over(self, n: float) -> TaylorModel:
        """Divided by the float ``n``."""
        c = self.c / n
        rem = idiv((self.r_lo, self.r_hi), (np.full(1, n), np.full(1, n)))
        return self._with_error(c, rem, _U * np.abs(c))

    def __truediv__(self, o: Any) -> TaylorModel:
        if isinstance(o, TaylorModel):
            return self * o.reciprocal()
        if isinstance(o, IVal):
            return self * (1.0 / o)
        return self._over(float(o))

    def __rtruediv__(self, o: Any) -> TaylorModel:
        return self.reciprocal() * o

    def __pow__(self, p: int) -> TaylorModel:
        if p != int(p) or p < 0:
            raise NotSmooth("TaylorModel: only non-negative integer powers")
        out = self._lift(1.0)
        for _ in range(int(p)):
            out = out * self
        return out

    # ---- comparisons (three-valued, on the values)
    def __gt__(self, o: Any) -> IBool:
        return self.value() > _value_of(o)

    def __ge__(self, o: Any) -> IBool:
        return self.value() >= _value_of(o)

    def __lt__(self, o: Any) -> IBool:
        return self.value() < _value_of(o)

    def __le__(self, o: Any) -> IBool:
        return self.value() <= _value_of(o)

    __hash__ = object.__hash__

    # ---- elementary functions of a plain model (the constant time coefficient)
    def _elementary(self, derivatives: Callable[[IVal], tuple[IVal, ...]]) -> TaylorModel:
        """``g`` of this plain model: ``g(u0) + g'(u0) q + g''(u0) q^2 / 2 + g'''([u]) [q]^3 / 6``
        with ``u = u0 + q``; ``derivatives(x)`` encloses ``g`` and its first three derivatives over
        the interval ``x``."""
        u0 = self.c[:, 0, 0].copy()
        q = TaylorModel(self.c.copy(), self.r_lo, self.r_hi, self.m)
        q.c[:, 0, 0] = 0.0
        point = IVal.raw(u0, u0)
        g0, g1, g2, _ = derivatives(point)
        u_range = self.value().hull(point)  # the Lagrange point lies between u0 and u
        g3 = derivatives(u_range)[3]
        if not (np.all(np.isfinite(g3.lo)) and np.all(np.isfinite(g3.hi))):
            raise NotSmooth("TaylorModel: the function has no bounded derivatives on the model's range")
        q_range = q.value()
        cube = q_range ** 3
        lagrange = g3 * cube / 6.0
        out = q * g1 + (q * q) * (g2 / 2.0) + g0
        lo, hi = iadd((out.r_lo[:, 0], out.r_hi[:, 0]), (np.asarray(lagrange.lo, float), np.asarray(lagrange.hi, float)))
        return TaylorModel(out.c, lo[:, None], hi[:, None], self.m)

    # ---- series functions (time recurrences)
    def _cauchy_at(self, a: Sequence[TaylorModel], b: Sequence[TaylorModel], n: int, weights: bool) -> TaylorModel:
        """``sum_(k=1..n) [k] a_k b_(n-k)`` of plain models."""
        total = None
        for k in range(1, n + 1):
            term = a[k] * b[n - k]
            if weights and k > 1:
                term = term._scaled(float(k))
            total = term if total is None else total + term
        return total

    def reciprocal(self) -> TaylorModel:
        """``1 / self`` (its value must keep one sign)."""
        v = self.value()
        if not np.all((v.lo > 0.0) | (v.hi < 0.0)):
            raise NotSmooth("TaylorModel: division by a model whose value reaches 0")
        b = [self.coefficient(n) for n in range(self.order + 1)]
        w0 = b[0]._elementary(_reciprocal_derivatives)
        w = [w0]
        for n in range(1, self.order + 1):
            w.append(-(w0 * self._cauchy_at(b, w, n, False)))
        return TaylorModel.series(w)

    def sqrt(self) -> TaylorModel:
        v = self.value()
        if not np.all(v.lo > 0.0):
            raise NotSmooth("TaylorModel: sqrt of a model whose value reaches 0")
        b = [self.coefficient(n) for n in range(self.order + 1)]
        r0 = b[0]._elementary(_sqrt_derivatives)
        half_inv = r0.reciprocal()._over(2.0)
        r = [r0]
        for n in range(1, self.order + 1):
            acc = b[n]
            if n >= 2:
                acc = acc - _plain_sum([r[k] * r[n - k] for k in range(1, n)])
            r.append(acc * half_inv)
        return TaylorModel.series(r)

    def _sin_cos(self) -> tuple[TaylorModel, TaylorModel]:
        if self._sincos is None:
            u = [self.coefficient(n) for n in range(self.order + 1)]
            s = [u[0]._elementary(_sin_derivatives)]
            c = [u[0]._elementary(_cos_derivatives)]
            for n in range(1, self.order + 1):
                s.append(self._cauchy_at(u, c, n, True)._over(float(n)))
                c.append(-self._cauchy_at(u, s, n, True)._over(float(n)))
            self._sincos = TaylorModel.series(s), TaylorModel.series(c)
        return self._sincos

    def sin(self) -> TaylorModel:
        return self._sin_cos()[0]

    def cos(self) -> TaylorModel:
        return self._sin_cos()[1]

    def atan(self) -> TaylorModel:
        u = [self.coefficient(n) for n in range(self.order + 1)]
        th = [u[0]._elementary(_atan_derivatives)]
        if self.order:
            w = (self * self + 1.0).reciprocal()
            wk = [w.coefficient(n) for n in range(self.order + 1)]
            for n in range(1, self.order + 1):
                th.append(self._cauchy_at(u, wk, n, True)._over(float(n)))
        return TaylorModel.series(th)

    def atan2_with(self, x: TaylorModel) -> TaylorModel:
        """``atan2(self, x)`` where ``x > 0``, or ``self`` keeps one sign (else ``NotSmooth``: the
        cut, or the origin)."""
        xv, yv = x.value(), self.value()
        if np.all(xv.lo > 0.0):
            return (self / x).atan()
        if np.all(yv.lo > 0.0):
            return (x / self).atan() * -1.0 + PI * 0.5
        if np.all(yv.hi < 0.0):
            return (x / self).atan() * -1.0 - PI * 0.5
        raise NotSmooth("TaylorModel: atan2 on a model reaching its cut or the origin")

    def wrap_angle(self) -> TaylorModel:
        """``self`` shifted by the multiple of 2 pi that puts its value inside (-pi, pi)."""
        v = self.value()
        k = np.round(0.5 * (v.lo + v.hi) / (2.0 * math.pi))
        shifted = v - TWO_PI * IVal.raw(k, k)
        if not (np.all(shifted.lo > -math.pi) and np.all(shifted.hi < math.pi)):
            raise NotSmooth("wrap_angle: the model reaches ±pi")
        if not np.any(k):
            return self
        return self - TWO_PI * IVal.raw(k, k)

    def _select(self, o: TaylorModel, pick_self: np.ndarray) -> TaylorModel:
        a, b = self._aligned(o)
        p = np.broadcast_to(np.asarray(pick_self, bool), (a.batch,))
        return TaylorModel(np.where(p[:, None, None], a.c, b.c), np.where(p[:, None], a.r_lo, b.r_lo),
                           np.where(p[:, None], a.r_hi, b.r_hi), a.m)

    def _chosen(self, o: Any, first: np.ndarray, second: np.ndarray, what: str) -> TaylorModel:
        """``self`` where ``first``, ``o`` where ``second`` (one of them everywhere)."""
        if not np.all(first | second):
            raise NotSmooth(f"{what}: the models' values overlap")
        if np.all(first):
            return self  # (o may be an infinite bound)
        return self._select(self._lift(o), first)

    def minimum(self, o: Any) -> TaylorModel:
        a, b = self.value(), as_ival(_value_of(o))
        return self._chosen(o, a.hi <= b.lo, b.hi <= a.lo, "minimum")

    def maximum(self, o: Any) -> TaylorModel:
        a, b = self.value(), as_ival(_value_of(o))
        return self._chosen(o, a.lo >= b.hi, b.lo >= a.hi, "maximum")

    def __abs__(self) -> TaylorModel:
        v = self.value()
        if not np.all((v.lo >= 0.0) | (v.hi <= 0.0)):
            raise NotSmooth("abs: the model's value reaches 0")
        return self._select(-self, v.lo >= 0.0)

    def exp(self) -> TaylorModel:
        u = [self.coefficient(n) for n in range(self.order + 1)]
        e = [u[0]._elementary(lambda x: (unary("exp", x),) * 4)]
        for n in range(1, self.order + 1):
            e.append(self._cauchy_at(u, e, n, True)._over(float(n)))
        return TaylorModel.series(e)

    def where(self, cond: IBool, other: TaylorModel) -> TaylorModel:
        """``self`` where ``cond`` holds, ``other`` where it fails (decided everywhere, else
        ``NotSmooth``)."""
        if not np.all(cond.decided):
            raise NotSmooth("where: the condition is undecided on the model")
        return self._select(other, cond.must)


def _column(p: Pair) -> Pair:
    """Interval ends of shape (1,) or (N,) as a column broadcasting against (N, K + 1)."""
    return p[0].reshape(-1, 1), p[1].reshape(-1, 1)


def _value_of(o: Any) -> Any:
    return o.value() if isinstance(o, TaylorModel) else o


def _plain_sum(terms: Sequence[TaylorModel]) -> TaylorModel:
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


def _sin_derivatives(x: IVal) -> tuple[IVal, ...]:
    s, c = unary("sin", x), unary("cos", x)
    return s, c, -s, -c


def _cos_derivatives(x: IVal) -> tuple[IVal, ...]:
    s, c = unary("sin", x), unary("cos", x)
    return c, -s, -c, s


def _reciprocal_derivatives(x: IVal) -> tuple[IVal, ...]:
    inv = 1.0 / x
    inv2 = inv * inv
    return inv, -inv2, 2.0 * inv2 * inv, -6.0 * inv2 * inv2


def _sqrt_derivatives(x: IVal) -> tuple[IVal, ...]:
    if np.any(np.asarray(x.lo) <= 0.0):
        unbounded = IVal.raw(np.full(np.shape(x.lo), -np.inf), np.full(np.shape(x.lo), np.inf))
        return (unbounded,) * 4
    r = unary("sqrt", x)
    inv = 1.0 / x
    return r, 0.5 / r, -0.25 * inv / r, 0.375 * inv * inv / r


def _atan_derivatives(x: IVal) -> tuple[IVal, ...]:
    w = 1.0 / (x * x + 1.0)
    return unary("atan", x), w, -2.0 * x * w * w, (6.0 * x * x - 2.0) * w * w * w


# ---------------------------------------------------------------------------------------------
# ODE solutions


def ode_taylor_models(rhs: Callable[[Sequence[Any]], Sequence[Any]], z0: Sequence[TaylorModel],
                      order: int) -> list[TaylorModel]:
    """Taylor coefficients (in time) of the solutions of ``z' = rhs(z)`` from the plain models
    ``z0``: ``z_(n+1) = f_n / (n + 1)`` as in :func:`~._jet.ode_taylor`, on models.

    Returns
    -------
    list of TaylorModel
        Per component, the series of order ``order`` (coefficient ``n`` encloses ``z^(n)(0) / n!``
        as a function of the set's coordinates).
    """
    z = list(z0)
    N, M = z[0].batch, z[0].c.shape[2]
    m = z[0].m
    for n in range(order):
        f = rhs(tuple(z))
        nxt = []
        for zi, fi in zip(z, f):
            if isinstance(fi, TaylorModel):
                coef = fi.coefficient(n) if fi.order >= n else _zero(N, M, m)
            else:
                coef = _zero(N, M, m)
                if n == 0:
                    coef = coef + (fi if isinstance(fi, IVal) else float(fi))
            if n + 1 > 1:
                coef = coef._over(float(n + 1))
            nxt.append(zi.extended(coef._padded(1, zi.m)))
        z = nxt
    return z


def _zero(N: int, M: int, m: int) -> TaylorModel:
    return TaylorModel(np.zeros((N, 1, M)), np.zeros((N, 1)), np.zeros((N, 1)), m)
