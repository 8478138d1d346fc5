"""Open-loop inputs: constant ``(v, omega)`` or a piecewise-constant time table.

A table ``[[t0, v0], [t1, v1], ...]`` holds ``vi`` from ``ti`` on (``v0`` before ``t0``); a
constant is a one-row table from ``-inf``. The law reads the time as its perception (``TIME``:
``y.t``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import field_validator

from hybridnav.controllers._registry import ControllerConfig, RobotBuild, register_controller
from hybridnav.hybrid import DefinedController
from hybridnav.laws import TIME, Definition, ModeDef, law, xp
from hybridnav.fields import Finite

__all__ = ["OpenLoopConfig", "OpenLoopParams", "OPEN_LOOP", "piecewise_constant", "time_table"]

Table = list[tuple[Finite, Finite]]

#: A table row counts from ``t + TIME_TOLERANCE >= ti`` on (so ``ti = 0.3`` holds from the step
#: whose time prints as 0.3).
TIME_TOLERANCE = 1e-12


class OpenLoopParams(NamedTuple):
    """The tables of ``v`` and ``omega``: start times (increasing) and values, read-only arrays
    of shape ``(rows,)`` (arrays, not tuples: numba's parallel loop takes no tuple fields)."""

    v_times: np.ndarray
    v_values: np.ndarray
    omega_times: np.ndarray
    omega_values: np.ndarray


def time_table(value: float | Table) -> tuple[np.ndarray, np.ndarray]:
    """``(times, values)`` (read-only, shape ``(rows,)``) of a constant (one row from ``-inf``)
    or of a table."""
    rows = [(-math.inf, value)] if isinstance(value, (int, float)) else value
    table = np.array(rows, dtype=float).reshape(-1, 2)
    times, values = np.ascontiguousarray(table[:, 0]), np.ascontiguousarray(table[:, 1])
    times.flags.writeable = values.flags.writeable = False
    return times, values


@law
def piecewise_constant(t: Any, times: np.ndarray, values: np.ndarray) -> Any:
    """The table's value at time ``t``: that of the last row with ``t + TIME_TOLERANCE >= ti``
    (the first row's before ``t0``)."""
    current = values[0]
    for i in range(len(times)):
        current = xp.where(t + TIME_TOLERANCE >= times[i], values[i], current)
    return current


@law
def open_loop_input(x: Any, z: Any, y: Any, p: OpenLoopParams) -> tuple[Any, Any]:
    """``(v, omega)`` from the tables at the time ``y.t``."""
    return piecewise_constant(y.t, p.v_times, p.v_values), piecewise_constant(y.t, p.omega_times, p.omega_values)


OPEN_LOOP = Definition(type="open_loop", modes=(ModeDef("open_loop", open_loop_input),), perception=(TIME,))


@register_controller
class OpenLoopConfig(ControllerConfig):
    """``open_loop``: ``v`` and ``omega`` as constants or tables ``[[t, value], ...]``."""

    type: Literal["open_loop"]
    v: Finite | Table = 0.0
    omega: Finite | Table = 0.0

    required = ("v", "omega")
    definition: ClassVar[Definition] = OPEN_LOOP
    examples: ClassVar[tuple[dict[str, Any], ...]] = ({"v": 0.4, "omega": 0.2}, {"v": [[0.0, 0.3], [0.5, -0.2]], "omega": [[0.0, 0.5], [0.8, -0.5]]})

    @field_validator("v", "omega")
    @classmethod
    def _sorted_table(cls, value: float | Table) -> float | Table:
        if isinstance(value, list):
            if not value:
                raise ValueError("a time table needs at least one [t, value] row")
            times = [row[0] for row in value]
            if any(b <= a for a, b in zip(times, times[1:])):
                raise ValueError(f"table times must increase strictly, got {times}")
        return value

    def params(self, robot: RobotBuild | None = None) -> OpenLoopParams:
        return OpenLoopParams(*time_table(self.v), *time_table(self.omega))

    def build(self, robot: RobotBuild) -> DefinedController:
        return DefinedController(OPEN_LOOP, self.params(robot), self)
