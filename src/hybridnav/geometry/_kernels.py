"""Compiled (numba) kernels: signed distance, swept clearance and ray casting.

Each kernel loops over robots (or points) with ``prange`` and culls obstacles by their bounding
circles before touching their edges, so the cost grows with the obstacles nearby rather than with
all of them. ``_reference.py`` holds the NumPy versions the tests compare them with.

World arrays (see ``World``): ``circles (nc, 3)``, ``circle_owner (nc,)``, ``edges (ne, 4)`` whose
first ``n_shape_edges`` rows belong to shapes and the rest to the arena walls; edge-based
obstacles ``loop_owner, loop_start, loop_stop, loop_closed, loop_bound (no, 3)`` (edges
``loop_start[j]:loop_stop[j]``; closed loops are polygons, open ones are thin walls);
``bounds (4,)`` = [xmin, ymin, xmax, ymax] used when ``has_bounds``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from hybridnav.geometry._primitives import (
    CULL_MARGIN,
    bounds_signed_distance,
    crosses_rightward,
    point_segment_distance,
    ray_circle_hit,
    ray_edge_hit,
    segment_segment_distance,
)

__all__ = ["cast_rays_kernel", "signed_distance_kernel", "swept_clearance_kernel"]


@njit(cache=True, inline="always")
def _loop_distance_and_parity(px, py, edges, start, stop):  # pragma: no cover - compiled
    """Distance from p to the edges start:stop and the even-odd crossing parity."""
    distance = math.inf
    inside = False
    for e in range(start, stop):
        ax = edges[e, 0]
        ay = edges[e, 1]
        bx = edges[e, 2]
        by = edges[e, 3]
        distance = min(distance, point_segment_distance(px, py, ax, ay, bx, by))
        if crosses_rightward(px, py, ax, ay, bx, by):
            inside = not inside
    return distance, inside


@njit(cache=True, parallel=True)
def signed_distance_kernel(
    points,
    circles,
    circle_owner,
    edges,
    loop_owner,
    loop_start,
    loop_stop,
    loop_closed,
    loop_bound,
    bounds,
    has_bounds,
    bounds_owner,
):  # pragma: no cover - compiled
    """Signed distance of points (N, 2) to the world, and the owning obstacle (-1 if none)."""
    n = points.shape[0]
    distance_out = np.empty(n)
    owner_out = np.empty(n, dtype=np.int64)
    for i in prange(n):
        px = points[i, 0]
        py = points[i, 1]
        best = math.inf
        who = -1
        if has_bounds:
            best = bounds_signed_distance(px, py, bounds[0], bounds[1], bounds[2], bounds[3])
            who = bounds_owner
        for j in range(circles.shape[0]):
            dx = px - circles[j, 0]
            dy = py - circles[j, 1]
            value = math.sqrt(dx * dx + dy * dy) - circles[j, 2]
            if value < best or (value == best and circle_owner[j] < who):
                best = value
                who = circle_owner[j]
        for j in range(loop_owner.shape[0]):
            dx = px - loop_bound[j, 0]
            dy = py - loop_bound[j, 1]
            if math.sqrt(dx * dx + dy * dy) - loop_bound[j, 2] > best:
                continue
            value, inside = _loop_distance_and_parity(px, py, edges, loop_start[j], loop_stop[j])
            if loop_closed[j] and inside:
                value = -value
            if value < best or (value == best and loop_owner[j] < who):
                best = value
                who = loop_owner[j]
        distance_out[i] = best
        owner_out[i] = who
    return distance_out, owner_out


@njit(cache=True, parallel=True)
def swept_clearance_kernel(
    starts,
    ends,
    radii,
    circles,
    circle_owner,
    edges,
    loop_owner,
    loop_start,
    loop_stop,
    loop_closed,
    loop_bound,
    bounds,
    has_bounds,
    bounds_owner,
):  # pragma: no cover - compiled
    """Minimum over each step start→end of (signed distance − radius), and the obstacle."""
    n = starts.shape[0]
    clearance_out = np.empty(n)
    owner_out = np.empty(n, dtype=np.int64)
    for i in prange(n):
        p0x = starts[i, 0]
        p0y = starts[i, 1]
        p1x = ends[i, 0]
        p1y = ends[i, 1]
        best = math.inf
        who = -1
        if has_bounds:
            best = min(
                bounds_signed_distance(p0x, p0y, bounds[0], bounds[1], bounds[2], bounds[3]),
                bounds_signed_distance(p1x, p1y, bounds[0], bounds[1], bounds[2], bounds[3]),
            )
            who = bounds_owner
        for j in range(circles.shape[0]):
            value = (
                point_segment_distance(circles[j, 0], circles[j, 1], p0x, p0y, p1x, p1y)
                - circles[j, 2]
            )
            if value < best or (value == best and circle_owner[j] < who):
                best = value
                who = circle_owner[j]
        for j in range(loop_owner.shape[0]):
            reach = point_segment_distance(loop_bound[j, 0], loop_bound[j, 1], p0x, p0y, p1x, p1y)
            if reach - loop_bound[j, 2] > best:
                continue
            value = math.inf
            for e in range(loop_start[j], loop_stop[j]):
                value = min(
                    value,
                    segment_segment_distance(
                        p0x, p0y, p1x, p1y, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
                    ),
                )
            if loop_closed[j]:
                d0, inside0 = _loop_distance_and_parity(
                    p0x, p0y, edges, loop_start[j], loop_stop[j]
                )
                d1, inside1 = _loop_distance_and_parity(
                    p1x, p1y, edges, loop_start[j], loop_stop[j]
                )
                if inside0 or inside1 or value == 0.0:
                    signed0 = -d0 if inside0 else d0
                    signed1 = -d1 if inside1 else d1
                    value = min(min(signed0, signed1), 0.0)
            if value < best or (value == best and loop_owner[j] < who):
                best = value
                who = loop_owner[j]
        clearance_out[i] = best - radii[i]
        owner_out[i] = who
    return clearance_out, owner_out


@njit(cache=True, parallel=True)
def cast_rays_kernel(
    origins,
    directions,
    max_range,
    discs,
    circles,
    edges,
    n_shape_edges,
    loop_start,
    loop_stop,
    loop_closed,
    loop_bound,
    bounds,
    has_bounds,
):  # pragma: no cover - compiled
    """First-hit ranges (N, K) of unit rays ``origins + t * directions``, t in [0, max_range].

    ``origins, directions`` are (N, K, 2), ``max_range`` (N, K), ``discs`` (N, M, 3) (radius
    <= 0 ignored). A ray whose origin is inside a disc, circle or polygon, or outside the
    arena, reads 0.
    """
    n = origins.shape[0]
    k_rays = origins.shape[1]
    n_circles = circles.shape[0]
    n_loops = loop_start.shape[0]
    n_edges = edges.shape[0]
    out = np.empty((n, k_rays))
    for i in prange(n):
        # Broad phase: one circle around all of this robot's rays.
        centre_x = 0.0
        centre_y = 0.0
        for k in range(k_rays):
            centre_x += origins[i, k, 0]
            centre_y += origins[i, k, 1]
        centre_x /= k_rays
        centre_y /= k_rays
        reach = 0.0
        for k in range(k_rays):
            dx = origins[i, k, 0] - centre_x
            dy = origins[i, k, 1] - centre_y
            reach = max(reach, math.sqrt(dx * dx + dy * dy) + max_range[i, k])
        reach += CULL_MARGIN
        near_circles = np.empty(n_circles, dtype=np.int64)
        n_near_circles = 0
        for j in range(n_circles):
            dx = circles[j, 0] - centre_x
            dy = circles[j, 1] - centre_y
            if math.sqrt(dx * dx + dy * dy) - circles[j, 2] <= reach:
                near_circles[n_near_circles] = j
                n_near_circles += 1
        near_loops = np.empty(n_loops, dtype=np.int64)
        n_near_loops = 0
        for j in range(n_loops):
            dx = loop_bound[j, 0] - centre_x
            dy = loop_bound[j, 1] - centre_y
            if math.sqrt(dx * dx + dy * dy) - loop_bound[j, 2] <= reach:
                near_loops[n_near_loops] = j
                n_near_loops += 1
        # Narrow phase, ray by ray.
        for k in range(k_rays):
            ox = origins[i, k, 0]
            oy = origins[i, k, 1]
            ux = directions[i, k, 0]
            uy = directions[i, k, 1]
            best = max_range[i, k]
            if has_bounds and not (bounds[0] <= ox <= bounds[2] and bounds[1] <= oy <= bounds[3]):
                best = 0.0
            for q in range(n_near_circles):
                if best == 0.0:
                    break
                j = near_circles[q]
                best = min(best, ray_circle_hit(ox, oy, ux, uy, circles[j, 0], circles[j, 1], circles[j, 2]))
            for m in range(discs.shape[1]):
                if best == 0.0:
                    break
                if discs[i, m, 2] > 0.0:
                    best = min(
                        best,
                        ray_circle_hit(ox, oy, ux, uy, discs[i, m, 0], discs[i, m, 1], discs[i, m, 2]),
                    )
            for q in range(n_near_loops):
                if best == 0.0:
                    break
                j = near_loops[q]
                if loop_closed[j]:
                    dx = ox - loop_bound[j, 0]
                    dy = oy - loop_bound[j, 1]
                    if math.sqrt(dx * dx + dy * dy) <= loop_bound[j, 2] + CULL_MARGIN:
                        inside = False
                        for e in range(loop_start[j], loop_stop[j]):
                            if crosses_rightward(ox, oy, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]):
                                inside = not inside
                        if inside:
                            best = 0.0
                            break
                for e in range(loop_start[j], loop_stop[j]):
                    best = min(
                        best,
                        ray_edge_hit(ox, oy, ux, uy, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]),
                    )
            for e in range(n_shape_edges, n_edges):
                if best == 0.0:
                    break
                best = min(
                    best,
                    ray_edge_hit(ox, oy, ux, uy, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]),
                )
            out[i, k] = best
    return out
