"""Ray-casting throughput of the Khepera III IR ring (9 rays, range 0.2 m), N = 10 000 robots.

Scenes: axis-aligned squares (side 0.3 m) scattered uniformly over a square area, robots placed
uniformly over the same area with random headings: 10 squares on 4 m x 4 m, 100 squares on the
same area (ten times as many obstacles near each robot), and 100 squares on 12.6 m x 12.6 m (the
same density as the first: the broad phase should keep the cost flat). Prints robot-scans per
second for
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


def squares(count: int, area: float, rng: np.random.Generator, side: float = 0.3) -> World:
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
    print(f"khepera3 ring: {ring.n_rays} rays, max range {ring.max_range[0]} m, N = {n} robots")
    print(f"{'scene':>24} {'what':>26} {'ms/call':>9} {'M robot-scans/s':>16}")
    for count, area in ((10, 4.0), (100, 4.0), (100, 4.0 * np.sqrt(10.0))):
        world = squares(count, area, rng)
        poses = np.column_stack([rng.uniform(0, area, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
        world_rays = ring.ray_poses(poses)
        origins, angles = world_rays[..., :2], world_rays[..., 2]
        scene = f"{count} squares, {area:.1f} m"
        kernel = best_time(lambda: world.cast_rays(origins, angles, ring.max_range), args.repeat)
        measure = best_time(lambda: ring.measure(poses, world), args.repeat)
        for what, seconds in (("numba cast_rays(angles)", kernel), ("RangeRing.measure (fused)", measure)):
            print(f"{scene:>24} {what:>26} {seconds * 1e3:9.2f} {n / seconds / 1e6:16.3f}")
        if count == 10:
            reference = best_time(
                lambda: world.cast_rays_reference(origins, angles, ring.max_range),
                max(1, args.repeat // 10),
            )
            got = world.cast_rays(origins, angles, ring.max_range)
            want = world.cast_rays_reference(origins, angles, ring.max_range)
            agree = float(np.abs(got - want).max())
            print(f"{scene:>24} {'NumPy reference':>26} {reference * 1e3:9.2f} {n / reference / 1e6:16.3f}")
            print(
                f"{'':>24} {'ratio measure / reference':>26} {reference / measure:9.1f}x"
                f"  (kernel vs reference max |diff| {agree:.1e})"
            )


if __name__ == "__main__":
    main()
