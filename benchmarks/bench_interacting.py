"""Interacting robots at scale: N robots that see and touch each other in ONE run.

``gtg_ao_fw`` Khepera III robots (9-ray IR ring) with ``count: N`` and a ``start_box`` spread over a
large arena with square obstacles, every robot seeing every other through its IR ring and checked
for robot-robot collisions: the bodies are indexed in a neighbour grid (``DiscGrid``), so memory
and time grow linearly with N (the dense path builds ``(N, N, 3)`` disc arrays and ``(1, N, N)``
clearance arrays: 2.4 GB at N = 10 000).

How the steady state is measured (:func:`rate`): the simulation's ``progress`` callback, which the
engines call after every step of a run of at most 100 steps, is a clock inside the step loop
(:class:`StepClock`: wall and process CPU seconds at the end of each step). A run's rate is that of
the steps from the end of step ``--warm`` (default 10) to its last (``--steps``, default 50): the
set-up, the first sensing, the first steps (the event buffers' first pages, the caches) and the
trace's assembly after the loop (the per-robot summary entries, garbage collections) are outside
the window, so no difference of two runs' totals is taken (a 30-step run minus a 1-step run gave
0.41 and 0.61 M robot-steps/s in two measurements of one tree; its "events, metrics" line, a
difference too, was once negative: where a garbage collection falls differs from run to run). The benchmark scene ends at step 53 (a
Zeno failure stops the run), so a run stays below that. Each measurement is the fastest of
``--runs`` (default 3) runs by wall clock and the least CPU of them, every run's rate printed
beside it (their spread shows how far one can trust it), and the median step's rate of the
fastest run. CPU seconds count both threads of
the compiled loop: on a loaded machine they still measure the work (the wall clock measures the
machine's load as well). Printed, measured in this process:

- the NumPy reference engine and the compiled step-outer generated loop (``backend="compiled"``)
  side by side at N = ``--robots`` (default 1 000, 10 000 and 30 000): steady-state robot-steps/s
  by wall clock and per CPU second of this process, their ratio, the peak of traced memory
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
- with ``--phases``, where the step-outer loop's time goes at the largest N, in the same window
  (the fastest of two runs): wall and CPU milliseconds per step of each phase function (all
  groups; ``collide`` includes the robot-robot clearance) and of the driver between the phases
  (the rest of the window: snapshot, neighbour grid, stop rules, event flushes), the whole step's
  CPU / wall (the parallel phases' use of the threads), and per run the set-up with the first step
  and the trace's assembly (events, metrics) after the loop;
- with ``--baseline SRC``, the step-outer loop's rates (and with ``--phases`` its phases) measured
  by this script on the package of the source tree ``SRC`` (its ``src`` first on the path, in a
  subprocess), alternately with this tree's, ``--repeat`` times each (the best of each kept, every
  measurement printed), and their ratios.

    .venv/bin/python benchmarks/bench_interacting.py [--robots 1000 10000 30000] [--steps 50]
        [--warm 10] [--runs 3] [--compare 1000] [--profile] [--cast] [--phases] [--baseline SRC]
        [--repeat 2]

Ratios, not absolute times, compare across machines.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import os
import pstats
import resource
import subprocess
import sys
import time
import tracemalloc
from typing import NamedTuple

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


class StepClock:
    """The simulation's progress callback as a clock inside its step loop: ``marks`` gets
    ``(step, wall seconds, CPU seconds)`` at the end of each step (the engines report progress
    after every step of runs of at most 100 steps)."""

    def __init__(self, steps: int, hook=None) -> None:
        self.steps, self.hook = steps, hook
        self.marks: list[tuple[int, float, float]] = []

    def __call__(self, fraction: float) -> None:
        step = round(fraction * self.steps)
        if self.hook is not None:
            self.hook(step)
        self.marks.append((step, time.perf_counter(), time.process_time()))

    def window(self, warm: int) -> tuple[int, float, float, float]:
        """Steps, wall and CPU seconds from the end of step ``warm`` to the last mark, and the
        median wall seconds of one step there."""
        marks = [m for m in self.marks if m[0] >= warm]
        (k0, w0, c0), (k1, w1, c1) = marks[0], marks[-1]
        return k1 - k0, w1 - w0, c1 - c0, float(np.median(np.diff([m[1] for m in marks]) / np.diff([m[0] for m in marks])))


class Rate(NamedTuple):
    """Steady-state robot-steps/s of one N (see :func:`rate`)."""

    wall: float  #: by wall clock, the fastest run
    cpu: float  #: per CPU second of this process, the most frugal run
    median: float  #: the median step of the fastest run, by wall clock
    runs: list[float]  #: each run's, by wall clock


def rate(robots: int, steps: int, grid_from: int, backend: str = "numpy", repeats: int = 1,
         warm: int = 10) -> Rate:
    """Steady-state robot-steps/s of ``robots`` robots in one run: timed inside the engine's step
    loop (:class:`StepClock`) from the end of step ``warm`` to the end of step ``steps`` (set-up, the
    first steps and the events' and metrics' assembly after the loop left out), the best of
    ``repeats`` runs (the least disturbed), by wall clock and per CPU second of this process (less
    sensitive to a loaded machine)."""
    from hybridnav.sim import _simulate, simulate

    _simulate.GRID_FROM_ROBOTS = grid_from
    warm = min(warm, steps - 2)
    walls, cpus, medians = [], [], []
    for _ in range(repeats):
        sc = scenario(robots, steps)
        clock = StepClock(steps)
        gc.collect()  # (the garbage of the last run is not collected in this one)
        simulate(sc, record=False, on_failure="mark", backend=backend, progress=clock)
        n, wall, cpu, median = clock.window(warm)
        walls.append(wall / n)
        cpus.append(cpu / n)
        medians.append(median)
    fastest = int(np.argmin(walls))
    return Rate(robots / walls[fastest], robots / min(cpus), robots / medians[fastest], [robots / w for w in walls])


def spread(r: Rate) -> str:
    """The runs' wall rates as ``"min-max M"`` (how far repeated measurements agree)."""
    return f"runs {min(r.runs) / 1e6:.3f}-{max(r.runs) / 1e6:.3f} M"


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


def phase_times(robots: int, steps: int, warm: int = 10, repeats: int = 2) -> None:
    """Print the wall and CPU milliseconds per step of each phase of the compiled step-outer loop
    (timed around each call) and of the driver around them (the rest of the step loop's time), from
    the end of step ``warm`` to the end of step ``steps`` (timed inside the loop, :class:`StepClock`;
    the fastest of ``repeats`` runs), and the milliseconds per run of the set-up and first step
    and of the trace's assembly after the loop, for one run of ``robots`` robots."""
    from hybridnav.sim import _step_outer, simulate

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
    warm = min(warm, steps - 2)
    fastest = None
    try:
        for _ in range(repeats):
            spent.clear()
            at: dict[int, dict[str, list[float]]] = {}
            clock = StepClock(steps, hook=lambda step: at.update({step: {k: list(v) for k, v in spent.items()}}))
            sc = scenario(robots, steps)
            gc.collect()
            t, cpu = time.perf_counter(), time.process_time()
            simulate(sc, record=False, on_failure="mark", backend="compiled", progress=clock)
            end = (time.perf_counter(), time.process_time())
            n, wall_n, cpu_n, _ = clock.window(warm)
            (_, w_first, c_first), (_, w_last, c_last) = clock.marks[0], clock.marks[-1]
            last = clock.marks[-1][0]
            run = (wall_n, cpu_n, n, at[warm], at[last], (w_first - t, c_first - cpu), (end[0] - w_last, end[1] - c_last),
                   last)
            if fastest is None or run[0] / run[2] < fastest[0] / fastest[2]:
                fastest = run
    finally:
        for key, phases in originals.items():
            _step_outer._PROGRAMS[key].phases.update(phases)
    wall_n, cpu_n, per, spent_0, spent_n, (set_wall, set_cpu), (tail_wall, tail_cpu), last = fastest
    print(f"\nwhere the step-outer loop's time goes, N = {robots} (ms per step, wall / CPU; steps {warm + 1} to {last} "
          f"timed inside the loop, the fastest of {repeats} runs):")
    phase_wall = phase_cpu = 0.0
    for name, (w, c) in spent_n.items():
        w0, c0 = spent_0.get(name, (0.0, 0.0))
        phase_wall, phase_cpu = phase_wall + w - w0, phase_cpu + c - c0
        if name not in ("phase begin", "phase record") or w - w0 > 0:
            print(f"  {name:16s} {1e3 * (w - w0) / per:8.2f} / {1e3 * (c - c0) / per:8.2f}")
    driver_wall, driver_cpu = 1e3 * (wall_n - phase_wall) / per, 1e3 * (cpu_n - phase_cpu) / per
    print(f"  driver           {driver_wall:8.2f} / {driver_cpu:8.2f}")
    print(f"  whole step       {1e3 * wall_n / per:8.2f} / {1e3 * cpu_n / per:8.2f}   "
          f"(parallel: CPU / wall = {cpu_n / wall_n:.2f})")
    print(f"  once per run: set-up and first step {1e3 * set_wall:.0f} / {1e3 * set_cpu:.0f} ms, "
          f"the trace's assembly (events, metrics) {1e3 * tail_wall:.0f} / {1e3 * tail_cpu:.0f} ms")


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


def baseline_rates(source: str, robots: list[int], steps: int, warm: int, runs: int,
                   phases: bool) -> tuple[dict[int, Rate], str]:
    """The step-outer loop's steady-state rates ``{N: Rate}`` measured by this script on the
    package of the source tree ``source`` (``source/src`` first on the path), in a subprocess; and
    the phase table it printed (with ``phases``)."""
    env = {**os.environ, "PYTHONPATH": os.path.join(source, "src")}
    cmd = [sys.executable, __file__, "--rate-only", "--steps", str(steps), "--warm", str(warm), "--runs", str(runs),
           "--robots", *map(str, robots)]
    done = subprocess.run(cmd + (["--phases"] if phases else []), env=env, capture_output=True, text=True, check=True)
    rates = {}
    for line in done.stdout.splitlines():
        if line.startswith("RATE "):
            n, wall, cpu, median, each = line.split()[1:]
            rates[int(n)] = Rate(float(wall), float(cpu), float(median), [float(v) for v in each.split(",")])
    table = done.stdout[done.stdout.find("\nwhere"):] if phases else ""
    return rates, table


def compare_with(source: str, robots: list[int], steps: int, warm: int, runs: int, repeat: int, phases: bool) -> None:
    """Print this tree's step-outer rates beside those of the tree ``source``, measured alternately
    ``repeat`` times each (the best kept, every measurement printed)."""
    from hybridnav.sim import _simulate

    grid_from = _simulate.GRID_FROM_ROBOTS
    ours: dict[int, list[Rate]] = {n: [] for n in robots}
    theirs: dict[int, list[Rate]] = {n: [] for n in robots}
    table = ""
    for _ in range(repeat):
        for n in robots:
            ours[n].append(rate(n, steps, grid_from, "compiled", repeats=runs, warm=warm))
        rates, table = baseline_rates(source, robots, steps, warm, runs, phases)
        for n, r in rates.items():
            theirs[n].append(r)
    print(f"\nstep-outer loop, this tree vs {source} (alternately, {repeat} times {runs} runs each; M robot-steps/s "
          "wall / per CPU second, the best; every measurement's wall rate in brackets):")
    for n in robots:
        wall, cpu = max(r.wall for r in ours[n]), max(r.cpu for r in ours[n])
        base_wall, base_cpu = max(r.wall for r in theirs[n]), max(r.cpu for r in theirs[n])
        print(f"  N = {n:6d}: this tree {wall / 1e6:.3f} / {cpu / 1e6:.3f} "
              f"[{', '.join(f'{r.wall / 1e6:.3f}' for r in ours[n])}], baseline {base_wall / 1e6:.3f} / "
              f"{base_cpu / 1e6:.3f} [{', '.join(f'{r.wall / 1e6:.3f}' for r in theirs[n])}]; "
              f"this / baseline = {wall / base_wall:.2f} (CPU: {cpu / base_cpu:.2f})")
    if table:
        print(f"\nthe baseline's phases:{table}")


def peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[1_000, 10_000, 30_000])
    parser.add_argument("--steps", type=int, default=50, help="steps of a timed run (at most 100)")
    parser.add_argument("--warm", type=int, default=10, help="steps of a timed run left out at its start")
    parser.add_argument("--runs", type=int, default=3, help="timed runs of the step-outer loop per measurement")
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
            r = rate(robots, args.steps, grid_from, "compiled", repeats=args.runs, warm=args.warm)
            print(f"RATE {robots} {r.wall} {r.cpu} {r.median} {','.join(map(str, r.runs))}")
        if args.phases:
            phase_times(max(args.robots), args.steps, args.warm)
        return

    if args.compare:
        grid, dense = (rate(args.compare, args.steps, g, warm=args.warm) for g in (grid_from, 10**9))
        print(f"reference engine, N = {args.compare} in one run: grid {grid.wall / 1e6:.3f} M robot-steps/s "
              f"({grid.cpu / 1e6:.3f} M per CPU second), dense {dense.wall / 1e6:.3f} M ({dense.cpu / 1e6:.3f} M per CPU "
              f"second); grid / dense = {grid.wall / dense.wall:.2f} (CPU: {grid.cpu / dense.cpu:.2f}); peak memory so "
              f"far {peak_mib():.0f} MiB")

    print(f"\none run of N robots, steps {args.warm + 1} to {args.steps} timed inside the loop; M robot-steps/s by "
          f"wall clock (per CPU second); the step-outer loop the best of {args.runs} runs (their spread, and the "
          "median step's rate); peak traced memory")
    for robots in sorted(args.robots):
        ref = rate(robots, args.steps, grid_from, "numpy", warm=args.warm)
        fast = rate(robots, args.steps, grid_from, "compiled", repeats=args.runs, warm=args.warm)
        ref_mib, fast_mib = traced_peak_mib(robots, "numpy"), traced_peak_mib(robots, "compiled")
        verdict = f"; target 0.5 M {'met' if fast.wall >= 5e5 else 'NOT met'}" if robots == 10_000 else ""
        print(f"  N = {robots:6d}: reference {ref.wall / 1e6:.3f} ({ref.cpu / 1e6:.3f}), {ref_mib:.0f} MiB; "
              f"step-outer loop {fast.wall / 1e6:.3f} ({fast.cpu / 1e6:.3f}; {spread(fast)}, median step "
              f"{fast.median / 1e6:.3f} M), {fast_mib:.0f} MiB; step-outer / reference = {fast.wall / ref.wall:.2f} "
              f"(CPU: {fast.cpu / ref.cpu:.2f}){verdict}; peak RSS so far {peak_mib():.0f} MiB")
    print(f"peak RSS {peak_mib():.0f} MiB")
    if args.cast:
        for robots in sorted(args.robots):
            cast_times(robots)
    if args.phases:
        phase_times(max(args.robots), args.steps, args.warm)
    if args.baseline:
        compare_with(args.baseline, sorted(args.robots), args.steps, args.warm, args.runs, args.repeat, args.phases)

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
