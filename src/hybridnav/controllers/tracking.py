"""Trajectory tracking with limit-cycle avoidance, hard or regularized switching (Benzerrouk,
Adouane, Martinet et al. ~2009; docs/seed000_001.md#paper-001-the-model).

Architecture ``tracking_limit_cycle``: a reference path (a line or smoothed waypoints,
:mod:`hybridnav.paths`) is tracked through the robot's projection onto it; circular obstacles
(polygons and segments by their bounding circle, as in :mod:`hybridnav.controllers.reactive`) are
avoided on Kim & Kim limit cycles (:func:`~hybridnav.controllers.limit_cycle.limit_cycle_field`).

Controllers (docs/seed000_001.md §1.1)
-----------------------
``tracking`` (TT)
    Errors to the projection ``(x_t, y_t, theta_c)``: ``e = (x_t - x) sin theta_c -
    (y_t - y) cos theta_c`` (the lateral offset, positive left of travel) and
    ``theta~ = theta ⊖ theta_c``. Law ``v = K``, ``u = -k1 v e sin(theta~)/theta~ - k2 |v| theta~``
    (:func:`tracking_input`), plus the curvature feed-forward ``c_c v cos(theta~)/(1 - c_c e)``
    (zero on a line) so that ``V_TT = k1 e^2/2 + theta~^2/2`` has ``dV_TT/dt = -k2 |v| theta~^2``
    on curved references too.
``avoidance`` (OA)
    Limit cycle of radius ``R_c = R_s + cycle_margin`` about the obstacle, ``v = K``,
    ``omega = K_p (theta_d ⊖ theta)`` (+ ``dtheta_d/dt`` when ``heading_feedforward``; the paper's
    scene's "OA omega = 8 (theta_d ⊖ theta)" has none). Direction from the signed distance of the
    obstacle centre to the reference: clockwise (passing on the left) when the centre is right of,
    or on, the path; counter-clockwise otherwise. Logged Lyapunov function
    ``V_OA = theta_e^2 / 2`` (the heading error to the field).
``go_to_goal`` (GTG, regularized only)
    To the virtual target ``P``: ``v = K_v e cos(theta~)``,
    ``u = K_v cos(theta~) sin(theta~) + K_theta tanh(k_theta theta~)`` with
    ``K_v = v_max / (1 + e)`` (:func:`go_to_goal_input`); within ``delta_P`` of ``P``: ``v = 0``,
    ``u = K_theta tanh(k_theta (theta_c ⊖ theta))`` (align with the path at ``P``). Logged
    Lyapunov function ``V_G = e^2/2 + theta~^2/2 + pi^2/2`` while ``e > delta_P`` and
    ``e^2/2 + (theta_c ⊖ theta)^2/2`` within ``delta_P`` (:func:`go_to_goal_lyapunov`): the
    constant ``pi^2/2`` bounds the heading term, so the function is non-increasing across the
    change of phase (the robot never leaves the ``delta_P`` disc once in it: it stops there).

Virtual target and end point (docs/seed000_001.md §1.2)
----------------------------------------
``R_s = R_O + xi``. ``P`` is the first path point downstream of the obstacle's projection at
distance ``R_s + epsilon`` from its centre ``Q`` (the path end if there is none;
:func:`virtual_target`). The end point is the tangency point of the tangent through ``P`` to
the circle ``(Q, R_s)``: ``theta_end = theta_2 + theta_1`` clockwise, ``theta_2 - theta_1``
counter-clockwise [R], ``theta_1 = arccos(R_s / |P - Q|)``, ``theta_2`` the polar angle of ``P``
(:func:`end_point`).

Automata (docs/seed000_001.md §1.3), transitions in priority order
---------------------------------------------------
``switching: hard`` (Fig. 5): ``obstacle_cleared`` OA -> TT when ``D_RO > R_s``;
``obstacle_detected`` TT -> OA when ``D_RO <= R_s`` (the nearest such obstacle).

``switching: regularized`` (Fig. 6): ``end_point_passed`` OA -> GTG when the robot's polar angle
about ``Q`` has passed ``theta_end`` (by at most a quarter turn: ``0 <= dir (theta_end ⊖ phi) <=
pi/2``; memoryless, and equivalent to "passes" for a robot that entered upstream) or, with
``delta_end`` set, when ``|p - p_end| <= delta_end``; ``new_obstacle`` GTG -> OA when another
obstacle is within its ``R_s`` and ahead; ``target_reached`` GTG -> TT when
``|p - P| <= delta_P`` and ``V_TT <= max(V_in, V_floor)`` (reset ``V_in := V_TT``; the floor,
``k1 delta_P^2`` by default, only matters when ``V_in`` is below it, e.g. for a start on the
path: there the MLF condition holds up to ``V_floor``); ``obstacle_detected``
TT -> OA when ``D_RO <= R_s`` and the obstacle is ahead (its projection on the path is beyond the
robot's). ``V_in`` starts at ``V_TT(z0)``.

Both: ``goal_reached`` first for a waypoint reference: the path end is reached when the robot is
within ``goal_radius`` of it or has passed it (its projection is the end and it is ahead of it);
the robot then stops (mode ``at_goal``). A line has no end (no ``at_goal`` mode).

Controller memory ``z``: the avoided obstacle's index and direction (+1 clockwise), ``P``, the
path heading at ``P``, ``theta_end`` and ``V_in``, all set by resets (the robot state is never
reset).

Definition
----------
The architecture is declared once (:func:`tracking_definition`: hard or regularized, a line or a
waypoint reference); its flows, guards, resets, details and Lyapunov functions are laws (see
:mod:`hybridnav.laws`), lowered to NumPy, Python floats and compiled kernels. The direction,
``P``, the path heading at ``P`` and ``theta_end`` depend only on the obstacle and the path, so
they are computed once per obstacle (:func:`tracking_params`) and a reset copies them. The
robot's projection onto a line is a law; onto a waypoint path (clothoid blends, found by a
global search) it is the controller's perception, computed by :meth:`hybridnav.paths.Path.project`,
so such a scenario runs on the NumPy engine.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import model_validator

from hybridnav.controllers._path_spec import PathSpec
from hybridnav.controllers._registry import (
    ControllerConfig,
    RobotBuild,
    register_controller,
)
from hybridnav.controllers.limit_cycle import (
    desired_heading_rate,
    heading_error,
    limit_cycle_field,
)
from hybridnav.controllers.reactive import obstacle_circles
from hybridnav.hybrid import Context, DefinedController
from hybridnav.laws import Definition, ModeDef, Stage, TransitionDef, law, xp
from hybridnav.paths import LinePath, Path
from hybridnav.fields import (
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
)
__all__ = [
    "TRACKING_LIMIT_CYCLE",
    "TrackingLimitCycleConfig",
    "TrackingLimitCycleGains",
    "TrackingParams",
    "end_point",
    "go_to_goal_input",
    "go_to_goal_lyapunov",
    "tracking_definition",
    "tracking_errors",
    "tracking_input",
    "tracking_lyapunov",
    "tracking_params",
    "virtual_target",
]

_GTG_OFFSET = 0.5 * math.pi**2  # bound of theta~^2/2: V_G's approach-phase offset


# ---------------------------------------------------------------------------------------------
# Control laws (laws: lowered with the definitions below; no branches on values)
# ---------------------------------------------------------------------------------------------


def tracking_errors(x: Any, y: Any, theta: Any, x_t: Any, y_t: Any, theta_c: Any, xp: Any) -> tuple[Any, Any]:
    """Lateral and heading errors to a reference point (docs/seed000_001.md §1.1).

    Parameters
    ----------
    x, y, theta : array of shape (N,)
        Robot pose.
    x_t, y_t, theta_c : array of shape (N,)
        Reference point and path heading there.
    xp : namespace

    Returns
    -------
    e : array of shape (N,)
        ``(x_t - x) sin theta_c - (y_t - y) cos theta_c`` (m), positive left of travel.
    theta_err : array of shape (N,)
        ``theta ⊖ theta_c`` in (-pi, pi].
    """
    e = (x_t - x) * xp.sin(theta_c) - (y_t - y) * xp.cos(theta_c)
    return e, xp.wrap_angle(theta - theta_c)


def tracking_input(e: Any, theta_err: Any, speed: Any, k1: Any, k2: Any, curvature: Any, xp: Any) -> tuple[Any, Any]:
    """Trajectory-tracking law ``v = K``, ``u = -k1 v e sin(theta~)/theta~ - k2 |v| theta~`` plus
    the curvature feed-forward ``c_c v cos(theta~) / (1 - c_c e)``.

    Parameters
    ----------
    e, theta_err : array of shape (N,)
        From :func:`tracking_errors`.
    speed : float
        ``K`` (m/s).
    k1, k2 : float
        Gains.
    curvature : float or array of shape (N,)
        Path curvature ``c_c`` at the reference point (1/m), 0 for a line.
    xp : namespace

    Returns
    -------
    v : float
    u : array of shape (N,)
        Turn rate (rad/s).
    """
    u = (-k1 * speed * e * xp.sinc(theta_err / xp.pi) - k2 * abs(speed) * theta_err
         + curvature * speed * xp.cos(theta_err) / (1.0 - curvature * e))
    return speed, u


def tracking_lyapunov(e: Any, theta_err: Any, k1: Any) -> Any:
    """``V_TT = k1 e^2 / 2 + theta~^2 / 2``, shape ``(N,)``."""
    return 0.5 * k1 * e**2 + 0.5 * theta_err**2


def go_to_goal_input(x: Any, y: Any, theta: Any, goal_x: Any, goal_y: Any, v_max: Any, K_theta: Any, k_theta: Any,
                     xp: Any) -> tuple[Any, Any, Any, Any]:
    """Go-to-goal law (docs/seed000_001.md §1.1): ``v = K_v e cos(theta~)``,
    ``u = K_v cos(theta~) sin(theta~) + K_theta tanh(k_theta theta~)``, ``K_v = v_max / (1 + e)``.

    Parameters
    ----------
    x, y, theta : array of shape (N,)
        Robot pose.
    goal_x, goal_y : array of shape (N,) or float
        The goal.
    v_max, K_theta, k_theta : float
        Gains.
    xp : namespace

    Returns
    -------
    v, u : array of shape (N,)
    e : array of shape (N,)
        Distance to the goal.
    theta_err : array of shape (N,)
        ``atan2(e_y, e_x) ⊖ theta``.
    """
    ex = goal_x - x
    ey = goal_y - y
    e = xp.sqrt(ex**2 + ey**2)
    theta_err = xp.atan2(ey * xp.cos(theta) - ex * xp.sin(theta), ex * xp.cos(theta) + ey * xp.sin(theta))
    gain = v_max / (1.0 + e)
    c = xp.cos(theta_err)
    return gain * e * c, gain * c * xp.sin(theta_err) + K_theta * xp.tanh(k_theta * theta_err), e, theta_err


def go_to_goal_lyapunov(e: Any, theta_err: Any, heading_to_path: Any, at_target: Any) -> Any:
    """``V_G``: ``e^2/2 + theta~^2/2 + pi^2/2`` on the way, ``e^2/2 + (theta_c ⊖ theta)^2/2`` at
    ``P`` (see the module documentation).

    Parameters
    ----------
    e, theta_err : ndarray of shape (N,)
        Distance and bearing error to ``P``.
    heading_to_path : ndarray of shape (N,)
        ``theta_c ⊖ theta`` at ``P``.
    at_target : ndarray of bool of shape (N,)
        ``e <= delta_P``.

    Returns
    -------
    ndarray of shape (N,)
    """
    return xp.where(at_target, 0.5 * e**2 + 0.5 * heading_to_path**2, 0.5 * e**2 + 0.5 * theta_err**2 + _GTG_OFFSET)


def end_point(qx: Any, qy: Any, px: Any, py: Any, R_s: Any, direction: Any, xp: Any) -> tuple[Any, Any, Any]:
    """Tangency point on the circle ``(Q, R_s)`` of the tangent through ``P`` (docs/seed000_001.md §1.2).

    ``theta_1 = arccos(R_s / |P - Q|)`` (``= arctan(sqrt((R_s + eps)^2 - R_s^2) / R_s)`` when
    ``|P - Q| = R_s + eps``), ``theta_2 = atan2(P - Q)``, ``theta_end = theta_2 + direction
    theta_1`` (clockwise: ``direction = +1``).

    Parameters
    ----------
    qx, qy : array of shape (N,)
        Obstacle centre.
    px, py : array of shape (N,)
        Virtual target, ``|P - Q| > R_s``.
    R_s : array of shape (N,)
        Detection radius.
    direction : array of shape (N,)
        +1 clockwise, -1 counter-clockwise.
    xp : namespace

    Returns
    -------
    x_end, y_end, theta_end : array of shape (N,)
    """
    dx = px - qx
    dy = py - qy
    dist = xp.sqrt(dx**2 + dy**2)
    theta_1 = xp.atan2(xp.sqrt(dist**2 - R_s**2), R_s)
    theta_end = xp.atan2(dy, dx) + direction * theta_1
    return qx + R_s * xp.cos(theta_end), qy + R_s * xp.sin(theta_end), theta_end


# The laws above take their namespace as the argument ``xp`` (``go_to_goal_lyapunov`` reads the
# module's); marked as laws they are lowered along with the definitions below.
for _fn in (tracking_errors, tracking_input, tracking_lyapunov, go_to_goal_input, go_to_goal_lyapunov, end_point):
    law(_fn)
del _fn


def virtual_target(path: Path, qx: np.ndarray, qy: np.ndarray, radius: np.ndarray, *,
                   step: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The virtual target ``P``: first path point downstream of the projection of ``Q`` at
    distance ``radius`` (``R_s + epsilon``) from ``Q``; the path end if there is none.

    Parameters
    ----------
    path : Path
    qx, qy : ndarray of shape (N,)
        Obstacle centres.
    radius : ndarray of shape (N,)
        ``R_s + epsilon``.
    step : float
        Spacing (m) of the forward search, refined by bisection to machine precision.

    Returns
    -------
    point : ndarray of shape (N, 2)
    s : ndarray of shape (N,)
        Its arc length.
    """
    q = np.stack([qx, qy], axis=1)
    s_q = path.project(q)
    reach = 4.0 * float(np.max(radius)) + 1.0
    offsets = np.arange(0.0, reach + step, step)
    cand = path.clamp(s_q[:, None] + offsets[None, :])
    dist = np.hypot(*(path.point(cand) - q[:, None, :]).transpose(2, 0, 1))
    outside = dist >= radius[:, None]
    found = outside.any(axis=1)
    first = np.argmax(outside, axis=1)
    hi = cand[np.arange(len(q)), first]
    lo = np.where(first > 0, cand[np.arange(len(q)), np.maximum(first - 1, 0)], hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        out = np.hypot(*(path.point(mid) - q).T) >= radius
        hi = np.where(out, mid, hi)
        lo = np.where(out, lo, mid)
    s = np.where(found, hi, path.s_max)  # a line always has a crossing within the search
    return path.point(s), s


# ---------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------


class TrackingLimitCycleGains(StrictModel):
    """Gains of ``tracking_limit_cycle`` (docs/seed000_001.md §1.1, §1.4 [D] defaults).

    Attributes
    ----------
    k1, k2 : float
        Tracking gains; default 2, 2.
    Kp : float
        Heading gain of the limit-cycle follower (1/s); default 8.
    heading_feedforward : bool
        Add ``dtheta_d/dt`` to the avoidance turn rate (docs/seed000_001.md §0.3); default False (docs/seed000_001.md §1.4).
    xi : float
        Safety distance (robot size + margin), ``R_s = R_O + xi`` (m); default 0.3.
    epsilon : float
        Virtual target at ``R_s + epsilon`` from the obstacle centre (m); default 0.3.
    cycle_margin : float
        ``R_c = R_s + cycle_margin`` (m); default 0 (``R_c = R_s``, docs/seed000_001.md §1.2 [R]).
    v_max : float
        Go-to-goal speed scale, ``K_v = v_max / (1 + e)`` (m/s); default 0.5.
    K_theta, k_theta : float
        Go-to-goal heading gains; default 2, 2.
    delta_P : float
        Radius (m) within which ``P`` counts as reached; default 0.05.
    delta_end : float or None
        Optional radius (m) about the end point that also ends the avoidance; default None (off).
    V_floor : float or None
        Floor of the re-entry test ``V_TT <= max(V_in, V_floor)``; default None: ``k1 delta_P^2``,
        the tracking value of a robot within ``delta_P`` of ``P`` whose heading is within
        ``sqrt(k1) delta_P`` of the path's. Without it a robot that starts on the path
        (``V_in = 0``) could never return to tracking: it stops at ``P`` up to ``delta_P`` off the
        path, and the alignment only approaches its ``V_TT`` from above.
    """

    k1: PositiveFloat = 2.0
    k2: PositiveFloat = 2.0
    Kp: PositiveFloat = 8.0
    heading_feedforward: bool = False
    xi: NonNegativeFloat = 0.3
    epsilon: PositiveFloat = 0.3
    cycle_margin: NonNegativeFloat = 0.0
    v_max: PositiveFloat = 0.5
    K_theta: PositiveFloat = 2.0
    k_theta: PositiveFloat = 2.0
    delta_P: PositiveFloat = 0.05
    delta_end: PositiveFloat | None = None
    V_floor: NonNegativeFloat | None = None


@register_controller
class TrackingLimitCycleConfig(ControllerConfig):
    """``tracking_limit_cycle``: track ``reference`` at ``speed`` with limit-cycle avoidance;
    ``switching: hard`` (the paper's Fig. 5, docs/seed000_001.md §1.3) or ``regularized`` (Fig. 6, go-to-goal to a virtual target).
    A waypoint reference ends: ``goal_radius`` (default 0.05 m) about its last point."""

    type: Literal["tracking_limit_cycle"]
    reference: PathSpec
    speed: PositiveFloat
    switching: Literal["hard", "regularized"]
    goal_radius: PositiveFloat = 0.05
    gains: TrackingLimitCycleGains = TrackingLimitCycleGains()

    required = ("reference", "speed", "switching")

    @model_validator(mode="after")
    def _open_reference(self) -> TrackingLimitCycleConfig:
        if self.reference.circle is not None:
            raise ValueError("a circle reference is not supported by tracking_limit_cycle (obstacles are ordered "
                             "along an open path: give 'line' or 'waypoints')")
        return self

    def goal_point(self) -> tuple[float, float] | None:
        if self.reference.waypoints is None:
            return None
        end = self.reference.waypoints[-1]
        return (end[0], end[1])

    examples: ClassVar[tuple[dict[str, Any], ...]] = (
        {"reference": {"line": [0.0, 1.0, 0.0]}, "speed": 0.5, "switching": "regularized"},
        {"reference": {"line": [0.3, 1.0, -0.2]}, "speed": 0.4, "switching": "hard",
         "gains": {"heading_feedforward": True, "delta_end": 0.1}},
    )

    #: the definition of the examples (a line, regularized); :func:`tracking_definition` gives each
    #: configuration's own
    definition: ClassVar[Definition]

    def params(self, robot: RobotBuild) -> TrackingParams:
        return tracking_params(self, robot.world)

    def build(self, robot: RobotBuild) -> DefinedController:
        definition = tracking_definition(self.switching == "regularized", self.reference.line is None)
        _, ids = obstacle_circles(robot.world)
        if self.reference.line is not None:
            return DefinedController(definition, self.params(robot), self, labels=ids)
        return _WaypointTracking(definition, self.params(robot), self, self.reference.build(), labels=ids)


# ---------------------------------------------------------------------------------------------
# Architecture: the laws over (x, z, y, p)
# ---------------------------------------------------------------------------------------------


class TrackingParams(NamedTuple):
    """The laws' parameters.

    ``line_x0, line_y0, line_ux, line_uy, line_heading``: the point of ``s = 0``, the unit travel
    direction and the heading of a line reference (a waypoint reference is projected by the perception
    instead). ``obstacles``, shape ``(M, 9)``: one row ``(x_O, y_O, R_s, s_O, direction, P_x, P_y,
    theta_P, theta_end)`` per obstacle -- its centre, detection radius, the arc length of its projection onto the path,
    the avoidance direction (+1 clockwise), the virtual target ``P``, the path heading at ``P``
    and the end angle; all fixed by the path and the obstacle, so computed once
    (:func:`tracking_params`).
    """

    speed: float
    k1: float
    k2: float
    Kp: float
    heading_feedforward: float
    cycle_margin: float
    v_max: float
    K_theta: float
    k_theta: float
    delta_P: float
    delta_end: float
    V_floor: float
    goal_radius: float
    end_x: float
    end_y: float
    s_end: float
    line_x0: float
    line_y0: float
    line_ux: float
    line_uy: float
    line_heading: float
    obstacles: np.ndarray


_OBST, _DIR, _PX, _PY, _PHEAD, _THEND, _VIN = range(7)

#: The perception of a waypoint reference: ``y.path = (s, x_t, y_t, theta_c, c_c)``, the robot's
#: projection onto the path.
PATH_PROJECTION = Stage("path_projection", "path")


@law
def reference_point(x: Any, y: Any, p: TrackingParams) -> tuple[Any, Any, Any, Any, Any]:
    """The robot's projection onto the path: arc length ``s``, point ``(x_t, y_t)``, heading
    ``theta_c`` and curvature ``c_c``. A line is projected here; a waypoint path's projection is
    the perception ``y.path`` (the same five numbers)."""
    if y is not None:
        return y.path[0], y.path[1], y.path[2], y.path[3], y.path[4]
    s = (x[0] - p.line_x0) * p.line_ux + (x[1] - p.line_y0) * p.line_uy
    return s, p.line_x0 + s * p.line_ux, p.line_y0 + s * p.line_uy, p.line_heading + 0.0 * s, 0.0 * s


@law
def tracking_state(x: Any, y: Any, p: TrackingParams) -> tuple[Any, Any, Any]:
    """``(e, theta~, c_c)`` at the robot's projection."""
    _, x_t, y_t, theta_c, curvature = reference_point(x, y, p)
    e, theta_err = tracking_errors(x[0], x[1], x[2], x_t, y_t, theta_c, xp)
    return e, theta_err, curvature


@law
def tracking_value(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """``V_TT`` (any mode)."""
    e, theta_err, _ = tracking_state(x, y, p)
    return tracking_lyapunov(e, theta_err, p.k1)


@law
def avoided_obstacle(z: Any, p: TrackingParams) -> tuple[Any, Any, Any]:
    """Centre and detection radius ``R_s`` of the obstacle ``z[0]`` (zeros without obstacles)."""
    cx = 0.0 * z[0]
    cy = 0.0 * z[0]
    r_s = 0.0 * z[0]
    j = 0.0
    for k in range(p.obstacles.shape[0]):
        here = xp.maximum(z[0], 0.0) == j
        cx = xp.where(here, p.obstacles[k, 0], cx)
        cy = xp.where(here, p.obstacles[k, 1], cy)
        r_s = xp.where(here, p.obstacles[k, 2], r_s)
        j = j + 1.0
    return cx, cy, r_s


@law
def entering_obstacle(x: Any, z: Any, y: Any, p: TrackingParams, regularized: Any) -> tuple[Any, ...]:
    """The obstacle a robot starts avoiding: the nearest (smallest ``D_RO - R_s``, the first on
    ties) among those detected -- any (hard) or, regularized, one ahead (projecting beyond the
    robot) other than the one just avoided. Returns its index (-1 when none is detected), the
    largest ``R_s - D_RO`` (>= 0 exactly when one is), ``D_RO``, ``R_s`` and the memory it sets:
    direction, ``P_x``, ``P_y``, ``theta_P``, ``theta_end``."""
    s_robot = reference_point(x, y, p)[0]
    best = xp.inf + 0.0 * x[0]
    index = -1.0 + 0.0 * x[0]
    d_ro = 0.0 * x[0]
    r_s = 0.0 * x[0]
    direction = 0.0 * x[0]
    px = 0.0 * x[0]
    py = 0.0 * x[0]
    p_heading = 0.0 * x[0]
    theta_end = 0.0 * x[0]
    j = 0.0
    for k in range(p.obstacles.shape[0]):
        row = p.obstacles[k]
        distance = xp.hypot(x[0] - row[0], x[1] - row[1])
        gap = distance - row[2]
        allowed = ((row[3] > s_robot) & (z[0] != j)) | (regularized == 0.0)
        better = allowed & (gap < best)
        best = xp.where(better, gap, best)
        index = xp.where(better, j, index)
        d_ro = xp.where(better, distance, d_ro)
        r_s = xp.where(better, row[2], r_s)
        direction = xp.where(better, row[4], direction)
        px = xp.where(better, row[5], px)
        py = xp.where(better, row[6], py)
        p_heading = xp.where(better, row[7], p_heading)
        theta_end = xp.where(better, row[8], theta_end)
        j = j + 1.0
    index = xp.where(best <= 0.0, index, -1.0)
    return index, -best, d_ro, r_s, direction, px, py, p_heading, theta_end


# ------------------------------------------------------------------ flows and Lyapunov functions
@law
def tracking_flow(x: Any, z: Any, y: Any, p: TrackingParams) -> tuple[Any, ...]:
    e, theta_err, curvature = tracking_state(x, y, p)
    v, u = tracking_input(e, theta_err, p.speed, p.k1, p.k2, curvature, xp)
    return v + 0.0 * u, u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@law
def avoidance_field(x: Any, z: Any, p: TrackingParams) -> tuple[Any, Any, Any, Any, Any]:
    """Robot relative to the avoided obstacle, cycle radius ``R_c`` and the limit-cycle field."""
    cx, cy, r_s = avoided_obstacle(z, p)
    xs = x[0] - cx
    ys = x[1] - cy
    radius = r_s + p.cycle_margin
    f1, f2 = limit_cycle_field(xs, ys, radius, z[_DIR], xp)
    return xs, ys, radius, f1, f2


@law
def avoidance_flow(x: Any, z: Any, y: Any, p: TrackingParams) -> tuple[Any, ...]:
    xs, ys, radius, f1, f2 = avoidance_field(x, z, p)
    omega = p.Kp * heading_error(f1, f2, x[2], xp)
    rate = desired_heading_rate(xs, ys, x[2], p.speed, radius, z[_DIR], xp)
    omega = xp.where(p.heading_feedforward > 0.0, omega + rate, omega)
    return p.speed + 0.0 * omega, omega, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@law
def avoidance_lyapunov(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """``V_OA = theta_e^2 / 2``."""
    _, _, _, f1, f2 = avoidance_field(x, z, p)
    return 0.5 * heading_error(f1, f2, x[2], xp) ** 2


@law
def go_to_goal_terms(x: Any, z: Any, p: TrackingParams) -> tuple[Any, ...]:
    v, u, e, theta_err = go_to_goal_input(x[0], x[1], x[2], z[_PX], z[_PY], p.v_max, p.K_theta, p.k_theta, xp)
    to_path = xp.wrap_angle(z[_PHEAD] - x[2])
    return v, u, e, theta_err, to_path, e <= p.delta_P


@law
def go_to_goal_flow(x: Any, z: Any, y: Any, p: TrackingParams) -> tuple[Any, ...]:
    v, u, _, _, to_path, at_target = go_to_goal_terms(x, z, p)
    v = xp.where(at_target, 0.0, v)
    u = xp.where(at_target, p.K_theta * xp.tanh(p.k_theta * to_path), u)
    return v, u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@law
def go_to_goal_value(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    _, _, e, theta_err, to_path, at_target = go_to_goal_terms(x, z, p)
    return go_to_goal_lyapunov(e, theta_err, to_path, at_target)


@law
def avoided_index(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """Avoidance and go-to-goal have one Lyapunov function per obstacle (MLF compared per obstacle)."""
    return z[_OBST]


# ------------------------------------------------------------------ guards, resets, details
@law
def detected_hard(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """``obstacle_detected`` (hard): some obstacle has ``D_RO <= R_s``."""
    return entering_obstacle(x, z, y, p, 0.0)[1]


@law
def detected_ahead(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """``obstacle_detected`` / ``new_obstacle`` (regularized): one ahead, not the one just avoided."""
    return entering_obstacle(x, z, y, p, 1.0)[1]


@law
def enter_avoidance_hard(x: Any, z: Any, y: Any, p: TrackingParams) -> tuple[Any, ...]:
    index, _, _, _, direction, px, py, p_heading, theta_end = entering_obstacle(x, z, y, p, 0.0)
    return index, direction, px, py, p_heading, theta_end, z[_VIN]


@law
def enter_avoidance_ahead(x: Any, z: Any, y: Any, p: TrackingParams) -> tuple[Any, ...]:
    index, _, _, _, direction, px, py, p_heading, theta_end = entering_obstacle(x, z, y, p, 1.0)
    return index, direction, px, py, p_heading, theta_end, z[_VIN]


def _entering_detail(regularized: float) -> tuple[tuple[str, Any], ...]:
    """The detail fields of entering avoidance: (name, law) pairs over :func:`entering_obstacle`."""
    fields = {"obstacle": 0, "D_RO": 2, "R_s": 3, "direction": 4, "P_x": 5, "P_y": 6, "theta_end": 8}
    out = []
    for name, k in fields.items():
        namespace: dict[str, Any] = {"entering_obstacle": entering_obstacle, "__name__": __name__}
        exec(f"def entering_detail_{name}(x, z, y, p):\n    return entering_obstacle(x, z, y, p, {regularized!r})[{k}]\n",
             namespace)
        out.append((name, law(namespace[f"entering_detail_{name}"])))
    return tuple(out)


@law
def cleared_margin(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """``obstacle_cleared`` (hard): ``D_RO - R_s`` of the avoided obstacle."""
    cx, cy, r_s = avoided_obstacle(z, p)
    return xp.hypot(x[0] - cx, x[1] - cy) - r_s


@law
def avoided_d_ro(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    cx, cy, _ = avoided_obstacle(z, p)
    return xp.hypot(x[0] - cx, x[1] - cy)


@law
def avoided_r_s(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    return avoided_obstacle(z, p)[2]


@law
def polar_angle(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """The robot's polar angle ``phi`` about the avoided obstacle."""
    cx, cy, _ = avoided_obstacle(z, p)
    return xp.atan2(x[1] - cy, x[0] - cx)


@law
def end_passed_margin(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """``end_point_passed``: ``0 <= dir (theta_end ⊖ phi) <= pi/2``, or within ``delta_end`` of
    the end point (``delta_end = -inf``: off)."""
    cx, cy, r_s = avoided_obstacle(z, p)
    progress = z[_DIR] * xp.wrap_angle(z[_THEND] - polar_angle(x, z, y, p))
    passed = xp.minimum(progress, 0.5 * xp.pi - progress)
    x_end = cx + r_s * xp.cos(z[_THEND])
    y_end = cy + r_s * xp.sin(z[_THEND])
    return xp.maximum(passed, p.delta_end - xp.hypot(x[0] - x_end, x[1] - y_end))


@law
def target_reached_margin(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """``target_reached``: ``|p - P| <= delta_P`` and ``V_TT <= max(V_in, V_floor)``."""
    near = p.delta_P - xp.hypot(x[0] - z[_PX], x[1] - z[_PY])
    return xp.minimum(near, xp.maximum(z[_VIN], p.V_floor) - tracking_value(x, z, y, p))


@law
def reenter_tracking(x: Any, z: Any, y: Any, p: TrackingParams) -> tuple[Any, ...]:
    """``V_in := V_TT``, no obstacle avoided."""
    value = tracking_value(x, z, y, p)
    return -1.0 + 0.0 * value, z[_DIR], z[_PX], z[_PY], z[_PHEAD], z[_THEND], value


@law
def memory_theta_end(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    return z[_THEND]


@law
def memory_target_x(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    return z[_PX]


@law
def memory_target_y(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    return z[_PY]


@law
def memory_v_in(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    return z[_VIN]


@law
def v_floor(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    return p.V_floor + 0.0 * x[0]


@law
def path_end_distance(x: Any, z: Any, y: Any, p: TrackingParams) -> Any:
    """Distance to the path end; ``min(distance, goal_radius)`` once the robot has passed the end
    (its projection is the end and it is ahead of it), so that ``goal_reached`` holds there too."""
    s, x_t, y_t, theta_c, _ = reference_point(x, y, p)
    ahead = xp.cos(theta_c) * (x[0] - x_t) + xp.sin(theta_c) * (x[1] - y_t)
    distance = xp.hypot(x[0] - p.end_x, x[1] - p.end_y)
    passed = (s >= p.s_end) & (ahead > 0.0)
    return xp.where(passed, xp.minimum(distance, p.goal_radius), distance)


@law
def initial_memory(x: Any, p: TrackingParams) -> tuple[Any, ...]:
    """No obstacle avoided; ``V_in = V_TT(x0)`` (on a line; a waypoint reference's controller
    computes it from its perception)."""
    value = tracking_lyapunov(*tracking_state(x, None, p)[:2], p.k1)
    zero = 0.0 * value
    return -1.0 + zero, zero, zero, zero, zero, zero, value


def _label(index: float, labels: tuple[str, ...]) -> str:
    return labels[int(index)] if 0 <= int(index) < len(labels) else ""


def _entering_text(v: dict[str, float], labels: tuple[str, ...]) -> str:
    return (f"obstacle={_label(v['obstacle'], labels)} direction={'cw' if v['direction'] > 0 else 'ccw'} "
            f"D_RO={v['D_RO']:.4f} R_s={v['R_s']:.4f} P=({v['P_x']:.4f},{v['P_y']:.4f}) "
            f"theta_end={v['theta_end']:.4f}")


def _cleared_text(v: dict[str, float], labels: tuple[str, ...]) -> str:
    return f"cleared={_label(v['obstacle'], labels)} D_RO={v['D_RO']:.4f} > R_s={v['R_s']:.4f}"


def _end_text(v: dict[str, float], labels: tuple[str, ...]) -> str:
    return (f"obstacle={_label(v['obstacle'], labels)} polar_angle={v['polar_angle']:.4f} "
            f"theta_end={v['theta_end']:.4f} goal P=({v['P_x']:.4f},{v['P_y']:.4f})")


def _reentry_text(v: dict[str, float], labels: tuple[str, ...]) -> str:
    return f"V_TT={v['V_TT']:.6g} <= max(V_in={v['V_in']:.6g}, V_floor={v['V_floor']:.6g})"


def _make_definition(regularized: bool, ends: bool) -> Definition:
    """The automaton of Fig. 6 (``regularized``) or Fig. 5, with the path end as the goal when the
    reference has one (``ends``: a waypoint path, projected by the perception)."""
    tracking = ModeDef("tracking", tracking_flow, lyapunov=tracking_value)
    avoidance = ModeDef("avoidance", avoidance_flow, lyapunov=avoidance_lyapunov, lyapunov_key=avoided_index)
    if regularized:
        entering = TransitionDef(("tracking",), "avoidance", detected_ahead, "obstacle_detected",
                                 reset=enter_avoidance_ahead, detail=_ENTERING_AHEAD, detail_format=_entering_text)
        modes: tuple[ModeDef, ...] = (tracking, avoidance, ModeDef("go_to_goal", go_to_goal_flow,
                                                                   lyapunov=go_to_goal_value,
                                                                   lyapunov_key=avoided_index))
        transitions: tuple[TransitionDef, ...] = (
            TransitionDef(("avoidance",), "go_to_goal", end_passed_margin, "end_point_passed",
                          detail=(("obstacle", avoided_index), ("polar_angle", polar_angle),
                                  ("theta_end", memory_theta_end), ("P_x", memory_target_x),
                                  ("P_y", memory_target_y)), detail_format=_end_text),
            TransitionDef(("go_to_goal",), "avoidance", detected_ahead, "new_obstacle", reset=enter_avoidance_ahead,
                          detail=_ENTERING_AHEAD, detail_format=_entering_text),
            TransitionDef(("go_to_goal",), "tracking", target_reached_margin, "target_reached",
                          reset=reenter_tracking, detail=(("V_TT", tracking_value), ("V_in", memory_v_in),
                                                          ("V_floor", v_floor)), detail_format=_reentry_text),
            entering,
        )
    else:
        modes = (tracking, avoidance)
        transitions = (
            TransitionDef(("avoidance",), "tracking", cleared_margin, "obstacle_cleared",
                          detail=(("obstacle", avoided_index), ("D_RO", avoided_d_ro), ("R_s", avoided_r_s)),
                          detail_format=_cleared_text),
            TransitionDef(("tracking",), "avoidance", detected_hard, "obstacle_detected", reset=enter_avoidance_hard,
                          detail=_ENTERING_HARD, detail_format=_entering_text),
        )
    return Definition(
        type="tracking_limit_cycle",
        modes=modes,
        transitions=transitions,
        state_names=("obstacle", "direction", "target_x", "target_y", "target_heading", "theta_end", "V_in"),
        initial_state=initial_memory,
        goal_error=path_end_distance if ends else None,
        perception=(PATH_PROJECTION,) if ends else (),
        key_label=_label,
        n_keys=lambda p: max(1, len(p.obstacles)),
    )


_ENTERING_HARD = _entering_detail(0.0)
_ENTERING_AHEAD = _entering_detail(1.0)
_DEFINITIONS = {(r, e): _make_definition(r, e) for r in (False, True) for e in (False, True)}

#: The definition of ``tracking_limit_cycle`` on a line reference with ``switching: regularized``.
TRACKING_LIMIT_CYCLE = _DEFINITIONS[True, False]
TrackingLimitCycleConfig.definition = TRACKING_LIMIT_CYCLE


def tracking_definition(regularized: bool, ends: bool) -> Definition:
    """The definition for ``switching: regularized`` (else hard) and a reference with an end
    (waypoints; else a line)."""
    return _DEFINITIONS[bool(regularized), bool(ends)]


def tracking_params(config: TrackingLimitCycleConfig, world: Any) -> TrackingParams:
    """The laws' parameters of a configuration in ``world``: gains, the line, and per obstacle the
    data fixed at entry into avoidance (direction, virtual target, end angle; docs/seed000_001.md §1.2)."""
    g = config.gains
    path = config.reference.build()
    circles, _ = obstacle_circles(world)
    detection = circles[:, 2] + g.xi
    obstacles = np.zeros((0, 9))
    if len(circles):
        s_o = path.project(circles[:, :2])
        offset = path.signed_offset(circles[:, :2])
        direction = np.where(offset <= 0.0, 1.0, -1.0)  # right of, or on, the path: clockwise
        target, s_target = virtual_target(path, circles[:, 0], circles[:, 1], detection + g.epsilon)
        _, _, theta_end = end_point(circles[:, 0], circles[:, 1], target[:, 0], target[:, 1], detection, direction,
                                    xp)
        heading = path.heading(s_target)
        obstacles = np.column_stack([circles[:, 0], circles[:, 1], detection, s_o, direction, target[:, 0],
                                     target[:, 1], heading, theta_end])
    obstacles.flags.writeable = False
    if isinstance(path, LinePath):
        foot, direction_u = path.foot, path.direction
        line = (float(foot[0]), float(foot[1]), float(direction_u[0]), float(direction_u[1]),
                float(path.heading(np.zeros(1))[0]))
        end = (0.0, 0.0, math.inf)
    else:
        line = (0.0, 0.0, 1.0, 0.0, 0.0)
        end_point_xy = path.point(np.array(path.s_max))
        end = (float(end_point_xy[0]), float(end_point_xy[1]), float(path.s_max))
    return TrackingParams(
        speed=float(config.speed), k1=g.k1, k2=g.k2, Kp=g.Kp, heading_feedforward=1.0 if g.heading_feedforward else 0.0,
        cycle_margin=g.cycle_margin, v_max=g.v_max, K_theta=g.K_theta, k_theta=g.k_theta, delta_P=g.delta_P,
        delta_end=g.delta_end if g.delta_end is not None else -math.inf,
        V_floor=g.V_floor if g.V_floor is not None else g.k1 * g.delta_P**2,
        goal_radius=float(config.goal_radius), end_x=end[0], end_y=end[1], s_end=end[2], line_x0=line[0],
        line_y0=line[1], line_ux=line[2], line_uy=line[3], line_heading=line[4], obstacles=obstacles)


class _WaypointTracking(DefinedController):
    """The controller of a waypoint reference: the robots' projection onto the path is its
    perception ``y.path = (s, x_t, y_t, theta_c, c_c)``, found by :meth:`hybridnav.paths.Path.project`."""

    def __init__(self, definition: Definition, params: TrackingParams, config: Any, path: Path,
                 labels: tuple[str, ...] = ()):
        self.path = path
        super().__init__(definition, params, config, perceive={PATH_PROJECTION.name: lambda ctx: self.projection(ctx.x)},
                         labels=labels)

    def projection(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(s, x_t, y_t, theta_c, c_c)`` of robot states ``x (n, nx)``, each of shape ``(n,)``."""
        s = self.path.project(x[:, :2])
        point, heading, curvature, _ = self.path.sample(s)
        return s, point[:, 0], point[:, 1], heading, curvature

    def initial_state(self, x0: np.ndarray, ctx: Context) -> np.ndarray:
        z = np.zeros((x0.shape[0], self.definition.nz))
        z[:, _OBST] = -1.0
        y = self.definition.perceived({PATH_PROJECTION.name: self.projection(x0)})
        z[:, _VIN] = tracking_value(x0.T, z.T, y, self.params)
        return z
