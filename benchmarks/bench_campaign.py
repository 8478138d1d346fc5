"""A campaign of 100 000 short runs on this machine: wall time, runs/s, and what the store costs.

The sweep: move_to_point past one obstacle, 1 s at dt = 0.02 (50 steps per run), K_v on a grid
of 5 values (5 variants) x 20 000 start poses from a box. Measured side by side in this process:

- the local engine alone (every core; results computed, pickled back and dropped);
- the same through ``run_campaign`` into a fresh SQLite store (WAL, one transaction per batch);

and the store's overhead as their wall-time difference and as the coordinator's time in writes
(target < 5 %).

    .venv/bin/python benchmarks/bench_campaign.py [--runs 100000] [--workers N] [--batch-size B]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


def sweep(runs: int) -> dict:
    k_v = [0.5, 1.0, 2.0, 4.0, 8.0]
    return {
        "version": 1, "name": "bench-campaign",
        "world": {"obstacles": [{"circle": {"center": [2.0, 0.4], "radius": 0.3}, "id": "rock"}]},
        "robots": [{"name": "r", "radius": 0.2, "limits": {"v_max": 1.0, "omega_max": 2.0}, "start": [0.0, 0.0, 0.0],
                    "controller": {"type": "move_to_point", "goal": [3.0, 0.0], "goal_radius": 0.05}}],
        "sim": {"dt": 0.02, "duration": 1.0},
        "sweep": {"seed": 1, "samples": max(1, runs // len(k_v)), "vary": [
            {"path": "robots[0].controller.gains.K_v", "values": k_v},
            {"path": "robots[0].start", "box": {"half_widths": [1.0, 1.0, 3.14]}},
        ]},
    }


def engine_only(campaign, workers: int, batch_size: int) -> tuple[float, int]:
    from hybridnav.campaign import LocalEngine, plan_batches

    start = time.perf_counter()
    runs = 0
    with LocalEngine(workers) as engine:
        for result in engine.run(campaign, plan_batches(campaign, batch_size)):
            runs += len(result.runs)
    return time.perf_counter() - start, runs


def with_store(campaign, workers: int, batch_size: int, folder: Path):
    from hybridnav.campaign import run_campaign

    store = folder / f"bench-{time.monotonic_ns()}.sqlite"
    result = run_campaign(campaign, store, engine="local", workers=workers, batch_size=batch_size, progress=False)
    size = sum(p.stat().st_size for p in folder.glob(store.name + "*"))
    return result, size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=100_000)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--batch-size", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=1, help="measure engine / engine + store this many times, "
                        "alternating")
    args = parser.parse_args()
    from hybridnav.campaign import default_batch_size, sweep_from_dict

    campaign = sweep_from_dict(sweep(args.runs))
    workers = args.workers or os.cpu_count() or 1
    batch_size = args.batch_size or default_batch_size(campaign, workers)
    steps = 50
    print(f"machine: {os.cpu_count()} cores; {campaign.total_runs} runs of {steps} steps "
          f"({campaign.n_variants} variants), {workers} workers, batches of {batch_size}")
    bare_times, stored_runs = [], []
    with tempfile.TemporaryDirectory() as tmp:
        engine_only(sweep_from_dict(sweep(2 * workers)), workers, 1)  # start the fork server, fill caches
        for _ in range(args.repeat):
            bare, runs = engine_only(campaign, workers, batch_size)
            bare_times.append(bare)
            stored_runs.append(with_store(campaign, workers, batch_size, Path(tmp)))
    bare = min(bare_times)
    stored, size = min(stored_runs, key=lambda p: p[0].seconds)
    print(f"engine only     : {bare:7.1f} s  {runs / bare:8.0f} runs/s  {runs * steps / bare / 1e6:.2f} M robot-steps/s")
    print(f"engine + store  : {stored.seconds:7.1f} s  {stored.new_runs / stored.seconds:8.0f} runs/s  "
          f"({stored.done} done, {stored.failed} failed; store {size / 1e6:.1f} MB)")
    print(f"store overhead  : wall {100 * (stored.seconds - bare) / bare:+.1f} % (difference of two runs, best of "
          f"{args.repeat}); coordinator writing {stored.write_seconds:.2f} s wall, {stored.write_cpu_seconds:.2f} s CPU "
          f"= {100 * stored.write_cpu_seconds / stored.seconds:.1f} % of the wall time (target < 5 %)")
    print(f"store write cost: {1e6 * stored.write_cpu_seconds / stored.new_runs:.1f} us CPU per run; compute "
          f"{1e6 * bare * workers / runs:.0f} us per run per worker")


if __name__ == "__main__":
    sys.exit(main())
