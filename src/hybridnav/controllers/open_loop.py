"""Open-loop inputs: constant ``(v, omega)`` or a piecewise-constant time table."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import field_validator

from hybridnav.controllers._registry import ControllerConfig, RobotBuild, register_controller
from hybridnav.hybrid import Context, Controller, HybridAutomaton, Mode
from hybridnav.scenario._types import Finite

__all__ = ["OpenLoopConfig", "OpenLoop", "piecewise_constant"]

Table = list[tuple[Finite, Finite]]


def piecewise_constant(value: float | Table, t: float) -> float:
    """The value of a constant, or of a table ``[[t0, v0], [t1, v1], ...]`` held from each ``ti``."""
    if isinstance(value, (int, float)):
        return float(value)
    current = value[0][1]
    for ti, vi in value:
        if t + 1e-12 >= ti:
            current = vi
        else:
            break
    return float(current)


class OpenLoop(Controller):
    type = "open_loop"

    def __init__(self, v: float | Table, omega: float | Table, period: float | None):
        self.v = v
        self.omega = omega
        self.period = period
        self.automaton = HybridAutomaton((Mode("open_loop", self._flow),), ())

    def _flow(self, ctx: Context) -> tuple[np.ndarray, None]:
        u = np.empty((ctx.n, 2))
        u[:, 0] = piecewise_constant(self.v, ctx.t)
        u[:, 1] = piecewise_constant(self.omega, ctx.t)
        return u, None


@register_controller
class OpenLoopConfig(ControllerConfig):
    """``open_loop``: ``v`` and ``omega`` as constants or tables ``[[t, value], ...]``."""

    type: Literal["open_loop"]
    v: Finite | Table = 0.0
    omega: Finite | Table = 0.0

    required = ("v", "omega")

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

    def build(self, robot: RobotBuild) -> OpenLoop:
        return OpenLoop(self.v, self.omega, self.period)
