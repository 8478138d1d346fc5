"""Load, validate and build scenarios.

:func:`load_scenario` reads a YAML file, validates it against the schema and every controller's
configuration class, runs the geometric checks (start or goal inside an obstacle) and returns a
frozen :class:`Scenario`. Every problem is reported at once in one :class:`ScenarioError` whose
lines name the file, the field path, the rule and the value.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from hybridnav.errors import ScenarioError
from hybridnav.limits import LIMITS, check_count, limit, short_repr, short_text
from hybridnav.scenario._errors import Issue, format_path, issues_from_validation_error
from hybridnav.scenario._build import build_world
from hybridnav.scenario._schema import RobotSpec, ScenarioSpec
from hybridnav.scenario._yaml import YamlProblem, load_yaml_text

__all__ = ["Scenario", "as_scenario", "load_scenario", "scenario_from_dict", "robot_copy_names"]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    spec : ScenarioSpec
        The validated file content.
    controllers : tuple of ControllerConfig
        The validated controller configuration of each ``robots`` entry.
    source : str or None
        The file it came from.
    sha256 : str
        Hash of the file's bytes (of the canonical JSON for scenarios built from dicts).
    warnings : tuple of (str, str)
        ``(field path, message)`` soft problems.
    """

    spec: ScenarioSpec
    controllers: tuple[Any, ...]
    source: str | None = None
    sha256: str = ""
    warnings: tuple[Issue, ...] = field(default_factory=tuple)
    #: the world and robot groups built from it, once (see :meth:`built`); not pickled
    _built: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def built(self) -> tuple[Any, tuple[Any, ...]]:
        """The :class:`~hybridnav.geometry.World` and the :class:`RobotGroup` of each ``robots``
        entry, built on first use (validation built them already) and shared afterwards: both are
        immutable, and every simulation of the scenario reads the same ones."""
        from hybridnav.scenario._build import build_groups

        built = self._built
        if "world" not in built:
            built["world"] = build_world(self.spec.world)
        if "groups" not in built:
            built["groups"] = tuple(build_groups(self, built["world"]))
        return built["world"], built["groups"]

    def __getstate__(self) -> dict[str, Any]:
        return {name: value for name, value in self.__dict__.items() if name != "_built"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        object.__setattr__(self, "_built", {})

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def robot_names(self) -> tuple[str, ...]:
        names: list[str] = []
        for robot in self.spec.robots:
            names.extend(robot_copy_names(robot))
        return tuple(names)

    def __repr__(self) -> str:
        names = self.robot_names
        shown = ", ".join(names[:4]) + (f", ... {len(names) - 4} more" if len(names) > 4 else "")
        source = f", source={self.source!r}" if self.source else ""
        warned = f", warnings={len(self.warnings)}" if self.warnings else ""
        return f"Scenario({self.name!r}, robots=[{shown}]{source}{warned})"

    def replace_spec(self, **changes: Any) -> Scenario:
        """A new scenario with top-level spec fields replaced (re-validated)."""
        data = self.spec.model_dump(mode="python")
        data.update(changes)
        return scenario_from_dict(data, source=self.source)


def robot_copy_names(robot: RobotSpec) -> list[str]:
    """Names of a robots entry's copies: ``name`` for one, ``name_0 ... name_{N-1}`` for ``count: N``."""
    return [robot.name] if robot.count == 1 else [f"{robot.name}_{i}" for i in range(robot.count)]


#: error messages stay short whatever the input: at most this many problems, each cut to this length
_MAX_LISTED, _MAX_MESSAGE = 20, 600


def raise_issues(issues: list[Issue], file: str | None) -> None:
    """Raise one :class:`ScenarioError` for one problem, or one listing them all (at most
    20, each cut short); nothing when ``issues`` is empty."""
    if not issues:
        return
    if len(issues) == 1:
        raise ScenarioError(short_text(issues[0][1], _MAX_MESSAGE), path=issues[0][0], file=file)
    shown = [(p, short_text(m, _MAX_MESSAGE)) for p, m in issues[:_MAX_LISTED]]
    lines = [f"{len(issues)} problems:"] + [f"  {p}: {m}" if p else f"  {m}" for p, m in shown]
    if len(issues) > _MAX_LISTED:
        lines.append(f"  ... and {len(issues) - _MAX_LISTED} more")
    err = ScenarioError("\n".join(lines), file=file)
    err.issues = issues  # type: ignore[attr-defined]
    raise err


def read_yaml_file(path: str | Path, what: str = "scenario") -> tuple[Any, bytes]:
    """The YAML data of a scenario or sweep file and its bytes.

    Raises
    ------
    ScenarioError
        The file is missing, a directory, unreadable, not UTF-8 or not YAML (naming the file).
    """
    file = str(path)
    max_bytes = limit("file_bytes")
    try:
        with open(path, "rb") as fh:
            raw_bytes = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise ScenarioError("no such file", file=file) from None
    except IsADirectoryError:
        raise ScenarioError(f"is a directory, not a {what} file", file=file) from None
    except OSError as exc:
        raise ScenarioError(f"cannot be read ({exc.strerror})", file=file) from None
    if len(raw_bytes) > max_bytes:
        raise ScenarioError(f"is larger than {max_bytes} bytes (limit file_bytes; raise it with "
                            f"{LIMITS['file_bytes'].env}=N)", file=file)
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"is not UTF-8 text (a {what} file is YAML)", file=file) from None
    try:
        return load_yaml_text(text), raw_bytes
    except YamlProblem as exc:
        raise ScenarioError(str(exc), file=file) from None


def load_scenario(source: str | os.PathLike[str] | Mapping[str, Any]) -> Scenario:
    """Read and validate a scenario file, or validate an already-parsed scenario.

    Parameters
    ----------
    source : path or mapping
        The path of a YAML scenario file, or its content as a mapping (what the YAML file would
        give; the same as :func:`scenario_from_dict`).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        The file is missing, empty, not YAML, or breaks a rule; the message names the field.
    """
    if isinstance(source, Mapping):
        return scenario_from_dict(source)
    if not isinstance(source, (str, os.PathLike)):
        raise ScenarioError(f"load_scenario() takes a file path or a mapping; got {type(source).__name__}")
    data, raw_bytes = read_yaml_file(source)
    return scenario_from_file_data(data, raw_bytes, str(source))


def scenario_from_file_data(data: Any, raw_bytes: bytes, file: str) -> Scenario:
    """Validate the YAML ``data`` read from ``file`` (see :func:`read_yaml_file`); a sweep file is
    refused with a message saying how to run it."""
    if data is None:
        raise ScenarioError("is empty; a scenario needs at least 'version', 'name' and 'robots'", file=file)
    if is_sweep_data(data):
        raise ScenarioError("this is a sweep file (a scenario plus a 'sweep:' block): run it with "
                            "`hybridnav sweep run FILE --out STORE`; `hybridnav validate FILE` checks it",
                            path="sweep", file=file)
    scenario = scenario_from_dict(data, source=file)
    out = Scenario(
        spec=scenario.spec,
        controllers=scenario.controllers,
        source=file,
        sha256=hashlib.sha256(raw_bytes).hexdigest(),
        warnings=scenario.warnings,
    )
    out._built.update(scenario._built)
    return out


def as_scenario(scenario_or_path: Scenario | str | os.PathLike[str] | Mapping[str, Any]) -> Scenario:
    """A :class:`Scenario` as is, else :func:`load_scenario` of the path or mapping.

    What every function taking ``scenario_or_path`` (``simulate``, ``verify``) calls first.

    Raises
    ------
    ScenarioError
        Not a scenario, a path or a mapping, or an invalid one.
    """
    if isinstance(scenario_or_path, Scenario):
        return scenario_or_path
    if isinstance(scenario_or_path, (Mapping, str, os.PathLike)):
        return load_scenario(scenario_or_path)
    raise ScenarioError("expected a Scenario, the path of a scenario file or a mapping; "
                        f"got {type(scenario_or_path).__name__}")


def is_sweep_data(data: Any) -> bool:
    """Whether parsed YAML ``data`` is a sweep file (it has a top-level ``sweep`` key)."""
    return isinstance(data, dict) and "sweep" in data


def scenario_from_dict(data: Any, *, source: str | None = None) -> Scenario:
    """Validate an already-parsed scenario (a mapping as the YAML file would give).

    Parameters
    ----------
    data : mapping
        The scenario's keys (``version``, ``name``, ``world``, ``robots``, ``sim``...); angles may
        be numbers (radians) or strings such as ``"90 deg"``, as in a file.
    source : str, optional
        Where the data came from, for error messages and :attr:`Scenario.source`.

    Returns
    -------
    Scenario
        Its ``sha256`` hashes the canonical JSON of the validated content.

    Raises
    ------
    ScenarioError
        Every broken rule at once, each naming the field path, the rule and the value.
    """
    import json

    if not isinstance(data, Mapping):
        raise ScenarioError(
            f"must be a mapping of keys (version, name, world, robots, sim); got {type(data).__name__}",
            file=source,
        )
    raise_issues(_count_issues(data), source)
    data = dict(data)
    try:
        # a map's file is relative to the scenario file
        context = {"base_dir": str(Path(source).parent)} if source is not None else None
        spec = ScenarioSpec.model_validate(data, context=context)
    except ValidationError as exc:
        issues = issues_from_validation_error(exc, ScenarioSpec)
        # validate controllers too, to report everything at once
        issues += _controller_issues(data)[1]
        raise_issues(issues, source)
        raise  # unreachable
    controllers, issues = _controller_issues(data)
    raise_issues(issues, source)
    world = build_world(spec.world)
    issues, warnings = _cross_checks(spec, controllers, world)
    raise_issues(issues, source)
    issues, groups = _build_issues(spec, controllers, world)
    raise_issues(issues, source)
    canonical = json.dumps(spec.model_dump(mode="json"), sort_keys=True).encode()
    scenario = Scenario(
        spec=spec,
        controllers=tuple(controllers),
        source=source,
        sha256=hashlib.sha256(canonical).hexdigest(),
        warnings=tuple(warnings),
    )
    scenario._built.update(world=world, groups=tuple(groups))
    return scenario


def _count_issues(data: dict[str, Any]) -> list[Issue]:
    """Element counts above their limits (docs/limits.md), checked on the raw data before any
    per-element validation so that a huge list costs nothing but its length."""
    issues: list[Issue] = []

    def check(name: str, value: float, path: str, what: str) -> None:
        problem = check_count(name, value, what)
        if problem:
            issues.append((path, problem))

    world = data.get("world")
    obstacles = world.get("obstacles") if isinstance(world, dict) else None
    if isinstance(obstacles, list):
        check("obstacles", len(obstacles), "world.obstacles", "the number of obstacles")
        for i, obstacle in enumerate(obstacles[: limit("obstacles")]):
            polygon = obstacle.get("polygon") if isinstance(obstacle, dict) else None
            points = polygon.get("points") if isinstance(polygon, dict) else None
            if isinstance(points, list):
                check("polygon_points", len(points), f"world.obstacles[{i}].polygon.points", "the number of points")
    robots = data.get("robots")
    if not isinstance(robots, list):
        return issues
    total = len(robots)
    for i, robot in enumerate(robots[: limit("robots") + 1]):
        if not isinstance(robot, dict):
            continue
        count = robot.get("count")
        if isinstance(count, (int, float)) and not isinstance(count, bool) and math.isfinite(count) and count > 1:
            total += int(count) - 1
        sensors = robot.get("sensors")
        for j, sensor in enumerate(sensors if isinstance(sensors, list) else []):
            ring = sensor.get("range_ring") if isinstance(sensor, dict) else None
            rays = ring.get("rays") if isinstance(ring, dict) else None
            if isinstance(rays, list):
                check("rays", len(rays), f"robots[{i}].sensors[{j}].range_ring.rays", "the number of rays")
    check("robots", total, "robots", "the number of robots (copies included)")
    return issues


def _build_issues(spec: ScenarioSpec, controllers: list[Any], world: Any) -> tuple[list[Issue], list[Any]]:
    """Everything the simulator would refuse when it starts, found by building each robots entry:
    work limits, the integrator and the model, sensors a controller reads, ``period`` and ``dt``;
    and the :class:`RobotGroup` built of each entry (all of them when there is no issue)."""
    from hybridnav.scenario._build import build_group, build_sensors, group_problems

    issues: list[Issue] = []
    sim = spec.sim
    steps = sim.duration / sim.dt
    n_robots = sum(robot.count for robot in spec.robots)
    for path, problem in (("robots", check_count("robots", n_robots, "the number of robots (copies included)")),
                          ("sim.duration", check_count("robot_steps", steps * n_robots,
                                                       "duration/dt times the number of robots"))):
        if problem:
            issues.append((path, problem))
    if issues:
        return issues, []
    names = tuple(name for robot in spec.robots for name in robot_copy_names(robot))
    groups = []
    ray_steps = 0.0
    for i, (robot, cfg) in enumerate(zip(spec.robots, controllers)):
        wanted = getattr(cfg, "sensor", None)
        carried = sorted(build_sensors(robot))
        if cfg.needs_sensor and isinstance(wanted, str) and wanted not in carried:
            issues.append((f"robots[{i}].controller.sensor",
                           f"controller {cfg.type!r} reads the range sensor {short_repr(wanted)} but the robot carries "
                           f"{carried or 'none'}; add it to 'sensors' or name another one in 'sensor'"))
            continue
        try:
            group = build_group(robot, cfg, world, names)
        except ScenarioError as exc:
            issues.append((f"robots[{i}]" + (f".{exc.path}" if exc.path else ""), exc.message))
            continue
        groups.append(group)
        issues.extend(group_problems(group, sim, i))
        ray_steps += steps * robot.count * sum(len(group.sensors[name].rays) for name in group.controller.sensors)
    problem = check_count("ray_steps", ray_steps, "steps times robots times the rays they read")
    if problem:
        issues.append(("sim.duration", problem))
    return issues, groups


def _controller_issues(data: dict[str, Any]) -> tuple[list[Any], list[Issue]]:
    from hybridnav.controllers import CONTROLLERS

    configs: list[Any] = []
    issues: list[Issue] = []
    robots = data.get("robots")
    if not isinstance(robots, list):
        return configs, issues
    for i, robot in enumerate(robots):
        if not isinstance(robot, dict) or not isinstance(robot.get("controller"), dict):
            continue
        raw = robot["controller"]
        prefix: tuple[Any, ...] = ("robots", i, "controller")
        kind = raw.get("type")
        if kind is None:
            issues.append((format_path(prefix + ("type",)), f"required key is missing; one of: {', '.join(sorted(CONTROLLERS))}"))
            continue
        cls = CONTROLLERS.get(kind) if isinstance(kind, str) else None
        if cls is None:
            known = [name for name in CONTROLLERS if not name.startswith("test_")]
            close = difflib.get_close_matches(short_text(str(kind), 60), known, n=3, cutoff=0.5)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            issues.append((format_path(prefix + ("type",)),
                           f"unknown controller type {short_repr(kind)}{hint} (known: {', '.join(sorted(known))})"))
            continue
        try:
            configs.append(cls.model_validate(raw))
        except ValidationError as exc:
            issues.extend(issues_from_validation_error(exc, cls, prefix))
    return configs, issues


def _cross_checks(spec: ScenarioSpec, controllers: list[Any], world: Any) -> tuple[list[Issue], list[Issue]]:
    """Checks across fields: names, leaders, start and goal against obstacles; and warnings."""
    from hybridnav.scenario._build import robot_radius, start_clearance

    issues: list[Issue] = []
    warnings: list[Issue] = []
    names: set[str] = set()
    for i, robot in enumerate(spec.robots):
        copies = robot_copy_names(robot)
        repeated = next((name for name in copies if name in names), None)
        if repeated is not None:
            issues.append((f"robots[{i}].name", f"robot names must be unique; {short_repr(repeated)} appears twice"))
        names.update(copies)
        if abs(robot.start[2]) > 2 * math.pi:
            warnings.append((f"robots[{i}].start[2]",
                             f"heading {robot.start[2]:g} rad is more than 2*pi: probably degrees (write '{robot.start[2]:g} deg')"))
        if robot.model == "diffdrive" and robot.wheels is None and robot.preset is None:
            issues.append((f"robots[{i}].wheels", "a diffdrive robot needs 'wheels' {radius, track, speed_max} or a 'preset'"))
        if robot.model != "diffdrive" and robot.wheels is not None:
            issues.append((f"robots[{i}].wheels", f"only a diffdrive robot has wheels; model is {robot.model!r}"))
        if robot.model != "dynamic_unicycle" and (robot.mass is not None or robot.inertia is not None):
            issues.append((f"robots[{i}].mass", f"'mass' and 'inertia' belong to model dynamic_unicycle; model is {robot.model!r}"))
        if robot.count > 1 and robot.start_box is None:
            warnings.append((f"robots[{i}].count", "copies without 'start_box' all start at the same pose"))
        if robot.count == 1 and robot.start_box is not None:
            warnings.append((f"robots[{i}].start_box", "has no effect with count: 1 (copies are drawn from it; "
                             "a single robot starts at 'start')"))
    for i, (robot, cfg) in enumerate(zip(spec.robots, controllers)):
        for path, message in cfg.warnings():
            warnings.append((f"robots[{i}].controller" + (f".{path}" if path else ""), message))
        leader = getattr(cfg, "leader", None)
        if leader is not None and leader not in names:
            close = difflib.get_close_matches(leader, sorted(names)[:1000], n=2)
            hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            issues.append((f"robots[{i}].controller.leader", f"no robot named {short_repr(leader)}{hint}"))
        if getattr(cfg, "needs_sensor", False) and not robot.sensors and robot.preset is None:
            issues.append((f"robots[{i}].sensors", f"controller {cfg.type!r} reads range sensors; give 'sensors' or a 'preset'"))
    if issues:
        return issues, warnings
    cycle = _leader_cycle(spec, controllers)
    if cycle:
        issues.append(("robots", f"leaders form a cycle: {' -> '.join(cycle)}"))
    import numpy as np

    for i, (robot, cfg) in enumerate(zip(spec.robots, controllers)):
        radius = robot_radius(robot)
        clearance, owner = start_clearance(world, np.array([robot.start[:2]], dtype=float), radius)
        if clearance[0] < 0:
            issues.append((f"robots[{i}].start",
                           f"the robot's body (radius {radius:g}) at {list(robot.start[:2])} overlaps obstacle "
                           f"{world.obstacle_ids[owner[0]]!r} (clearance {clearance[0]:.3g} m)"))
        goal = cfg.goal_point()
        if goal is not None:
            d, owner = start_clearance(world, np.array([goal], dtype=float), 0.0)
            if d[0] < 0:
                issues.append((f"robots[{i}].controller.goal",
                               f"the goal {list(goal)} lies inside obstacle {world.obstacle_ids[owner[0]]!r}"))
    if not issues:
        warnings += _start_overlap_warnings(spec, world)
    return issues, warnings


#: at most this many start-overlap warnings between robots entries
_MAX_PAIR_WARNINGS = 10


def _start_overlap_warnings(spec: ScenarioSpec, world: Any) -> list[Issue]:
    """Warnings for starts that may overlap: copies of one entry drawn from a small ``start_box``,
    a start box reaching an obstacle, and entries whose start regions (box plus body) meet."""
    import numpy as np

    from hybridnav.scenario._build import robot_radius, start_clearance

    warnings: list[Issue] = []
    radii = np.array([robot_radius(robot) for robot in spec.robots])
    centres = np.array([robot.start[:2] for robot in spec.robots], dtype=float)
    half = np.array([[robot.start_box.x, robot.start_box.y] if robot.start_box is not None and robot.count > 1
                     else [0.0, 0.0] for robot in spec.robots])
    for i, robot in enumerate(spec.robots):
        if robot.count < 2 or robot.start_box is None:
            continue
        pairs = robot.count * (robot.count - 1) / 2
        expected = pairs * _close_pair_probability(2 * radii[i], half[i])
        if expected >= 0.01:
            warnings.append((f"robots[{i}].start_box",
                             f"copies may start overlapping each other: {robot.count} bodies of radius {radii[i]:g} "
                             f"drawn from a {2 * half[i][0]:g} m x {2 * half[i][1]:g} m box overlap in about "
                             f"{expected:.3g} pairs per run on average; widen start_box or lower count"))
        reach = radii[i] + float(np.hypot(*half[i]))
        clearance, owner = start_clearance(world, centres[i:i + 1], reach)
        if clearance[0] < 0:
            warnings.append((f"robots[{i}].start_box",
                             f"copies drawn from start_box may start overlapping obstacle "
                             f"{world.obstacle_ids[owner[0]]!r}; shrink the box or move 'start'"))
    gap = np.abs(centres[:, None, :] - centres[None, :, :]) - half[:, None, :] - half[None, :, :]
    near = np.all(gap < (radii[:, None] + radii[None, :])[..., None], axis=-1)
    first, second = np.nonzero(np.triu(near, k=1))
    for i, j in list(zip(first.tolist(), second.tolist()))[:_MAX_PAIR_WARNINGS]:
        warnings.append((f"robots[{j}].start", f"may start overlapping robots[{i}] "
                         f"({spec.robots[i].name!r}): their bodies and start boxes meet"))
    return warnings


def _close_pair_probability(distance: float, half_widths: Any) -> float:
    """Probability that two points drawn uniformly from the box ``+-half_widths`` are closer than
    ``distance`` (the disc area over the square's, on the difference's triangular densities)."""
    square = 1.0
    for h in half_widths:
        ratio = distance / (2 * h) if h > 0 else math.inf
        square *= 1.0 if ratio >= 1 else 1.0 - (1.0 - ratio) ** 2
    return min(1.0, math.pi / 4 * square)


def _leader_cycle(spec: ScenarioSpec, controllers: list[Any]) -> list[str]:
    leader_of: dict[str, str] = {}
    for robot, cfg in zip(spec.robots, controllers):
        leader = getattr(cfg, "leader", None)
        if leader is not None:
            for name in robot_copy_names(robot):
                leader_of[name] = leader
    for start in leader_of:
        seen = [start]
        node = start
        while node in leader_of:
            node = leader_of[node]
            if node in seen:
                return seen[seen.index(node):] + [node]
            seen.append(node)
    return []
