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

from hybridnav._numba import jit, prange
from hybridnav.geometry._neighbours import gather_discs
from hybridnav.geometry._primitives import (
    CULL_MARGIN,
    beyond,
    bounds_signed_distance,
    crosses_rightward,
    point_segment_distance,
    point_segment_distance2,
    ray_circle_hit,
    ray_edge_hit,
    segment_segment_squared_distance,
)

__all__ = [
    "cast_body_rays_among_one",
    "cast_body_rays_kernel",
    "cast_body_rays_one",
    "cast_rays_kernel",
    "signed_distance_kernel",
    "swept_clearance_kernel",
]


@jit(inline="always", error_model="numpy")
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


@jit(inline="always", error_model="numpy")
def _loop_parity(px, py, edges, start, stop):  # pragma: no cover - compiled
    """Even-odd crossing parity of p for the edges start:stop (True = inside)."""
    inside = False
    for e in range(start, stop):
        if crosses_rightward(px, py, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]):
            inside = not inside
    return inside


@jit(inline="always", error_model="numpy")
def _nearest_vertex(px, py, edges, loop_start):  # pragma: no cover - compiled
    """Distance from p to the first vertex of the nearest edge loop: an upper bound on the
    distance to the nearest loop (used to skip loops that cannot be nearer)."""
    nearest2 = math.inf
    for j in range(loop_start.shape[0]):
        dx = px - edges[loop_start[j], 0]
        dy = py - edges[loop_start[j], 1]
        nearest2 = min(nearest2, dx * dx + dy * dy)
    return math.sqrt(nearest2)


@jit(inline="always", error_model="numpy")
def signed_distance_one(
    px, py, circles, circle_owner, edges, loop_owner, loop_start, loop_stop, loop_closed, loop_bound,
    bounds, has_bounds, bounds_owner,
):  # pragma: no cover - compiled
    """Signed distance of the point ``(px, py)`` to the world, and the owning obstacle (-1 if none)."""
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
    prune = min(best, _nearest_vertex(px, py, edges, loop_start))
    for j in range(loop_owner.shape[0]):
        dx = px - loop_bound[j, 0]
        dy = py - loop_bound[j, 1]
        if beyond(dx * dx + dy * dy, loop_bound[j, 2] + CULL_MARGIN, min(best, prune)):
            continue
        value, inside = _loop_distance_and_parity(px, py, edges, loop_start[j], loop_stop[j])
        if loop_closed[j] and inside:
            value = -value
        if value < best or (value == best and loop_owner[j] < who):
            best = value
            who = loop_owner[j]
    return best, who


@jit(parallel=True, error_model="numpy")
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
        distance_out[i], owner_out[i] = signed_distance_one(
            points[i, 0], points[i, 1], circles, circle_owner, edges, loop_owner, loop_start, loop_stop,
            loop_closed, loop_bound, bounds, has_bounds, bounds_owner)
    return distance_out, owner_out


@jit(inline="always", error_model="numpy")
def swept_clearance_one(
    p0x, p0y, p1x, p1y, radius, circles, circle_owner, edges, loop_owner, loop_start, loop_stop,
    loop_closed, loop_bound, bounds, has_bounds, bounds_owner,
):  # pragma: no cover - compiled
    """Minimum over the step ``p0 -> p1`` of (signed distance − radius), and the obstacle."""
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
    # (the start's distance to any vertex bounds the path's distance to that loop)
    prune = min(best, _nearest_vertex(p0x, p0y, edges, loop_start))
    step = math.sqrt((p1x - p0x) ** 2 + (p1y - p0y) ** 2)
    for j in range(loop_owner.shape[0]):
        # cheap cull from the start point (the path stays within `step` of it), then exact
        dx = p0x - loop_bound[j, 0]
        dy = p0y - loop_bound[j, 1]
        if beyond(dx * dx + dy * dy, loop_bound[j, 2] + step + CULL_MARGIN, min(best, prune)):
            continue
        reach2 = point_segment_distance2(loop_bound[j, 0], loop_bound[j, 1], p0x, p0y, p1x, p1y)
        if beyond(reach2, loop_bound[j, 2] + CULL_MARGIN, min(best, prune)):
            continue
        squared = math.inf  # (the root of the least square: the least distance, to the bit)
        for e in range(loop_start[j], loop_stop[j]):
            squared = min(
                squared,
                segment_segment_squared_distance(
                    p0x, p0y, p1x, p1y, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
                ),
            )
        value = math.sqrt(squared)
        if loop_closed[j]:
            inside0 = _loop_parity(p0x, p0y, edges, loop_start[j], loop_stop[j])
            inside1 = _loop_parity(p1x, p1y, edges, loop_start[j], loop_stop[j])
            if inside0 or inside1 or value == 0.0:
                d0, _ = _loop_distance_and_parity(p0x, p0y, edges, loop_start[j], loop_stop[j])
                d1, _ = _loop_distance_and_parity(p1x, p1y, edges, loop_start[j], loop_stop[j])
                signed0 = -d0 if inside0 else d0
                signed1 = -d1 if inside1 else d1
                value = min(min(signed0, signed1), 0.0)
        if value < best or (value == best and loop_owner[j] < who):
            best = value
            who = loop_owner[j]
    return best - radius, who


@jit(parallel=True, error_model="numpy")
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
        clearance_out[i], owner_out[i] = swept_clearance_one(
            starts[i, 0], starts[i, 1], ends[i, 0], ends[i, 1], radii[i], circles, circle_owner, edges,
            loop_owner, loop_start, loop_stop, loop_closed, loop_bound, bounds, has_bounds, bounds_owner)
    return clearance_out, owner_out


#: Robots per parallel work item (scratch arrays are allocated once per item).
_CHUNK = 64


@jit(inline="always", error_model="numpy")
def _rays_bound(ox, oy, max_range):  # pragma: no cover - compiled
    """One circle (centre x, centre y, reach) around all of a robot's rays, for the broad phase."""
    k_rays = ox.shape[0]
    centre_x = 0.0
    centre_y = 0.0
    for k in range(k_rays):
        centre_x += ox[k]
        centre_y += oy[k]
    centre_x /= k_rays
    centre_y /= k_rays
    reach = 0.0
    for k in range(k_rays):
        dx = ox[k] - centre_x
        dy = oy[k] - centre_y
        reach = max(reach, math.sqrt(dx * dx + dy * dy) + max_range[k])
    return centre_x, centre_y, reach + CULL_MARGIN


@jit(inline="always", error_model="numpy")
def _dense_discs(discs, i, centre_x, centre_y, reach, disc_x, disc_y, disc_r):  # pragma: no cover - compiled
    """Copy robot i's discs (radius > 0) that may touch the circle (centre, reach); their count."""
    count = 0
    for m in range(discs.shape[1]):
        r = discs[i, m, 2]
        if r > 0.0:
            dx = discs[i, m, 0] - centre_x
            dy = discs[i, m, 1] - centre_y
            if dx * dx + dy * dy <= (reach + r) * (reach + r):
                disc_x[count] = discs[i, m, 0]
                disc_y[count] = discs[i, m, 1]
                disc_r[count] = r
                count += 1
    return count


@jit(inline="always", error_model="numpy")  # inlined: the call's two dozen array arguments cost ~20 % of a cast
def _cast_robot(
    i,
    ox,
    oy,
    ux,
    uy,
    max_range,
    centre_x,
    centre_y,
    reach,
    disc_x,
    disc_y,
    disc_r,
    n_discs,
    circles,
    edges,
    n_shape_edges,
    loop_start,
    loop_stop,
    loop_closed,
    loop_bound,
    bounds,
    has_bounds,
    near_circles,
    near_loops,
    out,
):  # pragma: no cover - compiled
    """Cast the K rays of robot i (origins ox, oy; unit directions ux, uy) into out[i].

    ``(centre_x, centre_y, reach)`` bounds every ray (``_rays_bound``); the first ``n_discs``
    entries of disc_x, disc_y, disc_r are the other bodies it may hit.
    """
    k_rays = ox.shape[0]
    if k_rays == 0:
        return
    n_near_circles = 0
    for j in range(circles.shape[0]):
        dx = circles[j, 0] - centre_x
        dy = circles[j, 1] - centre_y
        limit = reach + circles[j, 2]
        if dx * dx + dy * dy <= limit * limit:
            near_circles[n_near_circles] = j
            n_near_circles += 1
    n_near_loops = 0
    for j in range(loop_start.shape[0]):
        dx = loop_bound[j, 0] - centre_x
        dy = loop_bound[j, 1] - centre_y
        limit = reach + loop_bound[j, 2]
        if dx * dx + dy * dy <= limit * limit:
            near_loops[n_near_loops] = j
            n_near_loops += 1
    # Narrow phase, ray by ray.
    for k in range(k_rays):
        x = ox[k]
        y = oy[k]
        u = ux[k]
        v = uy[k]
        length = max_range[k]
        best = length
        if has_bounds and not (bounds[0] <= x <= bounds[2] and bounds[1] <= y <= bounds[3]):
            best = 0.0
        for q in range(n_near_circles):
            if best == 0.0:
                break
            j = near_circles[q]
            best = min(best, ray_circle_hit(x, y, u, v, circles[j, 0], circles[j, 1], circles[j, 2]))
        for m in range(n_discs):
            if best == 0.0:
                break
            best = min(best, ray_circle_hit(x, y, u, v, disc_x[m], disc_y[m], disc_r[m]))
        for q in range(n_near_loops):
            if best == 0.0:
                break
            j = near_loops[q]
            # this ray's own cull: its segment o -> o + best u against the bounding circle
            cx = loop_bound[j, 0] - x
            cy = loop_bound[j, 1] - y
            along = min(max(cx * u + cy * v, 0.0), best)
            gap_x = cx - along * u
            gap_y = cy - along * v
            limit = loop_bound[j, 2] + CULL_MARGIN
            if gap_x * gap_x + gap_y * gap_y > limit * limit:
                continue
            if loop_closed[j] and cx * cx + cy * cy <= limit * limit:
                if _loop_parity(x, y, edges, loop_start[j], loop_stop[j]):
                    best = 0.0
                    break
            for e in range(loop_start[j], loop_stop[j]):
                best = min(best, ray_edge_hit(x, y, u, v, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]))
        for e in range(n_shape_edges, edges.shape[0]):
            if best == 0.0:
                break
            best = min(best, ray_edge_hit(x, y, u, v, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]))
        out[i, k] = best


@jit(parallel=True, error_model="numpy")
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
    out = np.empty((n, k_rays))
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        near_circles = np.empty(circles.shape[0], dtype=np.int64)
        near_loops = np.empty(loop_start.shape[0], dtype=np.int64)
        ox = np.empty(k_rays)
        oy = np.empty(k_rays)
        ux = np.empty(k_rays)
        uy = np.empty(k_rays)
        reach = np.empty(k_rays)
        disc_x = np.empty(discs.shape[1])
        disc_y = np.empty(discs.shape[1])
        disc_r = np.empty(discs.shape[1])
        for i in range(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK)):
            for k in range(k_rays):
                ox[k] = origins[i, k, 0]
                oy[k] = origins[i, k, 1]
                ux[k] = directions[i, k, 0]
                uy[k] = directions[i, k, 1]
                reach[k] = max_range[i, k]
            centre_x, centre_y, bound = _rays_bound(ox, oy, reach)
            n_discs = _dense_discs(discs, i, centre_x, centre_y, bound, disc_x, disc_y, disc_r)
            _cast_robot(
                i, ox, oy, ux, uy, reach, centre_x, centre_y, bound, disc_x, disc_y, disc_r, n_discs,
                circles, edges, n_shape_edges, loop_start, loop_stop, loop_closed, loop_bound, bounds,
                has_bounds, near_circles, near_loops, out,
            )
    return out


@jit(parallel=True, error_model="numpy")
def cast_body_rays_kernel(
    poses,
    body_rays,
    body_directions,
    max_range,
    discs,
    use_grid,
    grid_run,
    grid_member,
    grid_centers,
    grid_radii,
    grid_frame,
    grid_shape,
    grid_cell_start,
    grid_order,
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
    """First-hit ranges (N, K) of rays fixed on robot bodies.

    ``poses`` (N, 3) [x, y, theta]; ``body_rays`` (K, 3) [x, y, angle] in the body frame with
    ``body_directions`` (K, 2) = [cos(angle), sin(angle)]; ``max_range`` (K,). The world-frame
    rays are formed here, as in ``RangeRing.ray_poses``, so no (N, K) temporaries are needed.

    Other bodies: ``discs`` (N, M, 3) as in ``cast_rays_kernel``, or with ``use_grid`` those of a
    ``DiscGrid`` (``grid_*``: its arrays, ``grid_frame`` = [x0, y0, cell, r_max], ``grid_shape`` =
    [M, nx, ny]) of run ``grid_run[i]`` except robot ``grid_member[i]``.
    """
    n = poses.shape[0]
    k_rays = body_rays.shape[0]
    out = np.empty((n, k_rays))
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        near_circles = np.empty(circles.shape[0], dtype=np.int64)
        near_loops = np.empty(loop_start.shape[0], dtype=np.int64)
        ox = np.empty(k_rays)
        oy = np.empty(k_rays)
        ux = np.empty(k_rays)
        uy = np.empty(k_rays)
        capacity = grid_shape[0] if use_grid else discs.shape[1]
        disc_x = np.empty(capacity)
        disc_y = np.empty(capacity)
        disc_r = np.empty(capacity)
        for i in range(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK)):
            cos_theta = math.cos(poses[i, 2])
            sin_theta = math.sin(poses[i, 2])
            for k in range(k_rays):
                ox[k] = poses[i, 0] + cos_theta * body_rays[k, 0] - sin_theta * body_rays[k, 1]
                oy[k] = poses[i, 1] + sin_theta * body_rays[k, 0] + cos_theta * body_rays[k, 1]
                ux[k] = cos_theta * body_directions[k, 0] - sin_theta * body_directions[k, 1]
                uy[k] = sin_theta * body_directions[k, 0] + cos_theta * body_directions[k, 1]
            centre_x, centre_y, bound = _rays_bound(ox, oy, max_range)
            if use_grid:
                n_discs = gather_discs(
                    grid_run[i], grid_member[i], centre_x, centre_y, bound, grid_centers, grid_radii,
                    grid_frame[3], grid_shape[0], grid_frame[0], grid_frame[1], grid_frame[2], grid_shape[1],
                    grid_shape[2], grid_cell_start, grid_order, disc_x, disc_y, disc_r,
                )
            else:
                n_discs = _dense_discs(discs, i, centre_x, centre_y, bound, disc_x, disc_y, disc_r)
            _cast_robot(
                i, ox, oy, ux, uy, max_range, centre_x, centre_y, bound, disc_x, disc_y, disc_r,
                n_discs, circles, edges, n_shape_edges, loop_start, loop_stop, loop_closed,
                loop_bound, bounds, has_bounds, near_circles, near_loops, out,
            )
    return out


@jit(error_model="numpy")
def cast_body_rays_one(
    px,
    py,
    theta,
    body_rays,
    body_directions,
    max_range,
    min_range,
    circles,
    edges,
    n_shape_edges,
    loop_start,
    loop_stop,
    loop_closed,
    loop_bound,
    bounds,
    has_bounds,
    scratch,
    near_circles,
    near_loops,
    out,
):  # pragma: no cover - compiled
    """Readings of one robot's ring at ``(px, py, theta)`` (no other bodies) into ``out[0]`` (K,),
    clipped to ``[min_range, max_range]``: row ``i`` of ``cast_body_rays_kernel`` followed by the
    clip of ``RangeRing.measure``, the same operations, for loops that run robot by robot.

    Work arrays: ``scratch (5, K)``, ``near_circles (nc,)`` and ``near_loops (no,)`` int64,
    ``out (1, K)``.
    """
    ox, oy, ux, uy = scratch[0], scratch[1], scratch[2], scratch[3]
    none = scratch[4]
    centre_x, centre_y, bound = _body_rays_at(px, py, theta, body_rays, body_directions, max_range, scratch)
    _cast_robot(
        0, ox, oy, ux, uy, max_range, centre_x, centre_y, bound, none, none, none, 0, circles, edges,
        n_shape_edges, loop_start, loop_stop, loop_closed, loop_bound, bounds, has_bounds, near_circles,
        near_loops, out,
    )
    _clip_readings(out, min_range, max_range)


@jit(error_model="numpy")
def cast_body_rays_among_one(
    px, py, theta, body_rays, body_directions, max_range, min_range, circles, edges, n_shape_edges, loop_start,
    loop_stop, loop_closed, loop_bound, bounds, has_bounds, scratch, near_circles, near_loops, out,
    run, member, grid_centers, grid_radii, grid_frame, grid_shape, grid_cell_start, grid_order, discs,
):  # pragma: no cover - compiled
    """:func:`cast_body_rays_one` with the bodies of the other robots of its run too: those of a
    ``DiscGrid`` (its arrays as in ``cast_body_rays_kernel``) of run ``run`` except robot
    ``member``, the readings of ``cast_body_rays_kernel``'s row (then clipped). Work array
    ``discs (3, M)``."""
    ox, oy, ux, uy = scratch[0], scratch[1], scratch[2], scratch[3]
    centre_x, centre_y, bound = _body_rays_at(px, py, theta, body_rays, body_directions, max_range, scratch)
    n_discs = gather_discs(
        run, member, centre_x, centre_y, bound, grid_centers, grid_radii, grid_frame[3], grid_shape[0],
        grid_frame[0], grid_frame[1], grid_frame[2], grid_shape[1], grid_shape[2], grid_cell_start, grid_order,
        discs[0], discs[1], discs[2],
    )
    _cast_robot(
        0, ox, oy, ux, uy, max_range, centre_x, centre_y, bound, discs[0], discs[1], discs[2], n_discs, circles,
        edges, n_shape_edges, loop_start, loop_stop, loop_closed, loop_bound, bounds, has_bounds, near_circles,
        near_loops, out,
    )
    _clip_readings(out, min_range, max_range)


@jit(inline="always", error_model="numpy")
def _body_rays_at(px, py, theta, body_rays, body_directions, max_range, scratch):  # pragma: no cover - compiled
    """World-frame ray origins and directions of a body at ``(px, py, theta)`` into
    ``scratch[0:4]`` (as ``cast_body_rays_kernel`` forms them); their bounding circle."""
    cos_theta = math.cos(theta)
    sin_theta = math.sin(theta)
    for k in range(body_rays.shape[0]):
        scratch[0, k] = px + cos_theta * body_rays[k, 0] - sin_theta * body_rays[k, 1]
        scratch[1, k] = py + sin_theta * body_rays[k, 0] + cos_theta * body_rays[k, 1]
        scratch[2, k] = cos_theta * body_directions[k, 0] - sin_theta * body_directions[k, 1]
        scratch[3, k] = sin_theta * body_directions[k, 0] + cos_theta * body_directions[k, 1]
    return _rays_bound(scratch[0], scratch[1], max_range)


@jit(inline="always", error_model="numpy")
def _clip_readings(out, min_range, max_range):  # pragma: no cover - compiled
    """``out[0]`` clipped to ``[min_range, max_range]``, as ``RangeRing.measure`` clips."""
    for k in range(max_range.shape[0]):
        out[0, k] = min(max(out[0, k], min_range), max_range[k])


@jit(error_model="numpy")
def body_ray_poses_kernel(poses, body_rays):  # pragma: no cover - compiled
    """World-frame ``[x, y, angle]`` (N, K, 3) of rays ``body_rays`` (K, 3) fixed on bodies at
    ``poses`` (N, 3); the NumPy reference is ``RangeRing.ray_poses_reference``."""
    n = poses.shape[0]
    k_rays = body_rays.shape[0]
    out = np.empty((n, k_rays, 3))
    for i in range(n):
        cos_theta = math.cos(poses[i, 2])
        sin_theta = math.sin(poses[i, 2])
        for k in range(k_rays):
            out[i, k, 0] = poses[i, 0] + cos_theta * body_rays[k, 0] - sin_theta * body_rays[k, 1]
            out[i, k, 1] = poses[i, 1] + sin_theta * body_rays[k, 0] + cos_theta * body_rays[k, 1]
            out[i, k, 2] = poses[i, 2] + body_rays[k, 2]
    return out
