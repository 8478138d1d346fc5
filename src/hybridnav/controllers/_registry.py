"""Registry of controller types: each maps to a pydantic configuration class that builds it.

A controller module declares its configuration with ``@register_controller`` ::

    @register_controller
    class MoveToPointConfig(GoalConfig):
        type: Literal["move_to_point"]
        gains: MoveToPointGains = MoveToPointGains()

        def build(self, robot: RobotBuild) -> Controller: ...

and is listed in :data:`BUILTIN_MODULES`: :data:`CONTROLLERS` imports a built-in type's module
at the type's first lookup, and every module and installed plugin before it is iterated or asked
for a type that is not built in (so a run imports only the controllers it uses).
"""

from __future__ import annotations

import importlib
import typing
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from hybridnav.fields import PositiveFloat, StrictModel, Vec2

if typing.TYPE_CHECKING:
    from hybridnav.hybrid import Controller

__all__ = [
    "ControllerConfig",
    "GoalConfig",
    "RobotBuild",
    "BUILTIN_MODULES",
    "CONTROLLERS",
    "register_controller",
    "controller_config_class",
]

#: Built-in controller type -> the module of ``hybridnav.controllers`` that registers it.
BUILTIN_MODULES = {
    "open_loop": "open_loop", "move_to_point": "point", "move_to_pose": "pose", "follow_line": "line",
    "follow_circle": "circle", "gtg_ao_fw": "egerstedt", "formation_follower": "formation",
    "reactive_limit_cycle": "reactive", "tracking_limit_cycle": "tracking", "path_following_dvz": "path_dvz",
}


class _Registry(Mapping[str, "type[ControllerConfig]"]):
    """``{type: configuration class}``, filled as the modules that register types are imported.

    Looking up a built-in type imports its module; iterating, taking the length, or looking up any
    other name first imports every built-in module, then every installed plugin (see
    :mod:`hybridnav.controllers._plugins`)."""

    def __init__(self) -> None:
        self.types: dict[str, type[ControllerConfig]] = {}
        self.plugins: dict[str, str] | None = None  # {entry point: module} once loaded

    def __getitem__(self, name: str) -> type[ControllerConfig]:
        if name not in self.types:
            if name in BUILTIN_MODULES:
                importlib.import_module(f"hybridnav.controllers.{BUILTIN_MODULES[name]}")
            else:
                self.load_all()
        return self.types[name]

    def __iter__(self) -> Iterator[str]:
        self.load_all()
        return iter(dict(self.types))

    def __len__(self) -> int:
        self.load_all()
        return len(self.types)

    def load_all(self) -> dict[str, str]:
        """Import every built-in controller module, then every plugin; return the plugins."""
        if self.plugins is None:
            from hybridnav.controllers._plugins import load_plugins

            for module in BUILTIN_MODULES.values():
                importlib.import_module(f"hybridnav.controllers.{module}")
            self.plugins = {}  # a plugin's own lookups while it loads see the registry complete
            self.plugins.update(load_plugins())
        return self.plugins


CONTROLLERS = _Registry()


@dataclass(frozen=True)
class RobotBuild:
    """What a controller configuration may use to build its controller.

    Attributes
    ----------
    name : str
        The robot's name (``name`` or ``name_i`` for copies).
    model : hybridnav.robots.RobotModel
    sensors : dict of str to hybridnav.sensors.RangeRing
        The robot's range sensors by name.
    world : hybridnav.geometry.World
    spec : object
        The validated robot entry of the scenario (``RobotSpec``).
    robot_names : tuple of str
        Every robot of the scenario (for leaders).
    extra : dict
        Anything else a builder needs (reserved).
    """

    name: str
    model: Any
    sensors: dict[str, Any]
    world: Any
    spec: Any
    robot_names: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)


class ControllerConfig(StrictModel):
    """Common keys of every controller entry (``type``, ``period``)."""

    type: str
    period: PositiveFloat | None = None

    #: names of the keys required besides ``gains`` (for messages and the README table)
    required: ClassVar[tuple[str, ...]] = ()
    #: a controller that needs a robot model of this input kind ("velocity" works on every model)
    needs_sensor: ClassVar[bool] = False

    def build(self, robot: RobotBuild) -> Controller:  # pragma: no cover - abstract
        raise NotImplementedError

    def warnings(self) -> list[tuple[str, str]]:
        """Soft problems ``(field path relative to the controller, message)``, e.g. gains outside
        a stability region. Bad values that make the run meaningless are validation errors."""
        return []

    def goal_point(self) -> tuple[float, float] | None:
        """The goal position for geometric checks (goal inside an obstacle), if any."""
        return None


class GoalConfig(ControllerConfig):
    """A controller with a goal: ``goal`` and ``goal_radius`` (default 0.05 m)."""

    goal: Vec2
    goal_radius: PositiveFloat = 0.05

    def goal_point(self) -> tuple[float, float] | None:
        return (self.goal[0], self.goal[1])


def register_controller(cls: type[ControllerConfig]) -> type[ControllerConfig]:
    """Class decorator: make ``cls`` the configuration of its ``type`` literal."""
    ann = cls.model_fields["type"].annotation
    args = typing.get_args(ann)
    if typing.get_origin(ann) is not typing.Literal or len(args) != 1:
        raise TypeError(f"{cls.__name__}.type must be a single Literal")
    name = args[0]
    owner = BUILTIN_MODULES.get(name)
    if CONTROLLERS.types.get(name, cls) is not cls or (owner and cls.__module__ != f"hybridnav.controllers.{owner}"):
        raise TypeError(f"controller type {name!r} registered twice")
    CONTROLLERS.types[name] = cls
    return cls


def controller_config_class(name: str) -> type[ControllerConfig] | None:
    return CONTROLLERS.get(name)
