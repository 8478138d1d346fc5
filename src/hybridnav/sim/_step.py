"""The reference engine's functional core: frozen parameters, a state of arrays, one step.

:class:`Params` is built once from the validated scenario; :class:`State` holds everything that
evolves (per group: :class:`GroupState`); :func:`step` maps ``(params, state)`` to the next state
and the step's :class:`Outputs` (inputs applied, switches, Lyapunov values, clearances, runs that
ended), which the observers of :mod:`hybridnav.sim._observers` turn into metrics, events, samples
and the failure policy. :func:`begin` is the same for the instant a run starts.

The arrays of a state are never changed in place once returned, but for the Zeno window (the
latest switch times, shifted in place at each switch: copying it every step would cost more than
the step); the random streams (one generator per run, sensor-noise blocks) are mutable too, as in
any seeded simulator.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np

from hybridnav.geometry import DiscGrid
from hybridnav.hybrid import AT_GOAL, Context

__all__ = ["GroupParams", "Params", "GroupState", "State", "Switches", "Settled", "Outputs",
           "Streams", "make_params", "initial_state", "begin", "restarted", "step", "command_modes"]

_NOISE_BLOCK = 256


# ---------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class GroupParams:
    """One ``robots`` entry, fixed for the whole simulation.

    Attributes
    ----------
    group : RobotGroup
        The built entry (controller, model, sensors, names).
    offset : int
        Index of the group's first robot among a run's robots.
    run_of, member : ndarray of shape (n,)
        Run index and copy index of each of the group's ``n = runs * count`` robots (run-major).
    mode_names : tuple of str
    hold_steps : int
        Steps between samples of a sampled controller (0: evaluated at every stage).
    at_goal : int
        Index of the ``at_goal`` mode (-1 without a goal).
    leader_index : int
        Index of the leader among a run's robots (-1 without one).
    noisy : tuple of str
        The controller's sensors with noise.
    """

    group: Any
    offset: int
    run_of: np.ndarray
    member: np.ndarray
    mode_names: tuple[str, ...]
    hold_steps: int
    at_goal: int
    leader_index: int
    noisy: tuple[str, ...]

    @property
    def n(self) -> int:
        return self.run_of.size

    @property
    def controller(self) -> Any:
        return self.group.controller

    @property
    def model(self) -> Any:
        return self.group.model


@dataclass(frozen=True)
class Params:
    """A simulation's fixed data: ``sim`` settings, world, groups, step count, failure policy.

    Attributes
    ----------
    radii : ndarray of shape (M,)
        Every robot's radius.
    has_goal : ndarray of shape (M,), bool
        Whose controller has a goal.
    halt_on_failure : bool
        Stop the step at the first failure (``on_failure="raise"``) instead of ending only the
        failed run.
    grid_from : int
        From this many robots per run on, robots see and touch each other through a neighbour
        grid (memory and time linear in the robots) instead of dense ``(runs, M, M)`` arrays.
    """

    sim: Any
    world: Any
    groups: tuple[GroupParams, ...]
    runs: int
    dt: float
    n_steps: int
    robot_names: tuple[str, ...]
    radii: np.ndarray
    has_goal: np.ndarray
    halt_on_failure: bool
    grid_from: int

    @property
    def M(self) -> int:
        return len(self.robot_names)

    @functools.cached_property
    def sensing(self) -> bool:
        """Whether any controller reads range sensors."""
        return any(gp.controller.sensors for gp in self.groups)


def make_params(sim: Any, world: Any, groups: list[Any], *, runs: int, duration: float, halt_on_failure: bool,
                grid_from: int) -> Params:
    """The parameters of ``runs`` copies of the built ``groups`` (validated: nothing is checked
    again here)."""
    names = tuple(n for g in groups for n in g.names)
    out, offset = [], 0
    for group in groups:
        ctrl = group.controller
        modes = ctrl.automaton.mode_names
        out.append(GroupParams(
            group=group, offset=offset, run_of=np.repeat(np.arange(runs), group.count),
            member=np.tile(np.arange(group.count), runs), mode_names=modes,
            hold_steps=int(round(ctrl.period / sim.dt)) if ctrl.period is not None else 0,
            at_goal=modes.index(AT_GOAL) if AT_GOAL in modes else -1,
            leader_index=names.index(ctrl.leader) if ctrl.leader is not None else -1,
            noisy=tuple(s for s in ctrl.sensors if group.sensors[s].noise_std > 0)))
        offset += group.count
    return Params(
        sim=sim, world=world, groups=tuple(out), runs=runs, dt=sim.dt, n_steps=int(round(duration / sim.dt)),
        robot_names=names, radii=np.concatenate([np.full(g.count, g.model.radius) for g in groups]),
        has_goal=np.array([g.controller.goal_radius is not None for g in groups for _ in range(g.count)]),
        halt_on_failure=halt_on_failure, grid_from=grid_from)


# ---------------------------------------------------------------------- state
class _Noise:
    """Per-run standard-normal draws for one sensor of one group, refilled in blocks from each
    run's own generator (a restarted run starts a fresh block)."""

    def __init__(self, streams: Streams, runs: int, shape: tuple[int, int]):
        self.streams = streams  # gives .rngs, one generator per run
        self.shape = shape  # (count, K)
        self.block: np.ndarray | None = None  # (_NOISE_BLOCK, runs, count, K)
        self.pos = np.full(runs, _NOISE_BLOCK)  # (runs,) next row of each run's block

    def next(self, runs: np.ndarray) -> np.ndarray:
        """The next draws ``(len(runs) * count, K)`` of the runs ``runs``."""
        if self.block is None:
            self.block = np.empty((_NOISE_BLOCK, self.pos.size, *self.shape))
        rngs = self.streams.rngs
        stale = runs[self.pos[runs] >= _NOISE_BLOCK]
        for run in stale.tolist():
            self.block[:, run] = rngs[run].standard_normal((_NOISE_BLOCK, *self.shape))
        self.pos[stale] = 0
        out = self.block[self.pos[runs], runs].reshape(-1, self.shape[1])
        self.pos[runs] += 1
        return out


class Streams:
    """The random streams: one generator per run, ``SeedSequence(seed, spawn_key=(run_id,))``
    (``rngs``, made on first use), and the noise blocks of each group's noisy sensors
    (``noise[g][sensor]``)."""

    def __init__(self, params: Params, seed: int | None, run_ids: list[int]):
        self.seed, self.run_ids = seed, run_ids
        self._rngs: list[np.random.Generator] | None = None
        self.noise = tuple({name: _Noise(self, params.runs, (gp.group.count, len(gp.group.sensors[name].rays)))
                            for name in gp.noisy} for gp in params.groups)
        self.noisy = any(self.noise)

    @property
    def rngs(self) -> list[np.random.Generator]:
        if self._rngs is None:
            self._rngs = [np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i,))) for i in self.run_ids]
        return self._rngs

    def draw(self, groups: tuple[GroupState, ...], runs: np.ndarray, rows: list[np.ndarray] | None) -> tuple[dict[str, np.ndarray], ...]:
        """This instant's sensor noise of every group: fresh draws for the runs ``runs`` (the
        robots ``rows[g]`` of group ``g``; all robots when ``rows`` is None), the others kept."""
        out = []
        for g, (gs, noises) in enumerate(zip(groups, self.noise)):
            drawn = {}
            for name, noise in noises.items():
                if rows is None:
                    drawn[name] = noise.next(runs)
                else:
                    drawn[name] = gs.noise[name].copy()
                    drawn[name][rows[g]] = noise.next(runs)
            out.append(drawn)
        return tuple(out)

    def restart(self, runs: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """The runs ``runs`` draw from the generators ``rngs`` from now on (fresh noise blocks)."""
        for run, rng in zip(runs.tolist(), rngs):
            self.rngs[run] = rng
        for noises in self.noise:
            for noise in noises.values():
                noise.pos[runs] = _NOISE_BLOCK


class GroupState(NamedTuple):
    """One group's evolving state (``n`` robots).

    Attributes
    ----------
    x : ndarray of shape (n, nx)
        Robot states.
    z : ndarray of shape (n, nz)
        Controller states.
    q : ndarray of shape (n,), int
        Modes.
    u_prev : ndarray of shape (n, 2)
        Input applied over the last step (the rate limits' reference).
    held : tuple of ndarray or None
        A sampled controller's held ``(u (n, 2), zdot (n, nz))``.
    noise : dict of str to ndarray of shape (n, K)
        This instant's sensor noise (the guards and the next step's flow read the same).
    switch_times : ndarray of shape (n, zeno_switches)
        Latest switch times, newest first (the Zeno window; shifted in place at each switch,
        so that a step does not copy it).
    readings : Context or None
        The context at this instant, reused by the next step's first stage.
    """

    x: np.ndarray
    z: np.ndarray
    q: np.ndarray
    u_prev: np.ndarray
    held: tuple[np.ndarray, np.ndarray] | None
    noise: dict[str, np.ndarray]
    switch_times: np.ndarray
    readings: Context | None


class State(NamedTuple):
    """The whole simulation at one instant.

    Attributes
    ----------
    t : float
    k : int
        Steps done.
    k0 : ndarray of shape (runs,), int
        The step at which each run (re)started.
    done : ndarray of shape (runs,), bool
        Ended runs (held from then on).
    groups : tuple of GroupState
    snap, prev_snap : ndarray of shape (runs, M, 5) (``prev_snap`` None at the start)
        Every robot's ``x, y, theta, v, omega`` now and one step before (what robots perceive of
        each other).
    grid : DiscGrid or None
        The bodies of ``snap`` in a neighbour grid (many robots per run).
    """

    t: float
    k: int
    k0: np.ndarray
    done: np.ndarray
    groups: tuple[GroupState, ...]
    snap: np.ndarray
    prev_snap: np.ndarray | None
    grid: Any


def _snapshot(params: Params, groups: tuple[GroupState, ...] | list[GroupState]) -> np.ndarray:
    """Every robot's ``x, y, theta, v, omega``: ``(runs, M, 5)``."""
    snap = np.zeros((params.runs, params.M, 5))
    for gp, gs in zip(params.groups, groups):
        c = gp.group.count
        sp = gp.model.speeds(gs.x, gs.u_prev)
        snap[:, gp.offset:gp.offset + c, :3] = gs.x[:, :3].reshape(params.runs, c, 3)
        snap[:, gp.offset:gp.offset + c, 3:] = sp.reshape(params.runs, c, 2)
    return snap


def _grid(params: Params, snap: np.ndarray) -> DiscGrid | None:
    return DiscGrid(snap[..., :2], params.radii) if params.M >= params.grid_from and params.sensing else None


def initial_state(params: Params, start_poses: list[np.ndarray]) -> State:
    """The state before :func:`begin`: robots at ``start_poses[g] (n, 3)``, controller states 0,
    first modes, no noise drawn yet."""
    groups = []
    for gp, poses in zip(params.groups, start_poses):
        n = gp.n
        groups.append(GroupState(
            x=gp.model.initial_state(poses), z=np.zeros((n, gp.controller.nz)), q=np.zeros(n, np.int64),
            u_prev=gp.model.initial_input(n), held=None, noise={},
            switch_times=np.full((n, params.sim.zeno_switches), -np.inf), readings=None))
    return State(t=0.0, k=0, k0=np.zeros(params.runs, np.int64), done=np.zeros(params.runs, bool),
                 groups=tuple(groups), snap=np.zeros((params.runs, params.M, 5)), prev_snap=None, grid=None)


# ---------------------------------------------------------------------- outputs
class Switches(NamedTuple):
    """One round of jumps of one group at one instant (``s`` robots, by transition priority).

    Attributes
    ----------
    rows : ndarray of shape (s,)
    source, target : ndarray of shape (s,), int
        Modes left and entered.
    reason, detail, key : list of str, length s
        Transition reason, detail text, Lyapunov key at the switch-in.
    lyapunov : ndarray of shape (s,)
        The entered mode's Lyapunov value (NaN without one).
    """

    rows: np.ndarray
    source: np.ndarray
    target: np.ndarray
    reason: list[str]
    detail: list[str]
    lyapunov: np.ndarray
    key: list[str]


class Started(NamedTuple):
    """Robots ``rows`` starting their run: their initial modes, Lyapunov values and keys."""

    rows: np.ndarray
    mode: np.ndarray
    lyapunov: np.ndarray
    key: list[str]


class Settled(NamedTuple):
    """One group at the end of an instant.

    Attributes
    ----------
    active : ndarray of shape (n,), bool
        Robots whose run was going when the instant's guards were evaluated.
    started : Started or None
    switches : list of Switches
        The jump rounds, in order.
    lyapunov : ndarray of shape (n,) or None
        Lyapunov values after the jumps (None if the step halted in this group's jumps).
    """

    active: np.ndarray
    started: Started | None
    switches: list[Switches]
    lyapunov: np.ndarray | None


class Outputs(NamedTuple):
    """What a step (or :func:`begin`) produced, for the observers.

    Attributes
    ----------
    t : float
    x_before, u_applied : list of ndarray, one per group
        States at the step start and inputs applied over the step (empty for :func:`begin`).
    settled : list of Settled
        The groups settled at ``t`` (fewer if the step halted).
    clearance : list of list of (clearance (n,), owner (n,) int, owner names)
        Per group: to the world, then to the other robots (empty if the step halted).
    ended : list of (run, reason, t, failure dict or None)
        Runs the step ended (non-finite state, Zeno behaviour), in order.
    going : ndarray of shape (runs,), bool
        Runs whose metrics this instant updates (going, and starting for :func:`begin`).
    halted : bool
        A failure stopped the step (``halt_on_failure``).
    """

    t: float
    x_before: list[np.ndarray]
    u_applied: list[np.ndarray]
    settled: list[Settled]
    clearance: list[list[tuple[np.ndarray, np.ndarray, tuple[str, ...]]]]
    ended: list[tuple[int, str, float, dict[str, Any] | None]]
    going: np.ndarray
    halted: bool


# ---------------------------------------------------------------------- evaluation
def _discs(params: Params, gp: GroupParams, state: State, snap: np.ndarray) -> Any:
    """The other bodies each robot of the group sees (None with one robot per run)."""
    if params.M == 1:
        return None
    if params.M >= params.grid_from:
        return state.grid.seen_by(gp.run_of, gp.offset + gp.member)
    discs = np.empty((params.runs, params.M, 3))
    discs[..., :2] = snap[..., :2]
    discs[..., 2] = params.radii
    per_robot = np.repeat(discs, gp.group.count, axis=0)  # (n, M, 3)
    per_robot[np.arange(gp.n), gp.offset + gp.member, 2] = 0.0  # a robot does not see itself
    return per_robot


def _context(params: Params, gp: GroupParams, t: float, x: np.ndarray, z: np.ndarray, noise: dict[str, np.ndarray],
             snap: np.ndarray, prev_snap: np.ndarray | None, discs: Any) -> Context:
    ranges: dict[str, np.ndarray] = {}
    ray_poses: dict[str, np.ndarray] = {}
    for name in gp.controller.sensors:
        sensor = gp.group.sensors[name]
        ranges[name] = sensor.measure(x[:, :3], params.world, discs=discs, noise=noise.get(name))
        ray_poses[name] = sensor.ray_poses(x[:, :3])
    peers: dict[str, np.ndarray] = {}
    if gp.leader_index >= 0:
        lead = gp.leader_index
        peers["leader_state"] = snap[gp.run_of, lead]
        peers["leader_radius"] = np.full(gp.n, params.radii[lead])
        if prev_snap is not None:
            peers["leader_accel"] = (snap[gp.run_of, lead, 3:] - prev_snap[gp.run_of, lead, 3:]) / params.dt
        else:
            peers["leader_accel"] = np.zeros((gp.n, 2))
    return Context(t=t, x=x, z=z, ranges=ranges, ray_poses=ray_poses, peers=peers, index=gp.member,
                   world=params.world, dt=params.dt)


def _contexts(params: Params, state: State, groups: tuple[GroupState, ...] | list[GroupState]) -> list[Context]:
    """Every group's context at the state's instant."""
    return [_context(params, gp, state.t, gs.x, gs.z, gs.noise, state.snap, state.prev_snap,
                     _discs(params, gp, state, state.snap) if gp.controller.sensors else None)
            for gp, gs in zip(params.groups, groups)]


def _flow(params: Params, gp: GroupParams, ctx: Context, q: np.ndarray, inputs: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Commanded input ``(n, 2)`` (velocity or force, as the model takes) and ``zdot (n, nz)``."""
    n = ctx.n
    stopped = np.zeros(n, bool)
    u = np.zeros((n, 2))
    zdot = np.zeros((n, gp.controller.nz))
    for mi, mode in enumerate(gp.controller.automaton.modes):
        mask = q == mi
        if not mask.any():
            continue
        if mode.flow is None:
            stopped |= mask
            continue
        um, zm = mode.flow(ctx if mask.all() else ctx.subset(mask))
        u[mask] = um
        if zm is not None:
            zdot[mask] = zm
    velocity_cmd = gp.controller.output_kind == "velocity"
    if inputs is not None:  # commanded (v, omega) from outside (Simulation.step(inputs=...))
        u = np.array(inputs[gp.run_of, gp.offset + gp.member], dtype=float)  # flows see whole groups
        velocity_cmd = True
        stopped[:] = False
    if gp.model.input_kind == "force":
        if velocity_cmd:
            u = gp.model.velocity_command_to_force(ctx.x, u)
        elif stopped.any():
            u[stopped] = gp.model.velocity_command_to_force(ctx.x[stopped], np.zeros((int(stopped.sum()), 2)))
    return u, zdot


def _integrate(params: Params, gp: GroupParams, gs: GroupState, state: State, inputs: np.ndarray | None):
    """One integrator step of a group: ``x1, z1, u0`` (input applied) and the held sample."""
    dt, t, snap = params.dt, state.t, state.snap
    prev = snap if state.k > 0 else None
    discs = _discs(params, gp, state, snap) if gp.controller.sensors else None
    held = gs.held

    def derivative(t: float, x: np.ndarray, z: np.ndarray, ctx: Context | None = None):
        if gp.hold_steps:
            u_cmd, zdot = held
        else:
            if ctx is None:
                ctx = _context(params, gp, t, x, z, gs.noise, snap, prev, discs)
            u_cmd, zdot = _flow(params, gp, ctx, gs.q, inputs)
        u = gp.model.apply_limits(u_cmd, gs.u_prev, dt)
        return gp.model.f(x, u), zdot, u

    first_ctx = gs.readings
    if gp.hold_steps:
        due = (state.k - state.k0[gp.run_of]) % gp.hold_steps == 0  # each run samples from its own start
        if due.any():
            ctx = first_ctx if first_ctx is not None else _context(params, gp, t, gs.x, gs.z, gs.noise, snap, prev, discs)
            u, zdot = _flow(params, gp, ctx, gs.q, inputs)
            held = (u, zdot) if due.all() else (np.where(due[:, None], u, held[0]), np.where(due[:, None], zdot, held[1]))
    x, z = gs.x, gs.z
    k1x, k1z, u0 = derivative(t, x, z, first_ctx)
    integrator = params.sim.integrator
    if integrator == "euler":
        x1, z1 = x + dt * k1x, z + dt * k1z
    elif integrator == "exact":
        x1, z1 = gp.model.exact_step(x, u0, dt), z + dt * k1z
    else:
        h = dt / 2
        k2x, k2z, _ = derivative(t + h, x + h * k1x, z + h * k1z)
        k3x, k3z, _ = derivative(t + h, x + h * k2x, z + h * k2z)
        k4x, k4z, _ = derivative(t + dt, x + dt * k3x, z + dt * k3z)
        x1 = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        z1 = z + dt / 6 * (k1z + 2 * k2z + 2 * k3z + k4z)
    return x1, z1, u0, held


def _lyapunov(gp: GroupParams, ctx: Context, q: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """Each robot's Lyapunov value in its mode ``q (n,)`` (NaN without one), for all robots of
    ``ctx`` or the ``rows`` (indices, in their order)."""
    rows = np.arange(ctx.n) if rows is None else rows
    out = np.full(rows.size, np.nan)
    for mi, mode in enumerate(gp.controller.automaton.modes):
        if mode.lyapunov is None:
            continue
        here = q[rows] == mi
        if here.any():
            out[here] = mode.lyapunov(ctx if here.size == ctx.n and here.all() else ctx.subset(rows[here]))
    return out


def _lyapunov_keys(gp: GroupParams, ctx: Context, q: np.ndarray, rows: np.ndarray | None = None) -> list[str]:
    """Which Lyapunov function of its mode each robot's value belongs to (``Mode.lyapunov_key``)."""
    rows = np.arange(ctx.n) if rows is None else rows
    keys = [""] * rows.size
    for mi, mode in enumerate(gp.controller.automaton.modes):
        if mode.lyapunov_key is None:
            continue
        here = q[rows] == mi
        if here.any():
            sub = ctx if here.size == ctx.n and here.all() else ctx.subset(rows[here])
            for j, key in zip(np.flatnonzero(here), mode.lyapunov_key(sub)):
                keys[j] = str(key)
    return keys


class _Ender:
    """Ends runs within a step: the step's ``done (runs,)`` copy and the list of endings."""

    def __init__(self, params: Params, done: np.ndarray):
        self.params = params
        self.done = done.copy()
        self.ended: list[tuple[int, str, float, dict[str, Any] | None]] = []

    def fail(self, gp: GroupParams, i: int, q: np.ndarray, t: float, kind: str, message: str) -> None:
        run = int(gp.run_of[i])
        if self.done[run]:
            return
        info = {"t": t, "robot": gp.group.names[gp.member[i]], "mode": gp.mode_names[q[i]], "message": message,
                "kind": kind}
        self.done[run] = True
        self.ended.append((run, "zeno" if kind == "zeno" else "numerical_failure", t, info))

    def zeno(self, gp: GroupParams, offenders: list[tuple[int, str]], q: np.ndarray, t: float) -> bool:
        """Zeno behaviour of the robots ``offenders`` (index, message): end their runs (only the
        first one's when halting). Whether the step halts."""
        for i, message in offenders[:1] if self.params.halt_on_failure else offenders:
            self.fail(gp, i, q, t, "zeno", message)
        return bool(offenders) and self.params.halt_on_failure


def _switched(params: Params, gp: GroupParams, switch_times: np.ndarray, t: float, ctx: Context, q: np.ndarray,
              sources: np.ndarray, jumped: list[tuple[np.ndarray, str, str, list[str]]]) -> tuple[Switches, list[tuple[int, str]]]:
    """The round of switches ``jumped`` (per transition: robots, target name, reason, details)
    into the modes ``q (n,)`` from ``sources (n,)``; shifts the robots' Zeno window
    ``switch_times`` (in place) and gives the robots whose window overflowed."""
    idx = np.concatenate([rows for rows, _, _, _ in jumped])
    reason = [r for rows, _, r, _ in jumped for _ in range(rows.size)]
    detail = [d for rows, _, _, details in jumped for d in (details + [""] * rows.size)[:rows.size]]
    sw = Switches(idx, sources[idx], q[idx], reason, detail, _lyapunov(gp, ctx, q, idx), _lyapunov_keys(gp, ctx, q, idx))
    sim = params.sim
    switch_times[idx, 1:] = switch_times[idx, :-1]
    switch_times[idx, 0] = t
    message = f"{sim.zeno_switches} mode switches within {sim.zeno_window:g} s (Zeno behaviour)"
    return sw, [(int(i), message) for i in idx[(t - switch_times[idx, -1]) <= sim.zeno_window]]


def _jumps(params: Params, gp: GroupParams, gs: GroupState, ctx: Context, active: np.ndarray, ender: _Ender):
    """Fire guards until none holds (or Zeno): the group's new state, context and rounds, and
    whether the step halts."""
    ctrl, sim, t = gp.controller, params.sim, ctx.t
    leaves = ctrl.automaton.leaves
    jumps_now = np.zeros(gp.n, np.int64)
    q = gs.q
    rounds: list[Switches] = []
    for _ in range(sim.max_jumps_per_instant + 1):
        rows = np.flatnonzero(active)
        if rows.size == 0:
            break
        fired = np.zeros(gp.n, bool)
        new_q = q.copy()
        z = ctx.z.copy()
        jumped: list[tuple[np.ndarray, str, str, list[str]]] = []
        # guards are row-wise: each is evaluated on all the robots that may jump at this
        # instant (one context, so what its memo holds is computed once) and masked
        sub = ctx if rows.size == gp.n else ctx.subset(active)
        for tr, src in zip(ctrl.automaton.transitions, leaves):
            cand = ~fired[rows] & src[q[rows]]
            if not cand.any():
                continue
            hit = cand & np.broadcast_to(np.asarray(tr.guard(sub), bool), (sub.n,))
            if not hit.any():
                continue
            idx = rows[hit]
            sub_hit = sub if hit.all() else sub.subset(hit)
            if tr.reset is not None:
                z[idx] = tr.reset(sub_hit)
            jumped.append((idx, tr.target, tr.reason, list(tr.detail(sub_hit)) if tr.detail is not None else []))
            new_q[idx] = gp.mode_names.index(tr.target)
            fired[idx] = True
        if not jumped:
            break
        sources, q = q, new_q
        ctx = replace(ctx, z=z)
        jumps_now += fired
        sw, offenders = _switched(params, gp, gs.switch_times, t, ctx, q, sources, jumped)
        rounds.append(sw)
        offenders += [(int(i), f"more than {sim.max_jumps_per_instant} mode switches at one instant (Zeno)")
                      for i in np.flatnonzero(jumps_now > sim.max_jumps_per_instant)]
        if ender.zeno(gp, offenders, q, t):
            return gs._replace(q=q, z=ctx.z), ctx, rounds, True
        active = active & fired & ~ender.done[gp.run_of]  # only robots that jumped can jump again now
    return gs._replace(q=q, z=ctx.z), ctx, rounds, False


def _settle(params: Params, state: State, contexts: list[Context], ender: _Ender,
            started: list[Started | None]) -> tuple[State, list[Settled], bool]:
    """Every group's guards and Lyapunov values at the state's instant."""
    groups, settled = list(state.groups), []
    for g, (gp, ctx) in enumerate(zip(params.groups, contexts)):
        active = ~ender.done[gp.run_of]
        gs, ctx, rounds, halted = _jumps(params, gp, groups[g], ctx, active, ender)
        if halted:
            groups[g] = gs
            settled.append(Settled(active, started[g], rounds, None))
            return state._replace(groups=tuple(groups), done=ender.done), settled, True
        groups[g] = gs._replace(readings=ctx)
        settled.append(Settled(active, started[g], rounds, _lyapunov(gp, ctx, gs.q)))
    return state._replace(groups=tuple(groups), done=ender.done), settled, False


def _collisions(params: Params, state: State, x_before: list[np.ndarray] | None):
    """Per group, the clearance ``(n,)`` to the world and to the other robots over the step
    (swept from ``x_before``), or at the instant (``x_before`` None), with their owners."""
    world, runs, M = params.world, params.runs, params.M
    out: list[list[tuple[np.ndarray, np.ndarray, tuple[str, ...]]]] = [[] for _ in params.groups]
    if world.circles.shape[0] > 0 or world.edges.shape[0] > 0:
        for g, (gp, gs) in enumerate(zip(params.groups, state.groups)):
            radius = np.full(gp.n, gp.model.radius)
            if x_before is None:
                clear, owner = world.disc_clearance(gs.x[:, :2], radius)
            else:
                clear, owner = world.swept_disc_clearance(x_before[g][:, :2], gs.x[:, :2], radius)
            out[g].append((clear, owner, world.obstacle_ids))
    if M > 1:
        from hybridnav.geometry import pairwise_disc_clearance, swept_pairwise_disc_clearance

        c1 = np.zeros((runs, M, 2))
        c0 = np.zeros((runs, M, 2))
        for g, (gp, gs) in enumerate(zip(params.groups, state.groups)):
            c = gp.group.count
            c1[:, gp.offset:gp.offset + c] = gs.x[:, :2].reshape(runs, c, 2)
            c0[:, gp.offset:gp.offset + c] = (gs.x if x_before is None else x_before[g])[:, :2].reshape(runs, c, 2)
        if M >= params.grid_from:
            clear, other = DiscGrid(c1 if x_before is None else c0, params.radii).nearest(None if x_before is None else c1)
        elif x_before is None:
            clear, other = pairwise_disc_clearance(c1, params.radii)
        else:
            clear, other = swept_pairwise_disc_clearance(c0, c1, params.radii)
        for g, gp in enumerate(params.groups):
            sl = slice(gp.offset, gp.offset + gp.group.count)
            out[g].append((clear[:, sl].reshape(-1), other[:, sl].reshape(-1), params.robot_names))
    return out


# ---------------------------------------------------------------------- transitions of the state
def begin(params: Params, state: State, streams: Streams, runs: np.ndarray, rows: list[np.ndarray] | None) -> tuple[State, Outputs]:
    """The instant the runs ``runs`` start (all runs, ``rows`` None, at ``t = 0``; else the
    robots ``rows[g]`` of group ``g``, whose state :func:`restarted` set): this instant's noise,
    controller states, initial modes and Lyapunov values, guards, clearance."""
    noise = streams.draw(state.groups, runs, rows)
    groups = tuple(gs._replace(noise=nz, readings=None) for gs, nz in zip(state.groups, noise))
    snap = _snapshot(params, groups)
    prev = state.prev_snap
    if prev is not None:  # no leader acceleration at a run's start
        prev = prev.copy()
        prev[runs] = snap[runs]
    state = state._replace(groups=groups, snap=snap, prev_snap=prev, grid=_grid(params, snap))
    contexts, started, out = _contexts(params, state, groups), [], []
    for g, (gp, gs, ctx) in enumerate(zip(params.groups, groups, contexts)):
        mine = np.arange(gp.n) if rows is None else rows[g]
        ctx0 = ctx if mine.size == gp.n else ctx.subset(mine)
        z = gp.controller.initial_state(ctx0.x, ctx0)
        ctx0 = replace(ctx0, z=z)
        q0 = gp.controller.initial_mode(ctx0).astype(np.int64)
        started.append(Started(mine, q0, _lyapunov(gp, ctx0, q0), _lyapunov_keys(gp, ctx0, q0)))
        gz, gq = gs.z.copy(), gs.q.copy()
        gz[mine], gq[mine] = z, q0
        out.append(gs._replace(z=gz, q=gq))
        contexts[g] = replace(ctx, z=gz)  # the readings are taken once for both
    state = state._replace(groups=tuple(out))
    held = np.ones(params.runs, bool)  # the other runs are held while these start
    held[runs] = False
    ender = _Ender(params, held)
    started_done = state.done
    state, settled, halted = _settle(params, state, contexts, ender, started)
    clearance = [] if halted else _collisions(params, state, None)
    going = ~ender.done
    state = state._replace(done=np.where(held, started_done, ender.done))
    return state, Outputs(state.t, [], [], settled, clearance, ender.ended, going, halted)


def restarted(params: Params, state: State, runs: np.ndarray, start_poses: list[np.ndarray]) -> tuple[State, list[np.ndarray]]:
    """The state with the runs ``runs`` back at their start (poses ``start_poses[g]``): robot
    states, controller states, modes, inputs and Zeno windows; and each group's restarted rows.
    :func:`begin` then starts them."""
    groups, rows_of = [], []
    for gp, gs, poses in zip(params.groups, state.groups, start_poses):
        rows = np.flatnonzero(np.isin(gp.run_of, runs))
        x, z, q, u_prev = gs.x.copy(), gs.z.copy(), gs.q.copy(), gs.u_prev.copy()
        x[rows] = gp.model.initial_state(poses)
        z[rows], q[rows], gs.switch_times[rows] = 0.0, 0, -np.inf
        u_prev[rows] = gp.model.initial_input(rows.size)
        groups.append(gs._replace(x=x, z=z, q=q, u_prev=u_prev, readings=None))
        rows_of.append(rows)
    k0 = state.k0.copy()
    k0[runs] = state.k
    return state._replace(groups=tuple(groups), k0=k0), rows_of


def step(params: Params, state: State, streams: Streams, inputs: np.ndarray | None = None) -> tuple[State, Outputs]:
    """Advance one step: integrate every group against the snapshot of the step start, hold the
    ended runs, end the runs whose state became non-finite, then at the new instant draw the
    noise, fire the guards and compute the clearances.

    ``inputs (runs, M, 2)``: commanded ``(v, omega)`` instead of the controllers' flows.
    """
    dt, k = params.dt, state.k
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite states are reported below
        new = [_integrate(params, gp, gs, state, inputs) for gp, gs in zip(params.groups, state.groups)]
    t = round((k + 1) * dt, 12)  # no 11.950000000000001 in the outputs
    ender = _Ender(params, state.done)
    groups, x_before, u_applied = [], [], []
    held_runs = state.done.any()
    for gp, gs, (x, z, u0, held) in zip(params.groups, state.groups, new):
        u_prev = u0
        if held_runs:
            active = ~state.done[gp.run_of]
            x, z = np.where(active[:, None], x, gs.x), np.where(active[:, None], z, gs.z)
            u_prev = np.where(active[:, None], u0, gs.u_prev)
        bad = ~(np.isfinite(x).all(axis=1) & np.isfinite(z).all(axis=1)) & ~ender.done[gp.run_of]
        if bad.any():
            for i in np.flatnonzero(bad).tolist():
                ender.fail(gp, i, gs.q, t, "non_finite", "the state became non-finite (NaN or infinity)")
            x[bad], z[bad] = np.nan_to_num(x[bad]), np.nan_to_num(z[bad])  # later arithmetic stays quiet
        groups.append(gs._replace(x=x, z=z, u_prev=u_prev, held=held, readings=None))
        x_before.append(gs.x)
        u_applied.append(u0)
    if ender.ended and params.halt_on_failure:
        state = state._replace(t=t, k=k + 1, groups=tuple(groups), done=ender.done)
        return state, Outputs(t, x_before, u_applied, [], [], ender.ended, ~ender.done, True)
    snap = _snapshot(params, groups)
    if streams.noisy:
        noise = streams.draw(groups, np.arange(params.runs), None)
        groups = [gs._replace(noise=nz) for gs, nz in zip(groups, noise)]
    state = State(t, k + 1, state.k0, ender.done, tuple(groups), snap, state.snap, _grid(params, snap))
    state, settled, halted = _settle(params, state, _contexts(params, state, groups), ender, [None] * len(groups))
    clearance = [] if halted else _collisions(params, state, x_before)
    return state, Outputs(t, x_before, u_applied, settled, clearance, ender.ended, ~ender.done, halted)


def command_modes(params: Params, state: State, modes: np.ndarray) -> tuple[State, Outputs]:
    """Switch the robots of the going runs to the modes ``modes (runs, M)`` now (reason
    ``commanded``); the Zeno window applies."""
    ender = _Ender(params, state.done)
    groups, settled = list(state.groups), []
    for g, gp in enumerate(params.groups):
        want = modes[gp.run_of, gp.offset + gp.member].astype(np.int64)
        active = ~state.done[gp.run_of]
        rounds = []
        for target in np.unique(want):
            gs = groups[g]
            rows = np.flatnonzero(active & (want == target) & (gs.q != target))
            if rows.size == 0:
                continue
            q = gs.q.copy()
            q[rows] = target
            ctx = _context(params, gp, state.t, gs.x, gs.z, gs.noise, state.snap, state.prev_snap,
                           _discs(params, gp, state, state.snap) if gp.controller.sensors else None)
            sw, offenders = _switched(params, gp, gs.switch_times, state.t, ctx, q, gs.q,
                                      [(rows, gp.mode_names[target], "commanded", [])])
            rounds.append(sw)
            ender.zeno(gp, offenders, q, state.t)
            groups[g] = gs._replace(q=q, readings=None)
        settled.append(Settled(active, None, rounds, None))
    return state._replace(groups=tuple(groups), done=ender.done), Outputs(state.t, [], [], settled, [], ender.ended,
                                                                     ~ender.done, False)
