"""The batched fixed-step simulator (the NumPy reference engine).

Each ``robots`` entry of a scenario becomes a *group* whose state is one array of shape
``(runs * count, nx)`` (run-major). Groups are integrated in turn each step, all against the
snapshot of every robot's pose at the step start (so the order of groups does not matter);
guards are evaluated at the end of the step in each automaton's priority order, repeatedly until
no guard fires (a jump at the same instant), and at ``t = 0``.

Without ``controller.period`` the controller and its sensors are evaluated at every integrator
stage (the continuous closed loop); with a period they are sampled and held (zero-order hold).
Sensor noise is drawn once per step from each run's own generator
(``SeedSequence(seed).spawn(runs)[i]``), in blocks, so results never depend on the batch size.

Design: frozen parameters built once from the validated scenario, a state of arrays and a pure
``step(params, state) -> state, outputs`` (:mod:`hybridnav.sim._step`); observers fed by each
step's outputs keep the metrics, events and samples and apply the failure policy and stop rules
(:mod:`hybridnav.sim._observers`). :class:`_Engine` drives them; :func:`simulate` and
:class:`hybridnav.Simulation` are thin facades over it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from hybridnav.errors import ScenarioError, ZenoError
from hybridnav.sim import _step
from hybridnav.sim._args import coerce_simulate_args
from hybridnav.sim._observers import Metrics, Outcome, Recorder, assemble_trace
from hybridnav.sim._trace import Trace

__all__ = ["simulate"]

#: From this many robots per run on, robots see and touch each other through a neighbour grid
#: (memory and time linear in the robots) instead of dense (runs, M, M) arrays; same results.
GRID_FROM_ROBOTS = 32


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
    """A simulation in progress: its parameters and state, random streams and observers."""

    def __init__(self, scenario: Any, *, runs: int, seed: int | None, every: int, record: bool,
                 on_failure: str, progress: Callable[[float], None] | None, duration: float | None,
                 run_ids: list[int], initial_poses: np.ndarray | None):
        self.scenario = scenario
        self.sim = sim = scenario.spec.sim
        self.runs, self.every, self.record_all = runs, every, record
        self.on_failure, self.progress = on_failure, progress
        self.world, groups = scenario.built()
        self.groups = list(groups)
        self.params = params = _step.make_params(
            sim, self.world, self.groups, runs=runs, duration=duration if duration is not None else sim.duration,
            halt_on_failure=on_failure == "raise", grid_from=GRID_FROM_ROBOTS)
        self.robot_names, self.M, self.dt, self.n_steps = params.robot_names, params.M, params.dt, params.n_steps
        if initial_poses is not None and np.shape(initial_poses) != (runs, self.M, 3):
            raise ValueError(f"initial_poses must have shape (runs, robots, 3) = {(runs, self.M, 3)}, "
                             f"got {np.shape(initial_poses)}")
        self.initial_poses = initial_poses
        self.streams = _step.Streams(params, sim.seed if seed is None else seed, run_ids)
        everyone = np.arange(runs)
        self.state = _step.initial_state(params, [self._start_poses(gp, everyone) for gp in params.groups])
        self.input_override: np.ndarray | None = None  # commanded (runs, M, 2) inputs of the next steps

    # the observers, made when the reference engine first steps (the generated loop keeps its own)
    @functools.cached_property
    def metrics(self) -> Metrics:
        return Metrics(self.params)

    @functools.cached_property
    def recorder(self) -> Recorder:
        return Recorder(self.params, every=self.every, record_all=self.record_all)

    @functools.cached_property
    def outcome(self) -> Outcome:
        return Outcome(self.params)

    def _start_poses(self, gp: Any, runs: np.ndarray) -> np.ndarray:
        """Start poses ``(len(runs) * count, 3)`` of a group's robots in the runs ``runs``."""
        group = gp.group
        n = runs.size * group.count
        if self.initial_poses is not None:
            return np.asarray(self.initial_poses, float)[runs, gp.offset:gp.offset + group.count].reshape(n, 3)
        if group.count == 1 or not np.any(group.start_box > 0):
            return np.tile(group.start, (n, 1))
        return _sample_starts(group, [self.streams.rngs[run] for run in runs.tolist()])

    def _observe(self, before: _step.State, state: _step.State, out: _step.Outputs) -> None:
        self.metrics.observe(self.params, state, out)
        self.recorder.observe(self.params, before.t, before.done, out)
        self.outcome.observe(out)

    # ------------------------------------------------------------------ driving
    def run(self) -> Trace:
        """Simulate to the end and return the trace (raises on failure with ``on_failure="raise"``)."""
        self.start()
        self.advance(self.n_steps)
        return self.finish()

    def start(self) -> None:
        """The state at ``t = 0``: controller states, initial modes, guards at ``t = 0``, the first
        sample."""
        before = self.state
        state, out = _step.begin(self.params, before, self.streams, np.arange(self.runs), None)
        self._observe(before, state, out)
        if not out.halted:
            state = self.outcome.stop(self.params, state, self.metrics, last=False)
            self.recorder.record(self.params, state, np.ones(self.runs, bool))
        self.state = state

    def restart(self, runs: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Start the runs ``runs`` (sorted indices) again now, drawing from the generators
        ``rngs`` (one per run): the current step becomes their ``t = 0`` (start poses, controller
        states, modes, metrics and the guards at their start, as :meth:`start` does); the other
        runs are untouched.

        A restarted batch has no common time axis: samples and events are no longer kept.
        """
        params = self.params
        self.streams.restart(runs, rngs)
        self.recorder.forget()
        self.outcome.restart(runs)
        before = self.state
        state, rows_of = _step.restarted(params, before, runs, [self._start_poses(gp, runs) for gp in params.groups])
        self.metrics.restart(rows_of)
        state, out = _step.begin(params, state, self.streams, runs, rows_of)
        self._observe(before, state, out)
        if not out.halted:
            again = np.zeros(self.runs, bool)
            again[runs] = True
            state = self.outcome.stop(params, state, self.metrics, last=False, among=again)
        self.state = state

    @property
    def finished(self) -> bool:
        """Whether every run has ended (or a failure stops the simulation)."""
        state = self.state
        return bool(state.done.all()) or self.outcome.pending is not None or state.k - state.k0.max() >= self.n_steps

    def advance(self, steps: int) -> None:
        """Advance up to ``steps`` steps (fewer when every run ends first)."""
        params, n_steps = self.params, self.n_steps
        report_every = max(1, n_steps // 100)
        for _ in range(steps):
            if self.finished:
                break
            before = self.state
            state, out = _step.step(params, before, self.streams, self.input_override)
            self._observe(before, state, out)
            self.state = state
            if out.halted:
                break
            k = state.k
            self.state = state = self.outcome.stop(params, state, self.metrics, last=k - state.k0 >= n_steps)
            if (state.done & out.going).any() or (self.record_all and k % self.every == 0):  # a run ended now
                self.recorder.record(params, state, out.going)
            if self.progress is not None and k % report_every == 0:
                self.progress(k / n_steps)

    def command_modes(self, modes: np.ndarray) -> None:
        """Switch the robots of the going runs to the modes ``modes (runs, M)`` now (a Zeno
        failure raises at once with ``on_failure="raise"``)."""
        before = self.state
        state, out = _step.command_modes(self.params, before, modes)
        self._observe(before, state, out)
        self.state = state
        if out.ended and self.on_failure == "raise":
            info = out.ended[0][3]
            raise ZenoError(info["message"], t=info["t"], robot=info["robot"], mode=info["mode"])

    def finish(self) -> Trace:
        """End the runs still going (at the current time) and return the trace; raise the
        pending failure with ``on_failure="raise"``."""
        state = self.state
        if not self.recorder.samples or self.recorder.samples[-1][0] != state.t:
            self.recorder.record(self.params, state, ~state.done)
        self.state = self.outcome.end_all(state)
        trace = assemble_trace(self.params, self.scenario, self.every, self.recorder, self.metrics, self.outcome)
        if self.on_failure == "raise":
            self.outcome.raise_pending(trace)
        return trace
