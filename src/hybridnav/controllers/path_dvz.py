"""Path following with a controlled virtual target and Deformable Virtual Zone (DVZ) obstacle
avoidance, with the corner situation (Lapierre, Zapata & Lepinay, IJRR 2007; docs/seed003.md#the-papers-model).

Architecture ``path_following_dvz``. The control laws are those of
:mod:`hybridnav.controllers.dvz` (the combined kinematic law (49-50) and the corner law) and
:mod:`hybridnav.controllers.path_following` (the dynamic backstepping law); this module only wires
them into a hybrid automaton (docs/seed003.md, "Wiring").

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

import math
from dataclasses import replace
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from hybridnav.controllers._path_spec import PathEndGoal, PathSpec
from hybridnav.controllers._registry import (
    ControllerConfig,
    RobotBuild,
    register_controller,
)
from hybridnav.controllers.dvz import (
    DVZ_STATE_NAMES,
    DVZGains,
    corner_exit_u_oa,
    dvz_initial_state,
    dvz_law,
    dvz_params,
    zone_shape,
    zone_signature,
)
from hybridnav.controllers.path_following import (
    PathFollowingGains,
    path_following_dynamic,
)
from hybridnav.errors import ScenarioError
from hybridnav.hybrid import Context, Mode, Transition
from hybridnav.laws import law, xp
from hybridnav.fields import (
    Angle,
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
)

__all__ = [
    "PathFollowingDVZ",
    "PathFollowingDVZConfig",
    "PathFollowingDVZGains",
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

    def build(self, robot: RobotBuild) -> PathFollowingDVZ:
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
        return PathFollowingDVZ(self, ring, robot.model)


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


class PathFollowingDVZ(PathEndGoal):
    """The ``path_following_dvz`` architecture (see the module documentation).

    Parameters
    ----------
    config : PathFollowingDVZConfig
    ring : hybridnav.sensors.RangeRing
        The belt read (rays from the robot centre).
    model : hybridnav.robots.RobotModel
    """

    type = "path_following_dvz"
    state_names = DVZ_STATE_NAMES

    def __init__(self, config: PathFollowingDVZConfig, ring: Any, model: Any):
        self.config = config
        self.gains = config.dvz_gains()
        self.pf_gains = config.path_following_gains()
        self.path = config.path.build()
        self.period = config.period
        self.sensor = config.sensor
        self.sensors = (config.sensor,)
        self.bearings = np.asarray(ring.rays, dtype=float)[:, 2].copy()
        self.max_range = float(np.min(ring.max_range))
        self.model = model
        self.dynamic = model.input_kind == "force"
        self.backstepping = self.dynamic and config.dynamic_law == "backstepping"
        self.output_kind = "force" if self.backstepping else "velocity"
        self._memo: dict[bool, tuple[tuple[np.ndarray, ...], dict[str, np.ndarray]]] = {}
        lyapunov = self._v2 if self.backstepping else self._v1
        modes = (Mode("nominal", self._nominal_flow, lyapunov=lambda ctx: lyapunov(ctx, False)),
                 Mode("corner", self._corner_flow, lyapunov=lambda ctx: lyapunov(ctx, True)))
        transitions = (
            Transition(("nominal",), "corner", self._corner_enter, "both_sides_intruded",
                       reset=self._enter_corner, detail=self._enter_detail),
            Transition(("corner",), "nominal", self._corner_exit, "one_side_clear",
                       reset=self._leave_corner, detail=self._exit_detail),
        )
        self.automaton = self.path_automaton(modes, transitions, config.goal_radius)

    def initial_state(self, x0: np.ndarray, ctx: Context) -> np.ndarray:
        """Target at each robot's projection, ``u_PF = u_corner = speed``, ``u_OA = 0``
        (:func:`~hybridnav.controllers.dvz.dvz_initial_state`), shape ``(n, 4)``."""
        state = dvz_initial_state(x0[:, 0], x0[:, 1], self.path, self.gains)
        return np.stack([state[name] for name in DVZ_STATE_NAMES], axis=1)

    # ------------------------------------------------------------------ the law
    def law(self, ctx: Context, corner: bool) -> dict[str, np.ndarray]:
        """:func:`~hybridnav.controllers.dvz.dvz_law` for the robots of ``ctx`` in the given mode.

        The guards, the Lyapunov function and the next step's first flow evaluation read the same
        state and readings: the last result of each mode is kept and reused when the state, the
        controller state and the readings are all equal (a pure memo; one evaluation costs a
        speed solve against the belt).
        """
        ranges = ctx.ranges[self.sensor]
        key = (ctx.x, ctx.z, ranges)
        last = self._memo.get(corner)
        if last is not None and all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(last[0], key)):
            return last[1]
        x, z = ctx.x, ctx.z
        speed = x[:, 3] if self.dynamic else None
        turn_rate = x[:, 4] if self.dynamic and self.gains.K_ay > 0.0 else None
        out = dvz_law(x[:, 0], x[:, 1], x[:, 2], z[:, _S], z[:, _U_PF], z[:, _U_OA], z[:, _U_CORNER],
                      np.full(ctx.n, corner), ranges, self.path, self.gains, bearings=self.bearings,
                      max_range=self.max_range, speed=speed, turn_rate=turn_rate)
        self._memo[corner] = (tuple(a.copy() for a in key), out)
        return out

    def backstepping_law(self, ctx: Context, out: dict[str, np.ndarray], corner: bool = False
                         ) -> dict[str, np.ndarray]:
        """:func:`~hybridnav.controllers.path_following.path_following_dynamic` towards the desired
        speed ``u_ref = clip(u_OA + u_PF, u_min, u_max)``, given the law ``out`` at ``ctx``
        (``corner``: the speed states are frozen, so ``u_ref`` is constant; :func:`speed_reference`)."""
        x, z = ctx.x, ctx.z
        u_ref, u_ref_dot, u_ref_ddot = speed_reference(x[:, 3], z[:, _U_PF], z[:, _U_OA], out["u_pf_dot"],
                                                       out["u_oa_dot"], 1.0 if corner else 0.0, self.pf_gains.k4,
                                                       dvz_params(self.gains))
        return path_following_dynamic(x[:, 0], x[:, 1], x[:, 2], x[:, 3], x[:, 4], z[:, _S], self.path,
                                      self.pf_gains, self.model.mass, self.model.inertia, u_d=u_ref,
                                      u_d_dot=u_ref_dot, u_d_ddot=u_ref_ddot)

    @staticmethod
    def _rates(out: dict[str, np.ndarray]) -> np.ndarray:
        return np.stack([out["s_dot"], out["u_pf_dot"], out["u_oa_dot"], out["u_corner_dot"]], axis=1)

    # ------------------------------------------------------------------ flows
    def _nominal_flow(self, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        out = self.law(ctx, False)
        command = np.stack([out["u"], out["r"]], axis=1)
        if not self.backstepping:
            return command, self._rates(out)
        force = self.model.velocity_command_to_force(ctx.x, command)
        free = out["I"] == 0.0
        if free.any():
            sub = ctx if free.all() else ctx.subset(free)
            pf = self.backstepping_law(sub, {k: v[free] for k, v in out.items()})
            force[free] = np.stack([pf["F"], pf["N"]], axis=1)
        return force, self._rates(out)

    def _corner_flow(self, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        out = self.law(ctx, True)
        command = np.stack([out["u"], out["r"]], axis=1)
        if self.backstepping:
            command = self.model.velocity_command_to_force(ctx.x, command)
        return command, self._rates(out)

    # ------------------------------------------------------------------ Lyapunov functions
    def _v1(self, ctx: Context, corner: bool) -> np.ndarray:
        """``V1`` (the speed in ``delta`` is the mode's own), shape ``(n,)``."""
        return self.law(ctx, corner)["V1"]

    def _v2(self, ctx: Context, corner: bool) -> np.ndarray:
        """``V2`` of the backstepping law towards ``u_ref`` (frozen in corner mode), shape ``(n,)``."""
        return self.backstepping_law(ctx, self.law(ctx, corner), corner)["V2"]

    # ------------------------------------------------------------------ guards and resets
    def goal_reached(self, ctx: Context) -> np.ndarray:
        s = ctx.z[:, _S]
        s1, _ = self.path.frenet(ctx.x[:, :2], s)
        return (self.goal_error(ctx) <= self.goal_radius) | ((s >= self.path.s_max) & (s1 >= 0.0))

    def _corner_enter(self, ctx: Context) -> np.ndarray:
        return self.law(ctx, False)["corner_enter"]

    def _corner_exit(self, ctx: Context) -> np.ndarray:
        return self.law(ctx, True)["corner_exit"]

    def _enter_corner(self, ctx: Context) -> np.ndarray:
        z = ctx.z.copy()
        z[:, _U_CORNER] = self.law(ctx, False)["u"]
        return z

    def _leave_corner(self, ctx: Context) -> np.ndarray:
        g = self.gains
        out = self.law(ctx, True)
        z = ctx.z.copy()
        z[:, _U_OA] = corner_exit_u_oa(np.clip(z[:, _U_CORNER], g.u_min, g.u_max), out["I"],
                                       np.clip(z[:, _U_PF], 0.0, g.u_max), g)
        return z

    def _enter_detail(self, ctx: Context) -> list[str]:
        out = self.law(ctx, False)
        return [f"I_l={a:.4g} I_r={b:.4g} > {self.gains.corner_eps:g} u={u:.4f}"
                for a, b, u in zip(out["I_l"], out["I_r"], out["u"])]

    def _exit_detail(self, ctx: Context) -> list[str]:
        out = self.law(ctx, True)
        return [f"I_l={a:.4g} I_r={b:.4g} (<= {self.gains.corner_exit_eps:g} on one side) u_corner={u:.4f}"
                for a, b, u in zip(out["I_l"], out["I_r"], np.clip(ctx.z[:, _U_CORNER], self.gains.u_min,
                                                                     self.gains.u_max))]
