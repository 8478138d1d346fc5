"""The NumPy reference engine of this checkout against another source tree, side by side.

Runs the same workloads through ``simulate(..., backend="numpy")`` with this checkout's ``src``
and with ``--baseline``'s (each in its own subprocess, alternately, ``--repeat`` times) and prints
robot-steps per CPU second of each (the best of the repeats; CPU time, since wall time means
little on a loaded machine) and their ratio (> 1: this checkout is faster). Each rate is
steady-state: a run of ``steps`` steps minus a run of one step (set-up and summary cancel out).

Workloads: batched ``move_to_point`` (N = 1 / 100 / 10 000, Euler and RK4, as in
``bench_sim.py``); ``gtg_ao_fw`` with a noisy 9-ray ring, 1 000 independent runs; the five-follower
convoy (``004-convoy-5``), 200 runs (1 200 robots); 1 000 robots that see each other in one run
(``bench_interacting.py``'s scene).

    .venv/bin/python benchmarks/bench_engine.py --baseline /path/to/other/checkout [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: name: (robots per run, runs, steps)
WORKLOADS = {
    "move_to_point euler N=1": (1, 1, 2000),
    "move_to_point euler N=100": (1, 100, 400),
    "move_to_point euler N=10000": (1, 10_000, 40),
    "move_to_point rk4 N=1": (1, 1, 1000),
    "move_to_point rk4 N=10000": (1, 10_000, 20),
    "gtg_ao_fw noisy ring, 1000 runs": (1, 1000, 30),
    "convoy-5, 200 runs": (6, 200, 40),
    "gtg_ao_fw, 1000 robots seeing each other": (1000, 1, 30),
}


def _scenario(name: str, steps: int):
    """The workload's scenario with ``steps`` steps."""
    sys.path.insert(0, str(HERE))
    from hybridnav import load_scenario
    from hybridnav.scenario import scenario_from_dict

    if name.startswith("move_to_point"):
        import bench_sim

        return scenario_from_dict(bench_sim.scenario(name.split()[1], steps))
    if name.startswith("gtg_ao_fw noisy"):
        return scenario_from_dict({
            "version": 1, "name": "bench-noisy-gtg",
            "world": {"obstacles": [{"polygon": {"points": [[x, y], [x + 0.3, y], [x + 0.3, y + 0.3], [x, y + 0.3]]},
                                     "id": f"square{i}"} for i, (x, y) in enumerate([(0.6, 0.1), (1.2, -0.5)])]},
            "robots": [{"name": "k3", "preset": "khepera3", "start": [0.0, 0.0, 0.0],
                        "start_box": {"x": 0.2, "y": 0.2, "theta": 0.5},
                        "sensors": [{"range_ring": {"preset": "khepera3", "noise_std": 0.003}}],
                        "controller": {"type": "gtg_ao_fw", "goal": [2.0, 0.0]}}],
            "sim": {"dt": 0.01, "duration": steps * 0.01, "integrator": "euler", "stop": "duration"},
        })
    if name.startswith("convoy"):
        scenario = load_scenario(HERE.parent / "scenarios" / "004-convoy-5.yaml")
        return scenario, steps * scenario.spec.sim.dt
    import bench_interacting

    return bench_interacting.scenario(WORKLOADS[name][0], steps)


def worker(names: list[str]) -> dict[str, float]:
    """CPU seconds per robot-step of each workload (steady state), in this process."""
    from hybridnav import simulate

    out = {}
    for name in names:
        robots, runs, steps = WORKLOADS[name]
        cpu = {}
        for n in (1, steps, 1, steps):  # the first pair warms up
            made = _scenario(name, n)
            scenario, duration = made if isinstance(made, tuple) else (made, None)
            t = time.process_time()
            simulate(scenario, runs=runs, duration=duration, record=False, on_failure="mark", backend="numpy")
            cpu[n] = time.process_time() - t
        out[name] = max(cpu[steps] - cpu[1], 1e-9) / (robots * runs * (steps - 1))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="another checkout (its src/ is imported)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", nargs="*", default=list(WORKLOADS), help="workload names")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(worker(args.only)))
        return
    trees = {"this": HERE.parent / "src", "baseline": Path(args.baseline).resolve() / "src"}
    best: dict[str, dict[str, float]] = {tree: {} for tree in trees}
    for _ in range(args.repeat):
        for tree, src in trees.items():
            env = {**os.environ, "PYTHONPATH": str(src)}
            done = subprocess.run([sys.executable, __file__, "--worker", "--baseline", args.baseline, "--only",
                                   *args.only], env=env, check=True, capture_output=True, text=True)
            for name, seconds in json.loads(done.stdout.splitlines()[-1]).items():
                best[tree][name] = min(best[tree].get(name, float("inf")), seconds)
    print(f"{'workload':44s} {'this':>12s} {'baseline':>12s}  ratio   (robot-steps per CPU second)")
    for name in args.only:
        this, base = 1 / best["this"][name], 1 / best["baseline"][name]
        print(f"{name:44s} {this:12.4g} {base:12.4g}  {this / base:5.2f}x")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
