"""Deformable Virtual Zone obstacle avoidance combined with path following (SPEC §003.4).

The controlled zone is an ellipse in the robot frame whose size follows the speed (§4.2):
``c_x = c_xmin + K_cx u^2``, ``c_y = c_ymin + K_cy |u|``, centre ``(-a_x, -a_y)`` with
``a_x = -rho c_x`` (zone ahead) and ``a_y = -K_ay r``. Range readings ``d_I`` (N, K) along the
bearings ``beta_i = 2 pi i / K`` (from the robot centre) that fall inside the zone give the
intrusion ratio ``I = (2 pi / K) sum_i max(d_h - d_I, 0) / d_I`` and its sensitivities
``J_u = dI/du`` and ``J_theta = dI/d theta`` (§4.4). The combined kinematic law (§4.7)

    r = r_OA + f(I) r_PF,      u = u_OA + f(I) u_PF,      f(I) = 1/(1 + K_I I)

blends path following (the virtual-target law of :mod:`.path_following`) with avoidance;
``u_PF`` and ``u_OA`` are integrated controller states. Because the zone depends on ``u``, the
speed equation is implicit; :func:`solve_speed` solves it exactly (bisection) at every
evaluation. When both sides are intruded (corner, §4.8) the law turns at ``r_c`` and brakes to
``u_min``. All functions are pure and batched over robots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numba import njit

from hybridnav.controllers.path_following import (
    PathFollowingGains,
    _kinematic_terms,
    approach_angle,
    frenet_state,
    lyapunov_v1,
)
from hybridnav.errors import ScenarioError
from hybridnav.paths import Path

__all__ = [
    "DVZ_STATE_NAMES",
    "DVZGains",
    "ZoneShape",
    "ZoneSignature",
    "blending",
    "corner_exit_u_oa",
    "desired_intrusion",
    "dvz_initial_state",
    "dvz_law",
    "intrusion",
    "intrusion_compiled",
    "ray_bearings",
    "solve_speed",
    "solve_speed_compiled",
    "zone_boundary",
    "zone_shape",
    "zone_signature",
    "zone_signature_partials",
]

#: Controller-state columns of the combined law, in order.
DVZ_STATE_NAMES = ("s", "u_pf", "u_oa", "u_corner")

#: Readings closer than this (m) count as this range, so ``I`` stays finite (it is a barrier).
RANGE_FLOOR = 1e-6
#: The lateral shift ``|a_y|`` never exceeds this fraction of the largest that keeps the robot
#: inside the zone.
LATERAL_SHIFT_LIMIT = 0.9


@dataclass(frozen=True, slots=True)
class DVZGains:
    """Every constant of the combined path-following / DVZ law (SPEC §003.5 reference set [D]).

    Defaults are the reference set's robust variant (``K_I = 3``, ``K_rOA = 1``,
    ``K_uOA = 0.25``, which passed every scene of the reference gain sweep) and the §4.2 zone
    (``c_x = 1 + u^2``, ``rho = 0.5``) with a width that grows slightly with the speed
    (``c_y = 0.6 + 0.1 |u|`` instead of a constant 0.6 m): then the zone grows in every
    direction with ``u``, so ``J_u >= 0`` and the implicit speed equation has a single root.
    Three defaults go beyond SPEC (docs/seed003.md): that width law, the release
    ``K_uOA_release`` of ``u_OA`` in free space, and the corner hysteresis
    (``corner_eps = 0.1`` to enter, ``corner_exit_eps = 1e-3`` to leave). Setting
    ``K_cy = 0``, ``K_uOA_release = 0`` and ``corner_eps = 1e-3`` gives the SPEC's law.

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

    ``a_y = -K_ay r`` is limited to ``LATERAL_SHIFT_LIMIT`` of the shift that would put the
    robot on the boundary (``|a_y| < c_y sqrt(1 - rho^2)``); its derivative is 0 there.
    """
    u = np.asarray(u, dtype=float)
    r = np.broadcast_to(np.asarray(r, dtype=float), u.shape)
    c_x = gains.c_xmin + gains.K_cx * u * u
    c_y = gains.c_ymin + gains.K_cy * np.abs(u)
    dc_x_du = 2.0 * gains.K_cx * u
    a_y_free = -gains.K_ay * r
    a_y_limit = LATERAL_SHIFT_LIMIT * c_y * math.sqrt(1.0 - gains.rho**2)
    a_y = np.clip(a_y_free, -a_y_limit, a_y_limit)
    return ZoneShape(
        c_x=c_x,
        c_y=c_y,
        a_x=-gains.rho * c_x,
        a_y=a_y,
        dc_x_du=dc_x_du,
        dc_y_du=gains.K_cy * np.sign(u),
        da_x_du=-gains.rho * dc_x_du,
        da_y_dr=np.where(np.abs(a_y_free) < a_y_limit, -gains.K_ay, 0.0),
    )


def _quadratic(beta: np.ndarray, c_x: np.ndarray, c_y: np.ndarray, a_x: np.ndarray, a_y: np.ndarray
               ) -> tuple[np.ndarray, ...]:
    cos_b, sin_b = np.cos(beta), np.sin(beta)
    cx2, cy2 = c_x * c_x, c_y * c_y
    A = cy2 * cos_b**2 + cx2 * sin_b**2
    B = 2.0 * (a_x * cy2 * cos_b + a_y * cx2 * sin_b)
    C = a_x**2 * cy2 + a_y**2 * cx2 - cx2 * cy2
    root = np.sqrt(B * B - 4.0 * A * C)
    return cos_b, sin_b, A, B, C, root, (-B + root) / (2.0 * A)


def zone_signature(beta: Any, c_x: Any, c_y: Any, a_x: Any, a_y: Any) -> np.ndarray:
    """Polar signature ``d_h(beta)``: distance from the robot centre to the zone boundary.

    The positive root of ``A d^2 + B d + C = 0`` (SPEC §4.2); all arguments broadcast, e.g.
    ``beta (K,)`` with parameters ``(N, 1)`` gives ``(N, K)``.
    """
    args = (np.asarray(v, dtype=float) for v in (beta, c_x, c_y, a_x, a_y))
    return _quadratic(*args)[-1]


def zone_signature_partials(beta: Any, c_x: Any, c_y: Any, a_x: Any, a_y: Any) -> dict[str, np.ndarray]:
    """``d_h`` and its analytic partial derivatives (broadcast shapes as :func:`zone_signature`).

    ``dd_h/dp = -(A_p d_h^2 + B_p d_h + C_p) / (2 A d_h + B)`` for ``p`` in ``beta, c_x, c_y,
    a_x, a_y``, where ``2 A d_h + B = sqrt(B^2 - 4 A C) > 0`` while the robot is inside.

    Returns
    -------
    dict with keys ``d_h``, ``beta``, ``c_x``, ``c_y``, ``a_x``, ``a_y``
    """
    beta, c_x, c_y, a_x, a_y = (np.asarray(v, dtype=float) for v in (beta, c_x, c_y, a_x, a_y))
    cos_b, sin_b, _, _, _, root, d = _quadratic(beta, c_x, c_y, a_x, a_y)
    d2 = d * d

    def partial(A_p: Any, B_p: Any, C_p: Any) -> np.ndarray:
        return -(A_p * d2 + B_p * d + C_p) / root

    return {
        "d_h": d,
        "beta": partial(2.0 * (c_x**2 - c_y**2) * sin_b * cos_b,
                        2.0 * (-a_x * c_y**2 * sin_b + a_y * c_x**2 * cos_b), 0.0),
        "c_x": partial(2.0 * c_x * sin_b**2, 4.0 * a_y * c_x * sin_b,
                       2.0 * a_y**2 * c_x - 2.0 * c_x * c_y**2),
        "c_y": partial(2.0 * c_y * cos_b**2, 4.0 * a_x * c_y * cos_b,
                       2.0 * a_x**2 * c_y - 2.0 * c_x**2 * c_y),
        "a_x": partial(0.0, 2.0 * c_y**2 * cos_b, 2.0 * a_x * c_y**2),
        "a_y": partial(0.0, 2.0 * c_x**2 * sin_b, 2.0 * a_y * c_x**2),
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
    col = (lambda v: v[..., None])
    partials = zone_signature_partials(np.asarray(bearings, dtype=float), col(shape.c_x),
                                       col(shape.c_y), col(shape.a_x), col(shape.a_y))
    d_du = (partials["c_x"] * col(shape.dc_x_du) + partials["c_y"] * col(shape.dc_y_du)
            + partials["a_x"] * col(shape.da_x_du))
    return ZoneSignature(d_h=partials["d_h"], d_du=d_du, d_dr=partials["a_y"] * col(shape.da_y_dr),
                         d_dbeta=partials["beta"])


def ray_bearings(n_rays: int) -> np.ndarray:
    """The belt's bearings ``beta_i = 2 pi i / n_rays`` (rad), shape ``(n_rays,)``."""
    return 2.0 * math.pi * np.arange(n_rays) / n_rays


# ---------------------------------------------------------------------------------------------
# Intrusion
# ---------------------------------------------------------------------------------------------


def intrusion(ranges: Any, zone: ZoneSignature, bearings: Any, *, max_range: float = math.inf
              ) -> dict[str, np.ndarray]:
    """Intrusion ratio and its sensitivities (SPEC §4.4 [C]).

    Parameters
    ----------
    ranges : array_like of shape (N, K)
        Ranges ``d_I`` along ``bearings``, from the robot centre (m).
    zone : ZoneSignature
        Zone boundary along the same bearings.
    bearings : array_like of shape (K,)
        Ray bearings (rad), counter-clockwise from the robot's heading; the rays are taken as
        evenly spaced (weight ``2 pi / K`` each).
    max_range : float, default inf
        Readings at or beyond it are "no hit" and never intrude.

    Returns
    -------
    dict of str to ndarray of shape (N,)
        ``I`` (>= 0, 0 exactly when the zone is free), ``I_l``, ``I_r`` (rays with
        ``sin beta > 0`` / ``< 0``), ``J_u = dI/du``, ``J_r = dI/dr``, ``J_theta`` (``dI/d theta``
        for a static scene without the silhouette-edge jump terms; > 0 for an obstacle on the
        left), and ``n_intruded`` (number of intruded rays).
    """
    d_i = np.maximum(np.asarray(ranges, dtype=float), RANGE_FLOOR)
    bearings = np.asarray(bearings, dtype=float)
    weight = 2.0 * math.pi / bearings.shape[-1]
    intruded = (d_i < zone.d_h) & (np.asarray(ranges) < max_range)
    ratio = np.where(intruded, (zone.d_h - d_i) / d_i, 0.0)
    inv = np.where(intruded, 1.0 / d_i, 0.0)
    sin_b = np.sin(bearings)
    return {
        "I": weight * ratio.sum(axis=-1),
        "I_l": weight * np.where(sin_b > 0.0, ratio, 0.0).sum(axis=-1),
        "I_r": weight * np.where(sin_b < 0.0, ratio, 0.0).sum(axis=-1),
        "J_u": weight * (zone.d_du * inv).sum(axis=-1),
        "J_r": weight * (zone.d_dr * inv).sum(axis=-1),
        "J_theta": weight * (-zone.d_dbeta * inv).sum(axis=-1),
        "n_intruded": intruded.sum(axis=-1),
    }


def blending(I: Any, K_I: float) -> np.ndarray:
    """``f(I) = 1 / (1 + K_I I)``: 1 in free space, decreasing towards 0 as ``I`` grows."""
    return 1.0 / (1.0 + K_I * np.asarray(I, dtype=float))


def desired_intrusion(heading_error: Any, J_theta: Any, gains: DVZGains) -> np.ndarray:
    """Desired intrusion ``I_d`` (SPEC §4.6).

    Reference rule [D]: ``I_d = -K_d tanh(sigma_d (psi - delta)) sign(J_theta)``, positive only
    when path following turns towards the obstacle. With ``gains.literal_Id`` the printed
    ``K_d tanh(sigma_d (psi - delta))``.
    """
    base = gains.K_d * np.tanh(gains.sigma_d * np.asarray(heading_error, dtype=float))
    if gains.literal_Id:
        return base
    return -base * np.sign(np.asarray(J_theta, dtype=float))


# ---------------------------------------------------------------------------------------------
# Implicit speed law
# ---------------------------------------------------------------------------------------------


def _speed_residual(u: np.ndarray, I: np.ndarray, J_u: np.ndarray, u_pf: np.ndarray, u_oa: np.ndarray,
                    gains: DVZGains) -> tuple[np.ndarray, np.ndarray]:
    """Residual ``g(u) = u - clip(u_OA + f(I) u_PF)`` and its slope ``1 + K_I f^2 u_PF J_u``."""
    f = blending(I, gains.K_I)
    raw = u_oa + f * u_pf
    inside = (raw > gains.u_min) & (raw < gains.u_max)
    slope = 1.0 + np.where(inside, gains.K_I * f * f * u_pf * J_u, 0.0)
    return u - np.clip(raw, gains.u_min, gains.u_max), slope


def _speed_solver_steps(gains: DVZGains) -> int:
    return 2 * math.ceil(math.log2((gains.u_max - gains.u_min) / gains.speed_tol)) + 2


def solve_speed(u_pf: Any, u_oa: Any, ranges: Any, bearings: Any, gains: DVZGains, *,
                turn_rate: Any = 0.0, max_range: float = math.inf) -> np.ndarray:
    """Solve the implicit speed law ``u = clip(u_OA + f(I(u)) u_PF, u_min, u_max)`` (SPEC §4.7).

    The zone, hence ``I``, depends on ``u``; evaluating it with a past ``u`` makes ``u`` and
    ``I`` flip every step. ``g(u) = u - clip(u_OA + f(I(u)) u_PF)`` is <= 0 at ``u_min`` and
    >= 0 at ``u_max``, and increasing when the zone grows with ``u`` (``J_u >= 0``,
    ``u_PF >= 0``), so it has a single root. It is found by Newton steps
    (``g' = 1 + K_I f^2 u_PF J_u``) kept inside a shrinking bisection bracket. Where the zone at
    the free-space speed ``clip(u_OA + u_PF)`` is not intruded, that speed is the root exactly.
    This is the NumPy reference of :func:`solve_speed_compiled` (same steps, same result).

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

    Returns
    -------
    u : ndarray of shape (N,)
        The root, within ``gains.speed_tol``.
    """
    u_pf, u_oa = np.asarray(u_pf, dtype=float), np.asarray(u_oa, dtype=float)
    turn_rate = np.broadcast_to(np.asarray(turn_rate, dtype=float), u_pf.shape)

    def sensed(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = intrusion(ranges, zone_boundary(u, turn_rate, bearings, gains), bearings, max_range=max_range)
        return out["I"], out["J_u"]

    u = np.clip(u_oa + u_pf, gains.u_min, gains.u_max)
    I, J_u = sensed(u)
    done = I == 0.0
    lo = np.full(u.shape, gains.u_min)
    hi = np.full(u.shape, gains.u_max)
    for _ in range(_speed_solver_steps(gains)):
        residual, slope = _speed_residual(u, I, J_u, u_pf, u_oa, gains)
        done = done | (np.abs(residual) <= 0.5 * gains.speed_tol) | (hi - lo <= gains.speed_tol)
        if np.all(done):
            break
        hi = np.where(residual > 0.0, u, hi)
        lo = np.where(residual < 0.0, u, lo)
        newton = u - residual / slope
        u = np.where(done, u, np.where((newton > lo) & (newton < hi), newton, 0.5 * (lo + hi)))
        I, J_u = sensed(u)
    return u


@njit(cache=True)
def _sense_one(u, r, ranges, cos_b, sin_b, max_range, c_xmin, K_cx, c_ymin, K_cy, rho,
               K_ay):  # pragma: no cover - compiled
    """``(I, I_l, I_r, J_u, J_r, J_theta, n_intruded)`` of one robot: the scalar twin of
    :func:`zone_boundary` followed by :func:`intrusion`."""
    c_x = c_xmin + K_cx * u * u
    c_y = c_ymin + K_cy * abs(u)
    dc_x = 2.0 * K_cx * u
    dc_y = K_cy * (1.0 if u > 0.0 else (-1.0 if u < 0.0 else 0.0))
    a_x = -rho * c_x
    da_x = -rho * dc_x
    limit = LATERAL_SHIFT_LIMIT * c_y * math.sqrt(1.0 - rho * rho)
    a_y_free = -K_ay * r
    a_y = min(max(a_y_free, -limit), limit)
    da_y_dr = -K_ay if abs(a_y_free) < limit else 0.0
    cx2 = c_x * c_x
    cy2 = c_y * c_y
    C = a_x * a_x * cy2 + a_y * a_y * cx2 - cx2 * cy2
    C_u = ((2.0 * a_y * a_y * c_x - 2.0 * c_x * cy2) * dc_x + (2.0 * a_x * a_x * c_y - 2.0 * cx2 * c_y) * dc_y
           + 2.0 * a_x * cy2 * da_x)
    total = 0.0
    left = 0.0
    right = 0.0
    j_u = 0.0
    j_r = 0.0
    j_theta = 0.0
    count = 0
    for j in range(ranges.shape[0]):
        reading = ranges[j]
        d_i = max(reading, RANGE_FLOOR)
        cb = cos_b[j]
        sb = sin_b[j]
        A = cy2 * cb * cb + cx2 * sb * sb
        B = 2.0 * (a_x * cy2 * cb + a_y * cx2 * sb)
        root = math.sqrt(B * B - 4.0 * A * C)
        d = (-B + root) / (2.0 * A)
        if d_i < d and reading < max_range:
            ratio = (d - d_i) / d_i
            total += ratio
            if sb > 0.0:
                left += ratio
            elif sb < 0.0:
                right += ratio
            A_u = 2.0 * c_x * sb * sb * dc_x + 2.0 * c_y * cb * cb * dc_y
            B_u = 4.0 * a_y * c_x * sb * dc_x + 4.0 * a_x * c_y * cb * dc_y + 2.0 * cy2 * cb * da_x
            j_u += -(A_u * d * d + B_u * d + C_u) / root / d_i
            j_r += -(2.0 * cx2 * sb * d + 2.0 * a_y * cx2) / root * da_y_dr / d_i
            A_b = 2.0 * (cx2 - cy2) * sb * cb
            B_b = 2.0 * (-a_x * cy2 * sb + a_y * cx2 * cb)
            j_theta += (A_b * d * d + B_b * d) / root / d_i
            count += 1
    w = 2.0 * math.pi / ranges.shape[0]
    return w * total, w * left, w * right, w * j_u, w * j_r, w * j_theta, float(count)


@njit(cache=True)
def _sense_kernel(u, r, ranges, bearings, max_range, c_xmin, K_cx, c_ymin, K_cy, rho,
                  K_ay):  # pragma: no cover - compiled
    cos_b = np.cos(bearings)
    sin_b = np.sin(bearings)
    out = np.empty((u.shape[0], 7))
    for i in range(u.shape[0]):
        out[i, :] = np.array(_sense_one(u[i], r[i], ranges[i], cos_b, sin_b, max_range, c_xmin, K_cx,
                                        c_ymin, K_cy, rho, K_ay))
    return out


def intrusion_compiled(u: Any, r: Any, ranges: Any, bearings: Any, gains: DVZGains, *,
                       max_range: float = math.inf) -> dict[str, np.ndarray]:
    """Compiled (numba) twin of ``intrusion(ranges, zone_boundary(u, r, bearings, gains), bearings)``.

    Parameters
    ----------
    u, r : array_like of shape (N,)
        Speeds and turn rates shaping the zone.
    ranges : array_like of shape (N, K)
    bearings : array_like of shape (K,)
    gains : DVZGains
    max_range : float, default inf

    Returns
    -------
    dict of str to ndarray of shape (N,)
        The keys of :func:`intrusion`.
    """
    ranges = np.ascontiguousarray(ranges, dtype=float)
    u = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=float), ranges.shape[:1]))
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(r, dtype=float), ranges.shape[:1]))
    out = _sense_kernel(u, r, ranges, np.ascontiguousarray(bearings, dtype=float), float(max_range),
                        gains.c_xmin, gains.K_cx, gains.c_ymin, gains.K_cy, gains.rho, gains.K_ay)
    keys = ("I", "I_l", "I_r", "J_u", "J_r", "J_theta")
    result = {key: out[:, k] for k, key in enumerate(keys)}
    result["n_intruded"] = out[:, 6].astype(np.int64)
    return result


@njit(cache=True)
def _solve_speed_kernel(u_pf, u_oa, ranges, bearings, turn_rate, max_range, c_xmin, K_cx, c_ymin, K_cy,
                        rho, K_ay, K_I, u_min, u_max, tol, max_steps):  # pragma: no cover - compiled
    cos_b = np.cos(bearings)
    sin_b = np.sin(bearings)
    out = np.empty(u_pf.shape[0])
    for i in range(u_pf.shape[0]):
        u = min(max(u_oa[i] + u_pf[i], u_min), u_max)
        sensed = _sense_one(u, turn_rate[i], ranges[i], cos_b, sin_b, max_range, c_xmin, K_cx, c_ymin,
                            K_cy, rho, K_ay)
        I = sensed[0]
        J_u = sensed[3]
        lo = u_min
        hi = u_max
        if I != 0.0:
            for _ in range(max_steps):
                f = 1.0 / (1.0 + K_I * I)
                raw = u_oa[i] + f * u_pf[i]
                residual = u - min(max(raw, u_min), u_max)
                if abs(residual) <= 0.5 * tol or hi - lo <= tol:
                    break
                slope = 1.0 + (K_I * f * f * u_pf[i] * J_u if u_min < raw < u_max else 0.0)
                if residual > 0.0:
                    hi = u
                elif residual < 0.0:
                    lo = u
                newton = u - residual / slope
                u = newton if lo < newton < hi else 0.5 * (lo + hi)
                sensed = _sense_one(u, turn_rate[i], ranges[i], cos_b, sin_b, max_range, c_xmin, K_cx,
                                    c_ymin, K_cy, rho, K_ay)
                I = sensed[0]
                J_u = sensed[3]
        out[i] = u
    return out


def solve_speed_compiled(u_pf: Any, u_oa: Any, ranges: Any, bearings: Any, gains: DVZGains, *,
                         turn_rate: Any = 0.0, max_range: float = math.inf) -> np.ndarray:
    """Compiled (numba) twin of :func:`solve_speed`: same arguments, same steps, same root."""
    u_pf = np.ascontiguousarray(u_pf, dtype=float)
    ranges = np.ascontiguousarray(ranges, dtype=float)
    return _solve_speed_kernel(
        u_pf, np.ascontiguousarray(np.broadcast_to(np.asarray(u_oa, dtype=float), u_pf.shape)), ranges,
        np.ascontiguousarray(bearings, dtype=float),
        np.ascontiguousarray(np.broadcast_to(np.asarray(turn_rate, dtype=float), u_pf.shape)),
        float(max_range), gains.c_xmin, gains.K_cx, gains.c_ymin, gains.K_cy, gains.rho, gains.K_ay,
        gains.K_I, gains.u_min, gains.u_max, gains.speed_tol, _speed_solver_steps(gains))


# ---------------------------------------------------------------------------------------------
# Combined law
# ---------------------------------------------------------------------------------------------


def _held_at_bounds(rate: np.ndarray, state: np.ndarray, lower: float, upper: float) -> np.ndarray:
    """Anti-windup: no integration past a bound."""
    return np.where(((state >= upper) & (rate > 0.0)) | ((state <= lower) & (rate < 0.0)), 0.0, rate)


def dvz_law(x: Any, y: Any, theta: Any, s: Any, u_pf: Any, u_oa: Any, u_corner: Any, corner: Any,
            ranges: Any, path: Path, gains: DVZGains, *, bearings: Any = None,
            max_range: float = math.inf, speed: Any = None, turn_rate: Any = None,
            compiled: bool = True) -> dict[str, np.ndarray]:
    """The combined path-following / DVZ law, nominal (§4.7) or corner (§4.8), for N robots.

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
    compiled : bool, default True
        Use the numba kernels for the zone, the intrusion and the speed solve (else the NumPy
        references :func:`zone_boundary`, :func:`intrusion`, :func:`solve_speed`).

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
    zone_rate = np.broadcast_to(np.asarray(0.0 if turn_rate is None else turn_rate, dtype=float), shape)

    # --- speed: measured (dynamic robot), the corner state, or the implicit nominal root
    if speed is not None:
        u = np.broadcast_to(np.asarray(speed, dtype=float), shape)
    else:
        solve = solve_speed_compiled if compiled else solve_speed
        u = np.where(corner, u_corner,
                     solve(u_pf, u_oa, ranges, bearings, gains, turn_rate=zone_rate, max_range=max_range))
    if compiled:
        sense = intrusion_compiled(u, zone_rate, ranges, bearings, gains, max_range=max_range)
    else:
        sense = intrusion(ranges, zone_boundary(u, zone_rate, bearings, gains), bearings, max_range=max_range)
    f = blending(sense["I"], gains.K_I)
    raw_speed = u_oa + f * u_pf
    speed_saturated = (raw_speed <= gains.u_min) | (raw_speed >= gains.u_max)
    u_command = u if speed is None else np.where(corner, u_corner,
                                                  np.clip(raw_speed, gains.u_min, gains.u_max))

    # --- integrated speed states, heading references
    delta, _ = approach_angle(fs.y1, u, pf)
    error = fs.psi - delta
    I_d = desired_intrusion(error, sense["J_theta"], gains)
    u_pf_dot = _held_at_bounds(gains.K_uPF * (gains.u_d - u), u_pf, 0.0, gains.u_max)
    u_oa_rate = np.where(sense["I"] > 0.0,
                         -gains.K_uOA * sense["J_u"] * (sense["I"] - np.maximum(I_d, 0.0)),
                         -gains.K_uOA_release * u_oa)
    u_oa_dot = _held_at_bounds(u_oa_rate, u_oa, -gains.u_max, 0.0)
    u_corner_dot = -gains.K_uCORNER * (u_corner - gains.u_min)
    u_dot = np.where(corner, u_corner_dot, np.where(speed_saturated, 0.0, u_oa_dot + f * u_pf_dot))
    terms = _kinematic_terms(fs, u, u_dot, pf)
    r_pf = terms["r_d"]
    r_oa = -gains.K_rOA * (sense["I"] - I_d) * sense["J_theta"]
    if gains.oa_feedforward:
        r_oa = r_oa + (1.0 - f) * (fs.curvature * terms["s_dot"] + terms["delta_dot"])
    r_nominal = np.clip(r_oa + f * r_pf, -gains.r_max, gains.r_max)
    r_corner = gains.r_c * np.where(error >= 0.0, 1.0, -1.0)
    return {
        "u": u_command,
        "r": np.where(corner, r_corner, r_nominal),
        "s_dot": terms["s_dot"],
        "u_pf_dot": np.where(corner, 0.0, u_pf_dot),
        "u_oa_dot": np.where(corner, 0.0, u_oa_dot),
        "u_corner_dot": np.where(corner, u_corner_dot, 0.0),
        "corner_enter": (sense["I_l"] > gains.corner_eps) & (sense["I_r"] > gains.corner_eps),
        "corner_exit": (sense["I_l"] <= gains.corner_exit_eps) | (sense["I_r"] <= gains.corner_exit_eps),
        "I": sense["I"],
        "I_l": sense["I_l"],
        "I_r": sense["I_r"],
        "J_u": sense["J_u"],
        "J_theta": sense["J_theta"],
        "I_d": I_d,
        "f": f,
        "V1": lyapunov_v1(fs.s1, fs.y1, fs.psi, delta, gains.gamma),
        "s1": fs.s1,
        "y1": fs.y1,
        "psi": fs.psi,
        "delta": delta,
        "r_pf": r_pf,
        "r_oa": r_oa,
        "u_dot": u_dot,
        "speed_saturated": speed_saturated,
    }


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


def corner_exit_u_oa(u: Any, I: Any, u_pf: Any, gains: DVZGains) -> np.ndarray:
    """Reset of ``u_OA`` when leaving the corner mode: ``u_OA := u - f(I) u_PF`` (SPEC §4.8 [D]).

    With ``u = u_corner`` and ``I`` evaluated at that speed, the nominal implicit speed then
    starts at ``u`` (continuous), unless the reset is clipped to ``[-u_max, 0]``.
    """
    u, I, u_pf = (np.asarray(v, dtype=float) for v in (u, I, u_pf))
    return np.clip(u - blending(I, gains.K_I) * u_pf, -gains.u_max, 0.0)
