"""Path following with a controlled virtual target and Deformable Virtual Zone (DVZ) obstacle
avoidance, with the corner situation (Lapierre, Zapata & Lepinay, IJRR 2007; docs/seed003.md#the-papers-model).

Architecture ``path_following_dvz``. The control laws are those of
:mod:`hybridnav.controllers.dvz` (the combined kinematic law (49-50) and the corner law) and
:mod:`hybridnav.controllers.path_following` (the dynamic backstepping law), all written as laws;
this module wires them into one :class:`~hybridnav.laws.Definition` per path kind and robot kind
(:func:`path_following_dvz_definition`; docs/seed003.md, "Wiring"). The belt readings, corrected
for corners hidden between rays, are a derived perception stage (``y.belt``); the implicit speed
and the intrusions of the zone at it (and at the corner speed) another, which reads the speed
states (``y.zone``: evaluated once per evaluation point and again after a jump); every flow,
guard margin, reset and Lyapunov function reads them.

Controller state ``z = (s, u_pf, u_oa, u_corner)`` (:data:`~hybridnav.controllers.dvz.DVZ_STATE_NAMES`):
the virtual target's arc length, the integrated path-following and avoidance speeds and the
corner speed, initialised by :func:`~hybridnav.controllers.dvz.dvz_initial_state` (target at the
robot's projection, ``u_pf = speed``).

Modes
-----
``nominal``
    The combined law ``u = u_OA + f(I) u_PF`` (solved implicitly: the zone depends on ``u``),
    ``r = r_OA + f(I) r_PF``, on the ranges of the 32-ray belt (``sensor``, default ``belt32``).
``corner``
    Both sides of the zone intruded: ``r = r_c sign(psi - delta)``, ``u = u_corner`` braking to
    ``u_min``; ``u_PF`` and ``u_OA`` frozen.
``at_goal`` (finite paths only)
    The robot stops. A waypoint path ends; since the law keeps ``u >= u_min > 0``, the robot
    would drive on past the end, so the path end is a goal: reached when the robot is within
    ``goal_radius`` of it or has passed it (target at the end and ``s1 >= 0``).

Transitions, in priority order: ``goal_reached`` (finite paths), ``both_sides_intruded``
nominal -> corner when ``I_l > corner_eps`` and ``I_r > corner_eps`` (reset
``u_corner := u``, the nominal speed at that instant), ``one_side_clear`` corner -> nominal when
``I_l <= corner_exit_eps`` or ``I_r <= corner_exit_eps`` with the zone at the corner speed
(reset ``u_OA := u_corner - f(I) u_PF``, so the nominal speed starts where the corner speed was).

Logged Lyapunov function: ``V1 = (s1^2 + y1^2)/2 + (psi - delta)^2/(2 gamma)`` in both modes; on a
dynamic robot driven by the backstepping law, ``V2 = V1 + (e_r^2 + e_u^2)/2``.

Dynamic unicycle (``model: dynamic_unicycle``)
----------------------------------------------
The zone, the approach angle and the speed-state rates use the measured speed ``x[:, 3]``; the
combined law then gives a speed *command* ``clip(u_OA + f u_PF)``. With ``dynamic_law:
backstepping`` (default) the controller outputs force and torque:

- zone free (``I = 0``, nominal mode): the backstepping law
  (:func:`~hybridnav.controllers.path_following.path_following_dynamic`) with desired speed
  ``u_ref = clip(u_OA + u_PF, u_min, u_max)`` -- the free-space value of the combined speed
  command, so the command is continuous when an obstacle enters the zone -- and its exact
  derivatives along the closed loop, ``u_ref' = u_OA' + u_PF'``,
  ``u_ref'' = -K_uOA_release u_OA' - K_uPF u'`` (0 where clipped or held). Then
  ``V2' <= 0`` (docs/seed003.md §3 [C]).
- zone intruded or corner mode: the commands ``(u, r)`` of the kinematic law, tracked by the
  model's velocity loop (``DynamicUnicycle.velocity_command_to_force``). The paper's dynamic
  avoidance law (42) needs the derivative of the sensor data and was not used by the authors
  either (docs/seed003.md §4.5); the kinematic law with a fast velocity loop is what they ran.

With ``dynamic_law: velocity_loop`` every mode uses the velocity loop (output ``(v, omega)``,
turned into force by the simulator); ``V1`` is logged.
"""

from __future__ import annotations

import functools
import math
import types
from dataclasses import replace
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import Field, model_validator

from hybridnav.controllers._path_spec import PathSpec
from hybridnav.controllers._registry import (
    ControllerConfig,
    RobotBuild,
    register_controller,
)
from hybridnav.controllers.dvz import (
    DVZ_STATE_NAMES,
    LAW_KEYS,
    DVZGains,
    combined_law,
    corner_exit_law,
    corrected_belt_law,
    intrusion_law,
    ring_parameters,
    speed_intrusion_law,
    zone_parameters,
    dvz_initial_state,
    dvz_params,
    zone_shape,
    zone_signature,
)
from hybridnav.controllers.path_following import (
    PathFollowingGains,
    dynamic_law,
    frenet_law,
    path_following_params,
)
from hybridnav.errors import ScenarioError
from hybridnav.paths import LinePath
from hybridnav.robots import velocity_to_force
from hybridnav.hybrid import Context, DefinedController
from hybridnav.laws import RANGE_RING, Definition, ModeDef, Stage, TransitionDef, is_law, law, xp
from hybridnav.fields import (
    Angle,
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
)

__all__ = [
    "PathDVZController",
    "PathFollowingDVZConfig",
    "PathFollowingDVZGains",
    "path_following_dvz_definition",
    "speed_reference",
]

_DVZ = DVZGains()
_PF = PathFollowingGains()
_S, _U_PF, _U_OA, _U_CORNER = range(4)


# ---------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------


class PathFollowingDVZGains(StrictModel):
    """Gains of ``path_following_dvz``; defaults are :class:`~hybridnav.controllers.dvz.DVZGains`
    (docs/seed003.md §5 reference set, robust variant) and, for the dynamic law,
    :class:`~hybridnav.controllers.path_following.PathFollowingGains` (``k3``, ``k4``).

    The desired speed ``u_d`` is the controller's ``speed``; ``u_max`` defaults to
    ``1.5 speed`` (docs/seed003.md §4.9). ``literal_Id`` selects the printed, side-blind desired intrusion
    ``I_d = K_d tanh(sigma_d (psi - delta))``; ``gamma_term`` adds the cross term of law (7) to
    ``r_PF``. See :class:`~hybridnav.controllers.dvz.DVZGains` for every field.
    """

    k_s: PositiveFloat = Field(_DVZ.k_s, description="target pull: s' = u cos(psi) + k_s s1")
    K_rPF: PositiveFloat = Field(_DVZ.K_rPF, description="heading gain of path following")
    K_uPF: PositiveFloat = Field(_DVZ.K_uPF, description="speed gain: u_PF' = K_uPF (u_d - u)")
    gamma: PositiveFloat = Field(_DVZ.gamma, description="weight of the heading term of V1")
    theta_a: Angle = Field(_DVZ.theta_a, description="largest approach angle, in (0, pi/2]")
    k_delta: PositiveFloat = Field(_DVZ.k_delta, description="approach-angle slope")
    gamma_term: bool = Field(_DVZ.gamma_term, description="add the cross term of law (7) to r_PF (V1' <= 0)")
    K_rOA: PositiveFloat = Field(_DVZ.K_rOA, description="avoidance turn-rate gain")
    K_uOA: PositiveFloat = Field(_DVZ.K_uOA, description="avoidance speed gain")
    K_uOA_release: NonNegativeFloat = Field(_DVZ.K_uOA_release,
                                            description="u_OA' = -K_uOA_release u_OA while the zone is free")
    K_d: PositiveFloat = Field(_DVZ.K_d, description="desired intrusion amplitude")
    sigma_d: PositiveFloat = Field(_DVZ.sigma_d, description="desired intrusion slope")
    K_I: PositiveFloat = Field(_DVZ.K_I, description="blending f(I) = 1/(1 + K_I I)")
    literal_Id: bool = Field(_DVZ.literal_Id,
                             description="printed, side-blind I_d = K_d tanh(sigma_d (psi - delta))")
    oa_feedforward: bool = Field(_DVZ.oa_feedforward, description="add (1 - f)(c_c s' + delta') to r_OA")
    u_min: PositiveFloat = Field(_DVZ.u_min, description="lowest speed (m/s)")
    u_max: PositiveFloat | None = Field(None, description="highest speed (m/s); default 1.5 speed")
    r_max: PositiveFloat = Field(_DVZ.r_max, description="turn-rate bound (rad/s)")
    K_uCORNER: PositiveFloat = Field(_DVZ.K_uCORNER, description="corner braking: u' = -K_uCORNER (u - u_min)")
    r_c: PositiveFloat = Field(_DVZ.r_c, description="corner turn rate (rad/s)")
    corner_eps: PositiveFloat = Field(_DVZ.corner_eps, description="corner entry: I_l and I_r above it")
    corner_exit_eps: PositiveFloat = Field(_DVZ.corner_exit_eps, description="corner exit: I_l or I_r at most it")
    c_xmin: PositiveFloat = Field(_DVZ.c_xmin, description="zone: c_x = c_xmin + K_cx u^2 (m)")
    K_cx: NonNegativeFloat = Field(_DVZ.K_cx, description="zone length growth with speed")
    c_ymin: PositiveFloat = Field(_DVZ.c_ymin, description="zone: c_y = c_ymin + K_cy |u| (m)")
    K_cy: NonNegativeFloat = Field(_DVZ.K_cy, description="zone width growth with speed")
    rho: NonNegativeFloat = Field(_DVZ.rho, description="zone shift ahead: a_x = -rho c_x, rho < 1")
    K_ay: NonNegativeFloat = Field(_DVZ.K_ay, description="zone lateral shift: a_y = -K_ay r")
    min_corner_angle: Angle = Field(_DVZ.min_corner_angle,
                                    description="smallest obstacle vertex angle admitted (rad or '75 deg'; default 75 "
                                                "deg), in (0, pi] and above the ray spacing: each hit is lowered by the "
                                                "most such a corner hidden between two rays could poke out; pi reads "
                                                "the raw ranges")
    speed_tol: PositiveFloat = Field(_DVZ.speed_tol, description="tolerance of the implicit speed solve (m/s)")
    k3: PositiveFloat = Field(_PF.k3, description="dynamic law: turn-rate error gain")
    k4: PositiveFloat = Field(_PF.k4, description="dynamic law: speed error gain")

    @model_validator(mode="after")
    def _consistent(self) -> PathFollowingDVZGains:
        if not 0.0 < self.theta_a <= math.pi / 2:
            raise ValueError(f"theta_a must lie in (0, pi/2]; got {self.theta_a!r}")
        if not self.rho < 1.0:
            raise ValueError(f"rho must be < 1 (the robot must lie inside its zone); got {self.rho!r}")
        if not 0.0 < self.min_corner_angle <= math.pi:
            raise ValueError(f"min_corner_angle must lie in (0, pi] (pi: raw ranges, no corner correction); "
                             f"got {self.min_corner_angle!r}")
        if not self.corner_exit_eps <= self.corner_eps:
            raise ValueError(f"corner_exit_eps must be <= corner_eps = {self.corner_eps!r}; "
                             f"got {self.corner_exit_eps!r}")
        if not self.r_c <= self.r_max:
            raise ValueError(f"r_c must be <= r_max = {self.r_max!r}; got {self.r_c!r}")
        return self


@register_controller
class PathFollowingDVZConfig(ControllerConfig):
    """``path_following_dvz``: follow ``path`` at ``speed`` through a controlled virtual target,
    avoiding obstacles with the Deformable Virtual Zone (seed 003). Reads the range ring
    ``sensor`` (default ``belt32``: rays from the robot centre, evenly spaced over the full
    circle). A waypoint path ends: ``goal_radius`` (default 0.05 m) about its last point.
    ``dynamic_law`` (dynamic unicycle only): ``backstepping`` (default) or ``velocity_loop``."""

    type: Literal["path_following_dvz"]
    path: PathSpec = Field(description="the path followed (line, circle or waypoints)")
    speed: PositiveFloat = Field(description="desired speed u_d (m/s)")
    sensor: str = Field("belt32", description="range ring read: rays from the robot centre, evenly spaced")
    goal_radius: PositiveFloat = Field(0.05, description="stop within it of a waypoint path's end (m)")
    dynamic_law: Literal["backstepping", "velocity_loop"] = Field(
        "backstepping", description="dynamic unicycle: force law in free space, or velocity loop throughout")
    gains: PathFollowingDVZGains = PathFollowingDVZGains()

    required = ("path", "speed")
    needs_sensor = True
    #: The definition of a line path (:func:`path_following_dvz_definition` gives each path kind's).
    definition: ClassVar[Definition]
    examples: ClassVar[tuple[dict[str, Any], ...]] = ({"path": {"line": [0.0, 1.0, -1.0]}, "speed": 0.8},)
    example_robot: ClassVar[dict[str, Any]] = {"radius": 0.2, "sensors": [{"range_ring": {"preset": "belt32"}}]}
    example_world: ClassVar[dict[str, Any]] = {"obstacles": [{"circle": {"center": [1.5, 1.0], "radius": 0.3}}]}

    @model_validator(mode="after")
    def _speeds(self) -> PathFollowingDVZConfig:
        u_max = self.u_max
        if not self.gains.u_min <= self.speed <= u_max:
            raise ValueError(f"speeds must satisfy gains.u_min <= speed <= gains.u_max; got u_min = "
                             f"{self.gains.u_min:g}, speed = {self.speed:g}, u_max = {u_max:g}")
        return self

    @property
    def u_max(self) -> float:
        """The speed bound: ``gains.u_max``, or ``1.5 speed`` (docs/seed003.md §4.9)."""
        return self.gains.u_max if self.gains.u_max is not None else 1.5 * self.speed

    def dvz_gains(self) -> DVZGains:
        """The law's constants (``u_d = speed``)."""
        g = self.gains.model_dump(exclude={"k3", "k4", "u_max"})
        return DVZGains(**g, u_d=self.speed, u_max=self.u_max)

    def path_following_gains(self) -> PathFollowingGains:
        """Gains of the dynamic backstepping law (``k1 = k_s``, ``k2 = K_rPF``, ``k3``, ``k4``)."""
        return replace(self.dvz_gains().path_following(), k3=self.gains.k3, k4=self.gains.k4)

    def goal_point(self) -> tuple[float, float] | None:
        if self.path.waypoints is None:
            return None
        end = self.path.waypoints[-1]
        return (end[0], end[1])

    def warnings(self) -> list[tuple[str, str]]:
        from hybridnav.sensors import PRESETS, range_ring_preset

        if self.sensor not in PRESETS:
            return []
        reach = float(np.min(range_ring_preset(self.sensor).max_range))
        gains = self.dvz_gains()
        zone = zone_shape(np.array([self.u_max]), np.zeros(1), gains)
        front = float(zone_signature(0.0, zone.c_x, zone.c_y, zone.a_x, zone.a_y)[0])
        if front >= reach:
            message = (f"at u_max = {self.u_max:g} m/s the zone reaches {front:.3g} m ahead, beyond the range "
                       f"{reach:g} m of sensor {self.sensor!r}: obstacles at the front of the zone are not seen")
            return [("gains.K_cx", message)]
        return []

    def build(self, robot: RobotBuild) -> PathDVZController:
        ring = robot.sensors.get(self.sensor)
        if ring is None:
            raise ScenarioError(f"controller 'path_following_dvz' reads the range sensor {self.sensor!r} but robot "
                                f"{robot.name!r} carries {sorted(robot.sensors) or 'none'}", path="controller.sensor")
        rays = np.asarray(ring.rays, dtype=float)
        k = len(rays)
        angles = np.sort(np.mod(rays[:, 2], 2.0 * math.pi))
        gaps = np.diff(np.append(angles, angles[0] + 2.0 * math.pi))
        if np.any(rays[:, :2] != 0.0) or not np.allclose(gaps, 2.0 * math.pi / k, rtol=0.0, atol=1e-9):
            raise ScenarioError(f"the DVZ needs rays from the robot centre, evenly spaced over the full circle "
                                f"(like 'belt32'); sensor {self.sensor!r} has rays {rays.tolist()}",
                                path="controller.sensor")
        angle = self.gains.min_corner_angle
        if angle < math.pi and angle <= 2.0 * math.pi / k:
            raise ScenarioError(f"gains.min_corner_angle = {math.degrees(angle):.4g} deg must exceed the ray spacing "
                                f"{360.0 / k:.4g} deg of sensor {self.sensor!r} (a corner that sharp hides anywhere "
                                f"between two rays); use a larger angle, or pi to read the raw ranges",
                                path="controller.gains.min_corner_angle")
        return PathDVZController(self, ring, robot.model)


# ---------------------------------------------------------------------------------------------
# Architecture
# ---------------------------------------------------------------------------------------------


@law
def speed_reference(speed: Any, u_pf_state: Any, u_oa_state: Any, u_pf_dot: Any, u_oa_dot: Any, corner: Any,
                    k4: Any, g: Any) -> tuple[Any, Any, Any]:
    """The desired speed of the backstepping law and its first two derivatives along the closed loop.

    ``u_ref = clip(u_OA + u_PF, u_min, u_max)`` (the speed states clipped to their bounds), the
    free-space value of the combined speed command; ``u_ref' = u_OA' + u_PF'`` and
    ``u_ref'' = -K_uOA_release u_OA' - K_uPF u'`` with ``u' = u_ref' - k4 (u - u_ref)`` under the
    backstepping force (the ``u_PF`` term 0 while ``u_PF`` is held at a bound); both 0 where the
    sum is clipped or in corner mode (``corner`` 1.0: the speed states are frozen).

    Parameters
    ----------
    speed : float or array
        The measured speed ``u``.
    u_pf_state, u_oa_state : float or array
        The controller states ``u_PF``, ``u_OA`` (unclipped).
    u_pf_dot, u_oa_dot : float or array
        Their rates under the combined law.
    corner : float
    k4 : float
        Speed error gain of the backstepping law.
    g : DVZParams

    Returns
    -------
    tuple
        ``(u_ref, u_ref_dot, u_ref_ddot)``.
    """
    raw = xp.clip(u_oa_state, -g.u_max, 0.0) + xp.clip(u_pf_state, 0.0, g.u_max)
    free = (raw > g.u_min) & (raw < g.u_max) & (corner < 0.5)
    u_ref = xp.clip(raw, g.u_min, g.u_max)
    u_ref_dot = xp.where(free, u_oa_dot + u_pf_dot, 0.0)
    accel = u_ref_dot - k4 * (speed - u_ref)  # u' under the backstepping force
    pf_rate = g.K_uPF * (g.u_d - speed)
    pf_held = ((u_pf_state >= g.u_max) & (pf_rate > 0.0)) | ((u_pf_state <= 0.0) & (pf_rate < 0.0))
    u_ref_ddot = xp.where(free, -g.K_uOA_release * u_oa_dot - xp.where(pf_held, 0.0, g.K_uPF * accel), 0.0)
    return u_ref, u_ref_dot, u_ref_ddot


# ---------------------------------------------------------------------------------------------
# The architecture as a Definition
# ---------------------------------------------------------------------------------------------


class PathDVZParams(NamedTuple):
    """What the laws of ``path_following_dvz`` read as ``p``.

    Attributes
    ----------
    g : DVZParams
    pf : PathFollowingParams
        The kinematic path-following gains of the combined law.
    zone : ZoneParameters
    ring : RingParameters
        The belt (bearings, range, corner correction).
    path : LineTable, CircleTable or WaypointTable
        The path as its sample law reads it.
    goal_radius, end_x, end_y : float
        The stop radius about the path end and the end point (finite paths).
    measured : float
        1.0 on a dynamic robot: the zone and ``delta`` use the measured speed ``x[3]`` and the
        speed output is the command ``clip(u_OA + f u_PF)``; else 0.0 (the implicit root).
    turn_rate_in_zone : float
        1.0 where the zone's lateral shift reads the measured turn rate ``x[4]`` (dynamic robot,
        ``K_ay > 0``), else 0.0 (no turn rate).
    backstepping : PathFollowingParams
        The gains of the backstepping force law (``k3``, ``k4`` included).
    model : ModelParams
        The robot model (mass, inertia, velocity loop gain).
    """

    g: Any
    pf: Any
    zone: Any
    ring: Any
    path: Any
    goal_radius: float
    end_x: float
    end_y: float
    measured: float
    turn_rate_in_zone: float
    backstepping: Any
    model: Any


@law
def corrected_belt(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """The derived stage ``y.belt``: the readings ``y.ranges`` with the corner correction."""
    return corrected_belt_law(y.ranges, p.ring)


#: The belt readings after the corner correction (:func:`~hybridnav.controllers.dvz.corrected_belt_law`):
#: ``y.belt``, one value per ray.
CORRECTED_BELT = Stage("corrected_belt", "belt", derive=corrected_belt)

#: The sample law of the path kind (bound per kind by :func:`_bound_laws`).
path_sample: Any = None
#: The zone's speed and intrusions of a robot kind, :func:`solved_zone` or :func:`measured_zone`
#: (bound per robot kind by :func:`_bound_laws`).
zone_sense: Any = None


@law
def path_frenet(x: Any, z: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """The Frenet errors (:func:`~hybridnav.controllers.path_following.frenet_law`) to the target
    at ``s = z[0]`` (``path_sample``: the sample law of the path kind the laws are bound to)."""
    return frenet_law(x[0], x[1], x[2], z[_S], path_sample(z[_S], p.path), p.path.s_min, p.path.s_max)


@law
def clipped_speed_states(z: Any, p: PathDVZParams) -> tuple[Any, Any, Any]:
    """``(u_PF, u_OA, u_corner)`` clipped to their bounds."""
    g = p.g
    return (xp.clip(z[_U_PF], 0.0, g.u_max), xp.clip(z[_U_OA], -g.u_max, 0.0),
            xp.clip(z[_U_CORNER], g.u_min, g.u_max))


@law
def solved_zone(x: Any, u_pf: Any, u_oa: Any, u_corner: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """A kinematic robot: the nominal zone at the root ``u`` of the implicit speed law
    (:func:`~hybridnav.controllers.dvz.speed_intrusion_law`), the corner mode's at ``u_corner``;
    no turn rate."""
    u, nominal = speed_intrusion_law(u_pf, u_oa, 0.0, y.belt, p.zone, p.ring)
    return u, nominal, intrusion_law(u_corner, 0.0, y.belt, p.zone, p.ring)


@law
def measured_zone(x: Any, u_pf: Any, u_oa: Any, u_corner: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """A dynamic robot: both modes' zone at its measured speed and, with ``K_ay > 0``, its
    measured turn rate."""
    sense = intrusion_law(x[3], xp.where(p.turn_rate_in_zone > 0.0, x[4], 0.0), y.belt, p.zone, p.ring)
    return x[3], sense, sense


@law
def sensed_zone(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """The derived stage ``y.zone`` (it reads the speed states): ``(u, nominal, corner)``, the speed
    shaping the nominal zone (``zone_sense``: the implicit root, or the measured speed) and the
    :func:`~hybridnav.controllers.dvz.intrusion_law` values of the nominal and the corner zone."""
    u_pf, u_oa, u_corner = clipped_speed_states(z, p)
    return zone_sense(x, u_pf, u_oa, u_corner, y, p)


@law
def nominal_law(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """:func:`~hybridnav.controllers.dvz.combined_law` in the nominal mode, the zone at
    ``y.zone``'s speed (the implicit root, or the measured speed)."""
    u_pf, u_oa, u_corner = clipped_speed_states(z, p)
    u, sense, _ = y.zone
    return combined_law(path_frenet(x, z, p), u, sense, u_pf, u_oa, u_corner, False, p.measured, p.g, p.pf)


@law
def corner_law(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """:func:`~hybridnav.controllers.dvz.combined_law` in the corner mode, the zone at the corner
    speed (or the measured speed)."""
    u_pf, u_oa, u_corner = clipped_speed_states(z, p)
    u_measured, _, sense = y.zone
    u = xp.where(p.measured > 0.0, u_measured, u_corner)
    return combined_law(path_frenet(x, z, p), u, sense, u_pf, u_oa, u_corner, True, p.measured, p.g, p.pf)


@law
def backstepping_law(x: Any, z: Any, out: tuple[Any, ...], corner: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """:func:`~hybridnav.controllers.path_following.dynamic_law` towards the desired speed
    ``u_ref`` of :func:`speed_reference`, given the combined law's values ``out``."""
    u_ref, u_ref_dot, u_ref_ddot = speed_reference(x[3], z[_U_PF], z[_U_OA], out[_U_PF_DOT], out[_U_OA_DOT], corner,
                                                   p.backstepping.k4, p.g)
    return dynamic_law(path_frenet(x, z, p), x[3], x[4], u_ref, u_ref_dot, u_ref_ddot, p.model.mass,
                       p.model.inertia, p.backstepping)


# indices in the values of combined_law (LAW_KEYS)
_U, _R, _S_DOT, _U_PF_DOT, _U_OA_DOT, _U_CORNER_DOT = range(6)
_I, _I_L, _I_R = (LAW_KEYS.index(k) for k in ("I", "I_l", "I_r"))
_V1 = LAW_KEYS.index("V1")


@law
def nominal_flow(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    out = nominal_law(x, z, y, p)
    return out[_U], out[_R], out[_S_DOT], out[_U_PF_DOT], out[_U_OA_DOT], out[_U_CORNER_DOT]


@law
def corner_flow(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    out = corner_law(x, z, y, p)
    return out[_U], out[_R], out[_S_DOT], out[_U_PF_DOT], out[_U_OA_DOT], out[_U_CORNER_DOT]


@law
def nominal_force_flow(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """Backstepping: the force law where the zone is free, else the velocity loop on ``(u, r)``."""
    out = nominal_law(x, z, y, p)
    loop_force, loop_torque = velocity_to_force(x, out[_U], out[_R], p.model)
    force, torque = backstepping_law(x, z, out, 0.0, p)[:2]
    free = out[_I] == 0.0
    return (xp.where(free, force, loop_force), xp.where(free, torque, loop_torque), out[_S_DOT], out[_U_PF_DOT],
            out[_U_OA_DOT], out[_U_CORNER_DOT])


@law
def corner_force_flow(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """Backstepping, corner mode: the velocity loop on the corner law's ``(u, r)``."""
    out = corner_law(x, z, y, p)
    force, torque = velocity_to_force(x, out[_U], out[_R], p.model)
    return force, torque, out[_S_DOT], out[_U_PF_DOT], out[_U_OA_DOT], out[_U_CORNER_DOT]


@law
def nominal_v2(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """``V2`` of the backstepping law towards ``u_ref``."""
    return backstepping_law(x, z, nominal_law(x, z, y, p), 0.0, p)[3]


@law
def corner_v2(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """``V2`` towards ``u_ref``, frozen in the corner mode."""
    return backstepping_law(x, z, corner_law(x, z, y, p), 1.0, p)[3]


@law
def nominal_v1(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """``V1`` with ``delta`` at the nominal speed."""
    return nominal_law(x, z, y, p)[_V1]


@law
def corner_v1(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """``V1`` with ``delta`` at the corner speed."""
    return corner_law(x, z, y, p)[_V1]


@law
def corner_entry_margin(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """``min(I_l, I_r) - corner_eps`` (nominal speed): both sides intruded where it is >= 0."""
    out = nominal_law(x, z, y, p)
    return xp.minimum(out[_I_L], out[_I_R]) - p.g.corner_eps


@law
def corner_exit_margin(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """``corner_exit_eps - min(I_l, I_r)`` (corner speed): one side clear where it is >= 0."""
    out = corner_law(x, z, y, p)
    return p.g.corner_exit_eps - xp.minimum(out[_I_L], out[_I_R])


@law
def enter_corner(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """``u_corner := u``, the nominal speed at the jump."""
    return z[_S], z[_U_PF], z[_U_OA], nominal_law(x, z, y, p)[_U]


@law
def leave_corner(x: Any, z: Any, y: Any, p: PathDVZParams) -> tuple[Any, ...]:
    """``u_OA := clip(u_corner - f(I) u_PF)`` (:func:`~hybridnav.controllers.dvz.corner_exit_law`),
    ``I`` at the corner speed: the nominal speed starts where the corner speed was."""
    u_pf, _, u_corner = clipped_speed_states(z, p)
    u_oa = corner_exit_law(u_corner, corner_law(x, z, y, p)[_I], u_pf, p.g)
    return z[_S], z[_U_PF], u_oa, z[_U_CORNER]


@law
def nominal_left(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return nominal_law(x, z, y, p)[_I_L]


@law
def nominal_right(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return nominal_law(x, z, y, p)[_I_R]


@law
def nominal_speed(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return nominal_law(x, z, y, p)[_U]


@law
def corner_left(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return corner_law(x, z, y, p)[_I_L]


@law
def corner_right(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return corner_law(x, z, y, p)[_I_R]


@law
def corner_speed(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return clipped_speed_states(z, p)[2]


@law
def corner_entry_eps(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return p.g.corner_eps + 0.0 * x[0]


@law
def corner_exit_eps(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    return p.g.corner_exit_eps + 0.0 * x[0]


@law
def path_end_distance(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """Distance to the path end."""
    return xp.hypot(x[0] - p.end_x, x[1] - p.end_y)


@law
def path_end_margin(x: Any, z: Any, y: Any, p: PathDVZParams) -> Any:
    """``goal_radius - distance``, or 1 once the target is at the end and the robot at or past it."""
    passed = (z[_S] >= p.path.s_max) & (path_frenet(x, z, p)[0] >= 0.0)
    return xp.where(passed, 1.0, p.goal_radius - path_end_distance(x, z, y, p))


def _bound_laws(sample: Any, dynamic: bool) -> dict[str, Any]:
    """This module's laws with ``path_sample`` bound to ``sample`` (the path kind's sample law)
    and ``zone_sense`` to :func:`measured_zone` (``dynamic``) or :func:`solved_zone`: one copy
    of the module's laws per path and robot kind, so that every lowering sees plain globals."""
    glb = dict(globals())
    glb["path_sample"] = sample
    glb["zone_sense"] = measured_zone if dynamic else solved_zone
    for name, value in globals().items():
        if is_law(value) and getattr(value, "__module__", None) == __name__ and hasattr(value, "__code__"):
            copy = types.FunctionType(value.__code__, glb, value.__name__, value.__defaults__)
            copy.__qualname__ = f"{value.__qualname__}_{sample.__name__}{'_dynamic' if dynamic else ''}"
            copy.__doc__ = value.__doc__
            copy.__module__ = __name__
            glb[name] = law(copy)
    return glb


@functools.lru_cache(maxsize=None)
def path_following_dvz_definition(sample: Any, finite: bool, robot: str = "kinematic") -> Definition:
    """The ``path_following_dvz`` definition on paths whose sample law is ``sample`` (``finite``:
    an open path with an end, hence the ``at_goal`` mode), for a ``robot`` that is
    ``"kinematic"``, ``"velocity_loop"`` (dynamic, velocity commands) or ``"backstepping"``
    (dynamic, force output)."""
    f = _bound_laws(sample, robot != "kinematic")
    force = robot == "backstepping"
    flows = (f["nominal_force_flow"], f["corner_force_flow"]) if force else (f["nominal_flow"], f["corner_flow"])
    lyapunov = (f["nominal_v2"], f["corner_v2"]) if force else (f["nominal_v1"], f["corner_v1"])
    enter_detail = (("I_l", f["nominal_left"]), ("I_r", f["nominal_right"]), ("eps", f["corner_entry_eps"]),
                    ("u", f["nominal_speed"]))
    exit_detail = (("I_l", f["corner_left"]), ("I_r", f["corner_right"]), ("eps", f["corner_exit_eps"]),
                   ("u_corner", f["corner_speed"]))
    return Definition(
        type="path_following_dvz",
        modes=(ModeDef("nominal", flows[0], lyapunov=lyapunov[0]),
               ModeDef("corner", flows[1], lyapunov=lyapunov[1])),
        transitions=(
            TransitionDef(("nominal",), "corner", f["corner_entry_margin"], "both_sides_intruded",
                          reset=f["enter_corner"], detail=enter_detail,
                          detail_format="I_l={I_l:.4g} I_r={I_r:.4g} > {eps:g} u={u:.4f}"),
            TransitionDef(("corner",), "nominal", f["corner_exit_margin"], "one_side_clear",
                          reset=f["leave_corner"], detail=exit_detail,
                          detail_format="I_l={I_l:.4g} I_r={I_r:.4g} (<= {eps:g} on one side) "
                                        "u_corner={u_corner:.4f}"),
        ),
        state_names=DVZ_STATE_NAMES,
        goal_error=f["path_end_distance"] if finite else None,
        goal_margin=f["path_end_margin"] if finite else None,
        perception=(RANGE_RING, CORRECTED_BELT, Stage("sensed_zone", "zone", derive=f["sensed_zone"], reads_state=True)),
        output_kind="force" if force else "velocity",
        # NumPy: ~29 ms per step for any number of robots; Python: ~1.2 ms per robot-step (CPU time)
        python_batch=20,
    )


class PathDVZController(DefinedController):
    """The controller of :func:`path_following_dvz_definition`; the initial target is each robot's
    projection onto the path (:meth:`hybridnav.paths.Path.project`, a global search).

    ``path``, ``gains``, ``sensor``, ``bearings``, ``max_range`` and ``dynamic`` are what
    :func:`hybridnav.controllers.dvz.dvz_law` re-evaluates the law with (e.g. along a trace)."""

    def __init__(self, config: PathFollowingDVZConfig, ring: Any, model: Any):
        self.path = config.path.build()
        self.gains = config.dvz_gains()
        finite = bool(np.isfinite(self.path.length) and not self.path.periodic)
        end = self.path.point(np.array(self.path.s_max)) if finite else (math.nan, math.nan)
        self.sensor = config.sensor
        self.bearings = np.asarray(ring.rays, dtype=float)[:, 2].copy()
        self.max_range = float(np.min(ring.max_range))
        self.dynamic = model.input_kind == "force"
        robot = ("backstepping" if config.dynamic_law == "backstepping" else "velocity_loop") if self.dynamic \
            else "kinematic"
        params = PathDVZParams(
            g=dvz_params(self.gains), pf=path_following_params(self.gains.path_following()),
            zone=zone_parameters(self.gains),
            ring=ring_parameters(self.bearings, self.gains.min_corner_angle, self.max_range),
            path=self.path.table, goal_radius=float(config.goal_radius), end_x=float(end[0]), end_y=float(end[1]),
            measured=1.0 if self.dynamic else 0.0,
            turn_rate_in_zone=1.0 if self.dynamic and self.gains.K_ay > 0.0 else 0.0,
            backstepping=path_following_params(config.path_following_gains()), model=model.params)
        definition = path_following_dvz_definition(type(self.path).sample_law, finite, robot)
        super().__init__(definition, params, config, sensors=(config.sensor,))

    def initial_state(self, x0: np.ndarray, ctx: Context) -> np.ndarray:
        """Target at each robot's projection, ``u_PF = u_corner = speed``, ``u_OA = 0``
        (:func:`~hybridnav.controllers.dvz.dvz_initial_state`), shape ``(n, 4)``."""
        state = dvz_initial_state(x0[:, 0], x0[:, 1], self.path, self.gains)
        return np.stack([state[name] for name in DVZ_STATE_NAMES], axis=1)


PathFollowingDVZConfig.definition = path_following_dvz_definition(LinePath.sample_law, False)
