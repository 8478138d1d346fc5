"""The closed-loop hybrid automaton of a scenario's robot, from the controller's definition.

Every flow, guard, reset and initial value is the controller's own law (and the robot model's
laws) lowered to expressions (:mod:`hybridnav.laws.symbolic`), so the exported automaton is the
system the simulator runs:

- **variables**: the robot state (``x, y, theta`` and, for ``dynamic_unicycle``, ``v, omega``),
  the controller state (continuous where some mode integrates it, else discrete memory that only
  resets change), the time ``t`` for laws that read it, and each uncertain gain of
  ``verify.parameters`` (a discrete variable, constant along every run);
- **locations**: the definition's modes (with ``at_goal`` where the controller stops at a goal);
  each flow is the mode's commanded input passed through the model's input limits (saturation of
  ``v_max`` / ``omega_max``, the wheel-speed saturation of ``diff_drive``, the inner velocity loop
  and force limits of ``dynamic_unicycle``) into the model's derivative;
- **edges**: one per transition and source mode. The simulator takes a transition as soon as its
  guard margin is ``>= 0``, the first in priority order: the edge's guard is its margin ``>= 0``
  and every earlier transition's margin ``< 0``; the location's invariant is ``margin <= 0`` for
  each transition leaving it (the jump is urgent). Resets assign the controller state;
- **initial set**: the start pose within ``verify.initial_box`` (the start exactly without one),
  the controller state as the definition's initial-state law of it, ``t = 0``, gains in their
  intervals;
- **unsafe set**: per obstacle, the poses whose body disc meets it: circles exactly
  (``(x - cx)^2 + (y - cy)^2 <= (r + R)^2``); polygons and segments by their convex hull grown
  by the body radius ``R`` (the half-planes of its edges moved out by ``R``: a superset of the
  colliding poses, as linear constraints); the arena walls as ``x <= xmin + R`` and the like.

What is not a continuous-time hybrid automaton is refused with a :class:`ScenarioError` naming it:
controller types not declared as definitions, perceptions other than the time (range rings, a
waypoint path's projection), a sampled controller (``controller.period``) and per-step rate limits
(``accel_max``, ``alpha_max``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybridnav.errors import ScenarioError
from hybridnav.laws import TIME, lower
from hybridnav.laws.symbolic import Expr, apply, const, is_const, symbolic_xp, var

__all__ = ["Variable", "Location", "Edge", "UnsafeRegion", "ClosedLoopAutomaton", "closed_loop_automaton",
           "scenario_automata"]

TIME_VARIABLE = "t"


@dataclass(frozen=True)
class Variable:
    """A variable of the automaton.

    Attributes
    ----------
    name : str
    kind : str
        ``"continuous"`` (evolves by its flow) or ``"discrete"`` (constant between jumps).
    role : str
        ``"robot"``, ``"controller"``, ``"time"`` or ``"parameter"``.
    """

    name: str
    kind: str
    role: str


@dataclass(frozen=True)
class Location:
    """A mode: ``flow`` maps each continuous variable to its derivative; ``invariant`` is a
    boolean expression that holds while the automaton stays."""

    name: str
    flow: dict[str, Expr]
    invariant: Expr


@dataclass(frozen=True)
class Edge:
    """A jump ``source -> target`` labelled ``reason`` (the transition's ``events.csv`` reason);
    ``assignments`` maps the variables it changes to their new values (expressions of the values
    before the jump)."""

    source: str
    target: str
    reason: str
    guard: Expr
    assignments: dict[str, Expr]


@dataclass(frozen=True)
class UnsafeRegion:
    """Poses where the robot's body meets obstacle ``obstacle``: the conjunction of
    ``constraints`` (boolean expressions); ``exact`` is False where it is a superset."""

    obstacle: str
    constraints: tuple[Expr, ...]
    exact: bool


@dataclass(frozen=True)
class ClosedLoopAutomaton:
    """The closed loop of one robot as a hybrid automaton (see the module notes).

    Attributes
    ----------
    name : str
        ``<scenario>_<robot>``, usable as an identifier.
    robot, controller_type, model : str
    variables : tuple of Variable
    locations : tuple of Location
    edges : tuple of Edge
    initial_location : str
    initial_bounds : dict of str to (float, float)
        Intervals of the robot state and of the uncertain parameters at ``t = 0``.
    initial_values : dict of str to Expr
        The controller state (and ``t``) at ``t = 0``, as expressions of the initial pose.
    unsafe : tuple of UnsafeRegion
    horizon : float
        ``verify.horizon`` (s).
    notes : tuple of str
        What the export approximates or leaves out.
    """

    name: str
    robot: str
    controller_type: str
    model: str
    variables: tuple[Variable, ...]
    locations: tuple[Location, ...]
    edges: tuple[Edge, ...]
    initial_location: str
    initial_bounds: dict[str, tuple[float, float]]
    initial_values: dict[str, Expr]
    unsafe: tuple[UnsafeRegion, ...]
    horizon: float
    notes: tuple[str, ...] = field(default=())

    def variable(self, name: str) -> Variable:
        return next(v for v in self.variables if v.name == name)

    @property
    def continuous(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables if v.kind == "continuous")


def _identifier(text: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in text)
    return out if out and not out[0].isdigit() else f"_{out}"


def _tuple(values: Any) -> tuple[Any, ...]:
    return values if isinstance(values, tuple) else (values,)


def _refuse(message: str, scenario: Any, index: int, sub: str = "") -> ScenarioError:
    path = f"robots[{index}]" + (f".{sub}" if sub else "")
    return ScenarioError(f"--export: {message}", path=path, file=scenario.source)


def _parameters(scenario: Any, index: int, robot: Any, config: Any, params: Any) -> tuple[Any, dict[str, tuple[float, float]]]:
    """``params`` with each uncertain gain of ``verify.parameters`` replaced by a variable."""
    vspec = scenario.spec.verify
    intervals = dict(vspec.parameters.get(robot.name, {})) if vspec is not None else {}
    if not intervals:
        return params, {}
    gains = getattr(config, "gains", None)
    fields = getattr(params, "_fields", ())
    replaced = {}
    for name, (lo, hi) in intervals.items():
        gain = getattr(gains, name, None)
        if name not in fields or gain is None or getattr(params, name) != float(gain):
            raise ScenarioError(f"--export: the gain {name!r} does not enter the {config.type} laws as a "
                                f"parameter of its own (parameters the laws read: {', '.join(fields)})",
                                path=f"verify.parameters.{robot.name}.{name}", file=scenario.source)
        replaced[name] = var(name)
    return params._replace(**replaced), {name: (float(lo), float(hi)) for name, (lo, hi) in intervals.items()}


def _model_laws(model: Any, scenario: Any, index: int) -> tuple[Any, Any, Any | None, Any]:
    """The model's lowered laws and its parameters with the rate limits checked off."""
    m = model.params
    finite_rates = [name for name in ("accel_max", "alpha_max") if math.isfinite(getattr(m, name))]
    if finite_rates and model.input_kind == "velocity":
        raise _refuse(f"the rate limits {finite_rates} act per step against the previous input; the "
                      "continuous-time automaton does not model them", scenario, index, "limits")
    command = lower(model.command_law, symbolic_xp) if model.command_law is not None else None
    return lower(model.limit_law, symbolic_xp), lower(model.derivative_law, symbolic_xp), command, m


def _unsafe_regions(world: Any, radius: float) -> tuple[UnsafeRegion, ...]:
    from hybridnav.geometry import Circle, Polygon

    x, y = var("x"), var("y")
    out = []
    for shape, ident in zip(world.shapes, world.obstacle_ids):
        if isinstance(shape, Circle):
            cx, cy = (float(v) for v in shape.center)
            reach = float(shape.radius) + radius
            out.append(UnsafeRegion(ident, ((x - cx) ** 2.0 + (y - cy) ** 2.0 <= reach * reach,), True))
            continue
        points = np.asarray(shape.points if isinstance(shape, Polygon) else [shape.a, shape.b], dtype=float)
        out.append(UnsafeRegion(ident, tuple(n[0] * x + n[1] * y <= offset + radius
                                             for n, offset in _hull_half_planes(points)), False))
    if world.bounds_rectangle is not None:
        (x0, y0), (x1, y1) = world.bounds_rectangle
        walls = (x <= float(x0) + radius, x >= float(x1) - radius, y <= float(y0) + radius, y >= float(y1) - radius)
        out.extend(UnsafeRegion(f"bounds_{side}", (c,), True) for side, c in zip(("xmin", "xmax", "ymin", "ymax"), walls))
    return tuple(out)


def _hull_half_planes(points: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """``(n, c)`` with ``n . p <= c`` exactly on the convex hull of ``points (k, 2)`` (unit
    outward normals); a segment's hull is its two sides and two end caps."""
    pts = sorted(map(tuple, np.unique(points, axis=0)))

    def cross(o: Any, a: Any, b: Any) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower_chain: list[Any] = []
    upper_chain: list[Any] = []
    for chain, seq in ((lower_chain, pts), (upper_chain, reversed(pts))):
        for p in seq:
            while len(chain) >= 2 and cross(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
    hull = np.array(lower_chain[:-1] + upper_chain[:-1])  # counter-clockwise
    planes = []
    if len(hull) == 2:  # a segment: both sides and both ends
        a, b = hull
        u = (b - a) / np.linalg.norm(b - a)
        n = np.array([u[1], -u[0]])
        for normal, point in ((n, a), (-n, a), (u, b), (-u, a)):
            planes.append((normal, float(normal @ point)))
        return planes
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)
        planes.append((normal, float(normal @ a)))
    return planes


def closed_loop_automaton(scenario: Any, index: int) -> ClosedLoopAutomaton:
    """The closed-loop automaton of robots entry ``index`` of a loaded scenario.

    Parameters
    ----------
    scenario : hybridnav.scenario.Scenario
    index : int
        Position in ``robots``.

    Returns
    -------
    ClosedLoopAutomaton

    Raises
    ------
    ScenarioError
        What the entry uses that the export cannot write (see the module notes).
    """
    from hybridnav.hybrid import DefinedController
    from hybridnav.scenario import build_groups, build_world

    spec = scenario.spec
    robot, config = spec.robots[index], scenario.controllers[index]
    world = build_world(spec.world)
    group = build_groups(scenario, world)[index]
    controller, model = group.controller, group.model
    if not isinstance(controller, DefinedController):
        raise _refuse(f"controller type {config.type!r} is not declared as a definition yet (exported: the "
                      "types whose laws are written once as definitions)", scenario, index, "controller.type")
    definition = controller.definition
    other = [s.name for s in definition.perception if s != TIME]
    if other:
        raise _refuse(f"{config.type} reads the perception {other} computed "
                      "numerically, not by a law (e.g. a waypoint path's projection)", scenario, index, "controller")
    if controller.period is not None:
        raise _refuse("a sampled controller (controller.period) is not a continuous-time flow", scenario, index,
                      "controller.period")
    limit_law, derivative_law, command_law, m = _model_laws(model, scenario, index)
    params, parameter_bounds = _parameters(scenario, index, robot, config, controller.params)

    x_names = tuple(model.state_names)
    z_names = tuple(definition.state_names)
    reads_time = TIME in definition.perception
    x = tuple(var(n) for n in x_names)
    z = tuple(var(n) for n in z_names)
    y = definition.perceived({TIME.name: var(TIME_VARIABLE)}) if reads_time else None
    clash = set(x_names) & set(z_names) | (set(x_names) | set(z_names)) & (set(parameter_bounds) | {TIME_VARIABLE})
    if clash:
        raise _refuse(f"variable names {sorted(clash)} are used twice", scenario, index)

    flows: dict[str, dict[str, Expr]] = {}
    for mode in definition.all_modes:
        if mode.flow is None:
            v_cmd, w_cmd, z_dot = const(0.0), const(0.0), [const(0.0)] * len(z)
        else:
            out = _tuple(lower(mode.flow, symbolic_xp)(x, z, y, params))
            v_cmd, w_cmd, z_dot = out[0], out[1], list(out[2:])
        if command_law is not None:
            v_cmd, w_cmd = command_law(x, v_cmd, w_cmd, m)
        u0, u1 = limit_law(v_cmd, w_cmd, 0.0, 0.0, 1.0, m)  # no rate limits (checked above)
        derivative = _tuple(derivative_law(x, u0, u1, m))
        flow = {name: apply("add", d, 0.0) for name, d in zip(x_names, derivative)}
        flow.update({name: apply("add", d, 0.0) for name, d in zip(z_names, z_dot)})
        if reads_time:
            flow[TIME_VARIABLE] = const(1.0)
        flows[mode.name] = flow
    integrated = {n for n in z_names if any(not (is_const(f[n]) and f[n].value == 0.0) for f in flows.values())}
    variables = [Variable(n, "continuous", "robot") for n in x_names]
    variables += [Variable(n, "continuous" if n in integrated else "discrete", "controller") for n in z_names]
    if reads_time:
        variables.append(Variable(TIME_VARIABLE, "continuous", "time"))
    variables += [Variable(n, "discrete", "parameter") for n in parameter_bounds]
    continuous = {v.name for v in variables if v.kind == "continuous"}

    margins = {id(tr): lower(tr.margin, symbolic_xp)(x, z, y, params) for tr in definition.all_transitions}
    edges: list[Edge] = []
    invariants: dict[str, Expr] = {}
    for mode in definition.all_modes:
        leaving = [tr for tr in definition.all_transitions if tr.leaves(mode.name)]
        invariant: Expr = const(True)
        earlier: Expr = const(True)
        for tr in leaving:
            margin = margins[id(tr)]
            invariant = invariant & (margin <= 0.0)
            assignments: dict[str, Expr] = {}
            if tr.reset is not None:
                for name, old, new in zip(z_names, z, _tuple(lower(tr.reset, symbolic_xp)(x, z, y, params))):
                    new = apply("add", new, 0.0)
                    if new is not old:
                        assignments[name] = new
            edges.append(Edge(mode.name, tr.target, tr.reason, earlier & (margin >= 0.0), assignments))
            earlier = earlier & (margin < 0.0)
        invariants[mode.name] = invariant
    locations = tuple(Location(mode.name, {k: v for k, v in flows[mode.name].items() if k in continuous},
                               invariants[mode.name]) for mode in definition.all_modes)

    vspec = spec.verify
    half = vspec.initial_box.get(robot.name) if vspec is not None else None
    widths = [half.x, half.y, half.theta] if half is not None else [0.0, 0.0, 0.0]
    start = [float(s) for s in robot.start]
    bounds = {name: (start[k] - widths[k], start[k] + widths[k]) for k, name in enumerate(x_names[:3])}
    bounds.update({name: (0.0, 0.0) for name in x_names[3:]})  # the dynamic model starts at rest
    bounds.update(parameter_bounds)
    initial_values: dict[str, Expr] = {}
    if z_names:
        init = (_tuple(lower(definition.initial_state, symbolic_xp)(x, params))
                if definition.initial_state is not None else (0.0,) * len(z_names))
        initial_values = {name: apply("add", value, 0.0) for name, value in zip(z_names, init)}
    if reads_time:
        initial_values[TIME_VARIABLE] = const(0.0)

    notes = ["urgent jumps: each location's invariant is margin <= 0 for the transitions leaving it",
             "the Lyapunov functions and the events' detail fields are not part of the automaton"]
    unsafe = _unsafe_regions(world, float(model.radius))
    if not all(r.exact for r in unsafe):
        notes.append("polygons and segments: unsafe set is their convex hull grown by the body radius (a superset)")
    if len(spec.robots) > 1 or robot.count > 1:
        notes.append("one robot's closed loop: the other robots are not modelled")
    return ClosedLoopAutomaton(
        name=_identifier(f"{spec.name}_{robot.name}"), robot=robot.name, controller_type=config.type,
        model=robot.model, variables=tuple(variables), locations=locations, edges=tuple(edges),
        initial_location=definition.all_modes[0].name, initial_bounds=bounds, initial_values=initial_values,
        unsafe=unsafe, horizon=float(vspec.horizon) if vspec is not None else 5.0, notes=tuple(notes))


def scenario_automata(scenario: Any) -> list[ClosedLoopAutomaton]:
    """The automaton of every robots entry of a loaded scenario, in file order."""
    return [closed_loop_automaton(scenario, i) for i in range(len(scenario.spec.robots))]
