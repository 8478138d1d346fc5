"""Clearance between robot bodies (discs) within each of R independent runs."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["pairwise_disc_clearance", "swept_pairwise_disc_clearance"]


def _check(centers: Any, radii: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(centers, dtype=np.float64)
    if c.ndim != 3 or c.shape[-1] != 2:
        raise ValueError(f"{name} must have shape (R, M, 2), got shape {c.shape}")
    r = np.asarray(radii, dtype=np.float64)
    try:
        r = np.broadcast_to(r, (c.shape[1],))
    except ValueError:
        raise ValueError(
            f"radii must be a scalar or have shape ({c.shape[1]},), got shape {r.shape}"
        ) from None
    return c, r


def _nearest(distance: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """From centre distances (R, M, M) to (clearance (R, M), other (R, M))."""
    runs, m = distance.shape[:2]
    if m < 2:
        return np.full((runs, m), np.inf), np.full((runs, m), -1, dtype=np.int64)
    gap = distance - radii[:, None] - radii[None, :]
    gap[:, np.arange(m), np.arange(m)] = np.inf
    other = np.argmin(gap, axis=2)
    clearance = np.take_along_axis(gap, other[..., None], axis=2)[..., 0]
    return clearance, other.astype(np.int64)


def pairwise_disc_clearance(centers: Any, radii: Any) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's clearance to the nearest other robot body, run by run.

    Parameters
    ----------
    centers : array_like of shape (R, M, 2)
        Body centres of M robots in each of R independent runs.
    radii : float or array_like of shape (M,)
        Body radii.

    Returns
    -------
    clearance : ndarray of shape (R, M)
        min over j != i of ``|c_i - c_j| - r_i - r_j`` (negative when bodies overlap);
        +inf when M = 1.
    other : ndarray of shape (R, M), int64
        The robot j that gives it; -1 when M = 1.
    """
    c, r = _check(centers, radii, "centers")
    delta = c[:, :, None, :] - c[:, None, :, :]
    distance = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)
    return _nearest(distance, r)


def swept_pairwise_disc_clearance(
    c0: Any, c1: Any, radii: Any
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pairwise_disc_clearance` minimised over a step of straight-line motion.

    Both robots of a pair move linearly from ``c0`` to ``c1`` over the same step, so their
    closest approach is that of the relative motion ``(c0_i - c0_j) + s ((c1_i - c1_j) -
    (c0_i - c0_j))`` over s in [0, 1].

    Parameters
    ----------
    c0, c1 : array_like of shape (R, M, 2)
        Body centres at the start and end of the step.
    radii : float or array_like of shape (M,)

    Returns
    -------
    clearance : ndarray of shape (R, M)
        Never larger than the clearance at either end; +inf when M = 1.
    other : ndarray of shape (R, M), int64
        The robot j that gives it; -1 when M = 1.
    """
    start, r = _check(c0, radii, "c0")
    end, _ = _check(c1, radii, "c1")
    if start.shape != end.shape:
        raise ValueError(f"c0 and c1 must have the same shape, got {start.shape} and {end.shape}")
    d0 = start[:, :, None, :] - start[:, None, :, :]
    d1 = end[:, :, None, :] - end[:, None, :, :]
    motion = d1 - d0
    speed2 = motion[..., 0] ** 2 + motion[..., 1] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        s = -(d0[..., 0] * motion[..., 0] + d0[..., 1] * motion[..., 1]) / speed2
    s = np.clip(np.where(speed2 > 0, s, 0.0), 0.0, 1.0)
    closest = d0 + s[..., None] * motion
    distance = np.sqrt(closest[..., 0] ** 2 + closest[..., 1] ** 2)
    return _nearest(distance, r)
