"""Throughput of full ``gtg_ao_fw`` navigation at campaign scale (>= 1 M robot-steps/s per process).

Target: >= 1 M robot-steps/s per process with Euler (>= 2 M on 2 processes), >= 0.75 M with RK4 and the
controller sampled each step; the sweep through the CLI within 10 % of that.

N = 10 000 Khepera III robots (9-ray IR ring, diffdrive preset) are simulated as N independent runs
of one batch — the way a campaign batches runs — among 10 square (polygon) obstacles, starts spread
over the free arena so every mode occurs. Printed, measured side by side in this process:

- hybridnav robot-steps/s (by the process's CPU time, so that a loaded machine does not skew it;
  wall time in brackets) over a window of ``--steps`` steps (default 100) for three
  configurations (``--config``, default all): ``euler``; ``rk4-sampled``, the controller and its
  sensors sampled every step (``period = dt``, as on a robot and in sim.I.am); ``rk4``, the
  continuous closed loop (sensors read at every integrator stage). Each in one process and in
  ``--processes`` processes side by side (default: one per core, as ``--engine local`` runs a
  campaign's batches), whose sum is the machine's throughput (by the slowest batch's wall time,
  and by the sum of the processes' CPU rates: what they do with a core each), and why the two
  differ: each process's CPU seconds against the same batch's alone (a ratio above 1: the cores
  share execution units or caches, e.g. virtual CPUs on one physical core; near 1 with a wall
  time above the CPU time: the processes waited for a core) and the CPU time that other
  processes and the hypervisor (steal) took in the window (from ``/proc/stat``, on Linux);
- for ``euler`` and ``rk4-sampled``, the same N runs as a sweep through the CLI (``hybridnav sweep
  run --engine serial``, one batch: start-up, validation, the store and its rows included) by the
  CLI process's CPU time, and its ratio to the in-process rate (target >= 0.9); its marginal rate
  (the same sweep at a quarter of the horizon too: robot-steps per CPU second between the two, so
  every fixed cost cancels) and the fixed CPU cost beyond the work; numba's per-process start-up
  measured part by part in a fresh process (importing numba, its first dispatch, loading the
  cached closed-loop kernels); with ``--processes`` > 1, ``--engine local`` with that many
  workers on as many batches, against the processes side by side in-process; and, unless
  ``--no-profile``, where the serial command's CPU time goes (sampling, simulate, store rows,
  writes...; ``--no-sweep`` skips it all);
- the CPU time of reading the batch's ``trace.events`` afterwards (the events are decoded when
  first read, so the rate does not include them: a campaign reads only the metrics);
- a plain NumPy unicycle loop (go-to-goal law, same N, dt and integrator, no sensing) and the ratio;
- with ``--baseline SRC``, the same configuration measured by this script on the package in the
  source tree ``SRC`` (e.g. a checkout of an earlier commit), in a subprocess right after, and the
  ratio of the two;
- in the last configuration, the CPU time per robot-step and the share of it the ring's ray cast
  and the swept clearance would take if made every step (timed apart through their batched
  kernels, the same per-robot code; the loop skips the exact swept clearance where a travel bound
  shows it cannot matter);
- where the time goes in the last configuration (cProfile): sensing (ray poses + ray casting), controller (mode flows, guards,
  Lyapunov values), simulator (integration, limits, collision checks, bookkeeping).

    .venv/bin/python benchmarks/bench_gtg_throughput.py [--robots 10000] [--steps 100 | --realistic]
        [--config euler|rk4-sampled|rk4|all] [--processes P] [--threads 1] [--no-profile]
        [--no-sweep] [--baseline SRC]

The default horizon (100 steps) takes seconds per configuration; ``--realistic`` measures a
campaign's (1 000 steps), where the per-process start-up weighs what it does in practice.

``--threads`` sets the compiled kernels' threads (1 = as in a campaign worker). Ratios, not
absolute times, compare across machines.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import subprocess
import sys
import time
from typing import Any

import numpy as np

DT = 0.01
GOAL = (1.0, 1.0)


def _gtg_available() -> bool:
    try:
        import hybridnav.controllers.egerstedt  # noqa: F401 - registers gtg_ao_fw
    except ImportError:
        return False
    from hybridnav.controllers import CONTROLLERS

    return "gtg_ao_fw" in CONTROLLERS


def scenario_dict(integrator: str, steps: int, sampled: bool = False) -> dict[str, Any]:
    """The benchmark scenario (as in a file): 10 squares of side 0.1 m in the unit square, goal (1, 1)."""
    from hybridnav.campaign._sampling import random_obstacle_field
    from hybridnav.campaign._spec import RandomObstacles

    field = RandomObstacles(count=10, region=((0.15, 0.15), (0.85, 0.85)), shape="square", size=0.05, min_gap=0.06)
    obstacles = random_obstacle_field(field, np.random.default_rng(2), np.array([[0.0, 0.0, 0.0565], [*GOAL, 0.0]]), 0)
    return {
        "version": 1, "name": "bench-gtg", "world": {"obstacles": obstacles},
        "robots": [{"name": "k3", "preset": "khepera3", "start": [0.0, 0.0, 0.0],
                    "controller": {"type": "gtg_ao_fw", "goal": list(GOAL), **({"period": DT} if sampled else {})}}],
        "sim": {"dt": DT, "duration": steps * DT, "integrator": integrator, "stop": "duration"},
    }


def scenario(integrator: str, steps: int, sampled: bool = False):
    """The benchmark scenario, validated."""
    from hybridnav.scenario import scenario_from_dict

    return scenario_from_dict(scenario_dict(integrator, steps, sampled))


def free_starts(sc, n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, 1, 3)`` start poses spread over the free part of the arena."""
    from hybridnav.scenario import build_world

    world = build_world(sc.spec.world)
    out = np.empty((0, 3))
    while len(out) < n:
        cand = np.column_stack([rng.uniform(-0.1, 1.0, 4 * n), rng.uniform(-0.1, 1.0, 4 * n),
                                rng.uniform(-np.pi, np.pi, 4 * n)])
        clear, _ = world.disc_clearance(cand[:, :2], np.full(len(cand), 0.0565))
        out = np.concatenate([out, cand[clear > 0.01]])
    return out[:n, None, :]


def numpy_unicycle(starts: np.ndarray, steps: int, integrator: str) -> np.ndarray:
    """Go-to-goal on unicycles written directly in NumPy (no sensing, no switching)."""
    x = starts.copy()
    goal = np.array(GOAL)

    def f(x):
        dx, dy = goal[0] - x[:, 0], goal[1] - x[:, 1]
        v = np.minimum(0.1, 0.5 * np.hypot(dx, dy))
        e = np.arctan2(dy, dx) - x[:, 2]
        w = np.clip(5.0 * np.arctan2(np.sin(e), np.cos(e)), -2.0, 2.0)
        return np.stack([v * np.cos(x[:, 2]), v * np.sin(x[:, 2]), w], axis=1)

    for _ in range(steps):
        if integrator == "euler":
            x = x + DT * f(x)
        else:
            k1 = f(x)
            k2 = f(x + DT / 2 * k1)
            k3 = f(x + DT / 2 * k2)
            k4 = f(x + DT * k3)
            x = x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


#: Run in the CLI's subprocess for the profile: the sweep command under cProfile by CPU time.
_PROFILED_CLI = """
import cProfile, sys, time
from hybridnav.cli import main
profile = cProfile.Profile(time.process_time)
profile.enable()
try:
    main(sys.argv[2:])
except SystemExit:
    pass
profile.disable()
profile.dump_stats(sys.argv[1])
"""

#: Where the sweep command's CPU time goes: (label, file part, function), cumulative times.
_SWEEP_PARTS = (
    ("imports (also those inside the parts below)", "<frozen importlib._bootstrap>", "_find_and_load"),
    ("reading and checking the sweep file", "campaign/_spec.py", "load_sweep"),
    ("opening the store", "campaign/_store.py", "open_store"),
    ("building the variant (in the batch)", "campaign/_batch.py", "_variant"),
    ("sampling the start poses", "campaign/_sampling.py", "sample_starts"),
    ("simulate (as in-process)", "sim/_simulate.py", "simulate"),
    ("  of which importing numba", "hybridnav/_numba.py", "configure"),
    ("  of which numba's first dispatch (cached kernel load)", "numba/core/dispatcher.py", "_compile_for_args"),
    ("the batch in all", "campaign/_batch.py", "run_batch"),
    ("writing the store", "campaign/_store.py", "write"),
)


def _sweep_file(folder: str, name: str, robots: int, steps: int, batch_size: int) -> str:
    """The benchmark scenario as a sweep file of ``robots`` start poses drawn from a box over the
    arena (the sweep rejects starts on obstacles), in batches of ``batch_size`` runs."""
    import json

    integrator, sampled = CONFIGURATIONS[name]
    spec = scenario_dict(integrator, steps, sampled)
    spec["sweep"] = {"seed": 0, "samples": robots, "batch_size": batch_size, "vary": [
        {"path": "robots[0].start", "box": {"center": [0.45, 0.45, 0.0], "half_widths": [0.55, 0.55, 3.14159]}}]}
    path = os.path.join(folder, f"sweep-{robots}-{steps}-{batch_size}.json")
    with open(path, "w") as file:
        json.dump(spec, file)
    return path


#: Runs a command and prints the CPU seconds of it and of every process it started, the local
#: engine's workers included (children of its forkserver: as a child subreaper, on Linux, this
#: process inherits the forkserver when the command ends, and waits for it).
_CPU_OF_TREE = """
import ctypes, json, os, resource, subprocess, sys
try:
    ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER
except (OSError, AttributeError):
    pass
done = subprocess.run(sys.argv[1:], capture_output=True, text=True)
while True:
    try:
        os.wait()
    except ChildProcessError:
        break
usage = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"rc": done.returncode, "cpu": usage.ru_utime + usage.ru_stime, "out": done.stdout + done.stderr}))
"""


def _cli_cpu(command: list[str]) -> tuple[float, float, str]:
    """CPU seconds of one CLI subprocess and every process it started, its wall seconds and its
    summary line."""
    import json

    t = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", _CPU_OF_TREE, *command], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t
    result = json.loads(done.stdout)
    if result["rc"] != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {result['out']}")
    line = next((line for line in result["out"].splitlines() if "robot-steps/s" in line), "")
    return result["cpu"], wall, line.strip()


def sweep_rate(name: str, robots: int, steps: int, processes: int, profile: bool) -> dict[str, Any]:
    """The same configuration as a sweep through the CLI (``hybridnav sweep run``), by the CPU time
    of the CLI process and every process it started.

    Returns
    -------
    dict
        ``cpu_rate``/``wall_rate``: robot-steps/s of ``--engine serial`` on the ``robots`` runs of
        ``steps`` steps in one batch (one process: comparable with the in-process rate), start-up,
        validation, sampling, the store and its rows included; ``cpu``: its CPU seconds; ``line``:
        the CLI's summary line; ``marginal_rate``: robot-steps per CPU second between that sweep and
        the same at a quarter of the horizon (every per-process and per-batch fixed cost cancels);
        ``fixed_cpu``: the CPU seconds the sweep spends beyond its work at the marginal rate;
        ``local``: with ``processes`` > 1, ``--engine local --workers processes`` on ``processes``
        batches of ``robots`` runs (``rate`` by wall time; ``cpu_rate``, robot-steps per CPU second
        of the CLI, its forkserver and workers; ``wall``, ``cpu``, ``line``); ``parts``: with ``profile``, CPU seconds by part of the
        serial command (cProfile by CPU time, in another run of it)."""
    import tempfile

    cli = [sys.executable, "-m", "hybridnav.cli", "sweep", "run", "--quiet"]
    serial = [*cli, "--engine", "serial"]
    short = max(1, steps // 4)
    work, work_short = robots * steps, robots * short
    with tempfile.TemporaryDirectory() as folder:
        def store(label: str) -> list[str]:
            return ["--out", os.path.join(folder, f"{label}.sqlite")]

        sweep = _sweep_file(folder, name, robots, steps, robots)
        cpu, wall, line = _cli_cpu([*serial, *store("full"), sweep])
        cpu_short, _, _ = _cli_cpu([*serial, *store("short"), _sweep_file(folder, name, robots, short, robots)])
        marginal = (work - work_short) / max(cpu - cpu_short, 1e-9)
        out = {"cpu_rate": work / cpu, "wall_rate": work / wall, "cpu": cpu, "line": line, "marginal_rate": marginal,
               "fixed_cpu": cpu - work / marginal, "local": None, "parts": {}}
        if processes > 1:
            many = _sweep_file(folder, name, processes * robots, steps, robots)
            l_cpu, l_wall, l_line = _cli_cpu([*cli, "--engine", "local", "--workers", str(processes), *store("local"),
                                              many])
            out["local"] = {"rate": processes * work / l_wall, "cpu_rate": processes * work / l_cpu, "wall": l_wall,
                            "cpu": l_cpu, "line": l_line}
        if profile:
            stats_path = os.path.join(folder, "sweep.pstats")
            subprocess.run([sys.executable, "-c", _PROFILED_CLI, stats_path, *serial[3:], *store("profiled"), sweep],
                           capture_output=True, text=True, check=True)
            stats = pstats.Stats(stats_path)
            out["parts"] = {label: _cumulative(stats, file_part, func) for label, file_part, func in _SWEEP_PARTS}
            parts = out["parts"]
            parts["  of which result rows (metrics to columns, JSON)"] = parts.pop("the batch in all") - sum(
                parts[k] for k in ("building the variant (in the batch)", "sampling the start poses", "simulate (as in-process)"))
            parts["total (profiled)"] = max(v[3] for v in stats.stats.values())  # type: ignore[attr-defined]
    return out


def fixed_costs(name: str) -> dict[str, float]:
    """CPU seconds of numba's per-process start-up, measured one by one in a fresh process (run
    with ``--fixed-costs``): importing hybridnav's simulator and scenarios, importing numba
    (configured as the kernels need it), numba's first dispatch before any kernel (its CPU target's
    typing and lowering registries; the BLAS probe), and loading the generated closed loop's cached
    kernels (the first compiled ``simulate`` of 8 robots for 3 steps, less a second one)."""
    cpu = time.process_time
    out = {}
    t = cpu()
    from hybridnav import _numba
    from hybridnav.sim import simulate

    integrator, sampled = CONFIGURATIONS[name]
    sc = scenario(integrator, 3, sampled)
    out["importing the simulator and checking the scenario"] = cpu() - t
    t = cpu()
    _numba.configure()
    out["importing numba"] = cpu() - t
    t = cpu()
    from numba.core.registry import cpu_target

    cpu_target.typing_context.refresh()
    cpu_target.target_context.refresh()
    out["numba's first dispatch (CPU target set-up, BLAS probe)"] = cpu() - t
    starts = free_starts(sc, 8, np.random.default_rng(0))
    seconds = []
    for _ in range(2):
        t = cpu()
        simulate(sc, runs=8, initial_poses=starts, record=False, on_failure="mark", backend="compiled")
        seconds.append(cpu() - t)
    out["loading the closed loop's cached kernels"] = seconds[0] - seconds[1]
    return out


def _fixed_costs_in_a_new_process(name: str) -> dict[str, float]:
    import json

    done = subprocess.run([sys.executable, __file__, "--config", name, "--fixed-costs"], capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def _cumulative(stats: pstats.Stats, file_part: str, name: str) -> float:
    return sum(v[3] for (file, _, func), v in stats.stats.items() if file_part in file and func == name)  # type: ignore[attr-defined]


def breakdown(sc, starts: np.ndarray) -> dict[str, float]:
    """Seconds spent in sensing, controller and simulator over one profiled run."""
    from hybridnav.sim import simulate

    profile = cProfile.Profile()
    profile.enable()
    simulate(sc, runs=len(starts), initial_poses=starts, record=False, on_failure="mark")
    profile.disable()
    stats = pstats.Stats(profile)
    total = _cumulative(stats, "sim/_simulate.py", "simulate")
    sensing = _cumulative(stats, "_range_ring.py", "measure") + _cumulative(stats, "_range_ring.py", "ray_poses")
    casting = _cumulative(stats, "geometry/_world.py", "cast_body_rays")
    flows = _cumulative(stats, "sim/_simulate.py", "_flow")
    guards = _cumulative(stats, "sim/_simulate.py", "_jumps")
    lyapunov = _cumulative(stats, "sim/_simulate.py", "_lyapunov")
    collisions = _cumulative(stats, "sim/_simulate.py", "_collisions")
    limits = _cumulative(stats, "robots/_models.py", "apply_limits")
    controller = flows + guards + lyapunov
    loop = _cumulative(stats, "sim/_fast.py", "run_closed_loop")
    if loop > 0:  # the generated closed loop: sensing, controller and simulator in one compiled call
        kernel = sum(v[3] for (file, _, func), v in stats.stats.items()  # type: ignore[attr-defined]
                     if "closed_loop_" in file or func == "run_robots")
        out = {"total": total, "generated closed loop": loop, "  compiled run_robots": kernel,
               "  trace and metric assembly": loop - kernel, "set-up (building the scenario)": total - loop}
        stats.sort_stats("tottime")
        out["_top"] = stats  # type: ignore[assignment]
        return out
    out = {"total": total, "sensing": sensing, "ray casting kernel": casting, "controller": controller,
           "  flows": flows, "  guards": guards, "  lyapunov": lyapunov,
           "simulator": total - sensing - controller, "  collision checks": collisions, "  input limits": limits}
    stats.sort_stats("tottime")
    out["_top"] = stats  # type: ignore[assignment]
    return out


def kernel_parts(sc, starts: np.ndarray, repeat: int = 5) -> dict[str, float]:
    """CPU microseconds per robot of the two geometric queries the generated loop makes at each
    robot-step, timed through their batched kernels (same per-robot code, 1 thread) at the start
    poses: the ring's ray cast and the swept clearance of a 1 mm step."""
    from hybridnav.scenario import build_groups, build_world

    world = build_world(sc.spec.world)
    ring = next(iter(build_groups(sc, world)[0].sensors.values()))
    poses = np.ascontiguousarray(starts[:, 0])
    ends = poses[:, :2] + 1e-3 * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
    radii = np.full(len(poses), 0.0565)
    out = {}
    for name, query in (("ray cast (9 rays)", lambda: ring.measure(poses, world)),
                        ("swept clearance", lambda: world.swept_disc_clearance(poses[:, :2], ends, radii))):
        query()
        cpu = time.process_time()
        for _ in range(repeat):
            query()
        out[name] = 1e6 * (time.process_time() - cpu) / (repeat * len(poses))
    return out


def _timed_batch(sc, starts: np.ndarray, barrier, results) -> None:
    """Worker process: warm up, wait for the others, time one batch."""
    from hybridnav.campaign._batch import limit_threads
    from hybridnav.sim import simulate

    limit_threads(1)
    simulate(sc, runs=8, initial_poses=starts[:8], record=False, on_failure="mark", duration=3 * DT, backend="compiled")
    barrier.wait()
    t, cpu = time.perf_counter(), time.process_time()
    simulate(sc, runs=len(starts), initial_poses=starts, record=False, on_failure="mark")
    results.put((time.perf_counter() - t, time.process_time() - cpu))


def _cpu_ticks() -> tuple[float, float, float] | None:
    """The machine's busy, idle and stolen CPU seconds since boot (``/proc/stat``; None elsewhere)."""
    try:
        with open("/proc/stat") as file:
            fields = [float(v) for v in file.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    user, nice, system, idle, iowait, irq, softirq, steal = fields
    tick = os.sysconf("SC_CLK_TCK")
    return (user + nice + system + irq + softirq) / tick, (idle + iowait) / tick, steal / tick


def machine_rate(sc, starts: np.ndarray, processes: int) -> dict[str, Any]:
    """``processes`` batches of ``starts`` run side by side (fresh processes, as the local
    engine's workers): robot-steps/s by the slowest batch's wall time (``rate``) and by the sum of
    the processes' CPU rates (``cpu_rate``: what they would do with a core each), the slowest
    batch's wall seconds (``wall``), each process's CPU seconds (``cpu``) and, on Linux, the CPU
    seconds the rest of the machine took meanwhile (``others``: busy time not ours; ``steal``:
    taken by the hypervisor) over the window's core-seconds (``window``)."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    barrier, results = context.Barrier(processes + 1), context.Queue()
    workers = [context.Process(target=_timed_batch, args=(sc, starts, barrier, results)) for _ in range(processes)]
    for worker in workers:
        worker.start()
    barrier.wait()  # the workers are warm: the window starts
    before, t = _cpu_ticks(), time.perf_counter()
    timings = [results.get() for _ in workers]
    after, window = _cpu_ticks(), time.perf_counter() - t
    for worker in workers:
        worker.join()
    work = len(starts) * round(sc.spec.sim.duration / sc.spec.sim.dt)
    wall = max(w for w, _ in timings)
    out = {"rate": processes * work / wall, "cpu_rate": sum(work / cpu for _, cpu in timings), "wall": wall,
           "cpu": [cpu for _, cpu in timings], "window": window * (os.cpu_count() or 1)}
    if before is not None and after is not None:
        out["others"] = max(0.0, after[0] - before[0] - sum(out["cpu"]))
        out["steal"] = after[2] - before[2]
    return out


def baseline_rate(source: str, name: str, args: argparse.Namespace) -> float:
    """Robot-steps/s (CPU) of configuration ``name`` measured by this script on the package of the
    source tree ``source`` (``source/src`` first on the path), in a subprocess."""
    env = {**os.environ, "PYTHONPATH": os.path.join(source, "src")}
    cmd = [sys.executable, __file__, "--config", name, "--robots", str(args.robots), "--steps", str(args.steps),
           "--threads", str(args.threads), "--processes", "1", "--no-profile", "--rate-only"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return float(next(line for line in done.stdout.splitlines() if line.startswith("RATE ")).split()[1])


#: Robot-steps/s per process each configuration aims at.
TARGETS = {"euler": 1e6, "rk4-sampled": 0.75e6}

CONFIGURATIONS = {  # name: (integrator, sampled)
    "euler": ("euler", False),
    "rk4-sampled": ("rk4", True),
    "rk4": ("rk4", False),
}


def measure(name: str, args: argparse.Namespace) -> tuple[Any, np.ndarray, float]:
    """Print one configuration's figures; return its scenario, starts and robot-steps/s (CPU)."""
    from hybridnav.sim import simulate

    integrator, sampled = CONFIGURATIONS[name]
    sc = scenario(integrator, args.steps, sampled)
    starts = free_starts(sc, args.robots, np.random.default_rng(0))
    # compile (the generated loop, once per machine) and warm up; a tree without it takes the reference engine
    simulate(sc, runs=8, initial_poses=starts[:8], record=False, on_failure="mark", duration=3 * DT, backend="compiled")
    numpy_unicycle(starts[:, 0], 2, integrator)
    t, cpu = time.perf_counter(), time.process_time()
    trace = simulate(sc, runs=args.robots, initial_poses=starts, record=False, on_failure="mark")
    hn_wall, hn_seconds = time.perf_counter() - t, time.process_time() - cpu
    robot_steps = args.robots * args.steps
    if args.rate_only:
        print(f"RATE {robot_steps / hn_seconds}")
        return sc, starts, robot_steps / hn_seconds
    cpu = time.process_time()
    numpy_unicycle(starts[:, 0], args.steps, integrator)
    np_seconds = time.process_time() - cpu
    hn_rate, np_rate = robot_steps / hn_seconds, robot_steps / np_seconds
    cpu = time.process_time()
    n_events = len(tuple(trace.events))  # decoded on first read: not in the rate (a campaign never reads them)
    decode_seconds = time.process_time() - cpu
    names = trace.mode_names[0]
    last = trace.mode[:, 0, -1]
    modes = {names[k]: int((last == k).sum()) for k in np.unique(last)}
    switches = sum(m["k3"]["switches"] for m in trace.metrics)
    what = "controller sampled every step (period = dt)" if sampled else "continuous loop"
    print(f"\n[{name}] integrator {integrator}, {what}; {switches} switches; final modes {modes}")
    print(f"  hybridnav gtg_ao_fw, 1 process : {hn_rate / 1e6:7.3f} M robot-steps/s ({hn_seconds:.2f} s CPU, "
          f"{hn_wall:.2f} s wall); " + (f"target {TARGETS[name] / 1e6:g} M robot-steps/s per process "
                                        f"{'met' if hn_rate >= TARGETS[name] else 'NOT met'}"
                                        if name in TARGETS else "no target"))
    print(f"  reading trace.events afterwards: {decode_seconds:.2f} s CPU for {n_events} events "
          f"({1e6 * decode_seconds / max(n_events, 1):.1f} us each; decoded on first read, not in the rate)")
    print(f"  plain NumPy unicycle loop      : {np_rate / 1e6:7.3f} M robot-steps/s; ratio {hn_rate / np_rate:.3f}")
    if args.baseline:
        base = baseline_rate(args.baseline, name, args)
        print(f"  baseline ({args.baseline})   : {base / 1e6:7.3f} M robot-steps/s; this tree / baseline "
              f"{hn_rate / base:.2f}x")
    sweep = None
    if args.sweep and name in ("euler", "rk4-sampled"):
        sweep = sweep_rate(name, args.robots, args.steps, args.processes, profile=not args.no_profile)
        print(f"  hybridnav sweep run (CLI, --engine serial, 1 batch): {sweep['cpu_rate'] / 1e6:7.3f} M robot-steps/s "
              f"by CPU time ({sweep['wall_rate'] / 1e6:.3f} M by wall time), start-up and the store included: "
              f"{sweep['cpu_rate'] / hn_rate:.2f}x the in-process rate (target >= 0.9x: "
              f"{'met' if sweep['cpu_rate'] >= 0.9 * hn_rate else 'NOT met'})")
        print(f"    its marginal rate (the sweep at {args.steps} and at {max(1, args.steps // 4)} steps: robot-steps per CPU "
              f"second between the two): {sweep['marginal_rate'] / 1e6:.3f} M = {sweep['marginal_rate'] / hn_rate:.2f}x "
              f"the in-process rate; fixed cost beyond the work: {sweep['fixed_cpu']:.2f} s CPU "
              f"(the work: {robot_steps / sweep['marginal_rate']:.2f} s)")
        fixed = _fixed_costs_in_a_new_process(name)
        print("    per-process start-up, measured one by one in a fresh process (CPU s): " + "; ".join(
            f"{part} {seconds:.3f}" for part, seconds in fixed.items()))
        print(f"    CLI: {sweep['line']}")
        if sweep["parts"]:
            total = sweep["parts"].pop("total (profiled)")
            print(f"    where the CLI's CPU time goes (cProfile by CPU time, {total:.2f} s with profiling overhead; "
                  f"in-process simulate {robot_steps / hn_rate:.2f} s without):")
            for label, seconds in sweep["parts"].items():
                print(f"      {label:<56s} {seconds:7.2f} s  {100 * seconds / total:5.1f} %")
    if args.processes > 1:
        side = machine_rate(sc, starts, args.processes)
        rate = side["rate"]
        print(f"  hybridnav, {args.processes} processes side by side: {rate / 1e6:7.3f} M robot-steps/s by wall time "
              f"(slowest batch {side['wall']:.2f} s), {side['cpu_rate'] / 1e6:.3f} M by CPU time" + (
                  f"; target {args.processes * TARGETS[name] / 1e6:g} M robot-steps/s "
                  f"{'met' if rate >= args.processes * TARGETS[name] else 'NOT met'}" if name in TARGETS else ""))
        cpus = ", ".join(f"{cpu:.2f}" for cpu in side["cpu"])
        print(f"    CPU s per process {cpus} vs {hn_seconds:.2f} alone ({max(side['cpu']) / hn_seconds:.2f}x: above 1, "
              "the cores share execution units or caches)" + (
                  f"; the rest of the machine took {side['others']:.2f} s of the window's {side['window']:.2f} "
                  f"core-seconds, the hypervisor {side['steal']:.2f} s (steal)" if "others" in side else ""))
        if sweep is not None and sweep["local"] is not None:
            local = sweep["local"]
            print(f"  hybridnav sweep run --engine local --workers {args.processes} ({args.processes} batches of "
                  f"{args.robots} runs, start-up and the store included): {local['rate'] / 1e6:7.3f} M robot-steps/s by "
                  f"wall time ({local['wall']:.2f} s) = {local['rate'] / rate:.2f}x the {args.processes} processes side "
                  f"by side; {local['cpu_rate'] / 1e6:.3f} M by the CPU time of the CLI and its workers "
                  f"({local['cpu']:.2f} s) = {local['cpu_rate'] / hn_rate:.2f}x the in-process rate per CPU second")
            print(f"    CLI: {local['line']}")
    return sc, starts, hn_rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robots", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--config", choices=[*CONFIGURATIONS, "all"], default="all",
                        help="euler; rk4-sampled (period = dt); rk4 (continuous loop); all (default)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--no-profile", action="store_true", help="skip the profile of the last configuration")
    parser.add_argument("--baseline", help="source tree to measure side by side (its src/ on the path)")
    parser.add_argument("--no-sweep", dest="sweep", action="store_false",
                        help="skip the sweep through the CLI (euler and rk4-sampled)")
    parser.add_argument("--realistic", action="store_true",
                        help="a campaign's horizon: --steps 1000 (minutes, not seconds)")
    parser.add_argument("--rate-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--fixed-costs", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.fixed_costs:  # in a fresh process, for sweep_rate
        import json

        print(json.dumps(fixed_costs(args.config)))
        return
    if args.realistic:
        args.steps = 1000
    if not args.rate_only:
        print(f"machine: {os.cpu_count()} cores; N = {args.robots} robots (runs of one batch), {args.steps} steps of "
              f"dt = {DT}, kernel threads {args.threads}")
    if not _gtg_available():
        print("gtg_ao_fw is not available yet (hybridnav.controllers.egerstedt is missing or does not "
              "register it): nothing to measure")
        return
    from hybridnav.campaign._batch import limit_threads

    limit_threads(args.threads)
    for name in CONFIGURATIONS if args.config == "all" else [args.config]:
        sc, starts, rate = measure(name, args)
    if args.no_profile or args.rate_only:
        return
    print(f"\nper robot-step in [{name}] (CPU): {1e6 / rate:.2f} us in all; of which, timed apart through the "
          "batched kernels at the start poses:")
    for part, micro in kernel_parts(sc, starts).items():
        print(f"  {part:<22s} {micro:6.2f} us  ({100 * micro * rate / 1e6:4.1f} % of the loop if made every step)")
    parts = breakdown(sc, starts)
    total = parts["total"]
    print(f"\nwhere the time goes in [{name}] (cProfile, {total:.2f} s with profiling overhead):")
    for key, value in parts.items():
        if key.startswith("_") or key == "total":
            continue
        print(f"  {key:<22s} {value:7.2f} s  {100 * value / total:5.1f} %")
    print("\ntop functions by own time:")
    parts["_top"].print_stats(12)  # type: ignore[union-attr]


if __name__ == "__main__":
    sys.exit(main())
