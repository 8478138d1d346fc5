"""Deformable Virtual Zone obstacle avoidance combined with path following (docs/seed003.md §4).

The controlled zone is an ellipse in the robot frame whose size follows the speed (§4.2):
``c_x = c_xmin + K_cx u^2``, ``c_y = c_ymin + K_cy |u|``, centre ``(-a_x, -a_y)`` with
``a_x = -rho c_x`` (zone ahead) and ``a_y = -K_ay r``. Range readings ``d_I`` (N, K) along the
bearings ``beta_i = 2 pi i / K`` (from the robot centre) that fall inside the zone give the
intrusion ratio ``I = (2 pi / K) sum_i max(d_h - d_I, 0) / d_I`` and its sensitivities
``J_u = dI/du`` and ``J_theta = dI/d theta`` (§4.4). The combined kinematic law (§4.7)

    r = r_OA + f(I) r_PF,      u = u_OA + f(I) u_PF,      f(I) = 1/(1 + K_I I)

blends path following (the virtual-target law of :mod:`.path_following`) with avoidance;
``u_PF`` and ``u_OA`` are integrated controller states. The combined law reads the belt through
:func:`corner_ranges`: each hit lowered by the most a convex corner hidden between two rays
could poke out. Because the zone depends on ``u``, the
speed equation is implicit; :func:`solve_speed` solves it exactly (bisection) at every
evaluation. When both sides are intruded (corner, §4.8) the law turns at ``r_c`` and brakes to
``u_min``.

Every primitive (zone, boundary, intrusion, speed solve, corner wedges) is a *law* written once
against the math namespace ``xp`` of :mod:`hybridnav.laws` and lowered, never rewritten: the public
functions take ``backend="numpy"`` (the reference), ``"scalar"`` (Python floats) or
``"compiled"`` (numba, the hot path of :func:`dvz_law`). All functions are pure and batched over
robots.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np

from hybridnav.controllers.path_following import (
    PathFollowingGains,
    approach_law,
    frenet_state,
    kinematic_law,
    path_following_params,
    v1_law,
)
from hybridnav.errors import ScenarioError
from hybridnav.laws import code_digest, law, lower, numba_xp, scalar_xp, xp
from hybridnav.paths import Path

__all__ = [
    "BACKENDS",
    "DVZ_STATE_NAMES",
    "DVZGains",
    "DVZParams",
    "INTRUSION_KEYS",
    "LAW_KEYS",
    "RingParameters",
    "ZoneParameters",
    "ZoneShape",
    "ZoneSignature",
    "blending",
    "boundary_derivatives",
    "boundary_partials",
    "boundary_root",
    "clipped_distance",
    "combined_law",
    "corner_exit_law",
    "corner_exit_u_oa",
    "corner_reading",
    "held_at_bounds",
    "hit_point",
    "corner_ranges",
    "desired_intrusion",
    "desired_intrusion_law",
    "dvz_initial_state",
    "dvz_law",
    "dvz_params",
    "intrusion",
    "intrusion_law",
    "ray_bearings",
    "ring_parameters",
    "segment_distance",
    "side_distance",
    "solve_speed",
    "speed_intrusion_law",
    "speed_law",
    "wedge_factors",
    "wedge_nearest",
    "zone_boundary",
    "zone_law",
    "zone_parameters",
    "zone_shape",
    "zone_signature",
    "zone_signature_partials",
]

#: Controller-state columns of the combined law, in order.
DVZ_STATE_NAMES = ("s", "u_pf", "u_oa", "u_corner")

#: Readings closer than this (m) count as this range, so ``I`` stays finite (it is a barrier).
RANGE_FLOOR = 1e-6
#: A neighbouring chord within this (relative) of the chord's direction counts as turning away.
SIDE_TOL = 1e-9
#: The lateral shift ``|a_y|`` never exceeds this fraction of the largest that keeps the robot
#: inside the zone.
LATERAL_SHIFT_LIMIT = 0.9


@dataclass(frozen=True, slots=True)
class DVZGains:
    """Every constant of the combined path-following / DVZ law (docs/seed003.md §5 reference set [D]).

    Defaults are the reference set's robust variant (``K_I = 3``, ``K_rOA = 1``,
    ``K_uOA = 0.25``, which passed every scene of the reference gain sweep) and the §4.2 zone
    (``c_x = 1 + u^2``, ``rho = 0.5``) with a width that grows slightly with the speed
    (``c_y = 0.6 + 0.1 |u|`` instead of a constant 0.6 m): then the zone grows in every
    direction with ``u``, so ``J_u >= 0`` and the implicit speed equation has a single root.
    Four defaults go beyond the paper model (docs/seed003.md, reconstruction choices): that width law, the release
    ``K_uOA_release`` of ``u_OA`` in free space, the corner hysteresis
    (``corner_eps = 0.1`` to enter, ``corner_exit_eps = 1e-3`` to leave) and the reading of
    the belt with hidden corners no sharper than ``min_corner_angle = 75 deg``. Setting
    ``K_cy = 0``, ``K_uOA_release = 0``, ``corner_eps = 1e-3`` and ``min_corner_angle = pi``
    gives the paper model's law (docs/seed003.md §4.7).

    Parameters
    ----------
    k_s, K_rPF, K_uPF : float
        Target pull, heading gain and speed gain of path following.
    gamma, theta_a, k_delta : float
        ``V1`` weight, largest approach angle, approach-angle slope.
    gamma_term : bool
        Add the cross term of (7) to ``r_PF`` (restores ``V1' <= 0``; printed law lacks it).
    K_rOA, K_uOA : float
        Avoidance turn-rate and speed gains.
    K_uOA_release : float
        While the zone is free (``I = 0``), ``u_OA' = -K_uOA_release u_OA`` returns the braking
        term to 0 (``u_PF`` takes over); with 0, ``u_OA`` never rises when ``I_d <= 0`` and the
        speed may stay below ``u_d`` after an obstacle.
    K_d, sigma_d : float
        Desired intrusion ``I_d = -K_d tanh(sigma_d (psi - delta)) sign(J_theta)``.
    K_I : float
        Blending ``f(I) = 1/(1 + K_I I)``.
    literal_Id : bool
        Use the printed ``I_d = K_d tanh(sigma_d (psi - delta))`` (side-blind, asymmetric).
    oa_feedforward : bool
        Add ``(1 - f)(c_c s' + delta')`` to ``r_OA`` (the printed feedforward, kept off).
    u_d, u_min, u_max, r_max : float
        Desired speed, speed bounds and turn-rate bound.
    K_uCORNER, r_c : float
        Corner braking gain and corner turn rate.
    corner_eps, corner_exit_eps : float
        The corner mode starts when ``I_l > corner_eps`` and ``I_r > corner_eps`` and ends
        when ``I_l <= corner_exit_eps`` or ``I_r <= corner_exit_eps``.
    c_xmin, K_cx, c_ymin, K_cy, rho, K_ay : float
        Zone law ``c_x = c_xmin + K_cx u^2``, ``c_y = c_ymin + K_cy |u|``, ``a_x = -rho c_x``,
        ``a_y = -K_ay r``.
    min_corner_angle : float
        Smallest obstacle vertex angle (rad, in ``(0, pi]``) the scene class admits: the law
        reads the belt through :func:`corner_ranges`, which lowers each hit by the most a
        hidden corner no sharper than this could poke out between two rays (docs/seed003.md
        C14). ``pi`` reads the raw ranges (the paper model's thin rays).
    speed_tol : float
        Tolerance (m/s) of the implicit speed solve.
    """

    k_s: float = 1.0
    K_rPF: float = 1.0
    K_uPF: float = 1.0
    gamma: float = 1.0
    theta_a: float = math.pi / 4
    k_delta: float = 1.0
    gamma_term: bool = True
    K_rOA: float = 1.0
    K_uOA: float = 0.25
    K_uOA_release: float = 0.5
    K_d: float = 0.5
    sigma_d: float = 1.0
    K_I: float = 3.0
    literal_Id: bool = False
    oa_feedforward: bool = False
    u_d: float = 1.0
    u_min: float = 0.2
    u_max: float = 1.5
    r_max: float = 2.0
    K_uCORNER: float = 1.0
    r_c: float = 1.0
    corner_eps: float = 0.1
    corner_exit_eps: float = 1e-3
    c_xmin: float = 1.0
    K_cx: float = 1.0
    c_ymin: float = 0.6
    K_cy: float = 0.1
    rho: float = 0.5
    K_ay: float = 0.0
    min_corner_angle: float = math.radians(75.0)
    speed_tol: float = 1e-12

    def __post_init__(self) -> None:
        positive = ("k_s", "K_rPF", "K_uPF", "gamma", "k_delta", "K_rOA", "K_uOA", "K_d", "sigma_d",
                    "K_I", "u_d", "u_min", "u_max", "r_max", "K_uCORNER", "r_c", "corner_eps", "corner_exit_eps",
                    "c_xmin", "c_ymin", "speed_tol")
        non_negative = ("K_cx", "K_cy", "rho", "K_ay", "K_uOA_release")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in (bool, "bool"):
                if not isinstance(value, bool):
                    raise ScenarioError(f"{f.name} must be true or false; got {value!r}", path=f.name)
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ScenarioError(f"{f.name} must be a finite number; got {value!r}", path=f.name)
            if f.name in positive and value <= 0:
                raise ScenarioError(f"{f.name} must be > 0; got {value!r}", path=f.name)
            if f.name in non_negative and value < 0:
                raise ScenarioError(f"{f.name} must be >= 0; got {value!r}", path=f.name)
        if not 0.0 < self.theta_a <= math.pi / 2:
            raise ScenarioError(f"theta_a must lie in (0, pi/2]; got {self.theta_a!r}", path="theta_a")
        if not self.rho < 1.0:
            raise ScenarioError(f"rho must be < 1 (robot inside its zone); got {self.rho!r}", path="rho")
        if not 0.0 < self.min_corner_angle <= math.pi:
            raise ScenarioError(f"min_corner_angle must lie in (0, pi] (pi: no corner correction); got "
                                f"{self.min_corner_angle!r}", path="min_corner_angle")
        if not self.u_min <= self.u_d <= self.u_max:
            raise ScenarioError(
                f"speeds must satisfy u_min <= u_d <= u_max; got u_min={self.u_min!r}, "
                f"u_d={self.u_d!r}, u_max={self.u_max!r}", path="u_d")
        if not self.corner_exit_eps <= self.corner_eps:
            raise ScenarioError(
                f"corner_exit_eps must be <= corner_eps={self.corner_eps!r}; got {self.corner_exit_eps!r}",
                path="corner_exit_eps")
        if not self.r_c <= self.r_max:
            raise ScenarioError(f"r_c must be <= r_max={self.r_max!r}; got {self.r_c!r}", path="r_c")

    def path_following(self) -> PathFollowingGains:
        """The kinematic path-following gains inside the combined law (``k1 = k_s``, ``k2 = K_rPF``)."""
        return PathFollowingGains(k1=self.k_s, k2=self.K_rPF, gamma=self.gamma, theta_a=self.theta_a,
                                  k_delta=self.k_delta, gamma_term=self.gamma_term)


#: :class:`DVZGains` as the laws read it: one float per field (the flags 1.0 or 0.0).
DVZParams = NamedTuple("DVZParams", [(f.name, float) for f in fields(DVZGains)])


@functools.lru_cache(maxsize=64)
def dvz_params(gains: DVZGains) -> Any:
    """The laws' view of ``gains`` (a :data:`DVZParams`; the same object for equal gains)."""
    return DVZParams(*(float(getattr(gains, f.name)) for f in fields(DVZGains)))


# ---------------------------------------------------------------------------------------------
# Laws: every primitive below is written once against ``xp`` and lowered (``backend`` argument of
# the public functions): NumPy for the reference, Python floats for pure-Python evaluation, numba
# for the batch hot path. A law reads one robot's values: floats, or columns (n,) on NumPy; a
# belt ``ranges`` is indexed by ray (``ranges[k]``: a float, or a column (n,)).
# ---------------------------------------------------------------------------------------------


class ZoneParameters(NamedTuple):
    """The zone law and the speed solve as the laws read them (floats; see :class:`DVZGains`)."""

    c_xmin: float
    K_cx: float
    c_ymin: float
    K_cy: float
    rho: float
    K_ay: float
    K_I: float
    u_min: float
    u_max: float
    speed_tol: float
    max_steps: int


class RingParameters(NamedTuple):
    """The belt as the laws read it.

    Attributes
    ----------
    n_rays : int
    max_range : float
        Readings at or beyond it are misses.
    cos_b, sin_b : ndarray of shape (n_rays,)
        Bearing cosines and sines, in the sensor's ray order.
    order : ndarray of int, shape (n_rays,)
        The rays sorted by bearing in ``[0, 2 pi)``: sorted ray ``j`` is sensor ray ``order[j]``.
    cos_sorted, sin_sorted : ndarray of shape (n_rays,)
        ``cos_b[order]``, ``sin_b[order]``.
    cot_alpha : float
        ``cot(min_corner_angle)`` (the lens of :func:`wedge_nearest`).
    alone : float
        :func:`_silhouette_factor` of a hit next to a miss.
    corrected : bool
        Whether :func:`corner_ranges` corrects the readings (``min_corner_angle < pi`` and at
        least 4 rays).
    """

    n_rays: int
    max_range: float
    cos_b: np.ndarray
    sin_b: np.ndarray
    order: np.ndarray
    cos_sorted: np.ndarray
    sin_sorted: np.ndarray
    cot_alpha: float
    alone: float
    corrected: bool


@functools.lru_cache(maxsize=64)
def zone_parameters(gains: DVZGains) -> ZoneParameters:
    """The laws' view of ``gains`` (the same object for equal gains)."""
    return ZoneParameters(float(gains.c_xmin), float(gains.K_cx), float(gains.c_ymin), float(gains.K_cy),
                          float(gains.rho), float(gains.K_ay), float(gains.K_I), float(gains.u_min),
                          float(gains.u_max), float(gains.speed_tol), _speed_solver_steps(gains))


def ring_parameters(bearings: Any, min_corner_angle: float = math.pi, max_range: float = math.inf
                    ) -> RingParameters:
    """The laws' view of a belt with ``bearings (K,)`` (evenly spaced over the full circle); the
    same object for equal arguments."""
    return _ring_parameters(tuple(np.asarray(bearings, dtype=float).tolist()), float(min_corner_angle),
                            float(max_range))


@functools.lru_cache(maxsize=64)
def _ring_parameters(bearings_tuple: tuple[float, ...], min_corner_angle: float, max_range: float
                     ) -> RingParameters:
    bearings = np.array(bearings_tuple, dtype=float)
    k = bearings.shape[-1]
    order = np.argsort(np.mod(bearings, 2.0 * math.pi))
    corrected = bool(min_corner_angle < math.pi and k >= 4)
    arrays = (np.cos(bearings), np.sin(bearings), order, np.cos(bearings[order]), np.sin(bearings[order]))
    for a in arrays:
        a.flags.writeable = False
    cos_b, sin_b, order, cos_sorted, sin_sorted = arrays
    return RingParameters(
        n_rays=k, max_range=max_range, cos_b=cos_b, sin_b=sin_b, order=order, cos_sorted=cos_sorted,
        sin_sorted=sin_sorted, cot_alpha=1.0 / math.tan(min_corner_angle) if corrected else 0.0,
        alone=_silhouette_factor(min_corner_angle, 2.0 * math.pi / k) if corrected else 1.0,
        corrected=corrected)


@law
def zone_law(u: Any, r: Any, p: ZoneParameters) -> tuple[Any, ...]:
    """``(c_x, c_y, a_x, a_y, dc_x/du, dc_y/du, da_x/du, da_y/dr)`` of the zone at speed ``u``
    and turn rate ``r`` (see :func:`zone_shape`)."""
    c_x = p.c_xmin + p.K_cx * u * u
    c_y = p.c_ymin + p.K_cy * xp.abs(u)
    dc_x = 2.0 * p.K_cx * u
    dc_y = p.K_cy * xp.where(u > 0.0, 1.0, xp.where(u < 0.0, -1.0, 0.0))
    limit = LATERAL_SHIFT_LIMIT * c_y * xp.sqrt(1.0 - p.rho * p.rho)
    a_y_free = -p.K_ay * r
    a_y = xp.clip(a_y_free, -limit, limit)
    da_y_dr = xp.where(xp.abs(a_y_free) < limit, -p.K_ay, 0.0)
    return c_x, c_y, -p.rho * c_x, a_y, dc_x, dc_y, -p.rho * dc_x, da_y_dr


@law
def boundary_root(cos_b: Any, sin_b: Any, c_x: Any, c_y: Any, a_x: Any, a_y: Any) -> tuple[Any, Any]:
    """``(d_h, R)`` along one ray: the positive root ``d_h`` of ``A d^2 + B d + C = 0`` and
    ``R = sqrt(B^2 - 4 A C) = 2 A d_h + B`` (> 0 while the robot is inside the zone)."""
    cx2 = c_x * c_x
    cy2 = c_y * c_y
    A = cy2 * cos_b * cos_b + cx2 * sin_b * sin_b
    B = 2.0 * (a_x * cy2 * cos_b + a_y * cx2 * sin_b)
    C = a_x * a_x * cy2 + a_y * a_y * cx2 - cx2 * cy2
    root = xp.sqrt(B * B - 4.0 * A * C)
    return (-B + root) / (2.0 * A), root


@law
def boundary_partials(cos_b: Any, sin_b: Any, c_x: Any, c_y: Any, a_x: Any, a_y: Any) -> tuple[Any, ...]:
    """What the partial derivatives of the boundary along one ray are made of.

    For each parameter ``q`` of ``beta, c_x, c_y, a_x, a_y`` the partial is
    ``dd_h/dq = -(A_q d_h^2 + B_q d_h + C_q) / R`` (:func:`boundary_root`).

    Returns
    -------
    tuple
        ``(A_beta, B_beta, A_cx, B_cx, C_cx, A_cy, B_cy, C_cy, B_ax, C_ax, B_ay, C_ay)``
        (``C_beta = A_ax = A_ay = 0``).
    """
    cx2 = c_x * c_x
    cy2 = c_y * c_y
    return (2.0 * (cx2 - cy2) * sin_b * cos_b, 2.0 * (-a_x * cy2 * sin_b + a_y * cx2 * cos_b),
            2.0 * c_x * sin_b * sin_b, 4.0 * a_y * c_x * sin_b, 2.0 * a_y * a_y * c_x - 2.0 * c_x * cy2,
            2.0 * c_y * cos_b * cos_b, 4.0 * a_x * c_y * cos_b, 2.0 * a_x * a_x * c_y - 2.0 * cx2 * c_y,
            2.0 * cy2 * cos_b, 2.0 * a_x * cy2,
            2.0 * cx2 * sin_b, 2.0 * a_y * cx2)


@law
def boundary_derivatives(d: Any, root: Any, cos_b: Any, sin_b: Any, zone: tuple[Any, ...]) -> tuple[Any, Any, Any]:
    """``(dd_h/du, dd_h/dr, -dd_h/dbeta)`` along one ray, given ``(d_h, R)`` of
    :func:`boundary_root`, for ``zone = zone_law(u, r, p)``."""
    c_x, c_y, a_x, a_y, dc_x, dc_y, da_x, da_y_dr = zone
    A_b, B_b, A_cx, B_cx, C_cx, A_cy, B_cy, C_cy, B_ax, C_ax, B_ay, C_ay = boundary_partials(
        cos_b, sin_b, c_x, c_y, a_x, a_y)
    A_u = A_cx * dc_x + A_cy * dc_y
    B_u = B_cx * dc_x + B_cy * dc_y + B_ax * da_x
    C_u = C_cx * dc_x + C_cy * dc_y + C_ax * da_x
    return (-(A_u * d * d + B_u * d + C_u) / root, -(B_ay * d + C_ay) / root * da_y_dr,
            (A_b * d * d + B_b * d) / root)


@law
def _intruded_ray(d: Any, root: Any, d_i: Any, cos_b: Any, sin_b: Any, zone: tuple[Any, ...]) -> tuple[Any, ...]:
    """An intruded ray's terms of ``(I, J_u, J_r, J_theta, n_intruded)``."""
    d_du, d_dr, minus_d_dbeta = boundary_derivatives(d, root, cos_b, sin_b, zone)
    return (d - d_i) / d_i, d_du / d_i, d_dr / d_i, minus_d_dbeta / d_i, 1.0


@law
def _free_ray(d: Any, root: Any, d_i: Any, cos_b: Any, sin_b: Any, zone: tuple[Any, ...]) -> tuple[Any, ...]:
    """A ray outside the zone adds nothing."""
    return 0.0, 0.0, 0.0, 0.0, 0.0


@law
def _hit_ray(d_i: Any, cos_b: Any, sin_b: Any, zone: tuple[Any, ...]) -> tuple[Any, ...]:
    """A ray that hits: its terms if the hit lies inside the zone's boundary."""
    d, root = boundary_root(cos_b, sin_b, zone[0], zone[1], zone[2], zone[3])
    return xp.cond(d_i < d, _intruded_ray, _free_ray, d, root, d_i, cos_b, sin_b, zone)


@law
def _missed_ray(d_i: Any, cos_b: Any, sin_b: Any, zone: tuple[Any, ...]) -> tuple[Any, ...]:
    """A ray that hits nothing (at or beyond the range) never intrudes."""
    return 0.0, 0.0, 0.0, 0.0, 0.0


@law
def intrusion_law(u: Any, r: Any, ranges: Any, zone_p: ZoneParameters, ring: RingParameters
                  ) -> tuple[Any, ...]:
    """``(I, I_l, I_r, J_u, J_r, J_theta, n_intruded)`` of one robot (see :func:`intrusion`)."""
    zone = zone_law(u, r, zone_p)
    total = left = right = j_u = j_r = j_theta = count = 0.0
    for k in range(ring.n_rays):
        reading = ranges[k]
        d_i = xp.maximum(reading, RANGE_FLOOR)
        cos_b = ring.cos_b[k]
        sin_b = ring.sin_b[k]
        ratio, du, dr, dtheta, one = xp.cond(reading < ring.max_range, _hit_ray, _missed_ray, d_i, cos_b, sin_b, zone)
        total = total + ratio
        left = left + xp.where(sin_b > 0.0, ratio, 0.0)
        right = right + xp.where(sin_b < 0.0, ratio, 0.0)
        j_u = j_u + du
        j_r = j_r + dr
        j_theta = j_theta + dtheta
        count = count + one
    w = 2.0 * xp.pi / ring.n_rays
    return w * total, w * left, w * right, w * j_u, w * j_r, w * j_theta, count


@law
def blending(I: Any, K_I: float) -> Any:
    """``f(I) = 1 / (1 + K_I I)``: 1 in free space, decreasing towards 0 as ``I`` grows."""
    return 1.0 / (1.0 + K_I * I)


@law
def speed_law(u_pf: Any, u_oa: Any, r: Any, ranges: Any, zone_p: ZoneParameters, ring: RingParameters) -> Any:
    """The root ``u`` of ``u = clip(u_OA + f(I(u)) u_PF, u_min, u_max)`` (see :func:`solve_speed`
    and :func:`speed_intrusion_law`)."""
    return speed_intrusion_law(u_pf, u_oa, r, ranges, zone_p, ring)[0]


@law
def speed_intrusion_law(u_pf: Any, u_oa: Any, r: Any, ranges: Any, zone_p: ZoneParameters, ring: RingParameters
                        ) -> tuple[Any, tuple[Any, ...]]:
    """The root ``u`` of the implicit speed law and :func:`intrusion_law` of the zone at it.

    Newton steps ``u - g / g'`` (``g' = 1 + K_I f^2 u_PF J_u`` where the speed is not clipped)
    kept inside a bisection bracket that shrinks on the sign of the residual ``g``. A row is done
    when ``|g| <= tol / 2``, its bracket is narrower than ``tol``, or its zone at the starting
    speed is free; done rows keep their speed, so the loop stops early, once every row is done,
    without changing the result.
    """
    u = xp.clip(u_oa + u_pf, zone_p.u_min, zone_p.u_max)
    sense = intrusion_law(u, r, ranges, zone_p, ring)
    done = sense[0] == 0.0
    lo = zone_p.u_min
    hi = zone_p.u_max
    for _ in range(zone_p.max_steps):
        f = blending(sense[0], zone_p.K_I)
        raw = u_oa + f * u_pf
        residual = u - xp.clip(raw, zone_p.u_min, zone_p.u_max)
        done = done | (xp.abs(residual) <= 0.5 * zone_p.speed_tol) | (hi - lo <= zone_p.speed_tol)
        if xp.all(done):
            break
        slope = 1.0 + xp.where((raw > zone_p.u_min) & (raw < zone_p.u_max),
                               zone_p.K_I * f * f * u_pf * sense[3], 0.0)
        hi = xp.where(done | (residual <= 0.0), hi, u)
        lo = xp.where(done | (residual >= 0.0), lo, u)
        newton = u - residual / slope
        u = xp.where(done, u, xp.where((lo < newton) & (newton < hi), newton, 0.5 * (lo + hi)))
        sense = intrusion_law(u, r, ranges, zone_p, ring)
    return u, sense


@law
def segment_distance(px: Any, py: Any, qx: Any, qy: Any) -> Any:
    """Distance from the origin to the segment ``[p, q]``."""
    ex = qx - px
    ey = qy - py
    length2 = ex * ex + ey * ey
    t = xp.clip(-(px * ex + py * ey) / xp.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
    return xp.hypot(px + t * ex, py + t * ey)


@law
def side_distance(px: Any, py: Any, ax: Any, ay: Any, ux: Any, uy: Any) -> Any:
    """Distance from the origin to the side leaving ``p`` along ``a``, up to where it crosses the
    line of the unit ray ``u`` (a half-line if it never does)."""
    step = ux * ay - uy * ax
    t = xp.maximum(-(px * ax + py * ay) / xp.maximum(ax * ax + ay * ay, 1e-300), 0.0)
    end = -(ux * py - uy * px) / xp.where(step != 0.0, step, 1.0)
    t = xp.where((step != 0.0) & (end > 0.0), xp.minimum(t, end), t)
    return xp.hypot(px + t * ax, py + t * ay)


@law
def clipped_distance(sx: Any, sy: Any, ex: Any, ey: Any, ux: Any, uy: Any) -> Any:
    """Distance from the origin to the segment from ``s`` (on one ray) to ``e``, cut where it
    crosses the line of the other, unit ray ``u``."""
    start = ux * sy - uy * sx
    step = ux * (ey - sy) - uy * (ex - sx)
    cut = -start / xp.where(step != 0.0, step, 1.0)
    cut = xp.where((step != 0.0) & (cut > 0.0) & (cut < 1.0), cut, 1.0)
    return segment_distance(sx, sy, sx + cut * (ex - sx), sy + cut * (ey - sy))


@law
def wedge_nearest(p0x: Any, p0y: Any, p1x: Any, p1y: Any, ax: Any, ay: Any, bx: Any, by: Any,
                  cot_alpha: float) -> tuple[Any, Any]:
    """Lower bound on the distance from the robot centre to the boundary hidden between the hits
    ``p0`` (ray ``j``) and ``p1`` (ray ``j + 1``), and the distance to the chord.

    ``a`` and ``b`` are the side directions leaving ``p0`` and ``p1`` into the wedge (the
    neighbouring chords, or the rays themselves towards the centre). The bound is the larger of
    the nearest point of the triangle they form with the chord (clipped to the wedge; the chord
    itself when a side turns away from the centre, 0 when the sides diverge) and the nearest
    point of the lens ``{V in the wedge, in front of the chord, angle p0 V p1 >= alpha}``
    (``cot_alpha = cot(alpha)``).
    """
    cx = p1x - p0x
    cy = p1y - p0y
    length = xp.hypot(cx, cy)
    flip = xp.where(-cy / xp.maximum(length, 1e-300) * p0x + cx / xp.maximum(length, 1e-300) * p0y > 0.0,
                    -1.0, 1.0)  # the normal points to the robot centre
    nx = -cy / xp.maximum(length, 1e-300) * flip
    ny = cx / xp.maximum(length, 1e-300) * flip
    m_chord = segment_distance(p0x, p0y, p1x, p1y)
    # triangle: the sides meet at the apex X = p0 + s a = p1 + t b
    det = ax * by - ay * bx
    safe = xp.where(det != 0.0, det, 1.0)
    s = (cx * by - cy * bx) / safe
    t = (cx * ay - cy * ax) / safe
    xx = p0x + s * ax
    xy = p0y + s * ay
    closes = (det != 0.0) & (s > 0.0) & (t > 0.0) & ((xx - p0x) * nx + (xy - p0y) * ny > 0.0)
    # a side turning away from the centre (not ahead of the chord) keeps a convex boundary behind it
    recedes = (ax * nx + ay * ny <= SIDE_TOL * xp.hypot(ax, ay)) | (bx * nx + by * ny <= SIDE_TOL * xp.hypot(bx, by))
    d0 = xp.hypot(p0x, p0y)
    d1 = xp.hypot(p1x, p1y)
    side_0 = clipped_distance(p0x, p0y, xx, xy, p1x / d1, p1y / d1)
    side_1 = clipped_distance(p1x, p1y, xx, xy, p0x / d0, p0y / d0)
    m_triangle = xp.where(recedes, m_chord,
                          xp.where(closes, xp.minimum(xp.minimum(side_0, side_1), m_chord), 0.0))
    # lens: the arc of inscribed angle alpha through p0, p1, centre k = mid + n (L/2) cot(alpha)
    kx = 0.5 * (p0x + p1x) + nx * 0.5 * length * cot_alpha
    ky = 0.5 * (p0y + p1y) + ny * 0.5 * length * cot_alpha
    radius = 0.5 * length * xp.sqrt(1.0 + cot_alpha * cot_alpha)
    k_norm = xp.hypot(kx, ky)
    qx = kx - radius * kx / xp.maximum(k_norm, 1e-300)
    qy = ky - radius * ky / xp.maximum(k_norm, 1e-300)
    in_wedge = (p0x * qy - p0y * qx >= 0.0) & (qx * p1y - qy * p1x >= 0.0) & (
        (qx - p0x) * nx + (qy - p0y) * ny >= 0.0)
    arc = xp.where(in_wedge, k_norm - radius, xp.inf)
    # each ray enters the disc at its second root 2 (e . k) - d, if that lies between 0 and d
    entry_0 = 2.0 * (p0x * kx + p0y * ky) / xp.maximum(d0, 1e-300) - d0
    entry_1 = 2.0 * (p1x * kx + p1y * ky) / xp.maximum(d1, 1e-300) - d1
    entry_0 = xp.where((entry_0 > 0.0) & (entry_0 < d0), entry_0, d0)
    entry_1 = xp.where((entry_1 > 0.0) & (entry_1 < d1), entry_1, d1)
    m_lens = xp.where(k_norm > radius, xp.minimum(xp.minimum(arc, entry_0), entry_1), 0.0)
    return xp.minimum(xp.maximum(m_triangle, m_lens), m_chord), m_chord


@law
def hit_point(reading: Any, cos_b: Any, sin_b: Any, max_range: float) -> tuple[Any, Any, Any, Any]:
    """``(d, hit, x, y)`` of one ray: the floored reading, whether it hits, the hit point (robot frame)."""
    d = xp.maximum(reading, RANGE_FLOOR)
    return d, reading < max_range, d * cos_b, d * sin_b


@law
def _wedge_closed(d0: Any, x0: Any, y0: Any, d1: Any, x1: Any, y1: Any, ax: Any, ay: Any, bx: Any, by: Any,
                  hit0: Any, cot_alpha: float, alone: float) -> tuple[Any, Any]:
    """Both rays hit: the nearest bound against the chord, for both."""
    nearest, m_chord = wedge_nearest(x0, y0, x1, y1, ax, ay, bx, by, cot_alpha)
    factor = xp.maximum(nearest, RANGE_FLOOR) / xp.maximum(m_chord, RANGE_FLOOR)
    return factor, factor


@law
def _wedge_open(d0: Any, x0: Any, y0: Any, d1: Any, x1: Any, y1: Any, ax: Any, ay: Any, bx: Any, by: Any,
                hit0: Any, cot_alpha: float, alone: float) -> tuple[Any, Any]:
    """One ray hits: the silhouette corner beyond it, behind its side or within the angle bound."""
    open_0 = xp.maximum(side_distance(x0, y0, ax, ay, x1 / d1, y1 / d1) / d0, alone)
    open_1 = xp.maximum(side_distance(x1, y1, bx, by, x0 / d0, y0 / d0) / d1, alone)
    return xp.where(hit0, open_0, 1.0), xp.where(hit0, 1.0, open_1)


@law
def _wedge_hit(d0: Any, x0: Any, y0: Any, d1: Any, x1: Any, y1: Any, ax: Any, ay: Any, bx: Any, by: Any,
               hit0: Any, hit1: Any, cot_alpha: float, alone: float) -> tuple[Any, Any]:
    return xp.cond(hit0 & hit1, _wedge_closed, _wedge_open, d0, x0, y0, d1, x1, y1, ax, ay, bx, by, hit0,
                   cot_alpha, alone)


@law
def _wedge_empty(d0: Any, x0: Any, y0: Any, d1: Any, x1: Any, y1: Any, ax: Any, ay: Any, bx: Any, by: Any,
                 hit0: Any, hit1: Any, cot_alpha: float, alone: float) -> tuple[Any, Any]:
    """Neither ray hits: nothing to lower."""
    return 1.0, 1.0


@law
def wedge_factors(d0: Any, hit0: Any, x0: Any, y0: Any, d1: Any, hit1: Any, x1: Any, y1: Any,
                  hit_before: Any, x_before: Any, y_before: Any, hit_after: Any, x_after: Any, y_after: Any,
                  cot_alpha: float, alone: float) -> tuple[Any, Any]:
    """Factors of the wedge between two neighbouring rays for its first and its second ray (see
    :func:`corner_ranges`), from the :func:`hit_point` values of the two rays and of the rays
    before and after them.

    The sides leaving the hits into the wedge are the neighbouring chords, or the rays themselves
    where the neighbour misses.
    """
    ax = xp.where(hit_before, x0 - x_before, -x0)
    ay = xp.where(hit_before, y0 - y_before, -y0)
    bx = xp.where(hit_after, x1 - x_after, -x1)
    by = xp.where(hit_after, y1 - y_after, -y1)
    return xp.cond(hit0 | hit1, _wedge_hit, _wedge_empty, d0, x0, y0, d1, x1, y1, ax, ay, bx, by, hit0, hit1,
                   cot_alpha, alone)


@law
def corner_reading(reading: Any, d: Any, hit: Any, to_first: Any, to_second_before: Any) -> Any:
    """Corrected reading of a ray (floored ``d``) from the factors of its two wedges."""
    return xp.where(hit, xp.maximum(d * xp.minimum(xp.minimum(to_first, to_second_before), 1.0), RANGE_FLOOR),
                    reading)


@law
def corrected_belt_law(ranges: Any, ring: RingParameters) -> Any:
    """The readings of one robot lowered by the most a corner hidden between two rays could poke
    out (:func:`corner_ranges`): an ``xp.buffer`` of ``ring.n_rays`` values in the sensor's ray
    order (the readings themselves when the ring is not corrected)."""
    k = ring.n_rays
    out = xp.buffer(k, ranges[0])
    for i in range(k):
        out[i] = ranges[i]
    if not ring.corrected:
        return out
    # the hit points of the rays in the order of their bearings (hits as 1.0, misses 0.0)
    d = xp.buffer(k, ranges[0])
    hit = xp.buffer(k, ranges[0])
    px = xp.buffer(k, ranges[0])
    py = xp.buffer(k, ranges[0])
    for j in range(k):
        d_j, hit_j, x_j, y_j = hit_point(ranges[ring.order[j]], ring.cos_sorted[j], ring.sin_sorted[j],
                                         ring.max_range)
        d[j] = d_j
        hit[j] = xp.where(hit_j, 1.0, 0.0)
        px[j] = x_j
        py[j] = y_j
    first = xp.buffer(k, ranges[0])
    second = xp.buffer(k, ranges[0])
    for j in range(k):  # the wedge between the sorted rays j and j + 1
        j1 = (j + 1) % k
        before = (j - 1) % k
        after = (j + 2) % k
        to_first, to_second = wedge_factors(d[j], hit[j] > 0.0, px[j], py[j], d[j1], hit[j1] > 0.0, px[j1], py[j1],
                                            hit[before] > 0.0, px[before], py[before], hit[after] > 0.0, px[after],
                                            py[after], ring.cot_alpha, ring.alone)
        first[j] = to_first
        second[j] = to_second
    for j in range(k):
        out[ring.order[j]] = corner_reading(ranges[ring.order[j]], d[j], hit[j] > 0.0, first[j], second[(j - 1) % k])
    return out


# ---- row drivers: loops over robots (rows) and rays calling the laws, lowered with them. On NumPy
# they receive one "row" of columns: ranges (1, K, n), per-robot values (1, n), outputs (1, ., n).

def _corner_rows(out: Any, ranges: Any, ring: RingParameters) -> Any:
    d = np.empty_like(ranges[0])
    hit = np.empty(ranges[0].shape, dtype=np.bool_)
    x = np.empty_like(ranges[0])
    y = np.empty_like(ranges[0])
    first = np.empty_like(ranges[0])
    second = np.empty_like(ranges[0])
    k = ring.n_rays
    for i in range(ranges.shape[0]):
        row = ranges[i]
        for j in range(k):  # the rays in the order of their bearings
            d_j, hit_j, x_j, y_j = hit_point(row[ring.order[j]], ring.cos_sorted[j], ring.sin_sorted[j],
                                             ring.max_range)
            d[j] = d_j
            hit[j] = hit_j
            x[j] = x_j
            y[j] = y_j
        for j in range(k):  # the wedge between the sorted rays j and j + 1
            j1, before, after = (j + 1) % k, (j - 1) % k, (j + 2) % k
            to_first, to_second = wedge_factors(d[j], hit[j], x[j], y[j], d[j1], hit[j1], x[j1], y[j1], hit[before],
                                                x[before], y[before], hit[after], x[after], y[after],
                                                ring.cot_alpha, ring.alone)
            first[j] = to_first
            second[j] = to_second
        for j in range(k):
            out[i, ring.order[j]] = corner_reading(row[ring.order[j]], d[j], hit[j], first[j], second[(j - 1) % k])
    return out


def _intrusion_rows(out: Any, u: Any, r: Any, ranges: Any, zone_p: ZoneParameters, ring: RingParameters) -> Any:
    for i in range(u.shape[0]):
        I, I_l, I_r, J_u, J_r, J_theta, count = intrusion_law(u[i], r[i], ranges[i], zone_p, ring)
        out[i, 0] = I
        out[i, 1] = I_l
        out[i, 2] = I_r
        out[i, 3] = J_u
        out[i, 4] = J_r
        out[i, 5] = J_theta
        out[i, 6] = count
    return out


def _speed_rows(out: Any, u_pf: Any, u_oa: Any, r: Any, ranges: Any, zone_p: ZoneParameters,
                ring: RingParameters) -> Any:
    for i in range(u_pf.shape[0]):
        out[i] = speed_law(u_pf[i], u_oa[i], r[i], ranges[i], zone_p, ring)
    return out


#: The lowerings of :func:`corner_ranges`, :func:`intrusion`, :func:`solve_speed` and :func:`dvz_law`.
BACKENDS = ("numpy", "scalar", "compiled")


_DRIVERS: dict[tuple[str, str], Any] = {}


def _driver(fn: Any, backend: str) -> Any:
    """The row driver ``fn`` with its laws lowered for ``backend`` (compiled: numba, cached)."""
    key = (fn.__name__, backend)
    hit = _DRIVERS.get(key)
    if hit is not None:
        return hit
    if backend == "numpy":
        driver = fn
    elif backend == "scalar":
        driver = lower(fn, scalar_xp)
    elif backend == "compiled":
        from hybridnav._numba import cache_dir, configure

        configure()  # the cache directory and the compile notice, before numba is imported
        import numba

        cache = cache_dir() != ""  # "": no writable place, compiled in memory

        def compile_law(law_fn: Any) -> Any:
            # cached under a name carrying the digest of all it calls (laws in other modules, the
            # numba namespace): numba's own cache key sees only this module's source
            law_fn.__qualname__ = f"{law_fn.__qualname__}_{code_digest(law_fn)[:16]}"
            return numba.njit(error_model="numpy", cache=cache, inline="always")(law_fn)

        compile_law.lowering_key = "dvz-row"  # type: ignore[attr-defined]  # apart from the loops' lowerings
        driver = lower(fn, numba_xp(), compile=compile_law)
    else:
        raise ValueError(f"backend must be one of {BACKENDS}; got {backend!r}")
    _DRIVERS[key] = driver
    return driver


def _rows(values: Any, backend: str, shape: tuple[int, ...]) -> np.ndarray:
    """``values`` broadcast to ``shape`` (n,) or (n, K), laid out as the row driver reads them."""
    a = np.asarray(values, dtype=float)
    if a.shape != shape:
        a = np.broadcast_to(a, shape)
    if backend == "numpy":
        return a.T[None]  # one row of columns: (1, n) or (1, K, n)
    return np.ascontiguousarray(a)


def _from_rows(out: np.ndarray, backend: str) -> np.ndarray:
    """A row driver's output back to (n,) or (n, m)."""
    return out[0].T if backend == "numpy" else out


def _ranges_and_rows(ranges: Any, *per_robot: Any, backend: str) -> tuple[np.ndarray, ...]:
    ranges = np.asarray(ranges, dtype=float)
    n = ranges.shape[:1]
    return (_rows(ranges, backend, ranges.shape), *(_rows(v, backend, n) for v in per_robot))


def _evaluate(fn: Any, backend: str, *args: Any) -> Any:
    if backend == "compiled":
        return _driver(fn, backend)(*args)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # unused branches of xp.where
        return _driver(fn, backend)(*args)


def ray_bearings(n_rays: int) -> np.ndarray:
    """The belt's bearings ``beta_i = 2 pi i / n_rays`` (rad), shape ``(n_rays,)``."""
    return 2.0 * math.pi * np.arange(n_rays) / n_rays


# ---------------------------------------------------------------------------------------------
# Zone geometry
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ZoneShape:
    """Ellipse parameters of the controlled zone and their speed derivatives (each shape (N,)).

    Attributes
    ----------
    c_x, c_y : ndarray
        Semi-axes along the robot's x (forward) and y (left) axes (m).
    a_x, a_y : ndarray
        Translation: the ellipse centre is at ``(-a_x, -a_y)`` in the robot frame (m).
    dc_x_du, dc_y_du, da_x_du : ndarray
        Derivatives with respect to the forward speed ``u``.
    da_y_dr : ndarray
        Derivative of ``a_y`` with respect to the turn rate ``r``.
    """

    c_x: np.ndarray
    c_y: np.ndarray
    a_x: np.ndarray
    a_y: np.ndarray
    dc_x_du: np.ndarray
    dc_y_du: np.ndarray
    da_x_du: np.ndarray
    da_y_dr: np.ndarray


def zone_shape(u: Any, r: Any, gains: DVZGains) -> ZoneShape:
    """The zone's ellipse for forward speed ``u`` and turn rate ``r`` (each shape (N,)).

    ``c_x = c_xmin + K_cx u^2``, ``c_y = c_ymin + K_cy |u|``, ``a_x = -rho c_x`` and
    ``a_y = -K_ay r``, limited to ``LATERAL_SHIFT_LIMIT`` of the shift that would put the robot on
    the boundary (``|a_y| < c_y sqrt(1 - rho^2)``); its derivative is 0 there.
    """
    u = np.asarray(u, dtype=float)
    r = np.broadcast_to(np.asarray(r, dtype=float), u.shape)
    values = zone_law(u, r, zone_parameters(gains))
    return ZoneShape(*(np.broadcast_to(v, u.shape) for v in values))


def zone_signature(beta: Any, c_x: Any, c_y: Any, a_x: Any, a_y: Any) -> np.ndarray:
    """Polar signature ``d_h(beta)``: distance from the robot centre to the zone boundary.

    The positive root of ``A d^2 + B d + C = 0`` (docs/seed003.md §4.2); all arguments broadcast, e.g.
    ``beta (K,)`` with parameters ``(N, 1)`` gives ``(N, K)``.
    """
    beta = np.asarray(beta, dtype=float)
    return boundary_root(np.cos(beta), np.sin(beta), *(np.asarray(v, dtype=float) for v in (c_x, c_y, a_x, a_y)))[0]


def zone_signature_partials(beta: Any, c_x: Any, c_y: Any, a_x: Any, a_y: Any) -> dict[str, np.ndarray]:
    """``d_h`` and its analytic partial derivatives (broadcast shapes as :func:`zone_signature`).

    ``dd_h/dq = -(A_q d_h^2 + B_q d_h + C_q) / (2 A d_h + B)`` for ``q`` in ``beta, c_x, c_y,
    a_x, a_y`` (:func:`boundary_partials`), where ``2 A d_h + B = sqrt(B^2 - 4 A C) > 0`` while the
    robot is inside.

    Returns
    -------
    dict with keys ``d_h``, ``beta``, ``c_x``, ``c_y``, ``a_x``, ``a_y``
    """
    beta = np.asarray(beta, dtype=float)
    cos_b, sin_b = np.cos(beta), np.sin(beta)
    params = tuple(np.asarray(v, dtype=float) for v in (c_x, c_y, a_x, a_y))
    d, root = boundary_root(cos_b, sin_b, *params)
    A_b, B_b, A_cx, B_cx, C_cx, A_cy, B_cy, C_cy, B_ax, C_ax, B_ay, C_ay = boundary_partials(cos_b, sin_b, *params)
    return {
        "d_h": d,
        "beta": -(A_b * d * d + B_b * d) / root,
        "c_x": -(A_cx * d * d + B_cx * d + C_cx) / root,
        "c_y": -(A_cy * d * d + B_cy * d + C_cy) / root,
        "a_x": -(B_ax * d + C_ax) / root,
        "a_y": -(B_ay * d + C_ay) / root,
    }


@dataclass(frozen=True, slots=True)
class ZoneSignature:
    """The zone boundary along each ray and its derivatives (each shape (N, K)).

    Attributes
    ----------
    d_h : ndarray
        Boundary distance ``d_h(beta_i)`` (m).
    d_du, d_dr, d_dbeta : ndarray
        ``dd_h/du`` (through the zone law), ``dd_h/dr`` and ``dd_h/dbeta``.
    """

    d_h: np.ndarray
    d_du: np.ndarray
    d_dr: np.ndarray
    d_dbeta: np.ndarray


def zone_boundary(u: Any, r: Any, bearings: Any, gains: DVZGains) -> ZoneSignature:
    """Zone boundary along ``bearings (K,)`` for speeds ``u (N,)`` and turn rates ``r (N,)``."""
    shape = zone_shape(u, r, gains)
    zone = tuple(np.asarray(getattr(shape, f.name))[..., None] for f in fields(ZoneShape))
    bearings = np.asarray(bearings, dtype=float)
    cos_b, sin_b = np.cos(bearings), np.sin(bearings)
    d, root = boundary_root(cos_b, sin_b, *zone[:4])
    d_du, d_dr, minus_d_dbeta = boundary_derivatives(d, root, cos_b, sin_b, zone)
    return ZoneSignature(d_h=d, d_du=d_du, d_dr=d_dr, d_dbeta=-minus_d_dbeta)


def _silhouette_factor(min_corner_angle: float, spacing: float) -> float:
    """Smallest ``rho / d`` for a corner at ``rho`` hidden between a hit at ``d`` and a miss.

    With the corner ``delta`` (``0 < delta < spacing``) past the hit ray, the edge towards the
    missed ray turns at most ``spacing - delta`` off the corner's bearing, so the edge through
    the hit meets that bearing at ``gamma >= alpha - spacing + delta`` and
    ``d / rho = sin(gamma) / sin(gamma - delta) <= sin(alpha - spacing + delta) / sin(alpha - spacing)``.
    """
    low = min_corner_angle - spacing
    if low <= 0.0:
        return 0.0
    worst = 1.0 if low <= 0.5 * math.pi <= min_corner_angle else max(math.sin(low), math.sin(min_corner_angle))
    return min(math.sin(low) / worst, 1.0)


def corner_ranges(ranges: Any, bearings: Any, min_corner_angle: float, *, max_range: float = math.inf,
                  backend: str = "numpy") -> np.ndarray:
    """Ranges lowered by the most an obstacle can poke out between two rays (docs/seed003.md C14).

    A thin ray misses a convex corner that sits between it and its neighbour: the boundary
    between two hits ``P_j``, ``P_{j+1}`` may come closer than either reading. For every pair of
    neighbouring rays that both hit, the boundary between the hits lies (in the wedge between
    the rays, in front of the chord ``[P_j, P_{j+1}]``)

    - inside the triangle formed by the chord and the extensions of the neighbouring chords
      ``P_{j-1} P_j`` and ``P_{j+2} P_{j+1}`` (a convex boundary lies inside it; for a polygon
      whose edges carry two hits each, the apex *is* the vertex); where a neighbour does not
      hit, the ray itself is the side;
    - inside the lens of points that see the chord under an angle of at least
      ``min_corner_angle``: a boundary turning by at most ``pi - min_corner_angle`` between the
      hits (one vertex no sharper than that) cannot leave it.

    The larger of the two nearest distances, ``m``, against the distance ``m_c`` to the chord
    gives the wedge's factor ``q = m / m_c`` in ``(0, 1]`` (:func:`wedge_factors`): 1 along a
    straight wall, ``1 - O(spacing^2)`` along a circle, the vertex's own distance for a polygon
    corner. Each hit is multiplied by the smaller factor of its two wedges
    (:func:`corner_reading`), so it only comes closer by the bulge a hidden corner could add to
    what the chord already shows; misses are kept. ``min_corner_angle = pi`` (or fewer than 4
    rays) returns the ranges unchanged.

    Parameters
    ----------
    ranges : array_like of shape (N, K)
        Readings from the robot centre along ``bearings``.
    bearings : array_like of shape (K,)
        Evenly spaced bearings over the full circle (rad), in any order.
    min_corner_angle : float
        Smallest vertex angle (rad) of the obstacles, in ``(2 pi / K, pi]``.
    max_range : float, default inf
        Readings at or beyond it are misses.
    backend : {"numpy", "scalar", "compiled"}, default "numpy"
        The lowering of the laws: NumPy columns, Python floats row by row, or numba.

    Returns
    -------
    ndarray of shape (N, K)
        Corrected readings, each ``<=`` the reading (misses unchanged).
    """
    return _corner_ranges(ranges, ring_parameters(bearings, min_corner_angle, max_range), backend)


def _corner_ranges(ranges: Any, ring: RingParameters, backend: str) -> np.ndarray:
    ranges = np.asarray(ranges, dtype=float)
    if not ring.corrected:
        return ranges
    flat = ranges.reshape(-1, ranges.shape[-1])
    (rows,) = _ranges_and_rows(flat, backend=backend)
    out = _evaluate(_corner_rows, backend, np.empty_like(rows), rows, ring)
    return _from_rows(out, backend).reshape(ranges.shape)


#: The keys of :func:`intrusion`, in the order of :func:`intrusion_law`.
INTRUSION_KEYS = ("I", "I_l", "I_r", "J_u", "J_r", "J_theta", "n_intruded")


def intrusion(u: Any, r: Any, ranges: Any, bearings: Any, gains: DVZGains, *, max_range: float = math.inf,
              backend: str = "numpy") -> dict[str, np.ndarray]:
    """Intrusion ratio and its sensitivities (docs/seed003.md §4.4 [C]) for the zone at speed ``u``.

    ``I = (2 pi / K) sum_i max(d_h - d_i, 0) / d_i`` over the rays whose (floored) reading
    ``d_i`` lies inside the zone boundary ``d_h`` (:func:`zone_boundary`), and ``J_q`` the sums
    of ``(dd_h/dq) / d_i`` over the same rays.

    Parameters
    ----------
    u, r : array_like of shape (N,)
        Speeds and turn rates shaping the zone.
    ranges : array_like of shape (N, K)
        Ranges ``d_I`` along ``bearings``, from the robot centre (m).
    bearings : array_like of shape (K,)
        Ray bearings (rad), counter-clockwise from the robot's heading; the rays are taken as
        evenly spaced (weight ``2 pi / K`` each).
    gains : DVZGains
    max_range : float, default inf
        Readings at or beyond it are "no hit" and never intrude.
    backend : {"numpy", "scalar", "compiled"}, default "numpy"

    Returns
    -------
    dict of str to ndarray of shape (N,)
        ``I`` (>= 0, 0 exactly when the zone is free), ``I_l``, ``I_r`` (rays with
        ``sin beta > 0`` / ``< 0``), ``J_u = dI/du``, ``J_r = dI/dr``, ``J_theta`` (``dI/d theta``
        for a static scene without the silhouette-edge jump terms; > 0 for an obstacle on the
        left), and ``n_intruded`` (number of intruded rays).
    """
    return _intrusion(u, r, ranges, zone_parameters(gains), ring_parameters(bearings, max_range=max_range),
                      backend)


def _intrusion(u: Any, r: Any, ranges: Any, zone_p: ZoneParameters, ring: RingParameters, backend: str
               ) -> dict[str, np.ndarray]:
    rows, u_rows, r_rows = _ranges_and_rows(ranges, u, r, backend=backend)
    out_shape = (1, len(INTRUSION_KEYS), rows.shape[-1]) if backend == "numpy" else (rows.shape[0], len(INTRUSION_KEYS))
    out = _from_rows(_evaluate(_intrusion_rows, backend, np.empty(out_shape), u_rows, r_rows, rows, zone_p, ring),
                     backend)
    result = {key: out[:, k] for k, key in enumerate(INTRUSION_KEYS)}
    result["n_intruded"] = result["n_intruded"].astype(np.int64)
    return result


@law
def desired_intrusion_law(heading_error: Any, J_theta: Any, g: Any) -> Any:
    """``I_d`` of :func:`desired_intrusion` (``g``: :data:`DVZParams`)."""
    base = g.K_d * xp.tanh(g.sigma_d * heading_error)
    side = xp.where(J_theta > 0.0, 1.0, xp.where(J_theta < 0.0, -1.0, 0.0))
    return xp.where(g.literal_Id > 0.0, base, -base * side)


def desired_intrusion(heading_error: Any, J_theta: Any, gains: DVZGains) -> np.ndarray:
    """Desired intrusion ``I_d`` (docs/seed003.md §4.6; :func:`desired_intrusion_law`).

    Reference rule [D]: ``I_d = -K_d tanh(sigma_d (psi - delta)) sign(J_theta)``, positive only
    when path following turns towards the obstacle. With ``gains.literal_Id`` the printed
    ``K_d tanh(sigma_d (psi - delta))``.
    """
    return desired_intrusion_law(np.asarray(heading_error, dtype=float), np.asarray(J_theta, dtype=float),
                                 dvz_params(gains))


# ---------------------------------------------------------------------------------------------
# Implicit speed law
# ---------------------------------------------------------------------------------------------


def _speed_solver_steps(gains: DVZGains) -> int:
    return 2 * math.ceil(math.log2((gains.u_max - gains.u_min) / gains.speed_tol)) + 2


def solve_speed(u_pf: Any, u_oa: Any, ranges: Any, bearings: Any, gains: DVZGains, *,
                turn_rate: Any = 0.0, max_range: float = math.inf, backend: str = "numpy") -> np.ndarray:
    """Solve the implicit speed law ``u = clip(u_OA + f(I(u)) u_PF, u_min, u_max)`` (docs/seed003.md §4.7).

    The zone, hence ``I``, depends on ``u``; evaluating it with a past ``u`` makes ``u`` and
    ``I`` flip every step. ``g(u) = u - clip(u_OA + f(I(u)) u_PF)`` is <= 0 at ``u_min`` and
    >= 0 at ``u_max``, and increasing when the zone grows with ``u`` (``J_u >= 0``,
    ``u_PF >= 0``), so it has a single root. It is found by Newton steps
    (``g' = 1 + K_I f^2 u_PF J_u``) kept inside a shrinking bisection bracket
    (:func:`speed_law`). Where the zone at the free-space speed ``clip(u_OA + u_PF)`` is not
    intruded, that speed is the root exactly.

    Parameters
    ----------
    u_pf, u_oa : array_like of shape (N,)
        Controller states.
    ranges : array_like of shape (N, K)
        Range readings along ``bearings``.
    bearings : array_like of shape (K,)
    gains : DVZGains
    turn_rate : array_like of shape (N,) or float, default 0
        Turn rate shaping the zone's lateral shift (only with ``K_ay > 0``).
    max_range : float, default inf
        Readings at or beyond it never intrude.
    backend : {"numpy", "scalar", "compiled"}, default "numpy"

    Returns
    -------
    u : ndarray of shape (N,)
        The root, within ``gains.speed_tol``.
    """
    return _solve_speed(u_pf, u_oa, turn_rate, ranges, zone_parameters(gains),
                        ring_parameters(bearings, max_range=max_range), backend)


def _solve_speed(u_pf: Any, u_oa: Any, turn_rate: Any, ranges: Any, zone_p: ZoneParameters, ring: RingParameters,
                 backend: str) -> np.ndarray:
    rows, pf_rows, oa_rows, r_rows = _ranges_and_rows(ranges, u_pf, u_oa, turn_rate, backend=backend)
    out = _evaluate(_speed_rows, backend, np.empty_like(pf_rows), pf_rows, oa_rows, r_rows, rows, zone_p, ring)
    return _from_rows(out, backend)


# ---------------------------------------------------------------------------------------------
# Combined law
# ---------------------------------------------------------------------------------------------


@law
def held_at_bounds(rate: Any, state: Any, lower: Any, upper: Any) -> Any:
    """Anti-windup: no integration past a bound."""
    return xp.where(((state >= upper) & (rate > 0.0)) | ((state <= lower) & (rate < 0.0)), 0.0, rate)


#: The values :func:`combined_law` returns, in order (the keys of :func:`dvz_law`).
LAW_KEYS = ("u", "r", "s_dot", "u_pf_dot", "u_oa_dot", "u_corner_dot", "corner_enter", "corner_exit", "I", "I_l",
            "I_r", "J_u", "J_theta", "I_d", "f", "V1", "s1", "y1", "psi", "delta", "r_pf", "r_oa", "u_dot",
            "speed_saturated")


@law
def combined_law(fr: tuple[Any, ...], u: Any, sense: tuple[Any, ...], u_pf: Any, u_oa: Any, u_corner: Any,
                 corner: Any, measured: Any, g: Any, pf: Any) -> tuple[Any, ...]:
    """The combined law of :func:`dvz_law` once the zone is sensed.

    Parameters
    ----------
    fr : tuple
        The Frenet errors (:func:`~hybridnav.controllers.path_following.frenet_law`).
    u : float or array
        The speed shaping the zone and ``delta``: the implicit root, the corner speed, or the
        measured speed.
    sense : tuple
        :func:`intrusion_law` at ``u``.
    u_pf, u_oa, u_corner : float or array
        The speed states, clipped to their bounds.
    corner : bool or array
        The mode is ``corner``.
    measured : float
        1.0 when ``u`` is a measured speed (the speed output is then the command
        ``clip(u_OA + f u_PF)``, ``u_corner`` in corner mode), else 0.0.
    g, pf : DVZParams, PathFollowingParams

    Returns
    -------
    tuple
        The values named by :data:`LAW_KEYS`.
    """
    I, I_l, I_r, J_u, _, J_theta, _ = sense
    f = blending(I, g.K_I)
    raw_speed = u_oa + f * u_pf
    speed_saturated = (raw_speed <= g.u_min) | (raw_speed >= g.u_max)
    u_command = xp.where(measured > 0.0, xp.where(corner, u_corner, xp.clip(raw_speed, g.u_min, g.u_max)), u)
    delta, _ = approach_law(fr[1], u, pf)
    error = fr[2] - delta
    I_d = desired_intrusion_law(error, J_theta, g)
    u_pf_dot = held_at_bounds(g.K_uPF * (g.u_d - u), u_pf, 0.0, g.u_max)
    u_oa_rate = xp.where(I > 0.0, -g.K_uOA * J_u * (I - xp.maximum(I_d, 0.0)), -g.K_uOA_release * u_oa)
    u_oa_dot = held_at_bounds(u_oa_rate, u_oa, -g.u_max, 0.0)
    u_corner_dot = -g.K_uCORNER * (u_corner - g.u_min)
    u_dot = xp.where(corner, u_corner_dot, xp.where(speed_saturated, 0.0, u_oa_dot + f * u_pf_dot))
    s_dot, _, _, _, delta_dot, _, _, _, r_pf = kinematic_law(fr, u, u_dot, pf)
    r_oa = -g.K_rOA * (I - I_d) * J_theta
    r_oa = xp.where(g.oa_feedforward > 0.0, r_oa + (1.0 - f) * (fr[3] * s_dot + delta_dot), r_oa)
    r_nominal = xp.clip(r_oa + f * r_pf, -g.r_max, g.r_max)
    r_corner = g.r_c * xp.where(error >= 0.0, 1.0, -1.0)
    return (u_command, xp.where(corner, r_corner, r_nominal), s_dot, xp.where(corner, 0.0, u_pf_dot),
            xp.where(corner, 0.0, u_oa_dot), xp.where(corner, u_corner_dot, 0.0),
            (I_l > g.corner_eps) & (I_r > g.corner_eps), (I_l <= g.corner_exit_eps) | (I_r <= g.corner_exit_eps),
            I, I_l, I_r, J_u, J_theta, I_d, f, v1_law(fr[0], fr[1], fr[2], delta, g.gamma), fr[0], fr[1], fr[2],
            delta, r_pf, r_oa, u_dot, speed_saturated)


def dvz_law(x: Any, y: Any, theta: Any, s: Any, u_pf: Any, u_oa: Any, u_corner: Any, corner: Any,
            ranges: Any, path: Path, gains: DVZGains, *, bearings: Any = None,
            max_range: float = math.inf, speed: Any = None, turn_rate: Any = None,
            backend: str = "compiled") -> dict[str, np.ndarray]:
    """The combined path-following / DVZ law, nominal (§4.7) or corner (§4.8), for N robots.

    The law reads ``d_I = corner_ranges(ranges, bearings, gains.min_corner_angle)``: every
    intrusion, sensitivity and guard below uses those readings.

    Nominal mode::

        u     solves u = clip(u_OA + f(I(u)) u_PF, u_min, u_max)
        s'    = u cos(psi) + k_s s1                       (held at the ends of a finite path)
        u_PF' = u_d' - K_uPF (u - u_d)                     held inside [0, u_max]
        u_OA' = -K_uOA J_u (I - max(I_d, 0))  if I > 0,  -K_uOA_release u_OA  if I = 0,
                                                           held inside [-u_max, 0]
        r_PF  = delta' - K_rPF (psi - delta) + c_c s' [- gamma y1 u (sin psi - sin delta)/(psi - delta)]
        r_OA  = -K_rOA (I - I_d) J_theta [+ (1 - f)(c_c s' + delta')]
        r     = clip(r_OA + f r_PF, -r_max, r_max)

    where ``delta'`` uses the speed rate ``u' = u_OA' + f u_PF'`` (0 while the speed is
    saturated; the rate of ``f`` is neglected). Corner mode: ``r = r_c sign(psi - delta)``
    (``sign(0) = +1``), ``u = u_corner``, ``u_corner' = -K_uCORNER (u_corner - u_min)``, ``u_PF``
    and ``u_OA`` frozen, ``s`` as above. The zone and the guards use the mode's own speed.

    Parameters
    ----------
    x, y, theta : array_like of shape (N,)
        Robot pose (scalars broadcast to the N of ``ranges``).
    s, u_pf, u_oa, u_corner : array_like of shape (N,)
        Controller states (:data:`DVZ_STATE_NAMES`); ``u_pf``, ``u_oa`` and ``u_corner`` are
        read clipped to their bounds.
    corner : array_like of shape (N,) of bool
        Current mode: True for ``corner``, False for ``nominal``.
    ranges : array_like of shape (N, K)
        Range readings ``d_I`` from the robot centre along ``bearings``.
    path : Path
    gains : DVZGains
    bearings : array_like of shape (K,), optional
        Ray bearings; default ``2 pi i / K``.
    max_range : float, default inf
        Sensor range; readings at or beyond it never intrude.
    speed : array_like of shape (N,), optional
        Measured forward speed (dynamic robot). The zone and ``delta`` then use it instead of
        the implicit root, and ``u`` is the speed *command* ``clip(u_OA + f u_PF)``
        (``u_corner`` in corner mode) for the robot's velocity loop.
    turn_rate : array_like of shape (N,), optional
        Turn rate shaping the zone's lateral shift ``a_y = -K_ay r`` (default 0; only matters
        with ``K_ay > 0``): the measured turn rate of a dynamic robot.
    backend : {"compiled", "numpy", "scalar"}, default "compiled"
        The lowering of the laws of the corner ranges, the speed solve and the intrusion
        (:data:`BACKENDS`): numba (the hot path), the NumPy reference, or Python floats.

    Returns
    -------
    dict of str to ndarray of shape (N,)
        Inputs ``u``, ``r``; state derivatives ``s_dot``, ``u_pf_dot``, ``u_oa_dot``,
        ``u_corner_dot``; guards ``corner_enter`` (``I_l > corner_eps`` and
        ``I_r > corner_eps``) for nominal -> corner and ``corner_exit`` (``I_l <=
        corner_exit_eps`` or ``I_r <= corner_exit_eps``) for corner -> nominal; diagnostics
        ``I``, ``I_l``, ``I_r``, ``J_u``, ``J_theta``, ``I_d``, ``f``, ``V1``, ``s1``, ``y1``,
        ``psi``, ``delta``, ``r_pf``, ``r_oa``, ``u_dot`` (the speed rate used in ``delta'``),
        ``speed_saturated``.
    """
    pf = gains.path_following()
    ranges = np.asarray(ranges, dtype=float)
    shape = ranges.shape[:-1]
    x, y, theta, s, u_pf, u_oa, u_corner = (np.broadcast_to(np.asarray(v, dtype=float), shape)
                                            for v in (x, y, theta, s, u_pf, u_oa, u_corner))
    fs = frenet_state(x, y, theta, s, path)
    u_pf = np.clip(u_pf, 0.0, gains.u_max)
    u_oa = np.clip(u_oa, -gains.u_max, 0.0)
    u_corner = np.clip(u_corner, gains.u_min, gains.u_max)
    corner = np.broadcast_to(np.asarray(corner, dtype=bool), shape)
    bearings = ray_bearings(ranges.shape[-1]) if bearings is None else np.asarray(bearings, dtype=float)
    ring = ring_parameters(bearings, gains.min_corner_angle, max_range)
    zone_p = zone_parameters(gains)
    ranges = _corner_ranges(ranges, ring, backend)
    zone_rate = np.broadcast_to(np.asarray(0.0 if turn_rate is None else turn_rate, dtype=float), shape)

    # --- speed: measured (dynamic robot), the corner state, or the implicit nominal root
    if speed is not None:
        u = np.broadcast_to(np.asarray(speed, dtype=float), shape)
    else:
        u = np.where(corner, u_corner, _solve_speed(u_pf, u_oa, zone_rate, ranges, zone_p, ring, backend))
    sense = _intrusion(u, zone_rate, ranges, zone_p, ring, backend)
    pf_params = path_following_params(pf)
    values = combined_law(fs.errors, u, tuple(sense[key] for key in INTRUSION_KEYS), u_pf, u_oa, u_corner, corner,
                          0.0 if speed is None else 1.0, dvz_params(gains), pf_params)
    return {key: value if np.shape(value) == shape else np.full(shape, value) for key, value in zip(LAW_KEYS, values)}


def dvz_initial_state(x: Any, y: Any, path: Path, gains: DVZGains, *, u0: Any = None
                      ) -> dict[str, np.ndarray]:
    """Initial controller states: the target at the robot's projection, cruising at ``u0``.

    Parameters
    ----------
    x, y : array_like of shape (N,)
        Initial positions.
    path : Path
    gains : DVZGains
    u0 : array_like of shape (N,), optional
        Initial speed (default ``gains.u_d``); ``u_PF`` starts there so that the free-space
        speed is ``u0`` from the start.

    Returns
    -------
    dict with keys :data:`DVZ_STATE_NAMES`, each ndarray of shape (N,)
    """
    points = np.stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)], axis=-1)
    s = path.clamp(path.project(points))
    speed = np.broadcast_to(np.asarray(gains.u_d if u0 is None else u0, dtype=float), s.shape)
    return {
        "s": s,
        "u_pf": np.clip(speed, 0.0, gains.u_max),
        "u_oa": np.zeros(s.shape),
        "u_corner": np.clip(speed, gains.u_min, gains.u_max),
    }


@law
def corner_exit_law(u: Any, I: Any, u_pf: Any, g: Any) -> Any:
    """``u_OA := clip(u - f(I) u_PF, -u_max, 0)`` (:func:`corner_exit_u_oa`; ``g``: :data:`DVZParams`)."""
    return xp.clip(u - blending(I, g.K_I) * u_pf, -g.u_max, 0.0)


def corner_exit_u_oa(u: Any, I: Any, u_pf: Any, gains: DVZGains) -> np.ndarray:
    """Reset of ``u_OA`` when leaving the corner mode: ``u_OA := u - f(I) u_PF`` (docs/seed003.md §4.8 [D]).

    With ``u = u_corner`` and ``I`` evaluated at that speed, the nominal implicit speed then
    starts at ``u`` (continuous), unless the reset is clipped to ``[-u_max, 0]``.
    """
    u, I, u_pf = (np.asarray(v, dtype=float) for v in (u, I, u_pf))
    return corner_exit_law(u, I, u_pf, dvz_params(gains))
