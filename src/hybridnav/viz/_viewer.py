"""A self-contained HTML player of a run: ``hybridnav view DIR``.

The page holds everything it needs (script, style and data inlined; nothing is fetched at view
time). The data is thinned to at most ``max_samples`` robot-samples and packed as base64 arrays:
positions as 16-bit fractions of the scene's box, heading and speeds as 16-bit integers, the mode
as one byte, so that 1 000 robots over a minute stay a few megabytes.

Sensor rays are not in the trace: they are recomputed from the recorded poses with the scenario's
range rings and world (noise-free), for runs small enough (``MAX_RAY_VALUES``).
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.errors import ScenarioError

__all__ = [
    "DEFAULT_MAX_SAMPLES",
    "RunData",
    "ViewerFile",
    "read_run_data",
    "run_data_from_trace",
    "find_scenario",
    "viewer_payload",
    "viewer_assets",
    "viewer_element",
    "write_viewer",
]

#: Robot-samples kept by default (robots x frames); 1 000 robots keep 300 frames.
DEFAULT_MAX_SAMPLES = 300_000
#: At most this many frames, whatever the number of robots.
MAX_FRAMES = 3_000
#: Rays are recomputed only when robots x frames x rays stays below this (one byte each).
MAX_RAY_VALUES = 2_000_000
#: Other robots block rays only up to this many robots (an (N, N) disc table per frame).
MAX_RAY_ROBOTS = 100


@dataclass(frozen=True)
class RunData:
    """The recorded run, one array row per robot.

    Attributes
    ----------
    t : ndarray of shape (S,)
    robot_names : tuple of str, length M
    pose : ndarray of shape (M, S, 3)
        ``x, y, theta`` (m, m, rad).
    speed : ndarray of shape (M, S, 2)
        ``v, omega`` (m/s, rad/s).
    mode : ndarray of shape (M, S), int
        Index into ``mode_names``.
    mode_names : tuple of str
        Every mode seen (or declared), in order of first appearance.
    events : list of tuple
        ``(t, robot index, from, to, reason, detail)`` in time order.
    summary : dict
        ``summary.json``'s content (may be empty).
    """

    t: np.ndarray
    robot_names: tuple[str, ...]
    pose: np.ndarray
    speed: np.ndarray
    mode: np.ndarray
    mode_names: tuple[str, ...]
    events: list[tuple[float, int, str, str, str, str]]
    summary: dict[str, Any]


@dataclass(frozen=True)
class ViewerFile:
    """A written viewer: its path, size in bytes, and the robots and frames it holds."""

    path: Path
    size: int
    robots: int
    frames: int


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    """``t, robot, x, y, theta, v, omega, mode`` columns of a CSV or parquet trace."""
    try:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    except ImportError:
        pacsv = pq = None
    if path.suffix == ".parquet":
        if pq is None:
            from hybridnav.errors import DependencyNotInstalled

            raise DependencyNotInstalled("pyarrow", "parquet", "reading trace.parquet")
        table = pq.read_table(path)
    elif pacsv is not None:
        table = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(
            column_types={"robot": "string", "mode": "string"}))
    else:
        from hybridnav.io import read_trace_csv

        return read_trace_csv(path)
    missing = [c for c in ("t", "robot", "x", "y", "theta", "v", "omega", "mode") if c not in table.column_names]
    if missing:
        raise ScenarioError(f"trace has no column {missing[0]!r} (columns: {', '.join(table.column_names)})",
                            file=str(path))
    out = {c: table.column(c).to_numpy(zero_copy_only=False) for c in ("t", "x", "y", "theta", "v", "omega")}
    out["robot"] = np.asarray(table.column("robot").to_pylist(), dtype=object)
    out["mode"] = np.asarray(table.column("mode").to_pylist(), dtype=object)
    return out


def read_run_data(run_dir: str | Path) -> RunData:
    """Read ``trace.csv`` or ``trace.parquet``, ``events.csv`` and ``summary.json`` of a run directory.

    Raises
    ------
    ScenarioError
        No trace in the directory, or a trace without the CONTRACT columns.
    """
    run_dir = Path(run_dir)
    traces = [run_dir / name for name in ("trace.csv", "trace.parquet") if (run_dir / name).is_file()]
    if not traces:
        raise ScenarioError("is not a run directory (no trace.csv or trace.parquet)", file=str(run_dir))
    cols = _read_columns(traces[0])
    if not len(cols["t"]):
        raise ScenarioError("the trace has no rows", file=str(traces[0]))
    names, robot_idx = _codes(cols["robot"])
    mode_names, mode_idx = _codes(cols["mode"])
    t, step_idx = np.unique(np.asarray(cols["t"], float), return_inverse=True)
    m, s = len(names), len(t)
    pose = np.full((m, s, 3), np.nan)
    speed = np.zeros((m, s, 2))
    mode = np.zeros((m, s), dtype=np.int64)
    pose[robot_idx, step_idx] = np.column_stack([cols["x"], cols["y"], cols["theta"]])
    speed[robot_idx, step_idx] = np.column_stack([cols["v"], cols["omega"]])
    mode[robot_idx, step_idx] = mode_idx
    _fill_forward(pose, speed, mode)
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    events = []
    events_path = run_dir / "events.csv"
    if events_path.is_file():
        index = {n: i for i, n in enumerate(names)}
        with open(events_path, newline="") as fh:
            for row in csv.DictReader(fh):
                if row.get("robot") in index:
                    events.append((float(row["t"]), index[row["robot"]], row["from"], row["to"],
                                   row.get("reason", ""), row.get("detail", "")))
    return RunData(t, names, pose, speed, mode, mode_names, events, summary)


def _codes(values: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """Distinct strings in order of first appearance and each value's index among them."""
    order: dict[str, int] = {}
    idx = np.fromiter((order.setdefault(str(v), len(order)) for v in values), dtype=np.int64, count=len(values))
    return tuple(order), idx


def _fill_forward(pose: np.ndarray, speed: np.ndarray, mode: np.ndarray) -> None:
    """Samples a robot lacks (it stopped being written) repeat its previous one."""
    for m in range(pose.shape[0]):
        missing = np.isnan(pose[m, :, 0])
        if not missing.any():
            continue
        last = np.maximum.accumulate(np.where(missing, 0, np.arange(missing.size)))
        pose[m], speed[m], mode[m] = pose[m, last], speed[m, last], mode[m, last]


def run_data_from_trace(trace: Any, run: int = 0) -> RunData:
    """The same data from a :class:`hybridnav.sim.Trace` in memory."""
    n = int(trace.n_recorded[run])
    mode_names: list[str] = []
    mode = np.zeros((len(trace.robot_names), n), dtype=np.int64)
    for m, names in enumerate(trace.mode_names):
        codes = [mode_names.index(x) if x in mode_names else mode_names.append(x) or len(mode_names) - 1
                 for x in names]
        mode[m] = np.asarray(codes, dtype=np.int64)[trace.mode[run, m, :n]]
    index = {name: i for i, name in enumerate(trace.robot_names)}
    events = [(float(e.t), index[e.robot], e.source, e.target, e.reason, e.detail) for e in trace.events_of(run)]
    return RunData(np.asarray(trace.t[:n], float), tuple(trace.robot_names), np.asarray(trace.pose[run, :, :n], float),
                   np.asarray(trace.speed[run, :, :n], float), mode, tuple(mode_names), events, trace.summary(run))


def find_scenario(run_dir: str | Path, summary: dict[str, Any], scenario_file: str | Path | None = None) -> Any:
    """The scenario a run came from: ``scenario_file`` if given, else ``summary.json``'s
    ``scenario_file`` (relative to the run directory when not absolute) if the file still has the
    run's ``scenario_sha256``, else the bundled scenario whose bytes have that hash.

    Raises
    ------
    ScenarioError
        None of them is found, or the file is not a valid scenario.
    """
    from hybridnav.data import bundled_scenarios
    from hybridnav.scenario import load_scenario

    if scenario_file is not None:
        return load_scenario(scenario_file)
    for recorded in (summary.get("scenario_file"), summary.get("scenario_path")):
        if not (isinstance(recorded, str) and recorded):
            continue
        path = Path(recorded)
        path = path if path.is_absolute() else Path(run_dir) / path
        if path.is_file():
            scenario = load_scenario(path)
            if not summary.get("scenario_sha256") or scenario.sha256 == summary["scenario_sha256"]:
                return scenario
    sha = summary.get("scenario_sha256")
    if sha:
        import hashlib

        for path in bundled_scenarios():
            if hashlib.sha256(path.read_bytes()).hexdigest() == sha:
                return load_scenario(path)
    raise ScenarioError("cannot tell which scenario this run came from (summary.json has no readable "
                        "'scenario_file' with the run's scenario_sha256, and no bundled scenario has it); "
                        "pass it with --scenario FILE", file=str(Path(run_dir) / "summary.json"))


def _frames(t: np.ndarray, robots: int, max_samples: int) -> np.ndarray:
    """Indices of the kept samples: evenly spread in time, first and last included."""
    n = min(len(t), MAX_FRAMES, max(2, max_samples // max(1, robots)))
    if n >= len(t):
        return np.arange(len(t))
    return np.unique(np.searchsorted(t, np.linspace(t[0], t[-1], n)).clip(0, len(t) - 1))


def _b64(values: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode("ascii")


def _quantize(values: np.ndarray, scale: float) -> np.ndarray:
    return np.clip(np.round(values * scale), -32767, 32767)


def _world(scenario: Any) -> dict[str, Any]:
    world = scenario.spec.world
    obstacles = []
    for i, obs in enumerate(world.obstacles):
        oid = obs.id if obs.id is not None else str(i)
        if obs.circle is not None:
            obstacles.append({"id": oid, "circle": [*obs.circle.center, obs.circle.radius]})
        elif obs.polygon is not None:
            obstacles.append({"id": oid, "polygon": [list(p) for p in obs.polygon.points]})
        elif obs.segment is not None:
            obstacles.append({"id": oid, "segment": [list(obs.segment.a), list(obs.segment.b)]})
    bounds = [list(world.bounds[0]), list(world.bounds[1])] if world.bounds is not None else None
    return {"obstacles": obstacles, "bounds": bounds}


def _robot_configs(scenario: Any) -> list[tuple[Any, Any]]:
    """``(robot spec, controller config)`` of every robot copy, in trace order."""
    from hybridnav.scenario import robot_copy_names

    return [(robot, cfg) for robot, cfg in zip(scenario.spec.robots, scenario.controllers)
            for _ in robot_copy_names(robot)]


def _reference_path(cfg: Any, box: tuple[float, float, float, float]) -> list[list[float]] | None:
    """A polyline of the path a controller follows, if it follows one (lines clipped near ``box``)."""
    from hybridnav.paths import CirclePath, LinePath

    path_spec = getattr(cfg, "path", None)
    if path_spec is not None and hasattr(path_spec, "build"):
        path = path_spec.build()
    elif isinstance(getattr(cfg, "line", None), tuple):
        path = LinePath(*cfg.line)
    elif getattr(cfg, "center", None) is not None and getattr(cfg, "radius", None) is not None:
        path = CirclePath(cfg.center, cfg.radius, getattr(cfg, "direction", "ccw"))
    else:
        return None
    if math.isfinite(path.length):
        lo = path.s_min if math.isfinite(path.s_min) else 0.0
        s = np.linspace(lo, lo + path.length, 400)
    else:
        x0, y0, x1, y1 = box
        half = math.hypot(x1 - x0, y1 - y0)
        s0 = float(path.project(np.array([[(x0 + x1) / 2, (y0 + y1) / 2]]))[0])
        s = np.linspace(s0 - half, s0 + half, 2)
    return np.round(path.point(s), 4).tolist()


def _box(data: RunData, world: dict[str, Any]) -> tuple[float, float, float, float]:
    """The scene's box: bounds, obstacles and every recorded position, with a margin."""
    xs = [data.pose[..., 0].ravel()]
    ys = [data.pose[..., 1].ravel()]
    if world["bounds"]:
        (bx0, by0), (bx1, by1) = world["bounds"]
        xs.append(np.array([bx0, bx1]))
        ys.append(np.array([by0, by1]))
    for obs in world["obstacles"]:
        pts = np.array(obs["polygon"] if "polygon" in obs else obs["segment"] if "segment" in obs else
                       [[obs["circle"][0] - obs["circle"][2], obs["circle"][1] - obs["circle"][2]],
                        [obs["circle"][0] + obs["circle"][2], obs["circle"][1] + obs["circle"][2]]])
        xs.append(pts[:, 0])
        ys.append(pts[:, 1])
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    x0, x1, y0, y1 = float(np.nanmin(x)), float(np.nanmax(x)), float(np.nanmin(y)), float(np.nanmax(y))
    margin = 0.05 * max(x1 - x0, y1 - y0, 1e-3) + 0.5
    return x0 - margin, y0 - margin, x1 + margin, y1 + margin


def _rays(scenario: Any, data: RunData, frames: np.ndarray, radii: np.ndarray) -> dict[str, Any] | None:
    """Per robot its rays (body frame) and, per kept frame, each ray's range as a byte of its max."""
    from hybridnav.scenario import build_sensors, build_world

    rings = [list(build_sensors(robot).values()) for robot, _ in _robot_configs(scenario)]
    k = sum(len(r.rays) for ring in rings for r in ring)
    m = len(data.robot_names)
    if not k or k * len(frames) > MAX_RAY_VALUES or m > MAX_RAY_ROBOTS:
        return None
    world = build_world(scenario.spec.world)
    body = [[[*map(float, ray), float(rng)] for r in ring for ray, rng in zip(r.rays, r.max_range)] for ring in rings]
    per_robot = [sum(len(r.rays) for r in ring) for ring in rings]
    offsets = np.concatenate([[0], np.cumsum(per_robot)])
    # robots carrying the same ring are measured together: ring -> (robot rows, first column of each)
    groups: dict[Any, tuple[list[int], list[int]]] = {}
    for i, ring in enumerate(rings):
        col = int(offsets[i])
        for r in ring:
            rows, cols = groups.setdefault(r, ([], []))
            rows.append(i)
            cols.append(col)
            col += len(r.rays)
    ranges = np.zeros((len(frames), k))
    not_self = ~np.eye(m, dtype=bool)
    for f, s in enumerate(frames):
        poses = data.pose[:, s]
        discs = np.broadcast_to(np.column_stack([poses[:, :2], radii]), (m, m, 3)).copy()
        discs[..., 2] = np.where(not_self, discs[..., 2], 0.0)
        for r, (rows, cols) in groups.items():
            measured = r.measure(poses[rows], world, discs[rows])
            columns = np.asarray(cols)[:, None] + np.arange(len(r.rays))
            ranges[f, columns] = measured
    max_range = np.array([ray[3] for rays in body for ray in rays])
    return {"body": body, "offsets": offsets.tolist(), "count": k,
            "range": _b64(np.round(255 * np.clip(ranges / max_range, 0, 1)), "<u1")}


def viewer_payload(data: RunData, scenario: Any, *, max_samples: int = DEFAULT_MAX_SAMPLES,
                   title: str | None = None) -> dict[str, Any]:
    """The JSON the page's script plays back (arrays packed as base64, frame-major ``(F, M)``)."""
    from hybridnav.scenario import robot_radius

    world = _world(scenario)
    x0, y0, x1, y1 = _box(data, world)
    m = len(data.robot_names)
    frames = _frames(data.t, m, max_samples)
    configs = _robot_configs(scenario)
    if len(configs) != m:
        raise ScenarioError(f"the scenario has {len(configs)} robots but the trace {m}: "
                            "not the scenario of this run (pass the right one with --scenario FILE)",
                            file=str(scenario.source or scenario.name))
    radii = np.array([robot_radius(robot) for robot, _ in configs])
    pose = data.pose[:, frames]  # (M, F, 3)
    speed = data.speed[:, frames]
    theta = np.remainder(pose[..., 2] + math.pi, 2 * math.pi) - math.pi
    v_scale = 32767 / max(float(np.abs(speed[..., 0]).max()), 1e-9)
    w_scale = 32767 / max(float(np.abs(speed[..., 1]).max()), 1e-9)
    goals = []
    links = []
    paths = []
    for i, (robot, cfg) in enumerate(configs):
        g = cfg.goal_point()
        goals.append(None if g is None else [float(g[0]), float(g[1]), float(getattr(cfg, "goal_radius", 0.0) or 0.0)])
        leader = getattr(cfg, "leader", None)
        if isinstance(leader, str) and leader in data.robot_names:
            links.append([i, data.robot_names.index(leader)])
        poly = _reference_path(cfg, (x0, y0, x1, y1))
        if poly is not None and poly not in paths:
            paths.append(poly)
    metrics = data.summary.get("robots", {})
    keep = ("reached_goal", "t_goal", "collided", "min_clearance", "switches", "stop_reason")
    return {
        "title": title or data.summary.get("scenario") or scenario.name,
        "scenario": scenario.name,
        "robots": list(data.robot_names),
        "radius": radii.round(4).tolist(),
        "modes": list(data.mode_names),
        "box": [x0, y0, x1, y1],
        "world": world,
        "goals": goals,
        "paths": paths,
        "links": links,
        "events": [[round(e[0], 4), e[1], e[2], e[3], e[4], e[5]] for e in data.events],
        "metrics": [{k: metrics.get(name, {}).get(k) for k in keep} for name in data.robot_names],
        "t": _b64(data.t[frames], "<f4"),
        "t_end": float(data.t[-1]),
        "frames": int(len(frames)),
        "recorded_samples": int(len(data.t)),
        "x": _b64(np.round((pose[..., 0].T - x0) / (x1 - x0) * 65535).clip(0, 65535), "<u2"),
        "y": _b64(np.round((pose[..., 1].T - y0) / (y1 - y0) * 65535).clip(0, 65535), "<u2"),
        "theta": _b64(_quantize(theta.T, 32767 / math.pi), "<i2"),
        "v": _b64(_quantize(speed[..., 0].T, v_scale), "<i2"),
        "omega": _b64(_quantize(speed[..., 1].T, w_scale), "<i2"),
        "scale": {"v": v_scale, "omega": w_scale, "theta": 32767 / math.pi},
        "mode": _b64(data.mode[:, frames].T, "<u1" if len(data.mode_names) < 256 else "<u2"),
        "mode_bytes": 1 if len(data.mode_names) < 256 else 2,
        "rays": _rays(scenario, data, frames, radii),
    }


def _asset(name: str) -> str:
    return resources.files("hybridnav.viz").joinpath(name).read_text(encoding="utf-8")


def viewer_assets() -> str:
    """The viewer's ``<style>`` and ``<script>``, once per page (they start every viewer element)."""
    return f"<style>{_asset('_viewer.css')}</style>\n<script>{_asset('_viewer.js')}</script>"


def _json_for_script(payload: dict[str, Any]) -> str:
    """JSON safe inside ``<script type="application/json">``: no ``<``, so no ``</script>``."""
    return json.dumps(payload, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c").replace("&", "\\u0026")


def viewer_element(payload: dict[str, Any]) -> str:
    """The HTML of one viewer (controls, canvas and its data); needs :func:`viewer_assets` on the page."""
    return ("<div class='hnv-viewer'><script type='application/json' class='hnv-data'>"
            f"{_json_for_script(payload)}</script></div>")


def write_viewer(run_dir: str | Path, out: str | Path | None = None, *, scenario_file: str | Path | None = None,
                 max_samples: int = DEFAULT_MAX_SAMPLES) -> ViewerFile:
    """Write ``out`` (default ``run_dir/view.html``): a self-contained player of the run.

    Parameters
    ----------
    run_dir : path
        A ``hybridnav run`` output directory (CSV or parquet trace).
    out : path, optional
    scenario_file : path, optional
        The scenario of the run, when ``summary.json`` does not lead to it (see :func:`find_scenario`).
    max_samples : int
        Robot-samples kept (robots x frames), evenly in time.
    """
    run_dir = Path(run_dir)
    data = read_run_data(run_dir)
    scenario = find_scenario(run_dir, data.summary, scenario_file)
    payload = viewer_payload(data, scenario, max_samples=max_samples)
    out = Path(out) if out is not None else run_dir / "view.html"
    page = viewer_page(payload, heading=f"hybridnav run: {payload['title']}")
    from hybridnav.io import atomic_write

    with atomic_write(out) as fh:
        fh.write(page)
    return ViewerFile(out, out.stat().st_size, len(data.robot_names), payload["frames"])


def viewer_page(payload: dict[str, Any], *, heading: str) -> str:
    """A whole HTML page holding one viewer."""
    return ("<!doctype html><html lang='en'><head><meta charset='utf-8'>"
            f"<meta name='viewport' content='width=device-width, initial-scale=1'><title>{html.escape(heading)}</title>"
            f"{viewer_assets()}</head><body class='hnv-page'><h1>{html.escape(heading)}</h1>"
            f"{viewer_element(payload)}</body></html>")
