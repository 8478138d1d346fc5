"""Simulator throughput: batched move_to_point vs a hand-written NumPy loop of the same law.

Prints robot-steps per second for N = 1, 100, 10 000 with the same integrator on both sides
(Euler vs Euler, RK4 vs RK4), measured side by side in this process, for

- hybridnav's generated closed loop, compiled (`backend="compiled"`: full engine semantics —
  events, Lyapunov and MLF bookkeeping, clearance, stop rules, recording on);
- hybridnav's NumPy reference engine (`backend="numpy"`);
- a plain numba loop of the law without any bookkeeping (what compiling alone gives),

each as a ratio to the hand-written NumPy loop (targets: compiled >= 0.9x Euler / 1.0x RK4 at
N = 10 000, >= 50x at N = 1, >= 3x at N = 100); with Euler, beside them, VMAS (its DiffDrive
unicycle, float32, PyTorch on the CPU; ``benchmarks/peers/peer_vmas.py``, skipped when VMAS is not
installed) stepping the same law, its robot-steps per second and hybridnav's compiled loop as a
multiple of it (target: ahead at every N); then the wall time of `hybridnav run` on a 60 s
scenario at dt = 0.01, start-up included (goal < 0.5 s). The load average is printed: on a
loaded machine absolute rates drop, the ratios measured side by side are what to compare.

The ``compiled`` column is the best of three calls, each writing into the recording buffers the
previous call's trace (dropped) left (as the batches of a sweep do); ``fresh buffers`` is one call
into newly allocated ones (the first batch of a process). With ``--cpu`` every column is timed in
CPU seconds of the process (all threads summed) instead of wall seconds: on a machine shared with
other work, run it so (with ``NUMBA_NUM_THREADS=1`` for the one-thread ratios).

    .venv/bin/python benchmarks/bench_sim.py [--cpu] [--sizes 1 100 10000] [--no-run]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from hybridnav import simulate
from hybridnav.scenario import scenario_from_dict
from hybridnav.sim import _buffers

sys.path.insert(0, str(Path(__file__).resolve().parent / "peers"))
import peer_vmas  # noqa: E402

#: VMAS steps per measurement (it pays ~0.5 ms of Python per step: fewer than ours at N = 1)
VMAS_STEPS = 200

K_V, K_H, DT = 0.5, 4.0, 0.01
#: Batch sizes and the steps each is measured over
SIZES = {1: 2000, 100: 1000, 10_000: 500}
#: The clock of every measurement (``--cpu``: the process's CPU time)
clock = time.perf_counter
GOAL = np.array([5.0, 5.0])


def scenario(integrator: str, steps: int) -> dict:
    return {
        "version": 1, "name": "bench-move-to-point",
        "robots": [{"name": "r", "start": [0.0, 0.0, 0.0], "limits": {"v_max": 1.0, "omega_max": 2.0},
                    "controller": {"type": "move_to_point", "goal": GOAL.tolist(), "goal_radius": 1e-9,
                                   "gains": {"K_v": K_V, "K_h": K_H}}}],
        "sim": {"dt": DT, "duration": steps * DT, "integrator": integrator, "stop": "duration"},
    }


def hand_loop(starts: np.ndarray, steps: int, integrator: str) -> np.ndarray:
    """The same law, limits and integrator written directly in NumPy."""
    x = starts.copy()

    def f(x):
        dx, dy = GOAL[0] - x[:, 0], GOAL[1] - x[:, 1]
        v = np.clip(K_V * np.hypot(dx, dy), -1.0, 1.0)
        e = np.arctan2(dy, dx) - x[:, 2]
        w = np.clip(K_H * (-((-e + np.pi) % (2 * np.pi) - np.pi)), -2.0, 2.0)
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


def numba_loop():
    """The same law, limits and integrator as a plain numba loop (no events, metrics or trace)."""
    import numba

    @numba.njit(parallel=True, cache=True)
    def run(starts, steps, rk4):
        x = starts.copy()
        n = x.shape[0]
        for i in numba.prange(n):
            px, py, th = x[i, 0], x[i, 1], x[i, 2]
            for _ in range(steps):
                if rk4:
                    k = np.zeros((4, 3))
                    sx, sy, st = px, py, th
                    for s in range(4):
                        dx, dy = GOAL[0] - sx, GOAL[1] - sy
                        v = min(max(K_V * np.sqrt(dx * dx + dy * dy), -1.0), 1.0)
                        e = np.arctan2(dy, dx) - st
                        w = min(max(K_H * (-((-e + np.pi) % (2 * np.pi) - np.pi)), -2.0), 2.0)
                        k[s, 0], k[s, 1], k[s, 2] = v * np.cos(st), v * np.sin(st), w
                        h = DT / 2 if s < 2 else DT
                        if s < 3:
                            sx, sy, st = px + h * k[s, 0], py + h * k[s, 1], th + h * k[s, 2]
                    px += DT / 6 * (k[0, 0] + 2 * k[1, 0] + 2 * k[2, 0] + k[3, 0])
                    py += DT / 6 * (k[0, 1] + 2 * k[1, 1] + 2 * k[2, 1] + k[3, 1])
                    th += DT / 6 * (k[0, 2] + 2 * k[1, 2] + 2 * k[2, 2] + k[3, 2])
                else:
                    dx, dy = GOAL[0] - px, GOAL[1] - py
                    v = min(max(K_V * np.sqrt(dx * dx + dy * dy), -1.0), 1.0)
                    e = np.arctan2(dy, dx) - th
                    w = min(max(K_H * (-((-e + np.pi) % (2 * np.pi) - np.pi)), -2.0), 2.0)
                    px, py, th = px + DT * v * np.cos(th), py + DT * v * np.sin(th), th + DT * w
            x[i, 0], x[i, 1], x[i, 2] = px, py, th
        return x

    return run


def best_of(fn, repeat=3):
    """The best of ``repeat`` timed calls, and the last result. Each result is dropped before the
    next call, as a sweep drops a batch's trace once reduced: the next batch reuses its recording
    buffers (see ``fresh_buffers`` for the time in freshly allocated ones)."""
    best = float("inf")
    out = None
    for _ in range(repeat):
        out = None
        t = clock()
        out = fn()
        best = min(best, clock() - t)
    return best, out


def fresh_buffers(fn):
    """The time of one call writing into freshly allocated recording buffers (the first batch of
    a process: every page of them faults in at its first write)."""
    _buffers.clear()
    t = clock()
    fn()
    return clock() - t


def main() -> None:
    global clock
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cpu", action="store_true", help="time in CPU seconds of the process, not wall seconds")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), choices=list(SIZES), metavar="N",
                        help=f"batch sizes to measure (of {', '.join(map(str, SIZES))})")
    parser.add_argument("--no-run", action="store_true", help="skip the timing of `hybridnav run`")
    args = parser.parse_args()
    if args.cpu:
        clock = time.process_time
    rng = np.random.default_rng(0)
    print(f"cores: {os.cpu_count()}, numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}, load average "
          f"{os.getloadavg()[0]:.1f}; {'CPU' if clock is time.process_time else 'wall'} time; M robot-steps/s "
          "(x: ratio to hand NumPy)")
    vmas = peer_vmas.available()
    if not vmas:
        print("VMAS not installed (pip install torch vmas): its column is skipped")
    loop = numba_loop()
    print(f"{'integrator':>10} {'N':>6} {'steps':>6} {'hand NumPy':>12} {'compiled':>16} {'fresh buffers':>16}"
          f" {'NumPy engine':>16} {'plain numba':>16}  max |diff|" + (f" {'VMAS':>9} {'compiled/VMAS':>13}" if vmas else ""))
    for integrator in ("euler", "rk4"):
        for n, steps in ((n, SIZES[n]) for n in args.sizes):
            sc = scenario_from_dict(scenario(integrator, steps))
            starts = np.column_stack([rng.uniform(-3, 0, n), rng.uniform(-3, 0, n), rng.uniform(-3, 3, n)])
            poses = starts[:, None, :]
            simulate(sc, runs=n, initial_poses=poses, backend="compiled", duration=0.02)  # compile (cached)
            loop(starts, 2, integrator == "rk4")
            t_fresh = fresh_buffers(lambda: simulate(sc, runs=n, initial_poses=poses, backend="compiled"))
            t_comp, trace = best_of(lambda: simulate(sc, runs=n, initial_poses=poses, backend="compiled"),
                                    repeat=3 if n >= 10_000 else 10)  # short calls: more of them
            t_np, _ = best_of(lambda: simulate(sc, runs=n, initial_poses=poses, backend="numpy"),
                              repeat=1 if n >= 10_000 else 2)
            t_nb, _ = best_of(lambda: loop(starts, steps, integrator == "rk4"))
            t_hand, x_hand = best_of(lambda: hand_loop(starts, steps, integrator))
            diff = np.abs(trace.pose[:, 0, -1, :2] - x_hand[:, :2]).max()
            rh = n * steps / t_hand

            def col(t):
                r = n * steps / t
                return f"{r / 1e6:>8.3f} ({r / rh:>5.2f}x)"

            row = (f"{integrator:>10} {n:>6} {steps:>6} {rh / 1e6:>8.3f} M/s {col(t_comp)} {col(t_fresh)} {col(t_np)}"
                   f" {col(t_nb)}  {diff:.1e}")
            if vmas and integrator == "euler":
                t_vmas, _ = peer_vmas.run_vmas(starts, VMAS_STEPS, goal=(float(GOAL[0]), float(GOAL[1])), k_v=K_V,
                                               k_h=K_H, v_max=1.0, omega_max=2.0, dt=DT)
                rv = n * VMAS_STEPS / t_vmas
                row += f" {rv / 1e6:>9.4f} {n * steps / t_comp / rv:>12.1f}x"
            print(row)
    print(f"load average {os.getloadavg()[0]:.1f}")
    if args.no_run:
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.yaml"
        data = scenario("rk4", 6000)
        path.write_text(yaml.safe_dump(data))
        exe = Path(sys.executable).parent / "hybridnav"
        subprocess.run([str(exe), "run", str(path), "--out", str(Path(tmp) / "warm")], check=True, capture_output=True)
        times = []
        for i in range(3):
            t, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([str(exe), "run", str(path), "--out", str(Path(tmp) / f"o{i}")], check=True, capture_output=True)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
            times.append(cpu if clock is time.process_time else time.perf_counter() - t)
        print(f"hybridnav run, 60 s at dt = 0.01 (6000 steps), start-up included: best {min(times):.3f} s "
              f"(median {sorted(times)[1]:.3f} s {'CPU' if clock is time.process_time else 'wall'}; goal < 0.5 s wall; "
              "benchmarks/bench_startup.py compares it with IR-SIM)")


if __name__ == "__main__":
    main()
