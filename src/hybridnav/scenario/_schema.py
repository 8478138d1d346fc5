"""The scenario file schema (CONTRACT §2), as frozen pydantic models.

Controller entries are validated in a second pass against the configuration class registered
for their ``type`` (see :mod:`hybridnav.controllers`), so each controller module owns its keys and
defaults.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from hybridnav.limits import check_count, short_repr
from hybridnav.fields import (
    Angle,
    Finite,
    Name,
    NonNegativeFloat,
    Pose,
    PositiveFloat,
    StrictModel,
    Text,
    Vec2,
)

__all__ = [
    "CircleSpec",
    "PolygonSpec",
    "SegmentSpec",
    "ObstacleSpec",
    "MapSpec",
    "WorldSpec",
    "LimitsSpec",
    "WheelsSpec",
    "RangeRingSpec",
    "SensorSpec",
    "StartBoxSpec",
    "RobotSpec",
    "SimSpec",
    "BoxHalfWidths",
    "VerifySpec",
    "ScenarioSpec",
    "ROBOT_MODELS",
    "ROBOT_PRESETS",
]

ROBOT_MODELS = ("unicycle", "diffdrive", "dynamic_unicycle")
ROBOT_PRESETS = ("khepera3", "x80sv", "pioneer3dx")


class CircleSpec(StrictModel):
    center: Vec2
    radius: PositiveFloat


class PolygonSpec(StrictModel):
    points: list[Vec2]

    @field_validator("points")
    @classmethod
    def _valid_polygon(cls, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        from hybridnav.geometry import polygon_problem

        problem = polygon_problem(points)
        if problem:
            raise ValueError(problem)
        return points


class SegmentSpec(StrictModel):
    a: Vec2
    b: Vec2

    @model_validator(mode="after")
    def _not_degenerate(self) -> SegmentSpec:
        if self.a == self.b:
            raise ValueError(f"a segment needs two distinct end points, got a = b = {list(self.a)}")
        return self


class ObstacleSpec(StrictModel):
    """Exactly one of ``circle``, ``polygon``, ``segment``; optional ``id``."""

    circle: CircleSpec | None = None
    polygon: PolygonSpec | None = None
    segment: SegmentSpec | None = None
    id: Name | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> ObstacleSpec:
        given = [k for k in ("circle", "polygon", "segment") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "an obstacle needs exactly one of 'circle', 'polygon', 'segment'"
                + (f"; got {given}" if given else "")
            )
        return self

    @property
    def kind(self) -> str:
        return next(k for k in ("circle", "polygon", "segment") if getattr(self, k) is not None)


class MapSpec(StrictModel):
    """A ROS map_server map (YAML + PGM/PNG) whose occupied cells become polygon obstacles.

    Given as a path (``map: maps/office.yaml``, relative to the scenario file) or as
    ``{file, tolerance, unknown}``; see :mod:`hybridnav.worlds_map`.
    """

    file: str = Field(min_length=1)
    tolerance: NonNegativeFloat | None = None
    unknown: Literal["free", "occupied"] = "free"
    _obstacles: Any = PrivateAttr(default=None)

    @model_validator(mode="before")
    @classmethod
    def _absolute_file(cls, value: Any, info: ValidationInfo) -> Any:
        """Accept a bare path; make ``file`` absolute, relative to the scenario file's folder."""
        import os

        value = {"file": value} if isinstance(value, str) else value
        base = (info.context or {}).get("base_dir")
        if isinstance(value, dict) and isinstance(value.get("file"), str) and base is not None and value["file"]:
            value = {**value, "file": os.path.abspath(os.path.join(base, value["file"]))}
        return value

    @model_validator(mode="after")
    def _load(self) -> MapSpec:
        from hybridnav.worlds_map import load_map_obstacles

        self._obstacles = load_map_obstacles(self.file, tolerance=self.tolerance,
                                             unknown_occupied=self.unknown == "occupied")
        return self

    @property
    def obstacles(self) -> Any:
        """The converted map (:class:`hybridnav.worlds_map.MapObstacles`)."""
        return self._obstacles


#: Obstacle ids of map polygons: ``map:0``, ``map:1``, ...
MAP_ID_PREFIX = "map:"


class WorldSpec(StrictModel):
    bounds: tuple[Vec2, Vec2] | None = None
    obstacles: list[ObstacleSpec] = []
    map: MapSpec | None = None

    @property
    def map_obstacles(self) -> list[ObstacleSpec]:
        """The map's polygons as obstacle entries (ids ``map:<i>``); empty without a map."""
        if self.map is None:
            return []
        return [ObstacleSpec.model_construct(polygon=PolygonSpec.model_construct(points=[tuple(p) for p in points.tolist()]),
                                             circle=None, segment=None, id=f"{MAP_ID_PREFIX}{i}")
                for i, points in enumerate(self.map.obstacles.polygons)]

    @property
    def all_obstacles(self) -> list[ObstacleSpec]:
        """``obstacles`` followed by the map's polygons: what the world is built from."""
        return [*self.obstacles, *self.map_obstacles]

    @field_validator("bounds")
    @classmethod
    def _ordered(cls, b: tuple[tuple[float, float], tuple[float, float]] | None) -> Any:
        if b is not None and not (b[0][0] < b[1][0] and b[0][1] < b[1][1]):
            raise ValueError(f"bounds must be [[x_min, y_min], [x_max, y_max]] with min < max, got {[list(b[0]), list(b[1])]}")
        return b

    @model_validator(mode="after")
    def _unique_ids(self) -> WorldSpec:
        seen: set[str] = set()
        dup: set[str] = set()
        for oid in (o.id for o in self.obstacles if o.id is not None):
            (dup if oid in seen else seen).add(oid)
        if dup:
            raise ValueError(f"obstacle ids must be unique; repeated: {sorted(dup)[:10]}")
        reserved = sorted(i for i in seen if self.map is not None and i.startswith(MAP_ID_PREFIX))
        if reserved:
            raise ValueError(f"obstacle ids starting with {MAP_ID_PREFIX!r} name the map's polygons; rename {reserved}")
        return self


class LimitsSpec(StrictModel):
    v_max: PositiveFloat | None = None
    omega_max: PositiveFloat | None = None
    accel_max: PositiveFloat | None = None
    alpha_max: PositiveFloat | None = None
    force_max: PositiveFloat | None = None
    torque_max: PositiveFloat | None = None


class WheelsSpec(StrictModel):
    radius: PositiveFloat
    track: PositiveFloat
    speed_max: PositiveFloat = float(1e9)


class RangeRingSpec(StrictModel):
    """A ring of range rays: a ``preset`` or explicit ``rays`` ``[[x, y, angle], ...]``."""

    preset: str | None = None
    rays: list[tuple[Finite, Finite, Angle]] | None = None
    max_range: PositiveFloat | None = None
    min_range: NonNegativeFloat | None = None
    noise_std: NonNegativeFloat = 0.0
    name: Name | None = None

    @model_validator(mode="after")
    def _preset_or_rays(self) -> RangeRingSpec:
        if (self.preset is None) == (self.rays is None):
            raise ValueError("a range ring needs exactly one of 'preset' or 'rays'")
        if self.rays is not None:
            if not self.rays:
                raise ValueError("'rays' must list at least one [x, y, angle]")
            if self.max_range is None:
                raise ValueError("a ring given by 'rays' needs 'max_range'")
        if self.preset is not None:
            from hybridnav.sensors import PRESETS

            if self.preset not in PRESETS:
                raise ValueError(f"unknown range-ring preset {short_repr(self.preset)}; known: {sorted(PRESETS)}")
        if self.min_range is not None and self.max_range is not None and self.min_range >= self.max_range:
            raise ValueError(f"min_range ({self.min_range}) must be below max_range ({self.max_range})")
        return self


class SensorSpec(StrictModel):
    range_ring: RangeRingSpec


class StartBoxSpec(StrictModel):
    """Half-widths of the box around ``start`` from which copies (``count``) are drawn."""

    x: NonNegativeFloat = 0.0
    y: NonNegativeFloat = 0.0
    theta: Angle = 0.0


class RobotSpec(StrictModel):
    name: Name
    model: Literal["unicycle", "diffdrive", "dynamic_unicycle"] = "unicycle"
    preset: Literal["khepera3", "x80sv", "pioneer3dx"] | None = None
    radius: PositiveFloat | None = None
    limits: LimitsSpec | None = None
    wheels: WheelsSpec | None = None
    mass: PositiveFloat | None = None
    inertia: PositiveFloat | None = None
    start: Pose
    count: int = Field(default=1, ge=1, le=1_000_000)
    start_box: StartBoxSpec | None = None
    sensors: list[SensorSpec] = []
    controller: dict[str, Any]

    @field_validator("name")
    @classmethod
    def _simple_name(cls, name: str) -> str:
        if any(c in name for c in ",\n\r\"") or name != name.strip():
            raise ValueError(f"a robot name may not contain commas, quotes, newlines or outer spaces; got {short_repr(name)}")
        return name


class SimSpec(StrictModel):
    dt: PositiveFloat = 0.01
    duration: PositiveFloat = 60.0
    integrator: Literal["euler", "rk4", "exact"] = "rk4"
    seed: int = Field(default=0, ge=0)
    stop: Literal["goal_reached", "duration"] = "goal_reached"
    on_collision: Literal["continue", "stop"] = "continue"
    zeno_switches: int = Field(default=20, ge=2)
    zeno_window: PositiveFloat = 0.1
    max_jumps_per_instant: int = Field(default=10, ge=1)
    lyapunov_rtol: NonNegativeFloat = 1e-6
    lyapunov_atol: NonNegativeFloat = 1e-9

    @model_validator(mode="after")
    def _enough_steps(self) -> SimSpec:
        if self.duration < self.dt:
            raise ValueError(f"duration ({self.duration}) must be at least dt ({self.dt})")
        for problem in (check_count("robot_steps", self.duration / self.dt, "duration/dt (steps)"),
                        check_count("zeno_switches", self.zeno_switches, "zeno_switches"),
                        check_count("jumps_per_instant", self.max_jumps_per_instant, "max_jumps_per_instant")):
            if problem:
                raise ValueError(problem)
        return self


class BoxHalfWidths(StrictModel):
    x: NonNegativeFloat = 0.0
    y: NonNegativeFloat = 0.0
    theta: Angle = 0.0

    @field_validator("theta")
    @classmethod
    def _nonneg(cls, v: float) -> float:
        if v < 0:
            raise ValueError(f"must be >= 0, got {v}")
        return v


def _ordered_interval(value: tuple[float, float]) -> tuple[float, float]:
    if value[0] > value[1]:
        raise ValueError(f"interval [{value[0]}, {value[1]}] has lower end above upper end")
    return value


class LeaderSpeedBox(StrictModel):
    """Bounds on a leader's applied speeds, for verifying its followers."""

    v: tuple[Finite, Finite]
    omega: tuple[Finite, Finite]

    _v_ordered = field_validator("v", "omega")(_ordered_interval)


class DisturbanceBound(StrictModel):
    """Bounds of the additive disturbance on a robot's applied ``(v, omega)``."""

    v: NonNegativeFloat = 0.0
    omega: NonNegativeFloat = 0.0


#: CPU seconds a robot's enclosure may take unless ``verify.cpu_budget`` says otherwise.
DEFAULT_CPU_BUDGET = 600.0


class VerifySpec(StrictModel):
    horizon: PositiveFloat = 5.0
    initial_box: dict[str, BoxHalfWidths] = {}
    parameters: dict[str, dict[str, tuple[Finite, Finite]]] = {}
    max_splits: int = Field(default=32, ge=1)
    leader: dict[str, LeaderSpeedBox] = {}
    """Per follower: its leader's speed box (default: from the leader's controller or limits)."""
    noise: dict[str, dict[str, NonNegativeFloat]] = {}
    """Per robot and sensor: the bound on each reading's noise (m)."""
    disturbance: dict[str, DisturbanceBound] = {}
    """Per robot: the bounds of the additive disturbance on its applied speeds."""
    cpu_budget: PositiveFloat | None = DEFAULT_CPU_BUDGET
    """CPU seconds each robot's enclosure may take (``None``: unbounded); once spent, the
    verdict is null with "budget exhausted at t=..." and the time enclosed."""

    @field_validator("parameters")
    @classmethod
    def _ordered(cls, params: dict[str, dict[str, tuple[float, float]]]) -> Any:
        for robot, gains in params.items():
            for name, (lo, hi) in gains.items():
                if lo > hi:
                    raise ValueError(f"{robot}.{name}: interval [{lo}, {hi}] has lower end above upper end")
        return params


class ScenarioSpec(StrictModel):
    version: Literal[1]
    name: Name
    description: Text | None = None
    world: WorldSpec = Field(default_factory=WorldSpec)  # a factory: no validator built at import
    robots: list[RobotSpec] = Field(min_length=1)
    sim: SimSpec = Field(default_factory=SimSpec)
    verify: VerifySpec | None = None
