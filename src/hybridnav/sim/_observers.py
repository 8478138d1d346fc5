"""Observers of the reference engine's steps: metrics, recording, failure policy and stop rules,
and the :class:`Trace` they assemble at the end.

Each takes the :class:`~hybridnav.sim._step.Outputs` of :func:`~hybridnav.sim._step.step` (or
``begin``) and the new state; none changes the state (the stop rules give the runs to end).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav.errors import NumericalError, ZenoError
from hybridnav.sim._step import Outputs, Params, State, Switches
from hybridnav.sim._trace import Event, Trace

__all__ = ["Metrics", "Recorder", "Outcome", "assemble_trace"]

#: Each robot's online metrics at the start of its run.
_METRICS_AT_START: dict[str, float] = {
    "min_clear": np.inf, "t_collision": np.nan, "path_length": 0.0, "switches": 0, "t_goal": np.nan,
    "lyap_prev": np.nan, "lyap_increases": 0, "max_lyap_increase": 0.0, "first_increase_t": np.nan,
    "min_dwell": np.inf, "last_switch_t": np.nan, "initial_lyapunov": np.nan,
}


class _GroupMetrics:
    """One group's metrics: arrays ``(n,)`` named as in :data:`_METRICS_AT_START`, the obstacle
    or robot each robot first touched, switch-in Lyapunov values by (robot, mode, key) and the
    multiple-Lyapunov-function violations by robot."""

    def __init__(self, n: int):
        for name, value in _METRICS_AT_START.items():
            setattr(self, name, np.full(n, value))
        self.collision_with: list[str | None] = [None] * n
        self.lyap_in: dict[tuple[int, int, str], float] = {}
        self.mlf_violations: dict[int, list[dict[str, Any]]] = {}

    def restart(self, rows: np.ndarray) -> None:
        for name, value in _METRICS_AT_START.items():
            getattr(self, name)[rows] = value
        restarted = set(rows.tolist())
        for i in restarted:
            self.collision_with[i] = None
            self.mlf_violations.pop(i, None)
        for slot in [slot for slot in self.lyap_in if slot[0] in restarted]:
            del self.lyap_in[slot]


class Metrics:
    """Online metrics of every robot (``summary.json``): clearance and collisions, path length,
    switches and dwell, goal time, Lyapunov increases and the multiple-Lyapunov-function check."""

    def __init__(self, params: Params):
        self.groups = [_GroupMetrics(gp.n) for gp in params.groups]
        self.rtol, self.atol = params.sim.lyapunov_rtol, params.sim.lyapunov_atol

    def restart(self, rows_of: list[np.ndarray]) -> None:
        for m, rows in zip(self.groups, rows_of):
            m.restart(rows)

    def observe(self, params: Params, state: State, out: Outputs) -> None:
        t = out.t
        for gp, gs, m, settled in zip(params.groups, state.groups, self.groups, out.settled):
            if settled.started is not None:
                rows, q0, v0, keys0 = settled.started
                m.lyap_in.update({(int(rows[j]), int(q0[j]), keys0[j]): float(v0[j])
                                  for j in np.flatnonzero(np.isfinite(v0))})
                m.initial_lyapunov[rows] = v0
                m.lyap_prev[rows] = v0
            for sw in settled.switches:
                self._switched(gp, m, t, sw)
            v = settled.lyapunov
            if v is None:
                continue
            if gp.at_goal >= 0:
                newly = (gs.q == gp.at_goal) & np.isnan(m.t_goal)
                m.t_goal[newly] = t
            active = settled.active
            same = np.isfinite(v) & np.isfinite(m.lyap_prev) & active
            inc = same & (v > m.lyap_prev * (1 + self.rtol) + self.atol)
            if inc.any():
                m.lyap_increases += inc
                m.max_lyap_increase = np.where(inc, np.fmax(m.max_lyap_increase, v - m.lyap_prev), m.max_lyap_increase)
                m.first_increase_t = np.where(inc & np.isnan(m.first_increase_t), t, m.first_increase_t)
            m.lyap_prev = np.where(active, v, m.lyap_prev)
        if out.halted or not out.clearance:  # a halted step, commanded switches
            return
        for g, (gp, gs, m) in enumerate(zip(params.groups, state.groups, self.groups)):
            active = out.going[gp.run_of]
            if out.x_before:
                m.path_length += np.where(active, np.hypot(*(gs.x[:, :2] - out.x_before[g][:, :2]).T), 0.0)
            for clear, owner, names in out.clearance[g]:
                better = active & (clear < m.min_clear)
                m.min_clear = np.where(better, clear, m.min_clear)
                for i in np.flatnonzero(active & (clear < 0) & np.isnan(m.t_collision)):
                    m.t_collision[i] = t
                    m.collision_with[i] = names[int(owner[i])] if owner[i] >= 0 else None

    def _switched(self, gp: Any, m: _GroupMetrics, t: float, sw: Switches) -> None:
        idx = sw.rows
        m.switches[idx] += 1
        m.min_dwell[idx] = np.fmin(m.min_dwell[idx], t - m.last_switch_t[idx])
        m.last_switch_t[idx] = t
        values = sw.lyapunov.tolist()
        finite = np.flatnonzero(np.isfinite(sw.lyapunov))
        for j, i, mode in zip(finite.tolist(), idx[finite].tolist(), sw.target[finite].tolist()):
            slot, value = (i, mode, sw.key[j]), values[j]
            prev = m.lyap_in.get(slot)
            if prev is not None and value > prev * (1 + self.rtol) + self.atol:
                m.mlf_violations.setdefault(i, []).append(
                    {"t": t, "mode": gp.mode_names[mode], "key": sw.key[j], "previous": prev, "value": value})
            m.lyap_in[slot] = value
        m.lyap_prev[idx] = sw.lyapunov


class Recorder:
    """Samples (every ``every``-th step, or only the first and final ones) and switch events;
    ``keep_history`` off (restarted runs) keeps neither."""

    def __init__(self, params: Params, *, every: int, record_all: bool):
        self.every, self.record_all = every, record_all
        self.samples: list[tuple[float, list[tuple[np.ndarray, ...]]]] = []
        self.n_recorded = np.zeros(params.runs, dtype=np.int64)
        self.events: list[Event] = []
        self.keep_history = True
        self.lyapunov: list[np.ndarray | None] = [None] * len(params.groups)  # latest values

    def forget(self) -> None:
        """Keep no samples or events from now on."""
        self.keep_history = False
        self.events.clear()
        self.samples.clear()

    def observe(self, params: Params, t_before: float, done_before: np.ndarray, out: Outputs) -> None:
        """Events and latest Lyapunov values of a step; the sample at ``t_before`` gets the input
        applied from then on (known only after the step)."""
        for g, (gp, settled) in enumerate(zip(params.groups, out.settled)):
            if settled.lyapunov is not None:
                self.lyapunov[g] = settled.lyapunov
            if not self.keep_history:
                continue
            names, robot_names = gp.mode_names, gp.group.names
            for sw in settled.switches:
                values = sw.lyapunov.tolist()
                for j, (i, src, dst) in enumerate(zip(sw.rows.tolist(), sw.source.tolist(), sw.target.tolist())):
                    self.events.append(Event(int(gp.run_of[i]), out.t, robot_names[gp.member[i]], names[src],
                                             names[dst], sw.reason[j], sw.detail[j], values[j], sw.key[j]))
        if out.u_applied and self.samples and self.samples[-1][0] == t_before:
            for gp, (_, sp, *_), u0, x0 in zip(params.groups, self.samples[-1][1], out.u_applied, out.x_before):
                active = ~done_before[gp.run_of]
                sp[active] = gp.model.speeds(x0, u0)[active]

    def record(self, params: Params, state: State, counted: np.ndarray) -> None:
        """A sample of the state, valid for the runs ``counted (runs,)`` (those going at the step
        start, so a run's final state is its last valid sample)."""
        if not self.keep_history:
            return
        cols = []
        for gp, gs, v in zip(params.groups, state.groups, self.lyapunov):
            cols.append((gs.x[:, :3], gp.model.speeds(gs.x, gs.u_prev).copy(), gs.q,
                         v if v is not None else np.full(gp.n, np.nan), gs.z))
        self.samples.append((state.t, cols))
        self.n_recorded[counted] += 1


class Outcome:
    """How each run ended (reason, time, failure) and the failure policy: with
    ``halt_on_failure`` the last failure is ``pending`` and raised by :meth:`raise_pending`."""

    def __init__(self, params: Params):
        self.stop_reason: list[str | None] = [None] * params.runs
        self.t_end = np.full(params.runs, np.nan)
        self.failure: list[dict[str, Any] | None] = [None] * params.runs
        self.pending: dict[str, Any] | None = None
        self.halt = params.halt_on_failure
        self.stop_at_goal = params.sim.stop == "goal_reached" and bool(params.has_goal.any())

    def restart(self, runs: np.ndarray) -> None:
        self.t_end[runs] = np.nan
        for run in runs.tolist():
            self.stop_reason[run] = self.failure[run] = None

    def observe(self, out: Outputs) -> None:
        for run, reason, t, info in out.ended:
            self.stop_reason[run], self.t_end[run], self.failure[run] = reason, t, info
            if self.halt:
                self.pending = info

    def stop(self, params: Params, state: State, metrics: Metrics, *, last: bool | np.ndarray,
             among: np.ndarray | None = None) -> State:
        """End the runs (of those going, or of ``among (runs,)``) that reached their goal,
        collided or (``last``: bool or per run) took their last step."""
        runs, sim = params.runs, params.sim
        reached = np.zeros((runs, params.M), bool)
        collided = np.zeros(runs, bool)
        for gp, gs, m in zip(params.groups, state.groups, metrics.groups):
            c = gp.group.count
            if gp.at_goal >= 0:
                reached[:, gp.offset:gp.offset + c] = (gs.q == gp.at_goal).reshape(runs, c)
            collided |= (~np.isnan(m.t_collision)).reshape(runs, c).any(axis=1)
        going = ~state.done if among is None else among & ~state.done
        by_collision = going & collided if sim.on_collision == "stop" else np.zeros(runs, bool)
        by_goal = going & ~by_collision & self.stop_at_goal & reached[:, params.has_goal].all(axis=1)
        by_time = going & ~by_collision & ~by_goal & last
        ending = by_collision | by_goal | by_time
        if not ending.any():
            return state
        for mask, reason in ((by_collision, "collision"), (by_goal, "goal_reached"), (by_time, "duration")):
            for run in np.flatnonzero(mask).tolist():
                self.stop_reason[run], self.t_end[run] = reason, state.t
        return state._replace(done=state.done | ending)

    def end_all(self, state: State) -> State:
        """End the runs still going now (``duration``)."""
        for run in np.flatnonzero(~state.done).tolist():
            self.stop_reason[run], self.t_end[run] = "duration", state.t
        return state._replace(done=np.ones_like(state.done))

    def raise_pending(self, trace: Trace) -> None:
        """Raise the pending failure (with the partial trace as ``.trace``), if any."""
        info = self.pending
        if info is None:
            return
        cls = ZenoError if info.get("kind") == "zeno" else NumericalError
        err = cls(info["message"], t=info["t"], robot=info["robot"], mode=info["mode"])
        err.trace = trace  # type: ignore[attr-defined]
        raise err


# ---------------------------------------------------------------------- the trace
def assemble_trace(params: Params, scenario: Any, every: int, recorder: Recorder, metrics: Metrics,
                   outcome: Outcome) -> Trace:
    """The :class:`Trace` of the recorded samples and events, with each run's metrics."""
    runs, M = params.runs, params.M
    samples = recorder.samples
    S = len(samples)
    pose = np.zeros((runs, M, S, 3))
    speed = np.zeros((runs, M, S, 2))
    mode = np.zeros((runs, M, S), np.int16)
    lyap = np.full((runs, M, S), np.nan)
    times = np.array([t for t, _ in samples])
    zs = [np.zeros((runs, gp.group.count, S, gp.controller.nz)) for gp in params.groups]
    for s, (_, cols) in enumerate(samples):
        for g, (gp, (xs, sp, q, v, z)) in enumerate(zip(params.groups, cols)):
            c = gp.group.count
            sl = slice(gp.offset, gp.offset + c)
            zs[g][:, :, s] = z.reshape(runs, c, -1)
            pose[:, sl, s] = xs.reshape(runs, c, 3)
            speed[:, sl, s] = sp.reshape(runs, c, 2)
            mode[:, sl, s] = q.reshape(runs, c)
            lyap[:, sl, s] = v.reshape(runs, c)
    # samples after a run's end repeat its final sample
    n_rec = np.minimum(recorder.n_recorded, S)
    for run in np.flatnonzero(n_rec < S):
        last = max(int(n_rec[run]) - 1, 0)
        for arr in (pose, speed, mode, lyap, *zs):
            arr[run, :, last + 1:] = arr[run, :, last:last + 1]
    pose[..., 2] = np.unwrap(pose[..., 2], axis=-1) if S > 1 else pose[..., 2]
    final_index = np.maximum(n_rec - 1, 0)
    finals = pose[np.arange(runs), :, final_index].tolist()  # (runs, M, 3)
    ctrls = [gp.controller for gp in params.groups]
    writers = tuple(w for c in ctrls for w in c.output_writers)
    return Trace(
        t=times, robot_names=params.robot_names, pose=pose, speed=speed, mode=mode, lyapunov=lyap,
        mode_names=tuple(gp.mode_names for gp in params.groups for _ in range(gp.group.count)),
        n_recorded=n_rec, events=tuple(recorder.events), metrics=_summaries(params, metrics, outcome, finals),
        failure=tuple(outcome.failure), scenario_name=scenario.name, scenario_sha256=scenario.sha256,
        dt=params.dt, every=every, scenario=scenario,
        controller_state=tuple(z[:, k] for gp, z in zip(params.groups, zs) for k in range(gp.group.count)),
        controller_state_names=tuple(c.state_names for gp, c in zip(params.groups, ctrls) for _ in range(gp.group.count)),
        extras={"writers": tuple(dict.fromkeys(writers))} if writers else {},
    )


def _summaries(params: Params, metrics: Metrics, outcome: Outcome,
               finals: list[list[list[float]]]) -> tuple[dict[str, dict[str, Any]], ...]:
    """Per run, the ``summary.json`` robot entries (columns converted once, then zipped)."""
    out: list[dict[str, dict[str, Any]]] = [{} for _ in range(params.runs)]
    t_end = outcome.t_end.tolist()
    for gp, m in zip(params.groups, metrics.groups):
        c = gp.group.count
        reached = (~np.isnan(m.t_goal)).tolist() if gp.at_goal >= 0 else [None] * gp.n
        cols = {
            "t_goal": _nums(m.t_goal), "collided": (m.min_clear < 0).tolist(),
            "t_collision": _nums(m.t_collision), "min_clearance": _nums(m.min_clear),
            "switches": m.switches.tolist(), "path_length": m.path_length.tolist(),
            "min_dwell": _nums(m.min_dwell), "increases": m.lyap_increases.tolist(),
            "max_increase": m.max_lyap_increase.tolist(), "first_increase": _nums(m.first_increase_t),
            "initial_lyapunov": _nums(m.initial_lyapunov),
        }
        for i in range(gp.n):
            run, k = divmod(i, c)
            te = t_end[run]
            out[run][gp.group.names[k]] = {
                "reached_goal": reached[i],
                "t_goal": cols["t_goal"][i] if reached[i] else None,
                "collided": cols["collided"][i],
                "t_collision": cols["t_collision"][i],
                "collision_with": m.collision_with[i],
                "min_clearance": cols["min_clearance"][i],
                "switches": cols["switches"][i],
                "path_length": cols["path_length"][i],
                "final": finals[run][gp.offset + k],
                "t_end": te,
                "stop_reason": outcome.stop_reason[run],
                "diagnostics": {
                    "switches_per_second": cols["switches"][i] / te if te > 0 else 0.0,
                    "min_dwell_time": cols["min_dwell"][i],
                    "initial_lyapunov": cols["initial_lyapunov"][i],
                    "lyapunov_increases": cols["increases"][i],
                    "max_lyapunov_increase": cols["max_increase"][i],
                    "first_lyapunov_increase_t": cols["first_increase"][i],
                    "mlf_violations": m.mlf_violations.get(i, []),
                    "mlf_satisfied": i not in m.mlf_violations,
                },
            }
    return tuple(out)


def _nums(values: np.ndarray) -> list[float | None]:
    """Finite floats, ``None`` elsewhere (strict JSON has no NaN or infinity)."""
    return [v if math.isfinite(v) else None for v in values.tolist()]
