"""Validated interval Taylor integration (the "MIT" of docs/seed000_001.md §0.5), batched over boxes.

A set is kept in Lohner's form ``{c + A r : r in [r]}`` (``c`` a point, ``A`` a float matrix,
``[r]`` an interval vector), one per batch entry. One step of length ``h``:

1. **Prediction** (Picard–Lindelöf): find ``B`` with ``[z_j] + [0, h] f(B) ⊆ B``, inflating ``B``
   a few times; then every solution from ``[z_j]`` exists on ``[0, h]`` and stays in ``B``.
2. **Correction** (mean-value form, Lohner): with Taylor coefficients ``z^[i]`` of order
   ``K`` (``z^[i]`` at the point ``c``, their Jacobians over the box ``[z_j]``, ``z^[K]`` over
   ``B``)::

       z_(j+1) ∈ c + sum_(i<K) h^i z^[i](c) + h^K z^[K](B) + (I + sum_(i<K) h^i J^[i]([z_j])) A [r]

   and the new ``A`` is the ``Q`` of a QR factorisation of the midpoint of ``S A`` (columns
   ordered by the size they carry), which keeps the wrapping effect down; ``Q``'s inverse is
   enclosed rigorously from ``Q^T Q``. A doubleton ``{c + C r_0 + B r_b}`` (``A = [C | B]``)
   keeps the set it started from in ``C r_0`` (``C <- mid(S C)``, never inverted) and takes the
   rest into ``B r_b`` in QR coordinates (:func:`doubleton_update`).

Everything is interval arithmetic with outward rounding (crival), including ``h^i`` and the sums.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import ival
import numpy as np

from hybridnav.verify import _kernels as kern
from hybridnav.verify._interval import IVal, NotSmooth, iadd, imul, isub, kernels_enabled, sum_axis
from hybridnav.verify._jet import Jet, clarke_jacobians, ode_taylor
from hybridnav.verify._tape import evaluate_method

__all__ = ["LohnerSet", "StepOutcome", "affine_update", "apriori_enclosure", "clarke_step", "direct_step",
           "doubleton_update", "lohner_step"]

IntervalRhs = Callable[[Sequence[IVal]], Sequence[Any]]
JetRhs = Callable[[Sequence[Any]], Sequence[Any]]


@dataclass(frozen=True)
class LohnerSet:
    """A batch of sets ``{c + A r}``.

    ``A`` is square, or ``(N, d, 2 d)``: a doubleton ``{c + C r_0 + B r_b}`` with ``A = [C |
    B]`` and ``r = (r_0, r_b)`` (:meth:`as_doubleton`, :func:`doubleton_update`).

    Attributes
    ----------
    center : ndarray of shape (N, d)
    A : ndarray of shape (N, d, d) or (N, d, 2 d)
    r_lo, r_hi : ndarray of shape (N, d) or (N, 2 d)
    """

    center: np.ndarray
    A: np.ndarray
    r_lo: np.ndarray
    r_hi: np.ndarray

    @property
    def n(self) -> int:
        return self.center.shape[0]

    @staticmethod
    def from_box(lo: np.ndarray, hi: np.ndarray) -> LohnerSet:
        """Boxes ``[lo, hi]`` (N, d) as Lohner sets (``A = I``)."""
        c = IVal.raw(lo, hi).mid
        r = IVal.raw(lo, hi) - IVal.raw(c, c)
        N, d = lo.shape
        return LohnerSet(c, np.broadcast_to(np.eye(d), (N, d, d)).copy(), r.lo, r.hi)

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """Interval hull ``c + A [r]``, shape (N, d) each."""
        return affine_image(self.center, self.A, self.r_lo, self.r_hi)

    def take(self, idx: np.ndarray) -> LohnerSet:
        return LohnerSet(self.center[idx], self.A[idx], self.r_lo[idx], self.r_hi[idx])

    @property
    def is_doubleton(self) -> bool:
        return self.A.shape[2] > self.A.shape[1]

    def as_doubleton(self) -> LohnerSet:
        """The same sets as doubletons: ``C = A``, ``r_0 = r``, ``B = I``, ``r_b = 0``."""
        if self.is_doubleton:
            return self
        N, d = self.center.shape
        zero = np.zeros((N, d))
        return LohnerSet(self.center, np.concatenate([self.A, np.broadcast_to(np.eye(d), (N, d, d))], axis=2),
                         np.concatenate([self.r_lo, zero], axis=1), np.concatenate([self.r_hi, zero], axis=1))

    @staticmethod
    def concat(parts: Sequence[LohnerSet]) -> LohnerSet:
        """The sets of ``parts`` in one batch (all as doubletons if one of them is)."""
        if any(p.is_doubleton for p in parts):
            parts = [p.as_doubleton() for p in parts]
        return LohnerSet(*(np.concatenate([getattr(p, f) for p in parts], axis=0)
                           for f in ("center", "A", "r_lo", "r_hi")))


Pair = tuple[np.ndarray, np.ndarray]


def matmat(M: Pair, P: Pair) -> Pair:
    """Interval ``M P``: (N, d, k) x (N, k, m) -> (N, d, m)."""
    if kernels_enabled():
        N, d, _ = M[0].shape
        out = np.empty((N, d, P[0].shape[2])), np.empty((N, d, P[0].shape[2]))
        kern.imatmul(*(np.ascontiguousarray(a, dtype=float) for a in (*M, *P)), *out)
        return out
    prod = imul((M[0][:, :, :, None], M[1][:, :, :, None]), (P[0][:, None, :, :], P[1][:, None, :, :]))
    return sum_axis(*prod, axis=2)


def matvec(M: Pair, v: Pair) -> Pair:
    """Interval ``M v``: ``M`` (N, d, k), ``v`` (N, k) -> (N, d)."""
    lo, hi = matmat(M, (v[0][:, :, None], v[1][:, :, None]))
    return lo[:, :, 0], hi[:, :, 0]


def affine_image(c: np.ndarray, A: np.ndarray, r_lo: np.ndarray, r_hi: np.ndarray) -> Pair:
    """Interval enclosure of ``c + A [r]`` (N, d)."""
    return iadd((c, c), matvec((A, A), (r_lo, r_hi)))


def _eval_interval(rhs: IntervalRhs, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``rhs`` on boxes (N, d) as interval components; returns (N, d) ends (NaN-free or inf)."""
    N, d = lo.shape
    out = evaluate_method(rhs, lo, hi)  # (by a tape where rhs is a model's method)
    f_lo = np.empty((N, d))
    f_hi = np.empty((N, d))
    for k, fk in enumerate(out):
        if isinstance(fk, IVal):
            f_lo[:, k] = np.broadcast_to(fk.lo, (N,))
            f_hi[:, k] = np.broadcast_to(fk.hi, (N,))
        else:
            f_lo[:, k] = f_hi[:, k] = float(fk)
    bad = ~(np.isfinite(f_lo) & np.isfinite(f_hi))
    f_lo[bad] = -np.inf
    f_hi[bad] = np.inf
    return f_lo, f_hi


def apriori_enclosure(rhs: IntervalRhs, lo: np.ndarray, hi: np.ndarray, h: float, *,
                      inflation: float = 0.05, iterations: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box ``B`` holding every solution from ``[lo, hi]`` over ``[0, h]`` (Picard–Lindelöf).

    The trial box is ``[z] + [0, h] f([z])`` widened a little; after each failed test
    ``[z] + [0, h] f(T) ⊆ T`` the ends that stuck out are pushed out by twice the excess
    (extrapolating the fixed-point iteration, end by end, so that a small coordinate coupled to a
    large one gets the room it needs without every coordinate being inflated).

    Parameters
    ----------
    rhs : callable
        The field on interval components.
    lo, hi : ndarray of shape (N, d)
        Start boxes.
    h : float
        Step length.
    inflation : float
        Relative widening of the first trial box.
    iterations : int
        Tries before giving up.

    Returns
    -------
    B_lo, B_hi : ndarray of shape (N, d)
    ok : ndarray of bool of shape (N,)
        Where the enclosure was proved (elsewhere ``B`` is meaningless).
    """
    hh = (np.zeros(1), np.full(1, h))
    f = _eval_interval(rhs, lo, hi)
    b_lo, b_hi = iadd((lo, hi), imul(hh, f))
    w = (b_hi - b_lo) * inflation + 1e-13 * (1.0 + np.abs(b_lo) + np.abs(b_hi))
    t_lo, t_hi = b_lo - w, b_hi + w
    ok = np.zeros(lo.shape[0], dtype=bool)
    res_lo, res_hi = t_lo.copy(), t_hi.copy()
    for _ in range(iterations):
        f = _eval_interval(rhs, t_lo, t_hi)
        n_lo, n_hi = iadd((lo, hi), imul(hh, f))
        inside = np.all((n_lo >= t_lo) & (n_hi <= t_hi) & np.isfinite(n_lo) & np.isfinite(n_hi),
                        axis=1) & ~ok
        if np.any(inside):
            # one refinement: [z] + [0, h] f(N) ⊆ N again (inclusion isotonicity); evaluated on
            # the whole batch (batched fields may rely on its layout), used where proved
            f2 = _eval_interval(rhs, n_lo, n_hi)
            r_lo, r_hi = iadd((lo, hi), imul(hh, f2))
            res_lo[inside] = np.maximum(r_lo, n_lo)[inside]
            res_hi[inside] = np.minimum(r_hi, n_hi)[inside]
            ok |= inside
        if ok.all():
            break
        t_lo, t_hi = _grown_trial(t_lo, t_hi, n_lo, n_hi)
    return res_lo, res_hi, ok


def _grown_trial(t_lo: np.ndarray, t_hi: np.ndarray, n_lo: np.ndarray,
                 n_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The next trial box of an a-priori iteration (N, d): the hull of the trial ``T`` and its
    image ``N``, widened by twice what ``N`` stuck out of ``T`` and a relative 1e-13."""
    out_lo = np.maximum(t_lo - n_lo, 0.0)
    out_hi = np.maximum(n_hi - t_hi, 0.0)
    return (np.minimum(t_lo, n_lo) - 2.0 * out_lo - 1e-13 * (1.0 + np.abs(t_lo)),
            np.maximum(t_hi, n_hi) + 2.0 * out_hi + 1e-13 * (1.0 + np.abs(t_hi)))


def apriori_faces(rhs: IntervalRhs, lo: np.ndarray, hi: np.ndarray, h: float, *,
                  iterations: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box ``B`` holding every solution of ``z' in F(z)`` from ``[lo, hi]`` over ``[0, h]``,
    with ``F`` read face by face: ``B_i = [lo_i + h min(0, m_i), hi_i + h max(0, M_i)]``,
    ``m_i`` the lower bound of ``F_i`` on the slab of a trial box ``T`` below ``lo_i``
    (``z_i in [T_i^lo, lo_i]``, the other components over ``T``), ``M_i`` the upper bound on the
    slab above ``hi_i``, proved where ``B`` lies strictly inside ``T``. (A solution reaching
    ``B_i^lo`` first leaves ``z_i >= lo_i`` at some ``tau`` and then stays in the slab, where
    ``z_i' >= m_i``.) Unlike :func:`apriori_enclosure` a component's own decay is read at its
    bound (``-k z_i`` on the slab above ``hi_i`` is at most ``-k hi_i``), so a contracting
    component is not widened by ``h k`` times its width; ``F`` may be any interval
    enclosure of the field, e.g. the hull of several fields (a differential inclusion).

    Parameters
    ----------
    rhs : callable
        The field on interval components.
    lo, hi : ndarray of shape (N, d)
    h : float

    Returns
    -------
    B_lo, B_hi : ndarray of shape (N, d)
    ok : ndarray of bool of shape (N,)
        Where the enclosure was proved.
    """
    N, d = lo.shape
    hh = (np.zeros(1), np.full(1, h))
    b_lo, b_hi = iadd((lo, hi), imul(hh, _eval_interval(rhs, lo, hi)))
    w = (b_hi - b_lo) * 0.05 + 1e-13 * (1.0 + np.abs(b_lo) + np.abs(b_hi))
    t_lo, t_hi = b_lo - w, b_hi + w
    ok = np.zeros(N, dtype=bool)
    res_lo, res_hi = t_lo.copy(), t_hi.copy()
    rows = np.arange(N)
    for _ in range(iterations):
        s_lo = np.repeat(t_lo[None], 2 * d, axis=0)  # (2d, N, d): lower slabs, then upper slabs
        s_hi = np.repeat(t_hi[None], 2 * d, axis=0)
        for i in range(d):
            s_hi[i, :, i] = np.maximum(lo[:, i], t_lo[:, i])
            s_lo[d + i, :, i] = np.minimum(hi[:, i], t_hi[:, i])
        f_lo, f_hi = _eval_interval(rhs, s_lo.reshape(2 * d * N, d), s_hi.reshape(2 * d * N, d))
        f_lo, f_hi = f_lo.reshape(2 * d, N, d), f_hi.reshape(2 * d, N, d)
        m = np.stack([f_lo[i, rows, i] for i in range(d)], axis=1)
        M = np.stack([f_hi[d + i, rows, i] for i in range(d)], axis=1)
        # [lo + h min(0, m), hi + h max(0, M)], outward-rounded
        n_lo, n_hi = iadd((lo, hi), imul((np.full(1, h), np.full(1, h)), (np.minimum(m, 0.0), np.maximum(M, 0.0))))
        n_lo = np.where(m >= 0.0, lo, n_lo)
        n_hi = np.where(M <= 0.0, hi, n_hi)
        inside = np.all((n_lo > t_lo) & (n_hi < t_hi) & np.isfinite(n_lo) & np.isfinite(n_hi), axis=1) & ~ok
        res_lo[inside], res_hi[inside] = n_lo[inside], n_hi[inside]
        ok |= inside
        if ok.all():
            break
        t_lo, t_hi = _grown_trial(t_lo, t_hi, n_lo, n_hi)
    return res_lo, res_hi, ok


@dataclass(frozen=True)
class StepOutcome:
    """One validated step for a batch.

    Attributes
    ----------
    new : LohnerSet
        Enclosure at ``t + h``.
    enclosure_lo, enclosure_hi : ndarray of shape (N, d)
        A-priori enclosure over ``[t, t + h]``.
    end_lo, end_hi : ndarray of shape (N, d)
        Box enclosure at ``t + h`` (tighter than the hull of ``new`` in general).
    remainder_width : ndarray of shape (N, d)
        Width of ``h^K z^[K](B)`` (for step-size control).
    ok : ndarray of bool of shape (N,)
        Where the step is proved (the a-priori enclosure was found and everything is finite).
    inclusion : ndarray of bool of shape (N,) or None
        Sets stepped by the differential inclusion (:func:`clarke_step` where the field may jump).
    """

    new: LohnerSet
    enclosure_lo: np.ndarray
    enclosure_hi: np.ndarray
    end_lo: np.ndarray
    end_hi: np.ndarray
    remainder_width: np.ndarray
    ok: np.ndarray
    inclusion: np.ndarray | None = None


def _powers(h: float, K: int) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures of ``h^i``, ``i = 0..K``, shape (K + 1,)."""
    lo = np.empty(K + 1)
    hi = np.empty(K + 1)
    for i in range(K + 1):
        r = ival.pown(ival.Interval(h), i)
        lo[i], hi[i] = r.lo, r.hi
    return lo, hi


def _inverse_enclosure(Q: np.ndarray, X: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """An interval matrix holding ``Q^-1`` (N, d, d), ``X`` an approximate inverse (``Q^T`` by
    default: ``Q`` nearly orthogonal); entries are ``[-inf, inf]`` where ``X`` is too far off.

    With ``E = X Q - I`` (enclosed) and ``delta = ||E||_inf < 1``, ``(X Q)^-1 = I + F`` with
    ``||F||_inf <= delta / (1 - delta)``, so ``Q^-1 = X + F X`` and
    ``|(F X)_ij| <= ||F||_inf max_k |X_kj|``.
    """
    d = Q.shape[1]
    X = np.ascontiguousarray(np.swapaxes(Q, 1, 2) if X is None else X)
    G = matmat((X, X), (Q, Q))
    eye = np.eye(d)
    E_lo, E_hi = isub(G, (eye, eye))
    mag = np.maximum(np.abs(E_lo), np.abs(E_hi))
    delta = np.nextafter(np.max(np.sum(mag, axis=2), axis=1) * (1.0 + 1e-12), np.inf)  # (N,)
    eta = np.nextafter(delta / (1.0 - delta) * (1.0 + 1e-12), np.inf)
    bound = np.nextafter(eta[:, None, None] * np.max(np.abs(X), axis=1)[:, None, :] * (1.0 + 1e-12), np.inf)
    bound = np.where(delta[:, None, None] < 0.5, bound, np.inf)
    return np.nextafter(X - bound, -np.inf), np.nextafter(X + bound, np.inf)


def _taylor_sum(rhs: JetRhs, x_lo: np.ndarray, x_hi: np.ndarray, b_lo: np.ndarray, b_hi: np.ndarray,
                h: float, K: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``[x] + sum_(i<K) h^i z^[i]([x]) + h^K z^[K](B)`` (N, d) and the remainder's width."""
    N = x_lo.shape[0]
    c_lo, c_hi = ode_taylor(rhs, np.concatenate([x_lo, b_lo]), np.concatenate([x_hi, b_hi]), K,
                            duals=False)  # (K + 1, 2N, d, 1)
    p_lo, p_hi = _powers(h, K)
    terms_lo = np.concatenate([c_lo[1:K, :N, :, 0], c_lo[K:, N:, :, 0]], axis=0)
    terms_hi = np.concatenate([c_hi[1:K, :N, :, 0], c_hi[K:, N:, :, 0]], axis=0)
    t_lo, t_hi = imul((terms_lo, terms_hi), (p_lo[1:, None, None], p_hi[1:, None, None]))
    v_lo, v_hi = sum_axis(np.concatenate([x_lo[None], t_lo], axis=0),
                          np.concatenate([x_hi[None], t_hi], axis=0), axis=0)
    return v_lo, v_hi, t_hi[-1] - t_lo[-1]


def direct_step(rhs_interval: IntervalRhs, rhs_jet: JetRhs, lo: np.ndarray, hi: np.ndarray, h: float,
                order: int) -> StepOutcome:
    """One interval Taylor step from (nearly) point initial conditions, without a mean-value form.

    Used for the bounding systems, which restart from the corners of the box at every step: the
    width of the result is the remainder's and the rounding's only.
    """
    b_lo, b_hi, ok = apriori_enclosure(rhs_interval, lo, hi, h)
    b_use_lo = np.where(ok[:, None], b_lo, lo)
    b_use_hi = np.where(ok[:, None], b_hi, hi)
    v_lo, v_hi, rem_w = _taylor_sum(rhs_jet, lo, hi, b_use_lo, b_use_hi, h, order)
    v_lo = np.maximum(v_lo, b_use_lo)  # the end state lies in the enclosure too
    v_hi = np.minimum(v_hi, b_use_hi)
    ok = ok & np.all(np.isfinite(v_lo) & np.isfinite(v_hi) & (v_lo <= v_hi), axis=1)
    end_lo = np.where(ok[:, None], v_lo, lo)
    end_hi = np.where(ok[:, None], v_hi, hi)
    return StepOutcome(LohnerSet.from_box(end_lo, end_hi), b_lo, b_hi, end_lo, end_hi, rem_w, ok)


#: The largest condition number (infinity norm) of a set's matrix that :func:`affine_update`
#: keeps with ``keep_shape`` (beyond, the wrapping of ``A^-1 S A`` grows with it). Scales count:
#: ``follow_line``'s sets shrink across the line by ``e^(-K_h t / 2)`` and not along it (1e2 to
#: 1e3 by 10 s, where falling back to QR coordinates wraps the set: heading 1.08 -> 1.6-1.9
#: times the simulated spread).
KEEP_SHAPE_CONDITION = 1e6


def lohner_step(rhs_interval: IntervalRhs, rhs_jet: JetRhs, s: LohnerSet, h: float,
                order: int, keep_shape: bool = False) -> StepOutcome:
    """One validated Taylor step of order ``order`` for every set of the batch.

    Parameters
    ----------
    rhs_interval, rhs_jet : callable
        The same field, called with interval components and with Jets (in practice one callable
        serves both).
    s : LohnerSet
        Sets at ``t``.
    h : float
        Step length.
    order : int
        Taylor order ``K >= 2`` (the remainder uses ``z^[K]``).
    keep_shape : bool
        The parallelepiped method where it is well conditioned (see :func:`affine_update`).

    Returns
    -------
    StepOutcome
    """
    with np.errstate(invalid="ignore", over="ignore"):  # failed entries carry inf/NaN, flagged in ok
        return _lohner_step(rhs_interval, rhs_jet, s, h, order, keep_shape)


def _lohner_step(rhs_interval: IntervalRhs, rhs_jet: JetRhs, s: LohnerSet, h: float,
                 order: int, keep_shape: bool = False) -> StepOutcome:
    N, d = s.center.shape
    K = order
    x_lo, x_hi = s.box()
    b_lo, b_hi, ok = apriori_enclosure(rhs_interval, x_lo, x_hi, h)
    # values at the point c and over the enclosure B; Jacobians over the box [z_j]
    b_use_lo = np.where(ok[:, None], b_lo, x_lo)
    b_use_hi = np.where(ok[:, None], b_hi, x_hi)
    v_lo, v_hi, rem_w = _taylor_sum(rhs_jet, s.center, s.center, b_use_lo, b_use_hi, h, K)
    p_lo, p_hi = _powers(h, K)
    c_lo, c_hi = ode_taylor(rhs_jet, x_lo, x_hi, K - 1, duals=True)  # (K, N, d, 1 + d)
    # S = I + sum_{i<K} h^i J^[i]([z_j])
    J_lo = c_lo[1:K, :, :, 1:]
    J_hi = c_hi[1:K, :, :, 1:]
    sj_lo, sj_hi = imul((J_lo, J_hi), (p_lo[1:K, None, None, None], p_hi[1:K, None, None, None]))
    eye = np.broadcast_to(np.eye(d), (1, N, d, d))
    S = sum_axis(np.concatenate([eye, sj_lo], axis=0), np.concatenate([eye, sj_hi], axis=0), axis=0)
    SA = matmat(S, (s.A, s.A))
    if s.is_doubleton:
        new, end_lo, end_hi, finite = doubleton_update(SA, s.r_lo, s.r_hi, v_lo, v_hi)
    else:
        new, end_lo, end_hi, finite = affine_update(SA, s.r_lo, s.r_hi, v_lo, v_hi, keep_shape)
    return StepOutcome(new, b_lo, b_hi, end_lo, end_hi, rem_w, ok & finite)


def affine_update(SA: Pair, r_lo: np.ndarray, r_hi: np.ndarray, v_lo: np.ndarray,
                  v_hi: np.ndarray, keep_shape: bool = False) -> tuple[LohnerSet, np.ndarray, np.ndarray, np.ndarray]:
    """The Lohner set holding ``[v] + [S A] [r]`` (a step's or a map's mean-value form) and its
    end box.

    The new ``A`` is the ``Q`` of a QR factorisation of ``mid(S A)`` (columns ordered by the
    extent they carry), whose inverse is enclosed rigorously; it is full rank even where ``S A``
    is not (a map that forgets coordinates). The end box is ``([v] + S A [r]) ∩ (c' + Q [r'])``.
    With ``keep_shape`` the new ``A`` is ``mid(S A)`` itself where its inverse is enclosed with
    a condition number below :data:`KEEP_SHAPE_CONDITION` (the parallelepiped method: a
    parallelepiped that the flow maps nearly linearly keeps its shape, where the QR coordinates
    wrap it into a box of ``Q`` at the first step), ``Q`` elsewhere.

    Returns
    -------
    sets : LohnerSet
    end_lo, end_hi : ndarray of shape (N, d)
    finite : ndarray of bool of shape (N,)
        Whether each set is finite and non-empty.
    """
    M = IVal.raw(*SA).mid
    Q, Qinv = _qr_coordinates(M, r_lo, r_hi)
    if keep_shape:
        with np.errstate(all="ignore"):
            X = np.linalg.pinv(M)
            M_inv = _inverse_enclosure(M, X)
            condition = np.linalg.norm(M, ord=np.inf, axis=(1, 2)) * np.linalg.norm(X, ord=np.inf, axis=(1, 2))
        keep = np.all(np.isfinite(M_inv[0]) & np.isfinite(M_inv[1]), axis=(1, 2)) & (condition < KEEP_SHAPE_CONDITION)
        Q = np.where(keep[:, None, None], M, Q)
        Qinv = (np.where(keep[:, None, None], M_inv[0], Qinv[0]), np.where(keep[:, None, None], M_inv[1], Qinv[1]))
    c_new = IVal.raw(v_lo, v_hi).mid
    dv = isub((v_lo, v_hi), (c_new, c_new))
    C = matmat(Qinv, SA)
    r_new = iadd(matvec(C, (r_lo, r_hi)), matvec(Qinv, dv))
    e1 = iadd((v_lo, v_hi), matvec(SA, (r_lo, r_hi)))
    e2 = affine_image(c_new, Q, r_new[0], r_new[1])
    end_lo = np.maximum(e1[0], e2[0])
    end_hi = np.minimum(e1[1], e2[1])
    finite = np.all(np.isfinite(end_lo) & np.isfinite(end_hi) & np.isfinite(r_new[0])
                    & np.isfinite(r_new[1]), axis=1) & np.all(end_lo <= end_hi, axis=1)
    return LohnerSet(c_new, Q, r_new[0], r_new[1]), end_lo, end_hi, finite


def _qr_coordinates(M: np.ndarray, r_lo: np.ndarray, r_hi: np.ndarray) -> tuple[np.ndarray, Pair]:
    """``Q`` (N, d, d) of a QR factorisation of ``M`` (N, d, d) with its columns ordered by the
    extent they carry over ``[r]`` (N, d), and an enclosure of ``Q^-1``."""
    extent = np.linalg.norm(M, axis=1) * np.maximum(np.abs(r_lo), np.abs(r_hi))
    perm = np.argsort(-extent, axis=1, kind="stable")
    Mp = np.take_along_axis(M, perm[:, None, :], axis=2)
    Q, R = np.linalg.qr(Mp)
    Q = Q * np.where(np.diagonal(R, axis1=1, axis2=2) < 0, -1.0, 1.0)[:, None, :]
    return Q, _inverse_enclosure(Q)


def doubleton_update(SA: Pair, r_lo: np.ndarray, r_hi: np.ndarray, v_lo: np.ndarray,
                     v_hi: np.ndarray) -> tuple[LohnerSet, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`affine_update` for doubletons ``{c + C r_0 + B r_b}`` (``SA = [S C | S B]``, (N, d,
    2 d); ``r`` (N, 2 d)): the new ``C`` is ``mid(S C)``, never inverted, so that ``r_0`` (the
    initial set) is carried without wrapping however ``C`` degenerates (a flow that collapses a
    direction maps a box to a zonotope, which a parallelepiped of full rank wraps); the rest,
    ``[v] - c' + ([S C] - C') r_0 + [S B] r_b``, goes into ``B' r_b'`` in QR coordinates of
    ``mid(S B)``. The end box is ``([v] + [S A] [r]) ∩ (c' + C' r_0 + B' r_b')``.

    Returns
    -------
    sets : LohnerSet
    end_lo, end_hi : ndarray of shape (N, d)
    finite : ndarray of bool of shape (N,)
    """
    d = SA[0].shape[1]
    SC = (SA[0][:, :, :d], SA[1][:, :, :d])
    SB = (SA[0][:, :, d:], SA[1][:, :, d:])
    r0 = (r_lo[:, :d], r_hi[:, :d])
    rb = (r_lo[:, d:], r_hi[:, d:])
    C = IVal.raw(*SC).mid
    c_new = IVal.raw(v_lo, v_hi).mid
    rest = iadd(isub((v_lo, v_hi), (c_new, c_new)), matvec(isub(SC, (C, C)), r0))
    Q, Qinv = _qr_coordinates(IVal.raw(*SB).mid, *rb)
    rb_new = iadd(matvec(matmat(Qinv, SB), rb), matvec(Qinv, rest))
    A = np.concatenate([C, Q], axis=2)
    new_lo = np.concatenate([r0[0], rb_new[0]], axis=1)
    new_hi = np.concatenate([r0[1], rb_new[1]], axis=1)
    e1 = iadd((v_lo, v_hi), matvec(SA, (r_lo, r_hi)))
    e2 = affine_image(c_new, A, new_lo, new_hi)
    end_lo = np.maximum(e1[0], e2[0])
    end_hi = np.minimum(e1[1], e2[1])
    finite = (np.all(np.isfinite(end_lo) & np.isfinite(end_hi) & (end_lo <= end_hi), axis=1)
              & np.all(np.isfinite(new_lo) & np.isfinite(new_hi), axis=1))
    return LohnerSet(c_new, A, new_lo, new_hi), end_lo, end_hi, finite


def _jacobian(rhs: JetRhs, lo: np.ndarray, hi: np.ndarray) -> Pair:
    """Interval Jacobian ``df/dz`` (N, d, d) of the field over boxes (N, d), the Clarke hull at
    the kinks of ``abs``/``min``/``max``; rows are NaN where it does not exist (the field may
    jump on the box: an undecided selection, a reading switching)."""
    N, d = lo.shape
    J_lo = np.zeros((N, d, d))
    J_hi = np.zeros((N, d, d))
    try:
        with clarke_jacobians():
            out = rhs(Jet.variables(lo, hi, duals=True))
    except NotSmooth:
        return np.full((N, d, d), np.nan), np.full((N, d, d), np.nan)
    for i, fi in enumerate(out):
        if isinstance(fi, Jet):
            J_lo[:, i, :] = fi.lo[0, :, 1:]
            J_hi[:, i, :] = fi.hi[0, :, 1:]
    return J_lo, J_hi


def _inclusion_step(rhs: IntervalRhs, x_lo: np.ndarray, x_hi: np.ndarray, b_lo: np.ndarray, b_hi: np.ndarray,
                    h: float) -> Pair:
    """The box at ``t + h`` of the differential inclusion ``z' in f(B)`` from boxes ``[x]`` (N, d)
    with a-priori enclosures ``B``, end by end: the lower end ``x_i`` moves by ``h m``, ``m`` the
    least ``f_i`` over ``B`` where that is positive, else the least ``f_i`` over the part of ``B``
    below ``x_i`` (a solution below the moving end has ``z_i' >= m`` there), capped at 0; the
    upper end likewise. Across a jump of the field this keeps an end that the field pushes inwards
    from moving outwards."""
    N, d = x_lo.shape
    f_lo, f_hi = _eval_interval(rhs, b_lo, b_hi)
    # the slabs of B beyond each end: (2, d, N, d) boxes
    s_lo = np.broadcast_to(b_lo, (2, d, N, d)).copy()
    s_hi = np.broadcast_to(b_hi, (2, d, N, d)).copy()
    for i in range(d):
        s_hi[0, i, :, i] = x_lo[:, i]
        s_lo[1, i, :, i] = x_hi[:, i]
    g_lo, g_hi = _eval_interval(rhs, s_lo.reshape(-1, d), s_hi.reshape(-1, d))
    g_lo = g_lo.reshape(2, d, N, d)
    g_hi = g_hi.reshape(2, d, N, d)
    idx = np.arange(d)
    below = g_lo[0, idx, :, idx].T  # (N, d): least f_i on the slab below x_i
    above = g_hi[1, idx, :, idx].T
    m_lo = np.where(f_lo > 0.0, f_lo, np.minimum(below, 0.0))
    m_hi = np.where(f_hi < 0.0, f_hi, np.maximum(above, 0.0))
    hh = (np.full(1, h), np.full(1, h))
    lo = iadd((x_lo, x_lo), imul(hh, (m_lo, m_lo)))[0]
    hi = iadd((x_hi, x_hi), imul(hh, (m_hi, m_hi)))[1]
    return lo, hi


def clarke_step(rhs_interval: IntervalRhs, rhs_jet: JetRhs, s: LohnerSet, h: float, order: int) -> StepOutcome:
    """One validated step of first order, for fields without a Taylor series on the sets.

    With ``B`` the a-priori enclosure of the set and ``B_c`` that of its centre ``c``: the
    centre's solution is in ``v``, the Taylor step of order ``order`` from the point ``c`` where
    the field has a series on ``B_c`` (the set's kinks and jumps are often not on the centre's
    path), ``c + h f(B_c)`` otherwise; the difference ``delta`` of any solution from
    it obeys ``delta' in [J] delta`` with ``[J]`` the Jacobian over the hull of ``B`` and ``B_c`` (the Clarke hull at
    kinks; Lebourg's mean-value theorem), so ``delta(h) in (I + h [J]) delta(0) + (h^2 / 2) [J]
    [J] (B - B_c)``: Lohner's form with ``S = I + h [J]``, re-orthogonalised as in
    :func:`lohner_step`. The local error is ``O(h^2)`` (first order), and a contracting flow
    keeps contracting the set. Where the Jacobian does not exist on ``B`` (the field may jump)
    the step is the differential inclusion's, ``[z] + h f(B)`` end by end (an end the field
    pushes inwards on its side of the jump stays), a box.

    Parameters
    ----------
    rhs_interval, rhs_jet : callable
        The field on interval components and on Jets (one callable serves both).
    s : LohnerSet
        Sets at ``t``.
    h : float
    order : int
        Taylor order of the centre's step.

    Returns
    -------
    StepOutcome
        ``remainder_width`` is the width of the centre's enclosure and of the second-order term.
    """
    with np.errstate(invalid="ignore", over="ignore"):
        return _clarke_step(rhs_interval, rhs_jet, s, h, order)


def _clarke_step(rhs_interval: IntervalRhs, rhs_jet: JetRhs, s: LohnerSet, h: float, order: int) -> StepOutcome:
    N, d = s.center.shape
    x_lo, x_hi = s.box()
    b_lo, b_hi, ok = apriori_enclosure(rhs_interval, x_lo, x_hi, h)
    hh = (np.full(1, h), np.full(1, h))
    # the centre's solution at t + h: a Taylor step from the point where the field has a series
    # along it, else c + h f(B_c)
    try:
        centre = direct_step(rhs_interval, rhs_jet, s.center, s.center, h, order)
        bc_lo, bc_hi, ok_c = centre.enclosure_lo, centre.enclosure_hi, centre.ok
        v_lo, v_hi = centre.end_lo, centre.end_hi
    except NotSmooth:
        bc_lo, bc_hi, ok_c = apriori_enclosure(rhs_interval, s.center, s.center, h)
        v_lo, v_hi = iadd((s.center, s.center), imul(hh, _eval_interval(rhs_interval, bc_lo, bc_hi)))
        v_lo, v_hi = np.maximum(v_lo, bc_lo), np.minimum(v_hi, bc_hi)
    ok &= ok_c
    J = _jacobian(rhs_jet, np.minimum(b_lo, bc_lo), np.maximum(b_hi, bc_hi))  # both solutions stay in there
    smooth = np.all(np.isfinite(J[0]) & np.isfinite(J[1]), axis=(1, 2))
    J = (np.where(smooth[:, None, None], J[0], 0.0), np.where(smooth[:, None, None], J[1], 0.0))
    eye = np.broadcast_to(np.eye(d), (N, d, d))
    S = iadd((eye, eye), imul(hh, J))
    # second-order term (h^2 / 2) [J] [J] (B - B_c)
    D = isub((b_lo, b_hi), (bc_lo, bc_hi))
    half_h2 = imul(imul(hh, hh), (np.full(1, 0.5), np.full(1, 0.5)))
    E = imul(half_h2, matvec(J, matvec(J, D)))
    v_lo, v_hi = iadd((v_lo, v_hi), E)
    SA = matmat(S, (s.A, s.A))
    update = doubleton_update if s.is_doubleton else affine_update
    new, end_lo, end_hi, _ = update(SA, s.r_lo, s.r_hi, v_lo, v_hi)
    end_lo = np.maximum(end_lo, b_lo)
    end_hi = np.minimum(end_hi, b_hi)
    # where the field may jump: the differential inclusion's box [z] + h f(B)
    jump = ~smooth
    if jump.any():
        i_lo, i_hi = _inclusion_step(rhs_interval, x_lo[jump], x_hi[jump], b_lo[jump], b_hi[jump], h)
        end_lo[jump] = np.maximum(i_lo, b_lo[jump])
        end_hi[jump] = np.minimum(i_hi, b_hi[jump])
        boxed = LohnerSet.from_box(end_lo[jump], end_hi[jump])
        new.center[jump], new.A[jump] = boxed.center, boxed.A
        new.r_lo[jump], new.r_hi[jump] = boxed.r_lo, boxed.r_hi
    finite = np.all(np.isfinite(end_lo) & np.isfinite(end_hi) & np.isfinite(new.r_lo) & np.isfinite(new.r_hi),
                    axis=1) & np.all(end_lo <= end_hi, axis=1)
    ok = ok & finite
    rem_w = (v_hi - v_lo) + (E[1] - E[0])
    return StepOutcome(new, b_lo, b_hi, end_lo, end_hi, rem_w, ok, jump)
