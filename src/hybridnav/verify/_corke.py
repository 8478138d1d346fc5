"""Charts for Corke's laws (``move_to_point``, ``move_to_pose``, ``follow_line``,
``follow_circle``): coordinates in which the closed loop is smooth and the set contracts.

Each chart is a :class:`~hybridnav.verify._automaton.ChartHint` with a ``command`` (the law's
output written in the chart) and a ``motion`` (the unicycle's, and the controller states',
motion in the chart under the applied input), so it serves every saturation piece (``v_max``,
``omega_max``) and the wheel-speed limit; the definition's flow stays the system, and each
location's chart field is checked against its push-forward when the system is built.

- **goal-polar** ``(rho, alpha, phi)`` for ``move_to_point`` and ``move_to_pose`` (Corke's polar
  form): ``rho`` the distance to the goal, ``phi`` the bearing of the goal from the robot (the
  branch nearest the heading ``h = theta + flip``, ``flip = pi`` for a robot driving in
  reverse), ``alpha = phi - h``; Corke's ``beta = theta* + flip - phi``. With ``s = direction *
  v`` the speed along ``h``: ``rho' = -s cos(alpha)``, ``phi' = s sin(alpha) / rho``,
  ``alpha' = phi' - omega``. The law's wrapped angles are ``wrap_angle(alpha)`` and
  ``wrap_angle(beta)``: smooth while they stay inside (-pi, pi) (beyond, the law itself jumps and
  the Taylor series raises ``NotSmooth``); the flow is smooth away from ``rho = 0``, and with a
  goal radius the ``at_goal`` transition fires before.
- **line-relative** ``(s, w_d, w_e)`` for ``follow_line``: ``s`` along the direction of travel
  ``H``, ``d`` the signed distance, ``e = theta - H`` (``s' = v cos(e)``, ``d' = v sin(e)``,
  ``e' = omega``, ``omega = -K_d d + K_h wrap_angle(-e)``), and ``(d, e) = (v w_d, a w_d + c
  w_e)`` the basis in which the loop's linear part at the line is a rotation with decay (see
  :func:`_line_basis`): a box of ``(d, e)`` grows under it (the box log-norm of ``[[0, v], [-K_d,
  -K_h]]`` is ``v > 0``) while a box of ``(w_d, w_e)`` contracts (log-norm ``a + c < 0``) unless
  the loop is lightly damped.
- **pursuit-relative** ``(r, alpha, gamma, I, y_f, t)`` for ``follow_circle``: ``r`` the range to
  the pursuit point ``P(t)`` (at angle ``phi_c(t)`` on the circle), ``psi`` its bearing (nearest
  the heading), ``alpha = psi - theta``, ``gamma = psi - phi_c(t)``, the speed integral, the
  filtered measurement and the time: with ``R w`` the pursuit point's speed,
  ``r' = R w sin(gamma) - v cos(alpha)``, ``psi' = (R w cos(gamma) + v sin(alpha)) / r``.

The goal-polar and line-relative charts are enclosed by the Lohner method, not the hybrid
bounding method: the heading and distance errors rotate as they decay, where Müller's bounds grow
(benchmark scenes at 10 s, ratio to the Monte Carlo hull: ``follow_line`` 1.55 / 31 / 96 -> 1.24 /
3.1 / 13 in ``(s, d, e)``, 1.21 / 2.8 / 4.3 in ``(s, w_d, w_e)``, ``move_to_point`` 1.52 / 1.85 / 2.34 -> 1.30 / 1.52 / 1.86, ``move_to_pose`` 1.43 / 2.90 /
5.59 -> 1.10 / 1.27 / 1.62; with one chart object shared by a location's saturation pieces, so that
entry sets keep their coordinates, and the speed not divided by ``rho`` where it is free:
``move_to_point`` 1.16 / 1.13 / 1.01, ``move_to_pose`` 1.09 / 1.19 / 1.39). The pursuit-relative
chart's sets are of second order (``taylor_model``: Taylor models of the start box's coordinates
plus a Lohner part): the bearing of a pursuit point 0.2-0.5 m ahead is curved over a set (``1 /
r``), which first-order sets cannot carry (its benchmark enclosure lasted 1.73 s with boxes in the
bounding mode, 1.29 s with Lohner; now the 10 s horizon: 11.8 / 12.2 / 13.3 times the simulated
spread with 8 sets, 2.0 with 32).
The line-relative chart is affine and its flow's linear part conformal: its sets keep their shape
(``parallelepiped``), from the exact image of the start box on (``follow_line`` 1.21 / 2.83 /
4.27 -> 1.09 / 1.10 / 1.08). ``move_to_pose``'s sets are doubletons (``doubleton``), from the
chart image of the start box on: ``alpha`` collapses onto the slow bearing and the image of a box
is a flat hexagon, which QR coordinates wrap (1.07 / 1.17 / 1.39 -> 1.02 / 1.07 / 1.18).

``move_to_pose``'s jump at ``beta = +/-pi`` (given the controller's parameters) is two pieces of
its location, each with its branch of ``beta`` (:func:`_beta_jump_split`): a start on the jump
(``002-move-to-pose``) starts on its side, decided in exact arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

import numpy as np

from hybridnav.controllers.pid import pid_output
from hybridnav.laws import lower
from hybridnav.verify._automaton import ChartHint, Hints, Split, _exact, _namespace
from hybridnav.verify._interval import IVal
from hybridnav.verify._reactive import angle_near
from hybridnav.verify._system import Chart, ChartPoint
from hybridnav.xp import numpy_namespace as nxp

__all__ = ["CORKE_TYPES", "corke_hints"]

Comps = tuple[Any, ...]

#: The controller types with a chart here.
CORKE_TYPES = ("move_to_point", "move_to_pose", "follow_line", "follow_circle")


def _get(p: Mapping[str, Any], name: str) -> Any:
    """A parameter as the float it is when fixed (an interval when uncertain)."""
    return _exact(p[name])


# ---------------------------------------------------------------------------------------------
# goal-polar chart (move_to_point, move_to_pose)


def _goal_polar_chart(direction: float) -> Chart:
    flip = (1.0 - direction) * (math.pi / 2.0)

    def to_chart(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        x, y, theta = z[:3]
        dx = _get(p, "goal_x") - x
        dy = _get(p, "goal_y") - y
        phi = angle_near(dy, dx, theta + flip, xp)
        return (xp.sqrt(dx * dx + dy * dy), phi - theta - flip, phi) + tuple(z[3:])

    def from_chart(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        rho, alpha, phi = w[:3]
        return (_get(p, "goal_x") - rho * xp.cos(phi), _get(p, "goal_y") - rho * xp.sin(phi),
                phi - alpha - flip) + tuple(w[3:])

    return Chart(to_chart, from_chart, ("rho", "alpha", "phi"))


def _goal_polar_motion(direction: float):
    def motion(w: Comps, u: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        rho, alpha, _ = w[:3]
        s = direction * u[0]
        phi_dot = s * xp.sin(alpha) / rho
        return (-s * xp.cos(alpha), phi_dot - u[1], phi_dot)

    return motion


def _goal_polar_free_speed_motion(gain: str):
    """The motion where the speed is the command's, ``s = gain * rho`` along the heading:
    ``phi' = gain sin(alpha)``, without dividing the speed by ``rho`` (on intervals ``[rho] /
    [rho]`` is wider than 1 by the relative width of ``rho``, which is large near the goal)."""

    def motion(w: Comps, u: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        rho, alpha, _ = w[:3]
        k = _get(p, gain)
        phi_dot = k * xp.sin(alpha)
        return (-k * rho * xp.cos(alpha), phi_dot - u[1], phi_dot)

    return motion


def _move_to_point_command(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    rho, alpha, _ = w[:3]
    return _get(p, "K_v") * rho, _get(p, "K_h") * xp.wrap_angle(alpha)


def _flip(direction: float) -> float:
    """The heading offset of the driving direction (0 forward, pi reverse), as the law computes it."""
    return (1.0 - direction) * (math.pi / 2.0)


def _move_to_pose_command(direction: float, side: int | None = None):
    """The law in the goal-polar chart; with ``side``, Corke's ``beta = wrap_angle(b)`` (``b =
    theta* + flip - phi``) on one branch, smooth across the law's jump at ``b = pi``: ``2
    wrap_angle(b / 2)`` (``b`` in [-pi, pi] modulo 4 pi, side 0) or ``2 wrap_angle(b / 2 - pi)``
    (``b`` in [pi, 3 pi], side 1)."""
    flip = _flip(direction)

    def command(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
        rho, alpha, phi = w[:3]
        b = _get(p, "goal_theta") + flip - phi
        if side is None:
            beta = xp.wrap_angle(b)
        else:
            beta = 2.0 * xp.wrap_angle(0.5 * b - (math.pi if side else 0.0))
        return (direction * _get(p, "K_rho") * rho,
                _get(p, "K_alpha") * xp.wrap_angle(alpha) + _get(p, "K_beta") * beta, 0.0)

    return command


#: pi to 60 digits, for where the law's jump lies between doubles.
_PI = Fraction("3.141592653589793238462643383279502884197169399375105820974944592307816")


def _beta_jump_split(goal: tuple[float, float, float]) -> Split:
    """``move_to_pose``'s jump at ``beta = +/-pi`` (``b = theta* + flip - phi = pi`` modulo 2 pi,
    where the two sides turn at ``-/+ omega_max``) as two pieces of its location, read in the
    goal-polar chart of the location's driving direction (its memory): margin ``-cos(b / 2)``
    (``<= 0`` for ``b`` in [-pi, pi] modulo 4 pi, the outside piece, where the law's
    ``wrap_angle(pi) = pi`` puts the jump itself), each piece with its branch of ``beta``
    (:func:`_move_to_pose_command`), and the initial set divided at the cut ``phi = theta* + flip
    - pi`` (modulo 4 pi) in exact arithmetic: its part above (``b <= pi``) starts outside, the
    part below inside. ``goal``: ``(x*, y*, theta*)``; the pieces' flows are checked about the
    point 1 m from the goal on the cut."""

    def margin(memory: tuple[float, ...]):
        direction = float(memory[0])
        flip, chart = _flip(direction), _GOAL_POLAR[direction]

        def m(z: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            coords = z.in_chart(chart) if isinstance(z, ChartPoint) else None
            phi = (coords if coords is not None else chart.to_chart(tuple(z), p, xp))[2]
            return -xp.cos(0.5 * (_get(p, "goal_theta") + flip - phi))

        return m

    def charts(memory: tuple[float, ...], side: int) -> ChartHint:
        direction = float(memory[0])
        return ChartHint(_GOAL_POLAR[direction], command=_move_to_pose_command(direction, side),
                         motion=_goal_polar_motion(direction), free_speed_motion=_goal_polar_free_speed_motion("K_rho"),
                         bounding=False, doubleton=True)

    def cut(memory: tuple[float, ...]) -> tuple[int, Any, Any]:
        direction = float(memory[0])
        flip = Fraction(_flip(direction))

        def cuts(lo: np.ndarray, hi: np.ndarray, params: Mapping[str, tuple[float, float]]
                 ) -> tuple[np.ndarray, np.ndarray]:
            t_lo, t_hi = (Fraction(float(v)) + flip for v in params["goal_theta"])
            below, above = np.empty(len(lo)), np.empty(len(lo))
            for i, (a, b) in enumerate(zip(lo, hi)):
                j = _nearest_cut(float(t_lo) - 0.5 * (float(a) + float(b)))
                below[i] = _double_at_or_above(t_hi - _PI * (1 + 4 * j))
                above[i] = _double_at_or_below(t_lo - _PI * (1 + 4 * j))
            return below, above

        def sides(lo: np.ndarray, hi: np.ndarray, params: Mapping[str, tuple[float, float]]
                  ) -> tuple[np.ndarray, np.ndarray]:
            n = len(lo)
            side, bound = np.zeros(n, int), np.zeros(n)
            (g_lo, g_hi), (x_lo, x_hi), (y_lo, y_hi) = (params[k] for k in ("goal_theta", "goal_x", "goal_y"))
            if g_lo != g_hi or x_lo != x_hi or y_lo != y_hi:
                return side, bound  # an uncertain goal: every box across
            t = Fraction(g_lo) + flip
            sin_t, cos_t = _sin_cos(t)
            chart = _GOAL_POLAR[direction]
            for i in range(n):
                xs, ys = (lo[i, 0], hi[i, 0]), (lo[i, 1], hi[i, 1])
                corners = [(x, y) for x in xs for y in ys]
                dxs = np.array([x_lo - x for x, _ in corners])
                dys = np.array([y_lo - y for _, y in corners])
                rho = np.hypot(dxs, dys)
                if not np.all(rho > 0.0) or (xs[0] <= x_lo <= xs[1] and ys[0] <= y_lo <= ys[1]):
                    continue  # the goal in the box: every bearing
                phi = chart.to_chart((np.array([x for x, _ in corners]), np.array([y for _, y in corners]),
                                      np.full(4, 0.5 * (lo[i, 2] + hi[i, 2]))), params_mid(params), nxp)[2]
                b = float(t) - phi  # the corners' b on the branch of the box's heading
                j = _nearest_cut(float(np.mean(b)))
                flipped = abs(float(np.mean(b)) - math.pi * (1 + 4 * j)) > math.pi  # nearer a cut at 3 pi
                near = np.abs(np.mod(b, 2.0 * math.pi) - math.pi) < 1e-6
                if not near.any():  # far from the cut: the margin in doubles, with room for rounding
                    m = -np.cos(0.5 * (b - 4.0 * math.pi * j))
                    if np.all(m < -1e-9):
                        side[i], bound[i] = 1, float(np.max(m)) + 1e-9
                    elif np.all(m > 1e-9):
                        side[i], bound[i] = -1, -float(np.min(m)) + 1e-9
                    continue
                # near it: the sign of rho sin(b) = sin(T) dx - cos(T) dy, exactly (to 1e-40)
                sigma = [sin_t * (Fraction(x_lo) - Fraction(x)) - cos_t * (Fraction(y_lo) - Fraction(y))
                         for x, y in corners]
                if all(v > _EPS for v in sigma) or all(v < -_EPS for v in sigma):
                    up = sigma[0] > 0  # b just below pi: the outside (above) side of a cut at pi
                    side[i] = (1 if up else -1) * (-1 if flipped else 1)
                    # margin of leaving it <= -sin(d / 2) <= -d / pi <= -|sin b| / pi, d the distance to the cut
                    least = min(abs(v) for v in sigma) - _EPS
                    bound[i] = math.nextafter(-float(least / (_PI * Fraction(float(np.max(rho)) * (1.0 + 1e-12)))),
                                              math.inf)
            return side, bound

        return 2, sides, cuts

    def centre(memory: tuple[float, ...]) -> tuple[float, float]:
        heading = goal[2] + _flip(float(memory[0]))
        return goal[0] + math.cos(heading), goal[1] + math.sin(heading)

    return Split(margin, {}, {}, "beta_cut", centre, charts=charts, cut=cut)


#: Below the error of :func:`_sin_cos` products with coordinates of a few km.
_EPS = Fraction(1, 10 ** 40)


def _nearest_cut(b: float) -> int:
    """``j`` of the cut ``b = pi (1 + 4 j)`` nearest ``b``."""
    return round((b - math.pi) / (4.0 * math.pi))


def _sin_cos(x: Fraction) -> tuple[Fraction, Fraction]:
    """``sin x``, ``cos x`` to about 1e-50 (Taylor series after reducing ``x`` modulo 2 pi)."""
    x = x - 2 * _PI * round(x / (2 * _PI))
    x = Fraction(round(x * 10 ** 60), 10 ** 60)
    sin, cos, term, k = Fraction(0), Fraction(0), Fraction(1), 0
    while True:
        if k % 2 == 0:
            cos += term if k % 4 == 0 else -term
        else:
            sin += term if k % 4 == 1 else -term
        k += 1
        term = term * x / k
        if abs(term) < Fraction(1, 10 ** 55):
            return sin, cos


def params_mid(params: Mapping[str, tuple[float, float]]) -> dict[str, float]:
    """Each parameter's midpoint (a chart's branch choice reads fixed values)."""
    return {k: 0.5 * (a + b) for k, (a, b) in params.items()}


def _double_at_or_below(x: Fraction) -> float:
    """The largest double at or below ``x``."""
    f = float(x)
    return f if Fraction(f) <= x else math.nextafter(f, -math.inf)


def _double_at_or_above(x: Fraction) -> float:
    """The smallest double at or above ``x``."""
    f = float(x)
    return f if Fraction(f) >= x else math.nextafter(f, math.inf)


# ---------------------------------------------------------------------------------------------
# line-relative chart (follow_line)


def _nominal(p: Mapping[str, Any], name: str) -> float:
    """A parameter's value (its midpoint when uncertain): the chart's basis is any fixed one."""
    value = p[name]
    return float(value.mid) if isinstance(value, IVal) else float(value)


def _line_basis(p: Mapping[str, Any]) -> tuple[float, float, float]:
    """``(v, a, c)``: ``d = v w_d``, ``e = a w_d + c w_e`` puts the linear part of the ``(d, e)``
    loop at the line (``d' = v e``, ``e' = -K_d d - K_h e``) in the form ``[[a, c], [disc / (4
    c), a]]`` with ``a = -K_h / 2`` (``disc`` the discriminant of its characteristic polynomial):
    rotation and decay ``a +/- i c`` (under-damped) or decays ``a +/- c`` (over-damped): a box of
    ``(w_d, w_e)`` changes at most at the rate ``a + c`` (its log-norm, negative unless the loop is
    lightly damped) where a box of ``(d, e)`` may grow at the rate ``v``. Any fixed basis is a
    chart: nominal parameters (midpoints of uncertain ones); ``v`` the speed under ``v_max``."""
    v = _nominal(p, "speed")
    if "v_max" in p:
        v = min(v, _nominal(p, "v_max"))
    a = -0.5 * _nominal(p, "K_h")
    disc = _nominal(p, "K_h") ** 2 - 4.0 * v * _nominal(p, "K_d")
    return v, a, max(0.5 * math.sqrt(abs(disc)), 0.1 * abs(a), 1e-3)


def _line_to_chart(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    x, y, theta = z[:3]
    heading = _get(p, "heading")
    v, a, c = _line_basis(p)
    w_d = (_get(p, "a") * x + _get(p, "b") * y + _get(p, "c")) / (_get(p, "norm") * v)
    return (x * xp.cos(heading) + y * xp.sin(heading), w_d, (theta - heading - a * w_d) / c) + tuple(z[3:])


def _line_distance_heading(w: Comps, p: Mapping[str, Any]) -> tuple[Any, Any]:
    """``(d, e)`` of chart coordinates ``w = (s, w_d, w_e)``."""
    v, a, c = _line_basis(p)
    return v * w[1], a * w[1] + c * w[2]


def _line_from_chart(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    s = w[0]
    d, e = _line_distance_heading(w, p)
    heading = _get(p, "heading")
    q = d - _get(p, "c") / _get(p, "norm")  # (a x + b y) / norm
    return (s * xp.cos(heading) - q * xp.sin(heading), s * xp.sin(heading) + q * xp.cos(heading),
            heading + e) + tuple(w[3:])


def _line_command(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    d, e = _line_distance_heading(w, p)
    return _get(p, "speed"), -_get(p, "K_d") * d + _get(p, "K_h") * xp.wrap_angle(-e)


def _line_motion(w: Comps, u: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    v, a, c = _line_basis(p)
    _, e = _line_distance_heading(w, p)
    w_d_dot = u[0] * xp.sin(e) / v
    return u[0] * xp.cos(e), w_d_dot, (u[1] - a * w_d_dot) / c


# ---------------------------------------------------------------------------------------------
# pursuit-relative chart (follow_circle): components (x, y, theta, I, y_f, t)


def _pursuit_angle(t: Any, p: Mapping[str, Any]) -> Any:
    return _get(p, "phase") + _get(p, "angular_rate") * t


def _circle_to_chart(z: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    x, y, theta, integral, filtered, t = z
    phi_c = _pursuit_angle(t, p)
    dx = _get(p, "center_x") + _get(p, "radius") * xp.cos(phi_c) - x
    dy = _get(p, "center_y") + _get(p, "radius") * xp.sin(phi_c) - y
    psi = angle_near(dy, dx, theta, xp)
    return xp.sqrt(dx * dx + dy * dy), psi - theta, psi - phi_c, integral, filtered, t


def _circle_from_chart(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    r, alpha, gamma, integral, filtered, t = w
    phi_c = _pursuit_angle(t, p)
    psi = gamma + phi_c
    radius = _get(p, "radius")
    return (_get(p, "center_x") + radius * xp.cos(phi_c) - r * xp.cos(psi),
            _get(p, "center_y") + radius * xp.sin(phi_c) - r * xp.sin(psi), psi - alpha, integral, filtered, t)


def _circle_command(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    r, alpha, _, integral, filtered, _ = w
    rate = (-r - filtered) / _get(p, "tau")
    v, integral_dot = lower(pid_output, _namespace(xp))(r - _get(p, "distance"), integral, rate, _get(p, "K_p"),
                                                         _get(p, "K_i"), _get(p, "K_d"), _get(p, "speed_limit"))
    return v, _get(p, "K_h") * xp.wrap_angle(alpha), integral_dot, rate


def _circle_motion(w: Comps, u: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
    r, alpha, gamma = w[:3]
    v, omega, integral_dot, rate = u
    pursuit_speed = _get(p, "radius") * _get(p, "angular_rate")
    psi_dot = (pursuit_speed * xp.cos(gamma) + v * xp.sin(alpha)) / r
    return (pursuit_speed * xp.sin(gamma) - v * xp.cos(alpha), psi_dot - omega, psi_dot - _get(p, "angular_rate"),
            integral_dot, rate, 1.0)


# (d, e) rotates as it decays: Lohner follows it, and in (w_d, w_e) the flow's linear part is
# conformal (a rotation with decay): the image of the start box (a parallelogram, the chart is
# affine) keeps its shape
_LINE = ChartHint(Chart(_line_to_chart, _line_from_chart, ("s", "w_d", "w_e")), command=_line_command,
                  motion=_line_motion, bounding=False, parallelepiped=True)
_CIRCLE = ChartHint(Chart(_circle_to_chart, _circle_from_chart, ("r", "alpha", "gamma", "I", "y_f", "t")),
                    command=_circle_command, motion=_circle_motion, bounding=False, taylor_model=True)


#: One chart object per driving direction: the saturation pieces of a location share it, so entry
#: sets pass between them without a round trip through the output coordinates.
_GOAL_POLAR = {direction: _goal_polar_chart(direction) for direction in (1.0, -1.0)}


def corke_hints(kind: str, params: Any = None) -> Hints:
    """The charts of Corke's controller type ``kind`` (one of :data:`CORKE_TYPES`); with the
    controller's ``params`` (``move_to_pose``'s), its jump at ``beta = +/-pi`` as two pieces
    (:func:`_beta_jump_split`)."""
    if kind not in CORKE_TYPES:
        raise ValueError(f"corke_hints: {kind!r} is not one of {CORKE_TYPES}")

    def chart(mode: str, memory: tuple[float, ...] | None) -> ChartHint | None:
        if kind == "follow_line":
            return _LINE
        if kind == "follow_circle":
            return _CIRCLE
        if kind == "move_to_point":
            return ChartHint(_GOAL_POLAR[1.0], command=_move_to_point_command, motion=_goal_polar_motion(1.0),
                             free_speed_motion=_goal_polar_free_speed_motion("K_v"), bounding=False)
        if memory is None:
            return None  # the driving direction is not known for the location
        direction = float(memory[0])
        return ChartHint(_GOAL_POLAR[direction], command=_move_to_pose_command(direction),
                         motion=_goal_polar_motion(direction),
                         free_speed_motion=_goal_polar_free_speed_motion("K_rho"), bounding=False,
                         doubleton=True)

    if kind != "move_to_pose" or params is None:
        return Hints(chart=chart)
    goal = (float(params.goal_x), float(params.goal_y), float(params.goal_theta))

    return Hints(chart=chart, splits={"move_to_pose": _beta_jump_split(goal)})
