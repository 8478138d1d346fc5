"""Seed 000's ``reactive_limit_cycle`` for the verifier: its definition plus enclosure hints.

The automaton is :data:`hybridnav.controllers.reactive.REACTIVE_LIMIT_CYCLE` itself (through
:func:`~hybridnav.verify._automaton.definition_system`): its locations are ``attraction`` (the
memory is not read there), ``avoidance:<i>:cw|ccw`` (memory ``(obstacle, direction)``),
``at_goal``, and with ``v_max`` the saturation pieces ``attraction:v_max+`` /
``attraction:v_max-`` (labels: the mode names). The hints only change coordinates:

- ``attraction`` in polar coordinates ``(rho, beta, theta)`` of the offset point about the target
  (:func:`~hybridnav.controllers.limit_cycle.attraction_field_goal_polar`: the offset point moves
  straight to the target, so ``beta`` is constant), or in offset-point coordinates ``(x_P, y_P,
  theta)`` (:func:`~hybridnav.controllers.limit_cycle.attraction_field_offset`);
- ``avoidance:<i>:<dir>`` in limit-cycle coordinates ``(r, phi, theta_e)`` about obstacle ``i``
  (:func:`~hybridnav.controllers.limit_cycle.avoidance_field_polar`: the heading error decays
  exactly, nothing depends on ``phi``);
- ``obstacle_cleared`` is avoidance's invariant exit (the avoided obstacle was blocking when it
  was chosen);
- the choice of ``enter_avoidance`` (the nearest blocking obstacle, the side of its centre) as a
  margin per ``(obstacle, direction)``, made of the same helper laws as
  :func:`~hybridnav.controllers.reactive.nearest_blocking`: at a crossing the reset's strict test
  ``margin > 0`` is undecided on every entry piece (which lies on the margin's zero level); the
  tests check that it agrees with the reset wherever the guard holds;
- a crossing step of 3.5 ms (:data:`CROSSING_STEP`) instead of the general 5 ms: the avoidance exit
  is near-tangent and its entry sets into attraction set the heading's width after the return.

Each chart's field is checked against the push-forward of the definition's flow when the system
is built.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hybridnav.controllers import limit_cycle as lc
from hybridnav.controllers.reactive import REACTIVE_LIMIT_CYCLE, ReactiveParams
from hybridnav.robots import ModelParams
from hybridnav.verify._automaton import ChartHint, Hints, definition_system
from hybridnav.verify._interval import PI, IVal
from hybridnav.verify._system import Chart, VerifiableSystem

__all__ = ["angle_near", "reactive_hints", "reactive_limit_cycle_system"]

Comps = tuple[Any, ...]

#: The largest step (s) while a guard may be crossed: the avoidance exit ``D_PRO >= R_I`` is
#: near-tangent (crossed at about 0.06 m/s over some 0.2 s), and each entry set into attraction holds
#: one such step of attraction's motion; on the benchmark scene (docs/verification.md "Measured")
#: 3.5 ms instead of the general 5 ms took the heading's width ratio at 5 s from 1.21 / 1.26 to
#: 1.18 / 1.17 (8 / 32 initial sets) for about 15 % more steps.
CROSSING_STEP = 0.0035


def _to_offset(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    x, y, th = z
    xp_, yp_ = lc.offset_point(x, y, th, p["l1"], xp)
    return xp_, yp_, th


def _from_offset(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    xp_, yp_, th = w
    return xp_ - p["l1"] * xp.cos(th), yp_ - p["l1"] * xp.sin(th), th


def angle_near(y: Any, x: Any, ref: Any, xp: Any) -> Any:
    """``atan2(y, x) + 2 pi k`` nearest ``ref``. On intervals, the angle is also taken from
    ``atan2(-y, -x) + pi`` (the same angle with its branch cut on the other side) and the two
    enclosures are intersected, so a box across either cut is still enclosed tightly."""
    a = xp.unwrap_like(xp.atan2(y, x), ref)
    if not isinstance(a, IVal):
        return a
    b = xp.unwrap_like(xp.atan2(-y, -x) + PI, ref)
    return IVal.raw(np.maximum(a.lo, b.lo), np.minimum(a.hi, b.hi))


def _to_goal_polar(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    x, y, th = z
    xp_, yp_ = lc.offset_point(x, y, th, p["l1"], xp)
    dx = p["goal_x"] - xp_
    dy = p["goal_y"] - yp_
    return xp.sqrt(dx**2 + dy**2), angle_near(dy, dx, th, xp), th


def _from_goal_polar(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    rho, beta, th = w
    return (p["goal_x"] - rho * xp.cos(beta) - p["l1"] * xp.cos(th),
            p["goal_y"] - rho * xp.sin(beta) - p["l1"] * xp.sin(th), th)


_CHARTS = {
    "goal_polar": ChartHint(Chart(_to_goal_polar, _from_goal_polar, ("rho", "beta", "theta")),
                            lambda w, p, xp: lc.attraction_field_goal_polar(*w, p["K"], p["l1"], xp)),
    "offset": ChartHint(Chart(_to_offset, _from_offset, ("x_P", "y_P", "theta")),
                        lambda w, p, xp: lc.attraction_field_offset(*w, p["goal_x"], p["goal_y"], p["K"],
                                                                    p["l1"], xp)),
}


def _obstacle(i: int, p: Mapping[str, Any]) -> tuple[Any, Any, Any, Any]:
    """Centre, radius and influence radius of obstacle ``i`` (flat parameter names)."""
    return tuple(p[f"obstacles[{i},{k}]"] for k in range(4))


def _limit_cycle_chart(i: int, direction: float) -> ChartHint:
    def to_chart(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        ox, oy, _, ri = _obstacle(i, p)
        return lc.to_limit_cycle_coordinates(*z, ox, oy, ri, direction, xp)

    def from_chart(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        ox, oy, _, ri = _obstacle(i, p)
        return lc.from_limit_cycle_coordinates(*w, ox, oy, ri, direction, xp)

    def field(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        return lc.avoidance_field_polar(*w, _obstacle(i, p)[3], direction, p["v_avoid"], p["Kp"], xp)

    return ChartHint(Chart(to_chart, from_chart, ("r", "phi", "theta_e")), field)


def _selection(n_obstacles: int, d_detect: float):
    """``selection(reason, (i, direction))``: where ``enter_avoidance`` picks obstacle ``i`` in
    ``direction``, as a margin: obstacle ``i`` blocks, lies on the direction's side of the line
    robot → target and no other blocking obstacle is nearer (ties: either)."""

    def blocking(k: int, z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
        ox, oy, ro, ri = _obstacle(k, p)
        return lc.blocking_margin(z[0], z[1], p["goal_x"], p["goal_y"], ox, oy, ro, ri, d_detect, xp)

    def surface(k: int, z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
        ox, oy, ro, _ = _obstacle(k, p)
        return lc.surface_distance(z[0], z[1], ox, oy, ro, xp)

    def selection(reason: str, memory: tuple[float, ...]) -> Any:
        if reason != "obstacle_blocking":
            return None
        i, direction = int(memory[0]), memory[1]
        if not (0 <= i < n_obstacles and direction in (1.0, -1.0)):
            return False  # the reset never gives it where the guard holds

        def margin(z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            ox, oy, _, _ = _obstacle(i, p)
            side = lc.side_of_line(z[0], z[1], p["goal_x"], p["goal_y"], ox, oy, xp)
            m = -side if direction > 0 else side  # clockwise: centre right of, or on, the line
            if n_obstacles == 1:  # the guard (the largest blocking margin) is obstacle 0's
                return m
            for k in range(n_obstacles):
                if k != i:
                    m = xp.minimum(m, xp.maximum(-blocking(k, z, p, xp), surface(k, z, p, xp) - surface(i, z, p, xp)))
            return xp.minimum(m, blocking(i, z, p, xp))

        return margin

    return selection


def reactive_hints(n_obstacles: int, d_detect: float, attraction_chart: str = "goal_polar") -> Hints:
    """The enclosure hints of ``reactive_limit_cycle`` (see the module notes)."""
    if attraction_chart not in _CHARTS:
        raise ValueError(f"reactive_limit_cycle_system: attraction_chart must be one of "
                         f"{sorted(_CHARTS)}, got {attraction_chart!r}")

    def chart(mode: str, memory: tuple[float, ...] | None) -> ChartHint | None:
        if mode == "attraction":
            return _CHARTS[attraction_chart]
        if mode == "avoidance" and memory is not None:
            i, direction = int(memory[0]), memory[1]
            if 0 <= i < n_obstacles and direction in (1.0, -1.0):
                return _limit_cycle_chart(i, direction)
        return None

    def label(mode: str, memory: tuple[float, ...]) -> str:
        tag = {1.0: "cw", -1.0: "ccw"}.get(memory[1], f"{memory[1]:g}")
        return f"{int(memory[0])}:{tag}"

    return Hints(chart=chart, exits={"avoidance": "obstacle_cleared"},
                 selection=_selection(n_obstacles, d_detect), memory_label=label, crossing_step=CROSSING_STEP)


def reactive_limit_cycle_system(goal: Sequence[float], obstacles: Any, *, robot_radius: float,
                                K: float = 0.5, l1: float = 0.15, Kp: float = 4.0,
                                v_avoid: float = 0.4, margin: float = 0.3,
                                d_detect: float = math.inf,
                                goal_radius: float | None = None,
                                v_max: float | None = None,
                                omega_max: float | None = None,
                                attraction_chart: str = "goal_polar",
                                box: tuple[Sequence[float], Sequence[float]] | None = None) -> VerifiableSystem:
    """The seed-000 closed loop (the simulator's definition) as a hybrid automaton for
    :func:`~hybridnav.verify.reach`.

    Parameters
    ----------
    goal : (float, float)
        Target centre.
    obstacles : array_like of shape (M, 3)
        Circles ``(x, y, radius)``.
    robot_radius : float
        ``R_R`` (m).
    K, l1, Kp, v_avoid, margin : float
        Gains (docs/seed000_001.md §0.2–0.3 defaults).
    d_detect : float
        Sensing range for the detection test (m); ``inf`` for the bare ``D_PRO`` rule.
    goal_radius : float or None
        Adds the ``at_goal`` mode (the robot stops once the offset point is within it).
    v_max, omega_max : float or None
        The robot's saturations (piecewise locations).
    attraction_chart : {"goal_polar", "offset"}
        Coordinates of the attraction mode (see the module notes).
    box : (lo, hi), optional
        Initial poses (only used to check the initial memory; default: the goal).

    Returns
    -------
    VerifiableSystem
        State ``(x, y, theta)``; parameters ``K, l1, Kp, v_avoid, goal_x, goal_y, goal_radius,
        d_detect``, ``obstacles[i,0..3]`` (centre, radius, influence radius) and ``v_max``,
        ``omega_max`` when given.
    """
    if not (l1 > 0 and K > 0 and Kp > 0):
        raise ValueError(f"reactive_limit_cycle_system: need l1, K, Kp > 0, got {l1}, {K}, {Kp}")
    circles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    influence = lc.influence_radius(float(robot_radius), circles[:, 2], float(margin))
    table = np.column_stack([circles, influence]).reshape(-1, 4)
    params = ReactiveParams(float(goal[0]), float(goal[1]), float(goal_radius if goal_radius is not None else 0.0),
                            float(K), float(l1), float(Kp), float(v_avoid), float(d_detect), table)
    definition = REACTIVE_LIMIT_CYCLE if goal_radius is not None else \
        dataclasses.replace(REACTIVE_LIMIT_CYCLE, goal_error=None)
    robot = ModelParams(radius=float(robot_radius), v_max=math.inf if v_max is None else float(v_max),
                        omega_max=math.inf if omega_max is None else float(omega_max))
    lo, hi = box if box is not None else ((goal[0], goal[1], 0.0), (goal[0], goal[1], 0.0))
    return definition_system(definition, params, lo, hi, model_params=robot,
                             hints=reactive_hints(circles.shape[0], float(d_detect), attraction_chart)).system
