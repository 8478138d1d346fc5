"""Obstacle geometry: shapes, a compiled world, signed distances, swept clearance, ray casting.

Everything works on batches (``(N, 2)`` points, ``(N, K)`` rays) in float64. The world queries run
numba kernels with a broad-phase cull; each has a plain NumPy ``*_reference`` twin used by the
tests. Robots that see each other are indexed by a uniform grid (:class:`DiscGrid`), whose
queries equal the dense NumPy ``pairwise_*`` functions and dense disc arrays.
"""

from hybridnav.geometry._neighbours import DiscGrid, RobotDiscs, nearest_disc_one
from hybridnav.geometry._pairwise import pairwise_disc_clearance, swept_pairwise_disc_clearance
from hybridnav.geometry._shapes import Circle, Polygon, Segment, Shape, polygon_problem
from hybridnav.geometry._world import BOUNDS_ID, World

__all__ = [
    "BOUNDS_ID",
    "Circle",
    "DiscGrid",
    "Polygon",
    "RobotDiscs",
    "Segment",
    "Shape",
    "World",
    "nearest_disc_one",
    "pairwise_disc_clearance",
    "polygon_problem",
    "swept_pairwise_disc_clearance",
    "body_ray_poses_kernel",
    "cast_body_rays_among_one",
    "cast_body_rays_one",
    "reach_margin",
    "signed_distance_one",
    "swept_clearance_one",
    "GRID_FROM_OBSTACLES",
    "ObstacleGrid",
    "cast_body_rays_gridded_one",
    "ring_reach",
]

#: The one-robot numba kernels the generated closed loops and the ray sensors call. Read from
#: their module at each access: a kernel is replaced there by its compiled dispatcher once bound.
_KERNELS = ("body_ray_poses_kernel", "cast_body_rays_among_one", "cast_body_rays_one", "signed_distance_one",
            "swept_clearance_one")


def __getattr__(name: str):
    if name == "reach_margin":  # an inlined formula of the closed loops' ring (see _primitives)
        from hybridnav.geometry import _primitives

        return _primitives.reach_margin
    if name in _KERNELS:
        from hybridnav.geometry import _kernels

        return getattr(_kernels, name)
    if name in ("GRID_FROM_OBSTACLES", "ObstacleGrid", "cast_body_rays_gridded_one", "ring_reach"):  # the obstacle grid
        from hybridnav.geometry import _obstacle_grid

        return getattr(_obstacle_grid, name)
    raise AttributeError(f"module 'hybridnav.geometry' has no attribute {name!r}")
