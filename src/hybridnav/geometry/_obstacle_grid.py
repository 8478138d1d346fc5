"""A uniform grid over a world's obstacles, for rings cast by many robots at once.

The world kernels' broad phase tests every obstacle's bounding circle against each robot's
sensor reach, so a cast costs time linear in the obstacles. :class:`ObstacleGrid` indexes the
bounding circles of the world's circles and edge loops once per world in a uniform grid (a cell
list), each obstacle in every cell its bounding square *grown by a reach* overlaps: the obstacles
listed in the one cell of a point are all those whose bounding circle may come within that
reach of it (:func:`obstacle_cell`), and testing them with the full scan's test keeps the very
obstacles the full scan keeps, in its order. :func:`candidates_reference` is that full scan in
NumPy, the reference of the grid's :meth:`ObstacleGrid.candidates` in the tests.

:func:`cast_body_rays_gridded_one` is the step-outer loop's ring cast (one robot, against the world
and the other robots' bodies of a :class:`~hybridnav.geometry.DiscGrid`): the readings of
``cast_body_rays_among_one``, bit for bit, from fewer operations: the obstacles tested are those
of the grid's cell, the arena walls only where the sensor circle comes within reach of them, and
the other bodies are taken from the disc grid's rows of cells, each tested against every ray at
once (the same formulas; a range is the least of the same hits, in any order).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav._numba import jit
from hybridnav.geometry._kernels import _body_rays_at, _clip_readings, _loop_parity
from hybridnav.geometry._neighbours import gather_disc_rows
from hybridnav.geometry._primitives import CULL_MARGIN, ray_circle_hit, ray_edge_hit

__all__ = ["ObstacleGrid", "candidates_reference", "cast_body_rays_gridded_one", "obstacle_cell", "ring_reach"]

#: Obstacles (circles and edge loops) from which the step-outer loop's ring finds them through the
#: grid (one cell's list) rather than a full scan of their bounding circles (measured, CPU per cast
#: among robots 0.4 m apart, 40 squares: 424-513 ns with the grid, 478-574 ns scanned); a few are
#: scanned as fast as the cell is found.
GRID_FROM_OBSTACLES = 4

#: Metres of room (beyond the broad phase's margin) the sensor circle must keep from the arena
#: walls for their edges to be skipped: far above the rounding of the circle (~1e-15 m).
_WALL_ROOM = 1e-6

#: Relative slack (metres per metre of coordinate) by which an obstacle's grown bounding square
#: grows again when it is put in the grid's cells: a point meeting it by rounding's margin still
#: finds it.
_INSERT_SLACK = 1e-9

#: Most cells of a grid (the cell side grows beyond it; a few MiB of ``cell_start``).
_MAX_CELLS = 1 << 20


class ObstacleGrid:
    """Uniform grid over the bounding circles of a world's circles and edge loops, grown by a reach.

    Parameters
    ----------
    circles : ndarray of shape (nc, 3)
        ``[cx, cy, r]`` (``World.circles``).
    loop_bound : ndarray of shape (no, 3)
        ``[cx, cy, R]`` around each edge loop (``World.loop_bound``).
    reach : float, optional
        The largest query reach the cells answer for (metres, >= 0): each obstacle is listed in
        every cell its bounding square grown by ``reach`` overlaps.
    cell : float, optional
        Cell side (metres). Default: half the median grown square's side (so an obstacle lies in
        a few cells), no finer than about 16 cells per obstacle over their extent, and never more
        than :data:`_MAX_CELLS` cells.

    Attributes
    ----------
    frame : ndarray of shape (6,)
        ``[x0, y0, cell, reach, x1, y1]``: the lower-left corner of cell (0, 0), the cell side, the
        reach and the upper-right corner of the grown squares' extent (a point beyond
        ``[x0, x1] x [y0, y1]`` is beyond reach of every obstacle).
    shape : ndarray of shape (2,), int64
        ``[nx, ny]`` cells along x and y.
    cell_start : ndarray of shape (nx * ny + 1,), int64
        The obstacles of cell ``iy * nx + ix`` are ``items[cell_start[c]:cell_start[c + 1]]``.
    items : ndarray of shape (entries,), int64
        Obstacle numbers: ``j < nc`` the circle ``j``, else the loop ``j - nc``; increasing
        within a cell.
    n_circles : int
    """

    __slots__ = ("frame", "shape", "cell_start", "items", "n_circles")

    def __init__(self, circles: Any, loop_bound: Any, *, reach: float = 0.0, cell: float | None = None) -> None:
        bounds = np.concatenate([np.asarray(circles, dtype=float).reshape(-1, 3),
                                 np.asarray(loop_bound, dtype=float).reshape(-1, 3)])
        self.n_circles = int(np.shape(circles)[0])
        reach = float(reach)
        if not (math.isfinite(reach) and reach >= 0.0):
            raise ValueError(f"reach must be finite and >= 0, got {reach}")
        n = bounds.shape[0]
        # each obstacle in the cells its bounding square grown by the reach (and a slack over the
        # rounding of the cell indices) overlaps
        grown = bounds[:, 2:] + reach
        grown = grown + _INSERT_SLACK * (1.0 + np.abs(bounds[:, :2]) + grown)
        if n == 0:
            lo, hi = np.zeros(2), np.zeros(2)
        else:
            lo = (bounds[:, :2] - grown).min(axis=0)
            hi = (bounds[:, :2] + grown).max(axis=0)
        width, height = hi - lo
        if cell is None:
            side = float(np.median(2.0 * grown)) if n else 1.0
            cell = max(0.5 * side, math.sqrt(width * height / (16.0 * max(n, 1))))
        cell = max(float(cell), math.sqrt(width * height / _MAX_CELLS), max(width, height) / _MAX_CELLS,
                   1e-9 * (1.0 + float(np.abs(np.concatenate([lo, hi])).max())))
        nx, ny = int(width // cell) + 1, int(height // cell) + 1
        top = [nx - 1, ny - 1]
        first = np.clip(np.floor((bounds[:, :2] - grown - lo) / cell), 0, top).astype(np.int64)
        last = np.clip(np.floor((bounds[:, :2] + grown - lo) / cell), 0, top).astype(np.int64)
        keys, owners = [], []
        for j in range(n):
            ix, iy = np.meshgrid(np.arange(first[j, 0], last[j, 0] + 1), np.arange(first[j, 1], last[j, 1] + 1))
            keys.append((iy * nx + ix).ravel())
            owners.append(np.full(ix.size, j, np.int64))
        key = np.concatenate(keys) if keys else np.zeros(0, np.int64)
        owner = np.concatenate(owners) if owners else np.zeros(0, np.int64)
        order = np.lexsort((owner, key))  # by cell, then obstacle number
        self.items = np.ascontiguousarray(owner[order])
        self.cell_start = np.zeros(nx * ny + 1, np.int64)
        np.cumsum(np.bincount(key, minlength=nx * ny), out=self.cell_start[1:])
        self.frame = np.array([lo[0], lo[1], cell, reach, hi[0], hi[1]])
        self.shape = np.array([nx, ny], np.int64)

    @classmethod
    def of_world(cls, world: Any, reach: float = 0.0) -> ObstacleGrid:
        """The grid of a :class:`~hybridnav.geometry.World`'s circles and edge loops."""
        return cls(world.circles, world.loop_bound, reach=reach)

    def arrays(self) -> tuple[np.ndarray, ...]:
        """``(frame, shape, cell_start, items)``: the grid as the kernels take it."""
        return self.frame, self.shape, self.cell_start, self.items

    def candidates(self, centre: Any, reach: float, circles: Any, loop_bound: Any) -> np.ndarray:
        """The obstacles (circles, then loops, as numbered in :attr:`items`) whose bounding circle
        meets the circle (``centre``, ``reach``), found through the grid (those
        :func:`candidates_reference` keeps); ``circles``, ``loop_bound``: the world's."""
        circles = np.asarray(circles, dtype=float).reshape(-1, 3)
        loop_bound = np.asarray(loop_bound, dtype=float).reshape(-1, 3)
        near_circles = np.empty(circles.shape[0], np.int64)
        near_loops = np.empty(loop_bound.shape[0], np.int64)
        n_circles, n_loops = near_obstacles(float(centre[0]), float(centre[1]), float(reach), circles, loop_bound,
                                            True, *self.arrays(), near_circles, near_loops)
        return np.concatenate([near_circles[:n_circles], circles.shape[0] + near_loops[:n_loops]])


def candidates_reference(centre: Any, reach: float, circles: Any, loop_bound: Any) -> np.ndarray:
    """The full scan of :meth:`ObstacleGrid.candidates` in NumPy: every obstacle (circles, then
    loops) whose bounding circle meets the circle (``centre``, ``reach``), the world kernels'
    broad-phase test."""
    bounds = np.concatenate([np.asarray(circles, dtype=float).reshape(-1, 3),
                             np.asarray(loop_bound, dtype=float).reshape(-1, 3)])
    dx = bounds[:, 0] - centre[0]
    dy = bounds[:, 1] - centre[1]
    limit = reach + bounds[:, 2]
    return np.flatnonzero(dx * dx + dy * dy <= limit * limit)


def ring_reach(body_rays: Any, max_range: Any) -> float:
    """An upper bound on the reach of a ring's bounding circle at any pose (the kernels'
    ``_rays_bound`` at heading 0, with a margin over the rounding of other headings): the reach an
    :class:`ObstacleGrid` needs to answer the ring's queries from one cell.

    Parameters
    ----------
    body_rays : array_like of shape (K, 3)
        ``[x, y, angle]`` of each ray in the body frame.
    max_range : array_like of shape (K,)
    """
    origins = np.asarray(body_rays, dtype=float).reshape(-1, 3)[:, :2]
    if origins.shape[0] == 0:
        return 0.0
    spread = np.hypot(*(origins - origins.mean(axis=0)).T)
    reach = float((spread + np.asarray(max_range, dtype=float)).max()) + CULL_MARGIN
    return reach * (1.0 + 1e-9) + 1e-12


@jit(inline="always", error_model="numpy")
def obstacle_cell(centre_x, centre_y, reach, frame, shape):  # pragma: no cover - compiled
    """The cell of an :class:`ObstacleGrid` (``frame``, ``shape``) listing every obstacle whose
    bounding circle may meet the circle (centre, reach): ``-1`` where none can (the centre beyond
    the grid), ``-2`` where the grid cannot tell (a reach beyond the grid's, a non-finite centre)."""
    if not (reach <= frame[3] and math.isfinite(centre_x) and math.isfinite(centre_y)):
        return -2
    if not (frame[0] <= centre_x <= frame[4] and frame[1] <= centre_y <= frame[5]):
        return -1
    nx = shape[0]
    ix = min(max(int(math.floor((centre_x - frame[0]) / frame[2])), 0), nx - 1)  # (clamped as the squares' cells)
    iy = min(max(int(math.floor((centre_y - frame[1]) / frame[2])), 0), shape[1] - 1)
    return iy * nx + ix


@jit(inline="always", error_model="numpy")
def near_obstacles(centre_x, centre_y, reach, circles, loop_bound, use_grid, frame, shape, cell_start, items,
                   near_circles, near_loops):  # pragma: no cover - compiled
    """Into ``near_circles``, ``near_loops`` (in increasing order), the circles and edge loops whose
    bounding circle meets the circle (centre, reach), with the world kernels' broad-phase test:
    those of the :class:`ObstacleGrid`'s cell (``use_grid``) where it can tell, else of a full
    scan; returns their counts."""
    n_near_circles = 0
    n_near_loops = 0
    nc = circles.shape[0]
    c = obstacle_cell(centre_x, centre_y, reach, frame, shape) if use_grid else -2
    if c == -1:
        return 0, 0
    if c >= 0:
        for q in range(cell_start[c], cell_start[c + 1]):
            j = items[q]
            if j < nc:
                dx = circles[j, 0] - centre_x
                dy = circles[j, 1] - centre_y
                limit = reach + circles[j, 2]
                if dx * dx + dy * dy <= limit * limit:
                    near_circles[n_near_circles] = j
                    n_near_circles += 1
            else:
                dx = loop_bound[j - nc, 0] - centre_x
                dy = loop_bound[j - nc, 1] - centre_y
                limit = reach + loop_bound[j - nc, 2]
                if dx * dx + dy * dy <= limit * limit:
                    near_loops[n_near_loops] = j - nc
                    n_near_loops += 1
        return n_near_circles, n_near_loops
    for j in range(nc):
        dx = circles[j, 0] - centre_x
        dy = circles[j, 1] - centre_y
        limit = reach + circles[j, 2]
        if dx * dx + dy * dy <= limit * limit:
            near_circles[n_near_circles] = j
            n_near_circles += 1
    for j in range(loop_bound.shape[0]):
        dx = loop_bound[j, 0] - centre_x
        dy = loop_bound[j, 1] - centre_y
        limit = reach + loop_bound[j, 2]
        if dx * dx + dy * dy <= limit * limit:
            near_loops[n_near_loops] = j
            n_near_loops += 1
    return n_near_circles, n_near_loops


@jit(inline="always", error_model="numpy")
def rays_to_disc(ox, oy, ux, uy, best, disc_x, disc_y, r):  # pragma: no cover - compiled
    """Each ray's range ``best (K,)`` lowered to its hit of the disc (centre, r): the operations of
    ``ray_circle_hit`` for every ray at once (a loop the compiler turns into vector operations)."""
    rr = r * r
    for k in range(ox.shape[0]):
        fx = ox[k] - disc_x
        fy = oy[k] - disc_y
        b = fx * ux[k] + fy * uy[k]
        c = fx * fx + fy * fy - rr
        discriminant = b * b - c
        hit = math.inf
        if c <= 0.0:
            hit = 0.0
        elif not (b >= 0.0 or discriminant < 0.0):
            hit = c / (-b + math.sqrt(discriminant))
        best[k] = min(best[k], hit)


@jit(inline="always", error_model="numpy")  # inlined: the call's arguments cost a fifth of a cast
def cast_body_rays_gridded_one(
    px, py, theta, body_rays, body_directions, max_range, min_range, circles, edges, n_shape_edges, loop_start,
    loop_stop, loop_closed, loop_bound, bounds, has_bounds, scratch, near_circles, near_loops, out, run, member, near,
    discs,
):  # pragma: no cover - compiled
    """``cast_body_rays_among_one``'s readings into ``out[0]`` (K,) (the world and the other bodies
    of run ``run`` except robot ``member``, then clipped), bit for bit, from fewer operations.

    ``near``: ``(centers, radii, frame, shape, cell_start, order, sorted_centers, use_obstacle_grid,
    obstacle_frame, obstacle_shape, obstacle_cell_start, obstacle_items)``: the arrays of a
    :class:`~hybridnav.geometry.DiscGrid` as ``cast_body_rays_among_one`` takes them, its
    :attr:`~hybridnav.geometry.DiscGrid.sorted_centers`, then an :class:`ObstacleGrid`'s
    (:meth:`ObstacleGrid.arrays`) and whether to use it. The obstacles tested are those of the
    obstacle grid's cell (with ``use_obstacle_grid``; else all), the arena walls only where the
    rays' bounding circle comes within reach of them, the bodies those ``gather_discs`` keeps,
    through the rows of the disc grid's cells
    (:func:`~hybridnav.geometry._neighbours.gather_disc_rows`), each met by every ray at once
    (:func:`rays_to_disc`).

    Work arrays: ``scratch (5, K)``, ``near_circles (nc,)`` and ``near_loops (no,)`` int64,
    ``out (1, K)``, ``discs (3, M)``. The ranges are the least of the same hits as
    ``_cast_robot``'s, which does not depend on their order (no hit is NaN where the ranges start
    finite, none of a disc is -0.0), and the edge loops see the same ranges after the circles and
    discs."""
    grid_radii, grid_frame, grid_shape = near[1], near[2], near[3]
    ox, oy, ux, uy, best = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    centre_x, centre_y, reach = _body_rays_at(px, py, theta, body_rays, body_directions, max_range, scratch)
    k_rays = ox.shape[0]
    if k_rays == 0:
        return
    for k in range(k_rays):
        best[k] = max_range[k]
        if has_bounds and not (bounds[0] <= ox[k] <= bounds[2] and bounds[1] <= oy[k] <= bounds[3]):
            best[k] = 0.0
    n_discs = gather_disc_rows(run, member, centre_x, centre_y, reach, near[6], grid_radii, grid_frame[3],
                               grid_shape[0], grid_frame[0], grid_frame[1], grid_frame[2], grid_shape[1],
                               grid_shape[2], near[4], near[5], discs[0], discs[1], discs[2])
    for d in range(n_discs):
        rays_to_disc(ox, oy, ux, uy, best, discs[0, d], discs[1, d], discs[2, d])
    n_near_circles, n_near_loops = near_obstacles(centre_x, centre_y, reach, circles, loop_bound, near[7], near[8],
                                                  near[9], near[10], near[11], near_circles, near_loops)
    room = reach + CULL_MARGIN + _WALL_ROOM
    first_wall = edges.shape[0]  # the walls (the edges from n_shape_edges on) only within reach
    if not (has_bounds and bounds[0] + room < centre_x < bounds[2] - room
            and bounds[1] + room < centre_y < bounds[3] - room):
        first_wall = n_shape_edges
    if n_near_circles == 0 and n_near_loops == 0 and first_wall == edges.shape[0]:
        for k in range(k_rays):
            out[0, k] = min(max(best[k], min_range), max_range[k])
        return
    for k in range(k_rays):  # the narrow phase of _cast_robot after its discs, ray by ray
        x = ox[k]
        y = oy[k]
        u = ux[k]
        v = uy[k]
        ray = best[k]
        for q in range(n_near_circles):
            if ray == 0.0:
                break
            j = near_circles[q]
            ray = min(ray, ray_circle_hit(x, y, u, v, circles[j, 0], circles[j, 1], circles[j, 2]))
        for q in range(n_near_loops):
            if ray == 0.0:
                break
            j = near_loops[q]
            # this ray's own cull: its segment o -> o + ray u against the bounding circle
            cx = loop_bound[j, 0] - x
            cy = loop_bound[j, 1] - y
            along = min(max(cx * u + cy * v, 0.0), ray)
            gap_x = cx - along * u
            gap_y = cy - along * v
            limit = loop_bound[j, 2] + CULL_MARGIN
            if gap_x * gap_x + gap_y * gap_y > limit * limit:
                continue
            if loop_closed[j] and cx * cx + cy * cy <= limit * limit:
                if _loop_parity(x, y, edges, loop_start[j], loop_stop[j]):
                    ray = 0.0
                    break
            for e in range(loop_start[j], loop_stop[j]):
                ray = min(ray, ray_edge_hit(x, y, u, v, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]))
        for e in range(first_wall, edges.shape[0]):
            if ray == 0.0:
                break
            ray = min(ray, ray_edge_hit(x, y, u, v, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]))
        out[0, k] = ray
    _clip_readings(out, min_range, max_range)
