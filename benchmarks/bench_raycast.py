"""Ray-casting throughput of the Khepera III IR ring (9 rays, range 0.2 m), N = 10 000 robots.

Scenes: 10 and 100 axis-aligned squares (side 0.3 m) scattered over a 4 m x 4 m area, robots
placed uniformly over the same area with random headings. Prints robot-scans per second for
the compiled kernel (``World.cast_rays``, and the full ``RangeRing.measure`` including the
body-to-world transform), the plain NumPy reference (``World.cast_rays_reference``, 10 squares
only: it broadcasts N x 9 x edges), and their ratio. Not a test; run it as a script:

    .venv/bin/python benchmarks/bench_raycast.py [--robots 10000] [--repeat 20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hybridnav.geometry import Polygon, World
from hybridnav.sensors import khepera3


def squares(count: int, rng: np.random.Generator, side: float = 0.3, area: float = 4.0) -> World:
    corners = rng.uniform(0.0, area - side, (count, 2))
    unit = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float) * side
    return World(polygons=[Polygon(c + unit) for c in corners])


def best_time(call, repeat: int) -> float:
    call()  # warm up (JIT compilation or cache load, page faults)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    ring = khepera3()
    n = args.robots
    poses = np.column_stack([rng.uniform(0, 4, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    world_rays = ring.ray_poses(poses)
    origins, angles = world_rays[..., :2], world_rays[..., 2]
    print(f"khepera3 ring: {ring.n_rays} rays, max range {ring.max_range[0]} m, N = {n} robots")
    print(f"{'scene':>12} {'what':>28} {'ms/call':>9} {'M robot-scans/s':>16}")
    kernel_rates = {}
    for count in (10, 100):
        world = squares(count, rng)
        kernel = best_time(lambda: world.cast_rays(origins, angles, ring.max_range), args.repeat)
        measure = best_time(lambda: ring.measure(poses, world), args.repeat)
        kernel_rates[count] = n / kernel
        for what, seconds in (("numba kernel (cast_rays)", kernel), ("RangeRing.measure", measure)):
            print(f"{count:>4} squares {what:>28} {seconds * 1e3:9.2f} {n / seconds / 1e6:16.3f}")
        if count == 10:
            reference = best_time(
                lambda: world.cast_rays_reference(origins, angles, ring.max_range),
                max(1, args.repeat // 10),
            )
            got = world.cast_rays(origins, angles, ring.max_range)
            want = world.cast_rays_reference(origins, angles, ring.max_range)
            agree = float(np.abs(got - want).max())
            print(f"{count:>4} squares {'NumPy reference':>28} {reference * 1e3:9.2f} {n / reference / 1e6:16.3f}")
            print(f"{'':>12} {'kernel / reference':>28} {reference / kernel:9.1f}x  (max |diff| {agree:.1e})")
    print(f"{'':>12} {'kernel 10 / 100 squares':>28} {kernel_rates[10] / kernel_rates[100]:9.2f}x")


if __name__ == "__main__":
    main()
