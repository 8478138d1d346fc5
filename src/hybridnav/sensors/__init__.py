"""Range sensors on robot bodies: rings of rays (IR, sonar, lidar) and their presets."""

from hybridnav.sensors._presets import (
    PRESETS,
    belt32,
    khepera3,
    lidar,
    pioneer_sonar6,
    range_ring_preset,
)
from hybridnav.sensors._range_ring import RangeRing

__all__ = [
    "PRESETS",
    "RangeRing",
    "belt32",
    "khepera3",
    "lidar",
    "pioneer_sonar6",
    "range_ring_preset",
]
