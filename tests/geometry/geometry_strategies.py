"""Hypothesis strategies for random obstacle scenes, and shapely twins of the shapes."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import assume
from hypothesis import strategies as st

from hybridnav.geometry import Circle, Polygon, Segment, World, polygon_problem

coordinate = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)


@st.composite
def circles(draw):
    return Circle([draw(coordinate), draw(coordinate)], draw(st.floats(0.05, 2.0)))


@st.composite
def polygon_points(draw, convex: bool | None = None):
    """Vertices of a star-shaped (so simple) polygon; convex when on a circle."""
    n = draw(st.integers(3, 8))
    if convex is None:
        convex = draw(st.booleans())
    gaps = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    angles = draw(st.floats(0.0, 2 * math.pi)) + np.cumsum(gaps) / gaps.sum() * 2 * math.pi
    if convex:
        radii = np.full(n, draw(st.floats(0.2, 2.0)))
    else:
        radii = np.array(draw(st.lists(st.floats(0.2, 2.0), min_size=n, max_size=n)))
    centre = np.array([draw(coordinate), draw(coordinate)])
    points = centre + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    if draw(st.booleans()):
        points = points[::-1]
    assume(polygon_problem(points) is None)
    return points


@st.composite
def polygons(draw, convex: bool | None = None):
    return Polygon(draw(polygon_points(convex)))


@st.composite
def segments(draw):
    a = np.array([draw(coordinate), draw(coordinate)])
    b = np.array([draw(coordinate), draw(coordinate)])
    assume(np.hypot(*(b - a)) > 0.05)
    return Segment(a, b)


bounds_strategy = st.one_of(
    st.none(),
    st.tuples(st.floats(-7.0, -4.0), st.floats(-7.0, -4.0), st.floats(4.0, 7.0), st.floats(4.0, 7.0)).map(
        lambda b: ((b[0], b[1]), (b[2], b[3]))
    ),
)


@st.composite
def worlds(draw, allow_circles: bool = True, max_each: int = 3):
    shapes = []
    if allow_circles:
        shapes += draw(st.lists(circles(), max_size=max_each))
    shapes += draw(st.lists(polygons(), max_size=max_each))
    shapes += draw(st.lists(segments(), max_size=max_each))
    order = draw(st.permutations(range(len(shapes)))) if shapes else []
    return World.from_shapes([shapes[i] for i in order], bounds=draw(bounds_strategy))


def shapely_geometry(shape):
    """The shapely twin of a Polygon or Segment."""
    if isinstance(shape, Polygon):
        return shapely.Polygon(shape.points)
    if isinstance(shape, Segment):
        return shapely.LineString([shape.a, shape.b])
    raise TypeError(shape)


def expected_signed_distance(world: World, point) -> np.ndarray:
    """Per-obstacle signed distances computed with shapely (circles analytically)."""
    p = shapely.Point(point)
    values = []
    for shape in world.shapes:
        if isinstance(shape, Circle):
            values.append(math.dist(point, shape.center) - shape.radius)
        elif isinstance(shape, Polygon):
            geometry = shapely_geometry(shape)
            if geometry.contains(p):
                values.append(-geometry.exterior.distance(p))
            else:
                values.append(geometry.distance(p))
        else:
            values.append(shapely_geometry(shape).distance(p))
    if world.has_bounds:
        box = shapely.box(*world.bounds)
        values.append(box.exterior.distance(p) if box.covers(p) else -box.distance(p))
    return np.array(values)


def near_degenerate(world: World, origin, angle: float, max_range: float, tolerance: float = 1e-9) -> bool:
    """Whether the ray misses a shape or the origin misses a boundary by less than ``tolerance``.

    There the kernels' tolerances (a wall within 1e-12 m of the origin reads 0; an edge is
    extended by 1e-10 of its length so rays cannot slip through shared vertices) may differ from
    shapely's exact predicates.
    """
    o = shapely.Point(origin)
    end = (origin[0] + max_range * math.cos(angle), origin[1] + max_range * math.sin(angle))
    ray = shapely.LineString([origin, end])
    boundaries = [shapely_geometry(s).boundary if isinstance(s, Polygon) else shapely_geometry(s) for s in world.shapes]
    if world.has_bounds:
        boundaries.append(shapely.box(*world.bounds).exterior)
    for boundary in boundaries:
        # shapely's distance may round a tiny gap to 0 while its exact predicates see a miss
        gap = ray.distance(boundary)
        if gap < tolerance and (gap > 0 or not ray.intersects(boundary)):
            return True
        if 0 < o.distance(boundary) < tolerance:
            return True
        # a boundary nearly along the ray: within tolerance of it well before the exact first hit
        # (the kernels read the near end of an edge parallel to the ray to 1e-12 as its hit)
        hit = ray.intersection(boundary)
        first = o.distance(hit) if not hit.is_empty else max_range
        if first > 2 * tolerance:
            short = (origin[0] + (first - 2 * tolerance) * math.cos(angle),
                     origin[1] + (first - 2 * tolerance) * math.sin(angle))
            if shapely.LineString([origin, short]).distance(boundary) < tolerance:
                return True
    return False


def expected_range(world: World, origin, angle: float, max_range: float) -> float:
    """First-hit range computed with shapely (for worlds without circles)."""
    o = shapely.Point(origin)
    end = (origin[0] + max_range * math.cos(angle), origin[1] + max_range * math.sin(angle))
    ray = shapely.LineString([origin, end])
    best = max_range
    geometries = [shapely_geometry(s) for s in world.shapes]
    if world.has_bounds:
        box = shapely.box(*world.bounds)
        if not box.covers(o):
            return 0.0
        geometries.append(box.exterior)
    for geometry in geometries:
        hit = ray.intersection(geometry)
        if not hit.is_empty:
            best = min(best, o.distance(hit))
    return best


def crowd_centres(rng, runs, m, spread, lattice):
    """Random robot centres ``(runs, m, 2)``; on a lattice, many pairs are exactly as far apart (ties)."""
    if lattice:
        return rng.integers(-4, 5, (runs, m, 2)) * (spread / 4.0)
    return rng.uniform(-spread, spread, (runs, m, 2))


def dense_discs(centres, radii):
    """The (R * M, M, 3) discs the reference engine gives each robot (its own body with radius 0)."""
    runs, m = centres.shape[:2]
    discs = np.empty((runs, m, 3))
    discs[..., :2] = centres
    discs[..., 2] = radii
    per_robot = np.repeat(discs, m, axis=0)
    per_robot[np.arange(runs * m), np.tile(np.arange(m), runs), 2] = 0.0
    return per_robot
