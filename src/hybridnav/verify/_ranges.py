"""Range-ring readings enclosed over boxes of poses: the ``RANGE_RING`` stage for the verifier.

A ray ``k`` of a ring leaves its body-frame origin ``(r_x, r_y)`` at the body angle ``phi_k``;
its reading at a pose ``(x, y, theta)`` is what :meth:`hybridnav.sensors.RangeRing.measure`
returns without noise: the distance to the first hit among the world's edges (polygon edges,
segments, the arena walls) and circles, ``max_range`` on a miss, 0 when the origin lies inside a
closed shape or outside the arena, then clipped to ``[min_range, max_range]``. The hits are in
closed form:

- edge ``A -> B`` (``E = B - A``, ``W = A - o``, ``u`` the ray direction): ``den = u x E``,
  ``t = (W x E) / den``, edge parameter ``s = (W x u) / den``; a hit where ``s`` in ``[0, 1]``
  and ``t >= 0``;
- circle ``(C, r)``: ``f = o - C``, ``b = f . u``, ``c = |f|^2 - r^2``: a hit where ``c > 0``,
  ``b < 0`` and ``b^2 >= c``, at ``t = c / (-b + sqrt(b^2 - c))`` (the near root).

Over a box of poses (:func:`ring_readings` on intervals) every primitive is *possibly* hit (it
gives a lower bound: the larger of ``t``'s and of the origin box's distance to the primitive) or
*surely* hit (it also gives an upper bound); a reading is the hull of all candidates: its lower
end the least lower bound of the possible hits (0 where the origin may be inside a shape), its
upper end the least upper bound of the sure hits (``max_range`` without one). Hits switching from
one edge or obstacle to another, grazing rays and misses over the box are therefore covered. The
simulator's tolerances (edge parameter slack 1e-10, hits 1e-12 m behind the origin) and its
floating-point rounding are covered by widening every hit bound by :data:`SLACK` and by testing
"possibly" with slack and "surely" without; a ray within ``1e-6`` rad-per-metre of parallel to
an edge (where the simulator's own hit is ill-conditioned) is bounded below by the origin box's
distance to the edge less ``1e-3`` of the edge's length and that distance.

On Taylor series (:class:`~hybridnav.verify._jet.Jet`) a reading is smooth where, over the
series' value box, one primitive is surely hit and surely nearer than every other candidate
(then it is that primitive's formula, run on the series), or where it is surely constant (a
miss, an origin surely inside a shape, a hit surely beyond the clip bounds). Elsewhere it has no
derivatives: order >= 2 raises :class:`~hybridnav.verify._interval.NotSmooth`, order <= 1 gives
unknown (NaN) derivative coefficients, as ``xp.where`` does on an undecided condition.

On NumPy arrays the readings are the simulator's own (``World.cast_body_rays``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.verify._interval import IVal, NotSmooth, as_ival
from hybridnav.verify._jet import Jet
from hybridnav.verify._namespace import interval_namespace as ixp

__all__ = ["SLACK", "RingGeometry", "controller_ranges", "ring_geometry", "ring_readings"]

#: Absolute widening (m) of every hit bound: the simulator's rounding and tolerances.
SLACK = 1e-9
_PARALLEL = 1e-6  # |u x E| / |E| below this: the edge is treated as grazed (lower bound 0)
_TINY = 1e-12


@dataclass(frozen=True)
class RingGeometry:
    """A noise-free ring in a world, as the arrays the enclosure reads.

    Attributes
    ----------
    rays : ndarray of shape (K, 3)
        Body-frame ``x, y, angle`` of each ray.
    max_range : ndarray of shape (K,)
    min_range : float
    edges : ndarray of shape (E, 4)
        ``ax, ay, bx, by`` of every edge (the arena walls included).
    loops : tuple of (int, int)
        ``(start, stop)`` edge index ranges of the closed shapes (polygons).
    circles : ndarray of shape (C, 3)
        ``cx, cy, r``.
    bounds : ndarray of shape (4,) or None
        ``xmin, ymin, xmax, ymax`` of the arena.
    world : World
        The simulator's world (for the NumPy readings).
    """

    rays: np.ndarray
    max_range: np.ndarray
    min_range: float
    edges: np.ndarray
    loops: tuple[tuple[int, int], ...]
    circles: np.ndarray
    bounds: np.ndarray | None
    world: Any

    @property
    def n_rays(self) -> int:
        return int(self.rays.shape[0])


def ring_geometry(ring: Any, world: Any) -> RingGeometry:
    """The arrays of a :class:`~hybridnav.sensors.RangeRing` in a :class:`~hybridnav.geometry.World`.

    Raises
    ------
    ValueError
        A noisy ring (its readings are not a function of the pose).
    """
    if float(ring.noise_std) > 0.0:
        raise ValueError(f"the range ring {ring.name!r} is noisy (noise_std = {ring.noise_std:g} m): its "
                         "readings are not a function of the pose")
    loops = tuple((int(a), int(b)) for a, b, closed in zip(world.loop_start, world.loop_stop, world.loop_closed)
                  if closed)
    bounds = np.asarray(world.bounds, float) if world.has_bounds else None
    return RingGeometry(np.asarray(ring.rays, float), np.asarray(ring.max_range, float), float(ring.min_range),
                        np.asarray(world.edges, float).reshape(-1, 4), loops,
                        np.asarray(world.circles, float).reshape(-1, 3), bounds, world)


def controller_ranges(controller: Any, world: Any) -> Callable[[Any, Any, Any], tuple[Any, ...]] | None:
    """The ``RANGE_RING`` readings of a controller's ring (its ``ring`` attribute) in ``world``,
    as :func:`ring_readings` of the pose; ``None`` for a controller without a ring.

    Raises
    ------
    Unsupported
        A noisy ring (bounded sensor noise is not modelled here).
    """
    from hybridnav.verify._automaton import Unsupported

    ring = getattr(controller, "ring", None)
    if ring is None:
        return None
    try:
        geometry = ring_geometry(ring, world)
    except ValueError as exc:
        raise Unsupported(str(exc)) from None
    return functools.partial(ring_readings, geometry)


def ring_readings(geometry: RingGeometry, x: Any, y: Any, theta: Any, *, cull: bool = True) -> tuple[Any, ...]:
    """The readings of every ray at the poses: enclosures on intervals or Taylor series, the
    simulator's values on NumPy arrays.

    Parameters
    ----------
    geometry : RingGeometry
    x, y, theta : IVal, Jet or array_like
        Pose components of shape ``(B,)`` (or scalars).
    cull : bool
        Leave out the primitives out of every ray's reach (the same readings; see
        :func:`ring_candidates`).

    Returns
    -------
    tuple of K components
        ``IVal`` / ``Jet`` of shape ``(B,)``, or ndarrays of shape ``(B,)``.
    """
    if any(isinstance(c, Jet) for c in (x, y, theta)):
        return _jet_readings(geometry, x, y, theta, cull)
    if any(isinstance(c, IVal) for c in (x, y, theta)):
        iv = [as_ival(c) for c in (x, y, theta)]
        shape = np.broadcast_shapes(*(c.shape for c in iv))
        iv = [IVal.raw(np.broadcast_to(c.lo, shape).reshape(-1), np.broadcast_to(c.hi, shape).reshape(-1))
              for c in iv]
        lo, hi = ring_candidates(geometry, *iv, cull=cull).reading
        return tuple(IVal.raw(lo[k].reshape(shape), hi[k].reshape(shape)) for k in range(geometry.n_rays))
    cols = np.broadcast_arrays(*(np.asarray(c, float) for c in (x, y, theta)))
    shape = cols[0].shape
    poses = np.stack([c.reshape(-1) for c in cols], axis=1)
    ranges = geometry.world.cast_body_rays(poses, geometry.rays, geometry.max_range)
    ranges = np.clip(ranges, geometry.min_range, geometry.max_range)
    return tuple(ranges[:, k].reshape(shape) for k in range(geometry.n_rays))


# --------------------------------------------------------------------------------------------
# every ray over boxes: the candidates


def _ray_frame(geometry: RingGeometry, k: int, x: Any, y: Any, theta: Any, xp: Any) -> tuple[Any, ...]:
    """World-frame origin and direction of ray ``k`` on Taylor series."""
    rx, ry, angle = (float(v) for v in geometry.rays[k])
    c = xp.cos(theta)
    s = xp.sin(theta)
    ca, sa = math.cos(angle), math.sin(angle)
    ox = x + c * rx - s * ry
    oy = y + s * rx + c * ry
    ux = c * ca - s * sa
    uy = s * ca + c * sa
    return ox, oy, ux, uy


def _ring_frame(geometry: RingGeometry, x: IVal, y: IVal, theta: IVal) -> tuple[IVal, ...]:
    """World-frame origins and directions (K, B) of every ray over the pose boxes (B,); the
    direction from its angle directly (tighter than the rotated body direction)."""
    rx, ry, angle = (geometry.rays[:, j][:, None] for j in range(3))
    c = ixp.cos(theta)
    s = ixp.sin(theta)
    ox = x + c * rx - s * ry
    oy = y + s * rx + c * ry
    alpha = theta + angle
    return ox, oy, ixp.cos(alpha), ixp.sin(alpha)


def _segment_distance(ox: IVal, oy: IVal, ax: np.ndarray, ay: np.ndarray, ex: np.ndarray,
                      ey: np.ndarray) -> IVal:
    """Enclosure (R, E) of the distance from the origin boxes (R, 1) to the segments
    ``A + [0, 1] E`` (1, E)."""
    wx = ox - ax
    wy = oy - ay
    length2 = ex * ex + ey * ey
    u = ixp.clip((wx * ex + wy * ey) / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
    dx = wx - u * ex
    dy = wy - u * ey
    return ixp.sqrt(ixp.maximum(dx * dx + dy * dy, 0.0))


@dataclass
class _Candidates:
    """Per ray and box (K, B) and primitive: what the ray may hit.

    ``lower`` (K, B, P) lower bounds of the hits that are possible (``inf`` where not possible),
    ``upper`` (K, B, P) upper bounds of the sure hits (``inf`` where not sure); ``inside_may`` /
    ``inside_must`` (K, B) whether the origin may / must lie inside a closed shape or outside the
    arena (reading 0); ``max_range`` (K, 1). ``primitives`` (P,): the index of each column
    among the world's primitives (edges, then circles); the others are out of every ray's reach
    (see :func:`ring_candidates`).
    """

    lower: np.ndarray
    upper: np.ndarray
    inside_may: np.ndarray
    inside_must: np.ndarray
    max_range: np.ndarray
    min_range: float
    primitives: np.ndarray

    def ray(self, k: int) -> _Candidates:
        """Ray ``k``'s candidates (leading axis of length 1)."""
        return _Candidates(self.lower[k:k + 1], self.upper[k:k + 1], self.inside_may[k:k + 1],
                           self.inside_must[k:k + 1], self.max_range[k:k + 1], self.min_range, self.primitives)

    @property
    def reading(self) -> tuple[np.ndarray, np.ndarray]:
        """Enclosure ``(lo, hi)`` (K, B) of the readings."""
        low = np.min(self.lower, axis=2, initial=math.inf)
        high = np.min(self.upper, axis=2, initial=math.inf)
        lo = np.minimum(np.maximum(low - SLACK, 0.0), self.max_range)
        hi = np.minimum(high + SLACK, self.max_range)
        lo = np.where(self.inside_may, 0.0, lo)
        hi = np.where(self.inside_must, 0.0, hi)
        return np.clip(lo, self.min_range, self.max_range), np.clip(hi, self.min_range, self.max_range)


def _hull(c: IVal) -> IVal:
    """The interval hull (1, 1) of an interval array."""
    return IVal.raw(np.array([[c.lo.min()]]), np.array([[c.hi.max()]]))


def _reachable(geometry: RingGeometry, ox: IVal, oy: IVal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges and circles some ray may hit within its range from some origin box (R, 1), and
    the closed shapes whose bounding box meets the origins; ``(edges, circles, loops)`` boolean
    masks (E,), (C,), (L,).

    An edge or circle is dropped where its candidate bound over the hull of every origin box
    (less :data:`SLACK`) is at least the largest ``max_range``: interval operations are
    inclusion-isotone and floating-point rounding is monotone, so every box's bound is at least
    that (the distance's lower end grows and its upper end shrinks on a sub-box), and the reading
    it would give is the clip bound ``max_range``, as without it (nor is a dropped edge's
    distance within :data:`SLACK` of an origin box). A shape's even-odd test is false for a point
    outside its bounding box.
    """
    ox_h, oy_h = _hull(ox), _hull(oy)
    reach = float(np.max(geometry.max_range, initial=0.0))
    edges = geometry.edges
    keep_edges = np.zeros(edges.shape[0], bool)
    if edges.shape[0]:
        ax, ay, bx, by = (edges[None, :, j] for j in range(4))
        ex, ey = bx - ax, by - ay
        length = np.sqrt(ex * ex + ey * ey)
        distance = _segment_distance(ox_h, oy_h, ax, ay, ex, ey)
        bound = np.maximum(distance.lo - 1e-3 * (length + distance.hi), 0.0)  # the grazed edge's, the least
        keep_edges = ~(bound[0] - SLACK >= reach)
    circles = geometry.circles
    keep_circles = np.zeros(circles.shape[0], bool)
    if circles.shape[0]:
        cx, cy, r = (circles[None, :, j] for j in range(3))
        fx = ox_h - cx
        fy = oy_h - cy
        distance = ixp.sqrt(ixp.maximum(fx * fx + fy * fy, 0.0)) - r
        keep_circles = ~(np.maximum(distance.lo[0], 0.0) - SLACK >= reach)
    keep_loops = np.zeros(len(geometry.loops), bool)
    margin = 1e-6 * (1.0 + float(np.max(np.abs(edges), initial=0.0)))
    for i, (start, stop) in enumerate(geometry.loops):
        loop = edges[start:stop]
        xs, ys = loop[:, [0, 2]], loop[:, [1, 3]]
        keep_loops[i] = not (ox_h.hi[0, 0] < xs.min() - margin or ox_h.lo[0, 0] > xs.max() + margin or
                             oy_h.hi[0, 0] < ys.min() - margin or oy_h.lo[0, 0] > ys.max() + margin)
    return keep_edges, keep_circles, keep_loops


def ring_candidates(geometry: RingGeometry, x: IVal, y: IVal, theta: IVal, *, cull: bool = True) -> _Candidates:
    """The candidates of every ray over the pose boxes ``x, y, theta`` (B,) (see the module
    notes); ``cull``: leave out the edges, circles and closed shapes out of every ray's reach
    (:func:`_reachable`; the readings are the same; ``False`` is the reference the tests compare with)."""
    K, B = geometry.n_rays, x.shape[0]
    ox, oy, ux, uy = (IVal.raw(c.lo.reshape(-1, 1), c.hi.reshape(-1, 1)) for c in _ring_frame(geometry, x, y, theta))
    R = K * B
    edges, circles = geometry.edges, geometry.circles
    if cull:
        keep_edges, keep_circles, keep_loops = _reachable(geometry, ox, oy)
    else:
        keep_edges, keep_circles = np.ones(edges.shape[0], bool), np.ones(circles.shape[0], bool)
        keep_loops = np.ones(len(geometry.loops), bool)
    primitives = np.concatenate([np.flatnonzero(keep_edges), edges.shape[0] + np.flatnonzero(keep_circles)])
    lowers: list[np.ndarray] = []
    uppers: list[np.ndarray] = []
    inside_may = np.zeros(R, bool)
    inside_must = np.zeros(R, bool)
    if keep_edges.any():
        kept = edges[keep_edges]
        ax, ay, bx, by = (kept[None, :, j] for j in range(4))
        ex, ey = bx - ax, by - ay  # the simulator's rounded edge vectors
        length = np.sqrt(ex * ex + ey * ey)
        wx = ax - ox
        wy = ay - oy
        den = ux * ey - uy * ex
        grazing = ~((den.lo > _PARALLEL * length) | (den.hi < -_PARALLEL * length))
        safe = IVal.raw(np.where(grazing, 1.0, den.lo), np.where(grazing, 1.0, den.hi))
        t = (wx * ey - wy * ex) / safe
        s = (wx * uy - wy * ux) / safe
        distance = _segment_distance(ox, oy, ax, ay, ex, ey)
        possible = grazing | ((s.hi >= -1e-9) & (s.lo <= 1.0 + 1e-9) & (t.hi >= -1e-9))
        sure = ~grazing & (s.lo >= 0.0) & (s.hi <= 1.0) & (t.lo >= 0.0)
        # a grazed edge: the simulator's hit, rounded with a relative error up to ~1e-4, lies
        # within 1e-3 (|E| + distance) of the segment
        low = np.where(grazing, np.maximum(distance.lo - 1e-3 * (length + distance.hi), 0.0),
                       np.maximum(np.maximum(t.lo, 0.0), distance.lo))
        lowers.append(np.where(possible, low, math.inf))
        uppers.append(np.where(sure, t.hi, math.inf))
    if geometry.loops:  # the origin inside a closed shape
        column = np.cumsum(keep_edges) - 1  # an edge's column among the kept ones
        mid_x, mid_y = (ox.mid[:, 0], oy.mid[:, 0]) if keep_loops.any() else (None, None)
        for (start, stop), shape_kept in zip(geometry.loops, keep_loops):
            near_columns = column[start:stop][keep_edges[start:stop]]
            near = distance.lo[:, near_columns].min(axis=1) <= SLACK if near_columns.size else np.zeros(R, bool)
            inside_may |= near
            if shape_kept:
                far_inside = ~near & _inside(mid_x, mid_y, edges[start:stop])
                inside_may |= far_inside
                inside_must |= far_inside
    if keep_circles.any():
        cx, cy, r = (circles[keep_circles][None, :, j] for j in range(3))
        fx = ox - cx
        fy = oy - cy
        b = fx * ux + fy * uy
        f2 = fx * fx + fy * fy
        c = f2 - r * r
        disc = b * b - c
        root = ixp.sqrt(ixp.maximum(disc, 0.0))
        denominator = root - b
        positive = denominator.lo > 0.0
        t = c / IVal.raw(np.where(positive, denominator.lo, 1.0), np.where(positive, denominator.hi, 1.0))
        distance = ixp.sqrt(ixp.maximum(f2, 0.0)) - r
        possible = (b.lo < _TINY) & (disc.hi >= -_TINY)
        sure = (c.lo > _TINY) & (b.hi < -_TINY) & (disc.lo > _TINY) & positive
        low = np.maximum(np.where(positive, np.maximum(t.lo, 0.0), 0.0), np.maximum(distance.lo, 0.0))
        lowers.append(np.where(possible, low, math.inf))
        uppers.append(np.where(sure, t.hi, math.inf))
        inside_may |= np.any(c.lo <= _TINY, axis=1)
        inside_must |= np.any(c.hi < -_TINY, axis=1)
    if geometry.bounds is not None:
        xmin, ymin, xmax, ymax = geometry.bounds
        olx, ohx, oly, ohy = ox.lo[:, 0], ox.hi[:, 0], oy.lo[:, 0], oy.hi[:, 0]
        inside_may |= (olx < xmin + SLACK) | (ohx > xmax - SLACK) | (oly < ymin + SLACK) | (ohy > ymax - SLACK)
        inside_must |= (ohx < xmin - SLACK) | (olx > xmax + SLACK) | (ohy < ymin - SLACK) | (oly > ymax + SLACK)
    P = primitives.size
    lower = np.concatenate(lowers, axis=1) if lowers else np.zeros((R, 0))
    upper = np.concatenate(uppers, axis=1) if uppers else np.zeros((R, 0))
    return _Candidates(lower.reshape(K, B, P), upper.reshape(K, B, P), inside_may.reshape(K, B),
                       inside_must.reshape(K, B), geometry.max_range[:, None].astype(float), geometry.min_range,
                       primitives)


def _inside(px: np.ndarray, py: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Even-odd test of points (R,) against one closed loop's edges (the simulator's rule)."""
    ax, ay, bx, by = (edges[None, :, j] for j in range(4))
    px, py = px[:, None], py[:, None]
    straddles = (ay > py) != (by > py)
    with np.errstate(invalid="ignore", divide="ignore"):
        cross = ax + (py - ay) * (bx - ax) / np.where(straddles, by - ay, 1.0)
    return (np.sum(straddles & (px < cross), axis=1) % 2) == 1


# --------------------------------------------------------------------------------------------
# Taylor series


def _jet_readings(geometry: RingGeometry, x: Any, y: Any, theta: Any, cull: bool) -> tuple[Any, ...]:
    template = next(c for c in (x, y, theta) if isinstance(c, Jet))
    x, y, theta = (c if isinstance(c, Jet) else template._lift(c) for c in (x, y, theta))
    candidates = ring_candidates(geometry, *(c.value() for c in (x, y, theta)), cull=cull)
    return tuple(_jet_reading(geometry, k, candidates.ray(k), x, y, theta) for k in range(geometry.n_rays))


def _jet_reading(geometry: RingGeometry, k: int, cand: _Candidates, x: Jet, y: Jet, theta: Jet) -> Jet:
    lo, hi = (end[0] for end in cand.reading)
    lower, upper = cand.lower[0], cand.upper[0]
    B = lo.shape[0]
    constant = lo == hi
    n_edges = geometry.edges.shape[0]
    chosen = np.full(B, -1)
    if upper.size:
        best = np.argmin(upper, axis=1)
        rows = np.arange(B)
        best_hi = upper[rows, best] + SLACK
        others = lower.copy()
        others[rows, best] = math.inf
        alone = np.min(others, axis=1) - SLACK > best_hi
        within = (lower[rows, best] - SLACK > cand.min_range) & (best_hi < cand.max_range[0, 0])
        ok = np.isfinite(upper[rows, best]) & alone & within & ~cand.inside_may[0] & ~constant
        chosen = np.where(ok, cand.primitives[best], -1)
    unknown = ~constant & (chosen < 0)
    if np.any(unknown) and x.order > 1:
        raise NotSmooth(f"range ray {k}: the hit primitive is undecided over the box")
    res_lo = np.zeros_like(x.lo)
    res_hi = np.zeros_like(x.hi)
    res_lo[0, :, 0] = lo
    res_hi[0, :, 0] = hi
    if np.any(unknown):
        res_lo[1:][:, unknown] = np.nan
        res_hi[1:][:, unknown] = np.nan
        res_lo[0, unknown, 1:] = np.nan
        res_hi[0, unknown, 1:] = np.nan
    if np.any(chosen >= 0):
        ox, oy, ux, uy = _ray_frame(geometry, k, x, y, theta, ixp)
        for j in np.unique(chosen[chosen >= 0]):
            hit = _edge_hit(geometry.edges[j], ox, oy, ux, uy) if j < n_edges else \
                _circle_hit(geometry.circles[j - n_edges], ox, oy, ux, uy)
            mask = chosen == j
            res_lo[:, mask] = hit.lo[:, mask]
            res_hi[:, mask] = hit.hi[:, mask]
    return Jet(res_lo, res_hi)


def _edge_hit(edge: np.ndarray, ox: Jet, oy: Jet, ux: Jet, uy: Jet) -> Jet:
    """``t = (W x E) / (u x E)`` of one edge on Taylor series."""
    ax, ay, bx, by = (float(v) for v in edge)
    ex, ey = bx - ax, by - ay
    wx = ax - ox
    wy = ay - oy
    return (wx * ey - wy * ex) / (ux * ey - uy * ex)


def _circle_hit(circle: np.ndarray, ox: Jet, oy: Jet, ux: Jet, uy: Jet) -> Jet:
    """The near root ``t = c / (-b + sqrt(b^2 - c))`` of one circle on Taylor series."""
    cx, cy, r = (float(v) for v in circle)
    fx = ox - cx
    fy = oy - cy
    b = fx * ux + fy * uy
    c = fx * fx + fy * fy - r * r
    return c / ((b * b - c).sqrt() - b)
