"""The sweep file: a scenario plus a ``sweep:`` block saying what varies and how (docs/sweeps.md).

A campaign is the Cartesian product of the *grid* factors (``values``, ``grid``), times
``sweep.variants`` random draws of the *variant-level* random factors (obstacles, gains, random
obstacle fields), times ``sweep.samples`` runs per variant. Factors on robot start poses
(``robots[i].start``...) vary per run: runs of one variant share their world and gains and are
simulated together in batches. Everything is seeded: a run's values depend only on its id.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError, field_validator, model_validator

from hybridnav.errors import ScenarioError
from hybridnav.limits import check_count, short_repr
from hybridnav.fields import StrictModel, parse_angle

__all__ = [
    "Campaign",
    "Factor",
    "GridRange",
    "NormalDist",
    "RandomObstacles",
    "SweepSpec",
    "UniformDist",
    "BoxDist",
    "load_sweep",
    "sweep_from_file_data",
    "parse_path",
    "sweep_from_dict",
]

_DISTRIBUTIONS = ("values", "grid", "uniform", "box", "normal", "random_obstacles")


def _number(value: Any) -> Any:
    return parse_angle(value)


Number = Annotated[float, BeforeValidator(_number), Field(allow_inf_nan=False)]
Numbers = Number | list[Number]


class GridRange(StrictModel):
    """``num`` evenly spaced values from ``start`` to ``stop`` (inclusive), linear or logarithmic."""

    start: Number
    stop: Number
    num: int = Field(ge=1)
    scale: Literal["linear", "log"] = "linear"

    @model_validator(mode="after")
    def _positive_for_log(self) -> GridRange:
        if self.scale == "log" and (self.start <= 0 or self.stop <= 0):
            raise ValueError(f"a log grid needs start and stop > 0, got {self.start} and {self.stop}")
        return self

    def points(self) -> list[float]:
        if self.scale == "log":
            return [float(v) for v in np.geomspace(self.start, self.stop, self.num)]
        return [float(v) for v in np.linspace(self.start, self.stop, self.num)]


class UniformDist(StrictModel):
    """Uniform in the box ``[low, high]`` (numbers, or lists as long as the varied value)."""

    low: Numbers
    high: Numbers


class BoxDist(StrictModel):
    """Uniform in ``center ± half_widths``; ``center`` defaults to the scenario's value."""

    half_widths: Numbers
    center: Numbers | None = None


class NormalDist(StrictModel):
    """Gaussian with standard deviation ``std`` around ``mean`` (default: the scenario's value)."""

    std: Numbers
    mean: Numbers | None = None


Vec2 = tuple[Number, Number]


class RandomObstacles(StrictModel):
    """A random obstacle field appended to ``world.obstacles`` (drawn once per variant).

    Obstacles never cover a robot's start (its body plus ``margin``) or a goal (plus ``margin``).
    """

    count: int = Field(ge=1, le=10_000)
    region: tuple[Vec2, Vec2]
    shape: Literal["circle", "square", "mixed"] = "circle"
    size: Number | tuple[Number, Number] = Field(description="radius (circle) or half side (square)")
    rotate: bool = True
    margin: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.05
    min_gap: Annotated[float, Field(allow_inf_nan=False)] | None = None

    @field_validator("region")
    @classmethod
    def _ordered(cls, region: Any) -> Any:
        (x0, y0), (x1, y1) = region
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"region must be [[x_min, y_min], [x_max, y_max]] with min < max, got {region}")
        return region

    @field_validator("size")
    @classmethod
    def _positive(cls, size: Any) -> Any:
        lo, hi = (size, size) if isinstance(size, (int, float)) else size
        if not (0 < lo <= hi):
            raise ValueError(f"size must be > 0 (or [low, high] with 0 < low <= high), got {size}")
        return size

    @property
    def size_range(self) -> tuple[float, float]:
        size = self.size
        return (float(size), float(size)) if isinstance(size, (int, float)) else (float(size[0]), float(size[1]))


class Factor(StrictModel):
    """One entry of ``sweep.vary``: a ``path`` into the scenario and exactly one way to vary it."""

    path: str | None = None
    name: str | None = None
    values: list[Any] | None = Field(default=None, min_length=1)
    grid: GridRange | None = None
    uniform: UniformDist | None = None
    box: BoxDist | None = None
    normal: NormalDist | None = None
    random_obstacles: RandomObstacles | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> Factor:
        given = [k for k in _DISTRIBUTIONS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"a vary entry needs exactly one of {', '.join(_DISTRIBUTIONS)}"
                             + (f"; got {given}" if given else ""))
        if self.random_obstacles is None and self.path is None:
            raise ValueError(f"a vary entry with {given[0]!r} needs 'path' (e.g. robots[0].controller.gains.K)")
        if self.random_obstacles is not None and self.path is not None:
            raise ValueError("'random_obstacles' adds obstacles to world.obstacles; it takes no 'path'")
        if self.path is not None:
            parse_path(self.path)  # raises ValueError with the reason
        return self

    @property
    def kind(self) -> str:
        return next(k for k in _DISTRIBUTIONS if getattr(self, k) is not None)

    @property
    def is_grid(self) -> bool:
        return self.kind in ("values", "grid")

    def grid_points(self) -> list[Any]:
        if self.values is not None:
            return list(self.values)
        if self.grid is None:
            raise TypeError(f"a {self.kind!r} factor has no grid points")
        return self.grid.points()


class SweepSpec(StrictModel):
    """The ``sweep:`` block."""

    vary: list[Factor] = Field(min_length=1)
    samples: int = Field(default=1, ge=1, le=100_000_000)
    variants: int = Field(default=1, ge=1, le=10_000_000)
    seed: int | None = Field(default=None, ge=0)
    batch_size: int | None = Field(default=None, ge=1, le=1_000_000)
    reject_overlapping_starts: bool = True


# ---------------------------------------------------------------------------- paths

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def parse_path(path: str) -> tuple[str | int, ...]:
    """``robots[0].controller.gains.K`` -> ``('robots', 0, 'controller', 'gains', 'K')``.

    Raises
    ------
    ValueError
        When ``path`` is not a dotted path with ``[index]`` parts.
    """
    parts: list[str | int] = []
    pos = 0
    text = path.strip()
    if not text:
        raise ValueError("path is empty")
    while pos < len(text):
        if parts and text[pos] == ".":
            pos += 1
        m = _TOKEN.match(text, pos)
        if m is None or (m.group(1) is not None and parts and text[pos - 1] != "."):
            raise ValueError(f"cannot read path {short_repr(path)} at character {pos + 1}: "
                             "write names joined by dots and [index] for list items, e.g. robots[0].start")
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if not isinstance(parts[0], str):
        raise ValueError(f"path {short_repr(path)} must start with a key such as 'robots' or 'world'")
    return tuple(parts)


def format_path(parts: tuple[str | int, ...]) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else ("." if out else "") + p
    return out


def get_path(data: Any, parts: tuple[str | int, ...]) -> Any:
    """The value at ``parts`` or raise ``LookupError`` naming the first missing part."""
    node = data
    for i, part in enumerate(parts):
        where = format_path(parts[: i + 1])
        if isinstance(part, int):
            if not isinstance(node, list):
                raise LookupError(f"{format_path(parts[:i]) or 'the scenario'} is not a list, so {where} does not exist")
            if part >= len(node):
                raise LookupError(f"{where} does not exist ({format_path(parts[:i])} has {len(node)} entries)")
            node = node[part]
        else:
            if not isinstance(node, dict) or part not in node:
                raise LookupError(f"{where} is not set in the scenario")
            node = node[part]
    return node


def set_path(data: Any, parts: tuple[str | int, ...], value: Any) -> None:
    """Set ``value`` at ``parts`` in place, creating missing mappings (e.g. an omitted ``gains``)."""
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise LookupError(f"{format_path(parts[: i + 1])} does not exist")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise LookupError(f"{format_path(parts[:i])} is not a mapping")
            if node.get(part) is None:
                if isinstance(nxt, int):
                    raise LookupError(f"{format_path(parts[: i + 1])} is not set in the scenario")
                node[part] = {}
            node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise LookupError(f"{format_path(parts)} does not exist")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise LookupError(f"{format_path(parts[:-1])} is not a mapping")
        node[last] = value


# ---------------------------------------------------------------------------- campaign


@dataclass(frozen=True)
class Campaign:
    """A validated sweep: the base scenario, the factors and the run layout.

    Run ``r`` belongs to variant ``r // runs_per_variant``; variant ``v`` is grid point
    ``v // variants`` of the world factors and random draw ``v % variants``. Within a variant, run
    ``r % runs_per_variant`` is start-grid point ``// samples`` and Monte Carlo sample ``% samples``.

    Attributes
    ----------
    scenario : dict
        The scenario as written (the sweep's values are substituted into copies of it).
    resolved : dict
        The validated scenario with every default filled in (the values a factor starts from).
    sweep : SweepSpec
    keys : tuple of str
        The ``params`` key of each factor (its ``name``, its path, or ``random_obstacles``).
    source : str or None
    sha256 : str
        Identity of the campaign (scenario and sweep, without ``batch_size``): a store made by one
        campaign is never resumed by another.
    robot_radii : tuple of float
        Body radius of each robots entry.
    robot_counts : tuple of int
        Copies of each robots entry.
    robot_names : tuple of str
        Every robot's name (copies expanded), in the simulator's order.
    goals : tuple of (x, y)
        Every controller goal point.
    paths : tuple of tuple or None
        Each factor's parsed ``path`` (None for ``random_obstacles``).
    warnings : tuple of (str, str)
        ``(field path, message)`` soft problems of the base scenario.
    """

    scenario: dict[str, Any]
    resolved: dict[str, Any]
    sweep: SweepSpec
    keys: tuple[str, ...]
    source: str | None
    sha256: str
    robot_radii: tuple[float, ...]
    robot_counts: tuple[int, ...]
    robot_names: tuple[str, ...]
    goals: tuple[tuple[float, float], ...]
    paths: tuple[tuple[str | int, ...] | None, ...] = field(default=())
    warnings: tuple[tuple[str, str], ...] = field(default=())

    @property
    def seed(self) -> int:
        return int(self.sweep.seed if self.sweep.seed is not None else self.resolved["sim"]["seed"])

    @property
    def name(self) -> str:
        return str(self.scenario.get("name", ""))

    def is_start_factor(self, index: int) -> bool:
        """Does factor ``index`` vary a robot's start pose (so it varies per run)?"""
        parts = self.paths[index]
        return parts is not None and len(parts) >= 3 and parts[0] == "robots" and parts[2] == "start"

    @property
    def world_grid(self) -> tuple[int, ...]:
        """Indices of the grid factors that change the world or gains (one batch per point)."""
        return tuple(i for i, f in enumerate(self.sweep.vary) if f.is_grid and not self.is_start_factor(i))

    @property
    def start_grid(self) -> tuple[int, ...]:
        """Indices of the grid factors on start poses (varied within a batch)."""
        return tuple(i for i, f in enumerate(self.sweep.vary) if f.is_grid and self.is_start_factor(i))

    @property
    def n_world_points(self) -> int:
        return math.prod(len(self.sweep.vary[i].grid_points()) for i in self.world_grid)

    @property
    def n_start_points(self) -> int:
        return math.prod(len(self.sweep.vary[i].grid_points()) for i in self.start_grid)

    @property
    def n_variants(self) -> int:
        return self.n_world_points * self.sweep.variants

    @property
    def runs_per_variant(self) -> int:
        return self.n_start_points * self.sweep.samples

    @property
    def total_runs(self) -> int:
        return self.n_variants * self.runs_per_variant

    def describe(self) -> str:
        parts = []
        if self.world_grid:
            parts.append(f"{self.n_world_points} grid points")
        if self.sweep.variants > 1:
            parts.append(f"{self.sweep.variants} random variants" + (" each" if self.world_grid else ""))
        parts.append(f"{self.runs_per_variant} runs per variant")
        return f"{self.total_runs} runs ({', '.join(parts)})"


def _split_grid_index(index: int, sizes: list[int]) -> list[int]:
    """Mixed-radix digits of ``index`` (last factor fastest)."""
    out = []
    for size in reversed(sizes):
        out.append(index % size)
        index //= size
    return list(reversed(out))


def grid_values(campaign: Campaign, indices: tuple[int, ...], point: int) -> dict[int, Any]:
    """The value of each grid factor in ``indices`` at grid point ``point``."""
    sizes = [len(campaign.sweep.vary[i].grid_points()) for i in indices]
    digits = _split_grid_index(point, sizes)
    return {i: campaign.sweep.vary[i].grid_points()[d] for i, d in zip(indices, digits)}


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def _issues(exc: ValidationError, prefix: tuple[Any, ...]) -> list[tuple[str, str]]:
    from hybridnav.scenario import issues_from_validation_error

    return issues_from_validation_error(exc, SweepSpec, prefix)


def raise_issues(issues: list[tuple[str, str]], file: str | None) -> None:
    """The scenario loader's :func:`~hybridnav.scenario.raise_issues` (imported when needed)."""
    from hybridnav.scenario import raise_issues as raise_scenario_issues

    raise_scenario_issues(issues, file)


def load_sweep(path: str | Path) -> Campaign:
    """Read and validate a sweep file (a scenario with a ``sweep:`` block, docs/sweeps.md).

    A top-level ``scenario: FILE`` (relative to the sweep file) may stand in for the scenario keys.

    Raises
    ------
    ScenarioError
        The file is missing or breaks a rule; the message names the field (``sweep.vary[0].path``).
    """
    from hybridnav.scenario import read_yaml_file

    data, _ = read_yaml_file(path, "sweep")
    return sweep_from_file_data(data, path)


def sweep_from_file_data(data: Any, path: str | Path) -> Campaign:
    """Validate the YAML ``data`` read from the sweep file ``path`` (see :func:`load_sweep`)."""
    from hybridnav.scenario import read_yaml_file

    path = Path(path)
    file = str(path)
    if isinstance(data, dict) and isinstance(data.get("scenario"), str):
        data = dict(data)
        scenario_file = (path.parent / data.pop("scenario")).resolve()
        try:
            scenario_data, _ = read_yaml_file(scenario_file)
        except ScenarioError as exc:
            raise ScenarioError(f"the scenario file {exc}", path="scenario", file=file) from None
        if not isinstance(scenario_data, dict):
            raise ScenarioError(f"{scenario_file} is not a scenario mapping", path="scenario", file=file)
        extra = sorted(set(data) - {"sweep"})
        if extra:
            raise ScenarioError(f"with 'scenario: FILE' only 'sweep' may be given beside it; got {extra}",
                                path=extra[0], file=file)
        data = {**scenario_data, "sweep": data.get("sweep")}
    return sweep_from_dict(data, source=file)


def sweep_from_dict(data: Any, *, source: str | None = None) -> Campaign:
    """Validate an already-parsed sweep file (scenario keys plus ``sweep``)."""
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.scenario import robot_radius

    if not isinstance(data, dict):
        raise ScenarioError(f"a sweep file is a mapping (a scenario plus 'sweep'); got {type(data).__name__}",
                            file=source)
    if "sweep" not in data or data["sweep"] is None:
        raise ScenarioError("required key is missing: a sweep file is a scenario plus a 'sweep:' block "
                            "(see docs/sweeps.md)", path="sweep", file=source)
    raise_issues(_value_count_issues(data["sweep"]), source)
    raw = copy.deepcopy({k: v for k, v in data.items() if k != "sweep"})
    try:
        sweep = SweepSpec.model_validate(data["sweep"])
    except ValidationError as exc:
        raise_issues(_issues(exc, ("sweep",)), source)
        raise  # unreachable
    base = scenario_from_dict(raw, source=source)
    resolved = base.spec.model_dump(mode="json")
    for robot, cfg in zip(resolved["robots"], base.controllers):
        robot["controller"] = cfg.model_dump(mode="json")
    keys: list[str] = []
    paths: list[tuple[str | int, ...] | None] = []
    issues: list[tuple[str, str]] = []
    for i, factor in enumerate(sweep.vary):
        key = factor.name or (factor.path if factor.path is not None else "random_obstacles")
        parts = parse_path(factor.path) if factor.path is not None else None
        paths.append(parts)
        if key in keys:
            issues.append((f"sweep.vary[{i}]", f"{short_repr(key)} is varied twice; give one of them a 'name'"
                           if factor.name is None else f"name {short_repr(key)} is used twice"))
        keys.append(key)
    for i, parts in enumerate(paths):
        for j, other in enumerate(paths[:i]):
            if parts is not None and other is not None and (parts[: len(other)] == other or other[: len(parts)] == parts):
                issues.append((f"sweep.vary[{i}].path", f"{format_path(parts)} overlaps sweep.vary[{j}].path "
                               f"({format_path(other)}); vary each value once"))
    if issues:
        raise_issues(issues, source)
    canonical = _canonical({"scenario": raw, "sweep": sweep.model_dump(mode="json", exclude={"batch_size"})})
    goals = tuple(tuple(float(c) for c in g) for g in (cfg.goal_point() for cfg in base.controllers) if g is not None)
    campaign = Campaign(
        scenario=raw, resolved=resolved, sweep=sweep, keys=tuple(keys), source=source,
        sha256=hashlib.sha256(canonical.encode()).hexdigest(),
        robot_radii=tuple(robot_radius(r) for r in base.spec.robots),
        robot_counts=tuple(r.count for r in base.spec.robots), robot_names=tuple(base.robot_names), goals=goals,
        paths=tuple(paths),
        warnings=base.warnings,
    )
    raise_issues(_size_issues(campaign), source)
    from hybridnav.campaign._sampling import check_campaign

    check_campaign(campaign)
    return campaign


def _value_count_issues(sweep: Any) -> list[tuple[str, str]]:
    """``values`` lists and ``grid.num`` above the limit ``sweep_values``, found before they are
    validated."""
    vary = sweep.get("vary") if isinstance(sweep, dict) else None
    issues = []
    for i, factor in enumerate(vary if isinstance(vary, list) else []):
        if not isinstance(factor, dict):
            continue
        values, grid = factor.get("values"), factor.get("grid")
        num = grid.get("num") if isinstance(grid, dict) else None
        if isinstance(values, list):
            problem = check_count("sweep_values", len(values), "the number of values")
            if problem:
                issues.append((f"sweep.vary[{i}].values", problem))
        if isinstance(num, (int, float)) and not isinstance(num, bool):
            problem = check_count("sweep_values", num, "grid.num")
            if problem:
                issues.append((f"sweep.vary[{i}].grid.num", problem))
    return issues


def _size_issues(campaign: Campaign) -> list[tuple[str, str]]:
    """The campaign's variants and runs against the limits ``sweep_variants`` and ``sweep_runs``."""
    checks = (("sweep.variants", check_count("sweep_variants", campaign.n_variants,
                                             "the number of variants (world grid points x variants)")),
              ("sweep.samples", check_count("sweep_runs", campaign.total_runs,
                                            "the number of runs (grid points x variants x samples)")))
    return [(path, problem) for path, problem in checks if problem]
