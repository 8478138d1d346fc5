"""Follow a circle (Corke; seed 002 §2.2).

A pursuit point moves on the circle at ``frequency`` (Hz), counter-clockwise unless
``direction: cw`` (docs/format.md#conventions)::

    p*(t) = center + radius (cos phi(t), sin phi(t)),   phi(t) = phase ± 2 pi frequency t

The robot keeps ``distance`` (d*) behind it: the following error ``e = ||p* - p|| - d*`` is
regulated by a PI(D) loop on the speed, ``v = K_p e + K_i ∫e - K_d d||p* - p||/dt`` with the
derivative on the measured distance (:func:`hybridnav.controllers.pid.pid_output`); the integral
is what holds a finite speed when ``e = 0``. The heading loop is ``omega = K_h (theta* ⊖ theta)``
with ``theta* = atan2(p* - p)``. The integral and the filtered distance are the controller state;
the laws read the time as their perception (``TIME``: ``y.t``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

from pydantic import Field

from hybridnav.controllers._registry import ControllerConfig, RobotBuild, register_controller
from hybridnav.controllers.pid import forward_speed_limit, pid_output
from hybridnav.hybrid import DefinedController
from hybridnav.laws import TIME, Definition, ModeDef, law, xp
from hybridnav.fields import Angle, Finite, NonNegativeFloat, PositiveFloat, StrictModel, Vec2

__all__ = ["FollowCircleGains", "FollowCircleConfig", "FollowCircleParams", "FOLLOW_CIRCLE", "pursuit_point",
           "following_error"]


class FollowCircleParams(NamedTuple):
    """The circle and its pursuit point (``angular_rate`` signed, rad/s), the speed PID, the
    heading gain, the following distance d* and the speed limit of the anti-windup."""

    center_x: float
    center_y: float
    radius: float
    angular_rate: float
    phase: float
    K_p: float
    K_i: float
    K_d: float
    K_h: float
    distance: float
    tau: float
    speed_limit: float


@law
def pursuit_point(t: Any, p: FollowCircleParams) -> tuple[Any, Any]:
    """Position of the pursuit point at time ``t``."""
    phi = p.phase + p.angular_rate * t
    return p.center_x + p.radius * xp.cos(phi), p.center_y + p.radius * xp.sin(phi)


@law
def following_error(x: Any, t: Any, p: FollowCircleParams) -> tuple[Any, Any, Any]:
    """Range to the pursuit point at time ``t``, the following error ``range - d*`` and the
    heading command ``K_h (theta* ⊖ theta)``."""
    target_x, target_y = pursuit_point(t, p)
    dx = target_x - x[0]
    dy = target_y - x[1]
    range_ = xp.sqrt(dx * dx + dy * dy)
    omega = p.K_h * xp.wrap_angle(xp.atan2(dy, dx) - x[2])
    return range_, range_ - p.distance, omega


@law
def follow_circle_input(x: Any, z: Any, y: Any, p: FollowCircleParams) -> tuple[Any, Any, Any, Any]:
    """``(v, omega)`` and the derivatives of the speed integral and of the filtered measurement
    ``-range`` (derivative on the measurement); ``y.t`` is the time."""
    range_, error, omega = following_error(x, y.t, p)
    rate = (-range_ - z[1]) / p.tau
    v, integral_dot = pid_output(error, z[0], rate, p.K_p, p.K_i, p.K_d, p.speed_limit)
    return v, omega, integral_dot, rate


@law
def follow_circle_initial_state(x: Any, p: FollowCircleParams) -> tuple[Any, Any]:
    """No integral; the filtered measurement starts at ``-range`` at ``t = 0``."""
    range_, _, _ = following_error(x, 0.0, p)
    return 0.0, -range_


FOLLOW_CIRCLE = Definition(
    type="follow_circle",
    modes=(ModeDef("follow_circle", follow_circle_input),),
    state_names=("speed_integral", "range_filter"),
    initial_state=follow_circle_initial_state,
    perception=(TIME,),
)


class FollowCircleGains(StrictModel):
    """Gains of ``follow_circle``: speed PID 1 / 0.5 / 0 (paper); K_h = 5 and the following
    distance d* = 0.05 m are [D]; ``derivative_filter`` (s) [D]."""

    K_p: Finite = Field(1.0, description="speed PID: proportional gain")
    K_i: NonNegativeFloat = Field(0.5, description="speed PID: integral gain")
    K_d: NonNegativeFloat = Field(0.0, description="speed PID: derivative gain")
    K_h: Finite = Field(5.0, description="heading gain [D]")
    distance: NonNegativeFloat = Field(0.05, description="following distance d* behind the pursuit point (m) [D]")
    derivative_filter: PositiveFloat = Field(0.05, description="measurement filter time constant (s) [D]")


@register_controller
class FollowCircleConfig(ControllerConfig):
    """``follow_circle``: chase a point moving on the circle ``center``, ``radius`` at
    ``frequency`` (Hz), counter-clockwise unless ``direction: cw``; ``phase`` is its angle at t = 0."""

    type: Literal["follow_circle"]
    center: Vec2
    radius: PositiveFloat
    frequency: PositiveFloat
    direction: Literal["ccw", "cw"] = Field("ccw", description="travel direction on the circle")
    phase: Angle = Field(0.0, description="angle of the pursuit point at t = 0")
    gains: FollowCircleGains = FollowCircleGains()

    required = ("center", "radius", "frequency")
    definition: ClassVar[Definition] = FOLLOW_CIRCLE
    examples: ClassVar[tuple[dict[str, Any], ...]] = ({"center": [1.0, 1.0], "radius": 1.5, "frequency": 0.05},
                                                          {"center": [0.0, 2.0], "radius": 1.0, "frequency": 0.1, "direction": "cw"})

    def warnings(self) -> list[tuple[str, str]]:
        g = self.gains
        out = []
        if g.K_p <= 0:
            out.append(("gains.K_p", f"K_p > 0 does not hold (K_p = {g.K_p:g}): the speed loop does not close"))
        if g.K_i <= 0:
            out.append(("gains.K_i", "K_i = 0: without the integral the speed falls to zero when the "
                                     "following error vanishes, so the robot lags the pursuit point"))
        if g.K_h <= 0:
            out.append(("gains.K_h", f"K_h > 0 does not hold (K_h = {g.K_h:g}): the heading loop is unstable"))
        return out

    def params(self, robot: RobotBuild | None = None) -> FollowCircleParams:
        g = self.gains
        sign = -1.0 if self.direction == "cw" else 1.0
        speed_limit = forward_speed_limit(robot.model) if robot is not None else math.inf
        return FollowCircleParams(float(self.center[0]), float(self.center[1]), float(self.radius),
                                  sign * 2.0 * math.pi * self.frequency, float(self.phase), float(g.K_p),
                                  float(g.K_i), float(g.K_d), float(g.K_h), float(g.distance),
                                  float(g.derivative_filter), float(speed_limit))

    def build(self, robot: RobotBuild) -> DefinedController:
        return DefinedController(FOLLOW_CIRCLE, self.params(robot), self)
