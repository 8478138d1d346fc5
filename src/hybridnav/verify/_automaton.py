"""The verifier's hybrid automaton, built from the controller definition the simulator runs.

:func:`definition_system` reads a :class:`~hybridnav.laws.Definition` (modes, flows, guard
margins, resets, the goal rule), the controller's parameters and the robot model's laws
(:mod:`hybridnav.robots._laws`: the unicycle derivative, the wheel-speed saturation) and lowers
every law to the interval namespace (or NumPy, for sampled trajectories). Nothing of a
controller is written again here; what the verifier adds are *locations*:

- **discrete memory**: a controller-state column whose derivative is 0 in every mode (the
  avoided obstacle, a driving direction) is not integrated but enumerated: one location per
  value, the values being those of the initial state over the box and those a reset can give
  (integers, read from the reset's interval image over the workspace). A mode whose laws do not
  read the memory (checked on sampled states) has one location for all values;
- **continuous controller state** (an integrator, a filter) and the **time** (a law reading
  ``y = t``) are extra state components, ``t' = 1``; so is *real-valued memory* (a column with
  derivative 0 that a reset sets to a non-integer, such as a distance or a point remembered at
  the jump): it is *held*, a component whose derivative is 0. Resets of components are the
  transitions' ``reset`` maps (the definition's reset laws on intervals);
- **range readings** (``RANGE_RING``) are interval functions of the pose box given as
  ``ranges`` (:func:`hybridnav.verify._ranges.ring_readings`), and derived perception stages
  are the definition's own laws on them;
- **saturation** ``|v| <= v_max``, ``|omega| <= omega_max`` as piecewise locations: in each,
  every limited input is free (invariant ``|u| <= u_max``) or held at ``+u_max`` / ``-u_max``
  (invariant ``u >= u_max`` / ``u <= -u_max``, ``u`` the law's command), switching by identity
  resets where the target's invariant holds. The wheel-speed saturation of a differential drive
  is a third set of pieces where both caps are finite and within the wheels' own clips (free,
  the faster wheel at ``+w_max``, the slower one at ``-w_max``: :func:`wheel_piece_input`);
  otherwise it is enclosed directly (its law on intervals; where a wheel may be at its limit over
  a step, the step cannot be taken with derivatives and the analysis says so);
- a **switch inside a law** (a ``where`` on a smooth margin, declared in the hints as a
  :class:`Split`) as two pieces of the mode, each with the law's branch of that side everywhere
  (its parameters substituted) and the margin's sign as invariant, switching by identity resets
  like the saturation pieces: a Taylor series has no derivatives across the ``where``.

Optional :class:`Hints` per controller type make the enclosure tighter without changing the
system: a *chart* (coordinates in which a location's flow is written, with the flow in them;
checked at build time against the push-forward of the definition's flow), an *invariant exit*
(a transition that fires exactly when the mode's reason to be active has gone, so it is ``<= 0``
at every entry), and a *selection* margin replacing the interval image of a reset that picks a
memory value (the reset's strict tests are undecided on every entry piece, which lies on the
guard's zero level).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybridnav.laws import AT_GOAL, RANGE_RING, TIME, Definition, lower, numpy_xp
from hybridnav.robots import ModelParams, unicycle_derivative, wheel_limits
from hybridnav.verify._interval import IVal, NotSmooth
from hybridnav.verify._jet import Jet, ode_taylor
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.verify._system import Chart, ChartPoint, InitialSplit, Mode, Transition, VerifiableSystem
from hybridnav.verify._tape import recording

__all__ = ["ChartHint", "ClosedLoop", "Hints", "Split", "Unsupported", "definition_system", "flat_parameters"]

Comps = tuple[Any, ...]
_BIG = 1e300  # a selection margin: far above any guard margin, finite
_MODELS = ("unicycle", "diffdrive")
_SAT_TAGS = {1: "+", -1: "-"}
#: Rate limits: the input each limits (0: v, 1: omega) and that input's saturation limit.
RATES = {"accel_max": (0, "v_max"), "alpha_max": (1, "omega_max")}
_HELD = {"held+": 1.0, "held-": -1.0}
#: Where a rate-limited input's piece may go next (held pieces only with a finite cap).
_RATE_MOVES = {"track": ("up", "down", "held+", "held-"), "up": ("track", "down", "held+"),
               "down": ("track", "up", "held-"), "held+": ("track", "down"), "held-": ("track", "up")}
#: The wheel-speed saturation of a differential drive as pieces (see :func:`wheel_piece_input`): free
#: (0), the faster wheel at ``+wheel_speed_max`` (1) or the slower one at ``-wheel_speed_max`` (-1).
WHEELS = "wheels"
_WHEEL_PIECES = (0, 1, -1)
#: A :class:`Split`'s pieces: outside (0) and inside (1) its margin.
SPLIT = "split"
#: A location's pieces: ``(limit name, piece)``, a saturation's sign (0, 1, -1), a rate piece, a
#: wheel piece or a split piece.
Piece = tuple[tuple[str, Any], ...]
#: The parameters of an additive disturbance on the applied ``(v, omega)`` (see definition_system).
DISTURBANCES = ("disturbance_v", "disturbance_omega")


class Unsupported(ValueError):
    """The definition uses something the verifier does not model (the message says what)."""


@dataclass(frozen=True)
class ChartHint:
    """Coordinates in which a location's flow is enclosed better, and the flow written in them.

    Attributes
    ----------
    chart : Chart
        ``to_chart(z, p, xp)`` / ``from_chart(w, p, xp)`` over the output components ``(x, y,
        theta)`` and the flat parameter mapping ``p``.
    field : callable or None
        ``field(w, p, xp) -> dw/dt``: the push-forward of the definition's (unsaturated) flow,
        written in the chart (checked numerically when the system is built); the chart is then
        used in the unsaturated location only.
    bounding : bool
        Whether the hybrid bounding method may be used in this location.
    command : callable or None
        ``command(w, p, xp) -> (v, omega, zdot_0, ...)``: the law's output written in the chart
        (instead of ``field``).
    motion : callable or None
        ``motion(w, u, p, xp) -> dw/dt`` for the law's output ``u`` with ``(v, omega)`` replaced
        by the applied input: the robot's (and the controller states') motion in the chart. With
        ``command`` the chart serves every saturation piece (and the wheel-speed limit): its
        field is ``motion(w, limits(command(w)))``, checked like ``field``. With neither
        ``field`` nor ``command`` the command is the definition's law itself at the output
        state ``from_chart(w)`` (nothing of the law is written again).
    free_speed_motion : callable or None
        With ``command`` and ``motion``: the motion where the applied speed is the commanded one
        (``v_max`` not reached, a unicycle, no disturbance), written with the command's speed
        substituted (a speed proportional to a coordinate that ``motion`` divides by: on
        intervals ``[k rho] / [rho]`` is wider than ``k``); ``u`` as for ``motion``.
    parallelepiped : bool
        The locations' sets keep their shape (:attr:`Mode.parallelepiped`).
    doubleton : bool
        The locations' sets are doubletons (:attr:`Mode.doubleton`).
    taylor_model : bool
        The locations' sets are of second order (:attr:`Mode.taylor_model`).
    """

    chart: Chart
    field: Callable[[Comps, Mapping[str, Any], Any], Comps] | None = None
    bounding: bool = True
    command: Callable[[Comps, Mapping[str, Any], Any], Comps] | None = None
    motion: Callable[[Comps, Comps, Mapping[str, Any], Any], Comps] | None = None
    free_speed_motion: Callable[[Comps, Comps, Mapping[str, Any], Any], Comps] | None = None
    parallelepiped: bool = False
    doubleton: bool = False
    taylor_model: bool = False

    def __post_init__(self) -> None:
        if (self.field is None) == (self.motion is None):
            raise ValueError("ChartHint: give either field, or motion (with or without command)")


@dataclass(frozen=True)
class Split:
    """A ``where`` inside a mode's law whose condition is ``margin >= 0`` for a smooth margin: the
    mode becomes two pieces, *inside* (invariant ``margin >= 0``, the law's branch of the
    condition holding) and *outside* (``margin <= 0``, the other branch), each enclosed with its
    branch everywhere, and identity jumps between them where the target's invariant holds (as
    the saturation pieces). The branch is fixed by substituting parameters the condition reads
    (``delta_P := +inf`` makes ``e <= delta_P`` hold on every set): the piece's flow is the
    definition's with them, checked equal to the definition's flow at sampled states on each
    side when the system is built.

    Attributes
    ----------
    margin : callable
        ``margin(memory) -> m(z, p, xp)``: the condition's margin in a location (output
        components, or a :class:`~hybridnav.verify._system.ChartPoint`), ``>= 0`` where the law
        takes its inside branch.
    inside, outside : mapping of str to float
        Flat parameters substituted in the flow of each piece.
    tag : str
        The inside piece's suffix in location names (the outside piece keeps the mode's name).
    centre : callable
        ``centre(memory) -> (x, y)``: a position in the inside piece, about which the check samples.
    kept : bool
        The inside branch keeps the margin constant (a robot that stops there): the inside piece
        has no exit (on intervals a set on the zero level could otherwise leave and re-enter
        within every step, the rate of the margin being 0). Checked at sampled states: the
        margin's rate along the inside piece's flow is 0.
    chart_inside : bool
        Whether the inside piece is enclosed in the mode's chart (else in the output coordinates:
        a chart about a target where the robot stops, whose angles the position's width spreads).
    guards : frozenset of str
        Transitions whose guard is the minimum of this margin and another test (``|p - P| <=
        delta_P`` and a value test): in the inside piece, where the margin is ``>= 0`` (the piece's
        invariant, non-strict like the ``where`` and every guard), they are read with the inside
        parameters (the other test alone), so that a set stopped on the zero level is not held
        there by the boundary's "possibly". Checked at sampled inside states: the minimum of the
        margin and the guard so read is the definition's guard.
    charts : callable or None
        ``charts(memory, side) -> ChartHint``: a jump of the law that only its chart form sees
        (an angle's wrap at ±pi): both pieces keep the definition's flow (``inside`` and
        ``outside`` empty) and each is enclosed in the chart hint of its side (side 1 inside),
        whose command is the law's branch of that side, smooth across the margin's zero level
        (checked against the definition's flow at sampled states of that side). The jumps between
        the pieces reach every saturation piece of the other side (the command jumps there).
    cut : callable or None
        With ``charts``: ``cut(memory) -> (coordinate, sides, cuts)``, where the margin's zero
        level crosses a chart coordinate (:class:`~hybridnav.verify._system.InitialSplit`, the
        outside piece above the cut): an initial set across it is divided, each part starting in
        its side's piece.
    """

    margin: Callable[[tuple[float, ...] | None], Callable[[Comps, Mapping[str, Any], Any], Any]]
    inside: Mapping[str, float]
    outside: Mapping[str, float]
    tag: str
    centre: Callable[[tuple[float, ...] | None], tuple[float, float]]
    kept: bool = False
    chart_inside: bool = True
    guards: frozenset[str] = frozenset()
    charts: Callable[[tuple[float, ...] | None, int], ChartHint] | None = None
    cut: Callable[[tuple[float, ...] | None], tuple[int, Callable[..., Any], Callable[..., Any]]] | None = None

    def __post_init__(self) -> None:
        if self.charts is not None and (self.inside or self.outside):
            raise ValueError("Split: a split with charts keeps the definition's flow (no inside/outside parameters)")
        if self.cut is not None and self.charts is None:
            raise ValueError("Split: cut needs charts")


@dataclass(frozen=True)
class Hints:
    """Optional per-type aids to the enclosure (see the module notes).

    Attributes
    ----------
    chart : callable
        ``chart(mode, memory) -> ChartHint or None`` (``memory``: the location's discrete memory
        values, a tuple; ``None`` when the mode does not read it and it may take several values).
    exits : mapping of str to str
        Mode name -> reason of its invariant exit.
    selection : callable or None
        ``selection(reason, memory) -> margin (z, p, xp), None or False``: where the reset of
        transition ``reason`` gives ``memory``, as a continuous margin (positive there); ``None``:
        read it from the reset; ``False``: the reset never gives it where the guard holds.
    memory_label : callable or None
        ``memory_label(mode, memory) -> str``: the location name's suffix.
    flow_namespace : mapping of str to namespace
        Mode name -> the interval namespace its flow is lowered to instead of the interval
        namespace, where a fact about the mode removes a kink (a speed cap the mode's command
        never exceeds): checked at build time against the interval namespace at sampled states.
    memories : sequence of tuple or None
        Every value the resets can give the memory columns (real numbers such as a virtual
        target, fixed per obstacle), instead of the integers of the resets' interval image;
        checked on sampled states when the system is built.
    bounds : mapping of str to callable, optional
        Controller-state columns that are integrated (``z' = 0``, their initial interval from
        ``initial_state``) and that the enclosure reads as an invariant interval
        ``bounds[name](lo0, hi0) -> (lo, hi)`` of every trajectory (``lo0, hi0``: the initial
        interval), so their resets need not be modelled; sampled trajectories read the
        component.
    margins : mapping of str to callable, optional
        ``margins[reason](memory, definition) -> margin (z, p, xp) or None``: the guard margin of
        transition ``reason`` written in a form that intervals enclose better (an angle on the
        branch that avoids atan2's cut, a distance read in a location's chart), used on intervals
        in place of the definition's; ``definition(z, p, xp)`` is the definition's margin (the
        hint may intersect with it). Checked equal to it at sampled states when the system is
        built.
    first_order : frozenset of str
        Mode names whose flow may have no Taylor series on a set (the readings' ``min``, a
        selection that may jump): their locations take first-order steps there
        (:attr:`~hybridnav.verify._system.Mode.first_order`) and no bounding pairs.
    lohner_only : frozenset of str
        Mode names whose locations take no bounding pairs (the Lohner method on every step,
        :attr:`~hybridnav.verify._system.Mode.bounding` ``False``): a bounding pair steps a box,
        which forgets the shape of a thin set.
    crossing_step : float or None
        The system's largest step while a guard may be crossed
        (:attr:`~hybridnav.verify._system.VerifiableSystem.crossing_step`).
    splits : mapping of str to Split
        Mode name -> a switch inside its law enclosed as two pieces (not with a sampled
        controller, whose law is evaluated at the samples only).
    keyed : frozenset of str
        Mode names enumerated per memory value even where their laws do not read the memory (one
        location per value, each the same law), so that a location entered from one place (the
        tracking after avoiding obstacle ``i``) gets a chart of its own.
    """

    chart: Callable[[str, tuple[float, ...] | None], ChartHint | None] = lambda mode, memory: None
    exits: Mapping[str, str] = field(default_factory=dict)
    selection: Callable[[str, tuple[float, ...]], Any] | None = None
    memory_label: Callable[[str, tuple[float, ...]], str] | None = None
    flow_namespace: Mapping[str, Any] = field(default_factory=dict)
    memories: Sequence[tuple[float, ...]] | None = None
    bounds: Mapping[str, Callable[[float, float], tuple[float, float]]] = field(default_factory=dict)
    margins: Mapping[str, Callable[[tuple[float, ...] | None, Any], Any]] = field(default_factory=dict)
    first_order: frozenset[str] = frozenset()
    lohner_only: frozenset[str] = frozenset()
    crossing_step: float | None = None
    splits: Mapping[str, Split] = field(default_factory=dict)
    keyed: frozenset[str] = frozenset()


# ---------------------------------------------------------------------------------------------
# parameters: the definition's named tuple and the model's, as one flat mapping of floats


def flat_parameters(params: Any) -> dict[str, float]:
    """A named tuple of floats and arrays as ``{name: float}``; array entries are named
    ``name[i,j]``.

    Raises
    ------
    Unsupported
        A field that is neither a number nor an array of numbers.
    """
    out: dict[str, float] = {}
    for name, value in zip(params._fields, params):
        if isinstance(value, (int, float, np.floating, np.integer)):
            out[name] = float(value)
        elif isinstance(value, np.ndarray):
            for idx in np.ndindex(value.shape):
                out[f"{name}[{','.join(str(i) for i in idx)}]"] = float(value[idx])
        else:
            raise Unsupported(f"parameter {name!r} of type {type(value).__name__} is not a number")
    return out


class _Parameters:
    """Rebuilds the definition's and the model's named tuples from a flat mapping whose values
    may be floats, intervals or Taylor series."""

    def __init__(self, params: Any, model: ModelParams, model_fields: Sequence[str]):
        self.params_type = type(params)
        self.arrays = {n: np.shape(v) for n, v in zip(params._fields, params) if isinstance(v, np.ndarray)}
        self.fields = params._fields
        taken = set(flat_parameters(params))
        self.model = model
        self.model_names = {f: (f if f not in taken else f"robot_{f}") for f in model_fields}
        self.nominal = {**flat_parameters(params),
                        **{self.model_names[f]: float(getattr(model, f)) for f in model_fields}}
        self.elements = {name: [(idx, f"{name}[{','.join(str(i) for i in idx)}]") for idx in np.ndindex(shape)]
                         for name, shape in self.arrays.items()}
        self.flat_names = tuple(n for name in self.fields
                                for n in ([name] if name not in self.arrays else [e for _, e in self.elements[name]]))
        self._last: tuple[tuple[Any, ...], Any] | None = None
        self._last_robot: tuple[tuple[Any, ...], Any] | None = None

    def controller(self, p: Mapping[str, Any]) -> Any:
        """The definition's named tuple; the last one is reused while the mapping holds the same
        values (the same objects, or equal floats): a law evaluation rebuilds it otherwise."""
        given = tuple(p[n] for n in self.flat_names)
        if _same_values(self._last, given):
            return self._last[1]
        values = []
        for name in self.fields:
            if name not in self.arrays:
                values.append(_exact(p[name]))
                continue
            arr = np.empty(self.arrays[name], dtype=object)
            for idx, element in self.elements[name]:
                arr[idx] = _exact(p[element])
            values.append(arr)
        out = self.params_type(*values)
        self._last = (given, out)
        return out

    def robot(self, p: Mapping[str, Any]) -> ModelParams:
        """The robot's parameters (reused like :meth:`controller`'s)."""
        given = tuple(p[name] for name in self.model_names.values())
        if _same_values(self._last_robot, given):
            return self._last_robot[1]
        out = self.model._replace(**{f: _exact(value) for f, value in zip(self.model_names, given)})
        self._last_robot = (given, out)
        return out


def _same_values(last: tuple[tuple[Any, ...], Any] | None, given: tuple[Any, ...]) -> bool:
    """Whether ``last`` (values, result) was built from ``given`` (the same objects, or equal floats)."""
    return last is not None and all(a is b or (type(a) is float and type(b) is float and a == b)
                                    for a, b in zip(last[0], given))


def _exact(value: Any) -> Any:
    """A fixed parameter (a point interval) as the float it is, so that laws may select formulas
    by it (``if isfinite(d_detect)``); uncertain ones stay intervals."""
    if isinstance(value, IVal) and np.ndim(value.lo) == 0 and float(value.lo) == float(value.hi):
        return float(value.lo)
    return value


def _namespace(xp: Any) -> Any:
    """What a law is lowered to for the ``xp`` the verifier passes: intervals, or NumPy."""
    return ixp if xp is ixp else numpy_xp


# ---------------------------------------------------------------------------------------------
# the closed loop of one location


@dataclass(frozen=True)
class _Layout:
    """Where the parts of the state sit in the verifier's component tuple."""

    n_pose: int
    discrete: tuple[int, ...]     # controller-state columns enumerated as memory
    continuous: tuple[int, ...]   # controller-state columns integrated
    timed: bool
    nz: int
    default_memory: tuple[float, ...] | None = None  # for locations whose laws do not read it
    bounded: Mapping[int, IVal] = field(default_factory=dict)  # continuous columns read as invariant bounds
    rated: tuple[str, ...] = ()   # rate limits whose applied input is a component (after the time)
    held: int = 0   # a sampled controller's held command (v, omega, zdot of the continuous columns), last

    @property
    def n(self) -> int:
        return self.n_pose + len(self.continuous) + (1 if self.timed else 0) + len(self.rated) + self.held

    @property
    def held_index(self) -> int:
        """The first held component."""
        return self.time_index + (1 if self.timed else 0) + len(self.rated)

    @property
    def time_index(self) -> int:
        return self.n_pose + len(self.continuous)

    def rate_index(self, name: str) -> int:
        """The component of the applied input limited by rate limit ``name``."""
        return self.time_index + (1 if self.timed else 0) + self.rated.index(name)

    def split(self, w: Comps, memory: tuple[float, ...] | None) -> tuple[Comps, tuple[Any, ...], Any]:
        x = tuple(w[: self.n_pose])
        z: list[Any] = [0.0] * self.nz
        memory = memory if memory is not None else self.default_memory
        for k, col in enumerate(self.discrete):
            z[col] = memory[k] if memory is not None else math.nan
        for k, col in enumerate(self.continuous):
            z[col] = self.bounded[col] if col in self.bounded and _is_interval(w[0]) else w[self.n_pose + k]
        y = w[self.time_index] if self.timed else None
        return x, tuple(z), y


class _Loop:
    """The definition's laws evaluated for the verifier's components."""

    def __init__(self, definition: Definition, layout: _Layout, parameters: _Parameters, model: str,
                 ranges: Any = None):
        self.definition = definition
        self.layout = layout
        self.parameters = parameters
        self.model = model
        self.ranges = ranges
        self._recent: dict[Any, Any] = {}  # the last evaluations on intervals (see call)
        self._seen: dict[Any, Any] = {}  # the last perceptions on intervals (see args)

    def call(self, law: Any, w: Comps, memory: tuple[float, ...] | None, p: Mapping[str, Any], xp: Any,
             namespace: Any = None) -> Any:
        """``law`` lowered for ``xp`` (on intervals: to ``namespace`` if given) on the components; on
        intervals the last few results are reused (the edges of one transition, and the invariants
        of its targets, evaluate the same margin law on the same boxes)."""
        fn = lower(law, namespace if namespace is not None and xp is ixp else _namespace(xp))
        if xp is not ixp or recording():  # (a memo keyed on the values would read a tape's tracers)
            return fn(*self.args(w, memory, p, xp))
        key = (id(law), id(namespace), memory, _content(w), _content(tuple(p.values())))
        return self._remembered(key, lambda: fn(*self.args(w, memory, p, xp)))

    def _remembered(self, key: Any, compute: Callable[[], Any]) -> Any:
        """The result of ``compute()`` for ``key``, kept among the last 16 evaluations."""
        hit = self._recent.get(key)
        if hit is None:
            hit = compute()
            if len(self._recent) >= 16:
                self._recent.pop(next(iter(self._recent)))
            self._recent[key] = hit
        return hit

    def args(self, w: Comps, memory: tuple[float, ...] | None, p: Mapping[str, Any],
             xp: Any = None) -> tuple[Any, ...]:
        x, z, t = self.layout.split(w, memory)
        params = self.parameters.controller(p)
        ns = numpy_xp if xp is not None and xp is not ixp else _lowering_of(w)
        if ns is not ixp or not self.definition.perception or recording():
            return x, z, _perceive(self.definition, x, t, self.ranges, params, ns), params
        key = (_content(x), _content((t,) if t is not None else ()), _content(tuple(p.values())))
        y = self._seen.get(key)
        if y is None:  # every law of one evaluation point reads the same readings
            y = _perceive(self.definition, x, t, self.ranges, params, ixp)
            if len(self._seen) >= 8:
                self._seen.pop(next(iter(self._seen)))
            self._seen[key] = y
        return x, z, y, params

    def command(self, flow: Any, w: Comps, memory: tuple[float, ...] | None, p: Mapping[str, Any],
                xp: Any, namespace: Any = None) -> tuple[Any, ...]:
        """``(v, omega, zdot_0, ...)`` of the law (before the robot's limits)."""
        out = self.call(flow, w, memory, p, xp, namespace)
        return tuple(out) if isinstance(out, tuple) else (out,)

    def field(self, flow: Any, saturation: Piece, memory: tuple[float, ...] | None, namespace: Any = None):
        """The output-coordinate field of a location (``flow=None``: the robot stops; ``namespace``:
        the interval namespace of a :class:`Hints` ``flow_namespace``)."""
        layout = self.layout

        def rhs(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
            if flow is None and not any(name in p for name in DISTURBANCES):
                return (0.0,) * layout.time_index + ((1.0,) if layout.timed else ()) + (0.0,) * len(layout.rated)
            # a stopped robot (flow None) still moves by the disturbance
            out = (self.command(flow, w, memory, p, xp, namespace) if flow is not None
                   else (0.0,) * (2 + self.definition.nz))
            v, omega = self.applied(out, saturation, p, xp, w)
            robot = self.parameters.robot(p)
            pose = lower(unicycle_derivative, _namespace(xp))(tuple(w[: layout.n_pose]), v, omega, robot)
            zdot = tuple(out[2 + col] for col in layout.continuous)
            return tuple(pose) + zdot + ((1.0,) if layout.timed else ()) + self.slew(saturation, p)

        return rhs

    def held_field(self):
        """A sampled controller's field (every location): the robot moves under the held command
        (plus the disturbance), the continuous controller states under their held rates."""
        layout = self.layout

        def rhs(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
            held = tuple(w[layout.held_index:])
            v = held[0] + p[DISTURBANCES[0]] if DISTURBANCES[0] in p else held[0]
            omega = held[1] + p[DISTURBANCES[1]] if DISTURBANCES[1] in p else held[1]
            pose = lower(unicycle_derivative, _namespace(xp))(tuple(w[: layout.n_pose]), v, omega,
                                                              self.parameters.robot(p))
            return tuple(pose) + held[2:] + ((1.0,) if layout.timed else ()) + (0.0,) * layout.held

        return rhs

    def sample(self, flow: Any, memory: tuple[float, ...] | None, namespace: Any = None):
        """A sampling instant of a sampled controller: the held components take the law's command
        (0 where the robot stops) after the robot's limits, and its controller states' rates."""
        layout = self.layout

        def sample(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
            out = (self.command(flow, w, memory, p, xp, namespace) if flow is not None
                   else (0.0,) * (2 + self.definition.nz))
            ns = _namespace(xp)
            robot = self.parameters.robot(p)
            v, omega = out[0], out[1]
            if math.isfinite(robot.v_max):
                v = ns.clip(v, -robot.v_max, robot.v_max)
            if math.isfinite(robot.omega_max):
                omega = ns.clip(omega, -robot.omega_max, robot.omega_max)
            if self.model == "diffdrive":
                v, omega = lower(wheel_limits, ns)(v, omega, robot)
            return tuple(w[: layout.held_index]) + (v, omega) + tuple(out[2 + col] for col in layout.continuous)

        return sample

    def slew(self, saturation: Piece, p: Mapping[str, Any]) -> Comps:
        """The derivatives of the applied-input components in a piece: ``+rate`` while ramping up,
        ``-rate`` down, 0 held or tracking (a tracking piece's component is set on leaving it)."""
        robot = self.parameters.robot(p)
        pieces = dict(saturation)
        return tuple(getattr(robot, name) if pieces.get(name) == "up" else
                     -getattr(robot, name) if pieces.get(name) == "down" else 0.0 for name in self.layout.rated)

    def capped(self, out: Comps, saturation: Piece, p: Mapping[str, Any], w: Comps | None = None) -> list[Any]:
        """``[v, omega]`` after the caps and rate limits of a piece, before the wheel-speed limit
        (see :meth:`applied`)."""
        u = [out[0], out[1]]
        robot = self.parameters.robot(p)
        for name, piece in saturation:
            if name in RATES:
                index, cap = RATES[name]
                if piece in ("up", "down"):
                    u[index] = w[self.layout.rate_index(name)]
                elif piece in _HELD:
                    u[index] = _HELD[piece] * getattr(robot, cap)
            elif piece and name not in (WHEELS, SPLIT):
                u[0 if name == "v_max" else 1] = piece * getattr(robot, name)
        return u

    def applied(self, out: Comps, saturation: Piece, p: Mapping[str, Any], xp: Any,
                w: Comps | None = None) -> tuple[Any, Any]:
        """The input ``(v, omega)`` the robot applies for the law's output ``out`` in a piece
        (held at ``±u_max`` where saturated; a rate-limited input: the command while tracking it,
        the applied-input component ``w[...]`` while ramping, ``±u_max`` held; then the wheel-speed
        limit, the wheel piece's input where it is a piece, plus the additive disturbance where it
        is modelled)."""
        v, omega = self.capped(out, saturation, p, w)
        robot = self.parameters.robot(p)
        wheels = dict(saturation).get(WHEELS)
        if wheels is not None:
            v, omega = wheel_piece_input(v, omega, wheels, robot, _namespace(xp))
        elif self.model == "diffdrive":
            v, omega = lower(wheel_limits, _namespace(xp))(v, omega, robot)
        v = v + p[DISTURBANCES[0]] if DISTURBANCES[0] in p else v
        omega = omega + p[DISTURBANCES[1]] if DISTURBANCES[1] in p else omega
        return v, omega

    def chart_field(self, hint: ChartHint, saturation: Piece, flow: Any = None,
                    memory: tuple[float, ...] | None = None):
        """The field of a location in a chart with ``motion`` and ``command`` (without it: the
        law ``flow`` at ``from_chart(w)``; see :class:`ChartHint`)."""
        if hint.command is not None:
            command = hint.command
        else:
            def command(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
                return self.command(flow, tuple(hint.chart.from_chart(tuple(w), p, xp)), memory, p, xp)

        speed_free = (self.model == "unicycle" or dict(saturation).get(WHEELS) == 0) and not any(
            (n == "v_max" and s) or (n == "accel_max" and s != "track") for n, s in saturation)  # the command's

        def rhs(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
            out = tuple(command(w, p, xp))
            u = self.applied(out, saturation, p, xp, w) + out[2:]
            if hint.free_speed_motion is not None and speed_free and DISTURBANCES[0] not in p:
                return tuple(hint.free_speed_motion(w, u, p, xp)) + self.slew(saturation, p)
            return tuple(hint.motion(w, u, p, xp)) + self.slew(saturation, p)

        return rhs

    def saturation_margin(self, flow: Any, name: str, sign: Any, memory: tuple[float, ...] | None,
                          field_: Any = None, chart: ChartHint | None = None, saturation: Piece = ()):
        """Invariant of one piece. Saturation: ``|u| <= u_max`` (free), ``u >= u_max`` (``+``),
        ``u <= -u_max`` (``-``), ``u`` the commanded input. Rate limit ``a`` on an input with
        command ``c``, applied-input component ``u`` and cap ``u_max``: ``track`` ``|dc/dt| <= a``
        (along the location's flow ``field_``) and ``|c| <= u_max``; ``up`` ``c >= u``, ``u <=
        u_max``; ``down`` ``c <= u``, ``u >= -u_max``; ``held+`` ``c >= u_max``; ``held-`` ``c <=
        -u_max``. On intervals the command is read in the location's ``chart`` where it has one
        with a ``command`` (its angles on the branch near the heading, where the definition's
        ``atan2`` of a box across its cut spans every angle). A wheel piece: :func:`wheel_piece_margin`
        at the input the location's other pieces (``saturation``) let through."""
        if name in RATES:
            return self._rate_margin(flow, name, sign, memory, field_, chart)
        if name == WHEELS:

            def wheel_margin(w: Comps, p: Mapping[str, Any], xp: Any) -> Any:
                v, omega = self.capped(self.piece_command(flow, w, memory, p, xp, chart), saturation, p, w)
                return wheel_piece_margin(v, omega, sign, self.parameters.robot(p), _namespace(xp))

            return wheel_margin
        index = 0 if name == "v_max" else 1

        def margin(w: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            u = self.piece_command(flow, w, memory, p, xp, chart)[index]
            limit = getattr(self.parameters.robot(p), name)
            if sign == 0:
                return _namespace(xp).minimum(limit - u, limit + u)
            return u - limit if sign > 0 else -limit - u

        return margin

    def piece_command(self, flow: Any, w: Comps, memory: tuple[float, ...] | None, p: Mapping[str, Any], xp: Any,
                      chart: ChartHint | None) -> Comps:
        """The law's command for a piece's margin: in the chart's form on intervals (see
        :meth:`saturation_margin`), else the definition's."""
        if chart is None or chart.command is None or xp is not ixp:
            return self.command(flow, w, memory, p, xp)
        coords = w.in_chart(chart.chart) if isinstance(w, ChartPoint) else None
        if coords is None:
            coords = tuple(chart.chart.to_chart(tuple(w), p, xp))
        # the pieces' margins of a location (and of its edges' targets) read the same command
        key = (id(chart.command), _content(coords), _content(tuple(p.values())))
        return self._remembered(key, lambda: tuple(chart.command(coords, p, xp)))

    def _rate_margin(self, flow: Any, name: str, piece: str, memory: tuple[float, ...] | None, field_: Any,
                     chart: ChartHint | None):
        index, cap = RATES[name]
        rate = self.command_rate(flow, index, memory, field_) if piece == "track" else None

        def margin(w: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            ns = _namespace(xp)
            c = self.piece_command(flow, w, memory, p, xp, chart)[index]
            robot = self.parameters.robot(p)
            u_max = getattr(robot, cap)
            if piece in _HELD:
                return _HELD[piece] * c - u_max
            parts: list[Any] = []
            if piece == "track":
                r = rate(w, p, xp)
                parts = [getattr(robot, name) - r, getattr(robot, name) + r]
                if math.isfinite(u_max):
                    parts += [u_max - c, u_max + c]
            else:
                sign = 1.0 if piece == "up" else -1.0
                u = w[self.layout.rate_index(name)]
                parts = [sign * (c - u)] + ([u_max - sign * u] if math.isfinite(u_max) else [])
            m = parts[0]
            for part in parts[1:]:
                m = ns.minimum(m, part)
            return m

        return margin

    def command_rate(self, flow: Any, index: int, memory: tuple[float, ...] | None, field_: Any):
        """``dc/dt``, the rate of the law's command ``c = u[index]`` along ``field_`` (output
        coordinates): on intervals its Lie derivative (the first Taylor coefficient of ``c`` along
        the flow from the box, ``[-BIG, BIG]`` where it has none); on NumPy a central difference.
        It has no derivatives itself (a margin built on it raises ``NotSmooth`` on Taylor series,
        where the enclosure falls back to the natural form)."""

        def rate(w: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            if xp is not ixp:
                f = field_(w, p, xp)
                h = 1e-6
                ahead = self.command(flow, tuple(a + h * b for a, b in zip(w, f)), memory, p, xp)[index]
                behind = self.command(flow, tuple(a - h * b for a, b in zip(w, f)), memory, p, xp)[index]
                return (np.asarray(ahead, float) - np.asarray(behind, float)) / (2 * h)
            if any(isinstance(c, Jet) for c in tuple(w) + tuple(p.values())):
                raise NotSmooth("the rate of a command (a rate limit's tracking piece) has no derivatives")
            comps = [c if isinstance(c, IVal) else IVal.raw(np.asarray(c, float), np.asarray(c, float)) for c in w]
            N = max([int(np.size(c.lo)) for c in comps] + [1])
            lo = np.stack([np.broadcast_to(c.lo, (N,)) for c in comps], axis=1).astype(float)
            hi = np.stack([np.broadcast_to(c.hi, (N,)) for c in comps], axis=1).astype(float)
            # unknown: +-BIG, finite (an infinite end makes the engine read the whole margin as unknown,
            # where min(other parts, rate part) still has the other parts' upper bound)
            unknown = IVal.raw(np.full(N, -_BIG), np.full(N, _BIG))
            try:
                c_lo, c_hi = ode_taylor(lambda z: field_(z, p, ixp), lo, hi, 1, duals=False)
                jets = tuple(Jet(c_lo[:, :, k, :], c_hi[:, :, k, :]) for k in range(lo.shape[1]))
                out = self.command(flow, jets, memory, p, ixp)[index]
            except (NotSmooth, FloatingPointError):
                return unknown
            if not isinstance(out, Jet):
                return IVal.raw(np.zeros(N), np.zeros(N))
            r_lo, r_hi = out.lo[1, :, 0], out.hi[1, :, 0]
            bad = ~(np.isfinite(r_lo) & np.isfinite(r_hi))
            return IVal.raw(np.where(bad, -_BIG, np.maximum(r_lo, -_BIG)), np.where(bad, _BIG, np.minimum(r_hi, _BIG)))

        return rate

    def track_reset(self, flow: Any, saturation: Piece, memory: tuple[float, ...] | None, then: Any = None):
        """Leaving the tracking piece of rate-limited inputs (``then``: the transition's own reset,
        applied after): their applied-input components take the command's value."""
        names = [name for name, piece in saturation if name in RATES and piece == "track"]
        if not names:
            return then

        def reset(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
            out = self.command(flow, w, memory, p, xp)
            z = list(w)
            for name in names:
                z[self.layout.rate_index(name)] = out[RATES[name][0]]
            return tuple(then(tuple(z), p, xp)) if then is not None else tuple(z)

        return reset

    def guard(self, margin_law: Any, memory: tuple[float, ...] | None, select: Any, alternative: Any = None):
        def guard(w: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            if alternative is not None and xp is ixp:
                m = alternative(w, p, xp)
            else:
                m = self.call(margin_law, w, memory, p, xp)
            if select is not None:
                m = _namespace(xp).minimum(m, select(w, p, xp))
            return m

        return guard

    def reset(self, reset_law: Any, memory: tuple[float, ...] | None):
        """The reset of the components (pose kept, controller-state components from the law)."""
        layout = self.layout

        def reset(w: Comps, p: Mapping[str, Any], xp: Any) -> Comps:
            out = self.call(reset_law, w, memory, p, xp)
            out = tuple(out) if isinstance(out, tuple) else (out,)
            return tuple(w[: layout.n_pose]) + tuple(out[col] for col in layout.continuous) + \
                tuple(w[layout.time_index:])

        return reset

    def reset_selection(self, reset: Any, memory: tuple[float, ...] | None, target: tuple[float, ...]):
        """``+BIG`` where the reset surely gives ``target``'s memory, ``-BIG`` where it surely
        does not, both where undecided."""
        layout = self.layout

        def select(w: Comps, p: Mapping[str, Any], xp: Any) -> Any:
            out = self.call(reset, w, memory, p, xp)
            out = tuple(out) if isinstance(out, tuple) else (out,)
            cond = True
            for k, col in enumerate(layout.discrete):
                cond = cond & (_value(out[col]) == target[k])
            return _namespace(xp).where(cond, _BIG, -_BIG)

        return select


def _content(values: Sequence[Any]) -> tuple[Any, ...]:
    """A hashable image of interval, Taylor-series and float components (their exact ends)."""
    out: list[Any] = []
    for v in values:
        if isinstance(v, (int, float)):
            out.append(float(v))
        elif hasattr(v, "lo"):
            out.append((type(v).__name__, v.lo.shape, v.lo.tobytes(), v.hi.tobytes()))
        else:
            a = np.asarray(v)
            out.append((a.dtype.str, a.shape, a.tobytes()))
    return tuple(out)


def _lowering_of(w: Comps) -> Any:
    """The namespace of components: intervals where any is an interval or a Taylor series."""
    from hybridnav.verify._jet import Jet

    return ixp if any(isinstance(c, (IVal, Jet)) for c in w) else numpy_xp
def _is_interval(a: Any) -> bool:
    """Whether a component is an interval or a Taylor series (not a float or an array)."""
    return isinstance(a, (IVal, Jet))


def _value(a: Any) -> Any:
    return a.value() if hasattr(a, "value") and not isinstance(a, IVal) else a


def _and_margins(parts: Sequence[Callable[..., Any]]):
    def margin(w: Comps, p: Mapping[str, Any], xp: Any) -> Any:
        m = None
        for part in parts:
            v = part(w, p, xp)
            m = v if m is None else _namespace(xp).minimum(m, v)
        return m

    return margin


def _negated(fn: Callable[..., Any]):
    return lambda w, p, xp: -fn(w, p, xp)


# ---------------------------------------------------------------------------------------------
# building the automaton


class _Perceived:
    """The laws' ``y``, each field computed when first read (a flow that reads no readings, such
    as go-to-goal's, never asks for their Taylor series)."""

    def __init__(self, fields: Mapping[str, Callable[[], Any]]):
        self._fields = dict(fields)

    def __getattr__(self, name: str) -> Any:
        fields = self.__dict__.get("_fields", {})
        if name not in fields:
            raise AttributeError(name)
        value = fields[name]()
        setattr(self, name, value)
        return value


def _perceive(definition: Definition, x: Comps, t: Any, ranges: Any, params: Any, ns: Any) -> Any:
    """The laws' ``y`` at the pose components ``x`` and time ``t``: the measured stages (the time,
    the range readings of ``ranges``), then the derived ones (their laws lowered to ``ns``)."""
    if definition.perception_type is None:
        return None

    def measure(stage: Any) -> Callable[[], Any]:
        if stage == TIME:
            return lambda: t
        if ns is numpy_xp:
            return lambda: np.stack(np.broadcast_arrays(*ranges(x[0], x[1], x[2])))
        return lambda: ranges(x[0], x[1], x[2])

    measured = _Perceived({s.field: measure(s) for s in definition.perception if s.derive is None})

    def derive(stage: Any) -> Callable[[], Any]:
        return lambda: lower(stage.derive, ns)(x, None, measured, params)

    return _Perceived({s.field: (lambda s=s: getattr(measured, s.field)) if s.derive is None else derive(s)
                       for s in definition.perception})


def _readings_over(ranges: Any, lo: np.ndarray, hi: np.ndarray) -> str:
    """The range readings over a box of output coordinates (its first three the pose) whose
    enclosure is not one value (the rays a guard may read either way)."""
    pose = tuple(IVal.raw(np.array([lo[k]]), np.array([hi[k]])) for k in range(3))
    readings = ranges(*pose)
    spread = [f"ray {k} [{r.lo[0]:.4g}, {r.hi[0]:.4g}]" for k, r in enumerate(readings) if r.hi[0] > r.lo[0]]
    return "range readings there (m): " + (", ".join(spread) if spread else "each one value")


def _check_perception(definition: Definition, ranges: Any) -> None:
    missing = [s.name for s in definition.perception
               if s.derive is None and s != TIME and not (s == RANGE_RING and ranges is not None)]
    if missing:
        raise Unsupported(f"the perception stage(s) {missing} (modelled: the time, and the range ring "
                          "when its readings are given)")
    of_state = [s.name for s in definition.perception if s.reads_state]
    if of_state:
        raise Unsupported(f"the perception stage(s) {of_state} derived from the controller state (modelled: "
                          "stages derived from the time, the pose and the readings)")


def _layout(definition: Definition, params: Any, region: tuple[np.ndarray, np.ndarray],
            integrated: Sequence[str] = (), ranges: Any = None) -> _Layout:
    """Which controller-state columns are memory (derivative 0 in every mode, at sampled
    states) and which are integrated (moving, or named in ``integrated``)."""
    _check_perception(definition, ranges)
    nz = definition.nz
    rng = np.random.default_rng(7)
    # poses at several scales about the region's centre: a column that moves only near the robot's
    # start or goal (an integrator held while a far-off error saturates its output) is still seen
    lo, hi = np.asarray(region[0], float), np.asarray(region[1], float)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    scales = [np.minimum(half, s) for s in (0.1, 1.0, 10.0)] + [half]
    n = 24 * len(scales)
    x = tuple(np.concatenate([centre[k] + rng.uniform(-1.0, 1.0, 24) * sc[k] for sc in scales]) for k in range(2)) \
        + (rng.uniform(-math.pi, math.pi, n),)
    moving = np.zeros(nz, bool)
    for mode in definition.all_modes:
        if mode.flow is None or nz == 0:
            continue
        for trial in range(3):
            z = tuple(rng.integers(-1, 2, n).astype(float) if trial < 2 else rng.normal(size=n) for _ in range(nz))
            y = _perceive(definition, x, rng.uniform(0.0, 10.0, n), ranges, params, numpy_xp)
            out = mode.flow(x, z, y, params)
            for col in range(nz):
                moving[col] |= bool(np.any(np.asarray(out[2 + col], dtype=float) != 0.0))
    for name in integrated:
        moving[definition.state_names.index(name)] = True
    return _Layout(3, tuple(int(c) for c in np.flatnonzero(~moving)),
                   tuple(int(c) for c in np.flatnonzero(moving)), TIME in definition.perception, nz)


def _integers(lo: Any, hi: Any, what: str, limit: int = 16) -> list[float]:
    lo, hi = float(np.min(lo)), float(np.max(hi))
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo > limit:
        raise Unsupported(f"{what}: its values are not a small set of integers (interval [{lo}, {hi}])")
    values = [float(v) for v in range(math.ceil(lo), math.floor(hi) + 1)]
    if not values:
        raise Unsupported(f"{what}: no integer value in [{lo}, {hi}]")
    return values


@dataclass(frozen=True)
class ClosedLoop:
    """A definition's closed loop ready for :func:`~hybridnav.verify.reach`.

    Attributes
    ----------
    system : VerifiableSystem
    lo, hi : ndarray of shape (n,)
        The initial set in the system's components (controller states from ``initial_state``
        over the pose box, the time 0).
    lift : callable
        ``lift(poses (M, 3), params) -> states (M, n)``: the exact initial states of given start
        poses (what the simulator starts from), for sampled trajectories.
    """

    system: VerifiableSystem
    lo: np.ndarray
    hi: np.ndarray
    lift: Callable[[np.ndarray, Mapping[str, float]], np.ndarray]


def definition_system(definition: Definition, params: Any, box_lo: Sequence[float], box_hi: Sequence[float], *,
                      model: str = "unicycle", model_params: ModelParams | None = None,
                      hints: Hints | None = None,
                      region: tuple[Sequence[float], Sequence[float]] | None = None,
                      disturbance: tuple[float, float] = (0.0, 0.0), period: float | None = None,
                      ranges: Callable[[Any, Any, Any], tuple[Any, ...]] | None = None) -> ClosedLoop:
    """The closed loop of ``definition`` on a robot model as a :class:`VerifiableSystem`.

    Parameters
    ----------
    definition : Definition
    params : NamedTuple
        The controller's parameters (what its ``params(robot)`` gives the simulator).
    box_lo, box_hi : sequence of float, length 3
        The initial poses ``(x, y, theta)``.
    model : {"unicycle", "diffdrive"}
    model_params : ModelParams, optional
        Limits and geometry; ``v_max`` and ``omega_max`` become saturation pieces when finite.
    hints : Hints, optional
    region : (lo, hi), optional
        The workspace ``(x, y)`` over which reset images are read (default: the box widened by
        100 m).
    disturbance : (float, float), optional
        Bounds ``b_v, b_omega`` of an additive disturbance on the applied ``(v, omega)``: where
        nonzero, the parameters ``disturbance_v``, ``disturbance_omega`` (nominal 0, to be given
        the intervals ``[-b, b]``) are added to the inputs after the limits. The enclosure treats
        them as unknown constants over the horizon.
    period : float, optional
        A sampled controller's period (s): the command is computed at ``t = k period`` and held
        (components ``v_held, omega_held`` and the continuous controller states' rates, after the
        time; the limits ``v_max``, ``omega_max`` and the wheel law act when it is computed), see
        :mod:`hybridnav.verify._sampled`. Rate limits are not modelled with it.
    ranges : callable, optional
        ``ranges(x, y, theta) -> K readings``: the ``RANGE_RING`` stage at poses given as
        intervals, Taylor series or NumPy arrays (:func:`hybridnav.verify._ranges.ring_readings`
        of the ring and world).

    Returns
    -------
    ClosedLoop
        The system's state is ``(x, y, theta, <integrated controller states>, [t], <applied inputs
        of rate-limited inputs: v_applied, omega_applied>, <held command>)``; its
        parameters the flat names of :func:`flat_parameters` (and the model's ``v_max``,
        ``omega_max``... as ``robot_<name>`` where a controller parameter has the same name).

    Raises
    ------
    Unsupported
        A part the verifier does not model.
    """
    if model not in _MODELS:
        raise Unsupported(f"robot model {model} (modelled: {', '.join(_MODELS)})")
    hints = hints or Hints()
    splits = dict(hints.splits) if period is None else {}
    robot = model_params or ModelParams()
    rated = tuple(name for name in RATES if math.isfinite(getattr(robot, name)))
    if period is not None and rated:
        raise Unsupported(f"rate limit {rated[0]} with a sampled controller (controller.period): the applied "
                          "input slews step by step towards the held command, which is not modelled")
    if any(split.charts is None for split in splits.values()) and rated:
        raise Unsupported(f"rate limit {rated[0]} with a switch inside a law as pieces (hints.splits): the "
                          "tracking piece's reset reads the command of the split piece, which is not modelled")
    box_lo = np.asarray(box_lo, dtype=float)
    box_hi = np.asarray(box_hi, dtype=float)
    if region is None:
        region = (box_lo[:2] - 100.0, box_hi[:2] + 100.0)
    region = (np.asarray(region[0], float), np.asarray(region[1], float))
    caps = tuple(name for name in ("v_max", "omega_max") if math.isfinite(getattr(robot, name)))
    limits = tuple(name for name in caps if name not in (RATES[r][1] for r in rated)  # (else a rate piece)
                   and period is None)  # (a sampled controller's limits act in its sample map)
    if model == "diffdrive" and _wheels_never_saturate(robot):
        model = "unicycle"  # the wheel law is the identity on every input the limits let through
    # the wheel-speed saturation as pieces where the caps are pieces too (else its law, enclosed directly)
    wheels = (WHEELS,) if model == "diffdrive" and _wheel_pieces_apply(robot) and set(caps) <= set(limits) \
        and not rated else ()
    model_fields = list(caps) + list(rated) + (["wheel_radius", "track", "wheel_speed_max"] if model == "diffdrive"
                                               else [])
    parameters = _Parameters(params, robot, model_fields)
    unknown = sorted(set(hints.bounds) - set(definition.state_names))
    if unknown:
        raise ValueError(f"hints.bounds: no controller state {unknown} (the states are {definition.state_names})")
    parameters.nominal.update({name: 0.0 for name, b in zip(DISTURBANCES, disturbance) if b > 0.0})
    disturbed = any(b > 0.0 for b in disturbance)
    layout = dataclasses.replace(_layout(definition, params, region, tuple(hints.bounds), ranges), rated=rated)
    loop = _Loop(definition, layout, parameters, model, ranges)
    nominal = {k: IVal.raw(np.asarray(v), np.asarray(v)) for k, v in parameters.nominal.items()}
    P = parameters.controller(nominal)

    # initial controller state over the box
    x_box = tuple(IVal.raw(np.asarray(box_lo[k]), np.asarray(box_hi[k])) for k in range(3))
    z0: tuple[Any, ...] = ()
    if definition.nz:
        if definition.initial_state is None:
            z0 = (0.0,) * definition.nz
        elif np.array_equal(box_lo, box_hi):  # a point start: the simulator's own (NumPy) value
            out = lower(definition.initial_state, numpy_xp)(tuple(np.array([v]) for v in box_lo), params)
            z0 = tuple(float(np.asarray(v, float).reshape(-1)[0]) for v in (out if isinstance(out, tuple) else (out,)))
        else:
            out = lower(definition.initial_state, ixp)(x_box, P)
            z0 = tuple(out) if isinstance(out, tuple) else (out,)
    if hints.memories is None:  # (a memories hint lists the real values the resets give)
        layout = _held_memory(definition, layout, loop, region, parameters)
        loop.layout = layout

    def initial_ends(col: int) -> tuple[float, float]:
        v = z0[col]
        return (float(np.min(v.lo)), float(np.max(v.hi))) if isinstance(v, IVal) else (float(v), float(v))

    memory0 = []
    for col in layout.discrete:
        lo, hi = initial_ends(col)
        if lo != hi:
            raise Unsupported(f"the initial {definition.state_names[col]!r} is not the same for every "
                              f"start in the box (interval [{lo}, {hi}]): split the box")
        memory0.append(lo)
    lo0 = list(box_lo)
    hi0 = list(box_hi)
    for col in layout.continuous:
        lo, hi = initial_ends(col)
        lo0.append(lo)
        hi0.append(hi)
    bounded = {}
    for k, col in enumerate(layout.continuous):
        name = definition.state_names[col]
        if name in hints.bounds:
            b_lo, b_hi = hints.bounds[name](lo0[3 + k], hi0[3 + k])
            bounded[col] = IVal.raw(np.asarray(float(b_lo)), np.asarray(float(b_hi)))
    layout = dataclasses.replace(layout, bounded=bounded,  # a sampled controller's held command: (v,
                                 held=2 + len(layout.continuous) if period is not None else 0)  # omega), rates
    loop.layout = layout
    if layout.timed:
        lo0.append(0.0)
        hi0.append(0.0)
    lo0 += [0.0] * (len(rated) + layout.held)  # the applied input starts at rest (the simulator's initial
    hi0 += [0.0] * (len(rated) + layout.held)  # input); a held command is set at t = 0 (its first sample)

    # the memory values resets can give (over the workspace)
    domain: list[list[float]] = [[v] for v in memory0]
    region_box = (IVal.raw(region[0][0:1], region[1][0:1]), IVal.raw(region[0][1:2], region[1][1:2]),
                  IVal.raw(np.array([-math.pi]), np.array([math.pi])))
    for tr in definition.all_transitions:
        if tr.reset is None or not layout.discrete:
            continue
        if hints.memories is not None:
            _check_memories(tr, loop, [tuple(memory0)] + [tuple(m) for m in hints.memories], region)
            continue
        w = region_box + tuple(IVal.raw(np.array([-1e6]), np.array([1e6])) for _ in layout.continuous) + \
            ((IVal.raw(np.array([0.0]), np.array([1e6])),) if layout.timed else ())
        out = lower(tr.reset, ixp)(*loop.args(w, tuple(math.nan for _ in layout.discrete), nominal))
        out = tuple(out) if isinstance(out, tuple) else (out,)
        for k, col in enumerate(layout.discrete):
            v = out[col]
            lo, hi = (v.lo, v.hi) if isinstance(v, IVal) else (float(v), float(v))
            for value in _integers(lo, hi, f"the reset of {tr.reason!r} ({definition.state_names[col]})"):
                if value not in domain[k]:
                    domain[k].append(value)
    if hints.memories is not None and layout.discrete:
        memories = list(dict.fromkeys([tuple(memory0)] + [tuple(float(v) for v in m) for m in hints.memories]))
    else:
        memories = [tuple(c) for c in itertools.product(*domain)] if layout.discrete else [()]
    layout = dataclasses.replace(layout, default_memory=memories[0])
    loop.layout = layout
    reads_memory = {m.name: (m.name in hints.keyed and len(memories) > 1)
                    or _reads_memory(definition, m.name, loop, memories, region) for m in definition.all_modes}

    def key(mode: str, memory: tuple[float, ...]) -> tuple[float, ...] | None:
        return memory if layout.discrete and reads_memory[mode] else None

    def targets(tr: Any, memory: tuple[float, ...] | None) -> list[tuple[float, ...] | None]:
        """Target locations' memory keys of ``tr`` from ``memory``, without the ones a selection
        hint rules out."""
        out: list[tuple[float, ...] | None] = []
        for target_memory in _targets(tr, memory, memories, layout):
            k = key(tr.target, target_memory)
            if k in out:
                continue
            if tr.reset is not None and hints.selection is not None \
                    and hints.selection(tr.reason, k if k is not None else memories[0]) is False:
                continue
            out.append(k)
        return out

    def mode_def(name: str) -> Any:
        return next(m for m in definition.all_modes if m.name == name)

    def rate_pieces(name: str) -> tuple[str, ...]:
        capped = math.isfinite(getattr(robot, RATES[name][1]))
        return tuple(piece for piece in _RATE_MOVES if capped or piece not in _HELD)

    def variants(mode: str) -> list[Piece]:
        split = ((0,), (1,)) if mode in splits else ((),)
        if mode_def(mode).flow is None or period is not None:
            return [()]
        return [tuple(zip(limits, signs)) + tuple(zip(rated, pieces)) + tuple(zip(wheels, wheel))
                + tuple((SPLIT, s) for s in side)
                for signs in itertools.product((0, 1, -1), repeat=len(limits))
                for pieces in itertools.product(*[rate_pieces(r) for r in rated])
                for wheel in itertools.product(_WHEEL_PIECES, repeat=len(wheels))
                for side in split
                if not (wheel and _wheels_held(robot, dict(zip(limits, signs)).get("v_max", 0), wheel[0]))]

    def substituted(mode: str, sat: Piece, fn: Any) -> Any:
        """``fn`` (a field or a margin of the law's command) in a split piece: with the piece's
        parameters (the law's branch of that side)."""
        side = dict(sat).get(SPLIT)
        if side is None or fn is None:
            return fn
        values = splits[mode].inside if side else splits[mode].outside
        if not values:  # (a split only the chart sees: the definition's own law)
            return fn
        return lambda w, p, xp: fn(w, {**p, **values}, xp)

    guard_checked: dict[Any, Any] = {}

    def checked_guard(mode: str, memory: tuple[float, ...] | None, sat: Piece, guard: Any) -> Any:
        """A guard of :attr:`Split.guards` in the inside piece: with the inside parameters."""
        inside = substituted(mode, sat, guard)
        if (mode, memory) not in guard_checked:
            _check_split_guard(splits[mode], known(memory), guard, inside, parameters.nominal, layout.n, mode)
            guard_checked[mode, memory] = True
        return inside

    def piece_margin(mode: str, memory: tuple[float, ...] | None, sat: Piece, k: int, field_: Any,
                     chart: ChartHint | None) -> Any:
        """Invariant of the piece ``sat[k]`` of a location."""
        name, sign = sat[k]
        if name == SPLIT:
            m = splits[mode].margin(known(memory))
            return m if sign else _negated(m)
        return substituted(mode, sat, loop.saturation_margin(mode_def(mode).flow, name, sign, memory, field_,
                                                             chart, sat))

    def name_of(mode: str, memory: tuple[float, ...] | None, sat: Piece) -> str:
        out = mode
        if memory is not None:
            label = hints.memory_label(mode, memory) if hints.memory_label else None
            out += ":" + (label if label is not None else ",".join(f"{v:g}" for v in memory))
        tags = [f"{n}:{s}" if n in RATES else splits[mode].tag if n == SPLIT else f"{n}{_SAT_TAGS[s]}"
                for n, s in sat if s]
        return out + (":" + ",".join(tags) if tags else "")

    # locations reachable from the initial one
    start_mode = definition.all_modes[0].name
    todo = [(start_mode, key(start_mode, tuple(memory0)))]
    seen: dict[tuple[str, Any], None] = {}
    while todo:
        loc = todo.pop()
        if loc in seen:
            continue
        seen[loc] = None
        mode, memory = loc
        for tr in definition.all_transitions:
            if not tr.leaves(mode):
                continue
            for target_key in targets(tr, memory):
                nxt = (tr.target, target_key)
                if nxt not in seen:
                    todo.append(nxt)

    checked: dict[tuple[str, Any], Any] = {}

    def alternative(tr: Any, memory: tuple[float, ...] | None) -> Any:
        """The hint's form of ``tr``'s margin in a location (checked once per location)."""
        if tr.reason not in hints.margins:
            return None
        if (tr.reason, memory) not in checked:
            definition_margin = loop.guard(tr.margin, memory, None)
            fn = hints.margins[tr.reason](memory, definition_margin)
            if fn is not None:
                _check_margin(fn, definition_margin, parameters.nominal, region, tr.reason, layout.n)
            checked[tr.reason, memory] = fn
        return checked[tr.reason, memory]

    def known(memory: tuple[float, ...] | None) -> tuple[float, ...] | None:
        """A location's memory values, also where its mode does not read them but they have one value."""
        return memory if memory is not None else (layout.default_memory if len(memories) == 1 else None)

    def chart_of(mode: str, memory: tuple[float, ...] | None, sat: Piece = ()) -> ChartHint | None:
        side = dict(sat).get(SPLIT)
        if side and not splits[mode].chart_inside:
            return None
        if side is not None and splits[mode].charts is not None:
            return splits[mode].charts(known(memory), side)
        return hints.chart(mode, known(memory)) if mode_def(mode).flow is not None else None

    def side_of(mode: str, memory: tuple[float, ...] | None, sat: Piece) -> Callable[..., Any] | None:
        """Where a piece of a split with charts holds strictly (the margin's sign, ``> 0`` there),
        the states its chart is checked at; ``None`` for other locations."""
        side = dict(sat).get(SPLIT)
        if side is None or splits[mode].charts is None:
            return None
        return splits[mode].margin(known(memory)) if side else _negated(splits[mode].margin(known(memory)))

    modes: list[Mode] = []
    transitions: list[Transition] = []
    exit_reasons = dict(hints.exits)
    for mode, memory in seen:
        md = mode_def(mode)
        exit_parts = [_negated(loop.guard(tr.margin, memory, None, alternative(tr, memory)))
                      for tr in definition.all_transitions
                      if tr.leaves(mode) and exit_reasons.get(mode) == tr.reason]
        if period is not None:  # sampled: one field (the held command), the law in the sample map
            modes.append(Mode(name_of(mode, memory, ()), loop.held_field(), label=mode,
                              invariant=_and_margins(exit_parts) if exit_parts else None, bounding=False,
                              sample=loop.sample(md.flow, memory, hints.flow_namespace.get(mode))))
            continue
        if mode in splits:
            _check_split(splits[mode], known(memory), loop.field(md.flow, (), memory),
                         {side: substituted(mode, ((SPLIT, side),), loop.field(md.flow, (), memory)) for side in (0, 1)},
                         parameters.nominal, layout.n, mode)
        for sat in variants(mode):
            output_field = substituted(mode, sat, loop.field(md.flow, sat, memory))
            chart_hint = chart_of(mode, memory, sat)
            parts = exit_parts + [piece_margin(mode, memory, sat, k, output_field, chart_hint) for k in range(len(sat))]
            invariant = _and_margins(parts) if parts else None
            if chart_hint is not None and chart_hint.command is None and chart_hint.field is not None and (
                    any(s for n, s in sat if n != SPLIT) or disturbed):
                chart_hint = None  # its field is the unsaturated, undisturbed flow's
            lowered = hints.flow_namespace.get(mode)
            # (a saturated wheel's speed has a kink at omega = 0: first-order steps across it)
            if mode in hints.first_order or dict(sat).get(WHEELS):
                steps = dict(first_order=True, bounding=False)
            elif mode in hints.lohner_only:
                steps = dict(bounding=False)
            else:
                steps = {}
            if lowered is not None and chart_hint is None:
                field_in = substituted(mode, sat, loop.field(md.flow, sat, memory, lowered))
                _check_namespace(field_in, output_field, layout.n, parameters.nominal, region, mode)
                modes.append(Mode(name_of(mode, memory, sat), field_in, label=mode, invariant=invariant,
                                  output_field=output_field, **steps))
            elif chart_hint is not None:
                chart_field = substituted(mode, sat, chart_hint.field if chart_hint.field is not None
                                          else loop.chart_field(chart_hint, sat, md.flow, memory))
                _check_chart(chart_hint.chart, chart_field, output_field, parameters.nominal, region,
                             name_of(mode, memory, sat), layout.n, side_of(mode, memory, sat))
                modes.append(Mode(name_of(mode, memory, sat), chart_field, label=mode,
                                  chart=chart_hint.chart, invariant=invariant, output_field=output_field,
                                  parallelepiped=chart_hint.parallelepiped, doubleton=chart_hint.doubleton,
                                  taylor_model=chart_hint.taylor_model,
                                  **(steps or dict(bounding=chart_hint.bounding))))
            else:
                modes.append(Mode(name_of(mode, memory, sat), output_field, label=mode, invariant=invariant,
                                  **steps))
    for mode, memory in seen:
        md = mode_def(mode)
        for sat in variants(mode):
            source = name_of(mode, memory, sat)
            for tr in definition.all_transitions:
                if not tr.leaves(mode):
                    continue
                for target_key in targets(tr, memory):
                    select = None
                    if tr.reset is not None and (target_key is not None or hints.selection is not None):
                        chosen = target_key if target_key is not None else memories[0]
                        hinted = hints.selection(tr.reason, chosen) if hints.selection else None
                        select = hinted if hinted is not None else loop.reset_selection(tr.reset, memory, chosen)
                    guard = loop.guard(tr.margin, memory, select, alternative(tr, memory))
                    if dict(sat).get(SPLIT) and tr.reason in splits[mode].guards:
                        guard = checked_guard(mode, memory, sat, guard)
                    reset = loop.reset(tr.reset, memory) \
                        if tr.reset is not None and any(c not in layout.bounded for c in layout.continuous) else None
                    reset = loop.track_reset(md.flow, sat, memory, reset)
                    for target_sat in variants(tr.target):
                        transitions.append(Transition(source, name_of(tr.target, target_key, target_sat), guard,
                                                      tr.reason, exit=exit_reasons.get(mode) == tr.reason,
                                                      reset=reset))
            source_field = substituted(mode, sat, loop.field(md.flow, sat, memory))
            for k, (limit, sign) in enumerate(sat):
                leave = _negated(piece_margin(mode, memory, sat, k, source_field, chart_of(mode, memory, sat)))
                if limit == SPLIT:  # into the other side of the law's switch: an identity jump
                    if sign and splits[mode].kept:
                        continue
                    others = [sat[:k] + ((limit, 1 - sign),) + sat[k + 1:]]
                    if splits[mode].charts is not None:  # the command jumps: into every saturation piece
                        others = [o for o in variants(mode) if o[k] == (limit, 1 - sign) and all(
                            o[j] == sat[j] for j, (name, _) in enumerate(sat) if name not in limits and j != k)]
                    for other in others:
                        transitions.append(Transition(source, name_of(mode, memory, other), leave,
                                                      f"{splits[mode].tag}_left" if sign else splits[mode].tag,
                                                      exit=True))
                    continue
                if limit in RATES:  # a rate piece ends (leaving tracking: the component takes the command)
                    for piece in _RATE_MOVES[sign]:
                        if piece not in rate_pieces(limit):
                            continue
                        other = sat[:k] + ((limit, piece),) + sat[k + 1:]
                        transitions.append(Transition(
                            source, name_of(mode, memory, other), leave,
                            "input_tracking" if piece == "track" else "input_saturated" if piece in _HELD
                            else "input_rate_limited", exit=True,
                            reset=loop.track_reset(md.flow, ((limit, sign),), memory)))
                    continue
                for other in variants(mode):  # a saturation piece ends: identity jumps
                    if other[k][1] != sign and all(o == s for j, (o, s) in enumerate(zip(other, sat)) if j != k):
                        transitions.append(Transition(source, name_of(mode, memory, other), leave,
                                                      "input_saturated" if other[k][1] else "input_unsaturated",
                                                      exit=True))
    start_key = key(start_mode, tuple(memory0))
    start_sat = _initial_saturation(loop, mode_def(start_mode).flow, limits, start_key, lo0, hi0, nominal) \
        + _initial_rates(loop, mode_def(start_mode).flow, rated, start_key, lo0, hi0, nominal)
    if wheels and start_sat:
        start_sat += _initial_wheels(loop, mode_def(start_mode).flow, start_sat, start_key, lo0, hi0, nominal)
    initial_split = None
    if start_mode in splits and period is None and splits[start_mode].cut is not None:
        sides = _initial_sides(splits[start_mode], known(start_key), lo0, hi0, nominal, limits, loop.parameters.robot(nominal))
        named = {side: name_of(start_mode, start_key, tuple((n, sides.get(side, {}).get(n, s)) for n, s in start_sat)
                               + ((SPLIT, side),)) for side in (0, 1)}
        coordinate, sides_of, cuts = splits[start_mode].cut(known(start_key))
        tag = splits[start_mode].tag
        initial_split = InitialSplit(coordinate, sides_of, cuts, below=named[1], above=named[0],
                                     exits=(f"{tag}_left", tag))
        initial = named[0] if 0 in sides else named[1]
    else:
        if start_mode in splits and period is None:
            start_sat += _initial_split(splits[start_mode], known(start_key), lo0, hi0, nominal)
        initial = name_of(start_mode, start_key, start_sat)
    goal = AT_GOAL if definition.goal_error is not None and any(m == AT_GOAL for m, _ in seen) else None
    names = tuple(["x", "y", "theta"] + [definition.state_names[c] for c in layout.continuous]
                  + (["t"] if layout.timed else []) + [f"{('v', 'omega')[RATES[r][0]]}_applied" for r in rated])
    if period is not None:
        names += ("v_held", "omega_held") + tuple(f"{definition.state_names[c]}_rate_held" for c in layout.continuous)
    system = VerifiableSystem(names, tuple(modes), tuple(transitions), initial, parameters.nominal, goal,
                              period=period, crossing_step=hints.crossing_step,
                              describe=None if ranges is None else functools.partial(_readings_over, ranges),
                              initial_split=initial_split)

    def lift(poses: np.ndarray, values: Mapping[str, float]) -> np.ndarray:
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        out = [poses]
        if layout.continuous:
            p = parameters.controller({**parameters.nominal, **values})
            z = lower(definition.initial_state, numpy_xp)(tuple(poses.T), p)
            z = tuple(z) if isinstance(z, tuple) else (z,)
            out += [np.broadcast_to(np.asarray(z[c], float), (poses.shape[0],))[:, None] for c in layout.continuous]
        if layout.timed:
            out.append(np.zeros((poses.shape[0], 1)))
        out += [np.zeros((poses.shape[0], 1))] * (len(rated) + layout.held)  # at rest (held: set at t = 0)
        return np.concatenate(out, axis=1)

    return ClosedLoop(system, np.array(lo0), np.array(hi0), lift)


def _held_memory(definition: Definition, layout: _Layout, loop: _Loop, region: tuple[np.ndarray, np.ndarray],
                 parameters: _Parameters) -> _Layout:
    """The layout with the memory columns that a reset sets to other values than a few integers
    (read on the workspace, as :func:`definition_system` does) moved to the held components."""
    if not layout.discrete:
        return layout
    nominal = {k: IVal.raw(np.asarray(v), np.asarray(v)) for k, v in parameters.nominal.items()}
    region_box = (IVal.raw(region[0][0:1], region[1][0:1]), IVal.raw(region[0][1:2], region[1][1:2]),
                  IVal.raw(np.array([-math.pi]), np.array([math.pi])))
    w = region_box + tuple(IVal.raw(np.array([-1e6]), np.array([1e6])) for _ in layout.continuous) + \
        ((IVal.raw(np.array([0.0]), np.array([1e6])),) if layout.timed else ())
    held = set()
    for tr in definition.all_transitions:
        if tr.reset is None:
            continue
        out = lower(tr.reset, ixp)(*loop.args(w, tuple(math.nan for _ in layout.discrete), nominal))
        out = tuple(out) if isinstance(out, tuple) else (out,)
        for col in layout.discrete:
            v = out[col] if isinstance(out[col], IVal) else np.asarray(out[col], float)
            lo, hi = (v.lo, v.hi) if isinstance(v, IVal) else (v, v)
            try:
                _integers(lo, hi, "")
            except Unsupported:
                held.add(col)
    if not held:
        return layout
    return dataclasses.replace(layout, discrete=tuple(c for c in layout.discrete if c not in held),
                               continuous=tuple(sorted(layout.continuous + tuple(held))))


def _initial_saturation(loop: _Loop, flow: Any, limits: tuple[str, ...], memory: tuple[float, ...] | None,
                        lo: Sequence[float], hi: Sequence[float],
                        nominal: Mapping[str, Any]) -> tuple[tuple[str, int], ...]:
    """The saturation piece the initial set starts in: each limited input held at ``±u_max`` where
    the law's command surely exceeds it over the box, else free.

    The switches between pieces change one input at a time (a jump from the free piece needs the
    target's invariant, which holds only where every other input is in its target state too), so
    a box whose commands start beyond two limits must start in the piece of both.

    Raises
    ------
    Unsupported
        Two or more inputs whose saturation is undecided over the box.
    """
    if flow is None or not limits:
        return ()
    w = tuple(IVal.raw(np.asarray(float(a)), np.asarray(float(b))) for a, b in zip(lo, hi))
    return tuple(_saturation_signs(loop.command(flow, w, memory, nominal, ixp), limits,
                                   loop.parameters.robot(nominal)).items())


def _saturation_signs(out: Comps, limits: tuple[str, ...], robot: ModelParams) -> dict[str, int]:
    """Each limited input's piece (1, -1 held, 0 free) for the command ``out`` over a box (see
    :func:`_initial_saturation`)."""
    signs, undecided = {}, []
    for name in limits:
        u = out[0] if name == "v_max" else out[1]
        u = u if isinstance(u, IVal) else IVal.raw(np.asarray(float(u)), np.asarray(float(u)))
        lo_u, hi_u, limit = float(np.min(u.lo)), float(np.max(u.hi)), float(getattr(robot, name))
        signs[name] = 1 if lo_u > limit else -1 if hi_u < -limit else 0
        if signs[name] == 0 and not (-limit <= lo_u and hi_u <= limit):
            undecided.append(name)
    if len(undecided) > 1:
        raise Unsupported(f"the initial box straddles the limits {', '.join(undecided)} at once (its start piece "
                          "is not decided input by input): split the box")
    return signs


def _initial_sides(split: Split, memory: tuple[float, ...] | None, lo: Sequence[float], hi: Sequence[float],
                   nominal: Mapping[str, Any], limits: tuple[str, ...], robot: ModelParams) -> dict[int, dict[str, int]]:
    """The sides of a split with a cut that the initial box reaches (0 outside, above the cut; 1
    inside, below it), each with the saturation pieces of the command of its side's chart over
    the box's part on that side (the chart image of the box, its cut coordinate clipped)."""
    coordinate, sides_of, cuts = split.cut(memory)
    params = {k: (float(v.lo), float(v.hi)) for k, v in nominal.items()}
    where, _ = sides_of(np.asarray([lo[:3]], float), np.asarray([hi[:3]], float), params)
    out: dict[int, dict[str, int]] = {}
    for side in (0, 1):
        if where[0] == (-1 if side == 0 else 1):
            continue  # the box is wholly on the other side
        hint = split.charts(memory, side)
        w = [IVal.raw(np.asarray([float(a)]), np.asarray([float(b)])) for a, b in zip(lo, hi)]
        w = list(hint.chart.to_chart(tuple(w), nominal, ixp))
        c = w[coordinate]
        below, above = cuts(c.lo, c.hi, params)
        if where[0] == 0 and below[0] >= c.lo[0] and above[0] <= c.hi[0]:  # its part on this side
            w[coordinate] = IVal.raw(np.maximum(c.lo, above), c.hi) if side == 0 else \
                IVal.raw(c.lo, np.minimum(c.hi, below))
        out[side] = _saturation_signs(tuple(hint.command(tuple(w), nominal, ixp)), limits, robot)
    return out


def _initial_split(split: Split, memory: tuple[float, ...] | None, lo: Sequence[float], hi: Sequence[float],
                   nominal: Mapping[str, Any]) -> Piece:
    """The split piece the initial set starts in: inside where the margin is surely ``>= 0`` over
    the box, outside where it is surely ``<= 0``.

    Raises
    ------
    Unsupported
        The margin's sign is not decided over the box.
    """
    w = tuple(IVal.raw(np.asarray(float(a)), np.asarray(float(b))) for a, b in zip(lo, hi))
    m = split.margin(memory)(w, nominal, ixp)
    m_lo, m_hi = (float(np.min(m.lo)), float(np.max(m.hi))) if isinstance(m, IVal) else (float(m), float(m))
    if m_lo >= 0.0:
        return ((SPLIT, 1),)
    if m_hi <= 0.0:
        return ((SPLIT, 0),)
    raise Unsupported(f"the initial box straddles the switch {split.tag!r} inside the law (margin "
                      f"[{m_lo:g}, {m_hi:g}]): split the box")


def _check_split(split: Split, memory: tuple[float, ...] | None, definition_field: Any, piece_fields: Mapping[int, Any],
                 nominal: Mapping[str, float], n_components: int, mode: str) -> None:
    """Each piece's field (the law with its parameters substituted) must be the definition's where
    its side of the margin holds strictly: at poses sampled about ``split.centre`` at scales from
    1 m down to 1 cm (components after the pose at random), at least 16 on each side; with
    ``split.kept``, the margin's rate along the inside piece's field (a central difference) is 0
    at every sampled pose."""
    from hybridnav.xp import numpy_namespace as nxp

    z = _split_samples(split, memory, n_components)
    n = z[0].shape[0]
    p = dict(nominal)
    m = np.broadcast_to(np.asarray(split.margin(memory)(z, p, nxp), dtype=float), (n,))
    want = _columns(definition_field(z, p, nxp), n)
    for side, fn in piece_fields.items():
        keep = m > 0.0 if side else m < 0.0
        if np.count_nonzero(keep) < 16:
            raise ValueError(f"split hint of mode {mode!r}: fewer than 16 sampled poses on its "
                             f"{'inside' if side else 'outside'} about its centre")
        got = _columns(fn(z, p, nxp), n)
        if not np.allclose(got[:, keep], want[:, keep], rtol=1e-12, atol=1e-12, equal_nan=True):
            raise ValueError(f"split hint of mode {mode!r}: the {'inside' if side else 'outside'} piece's flow "
                             "differs from the definition's there")
        if side and split.kept:
            h = 1e-6
            ahead = split.margin(memory)(tuple(np.asarray(z) + h * got), p, nxp)
            behind = split.margin(memory)(tuple(np.asarray(z) - h * got), p, nxp)
            if not np.all(np.abs(np.asarray(ahead, float) - np.asarray(behind, float)) <= 1e-9 * 2 * h):
                raise ValueError(f"split hint of mode {mode!r}: the inside piece's flow changes the margin "
                                 "(it is declared kept)")


def _check_split_guard(split: Split, memory: tuple[float, ...] | None, guard: Any, inside: Any,
                       nominal: Mapping[str, float], n_components: int, mode: str) -> None:
    """A guard of ``split.guards`` read with the inside parameters (``inside``) must give the
    definition's ``guard`` as its minimum with the split's margin, at the inside poses of
    :func:`_check_split`'s samples."""
    from hybridnav.xp import numpy_namespace as nxp

    z = _split_samples(split, memory, n_components)
    p = dict(nominal)
    m = np.broadcast_to(np.asarray(split.margin(memory)(z, p, nxp), dtype=float), z[0].shape)
    keep = m >= 0.0
    want = np.broadcast_to(np.asarray(guard(z, p, nxp), dtype=float), z[0].shape)[keep]
    got = np.minimum(m, np.broadcast_to(np.asarray(inside(z, p, nxp), dtype=float), z[0].shape))[keep]
    if not np.allclose(got, want, rtol=1e-12, atol=1e-12):
        raise ValueError(f"split hint of mode {mode!r}: a guard read with the inside parameters is not the "
                         "definition's there")


def _split_samples(split: Split, memory: tuple[float, ...] | None, n_components: int) -> Comps:
    """States about ``split.centre`` (4096: distances up to 1 m at scales from 1 m down to 1 cm,
    any heading; components after the pose uniform in [0, 1])."""
    rng = np.random.default_rng(17)
    n = 4096
    cx, cy = split.centre(memory)
    scale = 10.0 ** rng.uniform(-2.0, 0.0, n)
    angle = rng.uniform(-math.pi, math.pi, n)
    return (cx + scale * rng.uniform(0.0, 1.0, n) * np.cos(angle), cy + scale * rng.uniform(0.0, 1.0, n) * np.sin(angle),
            rng.uniform(-math.pi, math.pi, n)) + tuple(rng.uniform(0.0, 1.0, n) for _ in range(n_components - 3))


def _initial_rates(loop: _Loop, flow: Any, rated: tuple[str, ...], memory: tuple[float, ...] | None,
                   lo: Sequence[float], hi: Sequence[float], nominal: Mapping[str, Any]) -> Piece:
    """The rate pieces the initial set starts in: the applied input starts at rest (0), so each
    rate-limited input ramps up where its command over the box is surely positive, down where it
    is surely negative.

    Raises
    ------
    Unsupported
        A command whose sign is not decided over the box.
    """
    if flow is None or not rated:
        return ()
    w = tuple(IVal.raw(np.asarray(float(a)), np.asarray(float(b))) for a, b in zip(lo, hi))
    out = loop.command(flow, w, memory, nominal, ixp)
    pieces = []
    for name in rated:
        u = out[RATES[name][0]]
        u = u if isinstance(u, IVal) else IVal.raw(np.asarray(float(u)), np.asarray(float(u)))
        if float(np.min(u.lo)) > 0.0:
            pieces.append((name, "up"))
        elif float(np.max(u.hi)) < 0.0:
            pieces.append((name, "down"))
        else:
            raise Unsupported(f"rate limit {name}: the command starts at or across 0 over the initial box "
                              f"([{float(np.min(u.lo)):g}, {float(np.max(u.hi)):g}]), where the applied input "
                              "(at rest) may track it at once: split the box")
    return tuple(pieces)


def _initial_wheels(loop: _Loop, flow: Any, saturation: Piece, memory: tuple[float, ...] | None,
                    lo: Sequence[float], hi: Sequence[float], nominal: Mapping[str, Any]) -> Piece:
    """The wheel piece the initial set starts in (after its caps' pieces ``saturation``): the one
    whose invariant holds over the box (free where every wheel is surely within its limit).

    Raises
    ------
    Unsupported
        No wheel piece holds over the whole box.
    """
    w = tuple(IVal.raw(np.asarray(float(a)), np.asarray(float(b))) for a, b in zip(lo, hi))
    v, omega = loop.capped(loop.command(flow, w, memory, nominal, ixp), saturation, nominal, w)
    robot = loop.parameters.robot(nominal)
    # saturated first: at a wheel exactly at its limit both hold with one input, and the free piece
    # may be a location left out there (_wheels_held)
    for piece in (1, -1, 0):
        m = wheel_piece_margin(v, omega, piece, robot, ixp)
        if float(np.min(m.lo if isinstance(m, IVal) else m)) >= 0.0:
            return ((WHEELS, piece),)
    raise Unsupported("the wheel-speed saturation is not decided over the initial box (a wheel at its "
                      "limit for some of its starts only): split the box")


def _wheels_held(robot: ModelParams, v_sign: int, wheel: int) -> bool:
    """Whether a location with the speed held at ``v_sign v_max`` and the wheel piece ``wheel`` is
    left out: with ``v_max = R w_max`` the wheels are free there only at ``omega = 0``, where the
    saturated wheel's piece (``wheel = v_sign``) holds too and gives the same input; a location
    of that edge alone would take every set straddling ``omega = 0`` through crossings."""
    return bool(v_sign != 0 and wheel == 0 and robot.v_max >= robot.wheel_speed_max * robot.wheel_radius)


def _wheel_pieces_apply(robot: ModelParams) -> bool:
    """Whether the wheel-speed saturation can be written as pieces: both inputs capped (``v_max``,
    ``omega_max`` finite) within what the wheels can do alone (``v_max <= R w_max``, ``omega_max <=
    2 R w_max / L``), so that :func:`~hybridnav.robots.wheel_limits`' first clips are the identity
    on every input the caps let through and only its shift of both wheels acts."""
    return bool(math.isfinite(robot.v_max) and math.isfinite(robot.omega_max)
                and robot.v_max <= robot.wheel_speed_max * robot.wheel_radius
                and robot.omega_max <= 2.0 * robot.wheel_speed_max * robot.wheel_radius / robot.track)


def wheel_piece_input(v: Any, omega: Any, piece: int, robot: ModelParams, ns: Any) -> tuple[Any, Any]:
    """The input :func:`~hybridnav.robots.wheel_limits` applies in a wheel piece (within the caps of
    :func:`_wheel_pieces_apply`): free (0), the input itself; a wheel at its limit (1: the faster
    one at ``+w_max``, -1: the slower one at ``-w_max``), both wheels shifted by the same amount,
    so the turn rate is kept and the speed follows from the saturated wheel: ``v = ±(R w_max -
    |omega| L / 2)``. The law's test ``> w_max`` becomes the pieces; the kink of ``|omega|`` at
    ``omega = 0`` stays in the piece's field (first-order steps where a set straddles it)."""
    if piece == 0:
        return v, omega
    return piece * (robot.wheel_speed_max * robot.wheel_radius - ns.abs(omega) * (0.5 * robot.track)), omega


def wheel_piece_margin(v: Any, omega: Any, piece: int, robot: ModelParams, ns: Any) -> Any:
    """Invariant of a wheel piece (``>= 0`` inside) at the input ``(v, omega)`` the caps let
    through: free, both wheels within ``±w_max``; 1, the faster wheel at or beyond ``+w_max``; -1,
    the slower one at or below ``-w_max``."""
    right = (2.0 * v + omega * robot.track) / (2.0 * robot.wheel_radius)
    left = (2.0 * v - omega * robot.track) / (2.0 * robot.wheel_radius)
    w_max = robot.wheel_speed_max
    if piece == 0:
        return ns.minimum(ns.minimum(w_max - right, w_max - left), ns.minimum(right + w_max, left + w_max))
    if piece > 0:
        return ns.maximum(right, left) - w_max
    return -w_max - ns.minimum(right, left)


def _wheels_never_saturate(robot: ModelParams) -> bool:
    """Whether ``|v| <= v_max`` and ``|omega| <= omega_max`` keep both wheels within
    ``wheel_speed_max`` (then :func:`~hybridnav.robots.wheel_limits` changes nothing)."""
    fastest = (robot.v_max + robot.omega_max * robot.track / 2.0) / robot.wheel_radius
    return bool(fastest < robot.wheel_speed_max)


def _targets(tr: Any, memory: tuple[float, ...] | None, memories: list[tuple[float, ...]],
             layout: _Layout) -> list[tuple[float, ...]]:
    """Memory values after ``tr`` from a location with ``memory`` (``None``: any)."""
    if not layout.discrete:
        return [()]
    if tr.reset is not None or memory is None:
        return memories
    return [memory]


def _check_memories(tr: Any, loop: _Loop, memories: Sequence[tuple[float, ...]],
                    region: tuple[np.ndarray, np.ndarray]) -> None:
    """A ``memories`` hint must hold every value the reset of ``tr`` gives where its guard holds
    (at sampled states over the region and within 10 m of its centre, from every listed memory),
    and the reset must keep the integrated states that are not bounded."""
    layout = loop.layout
    rng = np.random.default_rng(13)
    n = 4096
    centre = 0.5 * (region[0] + region[1])
    near = rng.random(n) < 0.5
    w = tuple(np.where(near, rng.uniform(centre[k] - 10.0, centre[k] + 10.0, n),
                       rng.uniform(region[0][k], region[1][k], n)) for k in range(2)) + \
        (rng.uniform(-math.pi, math.pi, n),) + tuple(rng.normal(size=n) for _ in layout.continuous) + \
        ((rng.uniform(0, 20, n),) if layout.timed else ())
    allowed = {tuple(float(v) for v in m) for m in memories}
    for memory in memories:
        x, z, _ = layout.split(w, memory)
        args = loop.args(w, memory, loop.parameters.nominal)
        holds = np.broadcast_to(np.asarray(lower(tr.margin, numpy_xp)(*args), dtype=float) >= 0.0, (n,))
        out = lower(tr.reset, numpy_xp)(*args)
        out = tuple(out) if isinstance(out, tuple) else (out,)
        given = np.stack([np.broadcast_to(np.asarray(out[c], dtype=float), (n,)) for c in layout.discrete], axis=1)
        missing = {tuple(row) for row in given[holds].tolist()} - allowed
        if missing:
            raise ValueError(f"hints.memories: the reset of {tr.reason!r} gives {sorted(missing)[0]}, "
                             "which is not listed")
        for col in layout.continuous:
            if col not in layout.bounded and not np.array_equal(np.broadcast_to(np.asarray(out[col], float), (n,)),
                                                                np.asarray(z[col], float)):
                raise Unsupported(f"transition {tr.reason!r} resets the integrated controller state "
                                  f"{loop.definition.state_names[col]!r}")


def _reads_memory(definition: Definition, mode: str, loop: _Loop, memories: list[tuple[float, ...]],
                  region: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether the flow, the outgoing margins or the resets of ``mode`` change with the memory
    (at sampled states)."""
    if len(memories) <= 1:
        return False  # one value: the location needs no name for it
    md = next(m for m in definition.all_modes if m.name == mode)
    laws = [md.flow] if md.flow is not None else []
    for tr in definition.all_transitions:
        if tr.leaves(mode):
            laws.append(tr.margin)
            if tr.reset is not None:
                laws.append(tr.reset)
    if not laws:
        return False
    rng = np.random.default_rng(11)
    n = 64
    w = tuple(rng.uniform(region[0][k], region[1][k], n) for k in range(2)) + \
        (rng.uniform(-math.pi, math.pi, n),) + tuple(rng.normal(size=n) for _ in loop.layout.continuous) + \
        ((rng.uniform(0, 20, n),) if loop.layout.timed else ())
    p = loop.parameters.nominal
    reference = None
    for memory in memories:
        values = []
        for fn in laws:
            out = fn(*loop.args(w, memory, p))
            for part in (out if isinstance(out, tuple) else (out,)):
                values.append(np.broadcast_to(np.asarray(part, dtype=float), (n,)))
        if reference is None:
            reference = values
        elif any(not np.array_equal(a, b, equal_nan=True) for a, b in zip(reference, values)):
            return True
    return False


def _columns(parts: Sequence[Any], n: int) -> np.ndarray:
    return np.stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in parts])


def _check_namespace(hinted: Any, field_: Any, n: int, nominal: Mapping[str, float],
                     region: tuple[np.ndarray, np.ndarray], mode: str) -> None:
    """A flow lowered to a hint's namespace must agree with its interval lowering at sampled
    states (point intervals)."""
    rng = np.random.default_rng(5)
    m = 32
    w = [rng.uniform(region[0][k], region[1][k], m) for k in range(2)] + [rng.uniform(-math.pi, math.pi, m)] + \
        [rng.normal(size=m) for _ in range(n - 3)]
    comps = tuple(IVal.raw(c, c) for c in w)
    p = {k: IVal.raw(np.asarray(v), np.asarray(v)) for k, v in nominal.items()}
    for a, b in zip(hinted(comps, p, ixp), field_(comps, p, ixp)):
        a, b = (c if isinstance(c, IVal) else IVal.raw(np.asarray(c, float), np.asarray(c, float)) for c in (a, b))
        scale = 1e-9 * (1.0 + np.abs(b.mid))
        if not np.all((np.abs(a.lo - b.lo) <= scale) & (np.abs(a.hi - b.hi) <= scale)):
            raise ValueError(f"flow namespace hint of mode {mode!r}: its flow differs from the definition's")
def _check_margin(fn: Any, definition_margin: Any, nominal: Mapping[str, float],
                  region: tuple[np.ndarray, np.ndarray], reason: str, n_components: int) -> None:
    """A margin hint must equal the definition's margin (at sampled states)."""
    from hybridnav.xp import numpy_namespace as nxp

    rng = np.random.default_rng(5)
    n = 256
    centre = 0.5 * (region[0] + region[1])
    z = tuple(centre[k] + rng.uniform(-10, 10, n) for k in range(2)) + (rng.uniform(-math.pi, math.pi, n),) + \
        tuple(rng.uniform(0.0, 1.0, n) for _ in range(n_components - 3))
    p = dict(nominal)
    got = np.broadcast_to(np.asarray(fn(z, p, nxp), dtype=float), (n,))
    want = np.broadcast_to(np.asarray(definition_margin(z, p, nxp), dtype=float), (n,))
    same = (got == want) | (np.abs(got - want) <= 1e-9 * (1.0 + np.abs(want)))
    if not np.all(same):
        raise ValueError(f"margin hint of {reason!r}: it differs from the definition's margin")


def _check_chart(chart: Chart, chart_field: Any, output_field: Any, nominal: Mapping[str, float],
                 region: tuple[np.ndarray, np.ndarray], mode: str, n_components: int = 3,
                 where: Callable[..., Any] | None = None) -> None:
    """A chart's field must be the push-forward of the definition's flow (checked at sampled
    states by central differences along the flow; components after the pose at random);
    ``where(z, p, xp)``: only at states where it is positive (at least 16 of 256)."""
    from hybridnav.xp import numpy_namespace as nxp

    rng = np.random.default_rng(3)
    n = 32 if where is None else 256
    centre = 0.5 * (region[0] + region[1])
    z = np.stack([centre[0] + rng.uniform(-3, 3, n), centre[1] + rng.uniform(-3, 3, n),
                  rng.uniform(-math.pi, math.pi, n)] + [rng.uniform(0.0, 1.0, n) for _ in range(n_components - 3)])
    p = dict(nominal)
    if where is not None:
        z = z[:, np.broadcast_to(np.asarray(where(tuple(z), p, nxp), float), (n,)) > 0.0]
        if z.shape[1] < 16:
            raise ValueError(f"chart hint of mode {mode!r}: fewer than 16 sampled states on its side")
        n = z.shape[1]
    f = _columns(output_field(tuple(z), p, nxp), n)
    h = 1e-6
    ahead = np.array(chart.to_chart(tuple(z + h * f), p, nxp), dtype=float)
    behind = np.array(chart.to_chart(tuple(z - h * f), p, nxp), dtype=float)
    w = np.array(chart.to_chart(tuple(z), p, nxp), dtype=float)
    step = ahead - behind
    step = np.where(np.abs(step) > math.pi, np.mod(step + math.pi, 2 * math.pi) - math.pi, step)  # angles
    expected = step / (2 * h)
    got = _columns(chart_field(tuple(w), p, nxp), n)
    ok = np.isfinite(expected) & np.isfinite(got)
    scale = 1.0 + np.abs(expected)
    if not np.all(np.abs(got - expected)[ok] <= 1e-4 * scale[ok]):
        raise ValueError(f"chart hint of mode {mode!r}: its field is not the push-forward of the "
                         "definition's flow")
