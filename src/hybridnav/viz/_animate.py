"""Animations of a run: MP4 (ffmpeg from ``imageio-ffmpeg``) or GIF (Pillow).

Each frame shows the world, every robot's body coloured by its mode with its heading, its trail,
its range-sensor rays with their hit points (re-cast from the recorded poses, without noise), the
deformable virtual zone of ``path_following_dvz`` robots, the virtual target of path-following
robots, leader-follower links, and the time. Frames are drawn by blitting: the static world once,
the moving artists on top of it.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.errors import DependencyNotInstalled, ScenarioError
from hybridnav.io import new_file_mode
from hybridnav.viz._plots import (
    FEW_ROBOTS,
    _radii,
    draw_reference_paths,
    draw_world,
    escape,
    mode_colours,
    mode_pieces,
    require_matplotlib,
)

__all__ = ["ANIMATION_FORMATS", "animate", "animate_run_dir"]

ANIMATION_FORMATS = (".mp4", ".gif")
#: Trail length (s) drawn behind each robot when there are many robots (few: the whole path).
CROWD_TRAIL = 4.0
#: Sensor rays are drawn up to this many robots.
MAX_RAY_ROBOTS = 50


@dataclass(frozen=True)
class _Robots:
    """What the frames need about the robots, as arrays over recorded samples."""

    xy: np.ndarray          # (M, S, 2)
    theta: np.ndarray       # (M, S)
    speed: np.ndarray       # (M, S, 2)
    modes: np.ndarray       # (M, S) str
    radii: np.ndarray       # (M,)
    targets: np.ndarray     # (M, S, 2), NaN where a robot has no virtual target
    links: list[tuple[int, int]]
    sensors: list[tuple[Any, np.ndarray]]   # (RangeRing, robot indices)
    zones: list[tuple[int, Any]]            # (robot index, DVZGains)


def _targets(trace: Any, full: Any) -> np.ndarray:
    """Virtual targets from the controller states of a re-simulated (or simulated) trace."""
    m_robots, n = len(trace.robot_names), trace.t.size
    out = np.full((m_robots, n, 2), np.nan)
    if full is None or not full.controller_state or trace.scenario is None:
        return out
    cfgs = _configs(trace.scenario)
    k = np.clip(np.searchsorted(full.t[: int(full.n_recorded[0])], trace.t - 1e-9), 0, int(full.n_recorded[0]) - 1)
    for m, names in enumerate(full.controller_state_names):
        z = full.controller_state[m][0][k]
        if "target_x" in names and "target_y" in names:
            out[m] = np.c_[z[:, names.index("target_x")], z[:, names.index("target_y")]]
        elif "s" in names and getattr(cfgs[m], "path", None) is not None:
            out[m] = cfgs[m].path.build().point(z[:, names.index("s")])
    return out


def _configs(scenario: Any) -> list[Any]:
    from hybridnav.scenario import robot_copy_names

    return [cfg for robot, cfg in zip(scenario.spec.robots, scenario.controllers) for _ in robot_copy_names(robot)]


def _robots(trace: Any, full: Any, run: int) -> _Robots:
    from hybridnav.scenario import robot_copy_names
    from hybridnav.scenario import build_sensors

    n = int(trace.n_recorded[run])
    modes = np.array([np.array(trace.mode_names[m])[trace.mode[run, m, :n]] for m in range(len(trace.robot_names))])
    links, sensors, zones = [], [], []
    radii = np.full(len(trace.robot_names), 0.2)
    if trace.scenario is not None:
        radii = _radii(trace)
        index = {name: m for m, name in enumerate(trace.robot_names)}
        for m, cfg in enumerate(_configs(trace.scenario)):
            leader = getattr(cfg, "leader", None)
            if isinstance(leader, str) and leader in index:
                links.append((index[leader], m))
            if hasattr(cfg, "dvz_gains"):
                zones.append((m, cfg.dvz_gains()))
        for spec in trace.scenario.spec.robots:
            members = np.array([index[r] for r in robot_copy_names(spec) if r in index], dtype=int)
            for ring in build_sensors(spec).values():
                sensors.append((ring, members))
    return _Robots(xy=trace.pose[run, :, :n, :2], theta=trace.pose[run, :, :n, 2], speed=trace.speed[run, :, :n],
                   modes=modes, radii=radii, targets=_targets(trace, full)[:, :n], links=links, sensors=sensors,
                   zones=zones)


def _limits(trace: Any, robots: _Robots) -> tuple[tuple[float, float], tuple[float, float]]:
    lo = np.nanmin(robots.xy.reshape(-1, 2), axis=0) - robots.radii.max()
    hi = np.nanmax(robots.xy.reshape(-1, 2), axis=0) + robots.radii.max()
    world = None if trace.scenario is None else trace.scenario.spec.world
    if world is not None and world.bounds is not None:
        lo = np.minimum(lo, world.bounds[0])
        hi = np.maximum(hi, world.bounds[1])
    elif world is not None and world.obstacles:
        goals = [cfg.goal_point() for cfg in trace.scenario.controllers if cfg.goal_point() is not None]
        if goals:
            lo = np.minimum(lo, np.min(goals, axis=0))
            hi = np.maximum(hi, np.max(goals, axis=0))
    margin = 0.05 * float(max(hi - lo)) + 0.1
    return (float(lo[0] - margin), float(hi[0] + margin)), (float(lo[1] - margin), float(hi[1] + margin))


class _Writer:
    """Frames (H, W, 3) uint8 into an MP4 or GIF, written atomically to ``path``."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int]):
        self.path = path
        self.fps = fps
        self.frames: list[Any] = []  # GIF: Pillow writes every frame at the end (width x height bytes each)
        self.gen = None
        mp4 = path.suffix.lower() == ".mp4"
        if mp4:
            try:
                import imageio_ffmpeg
            except ImportError:
                raise DependencyNotInstalled("imageio-ffmpeg", "anim", "MP4 animations") from None
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
        os.fchmod(fd, new_file_mode())  # the user's umask, like every other output
        os.close(fd)
        self.tmp = Path(tmp)
        if mp4:
            self.gen = imageio_ffmpeg.write_frames(str(self.tmp), size, fps=fps, codec="libx264",
                                                   pix_fmt_out="yuv420p", quality=7, macro_block_size=2,
                                                   ffmpeg_log_level="error")
            self.gen.send(None)

    def add(self, frame: np.ndarray) -> None:
        if self.gen is not None:
            self.gen.send(np.ascontiguousarray(frame))
        else:
            from PIL import Image

            image = Image.fromarray(frame)
            if not self.frames:  # the first frame shows every colour (the legend has the modes)
                self.frames.append(image.quantize(colors=96, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE))
            else:
                self.frames.append(image.quantize(palette=self.frames[0], dither=Image.Dither.NONE))

    def finish(self) -> None:
        if self.gen is not None:
            self.gen.close()
        else:
            self.frames[0].save(self.tmp, format="GIF", save_all=True, append_images=self.frames[1:],
                                duration=max(20, round(1000 / self.fps / 10) * 10), loop=0, optimize=False)
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        if self.gen is not None:
            with contextlib.suppress(Exception):
                self.gen.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.tmp)


def _checked_options(out: str | Path, speed: float, fps: float) -> Path:
    out = Path(out)
    if out.suffix.lower() not in ANIMATION_FORMATS:
        raise ScenarioError(f"the animation must be a .mp4 or .gif file; got {out.name!r}", path="--out")
    if not speed > 0 or not math.isfinite(speed):
        raise ScenarioError(f"speed must be a positive number; got {speed}", path="--speed")
    if not 0 < fps <= 120:
        raise ScenarioError(f"fps must be in (0, 120]; got {fps}", path="--fps")
    return out


def animate(trace: Any, out: str | Path, *, run: int = 0, speed: float = 1.0, fps: float = 20.0,
            full: Any = None, width: int = 800, progress: Callable[[float], None] | None = None) -> Path:
    """Render one run of ``trace`` as an animation.

    Parameters
    ----------
    trace : Trace
        Its ``scenario`` (if any) gives the world, sensors, zones and leader links.
    out : path
        ``.mp4`` or ``.gif``; written atomically.
    speed : float
        Simulated seconds per second of video.
    fps : float
        Frames per second of the video.
    full : Trace, optional
        The same run with controller states (``simulate``'s own trace, or a re-simulation of a
        run read from files): virtual targets are drawn from it.
    width : int
        Frame width in pixels (the height follows the world's aspect ratio).
    progress : callable, optional
        Called with the fraction of frames rendered.

    Returns
    -------
    Path
    """
    out = _checked_options(out, speed, fps)
    plt = require_matplotlib()
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.lines import Line2D

    if full is None and trace.controller_state:
        full = trace
    robots = _robots(trace, full, run)
    n = robots.xy.shape[1]
    t = trace.t[:n]
    m_robots = robots.xy.shape[0]
    few = m_robots <= FEW_ROBOTS
    colours = mode_colours(trace)
    (x0, x1), (y0, y1) = _limits(trace, robots)
    aspect = (y1 - y0) / (x1 - x0)
    width = int(width) // 2 * 2
    height = int(np.clip(width * aspect + 60, 240, 1.25 * width)) // 2 * 2
    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    ax = fig.add_subplot()
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(escape(f"{trace.scenario_name or 'run'}" + (f" ({m_robots} robots)" if m_robots > 1 else "")
                        + (f", x{speed:g}" if speed != 1 else "")), fontsize=10)
    if trace.scenario is not None:
        draw_world(ax, trace.scenario.spec.world)
        draw_reference_paths(ax, trace.scenario)
        for cfg in trace.scenario.controllers:
            goal = cfg.goal_point()
            if goal is not None:
                ax.plot(*goal, "x", color="k", ms=8, mew=2)
    ax.legend(handles=[Line2D([], [], marker="o", ls="", color=c, label=escape(name)) for name, c in colours.items()],
              fontsize=7, loc="upper right", framealpha=0.8, title="mode", title_fontsize=7)

    fig.tight_layout()

    def animated(artist: Any) -> Any:
        artist.set_animated(True)
        return artist

    lw = 1.2 if few else 0.5
    trail = animated(ax.add_collection(LineCollection([], linewidths=lw, alpha=1.0 if few else 0.5)))
    rays = animated(ax.add_collection(LineCollection([], linewidths=0.5, colors="tab:red", alpha=0.45)))
    (hits,) = ax.plot([], [], ".", color="tab:red", ms=3)
    animated(hits)
    links = animated(ax.add_collection(LineCollection([], linewidths=0.9, colors="0.2", linestyles="--")))
    zones = animated(ax.add_collection(EllipseCollection([], [], [], units="xy", offsets=np.zeros((0, 2)),
                                                         offset_transform=ax.transData, facecolors="none",
                                                         edgecolors="tab:green", linewidths=0.8)))
    bodies = animated(ax.add_collection(EllipseCollection(2 * robots.radii, 2 * robots.radii, np.zeros(m_robots),
                                                          units="xy", offsets=robots.xy[:, 0],
                                                          offset_transform=ax.transData, edgecolors="k",
                                                          linewidths=0.6, alpha=0.9)))
    headings = animated(ax.add_collection(LineCollection([], linewidths=1.0 if few else 0.5, colors="k")))
    (targets,) = ax.plot([], [], "^", color="tab:purple", ms=5, mec="k", mew=0.4)
    animated(targets)
    target_lines = animated(ax.add_collection(LineCollection([], linewidths=0.6, colors="tab:purple",
                                                             linestyles=":")))
    clock = animated(ax.text(0.01, 0.99, "", transform=ax.transAxes, ha="left", va="top", fontsize=9,
                             family="monospace", bbox={"fc": "white", "ec": "0.7", "alpha": 0.85}))
    labels = [animated(ax.text(0, 0, "", fontsize=7, zorder=8)) for _ in range(m_robots if few else 0)]
    dynamic = [trail, zones, rays, hits, links, target_lines, bodies, headings, targets, *labels, clock]
    has_rays = bool(robots.sensors) and m_robots <= MAX_RAY_ROBOTS
    from matplotlib.colors import to_rgba_array

    # each sample's mode as a row of one colour table: frames index it instead of looking names up
    names = list(colours)
    palette = to_rgba_array([colours[name] for name in names])
    lookup = {name: i for i, name in enumerate(names)}
    mode_codes = np.vectorize(lookup.__getitem__, otypes=[np.int64])(robots.modes)

    world = None
    if has_rays:
        from hybridnav.scenario import build_world

        world = build_world(trace.scenario.spec.world)

    duration = float(t[-1] - t[0])
    n_frames = int(math.floor(duration * fps / speed + 1e-9)) + 1
    frame_samples = np.clip(np.searchsorted(t, t[0] + np.arange(n_frames) * speed / fps + 1e-9, side="right") - 1,
                            0, n - 1)
    stride = max(1, math.ceil(n / 1500))
    writer = None
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    try:
        writer = _Writer(out, fps, (int(fig.canvas.get_width_height()[0]), int(fig.canvas.get_width_height()[1])))
        for f, k in enumerate(frame_samples):
            xy, th = robots.xy[:, k], robots.theta[:, k]
            start = 0 if few else int(np.searchsorted(t, t[k] - CROWD_TRAIL))
            idx = np.unique(np.r_[np.arange(start, k + 1, stride), k])
            pieces, piece_codes = [], []
            if idx.size > 1:
                for m in range(m_robots):
                    p, c = mode_pieces(robots.xy[m, idx], mode_codes[m, idx])
                    pieces += p
                    piece_codes += c
            trail.set_segments(pieces)
            if pieces:
                trail.set_color(palette[piece_codes])
            bodies.set_offsets(xy)
            bodies.set_facecolor(palette[mode_codes[:, k]])
            tip = xy + robots.radii[:, None] * np.c_[np.cos(th), np.sin(th)]
            headings.set_segments(np.stack([xy, tip], axis=1))
            if has_rays:
                seg_list, hit_list = [], []
                discs = np.c_[xy, robots.radii]
                for ring, members in robots.sensors:
                    if members.size == 0:
                        continue
                    pose = np.c_[xy[members], th[members]]
                    seen = np.broadcast_to(discs, (members.size, *discs.shape)).copy()
                    seen[np.arange(members.size), members, 2] = 0.0
                    ranges = ring.measure(pose, world, seen)
                    origin = ring.ray_poses(pose)[..., :2]
                    ends = ring.hit_points(pose, ranges)
                    seg_list.append(np.stack([origin, ends], axis=2).reshape(-1, 2, 2))
                    hit_list.append(ends[ranges < ring.max_range[None, :] - 1e-9])
                rays.set_segments(np.concatenate(seg_list) if seg_list else [])
                pts = np.concatenate(hit_list) if hit_list else np.zeros((0, 2))
                hits.set_data(pts[:, 0], pts[:, 1])
            if robots.links:
                links.set_segments([np.array([xy[a], xy[b]]) for a, b in robots.links])
            if robots.zones:
                from hybridnav.controllers.dvz import zone_shape

                centres, widths, heights, angles = [], [], [], []
                for m, gains in robots.zones:
                    u, r = robots.speed[m, k]
                    zone = zone_shape(np.array([u]), np.array([r if gains.K_ay > 0 else 0.0]), gains)
                    c, s = math.cos(th[m]), math.sin(th[m])
                    off = (-zone.a_x[0], -zone.a_y[0])
                    centres.append(xy[m] + (c * off[0] - s * off[1], s * off[0] + c * off[1]))
                    widths.append(2 * zone.c_x[0])
                    heights.append(2 * zone.c_y[0])
                    angles.append(math.degrees(th[m]))
                zones.set_offsets(np.array(centres))
                zones.set_widths(widths)
                zones.set_heights(heights)
                zones.set_angles(angles)
            tk = robots.targets[:, k]
            shown = np.isfinite(tk).all(axis=1)
            targets.set_data(tk[shown, 0], tk[shown, 1])
            target_lines.set_segments(np.stack([xy[shown], tk[shown]], axis=1) if shown.any() else [])
            for m, label in enumerate(labels):
                label.set_position(xy[m] + robots.radii[m] * 1.1)
                label.set_text(escape(f"{trace.robot_names[m]}: {robots.modes[m, k]}") if m_robots > 1
                               else escape(str(robots.modes[m, k])))
            clock.set_text(f"t = {t[k]:7.2f} s")
            fig.canvas.restore_region(background)
            for artist in dynamic:
                ax.draw_artist(artist)
            fig.canvas.blit(fig.bbox)
            frame = np.asarray(fig.canvas.buffer_rgba())[..., :3]
            writer.add(frame)
            if progress is not None and (f % 5 == 0 or f == n_frames - 1):
                progress((f + 1) / n_frames)
        writer.finish()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    finally:
        plt.close(fig)
    return out


def animate_run_dir(run_dir: str | Path, out: str | Path, *, speed: float = 1.0, fps: float = 20.0,
                    width: int = 800, progress: Callable[[float], None] | None = None,
                    note: Callable[[str], None] | None = None) -> Path:
    """Animate a run directory (``trace.csv`` or ``trace.parquet``); the run is simulated again from
    its scenario for what the files do not hold (virtual targets) when a robot follows a path.

    Returns
    -------
    Path
    """
    from hybridnav.viz._rundata import load_run

    _checked_options(out, speed, fps)
    data = load_run(run_dir)
    note = note or (lambda message: None)
    full = None
    if data.scenario is None:
        note(f"{data.directory}: the scenario file was not found unchanged: no world, sensor rays or zones")
    elif any(getattr(cfg, "path", None) is not None or getattr(cfg, "reference", None) is not None
             for cfg in data.scenario.controllers):
        import warnings

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            full = data.resimulate()
        for w in caught:
            note(str(w.message))
    return animate(data.trace, out, speed=speed, fps=fps, full=full, width=width, progress=progress)
