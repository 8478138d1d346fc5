"""Egerstedt's navigation: go-to-goal, avoid-obstacle, blending and follow-wall (seed 002 §2.3).

The behaviours are designed for the point model ``p' = u`` and mapped to the unicycle. Here
``p`` is the robot centre (mapping ``pid``) or the offset point ``P`` at ``offset`` ahead of it
(mapping ``offset_point``); goal distances, the GTG Lyapunov function and the stop rule use it.

Point-model laws (docs/seed002.md §2.3; tags as there)

- **GTG** ``u_GTG = K(e) e``, ``e = x_g - p``, ``K = v0 (1 - exp(-a ||e||^2)) / ||e||`` [R]: the
  speed is ``v0`` far away and falls to zero at the goal. ``V = ||e||^2 / 2``.
- **AO** from the IR ring: each reading becomes a world-frame point ``p_i`` (the ray origin plus
  the range along the ray); every *sensed* point (reading below the sensor's maximum range) is a
  point obstacle pushing ``K_AO(d_i) (p - p_i)`` with ``K_AO(d) = c / (d (d^2 + eps))`` [R] and
  ``d_i = ||p - p_i||``. ``u_AO`` points along the sum of the pushes weighted with sim.I.am's
  per-sensor gains (``ao_weights``, all 1 for the Khepera III as in sim.I.am) and has the size of
  the nearest point's push, ``c / (d_min^2 + eps)`` [R]. (sim.I.am sums ``p_i - x`` over all rays,
  unsensed ones at maximum range included: that vector points forward when nothing is sensed,
  which would make "nothing sensed" look like a clear shot.) With nothing sensed the remembered
  wall point pushes instead (docs/seed002.md §2.3, "Pitfalls").
- **Blend** ``u = sigma u_GTG + (1 - sigma) u_AO``, ``sigma(Delta) = 1 - exp(-beta Delta)`` in [0, 1].
- **FW** along the wall estimated from the sensed points on the wall side only (docs/seed002.md §2.3, "Pitfalls"),
  within ``d_wall_max``: two or more points give the wall line through the two with the smallest
  readings, one point is circled, none leaves the remembered wall point to circle. With ``n`` the
  unit normal from the wall to ``p`` and ``d`` the distance,
  ``u_FW = v0 unit(R(±pi/2) n - k_fw (d - d_fw) n)``: the paper's ``alpha R(∓pi/2) u_AO`` with the
  wall normal for ``u_AO``, plus a term that holds the distance ``d_fw`` [R]. Clockwise is the
  geometric clockwise (obstacle on the right, ``R(-pi/2)``); the paper's eqs. 26-27 swap the labels.

Distances in the guards (``Delta``) are IR readings, as in sim.I.am: the smallest reading of the
ring, measured from the sensors (about the body surface). ``d_fw`` is from ``p`` to the wall.
"Clear shot" compares unit vectors: ``shot = <unit u_AO, unit u_GTG>``. An obstacle is
*blocking* when its nearest sensed point is nearer than the goal (by ``blocking_margin``).

Automaton (transitions in priority order; docs/seed002.md §2.3, Fig. 9 [R])

=====================  ============================================================  ===============
from                   guard (``reason``)                                            to
=====================  ============================================================  ===============
any                    ``||p - x_g|| <= goal_radius`` (``goal_reached``)             at_goal
GTG, blended           ``Delta < d_unsafe`` (``unsafe``); new episode                avoid_obstacle
FW                     ``Delta < d_unsafe`` (``unsafe``)                             avoid_obstacle
AO                     ``Delta > d_at_obstacle`` (``obstacle_cleared``)              go_to_goal
AO                     ``Delta >= d_safe`` and the goal nearer than the obstacle     go_to_goal
                       (``goal_closer_than_obstacle``)
AO                     ``d_safe <= Delta <= d_at_obstacle`` (``safe_distance``)      FW (episode side)
GTG, blended           ``Delta <= d_at_obstacle``, ``shot <= 0``, blocking           FW (direction rule)
                       (``at_obstacle``); new episode
FW                     ``||p - x_g|| < d_tau - progress_margin``,                    go_to_goal
                       ``shot > clear_shot_margin`` and the way to the goal seen free
                       (``progress_and_clear_shot``)
GTG                    ``Delta < d_blend`` and blocking (``obstacle_sensed``)        blended
blended                nothing sensed and the remembered point beyond ``d_wall_max``  go_to_goal
                       (``obstacle_cleared``)
blended                the goal nearer than the obstacle                             go_to_goal
                       (``goal_closer_than_obstacle``)
=====================  ============================================================  ===============

(without ``blending`` the blended rows and mode are absent). Direction rule: clockwise when
``<u_GTG, R(-pi/2) u_AO> > 0``, otherwise counter-clockwise. An *obstacle episode* starts when GTG
or blended enter FW or AO: ``d_tau := ||p - x_g||`` and the wall side is decided there (0 when the
episode starts in AO). AO hands back to FW on the episode's side (the direction rule if it has
none yet) and keeps ``d_tau``, so the progress test refers to where the robot met the obstacle.
Leaving FW or AO records the exit point; meeting an obstacle again within ``d_rejoin`` of it
continues the episode (same ``d_tau`` and side) instead of starting a new one. "Seen free": some ray
points within ``clear_shot_cone`` of the goal direction and none of those reads below
``d_at_obstacle``.
Entering FW, AO or blended stores the nearest sensed point as the remembered point; in those modes
it tracks the nearest sensed (wall-side, in FW) point, ``m' = (p_near - m) / memory_tau``. GTG is
left for FW only when there is no clear shot (``shot <= 0``) while FW is left only with
``shot > clear_shot_margin``: the gap keeps a robot that slides along a wall parallel to the goal
direction from chattering. Every switch restarts the heading integral (sim.I.am restarts its
controllers).

Unicycle mappings: ``pid`` tracks ``theta_d = atan2(u)`` with the heading PID (derivative on the
measured heading) and ``v = min(||u||, v0) max(cos(theta_d ⊖ theta), 0)``; ``offset_point`` uses
``[v; omega] = [[cos, sin], [-sin/l, cos/l]] u``.
"""
from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import Field, model_validator

from hybridnav.controllers._registry import GoalConfig, RobotBuild, register_controller
from hybridnav.controllers.pid import PID, PIDGains, pid_output, turn_rate_limit
from hybridnav.errors import ScenarioError
from hybridnav.fields import NonNegativeFloat, PositiveFloat, StrictModel
from hybridnav.hybrid import Context, DefinedController
from hybridnav.laws import RANGE_RING, Definition, ModeDef, Stage, TransitionDef, law, xp

__all__ = [
    "GO_TO_GOAL",
    "AVOID_OBSTACLE",
    "BLENDED",
    "FOLLOW_WALL_CW",
    "FOLLOW_WALL_CCW",
    "GTG_AO_FW",
    "GTG_AO_FW_NO_BLENDING",
    "GtgAoFwGains",
    "GtgAoFwConfig",
    "GtgAoFwParams",
    "GtgAoFw",
    "gtg_ao_fw_params",
    "RING_SUMMARY",
    "sensor_summary",
    "GOAL_SUMMARY",
    "goal_summary",
    "go_to_goal_input",
    "avoid_obstacle_input",
    "clear_shot",
    "blend_weight",
    "wall_estimate",
    "follow_wall_input",
    "clockwise_preferred",
    "ReplayedPerception",
    "replay_perception",
]

GO_TO_GOAL = "go_to_goal"
AVOID_OBSTACLE = "avoid_obstacle"
BLENDED = "blended"
FOLLOW_WALL_CW = "follow_wall_cw"
FOLLOW_WALL_CCW = "follow_wall_ccw"

# --------------------------------------------------------------------------- parameters
class GtgAoFwParams(NamedTuple):
    """What the laws read as ``p``: the goal, the gains, the heading PID and the ring (per ray,
    arrays of shape ``(K,)``)."""

    goal_x: float
    goal_y: float
    goal_radius: float
    v0: float
    a: float
    c_ao: float
    eps_ao: float
    beta: float
    d_at_obstacle: float
    d_unsafe: float
    d_safe: float
    d_fw: float
    d_wall_max: float
    k_fw: float
    progress_margin: float
    clear_shot_margin: float
    cos_clear_shot_cone: float
    d_rejoin: float
    d_blend: float
    blocking_margin: float
    memory_tau: float
    offset: float
    offset_mapping: float  # 1: offset point, 0: heading PID
    slow_when_turning: float  # 1 or 0
    K_p: float
    K_i: float
    K_d: float
    tau: float
    omega_limit: float
    ray_x: np.ndarray  # body-frame ray origins (m)
    ray_y: np.ndarray
    ray_cos: np.ndarray  # cos and sin of the body-frame ray angles
    ray_sin: np.ndarray
    max_range: np.ndarray
    ao_numerator: np.ndarray  # c_ao times the ray's AO gain
    ao_pushes: np.ndarray  # 1 where the ray's AO gain is > 0
    left: np.ndarray  # 1 where the ray points to the left (sin > 0)
    right: np.ndarray


# controller state columns
_I, _F, _DTAU, _WX, _WY, _SIDE, _EX, _EY = range(8)
#: exit point before any wall was left (far away: no rejoin)
_NO_EXIT = 1e9
_TINY = 1e-12
#: half-width (rad) of the band around a heading error of pi where the turn direction is kept [D]
_ANTIPODE_BAND = 0.3


# --------------------------------------------------------------------------- laws
@law
def strictly(m: Any) -> Any:
    """A margin that holds where ``m > 0`` (the framework's guards hold where ``margin >= 0``)."""
    return xp.where(m > 0.0, m, xp.minimum(m, -_TINY))


@law
def negated(c: Any) -> Any:
    """``not c`` on every lowering (``~`` on a Python bool is an integer)."""
    return xp.where(c, False, True)


@law
def holds(c: Any) -> Any:
    """The margin of a condition: 1 where it holds, -1 elsewhere."""
    return xp.where(c, 1.0, -1.0)


@law
def regulated_point(x: Any, p: GtgAoFwParams) -> tuple[Any, Any]:
    """The point-model position: the centre (``pid``) or the offset point ``offset`` ahead."""
    ox = x[0] + p.offset * xp.cos(x[2])
    oy = x[1] + p.offset * xp.sin(x[2])
    return xp.where(p.offset_mapping > 0.0, ox, x[0]), xp.where(p.offset_mapping > 0.0, oy, x[1])


@law
def goal_distance(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``||x_g - p||``."""
    px, py = regulated_point(x, p)
    ex = p.goal_x - px
    ey = p.goal_y - py
    return xp.sqrt(ex * ex + ey * ey)


@law
def goal_summary(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, Any, Any]:
    """What the modes and guards read of the goal: the derived stage :data:`GOAL_SUMMARY`
    (``y.goal``), computed once per evaluation point.

    Returns
    -------
    gtg_x, gtg_y : ``u_GTG = v0 (1 - exp(-a ||e||^2)) e / ||e||``, ``e = x_g - p``
    distance : ``||e||`` (as :func:`goal_distance`)
    """
    px, py = regulated_point(x, p)
    ex = p.goal_x - px
    ey = p.goal_y - py
    r = xp.sqrt(ex * ex + ey * ey)
    gain = p.v0 * -xp.expm1(-p.a * r * r) / xp.maximum(r, _TINY)
    return ex * gain, ey * gain, r


#: The derived perception stage of the goal: ``y.goal = (gtg_x, gtg_y, distance)`` (see
#: :func:`goal_summary`); it reads no readings.
GOAL_SUMMARY = Stage("goal_summary", "goal", derive=goal_summary)


@law
def go_to_goal_input(x: Any, p: GtgAoFwParams) -> tuple[Any, Any]:
    """``u_GTG = v0 (1 - exp(-a ||e||^2)) e / ||e||``, ``e = x_g - p`` (``y.goal[:2]``)."""
    gx, gy, _ = goal_summary(x, None, None, p)
    return gx, gy


@law
def reading_point(x: Any, y: Any, p: GtgAoFwParams, k: int, c: Any, s: Any) -> tuple[Any, Any]:
    """World-frame point of reading ``k``: the ray origin plus the range along the ray (``c, s``:
    the cosine and sine of the heading)."""
    r = y.ranges[k]
    return (x[0] + c * p.ray_x[k] - s * p.ray_y[k] + r * (c * p.ray_cos[k] - s * p.ray_sin[k]),
            x[1] + s * p.ray_x[k] + c * p.ray_y[k] + r * (s * p.ray_cos[k] + c * p.ray_sin[k]))


@law
def sensor_summary(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    """What the modes and guards read of the ring, in one pass over the rays: the derived stage
    :data:`RING_SUMMARY` (``y.seen``), computed once per evaluation point.

    Returns
    -------
    delta : smallest reading (m)
    nearest : distance from ``p`` to the nearest sensed point (``inf`` if none)
    pushing : distance of the nearest point that pushes (AO gain > 0; ``inf`` if none)
    ao_x, ao_y : ``u_AO`` of the sensed points (see :func:`avoid_obstacle_input`): along the
        weighted sum of their pushes ``sum_i w_i K_AO(d_i) (p - p_i)``, with the size of the
        nearest one's push (0 where none pushes)
    """
    px, py = regulated_point(x, p)
    c = xp.cos(x[2])
    s = xp.sin(x[2])
    delta = xp.inf + 0.0 * px
    nearest = xp.inf + 0.0 * px
    pushing = xp.inf + 0.0 * px
    total_x = 0.0 * px
    total_y = 0.0 * px
    for k in range(len(p.max_range)):
        r = y.ranges[k]
        dx = c * p.ray_cos[k] - s * p.ray_sin[k]
        dy = s * p.ray_cos[k] + c * p.ray_sin[k]
        ex = (px - (x[0] + c * p.ray_x[k] - s * p.ray_y[k])) - r * dx
        ey = (py - (x[1] + s * p.ray_x[k] + c * p.ray_y[k])) - r * dy
        d2 = ex * ex + ey * ey
        d = xp.sqrt(d2)
        hit = r < p.max_range[k]
        delta = xp.minimum(delta, r)
        nearest = xp.where(hit, xp.minimum(nearest, d), nearest)
        pushing = xp.where(hit & (p.ao_pushes[k] > 0.0), xp.minimum(pushing, d), pushing)
        coef = p.ao_numerator[k] / (xp.maximum(d, _TINY) * (d2 + p.eps_ao))
        total_x = xp.where(hit, total_x + coef * ex, total_x)
        total_y = xp.where(hit, total_y + coef * ey, total_y)
    size = p.c_ao / (pushing * pushing + p.eps_ao) / xp.maximum(xp.sqrt(total_x * total_x + total_y * total_y), _TINY)
    return delta, nearest, pushing, total_x * size, total_y * size


#: The derived perception stage of the ring's summary: ``y.seen = (delta, nearest, pushing,
#: ao_x, ao_y)`` (see :func:`sensor_summary`).
RING_SUMMARY = Stage("ring_summary", "seen", derive=sensor_summary)


@law
def avoid_obstacle_input(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, Any]:
    """``u_AO``: along the weighted pushes of the sensed points with the size of the nearest
    one's push, ``c_ao / (d_min^2 + eps_ao)``; where no sensed point pushes, the push of the
    remembered wall point."""
    px, py = regulated_point(x, p)
    _, _, pushing, ao_x, ao_y = y.seen
    sensed = pushing < xp.inf
    ex = px - z[_WX]
    ey = py - z[_WY]
    d = xp.sqrt(ex * ex + ey * ey)
    coef = p.c_ao / (xp.maximum(d, _TINY) * (d * d + p.eps_ao))
    tx = ex * coef
    ty = ey * coef
    size = p.c_ao / (d * d + p.eps_ao) / xp.maximum(xp.sqrt(tx * tx + ty * ty), _TINY)
    return xp.where(sensed, ao_x, tx * size), xp.where(sensed, ao_y, ty * size)


@law
def clear_shot(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``shot = <unit u_AO, unit u_GTG>``: positive when the goal lies on the free side."""
    ax, ay = avoid_obstacle_input(x, z, y, p)
    gx, gy, _ = y.goal
    norms = xp.sqrt(ax * ax + ay * ay) * xp.sqrt(gx * gx + gy * gy)
    return (ax * gx + ay * gy) / xp.maximum(norms, _TINY)


@law
def obstacle_distance(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """Distance from ``p`` to the nearest sensed point, or to the remembered point when nothing
    is sensed."""
    px, py = regulated_point(x, p)
    nearest = y.seen[1]
    ox = px - z[_WX]
    oy = py - z[_WY]
    return xp.where(nearest < xp.inf, nearest, xp.sqrt(ox * ox + oy * oy))


@law
def rejoining(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """Near the point where the robot last left a wall (within ``d_rejoin``): 1, else 0."""
    px, py = regulated_point(x, p)
    ex = px - z[_EX]
    ey = py - z[_EY]
    return xp.where(xp.sqrt(ex * ex + ey * ey) <= p.d_rejoin, 1.0, 0.0)


@law
def clockwise_preferred(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """The direction rule ``<u_GTG, R(-pi/2) u_AO> > 0``: clockwise makes progress."""
    ax, ay = avoid_obstacle_input(x, z, y, p)
    gx, gy, _ = y.goal
    return gx * ay - gy * ax > 0


@law
def blocking(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """The obstacle can be in the way: nearer than the goal by more than ``blocking_margin``."""
    return obstacle_distance(x, z, y, p) < y.goal[2] - p.blocking_margin


@law
def blend_weight(delta: Any, beta: Any) -> Any:
    """``sigma(Delta) = 1 - exp(-beta Delta)``, in [0, 1] for ``Delta >= 0``."""
    return -xp.expm1(-beta * xp.maximum(delta, 0.0))


@law
def nearest_reading(x: Any, y: Any, p: GtgAoFwParams, side: float, on_wall: float) -> tuple[Any, ...]:
    """The sensed points with the two smallest readings (the first ray on ties) among the rays on
    ``side`` (+1 left, -1 right, 0 all) and, with ``on_wall``, within ``d_wall_max`` of ``p``.

    Returns ``count, x1, y1, x2, y2`` (the points are 0 where there are fewer)."""
    px, py = regulated_point(x, p)
    c = xp.cos(x[2])
    s = xp.sin(x[2])
    count = 0.0 * px
    r1 = xp.inf + 0.0 * px
    r2 = xp.inf + 0.0 * px
    x1 = 0.0 * px
    y1 = 0.0 * px
    x2 = 0.0 * px
    y2 = 0.0 * px
    for k in range(len(p.max_range)):
        r = y.ranges[k]
        qx, qy = reading_point(x, y, p, k, c, s)
        dx = qx - px
        dy = qy - py
        on_side = xp.where(side > 0.0, p.left[k], xp.where(side < 0.0, p.right[k], 1.0)) > 0.0
        near = xp.where(on_wall > 0.0, xp.sqrt(dx * dx + dy * dy) <= p.d_wall_max, True)
        candidate = (r < p.max_range[k]) & on_side & near
        first = candidate & (r < r1)
        second = candidate & negated(first) & (r < r2)
        r2 = xp.where(first, r1, xp.where(second, r, r2))
        x2 = xp.where(first, x1, xp.where(second, qx, x2))
        y2 = xp.where(first, y1, xp.where(second, qy, y2))
        r1 = xp.where(first, r, r1)
        x1 = xp.where(first, qx, x1)
        y1 = xp.where(first, qy, y1)
        count = count + xp.where(candidate, 1.0, 0.0)
    return count, x1, y1, x2, y2


@law
def wall_estimate(x: Any, z: Any, y: Any, p: GtgAoFwParams, side: float) -> tuple[Any, ...]:
    """The followed wall on ``side``: the line through the two wall points with the smallest
    readings, the one point, or (none) the remembered point. Returns the unit normal from the
    wall to ``p`` and the distance, and the nearest wall point (count, x, y)."""
    px, py = regulated_point(x, p)
    count, x1, y1, x2, y2 = nearest_reading(x, y, p, side, 1.0)
    fx = xp.where(count > 0.0, x1, z[_WX])
    fy = xp.where(count > 0.0, y1, z[_WY])
    cx = x2 - fx
    cy = y2 - fy
    length = xp.sqrt(cx * cx + cy * cy)
    line = (count >= 2.0) & (length > 1e-6)
    tx = cx / xp.maximum(length, _TINY)
    ty = cy / xp.maximum(length, _TINY)
    along = (px - fx) * tx + (py - fy) * ty
    fx = xp.where(line, fx + tx * along, fx)
    fy = xp.where(line, fy + ty * along, fy)
    vx = px - fx
    vy = py - fy
    distance = xp.sqrt(vx * vx + vy * vy)
    return vx / xp.maximum(distance, _TINY), vy / xp.maximum(distance, _TINY), distance, count, x1, y1


@law
def follow_wall_input(nx: Any, ny: Any, distance: Any, side: float, p: GtgAoFwParams) -> tuple[Any, Any]:
    """``v0 unit(R(side pi/2) n - k_fw (d - d_fw) n)``; ``side`` +1 counter-clockwise (wall on
    the left), -1 clockwise."""
    wx = -side * ny - p.k_fw * (distance - p.d_fw) * nx
    wy = side * nx - p.k_fw * (distance - p.d_fw) * ny
    scale = p.v0 / xp.maximum(xp.sqrt(wx * wx + wy * wy), _TINY)
    return wx * scale, wy * scale


@law
def unicycle(x: Any, z: Any, p: GtgAoFwParams, ux: Any, uy: Any, wall_x: Any, wall_y: Any) -> tuple[Any, ...]:
    """The flow of a point-model input ``u``: ``(v, omega)`` by the mapping and ``zdot`` (the
    heading PID's states; the remembered point's rates ``wall_x, wall_y``)."""
    theta = x[2]
    c = xp.cos(theta)
    s = xp.sin(theta)
    offset = p.offset_mapping > 0.0
    error = xp.wrap_angle(xp.atan2(uy, ux) - theta)
    rate = xp.wrap_angle(theta - z[_F]) / p.tau
    # near the antipode the wrapped error flips sign from one evaluation to the next (RK stages),
    # which can freeze the robot; there it keeps turning the way it turns already
    turning = xp.where(xp.abs(rate) > 1e-6, xp.where(rate > 0, 1.0, -1.0), 1.0)
    error = xp.where(xp.abs(error) > xp.pi - _ANTIPODE_BAND, turning * xp.abs(error), error)
    omega, integral_dot = pid_output(error, z[_I], rate, p.K_p, p.K_i, p.K_d, p.omega_limit)
    v = xp.minimum(xp.sqrt(ux * ux + uy * uy), p.v0)
    v = xp.where(p.slow_when_turning > 0.0, v * xp.maximum(xp.cos(error), 0.0), v)
    return (xp.where(offset, c * ux + s * uy, v), xp.where(offset, (c * uy - s * ux) / p.offset, omega),
            xp.where(offset, 0.0, integral_dot), xp.where(offset, 0.0, rate), 0.0, wall_x, wall_y, 0.0, 0.0, 0.0)


@law
def memory_rate(z: Any, p: GtgAoFwParams, count: Any, qx: Any, qy: Any) -> tuple[Any, Any]:
    """``m' = (p_near - m) / memory_tau`` towards the tracked nearest point, 0 without one."""
    found = count > 0.0
    return (xp.where(found, (qx - z[_WX]) / p.memory_tau, 0.0), xp.where(found, (qy - z[_WY]) / p.memory_tau, 0.0))


@law
def go_to_goal_flow(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    ux, uy, _ = y.goal
    return unicycle(x, z, p, ux, uy, 0.0, 0.0)


@law
def avoid_obstacle_flow(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    ux, uy = avoid_obstacle_input(x, z, y, p)
    count, qx, qy, _, _ = nearest_reading(x, y, p, 0.0, 0.0)
    wx, wy = memory_rate(z, p, count, qx, qy)
    return unicycle(x, z, p, ux, uy, wx, wy)


@law
def blended_flow(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    """``u = sigma u_GTG + (1 - sigma) u_AO``."""
    ax, ay = avoid_obstacle_input(x, z, y, p)
    gx, gy, _ = y.goal
    sigma = blend_weight(y.seen[0], p.beta)
    count, qx, qy, _, _ = nearest_reading(x, y, p, 0.0, 0.0)
    wx, wy = memory_rate(z, p, count, qx, qy)
    return unicycle(x, z, p, sigma * gx + (1.0 - sigma) * ax, sigma * gy + (1.0 - sigma) * ay, wx, wy)


@law
def follow_wall_flow(x: Any, z: Any, y: Any, p: GtgAoFwParams, side: float) -> tuple[Any, ...]:
    nx, ny, distance, count, qx, qy = wall_estimate(x, z, y, p, side)
    ux, uy = follow_wall_input(nx, ny, distance, side, p)
    wx, wy = memory_rate(z, p, count, qx, qy)
    return unicycle(x, z, p, ux, uy, wx, wy)


@law
def follow_wall_cw_flow(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    return follow_wall_flow(x, z, y, p, -1.0)


@law
def follow_wall_ccw_flow(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    return follow_wall_flow(x, z, y, p, 1.0)


@law
def go_to_goal_lyapunov(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``V = ||x_g - p||^2 / 2``."""
    r = y.goal[2]
    return 0.5 * (r * r)


@law
def initial_memory(x: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    """No integral, the filter at the heading, ``d_tau`` the goal distance, the remembered point
    at the robot, no wall side, no exit point."""
    return (0.0 * x[0], x[2], goal_distance(x, None, None, p), x[0], x[1], 0.0 * x[0], _NO_EXIT + 0.0 * x[0],
            _NO_EXIT + 0.0 * x[0])


# ------------------------------------------------------------------ guards (margins >= 0 hold)
@law
def unsafe_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``Delta < d_unsafe``."""
    return strictly(p.d_unsafe - y.seen[0])


@law
def cleared_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``Delta > d_at_obstacle``."""
    return strictly(y.seen[0] - p.d_at_obstacle)


@law
def goal_closer_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """The goal nearer than the obstacle."""
    return strictly(obstacle_distance(x, z, y, p) - y.goal[2])


@law
def safe_goal_closer_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``Delta >= d_safe`` and the goal nearer than the obstacle."""
    return xp.minimum(y.seen[0] - p.d_safe, goal_closer_margin(x, z, y, p))


@law
def safe_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams, clockwise: float) -> Any:
    """``d_safe <= Delta <= d_at_obstacle`` and the episode's side (the direction rule if it has
    none yet) is ``clockwise`` (1) or counter-clockwise (0)."""
    delta = y.seen[0]
    side = z[_SIDE]
    cw = xp.where(side == 0.0, clockwise_preferred(x, z, y, p), side < 0.0)
    way = xp.where(clockwise > 0.0, cw, negated(cw))
    return xp.minimum(xp.minimum(delta - p.d_safe, p.d_at_obstacle - delta), holds(way))


@law
def safe_cw_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    return safe_margin(x, z, y, p, 1.0)


@law
def safe_ccw_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    return safe_margin(x, z, y, p, 0.0)


@law
def at_obstacle_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams, clockwise: float) -> Any:
    """``Delta <= d_at_obstacle``, no clear shot (``shot <= 0``), the obstacle in the way, and
    the wall direction (the episode's side when rejoining the wall just left, otherwise the
    direction rule) is ``clockwise`` (1) or counter-clockwise (0)."""
    delta = y.seen[0]
    side = z[_SIDE]
    cw = xp.where((rejoining(x, z, y, p) > 0.0) & (side != 0.0), side < 0.0, clockwise_preferred(x, z, y, p))
    way = xp.where(clockwise > 0.0, cw, negated(cw))
    near = xp.minimum(p.d_at_obstacle - delta, -clear_shot(x, z, y, p))
    return xp.minimum(near, holds(blocking(x, z, y, p) & way))


@law
def at_obstacle_cw_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    return at_obstacle_margin(x, z, y, p, 1.0)


@law
def at_obstacle_ccw_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    return at_obstacle_margin(x, z, y, p, 0.0)


@law
def way_free(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """The way to the goal is seen free: some ray points within ``clear_shot_cone`` of the goal
    direction and none of those reads below ``d_at_obstacle``."""
    px, py = regulated_point(x, p)
    c = xp.cos(x[2])
    s = xp.sin(x[2])
    gx = p.goal_x - px
    gy = p.goal_y - py
    r = xp.maximum(xp.sqrt(gx * gx + gy * gy), _TINY)
    gx = gx / r
    gy = gy / r
    towards_any = 0.0 * px > 1.0
    blocked = 0.0 * px > 1.0
    for k in range(len(p.max_range)):
        dx = c * p.ray_cos[k] - s * p.ray_sin[k]
        dy = s * p.ray_cos[k] + c * p.ray_sin[k]
        towards = dx * gx + dy * gy > p.cos_clear_shot_cone
        towards_any = towards_any | towards
        blocked = blocked | (towards & (y.ranges[k] < p.d_at_obstacle))
    return towards_any & negated(blocked)


@law
def progress_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``||p - x_g|| < d_tau - progress_margin``, ``shot > clear_shot_margin`` and the way seen free."""
    progress = strictly(z[_DTAU] - p.progress_margin - y.goal[2])
    shot = strictly(clear_shot(x, z, y, p) - p.clear_shot_margin)
    return xp.minimum(xp.minimum(progress, shot), holds(way_free(x, z, y, p)))


@law
def sensed_blocking_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``Delta < d_blend`` and the obstacle in the way."""
    return xp.minimum(strictly(p.d_blend - y.seen[0]), holds(blocking(x, z, y, p)))


@law
def nothing_sensed_margin(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """Nothing sensed and the remembered point beyond ``d_wall_max``."""
    px, py = regulated_point(x, p)
    wx = px - z[_WX]
    wy = py - z[_WY]
    gone = strictly(xp.sqrt(wx * wx + wy * wy) - p.d_wall_max)
    return xp.minimum(gone, holds(negated(y.seen[1] < xp.inf)))


# ------------------------------------------------------------------ resets (before the jump)
@law
def reset_integral(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    """Any switch restarts the heading integral (sim.I.am restarts its controllers)."""
    return (0.0 * z[_I], z[_F], z[_DTAU], z[_WX], z[_WY], z[_SIDE], z[_EX], z[_EY])


@law
def reset_exit(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    """FW or AO back to GTG: remember where (a wall met again near here is the same episode)."""
    px, py = regulated_point(x, p)
    return (0.0 * z[_I], z[_F], z[_DTAU], z[_WX], z[_WY], z[_SIDE], px, py)


@law
def reset_wall(x: Any, z: Any, y: Any, p: GtgAoFwParams, episode: float, side: float, keep_side: float) -> tuple[Any, ...]:
    """Entering FW, AO or blended: remember the nearest sensed point. ``episode``: GTG or blended
    meet an obstacle, which starts a new obstacle episode (``d_tau`` := the goal distance, wall
    side := ``side``) unless the robot rejoins the wall it has just left; otherwise the side is
    set to ``side`` unless ``keep_side``."""
    count, qx, qy, _, _ = nearest_reading(x, y, p, 0.0, 0.0)
    new = (episode > 0.0) & negated(rejoining(x, z, y, p) > 0.0)
    # a new episode without a side clears it; otherwise the side given, or kept
    side_new = xp.where((episode > 0.0) & (side == 0.0), xp.where(new, 0.0, z[_SIDE]), side)
    side_new = xp.where(keep_side > 0.0, z[_SIDE], side_new)
    return (0.0 * z[_I], z[_F], xp.where(new, y.goal[2], z[_DTAU]),
            xp.where(count > 0.0, qx, z[_WX]), xp.where(count > 0.0, qy, z[_WY]), side_new, z[_EX], z[_EY])


@law
def reset_approach_unsafe(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    """GTG or blended into AO: a new episode without a side yet."""
    return reset_wall(x, z, y, p, 1.0, 0.0, 0.0)


@law
def reset_keep_side(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    """FW into AO, GTG into blended: the episode goes on."""
    return reset_wall(x, z, y, p, 0.0, 0.0, 1.0)


@law
def reset_safe_cw(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    return reset_wall(x, z, y, p, 0.0, -1.0, 0.0)


@law
def reset_safe_ccw(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    return reset_wall(x, z, y, p, 0.0, 1.0, 0.0)


@law
def reset_at_obstacle_cw(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    return reset_wall(x, z, y, p, 1.0, -1.0, 0.0)


@law
def reset_at_obstacle_ccw(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> tuple[Any, ...]:
    return reset_wall(x, z, y, p, 1.0, 1.0, 0.0)


# ------------------------------------------------------------------ event details
@law
def smallest_reading(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    return y.seen[0]


@law
def smallest_ray(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """Index of the ray with the smallest reading (the first on ties)."""
    best = y.ranges[0]
    index = 0.0 * best
    for k in range(1, len(p.max_range)):
        r = y.ranges[k]
        index = xp.where(r < best, float(k), index)
        best = xp.minimum(best, r)
    return index


@law
def distance_to_goal(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    """``||x_g - p||`` of the goal's summary (``y.goal``)."""
    return y.goal[2]


@law
def shot_detail(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    return clear_shot(x, z, y, p)


@law
def d_tau_detail(x: Any, z: Any, y: Any, p: GtgAoFwParams) -> Any:
    return z[_DTAU]


# --------------------------------------------------------------------------- configuration
class GtgAoFwGains(StrictModel):
    """Gains and thresholds of ``gtg_ao_fw``; defaults are the Khepera III working set of docs/seed002.md §2.3.

    Attributes
    ----------
    v0 : float
        Cruise speed (m/s); 0.1 in the paper.
    a : float
        GTG gain shape (1/m^2) [R]: ``K = v0 (1 - exp(-a ||e||^2)) / ||e||``.
    c_ao, eps_ao : float
        AO gain ``K_AO(d) = c_ao / (d (d^2 + eps_ao))`` [R] (m^3/s, m^2).
    beta : float
        Blending ``sigma(Delta) = 1 - exp(-beta Delta)`` (1/m).
    d_at_obstacle, d_unsafe, d_safe : float
        IR-reading thresholds (m): "at obstacle" (Delta of Fig. 9), "unsafe" (FW or GTG into
        AO) and the reading at which AO hands back to FW [D]; ``d_unsafe < d_safe <= d_at_obstacle``.
    d_fw, k_fw : float
        Wall distance from the centre (m) and the gain of the distance term (1/m).
    d_wall_max : float
        Sensed points farther than this from ``p`` are not taken as the followed wall (m) [D]
        (long-range sensors would otherwise switch to a distant wall when the followed one
        leaves their view); the blended mode ends when nothing is sensed and the remembered
        point is farther than this (a ray slipping off a corner for an instant does not end it).
    progress_margin : float
        "Enough progress": ``||p - x_g|| < d_tau - progress_margin`` (m) [D].
    clear_shot_margin : float
        "Clear shot" to leave FW: ``<unit(u_AO), unit(u_GTG)> > clear_shot_margin`` [D]; GTG
        enters FW only when that product is ``<= 0``: the gap is a hysteresis against chattering
        while the robot slides along a wall parallel to the goal direction.
    d_rejoin : float
        Meeting an obstacle within this distance of the point where the robot last left a wall
        (FW or AO to GTG) continues that obstacle episode: ``d_tau`` and the wall side are kept
        (m) [D]. Without it a robot that leaves a wall on a clear shot and meets it again at once
        would restart the episode at the point of the obstacle nearest the goal, and then circle
        the obstacle for ever (progress is measured from there).
    d_blend : float
        GTG enters the blended mode below this reading (m) and leaves it when nothing is sensed
        (the reading at the maximum range) [D]: a hysteresis at the edge of the sensor range.
    blocking_margin : float
        An obstacle is "in the way" (GTG may enter blended or FW) when its nearest sensed point is
        nearer than the goal by more than this (m); blended and AO hand back to GTG when the goal
        is nearer than the obstacle [D] (hysteresis).
    memory_tau : float
        Time constant (s) with which the remembered wall point tracks the nearest sensed one [D].
    offset : float
        ``l`` of the offset-point mapping (m) [D].
    heading : PIDGains
        Heading PID of the ``pid`` mapping (paper 5 / 0.01 / 0.1).
    ao_weights : list of float or None
        Per-sensor gains of AO (sim.I.am: all 1 on the Khepera III); one per ray.
    slow_when_turning : bool
        ``pid`` mapping: scale the speed by ``max(cos(heading error), 0)`` [D], so the robot
        turns on the spot towards a direction behind it instead of driving on while turning.
    """

    v0: PositiveFloat = Field(0.1, description="cruise speed (m/s)")
    a: PositiveFloat = Field(25.0, description="GTG gain shape K = v0 (1 - exp(-a |e|^2)) / |e| (1/m^2) [R]")
    c_ao: PositiveFloat = Field(0.002, description="AO gain K_AO = c_ao / (d (d^2 + eps_ao)) (m^3/s) [R]")
    eps_ao: PositiveFloat = Field(0.01, description="AO gain softening (m^2) [R]")
    beta: PositiveFloat = Field(5.0, description="blending sigma = 1 - exp(-beta Delta) (1/m)")
    d_at_obstacle: PositiveFloat = Field(0.13, description="'at obstacle' IR reading Delta (m)")
    d_unsafe: PositiveFloat = Field(0.06, description="'unsafe' IR reading: into AO (m)")
    d_safe: PositiveFloat = Field(0.08, description="IR reading at which AO hands back (m) [D]")
    d_fw: PositiveFloat = Field(0.17, description="wall distance held by FW, centre to wall (m)")
    d_wall_max: PositiveFloat = Field(0.3, description="farthest point taken as the followed wall (m) [D]")
    k_fw: NonNegativeFloat = Field(10.0, description="FW distance-keeping gain (1/m)")
    progress_margin: NonNegativeFloat = Field(0.01, description="enough progress: |p - x_g| < d_tau - margin (m) [D]")
    clear_shot_margin: NonNegativeFloat = Field(0.1, description="leave FW when <unit u_AO, unit u_GTG> > margin [D]")
    clear_shot_cone: NonNegativeFloat = Field(0.7, description="rays this near the goal direction must be free to leave FW (rad) [D]")
    d_rejoin: NonNegativeFloat = Field(0.25, description="a wall met again this near the last exit is the same episode (m) [D]")
    d_blend: PositiveFloat = Field(0.18, description="GTG into blended below this reading (m) [D]")
    blocking_margin: NonNegativeFloat = Field(0.02, description="obstacle nearer than the goal by this: in the way (m) [D]")
    memory_tau: PositiveFloat = Field(0.05, description="time constant of the remembered wall point (s) [D]")
    offset: PositiveFloat = Field(0.05, description="offset-point distance l (m) [D]")
    heading: PIDGains = PIDGains(K_p=5.0, K_i=0.01, K_d=0.1)
    ao_weights: list[NonNegativeFloat] | None = Field(None, description="per-ray AO gains (sim.I.am: all 1)")
    slow_when_turning: bool = Field(True, description="pid mapping: v scaled by max(cos(heading error), 0) [D]")

    @model_validator(mode="after")
    def _ordered_thresholds(self) -> GtgAoFwGains:
        if not self.d_unsafe < self.d_safe <= self.d_at_obstacle:
            raise ValueError(
                "the IR thresholds must satisfy d_unsafe < d_safe <= d_at_obstacle (otherwise AO and FW "
                f"hand the robot back and forth at one instant); got d_unsafe = {self.d_unsafe:g}, "
                f"d_safe = {self.d_safe:g}, d_at_obstacle = {self.d_at_obstacle:g}")
        return self


def _side_reading(ring: Any, d_fw: float) -> float | None:
    """Reading of the most sideways ray of the left side while its wall is at ``d_fw``
    (centre to wall) and parallel to the heading; None if no ray points to the left."""
    x, y, angle = ring.rays.T
    left = (np.sin(angle) > 1e-9) & (np.cos(angle) > -1e-9)
    if not left.any():
        return None
    k = int(np.argmax(np.where(left, np.sin(angle), -np.inf)))
    return float((d_fw - y[k]) / math.sin(angle[k]))


@register_controller
class GtgAoFwConfig(GoalConfig):
    """``gtg_ao_fw``: Egerstedt's GTG / AO / blended / follow-wall navigation (seed 002).

    ``sensor`` names the range ring read (default ``khepera3``); ``mapping`` is ``pid`` (heading
    PID, the paper's method 1) or ``offset_point`` (method 2); ``blending: false`` drops the
    blended mode (Fig. 9 has only GTG, AO and FW).
    """

    type: Literal["gtg_ao_fw"]
    sensor: str = Field("khepera3", description="name of the range ring read")
    mapping: Literal["pid", "offset_point"] = Field("pid", description="unicycle mapping: heading PID or offset point")
    blending: bool = Field(True, description="include the blended mode")
    gains: GtgAoFwGains = GtgAoFwGains()

    required = ("goal",)
    needs_sensor = True
    definition: ClassVar[Definition]
    examples: ClassVar[tuple[dict[str, Any], ...]] = (
        {"goal": [0.9, 0.1]},
        {"goal": [0.9, -0.2], "mapping": "offset_point", "blending": False},
    )
    #: the conformance check's robot carries the ring, and meets a box at once
    example_robot: ClassVar[dict[str, Any]] = {"preset": "khepera3", "start": [0.0, 0.0, 0.1]}
    example_world: ClassVar[dict[str, Any]] = {
        "obstacles": [{"polygon": {"points": [[0.25, -0.1], [0.4, -0.1], [0.4, 0.3], [0.25, 0.3]]}}]}

    def warnings(self) -> list[tuple[str, str]]:
        from hybridnav.sensors import PRESETS, range_ring_preset

        g = self.gains
        out: list[tuple[str, str]] = []
        if self.mapping == "pid" and g.heading.K_p <= 0:
            out.append(("gains.heading.K_p", f"K_p > 0 does not hold (K_p = {g.heading.K_p:g}): the heading loop "
                                             "is unstable"))
        if self.sensor in PRESETS:
            ring = range_ring_preset(self.sensor)
            side = _side_reading(ring, g.d_fw)
            if side is not None and g.d_unsafe > 0.75 * side:
                out.append(("gains.d_unsafe",
                            f"d_unsafe = {g.d_unsafe:g} m is not clearly below the side sensor's reading while "
                            f"following a wall at d_fw = {g.d_fw:g} m (about {side:.3g} m): AO and FW may livelock"))
            reach = float(np.min(ring.max_range))
            if g.d_at_obstacle >= reach:
                out.append(("gains.d_at_obstacle",
                            f"d_at_obstacle = {g.d_at_obstacle:g} m is not below the sensor range {reach:g} m: "
                            "the robot is never 'at an obstacle'"))
        return out

    def build(self, robot: RobotBuild) -> GtgAoFw:
        ring = robot.sensors.get(self.sensor)
        if ring is None:
            raise ScenarioError(f"controller 'gtg_ao_fw' reads the range sensor {self.sensor!r} but robot "
                                f"{robot.name!r} carries {sorted(robot.sensors) or 'none'}",
                                path="controller.sensor")
        if self.gains.ao_weights is not None and len(self.gains.ao_weights) != ring.n_rays:
            raise ScenarioError(f"ao_weights has {len(self.gains.ao_weights)} entries; sensor {self.sensor!r} "
                                f"has {ring.n_rays} rays", path="controller.gains.ao_weights")
        return GtgAoFw(self, ring, gtg_ao_fw_params(self, ring, turn_rate_limit(robot.model)))


# --------------------------------------------------------------------------- the definition
_READING = (("reading", smallest_reading), ("ray", smallest_ray))
_GOAL_CLOSER = (("distance_to_goal", distance_to_goal), ("distance_to_obstacle", obstacle_distance))
_DIRECTION = (("reading", smallest_reading), ("distance_to_goal", distance_to_goal), ("rejoining", rejoining))
_PROGRESS = (("distance_to_goal", distance_to_goal), ("d_tau", d_tau_detail), ("shot", shot_detail))


def _direction_text(clockwise: bool) -> Any:
    def text(values: dict[str, float], labels: tuple[str, ...]) -> str:
        how = ", rejoining the wall just left" if values["rejoining"] else ""
        return (f"direction={'cw' if clockwise else 'ccw'}, reading={values['reading']:.4g} m, "
                f"distance_to_goal={values['distance_to_goal']:.4g} m{how}")

    return text


def _make_definition(blending: bool) -> Definition:
    """The automaton of the module docstring, with or without the blended mode."""
    reading = dict(detail=_READING, detail_format="reading={reading:.4g} m (ray {ray:.0f})")
    goal_closer = dict(detail=_GOAL_CLOSER,
                       detail_format="distance_to_goal={distance_to_goal:.4g} m < "
                                     "distance_to_obstacle={distance_to_obstacle:.4g} m")
    cw = dict(detail=_DIRECTION, detail_format=_direction_text(True))
    ccw = dict(detail=_DIRECTION, detail_format=_direction_text(False))
    progress = dict(detail=_PROGRESS, detail_format="distance_to_goal={distance_to_goal:.4g} m < d_tau={d_tau:.4g} m, "
                                                    "<unit u_ao, unit u_gtg>={shot:.4f}")
    approach = (GO_TO_GOAL, BLENDED) if blending else (GO_TO_GOAL,)
    walls = (FOLLOW_WALL_CW, FOLLOW_WALL_CCW)
    modes = [
        ModeDef(GO_TO_GOAL, go_to_goal_flow, lyapunov=go_to_goal_lyapunov),
        ModeDef(AVOID_OBSTACLE, avoid_obstacle_flow),
        ModeDef(FOLLOW_WALL_CW, follow_wall_cw_flow),
        ModeDef(FOLLOW_WALL_CCW, follow_wall_ccw_flow),
    ]
    transitions = [
        TransitionDef(approach, AVOID_OBSTACLE, unsafe_margin, "unsafe", reset=reset_approach_unsafe, **reading),
        TransitionDef(walls, AVOID_OBSTACLE, unsafe_margin, "unsafe", reset=reset_keep_side, **reading),
        TransitionDef((AVOID_OBSTACLE,), GO_TO_GOAL, cleared_margin, "obstacle_cleared", reset=reset_exit, **reading),
        TransitionDef((AVOID_OBSTACLE,), GO_TO_GOAL, safe_goal_closer_margin, "goal_closer_than_obstacle",
                      reset=reset_exit, **goal_closer),
        TransitionDef((AVOID_OBSTACLE,), FOLLOW_WALL_CW, safe_cw_margin, "safe_distance", reset=reset_safe_cw, **cw),
        TransitionDef((AVOID_OBSTACLE,), FOLLOW_WALL_CCW, safe_ccw_margin, "safe_distance", reset=reset_safe_ccw,
                      **ccw),
        TransitionDef(approach, FOLLOW_WALL_CW, at_obstacle_cw_margin, "at_obstacle", reset=reset_at_obstacle_cw, **cw),
        TransitionDef(approach, FOLLOW_WALL_CCW, at_obstacle_ccw_margin, "at_obstacle", reset=reset_at_obstacle_ccw,
                      **ccw),
        TransitionDef(walls, GO_TO_GOAL, progress_margin, "progress_and_clear_shot", reset=reset_exit, **progress),
    ]
    if blending:
        modes.insert(1, ModeDef(BLENDED, blended_flow))
        transitions += [
            TransitionDef((GO_TO_GOAL,), BLENDED, sensed_blocking_margin, "obstacle_sensed", reset=reset_keep_side,
                          **reading),
            TransitionDef((BLENDED,), GO_TO_GOAL, nothing_sensed_margin, "obstacle_cleared", reset=reset_integral,
                          **reading),
            TransitionDef((BLENDED,), GO_TO_GOAL, goal_closer_margin, "goal_closer_than_obstacle",
                          reset=reset_integral, **goal_closer),
        ]
    return Definition(
        type="gtg_ao_fw",
        modes=tuple(modes),
        transitions=tuple(transitions),
        state_names=("heading_integral", "heading_filter", "d_tau", "wall_x", "wall_y", "wall_side", "exit_x",
                     "exit_y"),
        initial_state=initial_memory,
        goal_error=goal_distance,
        perception=(RANGE_RING, RING_SUMMARY, GOAL_SUMMARY),
    )


#: The definition with the blended mode (``blending: true``, the default) and without.
GTG_AO_FW = _make_definition(True)
GTG_AO_FW_NO_BLENDING = _make_definition(False)
GtgAoFwConfig.definition = GTG_AO_FW


# --------------------------------------------------------------------------- the controller
class GtgAoFw(DefinedController):
    """The definition's controller on one range ring, with its gains and goal at hand.

    Attributes
    ----------
    gains : GtgAoFwGains
    goal : ndarray of shape (2,)
    ring : RangeRing
        The ring ``y.ranges`` reads.
    """

    def __init__(self, config: GtgAoFwConfig, ring: Any, params: GtgAoFwParams):
        super().__init__(GTG_AO_FW if config.blending else GTG_AO_FW_NO_BLENDING, params, config,
                         sensors=(config.sensor,))
        self.gains = config.gains
        self.goal = np.asarray(config.goal, dtype=float)
        self.ring = ring


def gtg_ao_fw_params(config: GtgAoFwConfig, ring: Any, omega_limit: float) -> GtgAoFwParams:
    """The laws' parameters of a configuration on ``ring`` with the turn-rate limit ``omega_limit``."""
    g = config.gains
    pid = PID.from_gains(g.heading, default_limit=omega_limit, angular=True)
    rays = np.asarray(ring.rays, dtype=float)
    weights = np.ones(ring.n_rays) if g.ao_weights is None else np.asarray(g.ao_weights, dtype=float)

    def frozen(values: Any) -> np.ndarray:
        out = np.ascontiguousarray(values, dtype=float)
        out.flags.writeable = False
        return out

    return GtgAoFwParams(
        goal_x=float(config.goal[0]), goal_y=float(config.goal[1]), goal_radius=float(config.goal_radius),
        v0=g.v0, a=g.a, c_ao=g.c_ao, eps_ao=g.eps_ao, beta=g.beta, d_at_obstacle=g.d_at_obstacle,
        d_unsafe=g.d_unsafe, d_safe=g.d_safe, d_fw=g.d_fw, d_wall_max=g.d_wall_max, k_fw=g.k_fw,
        progress_margin=g.progress_margin, clear_shot_margin=g.clear_shot_margin,
        cos_clear_shot_cone=math.cos(g.clear_shot_cone), d_rejoin=g.d_rejoin, d_blend=g.d_blend,
        blocking_margin=g.blocking_margin, memory_tau=g.memory_tau, offset=g.offset,
        offset_mapping=1.0 if config.mapping == "offset_point" else 0.0,
        slow_when_turning=1.0 if g.slow_when_turning else 0.0,
        K_p=float(pid.K_p), K_i=float(pid.K_i), K_d=float(pid.K_d), tau=float(pid.tau),
        omega_limit=float(pid.output_limit),
        ray_x=frozen(rays[:, 0]), ray_y=frozen(rays[:, 1]), ray_cos=frozen(np.cos(rays[:, 2])),
        ray_sin=frozen(np.sin(rays[:, 2])), max_range=frozen(ring.max_range), ao_numerator=frozen(g.c_ao * weights),
        ao_pushes=frozen(weights > 0), left=frozen(np.sin(rays[:, 2]) > 1e-9), right=frozen(np.sin(rays[:, 2]) < -1e-9),
    )


# --------------------------------------------------------------------------- replay
class ReplayedPerception:
    """What a ``gtg_ao_fw`` robot perceived at recorded samples: its laws evaluated there.

    Attributes
    ----------
    controller : GtgAoFw
    ctx : Context
        The samples as ``s`` robots: recorded poses and controller states, re-measured readings.
    """

    def __init__(self, controller: GtgAoFw, ctx: Context):
        self.controller = controller
        self.ctx = ctx

    @property
    def gains(self) -> GtgAoFwGains:
        return self.controller.gains

    @property
    def z(self) -> np.ndarray:
        """Controller states ``(s, nz)``."""
        return self.ctx.z

    def evaluate(self, fn: Any) -> np.ndarray:
        """A law of ``(x, z, y, p)`` at the samples, its first value ``(s,)``."""
        return self.controller.evaluate(fn, self.ctx)[:, 0]

    @property
    def delta(self) -> np.ndarray:
        """Smallest reading (s,)."""
        return self.evaluate(smallest_reading)

    @property
    def goal_distance(self) -> np.ndarray:
        """``||x_g - p||`` (s,)."""
        return self.evaluate(goal_distance)

    @property
    def shot(self) -> np.ndarray:
        """``<unit u_AO, unit u_GTG>`` (s,)."""
        return self.evaluate(shot_detail)

    @property
    def blocking(self) -> np.ndarray:
        """The obstacle in the way (s,), bool."""
        return self.evaluate(blocking) > 0


def replay_perception(trace: Any, samples: Any, *, run: int = 0, robot: int = 0) -> ReplayedPerception:
    """What a ``gtg_ao_fw`` robot perceived at recorded samples of a trace (re-measured).

    The readings are measured again at the recorded poses (other robots' bodies included), with
    the recorded controller state, so guards and laws can be re-evaluated after a run, e.g. to
    check that every exit from follow-wall had progress and a clear shot. Exact for noise-free
    sensors and a trace recorded at every step (``every = 1``).

    Parameters
    ----------
    trace : Trace
        From :func:`hybridnav.simulate` of a scenario whose robot ``robot`` runs ``gtg_ao_fw``.
    samples : array_like of int, shape (s,)
        Sample indices into ``trace.t``.
    run, robot : int
        Which run and which robot (index into ``trace.robot_names``).

    Returns
    -------
    ReplayedPerception
        For ``s`` "robots" (the samples).
    """
    from hybridnav.scenario import build_groups, build_world

    scenario = trace.scenario
    world = build_world(scenario.spec.world)
    groups = build_groups(scenario, world)
    name = trace.robot_names[robot]
    group = next(g for g in groups if name in g.names)
    ctrl = group.controller
    if not isinstance(ctrl, GtgAoFw):
        raise TypeError(f"robot {name!r} does not run gtg_ao_fw (its controller is {ctrl.type!r})")
    k = np.asarray(samples, dtype=np.intp).reshape(-1)
    x = trace.pose[run, robot, k]
    z = np.array(trace.controller_state[robot][run, k], dtype=float)
    discs = None
    if len(trace.robot_names) > 1:
        radii = np.array([g.model.radius for g in groups for _ in g.names])
        discs = np.concatenate([trace.pose[run, :, k, :2].transpose(1, 0, 2),
                                np.broadcast_to(radii, (k.size, radii.size))[..., None]], axis=2)
        discs[:, robot, 2] = 0.0
    ranges = ctrl.ring.measure(x, world, discs=discs)
    ctx = Context(t=math.nan, x=x, z=z, ranges={ctrl.sensors[0]: ranges},
                  ray_poses={ctrl.sensors[0]: ctrl.ring.ray_poses(x)}, world=world, index=np.zeros(k.size, np.intp))
    return ReplayedPerception(ctrl, ctx)
