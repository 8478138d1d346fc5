"""Sets of second order: a Taylor model of the set's coordinates plus a Lohner part.

A :class:`TaylorSet` is ``{c + p(s) + A e + rho : s in [-1, 1]^m, e in [e], rho in [rho]}``:
``p`` a polynomial of degree 2 per component (:mod:`._taylor_model`) in the coordinates ``s`` of
the set it started from, ``c + A e`` a Lohner set (:class:`~._integrate.LohnerSet`) holding what
the polynomial does not (the remainders of the steps, in QR coordinates) and ``[rho]`` an
interval vector (the rounding of a conversion, absorbed at the next step). One step of length
``h`` (:func:`taylor_step`), for the solutions ``Phi_h`` of ``z' = f(z)``::

    Phi_h(c + p(s) + A e + rho) in T(s) + h^K z^[K](B) + [S] (A [e] + [rho]),
    T(s) = sum_(i<K) h^i z^[i](c + p(s))        (the Taylor coefficients on Taylor models),
    S = I + sum_(i<K) h^i J^[i]([X])            (their Jacobians over the set's hull X),

with ``B`` the a-priori enclosure of the solutions from ``X`` over ``[0, h]``: the mean-value
form of ``sum_(i<K) h^i z^[i]`` between ``c + p(s)`` and ``c + p(s) + A e + rho`` (both in
``X``), and the Lagrange remainder as in Lohner's method. The polynomial part of ``T`` is the new
``p``; its remainder, the Lagrange term and ``[S] (A [e] + [rho])`` go into the new Lohner part
(:func:`~._integrate.affine_update`). What the polynomial carries (the set's first- and
second-order shape, which a parallelepiped wraps and a first-order form grows with) is never
wrapped; only the remainders are, and they are of third order in the set's size.

The Lohner part grows with the spread of the Jacobians over the hull ``X`` (of first order in
the set's size): a set whose Lohner part has grown past a fraction of its polynomial's range
restarts (:func:`restarted`), and a set where that spread widens it fast is split in two
(:func:`split_grown`: the halves of its parameter domain, :func:`halves`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.verify._integrate import LohnerSet, _powers, affine_update, apriori_enclosure, matmat, matvec
from hybridnav.verify._interval import IVal, NotSmooth, iadd, imul, sum_axis
from hybridnav.verify._jet import ode_taylor
from hybridnav.verify._taylor_model import (TaylorModel, _U, _err, _layout, _up, n_monomials, ode_taylor_models,
                                            poly_range)

__all__ = ["TaylorSet", "halves", "restarted", "split_grown", "spread_rate", "taylor_step"]

Pair = tuple[np.ndarray, np.ndarray]

#: Columns of a Lohner set carrying less than this fraction of its largest extent stay in the
#: Lohner part when it becomes a :class:`TaylorSet`.
SIGNIFICANT = 1e-6


@dataclass(frozen=True)
class TaylorSet:
    """A batch of sets ``{c + p(s) + A e + rho}`` (see the module notes).

    Attributes
    ----------
    poly : ndarray of shape (N, d, M)
        Coefficients of ``p`` (``M`` monomials in ``m`` variables).
    m : int
    lohner : LohnerSet
        ``c + A e`` (square ``A``).
    rho_lo, rho_hi : ndarray of shape (N, d)
    """

    poly: np.ndarray
    m: int
    lohner: LohnerSet
    rho_lo: np.ndarray
    rho_hi: np.ndarray

    @property
    def n(self) -> int:
        return self.poly.shape[0]

    def box(self) -> Pair:
        """Interval hull, (N, d) ends."""
        return iadd(iadd(poly_range(self.poly, self.m), self.lohner.box()), (self.rho_lo, self.rho_hi))

    def take(self, idx: np.ndarray) -> TaylorSet:
        return TaylorSet(self.poly[idx], self.m, self.lohner.take(idx), self.rho_lo[idx], self.rho_hi[idx])

    def padded(self, m: int) -> TaylorSet:
        """The same sets with ``m >= self.m`` variables (the new ones absent from ``p``)."""
        if m == self.m:
            return self
        N, d, M0 = self.poly.shape
        poly = np.zeros((N, d, n_monomials(m)))
        poly[:, :, :M0] = self.poly  # monomials are ordered by their highest variable
        return TaylorSet(poly, m, self.lohner, self.rho_lo, self.rho_hi)

    @staticmethod
    def concat(parts: Sequence[TaylorSet]) -> TaylorSet:
        m = max(p.m for p in parts)
        parts = [p.padded(m) for p in parts]
        return TaylorSet(np.concatenate([p.poly for p in parts]), m, LohnerSet.concat([p.lohner for p in parts]),
                         np.concatenate([p.rho_lo for p in parts]), np.concatenate([p.rho_hi for p in parts]))

    def models(self, whole: bool = True) -> tuple[TaylorModel, ...]:
        """The components as plain Taylor models ``c + p(s)`` with the remainder ``[rho]`` and,
        with ``whole``, the Lohner part's ``A [e]`` (then they hold the whole set)."""
        N, d, M = self.poly.shape
        rem = (self.rho_lo, self.rho_hi)
        if whole:
            L = self.lohner
            rem = iadd(rem, matvec((L.A, L.A), (L.r_lo, L.r_hi)))
        out = []
        for i in range(d):
            base = TaylorModel(self.poly[:, i:i + 1, :].copy(), rem[0][:, i:i + 1].copy(), rem[1][:, i:i + 1].copy(),
                               self.m)
            out.append(base + self.lohner.center[:, i])
        return tuple(out)

    @staticmethod
    def from_lohner(sets: LohnerSet, m_max: int | None = None) -> TaylorSet:
        """Lohner sets ``{c + A r}`` as Taylor sets: the columns of ``A`` carrying a significant
        extent (at most ``m_max``, largest first) become the variables of ``p``, the others stay
        in the Lohner part (a doubleton's ``C`` and ``B`` columns alike)."""
        A, r_lo, r_hi = sets.A, sets.r_lo, sets.r_hi
        N, d, k = A.shape
        r = IVal.raw(r_lo, r_hi)
        mid = np.asarray(r.mid, float)
        rad = np.nextafter(np.maximum(r_hi - mid, mid - r_lo), np.inf)
        extent = np.linalg.norm(A, axis=1) * rad
        order = np.argsort(-extent, axis=1, kind="stable")
        top = np.take_along_axis(extent, order, axis=1)
        count = np.sum(top > SIGNIFICANT * top[:, :1], axis=1)
        m = int(max(1, count.max()))
        m = min(m, m_max if m_max is not None else d, k)
        cols = order[:, :m]  # (N, m)
        rows = np.arange(N)[:, None]
        Ac = np.take_along_axis(A, cols[:, None, :], axis=2)  # (N, d, m)
        mid_c, rad_c = mid[rows, cols], rad[rows, cols]
        center0 = np.einsum("ndm,nm->nd", Ac, mid_c)
        lin = Ac * rad_c[:, None, :]
        err = _err(np.einsum("ndm,nm->nd", np.abs(Ac), np.abs(mid_c) + rad_c), m)  # rounding of center0, lin
        comps = TaylorModel.affine(center0, lin)
        poly = np.stack([c.c[:, 0, :] for c in comps], axis=1)
        rest_lo, rest_hi = r_lo.copy(), r_hi.copy()
        rest_lo[rows, cols] = 0.0
        rest_hi[rows, cols] = 0.0
        if k > d:  # a doubleton: the columns left over as an interval vector, absorbed at the next step
            rho = iadd(matvec((A, A), (rest_lo, rest_hi)), (-err, err))
            eye = np.broadcast_to(np.eye(d), (N, d, d)).copy()
            zero = np.zeros((N, d))
            return TaylorSet(poly, m, LohnerSet(sets.center, eye, zero, zero.copy()), *rho)
        return TaylorSet(poly, m, LohnerSet(sets.center, A, rest_lo, rest_hi), -err, err)


def taylor_step(rhs: Callable[[Sequence[Any]], Sequence[Any]], s: TaylorSet, h: float,
                order: int) -> tuple[TaylorSet, Pair, Pair, np.ndarray, np.ndarray]:
    """One validated step of order ``order`` (see the module notes).

    Parameters
    ----------
    rhs : callable
        The field on interval components, Jets and Taylor models (one callable).
    s : TaylorSet
    h : float
    order : int
        ``K >= 2``.

    Returns
    -------
    new : TaylorSet
        At ``t + h``.
    enclosure : (ndarray, ndarray)
        The a-priori box over ``[t, t + h]``, (N, d) ends.
    end : (ndarray, ndarray)
        A box at ``t + h``.
    remainder_width : ndarray of shape (N, d)
        Width of the Lagrange term.
    ok : ndarray of bool of shape (N,)
    """
    with np.errstate(invalid="ignore", over="ignore"):
        return _taylor_step(rhs, s, h, order)


def _taylor_step(rhs, s: TaylorSet, h: float, K: int):
    N, d, _ = s.poly.shape
    x_lo, x_hi = s.box()
    b_lo, b_hi, ok = apriori_enclosure(rhs, x_lo, x_hi, h)
    b_lo = np.where(ok[:, None], b_lo, x_lo)
    b_hi = np.where(ok[:, None], b_hi, x_hi)
    p_lo, p_hi = _powers(h, K)
    # the Lagrange term h^K z^[K](B)
    zb_lo, zb_hi = ode_taylor(rhs, b_lo, b_hi, K, duals=False)
    lag = imul((zb_lo[K, :, :, 0], zb_hi[K, :, :, 0]), (p_lo[K:K + 1], p_hi[K:K + 1]))
    # S = I + sum_(i<K) h^i J^[i](X)
    c_lo, c_hi = ode_taylor(rhs, x_lo, x_hi, K - 1, duals=True)
    sj = imul((c_lo[1:K, :, :, 1:], c_hi[1:K, :, :, 1:]), (p_lo[1:K, None, None, None], p_hi[1:K, None, None, None]))
    eye = np.broadcast_to(np.eye(d), (1, N, d, d))
    S = sum_axis(np.concatenate([eye, sj[0]], axis=0), np.concatenate([eye, sj[1]], axis=0), axis=0)
    # T(s) on Taylor models from c + p(s) (+ rho)
    series = ode_taylor_models(rhs, s.models(whole=False), K - 1)
    poly = np.empty((N, d, s.poly.shape[2]))
    v_lo = np.empty((N, d))
    v_hi = np.empty((N, d))
    for i, zi in enumerate(series):
        total = zi.coefficient(0)
        for n in range(1, K):
            total = total + zi.coefficient(n) * IVal.raw(np.asarray(p_lo[n]), np.asarray(p_hi[n]))
        poly[:, i, :] = total.c[:, 0, :]
        v_lo[:, i], v_hi[:, i] = total.r_lo[:, 0], total.r_hi[:, 0]
    v = iadd((v_lo, v_hi), lag)  # (T holds c and [rho]: its models start from c + p(s) + [rho])
    L = s.lohner
    SA = matmat(S, (L.A, L.A))
    new, e_lo, e_hi, finite = affine_update(SA, L.r_lo, L.r_hi, *v)
    end = iadd(poly_range(poly, s.m), (e_lo, e_hi))
    ok = ok & finite & np.all(np.isfinite(poly), axis=(1, 2)) & np.all(np.isfinite(end[0]) & np.isfinite(end[1]), axis=1)
    zero = np.zeros((N, d))
    out = TaylorSet(poly, s.m, new, zero, zero.copy())
    return out, (b_lo, b_hi), end, lag[1] - lag[0], ok


#: A Taylor set whose Lohner part has grown past this fraction of its polynomial's range (in
#: some coordinate) starts afresh from its first-order form (:func:`restarted`). The benchmark
#: scene of ``follow_circle`` (8 sets) stops at 4.4 / 5.1 / 6.0 / 5.4 s with 0.1 / 0.2 / 1 / 2 and
#: completes with 0.5 (docs/verification.md, Measured).
RESTART_FRACTION = 0.5


def restarted(s: TaylorSet, fraction: float = RESTART_FRACTION) -> TaylorSet:
    """``s`` with the sets whose Lohner part has grown past ``fraction`` of their polynomial's
    range restarted: the set as a parallelepiped ``c' + Q r`` holding ``c + p_0 + L s + A e``
    plus the range of ``p``'s quadratic part and ``[rho]`` (:func:`~._integrate.affine_update`
    with the columns ``[L | A]``), then as a Taylor set of it (:meth:`TaylorSet.from_lohner`).

    The Lohner part's remainders grow with the Jacobian's spread over the set times their own
    size (a mean-value form over the set's hull): restarted, its directions become variables of
    the polynomial, carried without that growth, at the price of wrapping the set once.
    """
    which = grown(s, fraction)
    if not which.any():
        return s
    idx = np.flatnonzero(which)
    g = s.take(idx)
    N, d, M = g.poly.shape
    lin_idx = np.array([1 + j * (j + 3) // 2 for j in range(g.m)], dtype=int)
    quad = g.poly.copy()
    quad[:, :, 0] = 0.0
    quad[:, :, lin_idx] = 0.0
    q = iadd(poly_range(quad, g.m), (g.rho_lo, g.rho_hi))
    v = iadd(q, iadd((g.poly[:, :, 0], g.poly[:, :, 0]), (g.lohner.center, g.lohner.center)))
    cols = np.concatenate([g.poly[:, :, lin_idx], g.lohner.A], axis=2)
    r_lo = np.concatenate([-np.ones((N, g.m)), g.lohner.r_lo], axis=1)
    r_hi = np.concatenate([np.ones((N, g.m)), g.lohner.r_hi], axis=1)
    sets, _, _, finite = affine_update((cols, cols), r_lo, r_hi, *v)
    if not finite.all():
        return s
    fresh = TaylorSet.from_lohner(sets)
    if fresh.m > s.m:
        s = s.padded(fresh.m)
    elif fresh.m < s.m:
        fresh = fresh.padded(s.m)
    out = TaylorSet(s.poly.copy(), s.m, LohnerSet(s.lohner.center.copy(), s.lohner.A.copy(), s.lohner.r_lo.copy(),
                                                   s.lohner.r_hi.copy()), s.rho_lo.copy(), s.rho_hi.copy())
    out.poly[idx] = fresh.poly
    out.lohner.center[idx], out.lohner.A[idx] = fresh.lohner.center, fresh.lohner.A
    out.lohner.r_lo[idx], out.lohner.r_hi[idx] = fresh.lohner.r_lo, fresh.lohner.r_hi
    out.rho_lo[idx], out.rho_hi[idx] = fresh.rho_lo, fresh.rho_hi
    return out


@functools.lru_cache(maxsize=None)
def _half_map(m: int, j: int, sigma: float) -> np.ndarray:
    """(M, M) matrix taking the coefficients of ``p(s)`` to those of ``p`` with ``s_j = sigma / 2
    + s_j' / 2`` (``s_j^2 = 1/4 + sigma s_j' / 2 + s_j'^2 / 4``); its entries are powers of two."""
    E = _layout(m)[0]
    index = {tuple(e): k for k, e in enumerate(E)}
    expand = {0: {0: 1.0}, 1: {0: 0.5 * sigma, 1: 0.5}, 2: {0: 0.25, 1: 0.5 * sigma, 2: 0.25}}
    T = np.zeros((E.shape[0], E.shape[0]))
    for a, e in enumerate(E):
        for k, w in expand[int(e[j])].items():
            f = e.copy()
            f[j] = k
            T[index[tuple(f)], a] += w
    return T


def halves(s: TaylorSet, var: np.ndarray) -> tuple[TaylorSet, TaylorSet]:
    """The two halves of each set's parameter domain along its variable ``var`` (N,) ints:
    ``p`` re-parametrised by ``s_j = -1/2 + s_j' / 2`` and by ``s_j = 1/2 + s_j' / 2`` (each
    new coefficient a sum of at most three old ones times powers of two, its rounding added to
    ``[rho]``); the Lohner part and ``[rho]`` stay as they are. Every point of the set lies in
    one of the halves.

    Returns
    -------
    (TaylorSet, TaylorSet)
        The lower and the upper halves, batch (N,) each.
    """
    N, d, M = s.poly.shape
    out = []
    for sigma in (-1.0, 1.0):
        T = np.stack([_half_map(s.m, j, sigma) for j in range(s.m)])[np.asarray(var, int)]  # (N, M, M)
        poly = np.einsum("nab,ndb->nda", T, s.poly)
        err = _err(np.einsum("nab,ndb->nda", np.abs(T), np.abs(s.poly)), 3)
        e = _up(np.sum(err, axis=2) * (1.0 + 4.0 * M * _U) + M * 1e-300)
        rho = iadd((s.rho_lo, s.rho_hi), (-e, e))
        L = s.lohner
        out.append(TaylorSet(poly, s.m, LohnerSet(L.center.copy(), L.A.copy(), L.r_lo.copy(), L.r_hi.copy()), *rho))
    return out[0], out[1]


#: The absolute part of :func:`grown`'s criterion, and the floor of the widths in
#: :func:`spread_rate`.
GROWN_SLACK = 1e-8


def grown(s: TaylorSet, fraction: float) -> np.ndarray:
    """(N,) bool: the sets whose Lohner part has grown past ``fraction`` of their polynomial's
    range in some coordinate, beyond an absolute :data:`GROWN_SLACK` (so that a coordinate the
    set does not spread in, such as the time, decides nothing)."""
    p_lo, p_hi = poly_range(s.poly, s.m)
    l_lo, l_hi = s.lohner.box()
    return np.any((l_hi - l_lo) > fraction * (p_hi - p_lo) + GROWN_SLACK, axis=1)


def widest_variable(s: TaylorSet) -> np.ndarray:
    """(N,) per set, the variable of ``p`` that spans the largest part of its polynomial's range
    in some coordinate (the sum of the magnitudes of the monomials it appears in, relative to
    the coordinate's range)."""
    E = _layout(s.m)[0]  # (M, m)
    p_lo, p_hi = poly_range(s.poly, s.m)
    scale = np.maximum(p_hi - p_lo, 1e-300)  # (N, d)
    share = np.abs(s.poly) @ (E > 0).astype(float)  # (N, d, m)
    return np.argmax(np.max(share / scale[:, :, None], axis=1), axis=1)


def spread_rate(rhs: Callable[[Sequence[Any]], Sequence[Any]], s: TaylorSet) -> np.ndarray:
    """(N,) the rate per unit time at which the spread of the field's Jacobian over each set's
    hull widens its Lohner part in the mean-value form: the largest, over the coordinates, of
    ``sum_j rad(J)_ij w_j / w_i`` (``w`` the Lohner part's widths plus :data:`GROWN_SLACK`);
    0 for every set where the field has no Jacobian on the hulls (the next step says why)."""
    x_lo, x_hi = s.box()
    try:
        with np.errstate(invalid="ignore", over="ignore"):
            c_lo, c_hi = ode_taylor(rhs, x_lo, x_hi, 1, duals=True)
    except (NotSmooth, FloatingPointError):
        return np.zeros(s.n)
    rad = 0.5 * (c_hi[1, :, :, 1:] - c_lo[1, :, :, 1:])  # (N, d, d): the field's Jacobian over the hull
    l_lo, l_hi = s.lohner.box()
    w = (l_hi - l_lo) + GROWN_SLACK
    rate = np.max(np.einsum("nij,nj->ni", rad, w) / w, axis=1)
    return np.where(np.isfinite(rate), rate, np.inf)


#: Sets whose Lohner part widens faster than this (per second) through the Jacobian's spread
#: over them (:func:`spread_rate`) are split while there is room (:func:`split_grown`).
SPLIT_RATE = 0.1


def split_grown(s: TaylorSet, room: int, rhs: Callable[[Sequence[Any]], Sequence[Any]],
                rate: float | None = None) -> tuple[TaylorSet, np.ndarray]:
    """``s`` with up to ``room`` of its sets whose Lohner part widens faster than ``rate``
    (default :data:`SPLIT_RATE`) through the Jacobian's spread over them (:func:`spread_rate`)
    split in two (:func:`halves`, along :func:`widest_variable`), the fastest first.

    The halves' hulls are smaller, so the Jacobian's spread over them, and with it the growth of
    their Lohner parts, is smaller (the spread is of first order in the set's size).

    Returns
    -------
    sets : TaylorSet
        The sets not split, then the lower halves, then the upper ones.
    parent : ndarray of int of shape (N',)
        The set of ``s`` each comes from.
    """
    rate = SPLIT_RATE if rate is None else rate
    keep = np.arange(s.n)
    if room <= 0:
        return s, keep
    g = spread_rate(rhs, s)
    cand = np.flatnonzero(g > rate)
    if cand.size == 0:
        return s, keep
    cand = cand[np.argsort(-g[cand], kind="stable")][:room]
    rest = np.setdiff1d(keep, cand)
    part = s.take(cand)
    lo, hi = halves(part, widest_variable(part))
    return TaylorSet.concat([s.take(rest), lo, hi]), np.concatenate([rest, cand, cand])
