"""A :class:`Controller` made from a :class:`~hybridnav.laws.Definition`: its NumPy lowering.

This is the batched reference evaluation of a definition: each mode's flow, Lyapunov function
and key, and each transition's guard margin, reset and detail fields are the definition's laws
evaluated on the columns of the context's arrays. The compiled and scalar lowerings are generated
from the same definition (:mod:`hybridnav.laws._closed_loop`) and checked against this one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hybridnav.hybrid._automaton import Context, Controller, HybridAutomaton, Mode, Transition
from hybridnav.laws import LEADER, RANGE_RING, TIME, Definition, ModeDef, TransitionDef

__all__ = ["DefinedController", "columns"]


def columns(values: Any, n: int) -> np.ndarray:
    """A law's tuple result (floats or arrays of shape ``(n,)``) as an array ``(n, k)``."""
    if not isinstance(values, tuple):
        values = (values,)
    if not values:
        return np.zeros((n, 0))
    return np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in values], axis=1)


def _time(ctx: Context, ctrl: DefinedController) -> float:
    return ctx.t


def _range_ring(ctx: Context, ctrl: DefinedController) -> np.ndarray:
    return ctx.ranges[ctrl.sensors[0]].T  # (K, n): y.ranges[k] is a column, like x[k]


def _leader(ctx: Context, ctrl: DefinedController) -> np.ndarray:
    """(7, n): the leader's pose and speeds at the step start, then the speeds' finite differences."""
    return np.concatenate([ctx.peers["leader_state"].T, ctx.peers["leader_accel"].T])


#: How the NumPy reference perceives the built-in stages: ``stage(ctx, controller) -> value``.
STAGES = {TIME.name: _time, RANGE_RING.name: _range_ring, LEADER.name: _leader}


class DefinedController(Controller):
    """The controller of a definition with parameters ``params``.

    Parameters
    ----------
    definition : Definition
    params : NamedTuple
        Floats the laws read as ``p``.
    config : object
        The validated configuration (``period``, ``goal_radius`` are read from it).
    perceive : dict, optional
        ``{stage name: perceive(ctx) -> value}`` for the definition's stages other than the
        built-in ones (:data:`STAGES`: ``TIME`` is ``ctx.t``; ``RANGE_RING`` the readings of the
        ring ``sensors[0]``, ``(K, n)``; ``LEADER`` the leader's state, ``(7, n)``, for a
        controller whose ``leader`` is set). ``y`` is the definition's perception tuple of them.
    labels : tuple of str
        Names of the indices the laws use (e.g. obstacle ids), for Lyapunov keys and details.
    sensors : tuple of str
        The range sensors the engine measures for the controller (``RANGE_RING`` reads the first).
    leader : str, optional
        The robot whose state the engine passes (``LEADER``).
    """

    def __init__(self, definition: Definition, params: Any, config: Any, perceive: dict[str, Any] | None = None,
                 labels: tuple[str, ...] = (), sensors: tuple[str, ...] = (), leader: str | None = None):
        self.definition = definition
        self.params = params
        self.labels = tuple(labels)
        self.config = config
        self.type = definition.type
        self.period = getattr(config, "period", None)
        self.goal_radius = getattr(config, "goal_radius", None) if definition.goal_error is not None else None
        self.state_names = definition.state_names
        self.output_kind = definition.output_kind
        self.sensors = tuple(sensors)
        self.leader = leader
        given = dict(perceive or {})
        self._stages: tuple[tuple[str, Any], ...] = ()
        stages = []
        for stage in definition.perception:
            if stage.derive is not None:  # evaluated from the others (Definition.perceived)
                continue
            fn = given.pop(stage.name, None)
            if fn is None:
                builtin = STAGES.get(stage.name)
                if builtin is None:
                    raise ValueError(f"{definition.type}: no way to perceive stage {stage.name!r}")
                fn = (lambda ctx, _b=builtin: _b(ctx, self))
            stages.append((stage.name, fn))
        if given:
            raise ValueError(f"{definition.type}: perceive names undeclared stages {sorted(given)}")
        if RANGE_RING in definition.perception and not self.sensors:
            raise ValueError(f"{definition.type}: the range-ring stage needs a sensor")
        if LEADER in definition.perception and leader is None:
            raise ValueError(f"{definition.type}: the leader stage needs a leader")
        self._stages = tuple(stages)
        modes = tuple(self._mode(m) for m in definition.all_modes)
        transitions = tuple(self._transition(t) for t in definition.all_transitions)
        self.automaton = HybridAutomaton(modes, transitions)

    # ------------------------------------------------------------------ law evaluation
    def perceive(self, ctx: Context) -> Any:
        """The laws' ``y`` for the robots of ``ctx`` (``None`` without stages), once per context
        (derived stages included; a jump's new controller state comes in a new context)."""
        if self.definition.perception_type is None:
            return None
        y = ctx.memo.get("perception")
        if y is None:
            y = ctx.memo["perception"] = self.definition.perceived(
                {name: fn(ctx) for name, fn in self._stages}, ctx.x.T, self.params, ctx.z.T)
        return y

    def _args(self, ctx: Context) -> tuple[Any, Any, Any, Any]:
        return ctx.x.T, ctx.z.T, self.perceive(ctx), self.params

    def evaluate(self, fn: Any, ctx: Context) -> np.ndarray:
        """A law on the context's robots, as an array ``(n, k)``."""
        return columns(fn(*self._args(ctx)), ctx.n)

    def _mode(self, mode: ModeDef) -> Mode:
        flow = None
        nz = self.definition.nz
        if mode.flow is not None:
            def flow(ctx: Context, fn: Any = mode.flow) -> tuple[np.ndarray, np.ndarray | None]:
                out = self.evaluate(fn, ctx)
                return out[:, :2], (out[:, 2:2 + nz] if nz else None)
        lyapunov = None
        if mode.lyapunov is not None:
            def lyapunov(ctx: Context, fn: Any = mode.lyapunov) -> np.ndarray:
                return self.evaluate(fn, ctx)[:, 0]
        key = None
        if mode.lyapunov_key is not None:
            def key(ctx: Context, fn: Any = mode.lyapunov_key) -> list[str]:
                label = self.definition.key_label or (lambda k, labels: "")
                return [label(k, self.labels) for k in self.evaluate(fn, ctx)[:, 0].tolist()]
        return Mode(mode.name, flow, lyapunov=lyapunov, lyapunov_key=key)

    def _transition(self, tr: TransitionDef) -> Transition:
        def guard(ctx: Context) -> np.ndarray:
            return self.evaluate(tr.margin, ctx)[:, 0] >= 0.0

        reset = None
        if tr.reset is not None:
            def reset(ctx: Context) -> np.ndarray:
                return self.evaluate(tr.reset, ctx)
        detail = None
        if tr.detail:
            def detail(ctx: Context) -> list[str]:
                fields = {name: self.evaluate(fn, ctx)[:, 0].tolist() for name, fn in tr.detail}
                return [tr.format_detail({k: v[i] for k, v in fields.items()}, self.labels) for i in range(ctx.n)]
        return Transition(tr.source, tr.target, guard, tr.reason, reset=reset, detail=detail)

    # ------------------------------------------------------------------ Controller hooks
    def initial_state(self, x0: np.ndarray, ctx: Context) -> np.ndarray:
        if self.definition.initial_state is None:
            return np.zeros((x0.shape[0], self.nz))
        return columns(self.definition.initial_state(x0.T, self.params), x0.shape[0])

    def goal_error(self, ctx: Context) -> np.ndarray | None:
        if self.definition.goal_error is None:
            return None
        return self.evaluate(self.definition.goal_error, ctx)[:, 0]
