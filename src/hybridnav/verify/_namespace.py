"""The interval array namespace: what control laws receive as ``xp`` inside the verifier.

It implements :class:`hybridnav.xp.ArrayNamespace` on :class:`~hybridnav.verify._interval.IVal`
(interval arrays), on :class:`~hybridnav.verify._jet.Jet` (Taylor series with interval
coefficients) and on :class:`~hybridnav.verify._taylor_model.TaylorModel` (series of Taylor
models), dispatching on the argument type; floats are taken as exact points.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav.verify._interval import (
    PI,
    TWO_PI,
    IBool,
    IVal,
    NotSmooth,
    as_ival,
    binary,
    unary,
    wrap_angle_shift,
)
from hybridnav.verify._jet import Jet
from hybridnav.verify._taylor_model import TaylorModel

__all__ = ["AngleUnion", "interval_namespace"]


#: The series types: field code on them gives Taylor coefficients in time.
_SERIES = (Jet, TaylorModel)


def _lift_pair(a: Any, b: Any) -> tuple[Any, Any]:
    if isinstance(a, TaylorModel) or isinstance(b, TaylorModel):
        return (a, a._lift(b)) if isinstance(a, TaylorModel) else (b._lift(a), b)
    if isinstance(a, Jet):
        return a, a._lift(b)
    return b._lift(a), b


class _IntervalNamespace:
    """Interval (and Taylor-series) versions of the namespace functions."""

    def sin(self, a: Any) -> Any:
        return a.sin() if isinstance(a, _SERIES) else unary("sin", as_ival(a))

    def cos(self, a: Any) -> Any:
        return a.cos() if isinstance(a, _SERIES) else unary("cos", as_ival(a))

    def sqrt(self, a: Any) -> Any:
        return a.sqrt() if isinstance(a, _SERIES) else unary("sqrt", as_ival(a))

    def exp(self, a: Any) -> Any:
        return a.exp() if isinstance(a, _SERIES) else unary("exp", as_ival(a))

    def expm1(self, a: Any) -> Any:
        """``exp(a) - 1`` (crival's correctly rounded ``expm1`` on intervals; on a Taylor series
        the series of ``exp`` less 1, the same derivatives)."""
        return a.exp() - 1.0 if isinstance(a, _SERIES) else unary("expm1", as_ival(a))

    def tanh(self, a: Any) -> Any:
        return a.tanh() if isinstance(a, _SERIES) else unary("tanh", as_ival(a))

    def atan2(self, y: Any, x: Any) -> Any:
        """Across its cut (``x < 0``, ``y`` reaching 0) an :class:`AngleUnion` of the two ends of
        the circle, whose hull is the whole ``[-pi, pi]`` as before."""
        if isinstance(y, _SERIES) or isinstance(x, _SERIES):
            yj, xj = _lift_pair(y, x)
            return yj.atan2_with(xj)
        y, x = as_ival(y), as_ival(x)
        out = binary("atan2", y, x)
        cut = (x.hi < 0.0) & (y.lo <= 0.0) & (y.hi >= 0.0)
        if not np.any(cut):
            return out
        # on the cut atan2 = wrap_angle(pi - atan2(y, -x)), the inner atan2 smooth (-x > 0)
        return _wrapped_pieces(PI - binary("atan2", y, -x), out, cut)

    def minimum(self, a: Any, b: Any) -> Any:
        if isinstance(a, TaylorModel) or isinstance(b, TaylorModel):  # (an infinite bound is not lifted)
            return a.minimum(b) if isinstance(a, TaylorModel) else b.minimum(a)
        if isinstance(a, Jet) or isinstance(b, Jet):
            aj, bj = _lift_pair(a, b)
            return aj.minimum(bj)
        return _ends_minimum(as_ival(a), as_ival(b))

    def maximum(self, a: Any, b: Any) -> Any:
        if isinstance(a, TaylorModel) or isinstance(b, TaylorModel):  # (an infinite bound is not lifted)
            return a.maximum(b) if isinstance(a, TaylorModel) else b.maximum(a)
        if isinstance(a, Jet) or isinstance(b, Jet):
            aj, bj = _lift_pair(a, b)
            return aj.maximum(bj)
        return _ends_maximum(as_ival(a), as_ival(b))

    def hypot(self, a: Any, b: Any) -> Any:
        return self.sqrt(a**2 + b**2)

    def sinc(self, a: Any) -> Any:
        """NumPy's normalised ``sin(pi a) / (pi a)`` (see :mod:`~hybridnav.verify._sinc`)."""
        from hybridnav.verify._sinc import interval_sinc, jet_sinc

        if isinstance(a, TaylorModel):
            raise NotSmooth("sinc of a Taylor model")
        x = a * PI if isinstance(a, Jet) else as_ival(a) * PI
        return jet_sinc(x) if isinstance(x, Jet) else interval_sinc(x)

    def abs(self, a: Any) -> Any:
        return a.abs() if isinstance(a, AngleUnion) else abs(a)

    def clip(self, a: Any, lo: Any, hi: Any) -> Any:
        """``min(max(a, lo), hi)``: exact where the interval is on one side of each bound (a
        Taylor series straddling a bound raises ``NotSmooth``)."""
        return self.minimum(self.maximum(a, lo), hi)

    def where(self, c: Any, a: Any, b: Any) -> Any:
        """``a`` where ``c`` surely holds, ``b`` where it surely fails, the hull of both where
        undecided (truth values give an ``IBool``: "may" where either branch may hold). The
        selection may jump there, so a Taylor series has no derivatives there:
        of order >= 2 it raises ``NotSmooth``; of order <= 1 (gradients, Lie derivatives) its
        derivative coefficients are NaN, which every consumer reads as unknown — and which do
        not reach a result that does not depend on this selection (a law computing more than a
        margin needs)."""
        cond = IBool.of(c)
        must, may = cond.must, cond.may
        if isinstance(a, TaylorModel) or isinstance(b, TaylorModel):
            am, bm = _lift_pair(a, b)
            return am.where(cond, bm)  # decided everywhere, else NotSmooth
        if must.ndim == 0 and must == may and not (_is_truth(a) and _is_truth(b)):
            # one decided condition for the whole batch (a selection on the discrete state):
            # the chosen side, as the general path below would form it
            out = _chosen(a if must else b, a, b)
            if out is not None:
                return out
        if _is_truth(a) and _is_truth(b) and (isinstance(a, IBool) or isinstance(b, IBool) or not cond.decided.all()):
            a, b = IBool.of(a), IBool.of(b)  # a three-valued selection of truth values
            return IBool((must & a.must) | (~may & b.must) | (a.must & b.must),
                         (may & a.may) | (~must & b.may))
        if isinstance(a, Jet) or isinstance(b, Jet):
            aj, bj = _lift_pair(a, b)
            amb = np.broadcast_to(may & ~must, (aj.batch,))
            ambiguous = bool(amb.any())
            if ambiguous and aj.order > 1:
                raise NotSmooth("where: the condition is undecided on the interval")
            pick_a = np.broadcast_to(must, (aj.batch,))[None, :, None]
            amb3 = amb[None, :, None]
            lo = np.where(pick_a, aj.lo, np.where(amb3, np.minimum(aj.lo, bj.lo), bj.lo))
            hi = np.where(pick_a, aj.hi, np.where(amb3, np.maximum(aj.hi, bj.hi), bj.hi))
            if ambiguous:
                unknown = amb3 & (np.arange(lo.shape[0])[:, None, None] + np.arange(lo.shape[2])[None, None, :] > 0)
                lo = np.where(unknown, np.nan, lo)
                hi = np.where(unknown, np.nan, hi)
            return Jet(lo, hi)
        if not isinstance(a, IVal) and not isinstance(b, IVal) and np.all(must == may):
            out = np.where(must, a, b)
            return float(out) if np.ndim(out) == 0 else out
        ai, bi = as_ival(a), as_ival(b)
        lo = np.where(must, ai.lo, np.where(may, np.minimum(ai.lo, bi.lo), bi.lo))
        hi = np.where(must, ai.hi, np.where(may, np.maximum(ai.hi, bi.hi), bi.hi))
        return IVal.raw(np.asarray(lo, float), np.asarray(hi, float))

    def wrap_angle(self, a: Any) -> Any:
        """``a`` mapped to (-pi, pi]; the whole [-pi, pi] where the interval reaches ±pi after the
        shift (a Taylor series there raises ``NotSmooth``)."""
        if isinstance(a, _SERIES):
            return a.wrap_angle()
        if isinstance(a, AngleUnion):
            return a.wrap_angle()
        a = as_ival(a)
        shifted, inside = wrap_angle_shift(a)
        whole = IVal.raw(np.where(inside, shifted.lo, -PI.hi), np.where(inside, shifted.hi, PI.hi))
        cut = ~inside & (a.hi - a.lo < math.pi)
        if not np.any(cut):
            return whole
        return _wrapped_pieces(shifted, whole, cut)

    def unwrap_like(self, a: Any, ref: Any) -> Any:
        """``a + 2 pi k`` nearest ``ref``: ``k`` from the midpoints, valid where ``ref - a`` stays
        within one branch (``|ref - a - 2 pi k| < pi``); elsewhere the hull over the possible
        ``k``. A Taylor series ``a`` keeps its derivatives (the shift is constant)."""
        if isinstance(a, TaylorModel):  # a constant shift, from the value's branch
            k = _branch(a.value(), as_ival(ref.value() if isinstance(ref, _SERIES) else ref))
            if k is None:
                raise NotSmooth("unwrap_like: the branch is not unique on the Taylor model")
            return a + TWO_PI * IVal.raw(k, k)
        if isinstance(ref, TaylorModel):
            ref = ref.value()
        if isinstance(ref, Jet):
            ref = ref.value()
        if isinstance(a, Jet):
            v = a.value()
            k = _branch(v, as_ival(ref))
            if k is None:
                raise NotSmooth("unwrap_like: the branch is not unique on the interval")
            shift = TWO_PI * IVal.raw(k, k)
            lo, hi = a.lo.copy(), a.hi.copy()
            sh = v + shift
            lo[0, :, 0], hi[0, :, 0] = sh.lo, sh.hi
            return Jet(lo, hi)
        a, ref = as_ival(a), as_ival(ref)
        d = ref - a
        # k = round(d / 2 pi) is nondecreasing in d: every value for d in [d.lo, d.hi] lies in
        # [k0, k1] (with slack for the rounding of the division and for ties)
        k0 = np.floor(d.lo / (2.0 * math.pi) + 0.5 - 1e-9)
        k1 = np.ceil(d.hi / (2.0 * math.pi) - 0.5 + 1e-9)
        lo = a + TWO_PI * IVal.raw(k0, k0)
        hi = a + TWO_PI * IVal.raw(k1, k1)
        return IVal.raw(np.minimum(lo.lo, hi.lo), np.maximum(lo.hi, hi.hi))

    def floor(self, a: Any) -> Any:
        """``floor`` end by end (exact; a Taylor series has no derivatives there)."""
        if isinstance(a, _SERIES):
            raise NotSmooth("floor of a Taylor series")
        if not isinstance(a, IVal):
            return float(np.floor(a)) if np.ndim(a) == 0 else np.floor(a)
        return IVal.raw(np.floor(a.lo), np.floor(a.hi))

    def take(self, table: np.ndarray, index: Any) -> Any:
        """``table`` at an index (truncated to an integer, as on NumPy): a point index gives the
        entry, an interval the hull of the entries over the integers it may truncate to."""
        if isinstance(index, _SERIES):
            raise NotSmooth("take at a Taylor series index")
        table = np.asarray(table, dtype=float)
        if not isinstance(index, IVal):
            return table[np.asarray(index).astype(np.intp)]
        first = np.clip(np.trunc(index.lo), 0, table.size - 1).astype(np.intp)
        last = np.clip(np.trunc(index.hi), 0, table.size - 1).astype(np.intp)
        if np.all(first == last):
            return IVal.raw(table[first], table[last])
        span = np.arange(table.size)
        inside = (span >= np.asarray(first)[..., None]) & (span <= np.asarray(last)[..., None])
        return IVal.raw(np.min(np.where(inside, table, np.inf), axis=-1),
                        np.max(np.where(inside, table, -np.inf), axis=-1))

    pi = math.pi
    inf = math.inf
    name = "interval"

    def __repr__(self) -> str:
        return "interval_namespace"


def _chosen(v: Any, a: Any, b: Any) -> Any:
    """``v`` (``a`` or ``b``) as ``where`` returns a side it selects everywhere: a Jet (a constant
    lifted onto the other side's shape; ``None`` for Jets of two shapes) when either side is one, an ``IVal`` of the broadcast
    shape when either is an interval, else the plain value (new arrays: results are not views
    of the operands)."""
    if isinstance(a, Jet) or isinstance(b, Jet):
        aj, bj = _lift_pair(a, b)
        if aj.lo.shape == bj.lo.shape:
            j = aj if v is a else bj
            return Jet(j.lo.copy(), j.hi.copy())
        return None
    if isinstance(a, IVal) or isinstance(b, IVal):
        ai, bi = as_ival(a), as_ival(b)
        shape = np.broadcast_shapes(np.shape(ai.lo), np.shape(bi.lo))
        iv = ai if v is a else bi
        return IVal.raw(np.array(np.broadcast_to(iv.lo, shape), dtype=float),
                        np.array(np.broadcast_to(iv.hi, shape), dtype=float))
    out = np.where(v is a, a, b)
    return float(out) if np.ndim(out) == 0 else out


class AngleUnion(IVal):
    """A value in the union of two intervals ``a | b`` (arrays of one shape): the wrapped angle of
    an interval that reaches ±pi, which lies near both ends of (-pi, pi]. Its own ends are the
    hull (every operation but those below reads it as that interval, as before); sums and
    differences with plain values, negation, ``wrap_angle``, ``abs`` and comparisons keep the two
    pieces, so that a test of the wrapped angle that holds on both ends of the circle (``|alpha|
    > pi / 2``: ``cos(alpha) < 0``, continuous across the cut) is decided."""

    __slots__ = ("a", "b")

    @classmethod
    def of(cls, a: IVal, b: IVal) -> AngleUnion:
        obj = cls.raw(np.minimum(a.lo, b.lo), np.maximum(a.hi, b.hi))
        obj.a, obj.b = a, b
        return obj

    def _pieces(self, fn: Any) -> AngleUnion:
        return AngleUnion.of(fn(self.a), fn(self.b))

    def __add__(self, o: Any) -> Any:
        return NotImplemented if isinstance(o, AngleUnion) else self._pieces(lambda v: v + o)

    def __radd__(self, o: Any) -> Any:
        return self._pieces(lambda v: o + v)

    def __sub__(self, o: Any) -> Any:
        return NotImplemented if isinstance(o, AngleUnion) else self._pieces(lambda v: v - o)

    def __rsub__(self, o: Any) -> Any:
        return self._pieces(lambda v: o - v)

    def __neg__(self) -> AngleUnion:
        return self._pieces(lambda v: -v)

    def wrap_angle(self) -> Any:
        """Each piece wrapped (itself a union where it reaches ±pi), the pieces regrouped into
        the hull of those above 0 and the hull of those below."""
        pieces = []
        for w in (interval_namespace.wrap_angle(v) for v in (self.a, self.b)):
            pieces += [w.a, w.b] if isinstance(w, AngleUnion) else [w]
        groups = []
        for upper in (True, False):
            lo = np.full(np.shape(self.lo), np.inf)
            hi = np.full(np.shape(self.lo), -np.inf)
            for v in pieces:
                take = (v.lo + v.hi >= 0.0) == upper
                lo, hi = np.where(take, np.minimum(lo, v.lo), lo), np.where(take, np.maximum(hi, v.hi), hi)
            groups.append((lo, hi))
        (ua, ub), (la, lb) = groups
        empty_u, empty_l = ua > ub, la > lb  # (every piece on one side: both groups that one)
        ua, ub = np.where(empty_u, la, ua), np.where(empty_u, lb, ub)
        la, lb = np.where(empty_l, ua, la), np.where(empty_l, ub, lb)
        return AngleUnion.of(IVal.raw(ua, ub), IVal.raw(la, lb))

    def __abs__(self) -> IVal:
        return self.abs()

    def abs(self) -> IVal:
        aa, ab = abs(IVal.raw(self.a.lo, self.a.hi)), abs(IVal.raw(self.b.lo, self.b.hi))
        return IVal.raw(np.minimum(aa.lo, ab.lo), np.maximum(aa.hi, ab.hi))

    def _both(self, op: Any) -> IBool:
        """The comparison on each piece: it holds surely where it holds on both, possibly where on either."""
        ca, cb = op(IVal.raw(self.a.lo, self.a.hi)), op(IVal.raw(self.b.lo, self.b.hi))
        return IBool(ca.must & cb.must, ca.may | cb.may)

    def __gt__(self, o: Any) -> IBool:
        return self._both(lambda v: v > o)

    def __ge__(self, o: Any) -> IBool:
        return self._both(lambda v: v >= o)

    def __lt__(self, o: Any) -> IBool:
        return self._both(lambda v: v < o)

    def __le__(self, o: Any) -> IBool:
        return self._both(lambda v: v <= o)

    def __eq__(self, o: Any) -> IBool:  # type: ignore[override]
        return self._both(lambda v: v == o)

    def __ne__(self, o: Any) -> IBool:  # type: ignore[override]
        return ~(self == o)

    __hash__ = object.__hash__


def _wrapped_pieces(u: IVal, whole: IVal, cut: np.ndarray) -> Any:
    """``wrap_angle(u)`` as an :class:`AngleUnion` where ``cut`` (``u`` reaching ±pi, narrower
    than pi), ``whole`` elsewhere: the part of ``u`` within (-pi, pi] and the part beyond shifted
    by ``-/+ 2 pi`` (outward: ``PI``, ``TWO_PI`` enclose pi, 2 pi)."""
    near_hi = u.mid > 0.0  # the interval reaches +pi (else -pi)
    lo_a = np.where(near_hi, np.maximum(u.lo, -PI.hi), (u + TWO_PI).lo)
    hi_a = np.full(np.shape(lo_a), PI.hi)
    lo_b = np.full(np.shape(lo_a), -PI.hi)
    hi_b = np.where(near_hi, (u - TWO_PI).hi, np.minimum(u.hi, PI.hi))
    a = IVal.raw(np.where(cut, lo_a, whole.lo), np.where(cut, hi_a, whole.hi))
    b = IVal.raw(np.where(cut, lo_b, whole.lo), np.where(cut, hi_b, whole.hi))
    return AngleUnion.of(a, b)


def _is_truth(v: Any) -> bool:
    """A truth value: an ``IBool``, a Python or NumPy bool, or an array of them."""
    return isinstance(v, (IBool, bool, np.bool_)) or (isinstance(v, np.ndarray) and v.dtype == bool)


def _ends_minimum(a: IVal, b: IVal) -> IVal:
    """``min`` of intervals, end by end (exact; infinite ends such as a running ``-inf`` start
    are fine, which they are not for crival's intervals)."""
    return IVal.raw(np.minimum(a.lo, b.lo), np.minimum(a.hi, b.hi))


def _ends_maximum(a: IVal, b: IVal) -> IVal:
    return IVal.raw(np.maximum(a.lo, b.lo), np.maximum(a.hi, b.hi))


def _branch(a: IVal, ref: IVal) -> np.ndarray | None:
    """The unique ``k`` with ``|ref - a - 2 pi k| < pi`` over the intervals, or None."""
    d = ref - a
    k = np.round(d.mid / (2.0 * math.pi))
    ok = (d.lo - 2.0 * math.pi * k > -math.pi + 1e-9) & (d.hi - 2.0 * math.pi * k < math.pi - 1e-9)
    return k if np.all(ok) else None


interval_namespace = _IntervalNamespace()
"""Intervals and interval Taylor series as an :class:`hybridnav.xp.ArrayNamespace`."""

