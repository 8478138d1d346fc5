"""The batched fixed-step simulator.

Each ``robots`` entry of a scenario becomes a *group* whose state is one array of shape
``(runs * count, nx)`` (run-major). Groups are integrated in turn each step, all against the
snapshot of every robot's pose at the step start (so the order of groups does not matter);
guards are evaluated at the end of the step in each automaton's priority order, repeatedly until
no guard fires (a jump at the same instant), and at ``t = 0``.

Without ``controller.period`` the controller and its sensors are evaluated at every integrator
stage (the continuous closed loop); with a period they are sampled and held (zero-order hold).
Sensor noise is drawn once per step from each run's own generator
(``SeedSequence(seed).spawn(runs)[i]``), in blocks, so results never depend on the batch size.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hybridnav.errors import NumericalError, ScenarioError, ZenoError
from hybridnav.geometry import DiscGrid
from hybridnav.hybrid import AT_GOAL, Context, Transition
from hybridnav.sim._args import coerce_simulate_args
from hybridnav.sim._trace import Event, Trace

__all__ = ["simulate"]

_NOISE_BLOCK = 256
#: From this many robots per run on, robots see and touch each other through a neighbour grid
#: (memory and time linear in the robots) instead of dense (runs, M, M) arrays; same results.
GRID_FROM_ROBOTS = 32


@dataclass
class _Noise:
    """Per-run standard-normal draws for one sensor of one group, refilled in blocks from each
    run's own generator (a restarted run starts a fresh block)."""

    engine: Any  # gives .rngs, one generator per run
    shape: tuple[int, int]  # (count, K)
    block: np.ndarray | None = None  # (_NOISE_BLOCK, runs, count, K)
    pos: np.ndarray | None = None  # (runs,) next row of each run's block

    def next(self, runs: np.ndarray | None = None) -> np.ndarray:
        """The next draws ``(len(runs) * count, K)`` of the runs ``runs`` (all by default)."""
        rngs = self.engine.rngs
        if self.block is None:
            self.block = np.empty((_NOISE_BLOCK, len(rngs), *self.shape))
            self.pos = np.full(len(rngs), _NOISE_BLOCK)
        assert self.pos is not None
        runs = np.arange(len(rngs)) if runs is None else runs
        stale = runs[self.pos[runs] >= _NOISE_BLOCK]
        for run in stale.tolist():
            self.block[:, run] = rngs[run].standard_normal((_NOISE_BLOCK, *self.shape))
        self.pos[stale] = 0
        out = self.block[self.pos[runs], runs].reshape(-1, self.shape[1])
        self.pos[runs] += 1
        return out

    def restart(self, runs: np.ndarray) -> None:
        """The runs ``runs`` draw a fresh block from their (new) generators next."""
        if self.pos is not None:
            self.pos[runs] = _NOISE_BLOCK


@dataclass
class _GroupState:
    group: Any
    offset: int  # index of the group's first robot among all robots of a run
    runs: int
    x: np.ndarray
    z: np.ndarray
    q: np.ndarray
    u_prev: np.ndarray
    mode_names: tuple[str, ...]
    run_of: np.ndarray  # (n,) run index of each robot
    member: np.ndarray  # (n,) copy index within the group
    noises: dict[str, _Noise] = field(default_factory=dict)
    step_noise: dict[str, np.ndarray] = field(default_factory=dict)
    held_u: np.ndarray | None = None
    held_zdot: np.ndarray | None = None
    hold_steps: int = 0
    at_goal: int = -1
    leader_index: int = -1  # global robot index of the leader within a run
    # online metrics
    min_clear: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_collision: np.ndarray = field(default_factory=lambda: np.zeros(0))
    collision_with: list[str | None] = field(default_factory=list)
    path_length: np.ndarray = field(default_factory=lambda: np.zeros(0))
    switches: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_goal: np.ndarray = field(default_factory=lambda: np.zeros(0))
    switch_times: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    lyap_prev: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lyap_in: dict[tuple[int, int, str], float] = field(default_factory=dict)  # (robot, mode, key) -> V
    initial_lyapunov: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lyap_increases: np.ndarray = field(default_factory=lambda: np.zeros(0))
    max_lyap_increase: np.ndarray = field(default_factory=lambda: np.zeros(0))
    first_increase_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    min_dwell: np.ndarray = field(default_factory=lambda: np.zeros(0))
    last_switch_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mlf_violations: dict[int, list[dict[str, Any]]] = field(default_factory=dict)
    last_u: np.ndarray | None = None
    last_lyap: np.ndarray | None = None
    cached_ctx: Context | None = None  # end-of-step readings, reused as the next step's first stage

    @property
    def n(self) -> int:
        return self.x.shape[0]

    @property
    def controller(self) -> Any:
        return self.group.controller

    @property
    def model(self) -> Any:
        return self.group.model


#: Each robot's online metrics (``_GroupState`` fields) at the start of its run.
_METRICS_AT_START: dict[str, float] = {
    "min_clear": np.inf, "t_collision": np.nan, "path_length": 0.0, "switches": 0, "t_goal": np.nan,
    "switch_times": -np.inf, "lyap_prev": np.nan, "lyap_increases": 0, "max_lyap_increase": 0.0,
    "first_increase_t": np.nan, "min_dwell": np.inf, "last_switch_t": np.nan, "initial_lyapunov": np.nan,
}


def _sample_starts(group: Any, rngs: list[np.random.Generator]) -> np.ndarray:
    count = group.count
    draws = [g.uniform(-1.0, 1.0, size=(count, 3)) for g in rngs]
    return group.start + np.concatenate(draws, axis=0) * group.start_box


def simulate(
    scenario: Any,
    *,
    runs: int = 1,
    seed: int | None = None,
    every: int = 1,
    record: bool = True,
    on_failure: str = "raise",
    progress: Callable[[float], None] | None = None,
    duration: float | None = None,
    run_ids: Any = None,
    initial_poses: np.ndarray | None = None,
    backend: str = "auto",
) -> Trace:
    """Simulate ``runs`` independent copies of a scenario.

    Parameters
    ----------
    scenario : Scenario, path or mapping
        From :func:`hybridnav.load_scenario`, or what it takes (a file path, a mapping).
    runs : int
        Independent copies simulated together (batch); robots of one copy interact, copies never.
    seed : int, optional
        Overrides ``sim.seed``. Run ``i`` draws from ``SeedSequence(seed).spawn(runs)[i]``.
    every : int
        Record every ``every``-th step (metrics never depend on it).
    record : bool
        ``False`` records only the first and final samples (for campaigns).
    on_failure : {"raise", "mark"}
        On a non-finite state or Zeno behaviour: raise :class:`NumericalError` (with the partial
        trace as ``.trace``) or mark the run failed and go on with the others.
    progress : callable, optional
        Called with the fraction done, about every 1 %.
    duration : float, optional
        Overrides ``sim.duration``.
    run_ids : sequence of int, optional
        Identity of each run (default ``0 .. runs-1``): run ``i`` draws its randomness from
        ``SeedSequence(seed, spawn_key=(run_ids[i],))``, so a run gives the same result in any batch.
    initial_poses : ndarray of shape (runs, M, 3), optional
        Start poses of every robot of every run (instead of ``start``/``start_box``).
    backend : {"auto", "numpy", "scalar", "compiled"}
        How to evaluate the closed loop. ``"numpy"``: the batched reference engine (every
        scenario). ``"scalar"`` / ``"compiled"``: the loop generated from the controller's
        definition, as plain Python or compiled by numba, for runs of one robot whose controller
        senses nothing (others fall back to ``"numpy"``). ``"auto"`` picks the generated loop where
        it applies, compiled for large batches or once numba is loaded, else plain Python.

    Returns
    -------
    Trace
    """
    if backend not in ("auto", "numpy", "scalar", "compiled"):
        raise ScenarioError(f"backend must be 'auto', 'numpy', 'scalar' or 'compiled', got {backend!r}")
    a = coerce_simulate_args(scenario, runs=runs, seed=seed, every=every, on_failure=on_failure,
                             progress=progress, duration=duration, run_ids=run_ids, initial_poses=initial_poses)
    engine = _Engine(a.scenario, runs=a.runs, seed=a.seed, every=a.every, record=record, on_failure=a.on_failure,
                     progress=progress, duration=a.duration, run_ids=a.run_ids, initial_poses=a.initial_poses)
    if backend != "numpy":
        from hybridnav.sim import _fast

        target = _fast.choose_target(engine, backend) if _fast.eligible(engine) is None else None
        if target is not None:
            return _fast.run_closed_loop(engine, target)
    return engine.run()


class _Engine:
    def __init__(self, scenario: Any, *, runs: int, seed: int | None, every: int, record: bool,
                 on_failure: str, progress: Callable[[float], None] | None, duration: float | None,
                 run_ids: list[int], initial_poses: np.ndarray | None):
        from hybridnav.scenario import build_groups, build_world

        self.scenario = scenario
        sim = scenario.spec.sim
        self.sim = sim
        self.runs = runs
        self.dt = sim.dt
        self.duration = duration if duration is not None else sim.duration
        self.n_steps = int(round(self.duration / self.dt))
        self.every = every
        self.record_all = record
        self.on_failure = on_failure
        self.progress = progress
        self.world = build_world(scenario.spec.world)
        self.groups = build_groups(scenario, self.world)
        seed = sim.seed if seed is None else seed
        self.seed = seed
        self.run_ids = run_ids
        self._rngs: list[np.random.Generator] | None = None
        self.initial_poses = initial_poses
        self.robot_names = tuple(n for g in self.groups for n in g.names)
        self.M = len(self.robot_names)
        if initial_poses is not None and np.shape(initial_poses) != (runs, self.M, 3):
            raise ValueError(f"initial_poses must have shape (runs, robots, 3) = {(runs, self.M, 3)}, "
                             f"got {np.shape(initial_poses)}")
        self.radii = np.concatenate([np.full(g.count, g.model.radius) for g in self.groups])
        self.events: list[Event] = []
        self.done = np.zeros(runs, bool)
        self.stop_reason: list[str | None] = [None] * runs
        self.t_end = np.full(runs, np.nan)
        self.failure: list[dict[str, Any] | None] = [None] * runs
        self.states: list[_GroupState] = []
        offset = 0
        for gi, group in enumerate(self.groups):
            self.states.append(self._init_group(gi, group, offset))
            offset += group.count
        self.has_goal = np.array([st.controller.goal_radius is not None for st in self.states for _ in range(st.group.count)])
        self._records: list[tuple[float, list[np.ndarray]]] = []
        self.keep_history = True  # samples and events for the trace (off once runs are restarted)
        self.n_recorded = np.zeros(runs, dtype=np.int64)

    # ------------------------------------------------------------------ set-up
    def _init_group(self, gi: int, group: Any, offset: int) -> _GroupState:
        ctrl = group.controller
        model = group.model
        from hybridnav.scenario import group_problems

        problems = group_problems(group, self.sim, gi)  # what validation checked, for built scenarios too
        if problems:
            path, message = problems[0]
            raise ScenarioError(message, path=path, file=self.scenario.source)
        hold = int(round(ctrl.period / self.dt)) if ctrl.period is not None else 0
        runs, count = self.runs, group.count
        n = runs * count
        x = model.initial_state(self._start_poses(group, offset, np.arange(runs)))
        mode_names = ctrl.automaton.mode_names
        st = _GroupState(
            group=group, offset=offset, runs=runs, x=x, z=np.zeros((n, ctrl.nz)), q=np.zeros(n, np.int64),
            u_prev=model.initial_input(n), mode_names=mode_names,
            run_of=np.repeat(np.arange(runs), count), member=np.tile(np.arange(count), runs), hold_steps=hold,
            at_goal=mode_names.index(AT_GOAL) if AT_GOAL in mode_names else -1,
        )
        if ctrl.leader is not None:
            st.leader_index = self.robot_names_index(ctrl.leader)
        for name in ctrl.sensors:
            sensor = group.sensors[name]
            if sensor.noise_std > 0:
                st.noises[name] = _Noise(self, (count, len(sensor.rays)))
        for name, value in _METRICS_AT_START.items():
            setattr(st, name, np.full((n, self.sim.zeno_switches) if name == "switch_times" else n, value))
        st.collision_with = [None] * n
        return st

    def _start_poses(self, group: Any, offset: int, runs: np.ndarray) -> np.ndarray:
        """Start poses ``(len(runs) * count, 3)`` of a group's robots in the runs ``runs``."""
        n = runs.size * group.count
        if self.initial_poses is not None:
            return np.asarray(self.initial_poses, float)[runs, offset:offset + group.count].reshape(n, 3)
        if group.count == 1 or not np.any(group.start_box > 0):
            return np.tile(group.start, (n, 1))
        return _sample_starts(group, [self.rngs[run] for run in runs.tolist()])

    @property
    def rngs(self) -> list[np.random.Generator]:
        """One generator per run, ``SeedSequence(seed, spawn_key=(run_id,))`` (made on first use)."""
        if self._rngs is None:
            self._rngs = [np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i,))) for i in self.run_ids]
        return self._rngs

    def robot_names_index(self, name: str) -> int:
        return [n for g in self.groups for n in g.names].index(name)

    # ------------------------------------------------------------------ evaluation
    def _snapshot(self) -> np.ndarray:
        """Every robot's full kinematic data at the step start: ``(runs, M, 5)`` x, y, theta, v, omega."""
        snap = np.zeros((self.runs, self.M, 5))
        for st in self.states:
            c = st.group.count
            sp = st.model.speeds(st.x, st.u_prev)
            snap[:, st.offset:st.offset + c, :3] = st.x[:, :3].reshape(self.runs, c, 3)
            snap[:, st.offset:st.offset + c, 3:] = sp.reshape(self.runs, c, 2)
        return snap

    def _discs(self, st: _GroupState, snap: np.ndarray) -> Any:
        if self.M == 1:
            return None
        if self.M >= GRID_FROM_ROBOTS:  # other bodies through a neighbour grid (one per snapshot)
            if getattr(self, "_grid_snap", None) is not snap:
                self._grid_snap, self._grid = snap, DiscGrid(snap[..., :2], self.radii)
            return self._grid.seen_by(st.run_of, st.offset + st.member)
        discs = np.empty((self.runs, self.M, 3))
        discs[..., :2] = snap[..., :2]
        discs[..., 2] = self.radii
        per_robot = np.repeat(discs, st.group.count, axis=0)  # (n, M, 3)
        per_robot[np.arange(st.n), st.offset + st.member, 2] = 0.0  # a robot does not see itself
        return per_robot

    def _context(self, st: _GroupState, t: float, x: np.ndarray, z: np.ndarray, snap: np.ndarray,
                 discs: np.ndarray | None) -> Context:
        ranges: dict[str, np.ndarray] = {}
        ray_poses: dict[str, np.ndarray] = {}
        for name in st.controller.sensors:
            sensor = st.group.sensors[name]
            ranges[name] = sensor.measure(x[:, :3], self.world, discs=discs, noise=st.step_noise.get(name))
            ray_poses[name] = sensor.ray_poses(x[:, :3])
        peers: dict[str, np.ndarray] = {}
        if st.leader_index >= 0:
            peers["leader_state"] = snap[st.run_of, st.leader_index]
            peers["leader_radius"] = np.full(st.n, self.radii[st.leader_index])
            prev = getattr(self, "_prev_snap", None)
            if prev is not None:
                peers["leader_accel"] = (snap[st.run_of, st.leader_index, 3:] - prev[st.run_of, st.leader_index, 3:]) / self.dt
            else:
                peers["leader_accel"] = np.zeros((st.n, 2))
        ctx = Context(t=t, x=x, z=z, ranges=ranges, ray_poses=ray_poses, peers=peers,
                      index=st.member, world=self.world, dt=self.dt)
        st.controller.prepare(ctx)
        return ctx

    def _flow(self, st: _GroupState, ctx: Context, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = ctx.n
        stopped = np.zeros(n, bool)
        compiled = st.controller.flow_all(ctx, q)
        if compiled is not None:
            u, zdot = compiled
            for mi, mode in enumerate(st.controller.automaton.modes):
                if mode.flow is None:
                    stopped |= q == mi
        else:
            u = np.zeros((n, 2))
            zdot = np.zeros((n, st.controller.nz))
            for mi, mode in enumerate(st.controller.automaton.modes):
                mask = q == mi
                if not mask.any():
                    continue
                if mode.flow is None:
                    stopped |= mask
                    continue
                sub = ctx if mask.all() else ctx.subset(mask)
                um, zm = mode.flow(sub)
                u[mask] = um
                if zm is not None:
                    zdot[mask] = zm
        velocity_cmd = st.controller.output_kind == "velocity"
        override = getattr(self, "input_override", None)
        if override is not None:  # commanded (v, omega) from outside (Simulation.step(inputs=...))
            u = np.array(override[st.run_of, st.offset + st.member], dtype=float)  # flows see whole groups
            velocity_cmd = True
            stopped[:] = False
        if st.model.input_kind == "force":
            if velocity_cmd:
                u = st.model.velocity_command_to_force(ctx.x, u)
            elif stopped.any():
                u[stopped] = st.model.velocity_command_to_force(ctx.x[stopped], np.zeros((int(stopped.sum()), 2)))
        return u, zdot

    def _derivative(self, st: _GroupState, t: float, x: np.ndarray, z: np.ndarray, snap: np.ndarray,
                    discs: np.ndarray | None, held: bool, ctx: Context | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if held:
            u_cmd, zdot = st.held_u, st.held_zdot
        else:
            if ctx is None:
                ctx = self._context(st, t, x, z, snap, discs)
            u_cmd, zdot = self._flow(st, ctx, st.q)
        u = st.model.apply_limits(u_cmd, st.u_prev, self.dt)
        return st.model.f(x, u), zdot, u

    def _step_group(self, st: _GroupState, k: int, t: float, snap: np.ndarray, discs: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dt = self.dt
        held = False
        first_ctx = st.cached_ctx
        if st.hold_steps:
            due = (k - self.k0[st.run_of]) % st.hold_steps == 0  # each run samples from its own start
            if due.any():
                ctx = first_ctx if first_ctx is not None else self._context(st, t, st.x, st.z, snap, discs)
                u, zdot = self._flow(st, ctx, st.q)
                if due.all():
                    st.held_u, st.held_zdot = u, zdot
                else:
                    st.held_u = np.where(due[:, None], u, st.held_u)
                    st.held_zdot = np.where(due[:, None], zdot, st.held_zdot)
            held = True
        x, z = st.x, st.z
        integ = self.sim.integrator
        k1x, k1z, u0 = self._derivative(st, t, x, z, snap, discs, held, first_ctx)
        if integ == "euler":
            x1, z1 = x + dt * k1x, z + dt * k1z
        elif integ == "exact":
            x1, z1 = st.model.exact_step(x, u0, dt), z + dt * k1z
        else:
            h = dt / 2
            k2x, k2z, _ = self._derivative(st, t + h, x + h * k1x, z + h * k1z, snap, discs, held)
            k3x, k3z, _ = self._derivative(st, t + h, x + h * k2x, z + h * k2z, snap, discs, held)
            k4x, k4z, _ = self._derivative(st, t + dt, x + dt * k3x, z + dt * k3z, snap, discs, held)
            x1 = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            z1 = z + dt / 6 * (k1z + 2 * k2z + 2 * k3z + k4z)
        return x1, z1, u0

    # ------------------------------------------------------------------ guards
    def _lyapunov(self, st: _GroupState, ctx: Context, q: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Each robot's Lyapunov value in its mode ``q (n,)`` (NaN without one), for all robots of
        ``ctx`` or the ``rows`` (indices, in their order)."""
        rows = np.arange(ctx.n) if rows is None else rows
        out = np.full(rows.size, np.nan)
        for mi, mode in enumerate(st.controller.automaton.modes):
            if mode.lyapunov is None:
                continue
            here = q[rows] == mi
            if here.any():
                out[here] = mode.lyapunov(ctx if here.size == ctx.n and here.all() else ctx.subset(rows[here]))
        return out

    def _lyapunov_keys(self, st: _GroupState, ctx: Context, q: np.ndarray, rows: np.ndarray | None = None) -> list[str]:
        """Which Lyapunov function of its mode each robot's value belongs to (``Mode.lyapunov_key``)."""
        rows = np.arange(ctx.n) if rows is None else rows
        keys = [""] * rows.size
        for mi, mode in enumerate(st.controller.automaton.modes):
            if mode.lyapunov_key is None:
                continue
            here = q[rows] == mi
            if here.any():
                sub = ctx if here.size == ctx.n and here.all() else ctx.subset(rows[here])
                for j, key in zip(np.flatnonzero(here), mode.lyapunov_key(sub)):
                    keys[j] = str(key)
        return keys

    def _jumps(self, st: _GroupState, t: float, ctx: Context, active: np.ndarray) -> Context:
        """Fire guards until none holds; log events; return the context with updated ``z``."""
        ctrl = st.controller
        transitions = ctrl.automaton.transitions
        names = st.mode_names
        jumps_now = np.zeros(st.n, np.int64)
        leaves = ctrl.automaton.leaves
        for _ in range(self.sim.max_jumps_per_instant + 1):
            rows = np.flatnonzero(active)
            if rows.size == 0:
                return ctx
            fired = np.zeros(st.n, bool)
            new_q = st.q.copy()
            z = ctx.z.copy()
            jumped: list[tuple[np.ndarray, Transition, list[str]]] = []
            # guards are row-wise: each is evaluated on all the robots that may jump at this
            # instant (one context, so what its memo holds is computed once) and masked
            sub = ctx if rows.size == st.n else ctx.subset(active)
            first = ctrl.first_transition(sub, st.q[rows])
            for ti, (tr, src) in enumerate(zip(transitions, leaves)):
                if first is not None:
                    hit = first == ti
                else:
                    cand = ~fired[rows] & src[st.q[rows]]
                    if not cand.any():
                        continue
                    hit = cand & np.broadcast_to(np.asarray(tr.guard(sub), bool), (sub.n,))
                if not hit.any():
                    continue
                idx = rows[hit]
                sub_hit = sub if hit.all() else sub.subset(hit)
                if tr.reset is not None:
                    z[idx] = tr.reset(sub_hit)
                details = list(tr.detail(sub_hit)) if tr.detail is not None else []
                jumped.append((idx, tr, details))
                new_q[idx] = names.index(tr.target)
                fired[idx] = True
            if not jumped:
                return ctx
            sources = st.q
            st.q = new_q
            ctx = ctx.with_controller_state(z)
            jumps_now += fired
            self._after_switch(st, t, ctx, sources, jumped)
            for i in np.flatnonzero(jumps_now > self.sim.max_jumps_per_instant):
                self._zeno(st, int(i), t, f"more than {self.sim.max_jumps_per_instant} mode switches at one instant (Zeno)")
            active = active & fired & ~self.done[st.run_of]  # only robots that jumped can jump again now
        return ctx

    def _zeno(self, st: _GroupState, i: int, t: float, message: str) -> None:
        """Zeno behaviour of robot ``i``: raise, or (``on_failure="mark"``) end only its run."""
        robot, mode = st.group.names[st.member[i]], st.mode_names[st.q[i]]
        run = int(st.run_of[i])
        if self.on_failure == "raise":
            err = ZenoError(message, t=t, robot=robot, mode=mode)
            err.run = run  # type: ignore[attr-defined]
            raise err
        if not self.done[run]:
            self.failure[run] = {"t": t, "robot": robot, "mode": mode, "message": message, "kind": "zeno"}
            self._finish(run, "zeno", t)

    def _after_switch(self, st: _GroupState, t: float, ctx: Context, sources: np.ndarray,
                      jumped: list[tuple[np.ndarray, Transition, list[str]]]) -> None:
        """Switch bookkeeping of the robots that jumped (``jumped``: their indices, transition and
        details, per transition; ``sources (n,)``: the modes they left): events, counts, dwell,
        Zeno window, Lyapunov values at switch-in and the multiple-Lyapunov-function check."""
        idx = np.concatenate([rows for rows, _, _ in jumped])
        st.switches[idx] += 1
        v_in = self._lyapunov(st, ctx, st.q, idx)
        keys = self._lyapunov_keys(st, ctx, st.q, idx)
        names, robot_names = st.mode_names, st.group.names
        runs, members, left = st.run_of[idx].tolist(), st.member[idx].tolist(), sources[idx].tolist()
        values = v_in.tolist()
        j = 0
        for rows, tr, details in jumped if self.keep_history else ():
            for detail in itertools.islice(itertools.chain(details, itertools.repeat("")), rows.size):
                self.events.append(Event(runs[j], t, robot_names[members[j]], names[left[j]], tr.target, tr.reason,
                                         detail, values[j], keys[j]))
                j += 1
        rtol, atol = self.sim_rtol, self.sim_atol
        dwell = t - st.last_switch_t[idx]
        st.min_dwell[idx] = np.fmin(st.min_dwell[idx], dwell)
        st.last_switch_t[idx] = t
        finite = np.flatnonzero(np.isfinite(v_in))
        for j, i, mode in zip(finite.tolist(), idx[finite].tolist(), st.q[idx[finite]].tolist()):
            slot, value = (i, mode, keys[j]), values[j]
            prev = st.lyap_in.get(slot)
            if prev is not None and value > prev * (1 + rtol) + atol:
                st.mlf_violations.setdefault(i, []).append(
                    {"t": t, "mode": names[mode], "key": keys[j], "previous": prev, "value": value})
            st.lyap_in[slot] = value
        st.lyap_prev[idx] = v_in
        # Zeno window: K switches within W seconds
        times = st.switch_times
        times[idx, 1:] = times[idx, :-1]
        times[idx, 0] = t
        for i in idx[(t - times[idx, -1]) <= self.sim.zeno_window]:
            self._zeno(st, int(i), t, f"{self.sim.zeno_switches} mode switches within {self.sim.zeno_window:g} s "
                                      "(Zeno behaviour)")

    # ------------------------------------------------------------------ main loop
    @property
    def sim_rtol(self) -> float:
        return self.sim.lyapunov_rtol

    @property
    def sim_atol(self) -> float:
        return self.sim.lyapunov_atol

    @staticmethod
    def _draw_noise(st: _GroupState) -> None:
        """Noise of the readings taken at this instant (guards and the next step's flow share them)."""
        for name, noise in st.noises.items():
            st.step_noise[name] = noise.next()

    def _end_of_step(self, t: float, snap: np.ndarray, draw_noise: bool = True) -> None:
        """Sensors at the new state, goal and guard evaluation, Lyapunov tracking."""
        for st in self.states:
            if t > 0 and draw_noise:
                self._draw_noise(st)
            active = ~self.done[st.run_of]
            discs = self._discs(st, snap) if st.controller.sensors else None
            ctx = self._context(st, t, st.x, st.z, snap, discs)
            ctx = self._jumps(st, t, ctx, active)
            st.z = ctx.z
            if st.at_goal >= 0:
                newly = (st.q == st.at_goal) & np.isnan(st.t_goal)
                st.t_goal[newly] = t
            v = self._lyapunov(st, ctx, st.q)
            same = np.isfinite(v) & np.isfinite(st.lyap_prev) & active
            inc = same & (v > st.lyap_prev * (1 + self.sim_rtol) + self.sim_atol)
            if inc.any():
                st.lyap_increases += inc
                st.max_lyap_increase = np.where(inc, np.fmax(st.max_lyap_increase, v - st.lyap_prev), st.max_lyap_increase)
                st.first_increase_t = np.where(inc & np.isnan(st.first_increase_t), t, st.first_increase_t)
            st.lyap_prev = np.where(active, v, st.lyap_prev)
            st.last_lyap = v
            st.cached_ctx = ctx

    def _collisions(self, t: float, p0: list[np.ndarray], first: bool) -> None:
        runs = self.runs
        empty_world = self.world.circles.shape[0] == 0 and self.world.edges.shape[0] == 0
        for st, x0 in zip(self.states, p0):
            active = ~self.done[st.run_of]
            r = st.model.radius
            if not first:
                st.path_length += np.where(active, np.hypot(*(st.x[:, :2] - x0[:, :2]).T), 0.0)
            if empty_world:
                continue
            if first:
                clear, owner = self.world.disc_clearance(st.x[:, :2], np.full(st.n, r))
            else:
                clear, owner = self.world.swept_disc_clearance(x0[:, :2], st.x[:, :2], np.full(st.n, r))
            self._update_clearance(st, t, clear, owner, active, lambda o: self.world.obstacle_ids[o])
        if self.M > 1:
            from hybridnav.geometry import pairwise_disc_clearance, swept_pairwise_disc_clearance

            c1 = np.zeros((runs, self.M, 2))
            c0 = np.zeros((runs, self.M, 2))
            for st, x0 in zip(self.states, p0):
                c = st.group.count
                c1[:, st.offset:st.offset + c] = st.x[:, :2].reshape(runs, c, 2)
                c0[:, st.offset:st.offset + c] = x0[:, :2].reshape(runs, c, 2)
            if self.M >= GRID_FROM_ROBOTS:
                clear, other = DiscGrid(c1 if first else c0, self.radii).nearest(None if first else c1)
            elif first:
                clear, other = pairwise_disc_clearance(c1, self.radii)
            else:
                clear, other = swept_pairwise_disc_clearance(c0, c1, self.radii)
            for st in self.states:
                c = st.group.count
                cl = clear[:, st.offset:st.offset + c].reshape(-1)
                ot = other[:, st.offset:st.offset + c].reshape(-1)
                active = ~self.done[st.run_of]
                self._update_clearance(st, t, cl, ot, active, lambda o: self.robot_names[o])

    @staticmethod
    def _update_clearance(st: _GroupState, t: float, clear: np.ndarray, owner: np.ndarray, active: np.ndarray,
                          label: Callable[[int], str]) -> None:
        better = active & (clear < st.min_clear)
        st.min_clear = np.where(better, clear, st.min_clear)
        hit = active & (clear < 0) & np.isnan(st.t_collision)
        for i in np.flatnonzero(hit):
            st.t_collision[i] = t
            st.collision_with[i] = label(int(owner[i])) if owner[i] >= 0 else None

    def _record(self, t: float, counted: np.ndarray) -> None:
        """Append a sample; it is valid for the runs in ``counted (runs,)`` (those still going at
        the start of the step, so a run's final state is its last valid sample)."""
        if not self.keep_history:
            return
        cols = []
        for st in self.states:
            sp = st.model.speeds(st.x, st.last_u) if st.last_u is not None else st.model.speeds(st.x, st.u_prev)
            cols.append((st, st.x[:, :3].copy(), sp.copy(), st.q.copy(),
                         (st.last_lyap if st.last_lyap is not None else np.full(st.n, np.nan)).copy(), st.z.copy()))
        self._records.append((t, cols))
        self.n_recorded[counted] += 1

    def _patch_recorded_inputs(self, t: float, new: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                               x_before: list[np.ndarray]) -> None:
        """A sample at ``t`` shows the input applied from ``t`` on, known only after this step."""
        if not self._records or self._records[-1][0] != t:
            return
        for (st, _, sp, _, _, _), (_, _, u0), x0 in zip(self._records[-1][1], new, x_before):
            active = ~self.done[st.run_of]
            sp[active] = st.model.speeds(x0, u0)[active]

    def _check_finite(self, t: float) -> None:
        for st in self.states:
            bad = ~(np.isfinite(st.x).all(axis=1) & np.isfinite(st.z).all(axis=1)) & ~self.done[st.run_of]
            if not bad.any():
                continue
            for i in np.flatnonzero(bad):
                run = int(st.run_of[i])
                if self.done[run]:
                    continue
                info = {"t": t, "robot": st.group.names[st.member[i]], "mode": st.mode_names[st.q[i]],
                        "message": "the state became non-finite (NaN or infinity)", "kind": "non_finite"}
                self._fail(run, info)
            # keep the frozen runs' states finite so later arithmetic stays quiet
            st.x[bad] = np.nan_to_num(st.x[bad])
            st.z[bad] = np.nan_to_num(st.z[bad])

    def _fail(self, run: int, info: dict[str, Any]) -> None:
        self.failure[run] = info
        self._finish(run, "numerical_failure", info["t"])
        if self.on_failure == "raise":
            self._pending_error = info

    def _finish(self, run: int, reason: str, t: float) -> None:
        if not self.done[run]:
            self.done[run] = True
            self.stop_reason[run] = reason
            self.t_end[run] = t

    def _check_stops(self, t: float, last: bool | np.ndarray) -> None:
        """End the runs that reached their goal, collided or (``last``: bool or per run ``(runs,)``)
        took their last step."""
        stop_goal = self.sim.stop == "goal_reached"
        reached = np.zeros((self.runs, self.M), bool)
        collided = np.zeros(self.runs, bool)
        for st in self.states:
            c = st.group.count
            if st.at_goal >= 0:
                reached[:, st.offset:st.offset + c] = (st.q == st.at_goal).reshape(self.runs, c)
            collided |= (~np.isnan(st.t_collision)).reshape(self.runs, c).any(axis=1)
        going = ~self.done
        by_collision = going & collided if self.sim.on_collision == "stop" else np.zeros(self.runs, bool)
        by_goal = going & ~by_collision & (stop_goal and self.has_goal.any()) & reached[:, self.has_goal].all(axis=1)
        by_time = going & ~by_collision & ~by_goal & last
        for mask, reason in ((by_collision, "collision"), (by_goal, "goal_reached"), (by_time, "duration")):
            for run in np.flatnonzero(mask):
                self._finish(run, reason, t)

    def run(self) -> Trace:
        """Simulate to the end and return the trace (raises on failure with ``on_failure="raise"``)."""
        self.start()
        self.advance(self.n_steps)
        return self.finish()

    def start(self) -> None:
        """The state at ``t = 0``: controller states, initial modes, guards at ``t = 0``, the first
        sample."""
        self._pending_error: dict[str, Any] | None = None
        self._error: Exception | None = None
        self.k = 0
        self.t = 0.0
        self.k0 = np.zeros(self.runs, np.int64)  # the step at which each run (re)started
        self._snap = snap = self._snapshot()
        self._prev_snap = None
        self.input_override: np.ndarray | None = None
        try:
            for st in self.states:
                self._draw_noise(st)
                self._begin(st, snap, np.arange(st.n))
            self._end_of_step(0.0, snap)
            self._collisions(0.0, [st.x.copy() for st in self.states], first=True)
            self._check_stops(0.0, last=False)
            self._record(0.0, np.ones(self.runs, bool))
        except ZenoError as exc:  # only with on_failure="raise"
            self._zeno_raised(exc)

    def restart(self, runs: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Start the runs ``runs`` (sorted indices) again now, drawing from the generators
        ``rngs`` (one per run): the current step becomes their ``t = 0`` (start poses, controller
        states, modes, metrics and the guards at their start, as :meth:`start` does); the other
        runs are untouched.

        A restarted batch has no common time axis: samples and events are no longer kept
        (``keep_history`` turns off).
        """
        all_rngs = self.rngs
        for run, rng in zip(runs.tolist(), rngs):
            all_rngs[run] = rng
        again = np.zeros(self.runs, bool)
        again[runs] = True
        self.keep_history = False
        self.events.clear()
        self._records.clear()
        self.k0[runs] = self.k
        ended = self.done.copy()
        self.done = ~again  # the other runs are held while these start
        self.t_end[runs] = np.nan
        for run in runs.tolist():
            self.stop_reason[run] = self.failure[run] = None
        for st in self.states:  # start poses first: the order of draws of start()
            rows = np.flatnonzero(again[st.run_of])
            st.x, st.z, st.q, st.u_prev = st.x.copy(), st.z.copy(), st.q.copy(), st.u_prev.copy()
            st.x[rows] = st.model.initial_state(self._start_poses(st.group, st.offset, runs))
            st.z[rows], st.q[rows] = 0.0, 0
            st.u_prev[rows] = st.model.initial_input(rows.size)
            st.last_u = st.u_prev if st.last_u is not None else None
            for name, value in _METRICS_AT_START.items():
                getattr(st, name)[rows] = value
            restarted = set(rows.tolist())
            for i in restarted:
                st.collision_with[i] = None
                st.mlf_violations.pop(i, None)
            for slot in [slot for slot in st.lyap_in if slot[0] in restarted]:
                del st.lyap_in[slot]
            st.cached_ctx = None
        for st in self.states:
            rows = np.flatnonzero(again[st.run_of])
            for name, noise in st.noises.items():
                noise.restart(runs)
                st.step_noise[name] = st.step_noise[name].copy()
                st.step_noise[name][rows] = noise.next(runs)
        self._snap = snap = self._snapshot()
        if self._prev_snap is not None:  # no leader acceleration at a run's start
            self._prev_snap = self._prev_snap.copy()
            self._prev_snap[runs] = snap[runs]
        try:
            for st in self.states:
                self._begin(st, snap, np.flatnonzero(again[st.run_of]))
            self._end_of_step(self.t, snap, draw_noise=False)
            self._collisions(self.t, [st.x.copy() for st in self.states], first=True)
            self._check_stops(self.t, last=False)
        except ZenoError as exc:  # only with on_failure="raise"
            self._zeno_raised(exc)
        finally:
            self.done = np.where(again, self.done, ended)

    def _begin(self, st: _GroupState, snap: np.ndarray, rows: np.ndarray) -> None:
        """Controller states, initial modes and Lyapunov values of the robots ``rows`` at the start
        of their run (now)."""
        ctx0 = self._context(st, self.t, st.x, st.z, snap, self._discs(st, snap) if st.controller.sensors else None)
        if rows.size < st.n:
            ctx0 = ctx0.subset(rows)
        z = st.controller.initial_state(ctx0.x, ctx0)
        ctx0 = replace(ctx0, z=z)
        q = st.controller.initial_mode(ctx0).astype(np.int64)
        v0 = self._lyapunov(st, ctx0, q)
        keys0 = self._lyapunov_keys(st, ctx0, q)
        st.z[rows], st.q[rows] = z, q
        st.lyap_in.update({(int(rows[j]), int(q[j]), keys0[j]): float(v0[j]) for j in np.flatnonzero(np.isfinite(v0))})
        st.initial_lyapunov[rows] = v0
        st.lyap_prev[rows] = v0

    @property
    def finished(self) -> bool:
        """Whether every run has ended (or a failure stops the simulation)."""
        return bool(self.done.all()) or self._pending_error is not None or self.k - self.k0.max() >= self.n_steps

    def advance(self, steps: int) -> None:
        """Advance up to ``steps`` steps (fewer when every run ends first)."""
        dt = self.dt
        report_every = max(1, self.n_steps // 100)
        try:
            for _ in range(steps):
                k = self.k
                if k - self.k0.max() >= self.n_steps or self.done.all() or self._pending_error is not None:
                    break
                snap = self._snap
                self._prev_snap = snap if k > 0 else None
                x_before = [st.x.copy() for st in self.states]
                new = []
                with np.errstate(over="ignore", invalid="ignore"):  # non-finite states are reported below
                    for st in self.states:
                        discs = self._discs(st, snap) if st.controller.sensors else None
                        new.append(self._step_group(st, k, self.t, snap, discs))
                self._patch_recorded_inputs(self.t, new, x_before)
                self.t = t = round((k + 1) * dt, 12)  # no 11.950000000000001 in the outputs
                self.k = k + 1
                for st, (x1, z1, u0), x0 in zip(self.states, new, x_before):
                    active = ~self.done[st.run_of]
                    st.x = np.where(active[:, None], x1, x0)
                    st.z = np.where(active[:, None], z1, st.z)
                    st.u_prev = np.where(active[:, None], u0, st.u_prev)
                    st.last_u = st.u_prev
                    st.cached_ctx = None
                self._check_finite(t)
                if self._pending_error is not None:
                    break
                self._prev_snap = snap
                self._snap = snap = self._snapshot()
                self._end_of_step(t, snap)
                self._collisions(t, x_before, first=False)
                ended_before = self.done.copy()
                self._check_stops(t, last=k + 1 - self.k0 >= self.n_steps)
                ended_now = (self.done & ~ended_before).any()
                if ended_now or (self.record_all and (k + 1) % self.every == 0):
                    self._record(t, ~ended_before)
                if self.progress is not None and (k + 1) % report_every == 0:
                    self.progress((k + 1) / self.n_steps)
        except ZenoError as exc:  # only with on_failure="raise"
            self._zeno_raised(exc)

    def _zeno_raised(self, exc: ZenoError) -> None:
        self._error = exc
        info = {"t": exc.t, "robot": exc.robot, "mode": exc.mode, "message": exc.message, "kind": "zeno"}
        run = getattr(exc, "run", 0)
        self.failure[run] = info
        self._finish(run, "zeno", exc.t if exc.t is not None else self.t)
        self._pending_error = info

    def finish(self) -> Trace:
        """End the runs still going (at the current time) and return the trace; raise the
        pending failure with ``on_failure="raise"``."""
        t = self.t
        if not self._records or self._records[-1][0] != t:
            self._record(t, ~self.done)
        for run in np.flatnonzero(~self.done):
            self._finish(run, "duration", t)
        trace = self._trace()
        if self._pending_error is not None and self.on_failure == "raise":
            info = self._pending_error
            cls = ZenoError if info.get("kind") == "zeno" else NumericalError
            err = cls(info["message"], t=info["t"], robot=info["robot"], mode=info["mode"])
            err.trace = trace  # type: ignore[attr-defined]
            raise err from self._error
        return trace

    def _trace(self) -> Trace:
        runs, M = self.runs, self.M
        S = len(self._records)
        pose = np.zeros((runs, M, S, 3))
        speed = np.zeros((runs, M, S, 2))
        mode = np.zeros((runs, M, S), np.int16)
        lyap = np.full((runs, M, S), np.nan)
        times = np.array([r[0] for r in self._records])
        zs = [np.zeros((runs, st.group.count, S, st.controller.nz)) for st in self.states]
        for s, (_, cols) in enumerate(self._records):
            for gi, (st, xs, sp, q, v, z) in enumerate(cols):
                c = st.group.count
                sl = slice(st.offset, st.offset + c)
                zs[gi][:, :, s] = z.reshape(runs, c, -1)
                pose[:, sl, s] = xs.reshape(runs, c, 3)
                speed[:, sl, s] = sp.reshape(runs, c, 2)
                mode[:, sl, s] = q.reshape(runs, c)
                lyap[:, sl, s] = v.reshape(runs, c)
        # samples after a run's end repeat its final sample
        n_rec = np.minimum(self.n_recorded, S)
        for run in np.flatnonzero(n_rec < S):
            last = max(int(n_rec[run]) - 1, 0)
            pose[run, :, last + 1:] = pose[run, :, last:last + 1]
            speed[run, :, last + 1:] = speed[run, :, last:last + 1]
            mode[run, :, last + 1:] = mode[run, :, last:last + 1]
            lyap[run, :, last + 1:] = lyap[run, :, last:last + 1]
            for z in zs:
                z[run, :, last + 1:] = z[run, :, last:last + 1]
        pose[..., 2] = np.unwrap(pose[..., 2], axis=-1) if S > 1 else pose[..., 2]
        mode_names = tuple(st.mode_names for st in self.states for _ in range(st.group.count))
        final_index = np.maximum(n_rec - 1, 0)
        finals = pose[np.arange(runs), :, final_index].tolist()  # (runs, M, 3)
        metrics = self._all_metrics(finals)
        controller_state = tuple(z[:, k] for st, z in zip(self.states, zs) for k in range(st.group.count))
        writers = tuple(w for st in self.states for w in st.controller.output_writers)
        return Trace(
            t=times, robot_names=self.robot_names, pose=pose, speed=speed, mode=mode, lyapunov=lyap,
            mode_names=mode_names, n_recorded=n_rec, events=tuple(self.events), metrics=metrics,
            failure=tuple(self.failure), scenario_name=self.scenario.name, scenario_sha256=self.scenario.sha256,
            dt=self.dt, every=self.every, scenario=self.scenario,
            controller_state=controller_state,
            controller_state_names=tuple(st.controller.state_names for st in self.states for _ in range(st.group.count)),
            extras={"writers": tuple(dict.fromkeys(writers))} if writers else {},
        )

    def _all_metrics(self, finals: list[list[list[float]]]) -> tuple[dict[str, dict[str, Any]], ...]:
        """Per run, the ``summary.json`` robot entries (columns converted once, then zipped)."""
        out: list[dict[str, dict[str, Any]]] = [{} for _ in range(self.runs)]
        t_end = self.t_end.tolist()
        for st in self.states:
            c = st.group.count
            has_goal = st.at_goal >= 0
            reached = (~np.isnan(st.t_goal)).tolist() if has_goal else [None] * st.n
            cols = {
                "t_goal": _nums(st.t_goal), "collided": (st.min_clear < 0).tolist(),
                "t_collision": _nums(st.t_collision), "min_clearance": _nums(st.min_clear),
                "switches": st.switches.tolist(), "path_length": st.path_length.tolist(),
                "min_dwell": _nums(st.min_dwell), "increases": st.lyap_increases.tolist(),
                "max_increase": st.max_lyap_increase.tolist(), "first_increase": _nums(st.first_increase_t),
                "initial_lyapunov": _nums(st.initial_lyapunov),
            }
            for i in range(st.n):
                run, k = divmod(i, c)
                te = t_end[run]
                out[run][st.group.names[k]] = {
                    "reached_goal": reached[i],
                    "t_goal": cols["t_goal"][i] if reached[i] else None,
                    "collided": cols["collided"][i],
                    "t_collision": cols["t_collision"][i],
                    "collision_with": st.collision_with[i],
                    "min_clearance": cols["min_clearance"][i],
                    "switches": cols["switches"][i],
                    "path_length": cols["path_length"][i],
                    "final": finals[run][st.offset + k],
                    "t_end": te,
                    "stop_reason": self.stop_reason[run],
                    "diagnostics": {
                        "switches_per_second": cols["switches"][i] / te if te > 0 else 0.0,
                        "min_dwell_time": cols["min_dwell"][i],
                        "initial_lyapunov": cols["initial_lyapunov"][i],
                        "lyapunov_increases": cols["increases"][i],
                        "max_lyapunov_increase": cols["max_increase"][i],
                        "first_lyapunov_increase_t": cols["first_increase"][i],
                        "mlf_violations": st.mlf_violations.get(i, []),
                        "mlf_satisfied": i not in st.mlf_violations,
                    },
                }
        return tuple(out)


def _nums(values: np.ndarray) -> list[float | None]:
    """Finite floats, ``None`` elsewhere (strict JSON has no NaN or infinity)."""
    return [v if math.isfinite(v) else None for v in values.tolist()]
