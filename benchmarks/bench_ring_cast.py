"""Where a one-robot ring cast's time goes, as the generated closed loop of ``gtg_ao_fw`` makes it.

The scene of ``bench_gtg_throughput.py`` (10 squares, Khepera III 9-ray IR ring, N start poses
spread over the free arena, most of them near an obstacle). Printed, in CPU nanoseconds per
robot (``time.process_time``, so that a loaded machine does not skew it; serial, 1 thread):

- ``cast_body_rays_one`` called robot by robot from a compiled loop, as the generated loop calls it;
- the same work built up in stages, compiled side by side in this process: the world-frame rays
  and their bounding circle; + the broad phase over the obstacles' bounding circles; + each ray's
  cull against the near ones; + the ray-edge tests of the obstacles a ray may meet; and what
  the full cast spends beyond them.

    .venv/bin/python benchmarks/bench_ring_cast.py [--robots 10000] [--repeat 20]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))


def staged_cast(hit):
    """A compiled loop over robots doing the cast's work up to ``level`` (see the module docstring)."""
    import numba

    from hybridnav.geometry._kernels import _body_rays_at
    from hybridnav.geometry._primitives import CULL_MARGIN

    @numba.njit(error_model="numpy")
    def run(poses, rays, directions, max_range, edges, loop_start, loop_stop, loop_bound, level, out):
        k_rays = rays.shape[0]
        scratch = np.empty((5, k_rays))
        near = np.empty(loop_start.shape[0], np.int64)
        total = 0.0
        for i in range(poses.shape[0]):
            centre_x, centre_y, reach = _body_rays_at(poses[i, 0], poses[i, 1], poses[i, 2], rays, directions,
                                                      max_range, scratch)
            total += reach
            if level < 1:
                continue
            n_near = 0
            for j in range(loop_start.shape[0]):
                dx = loop_bound[j, 0] - centre_x
                dy = loop_bound[j, 1] - centre_y
                limit = reach + loop_bound[j, 2]
                if dx * dx + dy * dy <= limit * limit:
                    near[n_near] = j
                    n_near += 1
            total += n_near
            if level < 2:
                continue
            for k in range(k_rays):
                x, y, u, v = scratch[0, k], scratch[1, k], scratch[2, k], scratch[3, k]
                best = max_range[k]
                for q in range(n_near):
                    j = near[q]
                    cx = loop_bound[j, 0] - x
                    cy = loop_bound[j, 1] - y
                    along = min(max(cx * u + cy * v, 0.0), best)
                    gap_x = cx - along * u
                    gap_y = cy - along * v
                    limit = loop_bound[j, 2] + CULL_MARGIN
                    if gap_x * gap_x + gap_y * gap_y > limit * limit:
                        continue
                    if level < 3:
                        total += 1.0
                        continue
                    for e in range(loop_start[j], loop_stop[j]):
                        best = min(best, hit(x, y, u, v, edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]))
                out[i, k] = best
        out[0, 0] += 0.0 * total

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robots", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    import numba

    import bench_gtg_throughput as scene
    from hybridnav import geometry
    from hybridnav._numba import Kernel, compiled
    from hybridnav.geometry import _primitives
    from hybridnav.scenario import build_groups, build_world

    sc = scene.scenario("euler", 10)
    world = build_world(sc.spec.world)
    poses = np.ascontiguousarray(scene.free_starts(sc, args.robots, np.random.default_rng(0))[:, 0])
    ring = next(iter(build_groups(sc, world)[0].sensors.values()))
    rays = np.ascontiguousarray(ring.rays, dtype=float)
    directions = np.ascontiguousarray(np.column_stack([np.cos(rays[:, 2]), np.sin(rays[:, 2])]))
    max_range = np.ascontiguousarray(ring.max_range, dtype=float)
    w = (world.circles, world.circle_owner, *world._loop_arrays())
    cast = geometry.cast_body_rays_one
    cast = compiled(cast) if isinstance(cast, Kernel) else cast

    @numba.njit(error_model="numpy")
    def robot_by_robot(poses, rays, directions, max_range, min_range, circles, edges, n_shape_edges, loop_start,
                       loop_stop, loop_closed, loop_bound, bounds, has_bounds, out):
        k_rays = rays.shape[0]
        scratch = np.empty((5, k_rays))
        near_circles = np.empty(circles.shape[0], np.int64)
        near_loops = np.empty(loop_start.shape[0], np.int64)
        one = np.empty((1, k_rays))
        for i in range(poses.shape[0]):
            cast(poses[i, 0], poses[i, 1], poses[i, 2], rays, directions, max_range, min_range, circles, edges,
                 n_shape_edges, loop_start, loop_stop, loop_closed, loop_bound, bounds, has_bounds, scratch,
                 near_circles, near_loops, one)
            for k in range(k_rays):
                out[i, k] = one[0, k]

    def ns_per_robot(fn, *fargs):
        fn(*fargs)  # compile and warm up
        cpu = time.process_time()
        for _ in range(args.repeat):
            fn(*fargs)
        return 1e9 * (time.process_time() - cpu) / (args.repeat * len(poses))

    out = np.empty((len(poses), len(rays)))
    full = ns_per_robot(robot_by_robot, poses, rays, directions, max_range, float(ring.min_range), w[0], w[2],
                        int(world.n_shape_edges), w[4], w[5], w[6], w[7], w[8], w[9], out)
    print(f"N = {len(poses)} robots, {len(rays)} rays, {w[4].shape[0]} edge loops; CPU ns per robot (serial):")
    print(f"  cast_body_rays_one, robot by robot   {full:6.0f}")
    ray_edge_hit = _primitives.ray_edge_hit
    ray_edge_hit = compiled(ray_edge_hit) if isinstance(ray_edge_hit, Kernel) else ray_edge_hit
    current = staged_cast(ray_edge_hit)
    staged = (w[2], w[4], w[5], w[7])
    previous, levels = 0.0, []
    for level, name in enumerate(("world-frame rays, bounding circle", "+ broad phase", "+ per-ray culls",
                                  "+ ray-edge tests")):
        levels.append(ns_per_robot(current, poses, rays, directions, max_range, *staged, level, out))
        print(f"  {name:<36s} {levels[-1]:6.0f}  (+{levels[-1] - previous:.0f})")
        previous = levels[-1]
    print(f"  the rest of the cast (empty circle/disc/wall loops, parity, clip, the call) {full - levels[-1]:.0f}")

if __name__ == "__main__":
    main()
