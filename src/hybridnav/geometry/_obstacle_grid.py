"""A uniform grid over a world's obstacles, for rings cast by many robots at once.

The world kernels' broad phase tests every obstacle's bounding circle against each robot's
sensor reach, so a cast costs time linear in the obstacles. :class:`ObstacleGrid` indexes the
bounding circles of the world's circles and edge loops once per world in a uniform grid (a cell
list: each obstacle in every cell its bounding square overlaps); a query with a robot's sensor
circle touches only the cells around it and returns exactly the obstacles whose bounding circles
the full scan would keep, in the same (increasing) order, so the narrow phase and its readings
are those of the full scan, bit for bit. :func:`candidates_reference` is that full scan in NumPy,
the reference of :meth:`ObstacleGrid.candidates` in the tests.

:func:`cast_body_rays_gridded_one` is the step-outer loop's ring cast (one robot, against the world
and the other robots' bodies of a :class:`~hybridnav.geometry.DiscGrid`): the cast of
``cast_body_rays_among_one`` with the obstacles taken from the grid, and the arena walls skipped
where the sensor circle lies inside the arena with room to spare (no ray can reach them).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav._numba import jit
from hybridnav.geometry._kernels import _body_rays_at, _cast_robot, _clip_readings
from hybridnav.geometry._neighbours import cell_of, gather_discs
from hybridnav.geometry._primitives import CULL_MARGIN

__all__ = ["ObstacleGrid", "candidates_reference", "cast_body_rays_gridded_one", "obstacle_query"]

#: Obstacles (circles and edge loops) from which the step-outer loop's ring queries the grid
#: (below, the full scan of the bounding circles is as cheap as the query).
GRID_FROM_OBSTACLES = 16

#: Metres of room (beyond the broad phase's margin) the sensor circle must keep from the arena
#: walls for their edges to be skipped: far above the rounding of the circle (~1e-15 m).
_WALL_ROOM = 1e-6

#: Relative slack (metres per metre of coordinate) by which an obstacle's bounding square grows
#: when it is put in the grid's cells: a query meeting it by rounding's margin still finds it.
_INSERT_SLACK = 1e-9


class ObstacleGrid:
    """Uniform grid over the bounding circles of a world's circles and edge loops.

    Parameters
    ----------
    circles : ndarray of shape (nc, 3)
        ``[cx, cy, r]`` (``World.circles``).
    loop_bound : ndarray of shape (no, 3)
        ``[cx, cy, R]`` around each edge loop (``World.loop_bound``).
    cell : float, optional
        Cell side (metres). Default: about one obstacle per cell over their extent, no smaller
        than the median obstacle diameter (so an obstacle lies in a few cells).

    Attributes
    ----------
    frame : ndarray of shape (3,)
        ``[x0, y0, cell]``: the lower-left corner of cell (0, 0) and the cell side.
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

    def __init__(self, circles: Any, loop_bound: Any, *, cell: float | None = None) -> None:
        bounds = np.concatenate([np.asarray(circles, dtype=float).reshape(-1, 3),
                                 np.asarray(loop_bound, dtype=float).reshape(-1, 3)])
        self.n_circles = int(np.shape(circles)[0])
        n = bounds.shape[0]
        if n == 0:
            lo, hi = np.zeros(2), np.zeros(2)
        else:
            lo = (bounds[:, :2] - bounds[:, 2:]).min(axis=0)
            hi = (bounds[:, :2] + bounds[:, 2:]).max(axis=0)
        width, height = hi - lo
        if cell is None:
            diameter = float(np.median(2.0 * bounds[:, 2])) if n else 1.0
            cell = max(math.sqrt(width * height / max(n, 1)), diameter, max(width, height) / max(4 * n, 1))
        cell = max(float(cell), 1e-9 * (1.0 + float(np.abs(np.concatenate([lo, hi])).max())))
        nx, ny = int(width // cell) + 1, int(height // cell) + 1
        # each obstacle in the cells its bounding square (grown by a slack over the rounding of
        # the cell indices) overlaps, clamped as cell_of clamps a query's corners
        grown = bounds[:, 2:] + _INSERT_SLACK * (1.0 + np.abs(bounds[:, :2]))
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
        self.frame = np.array([lo[0], lo[1], cell])
        self.shape = np.array([nx, ny], np.int64)

    @classmethod
    def of_world(cls, world: Any) -> ObstacleGrid:
        """The grid of a :class:`~hybridnav.geometry.World`'s circles and edge loops."""
        return cls(world.circles, world.loop_bound)

    def arrays(self) -> tuple[np.ndarray, ...]:
        """``(frame, shape, cell_start, items)``: the grid as the kernels take it."""
        return self.frame, self.shape, self.cell_start, self.items

    def candidates(self, centre: Any, reach: float, circles: Any, loop_bound: Any) -> np.ndarray:
        """The obstacle numbers whose bounding circles meet the circle (``centre``, ``reach``),
        increasing (as :func:`candidates_reference`); ``circles``, ``loop_bound``: the world's."""
        n = self.n_circles + np.shape(loop_bound)[0]
        seen = np.full(n, -1, np.int64)
        found = np.empty(n, np.int64)
        count = obstacle_query(float(centre[0]), float(centre[1]), float(reach), np.asarray(circles, dtype=float),
                               np.asarray(loop_bound, dtype=float), *self.arrays(), seen, found)
        return found[:count].copy()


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


@jit(error_model="numpy")
def obstacle_query(centre_x, centre_y, reach, circles, loop_bound, frame, shape, cell_start, items, seen,
                   found):  # pragma: no cover - compiled
    """The obstacle numbers (circles ``j < nc``, then loops ``nc + j``) whose bounding circles
    meet the circle (centre, reach), into ``found`` in increasing order; their count.

    ``seen (nc + no,)`` int64 is a work array of ``-1`` (left so); ``found (nc + no,)`` int64.
    """
    nc = circles.shape[0]
    x0 = frame[0]
    y0 = frame[1]
    cell = frame[2]
    nx = shape[0]
    ny = shape[1]
    lo_x = centre_x - reach
    lo_y = centre_y - reach
    hi_x = centre_x + reach
    hi_y = centre_y + reach
    if math.isfinite(lo_x) and math.isfinite(lo_y) and math.isfinite(hi_x) and math.isfinite(hi_y):
        ix0, iy0 = cell_of(lo_x, lo_y, x0, y0, cell, nx, ny)
        ix1, iy1 = cell_of(hi_x, hi_y, x0, y0, cell, nx, ny)
    else:  # every cell (the test below is the full scan's)
        ix0, iy0, ix1, iy1 = 0, 0, nx - 1, ny - 1
    count = 0
    for cy in range(iy0, iy1 + 1):
        for cx in range(ix0, ix1 + 1):
            c = cy * nx + cx
            for q in range(cell_start[c], cell_start[c + 1]):
                j = items[q]
                if seen[j] >= 0:
                    continue
                seen[j] = 0
                if j < nc:
                    dx = circles[j, 0] - centre_x
                    dy = circles[j, 1] - centre_y
                    limit = reach + circles[j, 2]
                else:
                    dx = loop_bound[j - nc, 0] - centre_x
                    dy = loop_bound[j - nc, 1] - centre_y
                    limit = reach + loop_bound[j - nc, 2]
                if dx * dx + dy * dy <= limit * limit:
                    found[count] = j
                    count += 1
    # the work array back to -1; the candidates in increasing order (an insertion sort: a few)
    for cy in range(iy0, iy1 + 1):
        for cx in range(ix0, ix1 + 1):
            c = cy * nx + cx
            for q in range(cell_start[c], cell_start[c + 1]):
                seen[items[q]] = -1
    for a in range(1, count):
        v = found[a]
        b = a - 1
        while b >= 0 and found[b] > v:
            found[b + 1] = found[b]
            b -= 1
        found[b + 1] = v
    return count


@jit(error_model="numpy")
def cast_body_rays_gridded_one(
    px, py, theta, body_rays, body_directions, max_range, min_range, circles, edges, n_shape_edges, loop_start,
    loop_stop, loop_closed, loop_bound, bounds, has_bounds, scratch, near_circles, near_loops, out,
    run, member, grid_centers, grid_radii, grid_frame, grid_shape, grid_cell_start, grid_order, discs,
    use_obstacle_grid, obstacle_frame, obstacle_shape, obstacle_cell_start, obstacle_items, seen, found,
    gathered_circles, gathered_bounds, gathered_spans, gathered_closed,
):  # pragma: no cover - compiled
    """``cast_body_rays_among_one``'s readings (the world and the other bodies of the ``DiscGrid``
    ``grid_*``, then clipped), with the world's obstacles those of the :class:`ObstacleGrid`
    ``obstacle_*`` (:meth:`ObstacleGrid.arrays`) that meet the rays' bounding circle (with
    ``use_obstacle_grid``; else all of them) and the arena walls only where that circle comes
    within reach of them.

    Work arrays: those of ``cast_body_rays_among_one``; ``seen`` (all ``-1``) and ``found``
    ``(nc + no,)`` int64; ``gathered_circles (nc, 3)``, ``gathered_bounds (no, 3)``,
    ``gathered_spans (2, no)`` int64 and ``gathered_closed (no,)`` bool: the candidates' rows.
    """
    ox, oy, ux, uy = scratch[0], scratch[1], scratch[2], scratch[3]
    centre_x, centre_y, bound = _body_rays_at(px, py, theta, body_rays, body_directions, max_range, scratch)
    n_discs = gather_discs(
        run, member, centre_x, centre_y, bound, grid_centers, grid_radii, grid_frame[3], grid_shape[0],
        grid_frame[0], grid_frame[1], grid_frame[2], grid_shape[1], grid_shape[2], grid_cell_start, grid_order,
        discs[0], discs[1], discs[2],
    )
    room = bound + CULL_MARGIN + _WALL_ROOM
    n_edges = edges.shape[0]
    if has_bounds and bounds[0] + room < centre_x < bounds[2] - room and bounds[1] + room < centre_y < bounds[3] - room:
        n_edges = n_shape_edges  # every ray stays inside the arena: no wall within its reach
    if not use_obstacle_grid:
        _cast_robot(
            0, ox, oy, ux, uy, max_range, centre_x, centre_y, bound, discs[0], discs[1], discs[2], n_discs, circles,
            edges[:n_edges], n_shape_edges, loop_start, loop_stop, loop_closed, loop_bound, bounds, has_bounds,
            near_circles, near_loops, out,
        )
    else:
        count = obstacle_query(centre_x, centre_y, bound, circles, loop_bound, obstacle_frame, obstacle_shape,
                               obstacle_cell_start, obstacle_items, seen, found)
        nc = circles.shape[0]
        n_circles = 0
        n_loops = 0
        for a in range(count):  # the candidates' rows, in the full scan's order
            j = found[a]
            if j < nc:
                for c in range(3):
                    gathered_circles[n_circles, c] = circles[j, c]
                n_circles += 1
            else:
                for c in range(3):
                    gathered_bounds[n_loops, c] = loop_bound[j - nc, c]
                gathered_spans[0, n_loops] = loop_start[j - nc]
                gathered_spans[1, n_loops] = loop_stop[j - nc]
                gathered_closed[n_loops] = loop_closed[j - nc]
                n_loops += 1
        _cast_robot(
            0, ox, oy, ux, uy, max_range, centre_x, centre_y, bound, discs[0], discs[1], discs[2], n_discs,
            gathered_circles[:n_circles], edges[:n_edges], n_shape_edges, gathered_spans[0, :n_loops],
            gathered_spans[1, :n_loops], gathered_closed[:n_loops], gathered_bounds[:n_loops], bounds, has_bounds,
            near_circles, near_loops, out,
        )
    _clip_readings(out, min_range, max_range)
