"""Runs through the generated closed loop: robot-outer (:mod:`hybridnav.sim._closed_loop`) for
independent robots, step-outer (:mod:`hybridnav.sim._step_outer`) for robots that interact.

:func:`eligible` says whether a prepared engine's scenario can take this path (definition-based
controllers whose perception the loop computes itself: the time, a noise-free range ring and, for
robots of one run, the leader's state and the other robots' bodies); :func:`run_closed_loop` runs
it and assembles the same :class:`Trace` the reference engine would. Noisy rings stay on the
reference engine, which draws the noise from each run's generator.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import math
from collections.abc import Iterator, Sequence
from typing import Any, NamedTuple

import numpy as np

from hybridnav.errors import NumericalError, ZenoError
from hybridnav.laws import LEADER, RANGE_RING
from hybridnav.sim import _buffers
from hybridnav.sim._closed_loop import (
    _EV_FIELDS,
    _WORLD_ARRAYS,
    FAILURE_MESSAGES,
    LOWERED_STAGES,
    METRICS,
    STATUS_NAMES,
    closed_loop,
    parallel_params,
)
from hybridnav.sim._step_outer import ROBOT_OWNER, STEP_OUTER_STAGES
from hybridnav.sim._trace import Event, Events, Trace

__all__ = ["eligible", "run_closed_loop", "run_step_outer", "choose_target"]

_M = {name: i for i, name in enumerate(METRICS)}


def _metrics_at_start() -> np.ndarray:
    """A robot's metrics row ``M[i] (len(METRICS),)`` at ``t = 0`` (the others start at 0)."""
    row = np.zeros(len(METRICS))
    for name, value in (("min_clear", math.inf), ("t_collision", math.nan), ("collision_with", -1.0),
                        ("t_goal", math.nan), ("lyap_prev", math.nan), ("initial_lyapunov", math.nan),
                        ("first_increase_t", math.nan), ("min_dwell", math.inf), ("last_switch_t", math.nan),
                        ("last_lyap", math.nan), ("t_end", math.nan), ("failure_mode", -1.0)):
        row[_M[name]] = value
    return row


_METRICS_AT_START = _metrics_at_start()

#: Events a robot may log per call before the loop returns to flush them; its buffer holds one
#: instant's worth more (``max_jumps_per_instant + 2``). Small: the buffer is ``(N, events, 6 + D)``
#: and each robot writes its first rows, so the pages of all of it are zeroed at once (transparent
#: huge pages) — at 256 that was about a third of a 10 000-robot batch's time.
_EVENT_ROOM = 24
#: Robot-steps from which ``auto`` compiles (below, plain Python: no compile, no numba import).
_COMPILE_WORK = 150_000


def eligible(engine: Any) -> str | None:
    """Why the engine's scenario cannot run through the generated loop (``None`` if it can).

    One robot per run takes the robot-outer loop; several (robots that may see, follow or touch
    each other) the step-outer one, which also perceives a leader and other robots' bodies."""
    from hybridnav.hybrid import DefinedController

    interacting = engine.M > 1
    stages = set(STEP_OUTER_STAGES if interacting else LOWERED_STAGES)
    for st in engine.params.groups:
        group = st.group
        ctrl = group.controller
        if not isinstance(ctrl, DefinedController):
            return f"controller {ctrl.type!r} has no definition"
        definition = ctrl.definition
        measured = {stage.name for stage in definition.perception if stage.derive is None}
        if measured - stages or (ctrl.leader is not None and not interacting):
            return "the controller perceives what the generated loop does not compute"
        if LEADER in definition.perception and st.leader_index < 0:
            return "the controller follows a leader the loop cannot find"
        rings = 1 if RANGE_RING in definition.perception else 0
        if len(ctrl.sensors) != rings:
            return "the controller reads sensors its definition does not declare"
        if rings and group.sensors[ctrl.sensors[0]].noise_std > 0:
            return "noisy sensors (the reference engine draws the noise from each run's generator)"
    if engine.record_all and engine.every > 1 and engine.runs > 1:
        return "thinned recording of a batch"
    return None


def choose_target(engine: Any, backend: str) -> str | None:
    """``"numba"`` or ``"scalar"`` for ``backend`` ``"compiled"`` / ``"scalar"`` / ``"auto"``;
    ``None`` when ``auto`` prefers the NumPy reference engine: several robots of a sensing
    controller, too few robot-steps to compile (the Python loop casts the rays one by one, ~1 ms
    per robot-step, where the reference engine casts all robots at once), unless there are no
    more robots than the definition's ``python_batch`` (laws whose NumPy lowering costs more per
    step than that many robots' Python steps)."""
    if backend in ("compiled", "numba"):
        return "numba"
    if backend == "scalar":
        return "scalar"
    robots = engine.runs * engine.M
    if robots * engine.n_steps >= _COMPILE_WORK:
        return "numba"
    sensing = [st.controller.definition for st in engine.params.groups
               if RANGE_RING in st.controller.definition.perception]
    if sensing and robots > min(definition.python_batch for definition in sensing):
        return None
    return "scalar"


def _state_arrays(engine: Any, st: Any, x0: Any, n_details: int, events: int) -> tuple[dict[str, np.ndarray], int]:
    """A group's loop arrays (``st`` its parameters, ``x0`` its state at ``t = 0``) (rows as the group's robots: run-major) at ``t = 0`` — state (the
    controller state and mode from the NumPy lowering, once, batched), metrics, Lyapunov and Zeno
    memory, the recording slots and the event buffer of ``events`` per robot (see
    :func:`~hybridnav.sim._closed_loop.closed_loop`) — and the number of Lyapunov keys."""
    from hybridnav.hybrid import Context

    ctrl = st.controller
    definition = ctrl.definition
    n, nz, sim = st.n, definition.nz, engine.sim
    ctx0 = Context(t=0.0, x=x0.x, z=x0.z, index=st.member, world=engine.world, dt=engine.dt)
    z0 = ctrl.initial_state(x0.x, ctx0)
    q0 = ctrl.initial_mode(ctx0).astype(np.int64)
    M = np.tile(_METRICS_AT_START, (n, 1))
    n_keys = max(1, int(definition.n_keys(ctrl.params))) if definition.n_keys is not None else 1
    slots = (engine.n_steps // engine.every + 2) if engine.record_all else 2
    arrays = {
        "X": np.ascontiguousarray(x0.x, dtype=float),
        "Z": np.ascontiguousarray(z0, dtype=float).reshape(n, nz),
        "Q": q0.copy(),
        "UP": np.ascontiguousarray(x0.u_prev, dtype=float),
        "H": np.zeros((n, 2 + nz)),
        "STEP": np.full(n, -1, np.int64),
        "STATUS": np.zeros(n, np.int64),
        "M": M,
        "LYIN": np.full((n, len(definition.all_modes) * n_keys), np.nan),
        "ZT": np.full((n, sim.zeno_switches), -np.inf),
        # the recording slots and the event buffer: reused buffers (each slot a loop reads it wrote)
        "RK": _buffers.empty((n, slots), np.int64),
        "RX": _buffers.empty((n, slots, 3)),  # (robots, samples, 3): the trace's layout
        "RS": _buffers.empty((n, slots, 2)),
        "RQ": _buffers.empty((n, slots), np.int16),  # the trace's mode dtype: a view, no copy
        "RL": _buffers.empty((n, slots)),
        "RZ": _buffers.empty((n, slots, nz)),
        "NREC": np.zeros(n, np.int64),
        "EV": _buffers.empty((n, events, 6 + n_details)),
        "EVP": _buffers.empty((n, events)),
        "EVN": np.zeros(n, np.int64),
    }
    return arrays, n_keys


def _world_arrays(world: Any) -> tuple[Any, ...]:
    arrays = (world.circles, world.circle_owner, *world._loop_arrays())
    assert len(arrays) == _WORLD_ARRAYS
    return arrays


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """No cyclic garbage collection inside (restored after): assembling a batch's trace makes
    tens of thousands of containers (events, per-run metric entries), and the collections they
    trigger sweep the whole heap, numba's objects included, several times (measured: about a
    third of a 20-step batch of 10 000 ``gtg_ao_fw`` runs); cycles made inside are collected later."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def run_closed_loop(engine: Any, target: str) -> Trace:
    """Simulate the engine's scenario through the generated loop; raise as the engine does."""
    if engine.M > 1:
        return run_step_outer(engine, target)
    with _gc_paused():
        return _run_robot_outer(engine, target)


def _run_robot_outer(engine: Any, target: str) -> Trace:
    """:func:`run_closed_loop` of robots that do not interact (one robot per run)."""
    group = engine.groups[0]
    st = engine.params.groups[0]
    x0 = engine.state.groups[0]
    ctrl = group.controller
    model = group.model
    definition = ctrl.definition
    sim = engine.sim
    world = engine.world
    has_world = world.circles.shape[0] > 0 or world.edges.shape[0] > 0
    program = closed_loop(definition, model, integrator=sim.integrator, hold=st.hold_steps, has_world=has_world,
                          target=target, parallel=parallel_params(ctrl.params))
    room = _EVENT_ROOM
    buffer = room + sim.max_jumps_per_instant + 2
    A, n_keys = _state_arrays(engine, st, x0, program.n_details, buffer)
    n_steps = engine.n_steps
    every = engine.every
    record_all = engine.record_all
    world_arrays = _world_arrays(world)
    ring = _ring_arrays(group, ctrl, world)
    if not record_all:  # only t = 0 and each run's final sample are kept
        every = n_steps + 1
    events: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # per flush: robots, records, previous values
    EV, EVP, EVN = A["EV"], A["EVP"], A["EVN"]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        while True:
            program.run(*(A[name] for name in ("X", "Z", "Q", "UP", "H", "STEP", "STATUS", "M", "LYIN", "ZT")),
                        ctrl.params, model.params, world_arrays, ring,
                        float(model.radius), n_steps, float(engine.dt), every, True, sim.stop == "goal_reached",
                        sim.on_collision == "stop", float(sim.lyapunov_rtol), float(sim.lyapunov_atol),
                        float(sim.zeno_window), int(sim.max_jumps_per_instant), n_keys,
                        *(A[name] for name in ("RK", "RX", "RS", "RQ", "RL", "RZ", "NREC", "EV", "EVP", "EVN")), room)
            _flush_events(EV, EVP, EVN, events)
            if (A["STATUS"] != 0).all():
                break
    return _trace(engine, st, ctrl, definition, *(A[name] for name in ("M", "STATUS", "RK", "RX", "RS", "RQ", "RL",
                                                                       "RZ", "NREC")), events, record_all)


def _flush_events(EV: np.ndarray, EVP: np.ndarray, EVN: np.ndarray,
                  into: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
    """Append the records each robot logged in its buffers ``EV (n, E, 6 + D)``, ``EVP (n, E)``
    since the last flush (``EVN (n,)`` of them) to ``into`` as ``(rows (E_f,), records (E_f, 6 + D),
    previous (E_f,))``, and empty the buffers."""
    robots = np.flatnonzero(EVN)
    if robots.size:  # gather only the rows written: (robot, k) for k < EVN[robot], robot by robot
        counts = EVN[robots]
        rows = np.repeat(robots, counts)
        first = np.cumsum(counts) - counts
        slots = np.arange(rows.size) - np.repeat(first, counts)
        into.append((rows, EV[rows, slots], EVP[rows, slots]))
    EVN[:] = 0


def _ring_arrays(group: Any, ctrl: Any, world: Any) -> tuple[Any, ...]:
    """The ring tuple of the generated loop (see :data:`LOWERED_STAGES`): the controller's ring,
    or an empty one."""
    if not ctrl.sensors:
        return (np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0), 0.0, 0)
    sensor = group.sensors[ctrl.sensors[0]]
    rays = np.ascontiguousarray(sensor.rays, dtype=float)
    directions = np.ascontiguousarray(np.column_stack([np.cos(rays[:, 2]), np.sin(rays[:, 2])]))
    return (rays, directions, np.ascontiguousarray(sensor.max_range, dtype=float), float(sensor.min_range),
            int(world.n_shape_edges))


@functools.lru_cache(maxsize=4)
def _step_times(count: int, dt: float) -> np.ndarray:
    """The times ``(count,)`` of steps ``0 .. count - 1``, rounded as a trace's (kept: the runs of a
    scenario share them; read-only)."""
    times = np.round(np.arange(count) * dt, 12)
    times.flags.writeable = False
    return times


def _sample_times(engine: Any, M: np.ndarray, RK: np.ndarray, NREC: np.ndarray) -> tuple[int, np.ndarray]:
    """The trace's sample count ``S`` and times ``(S,)`` from each run's metrics ``M``, recorded
    steps ``RK`` and sample counts ``NREC`` (one row per run)."""
    runs, dt = engine.runs, engine.dt
    t_end_step = np.rint(M[:, _M["t_end"]] / dt).astype(np.int64)
    last_step = RK[np.arange(runs), np.maximum(NREC, 1) - 1]
    # a run that failed ends one step after its last sample (the engine samples that instant too)
    extra = (t_end_step > last_step).astype(np.int64)
    if engine.record_all and engine.every > 1:  # one run: its recorded steps, then its end
        k = int(NREC[0])
        steps = RK[0, :k] if not extra[0] else np.append(RK[0, :k], t_end_step[0])
    elif engine.record_all:  # every step of every run while it goes (the slots are the steps)
        count = int((NREC + extra).max())
        return count, _step_times(count, dt).copy()
    else:  # t = 0 and each run's final sample
        steps = np.array([0, int(t_end_step.max())])[:2 if (NREC + extra).max() > 1 else 1]
    return steps.size, np.round(steps * dt, 12)


def _raise_first_failure(engine: Any, trace: Trace, failures: list[dict[str, Any] | None]) -> Trace:
    """``trace``, or with ``on_failure="raise"`` the error of the first failed run (the trace
    attached), as the reference engine raises it."""
    first = next((info for info in failures if info is not None), None)
    if engine.on_failure == "raise" and first is not None:
        cls = ZenoError if first["kind"] == "zeno" else NumericalError
        err = cls(first["message"], t=first["t"], robot=first["robot"], mode=first["mode"])
        err.trace = trace  # type: ignore[attr-defined]
        raise err
    return trace


def _trace(engine: Any, st: Any, ctrl: Any, definition: Any, M: np.ndarray, STATUS: np.ndarray, RK: np.ndarray,
           RX: np.ndarray, RS: np.ndarray, RQ: np.ndarray, RL: np.ndarray, RZ: np.ndarray, NREC: np.ndarray,
           events: list[tuple[np.ndarray, np.ndarray, np.ndarray]], record_all: bool) -> Trace:
    runs = engine.runs
    dt = engine.dt
    names = definition.mode_names
    robot = st.group.names[0]
    S, times = _sample_times(engine, M, RK, NREC)
    # the kernel filled the slots after each run's end with its last sample: views, no copies
    pose = RX[:, None, :S]
    speed = RS[:, None, :S]
    mode = RQ[:, None, :S]
    lyap = RL[:, None, :S]
    zs = RZ[:, :S]
    n_rec = NREC.copy() if record_all else np.minimum(NREC, S)
    wrapped = np.flatnonzero(M[:, _M["wrapped"]] > 0)
    if S > 1 and wrapped.size:  # theta is continuous as integrated; a recorded jump of pi or more is unwrapped
        pose[wrapped, 0, :, 2] = np.unwrap(pose[wrapped, 0, :, 2], axis=-1)
    events_out, violations = _events([(events, definition, ctrl, (robot,))], dt)
    failures: list[dict[str, Any] | None] = [None] * runs
    stop_reason: list[str | None] = [STATUS_NAMES.get(status, "duration") for status in STATUS.tolist()]
    for i in np.flatnonzero(M[:, _M["failure"]]).tolist():
        kind, template = FAILURE_MESSAGES[int(M[i, _M["failure"]])]
        message = template.format(switches=engine.sim.zeno_switches, window=engine.sim.zeno_window,
                                  jumps=engine.sim.max_jumps_per_instant)
        failures[i] = {"t": float(M[i, _M["t_end"]]), "robot": robot, "mode": names[int(M[i, _M["failure_mode"]])],
                       "message": message, "kind": kind}
    final_index = np.maximum(n_rec - 1, 0)
    finals = pose[np.arange(runs), :, final_index].tolist()  # (runs, 1, 3)
    metrics = _metrics(engine, [_Part(st, {"M": M})], finals, stop_reason, violations)
    trace = Trace(
        t=times, robot_names=engine.robot_names, pose=pose, speed=speed, mode=mode, lyapunov=lyap,
        mode_names=(names,), n_recorded=n_rec, events=events_out, metrics=metrics,
        failure=tuple(failures), scenario_name=engine.scenario.name, scenario_sha256=engine.scenario.sha256,
        dt=dt, every=engine.every, scenario=engine.scenario, controller_state=(zs,),
        controller_state_names=(definition.state_names,),
        extras={"writers": tuple(dict.fromkeys(ctrl.output_writers))} if ctrl.output_writers else {},
    )
    return _raise_first_failure(engine, trace, failures)


def _events(groups: list[tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], Any, Any, tuple[str, ...]]],
            dt: float) -> tuple[Sequence[Event], dict[tuple[int, int], list[dict[str, Any]]]]:
    """The events of the flushed records of every group, in the engine's order (by time, group,
    jump round of the instant, transition, run, robot), decoded on first use (:class:`Events`),
    and per robot its multiple-Lyapunov-function violations, keyed by ``(group, row)``.

    ``groups``: per group of robots, ``(flushes, definition, controller, names)`` with ``names``
    the robot names of one run ``(C,)`` (the group's rows are run-major: ``row = run * C + member``)
    and ``flushes``, per flush of its event buffer, the row of each record ``(E_f,)``, the records
    ``(E_f, 6 + D)`` (columns of ``EV``, each robot's in the order logged) and the previous
    switch-in values ``(E_f,)`` (``EVP``).
    """
    logs = _event_logs(groups)
    if not logs:
        return (), {}
    count = sum(len(log.rows) for log in logs)
    return Events(count, functools.partial(_decode_events, logs, groups, dt)), _violations(logs, groups, dt)


class _EventLog(NamedTuple):
    """One group's flushed records, each robot's in the order logged: the group's index, rows
    ``(E,)``, records ``(E, 6 + D)``, previous switch-in values ``(E,)``, steps ``(E,)`` and jump
    rounds ``(E,)`` (how many of the robot's events came before at the same step)."""

    group: int
    rows: np.ndarray
    records: np.ndarray
    previous: np.ndarray
    steps: np.ndarray
    rounds: np.ndarray


def _event_logs(groups: list[tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], Any, Any, tuple[str, ...]]]
                ) -> list[_EventLog]:
    """The flushed records of the groups (as :func:`_events` takes them) with any, as one log each."""
    logs = []
    for g, (flushes, *_) in enumerate(groups):
        if not flushes:
            continue
        rows = np.concatenate([f[0] for f in flushes])
        # each robot's records in the order logged (flushes in order, a stable sort by row)
        logged = np.argsort(rows, kind="stable")
        rows = rows[logged]
        records = np.concatenate([f[1] for f in flushes])[logged]
        previous = np.concatenate([f[2] for f in flushes])[logged]
        steps = records[:, 0].astype(np.int64)
        first = np.ones(len(rows), bool)
        first[1:] = (rows[1:] != rows[:-1]) | (steps[1:] != steps[:-1])
        starts = np.maximum.accumulate(np.where(first, np.arange(len(rows)), 0))
        logs.append(_EventLog(g, rows, records, previous, steps, np.arange(len(rows)) - starts))
    return logs


def _key_texts(definition: Any, ctrl: Any, keys: np.ndarray, targets: np.ndarray) -> list[str]:
    """The Lyapunov key texts ``(E,)`` of switches into modes ``targets (E,)`` with keys ``keys (E,)``
    ("" into a mode without keys, or for a definition without key labels)."""
    out = [""] * len(targets)
    label = definition.key_label
    keyed = [mode.lyapunov_key is not None for mode in definition.all_modes]
    if label is None or not any(keyed):
        return out
    texts: dict[float, str] = {}
    for e, (key, dst) in enumerate(zip(keys.tolist(), targets.tolist())):
        if keyed[dst]:
            text = texts.get(key)
            if text is None:
                text = texts[key] = label(key, ctrl.labels)
            out[e] = text
    return out


def _violations(logs: list[_EventLog], groups: list[tuple[Any, ...]], dt: float
                ) -> dict[tuple[int, int], list[dict[str, Any]]]:
    """Per robot, keyed by ``(group, row)``, its multiple-Lyapunov-function violations in the
    order they happened: the switches whose record carries a previous switch-in value."""
    violations: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for log in logs:
        hits = np.flatnonzero(log.previous == log.previous)
        if not hits.size:
            continue
        _, definition, ctrl, _ = groups[log.group]
        modes = definition.mode_names
        records = log.records[hits]
        targets = records[:, 3].astype(np.int64)
        keys = _key_texts(definition, ctrl, records[:, 5], targets)
        for row, step, target, key, previous, value in zip(log.rows[hits].tolist(), log.steps[hits].tolist(),
                                                           targets.tolist(), keys, log.previous[hits].tolist(),
                                                           records[:, 4].tolist()):
            violations.setdefault((log.group, row), []).append(
                {"t": round(step * dt, 12), "mode": modes[target], "key": key, "previous": previous, "value": value})
    return violations


def _decode_events(logs: list[_EventLog], groups: list[tuple[Any, ...]], dt: float) -> tuple[Event, ...]:
    """The :class:`Event` objects of the logs, in the engine's order (see :func:`_events`): each
    field decoded per group as one column (names looked up by code, detail texts per transition)."""
    steps = np.concatenate([log.steps for log in logs])
    unique_steps, step_index = np.unique(steps, return_inverse=True)
    times = np.array([round(k * dt, 12) for k in unique_steps.tolist()])[step_index]
    order = np.lexsort((np.concatenate([log.rows for log in logs]),
                        np.concatenate([log.records[:, 1] for log in logs]).astype(np.int64),
                        np.concatenate([log.rounds for log in logs]),
                        np.concatenate([np.full(len(log.rows), log.group) for log in logs]), times))
    columns: list[list[np.ndarray]] = [[] for _ in range(8)]  # run, robot, source, target, reason, detail, v, key
    for log in logs:
        records = log.records
        _, definition, ctrl, names = groups[log.group]
        transitions = definition.all_transitions
        modes = np.array(definition.mode_names, dtype=object)
        fired = records[:, 1].astype(np.int64)
        target = records[:, 3].astype(np.int64)
        details = np.full(len(records), "", dtype=object)
        for ti, tr in enumerate(transitions):
            hits = np.flatnonzero(fired == ti)
            if not hits.size:
                continue
            if tr.detail:
                details[hits] = tr.format_details(records[hits, _EV_FIELDS:_EV_FIELDS + len(tr.detail)].tolist(),
                                                  ctrl.labels)
            else:
                details[hits] = tr.format_detail({}, ctrl.labels)
        run, member = np.divmod(log.rows, len(names))
        keys = np.empty(len(records), dtype=object)
        keys[:] = _key_texts(definition, ctrl, records[:, 5], target)
        for column, values in zip(columns, (run, np.array(names, dtype=object)[member],
                                            modes[records[:, 2].astype(np.int64)], modes[target],
                                            np.array([tr.reason for tr in transitions], dtype=object)[fired],
                                            details, records[:, 4], keys)):
            column.append(values)
    fields = [np.concatenate(column)[order].tolist() for column in columns]
    with _gc_paused():  # tens of thousands of new objects (see _gc_paused)
        return tuple(map(Event, fields[0], times[order].tolist(), *fields[1:]))


def _nums(values: np.ndarray) -> list[float | None]:
    """The values as Python floats, ``None`` where not finite."""
    out = values.astype(object)
    out[~np.isfinite(values)] = None
    return out.tolist()


class _Part:
    """One group's robots in the generated loop: its engine state ``st`` and loop arrays ``A``
    (NumPy; see :func:`_state_arrays`), with, for the step-outer loop, the values the phase
    functions run on (``raw``: the arrays themselves when compiled, nested lists in plain Python)."""

    def __init__(self, st: Any, A: dict[str, np.ndarray], lists: bool = False) -> None:
        self.st = st
        self.A = A
        self.count = st.group.count
        self.lists = lists
        self.raw: dict[str, Any] = {name: a.tolist() if lists else a for name, a in A.items()}

    def get(self, name: str) -> np.ndarray:
        """The array ``name`` with the values the phase functions left in it."""
        if self.lists and self.A[name].size:
            self.A[name][...] = self.raw[name]
        return self.A[name]

    def put(self, name: str, values: np.ndarray | None = None) -> None:
        """Give the phase functions the array ``name`` (``values``, or as the driver changed it)."""
        if values is not None:
            self.A[name] = values
        self.raw[name] = self.A[name].tolist() if self.lists else self.A[name]


def run_step_outer(engine: Any, target: str) -> Trace:
    """Simulate the engine's interacting robots through the step-outer loop (see
    :mod:`hybridnav.sim._step_outer`): every step, every robot advances from the snapshot at the
    step start, then every robot is sensed at its new state; raise as the engine does."""
    from hybridnav.geometry import DiscGrid, ring_reach
    from hybridnav.sim._simulate import GRID_FROM_ROBOTS
    from hybridnav.sim._step_outer import (
        bookkeeping,
        derived_columns,
        derived_widths,
        grid_arrays,
        obstacle_arrays,
        step_outer,
    )

    sim, world, dt = engine.sim, engine.world, float(engine.dt)
    runs, robots, n_steps = engine.runs, engine.M, engine.n_steps
    has_world = world.circles.shape[0] > 0 or world.edges.shape[0] > 0
    world_arrays = _world_arrays(world)
    grid = robots >= GRID_FROM_ROBOTS  # as the reference engine: a neighbour grid, else every body
    radii = np.ascontiguousarray(engine.params.radii, dtype=float)
    every = engine.every if engine.record_all else n_steps + 1
    # events per robot: the buffers are flushed after a step that leaves one with less than an
    # instant's worth of room (a step is one call per phase here, not many)
    buffer = 2 * (sim.max_jumps_per_instant + 2)
    room = buffer - (sim.max_jumps_per_instant + 2)
    rtol, atol = float(sim.lyapunov_rtol), float(sim.lyapunov_atol)
    zeno_window, max_jumps = float(sim.zeno_window), int(sim.max_jumps_per_instant)
    parts: list[_Part] = []
    calls: list[tuple[Any, ...]] = []

    def ring_of(st: Any) -> tuple[Any, ...]:
        return _ring_arrays(st.group, st.controller, world)

    for st, x0 in zip(engine.params.groups, engine.state.groups):
        ctrl, model = st.controller, st.model
        widths = derived_widths(ctrl.definition, model.nx, ctrl.params, ring_of(st)[2])
        program = step_outer(ctrl.definition, model, integrator=sim.integrator, hold=st.hold_steps,
                             has_world=has_world, target=target, widths=widths)
        A, n_keys = _state_arrays(engine, st, x0, program.n_details, buffer)
        A.update(RUN=st.run_of.astype(np.int64), MEMBER=(st.offset + st.member).astype(np.int64),
                 LD=np.zeros((st.n, 7)), LS=np.zeros((st.n, 7)), XB=np.zeros((st.n, 2)),
                 YK=np.zeros((st.n, len(ring_of(st)[0]))), YDK=np.zeros((st.n, derived_columns(widths))),
                 CB=np.full(st.n, -np.inf), RB=np.full(st.n, -np.inf), SAMPLE=np.ones(st.n, bool))
        parts.append(_Part(st, A, lists=target == "scalar"))
        calls.append((program.phases, ctrl.params, model.params, ring_of(st), float(model.radius), n_keys))
    # the world's obstacles in a grid answering every ring's queries from one cell
    obstacles = obstacle_arrays(world, target, max((ring_reach(c[3][0], c[3][2]) for c in calls), default=0.0))
    run_status = np.zeros(runs, np.int64)  # 0 going, else STATUS_NAMES
    books = bookkeeping(target)
    # per group, its flushes of the event buffers (as run_closed_loop's)
    events: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in parts]

    def phase(name: str, k: int, near: tuple[Any, ...], first: bool = False, starts: np.ndarray | None = None,
              travel: float = 0.0) -> None:
        """Call the phase ``name`` of every group (``starts``: the bodies' centres at the step
        start, ``near[0]`` unless given, and ``travel`` for the robot-robot clearance)."""
        starts = near[0] if starts is None else starts
        for part, (phases, p, m, ring, radius, n_keys) in zip(parts, calls):
            r = part.raw
            phases[name](r["X"], r["Z"], r["Q"], r["UP"], r["H"], r["STEP"], r["STATUS"], r["M"], r["LYIN"], r["ZT"],
                         p, m, world_arrays, ring, radius, dt, rtol, atol, zeno_window, max_jumps, n_keys, r["RK"],
                         r["RX"], r["RS"], r["RQ"], r["RL"], r["RZ"], r["NREC"], r["EV"], r["EVP"], r["EVN"], r["RUN"],
                         r["MEMBER"], near, r["LD"], r["LS"], r["XB"], r["YK"], r["YDK"], r["CB"], r["RB"], r["SAMPLE"],
                         k, first, starts, travel)

    def snapshot() -> np.ndarray:
        """Every robot's pose and speeds ``(runs, M, 5)``, as the reference engine's snapshot."""
        snap = np.zeros((runs, robots, 5))
        for part in parts:
            st, c = part.st, part.count
            X = part.get("X")
            snap[:, st.offset:st.offset + c, :3] = X[:, :3].reshape(runs, c, 3)
            snap[:, st.offset:st.offset + c, 3:] = st.model.speeds(X, part.get("UP")).reshape(runs, c, 2)
        return snap

    def perceive(snap: np.ndarray, prev: np.ndarray | None) -> tuple[Any, ...]:
        """The leaders' states of the followers (the speeds' finite differences since ``prev``;
        zero at the integrator's inner stages) and the bodies of the snapshot ``snap``: the phase
        functions' ``near`` tuple (through a neighbour grid from ``GRID_FROM_ROBOTS`` robots)."""
        for part in parts:
            leader, rows = part.st.leader_index, part.st.run_of
            if leader < 0:
                continue
            rates = (snap[rows, leader, 3:] - prev[rows, leader, 3:]) / dt if prev is not None else np.zeros((rows.size, 2))
            state = np.concatenate([snap[rows, leader], rates], axis=1)
            inner = state.copy()
            inner[:, 5:] = 0.0
            part.put("LD", state)
            part.put("LS", inner)
        bodies = DiscGrid(snap[..., :2], radii) if grid else None
        return grid_arrays(snap[..., :2], radii, bodies, obstacles)

    def end_runs(t: float) -> None:
        """A run in which a robot finished (a non-finite state, Zeno) ends there for every robot."""
        ended = np.zeros(runs, np.int64)
        for part in parts:  # the first robot of the run, in the engine's order, gives the reason
            books.first_finished(part.get("STATUS"), part.A["RUN"], run_status, ended)
        stop(ended, t)

    def stop(codes: np.ndarray, t: float) -> None:
        """End the runs with ``codes (runs,) != 0`` now, with those reasons."""
        if not codes.any():
            return
        run_status[:] = np.where(run_status == 0, codes, run_status)
        for part in parts:
            books.finish_with_run(part.get("STATUS"), part.A["RUN"], part.get("M"), run_status, t)
            part.put("STATUS")
            part.put("M")

    def stops(t: float, last: bool) -> None:
        """End the runs that collided, reached every goal or took their last step (the engine's rules)."""
        going = run_status == 0
        collided = np.zeros(runs, bool)
        reached = np.ones(runs, bool)
        goals = False
        for part in parts:
            with_goal = part.st.controller.goal_radius is not None
            goals = goals or with_goal
            books.run_outcomes(part.get("M"), part.get("Q"), part.A["RUN"], with_goal, part.st.at_goal, collided,
                               reached)
        by_collision = going & collided if sim.on_collision == "stop" else np.zeros(runs, bool)
        by_goal = going & ~by_collision & (sim.stop == "goal_reached" and goals) & reached
        by_time = going & ~by_collision & ~by_goal & last
        stop(np.select([by_collision, by_goal, by_time], [3, 2, 1], 0), t)

    def record(k: int, going_before: np.ndarray) -> None:
        periodic = engine.record_all and (every == 1 or k % every == 0)
        sample = going_before & ((run_status != 0) | periodic)
        if sample.any():
            for part in parts:
                part.put("SAMPLE", sample[part.st.run_of])
            phase("record", k, near)

    def flush(force: bool = False) -> None:
        for g, part in enumerate(parts):
            EVN = part.get("EVN")
            if not force and EVN.max(initial=0) <= room:
                continue
            if EVN.any():
                _flush_events(part.get("EV"), part.get("EVP"), EVN, events[g])
                part.put("EVN")

    report_every = max(1, n_steps // 100)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        snap = snapshot()
        near = perceive(snap, None)
        phase("begin", 0, near)
        end_runs(0.0)
        phase("collide", 0, near, first=True)  # (the static clearances, to the world and between robots)
        stops(0.0, last=False)
        phase("record", 0, near)
        flush()
        for k in range(n_steps):
            if (run_status != 0).all():
                break
            t = round((k + 1) * dt, 12)
            phase("advance", k, near)
            end_runs(t)
            prev, snap = snap, snapshot()
            starts = near[0]
            near = perceive(snap, prev)
            phase("settle", k + 1, near)
            end_runs(t)
            phase("collide", k + 1, near, starts=starts, travel=books.largest_travel(starts, near[0]))
            going_before = run_status == 0
            stops(t, last=k + 1 >= n_steps)
            record(k + 1, going_before)
            flush()
            if engine.progress is not None and (k + 1) % report_every == 0:
                engine.progress((k + 1) / n_steps)
        flush(force=True)
    for part in parts:
        for name in part.A:
            part.get(name)
        _repeat_last_sample(part.A)
    return _step_outer_trace(engine, parts, events)


def _repeat_last_sample(A: dict[str, np.ndarray]) -> None:
    """The recording slots after each robot's last sample repeat it (as the compiled loop leaves them)."""
    slots = A["RK"].shape[1]
    last = np.maximum(A["NREC"], 1) - 1
    index = np.minimum(np.arange(slots)[None, :], last[:, None])
    for name in ("RK", "RQ", "RL"):
        A[name][...] = np.take_along_axis(A[name], index, axis=1)
    for name in ("RX", "RS", "RZ"):
        A[name][...] = np.take_along_axis(A[name], index[..., None], axis=1)


def _step_outer_trace(engine: Any, parts: list[_Part],
                      events: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]]) -> Trace:
    """The trace of the loop's arrays (``parts``: one per group) and flushed ``events`` (per group,
    as :func:`_events` takes them), as the reference engine assembles it."""
    runs = engine.runs
    dt = engine.dt
    record_all = engine.record_all
    lead = parts[0]
    first_rows = np.arange(runs) * lead.count  # each run's first robot: a run's robots sample together
    M0, RK0, NREC0 = lead.A["M"][first_rows], lead.A["RK"][first_rows], lead.A["NREC"][first_rows]
    S, times = _sample_times(engine, M0, RK0, NREC0)

    def robots(name: str) -> np.ndarray:
        """The recording ``name`` as ``(runs, M, S, ...)``: views of one group's slots (no copies)."""
        arrays = [part.A[name].reshape(runs, part.count, *part.A[name].shape[1:])[:, :, :S] for part in parts]
        return arrays[0] if len(arrays) == 1 else np.concatenate(arrays, axis=1)

    pose, speed, mode, lyap = robots("RX"), robots("RS"), robots("RQ"), robots("RL")
    zs = tuple(z for part in parts for z in part.A["RZ"].reshape(runs, part.count, *part.A["RZ"].shape[1:])[:, :, :S]
               .swapaxes(0, 1))
    n_rec = NREC0.copy() if record_all else np.minimum(NREC0, S)
    wrapped = [(i // part.count, part.st.offset + i % part.count)
               for part in parts for i in np.flatnonzero(part.A["M"][:, _M["wrapped"]] > 0).tolist()]
    if S > 1 and wrapped:  # theta is continuous as integrated; a recorded jump of pi or more is unwrapped
        run_index, robot_index = (np.array(v) for v in zip(*wrapped))
        pose[run_index, robot_index, :, 2] = np.unwrap(pose[run_index, robot_index, :, 2], axis=-1)
    out_events, violations = _events([(flushes, part.st.controller.definition, part.st.controller, part.st.group.names)
                                      for part, flushes in zip(parts, events)], dt)
    failures: list[dict[str, Any] | None] = [None] * runs
    for part in parts:  # the first failing robot of a run, in the engine's order
        M = part.A["M"]
        names = part.st.controller.definition.mode_names
        for i in np.flatnonzero(M[:, _M["failure"]]).tolist():
            run, member = divmod(i, part.count)
            if failures[run] is None:
                kind, template = FAILURE_MESSAGES[int(M[i, _M["failure"]])]
                message = template.format(switches=engine.sim.zeno_switches, window=engine.sim.zeno_window,
                                          jumps=engine.sim.max_jumps_per_instant)
                failures[run] = {"t": float(M[i, _M["t_end"]]), "robot": part.st.group.names[member],
                                 "mode": names[int(M[i, _M["failure_mode"]])], "message": message, "kind": kind}
    stop_reason = [STATUS_NAMES.get(int(status), "duration") for status in lead.A["STATUS"][first_rows].tolist()]
    final_index = np.maximum(n_rec - 1, 0)
    finals = pose[np.arange(runs), :, final_index].tolist()  # (runs, M, 3)
    metrics = _metrics(engine, parts, finals, stop_reason, violations)
    writers = tuple(w for part in parts for w in part.st.controller.output_writers)
    definitions = [part.st.controller.definition for part in parts]  # (each robot's: its group's, looked up once)
    trace = Trace(
        t=times, robot_names=engine.robot_names, pose=pose, speed=speed, mode=mode, lyapunov=lyap,
        mode_names=sum(((d.mode_names,) * part.count for d, part in zip(definitions, parts)), ()),
        n_recorded=n_rec, events=out_events, metrics=metrics,
        failure=tuple(failures), scenario_name=engine.scenario.name, scenario_sha256=engine.scenario.sha256,
        dt=dt, every=engine.every, scenario=engine.scenario, controller_state=zs,
        controller_state_names=sum(((d.state_names,) * part.count for d, part in zip(definitions, parts)), ()),
        extras={"writers": tuple(dict.fromkeys(writers))} if writers else {},
    )
    return _raise_first_failure(engine, trace, failures)


@_gc_paused()  # (several containers per robot: see _gc_paused)
def _metrics(engine: Any, parts: list[_Part], finals: list[list[list[float]]], stop_reason: list[str | None],
             violations: dict[tuple[int, int], list[dict[str, Any]]]) -> tuple[dict[str, dict[str, Any]], ...]:
    """Per run, the ``summary.json`` robot entries (as the reference engine writes them), from
    each group's metrics ``part.A["M"]``; ``finals`` ``(runs, M, 3)``, ``violations`` keyed by
    ``(group, row)``."""
    ids = engine.world.obstacle_ids
    out: list[dict[str, dict[str, Any]]] = [{} for _ in finals]
    for g, part in enumerate(parts):
        st = part.st
        col = {name: part.A["M"][:, j] for name, j in _M.items()}
        has_goal = st.at_goal >= 0
        reached = (~np.isnan(col["t_goal"])).tolist() if has_goal else [None] * st.n
        t_goal = _nums(col["t_goal"])
        t_collision = _nums(col["t_collision"])
        min_clear = _nums(col["min_clear"])
        collided = (col["min_clear"] < 0).tolist()
        switches = col["switches"].astype(np.int64).tolist()
        path = col["path_length"].tolist()
        min_dwell = _nums(col["min_dwell"])
        increases = col["lyap_increases"].astype(np.int64).tolist()
        max_increase = col["max_lyap_increase"].tolist()
        first_increase = _nums(col["first_increase_t"])
        initial = _nums(col["initial_lyapunov"])
        t_end = col["t_end"].tolist()
        owners = col["collision_with"].astype(np.int64).tolist()
        for i in range(st.n):
            run, member = divmod(i, part.count)
            te = t_end[i]
            owner = owners[i]
            if t_collision[i] is None or owner == -1:
                collision_with = None
            else:
                collision_with = ids[owner] if owner >= 0 else engine.robot_names[int(ROBOT_OWNER) - owner]
            out[run][st.group.names[member]] = {
                "reached_goal": reached[i],
                "t_goal": t_goal[i] if reached[i] else None,
                "collided": collided[i],
                "t_collision": t_collision[i],
                "collision_with": collision_with,
                "min_clearance": min_clear[i],
                "switches": switches[i],
                "path_length": path[i],
                "final": finals[run][st.offset + member],
                "t_end": te,
                "stop_reason": stop_reason[run],
                "diagnostics": {
                    "switches_per_second": switches[i] / te if te > 0 else 0.0,
                    "min_dwell_time": min_dwell[i],
                    "initial_lyapunov": initial[i],
                    "lyapunov_increases": increases[i],
                    "max_lyapunov_increase": max_increase[i],
                    "first_lyapunov_increase_t": first_increase[i],
                    "mlf_violations": violations.get((g, i), []),
                    "mlf_satisfied": (g, i) not in violations,
                },
            }
    return tuple(out)
