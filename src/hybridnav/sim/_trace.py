"""The result of a simulation: recorded arrays, switch events, per-run metrics."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, overload

import numpy as np

__all__ = ["Event", "Events", "Trace"]


@dataclass(frozen=True, slots=True)
class Event:
    """One mode switch.

    Attributes
    ----------
    run : int
    t : float
    robot : str
    source, target : str
        Mode names.
    reason : str
        Stable guard identifier (``goal_reached``, ``obstacle_detected``...).
    detail : str
        Free text: obstacle id, direction, values.
    lyapunov_in : float
        The target mode's Lyapunov value at the switch-in (NaN if it has none).
    lyapunov_key : str
        Which of the target mode's Lyapunov functions it starts (``Mode.lyapunov_key``), or "".
    """

    run: int
    t: float
    robot: str
    source: str
    target: str
    reason: str
    detail: str = ""
    lyapunov_in: float = float("nan")
    lyapunov_key: str = ""


class Events(Sequence[Event]):
    """A trace's switch events, decoded on first use.

    The compiled loop logs a batch's switches as numbers; a campaign reads only its metrics, so
    the :class:`Event` objects (names, detail texts) are made when something first reads them.
    Behaves as the tuple of events it decodes to (equality and ``repr`` included); pickles as it.

    Parameters
    ----------
    count : int
        How many events ``decode`` returns.
    decode : callable
        ``decode() -> tuple of Event``, called at most once.
    """

    __slots__ = ("_count", "_decode", "_events")

    def __init__(self, count: int, decode: Callable[[], tuple[Event, ...]]) -> None:
        self._count = count
        self._decode: Callable[[], tuple[Event, ...]] | None = decode
        self._events: tuple[Event, ...] | None = None

    def _decoded(self) -> tuple[Event, ...]:
        if self._events is None:
            assert self._decode is not None
            self._events = self._decode()
            self._decode = None
        return self._events

    def __len__(self) -> int:
        return self._count

    @overload
    def __getitem__(self, index: int) -> Event: ...
    @overload
    def __getitem__(self, index: slice) -> tuple[Event, ...]: ...
    def __getitem__(self, index: int | slice) -> Event | tuple[Event, ...]:
        return self._decoded()[index]

    def __iter__(self) -> Iterator[Event]:
        return iter(self._decoded())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Events):
            other = other._decoded()
        return self._decoded() == other if isinstance(other, tuple) else NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(self._decoded())

    def __reduce__(self) -> tuple[Any, ...]:
        return tuple, (self._decoded(),)


@dataclass(frozen=True)
class Trace:
    """Recorded simulation of ``runs`` independent copies of a scenario with ``M`` robots.

    Methods taking a ``robot`` accept its name or its index in ``robot_names``.

    Attributes
    ----------
    t : ndarray of shape (S,)
        Recorded times (every ``every``-th step, plus the step where each run ended).
    robot_names : tuple of str, length M
    pose : ndarray of shape (runs, M, S, 3)
        ``x, y, theta`` (theta unwrapped).
    speed : ndarray of shape (runs, M, S, 2)
        Applied ``v, omega``.
    mode : ndarray of shape (runs, M, S)
        Index into ``mode_names[m]``.
    lyapunov : ndarray of shape (runs, M, S)
        Lyapunov value of the active mode (NaN where the mode has none).
    mode_names : tuple of tuple of str
        Mode names of each robot's architecture.
    n_recorded : ndarray of shape (runs,)
        Number of valid samples of each run (later samples repeat the final state).
    events : sequence of Event
        A tuple, or from the compiled loop an :class:`Events` (the same, decoded on first use).
    metrics : tuple of dict
        Per run, per robot name, the metrics of ``summary.json``.
    failure : tuple of (dict or None)
        Per run, the numerical failure that stopped it (``t``, ``robot``, ``mode``, ``message``).
    controller_state : tuple of ndarray, one of shape (runs, S, nz) per robot
        Recorded controller states ``z`` (names in ``controller_state_names``).
    extras : dict
        ``"writers"``: callables ``(trace, out_dir, run) -> list of Path`` writing extra output
        files (from the controllers' ``output_writers``).
    """

    t: np.ndarray
    robot_names: tuple[str, ...]
    pose: np.ndarray
    speed: np.ndarray
    mode: np.ndarray
    lyapunov: np.ndarray
    mode_names: tuple[tuple[str, ...], ...]
    n_recorded: np.ndarray
    events: Sequence[Event]
    metrics: tuple[dict[str, dict[str, Any]], ...]
    failure: tuple[dict[str, Any] | None, ...]
    scenario_name: str = ""
    scenario_sha256: str = ""
    dt: float = 0.0
    every: int = 1
    extras: dict[str, Any] = field(default_factory=dict)
    scenario: Any = None
    controller_state: tuple[np.ndarray, ...] = ()
    controller_state_names: tuple[tuple[str, ...], ...] = ()

    @property
    def runs(self) -> int:
        return self.pose.shape[0]

    def robot_index(self, robot: int | str) -> int:
        """Index of a robot given by name or index (every ``robot`` argument of a Trace takes either).

        Raises
        ------
        ValueError
            No robot of that name, or the index is out of range.
        """
        if isinstance(robot, str):
            try:
                return self.robot_names.index(robot)
            except ValueError:
                raise ValueError(f"no robot named {robot!r}; robots: {', '.join(self.robot_names)}") from None
        index = int(robot)
        if not -len(self.robot_names) <= index < len(self.robot_names):
            raise ValueError(f"robot index {index} out of range for {len(self.robot_names)} robots")
        return index % len(self.robot_names)

    def mode_labels(self, run: int, robot: int | str) -> list[str]:
        """Mode names of ``robot`` (name or index) over its valid samples of ``run``."""
        m = self.robot_index(robot)
        names = self.mode_names[m]
        return [names[i] for i in self.mode[run, m, : self.n_recorded[run]]]

    def events_of(self, run: int = 0, robot: int | str | None = None) -> list[Event]:
        """Switch events of ``run``, of every robot or of one (name or index)."""
        events = self._events_by_run.get(run, [])
        if robot is None:
            return list(events)
        name = self.robot_names[self.robot_index(robot)]
        return [e for e in events if e.robot == name]

    @cached_property
    def _events_by_run(self) -> dict[int, list[Event]]:
        """The events grouped by run, each run's in their order (built once: a writer asks run by run)."""
        by_run: dict[int, list[Event]] = {}
        for e in self.events:
            by_run.setdefault(e.run, []).append(e)
        return by_run

    def __repr__(self) -> str:
        names = self.robot_names
        shown = ", ".join(names[:4]) + (f", ... {len(names) - 4} more" if len(names) > 4 else "")
        span = f"t=[{self.t[0]:g}, {self.t[-1]:g}] s" if len(self.t) else "t=[]"
        failed = sum(f is not None for f in self.failure)
        failures = f", failed runs={failed}" if failed else ""
        return (f"Trace({self.scenario_name!r}, runs={self.runs}, robots=[{shown}], samples={len(self.t)}, "
                f"{span}, events={len(self.events)}{failures})")

    def summary(self, run: int = 0) -> dict[str, Any]:
        """The ``summary.json`` content of one run (strict JSON values)."""
        from hybridnav import __version__

        out: dict[str, Any] = {
            "hybridnav": __version__,
            "scenario": self.scenario_name,
            "scenario_sha256": self.scenario_sha256,
            "robots": self.metrics[run],
        }
        if self.failure[run] is not None:
            out["failure"] = self.failure[run]
        return out

    def to_dataframe(self) -> Any:
        """Every valid sample as a pandas data frame (see :func:`hybridnav.io.trace_dataframe`)."""
        from hybridnav.io import trace_dataframe

        return trace_dataframe(self)

    def events_frame(self) -> Any:
        """The switch events as a pandas data frame (see :func:`hybridnav.io.events_dataframe`)."""
        from hybridnav.io import events_dataframe

        return events_dataframe(self)

    def plot(self, ax: Any = None, run: int = 0) -> Any:
        """Paths in the world coloured by mode; returns the matplotlib Axes (see :func:`hybridnav.viz.paths`)."""
        from hybridnav.viz import paths

        return paths(self, ax=ax, run=run)
