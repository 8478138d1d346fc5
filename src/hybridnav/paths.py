"""Reference paths parameterised by arc length: lines, circles and smoothed waypoint polylines.

Every path gives, for arc lengths ``s`` of any shape ``(...)``, the point ``(..., 2)``, the
tangent angle ``theta_c``, the signed curvature ``c_c = d theta_c / ds`` (positive when the path
turns left) and its rate ``g_c = d c_c / ds`` -- the quantities of the Serret-Frenet model of
seed 003 (docs/seed003.md §1). It also projects points onto itself, optionally near a hint so that a
tracked projection never jumps to another branch of the path, and gives the Frenet errors of a
point with respect to a path point:

    s1 =  cos(theta_c) (X - x_p) + sin(theta_c) (Y - y_p)      (along the tangent)
    y1 = -sin(theta_c) (X - x_p) + cos(theta_c) (Y - y_p)      (positive left of travel)

``WaypointPath`` joins straight segments by symmetric pairs of clothoids (Euler spirals), so its
curvature is continuous (piecewise linear in ``s``), its straight parts stay exactly straight
and ``s`` is the exact arc length (the clothoids are evaluated with Fresnel integrals).

The sampling is a law of ``s`` (:mod:`hybridnav.laws`) over the path's table of floats
(:func:`line_sample`, :func:`circle_sample`, :func:`waypoint_sample`; ``xp.fresnel`` for the
clothoids), so a controller's laws evaluate the path the same way on NumPy, on Python floats and
compiled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple

import numpy as np

from hybridnav.errors import ScenarioError
from hybridnav.laws import law, xp

__all__ = ["CirclePath", "CircleTable", "LinePath", "LineTable", "Path", "WaypointPath", "WaypointTable",
           "circle_sample", "line_sample", "waypoint_sample", "wrap_angle"]


def wrap_angle(angle: Any) -> np.ndarray:
    """Map angles to (-pi, pi].

    Parameters
    ----------
    angle : array_like of shape (...)

    Returns
    -------
    ndarray of shape (...)
    """
    return -((-np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi)


class Path:
    """Base of the reference paths: shared Frenet helpers over the geometry of a subclass.

    Subclasses give their :attr:`table` and :attr:`sample_law` (which :meth:`sample` evaluates,
    and which controllers' laws call directly) and implement :meth:`project`; ``length`` is the arc length
    (``inf`` for a line), ``periodic`` says whether ``s`` wraps (a circle), and ``s_min``,
    ``s_max`` are the ends used by :meth:`clamp`.
    """

    __slots__ = ()
    periodic: ClassVar[bool] = False
    #: ``sample_law(s, table) -> (x, y, theta_c, c_c, g_c)``: the path at arc length ``s`` as a
    #: law (see :mod:`hybridnav.laws`) of the path's :attr:`table`; :meth:`sample` evaluates it.
    sample_law: ClassVar[Callable[..., Any]]

    @property
    def table(self) -> Any:  # pragma: no cover - abstract
        """The path as the floats (and read-only float arrays) :attr:`sample_law` reads, with its
        ends ``s_min``, ``s_max``: a named tuple."""
        raise NotImplementedError

    @property
    def length(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def s_min(self) -> float:
        """Lower end of the arc length (``-inf`` for lines and circles)."""
        return -math.inf

    @property
    def s_max(self) -> float:
        """Upper end of the arc length (``inf`` for lines and circles)."""
        return math.inf

    def sample(self, s: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Point, heading, curvature and curvature rate at ``s`` in one evaluation.

        Parameters
        ----------
        s : array_like of shape (...)
            Arc lengths (m).

        Returns
        -------
        point : ndarray of shape (..., 2)
        heading : ndarray of shape (...)
            Tangent angle ``theta_c`` (rad), continuous in ``s`` (not wrapped).
        curvature : ndarray of shape (...)
            ``c_c`` (1/m), positive for a left turn.
        curvature_rate : ndarray of shape (...)
            ``g_c = dc_c/ds`` (1/m^2); right-continuous where it jumps.
        """
        s = np.asarray(s, dtype=float)
        px, py, heading, curvature, rate = (np.full(s.shape, v) if np.ndim(v) == 0 else v
                                            for v in type(self).sample_law(s, self.table))
        return np.stack([px, py], axis=-1), heading, curvature, rate

    def project(self, points: Any, s_hint: Any = None, *, window: float = 1.0) -> np.ndarray:
        """Arc length of the closest path point.

        Parameters
        ----------
        points : array_like of shape (N, 2)
        s_hint : array_like of shape (N,), optional
            Previous projections. With a hint, the search is local: it follows the distance
            downhill from the hint (at most ``window`` metres away), so a tracked projection
            never jumps between branches of the path. Without a hint, the global minimum.
        window : float, default 1.0
            Largest distance (m) a hinted projection may move from its hint.

        Returns
        -------
        s : ndarray of shape (N,)
        """
        raise NotImplementedError  # pragma: no cover - abstract

    def point(self, s: Any) -> np.ndarray:
        """Path point ``p(s)``, shape ``(..., 2)``."""
        return self.sample(s)[0]

    def heading(self, s: Any) -> np.ndarray:
        """Tangent angle ``theta_c(s)`` (rad), shape ``(...)``."""
        return self.sample(s)[1]

    def curvature(self, s: Any) -> np.ndarray:
        """Signed curvature ``c_c(s)`` (1/m), shape ``(...)``."""
        return self.sample(s)[2]

    def curvature_rate(self, s: Any) -> np.ndarray:
        """Curvature rate ``g_c(s) = dc_c/ds`` (1/m^2), shape ``(...)``."""
        return self.sample(s)[3]

    def clamp(self, s: Any) -> np.ndarray:
        """``s`` limited to ``[s_min, s_max]`` (the identity for lines and circles)."""
        return np.clip(np.asarray(s, dtype=float), self.s_min, self.s_max)

    def frenet(self, points: Any, s: Any) -> tuple[np.ndarray, np.ndarray]:
        """Frenet errors ``(s1, y1)`` of ``points`` with respect to the path point at ``s``.

        Parameters
        ----------
        points : array_like of shape (N, 2)
        s : array_like of shape (N,)

        Returns
        -------
        s1 : ndarray of shape (N,)
            Offset along the tangent at ``s`` (positive ahead of the path point).
        y1 : ndarray of shape (N,)
            Offset along the left normal (positive left of travel).
        """
        q = np.asarray(points, dtype=float)
        p, theta_c, _, _ = self.sample(s)
        dx = q[..., 0] - p[..., 0]
        dy = q[..., 1] - p[..., 1]
        cos_c, sin_c = np.cos(theta_c), np.sin(theta_c)
        return cos_c * dx + sin_c * dy, -sin_c * dx + cos_c * dy

    def signed_offset(self, points: Any, s_hint: Any = None) -> np.ndarray:
        """Signed distance to the path at the projection, positive left of travel.

        Parameters
        ----------
        points : array_like of shape (N, 2)
        s_hint : array_like of shape (N,), optional
            As in :meth:`project`.

        Returns
        -------
        ndarray of shape (N,)
        """
        return self.frenet(points, self.project(points, s_hint))[1]


# ---------------------------------------------------------------------------------------------
# Line
# ---------------------------------------------------------------------------------------------


def _finite_float(value: Any, name: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} must be a number; got {value!r}") from None
    if not math.isfinite(number):
        raise ScenarioError(f"{name} must be finite; got {number!r}")
    return number


@dataclass(frozen=True, slots=True)
class LinePath(Path):
    """The infinite line ``a x + b y + c = 0``, travelled along ``(b, -a)``.

    ``s = 0`` at the foot of the origin's perpendicular; ``signed_offset`` is
    ``(a x + b y + c) / sqrt(a^2 + b^2)`` (positive left of travel, as in docs/format.md#conventions).

    Parameters
    ----------
    a, b, c : float
        Line coefficients, ``(a, b) != (0, 0)``.
    """

    a: float
    b: float
    c: float
    _table: LineTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("a", "b", "c"):
            object.__setattr__(self, name, _finite_float(getattr(self, name), f"line {name}"))
        if self.a == 0.0 and self.b == 0.0:
            raise ScenarioError("a line [a, b, c] needs (a, b) != (0, 0); got a = b = 0")
        foot, direction = self.foot, self.direction
        object.__setattr__(self, "_table", LineTable(float(foot[0]), float(foot[1]), float(direction[0]),
                                                     float(direction[1]), math.atan2(-self.a, self.b), self.s_min,
                                                     self.s_max))

    @property
    def length(self) -> float:
        return math.inf

    @property
    def _norm(self) -> float:
        return math.hypot(self.a, self.b)

    @property
    def direction(self) -> np.ndarray:
        """Unit travel direction ``(b, -a) / sqrt(a^2 + b^2)``, shape ``(2,)``."""
        return np.array([self.b, -self.a]) / self._norm

    @property
    def foot(self) -> np.ndarray:
        """The point of ``s = 0``: the foot of the perpendicular from the origin, shape ``(2,)``."""
        norm = self._norm
        if norm < 1e150:
            return -self.c * np.array([self.a, self.b]) / norm**2
        return -(self.c / norm) * (np.array([self.a, self.b]) / norm)  # norm**2 would overflow

    @property
    def table(self) -> LineTable:
        return self._table

    def project(self, points: Any, s_hint: Any = None, *, window: float = 1.0) -> np.ndarray:
        q = np.asarray(points, dtype=float)
        return (q - self.foot) @ self.direction

    def signed_offset(self, points: Any, s_hint: Any = None) -> np.ndarray:
        q = np.asarray(points, dtype=float)
        return (self.a * q[..., 0] + self.b * q[..., 1] + self.c) / self._norm


# ---------------------------------------------------------------------------------------------
# Circle
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CirclePath(Path):
    """A circle travelled counter-clockwise (``direction="ccw"``) or clockwise (``"cw"``).

    ``s = 0`` at ``center + (radius, 0)``; ``s`` is not wrapped (``point`` is periodic with
    period ``length = 2 pi radius``), so a virtual target can go round several times. The
    curvature is ``+1/radius`` (ccw) or ``-1/radius`` (cw).

    Parameters
    ----------
    center : array_like of shape (2,)
    radius : float
        Positive radius (m).
    direction : {"ccw", "cw"}
    """

    center: tuple[float, float]
    radius: float
    direction: str = "ccw"
    periodic: ClassVar[bool] = True
    _table: CircleTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            cx, cy = self.center  # type: ignore[misc]
        except (TypeError, ValueError):
            raise ScenarioError(f"circle center must be [x, y]; got {self.center!r}") from None
        object.__setattr__(
            self, "center", (_finite_float(cx, "circle center x"), _finite_float(cy, "circle center y"))
        )
        radius = _finite_float(self.radius, "circle radius")
        if radius <= 0.0:
            raise ScenarioError(f"circle radius must be > 0; got {radius!r}")
        object.__setattr__(self, "radius", radius)
        if self.direction not in ("ccw", "cw"):
            raise ScenarioError(f"circle direction must be 'ccw' or 'cw'; got {self.direction!r}")
        object.__setattr__(self, "_table", CircleTable(self.center[0], self.center[1], radius, self._sense,
                                                       self.s_min, self.s_max))

    @property
    def length(self) -> float:
        return 2.0 * math.pi * self.radius

    @property
    def _sense(self) -> float:
        return 1.0 if self.direction == "ccw" else -1.0

    @property
    def table(self) -> CircleTable:
        return self._table

    def project(self, points: Any, s_hint: Any = None, *, window: float = 1.0) -> np.ndarray:
        q = np.asarray(points, dtype=float)
        phi = np.arctan2(q[..., 1] - self.center[1], q[..., 0] - self.center[0])
        s_raw = self._sense * self.radius * phi
        period = self.length
        if s_hint is None:
            return np.mod(s_raw, period)
        hint = np.asarray(s_hint, dtype=float)
        # the representative of s_raw (mod the period) nearest to the hint
        return hint + (np.mod(s_raw - hint + 0.5 * period, period) - 0.5 * period)


# ---------------------------------------------------------------------------------------------
# Waypoints smoothed by clothoid pairs
# ---------------------------------------------------------------------------------------------

_LINE, _SPIRAL_IN, _SPIRAL_OUT = 0, 1, 2
_MAX_TURN = math.pi - 1e-3  # a corner turning more than this is a reversal (cannot be blended)


def _tangent_length_ratio(turn: float) -> float:
    """Tangent length of a symmetric clothoid pair turning by ``turn`` (> 0), per unit spiral length.

    A spiral of length ``L`` and sharpness ``turn / L^2`` ends at ``(x_e, y_e)`` heading
    ``turn/2``; its end lies on the corner's bisector when the corner vertex is at distance
    ``T = x_e + y_e tan(turn/2)`` from the spiral's start.
    """
    z = math.sqrt(turn / math.pi)
    fresnel_s, fresnel_c = xp.fresnel(z)
    return float(math.sqrt(math.pi / turn) * (fresnel_c + fresnel_s * math.tan(0.5 * turn)))


@dataclass(frozen=True, slots=True, eq=False)
class WaypointPath(Path):
    """A polyline through ``points`` whose corners are replaced by clothoid pairs.

    Each interior vertex turning by ``Delta`` gets two mirror-image Euler spirals of length
    ``L_s`` and sharpness ``Delta / L_s^2``: the curvature ramps linearly from 0 to
    ``Delta / L_s`` and back, so it is continuous along the whole path and ``g_c`` is piecewise
    constant. ``L_s = max(|Delta|, 1/4) * corner_radius`` (the sharpest radius of the blend is
    then ``corner_radius``, or larger for turns below 1/4 rad) unless the blend would use more
    than ``max_blend_fraction`` of an adjacent segment, in which case it is shortened to fit
    (and turns more sharply). The path
    cuts the corners: it passes near, not through, the interior waypoints, and starts and ends
    exactly at the first and last waypoints. ``s`` runs over ``[0, length]``; evaluated outside
    it, the first and last segments are extended straight.

    Parameters
    ----------
    points : array_like of shape (n, 2)
        At least two waypoints; consecutive ones distinct; no corner may reverse the direction
        (turn of almost pi).
    corner_radius : float, default 1.0
        Smallest radius of curvature (m) of a blend that has room.
    max_blend_fraction : float, default 0.5
        Largest fraction of a segment one blend may use, in (0, 0.5].

    Attributes
    ----------
    piece_start : ndarray of shape (P,)
        Arc length where each piece (segment or spiral) starts.
    """

    points: Any
    corner_radius: float = 1.0
    max_blend_fraction: float = 0.5
    piece_start: np.ndarray = field(init=False, repr=False)
    _kind: np.ndarray = field(init=False, repr=False)
    _anchor: np.ndarray = field(init=False, repr=False)
    _anchor_heading: np.ndarray = field(init=False, repr=False)
    _sharpness: np.ndarray = field(init=False, repr=False)
    _piece_length: np.ndarray = field(init=False, repr=False)
    _length: float = field(init=False, repr=False)
    _step_limit: np.ndarray = field(init=False, repr=False)
    _grid_s: tuple[np.ndarray, ...] = field(init=False, repr=False)
    _grid_points: np.ndarray = field(init=False, repr=False)
    _table: WaypointTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        points = self._validated_points()
        corner_radius = _finite_float(self.corner_radius, "corner_radius")
        fraction = _finite_float(self.max_blend_fraction, "max_blend_fraction")
        if corner_radius <= 0.0:
            raise ScenarioError(f"corner_radius must be > 0; got {corner_radius!r}")
        if not 0.0 < fraction <= 0.5:
            raise ScenarioError(f"max_blend_fraction must lie in (0, 0.5]; got {fraction!r}")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "corner_radius", corner_radius)
        object.__setattr__(self, "max_blend_fraction", fraction)

        chords = np.diff(points, axis=0)
        seg_length = np.hypot(chords[:, 0], chords[:, 1])
        seg_heading = np.arctan2(chords[:, 1], chords[:, 0])
        turns = wrap_angle(np.diff(seg_heading))
        bad = np.flatnonzero(np.abs(turns) > _MAX_TURN)
        if bad.size:
            j = int(bad[0]) + 1
            raise ScenarioError(
                f"waypoint {j} reverses the direction (turn of {math.degrees(turns[j - 1]):.2f} deg); "
                "a smooth path cannot turn back on itself"
            )
        # tangent length T and spiral length L_s of every interior corner
        tangent = np.zeros(len(points))
        spiral = np.zeros(len(points))
        for j, turn in enumerate(np.abs(turns), start=1):
            if turn == 0.0:
                continue
            ratio = _tangent_length_ratio(float(turn))
            room = fraction * min(seg_length[j - 1], seg_length[j])
            # L_s = |Delta| R reaches curvature 1/R; small turns get at least R/4 (gentler)
            tangent[j] = min(max(turn, 0.25) * corner_radius * ratio, room)
            spiral[j] = tangent[j] / ratio

        kind, anchor, anchor_heading, sharpness, piece_length = [], [], [], [], []
        heading = float(seg_heading[0])
        for j in range(len(points) - 1):
            direction = np.array([math.cos(seg_heading[j]), math.sin(seg_heading[j])])
            start = points[j] + tangent[j] * direction
            line_length = seg_length[j] - tangent[j] - tangent[j + 1]
            kind.append(_LINE)
            anchor.append(start)
            anchor_heading.append(heading)
            sharpness.append(0.0)
            piece_length.append(max(line_length, 0.0))
            corner = j + 1
            if corner < len(points) - 1 and spiral[corner] > 0.0:
                turn = float(turns[corner - 1])
                k = turn / spiral[corner] ** 2
                out_direction = np.array([math.cos(seg_heading[corner]), math.sin(seg_heading[corner])])
                kind += [_SPIRAL_IN, _SPIRAL_OUT]
                anchor += [points[corner] - tangent[corner] * direction,
                           points[corner] + tangent[corner] * out_direction]
                anchor_heading += [heading, heading + turn]
                sharpness += [k, k]
                piece_length += [spiral[corner], spiral[corner]]
            if corner < len(points) - 1:
                heading += float(turns[corner - 1])

        piece_length_arr = np.array(piece_length)
        starts = np.concatenate([[0.0], np.cumsum(piece_length_arr)[:-1]])
        object.__setattr__(self, "piece_start", starts)
        object.__setattr__(self, "_kind", np.array(kind))
        object.__setattr__(self, "_anchor", np.array(anchor))
        object.__setattr__(self, "_anchor_heading", np.array(anchor_heading))
        object.__setattr__(self, "_sharpness", np.array(sharpness))
        object.__setattr__(self, "_piece_length", piece_length_arr)
        object.__setattr__(self, "_length", float(piece_length_arr.sum()))
        for name in ("piece_start", "_kind", "_anchor", "_anchor_heading", "_sharpness", "_piece_length"):
            getattr(self, name).flags.writeable = False
        columns = [self._kind.astype(float), self._anchor[:, 0].copy(), self._anchor[:, 1].copy()]
        for column in columns:
            column.flags.writeable = False
        object.__setattr__(self, "_table", WaypointTable(starts, columns[0], columns[1], columns[2],
                                                         self._anchor_heading, self._sharpness, piece_length_arr,
                                                         0.0, self._length))
        # projection aids: the sharpest curvature of each piece and within 1 m of it (it bounds
        # the descent's steps), and samples of every piece, denser where it bends more
        sharpest = np.abs(np.array(sharpness)) * piece_length_arr
        ends = starts + piece_length_arr
        near = (starts[None, :] <= ends[:, None] + 1.0) & (ends[None, :] >= starts[:, None] - 1.0)
        nearby_sharpest = np.where(near, sharpest[None, :], 0.0).max(axis=1)
        object.__setattr__(self, "_step_limit", 0.25 / np.maximum(nearby_sharpest, 0.25))
        grids = []
        for start, length, kappa in zip(starts, piece_length_arr, sharpest, strict=True):
            if length > 0.0:
                spacing = min(0.05, 0.1 / max(kappa, 1e-12))
                grids.append(start + np.linspace(0.0, length, max(math.ceil(length / spacing), 1) + 1))
        object.__setattr__(self, "_grid_s", tuple(grids))
        object.__setattr__(self, "_grid_points", self.sample(np.concatenate(grids))[0])
        self._step_limit.flags.writeable = False
        self._grid_points.flags.writeable = False

    def _validated_points(self) -> np.ndarray:
        try:
            points = np.array(self.points, dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError("waypoints must be a list of [x, y] pairs") from None
        if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 2:
            raise ScenarioError(f"waypoints must have shape (n >= 2, 2); got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ScenarioError("waypoints must be finite")
        steps = np.hypot(*np.diff(points, axis=0).T)
        repeated = np.flatnonzero(steps <= 1e-9)
        if repeated.size:
            j = int(repeated[0])
            raise ScenarioError(f"waypoints {j} and {j + 1} coincide; consecutive waypoints must differ")
        points.flags.writeable = False
        return points

    @property
    def length(self) -> float:
        return self._length

    @property
    def s_min(self) -> float:
        return 0.0

    @property
    def s_max(self) -> float:
        return self._length

    def _piece(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.piece_start, s, side="right") - 1, 0, len(self._kind) - 1)

    @property
    def table(self) -> WaypointTable:
        return self._table

    def project(self, points: Any, s_hint: Any = None, *, window: float = 1.0) -> np.ndarray:
        q = np.asarray(points, dtype=float).reshape(-1, 2)
        if s_hint is not None:
            hint = np.asarray(s_hint, dtype=float).reshape(-1)
            lower = np.clip(hint - window, 0.0, self._length)
            upper = np.clip(hint + window, 0.0, self._length)
            return self._descend(q, np.clip(hint, lower, upper), lower, upper)
        # global: descend from the nearest sample of every piece, keep the closest result
        starts = self._nearest_sample_per_piece(q)
        n, pieces = starts.shape
        rows = np.repeat(q, pieces, axis=0)
        # each descent stays on its own piece (a minimum elsewhere is another piece's business)
        lower = np.tile([grid[0] for grid in self._grid_s], n)
        upper = np.tile([min(grid[-1], self._length) for grid in self._grid_s], n)
        found = self._descend(rows, starts.reshape(-1), lower, upper)
        gap = rows - self.sample(found)[0]
        best = np.argmin(np.einsum("ij,ij->i", gap, gap).reshape(n, pieces), axis=1)
        return found.reshape(n, pieces)[np.arange(n), best]

    def _nearest_sample_per_piece(self, q: np.ndarray) -> np.ndarray:
        """Arc length ``(N, P)`` of the sample nearest to each point within each non-empty piece."""
        out = np.empty((len(q), len(self._grid_s)))
        chunk = max(1, 2_000_000 // len(self._grid_points))
        for first in range(0, len(q), chunk):
            block = q[first:first + chunk]
            gap = block[:, None, :] - self._grid_points[None, :, :]
            dist2 = np.einsum("nij,nij->ni", gap, gap)
            offset = 0
            for k, grid in enumerate(self._grid_s):
                out[first:first + chunk, k] = grid[np.argmin(dist2[:, offset:offset + len(grid)], axis=1)]
                offset += len(grid)
        return out

    def _descend(self, q: np.ndarray, start: np.ndarray, lower: np.ndarray, upper: np.ndarray
                 ) -> np.ndarray:
        """Local minimum of ``|q - p(s)|^2`` reached from ``start`` by a monotone descent in
        ``[lower, upper]``.

        Each step is a Newton step (second derivative ``1 - c_c y1``) where that is positive,
        else a gradient step ``s1``, at most ``0.25 / max(kappa, 0.25)`` long, ``kappa`` being
        the sharpest curvature within 1 m, so that it cannot hop over a hill of the distance. A
        step that does not decrease the distance is halved (except Newton steps below 1e-6 m on a
        convex stretch, whose decrease rounding may hide). So the result is the local minimum
        downhill of ``start``.
        """

        def evaluate(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            p, theta_c, c_c, _ = self.sample(s)
            dx, dy = q[:, 0] - p[:, 0], q[:, 1] - p[:, 1]
            cos_c, sin_c = np.cos(theta_c), np.sin(theta_c)
            s1 = cos_c * dx + sin_c * dy
            bend = 1.0 - c_c * (-sin_c * dx + cos_c * dy)
            convex = bend > 1e-9
            step = np.where(convex, s1 / np.where(convex, bend, 1.0), s1)
            limit = self._step_limit[self._piece(s)]
            return dx * dx + dy * dy, np.clip(step, -limit, limit), convex

        s = np.clip(start, lower, upper)
        dist2, step, convex = evaluate(s)
        scale = np.ones(len(s))
        active = np.ones(len(s), dtype=bool)
        for _ in range(400):
            trial = np.clip(s + scale * step, lower, upper)
            active &= np.abs(trial - s) > 1e-15 * (1.0 + np.abs(s))
            if not np.any(active):
                break
            trial_dist2, trial_step, trial_convex = evaluate(trial)
            accept = active & ((trial_dist2 <= dist2) | (convex & (np.abs(trial - s) < 1e-6)))
            s = np.where(accept, trial, s)
            dist2 = np.where(accept, trial_dist2, dist2)
            step = np.where(accept, trial_step, step)
            convex = np.where(accept, trial_convex, convex)
            scale = np.where(accept, 1.0, 0.5 * scale)
        return s


# ---------------------------------------------------------------------------------------------
# The paths as laws of the arc length (lowered with the controllers that follow them)
# ---------------------------------------------------------------------------------------------


class LineTable(NamedTuple):
    """A :class:`LinePath` as its sample law reads it: the point of ``s = 0``, the unit travel
    direction, the heading, and the ends (``-inf``, ``inf``)."""

    x0: float
    y0: float
    ux: float
    uy: float
    heading: float
    s_min: float
    s_max: float


class CircleTable(NamedTuple):
    """A :class:`CirclePath`: centre, radius, sense (+1 counter-clockwise) and the ends."""

    cx: float
    cy: float
    radius: float
    sense: float
    s_min: float
    s_max: float


class WaypointTable(NamedTuple):
    """A :class:`WaypointPath`: per piece (``P`` of them, each array of shape ``(P,)``) its start
    arc length, kind (0 segment, 1 spiral in, 2 spiral out, as floats), anchor point and heading,
    sharpness and length; and the ends ``0``, ``length``."""

    piece_start: np.ndarray
    kind: np.ndarray
    anchor_x: np.ndarray
    anchor_y: np.ndarray
    anchor_heading: np.ndarray
    sharpness: np.ndarray
    piece_length: np.ndarray
    s_min: float
    s_max: float


@law
def line_sample(s: Any, table: LineTable) -> tuple[Any, Any, Any, Any, Any]:
    """``(x, y, theta_c, c_c, g_c)`` of a line at arc length ``s``."""
    return table.x0 + s * table.ux, table.y0 + s * table.uy, table.heading, 0.0, 0.0


@law
def circle_sample(s: Any, table: CircleTable) -> tuple[Any, Any, Any, Any, Any]:
    """``(x, y, theta_c, c_c, g_c)`` of a circle at arc length ``s`` (``s = 0`` at ``centre +
    (radius, 0)``; not wrapped)."""
    phi = table.sense * s / table.radius
    return (table.cx + table.radius * xp.cos(phi), table.cy + table.radius * xp.sin(phi),
            phi + table.sense * (0.5 * xp.pi), table.sense / table.radius, 0.0)


@law
def unit_clothoid(sigma: Any, sharpness: Any) -> tuple[Any, Any]:
    """``(int_0^sigma cos(k t^2/2) dt, int_0^sigma sin(k t^2/2) dt)`` for the signed sharpness
    ``k``; where ``k = 0``, the straight line ``(sigma, 0)``."""
    magnitude = xp.abs(sharpness)
    curved = magnitude > 0.0
    scale = xp.sqrt(xp.where(curved, magnitude, 1.0) / xp.pi)
    fresnel_s, fresnel_c = xp.fresnel(scale * sigma)
    sign = xp.where(sharpness > 0.0, 1.0, -1.0)
    return xp.where(curved, fresnel_c / scale, sigma), xp.where(curved, sign * fresnel_s / scale, 0.0)


@law
def waypoint_sample(s: Any, table: WaypointTable) -> tuple[Any, Any, Any, Any, Any]:
    """``(x, y, theta_c, c_c, g_c)`` of a waypoint path at arc length ``s``: the piece whose start
    is the last at or before ``s`` (the first piece before the start); spiral-out pieces are
    evaluated backwards from their end (curvature ``-k`` times the length remaining)."""
    kind = table.kind[0] + 0.0 * s
    start = table.piece_start[0] + 0.0 * s
    k = table.sharpness[0] + 0.0 * s
    theta0 = table.anchor_heading[0] + 0.0 * s
    ax = table.anchor_x[0] + 0.0 * s
    ay = table.anchor_y[0] + 0.0 * s
    length = table.piece_length[0] + 0.0 * s
    for j in range(1, len(table.piece_start)):
        later = s >= table.piece_start[j]
        kind = xp.where(later, table.kind[j], kind)
        start = xp.where(later, table.piece_start[j], start)
        k = xp.where(later, table.sharpness[j], k)
        theta0 = xp.where(later, table.anchor_heading[j], theta0)
        ax = xp.where(later, table.anchor_x[j], ax)
        ay = xp.where(later, table.anchor_y[j], ay)
        length = xp.where(later, table.piece_length[j], length)
    sigma = s - start
    out = kind == 2.0
    remaining = length - sigma
    along, across = unit_clothoid(xp.where(out, remaining, sigma), xp.where(out, -k, k))
    sign = xp.where(out, -1.0, 1.0)
    cos0 = xp.cos(theta0)
    sin0 = xp.sin(theta0)
    return (ax + sign * (cos0 * along - sin0 * across), ay + sign * (sin0 * along + cos0 * across),
            xp.where(out, theta0 - 0.5 * k * (remaining * remaining), theta0 + 0.5 * k * (sigma * sigma)),
            xp.where(out, k * remaining, k * sigma), xp.where(out, -k, k))


LinePath.sample_law = line_sample
CirclePath.sample_law = circle_sample
WaypointPath.sample_law = waypoint_sample
