"""Interacting robots at scale: N robots that see and touch each other in ONE run.

``gtg_ao_fw`` Khepera III robots (9-ray IR ring) with ``count: N`` and a ``start_box`` spread over a
large arena with square obstacles, every robot seeing every other through its IR ring and checked
for robot-robot collisions: the bodies are indexed in a neighbour grid (``DiscGrid``), so memory
and time grow linearly with N (the dense path builds ``(N, N, 3)`` disc arrays and ``(1, N, N)``
clearance arrays: 2.4 GB at N = 10 000). Printed, measured in this process:

- the NumPy reference engine and the compiled step-outer generated loop (``backend="compiled"``)
  side by side at N = ``--robots`` (default 1 000, 10 000 and 30 000): robot-steps/s (steady
  state: a run of ``--steps`` steps minus a run of one step, so set-up, first sensing and summary
  cancel out) by wall clock and per CPU second of this process (both threads of the compiled
  loop count; less sensitive to a loaded machine), their ratio, the peak of traced memory
  (``tracemalloc``, a separate short run) and the process's peak RSS after that N (the Ns in
  increasing order: the peak of the largest run so far) — target >= 0.5 M robot-steps/s at
  N = 10 000;
- the reference engine's grid and dense paths side by side at N = ``--compare`` (default 1 000;
  the dense one needs ~N^2 memory);
- with ``--profile``, where the reference engine's time goes at the largest N (cProfile);
- with ``--cast``, the ring's cast of one robot among the others at N = ``--robots`` (the
  benchmark's poses at the start): CPU nanoseconds per robot of the world kernels' full scan
  (``cast_body_rays_among_one``) and of the step-outer loop's cast (``cast_body_rays_gridded_one``:
  the walls skipped out of reach, the bodies through the neighbour grid's rows, every ray at once),
  without and with the obstacle grid (the obstacles of one cell), side by side;
- with ``--phases``, where the step-outer loop's time goes at the largest N: wall and CPU
  milliseconds per step of each phase function (all groups; ``collide`` includes the robot-robot
  clearance), of the trace's events and metrics assembled after the run (they grow with the
  steps: the events) and of the driver between the phases (the rest of the run's time: snapshot,
  neighbour grid, stop rules, event flushes);
- with ``--baseline SRC``, the step-outer loop's rates (and with ``--phases`` its phases) measured
  by this script on the package of the source tree ``SRC`` (its ``src`` first on the path, in a
  subprocess), alternately with this tree's, ``--repeat`` times each (the best of each kept; each
  the shortest of two runs of each length), and their ratios.

    .venv/bin/python benchmarks/bench_interacting.py [--robots 1000 10000 30000] [--steps 30]
        [--compare 1000] [--profile] [--cast] [--phases] [--baseline SRC] [--repeat 2]

Ratios, not absolute times, compare across machines.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import resource
import subprocess
import sys
import time
import tracemalloc

import numpy as np

os.environ.setdefault("HYBRIDNAV_LIMIT_ROBOTS", "100000")  # one run of up to 100 000 robots

DT = 0.01
#: Arena area per robot (m^2): 10 000 robots in a 40 m x 40 m arena, about 0.4 m apart.
AREA_PER_ROBOT = 0.16


def scenario(robots: int, steps: int):
    """The benchmark scenario: ``count: robots`` Khepera IIIs, goal at the arena's centre."""
    from hybridnav.scenario import scenario_from_dict

    half = 0.5 * np.sqrt(AREA_PER_ROBOT * robots)
    rng = np.random.default_rng(7)
    squares = []
    for i, (x, y) in enumerate(rng.uniform(-0.8 * half, 0.8 * half, (max(10, robots // 250), 2))):
        squares.append({"polygon": {"points": [[x, y], [x + 0.3, y], [x + 0.3, y + 0.3], [x, y + 0.3]]},
                        "id": f"square{i}"})
    return scenario_from_dict({
        "version": 1, "name": "bench-interacting",
        "world": {"bounds": [[-half - 0.5, -half - 0.5], [half + 0.5, half + 0.5]], "obstacles": squares},
        "robots": [{"name": "k3", "preset": "khepera3", "count": robots, "start": [0.0, 0.0, 0.0],
                    "start_box": {"x": half, "y": half, "theta": 3.14159},
                    "controller": {"type": "gtg_ao_fw", "goal": [0.0, 0.0]}}],
        "sim": {"dt": DT, "duration": steps * DT, "integrator": "euler", "stop": "duration"},
    })


def rate(robots: int, steps: int, grid_from: int, backend: str = "numpy",
         repeats: int = 1) -> tuple[float, float, float]:
    """Steady-state robot-steps/s of one run of ``robots`` robots: the difference between a run
    of ``steps`` steps and one of 1 step (set-up, first sensing and summary cancel out; the
    shortest of ``repeats`` runs of each), by wall clock and per CPU second of this process (less
    sensitive to a loaded machine); and the wall seconds of the long run."""
    from hybridnav.sim import _simulate, simulate

    _simulate.GRID_FROM_ROBOTS = grid_from
    seconds = {1: [np.inf, np.inf], steps: [np.inf, np.inf]}
    for _ in range(repeats):
        for n in (1, steps):
            sc = scenario(robots, n)
            t, cpu = time.perf_counter(), time.process_time()
            simulate(sc, record=False, on_failure="mark", backend=backend)
            wall, cpu = time.perf_counter() - t, time.process_time() - cpu
            seconds[n] = [min(seconds[n][0], wall), min(seconds[n][1], cpu)]
    (wall_1, cpu_1), (wall_n, cpu_n) = seconds[1], seconds[steps]
    robot_steps = robots * (steps - 1)
    return robot_steps / max(wall_n - wall_1, 1e-9), wall_n, robot_steps / max(cpu_n - cpu_1, 1e-9)


def traced_peak_mib(robots: int, backend: str) -> float:
    """Peak traced memory (MiB, ``tracemalloc``: NumPy arrays included) of a 3-step run of
    ``robots`` robots (memory does not grow with the steps without recording)."""
    from hybridnav.sim import simulate

    sc = scenario(robots, 3)
    tracemalloc.start()
    try:
        simulate(sc, record=False, on_failure="mark", backend=backend)
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def phase_times(robots: int, steps: int) -> None:
    """Print the wall and CPU milliseconds per step of each phase of the compiled step-outer loop
    (timed around each call), of the events' and metrics' assembly and of the driver around them,
    for one run of ``robots`` robots."""
    from hybridnav.sim import _fast, _step_outer, simulate

    spent: dict[str, list[float]] = {}

    def timed(name: str, phase):
        def call(*args):
            t, cpu = time.perf_counter(), time.process_time()
            try:
                return phase(*args)
            finally:
                total = spent.setdefault(name, [0.0, 0.0])
                total[0] += time.perf_counter() - t
                total[1] += time.process_time() - cpu
        return call

    originals = {}
    for key, program in _step_outer._PROGRAMS.items():
        if program.target == "numba":
            originals[key] = dict(program.phases)
            for name, phase in originals[key].items():
                program.phases[name] = timed(f"phase {name}", phase)
    assembly = {name: getattr(_fast, name) for name in ("_events", "_metrics")}  # the trace's, after the run
    for name, function in assembly.items():
        setattr(_fast, name, timed("events, metrics", function))
    try:
        totals = {}
        for n in (1, steps):  # the run of one step gives the set-up (and the first sensing) to subtract
            spent.clear()
            sc = scenario(robots, n)
            t, cpu = time.perf_counter(), time.process_time()
            simulate(sc, record=False, on_failure="mark", backend="compiled")
            totals[n] = (time.perf_counter() - t, time.process_time() - cpu, {k: list(v) for k, v in spent.items()})
    finally:
        for key, phases in originals.items():
            _step_outer._PROGRAMS[key].phases.update(phases)
        for name, function in assembly.items():
            setattr(_fast, name, function)
    (wall_1, cpu_1, spent_1), (wall_n, cpu_n, spent_n) = totals[1], totals[steps]
    per = steps - 1
    print(f"\nwhere the step-outer loop's time goes, N = {robots} (ms per step, wall / CPU; a run of {steps} steps "
          "minus one of 1 step):")
    phase_wall = phase_cpu = 0.0
    for name, (w, c) in spent_n.items():
        w0, c0 = spent_1.get(name, (0.0, 0.0))
        phase_wall, phase_cpu = phase_wall + w - w0, phase_cpu + c - c0
        print(f"  {name:16s} {1e3 * (w - w0) / per:8.2f} / {1e3 * (c - c0) / per:8.2f}")
    step_wall, step_cpu = (wall_n - wall_1) / per, (cpu_n - cpu_1) / per
    driver_wall, driver_cpu = 1e3 * (step_wall - phase_wall / per), 1e3 * (step_cpu - phase_cpu / per)
    print(f"  driver           {driver_wall:8.2f} / {driver_cpu:8.2f}")
    print(f"  whole step       {1e3 * step_wall:8.2f} / {1e3 * step_cpu:8.2f}")


def cast_times(robots: int, repeats: int = 3) -> None:
    """Print the CPU ns per robot of the ring's cast among ``robots`` robots at their start poses:
    the full scan of the world's obstacles and the step-outer loop's cast (the same readings),
    without and with the obstacle grid."""
    from hybridnav.geometry import DiscGrid
    from hybridnav.geometry._kernels import cast_body_rays_among_one
    from hybridnav.geometry._obstacle_grid import ObstacleGrid, cast_body_rays_gridded_one, ring_reach
    from hybridnav.sim._fast import _ring_arrays
    from hybridnav.sim._simulate import _Engine

    sc = scenario(robots, 1)
    engine = _Engine(sc, runs=1, seed=0, every=1, record=False, on_failure="mark", progress=None, duration=None,
                     run_ids=[0], initial_poses=None)
    st, world = engine.params.groups[0], engine.world
    poses = np.ascontiguousarray(engine.state.groups[0].x[:, :3])
    rays, directions, max_range, min_range, n_shape_edges = _ring_arrays(st.group, st.controller, world)
    radius = float(st.model.radius)
    bodies = DiscGrid(poses[None, :, :2], radius)
    near = (bodies.centers, bodies.radii, np.array([*bodies.origin, bodies.cell, radius]),
            np.array([robots, *bodies.shape], np.int64), bodies.cell_start, bodies.order)
    arrays = (world.circles, world.edges, n_shape_edges, world.loop_start, world.loop_stop, world.loop_closed,
              world.loop_bound, world.bounds, world.has_bounds)
    nc, no, k = world.circles.shape[0], world.loop_start.shape[0], rays.shape[0]
    work = (np.empty((5, k)), np.empty(nc, np.int64), np.empty(no, np.int64))
    discs = np.empty((3, robots))
    grid = ObstacleGrid.of_world(world, ring_reach(rays, max_range))
    import numba

    from hybridnav._numba import Kernel, compiled

    among, gridded_one = (compiled(k) if isinstance(k, Kernel) else k
                          for k in (cast_body_rays_among_one, cast_body_rays_gridded_one))

    @numba.njit(error_model="numpy")  # (the generated loops' error model: the gridded cast is inlined)
    def scan_all(poses, rays, directions, max_range, min_range, arrays, work, near, discs, into):  # pragma: no cover
        out = np.empty((1, rays.shape[0]))
        for i in range(poses.shape[0]):
            among(poses[i, 0], poses[i, 1], poses[i, 2], rays, directions, max_range, min_range, arrays[0], arrays[1],
                  arrays[2], arrays[3], arrays[4], arrays[5], arrays[6], arrays[7], arrays[8], work[0], work[1],
                  work[2], out, 0, i, near[0], near[1], near[2], near[3], near[4], near[5], discs)
            into[i] = out[0]

    @numba.njit(error_model="numpy")
    def scan_grid(poses, rays, directions, max_range, min_range, arrays, work, near, discs, into):  # pragma: no cover
        out = np.empty((1, rays.shape[0]))
        for i in range(poses.shape[0]):
            gridded_one(poses[i, 0], poses[i, 1], poses[i, 2], rays, directions, max_range, min_range, arrays[0],
                        arrays[1], arrays[2], arrays[3], arrays[4], arrays[5], arrays[6], arrays[7], arrays[8], work[0],
                        work[1], work[2], out, 0, i, near, discs)
            into[i] = out[0]

    full, scanned, gridded = np.empty((robots, k)), np.empty((robots, k)), np.empty((robots, k))
    common = (poses, rays, directions, max_range, float(min_range), arrays, work)
    step_outer_near = {flag: (*near, bodies.sorted_centers, flag, *grid.arrays()) for flag in (False, True)}
    runs = {"full scan": lambda: scan_all(*common, near, discs, full),
            "step-outer cast": lambda: scan_grid(*common, step_outer_near[False], discs, scanned),
            "step-outer cast + obstacle grid": lambda: scan_grid(*common, step_outer_near[True], discs, gridded)}
    best = dict.fromkeys(runs, np.inf)
    for _ in range(repeats + 1):  # (the first compiles the loops)
        for name, run in runs.items():
            cpu = time.process_time()
            run()
            best[name] = min(best[name], time.process_time() - cpu)
    assert np.array_equal(full, gridded) and np.array_equal(full, scanned)
    print(f"\nthe ring's cast among N = {robots} robots, {nc + no} obstacles (CPU ns per robot, a compiled loop): "
          + ", ".join(f"{name} {1e9 * t / robots:.0f}" for name, t in best.items())
          + f"; with the grid / full scan = {best['step-outer cast + obstacle grid'] / best['full scan']:.2f}")


def baseline_rates(source: str, robots: list[int], steps: int,
                   phases: bool) -> tuple[dict[int, tuple[float, float]], str]:
    """The step-outer loop's steady-state robot-steps/s ``{N: (wall, CPU)}`` measured by this script
    on the package of the source tree ``source`` (``source/src`` first on the path), in a
    subprocess; and the phase table it printed (with ``phases``)."""
    env = {**os.environ, "PYTHONPATH": os.path.join(source, "src")}
    cmd = [sys.executable, __file__, "--rate-only", "--steps", str(steps), "--robots", *map(str, robots)]
    done = subprocess.run(cmd + (["--phases"] if phases else []), env=env, capture_output=True, text=True, check=True)
    rates = {}
    for line in done.stdout.splitlines():
        if line.startswith("RATE "):
            n, wall, cpu = line.split()[1:]
            rates[int(n)] = (float(wall), float(cpu))
    table = done.stdout[done.stdout.find("\nwhere"):] if phases else ""
    return rates, table


def compare_with(source: str, robots: list[int], steps: int, repeat: int, phases: bool) -> None:
    """Print this tree's step-outer rates beside those of the tree ``source``, measured alternately."""
    from hybridnav.sim import _simulate

    grid_from = _simulate.GRID_FROM_ROBOTS
    ours: dict[int, tuple[float, float]] = {}
    theirs: dict[int, tuple[float, float]] = {}
    table = ""
    for _ in range(repeat):
        for n in robots:
            wall, _, cpu = rate(n, steps, grid_from, "compiled", repeats=2)
            ours[n] = (max(wall, ours.get(n, (0.0, 0.0))[0]), max(cpu, ours.get(n, (0.0, 0.0))[1]))
        rates, table = baseline_rates(source, robots, steps, phases)
        for n, (wall, cpu) in rates.items():
            theirs[n] = (max(wall, theirs.get(n, (0.0, 0.0))[0]), max(cpu, theirs.get(n, (0.0, 0.0))[1]))
    print(f"\nstep-outer loop, this tree vs {source} (alternately, best of {repeat}; M robot-steps/s wall / per CPU "
          "second):")
    for n in robots:
        (wall, cpu), (base_wall, base_cpu) = ours[n], theirs[n]
        print(f"  N = {n:6d}: this tree {wall / 1e6:.3f} / {cpu / 1e6:.3f}, baseline {base_wall / 1e6:.3f} / "
              f"{base_cpu / 1e6:.3f}; this / baseline = {wall / base_wall:.2f} (CPU: {cpu / base_cpu:.2f})")
    if table:
        print(f"\nthe baseline's phases:{table}")


def peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[1_000, 10_000, 30_000])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--compare", type=int, default=1_000)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--cast", action="store_true")
    parser.add_argument("--phases", action="store_true")
    parser.add_argument("--baseline", help="source tree to measure side by side (its src/ on the path)")
    parser.add_argument("--repeat", type=int, default=2, help="alternate measurements with --baseline")
    parser.add_argument("--rate-only", action="store_true", help=argparse.SUPPRESS)  # (the baseline's subprocess)
    args = parser.parse_args()
    from hybridnav.sim import _simulate, simulate

    grid_from = _simulate.GRID_FROM_ROBOTS
    simulate(scenario(64, 3), record=False)  # load the kernels
    from hybridnav.sim._step_outer import PARALLEL_FROM

    for robots in (64, PARALLEL_FROM):  # compile (or load) the step-outer loop, serial and parallel
        simulate(scenario(robots, 2), record=False, backend="compiled")
    print(f"start-up done; peak memory {peak_mib():.0f} MiB")
    if args.rate_only:
        for robots in args.robots:
            wall, _, cpu = rate(robots, args.steps, grid_from, "compiled", repeats=2)
            print(f"RATE {robots} {wall} {cpu}")
        if args.phases:
            phase_times(max(args.robots), args.steps)
        return

    if args.compare:
        grid_rate, grid_s, grid_cpu = rate(args.compare, args.steps, grid_from)
        dense_rate, dense_s, dense_cpu = rate(args.compare, args.steps, 10**9)
        print(f"reference engine, N = {args.compare} in one run, {args.steps} steps: grid {grid_rate / 1e6:.3f} M "
              f"robot-steps/s ({grid_s:.2f} s; {grid_cpu / 1e6:.3f} M per CPU second), dense {dense_rate / 1e6:.3f} M "
              f"({dense_s:.2f} s; {dense_cpu / 1e6:.3f} M per CPU second); grid / dense = "
              f"{grid_rate / dense_rate:.2f} (CPU: {grid_cpu / dense_cpu:.2f}); peak memory so far {peak_mib():.0f} MiB")

    print(f"\none run of N robots, {args.steps} steps; M robot-steps/s by wall clock (per CPU second); "
          "peak traced memory")
    for robots in sorted(args.robots):
        ref_rate, _, ref_cpu = rate(robots, args.steps, grid_from, "numpy")
        fast_rate, _, fast_cpu = rate(robots, args.steps, grid_from, "compiled")
        ref_mib, fast_mib = traced_peak_mib(robots, "numpy"), traced_peak_mib(robots, "compiled")
        verdict = f"; target 0.5 M {'met' if fast_rate >= 5e5 else 'NOT met'}" if robots == 10_000 else ""
        print(f"  N = {robots:6d}: reference {ref_rate / 1e6:.3f} ({ref_cpu / 1e6:.3f}), {ref_mib:.0f} MiB; "
              f"step-outer loop {fast_rate / 1e6:.3f} ({fast_cpu / 1e6:.3f}), {fast_mib:.0f} MiB; "
              f"step-outer / reference = {fast_rate / ref_rate:.2f} (CPU: {fast_cpu / ref_cpu:.2f}){verdict}; "
              f"peak RSS so far {peak_mib():.0f} MiB")
    print(f"peak RSS {peak_mib():.0f} MiB")
    if args.cast:
        for robots in sorted(args.robots):
            cast_times(robots)
    if args.phases:
        phase_times(max(args.robots), args.steps)
    if args.baseline:
        compare_with(args.baseline, sorted(args.robots), args.steps, args.repeat, args.phases)

    if args.profile:
        profile = cProfile.Profile()
        _simulate.GRID_FROM_ROBOTS = grid_from
        sc = scenario(max(args.robots), args.steps)
        profile.enable()
        simulate(sc, record=False, on_failure="mark", backend="numpy")
        profile.disable()
        stats = pstats.Stats(profile)
        groups = {"ray casting (cast_body_rays)": ("geometry/_world.py", "cast_body_rays"),
                  "neighbour grid builds": ("geometry/_neighbours.py", "__init__"),
                  "robot-robot clearance (grid)": ("geometry/_neighbours.py", "nearest"),
                  "world swept clearance": ("geometry/_world.py", "swept_disc_clearance"),
                  "guards and jumps (_jumps)": ("sim/_simulate.py", "_jumps"),
                  "flows (_flow)": ("sim/_simulate.py", "_flow"),
                  "whole simulate": ("sim/_simulate.py", "simulate")}
        print("\nwhere the reference engine's time goes (cumulative seconds):")
        for label, (file_part, name) in groups.items():
            seconds = sum(v[3] for (file, _, func), v in stats.stats.items()  # type: ignore[attr-defined]
                          if file_part in file and func == name)
            print(f"  {label:32s} {seconds:7.2f}")
        stats.sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
