"""The scenario-file form of a path (``reference:`` of ``tracking_limit_cycle``, ``path:`` of
``path_following_dvz``), built into a :mod:`hybridnav.paths` object."""

from __future__ import annotations

from typing import Literal

from pydantic import model_validator

from hybridnav.errors import ScenarioError
from hybridnav.paths import CirclePath, LinePath, Path, WaypointPath
from hybridnav.fields import Finite, PositiveFloat, StrictModel, Vec2

__all__ = ["CirclePathSpec", "PathSpec"]


class CirclePathSpec(StrictModel):
    """``circle: {center: [x, y], radius: R, direction: ccw | cw}``."""

    center: Vec2
    radius: PositiveFloat
    direction: Literal["ccw", "cw"] = "ccw"


class PathSpec(StrictModel):
    """A path: exactly one of ``line: [a, b, c]`` (travelled along ``(b, -a)``),
    ``circle: {center, radius[, direction]}`` or ``waypoints: [[x, y], ...]`` (corners blended
    by clothoid pairs of smallest radius ``corner_radius``)."""

    line: tuple[Finite, Finite, Finite] | None = None
    circle: CirclePathSpec | None = None
    waypoints: list[Vec2] | None = None
    corner_radius: PositiveFloat = 1.0

    @model_validator(mode="after")
    def _one_path(self) -> PathSpec:
        given = [k for k in ("line", "circle", "waypoints") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("the path needs exactly one of 'line', 'circle' or 'waypoints'"
                             + (f"; got {given}" if given else ""))
        try:
            self.build()
        except ScenarioError as exc:
            raise ValueError(exc.message) from None
        return self

    def build(self) -> Path:
        if self.line is not None:
            return LinePath(*self.line)
        if self.circle is not None:
            return CirclePath(self.circle.center, self.circle.radius, self.circle.direction)
        return WaypointPath(self.waypoints, corner_radius=self.corner_radius)

