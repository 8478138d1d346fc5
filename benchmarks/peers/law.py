"""The move-to-point law and set-up shared by every peer script (no hybridnav import: the peers
run in their own virtual environment).

Corke's move-to-point (seed 002): ``v = K_v * d``, ``omega = K_h * wrap(atan2(dy, dx) - theta)``,
then ``|v| <= V_MAX``, ``|omega| <= OMEGA_MAX``; a unicycle integrated with Euler steps of ``DT``.
"""

from __future__ import annotations

import math

K_V, K_H = 8.0, 4.0          # the gains of scenario 002-move-to-point
V_MAX, OMEGA_MAX = 1.0, 2.0
DT, STEPS = 0.01, 600         # 6 s: still converging (later the goal distance is < 1e-9 m
#                               and the heading of atan2 at the goal is chaotic under Euler steps)
START = (5.0, 9.0, math.pi)
GOAL = (5.0, 5.0)


def wrap(a: float) -> float:
    """An angle in (-pi, pi], as hybridnav's ``wrap_angle``."""
    return -((-a + math.pi) % (2 * math.pi) - math.pi)


def law(x: float, y: float, theta: float) -> tuple[float, float]:
    """Commanded ``(v, omega)`` (before the limits)."""
    dx, dy = GOAL[0] - x, GOAL[1] - y
    return K_V * math.hypot(dx, dy), K_H * wrap(math.atan2(dy, dx) - theta)


def clip(v: float, w: float) -> tuple[float, float]:
    return max(-V_MAX, min(V_MAX, v)), max(-OMEGA_MAX, min(OMEGA_MAX, w))
