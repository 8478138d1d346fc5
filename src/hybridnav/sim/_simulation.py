"""``Simulation``: step a scenario from Python (a thin facade over the engine's step).

    sim = hybridnav.Simulation("scenarios/002-move-to-point.yaml", runs=4)
    state = sim.reset(seed=1)
    while not state.done.all():
        state = sim.step(10)
    trace = sim.trace()

:func:`hybridnav.simulate` is the same engine run to the end in one call. ``step`` can also take
commanded inputs (``inputs``: the controllers are bypassed for that step) or force the robots'
modes (``modes``: logged as switches with reason ``commanded``) — what an outer loop, such as a
learning agent choosing the next mode of an architecture, needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.errors import ScenarioError
from hybridnav.laws import TIME
from hybridnav.sim._trace import Trace

__all__ = ["Simulation", "SimulationState"]


@dataclass(frozen=True)
class SimulationState:
    """A snapshot of every robot of every run.

    Attributes
    ----------
    t : float
        Simulation time (s).
    step : int
        Steps done.
    pose : ndarray of shape (runs, M, 3)
        ``x, y, theta`` (theta wrapped as integrated).
    speed : ndarray of shape (runs, M, 2)
        Applied ``v, omega`` of the last step.
    mode : ndarray of shape (runs, M), int
        Mode index of each robot in its architecture (names in ``mode_names``).
    mode_names : tuple of tuple of str
    done : ndarray of shape (runs,), bool
        Whether each run has ended (goal, collision, duration, failure).
    robot_names : tuple of str
    elapsed : ndarray of shape (runs,)
        Each run's own time (s): since its start, or since :meth:`Simulation.restart`, up to
        its end. Equal to ``t`` for runs never restarted that are still going.
    """

    t: float
    step: int
    pose: np.ndarray
    speed: np.ndarray
    mode: np.ndarray
    mode_names: tuple[tuple[str, ...], ...]
    done: np.ndarray
    robot_names: tuple[str, ...]
    elapsed: np.ndarray

    def __repr__(self) -> str:
        return (f"SimulationState(t={self.t:g}, runs={self.pose.shape[0]}, robots={len(self.robot_names)}, "
                f"done={int(self.done.sum())}/{self.done.size})")


class Simulation:
    """A scenario stepped from Python.

    Parameters
    ----------
    scenario : Scenario or str or path
        A loaded scenario or a scenario file.
    runs : int
        Independent copies stepped together.
    seed : int, optional
        Default seed of :meth:`reset` (else ``sim.seed``).
    every, record, duration, on_failure
        As for :func:`hybridnav.simulate`.
    """

    def __init__(self, scenario: Any, *, runs: int = 1, seed: int | None = None, every: int = 1,
                 record: bool = True, duration: float | None = None, on_failure: str = "mark"):
        from hybridnav.scenario import Scenario, load_scenario

        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario)
        if not isinstance(runs, int | np.integer) or runs < 1:
            raise ScenarioError(f"runs must be an integer >= 1, got {runs!r}")
        self.scenario = scenario
        self.runs = int(runs)
        self._seed = seed
        self._options = {"every": every, "record": record, "duration": duration, "on_failure": on_failure}
        self._engine: Any = None
        self._trace: Trace | None = None

    def reset(self, seed: int | None = None) -> SimulationState:
        """Start again at ``t = 0`` (with ``seed``, else the default) and return the state."""
        from hybridnav.sim._simulate import _Engine

        opts = self._options
        self._engine = _Engine(self.scenario, runs=self.runs, seed=self._seed if seed is None else seed,
                               every=opts["every"], record=opts["record"], on_failure=opts["on_failure"],
                               progress=None, duration=opts["duration"], run_ids=list(range(self.runs)),
                               initial_poses=None)
        self._trace = None
        self._engine.start()
        return self.state

    def restart(self, runs: Any, seeds: Any = None) -> SimulationState:
        """Start some runs again, the others going on, and return the state.

        Run ``runs[j]`` starts again from the scenario's start now (its ``elapsed`` time is 0
        again), as the single run of ``Simulation(scenario).reset(seed=seeds[j])`` would: same
        start, same random draws, same trajectory under the same inputs. A learning loop resets
        the episodes that ended this way without restarting the batch.

        Parameters
        ----------
        runs : array_like of int, shape (k,)
            Distinct run indices.
        seeds : array_like of int, shape (k,), optional
            One seed per run (default: the default seed of :meth:`reset`).

        Notes
        -----
        A restarted batch has no common time axis, so :meth:`trace` is no longer available (until
        :meth:`reset`). The controllers see the batch's clock ``t``, not the runs' own times:
        controllers whose laws read the time (``open_loop``, ``follow_circle``, the formation
        follower's sampling) cannot be restarted.
        """
        engine = self._require()
        if self._trace is not None:
            raise RuntimeError("the simulation has ended; call reset()")
        runs = np.asarray(runs)
        if runs.size == 0:
            return self.state
        if runs.ndim != 1 or not np.issubdtype(runs.dtype, np.integer) or runs.size != np.unique(runs).size \
                or ((runs < 0) | (runs >= self.runs)).any():
            raise ScenarioError(f"runs must be distinct run indices in 0..{self.runs - 1}, got {runs.tolist()!r}")
        default = self.scenario.spec.sim.seed if self._seed is None else self._seed
        seeds = [default] * runs.size if seeds is None else [int(s) for s in np.asarray(seeds).reshape(-1)]
        if len(seeds) != runs.size:
            raise ScenarioError(f"seeds must give one seed per run ({runs.size}), got {len(seeds)}")
        for gp in engine.params.groups:
            if _reads_clock(gp.controller):
                raise ScenarioError(f"runs of controller {gp.controller.type!r} cannot be restarted: its laws read "
                                    "the time, and a restarted run's time differs from the batch's clock")
        order = np.argsort(runs)
        engine.restart(runs[order], [np.random.default_rng(np.random.SeedSequence(seeds[j], spawn_key=(0,)))
                                     for j in order.tolist()])
        return self.state

    def _require(self) -> Any:
        if self._engine is None:
            raise RuntimeError("call reset() before step()")
        return self._engine

    def step(self, n: int = 1, *, inputs: Any = None, modes: Any = None) -> SimulationState:
        """Advance ``n`` steps (fewer if every run ends) and return the state.

        Parameters
        ----------
        n : int
        inputs : array_like of shape (runs, M, 2), optional
            Commanded ``(v, omega)`` of every robot, held over these steps instead of the
            controllers' (the robots' limits still apply).
        modes : array_like of shape (runs, M), optional
            Mode indices to switch to before the steps (a switch with reason ``commanded``; the
            architecture's guards still act at the end of each step).
        """
        engine = self._require()
        if self._trace is not None:
            raise RuntimeError("the simulation has ended; call reset()")
        if modes is not None:
            self._command_modes(engine, np.asarray(modes))
        if inputs is not None:
            inputs = np.asarray(inputs, dtype=float)
            if inputs.shape != (self.runs, engine.M, 2):
                raise ScenarioError(f"inputs must have shape (runs, robots, 2) = {(self.runs, engine.M, 2)}, "
                                    f"got {inputs.shape}")
        engine.input_override = inputs
        try:
            engine.advance(int(n))
        finally:
            engine.input_override = None
        return self.state

    def _command_modes(self, engine: Any, modes: np.ndarray) -> None:
        if modes.shape != (self.runs, engine.M):
            raise ScenarioError(f"modes must have shape (runs, robots) = {(self.runs, engine.M)}, got {modes.shape}")
        for gp in engine.params.groups:
            want = modes[:, gp.offset:gp.offset + gp.group.count]
            if (want < 0).any() or (want >= len(gp.mode_names)).any():
                raise ScenarioError(f"mode indices of robots {gp.group.names} must be in 0..{len(gp.mode_names) - 1}")
        engine.command_modes(modes)

    @property
    def state(self) -> SimulationState:
        """The current state (see :class:`SimulationState`)."""
        engine = self._require()
        params, now = engine.params, engine.state
        runs, M = self.runs, engine.M
        pose = np.zeros((runs, M, 3))
        speed = np.zeros((runs, M, 2))
        mode = np.zeros((runs, M), np.int64)
        for gp, gs in zip(params.groups, now.groups):
            c = gp.group.count
            sl = slice(gp.offset, gp.offset + c)
            pose[:, sl] = gs.x[:, :3].reshape(runs, c, 3)
            speed[:, sl] = gp.model.speeds(gs.x, gs.u_prev).reshape(runs, c, 2)
            mode[:, sl] = gs.q.reshape(runs, c)
        mode_names = tuple(gp.mode_names for gp in params.groups for _ in range(gp.group.count))
        done = now.done | (now.k - now.k0 >= engine.n_steps)
        last_step = np.where(now.done, np.rint(engine.outcome.t_end / engine.dt), now.k).astype(np.int64)
        elapsed = np.round((last_step - now.k0) * engine.dt, 12)
        return SimulationState(now.t, now.k, pose, speed, mode, mode_names, done, engine.robot_names, elapsed)

    def trace(self) -> Trace:
        """The trace of the runs: ends the runs still going at the current time (further
        :meth:`step` calls need :meth:`reset`)."""
        engine = self._require()
        if not engine.recorder.keep_history:
            raise RuntimeError("runs were restarted (restart()): a batch of restarted runs has no trace; call reset()")
        if self._trace is None:
            self._trace = engine.finish()
        return self._trace

    def __repr__(self) -> str:
        t = "not started" if self._engine is None else f"t={self._engine.state.t:g}"
        return f"Simulation({self.scenario.name!r}, runs={self.runs}, {t})"


def _reads_clock(controller: Any) -> bool:
    """Whether a controller's laws read the simulation time."""
    definition = getattr(controller, "definition", None)
    return (definition is not None and TIME in definition.perception) or controller.type == "formation_follower"
