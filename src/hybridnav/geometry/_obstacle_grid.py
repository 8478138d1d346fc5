"""A uniform grid over a world's obstacles, for rings cast by many robots at once.

The world kernels' broad phase tests every obstacle's bounding circle against each robot's
sensor reach, so a cast costs time linear in the obstacles. :class:`ObstacleGrid` indexes the
bounding circles of the world's circles and edge loops once per world in a uniform grid (a cell
list: each obstacle in every cell its bounding square overlaps); a query with a robot's sensor
circle touches only the cells around it and tells, with the full scan's test, whether any
obstacle can be within reach. :func:`candidates_reference` is that full scan in NumPy, the
reference of :func:`obstacles_near` in the tests.

:func:`cast_body_rays_gridded_one` is the step-outer loop's ring cast (one robot, against the world
and the other robots' bodies of a :class:`~hybridnav.geometry.DiscGrid`): the cast of
``cast_body_rays_among_one``, bit for bit, with the world's obstacles left out where the grid
finds none within reach, and the arena walls where the sensor circle lies inside the arena with
room to spare (no ray can reach them).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav._numba import jit
from hybridnav.geometry._kernels import _body_rays_at, _cast_robot, _clip_readings
from hybridnav.geometry._neighbours import cell_of, gather_discs
from hybridnav.geometry._primitives import CULL_MARGIN

__all__ = ["ObstacleGrid", "candidates_reference", "cast_body_rays_gridded_one", "obstacles_near"]

#: Obstacles (circles and edge loops) from which the step-outer loop's ring queries the grid:
#: below, the full scan of their bounding circles costs no more than the query (measured, CPU per
#: robot's cast among robots 0.4 m apart, walls skipped: 40 squares 814 ns scanned, 943 ns with
#: the grid; 120 squares 1517 ns scanned, 1407 ns with the grid).
GRID_FROM_OBSTACLES = 80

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

    def any_near(self, centre: Any, reach: float, circles: Any, loop_bound: Any) -> bool:
        """Whether an obstacle's bounding circle meets the circle (``centre``, ``reach``) (as
        :func:`candidates_reference` keeps one); ``circles``, ``loop_bound``: the world's."""
        return bool(obstacles_near(float(centre[0]), float(centre[1]), float(reach), np.asarray(circles, dtype=float),
                                   np.asarray(loop_bound, dtype=float), *self.arrays()))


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
def obstacles_near(centre_x, centre_y, reach, circles, loop_bound, frame, shape, cell_start,
                   items):  # pragma: no cover - compiled
    """Whether some obstacle's bounding circle meets the circle (centre, reach): whether the
    full scan (:func:`candidates_reference`) keeps any, with its test, through the grid's cells."""
    nc = circles.shape[0]
    lo_x = centre_x - reach
    lo_y = centre_y - reach
    hi_x = centre_x + reach
    hi_y = centre_y + reach
    nx = shape[0]
    ny = shape[1]
    if math.isfinite(lo_x) and math.isfinite(lo_y) and math.isfinite(hi_x) and math.isfinite(hi_y):
        ix0, iy0 = cell_of(lo_x, lo_y, frame[0], frame[1], frame[2], nx, ny)
        ix1, iy1 = cell_of(hi_x, hi_y, frame[0], frame[1], frame[2], nx, ny)
    else:  # every cell (the test below is the full scan's)
        ix0, iy0, ix1, iy1 = 0, 0, nx - 1, ny - 1
    for cy in range(iy0, iy1 + 1):
        for cx in range(ix0, ix1 + 1):
            c = cy * nx + cx
            for q in range(cell_start[c], cell_start[c + 1]):
                j = items[q]
                if j < nc:
                    dx = circles[j, 0] - centre_x
                    dy = circles[j, 1] - centre_y
                    limit = reach + circles[j, 2]
                else:
                    dx = loop_bound[j - nc, 0] - centre_x
                    dy = loop_bound[j - nc, 1] - centre_y
                    limit = reach + loop_bound[j - nc, 2]
                if dx * dx + dy * dy <= limit * limit:
                    return True
    return False


@jit(error_model="numpy")
def cast_body_rays_gridded_one(
    px, py, theta, body_rays, body_directions, max_range, min_range, circles, edges, n_shape_edges, loop_start,
    loop_stop, loop_closed, loop_bound, bounds, has_bounds, scratch, near_circles, near_loops, out,
    run, member, grid_centers, grid_radii, grid_frame, grid_shape, grid_cell_start, grid_order, discs,
    use_obstacle_grid, obstacle_frame, obstacle_shape, obstacle_cell_start, obstacle_items,
):  # pragma: no cover - compiled
    """``cast_body_rays_among_one``'s readings (the world and the other bodies of the ``DiscGrid``
    ``grid_*``, then clipped), the same operations on the obstacles that can matter: none where
    the :class:`ObstacleGrid` ``obstacle_*`` (:meth:`ObstacleGrid.arrays`, with
    ``use_obstacle_grid``) finds no obstacle meeting the rays' bounding circle (the full scan's
    broad phase would keep none), and the arena walls only where that circle comes within reach
    of them. Work arrays: those of ``cast_body_rays_among_one``."""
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
    n_circles = circles.shape[0]
    n_loops = loop_start.shape[0]
    if use_obstacle_grid and not obstacles_near(centre_x, centre_y, bound, circles, loop_bound, obstacle_frame,
                                                obstacle_shape, obstacle_cell_start, obstacle_items):
        n_circles = 0
        n_loops = 0
    _cast_robot(
        0, ox, oy, ux, uy, max_range, centre_x, centre_y, bound, discs[0], discs[1], discs[2], n_discs,
        circles[:n_circles], edges[:n_edges], n_shape_edges, loop_start[:n_loops], loop_stop[:n_loops],
        loop_closed[:n_loops], loop_bound[:n_loops], bounds, has_bounds, near_circles, near_loops, out,
    )
    _clip_readings(out, min_range, max_range)
