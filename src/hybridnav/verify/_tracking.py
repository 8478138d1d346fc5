"""Seed 001's ``tracking_limit_cycle`` for the verifier: enclosure hints for its definition.

The automaton is the simulator's :func:`hybridnav.controllers.tracking.tracking_definition`
(hard or regularized, a line reference) through
:func:`~hybridnav.verify._automaton.definition_system`. Its locations: ``tracking``,
``avoidance:<i>:cw|ccw`` and, regularized, ``go_to_goal:<i>:cw|ccw``, per obstacle ``i`` (the
controller memory set at entry). The line reference is projected by a law of the pose (the
reference point and its heading are interval functions of ``(x, y)``); the definition reads no
time. A waypoint reference is projected by a global search along the path (its perception
``y.path``), which the verifier does not lower: such scenarios get ``null`` with that reason.

The hints:

- **memories**: the memory ``(obstacle, direction, P_x, P_y, theta_P, theta_end)`` holds real
  numbers fixed per obstacle (:func:`~hybridnav.controllers.tracking.tracking_params`): entering
  avoidance sets obstacle ``k``'s row, re-entering tracking keeps the row with no obstacle
  (``-1``; locations ``tracking:after:<k>``), and the initial memory is "no obstacle", zeros;
- **bounds**: ``V_in`` (the tracking value at the last switch-in to tracking) is integrated from
  its initial interval ``V_TT(box)`` and read by the enclosure as the invariant interval
  ``[0, max(sup V_TT(box), V_floor)]``: the only reset that changes it, ``target_reached``, sets
  ``V_in := V_TT`` where ``V_TT <= max(V_in, V_floor)``, and ``V_TT >= 0``. The re-entry test
  ``V_TT <= max(V_in, V_floor)`` is then undecided on ``[V_floor, sup V_TT(box)]``, where both
  branches are carried;
- ``avoidance:<i>:<dir>`` in limit-cycle coordinates ``(r, phi, theta_e)`` about obstacle ``i``
  with ``R_c = R_s + cycle_margin`` and ``v = K``
  (:func:`avoidance_field_polar`: with or without the heading feed-forward, checked against
  the push-forward of the definition's flow when the system is built);
- ``go_to_goal:<i>:<dir>`` in the target-polar chart ``(rho, alpha, phi)`` about its virtual
  target ``P`` (:func:`_target_polar_chart`): the bearing of ``P`` from the position alone, where
  the definition's ``atan2`` of heading-rotated offsets spans every angle on a wide heading;
- go-to-goal's switch from approaching ``P`` to turning on the spot (``where(e <= delta_P,
  ...)`` inside its law) as two pieces (:class:`~hybridnav.verify._automaton.Split`):
  ``go_to_goal:<i>:<dir>`` (``e >= delta_P``, the law with ``delta_P := -inf``) and
  ``go_to_goal:<i>:<dir>:at_target`` (``e <= delta_P``, ``delta_P := +inf``: ``v = 0``), the
  margin ``delta_P - rho`` read in the chart where the set is held in it. The inside piece is
  never left but by the definition's transitions (the robot stops there: ``kept``), is enclosed
  in ``(x, y, theta)`` (the chart's angles about ``P`` carry the position's width) and reads
  ``target_reached`` without its ``e <= delta_P`` conjunct, its invariant (``guards``);
- hard switching: ``obstacle_cleared`` is avoidance's invariant exit (``D_RO <= R_s`` at the
  entry), and the tracking after it is a location of its own per obstacle and direction
  (``keyed``: the exit keeps the memory, which tracking's laws do not read), ``tracking:after:<i>:<dir>``,
  held in that avoidance's limit-cycle chart, the same :class:`Chart` object
  (:func:`_tracking_after_chart`: the robot's motion in the chart, :func:`limit_cycle_motion`,
  under the definition's tracking law at ``from_chart(w)``), so that sets jumping back and forth
  across the shared zero level ``D_RO = R_s`` keep their coordinates; hard switching's
  locations take no bounding pairs (``lohner_only``: the Lohner method keeps the thin sets of
  the limit cycle and of the tracking after it, which boxes widen until they straddle
  ``R_s`` before the true set does);
- the choice of ``enter_avoidance`` (the nearest detected obstacle, ahead and not the one just
  avoided when regularized) as a margin per obstacle, made of the guard's own terms;
- ``end_point_passed`` with the robot's polar angle on the branch nearest ``theta_end`` (the
  definition's ``atan2`` spans every angle on a box across its cut at ``phi = pi``, where a robot
  on the line meets the obstacle), checked equal to the definition's margin.
- ``target_reached`` intersected with ``delta_P - rho`` in go-to-goal's chart (checked equal to
  the definition's margin).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

from hybridnav.controllers import limit_cycle as lc
from hybridnav.controllers.tracking import TrackingParams
from hybridnav.verify._automaton import ChartHint, Hints, Split, _exact, _namespace
from hybridnav.verify._reactive import angle_near
from hybridnav.verify._system import Chart, ChartPoint

__all__ = ["avoidance_field_polar", "tracking_hints"]

Comps = tuple[Any, ...]
_OBSTACLE_COLUMNS = (0, 1, 2, 3, 4, 5, 6, 7, 8)  # x, y, R_s, s_O, direction, P_x, P_y, theta_P, theta_end


def _row(i: int, p: Mapping[str, Any]) -> tuple[Any, ...]:
    return tuple(p[f"obstacles[{i},{k}]"] for k in _OBSTACLE_COLUMNS)


def avoidance_field_polar(r: Any, theta_e: Any, Rc: Any, direction: float, speed: Any, Kp: Any,
                          feedforward: bool, xp: Any) -> tuple[Any, Any, Any]:
    """Tracking's avoidance loop in limit-cycle coordinates ``(r, phi, theta_e)``.

    ``dr/dt`` and ``dphi/dt`` are those of
    :func:`~hybridnav.controllers.limit_cycle.avoidance_field_polar` (``v = K``); with the
    heading feed-forward ``dtheta_e/dt = -K_p theta_e``; without it (the paper's
    ``omega = K_p theta_e``) ``dtheta_e/dt = dtheta_d/dt - K_p theta_e``, where the field's
    direction ``theta_d = phi + psi(r)``, ``psi = atan2(-d, c)``, ``c = R_c^2 - r^2``, moves at
    ``dphi/dt - 2 d r (dr/dt) / (1 + c^2)``.

    Parameters
    ----------
    r, theta_e : array of shape (N,)
    Rc, speed, Kp : float
    direction : float
        +1 clockwise, -1 counter-clockwise.
    feedforward : bool
    xp : namespace

    Returns
    -------
    dr, dphi, dtheta_e : array of shape (N,)
    """
    dr, dphi, decay = lc.avoidance_field_polar(r, 0.0 * r, theta_e, Rc, direction, speed, Kp, xp)
    if feedforward:
        return dr, dphi, decay
    c = Rc**2 - r**2
    return dr, dphi, dphi - 2.0 * direction * r * dr / (1.0 + c**2) + decay


def _radius(i: int, p: Mapping[str, Any]) -> Any:
    return p[f"obstacles[{i},2]"] + p["cycle_margin"]


@functools.cache  # one object per obstacle and direction: avoidance and the tracking after it share it
def _limit_cycle_coordinates(i: int, direction: float) -> Chart:
    """The limit-cycle chart ``(r, phi, theta_e)`` about obstacle ``i`` (``R_c = R_s +
    cycle_margin``), the polar angle from both atan2 branches."""

    def radius(p: Mapping[str, Any]) -> Any:
        return _radius(i, p)

    def to_chart(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        # lc.to_limit_cycle_coordinates, with the polar angle from both atan2 branches: a robot
        # tracking the line meets the obstacle straight ahead, at phi = pi, on atan2's cut
        xs = z[0] - p[f"obstacles[{i},0]"]
        ys = z[1] - p[f"obstacles[{i},1]"]
        f1, f2 = lc.limit_cycle_field(xs, ys, radius(p), direction, xp)
        theta_e = lc.heading_error(f1, f2, z[2], xp)
        r = xp.sqrt(xs**2 + ys**2)
        branch = z[2] + theta_e - lc.limit_cycle_heading_offset(r, radius(p), direction, xp)
        return (r, angle_near(ys, xs, branch, xp), theta_e) + tuple(z[3:])

    def from_chart(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        ox, oy = p[f"obstacles[{i},0]"], p[f"obstacles[{i},1]"]
        return lc.from_limit_cycle_coordinates(w[0], w[1], w[2], ox, oy, radius(p), direction, xp) + tuple(w[3:])

    return Chart(to_chart, from_chart, ("r", "phi", "theta_e"))


def _limit_cycle_chart(i: int, direction: float, feedforward: bool) -> ChartHint:
    def field(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        rates = avoidance_field_polar(w[0], w[2], _radius(i, p), direction, p["speed"], p["Kp"], feedforward, xp)
        return tuple(rates) + tuple(0.0 * c for c in w[3:])

    return ChartHint(_limit_cycle_coordinates(i, direction), field)


def limit_cycle_motion(r: Any, theta_e: Any, v: Any, omega: Any, Rc: Any, direction: float,
                       xp: Any) -> tuple[Any, Any, Any]:
    """A unicycle's motion in the limit-cycle coordinates ``(r, phi, theta_e)`` of a cycle of
    radius ``Rc`` under any input ``(v, omega)``: ``theta - phi = psi(r) - theta_e``, so
    ``dr/dt = v cos(psi - theta_e)``, ``dphi/dt = v sin(psi - theta_e) / r`` (those of
    :func:`~hybridnav.controllers.limit_cycle.avoidance_field_polar` at speed ``v``) and
    ``dtheta_e/dt = dtheta_d/dt - omega``, ``theta_d = phi + psi(r)`` moving at ``dphi/dt -
    2 d r (dr/dt) / (1 + c^2)``.

    Parameters
    ----------
    r, theta_e, v, omega : array of shape (N,)
    Rc : float
    direction : float
        +1 clockwise, -1 counter-clockwise.
    xp : namespace

    Returns
    -------
    dr, dphi, dtheta_e : array of shape (N,)
    """
    dr, dphi, _ = lc.avoidance_field_polar(r, 0.0 * r, theta_e, Rc, direction, v, 0.0, xp)
    c = Rc**2 - r**2
    return dr, dphi, dphi - 2.0 * direction * r * dr / (1.0 + c**2) - omega


def _tracking_after_chart(i: int, direction: float) -> ChartHint:
    """Tracking after the hard exit from avoidance of obstacle ``i``: in that avoidance's own
    limit-cycle chart (the same :class:`Chart` object, so that a set jumping between the two
    keeps its coordinates), the definition's tracking law at ``from_chart(w)`` and the robot's
    motion in the chart (:func:`limit_cycle_motion`)."""

    def motion(w: Comps, u: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        rates = limit_cycle_motion(w[0], w[2], u[0], u[1], _radius(i, p), direction, xp)
        return tuple(rates) + tuple(0.0 * c for c in w[3:])

    return ChartHint(_limit_cycle_coordinates(i, direction), motion=motion)


def _target_polar_chart(target_x: float, target_y: float, target_heading: float) -> ChartHint:
    """Go-to-goal about its virtual target ``P``: ``(rho, alpha, phi)``, ``rho = e = |P - p|``,
    ``phi`` the bearing of ``P`` on the branch nearest the heading, ``alpha = phi - theta`` (the
    law's ``theta~`` without its ``atan2`` cut: on intervals the definition's
    ``atan2(e_y cos theta - e_x sin theta, e_x cos theta + e_y sin theta)`` spans every angle as
    soon as the heading interval lets its second argument reach 0). With the unicycle,
    ``rho' = -v cos(alpha)``, ``phi' = v sin(alpha) / rho``, ``alpha' = phi' - omega``; the
    law's ``theta~`` is ``wrap_angle(alpha)`` (beyond ``±pi`` it jumps, and the Taylor series
    raises ``NotSmooth``) and ``theta_P ⊖ theta = wrap_angle(theta_P - phi + alpha)``."""

    def to_chart(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        dx = target_x - z[0]
        dy = target_y - z[1]
        phi = angle_near(dy, dx, z[2], xp)
        return (xp.sqrt(dx**2 + dy**2), phi - z[2], phi) + tuple(z[3:])

    def from_chart(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        rho, alpha, phi = w[:3]
        return (target_x - rho * xp.cos(phi), target_y - rho * xp.sin(phi), phi - alpha) + tuple(w[3:])

    def field(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        xp = _namespace(xp)  # (with where)
        rho, alpha, phi = w[:3]
        bearing = xp.wrap_angle(alpha)
        gain = _exact(p["v_max"]) / (1.0 + rho)
        cos_b = xp.cos(bearing)
        K_theta, k_theta = _exact(p["K_theta"]), _exact(p["k_theta"])
        at_target = rho <= _exact(p["delta_P"])
        v = xp.where(at_target, 0.0, gain * rho * cos_b)
        omega = xp.where(at_target, K_theta * xp.tanh(k_theta * xp.wrap_angle(target_heading - phi + alpha)),
                         gain * cos_b * xp.sin(bearing) + K_theta * xp.tanh(k_theta * bearing))
        phi_dot = v * xp.sin(alpha) / rho
        return (-v * xp.cos(alpha), phi_dot - omega, phi_dot) + tuple(0.0 * c for c in w[3:])

    return ChartHint(Chart(to_chart, from_chart, ("rho", "alpha", "phi")), field, bounding=False)


def _selection(n_obstacles: int, regularized: bool):
    """``selection(reason, memory)``: where the entering reset picks obstacle ``memory[0]``, as a
    margin: it is detected (``R_s - D_RO >= 0``), allowed (regularized: ahead of the robot's
    projection) and no other allowed detected obstacle has a smaller gap ``D_RO - R_s``
    (ties: either). The obstacle just avoided is excluded by the location the transition leaves
    (its memory), which the guard itself reads."""

    def gap(k: int, z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
        row = _row(k, p)
        return xp.sqrt((z[0] - row[0]) ** 2 + (z[1] - row[1]) ** 2) - row[2]

    def ahead(k: int, z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
        s_robot = (z[0] - p["line_x0"]) * p["line_ux"] + (z[1] - p["line_y0"]) * p["line_uy"]
        return _row(k, p)[3] - s_robot

    def allowed_detected(k: int, z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
        m = -gap(k, z, p, xp)
        return xp.minimum(m, ahead(k, z, p, xp)) if regularized else m

    def selection(reason: str, memory: tuple[float, ...]) -> Any:
        if reason not in ("obstacle_detected", "new_obstacle"):
            return None
        i = int(memory[0])
        if not 0 <= i < n_obstacles:
            return False  # where the guard holds the reset picks an obstacle

        def margin(z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            m = allowed_detected(i, z, p, xp)
            for k in range(n_obstacles):
                if k != i:
                    m = xp.minimum(m, xp.maximum(-allowed_detected(k, z, p, xp), gap(k, z, p, xp) - gap(i, z, p, xp)))
            return m

        return margin

    return selection


def _rho(chart: Any, memory: tuple[float, ...], z: Comps, xp: Any) -> Any:
    """``e = |p - P|`` (``P = memory[2:4]``): the target-polar ``rho`` where the set is held in
    go-to-goal's chart ``chart("go_to_goal", memory)``, else from the position."""
    hint = chart("go_to_goal", memory)
    coords = z.in_chart(hint.chart) if isinstance(z, ChartPoint) and hint is not None else None
    return coords[0] if coords is not None else xp.sqrt((z[0] - memory[2]) ** 2 + (z[1] - memory[3]) ** 2)


def _target_reached(chart: Any):
    """``target_reached`` (``|p - P| <= delta_P`` and ``V_TT <= max(V_in, V_floor)``) as the
    definition's margin intersected with ``delta_P - e`` read in go-to-goal's chart (the same
    value: the definition's is the minimum of it and the value test); the definition's
    ``hypot`` of a chart set's output box is nearer ``P`` than the set."""

    def margins(memory: tuple[float, ...] | None, definition: Any) -> Any:
        if memory is None or memory[0] < 0:
            return None

        def margin(z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            return xp.minimum(definition(z, p, xp), p["delta_P"] - _rho(chart, memory, z, xp))

        return margin

    return margins


def _at_target(chart: Any):
    """Go-to-goal's switch to turning on the spot, ``e <= delta_P``, as a :class:`Split`: the
    margin ``delta_P - e`` (``e = rho``, read from the target-polar coordinates where a set is held
    in them: ``chart(memory)``'s), the law's branches by ``delta_P := ±inf`` (it reads ``delta_P``
    in that test only; checked when the system is built)."""

    def margin(memory: tuple[float, ...] | None) -> Any:
        def at_target(z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            return p["delta_P"] - _rho(chart, memory, z, xp)

        return at_target

    return Split(margin, inside={"delta_P": math.inf}, outside={"delta_P": -math.inf}, tag="at_target",
                 centre=lambda memory: (memory[2], memory[3]), kept=True,
                 chart_inside=False, guards=frozenset({"target_reached"}))


def _end_passed(memory: tuple[float, ...] | None, definition: Any) -> Any:
    """``end_point_passed`` with the polar angle ``phi`` on the branch nearest ``theta_end``
    (so that ``theta_end - phi`` is ``theta_end ⊖ phi``): a robot on the line meets the obstacle
    at ``phi = pi``, on atan2's cut, where the definition's ``wrap_angle(theta_end - atan2(...))``
    spans every angle on intervals."""
    if memory is None or memory[0] < 0:
        return None
    i, direction, theta_end = int(memory[0]), memory[1], memory[5]

    def margin(z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
        ox, oy, r_s = p[f"obstacles[{i},0]"], p[f"obstacles[{i},1]"], p[f"obstacles[{i},2]"]
        progress = direction * (theta_end - angle_near(z[1] - oy, z[0] - ox, theta_end, xp))
        passed = xp.minimum(progress, 0.5 * math.pi - progress)
        to_end = xp.sqrt((z[0] - ox - r_s * math.cos(theta_end)) ** 2 + (z[1] - oy - r_s * math.sin(theta_end)) ** 2)
        return xp.maximum(passed, p["delta_end"] - to_end)

    return margin


def tracking_hints(params: TrackingParams, regularized: bool) -> Hints:
    """The enclosure hints of ``tracking_limit_cycle`` on a line reference (see the module notes).

    Parameters
    ----------
    params : TrackingParams
        The controller's parameters (its obstacles' rows give the memory values).
    regularized : bool
        ``switching: regularized`` (else hard).

    Returns
    -------
    Hints
    """
    rows = params.obstacles
    n_obstacles = rows.shape[0]
    # entering avoidance of obstacle k sets its row; re-entering tracking keeps it with no obstacle
    memories = tuple((float(k), float(r[4]), float(r[5]), float(r[6]), float(r[7]), float(r[8]))
                     for k, r in enumerate(rows))
    memories += tuple((-1.0,) + m[1:] for m in memories)
    v_floor = float(params.V_floor)
    feedforward = bool(params.heading_feedforward > 0.0)

    @functools.cache  # one chart object per location (a margin reads a set's coordinates in it)
    def chart(mode: str, memory: tuple[float, ...] | None) -> ChartHint | None:
        if mode == "avoidance" and memory is not None:
            i = int(memory[0])
            if 0 <= i < n_obstacles and memory[1] in (1.0, -1.0):
                return _limit_cycle_chart(i, memory[1], feedforward)
        if mode == "go_to_goal" and memory is not None and memory[0] >= 0:
            return _target_polar_chart(memory[2], memory[3], memory[4])
        if mode == "tracking" and not regularized and memory is not None and memory[0] >= 0 \
                and memory[1] in (1.0, -1.0):
            return _tracking_after_chart(int(memory[0]), memory[1])
        return None

    def label(mode: str, memory: tuple[float, ...]) -> str:
        if memory[0] < 0:  # no obstacle: initially, or after the one whose row it keeps
            after = [k for k, m in enumerate(memories) if m[1:] == memory[1:] and m[0] >= 0]
            return f"after:{after[0]}" if after and any(memory[1:]) else "none"
        side = {1.0: "cw", -1.0: "ccw"}.get(memory[1], f"{memory[1]:g}")
        if mode == "tracking":  # hard: the memory is kept at the exit from avoidance
            return f"after:{int(memory[0])}:{side}"
        return f"{int(memory[0])}:{side}"

    def v_in_bound(lo: float, hi: float) -> tuple[float, float]:
        return 0.0, max(hi, v_floor) if math.isfinite(hi) else math.inf

    return Hints(chart=chart, exits={} if regularized else {"avoidance": "obstacle_cleared"},
                 selection=_selection(n_obstacles, regularized), memory_label=label, memories=memories,
                 bounds={"V_in": v_in_bound}, splits={"go_to_goal": _at_target(chart)} if regularized else {},
                 margins={"end_point_passed": _end_passed, "target_reached": _target_reached(chart)}
                 if regularized else {}, keyed=frozenset() if regularized else frozenset({"tracking"}),
                 lohner_only=frozenset() if regularized else frozenset({"tracking", "avoidance"}))
