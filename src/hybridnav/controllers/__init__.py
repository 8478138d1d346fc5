"""Controllers (architectures) by family.

:data:`CONTROLLERS` maps each controller type to its configuration class: a built-in type's
module is imported when the type is first looked up, and every built-in type and installed
plugin (the entry-point group ``hybridnav.controllers``) once the mapping is iterated or asked for
another name. ``PLUGINS`` (``{entry point: module}``) loads them all.
"""

from typing import Any

from hybridnav.controllers._registry import (
    BUILTIN_MODULES,
    CONTROLLERS,
    ControllerConfig,
    GoalConfig,
    RobotBuild,
    controller_config_class,
    register_controller,
)

__all__ = [
    "BUILTIN_MODULES",
    "CONTROLLERS",
    "ControllerConfig",
    "GoalConfig",
    "PLUGINS",
    "RobotBuild",
    "controller_config_class",
    "register_controller",
]


def __getattr__(name: str) -> Any:
    if name == "PLUGINS":
        return CONTROLLERS.load_all()
    raise AttributeError(f"module 'hybridnav.controllers' has no attribute {name!r}")
