"""Tolerances and the scalar formulas shared by the compiled kernels and the NumPy references.

The kernels in ``_kernels.py`` and the references in ``_reference.py`` evaluate the same
expressions in the same order, so their results agree to the last bits; change both together.
"""

from __future__ import annotations

import math

from hybridnav._numba import jit

#: A ray and an edge are parallel when |cross(u, e)| <= PARALLEL_TOLERANCE * |e| (|u| = 1).
PARALLEL_TOLERANCE = 1e-12
#: A parallel ray runs along the edge when the edge's line is this close (metres per metre of
#: edge length plus distance) to the ray's line.
COLLINEAR_TOLERANCE = 1e-12
#: Edge parameter slack, so that a ray through a shared vertex cannot slip between two edges.
EDGE_PARAMETER_TOLERANCE = 1e-10
#: A hit this far (metres) behind the ray origin still counts, at range 0 (origin on a wall).
BEHIND_TOLERANCE = 1e-12
#: Broad-phase slack (metres) added to every cull radius.
CULL_MARGIN = 1e-6


@jit(inline="always", error_model="numpy")
def point_segment_distance2(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Squared distance from point p to segment a-b (a == b allowed), for culling."""
    ex = bx - ax
    ey = by - ay
    wx = px - ax
    wy = py - ay
    length2 = ex * ex + ey * ey
    t = 0.0
    if length2 > 0.0:
        t = min(max((wx * ex + wy * ey) / length2, 0.0), 1.0)
    dx = wx - t * ex
    dy = wy - t * ey
    return dx * dx + dy * dy


@jit(inline="always", error_model="numpy")
def beyond(distance2, radius, threshold):  # pragma: no cover - compiled
    """Whether sqrt(distance2) - radius > threshold (a cull test without a square root)."""
    limit = threshold + radius
    return limit < 0.0 or distance2 > limit * limit


@jit(inline="always", error_model="numpy")
def point_segment_squared_distance(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Squared Euclidean distance from point p to segment a-b (a == b allowed): the square of
    :func:`point_segment_distance` before its root (so a minimum of distances can take one root)."""
    ex = bx - ax
    ey = by - ay
    wx = px - ax
    wy = py - ay
    length2 = ex * ex + ey * ey
    t = 0.0
    if length2 > 0.0:
        t = (wx * ex + wy * ey) / length2
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    dx = wx - t * ex
    dy = wy - t * ey
    return dx * dx + dy * dy


@jit(inline="always", error_model="numpy")
def point_segment_distance(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Euclidean distance from point p to segment a-b (a == b allowed)."""
    return math.sqrt(point_segment_squared_distance(px, py, ax, ay, bx, by))


@jit(inline="always", error_model="numpy")
def segments_cross(p0x, p0y, p1x, p1y, ax, ay, bx, by):  # pragma: no cover - compiled
    """Whether segments p0-p1 and a-b cross strictly (each one's ends on opposite sides)."""
    ex = bx - ax
    ey = by - ay
    o1 = ex * (p0y - ay) - ey * (p0x - ax)
    o2 = ex * (p1y - ay) - ey * (p1x - ax)
    mx = p1x - p0x
    my = p1y - p0y
    o3 = mx * (ay - p0y) - my * (ax - p0x)
    o4 = mx * (by - p0y) - my * (bx - p0x)
    return ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and (
        (o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)
    )


@jit(inline="always", error_model="numpy")
def segment_segment_squared_distance(p0x, p0y, p1x, p1y, ax, ay, bx, by):  # pragma: no cover
    """Squared Euclidean distance between segments p0-p1 (may be a point) and a-b.

    The root is monotone (and correctly rounded), so the root of a minimum of these is the
    minimum of the roots to the bit: a caller taking the nearest of several edges roots once."""
    if segments_cross(p0x, p0y, p1x, p1y, ax, ay, bx, by):
        return 0.0
    d = point_segment_squared_distance(p0x, p0y, ax, ay, bx, by)
    d = min(d, point_segment_squared_distance(p1x, p1y, ax, ay, bx, by))
    d = min(d, point_segment_squared_distance(ax, ay, p0x, p0y, p1x, p1y))
    d = min(d, point_segment_squared_distance(bx, by, p0x, p0y, p1x, p1y))
    return d


@jit(inline="always", error_model="numpy")
def crosses_rightward(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Whether the horizontal half-line from p towards +x crosses edge a-b (even-odd rule)."""
    if (ay > py) != (by > py):
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
        return px < x_cross
    return False


@jit(inline="always", error_model="numpy")
def bounds_signed_distance(px, py, xmin, ymin, xmax, ymax):  # pragma: no cover - compiled
    """Signed distance to the outside of the arena rectangle: > 0 inside, < 0 outside."""
    if xmin <= px <= xmax and ymin <= py <= ymax:
        return min(min(px - xmin, xmax - px), min(py - ymin, ymax - py))
    dx = max(max(xmin - px, px - xmax), 0.0)
    dy = max(max(ymin - py, py - ymax), 0.0)
    return -math.sqrt(dx * dx + dy * dy)


@jit(inline="always", error_model="numpy")
def ray_edge_hit(ox, oy, ux, uy, ax, ay, bx, by):  # pragma: no cover - compiled
    """Range along the unit ray o + t u to edge a-b, or inf when it misses (t >= 0 only)."""
    ex = bx - ax
    ey = by - ay
    wx = ax - ox
    wy = ay - oy
    denominator = ux * ey - uy * ex
    offset = wx * uy - wy * ux
    edge_length2 = ex * ex + ey * ey
    if denominator * denominator <= PARALLEL_TOLERANCE * PARALLEL_TOLERANCE * edge_length2:
        edge_length = math.sqrt(edge_length2)
        w_length = math.sqrt(wx * wx + wy * wy)
        if abs(offset) > COLLINEAR_TOLERANCE * (edge_length + w_length):
            return math.inf
        ta = wx * ux + wy * uy
        tb = ta + ex * ux + ey * uy
        low = min(ta, tb)
        high = max(ta, tb)
        if high < -BEHIND_TOLERANCE:
            return math.inf
        if low <= 0.0:
            return 0.0
        return low
    s = offset / denominator
    if s < -EDGE_PARAMETER_TOLERANCE or s > 1.0 + EDGE_PARAMETER_TOLERANCE:
        return math.inf
    t = (wx * ey - wy * ex) / denominator
    if t < -BEHIND_TOLERANCE:
        return math.inf
    return max(t, 0.0)


@jit(inline="always", error_model="numpy")
def ray_circle_hit(ox, oy, ux, uy, cx, cy, r):  # pragma: no cover - compiled
    """Range along the unit ray o + t u to a solid disc: 0 from inside, inf on a miss."""
    fx = ox - cx
    fy = oy - cy
    b = fx * ux + fy * uy
    c = fx * fx + fy * fy - r * r
    if c <= 0.0:
        return 0.0
    if b >= 0.0:
        return math.inf
    discriminant = b * b - c
    if discriminant < 0.0:
        return math.inf
    return c / (-b + math.sqrt(discriminant))


@jit(inline="always", error_model="numpy")
def reach_margin(px, py, theta, reach, circles, edges, n_shape_edges, loop_bound, bounds, has_bounds):  # pragma: no cover
    """How far beyond ``reach`` of the point ``(px, py)`` every obstacle lies: the least distance
    to a circle, to an edge loop's bounding circle and to an arena wall (edges from
    ``n_shape_edges`` on), and inside the arena to its sides, less ``reach``; negative where
    something may lie within reach (``-inf`` at a non-finite pose, ``theta`` included).

    A ring whose rays all lie within ``reach`` of the point reads its maximum ranges there when
    this is positive (no ray can meet an obstacle or leave the arena). The margin is 1-Lipschitz
    in the point: after a travel ``d`` it is at least the margin less ``d``."""
    if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(theta)):
        return -math.inf
    best = math.inf
    if has_bounds:
        best = bounds_signed_distance(px, py, bounds[0], bounds[1], bounds[2], bounds[3])
    for j in range(circles.shape[0]):
        dx = px - circles[j, 0]
        dy = py - circles[j, 1]
        best = min(best, math.sqrt(dx * dx + dy * dy) - circles[j, 2])
    for j in range(loop_bound.shape[0]):
        dx = px - loop_bound[j, 0]
        dy = py - loop_bound[j, 1]
        best = min(best, math.sqrt(dx * dx + dy * dy) - loop_bound[j, 2])
    for e in range(n_shape_edges, edges.shape[0]):
        best = min(best, point_segment_distance(px, py, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]))
    return best - reach
