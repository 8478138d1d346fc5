"""Verdicts (safety, reaching the goal) and the output files of ``hybridnav verify`` (docs/format.md#output-files).

``safe`` is True only when a positive lower bound on the clearance between the robot's body disc
and every circular obstacle is proved over the whole enclosure (every step's every box, up to the
horizon); False only when a sampled trajectory from the box is found colliding; otherwise None with
a reason. ``reaches_goal`` likewise: True when every trajectory is proved to be in the goal mode
by the horizon, False with a sampled trajectory that is not, None otherwise.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybridnav.verify._interval import IVal, isqr, isub, unary
from hybridnav.verify._reach import Envelope, reach
from hybridnav.verify._reactive import reactive_limit_cycle_system
from hybridnav.verify._simulate import sample_initial_states, simulate_hybrid
from hybridnav.verify._system import Box, VerifiableSystem

__all__ = [
    "METHOD",
    "RobotVerdict",
    "Verdict",
    "clearance_lower_bound",
    "verdict_document",
    "verdict_to_dict",
    "verify_reactive",
    "verify_system",
    "write_envelope_csv",
    "write_envelopes_csv",
]

METHOD = "hybrid bounding, interval Taylor order {order}"


@dataclass(frozen=True)
class RobotVerdict:
    """What could be proved about one robot (an entry of :class:`Verdict`).

    Attributes
    ----------
    safe : bool or None
    min_clearance_lower_bound : float or None
        Proved lower bound on the body-to-obstacle clearance over the enclosure (m); None when
        the enclosure is incomplete.
    reaches_goal : bool or None
    modes_visited : tuple of str
        Mode labels the enclosure may visit, in order of first appearance.
    reason : str or None
        Why ``safe`` or ``reaches_goal`` is None (or what the counterexample shows).
    horizon : float
    method : str
    envelope : Envelope or None
    counterexample : ndarray of shape (n,) or None
        Initial state of a sampled trajectory that collides (or misses the goal).
    sample_min_clearance : float or None
        Smallest clearance over the sampled trajectories (an upper bound on the true minimum).
    """

    safe: bool | None
    min_clearance_lower_bound: float | None
    reaches_goal: bool | None
    modes_visited: tuple[str, ...]
    reason: str | None
    horizon: float
    method: str
    envelope: Envelope | None = field(default=None, repr=False)
    counterexample: np.ndarray | None = field(default=None, repr=False)
    sample_min_clearance: float | None = field(default=None, repr=False)
    details: Mapping[str, Any] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The robot entry of ``verdict.json`` (strict JSON values)."""
        return verdict_to_dict(self)


def _all_of(values: Sequence[bool | None]) -> bool | None:
    """Three-valued conjunction: False if any is False, True if all are True, else None."""
    if any(v is False for v in values):
        return False
    return True if values and all(v is True for v in values) else None


@dataclass(frozen=True, eq=False)
class Verdict(Mapping[str, RobotVerdict]):
    """What ``hybridnav.verify(scenario)`` proved: the content of ``verdict.json``.

    A read-only mapping from robot name to :class:`RobotVerdict` (``verdict["r1"].safe``,
    ``for name in verdict``), with the document's other entries as attributes.

    Attributes
    ----------
    robots : mapping of str to RobotVerdict
        By robot name, in the scenario's order.
    horizon : float
        Verified time span (s).
    method : str
    supervisors : mapping of str to dict
        Per supervised robot, the discrete-event supervisor's properties (``controllable``,
        ``nonblocking``, ``forbidden_reachable``, state and transition counts).
    """

    robots: Mapping[str, RobotVerdict]
    horizon: float
    method: str
    supervisors: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def __getitem__(self, robot: str) -> RobotVerdict:
        return self.robots[robot]

    def __iter__(self) -> Any:
        return iter(self.robots)

    def __len__(self) -> int:
        return len(self.robots)

    @property
    def safe(self) -> bool | None:
        """True when every robot is proved safe, False when one has a colliding trajectory, else None."""
        return _all_of([v.safe for v in self.robots.values()])

    @property
    def reaches_goal(self) -> bool | None:
        """Like :attr:`safe`, for reaching the goal within the horizon."""
        return _all_of([v.reaches_goal for v in self.robots.values()])

    def to_dict(self) -> dict[str, Any]:
        """The ``verdict.json`` document (strict JSON values)."""
        return verdict_document(self.robots, self.horizon, supervisors=self.supervisors,
                                method=self.method)

    def __repr__(self) -> str:
        shown = [f"{name}: safe={v.safe}, reaches_goal={v.reaches_goal}"
                 for name, v in list(self.robots.items())[:3]]
        if len(self.robots) > 3:
            shown.append(f"... {len(self.robots) - 3} more")
        supervised = f", supervisors={len(self.supervisors)}" if self.supervisors else ""
        return f"Verdict(horizon={self.horizon:g} s, {'; '.join(shown) or 'no robots'}{supervised})"


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def verdict_to_dict(v: RobotVerdict) -> dict[str, Any]:
    """The docs/format.md#output-files robot entry: ``safe, min_clearance_lower_bound, reaches_goal,
    modes_visited, reason`` (no NaN or infinity), ``formation`` for a formation follower and
    ``open_loop`` for an open-loop robot beside followers."""
    out = {
        "safe": v.safe,
        "min_clearance_lower_bound": _finite(v.min_clearance_lower_bound),
        "reaches_goal": v.reaches_goal,
        "modes_visited": list(v.modes_visited),
        "reason": v.reason,
    }
    for key in ("formation", "open_loop"):
        if key in v.details:
            out[key] = dict(v.details[key])
    return out


def verdict_document(verdicts: Mapping[str, RobotVerdict], horizon: float, *,
                     supervisors: Mapping[str, Any] | None = None,
                     method: str | None = None) -> dict[str, Any]:
    """The whole ``verdict.json`` document for several robots."""
    if method is None:
        methods = {v.method for v in verdicts.values()}
        method = methods.pop() if len(methods) == 1 else "; ".join(sorted(methods))
    return {"method": method, "horizon": float(horizon),
            "robots": {name: verdict_to_dict(v) for name, v in verdicts.items()},
            "supervisors": dict(supervisors or {})}


def clearance_lower_bound(envelope: Envelope, obstacles: np.ndarray, robot_radius: float) -> float:
    """Proved lower bound on ``|c - o| - R_O - R_R`` over every enclosure box of every step.

    Parameters
    ----------
    envelope : Envelope
        Output coordinates must start with ``x, y``.
    obstacles : ndarray of shape (M, 3)
        Circles ``(x, y, radius)``.
    robot_radius : float

    Returns
    -------
    float
        ``inf`` without obstacles.
    """
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if obstacles.shape[0] == 0 or not envelope.boxes:
        return math.inf
    lo = np.concatenate([b[0] for b in envelope.boxes])
    hi = np.concatenate([b[1] for b in envelope.boxes])
    X = (lo[:, 0:1], hi[:, 0:1])
    Y = (lo[:, 1:2], hi[:, 1:2])
    ox, oy, ro = (obstacles[None, :, k] for k in range(3))
    dx = isqr(isub(X, (ox, ox)))
    dy = isqr(isub(Y, (oy, oy)))
    d2 = IVal.raw(*dx) + IVal.raw(*dy)
    dist = unary("sqrt", d2)
    clear = dist - IVal.raw(ro + 0.0, ro + 0.0) - robot_radius
    return float(np.min(clear.lo))


def world_clearance_lower_bound(envelope: Envelope, world: Any, robot_radius: float) -> float:
    """Proved lower bound on the clearance of the robot's body to every obstacle of ``world``
    (circles, polygons, segments, the arena walls) over every enclosure box of every step.

    The signed distance is 1-Lipschitz, so over a box it is at least its value at the centre
    minus the half-diagonal; that value, computed in floating point, is lowered by a relative
    ``1e-9`` (far above its rounding error). A world of circles only (no polygon, segment or
    wall) gets the exact interval distance of :func:`clearance_lower_bound`.

    Parameters
    ----------
    envelope : Envelope
        Output coordinates must start with ``x, y``.
    world : hybridnav.geometry.World
    robot_radius : float

    Returns
    -------
    float
        ``inf`` in an empty world.
    """
    if world is None or world.is_empty or not envelope.boxes:
        return math.inf
    if world.edges.shape[0] == 0:  # circles only: the exact interval distance is tighter
        return clearance_lower_bound(envelope, world.circles, robot_radius)
    lo = np.concatenate([b[0] for b in envelope.boxes])[:, :2]
    hi = np.concatenate([b[1] for b in envelope.boxes])[:, :2]
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return -math.inf
    centre = 0.5 * (lo + hi)
    half_diagonal = np.nextafter(np.hypot(hi[:, 0] - centre[:, 0], hi[:, 1] - centre[:, 1]) * (1 + 1e-12),
                                 np.inf)
    dist, _ = world.signed_distance(centre)
    bound = dist - half_diagonal - robot_radius
    return float(np.min(bound - 1e-9 * (1.0 + np.abs(dist))))


def _sample_clearance(traj: Any, obstacles: Any, robot_radius: float, times: np.ndarray) -> float:
    z = traj.states(times)
    if not isinstance(obstacles, np.ndarray):  # a World
        return float(np.nanmin(obstacles.signed_distance(z[:, :2])[0] - robot_radius))
    if obstacles.shape[0] == 0:
        return math.inf
    d = np.hypot(z[:, 0:1] - obstacles[None, :, 0], z[:, 1:2] - obstacles[None, :, 1])
    return float(np.nanmin(d - obstacles[None, :, 2] - robot_radius))


def _solve_ivp_samples(system: VerifiableSystem, states: np.ndarray, pvals: Sequence[Mapping[str, float]],
                       horizon: float, obstacles: Any, robot_radius: float, *,
                       stop_when_missed: bool) -> Iterator[tuple[float, bool, bool]]:
    """``(clearance, reached the goal mode, failed)`` of each sampled trajectory, by ``solve_ivp``
    on ``system`` (:func:`~hybridnav.verify._simulate.simulate_hybrid`); with ``stop_when_missed``
    the samples end at the first that misses the goal (safety is proved: nothing left to decide)."""
    times = np.linspace(0.0, horizon, max(200, int(horizon * 200) + 1))
    for z0, pv in zip(states, pvals):
        traj = simulate_hybrid(system, z0, horizon, params=pv)
        clearance = _sample_clearance(traj, obstacles, robot_radius, times[times <= traj.t_end])
        reached = any(e[2] == system.goal_mode for e in traj.events)
        yield clearance, reached, traj.t_end < horizon
        if stop_when_missed and system.goal_mode is not None and not reached and traj.t_end >= horizon:
            return


def _simulator_samples(sampler: Any, states: np.ndarray) -> list[tuple[float, bool, bool]]:
    """``(clearance, reached the goal, failed)`` of each sampled trajectory, from ``sampler``
    run on the start poses ``states[:, :3]`` in one batch."""
    clearance, reached, failed = sampler(np.asarray(states[:, :3], float))
    return [(float(c), bool(r), bool(f)) for c, r, f in zip(clearance, reached, failed)]


def verify_system(system: VerifiableSystem, box: Box, horizon: float, *, obstacles: Any = (),
                  robot_radius: float = 0.0, params: Mapping[str, tuple[float, float]] | None = None,
                  samples: int = 32, seed: int = 0, order: int = 5, world: Any = None,
                  lift: Any = None, sampler: Any = None, **reach_options: Any) -> RobotVerdict:
    """Enclose ``system`` from ``box`` and decide safety and reaching the goal.

    Parameters
    ----------
    system : VerifiableSystem
        Output coordinates ``(x, y, ...)``; ``system.goal_mode`` (if any) decides
        ``reaches_goal``.
    box : Box
        Initial states.
    horizon : float
    obstacles : array_like of shape (M, 3)
        Circular obstacles ``(x, y, radius)`` (ignored when ``world`` is given).
    robot_radius : float
        Radius of the robot's body disc around ``(x, y)``.
    params : mapping of str to (float, float), optional
        Uncertain parameters.
    samples : int
        Random trajectories simulated (besides the box's corners and centre) when something
        cannot be proved, to look for a counterexample.
    seed : int
        Seed of the sampling.
    order : int
        Taylor order.
    world : hybridnav.geometry.World, optional
        Every obstacle and the arena walls, for the clearance (instead of ``obstacles``).
    lift : callable, optional
        ``lift(poses (M, 3), params) -> states (M, n)`` (:class:`~hybridnav.verify._automaton.
        ClosedLoop`): sampled trajectories then start from poses of the box's first three
        coordinates and the controller state they imply, as the simulator's do.
    sampler : callable, optional
        ``sampler(poses (M, 3)) -> (clearance (M,), reached_goal (M,), failed (M,))``: the
        sampled trajectories from these start poses run by another simulator (the scenario's,
        :func:`hybridnav.simulate`) instead of ``solve_ivp`` on ``system``; used without
        uncertain parameters (``params``).
    **reach_options
        Passed to :func:`~hybridnav.verify.reach` (``n_split``, ``strategy``, ``h_max``...).

    Returns
    -------
    RobotVerdict
    """
    method = METHOD.format(order=order)
    env = reach(system, box, horizon, params=params, order=order, **reach_options)
    reasons: list[str] = []
    if world is not None:
        obstacles = world
        bound = world_clearance_lower_bound(env, world, robot_radius) if env.n_steps else -math.inf
    else:
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        bound = clearance_lower_bound(env, obstacles, robot_radius) if env.n_steps else -math.inf
    safe: bool | None = None
    if env.complete and bound > 0:
        safe = True
    reaches: bool | None = None
    if system.goal_mode is not None and env.complete and env.goal_time is not None:
        reaches = True
    counterexample = None
    sample_min = None
    details: dict[str, Any] = {"envelope_complete": env.complete, "steps": env.n_steps}
    if safe is None or (system.goal_mode is not None and reaches is None):
        start_box = box if lift is None else Box(box.lo[:3], box.hi[:3])
        states, pvals = sample_initial_states(start_box, params=params, grid=2, random=samples,
                                              rng=np.random.default_rng(seed))
        if lift is not None:
            states = np.stack([lift(z0[None], pv)[0] for z0, pv in zip(states, pvals)])
        outcomes = (_simulator_samples(sampler, states) if sampler is not None and not params
                    else _solve_ivp_samples(system, states, pvals, horizon, obstacles, robot_radius,
                                            stop_when_missed=safe is True))
        missed = None
        simulated = 0
        for z0, (c, reached, failed) in zip(states, outcomes):
            simulated += 1
            sample_min = c if sample_min is None else min(sample_min, c)
            if safe is None and c < -1e-9 and counterexample is None:
                safe = False
                counterexample = z0.copy()
            if (system.goal_mode is not None and reaches is None and missed is None and not failed
                    and system.initial_mode != system.goal_mode and not reached):
                missed = z0.copy()
        details["samples"] = simulated
        if safe is False:
            reasons.append(f"a sampled trajectory from {np.round(counterexample, 6).tolist()} "
                           f"collides (clearance {sample_min:.4g} m)")
        elif safe is None:
            if not env.complete:
                reasons.append(f"enclosure incomplete: {env.reason}")
            else:
                reasons.append(f"clearance lower bound {bound:.4g} m is not positive; no sampled "
                               f"trajectory collides (smallest sampled clearance {sample_min:.4g} m)")
        if system.goal_mode is not None and reaches is None:
            if missed is not None:
                reaches = False
                if counterexample is None:
                    counterexample = missed
                reasons.append(f"a sampled trajectory from {np.round(missed, 6).tolist()} does not "
                               f"reach the goal within {horizon} s")
            else:
                reasons.append("reaching the goal within the horizon is not proved for every "
                               "trajectory")
    if system.goal_mode is None:
        reasons.append("no goal to reach")
    return RobotVerdict(safe, bound if env.complete else None, reaches, env.modes_visited,
                   "; ".join(reasons) if reasons else None, float(horizon), method, env,
                   counterexample, sample_min, details)


def verify_reactive(goal: Sequence[float], obstacles: Any, box: Box, horizon: float, *,
                    robot_radius: float, K: float = 0.5, l1: float = 0.15, Kp: float = 4.0,
                    v_avoid: float = 0.4, margin: float = 0.3, d_detect: float = math.inf,
                    goal_radius: float | None = None,
                    params: Mapping[str, tuple[float, float]] | None = None,
                    **options: Any) -> RobotVerdict:
    """:func:`verify_system` on the seed-000 architecture (attraction / limit-cycle avoidance).

    Parameters
    ----------
    goal : (float, float)
    obstacles : array_like of shape (M, 3)
        Circles ``(x, y, radius)``.
    box : Box
        Initial ``(x, y, theta)``.
    horizon : float
    robot_radius, K, l1, Kp, v_avoid, margin, d_detect, goal_radius : float
        As in :func:`~hybridnav.verify.reactive_limit_cycle_system`.
    params : mapping, optional
        Uncertain gains, e.g. ``{"K": (0.45, 0.55)}``.
    **options
        Passed to :func:`verify_system` and :func:`~hybridnav.verify.reach`.

    Returns
    -------
    RobotVerdict
    """
    system = reactive_limit_cycle_system(goal, obstacles, robot_radius=robot_radius, K=K, l1=l1,
                                         Kp=Kp, v_avoid=v_avoid, margin=margin, d_detect=d_detect,
                                         goal_radius=goal_radius)
    return verify_system(system, box, horizon, obstacles=obstacles, robot_radius=robot_radius,
                         params=params, **options)


def _envelope_rows(robot: str, env: Envelope, columns: int) -> list[list[str]]:
    rows = []
    for k in range(env.n_steps):
        row = [robot, repr(float(env.t0[k])), repr(float(env.t1[k]))]
        for j in range(columns):
            row += [repr(float(env.lo[k, j])), repr(float(env.hi[k, j]))]
        row.append(";".join(env.modes[k]))
        rows.append(row)
    return rows


def write_envelopes_csv(path: str | os.PathLike[str], envelopes: Mapping[str, Envelope]) -> None:
    """Write ``envelope.csv`` for several robots, atomically (docs/format.md#output-files).

    Columns ``robot,t0,t1,x_lo,x_hi,y_lo,y_hi,theta_lo,theta_hi,modes``: the pose (the
    controller states and the time that some closed loops carry after it are left out).
    """
    names = ("x", "y", "theta")
    for robot, env in envelopes.items():
        if tuple(env.state_names[:3]) != names:
            raise ValueError(f"write_envelopes_csv: the envelope of {robot!r} does not start with "
                             f"the pose {names}: {env.state_names}")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["robot", "t0", "t1"] + [f"{n}_{e}" for n in names for e in ("lo", "hi")] + ["modes"])
    for robot, env in envelopes.items():
        if not np.all(np.isfinite(env.lo[:, :len(names)])) or not np.all(np.isfinite(env.hi[:, :len(names)])):
            raise ValueError(f"write_envelopes_csv: the envelope of {robot!r} has unbounded rows")
        w.writerows(_envelope_rows(robot, env, len(names)))
    from hybridnav.io import atomic_write

    with atomic_write(path) as fh:
        fh.write(buf.getvalue())


def write_envelope_csv(path: str | os.PathLike[str], robot: str, envelope: Envelope) -> None:
    """Write ``envelope.csv`` for one robot (see :func:`write_envelopes_csv`)."""
    write_envelopes_csv(path, {robot: envelope})
