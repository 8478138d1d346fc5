"""Shapes, polygon validation and world compilation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely
from geometry_strategies import polygon_points
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.errors import ScenarioError
from hybridnav.geometry import Circle, Polygon, Segment, World, polygon_problem

SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]


@pytest.mark.parametrize(
    "points, fragment",
    [
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "crosses itself"),  # bowtie
        ([[0, 0], [1, 0], [2, 0]], "zero area"),  # collinear
        ([[0, 0], [1, 1], [2, 2], [3, 3]], "zero area"),
        ([[0, 0], [1, 0], [1, 0], [0, 1]], "points 1 and 2 are the same"),  # duplicate
        ([[0, 0], [1, 0], [1, 1], [0, 0]], "repeats the first"),  # explicitly closed
        ([[0, 0], [1, 0]], "at least 3 points"),
        ([[0, 0], [2, 0], [1, 0], [1, 1]], "crosses itself"),  # spike back along an edge
        ([[0, 0], [2, 0], [2, 2], [2, 3], [2, 1]], "crosses itself"),  # spike past a vertex
        ([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]], "crosses itself"),  # vertex touches an edge
        (  # pentagram
            [[np.cos(a), np.sin(a)] for a in 2 * np.pi * np.array([0, 2, 4, 1, 3]) / 5],
            "crosses itself",
        ),
        ([[0, 0], [1, 0], [1, float("nan")]], "finite"),
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0]], "shape (n, 2)"),
        ("abc", "numbers"),
    ],
)
def test_polygon_problem_names_the_rule(points, fragment):
    message = polygon_problem(points)
    assert message is not None and fragment in message
    with pytest.raises(ScenarioError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        Polygon(points)


@pytest.mark.parametrize(
    "points",
    [
        SQUARE,
        SQUARE[::-1],
        [[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]],  # non-convex
        [[0, 0], [1, 0], [2, 0], [2, 2]],  # a collinear middle vertex is fine
        [[1e-4, 0], [2e-4, 0], [2e-4, 1e-4]],  # small but not degenerate
    ],
)
def test_polygon_problem_accepts_simple_polygons(points):
    assert polygon_problem(points) is None


def test_bowtie_message_names_the_edges():
    assert polygon_problem([[0, 0], [1, 1], [1, 0], [0, 1]]) == (
        "polygon edges 0 (vertices 0-1) and 2 (vertices 2-3) intersect: the polygon crosses itself"
    )


@settings(max_examples=150, deadline=None)
@given(polygon_points())
def test_polygon_problem_agrees_with_shapely_on_star_polygons(points):
    assert polygon_problem(points) is None
    assert shapely.Polygon(points).is_valid


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(-3, 3), st.integers(-3, 3)), min_size=3, max_size=7))
def test_polygon_problem_agrees_with_shapely_on_grid_polygons(points):
    """On integer vertices (exact arithmetic), valid means shapely-valid and not degenerate."""
    ring = np.array(points, dtype=float)
    distinct = np.all(np.any(ring != np.roll(ring, -1, axis=0), axis=1))
    geometry = shapely.Polygon(ring) if len(ring) >= 3 else None
    shapely_ok = bool(distinct and geometry.is_valid and geometry.area > 0)
    if shapely_ok:
        # shapely accepts a ring touching itself at a vertex only as invalid; so do we
        assert polygon_problem(ring) is None
    else:
        assert polygon_problem(ring) is not None


def test_shapes_are_frozen_and_compare_by_value():
    circle = Circle([1, 2], 0.5, id="rock")
    assert circle == Circle((1.0, 2.0), 0.5, id="rock")
    assert hash(circle) == hash(Circle((1.0, 2.0), 0.5, id="rock"))
    assert circle != Circle([1, 2], 0.6, id="rock")
    with pytest.raises(dataclasses.FrozenInstanceError):
        circle.radius = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        circle.center[0] = 3.0
    assert Polygon(SQUARE) == Polygon(np.array(SQUARE, float))
    assert Segment([0, 0], [1, 0]) != Segment([0, 0], [1, 1])


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda: Circle([0, 0], 0.0), "radius must be > 0"),
        (lambda: Circle([0, 0, 0], 1.0), "shape (2,)"),
        (lambda: Circle([0, float("inf")], 1.0), "finite"),
        (lambda: Segment([1, 1], [1, 1]), "same point"),
        (lambda: Circle([0, 0], 1.0, id=3), "id must be a string"),
    ],
)
def test_bad_shapes_raise_scenario_errors(make, fragment):
    with pytest.raises(ScenarioError) as info:
        make()
    assert fragment in str(info.value)


def test_world_compiles_flat_arrays_and_owners():
    world = World.from_shapes(
        [
            Segment([0, 3], [4, 3], id="wall"),
            Circle([5, 0.3], 0.5, id="rock"),
            Polygon([[1, 1], [2, 1], [2, 2]]),
        ],
        bounds=((-1, -3), (12, 3.5)),
    )
    assert world.obstacle_ids == ["wall", "rock", "2", "bounds"]
    np.testing.assert_array_equal(world.circles, [[5, 0.3, 0.5]])
    np.testing.assert_array_equal(world.circle_owner, [1])
    assert world.edges.shape == (1 + 3 + 4, 4)
    np.testing.assert_array_equal(world.edge_owner, [0, 2, 2, 2, 3, 3, 3, 3])
    np.testing.assert_array_equal(world.edges[0], [0, 3, 4, 3])
    np.testing.assert_array_equal(world.edges[1:4], [[1, 1, 2, 1], [2, 1, 2, 2], [2, 2, 1, 1]])
    assert world.bounding_circles.shape == (4, 3)
    np.testing.assert_allclose(world.bounding_circles[0], [2, 3, 2])
    assert np.isinf(world.bounding_circles[3, 2])
    # every vertex lies inside its obstacle's bounding circle
    for owner in range(3):
        ends = world.edges[world.edge_owner == owner].reshape(-1, 2)
        cx, cy, r = world.bounding_circles[owner]
        assert np.all(np.hypot(ends[:, 0] - cx, ends[:, 1] - cy) <= r + 1e-12)
    with pytest.raises(ValueError):
        world.edges[0, 0] = 1.0
    with pytest.raises(AttributeError):
        world.edges = None  # type: ignore[misc]


def test_world_keyword_constructor_orders_circles_polygons_segments():
    world = World(
        segments=[Segment([0, 0], [1, 0], id="s")],
        circles=[Circle([0, 0], 1, id="c")],
        polygons=[Polygon(SQUARE, id="p")],
    )
    assert world.obstacle_ids == ["c", "p", "s"]
    assert not world.has_bounds and world.bounds_owner == -1


@pytest.mark.parametrize(
    "build, fragment",
    [
        (lambda: World(circles=[Circle([0, 0], 1, id="a"), Circle([1, 0], 1, id="a")]), "used twice"),
        (lambda: World(circles=[Circle([0, 0], 1, id="bounds")], bounds=((-1, -1), (1, 1))), "reserved"),
        (lambda: World(bounds=((1, 0), (0, 1))), "x_min < x_max"),
        (lambda: World(bounds=((0, 0, 0), (1, 1, 1))), "bounds must be"),
        (lambda: World(circles=[Polygon(SQUARE)]), "expected a Circle"),
        (lambda: World.from_shapes(["rock"]), "not a Circle"),
    ],
)
def test_bad_worlds_raise_scenario_errors(build, fragment):
    with pytest.raises(ScenarioError) as info:
        build()
    assert fragment in str(info.value)
