"""An architecture as data: modes and transitions whose parts are laws.

Every part is a law (see :func:`hybridnav.laws.law`) of ``(x, z, y, p)``:

- ``x``: the robot state, indexable ``x[0] .. x[nx-1]`` (pose first);
- ``z``: the controller state, ``z[0] .. z[nz-1]`` (integrated states and discrete memory);
- ``y``: the perception: ``None`` for controllers that sense nothing, else a named tuple with one
  field per declared :class:`Stage` (``y.t``: the time of the evaluation, :data:`TIME`;
  ``y.ranges``: the readings of a range ring, :data:`RANGE_RING`; ``y.leader``: the leader's
  state, :data:`LEADER`);
- ``p``: the controller's parameters (a named tuple of floats).

On NumPy each of ``x[k]``, ``z[k]`` is an array of shape ``(n,)`` over robots; lowered to scalars
each is a float. A law returns floats (or arrays), or a tuple of them. A stage's field follows the
same rule: ``y.t`` is a float; ``y.ranges`` is ``(K, n)`` on NumPy (``y.ranges[k]`` is a column
like ``x[k]``) and ``(K,)`` lowered to scalars, so per-ray work is a ``for k in range(K)`` loop.
"""

from __future__ import annotations

import string
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

__all__ = ["ModeDef", "TransitionDef", "Definition", "Stage", "AT_GOAL", "TIME", "RANGE_RING", "LEADER"]

AT_GOAL = "at_goal"


@dataclass(frozen=True)
class Stage:
    """A perception stage: what one field of the laws' ``y`` holds.

    Attributes
    ----------
    name : str
        Identifier of the stage (how lowerings and engines recognise it).
    field : str
        The attribute of ``y`` the laws read.
    derive : law or None
        A *derived* stage (e.g. a summary of the readings that several laws read):
        ``derive(x, z, y, p) -> value`` (a number, a tuple of them, or an ``xp.buffer`` of them)
        from the state and the stages declared before it (``y`` holds those: the measured ones
        and the derived ones before; ``None`` if there are none), evaluated once per
        evaluation point by every lowering. ``None``: a measured stage (the engine or the
        generated loop supplies its value).
    reads_state : bool
        Whether ``derive`` reads the controller state ``z`` (else it is given ``None``): such a
        stage is evaluated again after every jump (a reset changes ``z`` at the same point),
        with the derived stages after it.
    """

    name: str
    field: str
    derive: Callable[..., Any] | None = None
    reads_state: bool = False


#: The time (s) at which a law is evaluated (the integrator's stage time inside a step): ``y.t``.
TIME = Stage("time", "t")
#: The readings (m) of the controller's range ring, ray by ray, at the evaluated state:
#: ``y.ranges``, ``(K, n)`` on NumPy, ``(K,)`` lowered to scalars.
RANGE_RING = Stage("range_ring", "ranges")
#: The state of the robot's leader (formations), as the engine estimates it at the step start:
#: ``y.leader`` = ``x, y, theta, v, omega, v_dot, omega_dot`` (the speeds' finite differences over
#: the last step), ``(7, n)`` on NumPy, ``(7,)`` lowered to scalars.
LEADER = Stage("leader", "leader")

Law = Callable[..., Any]


@dataclass(frozen=True)
class ModeDef:
    """A mode.

    Attributes
    ----------
    name : str
    flow : law or None
        ``flow(x, z, y, p) -> (v, omega, zdot_0, ..., zdot_{nz-1})``: the commanded input and the
        controller-state derivative (omit the zdots when ``nz == 0``). ``None`` stops the robot.
    lyapunov : law or None
        ``lyapunov(x, z, y, p) -> V``: the mode's Lyapunov function.
    lyapunov_key : law or None
        ``lyapunov_key(x, z, y, p) -> k`` (a number): which of the mode's Lyapunov functions a
        switch-in starts (e.g. the obstacle avoided); labelled by ``Definition.key_label``.
    """

    name: str
    flow: Law | None
    lyapunov: Law | None = None
    lyapunov_key: Law | None = None


@dataclass(frozen=True)
class TransitionDef:
    """A guarded jump ``source -> target``.

    Attributes
    ----------
    source : tuple of str
        Modes it leaves (``("*",)``: every mode but the target).
    target : str
    margin : law
        ``margin(x, z, y, p) -> m``: the guard holds where ``m >= 0`` (signed, so it can also be
        bounded by the verifier).
    reason : str
        Stable identifier logged in ``events.csv``.
    reset : law or None
        ``reset(x, z, y, p) -> (z_0, ..., z_{nz-1})``, evaluated before the jump; identity when
        ``None``.
    detail : tuple of (str, law)
        Numeric fields logged with the event, each ``law(x, z, y, p) -> number`` (before the jump).
    detail_format : str or callable
        How the fields read in ``events.csv``: a ``str.format`` template over the field names, or
        ``detail_format(values, labels) -> str`` (``labels``: the controller's names of indices,
        e.g. obstacle ids).
    """

    source: tuple[str, ...]
    target: str
    margin: Law
    reason: str
    reset: Law | None = None
    detail: tuple[tuple[str, Law], ...] = ()
    detail_format: str | Callable[[dict[str, float], tuple[str, ...]], str] = ""

    def leaves(self, mode: str) -> bool:
        return mode != self.target and ("*" in self.source or mode in self.source)

    def format_detail(self, values: dict[str, float], labels: tuple[str, ...] = ()) -> str:
        if callable(self.detail_format):
            return self.detail_format(values, labels)
        return self.detail_format.format(**values) if self.detail_format else ""

    def format_details(self, rows: list[list[float]], labels: tuple[str, ...] = ()) -> list[str]:
        """:meth:`format_detail` of many events: ``rows`` holds each one's fields in ``detail``
        order (a template is filled by position, without a dict per event)."""
        names = [name for name, _ in self.detail]
        if callable(self.detail_format) or not self.detail_format:
            return [self.format_detail(dict(zip(names, row)), labels) for row in rows]
        parts = []
        for literal, name, spec, conversion in string.Formatter().parse(self.detail_format):
            parts.append(literal.replace("{", "{{").replace("}", "}}"))
            if name is not None:
                if name not in names:  # not a plain field name: by name, as format_detail
                    return [self.format_detail(dict(zip(names, row)), labels) for row in rows]
                parts.append("{" + str(names.index(name)) + (f"!{conversion}" if conversion else "")
                             + (f":{spec}" if spec else "") + "}")
        fill = "".join(parts).format
        return [fill(*row) for row in rows]


@dataclass(frozen=True)
class Definition:
    """One architecture, declared once.

    Attributes
    ----------
    type : str
        The controller type named in scenario files.
    modes : tuple of ModeDef
        The initial mode is ``modes[0]`` unless ``initial_mode`` says otherwise.
    transitions : tuple of TransitionDef
        In priority order.
    state_names : tuple of str
        Names of the controller state columns ``z``.
    initial_state : law or None
        ``initial_state(x, p) -> (z_0, ...)``; zeros when ``None``.
    goal_error : law or None
        ``goal_error(x, z, y, p) -> distance`` of the regulated point to the goal: adds the
        ``at_goal`` mode (the robot stops) and a ``goal_reached`` transition from every mode, first,
        holding where ``p.goal_radius - distance >= 0`` (or where ``goal_margin >= 0``).
    goal_margin : law or None
        ``goal_margin(x, z, y, p) -> m``: the guard margin of ``goal_reached`` when the stop rule
        is more than the distance (e.g. a heading tolerance too); needs ``goal_error``.
    n_keys : callable or None
        ``n_keys(p) -> int``: how many Lyapunov keys there are (key numbers ``0 .. n-1``; default 1).
    perception : tuple of Stage
        Declared perception stages (empty: the laws read only ``x``, ``z`` and ``p`` and ``y`` is
        ``None``; otherwise ``y`` is a :attr:`perception_type` with one field per stage), the
        derived ones last (derived stage ``j`` reads a ``stage_types[j]`` of the stages before it;
        the first, a :attr:`measured_type`).
    key_label : callable or None
        ``key_label(k, labels) -> str``: the text of a Lyapunov key number (default ``""``;
        ``labels``: the controller's names of indices, e.g. obstacle ids).
    output_kind : str
        ``"velocity"``: a flow's first two values are ``(v, omega)``; ``"force"``: they are the
        force and torque of a robot driven by force (the engine applies them as they are; a
        mode without a flow stops the robot through the model's velocity loop).
    python_batch : int
        For a definition reading a range ring: up to how many robots a batch too small to
        compile runs robot by robot in plain Python rather than on the NumPy lowering (laws with
        many operations per ray cost more per NumPy step than several robots' Python steps);
        default 1.
    """

    type: str
    modes: tuple[ModeDef, ...]
    transitions: tuple[TransitionDef, ...] = ()
    state_names: tuple[str, ...] = ()
    initial_state: Law | None = None
    goal_error: Law | None = None
    goal_margin: Law | None = None
    perception: tuple[Stage, ...] = ()
    key_label: Callable[[float, tuple[str, ...]], str] | None = None
    n_keys: Callable[[Any], int] | None = None
    output_kind: str = "velocity"
    python_batch: int = 1
    all_modes: tuple[ModeDef, ...] = field(init=False, repr=False)
    all_transitions: tuple[TransitionDef, ...] = field(init=False, repr=False)
    perception_type: Any = field(init=False, repr=False)
    measured_type: Any = field(init=False, repr=False)
    stage_types: tuple[Any, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        modes = tuple(self.modes)
        transitions = tuple(self.transitions)
        if self.goal_margin is not None and self.goal_error is None:
            raise ValueError(f"{self.type}: goal_margin needs goal_error")
        if self.goal_error is not None:
            modes = (*modes, ModeDef(AT_GOAL, None))
            transitions = (_goal_transition(self.goal_error, self.goal_margin), *transitions)
        names = [m.name for m in modes]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.type}: duplicate mode names in {names}")
        for tr in transitions:
            unknown = [s for s in (*tr.source, tr.target) if s != "*" and s not in names]
            if unknown:
                raise ValueError(f"{self.type}: transition {tr.reason!r} names unknown modes {unknown}")
        fields = [stage.field for stage in self.perception]
        if len(set(fields)) != len(fields):
            raise ValueError(f"{self.type}: perception stages share a field: {fields}")
        object.__setattr__(self, "all_modes", modes)
        object.__setattr__(self, "all_transitions", transitions)
        derived = [i for i, stage in enumerate(self.perception) if stage.derive is not None]
        if derived and any(stage.derive is None for stage in self.perception[derived[0]:]):
            raise ValueError(f"{self.type}: derived perception stages must come after the measured ones")
        if any(stage.reads_state and stage.derive is None for stage in self.perception):
            raise ValueError(f"{self.type}: only a derived stage reads the controller state")
        measured = tuple(stage.field for stage in self.perception if stage.derive is None)
        object.__setattr__(self, "perception_type", _perception_type(self.type, tuple(fields)) if fields else None)
        object.__setattr__(self, "measured_type", _perception_type(self.type, measured) if measured else None)
        object.__setattr__(self, "stage_types", tuple(_perception_type(self.type, tuple(fields[:i])) if i else None
                                                      for i in derived))

    @property
    def derived_stages(self) -> tuple[Stage, ...]:
        """The derived stages, in order (``stage_types`` gives what each reads)."""
        return tuple(stage for stage in self.perception if stage.derive is not None)

    @property
    def first_state_stage(self) -> int:
        """Index among :attr:`derived_stages` of the first stage that reads the controller state
        (it and those after it are evaluated again after a jump); their count if none does."""
        derived = self.derived_stages
        return next((j for j, stage in enumerate(derived) if stage.reads_state), len(derived))

    def perceived(self, values: dict[str, Any], x: Any = None, params: Any = None, z: Any = None) -> Any:
        """``y`` from the value of each measured stage (by stage name), the derived stages
        evaluated (on NumPy) at the state columns ``x`` (and, for those that read it, the
        controller-state columns ``z``) with ``params``; ``None`` without stages."""
        if self.perception_type is None:
            return None
        out = [values[stage.name] for stage in self.perception if stage.derive is None]
        for stage, before in zip(self.derived_stages, self.stage_types):
            if x is None or (stage.reads_state and z is None):
                raise ValueError(f"{self.type}: the derived stage {stage.name!r} needs the state")
            out.append(stage.derive(x, z if stage.reads_state else None, before(*out) if before else None, params))
        return self.perception_type(*out)

    @property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.all_modes)

    @property
    def nz(self) -> int:
        return len(self.state_names)

    def leaves_matrix(self) -> list[list[bool]]:
        """``[t][m]``: whether transition ``t`` leaves mode ``m``."""
        return [[tr.leaves(m.name) for m in self.all_modes] for tr in self.all_transitions]


def _goal_transition(goal_error: Law, goal_margin: Law | None) -> TransitionDef:
    from hybridnav.laws._goal import goal_margin_of

    margin = goal_margin if goal_margin is not None else goal_margin_of(goal_error)
    return TransitionDef(("*",), AT_GOAL, margin, "goal_reached",
                         detail=(("distance", goal_error),), detail_format="distance={distance:.4g}")


_PERCEPTION_TYPES: dict[tuple[str, ...], Any] = {}


def _perception_type(type_name: str, fields: tuple[str, ...]) -> Any:
    """The named tuple ``y`` of a definition: one class per set of fields (compiled kernels are
    specialised on it)."""
    hit = _PERCEPTION_TYPES.get(fields)
    if hit is None:
        hit = _PERCEPTION_TYPES[fields] = NamedTuple("Perception_" + "_".join(fields), [(f, Any) for f in fields])
    return hit


class NoParameters(NamedTuple):
    """Parameters of a law that has none."""
