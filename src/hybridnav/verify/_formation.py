"""``formation_follower`` verified: the followers of a scene in one joint set, behind leaders
that are followers themselves or whose speeds lie in boxes.

The follower's controller is sampled (``period`` Ts, zero-order hold), so its closed loop is a
map from one sample to the next, enclosed here sample by sample from the definition's own laws
(:data:`hybridnav.controllers.formation.FORMATION_FOLLOWER`, lowered to intervals and, for the
Jacobian, to interval Taylor series of order 0 with derivatives):

- **state** at sample ``t_k = k Ts``: per follower its pose, its integrated commands
  ``(v_c2, omega_c2)``, a copy of its leader's pose when the leader is not a follower, and when it
  leads another its applied speeds over the period's last two steps (what its followers perceive),
  all followers in one joint set (:class:`_Joint`); each supervisor's state is discrete (one value
  per sample, the cycle tables of the definition's parameters);
- **inputs** for a leader that is not a follower, drawn afresh at every sample from boxes: its applied speeds over each
  simulator step ``dt`` of the period (the *leader box*), the speeds the follower perceives (the
  engine's snapshot: the leader's speeds over the last step) and the previous step's (their
  finite difference over ``dt`` is the perceived acceleration), and the additive disturbance on
  the follower's applied ``(v, omega)`` per step. Drawing the perceived speeds independently of the
  leader's motion over-approximates the engine (where they are the same numbers): sound;
- **one sample**: the supervisor's cycle, the sliding-mode law (``tracking_flow``), the exact
  unicycle motion of both robots under constant speeds over each step
  (``p + v tau sinc(omega tau / 2) (cos, sin)(theta + omega tau / 2)``), ``z + Ts zdot``;
- **sets**: parallelepipeds ``c + A r`` (Lohner's method on the mean-value form
  ``F(c) + J([X]) (X - c)``, ``J`` by automatic differentiation of the law code, block lower
  triangular over the followers; the new ``A`` too, each follower's block the midpoint of its
  block of ``J A`` or its QR factor's ``Q`` when ill-conditioned, with column pivoting and, for a
  follower whose wheels saturate, its commands' scale as the first column, :func:`_block_basis`); where the
  Jacobian cannot be formed (a saturation kink inside the set) the natural interval image;
- **sonar case** (what the supervisor reads): the leader and the world must leave case 1 ("move
  ahead", bearing offset 0) or case 6 (a reading within the sensitivity sphere: stop) proved at
  every sample: every sonar is farther than ``detect_range`` (plus the noise bound) from every
  obstacle and wall, the leader's centre within ``leader_range``, and the leader's body, whose
  echoes the law recognises, read beyond the sphere or within it (case 6). The other robots'
  bodies may select the bearing-offset cases 2-5 or case 6 (:func:`_possible_cases`); each
  offset the cycle tables may rest in is a *branch*, and stopping one more, run by the
  definition's ``tracking_flow`` or ``stopped_flow`` on readings that give its case (checked on
  the set), and a piece that may take several becomes one piece per branch. Where this cannot be
  shown the enclosure stops and says why (the search branches are not enclosed).

Every follower of a scene is enclosed in the joint set, period by period (:func:`formation_verdicts`):
a leader that is itself a follower moves with its own law there, and its followers read its pose
and speeds as functions of the same set; every other robot is a body with pose boxes per sample
and period (:func:`moved_track`), read by each follower's sonar cases and clearance; a follower
whose enclosure stops (and its followers with it) leaves the set and is from then on a body
within its speed bounds. What the others check a follower against is its enclosure met with the
reach of those bounds from the box they read at each sample (:func:`_within_reach`).

Properties: ``safe`` (clearance to the world's shapes, to the leader's body and to every other
robot's, over the whole period between samples, positive), and the *sliding band*: the first sample from which every
enclosure has ``|s1|, |s2| <= epsilon`` (the surfaces of the law with the nominal references) up
to the horizon, with the distance and bearing errors' bounds at the horizon.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg

from hybridnav.laws import lower
from hybridnav.verify._interval import PI, IVal, NotSmooth, as_ival, components, stack_bounds, sum_axis, unary
from hybridnav.verify._jet import Jet
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.verify._reach import Envelope
from hybridnav.verify._system import Box, split_counts

__all__ = ["FollowerBounds", "FollowerEnclosure", "SpeedBounds", "Track", "formation_verdicts",
           "robot_speeds", "verify_follower"]

N_STATE = 8  # x, y, theta, v_c2, omega_c2, leader x, y, theta
_MAX_CONDITION = 1e3  # of a set's basis, beyond which it is re-orthogonalised
_INV_9_FACTORIAL = 1.0 / 362880.0
_UNIT = 2.0**-53  # unit roundoff of binary64
_TINY = float(np.finfo(float).tiny)  # bounds a product's or sum's absolute rounding on underflow
_TRACKING, _STOPPED = 0.0, 1.0  # the supervisor tables' mode indices enclosed (hybridnav.des.formation.MODES)
_MODE_NAMES = {_TRACKING: "tracking", _STOPPED: "stopped"}
_MAX_PIECES = 512  # of a follower's set, beyond which the sonar cases' branches are not enclosed
_SATURATED = 1e-9  # relative: commands scaled down by feasible by more than this are saturated
_PINV_RCOND = 1e-3  # relative cut of the singular values a follower's basis carries of its leader's (see _block_basis)


@dataclass(frozen=True)
class SpeedBounds:
    """Bounds on a robot's applied speeds over each simulator step (at rest before the first).

    Attributes
    ----------
    lo, hi : ndarray of shape (S, 2)
        ``(v, omega)`` bounds (m/s, rad/s) over the steps ``0 .. S - 1``.
    source : str
        How they were obtained (the ``verify.leader`` entry, the robot's ``open_loop`` table, its
        limits, or its own enclosure).
    ends : str or None
        Why they stop after ``S`` steps (the robot's own enclosure stopped), None when they cover
        the horizon.
    """

    lo: np.ndarray
    hi: np.ndarray
    source: str
    ends: str | None = None

    @classmethod
    def constant(cls, v: Sequence[float], omega: Sequence[float], steps: int, source: str) -> SpeedBounds:
        """The same box ``v x omega`` over ``steps`` steps."""
        lo = np.tile(np.array([v[0], omega[0]], float), (steps, 1))
        hi = np.tile(np.array([v[1], omega[1]], float), (steps, 1))
        return cls(lo, hi, source)

    @property
    def steps(self) -> int:
        return int(self.lo.shape[0])

    def at(self, step: int) -> tuple[list[float], list[float]]:
        """``([v_lo, omega_lo], [v_hi, omega_hi])`` over ``step`` (zero before the first)."""
        if step < 0:
            return [0.0, 0.0], [0.0, 0.0]
        return [float(a) for a in self.lo[step]], [float(a) for a in self.hi[step]]

    def hull(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The ``v`` and ``omega`` intervals over every step."""
        lo, hi = np.min(self.lo, axis=0), np.max(self.hi, axis=0)
        return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


@dataclass(frozen=True)
class FollowerBounds:
    """The uncertainties of one follower's analysis.

    Attributes
    ----------
    leader : SpeedBounds or None
        The leader's applied speeds; None for a leader enclosed jointly with the follower (a
        follower itself, whose speeds are then functions of the joint set).
    disturbance : (float, float)
        Bounds ``b_v, b_omega`` of the additive disturbance on the follower's applied speeds.
    noise : float
        Bound on the sonar reading noise (m).
    """

    leader: SpeedBounds | None
    disturbance: tuple[float, float] = (0.0, 0.0)
    noise: float = 0.0


@dataclass(frozen=True)
class FollowerEnclosure:
    """What the enclosure of one follower computed (:meth:`_Member.result`).

    Attributes
    ----------
    envelope : Envelope
        Follower pose boxes over each period (``x, y, theta``), ``boxes`` per piece.
    leader_clearance : float
        Lower bound of ``|p_follower - p_leader| - r_follower - r_leader`` over the enclosure.
    band_time : float or None
        First sample from which every later sample's ``|s1|, |s2| <= epsilon`` (None: not
        proved by the horizon).
    final_errors : (float, float)
        Bounds on ``|d_d - d|`` and ``|psi_d - psi|`` (rad) at the last sample.
    lohner_steps, natural_steps : int
        Samples enclosed by the mean-value form and by the natural interval image.
    track : Track
        The follower's pose boxes at the samples and over the periods (hulls of the pieces).
    speeds : SpeedBounds
        The follower's applied speeds (the law's, disturbed) over each enclosed step: the
        leader motion of its own followers.
    """

    envelope: Envelope
    leader_clearance: float
    band_time: float | None
    final_errors: tuple[float, float]
    lohner_steps: int
    natural_steps: int
    track: Track
    speeds: SpeedBounds


@dataclass(frozen=True)
class Track:
    """Pose boxes of one robot at the samples ``k Ts`` and over each period.

    Attributes
    ----------
    sample_lo, sample_hi : ndarray of shape (K + 1, 3)
        ``x, y, theta`` at ``t = 0, Ts, ..., K Ts``.
    period_lo, period_hi : ndarray of shape (K, 3)
        Over ``[k Ts, (k + 1) Ts]``.
    radius : float
        The robot's body radius (m).
    """

    sample_lo: np.ndarray
    sample_hi: np.ndarray
    period_lo: np.ndarray
    period_hi: np.ndarray
    radius: float

    @property
    def periods(self) -> int:
        return int(self.period_lo.shape[0])


def robot_speeds(scenario: Any, index: int, group: Any, steps: int, dt: float) -> SpeedBounds:
    """The applied speeds of ``robots[index]``, a robot not enclosed here, over ``steps`` steps.

    An ``open_loop`` robot without rate limits whose table values are within its limits: the
    table's value at each step's time (at a step within 1e-9 s of a row's start, where the
    engine's clock may fall on either side, both rows' hull); any other robot: its model's
    ``±v_max``, ``±omega_max``; either widened by the robot's ``verify.disturbance`` bound.

    Raises
    ------
    ValueError
        No bound can be derived (a robot without finite limits).
    """
    robot, config = scenario.spec.robots[index], scenario.controllers[index]
    limits = group.model.params
    vspec = scenario.spec.verify
    dist = vspec.disturbance.get(robot.name) if vspec is not None else None
    b = np.array([dist.v, dist.omega] if dist is not None else [0.0, 0.0])
    also = " and its disturbance bound" if dist is not None else ""
    if getattr(config, "type", None) == "open_loop" and not (math.isfinite(limits.accel_max)
                                                              or math.isfinite(limits.alpha_max)):
        (v_lo, v_hi), (w_lo, w_hi) = _table_steps(config.v, steps, dt), _table_steps(config.omega, steps, dt)
        v = (float(np.min(v_lo, initial=0.0)), float(np.max(v_hi, initial=0.0)))
        w = (float(np.min(w_lo, initial=0.0)), float(np.max(w_hi, initial=0.0)))
        if max(abs(v[0]), abs(v[1])) <= limits.v_max and max(abs(w[0]), abs(w[1])) <= limits.omega_max \
                and _wheels_allow(limits, v, w):
            return SpeedBounds(np.stack([v_lo, w_lo], axis=1) - b, np.stack([v_hi, w_hi], axis=1) + b,
                               f"the open_loop table of {robot.name!r}{also}")
    if not (math.isfinite(limits.v_max) and math.isfinite(limits.omega_max)):
        raise ValueError(f"the speeds of {robot.name!r} are unbounded (no v_max/omega_max)")
    return SpeedBounds.constant((-limits.v_max - b[0], limits.v_max + b[0]),
                                (-limits.omega_max - b[1], limits.omega_max + b[1]), steps,
                                f"the limits of {robot.name!r} (v_max, omega_max){also}")


def _table_steps(value: Any, steps: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(lo, hi)`` (each (steps,)) of an ``open_loop`` table's value over each step."""
    from hybridnav.controllers.open_loop import time_table

    times, values = time_table(value)
    t = np.arange(steps) * dt
    last = np.maximum(np.searchsorted(times, t + 1e-9, side="right") - 1, 0)
    first = np.maximum(np.searchsorted(times, t - 1e-9, side="right") - 1, 0)
    lo = np.array([np.min(values[a:b + 1]) for a, b in zip(first, last)])
    hi = np.array([np.max(values[a:b + 1]) for a, b in zip(first, last)])
    return lo, hi


def _wheels_allow(m: Any, v: tuple[float, float], w: tuple[float, float]) -> bool:
    """Every corner of the box within the wheel-speed limit (the applied speeds are the commanded)."""
    if not math.isfinite(m.wheel_speed_max):
        return True
    fastest = (max(abs(v[0]), abs(v[1])) + max(abs(w[0]), abs(w[1])) * m.track / 2.0) / m.wheel_radius
    return bool(fastest < m.wheel_speed_max)


# ---------------------------------------------------------------------------------------------
# interval helpers


def _sinc(a: Any) -> Any:
    """``sin(a) / a`` for ``|a| <= 1``: the series to ``a^6`` and the remainder's enclosure
    ``a^8 [-1/9!, 1/9!]`` (alternating series with decreasing terms; the remainder's derivative
    lies in that term's derivative's range too)."""
    s = a * a
    rest = IVal.raw(np.asarray(-_INV_9_FACTORIAL), np.asarray(_INV_9_FACTORIAL))
    return 1.0 - s / 6.0 + s * s / 120.0 - s * s * s / 5040.0 + (s * s) * (s * s) * rest


def _imatmul(a: IVal, b: IVal) -> IVal:
    """Interval matrix product over the last two axes (batched, rigorous sums): for matrices
    larger than a single follower's state, in midpoint-radius form by floating-point products
    (Rump's bound: ``mid(a) mid(b) +- (|mid a| rad b + rad a (|mid b| + rad b) + gamma |mid a|
    |mid b|)``, the radius rounded up), else by the endpoints' products."""
    lo_a, hi_a, lo_b, hi_b = (np.asarray(x) for x in (a.lo, a.hi, b.lo, b.hi))
    k = lo_a.shape[-1]
    if k <= N_STATE or not all(np.all(np.isfinite(x)) for x in (lo_a, hi_a, lo_b, hi_b)):
        prod = IVal.raw(lo_a[..., :, :, None], hi_a[..., :, :, None]) * IVal.raw(lo_b[..., None, :, :],
                                                                              hi_b[..., None, :, :])
        lo, hi = sum_axis(np.asarray(prod.lo), np.asarray(prod.hi), axis=-2)
        return IVal.raw(lo, hi)
    mid_a, mid_b = 0.5 * lo_a + 0.5 * hi_a, 0.5 * lo_b + 0.5 * hi_b
    rad_a = np.nextafter(np.maximum(hi_a - mid_a, mid_a - lo_a), np.inf)  # >= the exact radius about mid
    rad_b = np.nextafter(np.maximum(hi_b - mid_b, mid_b - lo_b), np.inf)
    centre = mid_a @ mid_b
    g = 2.0 * (k + 3) * _UNIT  # bounds every product's and sum's relative rounding, with margin
    abs_a, abs_b = np.abs(mid_a), np.abs(mid_b)
    rad = (abs_a @ rad_b + rad_a @ (abs_b + rad_b) + g * (abs_a @ abs_b)) * (1.0 + g) + (k + 3) * _TINY
    return IVal.raw(np.nextafter(centre - rad, -np.inf), np.nextafter(centre + rad, np.inf))


def _imatvec(a: IVal, v: IVal) -> IVal:
    prod = a * IVal.raw(v.lo[..., None, :], v.hi[..., None, :])
    lo, hi = sum_axis(np.asarray(prod.lo), np.asarray(prod.hi), axis=-1)
    return IVal.raw(lo, hi)


def _inverse_enclosure(basis: np.ndarray, inverse: np.ndarray, blocks: Sequence[tuple[int, int]] = ()) -> IVal:
    """An enclosure of ``inv(inverse)`` (B, n, n), ``basis`` its approximation: with
    ``E = inverse basis - I`` bounded in interval arithmetic, ``inv(inverse) = basis (I + E)^-1``,
    whose entries lie within ``sum_j |basis_ij| eta / (1 - eta)`` of ``basis`` (``eta`` the
    infinity norm of ``E``).

    With ``blocks`` (column ranges, ``inverse`` block lower triangular over them): the exact
    inverse is block lower triangular too, its blocks above the diagonal 0 and its diagonal
    blocks the inverses of ``inverse``'s, each also enclosed on its own (its own ``eta``)."""
    e = _imatmul(IVal.raw(inverse, inverse), IVal.raw(basis, basis)) - np.eye(basis.shape[-1])
    eta = np.max(np.sum(np.maximum(np.abs(e.lo), np.abs(e.hi)), axis=-1), axis=-1)  # (B,)
    if np.any(eta >= 0.5):
        raise NotSmooth("the set's basis is too ill-conditioned")
    delta = np.nextafter(eta / (1.0 - eta) * (1.0 + 1e-12), np.inf)
    rho = np.nextafter(np.sum(np.abs(basis), axis=-1) * delta[:, None] * (1.0 + 1e-12), np.inf)  # (B, n)
    lo, hi = np.nextafter(basis - rho[..., None], -np.inf), np.nextafter(basis + rho[..., None], np.inf)
    if len(blocks) > 1:
        for a, b in blocks:
            lo[:, a:b, b:] = hi[:, a:b, b:] = 0.0
            own = _inverse_enclosure(np.ascontiguousarray(basis[:, a:b, a:b]),
                                     np.ascontiguousarray(inverse[:, a:b, a:b]))
            lo[:, a:b, a:b] = np.maximum(lo[:, a:b, a:b], own.lo)
            hi[:, a:b, a:b] = np.minimum(hi[:, a:b, a:b], own.hi)
    return IVal.raw(lo, hi)


class _FormationNamespace(type(ixp)):  # type: ignore[misc]
    """The interval namespace with ``atan2`` free of its cut on the negative x axis: where ``x < 0``
    surely, ``pi + atan2(-y, -x)`` (the same angle plus ``2 pi`` where ``y < 0``). The formation
    laws read ``atan2`` only through ``wrap_angle(atan2(...) - theta)`` (``relative_state``), which
    is the same for both, and a follower passing behind its leader (the bearing through 180 deg)
    is then enclosed without the interval spanning the whole circle."""

    name = "interval_formation"

    def atan2(self, y: Any, x: Any) -> Any:
        xv = x.value() if isinstance(x, Jet) else as_ival(x)
        if np.all(np.asarray(xv.hi) < 0.0):
            return super().atan2(-y, -x) + PI
        return super().atan2(y, x)

    def take(self, table: np.ndarray, index: Any) -> Any:
        """``table`` at an index that the formation laws form from whole numbers only (the
        supervisor state, the case and the validity: ``(8 q + c) 2 + v``, or a table's entry),
        so it is a whole number: where its enclosure holds exactly one (it is widened by the
        outward rounding of exact products), that entry."""
        if isinstance(index, IVal):
            first, last = np.ceil(np.asarray(index.lo)), np.floor(np.asarray(index.hi))
            one = first == last
            if np.any(one):
                index = IVal.raw(np.where(one, first, index.lo), np.where(one, last, index.hi))
        return super().take(table, index)


_FORMATION_XP = _FormationNamespace()


class _JacobianNamespace(_FormationNamespace):
    """The interval namespace for the Jacobian of the sample map (order-0 series with first
    derivatives).

    - ``abs``, ``minimum``, ``maximum`` at a kink inside the set: the value's enclosure and the
      hull of both sides' derivatives (the Clarke hull). Along any segment the function is then
      absolutely continuous with its derivative, where it exists, in that hull, so the
      mean-value inclusion ``F(X) in F(c) + J (X - c)`` still holds;
    - ``sqrt`` of a series whose value reaches 0: its value enclosure and unknown (NaN)
      derivatives, as ``where`` does when undecided. The law computes such roots where a sonar
      ray may miss the leader's body (its echo test), which the continuous outputs do not
      depend on; an output they reach has a non-finite Jacobian and the step falls back to the
      natural interval image.
    """

    name = "interval_jacobian"

    def abs(self, a: Any) -> Any:
        if isinstance(a, Jet) and a.order == 0 and np.any((a.lo[0, :, 0] < 0.0) & (a.hi[0, :, 0] > 0.0)):
            return self._kink(a, -a, np.maximum(np.maximum(-a.hi[0, :, 0], a.lo[0, :, 0]), 0.0),
                              np.maximum(-a.lo[0, :, 0], a.hi[0, :, 0]), a.lo[0, :, 0] >= 0.0, a.hi[0, :, 0] <= 0.0)
        return super().abs(a)

    def minimum(self, a: Any, b: Any) -> Any:
        if isinstance(a, Jet) or isinstance(b, Jet):
            a, b = _lift(a, b)
            if a.order == 0:
                return self._kink(a, b, np.minimum(a.lo[0, :, 0], b.lo[0, :, 0]),
                                  np.minimum(a.hi[0, :, 0], b.hi[0, :, 0]), pick_a=a.hi[0, :, 0] <= b.lo[0, :, 0],
                                  pick_b=b.hi[0, :, 0] <= a.lo[0, :, 0])
        return super().minimum(a, b)

    def maximum(self, a: Any, b: Any) -> Any:
        if isinstance(a, Jet) or isinstance(b, Jet):
            a, b = _lift(a, b)
            if a.order == 0:
                return self._kink(a, b, np.maximum(a.lo[0, :, 0], b.lo[0, :, 0]),
                                  np.maximum(a.hi[0, :, 0], b.hi[0, :, 0]), pick_a=a.lo[0, :, 0] >= b.hi[0, :, 0],
                                  pick_b=b.lo[0, :, 0] >= a.hi[0, :, 0])
        return super().maximum(a, b)

    @staticmethod
    def _kink(a: Jet, b: Jet, value_lo: np.ndarray, value_hi: np.ndarray, pick_a: Any, pick_b: Any) -> Jet:
        """A series with the given value and the derivatives of ``a`` where ``pick_a``, of ``b``
        where ``pick_b``, the hull of both elsewhere."""
        B = a.lo.shape[1]
        pa = np.broadcast_to(np.asarray(pick_a), (B,))[None, :, None]
        pb = np.broadcast_to(np.asarray(pick_b), (B,))[None, :, None]
        lo = np.where(pa, a.lo, np.where(pb, b.lo, np.minimum(a.lo, b.lo)))
        hi = np.where(pa, a.hi, np.where(pb, b.hi, np.maximum(a.hi, b.hi)))
        lo[0, :, 0], hi[0, :, 0] = value_lo, value_hi
        return Jet(lo, hi)

    def sqrt(self, a: Any) -> Any:
        if isinstance(a, Jet) and a.order == 0 and np.any(a.lo[0, :, 0] <= 0.0):
            value = unary("sqrt", IVal.raw(np.maximum(a.lo[0, :, 0], 0.0), np.maximum(a.hi[0, :, 0], 0.0)))
            lo = np.full_like(a.lo, np.nan)
            hi = np.full_like(a.hi, np.nan)
            lo[0, :, 0], hi[0, :, 0] = value.lo, value.hi
            return Jet(lo, hi)
        return super().sqrt(a)


def _lift(a: Any, b: Any) -> tuple[Jet, Jet]:
    return (a, a._lift(b)) if isinstance(a, Jet) else (b._lift(a), b)


_JACOBIAN_XP = _JacobianNamespace()


# ---------------------------------------------------------------------------------------------
# the sample map


class _JointMap:
    """One period of the closed loop of every enclosed follower (their joint state, see
    :class:`_Joint`), on intervals (``IVal``) or order-0 Jets with derivatives."""

    def __init__(self, members: Sequence[_Member], dt: float, ts: float, substeps: int):
        from hybridnav.controllers.formation import stopped_flow, tracking_flow

        self.members = members
        self.flows = {mode: (lower(flow, _FORMATION_XP), lower(flow, _JACOBIAN_XP))
                      for mode, flow in ((_TRACKING, tracking_flow), (_STOPPED, stopped_flow))}
        self.dt, self.ts, self.m = dt, ts, substeps

    def perceived(self, mb: _Member, s: Sequence[Any], u: Sequence[Any]) -> tuple[Any, Any, Any, Any]:
        """What ``mb`` perceives of its leader's speeds: over the last step and the step before
        (the joint leader's memory columns, else the inputs)."""
        if mb.lead is None:
            return u[mb.uoff], u[mb.uoff + 1], u[mb.uoff + 2], u[mb.uoff + 3]
        a = mb.lead.memory
        return s[a], s[a + 1], s[a + 2], s[a + 3]

    def leader(self, mb: _Member, s: Sequence[Any], u: Sequence[Any]) -> tuple[Any, ...]:
        """The engine's leader tuple (pose, speeds, their finite differences over ``dt``) of ``mb``."""
        pv, pw, qv, qw = self.perceived(mb, s, u)
        lx = mb.copy if mb.lead is None else mb.lead.off
        return s[lx], s[lx + 1], s[lx + 2], pv, pw, (pv - qv) / self.dt, (pw - qw) / self.dt

    def __call__(self, s: Sequence[Any], u: Sequence[Any], t: float, states: Sequence[tuple[float, float]],
                 readings: Sequence[Sequence[float]]) -> tuple[Any, ...]:
        """The next sample's joint state (``s``'s type) from the joint state ``s``, the inputs
        ``u``, each member's supervisor state before the cycle with the mode it rests in and its
        sonar readings (6)."""
        out: list[Any] = list(s)
        for mb, state, ring in zip(self.members, states, readings):
            for col, value in self.member(mb, s, u, t, state, ring).items():
                out[col] = value
        return tuple(out)

    def local(self, mb: _Member) -> tuple[list[int], list[int]]:
        """The state and input columns ``mb``'s next state reads: its own, its joint leader's pose
        and memory."""
        cols = list(range(mb.off, mb.off + mb.width))
        if mb.lead is not None:
            cols += [mb.lead.off + j for j in range(3)] + [mb.lead.memory + j for j in range(4)]
        return cols, list(range(mb.uoff, mb.uoff + mb.n_input))

    def member(self, mb: _Member, s: Sequence[Any], u: Sequence[Any], t: float, state: tuple[float, float],
               ring: Sequence[float]) -> dict[int, Any]:
        """``mb``'s columns of the next sample's state (column to value) under the definition's
        flow of the branch's mode (``state``: the supervisor's state before the cycle and the mode
        it rests in); ``s``, ``u`` need hold only its :meth:`local` columns."""
        dt, ts, o = self.dt, self.ts, mb.off
        q, mode = state
        flow = self.flows[mode][isinstance(s[o], Jet)]
        x = (s[o], s[o + 1], s[o + 2])
        z = (s[o + 3], s[o + 4], q, 1.0, 1.0, 0.0)
        y = mb.definition.perceived({"range_ring": tuple(ring), "leader": self.leader(mb, s, u), "time": t})
        f = flow(x, z, y, mb.p)
        v, w = f[0], f[1]
        fx, fy, fth = x
        out: dict[int, Any] = {}
        if mb.lead is None:
            lx, ly, lth = s[mb.copy], s[mb.copy + 1], s[mb.copy + 2]
        applied = []
        for j in range(self.m):
            if mb.lead is None:
                lv, lw, dv, dw = u[mb.uoff + 4 + 4 * j: mb.uoff + 8 + 4 * j]
                lx, ly, lth = _unicycle(lx, ly, lth, lv, lw, dt)
            else:
                dv, dw = u[mb.uoff + 2 * j], u[mb.uoff + 2 * j + 1]
            applied.append((v + dv, w + dw))
            fx, fy, fth = _unicycle(fx, fy, fth, applied[-1][0], applied[-1][1], dt)
        out.update(zip(range(o, o + 5), (fx, fy, fth, s[o + 3] + ts * f[2], s[o + 4] + ts * f[3])))
        if mb.lead is None:
            out.update(zip(range(mb.copy, mb.copy + 3), (lx, ly, lth)))
        if mb.memory is not None:  # the speeds its own followers perceive at the next sample
            a = mb.memory
            before = applied[-2] if self.m >= 2 else (s[a], s[a + 1])
            out.update(zip(range(a, a + 4), (*applied[-1], *before)))
        return out


def _unicycle(x: Any, y: Any, theta: Any, v: Any, w: Any, tau: float) -> tuple[Any, Any, Any]:
    """Exact motion under constant ``(v, w)`` for ``tau``."""
    half = 0.5 * tau * w
    chord = v * tau * _sinc(half)
    mid = theta + half
    return x + chord * ixp.cos(mid), y + chord * ixp.sin(mid), theta + tau * w


# ---------------------------------------------------------------------------------------------
# the enclosure


class _Member:
    """One follower of a joint enclosure (:class:`_Joint`): its laws' parameters, its columns of
    the joint state and inputs, and what is recorded of it period by period (envelope, applied
    speeds, the verdict's bounds) until it stops.

    ``lead`` is the member of its leader when that leader is enclosed jointly (its pose and
    memory columns are the leader motion), else None: a copy of the leader's pose moved by
    ``bounds.leader``'s speeds, perceived as inputs drawn from the same boxes.
    """

    def __init__(self, name: str, group: Any, leader_group: Any, world: Any, sensor: Any, pose_box: Box,
                 leader_start: Box, horizon: float, dt: float, bounds: FollowerBounds,
                 lead: _Member | None = None):
        self.unsupported: str | None = None
        self.name, self.lead = name, lead
        p = self.p = group.controller.params
        self.ts = ts = float(p.period)
        self.m = m = int(round(ts / dt))
        self.group, self.world, self.sensor, self.bounds, self.dt = group, world, sensor, bounds, dt
        self.definition = group.controller.definition
        self.pose_box, self.leader_start, self.horizon = pose_box, leader_start, horizon
        if m < 1 or abs(m * dt - ts) > 1e-9 * ts:
            self.unsupported = f"controller.period {ts:g} is not a whole number of sim.dt {dt:g}"
            return
        if np.min(sensor.max_range) < p.detect_range:
            self.unsupported = f"a sonar's max_range {np.min(sensor.max_range):g} is below supervisor.detect_range"
            return
        self.readings_far = tuple(float(r) for r in sensor.max_range)
        self.tables = _tables(group)
        self.cycle = lower(_supervisor_cycle(), _FORMATION_XP)
        self.r_f = float(group.model.radius)
        self.r_l = float(leader_group.model.radius)
        self.echoes_known = abs(float(p.leader_radius) - self.r_l) <= 1e-12 \
            and bounds.noise <= float(p.echo_tolerance) - 1e-6
        self.led = False  # whether a member follows it (it then carries its memory columns)
        self.off = self.uoff = 0
        self.copy: int | None = None
        self.memory: int | None = None
        self.states: frozenset[int] = frozenset({int(self.tables.initial)})
        self.steps = int(math.floor(horizon / ts + 1e-9))
        self.k = 0
        self.t0s: list[float] = []
        self.los: list[np.ndarray] = []
        self.his: list[np.ndarray] = []
        self.end_los: list[np.ndarray] = []
        self.end_his: list[np.ndarray] = []
        self.boxes: list[tuple[np.ndarray, np.ndarray]] = []
        self.speed_lo: list[np.ndarray] = []
        self.speed_hi: list[np.ndarray] = []
        self.offsets: set[float] = set()
        self.modes: list[tuple[str, ...]] = []  # the modes each period may be in
        self.reason: str | None = None
        self.leader_clearance = math.inf
        self.band_from: float | None = None
        self.final = (math.inf, math.inf)
        self.lohner = self.natural = self.branched = 0
        self.max_pieces = 1
        self.seconds = 0.0

    @property
    def done(self) -> bool:
        return self.reason is not None or self.k >= self.steps

    @property
    def width(self) -> int:
        """Its columns of the joint state: pose and commands, the leader's pose copy, its memory."""
        return 5 + 3 * (self.lead is None) + 4 * self.led

    @property
    def n_input(self) -> int:
        """Its inputs per period: the perceived speeds and the leader's per step for a copied
        leader, then the disturbance per step."""
        return (4 + 4 * self.m) if self.lead is None else 2 * self.m

    def view(self, X: IVal) -> IVal:
        """Its classic state ``(B, 8)`` in ``X`` (B, n): pose, commands, the leader's pose."""
        o = self.off
        lx = self.copy if self.lead is None else self.lead.off
        cols = [o, o + 1, o + 2, o + 3, o + 4, lx, lx + 1, lx + 2]
        return IVal.raw(np.asarray(X.lo)[:, cols], np.asarray(X.hi)[:, cols])

    def _readings(self, X: IVal, u: Sequence[IVal], t: float, q: int, case: int) -> tuple[float, ...] | None:
        """Sonar readings for which the definition's cycle from state ``q`` gives ``case`` with valid
        readings on the whole set ``X`` (B, 8; ``u`` the perceived speeds): none within
        ``detect_range`` for case 1, else both sonars of the case's pair at one reading between the
        sphere and ``detect_range``, where it is surely not the leader's echo (a few such readings
        tried, each checked on the set by the definition's ``supervisor_cycle``: its case, state and
        offset as points); None when none does. Case 1 needs no check: with no reading within
        ``detect_range`` and the leader within ``leader_range`` (proved before) the case rule moves
        ahead."""
        p = self.p
        far = self.readings_far
        if case == 1:  # no detection, the leader within leader_range (proved): case 1 whatever the echoes
            return far
        candidates = []
        if case == 6:  # one reading within the sphere (never taken for the leader's echo there)
            for f in (0.5, 0.25, 0.75):
                candidates.append((f * p.sphere, *far[1:]))
        else:
            a, b = (int(j) for j in p.pairs[case - 1])
            for f in (0.5, 0.25, 0.75, 0.1, 0.9):
                r = p.sphere + f * (p.detect_range - p.sphere)
                candidates.append(tuple(r if j in (a, b) else far[j] for j in range(len(far))))
        s = components(X.lo, X.hi)
        leader = (s[5], s[6], s[7], u[0], u[1], (u[0] - u[2]) / self.dt, (u[1] - u[3]) / self.dt)
        target = float(self.tables.cycle_next[(q * 8 + case) * 2 + 1])
        z = (s[3], s[4], float(q), 1.0, 1.0, 0.0)
        for readings in candidates:
            y = self.definition.perceived({"range_ring": readings, "leader": leader, "time": t})
            out = self.cycle(s[:3], z, y, p)
            after, got, offset = as_ival(out[0]), as_ival(out[1]), as_ival(out[4])
            if all(np.all(np.asarray(v.lo) == want) and np.all(np.asarray(v.hi) == want)
                   for v, want in ((after, target), (got, case), (offset, self.tables.state_offset[int(target)]))):
                return readings
        return None

    def branches(self, X8: IVal, u: Sequence[IVal], t: float, others: dict[str, tuple[np.ndarray, np.ndarray, float]]
                 ) -> tuple[dict[tuple[float, float], tuple[int, tuple[float, ...], np.ndarray]], set[int]] | str:
        """The branches the supervisor may take at this sample, by ``(mode, bearing offset)``
        (tracking with its offset, or stopped: case 6, a reading within the sensitivity sphere),
        each with the state before, the readings its law runs on and the pieces (B,) that may take
        it; and the states after. Or why not enclosed (see the module notes)."""
        p, tables = self.p, self.tables
        why, leader_stop, leader_sure = _case_one(X8, p, self.sensor, self.world, self.r_l, self.bounds.noise,
                                                  self.echoes_known)
        if why is not None:
            return f"at t = {t:g} s the sonar case may differ from 1 ({why}); the search and " \
                   "bearing-offset branches of the supervisor are not enclosed"
        possible, sure_stop = _possible_cases(X8, p, others, self.bounds.noise, self.r_l)
        possible[:, 5] |= leader_stop
        possible[:, :5] &= ~(sure_stop | leader_sure)[:, None]  # a reading surely within the sphere: case 6
        found: dict[tuple[float, float], tuple[int, int, np.ndarray]] = {}  # (mode, offset): (state before, case, pieces)
        after_states = set()
        for q in sorted(self.states):
            for case in range(1, 7):
                pieces = possible[:, case - 1]
                if not pieces.any():
                    continue
                after = int(tables.cycle_next[(q * 8 + case) * 2 + 1])
                mode = float(tables.state_mode[after])
                if mode not in (_TRACKING, _STOPPED):
                    return f"at t = {t:g} s the supervisor may rest in a state that neither tracks nor stops " \
                           f"(case {case})"
                after_states.add(after)
                offset = (mode, float(tables.state_offset[after]) if mode == _TRACKING else 0.0)
                if offset in found:
                    q0, c0, seen = found[offset]
                    found[offset] = (q0, c0, seen | pieces)
                else:
                    found[offset] = (q, case, pieces.copy())
        out = {}
        for offset, (q, case, pieces) in found.items():
            sub = np.flatnonzero(pieces)
            readings = self._readings(IVal.raw(np.asarray(X8.lo)[sub], np.asarray(X8.hi)[sub]),
                                      [IVal.raw(np.broadcast_to(a.lo, pieces.shape)[sub],
                                                np.broadcast_to(a.hi, pieces.shape)[sub]) for a in u], t, q, case)
            if readings is None:
                return f"at t = {t:g} s no readings give case {case} on the whole set (the leader's echo may " \
                       "be among them)"
            out[offset] = (q, readings, pieces)
        return out, after_states

    def result(self) -> tuple[FollowerEnclosure, str | None]:
        """The enclosure so far and why it stopped (None: the horizon)."""
        reason = self.reason
        modes = tuple(self.modes)
        env = Envelope(("x", "y", "theta"), np.array(self.t0s), np.array(self.t0s) + self.ts,
                       np.array(self.los).reshape(-1, 3), np.array(self.his).reshape(-1, 3),
                       np.array(self.end_los).reshape(-1, 3), np.array(self.end_his).reshape(-1, 3), modes,
                       tuple(self.boxes), self.horizon, reason is None and self.k >= self.steps, reason,
                       tuple(sorted({m for ms in self.modes for m in ms})), None,
                       {"steps": len(self.t0s), "lohner_steps": self.lohner, "natural_steps": self.natural,
                        "branched_steps": self.branched,
                        "bearing_offsets_deg": sorted(round(math.degrees(o), 6) for o in self.offsets),
                        "pieces": self.max_pieces, "seconds": self.seconds})
        track = Track(np.concatenate([self.pose_box.lo[None], env.end_lo]),
                      np.concatenate([self.pose_box.hi[None], env.end_hi]), env.lo, env.hi, self.r_f)
        speeds = SpeedBounds(np.repeat(np.array(self.speed_lo).reshape(-1, 2), self.m, axis=0),
                             np.repeat(np.array(self.speed_hi).reshape(-1, 2), self.m, axis=0),
                             "its enclosure", None if len(self.t0s) == self.steps else reason)
        return FollowerEnclosure(env, self.leader_clearance, self.band_from, self.final, self.lohner, self.natural,
                                 track, speeds), reason


class _Joint:
    """The followers of a scene enclosed as one set, advanced one period at a time (see the
    module notes): a parallelepiped ``c + A r`` (B pieces) of their joint state, in each
    member's columns its pose and integrated commands ``(v_c2, omega_c2)``, then for a member
    whose leader is not enclosed jointly a copy of the leader's pose, and for a member that leads
    another its *memory*: its applied speeds over the period's last step and the step before
    (what its followers perceive at the next sample, the engine's snapshot and finite
    difference). A follower's leader motion and perceived speeds are thus functions of the same
    set (the leader's pose and speeds stay correlated with the follower's state), not boxes drawn
    afresh every period.

    Each member's supervisor state is a set (the states it may rest in). At each sample the
    possible sonar cases of each piece and member (:func:`_possible_cases`) and the cycle tables
    give the bearing offsets each member may rest in (the *branches*); a piece becomes one piece
    per combination of its members' branches. A member whose checks fail stops here with its
    reason, and the members that follow it (directly or not) with it; their columns are dropped
    from the set (:func:`_project`) and the others go on.
    """

    def __init__(self, members: Sequence[_Member], dt: float, n_split: int = 1):
        self.members = list(members)
        self.dt = dt
        self.ts, self.m = self.members[0].ts, self.members[0].m
        for mb in self.members:
            if mb.lead is not None:
                mb.lead.led = True
        self._assign()
        lo, hi, widths = [], [], []
        for mb in self.members:
            lo += [*mb.pose_box.lo, 0.0, 0.0]
            hi += [*mb.pose_box.hi, 0.0, 0.0]
            widths += [*(mb.pose_box.hi - mb.pose_box.lo), 0.0, 0.0]
            if mb.lead is None:
                lo += list(mb.leader_start.lo)
                hi += list(mb.leader_start.hi)
                widths += [0.0] * 3
            if mb.led:
                lo += [0.0] * 4
                hi += [0.0] * 4
                widths += [0.0] * 4
        counts = np.array(split_counts(n_split, np.array(widths)))
        cut = np.flatnonzero(counts > 1)  # the coordinates split (a grid over at most log2(n_split) of them)
        lo0, hi0 = np.array(lo)[None], np.array(hi)[None]
        if cut.size:
            lo_cut, hi_cut = Box(lo0[0, cut], hi0[0, cut]).split(counts[cut])
            lo0, hi0 = np.repeat(lo0, lo_cut.shape[0], axis=0), np.repeat(hi0, lo_cut.shape[0], axis=0)
            lo0[:, cut], hi0[:, cut] = lo_cut, hi_cut
        B, n = lo0.shape
        self.c = 0.5 * (lo0 + hi0)
        self.A = IVal.raw(np.tile(np.eye(n), (B, 1, 1)), np.tile(np.eye(n), (B, 1, 1)))
        self.R = IVal.raw(lo0 - self.c, hi0 - self.c)
        for mb in self.members:
            mb.max_pieces = B
        self.k = 0

    def _assign(self) -> None:
        """Each member's columns of the state and of the inputs, in order."""
        col = ucol = 0
        for mb in self.members:
            mb.off, mb.uoff = col, ucol
            mb.copy = col + 5 if mb.lead is None else None
            mb.memory = col + 5 + 3 * (mb.lead is None) if mb.led else None
            col += mb.width
            ucol += mb.n_input
        self.fmap = _JointMap(self.members, self.dt, self.ts, self.m)
        self.blocks = [(mb.off, mb.off + mb.width) for mb in self.members]

    @property
    def active(self) -> bool:
        return bool(self.members) and not self.members[0].done

    def hull(self) -> IVal:
        """The pieces' boxes (B, n) at the current sample."""
        return IVal.raw(self.c, self.c) + _imatvec(self.A, self.R)

    def sample_box(self, mb: _Member) -> tuple[np.ndarray, np.ndarray]:
        """The pose box ``(lo (3,), hi (3,))`` of ``mb`` at the current sample (hull over the pieces)."""
        X = self.hull()
        return (np.min(np.asarray(X.lo)[:, mb.off:mb.off + 3], axis=0),
                np.max(np.asarray(X.hi)[:, mb.off:mb.off + 3], axis=0))

    def _inputs(self) -> tuple[list[float], list[float]]:
        """The inputs' box of this period (see :meth:`_Member.n_input`)."""
        lo: list[float] = []
        hi: list[float] = []
        for mb in self.members:
            if mb.lead is None:
                a, b = _inputs(self.k, self.m, mb.bounds)
            else:
                bv, bw = mb.bounds.disturbance
                a, b = [-bv, -bw] * self.m, [bv, bw] * self.m
            lo += a
            hi += b
        return lo, hi

    def _stop(self, reasons: dict[str, str]) -> None:
        """Stop the members named in ``reasons`` (and those that follow them) and drop their columns."""
        t = self.k * self.ts
        stopped = set()
        for mb in self.members:  # leader first: a follower of a stopped member stops with it
            if mb.name in reasons:
                mb.reason = reasons[mb.name]
            elif mb.lead is not None and mb.lead.name in stopped:
                mb.reason = f"at t = {t:g} s the leader's motion is not bounded further (the enclosure of " \
                            f"{mb.lead.name!r} stops)"
            else:
                continue
            stopped.add(mb.name)
        keep = [j for mb in self.members if mb.name not in stopped for j in range(mb.off, mb.off + mb.width)]
        self.members = [mb for mb in self.members if mb.name not in stopped]
        if not self.members:
            self._assign()
            return
        X = self.hull()
        self._assign()
        try:
            self.c, self.A, self.R = _project(self.c, self.A, self.R, np.array(keep, int), self.blocks)
        except (NotSmooth, FloatingPointError, np.linalg.LinAlgError):  # the kept columns' boxes instead
            lo, hi = np.asarray(X.lo)[:, keep], np.asarray(X.hi)[:, keep]
            self.c = 0.5 * (lo + hi)
            eye = np.tile(np.eye(len(keep)), (lo.shape[0], 1, 1))
            self.A = IVal.raw(eye, eye)
            self.R = IVal.raw(np.nextafter(lo - self.c, -np.inf), np.nextafter(hi - self.c, np.inf))

    def step(self, others: dict[str, dict[str, tuple[np.ndarray, np.ndarray, float]]]) -> bool:
        """Enclose the next period of every active member; ``others``: member name to the pose
        boxes ``(lo (3,), hi (3,), radius)`` at this sample of every robot other than it and its
        leader. False when no member goes on (all stopped, or the horizon)."""
        if not self.active:
            return False
        clock = time.process_time()
        members = list(self.members)
        try:
            self._step(others)
        finally:
            spent = (time.process_time() - clock) / max(len(members), 1)
            for mb in members:
                mb.seconds += spent
        self.k += 1
        for mb in self.members:
            mb.k = self.k
        return self.active

    def _step(self, others: dict[str, dict[str, tuple[np.ndarray, np.ndarray, float]]]) -> None:
        k, ts = self.k, self.ts
        t = k * ts
        X = self.hull()
        reasons: dict[str, str] = {}
        for mb in self.members:
            if mb.lead is None and mb.bounds.leader.steps < (k + 1) * self.m:
                reasons[mb.name] = f"at t = {t:g} s the leader's motion is not bounded further " \
                                   f"({mb.bounds.leader.ends})"
        if not (np.all(np.isfinite(X.lo)) and np.all(np.isfinite(X.hi))):
            reasons.update({mb.name: f"the enclosure is unbounded at t = {t:g} s" for mb in self.members})
        if reasons:
            self._stop(reasons)
            if not self.members:
                return
            X = self.hull()
        u_lo, u_hi = self._inputs()
        s = components(X.lo, X.hi)
        u_int = tuple(IVal.raw(np.asarray(a), np.asarray(b)) for a, b in zip(u_lo, u_hi))
        found: dict[str, Any] = {}
        for mb in self.members:
            X8 = mb.view(X)
            got = mb.branches(X8, self.fmap.perceived(mb, s, u_int), t, others[mb.name])
            if isinstance(got, str):
                reasons[mb.name] = got
            else:
                found[mb.name] = got
        while True:  # the pieces of the branches' combinations; a member that would take too many stops
            if reasons:
                self._stop(reasons)
                if not self.members:
                    return
                X = self.hull()
                s = components(X.lo, X.hi)
                u_lo, u_hi = self._inputs()
                u_int = tuple(IVal.raw(np.asarray(a), np.asarray(b)) for a, b in zip(u_lo, u_hi))
                reasons = {}
            combos = _combinations([found[mb.name][0] for mb in self.members], X.lo.shape[0])
            if len(combos) == 0 or sum(len(sub) for sub in combos.values()) <= _MAX_PIECES:
                break
            many = ([mb for mb in self.members if len(found[mb.name][0]) > 1] or self.members)[-1]
            reasons[many.name] = f"at t = {t:g} s the sonar cases' branches would take more than {_MAX_PIECES} " \
                                 "pieces"
        # what is recorded of each member over this period, from the pieces' boxes at the sample
        over: dict[str, IVal] = {}
        for mb in self.members:
            X8 = mb.view(X)
            u4 = self.fmap.perceived(mb, s, u_int)
            s_band = _surfaces(mb.group, X8, u4, t, self.dt)
            mb.band_from = (t if mb.band_from is None else mb.band_from) if s_band <= mb.p.epsilon else None
            mb.final = _errors(mb.p, X8)
            pose_over, applied = _over_period(X8, mb.p, mb.bounds.disturbance)
            if any(mode == _STOPPED for mode, _ in found[mb.name][0]):  # at rest, disturbed
                bv, bw = mb.bounds.disturbance
                applied = (np.minimum(applied[0], [-bv, -bw]), np.maximum(applied[1], [bv, bw]))
            if mb.lead is None:  # the copied leader's speeds over the period's steps
                steps = slice(mb.uoff + 4, mb.uoff + 4 + 4 * self.m, 4)
                lv = IVal.raw(np.asarray(min(u_lo[steps])), np.asarray(max(u_hi[steps])))
                steps = slice(mb.uoff + 5, mb.uoff + 5 + 4 * self.m, 4)
                lw = IVal.raw(np.asarray(min(u_lo[steps])), np.asarray(max(u_hi[steps])))
                leader_over = _moved_over_period(X8, 5, ts, lv, lw)
            else:
                leader_over = over[mb.lead.name]
            over[mb.name] = pose_over
            mb.leader_clearance = min(mb.leader_clearance, _disc_clearance(pose_over, leader_over, mb.r_f + mb.r_l))
            mb.speed_lo.append(applied[0])
            mb.speed_hi.append(applied[1])
            mb.t0s.append(t)
            mb.los.append(np.min(pose_over.lo, axis=0))
            mb.his.append(np.max(pose_over.hi, axis=0))
            mb.boxes.append((np.asarray(pose_over.lo), np.asarray(pose_over.hi)))
            for mode, offset in found[mb.name][0]:
                if mode == _TRACKING:
                    mb.offsets.add(offset)
            mb.modes.append(tuple(sorted({_MODE_NAMES[mode] for mode, _ in found[mb.name][0]})))
            mb.branched += len(found[mb.name][0]) > 1
            mb.states = frozenset(found[mb.name][1])
        self._found = found
        images = [self._image(sub, combo, X, u_lo, u_hi, u_int, t) for combo, sub in combos.items()]
        self.c = np.concatenate([img[0] for img in images])
        self.A = IVal.raw(np.concatenate([img[1].lo for img in images]), np.concatenate([img[1].hi for img in images]))
        self.R = IVal.raw(np.concatenate([img[2].lo for img in images]), np.concatenate([img[2].hi for img in images]))
        keep_lo = np.concatenate([img[3] for img in images])
        keep_hi = np.concatenate([img[4] for img in images])
        for mb in self.members:
            mb.end_los.append(np.min(keep_lo[:, mb.off:mb.off + 3], axis=0))
            mb.end_his.append(np.max(keep_hi[:, mb.off:mb.off + 3], axis=0))
            mb.max_pieces = max(mb.max_pieces, self.c.shape[0])

    def _image(self, sub: np.ndarray, combo: tuple[float, ...], X: IVal, u_lo: Sequence[float], u_hi: Sequence[float],
               u_int: Sequence[IVal], t: float) -> tuple[np.ndarray, IVal, IVal, np.ndarray, np.ndarray]:
        """The next sets of the pieces ``sub`` under one combination of branches (each member's
        offset): ``(c, A, R, keep_lo, keep_hi)`` (``keep``: their boxes, the mean-value set met
        with the natural image)."""
        B = sub.size
        states = [(float(self._found[mb.name][0][o][0]), o[0]) for mb, o in zip(self.members, combo)]
        readings = [self._found[mb.name][0][o][1] for mb, o in zip(self.members, combo)]
        Xs = IVal.raw(np.asarray(X.lo)[sub], np.asarray(X.hi)[sub])
        natural_end = self.fmap(components(Xs.lo, Xs.hi), u_int, t, states, readings)
        nat = IVal.raw(*stack_bounds(natural_end, B))
        A0 = IVal.raw(self.A.lo[sub], self.A.hi[sub])
        R0 = IVal.raw(np.asarray(self.R.lo)[sub], np.asarray(self.R.hi)[sub])
        try:
            c, A, R = _lohner(self.fmap, self.c[sub], A0, R0, Xs, u_lo, u_hi, t, states, readings, self.blocks)
            for mb in self.members:
                mb.lohner += 1
            Xn = IVal.raw(c, c) + _imatvec(A, R)
            return c, A, R, np.maximum(Xn.lo, nat.lo), np.minimum(Xn.hi, nat.hi)
        except (NotSmooth, FloatingPointError):
            keep_lo, keep_hi = np.asarray(nat.lo), np.asarray(nat.hi)
            c = 0.5 * (keep_lo + keep_hi)
            eye = np.tile(np.eye(c.shape[1]), (B, 1, 1))
            for mb in self.members:
                mb.natural += 1
            return c, IVal.raw(eye, eye), IVal.raw(np.nextafter(keep_lo - c, -np.inf),
                                                   np.nextafter(keep_hi - c, np.inf)), keep_lo, keep_hi


def _supervisor_cycle() -> Any:
    from hybridnav.controllers.formation import supervisor_cycle

    return supervisor_cycle


def _possible_cases(X: IVal, p: Any, others: dict[str, tuple[np.ndarray, np.ndarray, float]], noise: float,
                    leader_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The sonar cases 1..6 each piece of ``X`` (B, n) may read from the other robots' bodies
    (``others``: name to the pose box at this sample and radius): ``(B, 6)`` bool, case 6 where a
    reading may fall within the sensitivity sphere; and the pieces (B,) where one surely does.

    A sonar *may* detect a body unless the body is farther than ``detect_range`` plus the noise
    bound from its origin, or off its ray's line by more than the radius, or wholly behind the
    origin. It *surely* detects when its ray surely meets the disc (off the line by less than the
    radius, the origin outside and behind it) nearer than ``detect_range`` minus the noise bound,
    and the leader's body is surely off the ray or farther than that hit plus the noise bound
    and ``echo_tolerance`` (no reading there is taken for the leader's echo). A pair's case is
    possible where one of its sonars may detect (both with ``require_both``); case 1 where pair
    3&4 may detect or no pair surely detects (the case rule then moves ahead, the leader being
    in sight). Any reading is at least the distance from the origin to the body minus the noise
    bound, which rules case 6 out where that exceeds the sphere."""
    B = X.lo.shape[0]
    lo, hi = np.asarray(X.lo), np.asarray(X.hi)

    def column(i: int) -> IVal:
        return IVal.raw(lo[:, i:i + 1], hi[:, i:i + 1])

    x, y, theta = column(0), column(1), column(2)  # (B, 1)
    rx, ry, ra = (np.asarray(p.rays[:, j], float)[None, :] for j in range(3))  # (1, K)
    c, sn = ixp.cos(theta), ixp.sin(theta)
    ox, oy = x + c * rx - sn * ry, y + sn * rx + c * ry  # the sonars' origins (B, K)
    ux, uy = ixp.cos(theta + ra), ixp.sin(theta + ra)
    dx, dy = column(5) - ox, column(6) - oy  # to the leader's centre
    leader_clear = (np.asarray(ixp.abs(dx * uy - dy * ux).lo) > leader_radius) \
        | (np.asarray((dx * ux + dy * uy).hi) + leader_radius < 0.0)
    leader_near = np.asarray((ixp.sqrt(dx * dx + dy * dy) - leader_radius).lo)
    maybe = np.zeros((B, len(p.rays)), bool)
    sure = np.zeros((B, len(p.rays)), bool)
    stop, sure_stop = np.zeros(B, bool), np.zeros(B, bool)
    reach = p.detect_range + noise + float(np.max(np.hypot(p.rays[:, 0], p.rays[:, 1])))  # from the centre
    for name, (blo, bhi, radius) in others.items():
        # a body whose box is farther than any sonar reads from every centre of X: out of reach
        gx = np.maximum(np.maximum(float(blo[0]) - hi[:, 0], lo[:, 0] - float(bhi[0])), 0.0)
        gy = np.maximum(np.maximum(float(blo[1]) - hi[:, 1], lo[:, 1] - float(bhi[1])), 0.0)
        if np.all(np.hypot(gx, gy) * (1.0 - 1e-12) > reach + radius + 1e-9):
            continue
        dx = IVal.raw(np.asarray(float(blo[0])), np.asarray(float(bhi[0]))) - ox
        dy = IVal.raw(np.asarray(float(blo[1])), np.asarray(float(bhi[1]))) - oy
        dist = ixp.sqrt(dx * dx + dy * dy)
        gap = np.asarray((dist - radius - noise).lo)
        off_line = ixp.abs(dx * uy - dy * ux)
        along = dx * ux + dy * uy
        clear = (gap > p.detect_range) | (np.asarray(off_line.lo) > radius) | (np.asarray(along.hi) + radius < 0.0)
        stop |= np.any(~clear & ~(gap > p.sphere), axis=1)
        sure_stop |= np.any(_surely_within(off_line, along, dist, radius, p.sphere - noise), axis=1)
        maybe |= ~clear
        meets = (np.asarray(off_line.hi) < radius) & (np.asarray(along.lo) > 0.0) & (np.asarray(dist.lo) > radius)
        if not np.any(meets):
            continue
        chord = ixp.sqrt(ixp.maximum(radius * radius - off_line * off_line, 0.0))
        hit = np.asarray((along - chord).hi) + noise  # the reading's upper bound
        sure |= meets & (hit < p.detect_range) & (leader_clear | (leader_near > hit + float(p.echo_tolerance)))
    pairs = np.asarray(p.pairs)
    both = p.require_both > 0.5
    cases = np.stack([maybe[:, a] & maybe[:, b] if both else maybe[:, a] | maybe[:, b] for a, b in pairs], axis=1)
    surely = np.stack([sure[:, a] & sure[:, b] if both else sure[:, a] | sure[:, b] for a, b in pairs], axis=1)
    cases[:, 0] |= ~np.any(surely, axis=1)
    return np.concatenate([cases, stop[:, None]], axis=1), sure_stop


def _tables(group: Any) -> Any:
    from hybridnav.controllers.formation import supervisor_tables

    s = group.controller.config.supervisor
    return supervisor_tables(s.automaton, float(s.alpha), s.search)


def _inputs(k: int, m: int, bounds: FollowerBounds) -> tuple[list[float], list[float]]:
    """Input box of sample ``k``: the perceived speed (the leader's over the step before the
    sample), the step before's, then per step of the period the leader's speeds and the
    disturbance. Before the first step the engine's leader is at rest (its speeds 0) and there is
    no acceleration at the start."""
    bv, bw = bounds.disturbance
    step = k * m  # the engine's step index of this sample
    perceived = bounds.leader.at(step - 1)
    previous = bounds.leader.at(step - 2) if step >= 1 else perceived
    lo = perceived[0] + previous[0]
    hi = perceived[1] + previous[1]
    for j in range(step, step + m):
        (vl, wl), (vh, wh) = bounds.leader.at(j)
        lo += [vl, wl, -bv, -bw]
        hi += [vh, wh, bv, bw]
    return lo, hi


def _lohner(fmap: _JointMap, c: np.ndarray, A: IVal, R: IVal, X: IVal, u_lo: Sequence[float],
            u_hi: Sequence[float], t: float, states: Sequence[float], readings: Sequence[Sequence[float]],
            blocks: Sequence[tuple[int, int]]) -> tuple[np.ndarray, IVal, IVal]:
    """One mean-value step in QR coordinates: ``F(X) in F(c) + J_s A R + J_u (U - u_c)`` (the
    sample map with each member's supervisor state and sonar readings; the new basis block lower
    triangular over the members' ``blocks`` of columns, :func:`_block_basis`)."""
    B, n = c.shape
    nu = len(u_lo)
    ulo = np.broadcast_to(np.asarray(u_lo, float), (B, nu))
    uhi = np.broadcast_to(np.asarray(u_hi, float), (B, nu))
    # the Jacobian member by member, with derivatives for the columns each reads only (block sparse)
    J_lo, J_hi = np.zeros((B, n, n + nu)), np.zeros((B, n, n + nu))
    for mb, state, ring in zip(fmap.members, states, readings):
        cols, ucols = fmap.local(mb)
        at = np.array(cols + [n + j for j in ucols])
        jets = Jet.variables(np.concatenate([X.lo[:, cols], ulo[:, ucols]], axis=1),
                             np.concatenate([X.hi[:, cols], uhi[:, ucols]], axis=1), duals=True)
        s_loc: list[Any] = [None] * n
        u_loc: list[Any] = [None] * nu
        for col, jet in zip(cols + [n + j for j in ucols], jets):
            if col < n:
                s_loc[col] = jet
            else:
                u_loc[col - n] = jet
        for col, o in fmap.member(mb, s_loc, u_loc, t, state, ring).items():
            if isinstance(o, Jet):
                J_lo[:, col, at], J_hi[:, col, at] = o.lo[0, :, 1:], o.hi[0, :, 1:]
    if not (np.all(np.isfinite(J_lo)) and np.all(np.isfinite(J_hi))):
        raise NotSmooth("the Jacobian is not finite on the set")
    Js = IVal.raw(J_lo[:, :, :n], J_hi[:, :, :n])
    Ju = IVal.raw(J_lo[:, :, n:], J_hi[:, :, n:])
    uc = 0.5 * (ulo + uhi)
    centre = fmap(components(c, c), components(uc, uc), t, states, readings)
    Fc = IVal.raw(*stack_bounds(centre, B))
    M = _imatmul(Js, A)
    c_new = 0.5 * (Fc.lo + Fc.hi)
    e = (Fc - c_new) + _imatvec(Ju, IVal.raw(ulo - uc, uhi - uc))
    basis, inverse = _block_basis(0.5 * (M.lo + M.hi), np.asarray(R.hi - R.lo), blocks,
                                  lambda i: _scale_direction(fmap.members[i], c_new))
    Binv = IVal.raw(inverse, inverse)
    R_new = _imatvec(_imatmul(Binv, M), R) + _imatvec(Binv, e)
    return c_new, _inverse_enclosure(basis, inverse, blocks), R_new


def _scale_direction(mb: _Member, c: np.ndarray) -> np.ndarray | None:
    """The direction (B, width) in ``mb``'s block of the scale of its speed commands ``(v_c2,
    omega_c2)`` at the new centres ``c`` (B, n), where ``feasible`` scales every centre's commands
    down (its wheels or speeds saturated): the applied speeds then depend on the commands'
    direction only, so the next period's map does not see the set's extent along it; else None."""
    from hybridnav.controllers.formation import feasible
    from hybridnav.laws import numpy_xp

    z = c[:, mb.off + 3:mb.off + 5]
    applied = np.stack(lower(feasible, numpy_xp)(z[:, 0], z[:, 1], mb.p), axis=1)  # (a choice of basis only)
    norm = np.linalg.norm(z, axis=1)
    if not np.all(np.linalg.norm(applied, axis=1) < (1.0 - _SATURATED) * norm):
        return None
    out = np.zeros((c.shape[0], mb.width))
    out[:, 3:5] = z / norm[:, None]
    return out


def _block_basis(mid: np.ndarray, widths: np.ndarray, blocks: Sequence[tuple[int, int]],
                 first: Callable[[int], np.ndarray | None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The new basis (B, n, n) of a Lohner step and its inverse, block lower triangular like
    ``mid`` (B, n, n), the midpoint of ``J A`` (``blocks``: each member's columns, leader first;
    a member depends on its own and its leaders' only).

    Each diagonal block is the member's own basis: ``mid``'s block itself (its shape carried
    without wrapping) while it is well conditioned, else the ``Q`` of its QR factorisation with
    columns in the order of QR with column pivoting of the block scaled by the radii (``widths``
    (B, n) of ``r``), after the direction ``first(i)`` (B, its width) of member ``i`` where given
    (the commands' scale of a saturated member, :func:`_scale_direction`: the set's extent there,
    which the next period's map does not see, is then a coordinate of its own and is not wrapped
    into the others); write it ``mid_ii T_i^-1``.
    An off-diagonal block is ``mid_ij T_j^+`` (pseudo-inverse, small singular values cut), so
    that the new coordinates ``r'_j`` of a member are its own ``T_j r_j``, as if it were alone,
    and a follower carries its correlation with its leaders through theirs; what ``T_j`` does
    not keep of ``r_j`` goes into the follower's own box."""
    B, n, _ = mid.shape
    basis = np.zeros_like(mid)
    kept: list[np.ndarray] = []  # T_j^+ of each block
    for i, (a, b) in enumerate(blocks):
        own = mid[:, a:b, a:b]
        if np.max(np.linalg.cond(own)) > _MAX_CONDITION:
            scaled = own * np.maximum(widths[:, a:b], 1e-300)[:, None, :]
            lead = None if first is None else first(i)
            q = np.empty_like(own)
            for k in range(B):  # the columns in the order of the scaled block's QR with column pivoting
                cols = own[k][:, scipy.linalg.qr(scaled[k], pivoting=True, mode="r")[1]]
                if lead is not None:
                    cols = np.concatenate([lead[k][:, None], cols], axis=1)
                q[k] = np.linalg.qr(cols)[0][:, :b - a]
            basis[:, a:b, a:b] = q
            kept.append(np.linalg.pinv(np.swapaxes(q, 1, 2) @ own, rcond=_PINV_RCOND))
        else:
            basis[:, a:b, a:b] = own
            kept.append(np.tile(np.eye(b - a), (B, 1, 1)))
        for j, (c, d) in enumerate(blocks[:i]):
            if np.any(mid[:, a:b, c:d] != 0.0):
                basis[:, a:b, c:d] = mid[:, a:b, c:d] @ kept[j]
    inverse = np.linalg.inv(basis)
    for i, (a, b) in enumerate(blocks):  # the exact inverse is block lower triangular too
        inverse[:, a:b, b:] = 0.0
    return basis, inverse


def _over_period(X: IVal, p: Any, disturbance: tuple[float, float]) -> tuple[IVal, tuple[np.ndarray, np.ndarray]]:
    """The follower's pose boxes (B, 3) over the whole period from its states ``X`` (B, 8) at
    the sample (:func:`_moved_over_period`) and its applied ``(v, omega)`` bounds ``(lo (2,),
    hi (2,))`` over the period: the law's commands made feasible, disturbed."""
    from hybridnav.controllers.formation import feasible

    s = components(X.lo, X.hi)
    v, w = lower(feasible, ixp)(s[3], s[4], p)
    bv, bw = disturbance
    v = v + IVal.raw(np.asarray(-bv), np.asarray(bv))
    w = w + IVal.raw(np.asarray(-bw), np.asarray(bw))
    speed = IVal.raw(*stack_bounds([v, w], X.lo.shape[0]))
    return _moved_over_period(X, 0, float(p.period), v, w), (np.min(speed.lo, axis=0), np.max(speed.hi, axis=0))


def _moved_over_period(X: IVal, col: int, ts: float, v: IVal, w: IVal) -> IVal:
    """Boxes (B, 3) holding the poses over ``[0, ts]`` of a robot at the poses ``X[:, col:col + 3]``
    (B, n) moving with any speeds in ``v, w``: ``p + [0, ts] V (cos, sin)(Theta)``, ``Theta`` the
    heading's hull over the period (mean value of the integrals)."""
    tau = IVal.raw(np.asarray(0.0), np.asarray(ts))
    x, y, th = components(np.asarray(X.lo)[:, col:col + 3], np.asarray(X.hi)[:, col:col + 3])
    theta = th + tau * w
    return IVal.raw(*stack_bounds([x + tau * v * ixp.cos(theta), y + tau * v * ixp.sin(theta), theta], X.lo.shape[0]))


def _combinations(branches: Sequence[dict[float, tuple[int, tuple[float, ...], np.ndarray]]],
                  B: int) -> dict[tuple[float, ...], np.ndarray]:
    """The pieces (indices into the ``B`` pieces) of each combination of the members' bearing
    offsets (``branches``: per member, offset to its state before, readings and pieces (B,)): a
    piece takes every combination of the offsets its members may take (each member may take at
    least one on every piece: some case is always possible, :func:`_possible_cases`)."""
    groups: dict[tuple[float, ...], list[int]] = {}
    for b in range(B):
        options = [[o for o, (_, _, pieces) in br.items() if pieces[b]] for br in branches]
        for combo in itertools.product(*options):
            groups.setdefault(combo, []).append(b)
    return {combo: np.array(sub, int) for combo, sub in groups.items()}


def _project(c: np.ndarray, A: IVal, R: IVal, keep: np.ndarray,
             blocks: Sequence[tuple[int, int]]) -> tuple[np.ndarray, IVal, IVal]:
    """The sets ``c + A r`` (B pieces of dimension n) on the coordinates ``keep`` (n', the
    columns of the members that go on, closed under their leaders; ``blocks`` their column
    ranges there): the kept rows ``c' + A' r`` re-based on ``mid(A')``'s kept columns (block
    lower triangular, non-singular), ``r' in mid^-1 A' R``."""
    Ak = IVal.raw(np.asarray(A.lo)[:, keep, :], np.asarray(A.hi)[:, keep, :])
    basis = np.ascontiguousarray(0.5 * (Ak.lo + Ak.hi)[:, :, keep])
    inverse = np.linalg.inv(basis)
    for a, b in blocks:
        inverse[:, a:b, b:] = 0.0
    R_new = _imatvec(_imatmul(IVal.raw(inverse, inverse), Ak), R)
    return np.ascontiguousarray(c[:, keep]), _inverse_enclosure(basis, inverse, blocks), R_new


def _disc_clearance(a: IVal, b: IVal, radii: float) -> float:
    dx = IVal.raw(a.lo[:, 0], a.hi[:, 0]) - IVal.raw(b.lo[:, 0], b.hi[:, 0])
    dy = IVal.raw(a.lo[:, 1], a.hi[:, 1]) - IVal.raw(b.lo[:, 1], b.hi[:, 1])
    dist = ixp.sqrt(dx * dx + dy * dy) - radii
    return float(np.min(dist.lo))


def _case_one(X: IVal, p: Any, sensor: Any, world: Any, leader_radius: float, noise: float,
              echoes_known: bool) -> tuple[str | None, np.ndarray, np.ndarray]:
    """Whether the leader and the world leave the sonar case 1 with valid readings for every state
    of ``X`` (B, 8) or 6, a sonar's ray meeting the leader's body within the sensitivity sphere:
    ``(None, may, sure)`` with the pieces (B,) where it may be 6 and where it surely is, else why
    not (see the module notes)."""
    s = components(X.lo, X.hi)
    stop, sure = np.zeros(X.lo.shape[0], bool), np.zeros(X.lo.shape[0], bool)
    dx, dy = s[5] - s[0], s[6] - s[1]
    if not np.all(ixp.sqrt(dx * dx + dy * dy).hi <= p.leader_range):
        return "the leader may be beyond leader_range", stop, sure
    for k, (ox, oy) in enumerate(_sonar_origins(s[0], s[1], s[2], p)):
        ddx, ddy = s[5] - ox, s[6] - oy
        gap = np.asarray((ixp.sqrt(ddx * ddx + ddy * ddy) - leader_radius - noise).lo)
        if not echoes_known and not np.all(gap > p.detect_range):
            return f"sonar {k + 1} may read the leader's body within detect_range (its echoes are not told " \
                   "apart)", stop, sure
        ux, uy = ixp.cos(s[2] + float(p.rays[k, 2])), ixp.sin(s[2] + float(p.rays[k, 2]))
        off, along = ixp.abs(ddx * uy - ddy * ux), ddx * ux + ddy * uy
        may_meet = ~((np.asarray(off.lo) > leader_radius) | (np.asarray(along.hi) + leader_radius < 0.0))
        stop |= may_meet & ~(gap > p.sphere)  # a reading within the sphere is case 6 whoever's it is
        sure |= _surely_within(off, along, ixp.sqrt(ddx * ddx + ddy * ddy), leader_radius, p.sphere - noise)
        if world is not None and not world.is_empty:
            clear = _world_distance(ox, oy, world)
            if not clear > p.detect_range + noise:
                return f"sonar {k + 1} may see an obstacle within detect_range", stop, sure
    return None, stop, sure


def _surely_within(off: IVal, along: IVal, dist: IVal, radius: float, limit: float) -> np.ndarray:
    """Where a ray surely meets a disc (its centre off the ray's line by ``off``, ``along`` it, at
    ``dist`` from the ray's origin, which is outside it) nearer than ``limit``: the hit
    ``along - sqrt(radius^2 - off^2)``."""
    meets = (np.asarray(off.hi) < radius) & (np.asarray(along.lo) > 0.0) & (np.asarray(dist.lo) > radius)
    hit = along - ixp.sqrt(ixp.maximum(radius * radius - off * off, 0.0))
    return meets & (np.asarray(hit.hi) < limit)


def _sonar_origins(x: IVal, y: IVal, theta: IVal, p: Any) -> list[tuple[IVal, IVal]]:
    """Boxes of the sonars' origins ``(x, y)`` for the poses ``x, y, theta`` (any shape)."""
    c, sn = ixp.cos(theta), ixp.sin(theta)
    return [(x + c * float(ray[0]) - sn * float(ray[1]), y + sn * float(ray[0]) + c * float(ray[1])) for ray in p.rays]


def _world_distance(ox: IVal, oy: IVal, world: Any) -> float:
    """Lower bound on the distance from the boxes ``(ox, oy)`` to the world's shapes (1-Lipschitz
    signed distance at the centre minus the half-diagonal)."""
    lo = np.stack([np.asarray(ox.lo), np.asarray(oy.lo)], axis=1)
    hi = np.stack([np.asarray(ox.hi), np.asarray(oy.hi)], axis=1)
    centre = 0.5 * (lo + hi)
    dist, _ = world.signed_distance(centre)
    half = np.hypot(hi[:, 0] - centre[:, 0], hi[:, 1] - centre[:, 1])
    return float(np.min(np.asarray(dist) * (1 - 1e-9) - np.abs(np.asarray(dist)) * 1e-9 - half * (1 + 1e-12)))


def _surfaces(group: Any, X: IVal, u: Sequence[IVal], t: float, dt: float) -> float:
    """Largest ``|s1|, |s2|`` over the sample's set (nominal references)."""
    from hybridnav.controllers.formation import feasible, leader_relative, sliding_mode

    p = group.controller.params
    s = components(X.lo, X.hi)
    leader = (s[5], s[6], s[7], u[0], u[1], (u[0] - u[2]) / dt, (u[1] - u[3]) / dt)
    y = group.controller.definition.perceived({"range_ring": (0.0,) * 6, "leader": leader, "time": t})
    v, w = lower(feasible, ixp)(s[3], s[4], p)
    d, psi, phi, gamma = lower(leader_relative, _FORMATION_XP)(s[:3], y, p)
    _, _, s1, s2 = lower(sliding_mode, _FORMATION_XP)(d, psi, phi, gamma, *leader[3:], v, w, p.distance, p.bearing, p)
    return float(max(np.max(np.abs(as_ival(s1).lo)), np.max(np.abs(as_ival(s1).hi)),
                     np.max(np.abs(as_ival(s2).lo)), np.max(np.abs(as_ival(s2).hi))))


def _errors(p: Any, X: IVal) -> tuple[float, float]:
    from hybridnav.controllers.formation import relative_state

    s = components(X.lo, X.hi)
    d, psi, _, _ = lower(relative_state, _FORMATION_XP)(s[5], s[6], s[7], s[0], s[1], s[2], p.l)
    de = p.distance - d
    pe = ixp.wrap_angle(p.bearing - psi)
    return (float(max(np.max(np.abs(de.lo)), np.max(np.abs(de.hi)))),
            float(max(np.max(np.abs(pe.lo)), np.max(np.abs(pe.hi)))))


# ---------------------------------------------------------------------------------------------
# the other robots


def moved_track(start: Box, speeds: SpeedBounds, periods: int, m: int, dt: float, radius: float) -> Track:
    """The pose boxes of a robot moved from ``start`` by speeds within ``speeds``, per step.

    Each step is the exact unicycle motion under constant speeds (on intervals); over a step the
    box is ``p + [0, dt] V (cos, sin)(theta + [0, dt] W)`` (the mean value of the integrals), a
    period's the hull of its ``m`` steps'.

    Parameters
    ----------
    start : Box
        The start poses.
    speeds : SpeedBounds
        At least ``periods * m`` steps.
    periods, m : int
        Periods and simulator steps per period.
    dt : float
    radius : float
    """
    x, y, th = (IVal.raw(np.asarray(a), np.asarray(b)) for a, b in zip(start.lo, start.hi))
    tau = IVal.raw(np.asarray(0.0), np.asarray(dt))
    samples = [(np.array(start.lo, float), np.array(start.hi, float))]
    over: list[tuple[np.ndarray, np.ndarray]] = []
    for k in range(periods):
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for j in range(k * m, (k + 1) * m):
            (vl, wl), (vh, wh) = speeds.at(j)
            v, w = IVal.raw(np.asarray(vl), np.asarray(vh)), IVal.raw(np.asarray(wl), np.asarray(wh))
            heading = th + tau * w
            box = [x + tau * v * ixp.cos(heading), y + tau * v * ixp.sin(heading), heading]
            lo = np.minimum(lo, [float(b.lo) for b in box])
            hi = np.maximum(hi, [float(b.hi) for b in box])
            x, y, th = _unicycle(x, y, th, v, w, dt)
        over.append((lo, hi))
        samples.append((np.array([float(x.lo), float(y.lo), float(th.lo)]),
                        np.array([float(x.hi), float(y.hi), float(th.hi)])))
    return Track(np.array([a for a, _ in samples]), np.array([b for _, b in samples]),
                 np.array([a for a, _ in over]).reshape(-1, 3), np.array([b for _, b in over]).reshape(-1, 3), radius)


def _within_reach(track: Track, read: Sequence[tuple[np.ndarray, np.ndarray]], reach: np.ndarray) -> Track:
    """``track`` (a follower's enclosure) met with the reach ``reach`` (3,) of its speed bounds over a
    period from the boxes ``read`` ((lo (3,), hi (3,)) at the samples ``0 .. len(read) - 1``, the
    enclosure's own boxes met likewise sample by sample): over period ``k`` and at sample ``k + 1``
    the pose is within ``reach`` of the box at sample ``k``, so a blown-up enclosure is no wider than
    the body it then is."""
    s_lo, s_hi = track.sample_lo.copy(), track.sample_hi.copy()
    p_lo, p_hi = track.period_lo.copy(), track.period_hi.copy()
    for k, (lo, hi) in enumerate(read[:track.periods]):
        s_lo[k], s_hi[k] = np.maximum(s_lo[k], lo), np.minimum(s_hi[k], hi)
        p_lo[k], p_hi[k] = np.maximum(p_lo[k], lo - reach), np.minimum(p_hi[k], hi + reach)
        s_lo[k + 1], s_hi[k + 1] = np.maximum(s_lo[k + 1], lo - reach), np.minimum(s_hi[k + 1], hi + reach)
    return Track(s_lo, s_hi, p_lo, p_hi, track.radius)


def _track_clearance(a: Track, b: Track, periods: int) -> float:
    """Lower bound of the distance between the two bodies over the first ``periods`` periods."""
    if periods == 0:
        return math.inf
    return _disc_clearance(IVal.raw(a.period_lo[:periods], a.period_hi[:periods]),
                           IVal.raw(b.period_lo[:periods], b.period_hi[:periods]), a.radius + b.radius)


def _truncated(env: Envelope, periods: int, reason: str) -> Envelope:
    """The envelope's first ``periods`` periods, incomplete for ``reason``."""
    n = min(periods, env.n_steps)
    return replace(env, t0=env.t0[:n], t1=env.t1[:n], lo=env.lo[:n], hi=env.hi[:n], end_lo=env.end_lo[:n],
                   end_hi=env.end_hi[:n], modes=env.modes[:n], boxes=env.boxes[:n], complete=False, reason=reason,
                   modes_visited=env.modes_visited if n else ())


# ---------------------------------------------------------------------------------------------
# the scenario's verdicts


METHOD = "sampled-data enclosure (Lohner QR, mean-value form), per period"


def verify_follower(scenario: Any, index: int, world: Any, *, n_split: int, horizon: float) -> Any:
    """The :class:`~hybridnav.verify._verdict.RobotVerdict` of the follower ``robots[index]`` (see
    :func:`formation_verdicts`)."""
    return formation_verdicts(scenario, world, n_split=n_split, horizon=horizon)[scenario.spec.robots[index].name]


def formation_verdicts(scenario: Any, world: Any, *, n_split: int, horizon: float) -> dict[str, Any]:
    """The :class:`~hybridnav.verify._verdict.RobotVerdict` of every ``formation_follower``.

    The followers are enclosed in lockstep, one period at a time, leader first: the leader motion
    of a follower whose leader is itself a follower is that leader's enclosure (its applied speeds
    per period), of any other leader its ``verify.leader`` box, ``open_loop`` table or limits
    (:func:`robot_speeds`). Every other robot is a body with pose boxes per sample and per period
    (a follower's from its enclosure, met with the reach of its speed bounds from the sample
    before; any other robot's from its speeds, :func:`moved_track`), from which each follower's
    possible sonar cases are found at every sample. By induction over the samples this is sound:
    the enclosures up to sample ``k`` use the cases possible before ``k`` only. A follower whose
    enclosure stops is ``null`` with its reason, and from then on a body moved within its speed
    bounds; its own followers stop at the next sample.

    ``safe`` covers obstacles, walls and every other robot's body (its leader's included);
    ``details["formation"]`` holds the sliding band's entry time and the error bounds at the
    horizon (``verdict.json``: ``formation``); ``reaches_goal`` is ``None`` (a follower has no
    goal).

    Returns
    -------
    dict of str to RobotVerdict
        Empty without followers.
    """
    from hybridnav.scenario import build_group
    from hybridnav.verify._verdict import RobotVerdict, world_clearance_lower_bound

    spec = scenario.spec
    followers = [i for i, c in enumerate(scenario.controllers) if getattr(c, "type", None) == "formation_follower"]
    if not followers:
        return {}

    def null(reason: str, envelope: Any = None, details: Any = None) -> Any:
        return RobotVerdict(None, None, None, envelope.modes_visited if envelope is not None else (), reason, horizon,
                            METHOD, envelope, details=details)

    def all_null(reason: str) -> dict[str, Any]:
        return {spec.robots[i].name: null(reason) for i in followers}

    copies = [r.name for r in spec.robots if r.count > 1]
    if copies:
        return all_null(f"robots entries with count > 1 ({', '.join(copies)}) are not modelled")
    other_models = [f"{r.name!r} ({r.model})" for r in spec.robots if r.model not in ("unicycle", "diffdrive")]
    if other_models:
        return all_null(f"robot models other than unicycle, diffdrive: {', '.join(other_models)}")
    periods = {float(scenario.controllers[i].period) for i in followers}
    if len(periods) > 1:
        return all_null(f"followers with different periods {sorted(periods)}")
    names = [r.name for r in spec.robots]
    groups = [build_group(r, c, world, scenario.robot_names) for r, c in zip(spec.robots, scenario.controllers)]
    vspec = spec.verify
    dt = float(spec.sim.dt)
    ts = periods.pop()
    m = max(int(round(ts / dt)), 1)
    steps = int(math.floor(horizon / ts + 1e-9))

    def start_box(i: int) -> Box:
        half = vspec.initial_box.get(names[i]) if vspec is not None else None
        return Box.around(spec.robots[i].start, [half.x, half.y, half.theta] if half is not None else [0.0, 0.0, 0.0])

    # every robot that is not a follower: its speeds and its pose boxes
    speeds: dict[int, SpeedBounds] = {}
    tracks: dict[int, Track] = {}
    for i in range(len(names)):
        if i in followers:
            continue
        try:
            speeds[i] = robot_speeds(scenario, i, groups[i], steps * m, dt)
        except ValueError as exc:
            return all_null(str(exc))
        tracks[i] = moved_track(start_box(i), speeds[i], steps, m, dt, float(groups[i].model.radius))

    # the followers, leader first
    order: list[int] = []
    while len(order) < len(followers):
        ready = [i for i in followers if i not in order
                 and (names.index(scenario.controllers[i].leader) not in followers
                      or names.index(scenario.controllers[i].leader) in order)]
        if not ready:  # the loader refuses such scenarios
            return all_null("the followers' leaders form a cycle")
        order += ready
    members: dict[int, _Member] = {}
    stops: dict[int, str] = {}  # followers not enclosed: why
    lboxes: dict[int, Any] = {}
    bounds_of: dict[int, FollowerBounds] = {}
    for i in order:
        config, group = scenario.controllers[i], groups[i]
        leader = names.index(config.leader)
        if math.isfinite(group.model.params.accel_max) or math.isfinite(group.model.params.alpha_max):
            stops[i] = "not supported: rate limits (accel_max, alpha_max)"
            continue
        given = vspec.leader.get(names[i]) if vspec is not None else None
        lead = None
        if given is not None:
            motion: Any = SpeedBounds.constant(given.v, given.omega, steps * m, f"verify.leader.{names[i]}")
        elif leader in followers:
            if leader not in members:
                stops[i] = f"its leader {names[leader]!r} is not enclosed"
                continue
            motion, lead = None, members[leader]  # enclosed jointly
        else:
            motion = speeds[leader]
        lboxes[i] = motion
        dist = vspec.disturbance.get(names[i]) if vspec is not None else None
        noise = (vspec.noise.get(names[i], {}) if vspec is not None else {}).get(config.sensor, 0.0)
        bounds_of[i] = FollowerBounds(motion, (dist.v, dist.omega) if dist is not None else (0.0, 0.0), float(noise))
        member = _Member(names[i], group, groups[leader], world, group.sensors[config.sensor], start_box(i),
                         start_box(leader), horizon, dt, bounds_of[i], lead)
        if member.unsupported is not None:
            stops[i] = f"not supported: {member.unsupported}"
            continue
        members[i] = member

    # all followers in one joint set, period by period: at each sample every robot's box is known
    # (by induction over the samples), so each follower's possible sonar cases read the other
    # robots'. A follower whose enclosure stops is from then on a body moved within its limits
    # (``feasible``'s speed bounds plus the disturbance's) from its last box; its own
    # followers stop with it (their leader's motion is no longer bounded). What the
    # others read of a follower at each sample is its enclosure's box met with that reach of its
    # box at the sample before
    cause = None
    moved: dict[int, tuple[list[Any], list[Any]]] = {}  # sample and period boxes after the stop
    body: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    read: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}  # a follower's sample boxes as the others read them

    def reach_of(i: int) -> np.ndarray:
        p, (bv, bw) = groups[i].controller.params, bounds_of[i].disturbance
        v = min(p.v_max, p.wheel_speed_max * p.wheel_radius) + bv  # feasible's bounds, disturbed
        w = min(p.omega_max, 2.0 * p.wheel_speed_max * p.wheel_radius / p.track) + bw
        return np.array([v * ts, v * ts, w * ts])

    if stops:
        first = min(stops, key=order.index)
        cause = (first, stops[first])
    else:
        joint = _Joint([members[i] for i in order], dt, n_split)
        for k in range(steps):
            for j, mb in members.items():
                if j in moved:
                    body[j] = moved[j][0][-1]
                    continue
                lo, hi = joint.sample_box(mb)
                if j in body:
                    lo, hi = np.maximum(lo, body[j][0] - reach_of(j)), np.minimum(hi, body[j][1] + reach_of(j))
                body[j] = (lo, hi)
                read.setdefault(j, []).append(body[j])
            boxes = {j: (*body[j], mb.r_f) for j, mb in members.items()}
            boxes.update({j: (tr.sample_lo[k], tr.sample_hi[k], tr.radius) for j, tr in tracks.items()})
            joint.step({names[i]: {names[j]: box for j, box in boxes.items()
                                   if j not in (i, names.index(scenario.controllers[i].leader))}
                        for i in order if i not in moved})
            for i in order:
                if i not in moved:
                    if members[i].reason is None:
                        continue
                    moved[i] = ([body[i]], [])
                reach = reach_of(i)
                lo, hi = moved[i][0][-1]
                moved[i][1].append((lo - reach, hi + reach))
                moved[i][0].append((lo - reach, hi + reach))
    encs: dict[int, FollowerEnclosure] = {}
    for i, mb in members.items():
        encs[i], _ = mb.result()
        tracks[i] = _within_reach(encs[i].track, read.get(i, []), reach_of(i))
        if i in moved:
            n = encs[i].envelope.n_steps
            samples, periods = moved[i]
            tr = tracks[i]
            tracks[i] = Track(np.concatenate([tr.sample_lo[:n], [b[0] for b in samples]]),
                              np.concatenate([tr.sample_hi[:n], [b[1] for b in samples]]),
                              np.concatenate([tr.period_lo[:n], np.array([b[0] for b in periods]).reshape(-1, 3)]),
                              np.concatenate([tr.period_hi[:n], np.array([b[1] for b in periods]).reshape(-1, 3)]),
                              tr.radius)
    for i, mb in members.items():
        if mb.lead is not None:
            leader = names.index(scenario.controllers[i].leader)
            lboxes[i] = replace(encs[leader].speeds, source=f"the enclosure of {names[leader]!r}")

    out: dict[str, Any] = {}
    for i in followers:
        enc = encs.get(i)
        if enc is None:
            out[names[i]] = null(stops[i] if cause[0] == i else
                                 f"the formation's enclosure stops at t = 0 s: {names[cause[0]]}: {cause[1]}")
            continue
        p = groups[i].controller.params
        complete = members[i].reason is None and members[i].k >= steps
        (lv, lw) = lboxes[i].hull()
        formation = {"leader_box": {"v": list(lv), "omega": list(lw), "source": lboxes[i].source},
                     "sliding_band": float(p.epsilon),
                     "band_entered_at": enc.band_time if complete else None,
                     "distance_error_bound": enc.final_errors[0] if complete else None,
                     "bearing_error_bound": enc.final_errors[1] if complete else None,
                     "leader_clearance_lower_bound": enc.leader_clearance if math.isfinite(enc.leader_clearance)
                     else None,
                     "bearing_offsets_deg": list(enc.envelope.diagnostics["bearing_offsets_deg"])}
        env = enc.envelope
        details = {"formation": formation, **env.diagnostics}
        if not complete:
            reason = members[i].reason or \
                f"the formation's enclosure stops at t = 0 s: {names[cause[0]]}: {cause[1]}"
            out[names[i]] = null(reason, _truncated(env, env.n_steps, reason), details)
            continue
        leader = names.index(scenario.controllers[i].leader)
        bodies = min((_track_clearance(tracks[i], tracks[j], steps) for j in tracks if j not in (i, leader)),
                     default=math.inf)
        clearance = min(world_clearance_lower_bound(env, world, float(groups[i].model.radius)), enc.leader_clearance,
                        bodies)
        if bodies < math.inf:
            formation["robot_clearance_lower_bound"] = bodies
        safe = True if clearance > 0 else None
        why = None if safe else f"the clearance bound {clearance:.3g} m is not positive"
        out[names[i]] = RobotVerdict(safe, clearance, None, env.modes_visited, why, horizon, METHOD, env,
                                     details=details)
    for i in range(len(names)):
        if getattr(scenario.controllers[i], "type", None) == "open_loop":
            missing = [names[j] for j in followers if j not in tracks]
            out[names[i]] = _open_loop_verdict(tracks[i], speeds[i], ts, horizon, world, {
                names[j]: tr for j, tr in tracks.items() if j != i}, missing)
    return out


def _open_loop_verdict(track: Track, speeds: SpeedBounds, ts: float, horizon: float, world: Any,
                       others: dict[str, Track], missing: Sequence[str]) -> Any:
    """The verdict of an ``open_loop`` robot of a formation scene: its pose boxes moved by its
    speed bounds (:func:`moved_track`) against the world and every other robot's boxes
    (``others``: name to track over the same periods; ``missing``: robots without one)."""
    from hybridnav.verify._verdict import RobotVerdict, world_clearance_lower_bound

    k = track.periods
    t0 = np.arange(k) * ts
    env = Envelope(("x", "y", "theta"), t0, t0 + ts, track.period_lo, track.period_hi, track.sample_lo[1:],
                   track.sample_hi[1:], (("open_loop",),) * k,
                   tuple((track.period_lo[j:j + 1], track.period_hi[j:j + 1]) for j in range(k)), horizon,
                   True, None, ("open_loop",), None, {"steps": k, "speeds": speeds.source})
    details = {"open_loop": {"speeds": speeds.source}}
    method = "pose boxes moved by the speed bounds, per period"
    if missing:
        why = f"the followers {', '.join(map(repr, missing))} are not enclosed"
        return RobotVerdict(None, None, None, env.modes_visited, why, horizon, method, env, details=details)
    bounds = {"the world": world_clearance_lower_bound(env, world, track.radius)}
    bounds.update({f"{name!r}": _track_clearance(track, tr, k) for name, tr in others.items()})
    nearest = min(bounds, key=bounds.__getitem__)
    clearance = bounds[nearest]
    details["open_loop"]["robot_clearance_lower_bound"] = min((bounds[f"{n!r}"] for n in others), default=None)
    safe = True if clearance > 0 else None
    why = None if safe else f"the clearance bound to {nearest} {clearance:.3g} m is not positive (its motion " \
                            f"bounded by {speeds.source})"
    return RobotVerdict(safe, clearance, None, env.modes_visited, why, horizon, method, env, details=details)


