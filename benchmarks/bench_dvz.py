"""Throughput of ``path_following_dvz``: this checkout against another one, batches and single runs.

For each bundled seed-003 scenario measured (default ``003-obstacle-on-path``: the corner
situation, braking and the implicit speed solve all occur; and ``003-dynamic-robot``: the
backstepping force law), two figures:

- **batch**: N independent runs of one batch (starts spread about the scenario's start),
  ``record=False``, ``--duration`` simulated seconds;
- **single**: one run of the scenario as ``hybridnav run`` simulates it (recording on, its whole
  duration, or ``--single-duration``).

Each figure is taken in its own fresh process (sources from ``src/`` of this checkout, and of
``--against``), after a short warm-up run that compiles or loads the kernels; it is the process
CPU time (``time.process_time``) of the measured call, so load from other processes on the
machine counts less than in wall time (a parallel batch counts the CPU time of all its threads).
The two sides alternate ``--repeats`` times; the best of each is printed, with robot-steps per
second and the ratio this / against (> 1: this checkout is faster).

    .venv/bin/python benchmarks/bench_dvz.py --against ../other-checkout [--robots 1000]
        [--duration 2.0] [--single-duration 40] [--scenario 003-obstacle-on-path ...] [--repeats 3]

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
SCENARIOS = ("003-obstacle-on-path", "003-dynamic-robot")

_CHILD = r"""
import json, sys, time
import numpy as np
from hybridnav.scenario import load_scenario
from hybridnav.sim import simulate

path, kind, robots, duration = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
sc = load_scenario(path)
if kind == "single":
    duration = duration if duration > 0 else float(sc.spec.sim.duration)
    simulate(sc, duration=0.05)  # imports, kernels
    began = time.process_time()
    simulate(sc, duration=duration)
    robots = 1
else:
    start = np.asarray(sc.spec.robots[0].start, dtype=float)
    rng = np.random.default_rng(0)
    poses = start + np.column_stack([rng.uniform(-0.3, 0.3, robots), rng.uniform(-0.5, 0.5, robots),
                                     rng.uniform(-0.5, 0.5, robots)])
    poses = poses[:, None, :]
    # the kernels the measured batch runs, compiled or loaded (a checkout without a compiled loop
    # for the controller runs its reference engine either way)
    simulate(sc, runs=8, initial_poses=poses[:8], record=False, on_failure="mark", duration=0.05, backend="compiled")
    began = time.process_time()
    simulate(sc, runs=robots, initial_poses=poses, record=False, on_failure="mark", duration=duration)
seconds = time.process_time() - began
print(json.dumps({"seconds": seconds, "steps": int(round(duration / sc.spec.sim.dt)), "robots": robots}))
"""


def measure(checkout: Path, scenario: Path, kind: str, robots: int, duration: float) -> dict:
    """One fresh process running one measurement against ``checkout``'s sources."""
    env = {**os.environ, "PYTHONPATH": str(checkout / "src")}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    done = subprocess.run([sys.executable, "-c", _CHILD, str(scenario), kind, str(robots), str(duration)],
                          capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise SystemExit(f"benchmark run against {checkout} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, help="another checkout (its src/ is imported)")
    parser.add_argument("--robots", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds of a batch")
    parser.add_argument("--single-duration", type=float, default=0.0,
                        help="simulated seconds of a single run (default: the scenario's duration)")
    parser.add_argument("--scenario", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--kind", nargs="+", choices=("batch", "single"), default=["batch", "single"])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    sides = {"this": ROOT} if args.against is None else {"this": ROOT, "against": args.against.resolve()}
    print(f"path_following_dvz: process CPU time, best of {args.repeats}, sides alternating")
    for name in args.scenario:
        scenario = ROOT / "scenarios" / f"{name}.yaml"
        for kind in args.kind:
            robots, duration = (args.robots, args.duration) if kind == "batch" else (1, args.single_duration)
            best: dict[str, float] = {}
            for _ in range(args.repeats):
                for side, checkout in sides.items():
                    result = measure(checkout, scenario, kind, robots, duration)
                    best[side] = min(best.get(side, float("inf")), result["seconds"])
            steps = result["steps"]
            label = f"N = {robots}, record off" if kind == "batch" else "single run, recording on"
            print(f"{name}, {kind} ({label}), {steps} steps")
            for side, seconds in best.items():
                print(f"  {side:8s} {seconds:8.2f} s  {robots * steps / seconds / 1e3:8.1f} k robot-steps/s")
            if "against" in best:
                print(f"  ratio this / against (speed): {best['against'] / best['this']:.2f}x")


if __name__ == "__main__":
    main()
