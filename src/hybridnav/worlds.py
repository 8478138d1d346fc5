"""World generators for navigation scenarios, and a grid flood fill that decides solvability.

Every generator returns a scenario ``world`` entry (a dict with ``bounds`` and ``obstacles``, as in
a YAML file), so it can be dumped into a scenario or passed to
:func:`hybridnav.scenario.scenario_from_dict`. Sizes default to the Khepera III scale of seed 002
(body radius 0.0565 m, wall following at 0.17 m from the centre); pass ``scale`` to grow a layout.

- :func:`office_world`: two rooms and a corridor with doorways, desks and a cabinet;
- :func:`u_trap_world`: a U-shaped trap opening towards the start;
- :func:`corridor_world`: an L-shaped corridor;
- :func:`random_polygon_field`: seeded convex and non-convex polygons.

:func:`reachable` and :func:`goal_reachability_warnings` flood-fill the free space inflated by the
robot radius on a grid (4-connected) to decide whether a goal can be reached from a start.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "office_world",
    "u_trap_world",
    "corridor_world",
    "random_polygon_field",
    "free_space_grid",
    "reachable",
    "goal_reachability_warnings",
]


def _rect(x0: float, y0: float, x1: float, y1: float, oid: str) -> dict[str, Any]:
    return {"polygon": {"points": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}, "id": oid}


def _scaled(world: dict[str, Any], scale: float) -> dict[str, Any]:
    if scale == 1.0:
        return world
    out: dict[str, Any] = {"bounds": [[c * scale for c in corner] for corner in world["bounds"]], "obstacles": []}
    for obs in world["obstacles"]:
        pts = [[c * scale for c in p] for p in obs["polygon"]["points"]]
        out["obstacles"].append({"polygon": {"points": pts}, "id": obs["id"]})
    return out


def office_world(*, scale: float = 1.0, wall: float = 0.04) -> dict[str, Any]:
    """An office floor of 3 m x 2 m (at ``scale = 1``) [D].

    Two rooms side by side at the bottom (x in [0, 1.5] and [1.5, 3], y in [0, 1.2]) opening onto a
    corridor at the top (y in [1.2, 2]) through 0.5 m doorways; the rooms share a wall with a
    0.5 m doorway too. A desk stands in each room (at least 0.35 m from every wall) and a cabinet
    in the corridor. Suggested start (0.3, 0.6, 0) in the left room, goal (2.7, 0.6) in the
    right room; or start (0.3, 0.3, 0) with goal (2.6, 1.7) in the corridor.

    Parameters
    ----------
    scale : float
        Multiplies every coordinate (walls included).
    wall : float
        Wall thickness (m) before scaling.
    """
    h = wall / 2
    obstacles = [
        # wall between the rooms and the corridor, with two doorways (x in [0.9, 1.4] and [2.3, 2.8])
        _rect(0.0, 1.2 - h, 0.9, 1.2 + h, "wall_north_left"),
        _rect(1.4, 1.2 - h, 2.3, 1.2 + h, "wall_north_middle"),
        _rect(2.8, 1.2 - h, 3.0, 1.2 + h, "wall_north_right"),
        # wall between the two rooms, doorway y in [0.55, 1.05]
        _rect(1.5 - h, 0.0, 1.5 + h, 0.55, "wall_rooms_low"),
        _rect(1.5 - h, 1.05, 1.5 + h, 1.2 - h, "wall_rooms_high"),
        # desks
        _rect(0.6, 0.45, 1.0, 0.75, "desk_left"),
        _rect(1.95, 0.5, 2.25, 0.75, "desk_right"),
        # a cabinet in the corridor
        _rect(1.7, 1.55, 2.1, 1.65, "cabinet"),
    ]
    return _scaled({"bounds": [[0.0, 0.0], [3.0, 2.0]], "obstacles": obstacles}, scale)


def u_trap_world(*, width: float = 0.7, depth: float = 0.6, wall: float = 0.05, center: tuple[float, float] = (1.0, 0.0),
                 scale: float = 1.0) -> dict[str, Any]:
    """A U-shaped trap opening towards -x, its back wall at ``center[0] + depth / 2`` [D].

    A robot starting left of it with the goal right of it drives into the U. Suggested start
    (0, 0, 0) and goal (2.0, 0) for the defaults. The U is one non-convex polygon.

    Parameters
    ----------
    width, depth : float
        Inside width (across the opening) and depth (m).
    wall : float
        Wall thickness (m).
    center : (float, float)
        Centre of the inside.
    scale : float
        Multiplies every coordinate.
    """
    cx, cy = center
    x0, x1 = cx - depth / 2, cx + depth / 2
    y0, y1 = cy - width / 2, cy + width / 2
    points = [[x0, y1 + wall], [x1 + wall, y1 + wall], [x1 + wall, y0 - wall], [x0, y0 - wall],
              [x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    margin = 0.5
    bounds = [[x0 - 1.2, y0 - wall - margin], [x1 + wall + 0.9, y1 + wall + margin]]
    return _scaled({"bounds": bounds, "obstacles": [{"polygon": {"points": points}, "id": "u_trap"}]}, scale)


def corridor_world(*, length: float = 2.0, width: float = 0.5, scale: float = 1.0) -> dict[str, Any]:
    """An L-shaped corridor [D]: east along ``y in [0, width]``, then north along
    ``x in [length - width, length]``, both legs ``length`` long.

    The bounds are the outer walls; one block fills the inside of the L. Suggested start
    ``(0.25, width / 2, 0)`` and goal ``(length - width / 2, length - 0.25)``: the straight line
    between them crosses the block, so the robot has to follow the corridor round the corner.

    Parameters
    ----------
    length, width : float
        Leg length and clear width (m).
    scale : float
        Multiplies every coordinate.
    """
    w, L = width, length
    inner = [[0.0, w], [L - w, w], [L - w, L], [0.0, L]]
    return _scaled({"bounds": [[0.0, 0.0], [L, L]], "obstacles": [{"polygon": {"points": inner}, "id": "inner_block"}]},
                   scale)


def _star_polygon(rng: np.random.Generator, centre: np.ndarray, radius: float, convex: bool) -> list[list[float]]:
    """Vertices of a star-shaped (hence simple) polygon inside the disc ``(centre, radius)``."""
    n = int(rng.integers(3, 8)) if convex else int(rng.integers(5, 10))
    gaps = rng.uniform(0.4, 1.0, size=n)
    angles = rng.uniform(0, 2 * math.pi) + np.cumsum(gaps) / gaps.sum() * 2 * math.pi
    if convex:
        radii = np.full(n, radius)
    else:
        radii = radius * np.where(np.arange(n) % 2 == 0, 1.0, rng.uniform(0.55, 0.8, size=n))
    pts = centre + np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    if convex:
        from scipy.spatial import ConvexHull

        pts = pts[ConvexHull(pts).vertices]
    return [[float(x), float(y)] for x, y in pts]


def random_polygon_field(seed: int, *, n: int = 10, bounds: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (2.0, 2.0)),
                         radius: tuple[float, float] = (0.08, 0.22), gap: float = 0.4,
                         keep_clear: tuple[tuple[float, float], ...] = ((0.2, 0.2), (1.8, 1.8)), clearance: float = 0.3,
                         nonconvex_fraction: float = 0.5, max_tries: int = 2000) -> dict[str, Any]:
    """A seeded field of ``n`` convex and non-convex polygons.

    Each polygon is star-shaped inside a disc of a radius drawn from ``radius``; the discs keep
    ``gap`` between each other (room for wall following between them), stay ``clearance`` away
    from the points of ``keep_clear`` (start and goal) and lie inside ``bounds``. Fewer than ``n``
    polygons are placed if ``max_tries`` draws do not find room.

    Parameters
    ----------
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    n : int
        Number of polygons.
    bounds : ((x_min, y_min), (x_max, y_max))
        Arena (also the world's ``bounds``).
    radius : (float, float)
        Range of the enclosing radii (m).
    gap : float
        Smallest distance between enclosing discs (m), and from the bounds.
    keep_clear : tuple of (x, y)
        Points kept free (start, goal).
    clearance : float
        Distance between those points and any enclosing disc (m).
    nonconvex_fraction : float
        Share of non-convex polygons.
    max_tries : int
        Rejection-sampling budget.
    """
    rng = np.random.default_rng(seed)
    (xmin, ymin), (xmax, ymax) = bounds
    placed: list[tuple[np.ndarray, float]] = []
    obstacles: list[dict[str, Any]] = []
    keep = np.asarray(keep_clear, dtype=float).reshape(-1, 2)
    for _ in range(max_tries):
        if len(placed) == n:
            break
        r = float(rng.uniform(*radius))
        c = np.array([rng.uniform(xmin + r + gap, xmax - r - gap), rng.uniform(ymin + r + gap, ymax - r - gap)])
        if keep.size and np.min(np.hypot(*(keep - c).T)) < r + clearance:
            continue
        if any(np.hypot(*(c - c2)) < r + r2 + gap for c2, r2 in placed):
            continue
        convex = bool(rng.uniform() >= nonconvex_fraction)
        placed.append((c, r))
        obstacles.append({"polygon": {"points": _star_polygon(rng, c, r, convex)},
                          "id": f"{'convex' if convex else 'nonconvex'}_{len(obstacles)}"})
    return {"bounds": [[xmin, ymin], [xmax, ymax]], "obstacles": obstacles}


# --------------------------------------------------------------------------- reachability
def _as_world(world: Any) -> Any:
    from hybridnav.geometry import World
    from hybridnav.scenario import WorldSpec, build_world

    if isinstance(world, World):
        return world
    if isinstance(world, dict):
        world = WorldSpec.model_validate(world)
    return build_world(world)


def _grid_box(w: Any, radius: float, cell: float, around: Any) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners ``(2,)`` of the area :func:`free_space_grid` covers."""
    pts = np.asarray(around, dtype=float).reshape(-1, 2)
    if w.has_bounds:
        return np.array(w.bounds[:2], dtype=float), np.array(w.bounds[2:], dtype=float)
    boxes = [pts] if pts.size else []
    for cx, cy, r in w.bounding_circles:
        if np.isfinite(r):
            boxes.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]))
    allpts = np.concatenate(boxes) if boxes else np.zeros((1, 2))
    grow = 2 * radius + 2 * cell
    return allpts.min(axis=0) - grow, allpts.max(axis=0) + grow


def grid_cell_within_limits(world: Any, radius: float, around: Any, *, cell: float = 0.02) -> float | None:
    """The cell size for a flood fill within the limits ``flood_fill_cells`` and
    ``flood_fill_work`` (cells times obstacle circles and edges; docs/limits.md).

    ``cell`` itself when that grid is small enough, else the smallest coarser cell that fits;
    None when even that cell would exceed ``radius`` (the check would say nothing useful).
    """
    from hybridnav.limits import limit

    w = _as_world(world)
    lo, hi = _grid_box(w, radius, cell, around)
    width, height = float(hi[0] - lo[0]), float(hi[1] - lo[1])
    shapes = max(int(w.circles.shape[0]) + int(w.edges.shape[0]), 1)
    max_cells = min(float(limit("flood_fill_cells")), limit("flood_fill_work") / shapes)
    cells = (width / cell + 1) * (height / cell + 1)
    if cells <= max_cells:
        return cell
    # (w / c + 1)(h / c + 1) <= N for the c solving N c^2 - (w + h) c - w h = 0
    coarse = ((width + height) + math.sqrt((width + height) ** 2 + 4 * max_cells * width * height)) / (2 * max_cells)
    coarse *= 1.001
    return coarse if coarse <= radius else None


def free_space_grid(world: Any, radius: float, *, cell: float = 0.02, around: Any = ()) -> tuple[np.ndarray, np.ndarray, float]:
    """Cells whose centre is farther than ``radius`` from every obstacle.

    Parameters
    ----------
    world : World, WorldSpec or world dict
    radius : float
        Inflation (the robot's body radius, plus any margin).
    cell : float
        Cell size (m).
    around : array_like of shape (m, 2)
        Points the grid must cover (start, goal); without bounds the grid is the box around the
        obstacles and these points, grown by ``2 radius + 2 cell``.

    Returns
    -------
    free : ndarray of shape (ny, nx), bool
    origin : ndarray of shape (2,)
        Centre of cell ``[0, 0]``.
    cell : float
    """
    w = _as_world(world)
    lo, hi = _grid_box(w, radius, cell, around)
    nx = max(int(math.ceil((hi[0] - lo[0]) / cell)), 1)
    ny = max(int(math.ceil((hi[1] - lo[1]) / cell)), 1)
    origin = lo + cell / 2
    xs = origin[0] + cell * np.arange(nx)
    ys = origin[1] + cell * np.arange(ny)
    centres = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    dist, _ = w.signed_distance(centres)
    free = (dist > radius).reshape(ny, nx)
    if not w.has_bounds:
        free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = True  # the outside is open
    return free, origin, cell


def reachable(world: Any, start: Any, goal: Any, radius: float, *, goal_radius: float = 0.0,
              cell: float = 0.02) -> bool:
    """Whether a disc of ``radius`` can move from ``start`` to within ``goal_radius`` of ``goal``.

    Grid flood fill (4-connected) of the free space inflated by ``radius``; conservative by
    about one cell in narrow passages.

    Parameters
    ----------
    world : World, WorldSpec or world dict
    start, goal : (x, y)
    radius, goal_radius, cell : float
    """
    from scipy import ndimage

    start = np.asarray(start, dtype=float)[:2]
    goal = np.asarray(goal, dtype=float)[:2]
    free, origin, h = free_space_grid(world, radius, cell=cell, around=np.stack([start, goal]))
    labels, _ = ndimage.label(free)
    ny, nx = free.shape

    def index(p: np.ndarray) -> tuple[int, int]:
        i, j = np.round((p - origin) / h).astype(int)
        return int(np.clip(j, 0, ny - 1)), int(np.clip(i, 0, nx - 1))

    sj, si = index(start)
    if labels[sj, si] == 0:
        return False
    xs = origin[0] + h * np.arange(nx)
    ys = origin[1] + h * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys)
    near_goal = np.hypot(gx - goal[0], gy - goal[1]) <= max(goal_radius, h * 0.75)
    return bool(np.any(labels[near_goal] == labels[sj, si]))


def goal_reachability_warnings(scenario: Any, *, cell: float = 0.02) -> list[tuple[str, str]]:
    """``(field path, message)`` for every robot whose goal is enclosed by obstacles.

    Loader-independent check for :class:`hybridnav.scenario.Scenario` objects: each robot with a
    goal is flood-filled from its start in the free space inflated by its body radius.
    The grid is bounded (docs/limits.md): a large world is checked on a coarser grid, or not at
    all when that grid would be coarser than the robot; either case gives a warning too.
    """
    from hybridnav.scenario import build_world, robot_radius

    world = build_world(scenario.spec.world)
    out = []
    for i, (robot, cfg) in enumerate(zip(scenario.spec.robots, scenario.controllers)):
        goal = cfg.goal_point()
        if goal is None:
            continue
        radius = robot_radius(robot)
        where = f"robots[{i}].controller.goal"
        start = robot.start[:2]
        used = grid_cell_within_limits(world, radius, np.array([start, goal], dtype=float), cell=cell)
        if used is None:
            out.append((where, f"whether the goal can be reached was not checked: the world is too large for a "
                        f"flood fill at the body radius {radius:g} (limits flood_fill_cells and flood_fill_work, "
                        "docs/limits.md)"))
            continue
        if used > cell:
            out.append((where, f"the goal's reachability was checked on a coarser grid (cell {used:.3g} m instead "
                        f"of {cell:g} m) to stay within the flood-fill limits; narrow passages may count as closed"))
        if not reachable(world, start, goal, radius, goal_radius=cfg.goal_radius, cell=used):
            out.append((where,
                        f"the goal {list(goal)} is enclosed by obstacles: a body of radius {radius:g} cannot reach "
                        f"it from the start {list(start)} (grid flood fill, cell {used:.3g} m)"))
    return out
