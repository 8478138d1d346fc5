"""Figures of a sweep store: outcome histograms, outcomes by varied parameter, start positions."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.viz._plots import draw_world, escape, require_matplotlib, save_figure

__all__ = ["parameter_label", "store_figures"]

_UNITS = {"v_max": "m/s", "omega_max": "rad/s", "accel_max": "m/s²", "alpha_max": "rad/s²", "radius": "m",
          "margin": "m", "goal_radius": "m", "dt": "s", "duration": "s", "noise_std": "m", "max_range": "m",
          "speed": "m/s", "distance": "m", "d_detect": "m", "period": "s", "mass": "kg", "inertia": "kg m²",
          "bearing": "rad", "v_avoid": "m/s", "l1": "m", "l": "m", "xi": "m", "epsilon": "m"}
_VECTORS = {"start": ("x (m)", "y (m)", "heading (rad)"), "goal": ("x (m)", "y (m)", "heading (rad)"),
            "center": ("x (m)", "y (m)")}


def parameter_label(key: str, robots: list[str] | None = None) -> str:
    """A reader's axis label for a varied parameter path.

    ``robots[0].start[1]`` -> ``"start y (m)"``, ``robots[0].controller.gains.K_v`` -> ``"gain K_v"``,
    ``robots[0].limits.v_max`` -> ``"v_max (m/s)"``, ``world.obstacles[2].circle.radius`` ->
    ``"obstacle 2 radius (m)"``; the robot's name is added when the sweep has several robots
    entries (``robots``).
    """
    parts = key.split(".")
    prefix = ""
    robot = re.fullmatch(r"robots\[(\d+)\]", parts[0])
    if robot and robots and len(robots) > 1 and int(robot.group(1)) < len(robots):
        prefix = f"{robots[int(robot.group(1))]} "
    obstacle = re.fullmatch(r"obstacles\[(\d+)\]", parts[1]) if len(parts) > 1 and parts[0] == "world" else None
    if obstacle:
        prefix = f"obstacle {obstacle.group(1)} "
    leaf = parts[-1]
    component = re.fullmatch(r"(\w+)\[(\d+)\]", leaf)
    if component:
        name, k = component.group(1), int(component.group(2))
        names = _VECTORS.get(name)
        if names and k < len(names):
            return f"{prefix}{name.replace('center', 'centre')} {names[k]}"
        return f"{prefix}{name} [{k}]"
    if "gains" in parts[:-1]:
        return f"{prefix}gain {leaf}"
    unit = _UNITS.get(leaf)
    return f"{prefix}{leaf.replace('_', ' ') if leaf in ('noise_std', 'goal_radius') else leaf}" + (f" ({unit})" if unit else "")


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def _base_scenario(meta: dict[str, Any]) -> Any:
    """The sweep's scenario (before any variation), or ``None``."""
    from hybridnav.errors import ScenarioError
    from hybridnav.scenario import scenario_from_dict

    try:
        scenario = scenario_from_dict(json.loads(meta["campaign"])["scenario"])
    except (KeyError, TypeError, ValueError, ScenarioError):
        return None
    return scenario


def store_figures(path: str | Path, out_dir: str | Path, *, fmt: str = "png") -> list[Path]:
    """Figures of a store in ``out_dir``: ``outcomes`` (histograms of goal time, clearance and
    switches), ``by_<parameter>`` (success and collision rates, and the goal time or clearance
    percentiles, per group of a varied parameter) and ``starts`` (start positions coloured by
    outcome, over the world's obstacles) when start positions vary.

    Returns
    -------
    list of Path
    """
    from matplotlib.ticker import MaxNLocator

    from hybridnav.campaign import group_statistics, numeric_column, parameter_columns, parameter_groups, read_store

    plt = require_matplotlib()
    meta, rows = read_store(path)
    out_dir = Path(out_dir)
    written: list[Path] = []
    if not rows:
        return written
    robots = meta.get("robots") or []
    done = [r for r in rows if r["status"] == "done"]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), layout="constrained")
    for ax, (column, label) in zip(axes, (("t_goal", "time to goal (s)"), ("min_clearance", "min clearance (m)"),
                                          ("switches", "switches per run"))):
        x = numeric_column([r[column] for r in done])
        x = x[np.isfinite(x)]
        if x.size:
            ax.hist(x, bins=min(40, max(5, int(np.sqrt(x.size)))), color="tab:blue", alpha=0.8)
        else:
            ax.text(0.5, 0.5, "no values", transform=ax.transAxes, ha="center", color="0.4")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    fig.suptitle(escape(f"{meta['name']}: outcomes of {len(rows)} runs"))
    written.append(save_figure(fig, out_dir / f"outcomes.{fmt}"))
    has_goal = any(r["reached_goal"] is not None for r in rows)
    params = parameter_columns(meta, rows)
    for key, values in params.items():
        groups = parameter_groups(values)
        if len(groups) < 2:
            continue
        stats = [group_statistics([r for r, m in zip(rows, mask) if m], has_goal) for _, mask in groups]
        labels = [escape(g[0]) for g in groups]
        pos = np.arange(len(labels))
        fig, (ax_rate, ax_value) = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True, layout="constrained")
        width = 0.38 if has_goal else 0.6
        if has_goal:
            ax_rate.bar(pos - width / 2, [100 * (s["success_rate"] or 0.0) for s in stats], width, color="tab:green",
                        label="reached the goal")
        ax_rate.bar(pos + (width / 2 if has_goal else 0.0), [100 * (s["collision_rate"] or 0.0) for s in stats], width,
                    color="tab:red", label="collided")
        ax_rate.set_ylabel("runs (%)")
        ax_rate.set_ylim(0, 105)
        ax_rate.legend(fontsize=8, loc="best")
        ax_rate.set_title(escape(f"{meta['name']}: outcomes by {parameter_label(key, robots)}"))
        if has_goal:
            p50 = numeric_column([s["t_goal"]["p50"] for s in stats])
            lo = p50 - numeric_column([s["t_goal"]["p5"] for s in stats])
            hi = numeric_column([s["t_goal"]["p95"] for s in stats]) - p50
            ax_value.errorbar(pos, p50, yerr=np.vstack([lo, hi]), fmt="o", color="tab:blue", capsize=4,
                              label="time to goal: median, 5-95 %")
            ax_value.set_ylabel("time to goal (s)")
        else:
            p50 = numeric_column([s["min_clearance"]["p50"] for s in stats])
            p5 = numeric_column([s["min_clearance"]["p5"] for s in stats])
            ax_value.plot(pos, p50, "o", color="tab:blue", label="min clearance: median")
            ax_value.plot(pos, p5, "v", color="tab:purple", label="min clearance: 5 %")
            ax_value.set_ylabel("min clearance (m)")
        ax_value.legend(fontsize=8, loc="best")
        ax_value.set_xticks(pos, labels, rotation=30 if max(len(x) for x in labels) > 6 else 0,
                            ha="right" if max(len(x) for x in labels) > 6 else "center")
        ax_value.set_xlabel(escape(parameter_label(key, robots)))
        written.append(save_figure(fig, out_dir / f"by_{_safe(key)}.{fmt}"))
    start_keys = [k for k in params if re.fullmatch(r"robots\[\d+\]\.start\[0\]", k)]
    for key in start_keys[:1]:
        ys_key = key[:-3] + "[1]"
        if ys_key not in params:
            continue
        xs, ys = numeric_column(params[key]), numeric_column(params[ys_key])
        ok = np.array([r["status"] == "done" and r["collided"] != 1 and (r["reached_goal"] == 1 or not has_goal)
                       for r in rows])
        fig, ax = plt.subplots(figsize=(6, 5.5), layout="constrained")
        scenario = _base_scenario(meta)
        if scenario is not None:
            draw_world(ax, scenario.spec.world)
            for cfg in scenario.controllers:
                if cfg.goal_point() is not None:
                    ax.plot(*cfg.goal_point(), "x", color="k", ms=8, mew=2, zorder=4)
        ax.scatter(xs[ok], ys[ok], s=8, color="tab:green", label="reached the goal" if has_goal else "no collision",
                   zorder=3)
        ax.scatter(xs[~ok], ys[~ok], s=10, marker="x", color="tab:red", label="failed", zorder=3)
        ax.set_aspect("equal", adjustable="datalim")
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.yaxis.set_major_locator(MaxNLocator(6))
        ax.set_xlabel(escape(parameter_label(key, robots)))
        ax.set_ylabel(escape(parameter_label(ys_key, robots)))
        ax.set_title(escape(f"{meta['name']}: start positions by outcome ({int(ok.sum())} of {len(rows)} succeeded)"))
        ax.legend(loc="best", fontsize=8)
        written.append(save_figure(fig, out_dir / f"starts.{fmt}"))
    return written
