"""Hybrid bounding (Ramdani, Meslem & Candau 2009; docs/seed000_001.md §0.5): Müller's bracketing systems.

For ``z' = F(z)`` on ``d`` components (the state in mode coordinates followed by the uncertain
parameters, whose field is 0), the signs of the off-diagonal partials ``dF_i/dz_j`` on the faces
of the current box select, for each bound, the vertex where ``F_i`` is smallest (largest): the
*vertex rule*. The lower bound ``i`` uses ``z_j = lower`` where ``dF_i/dz_j >= 0`` and ``upper``
where it is ``<= 0`` (and ``z_i = lower``, the face); the upper bound the opposite. The result is
a deterministic ``2d``-dimensional ODE integrated from the box's corners. The sign pattern is the
bounding mode ``sigma``; an undetermined sign is mode 0 (the full interval method).

The partials come from forward-mode AD of the field itself (:func:`face_signs`), and the bounding
systems are the field evaluated at the chosen vertices (:func:`bounding_rhs`): nothing is written
twice.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hybridnav.verify._interval import IVal
from hybridnav.verify._jet import Jet, ode_taylor

__all__ = ["bounding_rhs", "face_boxes", "face_signs"]

Rhs = Callable[[Sequence[Any]], Sequence[Any]]


def face_boxes(lower_lo: np.ndarray, lower_hi: np.ndarray, upper_lo: np.ndarray,
               upper_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``2d`` face boxes of each batch entry.

    Parameters
    ----------
    lower_lo, lower_hi : ndarray of shape (N, d)
        Range of each lower bound over the step (its own face coordinate).
    upper_lo, upper_hi : ndarray of shape (N, d)
        Range of each upper bound.

    Returns
    -------
    lo, hi : ndarray of shape (2, d, N, d)
        ``[f, i]`` is the face ``z_i = lower`` (``f = 0``) or ``upper`` (``f = 1``): coordinate ``i``
        over that bound's range, the others over ``[min lower, max upper]``.
    """
    N, d = lower_lo.shape
    full_lo = np.minimum(lower_lo, upper_lo)
    full_hi = np.maximum(lower_hi, upper_hi)
    lo = np.broadcast_to(full_lo, (2, d, N, d)).copy()
    hi = np.broadcast_to(full_hi, (2, d, N, d)).copy()
    for i in range(d):
        lo[0, i, :, i], hi[0, i, :, i] = lower_lo[:, i], lower_hi[:, i]
        lo[1, i, :, i], hi[1, i, :, i] = upper_lo[:, i], upper_hi[:, i]
    return lo, hi


def face_signs(rhs: Rhs, faces_lo: np.ndarray, faces_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertex choices from the signs of the partials on each face.

    Parameters
    ----------
    rhs : callable
        The field on ``d`` components (Jets).
    faces_lo, faces_hi : ndarray of shape (2, d, N, d)
        From :func:`face_boxes`.

    Returns
    -------
    take_lower : ndarray of bool of shape (N, 2, d, d)
        ``[b, f, i, j]``: the bound ``f`` (0 lower, 1 upper) of component ``i`` evaluates the field
        with ``z_j`` at its lower end.
    determinate : ndarray of bool of shape (N,)
        Every off-diagonal sign is known on its face (else the entry is in mode 0).
    """
    _, d, N, _ = faces_lo.shape
    lo = faces_lo.reshape(2 * d * N, d)
    hi = faces_hi.reshape(2 * d * N, d)
    c_lo, c_hi = ode_taylor(rhs, lo, hi, 1, duals=True)  # (2, 2dN, d, 1 + d): z_1 = f(z)
    J_lo = c_lo[1, :, :, 1:].reshape(2, d, N, d, d)
    J_hi = c_hi[1, :, :, 1:].reshape(2, d, N, d, d)
    idx = np.arange(d)
    # row i of the Jacobian on face (f, i): shape (2, d, N, d) -> [f, i, b, j]
    row_lo = J_lo[:, idx, :, idx, :].transpose(1, 0, 2, 3)
    row_hi = J_hi[:, idx, :, idx, :].transpose(1, 0, 2, 3)
    nonneg = row_lo >= 0.0
    nonpos = row_hi <= 0.0
    known = nonneg | nonpos
    off = ~np.eye(d, dtype=bool)[None, :, None, :]
    determinate = np.all(known | ~off, axis=(0, 1, 3))
    take_lower = np.empty((2, d, N, d), dtype=bool)
    take_lower[0] = nonneg[0]  # lower bound: minimise, lower end where increasing
    take_lower[1] = ~nonneg[1]  # upper bound: maximise, lower end where decreasing
    take_lower[0, idx, :, idx] = True
    take_lower[1, idx, :, idx] = False
    return take_lower.transpose(2, 0, 1, 3), determinate


def _pick(mask: np.ndarray, rows: np.ndarray, a: Any, b: Any, B: int) -> Any:
    """``a`` where ``mask`` else ``b``, at the batch entries ``rows``: masks and rows (U,) of
    values of batch ``B`` (or constants) -> a value of batch ``U``."""
    if isinstance(a, Jet) or isinstance(b, Jet):
        ja = a if isinstance(a, Jet) else b._lift(a)
        jb = b if isinstance(b, Jet) else ja._lift(b)
        m = mask[None, :, None]
        return Jet(np.where(m, ja.lo[:, rows], jb.lo[:, rows]), np.where(m, ja.hi[:, rows], jb.hi[:, rows]))
    ia = a if isinstance(a, IVal) else IVal.raw(np.asarray(a, float), np.asarray(a, float))
    ib = b if isinstance(b, IVal) else IVal.raw(np.asarray(b, float), np.asarray(b, float))
    lo = np.where(mask, np.broadcast_to(ia.lo, (B,))[rows], np.broadcast_to(ib.lo, (B,))[rows])
    hi = np.where(mask, np.broadcast_to(ia.hi, (B,))[rows], np.broadcast_to(ib.hi, (B,))[rows])
    return IVal.raw(lo, hi)


def _gather(value: Any, rows: np.ndarray) -> Any:
    """The batch entries ``rows`` of a value (a constant as it is)."""
    if isinstance(value, Jet):
        return Jet(value.lo[:, rows], value.hi[:, rows])
    if isinstance(value, IVal) and np.ndim(value.lo) == 1:
        return IVal.raw(value.lo[rows], value.hi[rows])
    return value


def _batch(c: Sequence[Any]) -> int:
    for v in c:
        if isinstance(v, Jet):
            return v.batch
        if isinstance(v, IVal) and np.ndim(v.lo) == 1:
            return int(v.lo.shape[0])
    raise ValueError("bounding system: no batched component")


def bounding_rhs(rhs: Rhs, take_lower: np.ndarray) -> Rhs:
    """The bounding system ``(lower', upper') = (F_low(lower, upper), F_up(lower, upper))``.

    The ``2d`` vertices of an entry are often not all distinct (a cooperative field takes every
    lower bound at the lower corner): the field is evaluated once per distinct vertex of each
    entry, and each bound reads its component there (the rows are independent, so the values
    are those of one evaluation per bound).

    Parameters
    ----------
    rhs : callable
        The field on ``d`` components.
    take_lower : ndarray of bool of shape (N, 2, d, d)
        From :func:`face_signs`.

    Returns
    -------
    callable
        A field on ``2d`` components (lower bounds then upper bounds), for intervals and Jets.
    """
    N, _, d, _ = take_lower.shape
    V = 2 * d
    pattern = take_lower.reshape(N, V, d)  # vertex v = f*d + i of entry n: [n, v, j] takes z_j lower
    same = np.all(pattern[:, :, None, :] == pattern[:, None, :, :], axis=3)  # (N, V, V)
    first = np.argmax(same, axis=2)  # the first vertex of each entry equal to vertex v
    distinct = (first == np.arange(V)).T  # (V, N): vertex v is the first of its kind in entry n
    cached: dict[int, tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]] = {}

    def layout(B: int) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
        """For a batch of ``B = reps * N`` (the integrator stacks several copies of the batch:
        point, box, enclosure): the evaluated rows (vertex v, entry b), v-major, as the entries
        ``b`` (U,) and, per component j, whether the row takes ``z_j`` lower (U,); and for each
        vertex v the row (B,) holding its value."""
        if B not in cached:
            reps = B // N
            keep = np.tile(distinct, (1, reps))  # (V, B)
            v_idx, b_idx = np.nonzero(keep)
            position = np.full((V, B), -1)
            position[v_idx, b_idx] = np.arange(v_idx.size)
            src = np.tile(first.T, (1, reps))  # (V, B): the vertex whose row holds v's value
            lower = [pattern[b_idx % N, v_idx, j] for j in range(d)]
            cached[B] = (b_idx, lower, [position[src[v], np.arange(B)] for v in range(V)])
        return cached[B]

    def field(c: Sequence[Any]) -> tuple[Any, ...]:
        low, up = c[:d], c[d:]
        B = _batch(c)
        b_idx, lower, rows = layout(B)
        vertex = tuple(_pick(lower[j], b_idx, low[j], up[j], B) for j in range(d))
        F = rhs(vertex)
        return tuple(_gather(F[i], rows[i]) for i in range(d)) + tuple(
            _gather(F[i], rows[d + i]) for i in range(d))

    return field
