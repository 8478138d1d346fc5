"""Seed 003 (Lapierre, Zapata & Lepinay, IJRR 2007): path following with a controlled virtual
target and Deformable Virtual Zone avoidance, with the corner situation.

The paper's scenes are illegible; the docs/seed003.md §5 prototype scenes are run instead (bundled
``003-*.yaml``): a circle on the path, an offset circle, two circles, a wall of five circles and
a U-trap, plus the dynamic robot and a curved waypoint path. Figures: the paths with the robot
and its zone at a few instants (the paper's Tables 2-3), the forward speed over time (Fig. 7:
dots without an obstacle in the zone, stars with one), the virtual target's abscissa ``s(t)``
(Table 1(d): it moves backwards while the robot skirts an obstacle) and ``V1`` / ``V2`` over time.
Rows: the docs/seed003.md §5 prototype's minimum clearances, docs/seed003.md §6 properties 9-13.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.controllers.dvz import dvz_law, zone_shape
from hybridnav.data import scenario_path
from hybridnav.reproduce._report import PaperResult, Row
from hybridnav.scenario import build_groups, build_world, load_scenario, scenario_from_dict
from hybridnav.sim import simulate

__all__ = ["CLEARANCE_TOL", "PROTOTYPE", "SCENES", "TITLE", "law_along", "mirror_gap", "reproduce", "run_case"]

TITLE = "Lapierre et al. 2007 — path following + Deformable Virtual Zone"

#: label -> (bundled scenario, docs/seed003.md §5 prototype minimum clearance, centre to surface, m)
PROTOTYPE: dict[str, tuple[str, float]] = {
    "circle on the path": ("003-obstacle-on-path", 0.35),
    "offset circle": ("003-offset-obstacle", 0.36),
    "two circles": ("003-two-circles", 0.35),
    "5-circle wall": ("003-wall", 0.29),
    "U-trap": ("003-u-trap", 0.26),
}
#: every bundled seed-003 scene by label
SCENES: dict[str, str] = {**{k: v[0] for k, v in PROTOTYPE.items()}, "dynamic robot": "003-dynamic-robot",
                          "curved path": "003-curved-path"}
#: tolerance (m) on the prototype clearances: the scene geometries of scenes 3-5 are
#: reconstructions ([D]), and the prototype's zone width was constant (ours grows by 0.1 |u|)
CLEARANCE_TOL = 0.03
_RETURN_TOL = 0.05  # docs/seed003.md §6 property 10
_CHECK = "docs/seed003.md §6"


def law_along(scenario: Any, trace: Any, run: int = 0) -> dict[str, np.ndarray]:
    """The combined law re-evaluated at every recorded sample of robot 0 (shape ``(S,)`` each).

    The law is a pure function of the pose, the controller state, the readings and the mode,
    all recorded (or re-measured: the belt has no noise in the bundled scenes), so this gives
    ``I``, ``I_l``, ``I_r``, ``V1``, ``y1``, ``psi``, ``s_dot`` ... as the controller saw them.
    """
    world = build_world(scenario.spec.world)
    group = build_groups(scenario, world)[0]
    ctrl = group.controller
    n = int(trace.n_recorded[run])
    pose = trace.pose[run, 0, :n]
    z = trace.controller_state[0][run, :n]
    corner = np.array(trace.mode_labels(run, 0)[:n]) == "corner"
    ranges = group.sensors[ctrl.sensor].measure(pose, world)
    speed = trace.speed[run, 0, :n, 0] if ctrl.dynamic else None
    return dvz_law(pose[:, 0], pose[:, 1], pose[:, 2], z[:, 0], z[:, 1], z[:, 2], z[:, 3], corner, ranges,
                   ctrl.path, ctrl.gains, bearings=ctrl.bearings, max_range=ctrl.max_range, speed=speed)


def run_case(name: str, *, data: dict[str, Any] | None = None, backend: str = "auto") -> dict[str, Any]:
    """Simulate a bundled scene (or the scenario ``data``) on ``backend``; the trace and what the rows read."""
    scenario = scenario_from_dict(data) if data is not None else load_scenario(scenario_path(name))
    trace = simulate(scenario, backend=backend)
    n = int(trace.n_recorded[0])
    metrics = trace.metrics[0]["robot"]
    law = law_along(scenario, trace)
    mode = np.array(trace.mode_labels(0, 0)[:n])
    s = trace.controller_state[0][0, :n, 0]
    return {
        "scenario": scenario, "trace": trace, "metrics": metrics, "t": trace.t[:n], "pose": trace.pose[0, 0, :n],
        "speed": trace.speed[0, 0, :n], "mode": mode, "s": s, "law": law, "lyapunov": trace.lyapunov[0, 0, :n],
        "radius": scenario.spec.robots[0].radius,
        # centre to surface, as docs/seed003.md §5 (the summary's clearance is body to surface)
        "clearance": metrics["min_clearance"] + scenario.spec.robots[0].radius,
        "corner_time": float(np.sum(mode == "corner") * trace.dt),
        "backtrack": float(np.max(np.maximum.accumulate(s) - s)),
    }


def mirrored(data: dict[str, Any]) -> dict[str, Any]:
    """The scenario ``data`` mirrored in the x axis (``y -> -y``; a line path must be ``y = 0``)."""
    out = {**data, "world": {**data["world"]}, "robots": [dict(r) for r in data["robots"]]}
    out["world"]["obstacles"] = [
        {**o, "circle": {**o["circle"], "center": [o["circle"]["center"][0], -o["circle"]["center"][1]]}}
        for o in data["world"]["obstacles"]]
    robot = out["robots"][0]
    x, y, theta = robot["start"]
    robot["start"] = [x, -y, -theta]
    return out


def mirror_gap(data: dict[str, Any], *, literal_Id: bool, duration: float | None = None) -> float:
    """Largest distance between the trajectory of ``data`` and the mirror image of the trajectory
    of its mirrored scene (m), with the reference or the printed desired intrusion."""
    import copy

    data = copy.deepcopy(data)
    robot = data["robots"][0]
    robot["controller"] = {**robot["controller"],
                           "gains": {**robot["controller"].get("gains", {}), "literal_Id": literal_Id}}
    if duration is not None:
        data["sim"] = {**data["sim"], "duration": duration}
    a = simulate(scenario_from_dict(data)).pose[0, 0]
    b = simulate(scenario_from_dict(mirrored(data))).pose[0, 0]
    return float(np.max(np.hypot(a[:, 0] - b[:, 0], a[:, 1] + b[:, 1])))


def _scenario_data(name: str) -> dict[str, Any]:
    from hybridnav.scenario import load_yaml_text

    return load_yaml_text(scenario_path(name).read_text())


# ------------------------------------------------------------------------------ rows


def _free_increase(case: dict[str, Any]) -> float:
    """Largest step-to-step rise of the logged Lyapunov function while the zone is free and the
    previous sample was free too, relative to its value (0 when it never rises)."""
    v = case["lyapunov"]
    free = case["law"]["I"] == 0.0
    both = free[1:] & free[:-1] & (case["mode"][1:] == "nominal")
    rise = (v[1:] - v[:-1]) / np.maximum(v[:-1], 1e-300)
    return float(max(np.max(rise[both], initial=0.0), 0.0))


def _rows(cases: dict[str, dict[str, Any]], gaps: dict[str, float]) -> list[Row]:
    rows = []
    for label, (_, reported) in PROTOTYPE.items():
        case = cases[label]
        rows.append(Row("003", f"{label}: min clearance, centre to surface (m)", reported, case["clearance"],
                        f"±{CLEARANCE_TOL}", abs(case["clearance"] - reported) <= CLEARANCE_TOL,
                        f"docs/seed003.md §5 prototype; {case['metrics']['switches']} corner switches"))
    worst = min(cases.values(), key=lambda c: c["clearance"] - c["radius"])
    rows.append(Row("003", "no collision: min over the scenes of clearance − robot radius (m)", "> 0",
                    worst["clearance"] - worst["radius"], "> 0", bool(worst["clearance"] > worst["radius"]),
                    f"{_CHECK} property 9, all {len(cases)} scenes"))
    line_cases = {k: c for k, c in cases.items() if k != "curved path"}
    y1 = max(abs(float(c["law"]["y1"][-1])) for c in line_cases.values())
    psi = max(abs(float(c["law"]["psi"][-1])) for c in line_cases.values())
    rows.append(Row("003", "return to path: largest final |y1| (m), |ψ| (rad)", "< 3e-3 (prototype)", (y1, psi),
                    f"< {_RETURN_TOL}", bool(y1 < _RETURN_TOL and psi < _RETURN_TOL),
                    f"{_CHECK} property 10, the six scenes on the x axis, at the end of each run"))
    offset = cases["offset circle"]
    rows.append(Row("003", "offset circle: corner switches", 0, offset["metrics"]["switches"], "0",
                    offset["metrics"]["switches"] == 0, f"{_CHECK} property 10"))
    u_lo = min(float(c["law"]["u"].min()) for c in line_cases.values() if c["scenario"].spec.robots[0].model
               == "unicycle")
    u_hi = max(float(c["law"]["u"].max()) for c in line_cases.values() if c["scenario"].spec.robots[0].model
               == "unicycle")
    rows.append(Row("003", "speed range over the kinematic scenes (m/s)", "[0.2, 1.5]", (u_lo, u_hi),
                    "inside [u_min, u_max]", bool(u_lo >= 0.2 - 1e-12 and u_hi <= 1.5 + 1e-12),
                    f"{_CHECK} property 11"))
    corner_rates, monotone = [], True
    for c in line_cases.values():
        if c["scenario"].spec.robots[0].model != "unicycle":
            continue
        in_corner = c["mode"] == "corner"
        corner_rates.extend(np.abs(c["speed"][in_corner, 1]).tolist())
        both = in_corner[1:] & in_corner[:-1]
        monotone &= bool(np.all(np.diff(c["speed"][:, 0])[both] <= 1e-12))
    rows.append(Row("003", "corner mode: |r| (rad/s), u non-increasing",
                    "r_c = 1, yes", (min(corner_rates), max(corner_rates), "yes" if monotone else "no"),
                    "|r| = r_c", bool(np.allclose(corner_rates, 1.0, rtol=0, atol=1e-12) and monotone),
                    f"{_CHECK} property 11"))
    trap = cases["U-trap"]
    escaped = bool(trap["pose"][-1, 0] > 12.0 and not trap["metrics"]["collided"])
    rows.append(Row("003", "U-trap: escaped, corner triggers, s' < 0 somewhere", "yes",
                    (escaped, trap["corner_time"] > 0, bool((trap["law"]["s_dot"] < 0).any())), "all true",
                    escaped and trap["corner_time"] > 0 and bool((trap["law"]["s_dot"] < 0).any()),
                    f"{_CHECK} property 12"))
    t_total = trap["t"][-1]
    rows.append(Row("003", "U-trap: time in corner mode (%)", 3.7, 100.0 * trap["corner_time"] / t_total, "> 0",
                    trap["corner_time"] > 0,
                    f"{trap['corner_time']:.2f} s of {t_total:.0f} s, {trap['metrics']['switches']} switches; the "
                    "fraction depends on the run length (the prototype's is not known) and on the trap geometry "
                    "([D])"))
    rows.append(Row("003", "U-trap: largest backward run of the target (m)", 1.5, trap["backtrack"], "info", None,
                    "Table 1(d): the target moves back towards the closest point while the robot skirts the trap; "
                    "the distance depends on the reconstructed trap"))
    rows.append(Row("003", "mirror symmetry: trajectory gap, reference I_d / literal_Id (m)", "0 / > 0",
                    (gaps["reference"], gaps["literal"]), "< 1e-6 / > 1e-2",
                    bool(gaps["reference"] < 1e-6 and gaps["literal"] > 1e-2),
                    f"{_CHECK} property 13, offset-circle scene with a tilted start"))
    increases = {label: _free_increase(c) for label, c in cases.items()}
    kin = max(v for k, v in increases.items() if k != "dynamic robot")
    rows.append(Row("003", "V1 in free space (kinematic): largest relative rise per step", "monotone (≤ 1e-9)",
                    kin, "≤ 1e-9", kin <= 1e-9, "docs/seed003.md §5 prototype; samples with a free zone in nominal mode"))
    rows.append(Row("003", "V2 in free space (dynamic, backstepping): largest relative rise per step",
                    "monotone (≤ 1e-11)", increases["dynamic robot"], "≤ 1e-9", increases["dynamic robot"] <= 1e-9,
                    "docs/seed003.md §5 prototype; Euler dt = 0.01"))
    dyn, kin_offset = cases["dynamic robot"], cases["offset circle"]
    rows.append(Row("003", "dynamic robot vs kinematic, offset circle: min clearance (m)", kin_offset["clearance"],
                    dyn["clearance"], "info", None, "the dynamic robot starts at rest"))
    curved = cases["curved path"]
    rows.append(Row("003", "curved waypoint path: end reached, distance (m)", "—",
                    (curved["metrics"]["reached_goal"], float(np.hypot(*(curved["pose"][-1, :2] - (26.0, 6.0))))),
                    "reached", bool(curved["metrics"]["reached_goal"]), "mode at_goal at the path end"))
    return rows


# ------------------------------------------------------------------------------ figures


def _draw_scene(ax: Any, case: dict[str, Any], title: str, instants: int = 4) -> None:
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Ellipse

    from hybridnav.viz import draw_world

    scenario = case["scenario"]
    ctrl = scenario.controllers[0]
    gains = ctrl.dvz_gains()
    draw_world(ax, scenario.spec.world)
    path = ctrl.path.build()
    s_path = path.clamp(np.linspace(float(case["s"].min()) - 3.0, float(case["s"].max()) + 3.0, 400))
    ax.plot(*path.point(s_path).T, color="0.6", lw=0.8, ls="-.", label="path")
    pose, mode = case["pose"], case["mode"]
    for name, colour in (("nominal", "tab:blue"), ("corner", "tab:red")):
        xy = np.where((mode == name)[:, None], pose[:, :2], np.nan)
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.6, label=name)
    intruded = np.flatnonzero(case["law"]["I"] > 0)
    picks = np.linspace(intruded[0], intruded[-1], instants).astype(int) if intruded.size else []
    for k in picks:
        u, r = case["speed"][k]
        zone = zone_shape(np.array([u]), np.array([r if gains.K_ay > 0 else 0.0]), gains)
        theta = pose[k, 2]
        offset = np.array([-zone.a_x[0], -zone.a_y[0]])
        rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        centre = pose[k, :2] + rot @ offset
        colour = "tab:red" if mode[k] == "corner" else "tab:green"
        ax.add_patch(Ellipse(centre, 2 * zone.c_x[0], 2 * zone.c_y[0], angle=np.degrees(theta), fill=False,
                             ec=colour, lw=0.9, ls="--"))
        ax.add_patch(CirclePatch(pose[k, :2], case["radius"], fill=False, ec="k", lw=0.9))
        target = path.point(np.array(case["s"][k]))
        ax.plot(*target, "^", color=colour, ms=4)
        ax.annotate(f"t={case['t'][k]:.1f}", pose[k, :2], textcoords="offset points", xytext=(3, -10), fontsize=6)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _figures(out_dir: Path, cases: dict[str, dict[str, Any]]) -> list[Path]:
    from hybridnav.viz import require_matplotlib, save_figure

    plt = require_matplotlib()
    figures = []
    labels = list(SCENES)
    fig, axes = plt.subplots(len(labels), 1, figsize=(10, 2.6 * len(labels)), layout="constrained")
    for ax, label in zip(axes, labels):
        case = cases[label]
        _draw_scene(ax, case, f"{label}: path, robot and zone at a few instants (dashed; red = corner), "
                              "target ▲ (paper Tables 2-3)")
        if label != "curved path":
            ax.set_xlim(4.0, 20.0)
            ax.set_ylim(-3.0, 3.0)
    axes[0].legend(fontsize=7, loc="upper right")
    figures.append(save_figure(fig, out_dir / "paths_and_zones.png"))

    fig, axes = plt.subplots(len(labels), 1, figsize=(10, 1.8 * len(labels)), layout="constrained", sharex=True)
    for ax, label in zip(axes, labels):
        case = cases[label]
        t, u = case["t"], case["speed"][:, 0]
        free = case["law"]["I"] == 0.0
        ax.plot(t, u, color="0.4", lw=0.8)
        every = slice(None, None, 25)
        ax.plot(t[every][free[every]], u[every][free[every]], "k.", ms=3, label="no obstacle in the zone")
        ax.plot(t[every][~free[every]], u[every][~free[every]], "*", color="tab:orange", ms=4,
                label="obstacle in the zone")
        corner = case["mode"] == "corner"
        if corner.any():
            ax.fill_between(t, 0, 1.6, where=corner, color="tab:red", alpha=0.2, step="post", label="corner")
        ax.set_ylim(0.0, 1.6)
        ax.set_ylabel("u (m/s)")
        ax.set_title(f"{label}: forward speed (paper Fig. 7)", fontsize=9)
    axes[0].legend(fontsize=7, loc="lower right", ncol=3)
    axes[-1].set_xlabel("t (s)")
    figures.append(save_figure(fig, out_dir / "forward_speed.png"))

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4), layout="constrained")
    for label in ("circle on the path", "5-circle wall", "U-trap"):
        case = cases[label]
        (line,) = axes[0].plot(case["t"], case["s"], lw=1.2, label=f"{label}: target s")
        axes[0].plot(case["t"], case["pose"][:, 0], color=line.get_color(), lw=0.7, ls=":",
                     label=f"{label}: robot x")
    trap = cases["U-trap"]
    window = (trap["t"] > 8.0) & (trap["t"] < 18.0)
    axes[1].plot(trap["t"][window], trap["s"][window], color="tab:blue", label="target s")
    axes[1].plot(trap["t"][window], trap["pose"][window, 0], color="k", ls=":", label="robot x")
    back = trap["law"]["s_dot"] < 0
    axes[1].fill_between(trap["t"], trap["s"].min(), trap["s"].max(), where=back & window, color="tab:orange",
                         alpha=0.3, step="post", label="s' < 0")
    axes[1].fill_between(trap["t"], trap["s"].min(), trap["s"].max(), where=(trap["mode"] == "corner") & window,
                         color="tab:red", alpha=0.2, step="post", label="corner")
    axes[1].set_ylim(7.0, 16.0)
    axes[0].set_title("virtual target abscissa s(t) (paper Table 1(d))", fontsize=9)
    axes[1].set_title(f"U-trap: the target runs back by up to {trap['backtrack']:.2f} m", fontsize=9)
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.set_ylabel("s, x (m)")
        ax.legend(fontsize=6)
    figures.append(save_figure(fig, out_dir / "target_abscissa.png"))

    fig, ax = plt.subplots(figsize=(10, 3.4), layout="constrained")
    for label in labels:
        case = cases[label]
        name = "V2" if label == "dynamic robot" else "V1"
        ax.semilogy(case["t"], np.maximum(case["lyapunov"], 1e-16), lw=1.0, label=f"{label}: {name}")
    ax.set_ylim(1e-12, 10.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("V1 (kinematic), V2 (dynamic)")
    ax.set_title("Lyapunov functions: non-increasing while the zone is free, raised by the avoidance", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    figures.append(save_figure(fig, out_dir / "lyapunov.png"))
    return figures


def reproduce(out_dir: Path) -> PaperResult:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cases = {label: run_case(name) for label, name in SCENES.items()}
    symmetric = _scenario_data("003-offset-obstacle")
    symmetric["robots"][0]["start"] = [0.0, 0.3, 0.2]
    gaps = {"reference": mirror_gap(symmetric, literal_Id=False, duration=14.0),
            "literal": mirror_gap(symmetric, literal_Id=True, duration=14.0)}
    notes = [
        ("The paper's scenes and Table 2 gains are not usable (illegible geometry; with the printed gains the "
        "clearance falls below the robot radius, docs/seed003.md §5): the docs/seed003.md §5 reference set (robust variant) and the "
        "prototype scenes are used, with the geometry of the two-circle, wall and U-trap scenes reconstructed "
        "([D], see the scenario descriptions). Clearances are centre to surface, as in docs/seed003.md §5."),
        (f"Tolerance ±{CLEARANCE_TOL} m on the prototype clearances: the prototype's zone width was a constant "
        "0.6 m, ours is 0.6 + 0.1|u| (docs/seed003.md C1), and three scene geometries are reconstructions."),
        ("Dynamic robot: zone free → backstepping force/torque law (V2 logged); zone intruded or corner → the "
        "kinematic DVZ commands through the velocity loop (the paper's dynamic avoidance law needs the "
        "derivative of the sensor data and was not used by the authors either)."),
    ]
    return PaperResult("003", TITLE, figures=_figures(out_dir, cases), rows=_rows(cases, gaps), notes=notes)
