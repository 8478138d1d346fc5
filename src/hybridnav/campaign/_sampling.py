"""Seeded sampling of a campaign: variants (world and gains) and per-run start poses.

Every value depends only on the campaign's seed and the variant or run id: variant ``v`` draws from
``SeedSequence(seed, spawn_key=(1, v))`` and run ``r`` from ``SeedSequence(seed, spawn_key=(2, r))``
(the simulator's own noise stream for run ``r`` is ``spawn_key=(r,)``), so a run gets the same
values in any batch, on any engine, and when a campaign is resumed.
"""

from __future__ import annotations

import copy
import difflib
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybridnav.campaign._spec import (
    Campaign,
    Factor,
    RandomObstacles,
    format_path,
    get_path,
    grid_values,
    raise_issues,
    set_path,
)
from hybridnav.campaign._streams import RunStreams
from hybridnav.errors import ScenarioError
from hybridnav.limits import short_repr
from hybridnav.fields import parse_angle

__all__ = ["Variant", "build_variant", "cached_variant", "check_campaign", "sample_starts", "variant_of_run", "run_rng", "variant_rng"]

_VARIANT_STREAM = 1
_RUN_STREAM = 2
#: attempts at a variant whose random values give an invalid scenario, and at a free start pose
MAX_ATTEMPTS = 100


def variant_rng(campaign: Campaign, variant: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(campaign.seed, spawn_key=(_VARIANT_STREAM, variant)))


def run_rng(campaign: Campaign, run_id: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(campaign.seed, spawn_key=(_RUN_STREAM, run_id)))


def variant_of_run(campaign: Campaign, run_id: int) -> int:
    return run_id // campaign.runs_per_variant


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    return value


def _angles_to_numbers(value: Any) -> Any:
    """``"30 deg"`` -> radians, recursively; other values unchanged."""
    if isinstance(value, str):
        try:
            return float(parse_angle(value))
        except ValueError:
            return value
    if isinstance(value, (list, tuple)):
        return [_angles_to_numbers(v) for v in value]
    return value


# ---------------------------------------------------------------------------- drawing


def _as_array(value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    try:
        return np.broadcast_to(arr, shape).astype(float)
    except ValueError:
        raise ValueError(f"{where} has {arr.size} values but the varied value has shape {list(shape) or 'scalar'}") from None


@dataclass(frozen=True)
class _Distribution:
    """A random factor's parameters as arrays shaped like the varied value: ``offset + scale * draw``
    with ``draw`` uniform on [-1, 1] or standard normal."""

    normal: bool
    offset: np.ndarray
    scale: np.ndarray

    @classmethod
    def of(cls, factor: Factor, base: np.ndarray) -> _Distribution:
        shape = base.shape
        if factor.uniform is not None:
            low = _as_array(factor.uniform.low, shape, "uniform.low")
            high = _as_array(factor.uniform.high, shape, "uniform.high")
            return cls(False, (low + high) / 2, (high - low) / 2)
        if factor.box is not None:
            center = base if factor.box.center is None else _as_array(factor.box.center, shape, "box.center")
            return cls(False, center.astype(float), _as_array(factor.box.half_widths, shape, "box.half_widths"))
        if factor.normal is not None:
            mean = base if factor.normal.mean is None else _as_array(factor.normal.mean, shape, "normal.mean")
            return cls(True, mean.astype(float), _as_array(factor.normal.std, shape, "normal.std"))
        raise TypeError(f"factor of kind {factor.kind!r} is not random")

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        """One draw shaped like the value."""
        size = self.offset.shape
        unit = rng.standard_normal(size=size) if self.normal else rng.uniform(-1.0, 1.0, size=size)
        return self.offset + unit * self.scale

    def draw_streams(self, streams: RunStreams, rows: np.ndarray, copies: int) -> np.ndarray:
        """:meth:`draw` with ``copies`` from each stream in ``rows``: ``(len(rows), copies) + shape``."""
        size = (copies, *self.offset.shape)
        unit = streams.standard_normal(rows, size) if self.normal else streams.uniform(rows, size)
        return self.offset + unit * self.scale


def _draw(factor: Factor, base: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One draw of a random factor, shaped like ``base``."""
    return _Distribution.of(factor, base).draw(rng)


def _check_distribution(factor: Factor, base: np.ndarray) -> None:
    """Raise ValueError when the distribution's parameters do not fit ``base``'s shape or are bad."""
    shape = base.shape
    if factor.uniform is not None:
        low = _as_array(factor.uniform.low, shape, "uniform.low")
        high = _as_array(factor.uniform.high, shape, "uniform.high")
        if np.any(low > high):
            raise ValueError(f"uniform.low must not exceed uniform.high; got {low.tolist()} and {high.tolist()}")
    elif factor.box is not None:
        half = _as_array(factor.box.half_widths, shape, "box.half_widths")
        if factor.box.center is not None:
            _as_array(factor.box.center, shape, "box.center")
        if np.any(half < 0):
            raise ValueError(f"box.half_widths must be >= 0; got {half.tolist()}")
    elif factor.normal is not None:
        std = _as_array(factor.normal.std, shape, "normal.std")
        if factor.normal.mean is not None:
            _as_array(factor.normal.mean, shape, "normal.mean")
        if np.any(std < 0):
            raise ValueError(f"normal.std must be >= 0; got {std.tolist()}")


def random_obstacle_field(spec: RandomObstacles, rng: np.random.Generator, keep_out: np.ndarray,
                          first_id: int) -> list[dict[str, Any]]:
    """Draw ``spec.count`` obstacles in ``spec.region`` clear of the ``keep_out`` discs.

    Each obstacle takes the first free one of up to 1024 candidates drawn in blocks of 256.

    Parameters
    ----------
    keep_out : ndarray of shape (K, 3)
        ``x, y, radius`` of discs (robot bodies at their starts, goals) no obstacle may touch.
    first_id : int
        Obstacles get ids ``random<first_id>``, ``random<first_id + 1>``...

    Raises
    ------
    ValueError
        When no free place is found for an obstacle.
    """
    (x0, y0), (x1, y1) = spec.region
    lo, hi = spec.size_range
    block = 256
    placed = np.zeros((0, 3))  # x, y, bounding radius
    out: list[dict[str, Any]] = []
    for k in range(spec.count):
        for _ in range(4):
            centers = rng.uniform((x0, y0), (x1, y1), size=(block, 2))
            sizes = rng.uniform(lo, hi, size=block) if hi > lo else np.full(block, lo)
            if spec.shape == "mixed":
                circle = rng.random(block) < 0.5
            else:
                circle = np.full(block, spec.shape == "circle")
            phis = rng.uniform(0.0, 0.5 * math.pi, size=block) if spec.rotate else np.zeros(block)
            bounds = np.where(circle, sizes, sizes * math.sqrt(2.0))
            free = np.ones(block, bool)
            if keep_out.size:
                gaps = np.hypot(centers[:, None, 0] - keep_out[None, :, 0], centers[:, None, 1] - keep_out[None, :, 1])
                free &= (gaps >= bounds[:, None] + keep_out[None, :, 2] + spec.margin).all(axis=1)
            if spec.min_gap is not None and len(placed):
                gaps = np.hypot(centers[:, None, 0] - placed[None, :, 0], centers[:, None, 1] - placed[None, :, 1])
                free &= (gaps >= bounds[:, None] + placed[None, :, 2] + spec.min_gap).all(axis=1)
            if free.any():
                j = int(np.argmax(free))
                break
        else:
            raise ValueError(f"found no free place for random obstacle {k + 1} of {spec.count} in {4 * block} "
                             "attempts (region too small or too crowded around starts and goals)")
        cx, cy = (float(c) for c in centers[j])
        size = float(sizes[j])
        placed = np.vstack([placed, (cx, cy, bounds[j])])
        oid = f"random{first_id + k}"
        if circle[j]:
            out.append({"circle": {"center": [cx, cy], "radius": size}, "id": oid})
        else:
            c, s_ = math.cos(phis[j]), math.sin(phis[j])
            corners = [(1, 1), (-1, 1), (-1, -1), (1, -1)]
            pts = [[cx + size * (c * a - s_ * b), cy + size * (s_ * a + c * b)] for a, b in corners]
            out.append({"polygon": {"points": pts}, "id": oid})
    return out


# ---------------------------------------------------------------------------- variants


@dataclass(frozen=True)
class Variant:
    """One world-and-gains variant of a campaign, shared by its runs.

    Attributes
    ----------
    index : int
    scenario : Scenario or None
        The validated scenario (``None`` when no valid one was drawn: see ``error``).
    data : dict
        The scenario dict it was validated from.
    params : dict
        Variant-level varied values by factor key (JSON-able).
    error : str or None
        Why no valid scenario could be made for this variant.
    """

    index: int
    scenario: Any
    data: dict[str, Any]
    params: dict[str, Any]
    error: str | None = None

    @property
    def sha256(self) -> str:
        return self.scenario.sha256 if self.scenario is not None else ""


def _keep_out(campaign: Campaign, data: dict[str, Any]) -> np.ndarray:
    discs = []
    for robot, radius in zip(campaign.resolved["robots"], campaign.robot_radii):
        start = robot["start"]
        discs.append((float(start[0]), float(start[1]), float(radius)))
    for gx, gy in campaign.goals:
        discs.append((gx, gy, 0.0))
    return np.array(discs, float).reshape(-1, 3)


def _variant_data(campaign: Campaign, index: int, rng: np.random.Generator) -> tuple[dict[str, Any], dict[str, Any]]:
    data = copy.deepcopy(campaign.scenario)
    params: dict[str, Any] = {}
    point = index // campaign.sweep.variants
    values = grid_values(campaign, campaign.world_grid, point)
    n_random_obstacles = 0
    for i, factor in enumerate(campaign.sweep.vary):
        if campaign.is_start_factor(i):
            continue
        key = campaign.keys[i]
        parts = campaign.paths[i] or ()
        if factor.is_grid:
            value = values[i]
        elif factor.random_obstacles is not None:
            world = data.setdefault("world", {}) or {}
            data["world"] = world
            obstacles = world.setdefault("obstacles", []) or []
            world["obstacles"] = obstacles
            field = random_obstacle_field(factor.random_obstacles, rng, _keep_out(campaign, data),
                                          first_id=n_random_obstacles)
            n_random_obstacles += len(field)
            obstacles.extend(field)
            params[key] = field
            continue
        else:
            base = np.asarray(get_path(campaign.resolved, parts), dtype=float)
            value = _jsonable(_draw(factor, base, rng))
        set_path(data, parts, copy.deepcopy(value))
        params[key] = _jsonable(_angles_to_numbers(value))
    return data, params


def build_variant(campaign: Campaign, index: int) -> Variant:
    """The scenario of variant ``index``: grid values set, variant-level random values drawn.

    When random values make the scenario invalid (an obstacle on a start, a gain out of range)
    the variant is drawn again from the same stream, up to :data:`MAX_ATTEMPTS` times.
    """
    from hybridnav.scenario import scenario_from_dict

    rng = variant_rng(campaign, index)
    has_random = any(not f.is_grid and not campaign.is_start_factor(i) for i, f in enumerate(campaign.sweep.vary))
    last_error = ""
    data: dict[str, Any] = {}
    params: dict[str, Any] = {}
    for _ in range(MAX_ATTEMPTS if has_random else 1):
        try:
            data, params = _variant_data(campaign, index, rng)
            scenario = scenario_from_dict(data, source=campaign.source)
        except (ScenarioError, ValueError) as exc:
            last_error = str(exc)
            continue
        return Variant(index=index, scenario=scenario, data=data, params=params)
    return Variant(index=index, scenario=None, data=data, params=params,
                   error=f"no valid scenario for variant {index}"
                         + (f" in {MAX_ATTEMPTS} draws" if has_random else "") + f": {last_error}")


_VARIANTS: OrderedDict[tuple[str, int], Variant] = OrderedDict()


def cached_variant(campaign: Campaign, index: int) -> Variant:
    """:func:`build_variant`, kept per process for the last 16 variants: checking the file builds
    variant 0, and the batches of one variant often land on the same worker."""
    key = (campaign.sha256, index)
    hit = _VARIANTS.get(key)
    if hit is not None:
        _VARIANTS.move_to_end(key)
        return hit
    variant = build_variant(campaign, index)
    _VARIANTS[key] = variant
    while len(_VARIANTS) > 16:
        _VARIANTS.popitem(last=False)
    return variant


# ---------------------------------------------------------------------------- starts


def _start_factors(campaign: Campaign) -> list[int]:
    return [i for i in range(len(campaign.sweep.vary)) if campaign.is_start_factor(i)]


def needs_initial_poses(campaign: Campaign) -> bool:
    """Runs get explicit start poses when a factor varies a start."""
    return bool(_start_factors(campaign))


def _start_distributions(campaign: Campaign) -> dict[int, _Distribution]:
    """The random start factors' distributions by factor index (computed once per batch)."""
    out = {}
    for i in _start_factors(campaign):
        factor = campaign.sweep.vary[i]
        if factor.is_grid:
            continue
        parts = campaign.paths[i] or ()
        base = np.asarray(campaign.resolved["robots"][int(parts[1])]["start"], float)
        out[i] = _Distribution.of(factor, base[int(parts[3])] if len(parts) > 3 else base)
    return out


def _start_grid_values(campaign: Campaign, points: np.ndarray) -> dict[int, np.ndarray]:
    """Each start grid factor's value in every run, ``(runs, *shape)`` (shape ``(3,)`` for a pose,
    ``()`` for one component), from the runs' start grid points ``points (runs,)``."""
    unique, which = np.unique(points, return_inverse=True)
    at_points = [grid_values(campaign, campaign.start_grid, int(p)) for p in unique.tolist()]
    out = {}
    for i in campaign.start_grid:
        shape = (3,) if len(campaign.paths[i] or ()) <= 3 else ()
        table = np.array([np.broadcast_to(np.asarray(_angles_to_numbers(values[i]), float), shape)
                          for values in at_points]).reshape(len(unique), *shape)
        out[i] = table[which.reshape(-1)]
    return out


def _draw_starts(campaign: Campaign, streams: RunStreams, rows: np.ndarray, grid: dict[int, np.ndarray],
                 distributions: dict[int, _Distribution], poses: np.ndarray, values: dict[int, np.ndarray]) -> None:
    """One attempt at the start poses of the runs ``rows``, from their streams, into ``poses
    (runs, M, 3)`` and each start factor's value into ``values[i] (runs, ...)`` (a robots entry's
    value: ``(count, ...)`` for several robots).

    Each run draws as one generator would: first every robots entry's ``start_box`` copies
    (``count > 1``), then each random start factor in order."""
    n = len(rows)
    offsets = np.cumsum((0, *campaign.robot_counts))
    for robot, count, offset in zip(campaign.resolved["robots"], campaign.robot_counts, offsets.tolist()):
        pose = np.broadcast_to(np.asarray(robot["start"], float), (n, count, 3))
        box = robot.get("start_box")
        if count > 1 and box is not None:
            pose = pose + streams.uniform(rows, (count, 3)) * np.array([box["x"], box["y"], box["theta"]])
        poses[rows, offset:offset + count] = pose
    for i in _start_factors(campaign):
        parts = campaign.paths[i] or ()
        robot_index = int(parts[1])
        count, offset = campaign.robot_counts[robot_index], int(offsets[robot_index])
        sub = parts[3:]  # () for the whole pose, (k,) for one component
        shape = () if sub else (3,)
        if campaign.sweep.vary[i].is_grid:
            drawn = np.broadcast_to(grid[i][rows][:, None], (n, count, *shape))
        else:
            drawn = distributions[i].draw_streams(streams, rows, count)
        if sub:
            poses[rows, offset:offset + count, int(sub[0])] = drawn
        else:
            poses[rows, offset:offset + count] = drawn
        values[i][rows] = drawn[:, 0] if count == 1 else drawn


def sample_starts(campaign: Campaign, variant: Variant, run_ids: list[int]) -> tuple[np.ndarray | None, list[dict[str, Any]]]:
    """Start poses of runs of one variant and their varied start values.

    Every run draws from its own stream (:class:`~hybridnav.campaign._streams.RunStreams`, all
    runs at once). With ``reject_overlapping_starts``, a run whose start overlaps an obstacle of
    its variant's world is drawn again from its stream (up to :data:`MAX_ATTEMPTS` times; then the
    last draw is kept and the run starts in collision).

    Returns
    -------
    initial_poses : ndarray of shape (runs, M, 3), or None
        ``None`` when no factor varies a start (the simulator then samples ``start_box`` itself).
    params : list of dict
        Per run, the start factors' values by key.
    """
    if not needs_initial_poses(campaign):
        return None, [{} for _ in run_ids]
    from hybridnav.scenario import start_clearance

    world = variant.scenario.built()[0] if campaign.sweep.reject_overlapping_starts else None
    radii = np.concatenate([np.full(c, r) for c, r in zip(campaign.robot_counts, campaign.robot_radii)])
    ids = np.asarray(run_ids, dtype=np.int64).reshape(-1)
    n = ids.size
    streams = RunStreams(campaign.seed, (_RUN_STREAM,), ids)
    grid = _start_grid_values(campaign, (ids % campaign.runs_per_variant) // campaign.sweep.samples)
    poses = np.zeros((n, len(radii), 3))
    factors = _start_factors(campaign)
    values = {}
    for i in factors:
        parts = campaign.paths[i] or ()
        count = campaign.robot_counts[int(parts[1])]
        values[i] = np.zeros((n, *((count,) if count > 1 else ()), *(() if len(parts) > 3 else (3,))))
    distributions = _start_distributions(campaign)
    pending = np.arange(n)
    for _ in range(MAX_ATTEMPTS):
        _draw_starts(campaign, streams, pending, grid, distributions, poses, values)
        if world is None or not len(world.obstacle_ids):
            break
        clearance, _ = start_clearance(world, poses[pending, :, :2].reshape(-1, 2), np.tile(radii, len(pending)))
        bad = (clearance.reshape(len(pending), -1) < 0).any(axis=1)
        pending = pending[bad]
        if not pending.size:
            break
    columns = [(campaign.keys[i], values[i].tolist()) for i in factors]
    params = [{key: column[j] for key, column in columns} for j in range(n)]
    return poses, params


# ---------------------------------------------------------------------------- validation


def _suggest(parts: tuple[str | int, ...], resolved: dict[str, Any]) -> str:
    for cut in range(len(parts) - 1, 0, -1):
        try:
            parent = get_path(resolved, parts[:cut])
        except LookupError:
            continue
        key = parts[cut]
        if isinstance(parent, dict) and isinstance(key, str):
            close = difflib.get_close_matches(key, [str(k) for k in parent], n=3, cutoff=0.6)
            if close:
                return f"; did you mean {' or '.join(format_path(parts[:cut] + (c,)) for c in close)}?"
            return f"; {format_path(parts[:cut])} has: {', '.join(str(k) for k in parent)}"
        break
    return ""


def check_campaign(campaign: Campaign) -> None:
    """Check every factor against the scenario; raise one :class:`ScenarioError` listing the problems."""
    from hybridnav.scenario import scenario_from_dict

    issues: list[tuple[str, str]] = []
    for i, factor in enumerate(campaign.sweep.vary):
        parts = campaign.paths[i]
        where = f"sweep.vary[{i}]"
        if parts is None:
            continue
        try:
            base_value = get_path(campaign.resolved, parts)
        except LookupError as exc:
            issues.append((f"{where}.path", f"{exc}{_suggest(parts, campaign.resolved)}"))
            continue
        if campaign.is_start_factor(i):
            robot = int(parts[1]) if isinstance(parts[1], int) else None
            if robot is None or len(parts) > 4:
                issues.append((f"{where}.path", "a start path is robots[i].start or robots[i].start[k]"))
                continue
        if factor.is_grid:
            points = factor.grid_points()
            for j, value in enumerate(points[:50]):
                data = copy.deepcopy(campaign.scenario)
                try:
                    set_path(data, parts, copy.deepcopy(value))
                    scenario_from_dict(data)
                except LookupError as exc:
                    issues.append((f"{where}.path", str(exc)))
                    break
                except ScenarioError as exc:
                    at = f"{where}.values[{j}]" if factor.values is not None else f"{where}.grid"
                    issues.append((at, f"value {short_repr(value)} at {format_path(parts)} makes the scenario invalid: {exc}"))
                    break
                if campaign.is_start_factor(i):
                    try:
                        np.broadcast_to(np.asarray(_angles_to_numbers(value), float), np.shape(base_value))
                    except (ValueError, TypeError):
                        issues.append((f"{where}.values[{j}]", f"a start value must be shaped like "
                                       f"{short_repr(base_value)}; got {short_repr(value)}"))
                        break
            continue
        if factor.random_obstacles is not None:
            continue
        try:
            base = np.asarray(base_value, dtype=float)
        except (TypeError, ValueError):
            issues.append((f"{where}.path", f"{format_path(parts)} is {short_repr(base_value)}, not a number or a list of numbers; "
                           "random values need numbers (use 'values' for other kinds)"))
            continue
        try:
            _check_distribution(factor, base)
        except ValueError as exc:
            issues.append((f"{where}.{factor.kind}", str(exc)))
    if issues:
        raise_issues(issues, campaign.source)
    first = cached_variant(campaign, 0)
    if first.error is not None:
        random_at = [f"sweep.vary[{i}]" for i, f in enumerate(campaign.sweep.vary)
                     if not f.is_grid and not campaign.is_start_factor(i)]
        raise_issues([(random_at[-1] if random_at else "sweep.vary", first.error)], campaign.source)
