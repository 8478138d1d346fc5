"""Guaranteed reachability of seed 000: tightness and time (printed, not asserted).

Scene: docs/seed000_001.md §0.6 [D] without its speed limit, started at (2.0, 0, 0) with d_detect = 1.0 m so that
the switch into avoidance (≈0.43 s) and back to attraction (≈4.4–4.6 s) fall inside the 5 s
horizon; initial half-widths (0.05, 0.05, 0.02). For N_split = 1, 8, 32:

- time: CPU seconds of ``reach`` in this process (after a warm-up run that loads the compiled
  kernels; on a shared machine wall-clock seconds mostly measure the other processes);
- tightness: width of the enclosure at t = 5 divided by the width of the hull of a Monte Carlo
  sample (box corners, face grids and uniform points, ``solve_ivp`` with event location) at
  t = 5, per coordinate ``x, y, theta``.

Targets (from the issue): tightness <= 1.2 in every coordinate at the default split count
(``hybridnav verify``'s ``verify.max_splits``, 32) and time <= 3 s on a 2-core machine (before:
<= 1.3, <= 5 s). Measured (docs/verification.md "Measured", "Interval tapes"; alternating with the
tree before, load 5-7): 0.67-0.72 of its CPU at N_split = 32 (3.5-4.5 s under that load), the
ratios unchanged (1.09 / 1.10 / 1.17 at 32). ``reach`` runs with its defaults (``guard_depth=4, max_boxes=32``, the seed-000
system's own crossing step of 3.5 ms; the attraction mode in polar coordinates about the target),
see docs/verification.md "Measured". For scale: a
pure-Python Lohner reached 1.3/2.1/1.4 on the attraction mode alone after 121 s with splitting;
immrax (not validated) 4.8–11.7 s for 1.26/1.25/1.11 (PERFORMANCE.md).

Scenes per controller type (``--types``): each verified through its definition
(``hybridnav.verify.verify_scenario``) over a 10 s horizon, against the hull at the horizon of
``hybridnav.simulate`` runs (RK4, dt = 0.002) from the box's corners, centre and uniform starts;
CPU seconds of the verification (the machine is shared: CPU time, not wall time). ``gtg_ao_fw``
runs on the 002-navigation scene with its IR ring (:func:`gtg_scene`). Then the formation
follower of seed 004 case I over 20 s (a sampled loop, enclosed sample by sample). The scenes
``move_to_pose_accel`` (a rate limit) and ``reactive_sampled`` (a controller period) are those
of docs/verification.md "Rate limits and sampled controllers".

Run: ``.venv/bin/python benchmarks/bench_verify.py [--samples 150] [--splits 1,8,32] [--types
[--only tracking_hard,tracking_regularized,tracking_go_to_goal] [--horizon 3]] [--gtg]``
(``--gtg``: only the ``gtg_ao_fw`` scenes, and its sampled trajectories by ``solve_ivp`` against
``hybridnav.simulate``, :func:`gtg_samples`; with ``--only``, the ``gtg_ao_fw`` and
``formation_follower`` scenes run only when named).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hybridnav.verify import (
    Box,
    reach,
    reactive_limit_cycle_system,
    sample_initial_states,
    simulate_hybrid,
)

GOAL = (10.0, 0.0)
OBSTACLES = [(5.0, 0.3, 0.5)]
START = (2.0, 0.0, 0.0)
HALF = (0.05, 0.05, 0.02)
HORIZON = 5.0


def monte_carlo_hull(system, box: Box, samples: int) -> tuple[np.ndarray, np.ndarray, int]:
    states, _ = sample_initial_states(box, grid=3, random=samples, rng=np.random.default_rng(0))
    end = np.array([simulate_hybrid(system, z0, HORIZON).states(np.array([HORIZON]))[0] for z0 in states])
    return end.min(axis=0), end.max(axis=0), int(states.shape[0])


TYPE_SCENES = {
    "move_to_point": ({"type": "move_to_point", "goal": [9.0, 4.0], "goal_radius": 0.01,
                       "gains": {"K_v": 0.5, "K_h": 3.0}}, {"v_max": 1.0, "omega_max": 2.0}, [0.0, 0.0, 0.3]),
    "move_to_pose": ({"type": "move_to_pose", "goal": [9.0, 4.0, 0.0], "goal_radius": 0.01, "heading_tol": None,
                      "gains": {"K_rho": 0.5, "K_alpha": 3.0, "K_beta": -1.0}}, {"v_max": 1.0, "omega_max": 3.0},
                     [0.0, 0.0, 0.2]),
    "follow_line": ({"type": "follow_line", "line": [0.0, 1.0, -1.0], "speed": 0.8,
                     "gains": {"K_d": 0.5, "K_h": 1.0}}, {"v_max": 1.0, "omega_max": 2.0}, [0.0, 0.0, 0.3]),
    "follow_circle": ({"type": "follow_circle", "center": [0.0, 0.0], "radius": 1.0, "frequency": 0.05,
                       "gains": {"K_p": 1.0, "K_i": 0.5, "K_d": 0.0, "K_h": 3.0, "distance": 0.1}}, {},
                      [0.5, 0.0, 0.0]),
    # the move_to_point scene on a differential drive whose wheels saturate (|v| <= v_max, |omega| <= omega_max
    # would ask up to 26 rad/s of a wheel)
    "move_to_point_diffdrive": ({"type": "move_to_point", "goal": [9.0, 4.0], "goal_radius": 0.01,
                                 "gains": {"K_v": 0.5, "K_h": 3.0}}, {"v_max": 1.0, "omega_max": 2.0}, [0.0, 0.0, 0.3],
                                [], {"model": "diffdrive", "wheels": {"radius": 0.05, "track": 0.3, "speed_max": 20.0}}),
    # the move_to_pose scene with a rate limit (the applied speed ramps from rest) and the seed-000 scene
    # with its controller sampled at 50 Hz (the command held between samples)
    "move_to_pose_accel": ({"type": "move_to_pose", "goal": [9.0, 4.0, 0.0], "goal_radius": 0.01, "heading_tol": None,
                            "gains": {"K_rho": 0.5, "K_alpha": 3.0, "K_beta": -1.0}},
                           {"v_max": 1.0, "omega_max": 3.0, "accel_max": 1.0}, [0.0, 0.0, 0.2]),
    "reactive_sampled": ({"type": "reactive_limit_cycle", "goal": [10.0, 0.0], "goal_radius": 0.3, "d_detect": 1.0,
                          "period": 0.02}, {"v_max": 0.6}, [2.0, 0.0, 0.0],
                         [{"circle": {"center": [5.0, 0.3], "radius": 0.5}}]),
    # seed 001 (docs/seed000_001.md §1.4 [D] gains), started 1.1 m before the obstacle: the switch into
    # avoidance, the limit cycle and (hard) the return to tracking or (regularized) go-to-goal
    "tracking_hard": ({"type": "tracking_limit_cycle", "reference": {"line": [0.0, 1.0, 0.0]}, "speed": 0.5,
                       "switching": "hard"}, {}, [3.9, 0.1, 0.0], [{"circle": {"center": [5.0, 0.0], "radius": 0.4}}]),
    "tracking_regularized": ({"type": "tracking_limit_cycle", "reference": {"line": [0.0, 1.0, 0.0]},
                              "speed": 0.5, "switching": "regularized"}, {}, [3.9, 0.1, 0.0],
                             [{"circle": {"center": [5.0, 0.0], "radius": 0.4}}]),
    # regularized, started on the limit cycle (polar angle 1.75 rad, 0.66 m from the obstacle): past
    # the end point at about 1.3 s, then go-to-goal in its target-polar chart
    "tracking_go_to_goal": ({"type": "tracking_limit_cycle", "reference": {"line": [0.0, 1.0, 0.0]},
                             "speed": 0.5, "switching": "regularized"}, {}, [4.8823, 0.6494, 0.179],
                            [{"circle": {"center": [5.0, 0.0], "radius": 0.4}}]),
}


def type_scenes(samples: int, horizon: float, n_split: int, only: tuple[str, ...] = ()) -> None:
    """Width ratio at the horizon and CPU time of each controller type's scene."""
    import hybridnav
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario

    half = np.array([0.05, 0.05, 0.02])
    print(f"\nper type: {horizon} s, half-widths {half.tolist()}, N_split = {n_split}; "
          f"Monte Carlo: hybridnav.simulate (RK4, dt 0.002), {samples} uniform starts + corners + centre")
    print(f"{'type':>20} {'cpu (s)':>8}  ratio x / y / theta   verdict")
    rng = np.random.default_rng(0)
    for name, (controller, limits, start, *world) in TYPE_SCENES.items():
        if only and name not in only:
            continue
        robot = {"name": "r1", "model": "unicycle", "radius": 0.2, "start": start, "controller": controller,
                 **(world[1] if len(world) > 1 else {})}
        if limits:
            robot["limits"] = limits
        obstacles = world[0] if world else []
        doc = {"version": 1, "name": f"bench-{name}", "world": {"obstacles": obstacles}, "robots": [robot],
               "sim": {"dt": 0.002, "duration": horizon, "integrator": "rk4", "stop": "duration"},
               "verify": {"horizon": horizon, "initial_box": {"r1": dict(zip("x y theta".split(), half.tolist()))}}}
        sc = scenario_from_dict(doc)
        t = time.process_time()
        v = verify_scenario(sc, n_split=n_split)["r1"]
        cpu = time.process_time() - t
        c = np.asarray(start, float)
        corners = np.array([[a, b, d] for a in (-1, 1) for b in (-1, 1) for d in (-1, 1)], float)
        starts = np.concatenate([c[None], c + corners * half, c + rng.uniform(-1, 1, (samples, 3)) * half])
        trace = hybridnav.simulate(sc, runs=starts.shape[0], initial_poses=starts[:, None, :])
        end = trace.pose[:, 0, -1]
        mc = end.max(axis=0) - end.min(axis=0)
        env = v.envelope
        if env is not None and env.complete:
            ratio = " / ".join(f"{r:.2f}" for r in (env.end_hi[-1, :3] - env.end_lo[-1, :3]) / mc)
        else:
            ratio = "-"
        print(f"{name:>20} {cpu:>8.2f}  {ratio:<20} safe={v.safe}" + (f" ({v.reason})" if v.reason else ""))


#: CPU seconds of the issue's ``gtg_ao_fw`` target (a verdict on the 002 navigation scene).
GTG_BUDGET = 120.0


def gtg_scene(samples: int, n_split: int) -> None:
    """``gtg_ao_fw`` on the 002-navigation scene (Khepera III, IR ring, the block), from a box of
    half-widths 5 mm / 5 mm / 5 mrad around its start: go-to-goal before any start of the box
    switches into blended (1.5 s; from 1.85 s on some do), with the width ratio at the horizon
    against ``hybridnav.simulate`` runs, and the issue's 5 s verdict (CPU seconds, within the
    issue's budget :data:`GTG_BUDGET`)."""
    import hybridnav
    from hybridnav.data import scenario_path
    from hybridnav.scenario import load_scenario, scenario_from_dict
    from hybridnav.verify import verify_scenario

    half = np.array([0.005, 0.005, 0.005])
    data = load_scenario(scenario_path("002-navigation")).spec.model_dump(mode="python")
    robot = data["robots"][0]
    c = np.asarray(robot["start"], float)
    print(f"\ngtg_ao_fw, 002-navigation, half-widths {half.tolist()}, N_split = {n_split}")
    print(f"{'horizon':>8} {'cpu (s)':>8}  ratio x / y / theta   verdict")
    rng = np.random.default_rng(0)
    for horizon in (1.5, 5.0):
        data["sim"].update({"dt": 0.002, "duration": horizon, "stop": "duration", "integrator": "rk4"})
        data["verify"] = {"horizon": horizon, "initial_box": {robot["name"]: dict(zip("x y theta".split(), half))}}
        sc = scenario_from_dict(data)
        t = time.process_time()
        v = verify_scenario(sc, n_split=n_split, cpu_budget=GTG_BUDGET)[robot["name"]]
        cpu = time.process_time() - t
        env = v.envelope
        ratio = "-"
        if env is not None and env.complete:
            corners = np.array([[a, b, d] for a in (-1, 1) for b in (-1, 1) for d in (-1, 1)], float)
            starts = np.concatenate([c[None], c + corners * half, c + rng.uniform(-1, 1, (samples, 3)) * half])
            trace = hybridnav.simulate(sc, runs=starts.shape[0], initial_poses=starts[:, None, :])
            end = trace.pose[:, 0, -1]
            mc = end.max(axis=0) - end.min(axis=0)
            ratio = " / ".join(f"{r:.2f}" for r in (env.end_hi[-1, :3] - env.end_lo[-1, :3]) / mc)
        print(f"{horizon:>8} {cpu:>8.2f}  {ratio:<20} safe={v.safe}" + (f" ({v.reason})" if v.reason else ""))


def gtg_samples(samples: int, horizon: float) -> None:
    """The verdict's sampled trajectories of ``gtg_ao_fw`` (002-navigation, the box of
    :func:`gtg_scene`): ``solve_ivp`` on the verifier's system, trajectory by trajectory, against
    ``hybridnav.simulate`` (RK4, dt = 2 ms) in one batch, the same starts, CPU seconds side by side."""
    from hybridnav.data import scenario_path
    from hybridnav.scenario import build_group, build_world, load_scenario
    from hybridnav.verify._automaton import definition_system
    from hybridnav.verify._ranges import controller_ranges
    from hybridnav.verify._scenario import _hints, simulator_sampler
    from hybridnav.verify._simulate import simulate_hybrid
    from hybridnav.verify._verdict import _sample_clearance

    scenario = load_scenario(scenario_path("002-navigation"))
    world = build_world(scenario.spec.world)
    robot = scenario.spec.robots[0]
    group = build_group(robot, scenario.controllers[0], world, scenario.robot_names)
    c, half = np.asarray(robot.start, float), np.array([0.005, 0.005, 0.005])
    starts = c + np.random.default_rng(1).uniform(-1, 1, (samples, 3)) * half
    loop = definition_system(group.controller.definition, group.controller.params, c - half, c + half,
                             model=robot.model, model_params=group.model.params, hints=_hints(group),
                             ranges=controller_ranges(group.controller, world))
    sampler = simulator_sampler(scenario, 0, horizon)
    sampler(starts[:1])  # the simulator's first call loads its kernels
    t = time.process_time()
    clearance, _, _ = sampler(starts)
    cpu_simulate = time.process_time() - t
    times = np.linspace(0.0, horizon, int(horizon * 200) + 1)
    t = time.process_time()
    ivp = [_sample_clearance(simulate_hybrid(loop.system, loop.lift(p[None], {})[0], horizon), world,
                             float(group.model.radius), times) for p in starts]
    cpu_ivp = time.process_time() - t
    print(f"\ngtg_ao_fw sampled trajectories ({samples} starts, {horizon} s): solve_ivp {cpu_ivp:.2f} s CPU, "
          f"hybridnav.simulate {cpu_simulate:.2f} s CPU (ratio {cpu_ivp / cpu_simulate:.1f}); largest clearance "
          f"difference {np.max(np.abs(np.asarray(ivp) - clearance)):.1e} m")


def formation_scene(horizon: float) -> None:
    """Seed 004 case I (``scenarios/004-case-1.yaml``) from its start: the follower's enclosure
    behind the circling leader against the simulated follower (one start: the ratio is replaced
    by the enclosure's widths and the simulated pose's place in it)."""
    import hybridnav
    from hybridnav.controllers.formation import formation_errors
    from hybridnav.data import scenario_path
    from hybridnav.scenario import load_scenario, scenario_from_dict
    from hybridnav.verify import verify_scenario

    doc = load_scenario(scenario_path("004-case-1")).spec.model_dump(mode="json", exclude_none=True)
    doc["verify"] = {"horizon": horizon}
    doc["sim"]["duration"] = horizon
    sc = scenario_from_dict(doc)
    t = time.process_time()
    v = verify_scenario(sc)["follower"]
    cpu = time.process_time() - t
    env, formation = v.envelope, v.details["formation"]
    trace = hybridnav.simulate(sc)
    pose = trace.pose[0, trace.robot_index("follower"), -1, :3]
    errors = formation_errors(trace, "follower")
    inside = bool(np.all(pose >= env.end_lo[-1]) and np.all(pose <= env.end_hi[-1]))
    print(f"\nformation_follower (004-case-1, {horizon} s, point start): cpu {cpu:.2f} s, safe={v.safe}, "
          f"clearance bound {v.min_clearance_lower_bound:.3f} m; end widths "
          + " / ".join(f"{w:.1e}" for w in env.end_hi[-1] - env.end_lo[-1])
          + f", simulated pose inside: {inside}; sliding band from t = {formation['band_entered_at']} s; "
          f"|d error| <= {formation['distance_error_bound']:.2e} (simulated {abs(errors['d_err'][-1]):.2e}), "
          f"|psi error| <= {formation['bearing_error_bound']:.2e} (simulated {abs(errors['psi_err'][-1]):.2e})")


def formation_box_scene(half: float, horizon: float, samples: int) -> None:
    """004 case I from a start box of half-widths ``half`` (m, m, rad): the follower's end box at
    the horizon against the hull of ``samples`` simulated starts (centre, corners, uniform)."""
    import hybridnav
    from hybridnav.data import scenario_path
    from hybridnav.scenario import load_scenario, scenario_from_dict
    from hybridnav.verify import verify_scenario

    doc = load_scenario(scenario_path("004-case-1")).spec.model_dump(mode="json", exclude_none=True)
    doc["verify"] = {"horizon": horizon, "initial_box": {"follower": {"x": half, "y": half, "theta": half}}}
    doc["sim"]["duration"] = horizon
    sc = scenario_from_dict(doc)
    t = time.process_time()
    v = verify_scenario(sc)["follower"]
    cpu = time.process_time() - t
    line = f"formation_follower (004-case-1, {horizon} s, start box +-{half:g}): cpu {cpu:.2f} s, safe={v.safe}"
    if v.envelope.complete:
        rng = np.random.default_rng(0)
        corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
        picks = np.concatenate([np.zeros((1, 3)), corners, rng.uniform(-1, 1, (samples, 3))])
        starts = np.stack([np.zeros_like(picks), np.array([-1.0, -1.0, 0.0]) + half * picks], axis=1)
        trace = hybridnav.simulate(sc, runs=starts.shape[0], initial_poses=starts)
        end = trace.pose[:, trace.robot_index("follower"), int(trace.n_recorded[0]) - 1, :3]
        mc = end.max(axis=0) - end.min(axis=0)
        ratio = (v.envelope.end_hi[-1] - v.envelope.end_lo[-1]) / mc
        line += ", end width ratio vs the simulated hull " + " / ".join(f"{r:.2f}" for r in ratio)
    else:
        line += f" ({v.reason})"
    print(line)


def formation_chain_scene(horizon: float) -> None:
    """004-wedge-4: four followers, the outer pair behind the inner one (chains), each enclosed
    with its leader's enclosure as the leader motion."""
    import hybridnav
    from hybridnav.data import scenario_path
    from hybridnav.scenario import load_scenario, scenario_from_dict
    from hybridnav.verify import verify_scenario

    doc = load_scenario(scenario_path("004-wedge-4")).spec.model_dump(mode="json", exclude_none=True)
    doc["verify"] = {"horizon": horizon}
    doc["sim"]["duration"] = horizon
    sc = scenario_from_dict(doc)
    t = time.process_time()
    verdicts = verify_scenario(sc)
    cpu = time.process_time() - t
    trace = hybridnav.simulate(sc)
    print(f"formation chains (004-wedge-4, {horizon} s, point starts): cpu {cpu:.2f} s (all four followers)")
    for name, v in verdicts.items():
        if name == "leader":
            continue
        pose = trace.pose[0, trace.robot_index(name), -1, :3]
        env = v.envelope
        inside = bool(env.complete and np.all(pose >= env.end_lo[-1]) and np.all(pose <= env.end_hi[-1]))
        print(f"  {name}: safe={v.safe}, clearance bound {v.min_clearance_lower_bound:.3f} m, end widths "
              + " / ".join(f"{w:.1e}" for w in env.end_hi[-1] - env.end_lo[-1]) + f", simulated pose inside: {inside}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=150, help="uniform Monte Carlo samples")
    ap.add_argument("--splits", default="1,8,32", help="initial splits to time")
    ap.add_argument("--tol", type=float, default=1e-5, help="remainder tolerance per unit time")
    ap.add_argument("--types", action="store_true", help="only the per-type scenes")
    ap.add_argument("--only", default="", help="comma-separated per-type scene names (default: all)")
    ap.add_argument("--horizon", type=float, default=10.0, help="horizon of the per-type scenes (s)")
    ap.add_argument("--gtg", action="store_true", help="only the gtg_ao_fw scenes")
    args = ap.parse_args()
    if args.gtg:
        gtg_scene(args.samples, 1)
        gtg_samples(8, 2.0)
        gtg_samples(41, 1.0)
        return
    if args.types:
        only = tuple(n for n in args.only.split(",") if n)
        type_scenes(args.samples, args.horizon, 8, only)
        if not only or "gtg_ao_fw" in only:
            gtg_scene(args.samples, 1)
            gtg_samples(41, 1.0)
        if not only or "formation_follower" in only:
            formation_scene(20.0)
            formation_box_scene(1e-5, 5.0, 40)
            formation_chain_scene(5.0)
        return
    system = reactive_limit_cycle_system(GOAL, OBSTACLES, robot_radius=0.2, d_detect=1.0,
                                         goal_radius=0.3)
    box = Box.around(START, HALF)
    t = time.perf_counter()
    mc_lo, mc_hi, count = monte_carlo_hull(system, box, args.samples)
    print(f"Monte Carlo: {count} trajectories in {time.perf_counter() - t:.1f} s; "
          f"hull width at t = {HORIZON}: {np.array2string(mc_hi - mc_lo, precision=4)}")
    reach(system, box, 0.05)  # warm-up: load (or compile, the first time) the kernels
    print(f"{'N_split':>7} {'cpu (s)':>9} {'steps':>6} {'sets':>5}  ratio x / y / theta   complete")
    for n_split in (int(s) for s in args.splits.split(",")):
        t = time.process_time()
        env = reach(system, box, HORIZON, n_split=n_split, tol=args.tol)
        elapsed = time.process_time() - t
        if env.complete:
            width = env.end_hi[-1] - env.end_lo[-1]
            ratio = " / ".join(f"{r:.2f}" for r in width / (mc_hi - mc_lo))
            inside = bool(np.all(mc_lo >= env.end_lo[-1]) and np.all(mc_hi <= env.end_hi[-1]))
        else:
            ratio, inside = "-", None
        print(f"{n_split:>7} {elapsed:>9.2f} {env.n_steps:>6} {env.diagnostics['largest_batch']:>5}  "
              f"{ratio:<20} {env.complete} (Monte Carlo hull inside: {inside})"
              + ("" if env.complete else f" -- {env.reason}"))


if __name__ == "__main__":
    main()
