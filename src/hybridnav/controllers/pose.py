"""Move to a pose (Corke; seed 002 §2.2).

Polar coordinates of the goal pose ``(x*, y*, theta*)`` seen from the robot::

    rho   = ||(x* - x, y* - y)||
    alpha = atan2(y* - y, x* - x) ⊖ theta
    beta  = theta* ⊖ theta ⊖ alpha          (Corke's beta = -theta - alpha, offset by theta*)
    v     = K_rho rho,   omega = K_alpha alpha + K_beta beta

Closed loop ``rho' = -K_rho rho cos(alpha)``, ``alpha' = K_rho sin(alpha) - K_alpha alpha -
K_beta beta``, ``beta' = -K_rho sin(alpha)``: locally stable when ``K_rho > 0``, ``K_beta < 0``
and ``K_alpha > K_rho``, for ``alpha`` in (-pi/2, pi/2]. When the goal is behind the robot at
``t = 0`` (``alpha`` outside that interval) the robot drives in reverse for the whole run: the
same law is applied to the reversed robot (heading ``theta + pi``, goal heading ``theta* + pi``)
and ``v`` is negated. The direction is discrete memory in the controller state (``direction`` =
+1 or -1), fixed at ``t = 0``.

The stop rule (docs/format.md#conventions): the goal is reached when ``rho <= goal_radius`` and, unless
``heading_tol`` is null, ``|theta ⊖ theta*| <= heading_tol``. The paper stops on ``rho < 0.05``
alone [R] (``heading_tol: null``), which leaves theta not yet converged (docs/seed002.md §2.5 check 2);
``stop_at_goal: false`` drops the stop so that ``(rho, alpha, beta) -> 0``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

from pydantic import Field

from hybridnav.controllers._registry import GoalConfig, RobotBuild, register_controller
from hybridnav.hybrid import DefinedController
from hybridnav.laws import Definition, ModeDef, law, xp
from hybridnav.fields import Finite, Pose, PositiveFloat, StrictModel

__all__ = [
    "MoveToPoseGains",
    "MoveToPoseConfig",
    "MoveToPoseParams",
    "MOVE_TO_POSE",
    "MOVE_TO_POSE_NO_STOP",
    "pose_polar_coordinates",
    "move_to_pose_input",
    "initial_direction",
]


class MoveToPoseParams(NamedTuple):
    """Goal pose and stop rule (``heading_tol`` is ``inf`` for position only), the direction
    choice (``0`` auto, ``+1`` forward, ``-1`` reverse) and the gains."""

    goal_x: float
    goal_y: float
    goal_theta: float
    goal_radius: float
    heading_tol: float
    direction: float
    K_rho: float
    K_alpha: float
    K_beta: float


@law
def polar_coordinates(x: Any, direction: Any, goal_x: Any, goal_y: Any, goal_theta: Any) -> tuple[Any, Any, Any]:
    """``(rho, alpha, beta)`` of the goal pose for a robot at pose ``x`` driving in ``direction``
    (+1 forward, -1 reverse: the reversed robot's heading is ``theta + pi``)."""
    dx = goal_x - x[0]
    dy = goal_y - x[1]
    flip = (1.0 - direction) * (math.pi / 2.0)  # 0 forward, pi reverse
    heading = x[2] + flip
    rho = xp.sqrt(dx * dx + dy * dy)
    alpha = xp.wrap_angle(xp.atan2(dy, dx) - heading)
    beta = xp.wrap_angle(goal_theta + flip - heading - alpha)
    return rho, alpha, beta


@law
def goal_ahead_direction(x: Any, goal_x: Any, goal_y: Any) -> Any:
    """+1 when the goal is ahead (``alpha`` in (-pi/2, pi/2]), -1 otherwise. Written with
    ``|alpha|``: the test does not jump where ``alpha`` wraps (the goal straight behind), so it is
    decided on a set across that cut."""
    alpha = xp.wrap_angle(xp.atan2(goal_y - x[1], goal_x - x[0]) - x[2])
    return xp.where((xp.abs(alpha) < math.pi / 2) | (alpha == math.pi / 2), 1.0, -1.0)


@law
def move_to_pose_input(x: Any, z: Any, y: Any, p: MoveToPoseParams) -> tuple[Any, Any, Any]:
    """Commanded ``(v, omega)`` of the polar law in the direction ``z[0]`` (held: its derivative
    is 0)."""
    rho, alpha, beta = polar_coordinates(x, z[0], p.goal_x, p.goal_y, p.goal_theta)
    return z[0] * p.K_rho * rho, p.K_alpha * alpha + p.K_beta * beta, 0.0


@law
def move_to_pose_initial_state(x: Any, p: MoveToPoseParams) -> Any:
    """The direction, fixed at ``t = 0``: the configured one, or (auto) from where the goal is."""
    return xp.where(p.direction == 0.0, goal_ahead_direction(x, p.goal_x, p.goal_y), p.direction)


@law
def goal_distance(x: Any, z: Any, y: Any, p: MoveToPoseParams) -> Any:
    """``rho``: distance of the axle midpoint to the goal position."""
    return xp.hypot(p.goal_x - x[0], p.goal_y - x[1])


@law
def goal_pose_margin(x: Any, z: Any, y: Any, p: MoveToPoseParams) -> Any:
    """The stop rule as a margin: ``rho <= goal_radius`` and ``|theta ⊖ theta*| <= heading_tol``."""
    heading_error = xp.abs(xp.wrap_angle(x[2] - p.goal_theta))
    return xp.minimum(p.goal_radius - goal_distance(x, z, y, p), p.heading_tol - heading_error)


_MODES = (ModeDef("move_to_pose", move_to_pose_input),)
MOVE_TO_POSE = Definition(
    type="move_to_pose", modes=_MODES, state_names=("direction",), initial_state=move_to_pose_initial_state,
    goal_error=goal_distance, goal_margin=goal_pose_margin,
)
#: ``stop_at_goal: false``: the same law without the stop.
MOVE_TO_POSE_NO_STOP = Definition(
    type="move_to_pose", modes=_MODES, state_names=("direction",), initial_state=move_to_pose_initial_state,
)


def pose_polar_coordinates(x: Any, y: Any, theta: Any, goal_x: float, goal_y: float, goal_theta: float,
                           direction: Any) -> tuple[Any, Any, Any]:
    """``(rho, alpha, beta)`` (arrays ``(n,)`` or floats) of the goal pose for a robot at
    ``(x, y, theta)`` driving in ``direction`` (+1 forward, -1 reverse)."""
    return polar_coordinates((x, y, theta), direction, goal_x, goal_y, goal_theta)


def initial_direction(x: Any, y: Any, theta: Any, goal_x: float, goal_y: float) -> Any:
    """+1 when the goal is ahead (``alpha`` in (-pi/2, pi/2]), -1 otherwise; shape (n,)."""
    return goal_ahead_direction((x, y, theta), goal_x, goal_y)


class MoveToPoseGains(StrictModel):
    """Gains of ``move_to_pose`` (paper values K_rho = 3, K_alpha = 8, K_beta = -3)."""

    K_rho: Finite = Field(3.0, description="speed gain, v = K_rho rho")
    K_alpha: Finite = Field(8.0, description="gain on alpha (bearing of the goal)")
    K_beta: Finite = Field(-3.0, description="gain on beta (goal heading offset)")


@register_controller
class MoveToPoseConfig(GoalConfig):
    """``move_to_pose``: drive to ``goal: [x, y, theta]`` (Corke's polar law).

    ``direction``: ``auto`` (forward unless the goal is behind at t = 0), ``forward`` or
    ``reverse``. ``heading_tol`` (rad, default 0.05; null = position only) joins the stop rule;
    ``stop_at_goal: false`` never stops.
    """

    type: Literal["move_to_pose"]
    goal: Pose  # type: ignore[assignment]
    heading_tol: PositiveFloat | None = Field(0.05, description="heading part of the stop rule (rad); null: position only")
    stop_at_goal: bool = Field(True, description="stop in mode at_goal when the goal is reached")
    direction: Literal["auto", "forward", "reverse"] = Field("auto", description="auto: reverse when the goal is behind at t = 0")
    gains: MoveToPoseGains = MoveToPoseGains()

    required = ("goal",)
    definition: ClassVar[Definition] = MOVE_TO_POSE
    examples: ClassVar[tuple[dict[str, Any], ...]] = ({"goal": [2.0, 1.5, 0.5]}, {"goal": [-1.5, 1.0, 2.0], "heading_tol": 0.1})

    def goal_point(self) -> tuple[float, float] | None:
        return (self.goal[0], self.goal[1])

    def warnings(self) -> list[tuple[str, str]]:
        g = self.gains
        region = "outside the stability region of move_to_pose (needs K_rho > 0, K_beta < 0, K_alpha > K_rho)"
        out = []
        if g.K_rho <= 0:
            out.append(("gains.K_rho", f"K_rho > 0 does not hold (K_rho = {g.K_rho:g}): {region}"))
        if g.K_beta >= 0:
            out.append(("gains.K_beta", f"K_beta < 0 does not hold (K_beta = {g.K_beta:g}): {region}"))
        if g.K_alpha <= g.K_rho:
            out.append(("gains.K_alpha", f"K_alpha > K_rho does not hold (K_alpha = {g.K_alpha:g}, "
                                         f"K_rho = {g.K_rho:g}): {region}"))
        return out

    def params(self, robot: RobotBuild | None = None) -> MoveToPoseParams:
        g = self.gains
        direction = {"auto": 0.0, "forward": 1.0, "reverse": -1.0}[self.direction]
        heading_tol = math.inf if self.heading_tol is None else float(self.heading_tol)
        return MoveToPoseParams(float(self.goal[0]), float(self.goal[1]), float(self.goal[2]), float(self.goal_radius),
                                heading_tol, direction, float(g.K_rho), float(g.K_alpha), float(g.K_beta))

    def build(self, robot: RobotBuild) -> DefinedController:
        definition = MOVE_TO_POSE if self.stop_at_goal else MOVE_TO_POSE_NO_STOP
        return DefinedController(definition, self.params(robot), self)
