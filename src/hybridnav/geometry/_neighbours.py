"""A uniform-grid (cell-list) neighbour index over robot bodies, for robots that see each other.

Robots of one run are discs; a query touches only the discs in nearby cells, so building the index
and querying it cost memory and time linear in the number of robots (the dense
``pairwise_disc_clearance`` builds ``(R, M, M)`` arrays). The results are those of the dense NumPy
functions, which are the references of these kernels: the same formulas in the same order, ties
to the lower robot index.

- :meth:`DiscGrid.nearest`: each robot's clearance to the nearest other body of its run, at the
  indexed centres (= :func:`pairwise_disc_clearance`) or over straight-line motion from them to
  given ends (= :func:`swept_pairwise_disc_clearance`);
- :meth:`DiscGrid.seen_by`: other robots' bodies for :meth:`World.cast_body_rays` (and so
  ``RangeRing.measure(..., discs=...)``): each robot's rays are cast only against the discs in
  cells within its sensor reach, with the same readings as the dense ``(N, M, 3)`` discs.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav._numba import jit, prange
from hybridnav.geometry._threads import ThreadAware

__all__ = ["DiscGrid", "RobotDiscs", "nearest_disc_one"]

#: Relative slack of the ring search's stopping bound (the bound is rounded; results are exact).
_BOUND_SLACK = 1e-9


@dataclass(frozen=True, slots=True, eq=False)
class RobotDiscs:
    """The bodies of every other robot of its run, as seen by each of N robots (via a grid).

    Pass it as ``discs`` to :meth:`World.cast_body_rays` or ``RangeRing.measure``; it stands for
    the dense ``(N, M, 3)`` array whose row i holds the discs of run ``run[i]`` with robot
    ``member[i]``'s own body left out.

    Attributes
    ----------
    grid : DiscGrid
    run : ndarray of shape (N,), int64
        Run of each looking robot.
    member : ndarray of shape (N,), int64
        Its own index among the M robots of that run (not seen by itself).
    """

    grid: DiscGrid
    run: np.ndarray
    member: np.ndarray


_kernels = ThreadAware(sys.modules[__name__])  # this module's parallel kernels, serial on small batches


class DiscGrid:
    """Uniform grid over the body discs of M robots in each of R independent runs.

    Parameters
    ----------
    centers : array_like of shape (R, M, 2)
        Body centres.
    radii : float or array_like of shape (M,)
        Body radii (>= 0).
    cell : float, optional
        Cell side (metres). Default: about one robot per cell, and no smaller than a body
        diameter; never more cells per run than about 3 M.

    Attributes
    ----------
    runs, m : int
        R and M.
    centers : ndarray of shape (R * M, 2)
        Flat centres, row ``run * M + robot``.
    radii : ndarray of shape (M,)
    cell : float
    origin : ndarray of shape (2,)
        Lower-left corner of cell (0, 0).
    shape : (int, int)
        Cells along x and y.
    cell_start : ndarray of shape (R * nx * ny + 1,), int64
        Discs of cell ``c`` of run ``r`` are ``order[cell_start[k]:cell_start[k + 1]]`` with
        ``k = r * nx * ny + iy * nx + ix``.
    order : ndarray of shape (R * M,), int64
        Flat disc rows sorted by cell.
    sorted_centers : ndarray of shape (R * M, 2)
        ``centers[order]``: the discs of a row of cells one after the other.
    """

    __slots__ = ("runs", "m", "centers", "radii", "cell", "origin", "shape", "cell_start", "order", "sorted_centers")

    def __init__(self, centers: Any, radii: Any, *, cell: float | None = None) -> None:
        c = np.asarray(centers, dtype=np.float64)
        if c.ndim != 3 or c.shape[-1] != 2:
            raise ValueError(f"centers must have shape (R, M, 2), got shape {c.shape}")
        runs, m = c.shape[:2]
        try:
            r = np.array(np.broadcast_to(np.asarray(radii, dtype=np.float64), (m,)))
        except ValueError:
            raise ValueError(
                f"radii must be a scalar or have shape ({m},), got shape {np.shape(radii)}"
            ) from None
        flat = np.array(c.reshape(-1, 2))  # an own writeable copy: one kernel signature
        xmin, ymin, xmax, ymax = _finite_bounds_kernel(flat)
        width, height = xmax - xmin, ymax - ymin
        r_max = float(r.max()) if m else 0.0
        if cell is None:
            cell = max(2.0 * r_max, math.sqrt(width * height / max(m, 1)), max(width, height) / max(m, 1))
        cell = max(float(cell), 1e-9 * (1.0 + max(abs(xmin), abs(ymin), abs(xmax), abs(ymax))))
        nx = int(width // cell) + 1
        ny = int(height // cell) + 1
        self.runs, self.m = runs, m
        self.centers, self.radii, self.cell = flat, r, cell
        self.origin = np.array([xmin, ymin])
        self.shape = (nx, ny)
        self.cell_start, self.order = _cell_list_kernel(flat, m, xmin, ymin, cell, nx, ny, runs * nx * ny)
        self.sorted_centers = np.take(flat, self.order, axis=0)  # (a fraction of flat[order]'s time)

    def _arrays(self) -> tuple[Any, ...]:
        nx, ny = self.shape
        return (self.centers, self.radii, self.m, self.origin[0], self.origin[1], self.cell, nx, ny,
                self.cell_start, self.order)

    def nearest(self, ends: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Each robot's clearance to the nearest other body of its run.

        Parameters
        ----------
        ends : array_like of shape (R, M, 2), optional
            Centres at the end of a step of straight-line motion from the indexed centres; the
            clearance is then the minimum over the step, as
            :func:`swept_pairwise_disc_clearance` computes it.

        Returns
        -------
        clearance : ndarray of shape (R, M)
            min over j != i of the gap ``|c_i - c_j| - r_i - r_j`` (negative when bodies overlap);
            +inf when M = 1. Equal to :func:`pairwise_disc_clearance` (static) or
            :func:`swept_pairwise_disc_clearance` (with ``ends``).
        other : ndarray of shape (R, M), int64
            The robot j that gives it (the lowest index among ties); -1 when M = 1.
        """
        if ends is None:
            finish = self.centers
            reach = 0.0
        else:
            e = np.asarray(ends, dtype=np.float64)
            if e.shape != (self.runs, self.m, 2):
                raise ValueError(f"ends must have shape {(self.runs, self.m, 2)}, got shape {e.shape}")
            finish = np.array(e.reshape(-1, 2))
            moved = np.hypot(*(finish - self.centers).T)
            moved = moved[np.isfinite(moved)]
            reach = float(moved.max()) if moved.size else 0.0
        clearance, other = _kernels.nearest_disc_kernel(finish, 2.0 * reach, *self._arrays())
        return clearance.reshape(self.runs, self.m), other.reshape(self.runs, self.m)

    def seen_by(self, run: Any, member: Any) -> RobotDiscs:
        """The other bodies of their runs as seen by robots ``member`` of runs ``run`` (both (N,))."""
        rows = np.array(run, dtype=np.int64)
        own = np.array(member, dtype=np.int64)
        if rows.shape != own.shape or rows.ndim != 1:
            raise ValueError(f"run and member must have the same shape (N,), got {rows.shape} and {own.shape}")
        if rows.size and (rows.min() < 0 or rows.max() >= self.runs or own.min() < 0 or own.max() >= self.m):
            raise ValueError(f"run must lie in [0, {self.runs}) and member in [0, {self.m})")
        return RobotDiscs(self, rows, own)


@jit(error_model="numpy")
def _finite_bounds_kernel(points):  # pragma: no cover - compiled
    """(xmin, ymin, xmax, ymax) of the finite rows of points (N, 2); zeros if there are none."""
    xmin = ymin = math.inf
    xmax = ymax = -math.inf
    for d in range(points.shape[0]):
        x = points[d, 0]
        y = points[d, 1]
        if math.isfinite(x) and math.isfinite(y):
            xmin = min(xmin, x)
            ymin = min(ymin, y)
            xmax = max(xmax, x)
            ymax = max(ymax, y)
    if xmin > xmax:
        return 0.0, 0.0, 0.0, 0.0
    return xmin, ymin, xmax, ymax


@jit(error_model="numpy")
def _cell_list_kernel(points, m, x0, y0, cell, nx, ny, n_cells):  # pragma: no cover - compiled
    """Counting sort of the flat disc rows (N,) by cell key ``run * nx * ny + iy * nx + ix``.

    Returns ``cell_start (n_cells + 1,)`` and ``order (N,)`` (rows of a cell in increasing order).
    """
    n = points.shape[0]
    keys = np.empty(n, dtype=np.int64)
    cell_start = np.zeros(n_cells + 1, dtype=np.int64)
    for d in range(n):
        ix, iy = cell_of(points[d, 0], points[d, 1], x0, y0, cell, nx, ny)
        keys[d] = (d // m) * nx * ny + iy * nx + ix
        cell_start[keys[d] + 1] += 1
    for k in range(n_cells):
        cell_start[k + 1] += cell_start[k]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for d in range(n):
        order[fill[keys[d]]] = d
        fill[keys[d]] += 1
    return cell_start, order


@jit(inline="always", error_model="numpy")
def cell_of(px, py, x0, y0, cell, nx, ny):  # pragma: no cover - compiled
    """Grid cell (ix, iy) of a point, clamped to the grid; non-finite points go to cell (0, 0)."""
    if not (math.isfinite(px) and math.isfinite(py)):
        return 0, 0
    ix = min(max(int(math.floor((px - x0) / cell)), 0), nx - 1)
    iy = min(max(int(math.floor((py - y0) / cell)), 0), ny - 1)
    return ix, iy


@jit(inline="always", error_model="numpy")
def _nearest_in_cell(d, i, run, cell_key, best, who, ends, starts, radii, m, cell_start, order):  # pragma: no cover - compiled
    """Fold the discs of one cell into robot row d's nearest (best gap, who)."""
    for q in range(cell_start[cell_key], cell_start[cell_key + 1]):
        e = order[q]
        j = e - run * m
        if j == i:
            continue
        # the formulas of swept_pairwise_disc_clearance, in its order
        d0x = starts[d, 0] - starts[e, 0]
        d0y = starts[d, 1] - starts[e, 1]
        mx = (ends[d, 0] - ends[e, 0]) - d0x
        my = (ends[d, 1] - ends[e, 1]) - d0y
        speed2 = mx * mx + my * my
        s = 0.0
        if speed2 > 0.0:
            s = -(d0x * mx + d0y * my) / speed2
        s = min(max(s, 0.0), 1.0)
        qx = d0x + s * mx
        qy = d0y + s * my
        gap = math.sqrt(qx * qx + qy * qy) - radii[i] - radii[j]
        if gap < best or (gap == best and j < who):
            best = gap
            who = j
    return best, who


@jit(error_model="numpy")  # (a call, not inlined: the loops calling it stay small enough to optimise)
def nearest_disc_one(
    d, starts, ends, indexed, travel, radii, r_max, m, x0, y0, cell, nx, ny, cell_start, order
):  # pragma: no cover - compiled
    """Nearest other disc of flat row ``d`` over the straight step starts -> ends (ring search).

    The grid (``x0 .. order``, see :class:`DiscGrid`; ``r_max`` its largest radius) indexes
    ``indexed``: the ``starts`` or the ``ends`` (both ``(R * M, 2)``). Rings of cells around
    robot d's cell are searched outward until no disc further out can be nearer: a disc in ring k
    is at least (k - 1) cells away at the indexed end of the step and the pair closes in by at most
    ``travel`` (twice the largest step) over it. Returns ``(gap, j)`` as :meth:`DiscGrid.nearest`:
    the same for either end indexed (the formulas do not depend on the cells visited).
    """
    run = d // m
    i = d - run * m
    base = run * nx * ny
    ix, iy = cell_of(indexed[d, 0], indexed[d, 1], x0, y0, cell, nx, ny)
    last_ring = max(max(ix, nx - 1 - ix), max(iy, ny - 1 - iy))
    slack = travel + radii[i] + r_max
    slack += _BOUND_SLACK * (1.0 + abs(slack) + cell * last_ring)
    best = math.inf
    who = -1
    for k in range(last_ring + 1):
        if k >= 1 and (k - 1) * cell - slack > best:
            break
        for cy in range(max(iy - k, 0), min(iy + k, ny - 1) + 1):
            if cy == iy - k or cy == iy + k:  # top and bottom rows of the ring: every cell
                for cx in range(max(ix - k, 0), min(ix + k, nx - 1) + 1):
                    best, who = _nearest_in_cell(d, i, run, base + cy * nx + cx, best, who, ends,
                                                 starts, radii, m, cell_start, order)
            else:  # the other rows: the ring's left and right cells
                if ix - k >= 0:
                    best, who = _nearest_in_cell(d, i, run, base + cy * nx + ix - k, best, who,
                                                 ends, starts, radii, m, cell_start, order)
                if ix + k <= nx - 1:
                    best, who = _nearest_in_cell(d, i, run, base + cy * nx + ix + k, best, who,
                                                 ends, starts, radii, m, cell_start, order)
    return best, who


@jit(parallel=True, error_model="numpy")
def nearest_disc_kernel(
    ends, travel, starts, radii, m, x0, y0, cell, nx, ny, cell_start, order
):  # pragma: no cover - compiled
    """:func:`nearest_disc_one` of each flat row, the grid indexing the ``starts``."""
    n = starts.shape[0]
    clearance_out = np.empty(n)
    other_out = np.empty(n, dtype=np.int64)
    r_max = 0.0
    for j in range(m):
        r_max = max(r_max, radii[j])
    for d in prange(n):
        clearance_out[d], other_out[d] = nearest_disc_one(d, starts, ends, starts, travel, radii, r_max, m, x0, y0,
                                                          cell, nx, ny, cell_start, order)
    return clearance_out, other_out


@jit(inline="always", error_model="numpy")
def gather_discs(
    run, member, centre_x, centre_y, reach, starts, radii, r_max, m, x0, y0, cell, nx, ny,
    cell_start, order, disc_x, disc_y, disc_r,
):  # pragma: no cover - compiled
    """Copy the discs of ``run`` (except ``member``) that may touch the circle (centre, reach).

    Fills disc_x, disc_y, disc_r (each of length >= M) from the cells the circle's square
    (grown by the largest radius ``r_max``) overlaps; returns how many were copied.
    """
    grow = reach + r_max
    ix0, iy0 = cell_of(centre_x - grow, centre_y - grow, x0, y0, cell, nx, ny)
    ix1, iy1 = cell_of(centre_x + grow, centre_y + grow, x0, y0, cell, nx, ny)
    base = run * nx * ny
    count = 0
    for cy in range(iy0, iy1 + 1):
        for cx in range(ix0, ix1 + 1):
            cell_key = base + cy * nx + cx
            for q in range(cell_start[cell_key], cell_start[cell_key + 1]):
                e = order[q]
                j = e - run * m
                if j == member or radii[j] <= 0.0:
                    continue
                dx = starts[e, 0] - centre_x
                dy = starts[e, 1] - centre_y
                limit = reach + radii[j]
                if dx * dx + dy * dy <= limit * limit:
                    disc_x[count] = starts[e, 0]
                    disc_y[count] = starts[e, 1]
                    disc_r[count] = radii[j]
                    count += 1
    return count


@jit(inline="always", error_model="numpy")
def gather_disc_rows(
    run, member, centre_x, centre_y, reach, sorted_centers, radii, r_max, m, x0, y0, cell, nx, ny,
    cell_start, order, disc_x, disc_y, disc_r,
):  # pragma: no cover - compiled
    """:func:`gather_discs` (the same discs, in its order) with the grid's centres in its order,
    ``sorted_centers (R * M, 2)`` (:attr:`DiscGrid.sorted_centers`): the discs of a row of cells
    are one run of them, read in sequence."""
    grow = reach + r_max
    ix0, iy0 = cell_of(centre_x - grow, centre_y - grow, x0, y0, cell, nx, ny)
    ix1, iy1 = cell_of(centre_x + grow, centre_y + grow, x0, y0, cell, nx, ny)
    first = run * m
    count = 0
    for row in range(run * nx * ny + iy0 * nx, run * nx * ny + iy1 * nx + 1, nx):
        for q in range(cell_start[row + ix0], cell_start[row + ix1 + 1]):
            j = order[q] - first
            if j == member or radii[j] <= 0.0:
                continue
            dx = sorted_centers[q, 0] - centre_x
            dy = sorted_centers[q, 1] - centre_y
            limit = reach + radii[j]
            if dx * dx + dy * dy <= limit * limit:
                disc_x[count] = sorted_centers[q, 0]
                disc_y[count] = sorted_centers[q, 1]
                disc_r[count] = radii[j]
                count += 1
    return count
