"""Throughput of ``path_following_dvz`` at N = 1 000 robots: this checkout against another one.

A bundled seed-003 scenario (default ``003-obstacle-on-path``: the corner situation, braking and
the implicit speed solve all occur) is run as N independent runs of one batch (starts spread
about the scenario's start), with ``record=False``. Each side runs in its own fresh process
(sources from ``src/`` of this checkout, and of ``--against``), after a short warm-up run that
compiles or loads the kernels; the figure is process CPU time (``time.process_time``) over the
measured run, so load from other processes on the machine counts less than in wall time. The two
sides alternate ``--repeats`` times; the best of each is printed, with robot-steps per second and
the ratio this / against (> 1: this checkout is faster).

    .venv/bin/python benchmarks/bench_dvz.py --against ../other-checkout [--robots 1000]
        [--duration 2.0] [--scenario 003-obstacle-on-path] [--repeats 3]

Without ``--against`` only this checkout is measured.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
import numpy as np
from hybridnav.scenario import load_scenario
from hybridnav.sim import simulate

path, robots, duration = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
sc = load_scenario(path)
start = np.asarray(sc.spec.robots[0].start, dtype=float)
rng = np.random.default_rng(0)
poses = start + np.column_stack([rng.uniform(-0.3, 0.3, robots), rng.uniform(-0.5, 0.5, robots),
                                 rng.uniform(-0.5, 0.5, robots)])
poses = poses[:, None, :]
warm = min(8, robots)
simulate(sc, runs=warm, initial_poses=poses[:warm], record=False, on_failure="mark", duration=0.05)  # kernels
began = time.process_time()
trace = simulate(sc, runs=robots, initial_poses=poses, record=False, on_failure="mark", duration=duration)
seconds = time.process_time() - began
print(json.dumps({"seconds": seconds, "steps": int(round(duration / sc.spec.sim.dt)), "robots": robots}))
"""


def measure(checkout: Path, scenario: Path, robots: int, duration: float) -> dict:
    """One fresh process running the benchmark against ``checkout``'s sources."""
    env = {**os.environ, "PYTHONPATH": str(checkout / "src")}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    done = subprocess.run([sys.executable, "-c", _CHILD, str(scenario), str(robots), str(duration)],
                          capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise SystemExit(f"benchmark run against {checkout} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, help="another checkout (its src/ is imported)")
    parser.add_argument("--robots", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds measured")
    parser.add_argument("--scenario", default="003-obstacle-on-path")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    scenario = ROOT / "scenarios" / f"{args.scenario}.yaml"
    sides = {"this": ROOT} if args.against is None else {"this": ROOT, "against": args.against.resolve()}
    best: dict[str, float] = {}
    for _ in range(args.repeats):
        for name, checkout in sides.items():
            result = measure(checkout, scenario, args.robots, args.duration)
            best[name] = min(best.get(name, float("inf")), result["seconds"])
    steps = result["steps"]
    print(f"path_following_dvz, {args.scenario}, N = {args.robots}, {steps} steps, record off "
          f"(process CPU time, best of {args.repeats})")
    for name, seconds in best.items():
        print(f"  {name:8s} {seconds:8.2f} s  {args.robots * steps / seconds / 1e3:8.1f} k robot-steps/s")
    if "against" in best:
        print(f"  ratio this / against (speed): {best['against'] / best['this']:.2f}x")


if __name__ == "__main__":
    main()
