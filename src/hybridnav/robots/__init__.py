"""Robot models, all batched: state ``(N, nx)``, input ``(N, 2)``."""

from hybridnav.robots._laws import ModelParams, unicycle_derivative, velocity_to_force, wheel_limits
from hybridnav.robots._models import (
    DiffDrive,
    DynamicUnicycle,
    Limits,
    RobotModel,
    Unicycle,
    offset_point,
    offset_point_velocity_to_unicycle,
)

__all__ = [
    "DiffDrive",
    "DynamicUnicycle",
    "Limits",
    "RobotModel",
    "Unicycle",
    "offset_point",
    "offset_point_velocity_to_unicycle",
    "ModelParams",
    "unicycle_derivative",
    "velocity_to_force",
    "wheel_limits",
]
