"""Obstacle shapes: circles, simple polygons and thin walls (segments).

Shapes are frozen dataclasses holding read-only float64 arrays; they compare and hash by value.
They are validated once, when made, and raise :class:`~hybridnav.errors.ScenarioError` on bad
input.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from hybridnav.errors import ScenarioError

__all__ = ["Circle", "Polygon", "Segment", "Shape", "polygon_problem"]

#: Relative tolerance used to call a polygon's area "near zero" and two points "repeated".
_RELATIVE_TOLERANCE = 1e-9


def _read_only(values: object, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    """Return ``values`` as a read-only float64 array of the given shape (None = any length).

    Raises
    ------
    ScenarioError
        If ``values`` is not numeric, has another shape, or holds a non-finite number.
    """
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{what} must be numbers, got {values!r}") from exc
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape)
    ):
        wanted = str(tuple("n" if s is None else s for s in shape)).replace("'", "")
        raise ScenarioError(f"{what} must have shape {wanted}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ScenarioError(f"{what} must be finite, got {array.tolist()!r}")
    array.flags.writeable = False
    return array


def _proper_crossings(
    p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray, tolerance: float
) -> np.ndarray:
    """Whether segments p→q and r→s meet (touching counts), elementwise over leading axes."""

    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        value = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
            c[..., 0] - a[..., 0]
        )
        return np.where(np.abs(value) <= tolerance, 0.0, np.sign(value))

    def on_box(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        # c lies within the bounding box of a-b (used only when a, b, c are collinear)
        return (
            (np.minimum(a[..., 0], b[..., 0]) - tolerance <= c[..., 0])
            & (c[..., 0] <= np.maximum(a[..., 0], b[..., 0]) + tolerance)
            & (np.minimum(a[..., 1], b[..., 1]) - tolerance <= c[..., 1])
            & (c[..., 1] <= np.maximum(a[..., 1], b[..., 1]) + tolerance)
        )

    o1, o2 = orient(p, q, r), orient(p, q, s)
    o3, o4 = orient(r, s, p), orient(r, s, q)
    general = (o1 * o2 < 0) & (o3 * o4 < 0)
    touching = (
        ((o1 == 0) & on_box(p, q, r))
        | ((o2 == 0) & on_box(p, q, s))
        | ((o3 == 0) & on_box(r, s, p))
        | ((o4 == 0) & on_box(r, s, q))
    )
    return general | touching


def polygon_problem(points: object) -> str | None:
    """Say what is wrong with a polygon, or return None when it is a valid simple polygon.

    A valid polygon has at least 3 vertices (not repeating the first one at the end: rings are
    closed automatically), no two consecutive vertices equal, vertices not all on one line, a
    non-negligible area, and non-adjacent edges that do not meet (no self-intersection, no
    vertex touching another edge; an edge folding back on its neighbour also makes its
    neighbours meet). Convex and non-convex polygons of either orientation are fine.

    Parameters
    ----------
    points : array_like of shape (n, 2)
        The vertices in order.

    Returns
    -------
    str or None
        A message for a person (which rule, which vertices), or None.

    Examples
    --------
    >>> polygon_problem([[0, 0], [1, 0], [0, 1]]) is None
    True
    >>> polygon_problem([[0, 0], [1, 1], [1, 0], [0, 1]])
    'polygon edges 0 (vertices 0-1) and 2 (vertices 2-3) intersect: the polygon crosses itself'
    """
    try:
        vertices = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        return f"polygon points must be numbers, got {points!r}"
    if vertices.ndim != 2 or vertices.shape[1] != 2:
        return f"polygon points must have shape (n, 2), got shape {vertices.shape}"
    if not np.all(np.isfinite(vertices)):
        return "polygon points must be finite"
    n = len(vertices)
    if n < 3:
        return f"a polygon needs at least 3 points, got {n}"
    scale = max(float(np.ptp(vertices, axis=0).max()), float(np.abs(vertices).max()), 1e-300)
    point_tolerance = _RELATIVE_TOLERANCE * scale
    following = np.roll(vertices, -1, axis=0)
    edge_lengths = np.hypot(*(following - vertices).T)
    repeated = np.flatnonzero(edge_lengths <= point_tolerance)
    if repeated.size:
        i = int(repeated[0])
        j = (i + 1) % n
        if j == 0:
            return (
                f"the last polygon point {vertices[i].tolist()} repeats the first; "
                "polygons are closed automatically, so leave it out"
            )
        return f"polygon points {i} and {j} are the same point {vertices[i].tolist()}"
    extent = float(np.ptp(vertices, axis=0).max())
    centred = vertices - vertices.mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[-1] <= _RELATIVE_TOLERANCE * extent:
        return "polygon has zero area: its points are (nearly) collinear"
    # Non-adjacent edge pairs must not meet at all.
    first, second = np.triu_indices(n, k=2)
    not_adjacent = ~((first == 0) & (second == n - 1))
    first, second = first[not_adjacent], second[not_adjacent]
    meet = _proper_crossings(
        vertices[first],
        following[first],
        vertices[second],
        following[second],
        tolerance=_RELATIVE_TOLERANCE * scale * scale,
    )
    bad = np.flatnonzero(meet)
    if bad.size:
        i, j = int(first[bad[0]]), int(second[bad[0]])
        return (
            f"polygon edges {i} (vertices {i}-{(i + 1) % n}) and {j} (vertices "
            f"{j}-{(j + 1) % n}) intersect: the polygon crosses itself"
        )
    area = 0.5 * float(np.sum(vertices[:, 0] * following[:, 1] - following[:, 0] * vertices[:, 1]))
    if abs(area) <= _RELATIVE_TOLERANCE * extent * extent:
        return f"polygon has (nearly) zero area ({area:.3g}) for its size {extent:.3g}"
    return None


def _check_id(value: object) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"obstacle id must be a string, got {value!r}")
    return value


@dataclass(frozen=True, slots=True, eq=False)
class Circle:
    """A solid disc obstacle.

    Parameters
    ----------
    center : array_like of shape (2,)
        Centre (x, y) in metres.
    radius : float
        Radius in metres, > 0.
    id : str, optional
        Name of the obstacle; an empty id is replaced by the obstacle's index in a ``World``.
    """

    center: np.ndarray
    radius: float
    id: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _read_only(self.center, (2,), "circle center"))
        radius = float(_read_only(self.radius, (), "circle radius"))
        if radius <= 0:
            raise ScenarioError(f"circle radius must be > 0, got {radius}")
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "id", _check_id(self.id))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Circle):
            return NotImplemented
        return (
            self.id == other.id
            and self.radius == other.radius
            and np.array_equal(self.center, other.center)
        )

    def __hash__(self) -> int:
        return hash((Circle, self.id, self.radius, self.center.tobytes()))


@dataclass(frozen=True, slots=True, eq=False)
class Polygon:
    """A solid simple polygon obstacle (convex or not, either orientation).

    Parameters
    ----------
    points : array_like of shape (n, 2)
        Vertices in order, n >= 3, without repeating the first at the end.
    id : str, optional
        Name of the obstacle; an empty id is replaced by the obstacle's index in a ``World``.

    Raises
    ------
    ScenarioError
        With the message of :func:`polygon_problem` when the polygon is not valid.
    """

    points: np.ndarray
    id: str = ""

    def __post_init__(self) -> None:
        problem = polygon_problem(self.points)
        if problem is not None:
            raise ScenarioError(problem)
        object.__setattr__(self, "points", _read_only(self.points, (None, 2), "polygon points"))
        object.__setattr__(self, "id", _check_id(self.id))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Polygon):
            return NotImplemented
        return self.id == other.id and np.array_equal(self.points, other.points)

    def __hash__(self) -> int:
        return hash((Polygon, self.id, self.points.tobytes()))


@dataclass(frozen=True, slots=True, eq=False)
class Segment:
    """A wall of zero thickness from ``a`` to ``b``.

    Parameters
    ----------
    a, b : array_like of shape (2,)
        End points in metres; they must differ.
    id : str, optional
        Name of the obstacle; an empty id is replaced by the obstacle's index in a ``World``.
    """

    a: np.ndarray
    b: np.ndarray
    id: str = ""

    def __post_init__(self) -> None:
        a = _read_only(self.a, (2,), "segment end a")
        b = _read_only(self.b, (2,), "segment end b")
        if np.array_equal(a, b):
            raise ScenarioError(f"segment ends a and b are the same point {a.tolist()}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "id", _check_id(self.id))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Segment):
            return NotImplemented
        return (
            self.id == other.id and np.array_equal(self.a, other.a) and np.array_equal(self.b, other.b)
        )

    def __hash__(self) -> int:
        return hash((Segment, self.id, self.a.tobytes(), self.b.tobytes()))


Shape = Union[Circle, Polygon, Segment]
