"""``formation_follower`` verified: one follower behind a leader whose speeds lie in a box.

The follower's controller is sampled (``period`` Ts, zero-order hold), so its closed loop is a
map from one sample to the next, enclosed here sample by sample from the definition's own laws
(:data:`hybridnav.controllers.formation.FORMATION_FOLLOWER`, lowered to intervals and, for the
Jacobian, to interval Taylor series of order 0 with derivatives):

- **state** at sample ``t_k = k Ts``: the follower's pose, its integrated commands
  ``(v_c2, omega_c2)`` and the leader's pose (8 components); the supervisor's state is discrete
  (one value per sample, the cycle tables of the definition's parameters);
- **inputs** drawn afresh at every sample from boxes: the leader's applied speeds over each
  simulator step ``dt`` of the period (the *leader box*), the speeds the follower perceives (the
  engine's snapshot: the leader's speeds over the last step) and the previous step's (their
  finite difference over ``dt`` is the perceived acceleration), and the additive disturbance on
  the follower's applied ``(v, omega)`` per step. Drawing the perceived speeds independently of the
  leader's motion over-approximates the engine (where they are the same numbers): sound;
- **one sample**: the supervisor's cycle, the sliding-mode law (``tracking_flow``), the exact
  unicycle motion of both robots under constant speeds over each step
  (``p + v tau sinc(omega tau / 2) (cos, sin)(theta + omega tau / 2)``), ``z + Ts zdot``;
- **sets**: parallelepipeds ``c + A r`` (Lohner's method on the mean-value form
  ``F(c) + J([X]) (X - c)``, ``J`` by automatic differentiation of the law code; the new ``A``
  is the midpoint of ``J A``, or its QR factor's ``Q`` when ill-conditioned); where the
  Jacobian cannot be formed (a saturation kink inside the set) the natural interval image;
- **sonar case** (what the supervisor reads): proved to be case 1 ("move ahead", bearing offset
  0) at every sample from the geometry: every sonar is farther than the sensitivity sphere (plus
  the noise bound) from the leader's body, whose echoes the law recognises, and farther than
  ``detect_range`` (plus the noise bound) from every obstacle and wall; the leader's centre within
  ``leader_range``. The law then runs on readings giving that case. Where case 1 cannot be proved
  the enclosure stops and says why (the stop, search and bearing-offset branches are not
  enclosed).

Properties: ``safe`` (clearance to the world's shapes and to the leader's body, over the whole
period between samples, positive), and the *sliding band*: the first sample from which every
enclosure has ``|s1|, |s2| <= epsilon`` (the surfaces of the law with the nominal references) up
to the horizon, with the distance and bearing errors' bounds at the horizon.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.laws import lower
from hybridnav.verify._interval import PI, IVal, NotSmooth, as_ival, components, stack_bounds, sum_axis, unary
from hybridnav.verify._jet import Jet
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.verify._reach import Envelope
from hybridnav.verify._system import Box, split_counts

__all__ = ["FollowerBounds", "FollowerEnclosure", "LeaderBox", "enclose_follower", "leader_box", "verify_follower"]

N_STATE = 8  # x, y, theta, v_c2, omega_c2, leader x, y, theta
_MAX_CONDITION = 1e6  # of a set's basis, beyond which it is re-orthogonalised
_INV_9_FACTORIAL = 1.0 / 362880.0


@dataclass(frozen=True)
class LeaderBox:
    """Bounds on the leader's applied speeds per simulator step.

    Attributes
    ----------
    v, omega : (float, float)
        Forward speed (m/s) and turn rate (rad/s) intervals.
    source : str
        How they were obtained (the ``verify.leader`` entry, or from the leader's controller).
    """

    v: tuple[float, float]
    omega: tuple[float, float]
    source: str


@dataclass(frozen=True)
class FollowerBounds:
    """The uncertainties of one follower's analysis.

    Attributes
    ----------
    leader : LeaderBox
    disturbance : (float, float)
        Bounds ``b_v, b_omega`` of the additive disturbance on the follower's applied speeds.
    noise : float
        Bound on the sonar reading noise (m).
    """

    leader: LeaderBox
    disturbance: tuple[float, float] = (0.0, 0.0)
    noise: float = 0.0


@dataclass(frozen=True)
class FollowerEnclosure:
    """What :func:`enclose_follower` computed.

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
    """

    envelope: Envelope
    leader_clearance: float
    band_time: float | None
    final_errors: tuple[float, float]
    lohner_steps: int
    natural_steps: int


def leader_box(scenario: Any, index: int, groups: Mapping[str, Any]) -> LeaderBox:
    """The speed box of the leader of follower ``robots[index]``.

    ``verify.leader.<follower>: {v: [lo, hi], omega: [lo, hi]}`` when given; else an ``open_loop``
    leader's table values (their hull), or, for any other leader, its model's ``v_max`` /
    ``omega_max``.

    Raises
    ------
    ValueError
        No bound can be derived (a leader without finite limits).
    """
    spec = scenario.spec
    follower = spec.robots[index]
    config = scenario.controllers[index]
    given = spec.verify.leader.get(follower.name) if spec.verify is not None else None
    if given is not None:
        return LeaderBox(tuple(given.v), tuple(given.omega), f"verify.leader.{follower.name}")
    leader = groups[config.leader]
    k = next(i for i, r in enumerate(spec.robots) if r.name == config.leader)
    lconf = scenario.controllers[k]
    limits = leader.model.params
    if getattr(lconf, "type", None) == "open_loop":
        v = _table_hull(lconf.v)
        w = _table_hull(lconf.omega)
        if abs(v[0]) <= limits.v_max and abs(v[1]) <= limits.v_max and abs(w[0]) <= limits.omega_max \
                and abs(w[1]) <= limits.omega_max and _wheels_allow(limits, v, w):
            return LeaderBox(v, w, f"the leader's open_loop table ({config.leader})")
    if not (math.isfinite(limits.v_max) and math.isfinite(limits.omega_max)):
        raise ValueError(f"the speeds of leader {config.leader!r} are unbounded (no v_max/omega_max): "
                         f"give verify.leader.{follower.name}")
    return LeaderBox((-limits.v_max, limits.v_max), (-limits.omega_max, limits.omega_max),
                     f"the limits of leader {config.leader!r} (v_max, omega_max)")


def _table_hull(value: Any) -> tuple[float, float]:
    if isinstance(value, (int, float)):
        return float(value), float(value)
    values = [float(row[1]) for row in value]
    return min(values), max(values)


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
    """Interval matrix product over the last two axes (batched, rigorous sums)."""
    prod = IVal.raw(a.lo[..., :, :, None], a.hi[..., :, :, None]) * IVal.raw(b.lo[..., None, :, :],
                                                                          b.hi[..., None, :, :])
    lo, hi = sum_axis(np.asarray(prod.lo), np.asarray(prod.hi), axis=-2)
    return IVal.raw(lo, hi)


def _imatvec(a: IVal, v: IVal) -> IVal:
    prod = a * IVal.raw(v.lo[..., None, :], v.hi[..., None, :])
    lo, hi = sum_axis(np.asarray(prod.lo), np.asarray(prod.hi), axis=-1)
    return IVal.raw(lo, hi)


def _inverse_enclosure(basis: np.ndarray, inverse: np.ndarray) -> IVal:
    """An enclosure of ``inv(inverse)`` (B, n, n), ``basis`` its approximation: with
    ``E = inverse basis - I`` bounded in interval arithmetic, ``inv(inverse) = basis (I + E)^-1``,
    whose entries lie within ``sum_j |basis_ij| eta / (1 - eta)`` of ``basis`` (``eta`` the
    infinity norm of ``E``)."""
    e = _imatmul(IVal.raw(inverse, inverse), IVal.raw(basis, basis)) - np.eye(basis.shape[-1])
    eta = np.max(np.sum(np.maximum(np.abs(e.lo), np.abs(e.hi)), axis=-1), axis=-1)  # (B,)
    if np.any(eta >= 0.5):
        raise NotSmooth("the set's basis is too ill-conditioned")
    delta = np.nextafter(eta / (1.0 - eta) * (1.0 + 1e-12), np.inf)
    rho = np.nextafter(np.sum(np.abs(basis), axis=-1) * delta[:, None] * (1.0 + 1e-12), np.inf)  # (B, n)
    return IVal.raw(np.nextafter(basis - rho[..., None], -np.inf), np.nextafter(basis + rho[..., None], np.inf))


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


class _SampleMap:
    """One period of the closed loop, on intervals (``IVal``) or order-0 Jets with derivatives."""

    def __init__(self, definition: Any, params: Any, *, max_range: float, dt: float, substeps: int):
        from hybridnav.controllers.formation import tracking_flow

        self.definition = definition
        self.params = params
        self.flow = lower(tracking_flow, _FORMATION_XP)
        self.flow_jacobian = lower(tracking_flow, _JACOBIAN_XP)
        self.readings = tuple(float(r) for r in max_range)
        self.dt = dt
        self.m = substeps
        self.n_input = 4 + 4 * substeps

    def __call__(self, s: Sequence[Any], u: Sequence[Any], t: float, state: float) -> tuple[Any, ...]:
        p = self.params
        dt, ts = self.dt, p.period
        x = (s[0], s[1], s[2])
        z = (s[3], s[4], state, 1.0, 1.0, 0.0)
        leader = (s[5], s[6], s[7], u[0], u[1], (u[0] - u[2]) / dt, (u[1] - u[3]) / dt)
        y = self.definition.perceived({"range_ring": self.readings, "leader": leader, "time": t})
        out = (self.flow_jacobian if isinstance(s[0], Jet) else self.flow)(x, z, y, p)
        v, w = out[0], out[1]
        fx, fy, fth = x
        lx, ly, lth = s[5], s[6], s[7]
        for j in range(self.m):
            lv, lw, dv, dw = u[4 + 4 * j: 8 + 4 * j]
            fx, fy, fth = _unicycle(fx, fy, fth, v + dv, w + dw, dt)
            lx, ly, lth = _unicycle(lx, ly, lth, lv, lw, dt)
        return fx, fy, fth, s[3] + ts * out[2], s[4] + ts * out[3], lx, ly, lth


def _unicycle(x: Any, y: Any, theta: Any, v: Any, w: Any, tau: float) -> tuple[Any, Any, Any]:
    """Exact motion under constant ``(v, w)`` for ``tau``."""
    half = 0.5 * tau * w
    chord = v * tau * _sinc(half)
    mid = theta + half
    return x + chord * ixp.cos(mid), y + chord * ixp.sin(mid), theta + tau * w


# ---------------------------------------------------------------------------------------------
# the enclosure


def enclose_follower(group: Any, leader_group: Any, world: Any, sensor: Any, pose_box: Box, leader_start: Any,
                     horizon: float, dt: float, bounds: FollowerBounds, *,
                     n_split: int = 1) -> tuple[FollowerEnclosure | None, str | None]:
    """Enclose one follower behind its leader over ``horizon``.

    Parameters
    ----------
    group, leader_group : built robot groups (controller, model)
    world : hybridnav.geometry.World
    sensor : the follower's sonar ring (rays, ``max_range``, ``noise_std``)
    pose_box : Box
        The follower's initial poses.
    leader_start : sequence of 3 floats
        The leader's start pose.
    horizon, dt : float
        Verified span and the simulator's step (the period must be a whole number of steps).
    bounds : FollowerBounds
    n_split : int
        Initial pieces of ``pose_box``.

    Returns
    -------
    (FollowerEnclosure or None, str or None)
        The enclosure (its envelope incomplete when it stopped) and the reason it stopped.
    """
    p = group.controller.params
    ts = float(p.period)
    m = int(round(ts / dt))
    if m < 1 or abs(m * dt - ts) > 1e-9 * ts:
        return None, f"controller.period {ts:g} is not a whole number of sim.dt {dt:g}"
    if np.min(sensor.max_range) < p.detect_range:
        return None, f"a sonar's max_range {np.min(sensor.max_range):g} is below supervisor.detect_range"
    tables = _tables(group)
    fmap = _SampleMap(group.controller.definition, p, max_range=sensor.max_range, dt=dt, substeps=m)
    r_f = float(group.model.radius)
    r_l = float(leader_group.model.radius)
    echoes_known = abs(float(p.leader_radius) - r_l) <= 1e-12 and bounds.noise <= float(p.echo_tolerance) - 1e-6

    counts = split_counts(n_split, pose_box.hi - pose_box.lo)
    lo0, hi0 = pose_box.split(counts)
    B = lo0.shape[0]
    start = np.concatenate([lo0, np.zeros((B, 2)), np.tile(np.asarray(leader_start, float), (B, 1))], axis=1)
    start_hi = np.concatenate([hi0, np.zeros((B, 2)), np.tile(np.asarray(leader_start, float), (B, 1))], axis=1)
    c = 0.5 * (start + start_hi)
    A = IVal.raw(np.tile(np.eye(N_STATE), (B, 1, 1)), np.tile(np.eye(N_STATE), (B, 1, 1)))
    R = IVal.raw(start - c, start_hi - c)
    state = float(tables.initial)

    steps = int(math.floor(horizon / ts + 1e-9))
    t0s, t1s, los, his, end_los, end_his, boxes, modes = [], [], [], [], [], [], [], []
    reason = None
    leader_clearance = math.inf
    band_from: float | None = None
    final = (math.inf, math.inf)
    lohner = natural = 0
    clock = time.process_time()
    for k in range(steps):
        t = k * ts
        X = IVal.raw(c, c) + _imatvec(A, R)  # (B, n) hull
        if not (np.all(np.isfinite(X.lo)) and np.all(np.isfinite(X.hi))):
            reason = f"the enclosure is unbounded at t = {t:g} s"
            break
        why = _case_one(X, p, sensor, world, r_l, bounds.noise, echoes_known)
        if why is not None:
            reason = f"at t = {t:g} s the sonar case may differ from 1 ({why}); the stop, search and " \
                     "bearing-offset branches of the supervisor are not enclosed"
            break
        state = _cycle(tables, state)
        if tables.state_mode[int(state)] != 0.0:
            reason = f"at t = {t:g} s the supervisor rests in a state that does not track"
            break
        U = _inputs(k, m, bounds)
        u_lo, u_hi = U
        s_int = components(X.lo, X.hi)
        u_int = tuple(IVal.raw(np.asarray(a), np.asarray(b)) for a, b in zip(u_lo, u_hi))
        s_band = _surfaces(group, X, u_int, t, dt)
        if s_band <= p.epsilon:
            band_from = t if band_from is None else band_from
        else:
            band_from = None
        final = _errors(p, X)
        # the period's enclosure of both robots' positions (the natural image with tau in [0, Ts])
        natural_end = fmap(s_int, u_int, t, state)
        pose_over, leader_over = _over_period(X, p, bounds, u_lo, u_hi)
        leader_clearance = min(leader_clearance, _disc_clearance(pose_over, leader_over, r_f + r_l))
        t0s.append(t)
        t1s.append(t + ts)
        los.append(np.min(pose_over.lo, axis=0))
        his.append(np.max(pose_over.hi, axis=0))
        boxes.append((np.asarray(pose_over.lo), np.asarray(pose_over.hi)))
        modes.append(("tracking",))
        # the next sample: Lohner's QR step, or the natural image
        try:
            c, A, R = _lohner(fmap, c, A, R, X, u_lo, u_hi, t, state)
            lohner += 1
            Xn = IVal.raw(c, c) + _imatvec(A, R)
            nat = IVal.raw(*stack_bounds(natural_end, B))
            keep_lo = np.maximum(Xn.lo, nat.lo)
            keep_hi = np.minimum(Xn.hi, nat.hi)
        except (NotSmooth, FloatingPointError):
            nat = IVal.raw(*stack_bounds(natural_end, B))
            keep_lo, keep_hi = nat.lo, nat.hi
            c = 0.5 * (keep_lo + keep_hi)
            A = IVal.raw(np.tile(np.eye(N_STATE), (B, 1, 1)), np.tile(np.eye(N_STATE), (B, 1, 1)))
            R = IVal.raw(np.nextafter(keep_lo - c, -np.inf), np.nextafter(keep_hi - c, np.inf))
            natural += 1
        end_los.append(np.min(keep_lo[:, :3], axis=0))
        end_his.append(np.max(keep_hi[:, :3], axis=0))
    env = Envelope(("x", "y", "theta"), np.array(t0s), np.array(t1s), np.array(los).reshape(-1, 3),
                   np.array(his).reshape(-1, 3), np.array(end_los).reshape(-1, 3), np.array(end_his).reshape(-1, 3),
                   tuple(modes), tuple(boxes), horizon, reason is None, reason, ("tracking",) if t0s else (), None,
                   {"steps": len(t0s), "lohner_steps": lohner, "natural_steps": natural, "pieces": B,
                    "seconds": time.process_time() - clock})
    return FollowerEnclosure(env, leader_clearance, band_from, final, lohner, natural), reason


def _tables(group: Any) -> Any:
    from hybridnav.controllers.formation import supervisor_tables

    s = group.controller.config.supervisor
    return supervisor_tables(s.automaton, float(s.alpha), s.search)


def _cycle(tables: Any, state: float) -> float:
    """The state the supervisor's cycle from ``state`` rests in for case 1 with valid readings."""
    slot = (int(state) * 8 + 1) * 2 + 1
    return float(tables.cycle_next[slot])


def _inputs(k: int, m: int, bounds: FollowerBounds) -> tuple[list[float], list[float]]:
    """Input box of sample ``k``: perceived speed, previous speed, then per step the leader's
    speeds and the disturbance. At the start the engine's leader is at rest (applied input 0)."""
    (vl, vh), (wl, wh) = bounds.leader.v, bounds.leader.omega
    bv, bw = bounds.disturbance
    step = k * m  # the engine's step index of this sample
    perceived = ([vl, wl], [vh, wh]) if step >= 1 else ([0.0, 0.0], [0.0, 0.0])
    if step >= 2:
        previous = ([vl, wl], [vh, wh])
    elif step == 1:
        previous = ([0.0, 0.0], [0.0, 0.0])
    else:
        previous = perceived  # no acceleration at the start
    lo = perceived[0] + previous[0]
    hi = perceived[1] + previous[1]
    for _ in range(m):
        lo += [vl, wl, -bv, -bw]
        hi += [vh, wh, bv, bw]
    return lo, hi


def _lohner(fmap: _SampleMap, c: np.ndarray, A: IVal, R: IVal, X: IVal, u_lo: Sequence[float],
            u_hi: Sequence[float], t: float, state: float) -> tuple[np.ndarray, IVal, IVal]:
    """One mean-value step in QR coordinates: ``F(X) in F(c) + J_s A R + J_u (U - u_c)``."""
    B, n = c.shape
    nu = len(u_lo)
    ulo = np.broadcast_to(np.asarray(u_lo, float), (B, nu))
    uhi = np.broadcast_to(np.asarray(u_hi, float), (B, nu))
    jets = Jet.variables(np.concatenate([X.lo, ulo], axis=1), np.concatenate([X.hi, uhi], axis=1), duals=True)
    out = fmap(jets[:n], jets[n:], t, state)
    J_lo = np.stack([o.lo[0, :, 1:] if isinstance(o, Jet) else np.zeros((B, n + nu)) for o in out], axis=1)
    J_hi = np.stack([o.hi[0, :, 1:] if isinstance(o, Jet) else np.zeros((B, n + nu)) for o in out], axis=1)
    if not (np.all(np.isfinite(J_lo)) and np.all(np.isfinite(J_hi))):
        raise NotSmooth("the Jacobian is not finite on the set")
    Js = IVal.raw(J_lo[:, :, :n], J_hi[:, :, :n])
    Ju = IVal.raw(J_lo[:, :, n:], J_hi[:, :, n:])
    uc = 0.5 * (ulo + uhi)
    centre = fmap(components(c, c), components(uc, uc), t, state)
    Fc = IVal.raw(*stack_bounds(centre, B))
    M = _imatmul(Js, A)
    c_new = 0.5 * (Fc.lo + Fc.hi)
    e = (Fc - c_new) + _imatvec(Ju, IVal.raw(ulo - uc, uhi - uc))
    # the new basis: mid(M) itself (the set's shape is carried without wrapping) while it is well
    # conditioned; else the Q of its QR factorisation, columns ordered by length times radius
    mid = 0.5 * (M.lo + M.hi)
    basis = mid
    if np.max(np.linalg.cond(mid)) > _MAX_CONDITION:
        scaled = mid * np.maximum(np.asarray(R.hi - R.lo), 1e-300)[:, None, :]
        order = np.argsort(-np.linalg.norm(scaled, axis=1), axis=1)
        basis = np.stack([np.linalg.qr(mid[b][:, order[b]])[0] for b in range(B)])
    inverse = np.linalg.inv(basis)
    Binv = IVal.raw(inverse, inverse)
    R_new = _imatvec(_imatmul(Binv, M), R) + _imatvec(Binv, e)
    return c_new, _inverse_enclosure(basis, inverse), R_new


def _over_period(X: IVal, p: Any, bounds: FollowerBounds, u_lo: Sequence[float],
                 u_hi: Sequence[float]) -> tuple[IVal, IVal]:
    """Boxes holding both robots' poses over the whole period: ``p + [0, Ts] V (cos, sin)(Theta)``
    with ``Theta`` the heading's hull over the period (mean value of the integrals), for any
    speeds in the period's ranges."""
    B = X.lo.shape[0]
    tau = IVal.raw(np.asarray(0.0), np.asarray(float(p.period)))
    s = components(X.lo, X.hi)
    from hybridnav.controllers.formation import feasible

    # the follower's speeds over the period: the law's (its commands made feasible), disturbed
    v, w = lower(feasible, ixp)(s[3], s[4], p)
    bv, bw = bounds.disturbance
    v = v + IVal.raw(np.asarray(-bv), np.asarray(bv))
    w = w + IVal.raw(np.asarray(-bw), np.asarray(bw))
    theta = s[2] + tau * w
    pose = IVal.raw(*stack_bounds([s[0] + tau * v * ixp.cos(theta), s[1] + tau * v * ixp.sin(theta), theta], B))
    lv = IVal.raw(np.asarray(min(u_lo[4::4])), np.asarray(max(u_hi[4::4])))
    lw = IVal.raw(np.asarray(min(u_lo[5::4])), np.asarray(max(u_hi[5::4])))
    ltheta = s[7] + tau * lw
    leader = IVal.raw(*stack_bounds([s[5] + tau * lv * ixp.cos(ltheta), s[6] + tau * lv * ixp.sin(ltheta), ltheta], B))
    return pose, leader


def _disc_clearance(a: IVal, b: IVal, radii: float) -> float:
    dx = IVal.raw(a.lo[:, 0], a.hi[:, 0]) - IVal.raw(b.lo[:, 0], b.hi[:, 0])
    dy = IVal.raw(a.lo[:, 1], a.hi[:, 1]) - IVal.raw(b.lo[:, 1], b.hi[:, 1])
    dist = ixp.sqrt(dx * dx + dy * dy) - radii
    return float(np.min(dist.lo))


def _case_one(X: IVal, p: Any, sensor: Any, world: Any, leader_radius: float, noise: float,
              echoes_known: bool) -> str | None:
    """``None`` when the sonar case is 1 with valid readings for every state of ``X``, else why
    not (see the module notes)."""
    s = components(X.lo, X.hi)
    dx, dy = s[5] - s[0], s[6] - s[1]
    if not np.all(ixp.sqrt(dx * dx + dy * dy).hi <= p.leader_range):
        return "the leader may be beyond leader_range"
    c, sn = ixp.cos(s[2]), ixp.sin(s[2])
    leader_floor = p.sphere if echoes_known else p.detect_range
    for k in range(p.rays.shape[0]):
        ox = s[0] + c * float(p.rays[k, 0]) - sn * float(p.rays[k, 1])
        oy = s[1] + sn * float(p.rays[k, 0]) + c * float(p.rays[k, 1])
        ddx, ddy = s[5] - ox, s[6] - oy
        gap = ixp.sqrt(ddx * ddx + ddy * ddy) - leader_radius - noise
        if not np.all(gap.lo > leader_floor):
            what = "the sensitivity sphere" if echoes_known else "detect_range (its echoes are not told apart)"
            return f"sonar {k + 1} may read the leader's body within {what}"
        if world is not None and not world.is_empty:
            clear = _world_distance(ox, oy, world)
            if not clear > p.detect_range + noise:
                return f"sonar {k + 1} may see an obstacle within detect_range"
    return None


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
# the scenario's verdict


def verify_follower(scenario: Any, index: int, world: Any, *, n_split: int, horizon: float) -> Any:
    """The :class:`~hybridnav.verify._verdict.RobotVerdict` of the follower ``robots[index]``.

    ``safe`` covers obstacles, walls and the leader's body; ``details["formation"]`` holds the
    sliding band's entry time and the error bounds at the horizon (``verdict.json``:
    ``formation``); ``reaches_goal`` is ``None`` (a follower has no goal).
    """
    from hybridnav.scenario import build_group, robot_copy_names
    from hybridnav.verify._verdict import RobotVerdict, world_clearance_lower_bound

    spec = scenario.spec
    robot, config = spec.robots[index], scenario.controllers[index]
    method = "sampled-data enclosure (Lohner QR, mean-value form), per period"

    def null(reason: str, envelope: Any = None) -> Any:
        return RobotVerdict(None, None, None, ("tracking",) if envelope is not None else (), reason, horizon,
                            method, envelope)

    others = [n for r in spec.robots if r.name not in (robot.name, config.leader) for n in robot_copy_names(r)]
    if robot.count > 1 or others:
        return null(f"robots other than the follower and its leader ({', '.join(others) or robot.name}) are not "
                    "modelled: their sonar echoes and bodies")
    leader_index = next(i for i, r in enumerate(spec.robots) if r.name == config.leader)
    leader_spec = spec.robots[leader_index]
    groups = {robot.name: build_group(robot, config, world, scenario.robot_names),
              leader_spec.name: build_group(leader_spec, scenario.controllers[leader_index], world, scenario.robot_names)}
    group, leader_group = groups[robot.name], groups[leader_spec.name]
    if robot.model not in ("unicycle", "diffdrive") or leader_spec.model not in ("unicycle", "diffdrive"):
        return null(f"robot model {robot.model} / {leader_spec.model} (modelled: unicycle, diffdrive)")
    for m in (group.model.params, leader_group.model.params):
        if math.isfinite(m.accel_max) or math.isfinite(m.alpha_max):
            return null("rate limits (accel_max, alpha_max)")
    vspec = spec.verify
    try:
        lbox = leader_box(scenario, index, groups)
    except ValueError as exc:
        return null(str(exc))
    dist = vspec.disturbance.get(robot.name) if vspec is not None else None
    noise = (vspec.noise.get(robot.name, {}) if vspec is not None else {}).get(config.sensor, 0.0)
    bounds = FollowerBounds(lbox, (dist.v, dist.omega) if dist is not None else (0.0, 0.0), float(noise))
    half = vspec.initial_box.get(robot.name) if vspec is not None else None
    pose_box = Box.around(robot.start, [half.x, half.y, half.theta] if half is not None else [0.0, 0.0, 0.0])
    lhalf = vspec.initial_box.get(leader_spec.name) if vspec is not None else None
    if lhalf is not None and (lhalf.x or lhalf.y or lhalf.theta):
        return null(f"an initial box of the leader {leader_spec.name!r} (its start is taken exactly)")
    enc, reason = enclose_follower(group, leader_group, world, group.sensors[config.sensor], pose_box,
                                   leader_spec.start, horizon, float(spec.sim.dt), bounds, n_split=n_split)
    if enc is None:
        return null(f"not supported: {reason}")
    env = enc.envelope
    clearance = min(world_clearance_lower_bound(env, world, float(group.model.radius)), enc.leader_clearance)
    formation = {"leader_box": {"v": list(lbox.v), "omega": list(lbox.omega), "source": lbox.source},
                 "sliding_band": float(group.controller.params.epsilon),
                 "band_entered_at": enc.band_time if reason is None else None,
                 "distance_error_bound": enc.final_errors[0] if reason is None else None,
                 "bearing_error_bound": enc.final_errors[1] if reason is None else None,
                 "leader_clearance_lower_bound": enc.leader_clearance if math.isfinite(enc.leader_clearance) else None}
    details = {"formation": formation, **env.diagnostics}
    if reason is not None:
        return RobotVerdict(None, None, None, env.modes_visited, reason, horizon, method, env, details=details)
    safe = True if clearance > 0 else None
    why = None if safe else f"the clearance bound {clearance:.3g} m is not positive"
    return RobotVerdict(safe, clearance, None, env.modes_visited, why, horizon, method, env, details=details)
