"""Seed 002 (Armah et al., AJEAS 2014): Corke's controllers and Egerstedt's navigation.

Every number is produced from a bundled ``002-*`` scenario; each row's note says which parts of
its set-up are reconstructed ([R]) or chosen here ([D]) — the scenario descriptions say more.
Tolerances follow docs/seed002.md §2.5.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.data import scenario_path
from hybridnav.reproduce._report import PaperResult, Row
from hybridnav.scenario import load_scenario, scenario_from_dict
from hybridnav.sim import simulate

__all__ = ["reproduce", "follow_wall_exits", "blend_weights", "verification_figure"]

TITLE = "Armah et al. 2014 — Corke controllers, Egerstedt GTG/AO/FW navigation"

_FW = ("follow_wall_cw", "follow_wall_ccw")


def _paths_figure(trace: Any, title: str, path: Path) -> Path:
    from hybridnav.viz import paths, save_figure

    return save_figure(paths(trace, title=title).figure, path)


def _move_to_point(out_dir: Path) -> tuple[list[Path], list[Row]]:
    scenario = load_scenario(scenario_path("002-move-to-point"))
    trace = simulate(scenario)
    final = trace.metrics[0]["robot"]["final"]
    goal = np.array(scenario.controllers[0].goal)
    error = float(np.hypot(*(np.array(final[:2]) - goal)))
    fig = _paths_figure(trace, "Move to a point (paper Fig. 21)", out_dir / "move_to_point.png")
    rows = [
        Row("002", "move to point: final (x, y)", (4.9920, 5.0036), (final[0], final[1]), "info",
            None, "start (5, 9, pi) [R]; K_v = 8 as printed [R]; limits [D]", kind="paper"),
        Row("002", "move to point: final distance to goal (m)", 0.0088, error, "<= 0.01",
            error <= 0.01, "docs/seed002.md §2.5 check 1"),
    ]
    return [fig], rows


def _pose_polar(trace: Any, goal: np.ndarray, direction: float) -> np.ndarray:
    from hybridnav.controllers.pose import pose_polar_coordinates

    x = trace.pose[0, 0, : int(trace.n_recorded[0])]
    rho, alpha, beta = pose_polar_coordinates(x[:, 0], x[:, 1], x[:, 2], goal[0], goal[1], goal[2], direction)
    return np.stack([rho, alpha, beta], axis=1)


def _move_to_pose(out_dir: Path) -> tuple[list[Path], list[Row]]:
    scenario = load_scenario(scenario_path("002-move-to-pose"))
    trace = simulate(scenario)
    cfg = scenario.controllers[0]
    goal = np.array(cfg.goal, dtype=float)
    m = trace.metrics[0]["robot"]
    final = np.array(m["final"])
    rho = float(np.hypot(*(final[:2] - goal[:2])))
    heading_error = abs(math.remainder(final[2] - goal[2], 2 * math.pi))
    direction = float(trace.controller_state[0][0, 0, 0])
    # without the stop rule (rho, alpha, beta) -> 0
    data = scenario.spec.model_dump(mode="python")
    data["robots"][0]["controller"] = {**cfg.model_dump(mode="python"), "stop_at_goal": False}
    data["sim"].update(duration=20.0, stop="duration")
    free = simulate(scenario_from_dict(data))
    polar = _pose_polar(free, goal, direction)
    # alpha and beta are undefined at rho = 0: judge while rho is still resolved
    resolved = polar[:, 0] > 1e-9
    residual = float(np.abs(polar[resolved]).max(axis=1).min())
    fig = _paths_figure(trace, "Move to a pose (paper Fig. 22), reverse driving", out_dir / "move_to_pose.png")
    reported = (4.9451, 5.0004, 2.7693)
    position_gap = float(np.hypot(final[0] - reported[0], final[1] - reported[1]))
    rows = [
        Row("002", "move to pose: final (x, y, theta)", reported, tuple(final), "position within 0.01 m",
            position_gap <= 0.01, "start (9, 5, 0) and goal (5, 5, pi) [R]; Corke limits [D]; reverse driving", kind="paper"),
        Row("002", "move to pose: rho at the stop (m)", 0.0549, rho, "0.05 ± 0.005 (stop rule rho < 0.05 [R])",
            abs(rho - 0.05) <= 0.005, "docs/seed002.md §2.5 check 2"),
        Row("002", "move to pose: |theta - theta*| at the stop (rad)", 0.372, heading_error,
            "> heading_tol 0.05 (not yet converged)", heading_error > 0.05, "docs/seed002.md §2.5 check 2"),
        Row("002", "move to pose without stop rule: smallest max |(rho, alpha, beta)| in 20 s", 0.0, residual,
            "<= 1e-3", residual <= 1e-3,
            "docs/seed002.md §2.5 check 2, judged while rho > 1e-9 (alpha, beta are undefined at rho = 0); reverse driving"),
    ]
    return [fig], rows


def _follow_line(out_dir: Path) -> tuple[list[Path], list[Row]]:
    from hybridnav.controllers.line import line_distance, line_heading

    scenario = load_scenario(scenario_path("002-follow-line"))
    trace = simulate(scenario)
    cfg = scenario.controllers[0]
    x = trace.pose[0, 0, -1]
    d = float(line_distance(x[0], x[1], cfg.line))
    heading = abs(math.remainder(x[2] - line_heading(cfg.line), 2 * math.pi))
    fig = _paths_figure(trace, "Follow a line (paper Fig. 23)", out_dir / "follow_line.png")
    rows = [
        Row("002", "follow line: |d| at 20 s (m)", 0.0, abs(d), "< 1e-4", abs(d) < 1e-4,
            "Corke's Fig. 4.9: line x - 2y + 4 = 0 as [-1, 2, -4], start (8, 5, pi/2) [D]; docs/seed002.md §2.5 check 3"),
        Row("002", "follow line: |theta - theta*| at 20 s (rad)", 0.0, heading, "< 1e-3", heading < 1e-3,
            "docs/seed002.md §2.5 check 3"),
    ]
    return [fig], rows


def _follow_circle(out_dir: Path) -> tuple[list[Path], list[Row]]:
    scenario = load_scenario(scenario_path("002-follow-circle"))
    trace = simulate(scenario)
    ctrl_cfg = scenario.controllers[0]
    n = int(trace.n_recorded[0])
    t = trace.t[:n]
    x = trace.pose[0, 0, :n]
    sign = -1.0 if ctrl_cfg.direction == "cw" else 1.0
    phi = ctrl_cfg.phase + sign * 2 * math.pi * ctrl_cfg.frequency * t
    target = np.array(ctrl_cfg.center) + ctrl_cfg.radius * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    error = np.hypot(*(target - x[:, :2]).T) - ctrl_cfg.gains.distance
    last = t >= t[-1] - 5.0
    worst = float(np.abs(error[last]).max())
    speed = float(trace.speed[0, 0, n - 1, 0])
    integral_speed = float(ctrl_cfg.gains.K_i * trace.controller_state[0][0, n - 1, 0])
    fig = _paths_figure(trace, "Follow a circle (paper Fig. 24)", out_dir / "follow_circle.png")
    rows = [
        Row("002", "follow circle: max |e| over the last 5 s (m)", 0.0, worst, "< 1e-3", worst < 1e-3,
            "d* = 0.05, K_h = 5, start (0, 0, 0) [D]; docs/seed002.md §2.5 check 4"),
        Row("002", "follow circle: speed held by the integral K_i ∫e (m/s)", speed, integral_speed,
            "within 2 % of v", abs(integral_speed - speed) <= 0.02 * abs(speed), "docs/seed002.md §2.5 check 4"),
    ]
    return [fig], rows


def follow_wall_exits(trace: Any, *, run: int = 0, robot: int = 0) -> list[dict[str, Any]]:
    """Every follow-wall exit to GTG of a ``gtg_ao_fw`` robot with the progress and clear-shot
    values re-evaluated from the trace (``distance``, ``d_tau``, ``shot``, ``progress``, ``clear``)."""
    from hybridnav.controllers.egerstedt import replay_perception

    name = trace.robot_names[robot]
    events = [e for e in trace.events_of(run, name) if e.source in _FW and e.target == "go_to_goal"]
    if not events:
        return []
    samples = [int(np.argmin(np.abs(trace.t - e.t))) for e in events]
    seen = replay_perception(trace, samples, run=run, robot=robot)
    gains = seen.gains
    d_tau = seen.z[:, 2]
    out = []
    for i, e in enumerate(events):
        out.append({"t": e.t, "distance": float(seen.goal_distance[i]), "d_tau": float(d_tau[i]),
                    "shot": float(seen.shot[i]),
                    "progress": bool(seen.goal_distance[i] < d_tau[i] - gains.progress_margin),
                    "clear": bool(seen.shot[i] > 0)})
    return out


def blend_weights(trace: Any, *, run: int = 0, robot: int = 0) -> np.ndarray:
    """``sigma(Delta)`` at every recorded sample in the blended mode (re-measured)."""
    from hybridnav.controllers.egerstedt import blend_weight, replay_perception

    names = trace.mode_names[robot]
    if "blended" not in names:
        return np.zeros(0)
    n = int(trace.n_recorded[run])
    samples = np.flatnonzero(trace.mode[run, robot, :n] == names.index("blended"))
    if samples.size == 0:
        return np.zeros(0)
    seen = replay_perception(trace, samples, run=run, robot=robot)
    return blend_weight(seen.delta, seen.gains.beta)


def _navigation_checks(trace: Any) -> tuple[dict[str, Any], list[dict[str, Any]], np.ndarray]:
    m = trace.metrics[0][trace.robot_names[0]]
    return m, follow_wall_exits(trace), blend_weights(trace)


def _navigation(out_dir: Path) -> tuple[list[Path], list[Row], list[str]]:
    from hybridnav.viz import save_figure, timeline

    figures: list[Path] = []
    rows: list[Row] = []
    notes: list[str] = []
    scenario = load_scenario(scenario_path("002-navigation"))
    trace = simulate(scenario)
    m, exits, sigma = _navigation_checks(trace)
    final = np.array(m["final"])
    goal = np.array(scenario.controllers[0].goal)
    gap = float(np.hypot(*(final[:2] - goal)))
    figures.append(_paths_figure(trace, "Navigation, sim.I.am set-up (paper Fig. 25a)", out_dir / "navigation.png"))
    figures.append(save_figure(timeline(trace, title="Navigation: mode timeline").figure,
                               out_dir / "navigation_modes.png"))
    fw_ok = all(e["progress"] and e["clear"] for e in exits)
    rows += [
        Row("002", "navigation: final (x, y, theta)", (1.0077, 0.9677, 1.1059), tuple(final), "info", None,
            "obstacle layout [R]; goal (1, 1) [R]; goal_radius 0.035 [R]; Khepera III working set", kind="paper"),
        Row("002", "navigation: final distance to (1, 1) (m)", 0.0332, gap, "<= 0.04", gap <= 0.04,
            "docs/seed002.md §2.5 check 6"),
        Row("002", "navigation: time to the goal (s)", 35.0, m["t_goal"], "about 35 s (info)", None,
            "the path length depends on the reconstructed layout", kind="paper"),
        Row("002", "navigation: goal reached without contact", True,
            bool(m["reached_goal"] and not m["collided"]), "reached, min clearance > 0",
            bool(m["reached_goal"] and not m["collided"]), f"min clearance {m['min_clearance']:.3f} m; check 5"),
        Row("002", "navigation: follow-wall left only with progress and clear shot", True, fw_ok,
            f"all {len(exits)} exits", fw_ok, "re-evaluated from the trace; docs/seed002.md §2.5 check 5"),
        Row("002", "navigation: sigma(Delta) range in the blended mode", "[0, 1]",
            (float(sigma.min()), float(sigma.max())) if sigma.size else "not blended",
            "within [0, 1]", bool(sigma.size == 0 or (sigma.min() >= 0 and sigma.max() <= 1)), "check 5"),
    ]
    timeline = ", ".join(f"{e.t:.2f} s {e.source} -> {e.target} ({e.reason})" for e in trace.events_of(0))
    notes.append(f"Navigation mode timeline: {timeline}.")

    x80 = load_scenario(scenario_path("002-navigation-x80sv"))
    trace = simulate(x80)
    m, exits, _ = _navigation_checks(trace)
    final = np.array(m["final"])
    figures.append(_paths_figure(trace, "Navigation, Dr Robot X80SV (paper Fig. 25b)", out_dir / "navigation_x80sv.png"))
    rows += [
        Row("002", "X80SV: final (x, y, theta)", (2.0197, 0.0266, 0.0096), tuple(final), "info", None,
            "box layout [R]; IR ring [D]; heading PID instead of the motor-level PIDs [R]", kind="paper"),
        Row("002", "X80SV: target (2, 0) reached without contact", True,
            bool(m["reached_goal"] and not m["collided"]), "reached, min clearance > 0",
            bool(m["reached_goal"] and not m["collided"]), f"min clearance {m['min_clearance']:.3f} m"),
    ]
    for name, title in (("002-u-trap", "U-shaped trap"), ("002-corridor", "L-shaped corridor"),
                        ("002-office", "Office floor")):
        trace = simulate(load_scenario(scenario_path(name)))
        m, exits, _ = _navigation_checks(trace)
        ok = bool(m["reached_goal"] and not m["collided"] and all(e["progress"] and e["clear"] for e in exits))
        figures.append(_paths_figure(trace, f"Navigation: {title} [D]", out_dir / f"{name[4:]}.png"))
        rows.append(Row("002", f"{title}: goal reached, no contact, FW exits valid", True, ok,
                        "reached, min clearance > 0", ok,
                        f"t_goal {m['t_goal']} s, min clearance {m['min_clearance']:.3f} m, {m['switches']} switches",
                        kind="extension"))
    return figures, rows, notes


#: the verified box of the reachability figure: half-widths (m, m, rad) around 002-navigation's
#: start, and the horizon (s): go-to-goal up to the block's sensor range (from a box of 2 mm the
#: enclosure goes into blended at 1.93 s and stops there: chattering at its guards, see
#: docs/verification.md)
VERIFY_BOX = (0.005, 0.005, 0.005)
VERIFY_HORIZON = 1.5


def verification_figure(out_dir: Path) -> tuple[list[Path], list[Row]]:
    """Reachability of the navigation scene: the enclosure of every trajectory from a small box
    around 002-navigation's start over its go-to-goal part (:func:`hybridnav.verify.verify_scenario`) as boxes in the
    plane, with simulated paths from the box's corners, centre and random points; rows: the
    verdict, how far the enclosure reaches, and the simulated poses outside it (a pose counts as
    outside when it leaves the enclosure step of its time by more than ``2 dt`` times the speed
    ``v0`` in position and a turn rate of 20 rad/s in heading, the simulator's switching delay).
    """
    import time

    from matplotlib.patches import Rectangle

    from hybridnav.verify import verify_scenario
    from hybridnav.viz import draw_world, require_matplotlib, save_figure

    data = load_scenario(scenario_path("002-navigation")).spec.model_dump(mode="python")
    robot = data["robots"][0]
    data["verify"] = {"horizon": VERIFY_HORIZON,
                      "initial_box": {robot["name"]: dict(zip(("x", "y", "theta"), VERIFY_BOX))}}
    data["sim"].update({"duration": VERIFY_HORIZON, "stop": "duration"})
    scenario = scenario_from_dict(data)
    start = time.process_time()
    verdict = verify_scenario(scenario, n_split=1)[robot["name"]]
    seconds = time.process_time() - start
    env = verdict.envelope
    rng = np.random.default_rng(0)
    unit = np.vstack([np.array(np.meshgrid(*[[-1, 0, 1]] * 3)).reshape(3, -1).T, rng.uniform(-1, 1, (5, 3))])
    poses = np.array(robot["start"]) + unit * np.array(VERIFY_BOX)
    trace = simulate(scenario, runs=len(poses), initial_poses=poses[:, None, :])
    samples = trace.pose[:, 0]
    dt = scenario.spec.sim.dt
    v0 = scenario.controllers[0].gains.v0
    reach_t = float(env.t1[-1]) if env is not None and env.n_steps else 0.0
    plt = require_matplotlib()
    fig, ax = plt.subplots(figsize=(7, 5.5), layout="constrained")
    outside = 0
    if env is not None and env.n_steps:
        keep = trace.t <= env.t1[-1]
        k = np.minimum(np.searchsorted(env.t1, trace.t[keep], side="left"), env.n_steps - 1)
        tol = 2.0 * dt * np.array([v0, v0, 20.0]) + 1e-9
        inside = (samples[:, keep] >= env.lo[k, :3][None] - tol) & (samples[:, keep] <= env.hi[k, :3][None] + tol)
        outside = int((~inside.all(axis=2)).sum())
        for blo, bhi in env.boxes[:: max(1, len(env.boxes) // 600)]:
            for a, b in zip(np.atleast_2d(blo), np.atleast_2d(bhi)):
                ax.add_patch(Rectangle((a[0], a[1]), b[0] - a[0], b[1] - a[1], fc="tab:blue", ec="tab:blue",
                                       alpha=0.3, lw=0.5))
    draw_world(ax, scenario.spec.world)
    for r in range(samples.shape[0]):
        ax.plot(samples[r, :, 0], samples[r, :, 1], color="k", lw=0.4)
    ax.set_xlim(-0.02, 0.3)
    ax.set_ylim(-0.02, 0.42)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Navigation: enclosure (blue) to t = {reach_t:.2f} s of {VERIFY_HORIZON:g} s, safe = {verdict.safe};"
                 f" {samples.shape[0]} simulated paths (black)", fontsize=9)
    box_text = f"box ±{VERIFY_BOX[0]:g}/{VERIFY_BOX[1]:g}/{VERIFY_BOX[2]:g} at the start, {VERIFY_HORIZON:g} s"
    rows = [
        Row("002", f"verify navigation: safe ({box_text})", "true or the reason", verdict.safe, "info", None,
            f"clearance bound {verdict.min_clearance_lower_bound:.3f} m" if verdict.safe else verdict.reason,
            kind="extension"),
        Row("002", "verify navigation: enclosure reaches (s)", VERIFY_HORIZON, reach_t, "= horizon",
            reach_t >= VERIFY_HORIZON * (1 - 1e-9), f"modes {', '.join(verdict.modes_visited)}; {seconds:.0f} s CPU",
            kind="extension"),
        Row("002", "verify navigation: simulated poses outside the enclosure", 0, outside, "0", outside == 0,
            f"{samples.shape[0]} trajectories at dt = {dt:g} s, tolerance 2 dt (v0, 20 rad/s)", kind="extension"),
    ]
    return [save_figure(fig, Path(out_dir) / "reachability.png")], rows


def reproduce(out_dir: Path) -> PaperResult:
    figures: list[Path] = []
    rows: list[Row] = []
    notes = [
        "Reconstructions: move-to-point start (5, 9, pi); move-to-pose start (9, 5, 0) and goal (5, 5, pi) with "
        "the stop rule rho < 0.05; line x - 2y + 4 = 0 (written [-1, 2, -4], Corke's direction) from (8, 5, pi/2); circle d* = 0.05, K_h = 5; navigation "
        "obstacle layout, goal radius and X80SV sensors. See docs/seed002.md.",
    ]
    for part in (_move_to_point, _move_to_pose, _follow_line, _follow_circle):
        f, r = part(out_dir)
        figures += f
        rows += r
    f, r, n = _navigation(out_dir)
    vf, vr = verification_figure(out_dir)
    return PaperResult("002", TITLE, figures=figures + f + vf, rows=rows + r + vr, notes=notes + n)
