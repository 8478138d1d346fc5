"""Simulator throughput: batched move_to_point vs a hand-written NumPy loop of the same law.

Prints robot-steps per second for N = 1, 100, 10 000 with the same integrator on both sides
(Euler vs Euler, RK4 vs RK4) and their ratio (goal >= 0.8), measured side by side in this
process; then the wall time of `hybridnav run` on a 60 s scenario at dt = 0.01, start-up
included (goal < 0.5 s).

    .venv/bin/python benchmarks/bench_sim.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from hybridnav import simulate
from hybridnav.scenario import scenario_from_dict

K_V, K_H, DT = 0.5, 4.0, 0.01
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


def best_of(fn, repeat=3):
    best = float("inf")
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"cores: {os.cpu_count()}")
    print(f"{'integrator':>10} {'N':>6} {'steps':>6} {'hybridnav':>14} {'hand loop':>14} {'ratio':>6}  max |diff|")
    for integrator in ("euler", "rk4"):
        for n, steps in ((1, 2000), (100, 1000), (10_000, 500)):
            sc = scenario_from_dict(scenario(integrator, steps))
            starts = np.column_stack([rng.uniform(-3, 0, n), rng.uniform(-3, 0, n), rng.uniform(-3, 3, n)])
            poses = starts[:, None, :]
            t_sim, trace = best_of(lambda: simulate(sc, runs=n, record=False, initial_poses=poses))
            t_hand, x_hand = best_of(lambda: hand_loop(starts, steps, integrator))
            diff = np.abs(trace.pose[:, 0, -1, :2] - x_hand[:, :2]).max()
            rs, rh = n * steps / t_sim, n * steps / t_hand
            print(f"{integrator:>10} {n:>6} {steps:>6} {rs / 1e6:>10.3f} M/s {rh / 1e6:>10.3f} M/s {rs / rh:>6.2f}  {diff:.1e}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.yaml"
        data = scenario("rk4", 6000)
        path.write_text(yaml.safe_dump(data))
        exe = Path(sys.executable).parent / "hybridnav"
        subprocess.run([str(exe), "run", str(path), "--out", str(Path(tmp) / "warm")], check=True, capture_output=True)
        times = []
        for i in range(3):
            t = time.perf_counter()
            subprocess.run([str(exe), "run", str(path), "--out", str(Path(tmp) / f"o{i}")], check=True, capture_output=True)
            times.append(time.perf_counter() - t)
        print(f"hybridnav run, 60 s at dt = 0.01 (6000 steps), start-up included: best {min(times):.3f} s "
              f"(median {sorted(times)[1]:.3f} s; goal < 0.5 s)")


if __name__ == "__main__":
    main()
