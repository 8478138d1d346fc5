"""Independent runs through the generated closed loop (see :mod:`hybridnav.sim._closed_loop`).

:func:`eligible` says whether a prepared engine's scenario can take this path (one robot per
run, a definition-based controller whose perception the loop computes itself: the time and a
noise-free range ring); :func:`run_closed_loop` runs it and assembles the same :class:`Trace` the
reference engine would. Noisy rings stay on the reference engine, which draws the noise from each
run's generator.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav.errors import NumericalError, ZenoError
from hybridnav.laws import RANGE_RING
from hybridnav.sim._closed_loop import (
    _EV_FIELDS,
    _WORLD_ARRAYS,
    FAILURE_MESSAGES,
    LOWERED_STAGES,
    METRICS,
    STATUS_NAMES,
    closed_loop,
)
from hybridnav.sim._trace import Event, Trace

__all__ = ["eligible", "run_closed_loop", "choose_target"]

_M = {name: i for i, name in enumerate(METRICS)}
#: Events a robot may log per call before the loop returns to flush them.
_EVENT_BUFFER = 256
#: Robot-steps from which ``auto`` compiles (below, plain Python: no compile, no numba import).
_COMPILE_WORK = 150_000


def eligible(engine: Any) -> str | None:
    """Why the engine's scenario cannot run through the generated loop (``None`` if it can)."""
    from hybridnav.hybrid import DefinedController

    if len(engine.groups) != 1 or engine.M != 1:
        return "robots interact"
    group = engine.groups[0]
    ctrl = group.controller
    if not isinstance(ctrl, DefinedController):
        return f"controller {ctrl.type!r} has no definition"
    definition = ctrl.definition
    measured = {stage.name for stage in definition.perception if stage.derive is None}
    if measured - set(LOWERED_STAGES) or ctrl.leader is not None:
        return "the controller perceives what the generated loop does not compute"
    rings = 1 if RANGE_RING in definition.perception else 0
    if len(ctrl.sensors) != rings:
        return "the controller reads sensors its definition does not declare"
    if rings and group.sensors[ctrl.sensors[0]].noise_std > 0:
        return "noisy sensors (the reference engine draws the noise from each run's generator)"
    if ctrl.output_kind != "velocity":
        return "force-output controller"
    if engine.record_all and engine.every > 1 and engine.runs > 1:
        return "thinned recording of a batch"
    return None


def choose_target(engine: Any, backend: str) -> str | None:
    """``"numba"`` or ``"scalar"`` for ``backend`` ``"compiled"`` / ``"scalar"`` / ``"auto"``;
    ``None`` for the NumPy reference engine: a definition whose laws do not compile with numba
    (``Definition.numba``) asked for ``"compiled"``; or, with ``auto``, a batch of a sensing controller
    too small to compile (the Python loop casts the rays one by one, ~1 ms per robot-step, where
    the reference engine casts the whole batch at once)."""
    if backend == "scalar":
        return "scalar"
    lowers = engine.groups[0].controller.definition.numba  # False: plain Python only
    if backend in ("compiled", "numba"):
        return "numba" if lowers else None
    work = engine.runs * engine.n_steps
    if work >= _COMPILE_WORK and lowers:
        return "numba"
    if engine.runs > 1 and RANGE_RING in engine.groups[0].controller.definition.perception:
        return None
    return "scalar"


def run_closed_loop(engine: Any, target: str) -> Trace:
    """Simulate the engine's scenario through the generated loop; raise as the engine does."""
    group = engine.groups[0]
    st = engine.states[0]
    ctrl = group.controller
    model = group.model
    definition = ctrl.definition
    n = st.n
    nz = definition.nz
    sim = engine.sim
    world = engine.world
    has_world = world.circles.shape[0] > 0 or world.edges.shape[0] > 0
    program = closed_loop(definition, model, integrator=sim.integrator, hold=st.hold_steps, has_world=has_world,
                          target=target)
    # t = 0: controller state and mode from the NumPy lowering (once, batched)
    from hybridnav.hybrid import Context

    ctx0 = Context(t=0.0, x=st.x, z=st.z, index=st.member, world=world, dt=engine.dt)
    z0 = ctrl.initial_state(st.x, ctx0)
    q0 = ctrl.initial_mode(ctx0).astype(np.int64)
    X = np.ascontiguousarray(st.x, dtype=float)
    Z = np.ascontiguousarray(z0, dtype=float).reshape(n, nz)
    Q = q0.copy()
    UP = np.ascontiguousarray(st.u_prev, dtype=float)
    H = np.zeros((n, 2 + nz))
    STEP = np.full(n, -1, np.int64)
    STATUS = np.zeros(n, np.int64)
    M = np.zeros((n, len(METRICS)))
    for name, value in (("min_clear", math.inf), ("t_collision", math.nan), ("collision_with", -1.0),
                        ("t_goal", math.nan), ("lyap_prev", math.nan), ("initial_lyapunov", math.nan),
                        ("first_increase_t", math.nan), ("min_dwell", math.inf), ("last_switch_t", math.nan),
                        ("last_lyap", math.nan), ("t_end", math.nan), ("failure_mode", -1.0)):
        M[:, _M[name]] = value
    n_keys = max(1, int(definition.n_keys(ctrl.params))) if definition.n_keys is not None else 1
    LYIN = np.full((n, len(definition.all_modes) * n_keys), np.nan)
    ZT = np.full((n, sim.zeno_switches), -np.inf)
    n_steps = engine.n_steps
    every = engine.every
    record_all = engine.record_all
    slots = (n_steps // every + 2) if record_all else 2
    RK = np.zeros((n, slots), np.int64)
    RX = np.zeros((n, slots, 3))  # (runs, samples, 3): the trace's layout
    RS = np.zeros((n, slots, 2))
    RQ = np.zeros((n, slots), np.int16)  # the trace's mode dtype: a view, no copy
    RL = np.full((n, slots), np.nan)
    RZ = np.zeros((n, slots, nz))
    NREC = np.zeros(n, np.int64)
    D = program.n_details
    EV = np.zeros((n, _EVENT_BUFFER, 6 + D))
    EVP = np.zeros((n, _EVENT_BUFFER))
    EVN = np.zeros(n, np.int64)
    room = _EVENT_BUFFER - (sim.max_jumps_per_instant + 2)
    world_arrays = (world.circles, world.circle_owner, *world._loop_arrays())
    assert len(world_arrays) == _WORLD_ARRAYS
    ring = _ring_arrays(group, ctrl, world)
    if not record_all:  # only t = 0 and each run's final sample are kept
        every = n_steps + 1
    events: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # per flush: robots, records, previous values
    slot = np.arange(_EVENT_BUFFER)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        while True:
            program.run(X, Z, Q, UP, H, STEP, STATUS, M, LYIN, ZT, ctrl.params, model.params, world_arrays, ring,
                        float(model.radius), n_steps, float(engine.dt), every, True, sim.stop == "goal_reached",
                        sim.on_collision == "stop", float(sim.lyapunov_rtol), float(sim.lyapunov_atol),
                        float(sim.zeno_window), int(sim.max_jumps_per_instant), n_keys,
                        RK, RX, RS, RQ, RL, RZ, NREC, EV, EVP, EVN, room)
            logged = slot < EVN[:, None]  # (n, E): the records each robot logged since the last flush
            if EVN.any():
                events.append((np.nonzero(logged)[0], EV[logged], EVP[logged]))
            EVN[:] = 0
            if (STATUS != 0).all():
                break
    return _trace(engine, st, ctrl, definition, M, STATUS, RK, RX, RS, RQ, RL, RZ, NREC, events, record_all)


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


def _trace(engine: Any, st: Any, ctrl: Any, definition: Any, M: np.ndarray, STATUS: np.ndarray, RK: np.ndarray,
           RX: np.ndarray, RS: np.ndarray, RQ: np.ndarray, RL: np.ndarray, RZ: np.ndarray, NREC: np.ndarray,
           events: list[tuple[np.ndarray, np.ndarray, np.ndarray]], record_all: bool) -> Trace:
    runs = engine.runs
    dt = engine.dt
    names = definition.mode_names
    robot = st.group.names[0]
    t_end_step = np.rint(M[:, _M["t_end"]] / dt).astype(np.int64)
    last_step = RK[np.arange(runs), np.maximum(NREC, 1) - 1]
    # a run that failed ends one step after its last sample (the engine samples that instant too)
    extra = (t_end_step > last_step).astype(np.int64)
    if record_all and engine.every > 1:  # one run: its recorded steps, then its end
        k = int(NREC[0])
        steps = RK[0, :k] if not extra[0] else np.append(RK[0, :k], t_end_step[0])
        S = steps.size
    elif record_all:  # every step of every run while it goes (the slots are the steps)
        S = int((NREC + extra).max())
        steps = np.arange(S)
    else:  # t = 0 and each run's final sample
        S = 2 if (NREC + extra).max() > 1 else 1
        steps = np.array([0, int(t_end_step.max())])[:S]
    times = np.round(steps * dt, 12)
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
    events_out, violations = _events(events, definition, ctrl, robot, dt)
    failures: list[dict[str, Any] | None] = [None] * runs
    stop_reason: list[str | None] = [STATUS_NAMES.get(status, "duration") for status in STATUS.tolist()]
    for i in np.flatnonzero(M[:, _M["failure"]]).tolist():
        kind, template = FAILURE_MESSAGES[int(M[i, _M["failure"]])]
        message = template.format(switches=engine.sim.zeno_switches, window=engine.sim.zeno_window,
                                  jumps=engine.sim.max_jumps_per_instant)
        failures[i] = {"t": float(M[i, _M["t_end"]]), "robot": robot, "mode": names[int(M[i, _M["failure_mode"]])],
                       "message": message, "kind": kind}
    final_index = np.maximum(n_rec - 1, 0)
    finals = pose[np.arange(runs), 0, final_index].tolist()
    metrics = _metrics(engine, st, M, finals, stop_reason, violations)
    trace = Trace(
        t=times, robot_names=engine.robot_names, pose=pose, speed=speed, mode=mode, lyapunov=lyap,
        mode_names=(names,), n_recorded=n_rec, events=events_out, metrics=metrics,
        failure=tuple(failures), scenario_name=engine.scenario.name, scenario_sha256=engine.scenario.sha256,
        dt=dt, every=engine.every, scenario=engine.scenario, controller_state=(zs,),
        controller_state_names=(definition.state_names,),
        extras={"writers": tuple(dict.fromkeys(ctrl.output_writers))} if ctrl.output_writers else {},
    )
    first = next((i for i in range(runs) if failures[i] is not None), None)
    if engine.on_failure == "raise" and first is not None:
        info = failures[first]
        assert info is not None
        cls = ZenoError if info["kind"] == "zeno" else NumericalError
        err = cls(info["message"], t=info["t"], robot=info["robot"], mode=info["mode"])
        err.trace = trace  # type: ignore[attr-defined]
        raise err
    return trace


def _events(flushes: list[tuple[np.ndarray, np.ndarray, np.ndarray]], definition: Any, ctrl: Any, robot: str,
            dt: float) -> tuple[tuple[Event, ...], dict[int, list[dict[str, Any]]]]:
    """The events of the flushed records, in the engine's order (by time, then jump round of the
    instant, transition and run), and per run its multiple-Lyapunov-function violations.

    ``flushes``: per flush of the event buffer, the robot of each record ``(E_f,)``, the records
    ``(E_f, 6 + D)`` (columns of ``EV``, each robot's in the order logged) and the previous
    switch-in values ``(E_f,)`` (``EVP``).
    """
    if not flushes:
        return (), {}
    runs = np.concatenate([f[0] for f in flushes])
    records = np.concatenate([f[1] for f in flushes])
    previous = np.concatenate([f[2] for f in flushes])
    # each robot's records in the order logged (flushes in order, a stable sort by robot)
    logged = np.argsort(runs, kind="stable")
    runs, records, previous = runs[logged], records[logged], previous[logged]
    steps = records[:, 0].astype(np.int64)
    # jump round: how many of the robot's events came before at the same step
    first = np.ones(len(runs), bool)
    first[1:] = (runs[1:] != runs[:-1]) | (steps[1:] != steps[:-1])
    starts = np.maximum.accumulate(np.where(first, np.arange(len(runs)), 0))
    jump_round = np.arange(len(runs)) - starts
    unique_steps, step_index = np.unique(steps, return_inverse=True)
    step_time = np.array([round(k * dt, 12) for k in unique_steps.tolist()])
    times = step_time[step_index]
    fired = records[:, 1].astype(np.int64)
    order = np.lexsort((runs, fired, jump_round, times))
    runs, records, previous, fired, times = runs[order], records[order], previous[order], fired[order], times[order]
    transitions = definition.all_transitions
    names = definition.mode_names
    details = [""] * len(runs)
    for ti, tr in enumerate(transitions):
        rows = np.flatnonzero(fired == ti)
        if not rows.size:
            continue
        fields = [name for name, _ in tr.detail]
        if fields:
            values = records[rows, _EV_FIELDS:_EV_FIELDS + len(fields)].tolist()
            texts = [tr.format_detail(dict(zip(fields, row)), ctrl.labels) for row in values]
        else:
            texts = [tr.format_detail({}, ctrl.labels)] * rows.size
        for row, text in zip(rows.tolist(), texts):
            details[row] = text
    target = records[:, 3].astype(np.int64).tolist()
    label = definition.key_label
    keyed = [mode.lyapunov_key is not None for mode in definition.all_modes]  # a mode without keys: ""
    key_texts: dict[float, str] = {}
    keys = []
    for key, dst in zip(records[:, 5].tolist(), target):
        if label is None or not keyed[dst]:
            keys.append("")
            continue
        text = key_texts.get(key)
        if text is None:
            text = key_texts[key] = label(key, ctrl.labels)
        keys.append(text)
    run_list, t_list, v_in = runs.tolist(), times.tolist(), records[:, 4].tolist()
    out = tuple(map(Event, run_list, t_list, [robot] * len(run_list),
                    [names[q] for q in records[:, 2].astype(np.int64).tolist()], [names[q] for q in target],
                    [transitions[ti].reason for ti in fired.tolist()], details, v_in, keys))
    violations: dict[int, list[dict[str, Any]]] = {}
    for e in np.flatnonzero(previous == previous).tolist():  # each robot's in the order they happened
        violations.setdefault(run_list[e], []).append(
            {"t": t_list[e], "mode": names[target[e]], "key": keys[e], "previous": float(previous[e]),
             "value": v_in[e]})
    return out, violations


def _nums(values: np.ndarray) -> list[float | None]:
    """The values as Python floats, ``None`` where not finite."""
    out = values.astype(object)
    out[~np.isfinite(values)] = None
    return out.tolist()


def _metrics(engine: Any, st: Any, M: np.ndarray, finals: list[list[float]], stop_reason: list[str | None],
             violations: dict[int, list[dict[str, Any]]]) -> tuple[dict[str, dict[str, Any]], ...]:
    """Per run, the ``summary.json`` robot entry (as the reference engine writes it)."""
    col = {name: M[:, j] for name, j in _M.items()}
    has_goal = st.at_goal >= 0
    reached = (~np.isnan(col["t_goal"])).tolist() if has_goal else [None] * len(finals)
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
    ids = engine.world.obstacle_ids
    name = st.group.names[0]
    out = []
    for i in range(len(finals)):
        te = t_end[i]
        out.append({name: {
            "reached_goal": reached[i],
            "t_goal": t_goal[i] if reached[i] else None,
            "collided": collided[i],
            "t_collision": t_collision[i],
            "collision_with": ids[owners[i]] if t_collision[i] is not None and owners[i] >= 0 else None,
            "min_clearance": min_clear[i],
            "switches": switches[i],
            "path_length": path[i],
            "final": finals[i],
            "t_end": te,
            "stop_reason": stop_reason[i],
            "diagnostics": {
                "switches_per_second": switches[i] / te if te > 0 else 0.0,
                "min_dwell_time": min_dwell[i],
                "initial_lyapunov": initial[i],
                "lyapunov_increases": increases[i],
                "max_lyapunov_increase": max_increase[i],
                "first_lyapunov_increase_t": first_increase[i],
                "mlf_violations": violations.get(i, []),
                "mlf_satisfied": i not in violations,
            },
        }})
    return tuple(out)
