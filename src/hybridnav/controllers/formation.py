r"""Leader–follower formation under a discrete-event supervisor (seed 004, Cernega & Solea 2010).

Continuous level (docs/seed004.md §4.4–4.5). The follower r2 regulates the distance ``d`` from its leader's
centre to its *hand point* ``c2 = p2 + l (cos θ2, sin θ2)`` and the bearing ``ψ`` of that point in
the leader's frame (counter-clockwise from the leader's heading)::

    d = ‖c2 − p1‖,  ψ = atan2(y_c2 − y1, x_c2 − x1) − θ1,  φ = θ1 − θ2,  γ = φ + ψ
    [ḋ; ψ̇] = G u2 + F u1,  G = [[cos γ, l sin γ], [−sin γ/d, l cos γ/d]],
                            F = [[−cos ψ, 0], [sin ψ/d, −1]]

with errors ``d̃ = d_d − d``, ``ψ̃ = ψ_d ⊖ ψ``, sliding surfaces ``s1 = d̃̇ + k_d d̃`` and
``s2 = ψ̃̇ + k_ψ ψ̃ + k0 sat(ψ̃/ε) φ_c``, and the Gao–Hung reaching law
``ṡ_i = −p_i s_i − q_i sat(s_i/ε)``. Differentiating ``[ḋ; ψ̇]`` once more gives
``[d̈; ψ̈] = G u̇2 + [N1; N2]``; the law solves for both accelerations at once (docs/seed004.md §4.5, "solve the
pair jointly"; det G = l/d, never singular)::

    v̇2 = cos γ (r1 − N1) − d sin γ (r2′ − N2)
    ω̇2 = [sin γ (r1 − N1) + d cos γ (r2′ − N2)] / l

and the accelerations are integrated to the commanded ``(v_c2, ω_c2)`` (controller state ``z``),
sampled every ``period`` (Ts = 0.1 s in the paper) and held. ``φ_c`` is ``φ`` bounded by
``phi_max · tanh(φ / phi_max)`` — the guard against docs/seed004.md §4.5's caution on the k0 term (on a
curve ``φ`` stays away from zero and ``k0 sat(ψ̃/ε) φ`` cuts the bearing gain to
``k_ψ − k0 φ/ε``, which is negative for ``|φ| > k_ψ ε / k0``); ``phi_max: null`` restores the
paper's unbounded term.

Discrete level (docs/seed004.md §4.2–4.3). Every sample the six front sonars give a case 1–7
(:func:`hybridnav.des.formation.sonar_case`) and the supervisor
(:class:`hybridnav.des.formation.SupervisorRuntime`, synthesised by libFAUDES by default) runs one
control cycle; its rest state selects the mode: ``tracking`` (M_k, bearing reference
``ψ_d + k α`` with the case's offset ``k ∈ {0, ±1, ±2}``), ``stopped`` (q20, case 6), ``searching``
(q19, case 7: drive on a circle) or ``turning`` (q19 with ``search: rotate``: rotate by 180°).
The supervisor state, the case and the sonar validity are kept in ``z``; ``supervisor.csv``
(``t, robot, state, event``) replays the cycles from the recorded ``z``.

Sonar interpretation [R] (the paper does not say how the sonars tell the leader from obstacles):
the follower knows its leader's pose (it needs its speeds anyway), so echoes explained by the
leader's body are the leader's; they count only for case 6 (closer than the sensitivity sphere).
Other echoes within ``detect_range`` select the sonar pair of cases 1–5; with none, the follower
tracks on the nominal references (case 1, "move ahead"). The leader is lost (case 7) when its
centre is farther than ``leader_range``.

Definition
----------
The architecture is declared once (:data:`FORMATION_FOLLOWER`): its flows, guards, resets, details
and Lyapunov function are laws (see :mod:`hybridnav.laws`) over the robot state ``x``, the
controller state ``z``, the perception ``y`` (``y.ranges``: the six sonar ranges; ``y.leader``: the
leader's state as the simulator estimates it; ``y.t``: the time) and the parameters ``p``
(:class:`FormationParams`). The supervisor's control cycle is a lookup in a table computed once
from the runtime: for each supervisor state, sonar case and sonar validity, the state it rests in
after the cycle (:func:`supervisor_tables`). Guards hold only at sample instants (``t`` a whole
multiple of ``period``), where the cycle runs.
"""

from __future__ import annotations

import csv
import io
import math
from functools import lru_cache
from pathlib import Path
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import ValidationInfo, field_validator, model_validator

from hybridnav.controllers._registry import (
    ControllerConfig,
    RobotBuild,
    register_controller,
)
from hybridnav.des.formation import CASE_SEARCH, CASE_STOP, MODES, PAIRS, SupervisorRuntime, pair_case
from hybridnav.errors import ScenarioError
from hybridnav.fields import (
    Angle,
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
)
from hybridnav.hybrid import DefinedController
from hybridnav.laws import LEADER, RANGE_RING, TIME, Definition, ModeDef, TransitionDef, law, lower, numpy_xp, xp

__all__ = [
    "FORMATION_FOLLOWER",
    "FORMATION_STATE_NAMES",
    "SUPERVISOR_COLUMNS",
    "FormationFollower",
    "FormationFollowerConfig",
    "FormationGains",
    "FormationParams",
    "FormationState",
    "SupervisorSettings",
    "SupervisorTables",
    "formation_errors",
    "formation_matrices",
    "formation_rates",
    "formation_state",
    "hand_point",
    "leader_echoes",
    "sliding_mode_acceleration",
    "supervisor_runtime",
    "supervisor_tables",
    "write_supervisor_csv",
]

FORMATION_STATE_NAMES = ("v_c2", "omega_c2", "supervisor_state", "sonar_case", "sonar_valid", "heading_target")
"""Columns of the controller state ``z``: the integrated speed commands, then discrete memory
(supervisor state index, last sonar case, last sonar validity, heading to reach in ``turning``)."""

SUPERVISOR_COLUMNS = ("t", "robot", "state", "event")
"""Columns of ``supervisor.csv``: one row per fired event, ``state`` = the state after it (q1…q22)."""

_V, _W, _STATE, _CASE, _VALID, _TARGET = range(6)
_MIN_DISTANCE = 1e-3  # d is clamped here in divisions (the follower stops long before)
_SONARS = 6  # pioneer_sonar6, numbered 1..6 from +50 deg to -50 deg
_CASE_STOP = float(CASE_STOP)
_CASE_SEARCH = float(CASE_SEARCH)
_CASE_SLOTS = CASE_SEARCH + 1  # cycle-table slots per supervisor state and validity: cases 1..7 (slot 0 unused)
_TRACKING, _STOPPED, _SEARCHING, _TURNING = (float(MODES.index(m)) for m in ("tracking", "stopped", "searching", "turning"))
_SAMPLE_TOLERANCE = 1e-6  # of a period: t is a sample instant when t / period is this near a whole number


# ---------------------------------------------------------------------------------------- model
class FormationState(NamedTuple):
    """Relative state of followers with respect to their leaders, each of shape (n,)."""

    d: Any
    """Distance from the leader's centre to the follower's hand point (m)."""
    psi: Any
    """Bearing of the hand point in the leader's frame, in (−π, π] (rad)."""
    phi: Any
    """Heading difference θ1 ⊖ θ2 (rad)."""
    gamma: Any
    """φ + ψ (rad)."""


class SlidingModeGains(NamedTuple):
    """What :func:`sliding_mode` reads of its gains (:class:`FormationParams` has the same fields)."""

    l: float
    k_d: float
    k_psi: float
    k0: float
    p1: float
    p2: float
    q1: float
    q2: float
    epsilon: float
    phi_max: float
    phi_bounded: float  # 1.0: phi_c = phi_max tanh(phi / phi_max); 0.0: phi_c = phi


@law
def hand_point_of(x: Any, y: Any, theta: Any, l: float) -> tuple[Any, Any]:
    """Hand point ``(x + l cos θ, y + l sin θ)``."""
    return x + l * xp.cos(theta), y + l * xp.sin(theta)


@law
def relative_state(leader_x: Any, leader_y: Any, leader_theta: Any, x: Any, y: Any, theta: Any,
                   l: float) -> tuple[Any, Any, Any, Any]:
    """``d, ψ, φ, γ`` (docs/seed004.md §4.4) of a follower at ``(x, y, θ)`` relative to its leader."""
    xc, yc = hand_point_of(x, y, theta, l)
    dx = xc - leader_x
    dy = yc - leader_y
    d = xp.sqrt(dx * dx + dy * dy)
    psi = xp.wrap_angle(xp.atan2(dy, dx) - leader_theta)
    phi = xp.wrap_angle(leader_theta - theta)
    return d, psi, phi, phi + psi


@law
def matrix_entries(d: Any, psi: Any, gamma: Any, l: float) -> tuple[Any, ...]:
    """Entries ``G11, G12, G21, G22, F11, F12, F21, F22`` of ``[ḋ; ψ̇] = G u2 + F u1``."""
    sg, cg = xp.sin(gamma), xp.cos(gamma)
    zero = zeros(d)
    return cg, l * sg, -sg / d, l * cg / d, -xp.cos(psi), zero, xp.sin(psi) / d, zero - 1.0


@law
def relative_rates(d: Any, psi: Any, gamma: Any, v1: Any, w1: Any, v2: Any, w2: Any, l: float) -> tuple[Any, Any]:
    """``ḋ`` and ``ψ̇`` for leader speeds ``v1, w1`` and follower speeds ``v2, w2``."""
    d = xp.maximum(d, _MIN_DISTANCE)
    sg, cg = xp.sin(gamma), xp.cos(gamma)
    d_dot = v2 * cg + l * w2 * sg - v1 * xp.cos(psi)
    psi_dot = (v1 * xp.sin(psi) - v2 * sg + l * w2 * cg) / d - w1
    return d_dot, psi_dot


@law
def zeros(a: Any) -> Any:
    """``+0.0`` shaped as ``a`` (finite): ``0.0 * a`` alone is ``-0.0`` where ``a < 0``."""
    return 0.0 * a + 0.0


@law
def saturation(a: Any) -> Any:
    """``sat(a)``: ``a`` clipped to [-1, 1]."""
    return xp.minimum(xp.maximum(a, -1.0), 1.0)


@law
def sliding_mode(d_raw: Any, psi: Any, phi: Any, gamma: Any, v1: Any, w1: Any, a1: Any, alpha1: Any, v2: Any,
                 w2: Any, distance_ref: Any, bearing_ref: Any, g: Any) -> tuple[Any, Any, Any, Any]:
    """The joint sliding-mode law (docs/seed004.md §4.5): ``v̇2, ω̇2, s1, s2`` (see the module
    documentation) for the relative state ``d, ψ, φ, γ``, leader speeds and accelerations
    ``v1, ω1, v̇1, ω̇1``, follower speeds ``v2, ω2`` and references ``d_d, ψ_d``; ``g``: the gains
    (:class:`SlidingModeGains` fields)."""
    l, eps = g.l, g.epsilon
    d = xp.maximum(d_raw, _MIN_DISTANCE)
    sg, cg = xp.sin(gamma), xp.cos(gamma)
    sp, cp = xp.sin(psi), xp.cos(psi)
    d_dot, psi_dot = relative_rates(d_raw, psi, gamma, v1, w1, v2, w2, l)
    d_err = distance_ref - d_raw
    psi_err = xp.wrap_angle(bearing_ref - psi)
    d_err_dot = -d_dot
    psi_err_dot = -psi_dot
    phi_dot = w1 - w2
    gamma_dot = phi_dot + psi_dot
    th = xp.tanh(phi / g.phi_max)
    bounded = g.phi_bounded > 0.5
    phi_c = xp.where(bounded, g.phi_max * th, phi)
    phi_c_dot = xp.where(bounded, (1.0 - th * th) * phi_dot, phi_dot)
    sigma = saturation(psi_err / eps)
    s1 = d_err_dot + g.k_d * d_err
    s2 = psi_err_dot + g.k_psi * psi_err + g.k0 * sigma * phi_c
    r1 = g.p1 * s1 + g.q1 * saturation(s1 / eps) + g.k_d * d_err_dot
    r2 = g.p2 * s2 + g.q2 * saturation(s2 / eps) + g.k_psi * psi_err_dot + g.k0 * sigma * phi_c_dot
    n1 = (l * w2 * cg - v2 * sg) * gamma_dot - a1 * cp + v1 * sp * psi_dot
    n2 = (a1 * sp + v1 * cp * psi_dot - (v2 * cg + l * w2 * sg) * gamma_dot) / d - (psi_dot + w1) * d_dot / d - alpha1
    e1 = r1 - n1
    e2 = r2 - n2
    v_dot = cg * e1 - d * sg * e2
    w_dot = (sg * e1 + d * cg * e2) / l
    return v_dot, w_dot, s1, s2


# NumPy (or another namespace's) batch forms of the laws above, for analysis and tests
def hand_point(pose: Any, l: float, xp: Any = numpy_xp) -> tuple[Any, Any]:
    """Hand point ``(x + l cos θ, y + l sin θ)`` of poses ``(n, >=3)``; two arrays of shape (n,)."""
    return lower(hand_point_of, xp)(pose[:, 0], pose[:, 1], pose[:, 2], l)


def formation_state(leader_pose: Any, follower_pose: Any, l: float, xp: Any = numpy_xp) -> FormationState:
    """``d, ψ, φ, γ`` (docs/seed004.md §4.4) of followers ``(n, >=3)`` relative to their leaders ``(n, >=3)``."""
    return FormationState(*lower(relative_state, xp)(leader_pose[:, 0], leader_pose[:, 1], leader_pose[:, 2],
                                                     follower_pose[:, 0], follower_pose[:, 1], follower_pose[:, 2], l))


def formation_matrices(d: np.ndarray, psi: np.ndarray, gamma: np.ndarray, l: float) -> tuple[np.ndarray, np.ndarray]:
    """``G`` and ``F`` of ``[ḋ; ψ̇] = G u2 + F u1``, each of shape (n, 2, 2)."""
    d, psi, gamma = np.broadcast_arrays(*(np.asarray(a, float) for a in (d, psi, gamma)))
    entries = np.stack(np.broadcast_arrays(*matrix_entries(d, psi, gamma, l)), axis=-1)
    return entries[..., :4].reshape(d.shape + (2, 2)), entries[..., 4:].reshape(d.shape + (2, 2))


def formation_rates(state: FormationState, v1: Any, w1: Any, v2: Any, w2: Any, l: float,
                    xp: Any = numpy_xp) -> tuple[Any, Any]:
    """``ḋ`` and ``ψ̇`` (each (n,)) for leader speeds ``v1, w1`` and follower speeds ``v2, w2``."""
    return lower(relative_rates, xp)(state.d, state.psi, state.gamma, v1, w1, v2, w2, l)


def sliding_mode_gains(gains: FormationGains) -> SlidingModeGains:
    """The laws' form of the gains (``phi_max: null`` as ``phi_bounded = 0``)."""
    bounded = gains.phi_max is not None
    return SlidingModeGains(gains.l, gains.k_d, gains.k_psi, gains.k0, gains.p1, gains.p2, gains.q1, gains.q2,
                            gains.epsilon, float(gains.phi_max) if bounded else 1.0, 1.0 if bounded else 0.0)


def sliding_mode_acceleration(
    state: FormationState,
    leader_speed: tuple[Any, Any],
    leader_accel: tuple[Any, Any],
    follower_speed: tuple[Any, Any],
    distance_ref: Any,
    bearing_ref: Any,
    gains: FormationGains,
    xp: Any = numpy_xp,
) -> tuple[Any, Any, Any, Any]:
    """The joint sliding-mode law (:func:`sliding_mode`) on batches: follower accelerations and the surfaces.

    Parameters
    ----------
    state : FormationState
        ``d, ψ, φ, γ``, each of shape (n,).
    leader_speed, leader_accel : pair of arrays of shape (n,)
        ``(v1, ω1)`` and ``(v̇1, ω̇1)``.
    follower_speed : pair of arrays of shape (n,)
        Current ``(v2, ω2)`` (the integrated commands).
    distance_ref, bearing_ref : float or array of shape (n,)
        ``d_d`` and ``ψ_d`` (rad).
    gains : FormationGains
    xp : namespace

    Returns
    -------
    v_dot, w_dot, s1, s2 : arrays of shape (n,)
    """
    return lower(sliding_mode, xp)(*state, *leader_speed, *leader_accel, *follower_speed, distance_ref, bearing_ref,
                                   sliding_mode_gains(gains))


# ---------------------------------------------------------------------------------------- sonars
@law
def leader_echo(r: Any, ray_x: Any, ray_y: Any, ray_angle: Any, leader_x: Any, leader_y: Any, leader_radius: float,
                tolerance: float) -> Any:
    """Whether the reading ``r`` of a ray from ``(ray_x, ray_y)`` at ``ray_angle`` is an echo of the
    leader's body disc: within ``tolerance`` of the ray's distance to the disc."""
    ox = ray_x - leader_x
    oy = ray_y - leader_y
    ux, uy = xp.cos(ray_angle), xp.sin(ray_angle)
    b = ux * ox + uy * oy
    c = ox * ox + oy * oy - leader_radius**2
    disc = b * b - c
    root = xp.sqrt(xp.maximum(disc, 0.0))
    hit = xp.where(c <= 0.0, 0.0, -b - root)  # a ray starting inside the disc hits at once
    return (disc >= 0.0) & (hit >= -tolerance) & (xp.abs(r - hit) <= tolerance)


def leader_echoes(ranges: np.ndarray, ray_poses: np.ndarray, leader_xy: np.ndarray, leader_radius: float,
                  tolerance: float) -> np.ndarray:
    """Which readings are echoes of the leader's body disc (:func:`leader_echo` on batches).

    Parameters
    ----------
    ranges : ndarray of shape (n, K)
    ray_poses : ndarray of shape (n, K, 3)
        World-frame ray origins and angles.
    leader_xy : ndarray of shape (n, 2)
    leader_radius : float
    tolerance : float
        A reading within it of the ray's distance to the leader's disc is the leader's.

    Returns
    -------
    ndarray of shape (n, K), bool
    """
    return leader_echo(ranges, ray_poses[..., 0], ray_poses[..., 1], ray_poses[..., 2], leader_xy[:, None, 0],
                       leader_xy[:, None, 1], leader_radius, tolerance)


@law
def sonar(x: Any, y: Any, p: FormationParams, k: int) -> tuple[Any, Any, Any]:
    """Sonar ``k`` (0-based): its reading with non-finite values as ``inf``, whether the raw reading
    is valid (finite, non-negative), and what it sees besides the leader (``inf`` for an echo of the
    leader's body outside the sensitivity sphere)."""
    r = y.ranges[k]
    finite = xp.abs(r) < xp.inf
    clean = xp.where(finite, r, xp.inf)
    c, s = xp.cos(x[2]), xp.sin(x[2])
    ray_x = x[0] + c * p.rays[k, 0] - s * p.rays[k, 1]
    ray_y = x[1] + s * p.rays[k, 0] + c * p.rays[k, 1]
    mine = leader_echo(clean, ray_x, ray_y, x[2] + p.rays[k, 2], y.leader[0], y.leader[1], p.leader_radius,
                       p.echo_tolerance)
    return clean, finite & (r >= 0.0), xp.where(mine & (clean >= p.sphere), xp.inf, clean)


@law
def sonar_case(x: Any, y: Any, p: FormationParams) -> tuple[Any, Any, Any, Any]:
    """The sonar case 1–7 (:func:`hybridnav.des.formation.pair_case` on the readings that are not
    the leader's; case 1 instead of 7 when the leader is in sight but no obstacle pair detects), the
    validity of the readings (1.0 or 0.0), the nearest reading and its sonar number 1..6."""
    clean, valid, first = sonar(x, y, p, 0)
    seen = [first]
    nearest = clean
    nearest_sonar = 1.0 + 0.0 * x[0]
    for k in range(1, _SONARS):
        clean_k, valid_k, seen_k = sonar(x, y, p, k)
        seen.append(seen_k)
        valid = valid & valid_k
        closer = clean_k < nearest  # the first of equal readings, as argmin
        nearest = xp.where(closer, clean_k, nearest)
        nearest_sonar = xp.where(closer, k + 1.0, nearest_sonar)
    # the leader's distance by sqrt, correctly rounded in every namespace (hypot is not): the
    # decision is the same in every lowering
    dx = y.leader[0] - x[0]
    dy = y.leader[1] - x[1]
    visible = xp.sqrt(dx * dx + dy * dy) <= p.leader_range
    case = pair_case(seen, p.pairs, p.detect_range, p.sphere, visible, p.require_both)
    case = xp.where((case == _CASE_SEARCH) & visible, 1.0, case)  # the leader in sight: move ahead
    return case, xp.where(valid, 1.0, 0.0), nearest, nearest_sonar


# ---------------------------------------------------------------------------------------- supervisor
@law
def supervisor_cycle(x: Any, z: Any, y: Any, p: FormationParams) -> tuple[Any, ...]:
    """One control cycle of the supervisor from the state in ``z``: ``(state after, case, valid,
    mode index, bearing offset (rad), nearest reading, its sonar, cycle-table index)``."""
    case, valid, nearest, nearest_sonar = sonar_case(x, y, p)
    before = xp.clip(xp.floor(z[_STATE] + 0.5), 0.0, p.n_states - 1.0)
    before = xp.where(before == before, before, 0.0)
    index = (before * _CASE_SLOTS + case) * 2.0 + valid
    after = xp.take(p.cycle_next, index)
    return (after, case, valid, xp.take(p.state_mode, after), xp.take(p.state_offset, after), nearest,
            nearest_sonar, index)


@law
def on_sample(y: Any, p: FormationParams) -> Any:
    """Whether the perception's time is a sample instant (a whole multiple of ``period``)."""
    k = y.t / p.period
    return xp.abs(k - xp.floor(k + 0.5)) <= _SAMPLE_TOLERANCE


@law
def enters(x: Any, z: Any, y: Any, p: FormationParams, mode: float) -> Any:
    """Whether this sample's cycle rests in a state of ``mode``; with its case and validity."""
    c = supervisor_cycle(x, z, y, p)
    return on_sample(y, p) & (c[3] == mode), c[1], c[2]


@law
def obstacle_in_sphere(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    """Stop, for case 6."""
    now, case, _ = enters(x, z, y, p, _STOPPED)
    return xp.where(now & (case == _CASE_STOP), 1.0, -1.0)


@law
def sonar_error(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    """Stop, for an erroneous reading."""
    now, _, valid = enters(x, z, y, p, _STOPPED)
    return xp.where(now & (valid < 0.5), 1.0, -1.0)


@law
def supervisor_stop(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return xp.where(enters(x, z, y, p, _STOPPED)[0], 1.0, -1.0)


@law
def lost_circling(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return xp.where(enters(x, z, y, p, _SEARCHING)[0], 1.0, -1.0)


@law
def lost_turning(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return xp.where(enters(x, z, y, p, _TURNING)[0], 1.0, -1.0)


@law
def tracks(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return xp.where(enters(x, z, y, p, _TRACKING)[0], 1.0, -1.0)


@law
def detail_case(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return supervisor_cycle(x, z, y, p)[1]


@law
def detail_nearest(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return supervisor_cycle(x, z, y, p)[5]


@law
def detail_sonar(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return supervisor_cycle(x, z, y, p)[6]


@law
def detail_cycle(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    return supervisor_cycle(x, z, y, p)[7]


def _cycle_text(values: dict[str, float], labels: tuple[str, ...]) -> str:
    """``case 6; nearest sonar 1 at 0.472 m; q15 -eu1-> q21 -stop-> q20`` (``labels``: the cycle
    table's texts, :attr:`SupervisorTables.texts`)."""
    return (f"case {int(values['case'])}; nearest sonar {int(values['sonar'])} at {values['nearest']:.3g} m; "
            f"{labels[int(values['cycle'])]}")


_CYCLE_DETAIL = (("case", detail_case), ("sonar", detail_sonar), ("nearest", detail_nearest),
                 ("cycle", detail_cycle))


# ---------------------------------------------------------------------------------------- flows
@law
def feasible(v: Any, w: Any, p: FormationParams) -> tuple[Any, Any]:
    """Speed commands scaled into the robot's limits.

    Wheel speeds of a differential drive are brought within ``wheel_speed_max`` by scaling
    ``(v, ω)`` together, which keeps the direction of the hand point's velocity
    ``v e_θ + l ω e_⊥`` (the regulated output); then ``v_max``/``omega_max`` likewise.
    """
    right = (2 * v + w * p.track) / (2 * p.wheel_radius)
    left = (2 * v - w * p.track) / (2 * p.wheel_radius)
    wheels = xp.maximum(xp.abs(right), xp.abs(left))
    scale = xp.minimum(1.0, p.wheel_speed_max / xp.maximum(wheels, 1e-300))
    scale = xp.minimum(scale, p.v_max / xp.maximum(xp.abs(v), 1e-300))
    scale = xp.minimum(scale, p.omega_max / xp.maximum(xp.abs(w), 1e-300))
    return v * scale, w * scale


@law
def memory_rates(z: Any, cycle: Any, v: Any, w: Any, p: FormationParams) -> tuple[Any, ...]:
    """``ż``: the speed commands move to ``(v, ω)`` and the discrete memory to this cycle's values
    over one period (the speed rates before the law's accelerations)."""
    ts = p.period
    return ((v - z[_V]) / ts, (w - z[_W]) / ts, (cycle[0] - z[_STATE]) / ts, (cycle[1] - z[_CASE]) / ts,
            (cycle[2] - z[_VALID]) / ts, zeros(v))


@law
def leader_relative(x: Any, y: Any, p: FormationParams) -> tuple[Any, Any, Any, Any]:
    return relative_state(y.leader[0], y.leader[1], y.leader[2], x[0], x[1], x[2], p.l)


@law
def tracking_flow(x: Any, z: Any, y: Any, p: FormationParams) -> tuple[Any, ...]:
    """The sliding-mode law on the cycle's bearing reference ``ψ_d + k α``."""
    cycle = supervisor_cycle(x, z, y, p)
    v, w = feasible(z[_V], z[_W], p)
    d, psi, phi, gamma = leader_relative(x, y, p)
    v_dot, w_dot, _, _ = sliding_mode(d, psi, phi, gamma, y.leader[3], y.leader[4], y.leader[5], y.leader[6], v, w,
                                      p.distance, p.bearing + cycle[4], p)
    r = memory_rates(z, cycle, v, w, p)
    return v, w, r[0] + v_dot, r[1] + w_dot, r[2], r[3], r[4], r[5]


@law
def stopped_flow(x: Any, z: Any, y: Any, p: FormationParams) -> tuple[Any, ...]:
    zero = zeros(x[0])
    return (zero, zero, *memory_rates(z, supervisor_cycle(x, z, y, p), zero, zero, p))


@law
def searching_flow(x: Any, z: Any, y: Any, p: FormationParams) -> tuple[Any, ...]:
    """Drive on the search circle."""
    zero = zeros(x[0])
    v, w = feasible(p.search_speed + zero, p.search_turn_rate + zero, p)
    return (v, w, *memory_rates(z, supervisor_cycle(x, z, y, p), v, w, p))


@law
def turning_flow(x: Any, z: Any, y: Any, p: FormationParams) -> tuple[Any, ...]:
    """Rotate in place to the heading target (a half turn from where the leader was lost)."""
    rate = xp.clip((z[_TARGET] - x[2]) / p.period, -p.turn_rate, p.turn_rate)
    v, w = feasible(zeros(x[0]), rate, p)
    return (v, w, *memory_rates(z, supervisor_cycle(x, z, y, p), v, w, p))


@law
def tracking_lyapunov(x: Any, z: Any, y: Any, p: FormationParams) -> Any:
    """``(s1² + s2²)/2`` with the nominal references and the integrated speed commands."""
    v, w = feasible(z[_V], z[_W], p)
    d, psi, phi, gamma = leader_relative(x, y, p)
    _, _, s1, s2 = sliding_mode(d, psi, phi, gamma, y.leader[3], y.leader[4], y.leader[5], y.leader[6], v, w,
                                p.distance, p.bearing, p)
    return 0.5 * (s1 * s1 + s2 * s2)


@law
def turn_back(x: Any, z: Any, y: Any, p: FormationParams) -> tuple[Any, ...]:
    """Entering ``turning``: the heading target is half a turn from the current heading."""
    return z[_V], z[_W], z[_STATE], z[_CASE], z[_VALID], x[2] + xp.pi


@law
def initial_memory(x: Any, p: FormationParams) -> tuple[Any, ...]:
    """Speed commands 0, the supervisor's initial state, sonars valid."""
    zero = zeros(x[0])
    return zero, zero, p.initial_state + zero, zero, zero + 1.0, x[2] + xp.pi


def _cycle_transition(target: str, margin: Any, reason: str, source: tuple[str, ...] = ("*",),
                      reset: Any = None) -> TransitionDef:
    return TransitionDef(source, target, margin, reason, reset=reset, detail=_CYCLE_DETAIL, detail_format=_cycle_text)


FORMATION_FOLLOWER = Definition(
    type="formation_follower",
    modes=(  # in the order of hybridnav.des.formation.MODES: the supervisor tables' mode indices
        ModeDef("tracking", tracking_flow, lyapunov=tracking_lyapunov),
        ModeDef("stopped", stopped_flow),
        ModeDef("searching", searching_flow),
        ModeDef("turning", turning_flow),
    ),
    transitions=(
        _cycle_transition("stopped", obstacle_in_sphere, "obstacle_in_sphere"),
        _cycle_transition("stopped", sonar_error, "sonar_error"),
        _cycle_transition("stopped", supervisor_stop, "supervisor_stop"),
        _cycle_transition("searching", lost_circling, "leader_lost"),
        _cycle_transition("turning", lost_turning, "leader_lost", reset=turn_back),
        _cycle_transition("tracking", tracks, "leader_found", source=("searching", "turning")),
        _cycle_transition("tracking", tracks, "sphere_clear", source=("stopped",)),
    ),
    state_names=FORMATION_STATE_NAMES,
    initial_state=initial_memory,
    perception=(RANGE_RING, LEADER, TIME),
)
"""``formation_follower`` declared once. The modes are those of :data:`hybridnav.des.formation.MODES`,
in that order (the tables' mode indices); which of ``searching`` / ``turning`` the supervisor's lost
state means is in its tables (``search: circle`` or ``rotate``)."""


class FormationParams(NamedTuple):
    """The laws' parameters ``p``: references, gains, robot limits, sonar geometry and
    interpretation, search manoeuvres and the supervisor's tables."""

    distance: float
    bearing: float
    period: float
    l: float
    k_d: float
    k_psi: float
    k0: float
    p1: float
    p2: float
    q1: float
    q2: float
    epsilon: float
    phi_max: float
    phi_bounded: float
    v_max: float
    omega_max: float
    wheel_speed_max: float  # inf without wheels
    track: float
    wheel_radius: float
    sphere: float
    detect_range: float
    leader_range: float
    leader_radius: float
    echo_tolerance: float
    require_both: float
    search_speed: float
    search_turn_rate: float
    turn_rate: float
    rays: np.ndarray  # (6, 3) body-frame sonar origins and angles, read-only
    pairs: np.ndarray  # (5, 2) 0-based sonars of the pairs of cases 1..5, read-only
    n_states: float
    initial_state: float
    cycle_next: np.ndarray  # (n_states * 16,) see SupervisorTables
    state_mode: np.ndarray  # (n_states,)
    state_offset: np.ndarray  # (n_states,)


# ---------------------------------------------------------------------------------------- config
class FormationGains(StrictModel):
    """Gains of the sliding-mode law. The paper gives none: all are docs/seed004.md §4.6 [D] defaults,
    except ``phi_max`` (this project's bound on φ in the k0 term, docs/seed004.md §4.5 caution)."""

    l: PositiveFloat = 0.2
    """Hand-point offset ahead of the axle midpoint (m)."""
    k_d: PositiveFloat = 1.0
    k_psi: PositiveFloat = 1.0
    k0: NonNegativeFloat = 0.1
    """Weight of the heading coupling ``k0 sat(ψ̃/ε) φ`` in s2 (0 removes it)."""
    p1: PositiveFloat = 2.0
    p2: PositiveFloat = 2.0
    q1: PositiveFloat = 0.2
    q2: PositiveFloat = 0.2
    epsilon: PositiveFloat = 0.05
    """Boundary layer of sat(·/ε), in the surface and in the law."""
    phi_max: PositiveFloat | None = 0.25
    """Bound of φ in the k0 term (rad), ``φ_c = phi_max tanh(φ/phi_max)``; ``null``: unbounded."""


class SupervisorSettings(StrictModel):
    """The discrete-event level: supervisor automaton, sonar thresholds, search manoeuvres."""

    automaton: Literal["synthesized", "reconstructed"] = "synthesized"
    """``synthesized``: SupCon by libFAUDES; ``reconstructed``: the paper's 22-state automaton."""
    sphere: PositiveFloat = 0.5
    """Sensitivity sphere: the follower's length (Pioneer 3-DX ≈ 0.46–0.51 m) [D]. Any reading
    below it (obstacle or leader) is case 6: stop."""
    detect_range: PositiveFloat = 1.0
    """Obstacle echoes below it select the sonar pair of cases 1–5 [D]."""
    leader_range: PositiveFloat = 5.0
    """The leader is lost (case 7) when its centre is farther from the follower's [D: the
    Pioneer sonar range]."""
    leader_radius: PositiveFloat | None = None
    """Radius of the leader's body for telling its echoes; ``null``: the follower's own radius."""
    alpha: Angle = math.radians(20.0)
    """Sonar-pair spacing α: bearing offsets are 0, ±α, ±2α [R: 20°]."""
    require_both: bool = False
    """A pair detects only when both its sonars do (the paper's literal wording)."""
    search: Literal["circle", "rotate"] = "circle"
    """Leader lost: ``circle`` (case 7 of docs/seed004.md §4.2, mode ``searching``) or ``rotate`` by 180° in place
    (the paper's description of q19, mode ``turning``)."""
    search_speed: float = 0.2
    search_turn_rate: float = 0.4
    """Speed (m/s) and turn rate (rad/s) of the search circle [D]."""
    turn_rate: PositiveFloat = 0.5
    """Turn rate of the 180° rotation (rad/s) [D]."""

    @field_validator("alpha")
    @classmethod
    def _alpha_range(cls, alpha: float) -> float:
        if not 0.0 < alpha < math.pi / 2:
            raise ValueError(f"alpha must lie in (0, 90 deg); got {math.degrees(alpha):g} deg")
        return alpha

    @model_validator(mode="after")
    def _ranges_ordered(self) -> SupervisorSettings:
        if self.detect_range <= self.sphere:
            raise ValueError(f"detect_range ({self.detect_range:g} m) must exceed the sensitivity sphere "
                             f"({self.sphere:g} m)")
        if self.leader_range <= self.sphere:
            raise ValueError(f"leader_range ({self.leader_range:g} m) must exceed the sensitivity sphere "
                             f"({self.sphere:g} m)")
        return self


@register_controller
class FormationFollowerConfig(ControllerConfig):
    """``formation_follower``: keep ``distance`` and ``bearing`` to ``leader`` (seed 004)."""

    type: Literal["formation_follower"]
    leader: str
    supervisor: SupervisorSettings = SupervisorSettings()
    """(Declared before ``distance``, which is checked against its sensitivity sphere.)"""
    distance: PositiveFloat
    """Desired distance d_d from the leader's centre to the hand point (m)."""
    bearing: Angle
    """Desired bearing ψ_d of the hand point in the leader's frame, CCW from its heading."""
    period: PositiveFloat = 0.1
    """Sampling period Ts (s) of the law and the supervisor cycle (the paper: 0.1 s)."""
    sensor: str = "pioneer_sonar6"
    """Name of the six-sonar range ring it reads."""
    gains: FormationGains = FormationGains()

    required: ClassVar[tuple[str, ...]] = ("leader", "distance", "bearing")
    needs_sensor: ClassVar[bool] = True
    definition: ClassVar[Definition] = FORMATION_FOLLOWER
    examples: ClassVar[tuple[dict[str, Any], ...]] = (
        {"leader": "leader", "distance": 1.0, "bearing": math.radians(135.0)},
        {"leader": "leader", "distance": 0.8, "bearing": math.radians(-120.0), "gains": {"phi_max": None},
         "supervisor": {"search": "rotate", "automaton": "reconstructed", "require_both": True}},
    )
    #: the example robot's entry (model, sensors) and the other robots of its scenario
    example_robot: ClassVar[dict[str, Any]] = {"model": "diffdrive", "preset": "pioneer3dx"}
    example_peers: ClassVar[tuple[dict[str, Any], ...]] = (
        {"name": "leader", "start": [1.0, 0.5, 0.2], "controller": {"type": "open_loop", "v": 0.3, "omega": 0.1}},
    )

    @field_validator("leader")
    @classmethod
    def _leader_named(cls, leader: str) -> str:
        if not leader.strip():
            raise ValueError("the leader's name is empty")
        return leader

    @field_validator("distance")
    @classmethod
    def _outside_sphere(cls, distance: float, info: ValidationInfo) -> float:
        settings = info.data.get("supervisor")
        if settings is not None and distance <= settings.sphere:
            raise ValueError(
                f"must exceed the sensitivity sphere supervisor.sphere ({settings.sphere:g} m), or the "
                f"follower stops at its place in the formation; got {distance:g}"
            )
        return distance

    def warnings(self) -> list[tuple[str, str]]:
        g = self.gains
        if g.k0 == 0:
            return []
        critical = g.k_psi * g.epsilon / g.k0
        if g.phi_max is None:
            return [("gains.phi_max", (f"the k0 term is unbounded: on a curved leader path where |phi| exceeds "
                                      f"k_psi*epsilon/k0 = {math.degrees(critical):.3g} deg a zero bearing error is "
                                      f"unstable and the bearing settles off (docs/seed004.md §4.5)"))]
        if g.phi_max >= critical:
            return [("gains.phi_max", (f"phi_max = {g.phi_max:g} rad is not below k_psi*epsilon/k0 = {critical:.3g} rad: "
                                      f"the bearing gain can vanish on curved leader paths (docs/seed004.md §4.5)"))]
        return []

    def params(self, robot: RobotBuild) -> FormationParams:
        """The laws' parameters of this configuration on ``robot`` (its limits and sonar ring)."""
        g, s, model = self.gains, self.supervisor, robot.model
        ring = robot.sensors.get(self.sensor)
        rays = np.array(ring.rays if ring is not None else np.zeros((_SONARS, 3)), dtype=float)
        pairs = np.array(PAIRS, dtype=np.int64) - 1
        for array in (rays, pairs):
            array.flags.writeable = False
        tables = supervisor_tables(s.automaton, float(s.alpha), s.search)
        wheel_max = getattr(model, "wheel_speed_max", None)
        noise_std = 0.0 if ring is None else float(ring.noise_std)
        return FormationParams(
            distance=float(self.distance), bearing=float(self.bearing), period=float(self.period),
            **sliding_mode_gains(g)._asdict(),
            v_max=float(model.limits.v_max), omega_max=float(model.limits.omega_max),
            wheel_speed_max=math.inf if wheel_max is None else float(wheel_max),
            track=float(getattr(model, "track", 1.0)), wheel_radius=float(getattr(model, "wheel_radius", 1.0)),
            sphere=s.sphere, detect_range=s.detect_range, leader_range=s.leader_range,
            leader_radius=float(s.leader_radius if s.leader_radius is not None else model.radius),
            echo_tolerance=1e-6 + 4.0 * noise_std, require_both=1.0 if s.require_both else 0.0,
            search_speed=float(s.search_speed), search_turn_rate=float(s.search_turn_rate), turn_rate=s.turn_rate,
            rays=rays, pairs=pairs, n_states=float(tables.state_mode.size), initial_state=float(tables.initial),
            cycle_next=tables.cycle_next, state_mode=tables.state_mode, state_offset=tables.state_offset)

    def build(self, robot: RobotBuild) -> FormationFollower:
        return FormationFollower(self, robot)


# ---------------------------------------------------------------------------------------- runtime
@lru_cache(maxsize=8)
def supervisor_runtime(automaton: str = "synthesized", alpha: float = math.radians(20.0),
                       search: str = "circle") -> Any:
    """The :class:`hybridnav.des.formation.SupervisorRuntime` of these settings (cached)."""
    mode = "searching" if search == "circle" else "turning"
    alpha_deg = math.degrees(alpha)
    if automaton == "reconstructed":
        return SupervisorRuntime.from_reconstruction(alpha_deg=alpha_deg, search_mode=mode)
    return SupervisorRuntime.from_synthesis(alpha_deg=alpha_deg, search_mode=mode)


def _settings_runtime(s: SupervisorSettings) -> Any:
    return supervisor_runtime(s.automaton, float(s.alpha), s.search)


class SupervisorTables(NamedTuple):
    """A supervisor's control cycle as tables (read-only arrays), for the laws.

    The slot of a cycle that starts in state ``q`` with sonar case ``c`` (1..7) and validity ``v``
    (0 or 1) is ``(8 q + c) 2 + v``.
    """

    cycle_next: np.ndarray
    """(n_states * 16,) float: the state the cycle rests in. Slots of states the supervisor never
    rests in keep their state (no cycle starts there)."""
    state_mode: np.ndarray
    """(n_states,) float: index into :data:`hybridnav.des.formation.MODES` of each state."""
    state_offset: np.ndarray
    """(n_states,) float: bearing offset (rad) of each state (0 unless tracking)."""
    initial: int
    """The initial state (q1)."""
    texts: tuple[str, ...]
    """Per slot: the cycle in the paper's names, ``q15 -eu1-> q21 -stop-> q20`` (empty where
    ``cycle_next`` is not a cycle)."""


@lru_cache(maxsize=8)
def supervisor_tables(automaton: str = "synthesized", alpha: float = math.radians(20.0),
                      search: str = "circle") -> SupervisorTables:
    """The cycle tables of :func:`supervisor_runtime` with these settings (cached).

    Every cycle from the states reachable from the initial one (cycle after cycle, for every case
    and validity) is run once through :meth:`SupervisorRuntime.advance`, so a supervisor that
    refuses an event there is refused here, before any simulation.
    """
    rt = supervisor_runtime(automaton, alpha, search)
    n = len(rt.phases)
    cycle_next = np.repeat(np.arange(n, dtype=float), 2 * _CASE_SLOTS)
    texts = [""] * (n * 2 * _CASE_SLOTS)
    initial = int(rt.initial_states(1)[0])
    reached, frontier = {initial}, [initial]
    cases = np.arange(1, CASE_SEARCH + 1)
    while frontier:
        q = np.repeat(np.array(frontier, dtype=np.intp), 2 * cases.size)
        case = np.tile(np.repeat(cases, 2), len(frontier))
        valid = np.tile([0, 1], cases.size * len(frontier))
        after, fired = rt.advance(q, case, valid.astype(bool))
        trail = rt.trail(q, fired)
        slots = (q * _CASE_SLOTS + case) * 2 + valid
        cycle_next[slots] = after
        for i, slot in enumerate(slots.tolist()):
            steps = " ".join(f"-{rt.event_names[e]}-> {rt.state_labels[s]}"
                             for e, s in zip(fired[i], trail[i]) if e >= 0)
            texts[slot] = f"{rt.state_labels[q[i]]} {steps}"
        frontier = sorted(set(after.tolist()) - reached)
        reached.update(frontier)
    reference = rt.reference(np.arange(n))
    tables = SupervisorTables(cycle_next, reference["mode_index"].astype(float),
                              reference["bearing_offset_rad"].astype(float), initial, tuple(texts))
    for array in tables[:3]:
        array.flags.writeable = False
    return tables


class FormationFollower(DefinedController):
    """The controller of :data:`FORMATION_FOLLOWER` for one configuration and robot: it reads the
    sonar ring ``config.sensor`` and its leader's state, and writes ``supervisor.csv``."""

    def __init__(self, config: FormationFollowerConfig, robot: RobotBuild):
        ring = robot.sensors.get(config.sensor)
        if ring is not None and len(ring.rays) != _SONARS:
            raise ScenarioError(f"formation_follower reads six front sonars numbered 1..6 (pioneer_sonar6); "
                                f"sensor {config.sensor!r} has {len(ring.rays)} rays", path="sensors")
        s = config.supervisor
        super().__init__(FORMATION_FOLLOWER, config.params(robot), config,
                         labels=supervisor_tables(s.automaton, float(s.alpha), s.search).texts,
                         sensors=(config.sensor,), leader=config.leader)
        self.runtime = _settings_runtime(s)
        self.output_writers = (write_supervisor_csv,)


# ---------------------------------------------------------------------------------------- outputs
def formation_errors(trace: Any, follower: str, *, run: int = 0) -> dict[str, np.ndarray]:
    """Formation quantities of a recorded follower against its nominal references.

    Uses the recorded poses and applied speeds of the follower and its leader.

    Returns
    -------
    dict of ndarray of shape (S,)
        ``t, d, psi, phi, d_err, psi_err, s1, s2`` (``psi_err = ψ_d ⊖ ψ``; rad).
    """
    cfg = _follower_config(trace, follower)
    m = trace.robot_index(follower)
    k = trace.robot_index(cfg.leader)
    n = int(trace.n_recorded[run])
    lead = trace.pose[run, k, :n]
    foll = trace.pose[run, m, :n]
    state = formation_state(lead, foll, cfg.gains.l)
    v1, w1 = trace.speed[run, k, :n].T
    v2, w2 = trace.speed[run, m, :n].T
    zeros = np.zeros(n)
    _, _, s1, s2 = sliding_mode_acceleration(state, (v1, w1), (zeros, zeros), (v2, w2), cfg.distance,
                                             cfg.bearing, cfg.gains)
    return {"t": trace.t[:n], "d": state.d, "psi": state.psi, "phi": state.phi,
            "d_err": cfg.distance - state.d, "psi_err": numpy_xp.wrap_angle(cfg.bearing - state.psi),
            "s1": s1, "s2": s2}


def _follower_config(trace: Any, name: str) -> FormationFollowerConfig:
    from hybridnav.scenario import robot_copy_names

    for robot, cfg in zip(trace.scenario.spec.robots, trace.scenario.controllers):
        if name in robot_copy_names(robot):
            if not isinstance(cfg, FormationFollowerConfig):
                raise ValueError(f"robot {name!r} is not a formation_follower")
            return cfg
    raise ValueError(f"no robot named {name!r}")


def supervisor_rows(trace: Any, run: int = 0) -> list[tuple[float, str, str, str]]:
    """Rows ``(t, robot, state, event)`` of every supervisor cycle replayed from the recorded ``z``.

    The cycle at sample ``t_k`` starts from ``z.supervisor_state(t_k)``; its sonar case and validity
    are in ``z`` one period later. Cycles whose two samples were not both recorded (``--every``
    coarser than the period) are left out.
    """
    from hybridnav.scenario import robot_copy_names

    rows: list[tuple[float, str, str, str]] = []
    if trace.scenario is None:
        return rows
    n = int(trace.n_recorded[run])
    times = trace.t[:n]
    for robot, cfg in zip(trace.scenario.spec.robots, trace.scenario.controllers):
        if not isinstance(cfg, FormationFollowerConfig):
            continue
        rt = _settings_runtime(cfg.supervisor)
        ts = cfg.period
        k = np.rint(times / ts)
        on_sample = np.abs(times - k * ts) <= 1e-9 * max(1.0, ts)
        idx = np.flatnonzero(on_sample)
        pos = {int(k[i]): i for i in idx}
        pairs = [(i, pos[int(k[i]) + 1]) for i in idx if int(k[i]) + 1 in pos]
        if not pairs:
            continue
        first = np.array([p[0] for p in pairs])
        second = np.array([p[1] for p in pairs])
        for name in robot_copy_names(robot):
            z = trace.controller_state[trace.robot_index(name)][run]
            before = np.rint(z[first, _STATE]).astype(np.intp)
            case = np.rint(z[second, _CASE]).astype(np.int64)
            valid = z[second, _VALID] > 0.5
            live = case >= 1  # samples after the run ended repeat its last state
            if not live.any():
                continue
            _, fired = rt.advance(before[live], case[live], valid[live])
            trail = rt.trail(before[live], fired)
            for j, t in enumerate(times[first[live]]):
                for e, q in zip(fired[j], trail[j]):
                    if e >= 0:
                        rows.append((float(t), name, rt.state_labels[q], rt.event_names[e]))
    rows.sort(key=lambda r: r[0])
    return rows


def write_supervisor_csv(trace: Any, out_dir: str | Path, run: int = 0) -> list[Path]:
    """Write ``supervisor.csv`` (``t, robot, state, event``) of every formation follower of a run."""
    from hybridnav.io import atomic_write

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(SUPERVISOR_COLUMNS)
    for t, name, state, event in supervisor_rows(trace, run):
        writer.writerow([repr(t), name, state, event])
    path = Path(out_dir) / "supervisor.csv"
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())
    return [path]
