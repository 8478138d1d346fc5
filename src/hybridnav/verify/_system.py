"""What the verifier analyses: a hybrid automaton whose fields and guards are xp functions.

A :class:`VerifiableSystem` is written with the same namespace-generic code as the simulator
(:mod:`hybridnav.xp`): each mode has a vector field, optionally in its own coordinates (a
:class:`Chart`) and an invariant; each transition has a guard *margin* that is positive where the
guard holds. Parameters are passed by name in a mapping; the verifier replaces uncertain ones by
intervals (docs/seed000_001.md §0.5's ``[p]``).

Semantics analysed (the continuous closed loop, docs/format.md#conventions):

- a trajectory starts in ``initial_mode``; at ``t = 0`` and whenever a transition's *effective
  margin* becomes positive it jumps (urgent transitions, earlier-listed transitions first when
  several fire together; a transition's ``reset`` maps the state at the jump, the identity
  without one);
- with a sampling ``period`` (a sampled controller), at every instant ``t = k period`` (``k >=
  0``), after the jumps of that instant, the state is mapped by the mode's ``sample`` (the held
  input takes the law's value: a zero-order hold);
- the effective margin of a transition is ``min(guard, invariant of the target)`` (a mode is
  only entered where its invariant holds); a transition with ``guard=None`` is the *invariant
  exit* of its source, with guard ``-invariant(source)`` (it fires when the invariant fails).

Boundaries (a margin exactly 0) are always treated as "possibly" by the verifier, so the results
hold whether a simulator uses strict or non-strict comparisons.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Box", "Chart", "ChartPoint", "InitialSplit", "Mode", "Transition", "VerifiableSystem"]

Components = tuple[Any, ...]
Field = Callable[[Components, Mapping[str, Any], Any], Components]
Margin = Callable[[Components, Mapping[str, Any], Any], Any]


@dataclass(frozen=True)
class Chart:
    """Mode coordinates ``w`` for the output state ``z`` (for instance the offset point).

    Attributes
    ----------
    to_chart : callable
        ``to_chart(z, p, xp) -> w`` (tuples of components).
    from_chart : callable
        ``from_chart(w, p, xp) -> z``, its inverse.
    names : tuple of str
        Names of the chart coordinates (for messages).
    """

    to_chart: Callable[[Components, Mapping[str, Any], Any], Components]
    from_chart: Callable[[Components, Mapping[str, Any], Any], Components]
    names: tuple[str, ...] = ()


class ChartPoint(tuple):
    """Output components ``z`` computed from the coordinates ``coords`` of ``chart`` (``z =
    chart.from_chart(coords)``): a margin written in that chart may read ``coords`` instead of
    ``chart.to_chart(z)``, a round trip that widens intervals and costs a second evaluation.

    A margin receives its components as a ``ChartPoint`` when the verifier evaluates it on a
    set held in ``chart``; any other tuple of components is the plain output state.
    """

    chart: Chart
    coords: Components

    def __new__(cls, z: Sequence[Any], chart: Chart, coords: Sequence[Any]) -> ChartPoint:
        point = super().__new__(cls, z)
        point.chart = chart
        point.coords = tuple(coords)
        return point

    def in_chart(self, chart: Chart) -> Components | None:
        """``coords`` when they are coordinates of ``chart`` (the same object), else ``None``."""
        return self.coords if chart is self.chart else None


@dataclass(frozen=True)
class Mode:
    """One location of the automaton.

    Attributes
    ----------
    name : str
        Unique key (several locations may share a ``label``).
    field : callable
        ``field(w, p, xp) -> dw/dt`` in chart coordinates (output coordinates without a chart).
    label : str
        The mode name reported in outputs (``attraction``, ``avoidance``...); defaults to ``name``.
    chart : Chart or None
        Coordinates the field is written in; ``None`` means the output coordinates.
    invariant : callable or None
        ``invariant(z, p, xp) -> margin``, ``>= 0`` while in the mode (output coordinates).
    output_field : callable or None
        ``output_field(z, p, xp) -> dz/dt`` in output coordinates: the simulator's form of the
        same law, used to sample trajectories (defaults to the field through the chart).
    bounding : bool
        Whether the hybrid bounding method may replace the full interval method in this mode
        (worth it for cooperative or triangular fields, such as attraction in offset-point
        coordinates; Müller's bounds grow fast for rotating fields).
    sample : callable or None
        ``sample(z, p, xp) -> z'`` (output coordinates): the state after a sampling instant of the
        system's ``period`` in this mode (``None``: unchanged).
    first_order : bool
        Where the field has no Taylor series on a set (a kink of ``min``/``max``/``abs`` or a
        selection that may jump inside it), the set takes a first-order step
        (:func:`~hybridnav.verify._integrate.clarke_step`) instead of the step failing.
    parallelepiped : bool
        The sets keep their shape from step to step (the parallelepiped method, where it is well
        conditioned, instead of QR coordinates: worth it for a flow that is nearly linear and
        conformal in the chart, a rotation with decay), and an initial set in this mode starts
        as the chart image of its box (exact for an affine chart) instead of that image's hull.
    doubleton : bool
        The sets are doubletons ``{c + C r_0 + B r_b}`` (:func:`~hybridnav.verify._integrate.
        doubleton_update`): the set they started from in this mode is carried by ``C`` without wrapping,
        worth it where the flow collapses a direction (a box's image is then a zonotope that
        QR coordinates wrap); an initial set starts as the chart image of its box.
    taylor_model : bool
        The sets are of second order (:class:`~hybridnav.verify._taylor_sets.TaylorSet`: a
        Taylor model of degree 2 in the coordinates of the set they started from, plus a Lohner
        part for the remainders), stepped by :func:`~hybridnav.verify._taylor_sets.taylor_step`
        (worth it where the field's curvature over the sets, not the wrapping of their shape,
        makes a first-order form grow); an initial set starts as the chart map's Taylor model
        on its box, and the output boxes are the ranges of the output map's Taylor models.
    """

    name: str
    field: Field
    label: str = ""
    chart: Chart | None = None
    invariant: Margin | None = None
    output_field: Field | None = None
    bounding: bool = True
    sample: Field | None = None
    first_order: bool = False
    parallelepiped: bool = False
    doubleton: bool = False
    taylor_model: bool = False

    @property
    def display(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class Transition:
    """A guarded jump.

    Attributes
    ----------
    source, target : str
        Mode names.
    guard : callable or None
        ``guard(z, p, xp) -> margin`` in output coordinates, positive where the guard holds;
        ``None`` makes this the invariant exit of ``source``.
    reason : str
        Stable identifier (``obstacle_detected``, ``goal_reached``...).
    exit : bool
        The guard is the negation of (a part of) the source's reason to be active: it is
        ``<= 0`` at every entry into the source (as an invariant exit's margin is), so at an
        entry it can fire only by rising through 0. Invariant exits (``guard=None``) are exits.
    reset : callable or None
        ``reset(z, p, xp) -> z'`` in output coordinates: the state after the jump (``None``: the
        identity). The target's invariant is evaluated after the reset.
    """

    source: str
    target: str
    guard: Margin | None
    reason: str
    exit: bool = False
    reset: Field | None = None

    @property
    def is_exit(self) -> bool:
        return self.exit or self.guard is None


@dataclass(frozen=True)
class InitialSplit:
    """The initial set divided where the law jumps: a cut across one chart coordinate of the
    initial mode (whose chart the two locations share), each part starting in the location of
    its side, where the law's branch of that side is smooth.

    Attributes
    ----------
    coordinate : int
        The chart coordinate the cut crosses.
    sides : callable
        ``sides(lo, hi, params) -> (side, bound)``: for boxes of output coordinates (N, n) and the
        parameters (name -> ``(lo, hi)``), where each box lies in exact arithmetic (1 wholly above
        the cut, -1 wholly below, 0 across it; a state exactly on the cut belongs to one side
        only) and, for a box wholly on one side, an upper bound (<= 0) of its side's margin of the
        jump across (arrays (N,)).
    cuts : callable
        ``cuts(lo, hi, params) -> (below, above)``: for the coordinate's ranges ``[lo, hi]``
        (arrays (N,)), the smallest double at or above the cut (the largest value of the part
        below it) and the largest at or below it (the smallest of the part above).
    below, above : str
        The locations of the parts below and above the cut.
    exits : (str, str)
        The reasons of the jumps across the cut out of ``below`` and out of ``above``.
    """

    coordinate: int
    sides: Callable[[np.ndarray, np.ndarray, Mapping[str, tuple[float, float]]], tuple[np.ndarray, np.ndarray]]
    cuts: Callable[[np.ndarray, np.ndarray, Mapping[str, tuple[float, float]]], tuple[np.ndarray, np.ndarray]]
    below: str
    above: str
    exits: tuple[str, str]


@dataclass(frozen=True)
class VerifiableSystem:
    """A hybrid closed loop the verifier can enclose.

    Attributes
    ----------
    state_names : tuple of str
        Output coordinates (for a unicycle ``("x", "y", "theta")``).
    modes : tuple of Mode
    transitions : tuple of Transition
        In priority order.
    initial_mode : str
    parameters : mapping of str to float
        Nominal parameter values (exact doubles); uncertain ones are given to
        :func:`~hybridnav.verify.reach` as intervals.
    goal_mode : str or None
        A mode whose entry means the goal is reached (``reaches_goal`` is decided from it).
    period : float or None
        Sampling period (s) of the modes' ``sample`` maps, at ``t = 0, period, 2 period, ...``.
    crossing_step : float or None
        The largest step while a guard may be crossed, where :func:`~hybridnav.verify.reach` is
        not given one (else its default, :data:`~hybridnav.verify._reach.CROSSING_STEP`).
    describe : callable or None
        ``describe(lo, hi) -> str``: what the guards read on a box of output coordinates
        (``lo``, ``hi`` of shape (n,)), named in a reason to stop (e.g. the range readings there).
    initial_split : InitialSplit or None
        Where the initial set is divided between two locations (``initial_mode`` one of them).
    """

    state_names: tuple[str, ...]
    modes: tuple[Mode, ...]
    transitions: tuple[Transition, ...]
    initial_mode: str
    parameters: Mapping[str, float] = field(default_factory=dict)
    goal_mode: str | None = None
    period: float | None = None
    crossing_step: float | None = None
    describe: Callable[[np.ndarray, np.ndarray], str] | None = None
    initial_split: InitialSplit | None = None

    def __post_init__(self) -> None:
        if self.period is not None and not self.period > 0:
            raise ValueError(f"VerifiableSystem: period must be > 0, got {self.period}")
        if self.crossing_step is not None and not self.crossing_step > 0:
            raise ValueError(f"VerifiableSystem: crossing_step must be > 0, got {self.crossing_step}")
        names = [m.name for m in self.modes]
        if len(set(names)) != len(names):
            raise ValueError(f"VerifiableSystem: duplicate mode names in {names}")
        if self.initial_mode not in names:
            raise ValueError(f"VerifiableSystem: initial_mode {self.initial_mode!r} is not a mode")
        for tr in self.transitions:
            for end in (tr.source, tr.target):
                if end not in names:
                    raise ValueError(f"VerifiableSystem: transition {tr.reason!r} names unknown "
                                     f"mode {end!r}")
            if tr.guard is None and self.mode(tr.source).invariant is None:
                raise ValueError(f"VerifiableSystem: transition {tr.reason!r} is an invariant exit "
                                 f"but mode {tr.source!r} has no invariant")
        split = self.initial_split
        if split is not None and (self.initial_mode not in (split.below, split.above)
                                  or not {split.below, split.above} <= set(names)):
            raise ValueError(f"VerifiableSystem: initial_split's locations {split.below!r}, {split.above!r} "
                             f"must be modes, one of them initial_mode {self.initial_mode!r}")
        if self.goal_mode is not None and self.goal_mode not in names:
            raise ValueError(f"VerifiableSystem: goal_mode {self.goal_mode!r} is not a mode")

    @property
    def n(self) -> int:
        return len(self.state_names)

    def mode(self, name: str) -> Mode:
        for m in self.modes:
            if m.name == name:
                return m
        raise KeyError(name)

    def outgoing(self, name: str) -> tuple[Transition, ...]:
        return tuple(t for t in self.transitions if t.source == name)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box of initial states.

    Attributes
    ----------
    lo, hi : ndarray of shape (n,)
    """

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo, dtype=float).reshape(-1)
        hi = np.asarray(self.hi, dtype=float).reshape(-1)
        if lo.shape != hi.shape or np.any(~(lo <= hi)):
            raise ValueError(f"Box: need lo <= hi of one shape, got lo={lo}, hi={hi}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def around(cls, center: Sequence[float], half_widths: Sequence[float]) -> Box:
        """``[center - half_widths, center + half_widths]``."""
        c = np.asarray(center, dtype=float)
        w = np.asarray(half_widths, dtype=float)
        if np.any(w < 0):
            raise ValueError(f"Box.around: half-widths must be >= 0, got {w}")
        return cls(c - w, c + w)

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    def split(self, counts: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """A regular grid of sub-boxes.

        Parameters
        ----------
        counts : sequence of int
            Pieces per coordinate.

        Returns
        -------
        lo, hi : ndarray of shape (prod(counts), n)
        """
        counts = [int(c) for c in counts]
        if len(counts) != self.lo.shape[0] or min(counts) < 1:
            raise ValueError(f"Box.split: need one positive count per coordinate, got {counts}")
        edges = [np.linspace(l, h, c + 1) for l, h, c in zip(self.lo, self.hi, counts)]
        for e, l, h in zip(edges, self.lo, self.hi):  # exact outer ends
            e[0], e[-1] = l, h
        grids = np.meshgrid(*[np.arange(c) for c in counts], indexing="ij")
        idx = np.stack([g.reshape(-1) for g in grids], axis=1)
        lo = np.stack([edges[k][idx[:, k]] for k in range(len(counts))], axis=1)
        hi = np.stack([edges[k][idx[:, k] + 1] for k in range(len(counts))], axis=1)
        return lo, hi


def split_counts(n_split: int, widths: np.ndarray) -> list[int]:
    """Pieces per coordinate for about ``n_split`` sub-boxes, favouring the wide coordinates.

    Repeatedly doubles the coordinate whose pieces are widest (relative to the others).
    """
    counts = [1] * len(widths)
    while int(np.prod(counts)) * 2 <= n_split:
        rel = [w / c if w > 0 else -1.0 for w, c in zip(widths, counts)]
        k = int(np.argmax(rel))
        if rel[k] <= 0:
            break
        counts[k] *= 2
    return counts
