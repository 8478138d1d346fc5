"""Modes, transitions and the controller (architecture) base class.

An architecture is data: a :class:`HybridAutomaton` whose :class:`Mode` objects hold the flow
(the control law of that mode) and whose :class:`Transition` objects hold a guard, a stable reason
identifier, an optional reset of the controller state and an optional detail text. The simulator
evaluates guards at the end of every step in the order the transitions are listed (their
priority), and again after each jump in the same instant.

Everything works on a batch of robots: the :class:`Context` given to flows and guards holds
arrays with a leading axis of ``n`` robots (the robots currently in that mode, or those whose
guard is being tested).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

__all__ = ["AT_GOAL", "Context", "Mode", "Transition", "HybridAutomaton", "Controller"]

AT_GOAL = "at_goal"


@dataclass(frozen=True)
class Context:
    """What a flow, guard, reset or Lyapunov function may read, for ``n`` robots.

    Attributes
    ----------
    t : float
        Time (s).
    x : ndarray of shape (n, nx)
        Robot states (pose first).
    z : ndarray of shape (n, nz)
        Controller states (integrated states and discrete memory).
    ranges : dict of str to ndarray of shape (n, K)
        Range readings of each sensor, by sensor name (empty without sensors).
    ray_poses : dict of str to ndarray of shape (n, K, 3)
        World-frame ray origins and angles of each sensor.
    peers : dict of str to ndarray
        Other robots' data a controller asked for (formations: ``leader_state (n, 5)`` with
        ``x, y, theta, v, omega`` from the previous sample, ``leader_accel (n, 2)``).
    index : ndarray of shape (n,)
        Positions of these robots in their group (for detail messages).
    world : object
        The :class:`hybridnav.geometry.World`.
    dt : float
        The integration step.
    memo : dict
        Values derived from this context that a controller computes once and reads from several
        flows, guards or resets (e.g. its perception). Empty in every new context
        (:meth:`subset` and ``dataclasses.replace`` included).
    """

    t: float
    x: np.ndarray
    z: np.ndarray
    ranges: dict[str, np.ndarray] = field(default_factory=dict)
    ray_poses: dict[str, np.ndarray] = field(default_factory=dict)
    peers: dict[str, np.ndarray] = field(default_factory=dict)
    index: np.ndarray | None = None
    world: Any = None
    dt: float = 0.0
    memo: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def subset(self, mask: np.ndarray) -> Context:
        """The same context restricted to the robots where ``mask (n,)`` holds, or to the robots
        ``mask (m,)`` of integer indices, in that order."""
        mask = np.asarray(mask)
        rows = np.flatnonzero(mask) if mask.dtype == bool else mask  # integer indexing: faster, per array
        return replace(
            self,
            x=self.x[rows],
            z=self.z[rows],
            ranges={k: v[rows] for k, v in self.ranges.items()},
            ray_poses={k: v[rows] for k, v in self.ray_poses.items()},
            peers={k: v[rows] for k, v in self.peers.items()},
            index=None if self.index is None else self.index[rows],
        )


Flow = Callable[[Context], tuple[np.ndarray, np.ndarray | None]]
Guard = Callable[[Context], np.ndarray]
Reset = Callable[[Context], np.ndarray]
Detail = Callable[[Context], Sequence[str]]
Lyapunov = Callable[[Context], np.ndarray]


@dataclass(frozen=True)
class Mode:
    """A discrete state.

    Attributes
    ----------
    name : str
        Mode name as it appears in outputs.
    flow : callable or None
        ``flow(ctx) -> (u (n, 2), zdot (n, nz) or None)``: the commanded input and the controller
        state derivative. ``None`` stops the robot (``u = 0``).
    lyapunov : callable or None
        ``lyapunov(ctx) -> (n,)``: the mode's Lyapunov function, logged every step and at every
        switch-in for the multiple-Lyapunov-function check.
    lyapunov_key : callable or None
        ``lyapunov_key(ctx) -> list of str``: which of the mode's Lyapunov functions a switch-in
        starts (e.g. the obstacle being avoided); the multiple-Lyapunov-function condition compares
        switch-in values of the same mode and key only.
    """

    name: str
    flow: Flow | None = None
    lyapunov: Lyapunov | None = None
    lyapunov_key: Callable[[Context], Sequence[str]] | None = None


@dataclass(frozen=True)
class Transition:
    """A guarded jump ``source -> target``.

    Attributes
    ----------
    source : tuple of str
        Modes it leaves (``("*",)`` for every mode but the target).
    target : str
    guard : callable
        ``guard(ctx) -> (n,) bool``.
    reason : str
        Stable identifier logged in ``events.csv`` (``obstacle_detected``, ``goal_reached``...).
    reset : callable or None
        ``reset(ctx) -> z_new (n, nz)``; identity when ``None``.
    detail : callable or None
        ``detail(ctx) -> list of str``, one text per robot that jumps (obstacle id, values).
    """

    source: tuple[str, ...]
    target: str
    guard: Guard
    reason: str
    reset: Reset | None = None
    detail: Detail | None = None

    def leaves(self, mode: str) -> bool:
        return mode != self.target and ("*" in self.source or mode in self.source)


@dataclass(frozen=True)
class HybridAutomaton:
    """Modes and prioritised transitions. The initial mode is ``modes[0]`` unless a controller
    overrides :meth:`Controller.initial_mode`; guards are also evaluated at ``t = 0``."""

    modes: tuple[Mode, ...]
    transitions: tuple[Transition, ...]

    def __post_init__(self) -> None:
        names = [m.name for m in self.modes]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate mode names in {names}")
        for tr in self.transitions:
            unknown = [s for s in (*tr.source, tr.target) if s != "*" and s not in names]
            if unknown:
                raise ValueError(f"transition {tr.reason!r} names unknown modes {unknown}")

    @property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.modes)

    @functools.cached_property
    def leaves(self) -> np.ndarray:
        """``(T, M)`` bool: whether transition ``t`` leaves mode ``m`` (both in automaton order)."""
        return np.array([[tr.leaves(m.name) for m in self.modes] for tr in self.transitions], dtype=bool)

    def index(self, name: str) -> int:
        return self.mode_names.index(name)


class Controller:
    """Base class of an architecture: a hybrid automaton plus its controller state.

    Subclasses set ``type`` and build ``self.automaton``; they may override
    :meth:`initial_state`, :meth:`initial_mode` and :meth:`goal_error`.
    Controllers with a goal get the ``at_goal`` mode and a ``goal_reached`` transition from every
    mode automatically (see :meth:`with_goal`).

    Attributes
    ----------
    automaton : HybridAutomaton
    state_names : tuple of str
        Names of the controller state columns ``z``.
    sensors : tuple of str
        Names of the range sensors it reads (the robot must carry them).
    period : float or None
        Sampling period (zero-order hold); ``None`` evaluates it at every integrator stage.
    goal_radius : float or None
        Radius of the goal disc; ``None`` for controllers without a goal.
    output_kind : str
        ``"velocity"`` (commands ``(v, omega)``) or ``"force"`` (``(force, torque)``).
    """

    type: ClassVar[str] = ""
    automaton: HybridAutomaton
    state_names: tuple[str, ...] = ()
    sensors: tuple[str, ...] = ()
    period: float | None = None
    goal_radius: float | None = None
    output_kind: str = "velocity"
    leader: str | None = None
    #: callables ``(trace, out_dir, run) -> list of Path`` that write extra output files of a run
    output_writers: tuple[Callable[..., Any], ...] = ()

    @property
    def nz(self) -> int:
        return len(self.state_names)

    def initial_state(self, x0: np.ndarray, ctx: Context) -> np.ndarray:
        """Controller state ``(n, nz)`` at ``t = 0`` for robot states ``x0 (n, nx)``."""
        return np.zeros((x0.shape[0], self.nz))

    def initial_mode(self, ctx: Context) -> np.ndarray:
        """Mode indices ``(n,)`` at ``t = 0`` before the first guard evaluation."""
        return np.zeros(ctx.n, dtype=np.int64)

    def goal_error(self, ctx: Context) -> np.ndarray | None:
        """Distance ``(n,)`` of the regulated point to the goal (``None`` without a goal)."""
        return None

    def goal_reached(self, ctx: Context) -> np.ndarray:
        """Whether ``(n,)`` the goal is reached (regulated point within ``goal_radius``)."""
        err = self.goal_error(ctx)
        assert err is not None and self.goal_radius is not None
        return err <= self.goal_radius

    def with_goal(self, modes: Sequence[Mode], transitions: Sequence[Transition]) -> HybridAutomaton:
        """An automaton with the standard ``at_goal`` mode and ``goal_reached`` transition first."""
        at_goal = Transition(("*",), AT_GOAL, self.goal_reached, "goal_reached", detail=_goal_detail(self))
        return HybridAutomaton((*modes, Mode(AT_GOAL)), (at_goal, *transitions))


def _goal_detail(ctrl: Controller) -> Detail:
    def detail(ctx: Context) -> list[str]:
        err = ctrl.goal_error(ctx)
        return [f"distance={e:.4g}" for e in np.atleast_1d(err)]

    return detail
