"""Path following with a controlled virtual target (Lapierre, Zapata, Lepinay 2007; docs/seed003.md §1–3).

The virtual target ``P = p(s)`` is a controller state moved by ``s' = u cos(psi) + k1 s1``; it
is not the robot's projection, so the ``y1 = 1/c_c`` singularity of projection-based path
following does not exist. With the approach angle ``delta(y1, u) = -theta_a tanh(k_delta y1 u)``
the kinematic law (7)

    psi'_d = delta' - gamma y1 u (sin psi - sin delta)/(psi - delta) - k2 (psi - delta)
    r_d    = psi'_d + c_c s'

gives ``V1' = -k1 s1^2 + y1 u sin(delta) - (k2/gamma)(psi - delta)^2 <= 0`` for
``V1 = (s1^2 + y1^2)/2 + (psi - delta)^2 / (2 gamma)``. The dynamic extension (backstepping,
docs/seed003.md §3 [C]) drives the speed and turn-rate errors ``e_u = u - u_d``, ``e_r = r - r_d``
with ``F = m (u_d' - k4 e_u)`` and ``N = Iz (r_d' - k3 e_r - (psi - delta)/gamma)``, so that
``V2 = V1 + (e_r^2 + e_u^2)/2`` is non-increasing. ``r_d'`` is computed analytically along the
closed-loop vector field (never from past samples).

Every law is written once against the math namespace ``xp`` of :mod:`hybridnav.laws` (so it lowers
to NumPy columns, Python floats, numba and the other namespaces) and reads the path only through
the target's sample ``(x, y, theta_c, c_c, g_c)`` at ``s`` (:attr:`hybridnav.paths.Path.sample_law`):
:func:`frenet_law`, :func:`approach_law`, :func:`cross_term_law`, :func:`v1_law`,
:func:`kinematic_law`, :func:`turn_rate_derivative_law` and :func:`dynamic_law`, with the
parameters :class:`PathFollowingParams`. The public functions below evaluate them on NumPy for a
:class:`~hybridnav.paths.Path`: arrays of shape ``(N,)`` in, a dict of ``(N,)`` arrays out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from hybridnav.errors import ScenarioError
from hybridnav.laws import law, xp
from hybridnav.paths import Path

__all__ = [
    "FrenetState",
    "PathFollowingGains",
    "PathFollowingParams",
    "approach_angle",
    "approach_law",
    "cross_term_law",
    "dynamic_law",
    "frenet_law",
    "frenet_state",
    "heading_cross_term",
    "kinematic_law",
    "lyapunov_v1",
    "path_following_dynamic",
    "path_following_kinematic",
    "path_following_params",
    "turn_rate_derivative_law",
    "v1_law",
]


@dataclass(frozen=True, slots=True)
class PathFollowingGains:
    """Gains of the path-following laws (7) and the dynamic extension.

    Parameters
    ----------
    k1 : float, default 1.0
        Target pull ``k1`` (``k_s`` of the combined law): ``s' = u cos(psi) + k1 s1``.
    k2 : float, default 1.0
        Heading gain ``k2`` (``K_rPF``).
    gamma : float, default 1.0
        Weight ``gamma`` of the heading term of ``V1``.
    theta_a : float, default pi/4
        Largest approach angle, ``0 < theta_a <= pi/2``.
    k_delta : float, default 1.0
        Approach-angle slope ``k_delta``.
    k3 : float, default 2.0
        Turn-rate error gain of the dynamic law [D].
    k4 : float, default 1.0
        Speed error gain of the dynamic law [D].
    gamma_term : bool, default True
        Include the cross term ``gamma y1 u (sin psi - sin delta)/(psi - delta)`` of (7). The
        combined DVZ law as printed (49-50) lacks it; without it ``V1' <= 0`` is not guaranteed.
    """

    k1: float = 1.0
    k2: float = 1.0
    gamma: float = 1.0
    theta_a: float = math.pi / 4
    k_delta: float = 1.0
    k3: float = 2.0
    k4: float = 1.0
    gamma_term: bool = True

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "gamma", "k_delta", "k3", "k4"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ScenarioError(f"gain {name} must be a finite number > 0; got {value!r}", path=name)
        if not (isinstance(self.theta_a, (int, float)) and 0.0 < self.theta_a <= math.pi / 2):
            raise ScenarioError(f"theta_a must lie in (0, pi/2]; got {self.theta_a!r}", path="theta_a")


class PathFollowingParams(NamedTuple):
    """The laws' view of :class:`PathFollowingGains` (floats; ``gamma_term`` 1.0 or 0.0)."""

    k1: float
    k2: float
    gamma: float
    theta_a: float
    k_delta: float
    k3: float
    k4: float
    gamma_term: float


def path_following_params(gains: PathFollowingGains) -> PathFollowingParams:
    """The laws' parameters of ``gains``."""
    return PathFollowingParams(float(gains.k1), float(gains.k2), float(gains.gamma), float(gains.theta_a),
                               float(gains.k_delta), float(gains.k3), float(gains.k4),
                               1.0 if gains.gamma_term else 0.0)


# ---------------------------------------------------------------------------------------------
# Laws
# ---------------------------------------------------------------------------------------------


@law
def frenet_law(x: Any, y: Any, theta: Any, s: Any, target: tuple[Any, ...], s_min: Any, s_max: Any
               ) -> tuple[Any, ...]:
    """Serret-Frenet errors of the pose ``(x, y, theta)`` with respect to the target at ``s``
    whose sample is ``target = (x_t, y_t, theta_c, c_c, g_c)``, on a path from ``s_min`` to
    ``s_max``.

    Returns
    -------
    tuple
        ``(s1, y1, psi, c_c, g_c, at_start, at_end)``: the offsets along the tangent and the
        left normal (m), the relative heading ``wrap(theta - theta_c)``, the curvature and its
        rate, and whether the target is at (or past) an end of a finite path.
    """
    x_t, y_t, theta_c, c_c, g_c = target
    dx = x - x_t
    dy = y - y_t
    cos_c = xp.cos(theta_c)
    sin_c = xp.sin(theta_c)
    return (cos_c * dx + sin_c * dy, -sin_c * dx + cos_c * dy, xp.wrap_angle(theta - theta_c), c_c, g_c,
            s <= s_min, s >= s_max)


@law
def approach_law(y1: Any, u: Any, pf: PathFollowingParams) -> tuple[Any, Any]:
    """``delta = -theta_a tanh(k_delta y1 u)`` and its slope ``d delta / d(y1 u)``."""
    th = xp.tanh(pf.k_delta * y1 * u)
    return -pf.theta_a * th, -pf.theta_a * pf.k_delta * (1.0 - th * th)


@law
def cross_term_law(psi: Any, delta: Any) -> Any:
    """``(sin psi - sin delta)/(psi - delta)`` as ``cos((psi+delta)/2) sinc((psi-delta)/2)``."""
    return xp.cos(0.5 * (psi + delta)) * xp.sinc(0.5 * (psi - delta) / xp.pi)


@law
def v1_law(s1: Any, y1: Any, psi: Any, delta: Any, gamma: Any) -> Any:
    """``V1 = (s1^2 + y1^2)/2 + (psi - delta)^2 / (2 gamma)``."""
    e = psi - delta
    return 0.5 * (s1 * s1 + y1 * y1) + 0.5 * e * e / gamma


@law
def kinematic_law(fr: tuple[Any, ...], u: Any, u_dot: Any, pf: PathFollowingParams) -> tuple[Any, ...]:
    """First-order terms of law (7) for the Frenet errors ``fr`` (:func:`frenet_law`), speed
    ``u`` and speed rate ``u_dot``.

    The target rate is held at 0 where the target sits at an end of a finite path and would
    leave it (docs/seed003.md §2: clamp s to [0, L]).

    Returns
    -------
    tuple
        ``(s_dot, target_held, y1_dot, delta, delta_dot, heading_error, cross, psi_dot_d, r_d)``.
    """
    s1, y1, psi, c_c, _, at_start, at_end = fr
    s_dot = u * xp.cos(psi) + pf.k1 * s1
    held = (at_end & (s_dot > 0.0)) | (at_start & (s_dot < 0.0))
    s_dot = xp.where(held, 0.0, s_dot)
    y1_dot = -c_c * s_dot * s1 + u * xp.sin(psi)
    delta, slope = approach_law(y1, u, pf)
    delta_dot = slope * (u * y1_dot + y1 * u_dot)
    error = psi - delta
    cross = cross_term_law(psi, delta)
    cross_feedback = xp.where(pf.gamma_term > 0.0, pf.gamma * y1 * u * cross, 0.0)
    psi_dot_d = delta_dot - cross_feedback - pf.k2 * error
    return s_dot, held, y1_dot, delta, delta_dot, error, cross, psi_dot_d, psi_dot_d + c_c * s_dot


@law
def sinc_with_derivative(h: Any) -> tuple[Any, Any]:
    """``sin(h)/h`` and its derivative ``(h cos h - sin h)/h^2``, accurate near ``h = 0``."""
    small = xp.abs(h) < 0.1
    safe = xp.where(small, 1.0, h)
    h2 = h * h
    series = h * (-1.0 / 3.0 + h2 * (1.0 / 30.0 + h2 * (-1.0 / 840.0 + h2 / 45360.0)))
    exact = (safe * xp.cos(safe) - xp.sin(safe)) / (safe * safe)
    return xp.sinc(h / xp.pi), xp.where(small, series, exact)


@law
def turn_rate_derivative_law(fr: tuple[Any, ...], u: Any, a: Any, a_dot: Any, r: Any, terms: tuple[Any, ...],
                             pf: PathFollowingParams) -> Any:
    """Time derivative of ``r_d`` along the closed-loop vector field.

    ``a = u'`` and ``a_dot = u''`` are the speed derivatives the dynamic law imposes; ``psi'`` is
    taken from the measured turn rate ``r``; ``terms`` is :func:`kinematic_law` at ``(u, a)``.
    """
    s1, y1, psi, c, g, _, _ = fr
    s_dot, held, y1_dot, delta, delta_dot, error, cross, _, _ = terms
    cos_p = xp.cos(psi)
    sin_p = xp.sin(psi)
    psi_dot = r - c * s_dot
    c_dot = g * s_dot
    s1_dot = -s_dot * (1.0 - c * y1) + u * cos_p
    s_ddot = xp.where(held, 0.0, a * cos_p - u * sin_p * psi_dot + pf.k1 * s1_dot)
    y1_ddot = (-c_dot * s_dot * s1 - c * s_ddot * s1 - c * s_dot * s1_dot
               + a * sin_p + u * cos_p * psi_dot)
    w = pf.k_delta * y1 * u
    w_dot = pf.k_delta * (y1_dot * u + y1 * a)
    w_ddot = pf.k_delta * (y1_ddot * u + 2.0 * y1_dot * a + y1 * a_dot)
    th = xp.tanh(w)
    sech2 = 1.0 - th * th
    delta_ddot = -pf.theta_a * sech2 * (w_ddot - 2.0 * th * w_dot * w_dot)
    error_dot = psi_dot - delta_dot
    mean = 0.5 * (psi + delta)
    sinc, sinc_slope = sinc_with_derivative(0.5 * error)
    cross_dot = (-xp.sin(mean) * sinc * 0.5 * (psi_dot + delta_dot)
                 + xp.cos(mean) * sinc_slope * 0.5 * error_dot)
    feedback_dot = xp.where(pf.gamma_term > 0.0,
                            pf.gamma * (y1_dot * u * cross + y1 * a * cross + y1 * u * cross_dot), 0.0)
    return delta_ddot - feedback_dot - pf.k2 * error_dot + c_dot * s_dot + c * s_ddot


@law
def dynamic_law(fr: tuple[Any, ...], u: Any, r: Any, u_d: Any, u_d_dot: Any, u_d_ddot: Any, mass: Any,
                inertia: Any, pf: PathFollowingParams) -> tuple[Any, ...]:
    """The backstepping force and torque (docs/seed003.md §3 [C]) for the Frenet errors ``fr``,
    measured speed ``u`` and turn rate ``r``, towards the desired speed ``u_d`` (and its first
    two derivatives).

    Returns
    -------
    tuple
        ``(F, N, V1, V2, e_u, e_r, r_d, r_d_dot, u_dot, s_dot, delta, heading_error)``.
    """
    e_u = u - u_d
    a = u_d_dot - pf.k4 * e_u  # u' once F is applied
    a_dot = u_d_ddot - pf.k4 * (a - u_d_dot)
    terms = kinematic_law(fr, u, a, pf)
    s_dot, _, _, delta, _, error, _, _, r_d = terms
    e_r = r - r_d
    r_d_dot = turn_rate_derivative_law(fr, u, a, a_dot, r, terms, pf)
    v1 = v1_law(fr[0], fr[1], fr[2], delta, pf.gamma)
    return (mass * a, inertia * (r_d_dot - pf.k3 * e_r - error / pf.gamma), v1, v1 + 0.5 * (e_r * e_r + e_u * e_u),
            e_u, e_r, r_d, r_d_dot, a, s_dot, delta, error)


# ---------------------------------------------------------------------------------------------
# NumPy evaluation on a Path
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FrenetState:
    """Serret-Frenet errors of robots with respect to their virtual targets (all shape (N,)).

    Attributes
    ----------
    s1, y1 : ndarray
        Offsets along the path tangent and the left normal at the target (m).
    psi : ndarray
        Relative heading ``wrap(theta - theta_c)`` (rad).
    curvature, curvature_rate : ndarray
        ``c_c(s)`` (1/m) and ``g_c(s)`` (1/m^2) at the target.
    target : ndarray of shape (N, 2)
        Target point ``p(s)``.
    at_start, at_end : ndarray of bool
        The target is at (or past) an end of a finite path; it may not move further out.
    """

    s1: np.ndarray
    y1: np.ndarray
    psi: np.ndarray
    curvature: np.ndarray
    curvature_rate: np.ndarray
    target: np.ndarray
    at_start: np.ndarray
    at_end: np.ndarray

    @property
    def errors(self) -> tuple[np.ndarray, ...]:
        """The tuple :func:`frenet_law` returns."""
        return (self.s1, self.y1, self.psi, self.curvature, self.curvature_rate, self.at_start, self.at_end)


def frenet_state(x: Any, y: Any, theta: Any, s: Any, path: Path) -> FrenetState:
    """Frenet errors of poses ``(x, y, theta)`` (each shape (N,)) with respect to ``p(s)``."""
    x, y, theta, s = (np.asarray(v, dtype=float) for v in (x, y, theta, s))
    p, theta_c, c_c, g_c = path.sample(s)
    errors = frenet_law(x, y, theta, s, (p[..., 0], p[..., 1], theta_c, c_c, g_c), path.s_min, path.s_max)
    s1, y1, psi, _, _, at_start, at_end = errors
    return FrenetState(s1=s1, y1=y1, psi=psi, curvature=c_c, curvature_rate=g_c, target=p,
                       at_start=np.asarray(at_start), at_end=np.asarray(at_end))


def approach_angle(y1: Any, u: Any, gains: PathFollowingGains) -> tuple[np.ndarray, np.ndarray]:
    """``delta = -theta_a tanh(k_delta y1 u)`` and its partial ``d delta / d(y1 u)``
    (:func:`approach_law`).

    Parameters
    ----------
    y1, u : array_like of shape (N,)
    gains : PathFollowingGains

    Returns
    -------
    delta : ndarray of shape (N,)
    slope : ndarray of shape (N,)
        ``-theta_a k_delta sech^2(k_delta y1 u)``, so ``delta' = slope (u y1' + y1 u')``.
    """
    return approach_law(np.asarray(y1, dtype=float), np.asarray(u, dtype=float), path_following_params(gains))


def heading_cross_term(psi: Any, delta: Any) -> np.ndarray:
    """``(sin psi - sin delta)/(psi - delta)`` (:func:`cross_term_law`).

    Parameters
    ----------
    psi, delta : array_like of shape (N,)

    Returns
    -------
    ndarray of shape (N,)
    """
    return cross_term_law(np.asarray(psi, dtype=float), np.asarray(delta, dtype=float))


def lyapunov_v1(s1: Any, y1: Any, psi: Any, delta: Any, gamma: float) -> np.ndarray:
    """``V1 = (s1^2 + y1^2)/2 + (psi - delta)^2 / (2 gamma)`` (:func:`v1_law`), shape (N,)."""
    return v1_law(*(np.asarray(v, dtype=float) for v in (s1, y1, psi, delta)), gamma)


_TERM_KEYS = ("s_dot", "target_held", "y1_dot", "delta", "delta_dot", "heading_error", "cross", "psi_dot_d", "r_d")


def _kinematic_terms(fs: FrenetState, u: np.ndarray, u_dot: np.ndarray, gains: PathFollowingGains
                     ) -> dict[str, np.ndarray]:
    """:func:`kinematic_law` at the Frenet state ``fs``, by name."""
    return dict(zip(_TERM_KEYS, kinematic_law(fs.errors, u, u_dot, path_following_params(gains))))


def path_following_kinematic(x: Any, y: Any, theta: Any, s: Any, u: Any, u_dot: Any, path: Path,
                             gains: PathFollowingGains) -> dict[str, np.ndarray]:
    """Kinematic path-following law (7) for a unicycle driven by ``(u, r)``.

    Parameters
    ----------
    x, y, theta : array_like of shape (N,)
        Robot pose (m, m, rad).
    s : array_like of shape (N,)
        Virtual-target arc length (controller state).
    u, u_dot : array_like of shape (N,) or float
        Forward speed (> 0 for convergence, assumption A.3) and its time derivative.
    path : Path
    gains : PathFollowingGains

    Returns
    -------
    dict of str to ndarray of shape (N,)
        ``s_dot`` (target rate ``u cos(psi) + k1 s1``, held at 0 where the target would leave
        a finite path), ``r`` (turn rate command, unsaturated), ``V1``, ``s1``, ``y1``, ``psi``, ``delta``, ``delta_dot``,
        ``y1_dot``, ``heading_error`` (``psi - delta``), ``psi_dot_d``, ``curvature``.
    """
    fs = frenet_state(x, y, theta, s, path)
    u = np.broadcast_to(np.asarray(u, dtype=float), fs.s1.shape)
    u_dot = np.broadcast_to(np.asarray(u_dot, dtype=float), fs.s1.shape)
    terms = _kinematic_terms(fs, u, u_dot, gains)
    return {
        "s_dot": terms["s_dot"],
        "r": terms["r_d"],
        "V1": lyapunov_v1(fs.s1, fs.y1, fs.psi, terms["delta"], gains.gamma),
        "s1": fs.s1,
        "y1": fs.y1,
        "psi": fs.psi,
        "delta": terms["delta"],
        "delta_dot": terms["delta_dot"],
        "y1_dot": terms["y1_dot"],
        "heading_error": terms["heading_error"],
        "psi_dot_d": terms["psi_dot_d"],
        "curvature": fs.curvature,
    }


def path_following_dynamic(x: Any, y: Any, theta: Any, u: Any, r: Any, s: Any, path: Path,
                           gains: PathFollowingGains, m: float, Iz: float, *, u_d: Any = 1.0,
                           u_d_dot: Any = 0.0, u_d_ddot: Any = 0.0) -> dict[str, np.ndarray]:
    """Dynamic path-following law (backstepping of (7), docs/seed003.md §3 [C]; :func:`dynamic_law`).

    For the dynamic unicycle ``u' = F/m``, ``r' = N/Iz``:
    ``F = m (u_d' - k4 e_u)``, ``N = Iz (r_d' - k3 e_r - (psi - delta)/gamma)``, which gives
    ``V2' = -k1 s1^2 + y1 u sin(delta) - (k2/gamma)(psi-delta)^2 - k3 e_r^2 - k4 e_u^2 <= 0``.

    Parameters
    ----------
    x, y, theta, u, r : array_like of shape (N,)
        Robot state (pose, forward speed, turn rate).
    s : array_like of shape (N,)
        Virtual-target arc length (controller state).
    path : Path
    gains : PathFollowingGains
    m, Iz : float
        Mass (kg) and moment of inertia (kg m^2).
    u_d, u_d_dot, u_d_ddot : array_like of shape (N,) or float
        Desired speed profile (C^2, ``u_d >= u_min > 0``) and its first two derivatives.

    Returns
    -------
    dict of str to ndarray of shape (N,)
        ``s_dot``, ``F``, ``N``, ``V1``, ``V2``, ``e_u``, ``e_r``, ``r_d``, ``r_d_dot``,
        ``u_dot`` (= F/m), ``s1``, ``y1``, ``psi``, ``delta``, ``heading_error``.
    """
    fs = frenet_state(x, y, theta, s, path)
    shape = fs.s1.shape
    u, r, u_d, u_d_dot, u_d_ddot = (np.broadcast_to(np.asarray(v, dtype=float), shape)
                                    for v in (u, r, u_d, u_d_dot, u_d_ddot))
    F, N, v1, v2, e_u, e_r, r_d, r_d_dot, a, s_dot, delta, error = dynamic_law(
        fs.errors, u, r, u_d, u_d_dot, u_d_ddot, m, Iz, path_following_params(gains))
    return {
        "s_dot": s_dot, "F": F, "N": N, "V1": v1, "V2": v2, "e_u": e_u, "e_r": e_r, "r_d": r_d,
        "r_d_dot": r_d_dot, "u_dot": a, "s1": fs.s1, "y1": fs.y1, "psi": fs.psi, "delta": delta,
        "heading_error": error,
    }
