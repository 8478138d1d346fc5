"""The least a run of a one-robot move-to-point scenario can cost in Python: NumPy and PyYAML
imported, the scenario file read, the law integrated as a scalar loop (Euler or RK4, limits
applied, stopped within the goal radius), the trace written as CSV by NumPy. No validation, events or summary.

    python baseline_run.py SCENARIO.yaml OUT.csv
"""

from __future__ import annotations

import math
import sys

import numpy as np
import yaml


def main() -> None:
    source, out = sys.argv[1], sys.argv[2]
    with open(source) as fh:
        data = yaml.safe_load(fh)
    robot = data["robots"][0]
    ctrl = robot["controller"]
    gx, gy = (float(v) for v in ctrl["goal"])
    k_v, k_h = float(ctrl["gains"]["K_v"]), float(ctrl["gains"]["K_h"])
    v_max, w_max = float(robot["limits"]["v_max"]), float(robot["limits"]["omega_max"])
    dt = float(data["sim"]["dt"])
    steps = round(float(data["sim"]["duration"]) / dt)
    rk4 = data["sim"].get("integrator", "rk4") == "rk4"
    goal_radius = float(ctrl.get("goal_radius", 0.05))

    def f(x: float, y: float, th: float) -> tuple[float, float, float, float, float]:
        dx, dy = gx - x, gy - y
        v = min(max(k_v * math.sqrt(dx * dx + dy * dy), -v_max), v_max)
        e = math.atan2(dy, dx) - th
        w = min(max(k_h * -((-e + math.pi) % (2 * math.pi) - math.pi), -w_max), w_max)
        return v * math.cos(th), v * math.sin(th), w, v, w

    rows = np.empty((steps + 1, 6))
    x, y, th = (float(v) for v in robot["start"])
    at_goal = False
    for k in range(steps):
        at_goal = at_goal or math.hypot(gx - x, gy - y) <= goal_radius
        if at_goal:  # stopped, as the at_goal mode
            rows[k] = (k * dt, x, y, th, 0.0, 0.0)
            continue
        a = f(x, y, th)
        rows[k] = (k * dt, x, y, th, a[3], a[4])
        if rk4:
            b = f(x + dt / 2 * a[0], y + dt / 2 * a[1], th + dt / 2 * a[2])
            c = f(x + dt / 2 * b[0], y + dt / 2 * b[1], th + dt / 2 * b[2])
            d = f(x + dt * c[0], y + dt * c[1], th + dt * c[2])
            x += dt / 6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
            y += dt / 6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
            th += dt / 6 * (a[2] + 2 * b[2] + 2 * c[2] + d[2])
        else:
            x, y, th = x + dt * a[0], y + dt * a[1], th + dt * a[2]
    rows[steps] = (steps * dt, x, y, th, rows[steps - 1, 4], rows[steps - 1, 5])
    np.savetxt(out, rows, delimiter=",", header="t,x,y,theta,v,omega", comments="", fmt="%.10g")


if __name__ == "__main__":
    main()
