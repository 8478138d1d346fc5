"""``hybridnav warm-up``: compile (or load from the cache) every numba kernel ahead of time.

Kernels are compiled per argument type, so they are warmed through the paths that use them, with
tiny inputs of the very types those paths pass: a few steps of every bundled scenario (alone, and
a batch of two runs through the closed loop generated for its controller, where it applies), the world
and neighbour-grid queries, and a short reachability analysis. Afterwards every kernel that is not
only inlined into others has at least one compiled signature; :func:`warm_up` reports any that has
none (a kernel no bundled path reaches).

The bundled scenarios (their generated closed loops take most of the time) and the reachability
analysis are first shared out over worker processes, one per CPU (at most 4), which compile into
the shared cache; this process then goes through all of it again, loading from the cache.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from importlib import resources
from typing import Any

import numpy as np

__all__ = ["warm_up"]

#: Modules that define kernels (imported first, so that every kernel is known).
KERNEL_MODULES = (
    "hybridnav.geometry",
    "hybridnav.sensors",
    "hybridnav.controllers",
    "hybridnav.controllers.dvz",
    "hybridnav.verify._kernels",
    "hybridnav.verify._tape_kernels",
    "hybridnav.verify._tm_kernels",
)


def _geometry() -> None:
    from hybridnav.geometry import Circle, DiscGrid, Polygon, Segment, World
    from hybridnav.sensors import khepera3

    world = World.from_shapes(
        [Circle([1.0, 0.0], 0.2), Polygon([[0, 1], [1, 1], [0.5, 1.5]]), Segment([-1, 0], [-1, 1])],
        bounds=((-2, -2), (2, 2)),
    )
    points = np.array([[0.0, 0.0], [0.5, 0.5]])
    world.signed_distance(points)
    world.disc_clearance(points, 0.1)
    world.swept_disc_clearance(points, points + 0.1, 0.1)
    world.cast_rays(points, np.zeros((2, 3)), 1.0)
    world.cast_rays(points, np.zeros((2, 3)), 1.0, np.zeros((2, 1, 3)))
    ring = khepera3()
    poses = np.zeros((2, 3))
    poses[1, 0] = 0.3
    grid = DiscGrid(poses[None, :, :2], 0.05)
    grid.nearest()
    grid.nearest(poses[None, :, :2] + 0.01)
    ring.measure(poses, world)
    ring.measure(poses, world, discs=grid.seen_by([0, 0], [0, 1]))
    ring.ray_poses(poses)
    from hybridnav.geometry import (  # the one-robot casts of the generated closed loops
        cast_body_rays_among_one,
        cast_body_rays_one,
    )

    rays = np.ascontiguousarray(ring.rays)
    cast = (0.0, 0.0, 0.0, rays, np.column_stack([np.cos(rays[:, 2]), np.sin(rays[:, 2])]), np.asarray(ring.max_range),
            0.0, world.circles, world.edges, world.n_shape_edges, world.loop_start, world.loop_stop, world.loop_closed,
            world.loop_bound, world.bounds, world.has_bounds, np.zeros((5, ring.n_rays)),
            np.zeros(world.circles.shape[0], np.int64), np.zeros(world.loop_start.shape[0], np.int64),
            np.zeros((1, ring.n_rays)))
    cast_body_rays_one(*cast)
    # robots that see each other (no bundled scenario has one): two bodies of one run in one cell
    among = (*cast, 0, 0, np.ascontiguousarray(poses[:, :2]), np.full(2, 0.05), np.array([0.0, 0.0, 1.0, 0.05]),
             np.array([2, 1, 1], np.int64), np.array([0, 2], np.int64), np.arange(2, dtype=np.int64), np.zeros((3, 2)))
    cast_body_rays_among_one(*among)


def _bundled_names() -> list[str]:
    return sorted(p.name for p in resources.files("hybridnav.data").joinpath("scenarios").iterdir()
                  if p.name.endswith(".yaml"))


def _scenarios(echo: Callable[[str], None] | None, names: list[str] | None = None) -> list[str]:
    """Warm the kernels of the bundled scenarios ``names`` (default: all); return those whose
    batch compiled (or loaded) a generated closed loop not met before."""
    from hybridnav.scenario import load_scenario
    from hybridnav.sim import compiled_loop_count, simulate

    folder = resources.files("hybridnav.data").joinpath("scenarios")
    generated = []
    for path in (folder.joinpath(name) for name in (_bundled_names() if names is None else names)):
        with resources.as_file(path) as file:
            scenario = load_scenario(file)
        simulate(scenario, duration=3 * scenario.spec.sim.dt, on_failure="mark")
        # a batch of its runs: the closed loop generated for the scenario's controller, compiled
        # (where the scenario can take it; otherwise the reference engine, already warm)
        before = compiled_loop_count()
        simulate(scenario, runs=2, duration=3 * scenario.spec.sim.dt, on_failure="mark", backend="compiled")
        new_loop = compiled_loop_count() > before
        if new_loop:
            generated.append(path.name)
        if echo is not None:
            echo(f"  {path.name}{' (and its generated closed loop)' if new_loop else ''}")
    return generated


#: The work unit of :func:`_verify` among the scenario files the workers share out.
REACHABILITY = "reachability"


def _warm(units: list[str]) -> None:
    """A worker's share: bundled scenario files and :data:`REACHABILITY`."""
    for unit in units:
        if unit == REACHABILITY:
            _verify()
        else:
            _scenarios(None, [unit])


def _start_workers(jobs: int) -> list[Any]:
    """Start compiling the bundled scenarios' and the reachability kernels, shared out over
    ``jobs`` worker processes that write what they compile to the cache; return the processes
    (none for ``jobs < 2``)."""
    if jobs < 2:
        return []
    import subprocess
    import sys

    units = [REACHABILITY, *_bundled_names()]
    return [subprocess.Popen([sys.executable, "-c", "import sys; from hybridnav._warmup import _warm; _warm(sys.argv[1:])",
                              *units[worker::jobs]], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for worker in range(jobs)]


def _verify() -> None:
    import yaml

    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario

    # seed 000's interval kernels; follow_circle's Taylor-model sets (the products' kernel)
    for name in ("000-reactive-limit-cycle", "002-follow-circle"):
        data = yaml.safe_load(resources.files("hybridnav.data").joinpath(f"scenarios/{name}.yaml").read_text())
        data["verify"] = {**data.get("verify", {}), "horizon": 0.05}
        verify_scenario(scenario_from_dict(data), n_split=1)
    from hybridnav.verify import Jet

    for batch in (1, 2000):  # the serial and the parallel twin of each Taylor-jet kernel
        lo = np.full((3, batch, 3), 0.5)
        a, b = Jet(lo, lo + 0.1), Jet(lo + 1.0, lo + 1.2)
        a * b, a**2, a / b, a.exp(), a.sincos(), b.sqrt(), a.tanh()  # noqa: B018 - run for effect


def warm_up(echo: Callable[[str], None] = print, jobs: int | None = None) -> dict[str, Any]:
    """Compile every kernel (see the module docstring), the bundled scenarios' shared out over
    ``jobs`` processes (default: the CPUs this process may use, at most 4).

    Returns
    -------
    dict
        ``seconds``; ``kernels`` (how many are defined, not counting helpers only called by other
        kernels, which compile with them), ``compiled`` (how many have a compiled signature) and
        ``missing`` (names of the others); ``closed_loops`` (the bundled scenarios whose batch
        compiled a generated closed loop of its own).
    """
    import importlib

    from hybridnav import _numba

    start = time.perf_counter()
    if jobs is None:
        jobs = min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 4)
    workers = _start_workers(jobs)
    for module in KERNEL_MODULES:
        importlib.import_module(module)
    echo("geometry and sensors")
    _geometry()
    for worker in workers:  # a failed worker leaves its share to the passes below, which compile it
        worker.wait()
    echo("bundled scenarios (3 steps each)")
    generated = _scenarios(echo)
    echo("reachability kernels")
    _verify()
    kernels = _numba.kernels()
    called_by_kernels = {name for k in kernels for name in k.py_func.__code__.co_names}
    standalone = [k for k in kernels if k.options.get("inline") != "always" and not k.options.get("intrinsic")
                  and k.__name__ not in called_by_kernels]
    missing = [f"{k.__module__}.{k.__qualname__}" for k in standalone
               if k.dispatcher is None or not k.dispatcher.signatures]
    return {"seconds": time.perf_counter() - start, "kernels": len(standalone),
            "compiled": len(standalone) - len(missing), "missing": missing, "closed_loops": generated}
