"""Figures of a simulated trace: paths in the world, mode timeline, Lyapunov values, clearance,
sensor readings and speeds. Each function draws on ``ax`` (a new figure when ``None``) and
returns the matplotlib Axes (or the Figure when it needs several axes). matplotlib is imported
only when a figure is drawn.

Every figure reads as many robots as it is given: up to :data:`FEW_ROBOTS` robots get their
names and full-width lines; more get thin, translucent lines and no per-robot legend.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.errors import DependencyNotInstalled

__all__ = [
    "FEW_ROBOTS",
    "require_matplotlib",
    "save_figure",
    "escape",
    "mode_colours",
    "draw_world",
    "draw_modes_path",
    "mode_pieces",
    "draw_reference_paths",
    "paths",
    "timeline",
    "lyapunov",
    "clearance",
    "sensor_readings",
    "speeds",
    "clearance_over_time",
    "sensor_ranges",
]

#: Up to this many robots, figures name each robot; above it they show the crowd.
FEW_ROBOTS = 10
#: Paths are drawn with at most this many points per robot.
MAX_POINTS = 2000
_PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
            "tab:cyan", "tab:red", "#1a55a0", "#b8860b", "#2e8b57", "#8b008b", "#ff7f50")
_AT_GOAL = "0.45"
_OBSTACLE = "0.6"


def require_matplotlib() -> Any:
    """``matplotlib.pyplot`` with the non-interactive Agg backend, or a helpful error."""
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError:
        raise DependencyNotInstalled("matplotlib", "viz", "plotting") from None
    return plt


def save_figure(fig: Any, path: str | Path, *, dpi: int = 120) -> Path:
    """Save atomically (temporary file then rename) in the format of ``path``'s suffix, and close."""
    from hybridnav.io import atomic_write

    path = Path(path)
    plt = require_matplotlib()
    from hybridnav._progress import figure_saved

    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=path.suffix.lstrip("."), dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    figure_saved(path)
    return path


def escape(text: Any) -> str:
    """``text`` as matplotlib shows it literally (``$`` would start mathtext)."""
    return str(text).replace("\\", "\\\\").replace("$", r"\$")


def _axes(ax: Any, figsize: tuple[float, float]) -> Any:
    if ax is not None:
        return ax
    plt = require_matplotlib()
    _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _few(n_robots: int) -> bool:
    return n_robots <= FEW_ROBOTS


def _line_style(n_robots: int) -> dict[str, float]:
    """Line width and alpha that keep ``n_robots`` paths readable."""
    if _few(n_robots):
        return {"lw": 1.6, "alpha": 1.0}
    return {"lw": max(0.3, 1.2 / math.sqrt(n_robots / FEW_ROBOTS)), "alpha": max(0.25, min(0.8, 8 / math.sqrt(n_robots)))}


def mode_colours(trace: Any) -> dict[str, str]:
    """One colour per mode name of ``trace`` (the same in every figure; ``at_goal`` grey)."""
    names: list[str] = []
    for robot_modes in trace.mode_names:
        for name in robot_modes:
            if name not in names:
                names.append(name)
    out: dict[str, str] = {}
    k = 0
    for name in names:
        if name == "at_goal":
            out[name] = _AT_GOAL
        else:
            out[name] = _PALETTE[k % len(_PALETTE)]
            k += 1
    return out


def _world_spec(trace: Any) -> Any:
    return None if trace.scenario is None else trace.scenario.spec.world


def draw_world(ax: Any, world_spec: Any, *, color: str = _OBSTACLE, ids: bool | None = None) -> list[Any]:
    """Obstacles (with their ids) and arena bounds of a scenario's ``world`` entry on ``ax``.

    Parameters
    ----------
    ax : matplotlib Axes
    world_spec : WorldSpec
        ``scenario.spec.world``.
    color : str
        Obstacle fill.
    ids : bool, optional
        Write each obstacle's id beside it (default: when there are at most 40 obstacles).

    Returns
    -------
    list of matplotlib artists
        One patch (or line, for a segment) per obstacle, then the bounds rectangle if any.
    """
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch
    from matplotlib.patches import Rectangle

    obstacles = list(world_spec.all_obstacles)  # the map's polygons too
    if ids is None:
        ids = len(obstacles) <= 40
    artists = []
    for i, obs in enumerate(obstacles):
        oid = obs.id if obs.id is not None else str(i)
        if obs.circle is not None:
            artist = ax.add_patch(CirclePatch(obs.circle.center, obs.circle.radius, fc=color, ec="0.3", lw=0.6,
                                              alpha=0.85, zorder=1))
            anchor = np.array(obs.circle.center, float)
        elif obs.polygon is not None:
            points = np.array(obs.polygon.points, float)
            artist = ax.add_patch(PolygonPatch(points, closed=True, fc=color, ec="0.3", lw=0.6, alpha=0.85, zorder=1))
            anchor = points.mean(axis=0)
        else:
            a, b = np.array(obs.segment.a, float), np.array(obs.segment.b, float)
            (artist,) = ax.plot([a[0], b[0]], [a[1], b[1]], color="0.3", lw=2.5, solid_capstyle="round", zorder=1)
            anchor = (a + b) / 2
        artists.append(artist)
        if ids:
            ax.annotate(escape(oid), anchor, fontsize=6, color="0.15", ha="center", va="center", zorder=6,
                        annotation_clip=True)
    if world_spec.bounds is not None:
        (x0, y0), (x1, y1) = world_spec.bounds
        artists.append(ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="k", lw=1.5, zorder=1)))
    return artists


def _stride(n: int) -> int:
    return max(1, math.ceil(n / MAX_POINTS))


def mode_pieces(xy: np.ndarray, codes: np.ndarray, *, connect: bool = True) -> tuple[list[np.ndarray], list[int]]:
    """A curve cut where its mode changes: one polyline per constant-mode stretch.

    Parameters
    ----------
    xy : ndarray of shape (S, 2)
    codes : ndarray of shape (S,) of int
        Mode of each sample.
    connect : bool
        ``True`` (a path): the piece from sample ``k`` to ``k + 1`` takes ``codes[k]``, so
        consecutive pieces share their end point. ``False`` (a value that jumps at switches, such
        as a Lyapunov function): each piece holds only its own mode's samples.

    Returns
    -------
    pieces : list of ndarray of shape (L, 2)
    piece_codes : list of int
    """
    if len(xy) < 2:
        return [], []
    if connect:
        change = np.flatnonzero(codes[1:-1] != codes[:-2]) + 1
        starts = np.r_[0, change]
        stops = np.r_[change, len(xy) - 1] + 1
    else:
        change = np.flatnonzero(codes[1:] != codes[:-1]) + 1
        starts = np.r_[0, change]
        stops = np.r_[change, len(xy)]
    return [xy[a:b] for a, b in zip(starts, stops)], [int(codes[a]) for a in starts]


def draw_modes_path(ax: Any, xy: np.ndarray, modes: np.ndarray, colours: dict[str, str], *, lw: float = 1.6,
                    alpha: float = 1.0, zorder: float = 3, connect: bool = True) -> Any:
    """A curve coloured by the mode of each of its pieces.

    Parameters
    ----------
    xy : ndarray of shape (S, 2)
    modes : ndarray of shape (S,) of str
        Mode of each sample.
    colours : dict of str to colour
    connect : bool
        See :func:`mode_pieces`.

    Returns
    -------
    matplotlib LineCollection
    """
    from matplotlib.collections import LineCollection

    names = list(dict.fromkeys(np.asarray(modes).tolist()))
    codes = np.array([names.index(m) for m in np.asarray(modes).tolist()], dtype=np.int64)
    pieces, piece_codes = mode_pieces(np.asarray(xy, float), codes, connect=connect)
    return ax.add_collection(LineCollection(pieces, colors=[colours.get(names[c], "k") for c in piece_codes],
                                            linewidths=lw, alpha=alpha, zorder=zorder, capstyle="round"))


def _reference_paths(scenario: Any) -> list[Any]:
    """The distinct reference paths of a scenario's controllers (``path``/``reference``/``line``)."""
    from hybridnav.paths import CirclePath, LinePath

    found: list[Any] = []
    for cfg in scenario.controllers:
        spec = getattr(cfg, "path", None) or getattr(cfg, "reference", None)
        if spec is not None and hasattr(spec, "build"):
            found.append(spec.build())
        elif isinstance(getattr(cfg, "line", None), (tuple, list)) and len(cfg.line) == 3:
            found.append(LinePath(*cfg.line))
        elif getattr(cfg, "type", "") == "follow_circle":
            found.append(CirclePath(tuple(cfg.center), float(cfg.radius)))
    unique: list[Any] = []
    for path in found:
        if not any(repr(path) == repr(p) for p in unique):
            unique.append(path)
    return unique


def draw_reference_paths(ax: Any, scenario: Any, *, label: str = "reference path") -> list[Any]:
    """The controllers' reference paths (lines infinite, circles closed, waypoint paths to their end)."""
    from hybridnav.paths import LinePath

    artists = []
    for k, path in enumerate(_reference_paths(scenario)):
        style = {"color": "0.35", "lw": 1.0, "ls": "-.", "zorder": 2, "label": label if k == 0 else None}
        if isinstance(path, LinePath):
            artists.append(ax.axline(tuple(path.foot), tuple(path.foot + path.direction), **style))
            continue
        lo, hi = (0.0, path.length) if getattr(path, "periodic", False) else (path.s_min, path.s_max)
        s = np.linspace(lo, hi, 600)
        points = path.point(s)
        (line,) = ax.plot(points[:, 0], points[:, 1], **style)
        artists.append(line)
    return artists


def _sample_at(trace: Any, run: int, robot: int, t: float) -> int:
    n = int(trace.n_recorded[run])
    return int(min(np.searchsorted(trace.t[:n], t - 1e-9), n - 1))


def _robot_goals(scenario: Any) -> list[tuple[float, float, float]]:
    """``(x, y, goal_radius)`` of every robots entry that has a goal."""
    out = []
    for cfg in scenario.controllers:
        goal = cfg.goal_point()
        if goal is not None:
            out.append((float(goal[0]), float(goal[1]), float(getattr(cfg, "goal_radius", 0.0) or 0.0)))
    return out


def paths(trace: Any, ax: Any = None, *, run: int = 0, title: str | None = None, legend: bool = True) -> Any:
    """Paths of every robot of one run in the world, coloured by mode.

    Draws the obstacles (with ids) and bounds, the reference paths, starts (circles), goals
    (crosses with their radius), each path coloured by mode, switches (dots) and collisions
    (red crosses). Up to :data:`FEW_ROBOTS` robots are named at their final position.

    Parameters
    ----------
    trace : Trace
    ax : matplotlib Axes, optional
    run : int
    title : str, optional
        Default: the scenario name.
    legend : bool

    Returns
    -------
    matplotlib Axes
    """
    from matplotlib.lines import Line2D

    ax = _axes(ax, (7, 5.5))
    m_robots = len(trace.robot_names)
    style = _line_style(m_robots)
    few = _few(m_robots)
    colours = mode_colours(trace)
    handles: list[Any] = []
    world = _world_spec(trace)
    if world is not None:
        draw_world(ax, world)
        if world.all_obstacles:
            handles.append(Line2D([], [], marker="s", ls="", ms=8, mfc=_OBSTACLE, mec="0.3", label="obstacle"))
        refs = draw_reference_paths(ax, trace.scenario)
        if refs:
            handles.append(Line2D([], [], color="0.35", lw=1.0, ls="-.", label="reference path"))
    n = int(trace.n_recorded[run])
    stride = _stride(n)
    used: set[str] = set()
    for m, name in enumerate(trace.robot_names):
        idx = np.unique(np.r_[np.arange(0, n, stride), n - 1])
        xy = trace.pose[run, m, idx, :2]
        modes = np.array(trace.mode_names[m])[trace.mode[run, m, idx]]
        used.update(modes[:-1].tolist())  # the last sample's mode colours no piece
        draw_modes_path(ax, xy, modes, colours, **style)
        ax.plot(*xy[0], "o", mfc="none", mec="k", ms=5 if few else 2.5, mew=0.8, alpha=style["alpha"], zorder=4)
        if few and m_robots > 1:
            ax.annotate(escape(name), xy[-1], textcoords="offset points", xytext=(4, 4), fontsize=7, zorder=6)
    switches = [e for e in trace.events_of(run) if e.t > 0.0]
    if switches:
        index = {name: m for m, name in enumerate(trace.robot_names)}
        pts = np.array([trace.pose[run, index[e.robot], _sample_at(trace, run, index[e.robot], e.t), :2]
                        for e in switches if e.robot in index])
        if pts.size:
            ax.plot(pts[:, 0], pts[:, 1], ".", color="k", ms=4 if few else 1.5, alpha=0.8 if few else 0.4, zorder=5)
            handles.append(Line2D([], [], marker=".", ls="", color="k", label="switch"))
    handles.append(Line2D([], [], marker="o", ls="", mfc="none", mec="k", label="start"))
    if trace.scenario is not None:
        from matplotlib.patches import Circle as CirclePatch

        goals = _robot_goals(trace.scenario)
        for gx, gy, radius in goals:
            ax.plot(gx, gy, "x", color="k", ms=8, mew=2, zorder=5)
            if radius > 0:
                ax.add_patch(CirclePatch((gx, gy), radius, fill=False, ec="k", lw=0.6, ls=":", zorder=5))
        if goals:
            handles.append(Line2D([], [], marker="x", ls="", color="k", mew=2, label="goal"))
    collisions = []
    metrics = trace.metrics[run] if run < len(trace.metrics) else {}
    for m, name in enumerate(trace.robot_names):
        t_hit = (metrics.get(name) or {}).get("t_collision")
        if t_hit is not None:
            collisions.append(trace.pose[run, m, _sample_at(trace, run, m, float(t_hit)), :2])
    if collisions:
        pts = np.array(collisions)
        ax.plot(pts[:, 0], pts[:, 1], "X", color="red", mec="darkred", ms=9 if few else 5, zorder=7)
        handles.append(Line2D([], [], marker="X", ls="", color="red", mec="darkred", label="collision"))
    mode_handles = [Line2D([], [], color=colours[name], lw=2, label=escape(name)) for name in colours if name in used]
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title is None:
        title = f"{trace.scenario_name or 'run'}: paths" + (f" of {m_robots} robots" if m_robots > 1 else "")
    ax.set_title(escape(title))
    if legend:
        ax.legend(handles=mode_handles + handles, fontsize=7, loc="best", framealpha=0.85,
                  ncols=2 if len(mode_handles) + len(handles) > 8 else 1)
    return ax


def _mode_runs(codes: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` sample ranges of constant value."""
    if codes.size == 0:
        return []
    change = np.flatnonzero(np.diff(codes)) + 1
    starts = np.r_[0, change]
    stops = np.r_[change, codes.size]
    return list(zip(starts.tolist(), stops.tolist()))


def timeline(trace: Any, ax: Any = None, *, run: int = 0, title: str | None = None) -> Any:
    """The mode of each robot over time: one coloured band per robot, modes in the legend.

    Returns
    -------
    matplotlib Axes
    """
    from matplotlib.patches import Patch

    m_robots = len(trace.robot_names)
    ax = _axes(ax, (8, min(9.0, 1.6 + 0.28 * m_robots) if _few(m_robots) else 6.0))
    colours = mode_colours(trace)
    n = int(trace.n_recorded[run])
    t = trace.t[:n]
    t_end = np.r_[t[1:], t[-1] + (trace.dt if trace.dt else 0.0)]
    used: list[str] = []
    height = 0.8 if _few(m_robots) else 1.0
    for m in range(m_robots):
        names = trace.mode_names[m]
        codes = trace.mode[run, m, :n]
        bars: dict[str, list[tuple[float, float]]] = {}
        for a, b in _mode_runs(codes):
            name = names[codes[a]]
            bars.setdefault(name, []).append((float(t[a]), float(t_end[b - 1] - t[a])))
        for name, spans in bars.items():
            ax.broken_barh(spans, (m - height / 2, height), facecolors=colours[name], edgecolor="none")
            if name not in used:
                used.append(name)
    ax.set_ylim(m_robots - 0.5, -0.5)
    if _few(m_robots) or m_robots <= 30:
        ax.set_yticks(range(m_robots), [escape(r) for r in trace.robot_names], fontsize=7 if m_robots > 10 else 9)
    else:
        ax.set_ylabel("robot (index)")
    ax.set_xlim(float(t[0]), float(t_end[-1]))
    ax.set_xlabel("t (s)")
    ax.legend(handles=[Patch(color=colours[u], label=escape(u)) for u in used], fontsize=7, loc="upper left",
              bbox_to_anchor=(1.01, 1.0), title="mode", title_fontsize=8)
    ax.set_title(escape(title if title is not None else f"{trace.scenario_name or 'run'}: mode of each robot"))
    return ax


def lyapunov(trace: Any, ax: Any = None, *, run: int = 0, robots: Any = None, title: str | None = None) -> Any:
    """Lyapunov value of the active mode over time, coloured by mode; switch-ins marked (circles)
    and multiple-Lyapunov-function violations flagged (red triangles: a switch-in value above the
    previous switch-in of the same function).

    Parameters
    ----------
    robots : sequence of str, optional
        Robots drawn (default: every robot with a Lyapunov value, at most :data:`FEW_ROBOTS`
        highlighted; more are drawn thin without markers).

    Returns
    -------
    matplotlib Axes
    """
    from matplotlib.lines import Line2D

    from hybridnav.diagnostics import switching_report

    ax = _axes(ax, (8, 3.6))
    colours = mode_colours(trace)
    n = int(trace.n_recorded[run])
    t = trace.t[:n]
    names = list(trace.robot_names if robots is None else robots)
    with_values = [r for r in names if np.isfinite(trace.lyapunov[run, trace.robot_index(r), :n]).any()]
    style = _line_style(len(with_values))
    few = _few(len(with_values))
    used: set[str] = set()
    marked = flagged = False
    for name in with_values:
        m = trace.robot_index(name)
        v = trace.lyapunov[run, m, :n]
        modes = np.array(trace.mode_names[m])[trace.mode[run, m, :n]]
        stride = _stride(n)
        idx = np.unique(np.r_[np.arange(0, n, stride), n - 1])
        finite = np.isfinite(v[idx])
        # a piece where V is NaN at either end is not drawn (the mode has no Lyapunov function)
        seg_modes = np.where(finite, modes[idx], "")
        draw_modes_path(ax, np.c_[t[idx], np.where(finite, v[idx], np.nan)], seg_modes, colours, connect=False,
                        **style)
        used.update(m_ for m_ in seg_modes.tolist() if m_)
        report = switching_report(trace, run, name)
        if report.mlf_violations:
            ax.plot([x.t for x in report.mlf_violations], [x.value for x in report.mlf_violations], "v",
                    color="red", ms=8 if few else 4, zorder=6)
            flagged = True
        if few:
            ins = [e for e in trace.events_of(run, name) if np.isfinite(e.lyapunov_in)]
            if ins:
                ax.plot([e.t for e in ins], [e.lyapunov_in for e in ins], "o", mfc="none", mec="k", ms=5, zorder=5)
                marked = True
            if len(with_values) > 1:
                last = int(np.flatnonzero(np.isfinite(v))[-1])
                ax.annotate(escape(name), (t[last], v[last]), textcoords="offset points", xytext=(3, 3), fontsize=7)
    handles = [Line2D([], [], color=colours[u], lw=2, label=escape(u)) for u in colours if u in used]
    if marked:
        handles.append(Line2D([], [], marker="o", ls="", mfc="none", mec="k", label="switch-in value"))
    if flagged:
        handles.append(Line2D([], [], marker="v", ls="", color="red", label="MLF violation"))
    ax.autoscale_view()
    ax.set_xlabel("t (s)")
    ax.set_ylabel("V of the active mode")
    if handles:
        ax.legend(handles=handles, fontsize=7, loc="best")
    else:
        ax.text(0.5, 0.5, "no mode of these robots has a Lyapunov function", transform=ax.transAxes, ha="center",
                va="center", color="0.4")
    ax.set_title(escape(title if title is not None else f"{trace.scenario_name or 'run'}: Lyapunov values"))
    return ax


def _radii(trace: Any) -> np.ndarray:
    from hybridnav.scenario import robot_copy_names
    from hybridnav.scenario import robot_radius

    radii = []
    for robot in trace.scenario.spec.robots:
        radii.extend([robot_radius(robot)] * len(robot_copy_names(robot)))
    return np.array(radii, float)


def clearance_over_time(trace: Any, run: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clearance of every robot's body over time (needs ``trace.scenario``).

    Returns
    -------
    t : ndarray of shape (S,)
    to_obstacles : ndarray of shape (M, S)
        Distance from the body to the nearest obstacle or wall (``inf`` in an empty world).
    to_robots : ndarray of shape (M, S)
        Distance from the body to the nearest other body (``inf`` for a lone robot).
    """
    from scipy.spatial import cKDTree

    from hybridnav.scenario import build_world

    world = build_world(trace.scenario.spec.world)
    n = int(trace.n_recorded[run])
    radii = _radii(trace)
    xy = trace.pose[run, :, :n, :2]
    m_robots = xy.shape[0]
    to_obstacles, _ = world.disc_clearance(xy.reshape(-1, 2), np.repeat(radii, n))
    to_robots = np.full((m_robots, n), np.inf)
    if m_robots > 1:
        k = min(m_robots, 8)  # the nearest body is among the nearest centres when radii are alike
        for s in range(n):
            dist, nb = cKDTree(xy[:, s]).query(xy[:, s], k=k)
            to_robots[:, s] = (dist[:, 1:] - radii[:, None] - radii[nb[:, 1:]]).min(axis=1)
    return trace.t[:n], to_obstacles.reshape(m_robots, n), to_robots


def clearance(trace: Any, ax: Any = None, *, run: int = 0, title: str | None = None) -> Any:
    """Clearance of each robot over time: to the nearest obstacle and to the nearest other robot
    (the minimum over robots, with the 5-95 % band, when there are many); zero marked.

    Returns
    -------
    matplotlib Axes
    """
    from matplotlib.lines import Line2D

    ax = _axes(ax, (8, 3.4))
    if trace.scenario is None:
        raise ValueError("the clearance figure needs the scenario (trace.scenario is None)")
    t, obstacles, others = clearance_over_time(trace, run)
    m_robots = obstacles.shape[0]
    both = np.minimum(obstacles, others)
    handles = []
    if _few(m_robots):
        for m, name in enumerate(trace.robot_names):
            (line,) = ax.plot(t, both[m], lw=1.3, label=escape(name))
            handles.append(line)
    else:
        finite = np.where(np.isfinite(both), both, np.nan)
        lo, hi = np.nanpercentile(finite, [5, 95], axis=0)
        ax.fill_between(t, lo, hi, color="tab:blue", alpha=0.25, lw=0)
        (line,) = ax.plot(t, np.nanmin(finite, axis=0), color="tab:blue", lw=1.2)
        handles += [Line2D([], [], color="tab:blue", lw=1.2, label=f"smallest of {m_robots} robots"),
                    Line2D([], [], color="tab:blue", lw=6, alpha=0.25, label="5-95 % of robots")]
    ax.axhline(0.0, color="red", lw=0.9, ls="--")
    handles.append(Line2D([], [], color="red", lw=0.9, ls="--", label="contact"))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("clearance (m)")
    ax.legend(handles=handles, fontsize=7, loc="best")
    ax.set_title(escape(title if title is not None else
                        f"{trace.scenario_name or 'run'}: clearance to obstacles and other robots"))
    return ax


def sensor_ranges(trace: Any, robot: str, run: int = 0) -> dict[str, np.ndarray]:
    """Noiseless readings of a robot's range sensors along its recorded trajectory (needs the scenario).

    Returns
    -------
    dict of str to ndarray of shape (S, K)
        Per sensor name, the range of each of its ``K`` rays at each recorded sample.
    """
    from hybridnav.scenario import robot_copy_names
    from hybridnav.scenario import build_sensors, build_world

    world = build_world(trace.scenario.spec.world)
    sensors: dict[str, Any] = {}
    for spec in trace.scenario.spec.robots:
        if robot in robot_copy_names(spec):
            sensors = build_sensors(spec)
    n = int(trace.n_recorded[run])
    m = trace.robot_index(robot)
    radii = _radii(trace)
    discs = np.concatenate([trace.pose[run, :, :n, :2].transpose(1, 0, 2),
                            np.broadcast_to(radii, (n, radii.size))[..., None]], axis=2).copy()
    discs[:, m, 2] = 0.0  # a robot does not see its own body
    return {name: ring.measure(trace.pose[run, m, :n], world, discs) for name, ring in sensors.items()}


def sensor_readings(trace: Any, robot: str | None = None, ax: Any = None, *, run: int = 0,
                    title: str | None = None) -> Any:
    """Range readings of one robot's sensors over time, one line per ray (re-cast from the
    recorded poses, without noise); the ray's maximum range dotted.

    Parameters
    ----------
    robot : str, optional
        Default: the first robot with a range sensor.

    Returns
    -------
    matplotlib Axes
    """
    if trace.scenario is None:
        raise ValueError("the sensor figure needs the scenario (trace.scenario is None)")
    if robot is None:
        robot = next((r for r in trace.robot_names if sensor_ranges_available(trace, r)), None)
        if robot is None:
            raise ValueError("no robot of this scenario has a range sensor")
    ax = _axes(ax, (8, 3.4))
    n = int(trace.n_recorded[run])
    t = trace.t[:n]
    readings = sensor_ranges(trace, robot, run)
    import matplotlib as mpl

    for name, ranges in readings.items():
        k_rays = ranges.shape[1]
        cmap = mpl.colormaps["viridis"]
        for k in range(k_rays):
            ax.plot(t, ranges[:, k], lw=0.9 if k_rays <= 12 else 0.5, color=cmap(k / max(1, k_rays - 1)),
                    label=f"{escape(name)} ray {k + 1}" if k_rays <= 8 else None)
        if k_rays > 8:
            sm = mpl.cm.ScalarMappable(cmap=cmap, norm=mpl.colors.Normalize(1, k_rays))
            ax.figure.colorbar(sm, ax=ax, label=f"{escape(name)} ray", pad=0.01)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("range (m)")
    if any(r.shape[1] <= 8 for r in readings.values()):
        ax.legend(fontsize=7, loc="best", ncols=2)
    ax.set_title(escape(title if title is not None else f"{trace.scenario_name or 'run'}: range readings of {robot}"))
    return ax


def sensor_ranges_available(trace: Any, robot: str) -> bool:
    """Whether ``robot`` has a range sensor in ``trace.scenario``."""
    from hybridnav.scenario import robot_copy_names
    from hybridnav.scenario import build_sensors

    if trace.scenario is None:
        return False
    return any(robot in robot_copy_names(spec) and build_sensors(spec) for spec in trace.scenario.spec.robots)


def speeds(trace: Any, *, run: int = 0, title: str | None = None) -> Any:
    """Applied speed ``v`` and turn rate ``omega`` of every robot over time (two stacked axes).

    Returns
    -------
    matplotlib Figure
    """
    plt = require_matplotlib()
    m_robots = len(trace.robot_names)
    fig, (ax_v, ax_w) = plt.subplots(2, 1, figsize=(8, 4.6), sharex=True, layout="constrained")
    n = int(trace.n_recorded[run])
    style = _line_style(m_robots)
    for m, name in enumerate(trace.robot_names):
        label = escape(name) if _few(m_robots) else None
        ax_v.plot(trace.t[:n], trace.speed[run, m, :n, 0], lw=style["lw"], alpha=style["alpha"], label=label,
                  color=None if _few(m_robots) else "tab:blue")
        ax_w.plot(trace.t[:n], trace.speed[run, m, :n, 1], lw=style["lw"], alpha=style["alpha"],
                  color=None if _few(m_robots) else "tab:blue")
    ax_v.set_ylabel("v (m/s)")
    ax_w.set_ylabel("omega (rad/s)")
    ax_w.set_xlabel("t (s)")
    if _few(m_robots) and m_robots > 1:
        ax_v.legend(fontsize=7, loc="best")
    ax_v.set_title(escape(title if title is not None else f"{trace.scenario_name or 'run'}: applied speeds"))
    return fig
