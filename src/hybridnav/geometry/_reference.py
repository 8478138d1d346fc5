"""Plain NumPy references for the compiled kernels: every point or ray against every obstacle.

They broadcast without any culling and evaluate the formulas of ``_primitives.py`` in the same
order, so the tests can demand agreement to 1e-12. Memory grows as N x K x edges: use them on
small batches.
"""

from __future__ import annotations

import numpy as np

from hybridnav.geometry._primitives import (
    BEHIND_TOLERANCE,
    COLLINEAR_TOLERANCE,
    EDGE_PARAMETER_TOLERANCE,
    PARALLEL_TOLERANCE,
)

__all__ = [
    "cast_rays_arrays_reference",
    "per_obstacle_signed_distance",
    "signed_distance_arrays_reference",
    "swept_clearance_arrays_reference",
]


def _point_segment_distance(px, py, ax, ay, bx, by):
    """Broadcast version of ``_primitives.point_segment_distance``."""
    ex = bx - ax
    ey = by - ay
    wx = px - ax
    wy = py - ay
    length2 = ex * ex + ey * ey
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(length2 > 0.0, (wx * ex + wy * ey) / np.where(length2 > 0.0, length2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    dx = wx - t * ex
    dy = wy - t * ey
    return np.sqrt(dx * dx + dy * dy)


def _segments_cross(p0x, p0y, p1x, p1y, ax, ay, bx, by):
    ex = bx - ax
    ey = by - ay
    o1 = ex * (p0y - ay) - ey * (p0x - ax)
    o2 = ex * (p1y - ay) - ey * (p1x - ax)
    mx = p1x - p0x
    my = p1y - p0y
    o3 = mx * (ay - p0y) - my * (ax - p0x)
    o4 = mx * (by - p0y) - my * (bx - p0x)
    return (((o1 > 0) & (o2 < 0)) | ((o1 < 0) & (o2 > 0))) & (
        ((o3 > 0) & (o4 < 0)) | ((o3 < 0) & (o4 > 0))
    )


def _segment_segment_distance(p0x, p0y, p1x, p1y, ax, ay, bx, by):
    d = np.minimum(
        np.minimum(
            _point_segment_distance(p0x, p0y, ax, ay, bx, by),
            _point_segment_distance(p1x, p1y, ax, ay, bx, by),
        ),
        np.minimum(
            _point_segment_distance(ax, ay, p0x, p0y, p1x, p1y),
            _point_segment_distance(bx, by, p0x, p0y, p1x, p1y),
        ),
    )
    return np.where(_segments_cross(p0x, p0y, p1x, p1y, ax, ay, bx, by), 0.0, d)


def _crosses_rightward(px, py, ax, ay, bx, by):
    straddles = (ay > py) != (by > py)
    with np.errstate(invalid="ignore", divide="ignore"):
        x_cross = ax + (py - ay) * (bx - ax) / np.where(straddles, by - ay, 1.0)
    return straddles & (px < x_cross)


def _bounds_signed_distance(px, py, bounds):
    xmin, ymin, xmax, ymax = bounds
    inside = (xmin <= px) & (px <= xmax) & (ymin <= py) & (py <= ymax)
    interior = np.minimum(np.minimum(px - xmin, xmax - px), np.minimum(py - ymin, ymax - py))
    dx = np.maximum(np.maximum(xmin - px, px - xmax), 0.0)
    dy = np.maximum(np.maximum(ymin - py, py - ymax), 0.0)
    return np.where(inside, interior, -np.sqrt(dx * dx + dy * dy))


def _reduce_loops(values, arrays, ufunc):
    """Reduce (N, n_shape_edges) edge values to (N, n_loops) with ``ufunc.reduceat``."""
    if arrays.loop_start.size == 0:
        return np.empty((values.shape[0], 0))
    return ufunc.reduceat(values, arrays.loop_start, axis=1)


def _edge_columns(arrays):
    shape_edges = arrays.edges[: arrays.n_shape_edges]
    return shape_edges[:, 0], shape_edges[:, 1], shape_edges[:, 2], shape_edges[:, 3]


def per_obstacle_signed_distance(points, arrays):
    """Signed distance of each point to each obstacle separately.

    Parameters
    ----------
    points : ndarray of shape (N, 2)
    arrays : World
        Any object with the compiled world arrays.

    Returns
    -------
    ndarray of shape (N, n_obstacles)
        Column j is the signed distance to obstacle j (the arena walls included).
    """
    n = points.shape[0]
    px = points[:, 0:1]
    py = points[:, 1:2]
    result = np.full((n, arrays.n_obstacles), np.inf)
    if arrays.circles.shape[0]:
        cx, cy, r = arrays.circles.T
        dx = px - cx
        dy = py - cy
        result[:, arrays.circle_owner] = np.sqrt(dx * dx + dy * dy) - r
    if arrays.loop_start.size:
        ax, ay, bx, by = _edge_columns(arrays)
        distance = _reduce_loops(_point_segment_distance(px, py, ax, ay, bx, by), arrays, np.minimum)
        parity = _reduce_loops(
            _crosses_rightward(px, py, ax, ay, bx, by).astype(np.int64), arrays, np.add
        )
        inside = arrays.loop_closed & (parity % 2 == 1)
        result[:, arrays.loop_owner] = np.where(inside, -distance, distance)
    if arrays.has_bounds:
        result[:, arrays.bounds_owner] = _bounds_signed_distance(
            points[:, 0], points[:, 1], arrays.bounds
        )
    return result


def _min_and_owner(values):
    if values.shape[1] == 0:
        return np.full(values.shape[0], np.inf), np.full(values.shape[0], -1, dtype=np.int64)
    owner = np.argmin(values, axis=1)
    return values[np.arange(values.shape[0]), owner], owner.astype(np.int64)


def signed_distance_arrays_reference(points, arrays):
    """NumPy twin of ``signed_distance_kernel``: (dist (N,), owner (N,))."""
    return _min_and_owner(per_obstacle_signed_distance(points, arrays))


def swept_clearance_arrays_reference(starts, ends, radii, arrays):
    """NumPy twin of ``swept_clearance_kernel``: (clearance (N,), owner (N,))."""
    n = starts.shape[0]
    p0x, p0y = starts[:, 0:1], starts[:, 1:2]
    p1x, p1y = ends[:, 0:1], ends[:, 1:2]
    result = np.full((n, arrays.n_obstacles), np.inf)
    if arrays.circles.shape[0]:
        cx, cy, r = arrays.circles.T
        result[:, arrays.circle_owner] = _point_segment_distance(cx, cy, p0x, p0y, p1x, p1y) - r
    if arrays.loop_start.size:
        ax, ay, bx, by = _edge_columns(arrays)
        swept = _reduce_loops(
            _segment_segment_distance(p0x, p0y, p1x, p1y, ax, ay, bx, by), arrays, np.minimum
        )
        signed0 = per_obstacle_signed_distance(starts, arrays)[:, arrays.loop_owner]
        signed1 = per_obstacle_signed_distance(ends, arrays)[:, arrays.loop_owner]
        inside0 = arrays.loop_closed & _inside_parity(starts, arrays)
        inside1 = arrays.loop_closed & _inside_parity(ends, arrays)
        meets = arrays.loop_closed & (inside0 | inside1 | (swept == 0.0))
        result[:, arrays.loop_owner] = np.where(
            meets, np.minimum(np.minimum(signed0, signed1), 0.0), swept
        )
    if arrays.has_bounds:
        result[:, arrays.bounds_owner] = np.minimum(
            _bounds_signed_distance(starts[:, 0], starts[:, 1], arrays.bounds),
            _bounds_signed_distance(ends[:, 0], ends[:, 1], arrays.bounds),
        )
    clearance, owner = _min_and_owner(result)
    return clearance - radii, owner


def _inside_parity(points, arrays):
    """(N, n_loops) even-odd inside flags of points for every edge loop."""
    ax, ay, bx, by = _edge_columns(arrays)
    crossings = _crosses_rightward(points[:, 0:1], points[:, 1:2], ax, ay, bx, by)
    return _reduce_loops(crossings.astype(np.int64), arrays, np.add) % 2 == 1


def _ray_edge_hits(ox, oy, ux, uy, ax, ay, bx, by):
    """Broadcast version of ``_primitives.ray_edge_hit``."""
    ex = bx - ax
    ey = by - ay
    wx = ax - ox
    wy = ay - oy
    denominator = ux * ey - uy * ex
    offset = wx * uy - wy * ux
    edge_length2 = ex * ex + ey * ey
    edge_length = np.sqrt(edge_length2)
    parallel = denominator * denominator <= PARALLEL_TOLERANCE * PARALLEL_TOLERANCE * edge_length2
    safe = np.where(parallel, 1.0, denominator)
    s = offset / safe
    t = (wx * ey - wy * ex) / safe
    general = np.where(
        (s < -EDGE_PARAMETER_TOLERANCE)
        | (s > 1.0 + EDGE_PARAMETER_TOLERANCE)
        | (t < -BEHIND_TOLERANCE),
        np.inf,
        np.maximum(t, 0.0),
    )
    w_length = np.sqrt(wx * wx + wy * wy)
    ta = wx * ux + wy * uy
    tb = ta + ex * ux + ey * uy
    low = np.minimum(ta, tb)
    high = np.maximum(ta, tb)
    along = np.where(
        (np.abs(offset) > COLLINEAR_TOLERANCE * (edge_length + w_length))
        | (high < -BEHIND_TOLERANCE),
        np.inf,
        np.where(low <= 0.0, 0.0, low),
    )
    return np.where(parallel, along, general)


def _ray_circle_hits(ox, oy, ux, uy, cx, cy, r):
    """Broadcast version of ``_primitives.ray_circle_hit``."""
    fx = ox - cx
    fy = oy - cy
    b = fx * ux + fy * uy
    c = fx * fx + fy * fy - r * r
    discriminant = b * b - c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = c / (-b + np.sqrt(np.maximum(discriminant, 0.0)))
    return np.where(c <= 0.0, 0.0, np.where((b >= 0.0) | (discriminant < 0.0), np.inf, t))


def cast_rays_arrays_reference(origins, directions, max_range, discs, arrays):
    """NumPy twin of ``cast_rays_kernel``: every ray against every obstacle, no culling.

    Parameters
    ----------
    origins, directions : ndarray of shape (N, K, 2)
    max_range : ndarray of shape (N, K)
    discs : ndarray of shape (N, M, 3)
    arrays : World

    Returns
    -------
    ndarray of shape (N, K)
    """
    ox = origins[..., 0:1]
    oy = origins[..., 1:2]
    ux = directions[..., 0:1]
    uy = directions[..., 1:2]
    best = max_range.copy()
    inside = np.zeros(best.shape, dtype=bool)
    if arrays.circles.shape[0]:
        cx, cy, r = arrays.circles.T
        best = np.minimum(best, _ray_circle_hits(ox, oy, ux, uy, cx, cy, r).min(axis=-1))
    if discs.shape[1]:
        cx = discs[:, None, :, 0]
        cy = discs[:, None, :, 1]
        r = discs[:, None, :, 2]
        hits = np.where(r > 0.0, _ray_circle_hits(ox, oy, ux, uy, cx, cy, r), np.inf)
        best = np.minimum(best, hits.min(axis=-1))
    if arrays.edges.shape[0]:
        ax, ay, bx, by = arrays.edges.T
        best = np.minimum(best, _ray_edge_hits(ox, oy, ux, uy, ax, ay, bx, by).min(axis=-1))
    if arrays.loop_start.size and np.any(arrays.loop_closed):
        flat = origins.reshape(-1, 2)
        in_loop = _inside_parity(flat, arrays) & arrays.loop_closed
        inside |= in_loop.any(axis=1).reshape(best.shape)
    if arrays.has_bounds:
        xmin, ymin, xmax, ymax = arrays.bounds
        x = origins[..., 0]
        y = origins[..., 1]
        inside |= ~((xmin <= x) & (x <= xmax) & (ymin <= y) & (y <= ymax))
    return np.where(inside, 0.0, best)
