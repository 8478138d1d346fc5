"""Sampling instants of a sampled closed loop: the sets after the held input is reset.

A sampled controller (``controller.period``) computes its command at ``t = k period`` and the
robot applies it, held, until the next instant (a zero-order hold). The verifier's automaton
(:func:`~hybridnav.verify._automaton.definition_system` with ``period``) carries the held input as
components whose derivative is 0 and maps them at each instant by the mode's ``sample`` (the law's
command at the state, then the robot's limits). :func:`sampled_sets` applies that map to a batch
of Lohner sets in the mean-value form ``F(c) + J([X]) A [r]`` (``J`` by automatic differentiation
of the law code over the set's box), so the held input stays correlated with the pose it was
computed from; where ``J`` cannot be formed (a kink of the law or of a saturation inside the box)
the set is the natural interval image of its box.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hybridnav.verify._integrate import LohnerSet, affine_update, matmat
from hybridnav.verify._interval import NotSmooth, components, stack_bounds
from hybridnav.verify._jet import Jet

__all__ = ["sampled_sets"]


def _ends(out: Sequence[Any], N: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`stack_bounds` of a map's outputs, unbounded where not finite."""
    lo, hi = stack_bounds(out, N)
    bad = ~(np.isfinite(lo) & np.isfinite(hi))
    lo[bad], hi[bad] = -np.inf, np.inf
    return lo, hi


def _jacobian(fn: Callable[[Sequence[Any]], Sequence[Any]], lo: np.ndarray,
              hi: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Enclosure (N, d, d) of ``fn``'s Jacobian over the boxes, ``None`` where it cannot be formed."""
    N, d = lo.shape
    try:
        out = fn(Jet.variables(lo, hi, duals=True))
    except (NotSmooth, FloatingPointError):
        return None
    J_lo = np.zeros((N, d, d))
    J_hi = np.zeros((N, d, d))
    for k, c in enumerate(out):
        if isinstance(c, Jet):
            J_lo[:, k, :] = c.lo[0, :, 1:]
            J_hi[:, k, :] = c.hi[0, :, 1:]
    return J_lo, J_hi


def sampled_sets(fn: Callable[[Sequence[Any]], Sequence[Any]], sets: LohnerSet) -> LohnerSet:
    """The image of Lohner sets under a sampling map.

    Parameters
    ----------
    fn : callable
        ``fn(components) -> components``: the map on ``d`` interval or Taylor-series components
        (the state and the uncertain parameters, which it keeps).
    sets : LohnerSet
        ``N`` sets ``{c + A r}`` of dimension ``d``.

    Returns
    -------
    LohnerSet
        ``fn(c) + J A [r]`` re-expressed with a QR basis, or the natural image of the box where
        the Jacobian has no finite enclosure.
    """
    N = sets.n
    box_lo, box_hi = sets.box()
    natural = _ends(fn(components(box_lo, box_hi)), N)
    fallback = LohnerSet.from_box(*natural)
    finite_box = np.all(np.isfinite(natural[0]) & np.isfinite(natural[1]), axis=1)
    J = _jacobian(fn, box_lo, box_hi)
    if J is None:
        return fallback
    c = sets.center
    v_lo, v_hi = _ends(fn(components(c, c)), N)
    SA = matmat(J, (sets.A, sets.A))
    new, end_lo, end_hi, finite = affine_update(SA, sets.r_lo, sets.r_hi, v_lo, v_hi)
    finite &= np.all(np.isfinite(J[0]) & np.isfinite(J[1]), axis=(1, 2))
    # the QR form where it is finite and its hull not clearly wider than the natural image
    wider = np.any(end_hi - end_lo > 1.1 * (natural[1] - natural[0]), axis=1)
    use = finite & ~(finite_box & wider)
    if use.all():
        return new

    def pick(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.where(use.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)

    return LohnerSet(pick(new.center, fallback.center), pick(new.A, fallback.A),
                     pick(new.r_lo, fallback.r_lo), pick(new.r_hi, fallback.r_hi))
