"""Build runtime objects (world, robot models, sensors, controllers) from a validated scenario."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.scenario._schema import RobotSpec, WorldSpec

__all__ = [
    "ROBOT_PRESET_VALUES", "RobotGroup", "build_world", "build_group", "build_groups", "group_problems", "robot_radius",
    "start_clearance",
]

#: Robot presets: body radius, wheels, limits and sensors (explicit scenario keys override them).
ROBOT_PRESET_VALUES: dict[str, dict[str, Any]] = {
    # sim.I.am's Khepera III: wheel radius 21 mm, wheel base 88.5 mm, max wheel speed 0.314 m/s.
    "khepera3": {"radius": 0.0565, "model": "diffdrive",
                 "wheels": {"radius": 0.021, "track": 0.0885, "speed_max": 0.314 / 0.021},
                 "sensors": ["khepera3"]},
    # X80SV of seed 002: L = 0.26 m, R = 0.085 m, v_max = 1 m/s.
    "x80sv": {"radius": 0.19, "model": "diffdrive",
              "wheels": {"radius": 0.085, "track": 0.26, "speed_max": 1.0 / 0.085},
              "sensors": ["khepera3"]},
    # Pioneer 3-DX (seed 004): wheel diameter 195 mm, axle ~0.33 m, 1.2 m/s; 6 front sonars.
    "pioneer3dx": {"radius": 0.25, "model": "diffdrive",
                   "wheels": {"radius": 0.0975, "track": 0.33, "speed_max": 1.2 / 0.0975},
                   "sensors": ["pioneer_sonar6"]},
}


def build_world(spec: WorldSpec) -> Any:
    """The :class:`hybridnav.geometry.World` of a validated world entry."""
    from hybridnav.geometry import Circle, Polygon, Segment, World

    shapes = []
    for i, obs in enumerate(spec.all_obstacles):
        oid = obs.id if obs.id is not None else str(i)
        if obs.circle is not None:
            shapes.append(Circle(center=np.array(obs.circle.center, float), radius=obs.circle.radius, id=oid))
        elif obs.polygon is not None:
            shapes.append(Polygon(points=np.array(obs.polygon.points, float), id=oid))
        elif obs.segment is not None:
            shapes.append(Segment(a=np.array(obs.segment.a, float), b=np.array(obs.segment.b, float), id=oid))
    return World.from_shapes(shapes, bounds=spec.bounds)


#: Up to this many (point, edge or circle) pairs, :func:`start_clearance` measures with NumPy
#: (about 0.1 s at most) unless numba is loaded already.
_NUMPY_CLEARANCE_PAIRS = 1_000_000


def start_clearance(world: Any, centres: np.ndarray, radii: Any) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`World.disc_clearance <hybridnav.geometry.World.disc_clearance>` of the discs at
    ``centres (n, 2)`` with ``radii`` (a float or ``(n,)``): clearance ``(n,)`` and nearest
    obstacle ``(n,)``, the same values, measured by the kernel's NumPy twin when there are few
    and numba is not loaded yet: checking a few start poses should not load the compiled kernel
    (numba and its imports: 1-2 s)."""
    import sys

    pairs = len(centres) * (len(world.edges) + len(world.circles))
    if "numba" in sys.modules or pairs > _NUMPY_CLEARANCE_PAIRS:
        return world.disc_clearance(centres, radii)
    dist, owner = world.signed_distance_reference(centres)
    return dist - radii, owner


def robot_radius(robot: RobotSpec) -> float:
    if robot.radius is not None:
        return robot.radius
    if robot.preset is not None:
        return float(ROBOT_PRESET_VALUES[robot.preset]["radius"])
    return 0.2


def _limits(robot: RobotSpec) -> Any:
    from hybridnav.robots import Limits

    values: dict[str, float] = {}
    if robot.limits is not None:
        values = {k: v for k, v in robot.limits.model_dump().items() if v is not None}
    return Limits(**values)


def build_model(robot: RobotSpec) -> Any:
    """The :class:`hybridnav.robots.RobotModel` of a robots entry."""
    from hybridnav.robots import DiffDrive, DynamicUnicycle, Unicycle

    radius = robot_radius(robot)
    limits = _limits(robot)
    if robot.model == "unicycle":
        return Unicycle(radius=radius, limits=limits)
    if robot.model == "dynamic_unicycle":
        return DynamicUnicycle(radius=radius, limits=limits, mass=robot.mass or 10.0, inertia=robot.inertia or 0.5)
    wheels = robot.wheels.model_dump() if robot.wheels is not None else ROBOT_PRESET_VALUES[robot.preset]["wheels"]
    return DiffDrive(radius=radius, limits=limits, wheel_radius=wheels["radius"], track=wheels["track"],
                     wheel_speed_max=wheels["speed_max"])


def build_sensors(robot: RobotSpec) -> dict[str, Any]:
    """Range sensors of a robots entry by name (a preset's name, ``name`` or ``range_ring{i}``)."""
    from dataclasses import replace

    from hybridnav.sensors import RangeRing

    out: dict[str, Any] = {}
    entries = [s.range_ring for s in robot.sensors]
    if not entries and robot.preset is not None:
        for preset in ROBOT_PRESET_VALUES[robot.preset]["sensors"]:
            out[preset] = RangeRing.preset(preset)
        return out
    for i, ring in enumerate(entries):
        name = ring.name or ring.preset or f"range_ring{i}"
        if ring.preset is not None:
            sensor = RangeRing.preset(ring.preset)
            changes: dict[str, Any] = {"noise_std": ring.noise_std}
            if ring.max_range is not None:
                changes["max_range"] = np.full(len(sensor.rays), ring.max_range)
            if ring.min_range is not None:
                changes["min_range"] = ring.min_range
            sensor = replace(sensor, **changes)
        else:
            sensor = RangeRing(rays=np.array(ring.rays, float), max_range=np.full(len(ring.rays), ring.max_range),
                               min_range=ring.min_range or 0.0, noise_std=ring.noise_std, name=name)
        out[name] = sensor
    return out


@dataclass(frozen=True)
class RobotGroup:
    """One ``robots`` entry built for simulation: ``count`` robots sharing model and controller.

    Attributes
    ----------
    names : tuple of str
        The copies' names.
    model : RobotModel
    controller : Controller
    sensors : dict of str to RangeRing
    start : ndarray of shape (3,)
    start_box : ndarray of shape (3,)
        Half-widths around ``start`` for the copies (zeros for a single robot).
    """

    names: tuple[str, ...]
    spec: RobotSpec
    model: Any
    controller: Any
    sensors: dict[str, Any]
    start: np.ndarray
    start_box: np.ndarray

    @property
    def count(self) -> int:
        return len(self.names)


def build_group(robot: RobotSpec, config: Any, world: Any, robot_names: tuple[str, ...]) -> RobotGroup:
    """The :class:`RobotGroup` of one validated robots entry and its controller configuration.

    Raises
    ------
    ScenarioError
        The controller cannot be built for this robot (its path is relative to the entry).
    """
    from hybridnav.controllers import RobotBuild
    from hybridnav.scenario._load import robot_copy_names

    names = tuple(robot_copy_names(robot))
    model = build_model(robot)
    sensors = build_sensors(robot)
    controller = config.build(RobotBuild(name=names[0], model=model, sensors=sensors, world=world, spec=robot,
                                         robot_names=robot_names))
    box = robot.start_box
    return RobotGroup(
        names=names, spec=robot, model=model, controller=controller, sensors=sensors,
        start=np.array(robot.start, float),
        start_box=np.array([box.x, box.y, box.theta], float) if box is not None else np.zeros(3),
    )


def build_groups(scenario: Any, world: Any) -> list[RobotGroup]:
    """One :class:`RobotGroup` per ``robots`` entry of a validated :class:`Scenario`."""
    return [build_group(robot, cfg, world, scenario.robot_names)
            for robot, cfg in zip(scenario.spec.robots, scenario.controllers)]


def group_problems(group: RobotGroup, sim: Any, index: int) -> list[tuple[str, str]]:
    """``(field path, message)`` for what makes a built robots entry unrunnable with ``sim``.

    The integrator must suit the model, the controller's sensors must be carried, a force
    controller needs the dynamic model, and a sampling ``period`` must be a whole multiple of
    ``sim.dt``. ``index`` is the entry's position in ``robots``.
    """
    ctrl, model, at = group.controller, group.model, f"robots[{index}]"
    problems: list[tuple[str, str]] = []
    if sim.integrator == "exact" and not model.has_exact_step:
        problems.append(("sim.integrator", f"integrator 'exact' needs a kinematic model; {at}.model is "
                         f"{group.spec.model!r} (use 'rk4' or 'euler')"))
    missing = [name for name in ctrl.sensors if name not in group.sensors]
    if missing:
        problems.append((f"{at}.sensors", f"controller {ctrl.type!r} reads sensor(s) {missing} the robot does not "
                         f"carry (it has {sorted(group.sensors) or 'none'})"))
    if ctrl.output_kind == "force" and model.input_kind != "force":
        problems.append((f"{at}.model", f"controller {ctrl.type!r} outputs force and torque; it needs model "
                         f"'dynamic_unicycle', got {group.spec.model!r}"))
    period = ctrl.period
    if period is not None:
        hold = int(round(period / sim.dt))
        if hold < 1 or abs(hold * sim.dt - period) > 1e-9 * max(1.0, period):
            problems.append((f"{at}.controller.period", f"period {period:g} must be a whole multiple of "
                             f"sim.dt = {sim.dt:g}"))
    return problems
