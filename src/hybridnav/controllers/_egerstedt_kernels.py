"""Compiled sensor summary of ``gtg_ao_fw`` (numba): the hot path of a batch of robots.

One pass per robot over its K readings gives what every mode and guard of the automaton reads
(smallest reading, nearest sensed point, the AO pushes, ``u_GTG``, ``u_AO``, the clear-shot
cosine) and the world-frame reading points. The plain NumPy reference is
:meth:`hybridnav.controllers.egerstedt.GtgAoFw.sensor_summary_reference`; the tests compare them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_TINY = 1e-12


@njit(cache=True, error_model="numpy")
def sensor_summary_kernel(theta, origins, ranges, p, ray_cos, ray_sin, max_range, ao_numerator, ao_weights,
                          goal, v0, a, c_ao, eps_ao):  # pragma: no cover - compiled
    """Sensor summary of ``n`` robots with ``K`` rays.

    ``theta (n,)`` headings, ``origins (n, K, 3)`` world-frame ray poses (x, y used),
    ``ranges (n, K)``, ``p (n, 2)`` regulated points, ``ray_cos, ray_sin, max_range, ao_numerator,
    ao_weights (K,)``, ``goal (2,)``; scalars ``v0, a, c_ao, eps_ao``.

    Returns ``delta (n,), any_sensed (n,), nearest (n,), total (n, 2), d_min (n,),
    goal_distance (n,), u_gtg (n, 2), u_ao (n, 2), shot (n,), points (n, K, 2), sensed (n, K)``.
    """
    n, k_rays = ranges.shape
    delta = np.empty(n)
    any_sensed = np.zeros(n, np.bool_)
    nearest = np.full(n, np.inf)
    total = np.zeros((n, 2))
    d_min = np.full(n, np.inf)
    goal_distance = np.empty(n)
    u_gtg = np.empty((n, 2))
    u_ao = np.zeros((n, 2))
    shot = np.zeros(n)
    points = np.empty((n, k_rays, 2))
    sensed = np.empty((n, k_rays), np.bool_)
    for i in range(n):
        ex_goal = goal[0] - p[i, 0]
        ey_goal = goal[1] - p[i, 1]
        r_goal = math.sqrt(ex_goal * ex_goal + ey_goal * ey_goal)
        gain = v0 * -math.expm1(-a * r_goal * r_goal) / max(r_goal, _TINY)
        u_gtg[i, 0] = ex_goal * gain
        u_gtg[i, 1] = ey_goal * gain
        goal_distance[i] = r_goal
        c = math.cos(theta[i])
        s = math.sin(theta[i])
        smallest = np.inf
        near = np.inf
        pushing = np.inf
        tx = 0.0
        ty = 0.0
        for k in range(k_rays):
            r = ranges[i, k]
            dx = c * ray_cos[k] - s * ray_sin[k]
            dy = s * ray_cos[k] + c * ray_sin[k]
            points[i, k, 0] = origins[i, k, 0] + r * dx
            points[i, k, 1] = origins[i, k, 1] + r * dy
            smallest = min(smallest, r)
            hit = r < max_range[k]
            sensed[i, k] = hit
            if not hit:
                continue
            ex = (p[i, 0] - origins[i, k, 0]) - r * dx
            ey = (p[i, 1] - origins[i, k, 1]) - r * dy
            d2 = ex * ex + ey * ey
            d = math.sqrt(d2)
            near = min(near, d)
            if ao_weights[k] > 0:
                pushing = min(pushing, d)
            coef = ao_numerator[k] / (max(d, _TINY) * (d2 + eps_ao))
            tx += coef * ex
            ty += coef * ey
        delta[i] = smallest
        if near < np.inf:
            any_sensed[i] = True
            nearest[i] = near
            total[i, 0] = tx
            total[i, 1] = ty
            d_min[i] = pushing
            if pushing < np.inf:
                size = c_ao / (pushing * pushing + eps_ao) / max(math.sqrt(tx * tx + ty * ty), _TINY)
                u_ao[i, 0] = tx * size
                u_ao[i, 1] = ty * size
                norms = math.sqrt(u_ao[i, 0] ** 2 + u_ao[i, 1] ** 2) * math.sqrt(u_gtg[i, 0] ** 2 + u_gtg[i, 1] ** 2)
                shot[i] = (u_ao[i, 0] * u_gtg[i, 0] + u_ao[i, 1] * u_gtg[i, 1]) / max(norms, _TINY)
    return delta, any_sensed, nearest, total, d_min, goal_distance, u_gtg, u_ao, shot, points, sensed
