"""Seed 001 (Benzerrouk, Adouane, Martinet et al. ~2009): hard vs regularized switching.

The docs/seed000_001.md §1.4 [D] scene (track y = 0 from (0, 0.3, 0); obstacle (5, 0) with R_O = 0.4) run with
the hard automaton (Fig. 5) and the regularized one (Fig. 6), side by side as the paper's
Figs. 13/16 (paths), 14/17 (switch moments) and 15/18 (the tracking Lyapunov function ``V_TT``
with its switch-ins). Rows: docs/seed000_001.md §1.5 checks 1-5 against the reference runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.controllers.tracking import end_point, tracking_errors, tracking_lyapunov
from hybridnav.data import scenario_path
from hybridnav.diagnostics import switching_report
from hybridnav.reproduce._report import PaperResult, Row
from hybridnav.scenario import load_scenario
from hybridnav.sim import simulate
from hybridnav.xp import numpy_namespace

__all__ = ["SCENARIOS", "TITLE", "reproduce", "run_case"]

TITLE = "Benzerrouk et al. ~2009 — tracking + limit cycles, regularized switching"

SCENARIOS = {"hard": "001-tracking-hard", "regularized": "001-tracking-regularized"}

_CHECK = "docs/seed000_001.md §1.5"
_T_TOL = 0.01  # s: the reference times are given to the hundredth


def run_case(switching: str) -> dict[str, Any]:
    """Simulate one bundled scene; return the scenario, trace, report and ``V_TT`` at every sample."""
    scenario = load_scenario(scenario_path(SCENARIOS[switching]))
    trace = simulate(scenario)
    cfg = scenario.controllers[0]
    n = int(trace.n_recorded[0])
    pose = trace.pose[0, 0, :n]
    path = cfg.reference.build()
    s = path.project(pose[:, :2])
    point, heading, _, _ = path.sample(s)
    e, theta_err = tracking_errors(pose[:, 0], pose[:, 1], pose[:, 2], point[:, 0], point[:, 1], heading,
                                   numpy_namespace)
    obstacle = scenario.spec.world.obstacles[0].circle
    return {
        "scenario": scenario, "trace": trace, "report": switching_report(trace), "t": trace.t[:n], "pose": pose,
        "mode": np.array(trace.mode_labels(0, 0)), "V_TT": tracking_lyapunov(e, theta_err, cfg.gains.k1),
        "D_RO": np.hypot(pose[:, 0] - obstacle.center[0], pose[:, 1] - obstacle.center[1]),
        "z": trace.controller_state[0][0, :n], "z_names": trace.controller_state_names[0],
    }


def _times_ok(got: list[float], want: tuple[float, ...]) -> bool:
    return len(got) == len(want) and all(abs(a - b) <= _T_TOL + 1e-9 for a, b in zip(got, want))


def _common_rows(label: str, case: dict[str, Any]) -> list[Row]:
    report = case["report"]
    r_o = case["scenario"].spec.world.obstacles[0].circle.radius
    tt_up = [i for i in report.lyapunov_increases if i.mode == "tracking"]
    gtg_up = [i for i in report.lyapunov_increases if i.mode == "go_to_goal"]
    oa_up = [i for i in report.lyapunov_increases if i.mode == "avoidance"]
    last_tt = max(s.t for s in report.switch_ins if s.mode == "tracking")
    rows = [
        Row("001", f"{label}: increases of V_TT in TT / V_G in GTG", (0, 0), (len(tt_up), len(gtg_up)), "0",
            not tt_up and not gtg_up, f"{_CHECK} check 1"),
        Row("001", f"{label}: increases of V_OA = θe²/2 in OA", "—", len(oa_up), "info", None,
            "the paper's OA law ω = 8(θd ⊖ θ) has no dθd/dt feed-forward: θe settles at ≈ (dθd/dt)/Kp, so θe²/2 "
            f"is not monotone (largest rise {max((i.after - i.before for i in oa_up), default=0.0):.2g})"),
        Row("001", f"{label}: min D_RO (m)", f"> R_O = {r_o:g}", float(case["D_RO"].min()), "> R_O",
            bool(case["D_RO"].min() > r_o), f"{_CHECK} check 4"),
        Row("001", f"{label}: V_TT at the end ({case['t'][-1] - last_tt:.1f} s after the last TT switch-in)", "→ 0",
            float(case["V_TT"][-1]), "< 1e-3", bool(case["V_TT"][-1] < 1e-3), f"{_CHECK} check 4: e, θ̃ → 0"),
    ]
    return rows


def _hard_rows(case: dict[str, Any]) -> list[Row]:
    report = case["report"]
    times = [e.t for e in case["trace"].events_of(0)]
    tt_in = [s.value for s in report.switch_ins if s.mode == "tracking"]
    return [
        Row("001", "hard: switch times TT→OA→TT→OA→TT (s)", (8.64, 9.99, 10.48, 10.64), tuple(times),
            f"±{_T_TOL} s", _times_ok(times, (8.64, 9.99, 10.48, 10.64)), f"{_CHECK} check 2"),
        Row("001", "hard: OA activations for one obstacle", ">= 2", report.activations.get("avoidance", 0), ">= 2",
            report.activations.get("avoidance", 0) >= 2, f"{_CHECK} check 2"),
        Row("001", "hard: V_TT at TT switch-ins", (0.090, 0.583, 0.499), tuple(tt_in), "±0.002",
            len(tt_in) == 3 and all(abs(a - b) <= 0.002 for a, b in zip(tt_in, (0.090, 0.583, 0.499))),
            "0.090 is V_TT(z0) at t = 0"),
        Row("001", "hard: MLF condition", "violated", "violated" if report.mlf_violations else "satisfied", "",
            bool(report.mlf_violations),
            "; ".join(f"t = {v.t:.2f} s: {v.value:.3f} > {v.previous:.3f}" for v in report.mlf_violations)),
        Row("001", "hard: chattering (switches within 1 s)", "oscillates", report.peak_switches, "info", None,
            f"shortest dwell {report.min_dwell:.3f} s" if report.min_dwell is not None else ""),
    ]


def _regularized_rows(case: dict[str, Any]) -> list[Row]:
    report = case["report"]
    events = case["trace"].events_of(0)
    sequence = " → ".join(["tracking"] + [e.target for e in events])
    times = [e.t for e in events]
    v_in = [s.value for s in report.switch_ins if s.mode == "tracking"]
    rows = [
        Row("001", "regularized: mode sequence", "tracking → avoidance → go_to_goal → tracking", sequence, "exact",
            sequence == "tracking → avoidance → go_to_goal → tracking", f"{_CHECK} check 3"),
        Row("001", "regularized: switch times (s)", (8.64, 12.03, 18.94), tuple(times), f"±{_T_TOL} s",
            _times_ok(times, (8.64, 12.03, 18.94)), f"{_CHECK} check 3"),
        Row("001", "regularized: V_in at TT switch-ins", (0.0900, 0.0897), tuple(v_in), "±0.0005",
            len(v_in) == 2 and all(abs(a - b) <= 5e-4 for a, b in zip(v_in, (0.0900, 0.0897))),
            "GTG→TT fires at the first step end with V_TT <= V_in while the heading aligns at P; the "
            "undershoot below 0.0900 depends on the step (dt = 5 ms here)"),
        Row("001", "regularized: MLF condition", "satisfied", "satisfied" if report.mlf_satisfied else "violated",
            "", report.mlf_satisfied, "V_in non-increasing"),
    ]
    # check 5: geometry of the virtual target and end point, from the recorded controller memory
    names = case["z_names"]
    k = int(np.flatnonzero(case["mode"] == "avoidance")[0])
    z = case["z"][k]
    scenario = case["scenario"]
    obstacle = scenario.spec.world.obstacles[0].circle
    gains = scenario.controllers[0].gains
    r_s = obstacle.radius + gains.xi
    q = np.array(obstacle.center)
    p = np.array([z[names.index("target_x")], z[names.index("target_y")]])
    x_end, y_end, _ = end_point(q[0], q[1], p[0], p[1], r_s, z[names.index("direction")], numpy_namespace)
    p_end = np.array([x_end, y_end])
    residuals = (np.linalg.norm(p - q) - (r_s + gains.epsilon), np.linalg.norm(p_end - q) - r_s,
                 float((p - p_end) @ (p_end - q)))
    rows.append(Row("001", "regularized: P, p_end", "|P-Q| = R_s+ε, |p_end-Q| = R_s, ⊥",
                    f"P = ({p[0]:.3f}, {p[1]:.3f}), p_end = ({x_end:.3f}, {y_end:.3f})", "residuals < 1e-9",
                    bool(max(abs(r) for r in residuals) < 1e-9), f"{_CHECK} check 5"))
    return rows


def _draw_paths(ax: Any, case: dict[str, Any], title: str) -> None:
    from matplotlib.patches import Circle as CirclePatch

    from hybridnav.viz import draw_world

    scenario = case["scenario"]
    obstacle = scenario.spec.world.obstacles[0].circle
    gains = scenario.controllers[0].gains
    r_s = obstacle.radius + gains.xi
    draw_world(ax, scenario.spec.world)
    ax.add_patch(CirclePatch(obstacle.center, r_s, fill=False, ls="--", ec="tab:red", lw=1.0, label="R_s (detection)"))
    ax.axhline(0.0, color="0.6", lw=0.8, ls="-.", label="reference y = 0")
    colours = {"tracking": "tab:blue", "avoidance": "tab:orange", "go_to_goal": "tab:green"}
    pose = case["pose"]
    for mode, colour in colours.items():
        if (case["mode"] == mode).any():
            xy = np.where((case["mode"] == mode)[:, None], pose[:, :2], np.nan)
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.8, label=mode)
    if (case["mode"] == "avoidance").any():
        names = case["z_names"]
        z = case["z"][int(np.flatnonzero(case["mode"] == "avoidance")[0])]
        p = (z[names.index("target_x")], z[names.index("target_y")])
        x_end, y_end, _ = end_point(obstacle.center[0], obstacle.center[1], p[0], p[1], r_s,
                                    z[names.index("direction")], numpy_namespace)
        if "go_to_goal" in case["mode"]:
            ax.plot(*p, "s", color="tab:green", ms=5, label="virtual target P")
            ax.plot(x_end, y_end, "^", color="tab:green", ms=5, label="end point")
            ax.plot([x_end, p[0]], [y_end, p[1]], ":", color="tab:green", lw=0.8)
    for e in case["trace"].events_of(0):
        k = min(int(np.searchsorted(case["t"], e.t)), len(pose) - 1)
        ax.plot(pose[k, 0], pose[k, 1], "kx", ms=6, mew=1.3)
    ax.set_xlim(3.0, 8.0)
    ax.set_ylim(-0.9, 1.3)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=6, loc="lower right")


def _figures(out_dir: Path, cases: dict[str, dict[str, Any]]) -> list[Path]:
    from hybridnav.viz import require_matplotlib, save_figure

    plt = require_matplotlib()
    figures = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), layout="constrained")
    for ax, (label, case), fig_no in zip(axes, cases.items(), (13, 16)):
        _draw_paths(ax, case, f"{label} switching: path (paper Fig. {fig_no}; × = switch)")
    figures.append(save_figure(fig, out_dir / "paths.png"))

    fig, axes = plt.subplots(1, 2, figsize=(11, 2.6), layout="constrained", sharey=True)
    order = ("avoidance", "go_to_goal", "tracking")
    for ax, (label, case), fig_no in zip(axes, cases.items(), (14, 17)):
        ax.step(case["t"], [order.index(m) for m in case["mode"]], where="post", color="k")
        for e in case["trace"].events_of(0):
            ax.annotate(f"{e.t:.3f}", (e.t, order.index(e.target)), textcoords="offset points", xytext=(2, 4),
                        fontsize=7)
        ax.set_yticks(range(3), order, fontsize=8)
        ax.set_xlim(7.5, case["t"][-1])
        ax.set_title(f"{label}: switch moments (paper Fig. {fig_no})", fontsize=9)
        ax.set_xlabel("t (s)")
    figures.append(save_figure(fig, out_dir / "switch_moments.png"))

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.2), layout="constrained", sharey=True)
    for ax, (label, case), fig_no in zip(axes, cases.items(), (15, 18)):
        active = case["mode"] == "tracking"
        ax.plot(case["t"], np.where(active, case["V_TT"], np.nan), color="tab:blue", label="V_TT, TT active")
        ax.plot(case["t"], np.where(active, np.nan, case["V_TT"]), color="tab:blue", ls="--", lw=0.9,
                label="V_TT, TT inactive")
        ins = [(s.t, s.value) for s in case["report"].switch_ins if s.mode == "tracking"]
        ax.plot(*zip(*ins), "o", color="tab:red", mfc="none", mew=1.5, label="TT switch-ins")
        for v in case["report"].mlf_violations:
            ax.annotate("MLF violated", (v.t, v.value), textcoords="offset points", xytext=(6, 4), fontsize=7,
                        color="tab:red")
        ax.set_title(f"{label}: V_TT (paper Fig. {fig_no})", fontsize=9)
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("V_TT = k1 e²/2 + θ̃²/2")
    figures.append(save_figure(fig, out_dir / "lyapunov_tt.png"))
    return figures


def verification_figure(out_dir: Path) -> tuple[list[Path], list[Row]]:
    """Reachability over the mission: the enclosure of every trajectory from each bundled
    scenario's ``verify:`` box (:func:`hybridnav.verify.verify_scenario`), as boxes in the plane,
    with trajectories of the simulator from the box's corners, centre and random points, the
    obstacle and its detection circle; rows: the verdicts and the sampled poses outside.

    The samples run at the scenario's ``dt``; a pose counts as outside when it leaves the
    enclosure step of its time by more than the simulator's switching delay (``2 dt`` times the
    speed ``K`` in position, times ``Kp pi`` in heading).
    """
    import time

    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Rectangle

    from hybridnav.verify import verify_scenario
    from hybridnav.viz import draw_world, require_matplotlib, save_figure

    plt = require_matplotlib()
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.6), layout="constrained", sharex=True)
    rows: list[Row] = []
    for ax, (label, name) in zip(axes, SCENARIOS.items()):
        scenario = load_scenario(scenario_path(name))
        robot = scenario.spec.robots[0]
        half = scenario.spec.verify.initial_box[robot.name]
        start = time.process_time()
        verdict = verify_scenario(scenario)[robot.name]
        seconds = time.process_time() - start
        env = verdict.envelope
        rng = np.random.default_rng(0)
        unit = np.vstack([np.array(np.meshgrid(*[[-1, 0, 1]] * 3)).reshape(3, -1).T, rng.uniform(-1, 1, (13, 3))])
        poses = np.array(robot.start) + unit * np.array([half.x, half.y, half.theta])
        trace = simulate(scenario, runs=len(poses), initial_poses=poses[:, None, :])
        samples = trace.pose[:, 0]
        cfg = scenario.controllers[0]
        dt = scenario.spec.sim.dt
        outside = 0
        if env is not None and env.n_steps:
            keep = trace.t <= env.t1[-1]
            k = np.minimum(np.searchsorted(env.t1, trace.t[keep], side="left"), env.n_steps - 1)
            tol = 2.0 * dt * np.array([cfg.speed, cfg.speed, cfg.gains.Kp * np.pi]) + 1e-9
            s = samples[:, keep]
            inside = (s >= env.lo[k, :3][None] - tol) & (s <= env.hi[k, :3][None] + tol)
            outside = int((~inside.all(axis=2)).sum())
            boxes = env.boxes[:: max(1, len(env.boxes) // 600)]
            for blo, bhi in boxes:
                for a, b in zip(np.atleast_2d(blo), np.atleast_2d(bhi)):
                    ax.add_patch(Rectangle((a[0], a[1]), b[0] - a[0], b[1] - a[1], fc="tab:blue", alpha=0.15, lw=0))
        draw_world(ax, scenario.spec.world)
        obstacle = scenario.spec.world.obstacles[0].circle
        ax.add_patch(CirclePatch(obstacle.center, obstacle.radius + cfg.gains.xi, fill=False, ls="--", ec="tab:red",
                                 lw=1.0))
        for r in range(samples.shape[0]):
            ax.plot(samples[r, :, 0], samples[r, :, 1], color="k", lw=0.4)
        reach_t = float(env.t1[-1]) if env is not None and env.n_steps else 0.0
        ax.set_title(f"{label}: enclosure (blue) to t = {reach_t:.2f} s of {verdict.horizon:g} s, safe = "
                     f"{verdict.safe}; {samples.shape[0]} simulated paths (black)", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_ylabel("y (m)")
        box_text = f"box ±{half.x:g}/{half.y:g}/{half.theta:g}, {verdict.horizon:g} s"
        rows += [
            Row("001", f"verify {label}: safe ({box_text})", "true or the reason", verdict.safe, "info", None,
                verdict.reason or f"clearance bound {verdict.min_clearance_lower_bound:.3f} m"),
            Row("001", f"verify {label}: enclosure reaches (s)", verdict.horizon, reach_t, "info", None,
                f"modes {', '.join(verdict.modes_visited)}; {seconds:.0f} s CPU"),
            Row("001", f"verify {label}: sampled poses outside the enclosure", 0, outside, "0", outside == 0,
                f"{samples.shape[0]} trajectories at dt = {dt:g} s, tolerance 2 dt (K, Kp pi)"),
        ]
    axes[-1].set_xlabel("x (m)")
    return [save_figure(fig, Path(out_dir) / "reachability.png")], rows


def reproduce(out_dir: Path) -> PaperResult:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cases = {label: run_case(label) for label in SCENARIOS}
    rows = _hard_rows(cases["hard"]) + _regularized_rows(cases["regularized"])
    for label, case in cases.items():
        rows += _common_rows(label, case)
    vfigures, vrows = verification_figure(out_dir)
    rows += vrows
    notes = [
        ("The paper's numbers are not legible; the scene and reference runs are the docs/seed000_001.md §1.4 [D] ones. "
        "Reconstruction choices that reproduce them: OA turn rate ω = Kp(θd ⊖ θ) with Kp = 8 and no dθd/dt "
        "feed-forward, limit-cycle radius R_c = R_s, clockwise for an obstacle on the path, dt = 5 ms."),
        (f"Tolerances: switch times ±{_T_TOL} s (the reported precision). The V_in undershoot at the GTG→TT "
        "switch (0.0897 reported) is a sampling effect of the guard V_TT <= V_in: "
        f"{cases['regularized']['report'].switch_ins[-1].value:.4f} here."),
    ]
    return PaperResult("001", TITLE, figures=_figures(out_dir, cases) + vfigures, rows=rows, notes=notes)
