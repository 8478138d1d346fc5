"""Conformance checks for robot models, controllers and bundled scenarios.

Public so users can check their own models: each ``check_*`` raises ``AssertionError`` with a
message naming what failed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["check_robot", "check_scenario"]


def check_robot(model: Any, *, n: int = 7, seed: int = 0) -> None:
    """Shapes, finiteness and batch == loop of a :class:`hybridnav.robots.RobotModel`."""
    rng = np.random.default_rng(seed)
    poses = rng.uniform(-2, 2, size=(n, 3))
    x = model.initial_state(poses)
    if x.shape != (n, model.nx):
        raise AssertionError(f"initial_state shape {x.shape} != {(n, model.nx)}")
    if model.input_kind == "force":
        x[:, 3:] = rng.uniform(-0.5, 0.5, size=(n, model.nx - 3))
    u_cmd = rng.uniform(-1, 1, size=(n, 2))
    u_prev = model.initial_input(n)
    u = model.apply_limits(u_cmd, u_prev, 0.01)
    xdot = model.f(x, u)
    if xdot.shape != x.shape:
        raise AssertionError(f"f shape {xdot.shape} != {x.shape}")
    if not np.isfinite(xdot).all():
        raise AssertionError("f returned non-finite values")
    speeds = model.speeds(x, u)
    if speeds.shape != (n, 2):
        raise AssertionError(f"speeds shape {speeds.shape} != {(n, 2)}")
    for i in range(n):
        ui = model.apply_limits(u_cmd[i:i + 1], u_prev[i:i + 1], 0.01)
        np.testing.assert_allclose(ui, u[i:i + 1], rtol=0, atol=1e-12, err_msg="apply_limits: batch != loop")
        np.testing.assert_allclose(model.f(x[i:i + 1], ui), xdot[i:i + 1], rtol=0, atol=1e-12,
                                   err_msg="f: batch != loop")


def check_scenario(scenario: Any, *, runs: int = 3, duration: float | None = None, seed: int = 1) -> None:
    """Simulate a scenario and check what every architecture must satisfy.

    - shapes of the trace, finite poses;
    - seeded determinism (two identical calls agree exactly);
    - a batch of ``runs`` equals ``runs`` separate single runs with the same run ids;
    - the switch count of each robot equals its events, and every event names a known mode.
    """
    from hybridnav.sim import simulate

    a = simulate(scenario, runs=runs, seed=seed, duration=duration)
    b = simulate(scenario, runs=runs, seed=seed, duration=duration)
    M = len(scenario.robot_names)
    if a.pose.shape[:2] != (runs, M) or a.pose.shape[-1] != 3:
        raise AssertionError(f"pose shape {a.pose.shape} does not start with {(runs, M)}")
    for r in range(runs):
        n = int(a.n_recorded[r])
        if not np.isfinite(a.pose[r, :, :n]).all():
            raise AssertionError(f"run {r}: non-finite poses")
    np.testing.assert_array_equal(a.pose, b.pose, err_msg="same seed, different results")
    for r in range(runs):
        single = simulate(scenario, runs=1, seed=seed, duration=duration, run_ids=[r])
        n = int(single.n_recorded[0])
        np.testing.assert_allclose(single.pose[0, :, :n], a.pose[r, :, :n], rtol=0, atol=1e-9,
                                   err_msg=f"run {r} of a batch differs from the same run alone")
        for name in scenario.robot_names:
            m1, m2 = single.metrics[0][name], a.metrics[r][name]
            if m1["switches"] != m2["switches"] or m1["reached_goal"] != m2["reached_goal"]:
                raise AssertionError(f"run {r} robot {name}: metrics differ between batch and single run")
    for r in range(runs):
        for m, name in enumerate(a.robot_names):
            events = a.events_of(r, name)
            if len(events) != a.metrics[r][name]["switches"]:
                raise AssertionError(f"run {r} robot {name}: {len(events)} events but "
                                     f"{a.metrics[r][name]['switches']} switches")
            for e in events:
                if e.source not in a.mode_names[m] or e.target not in a.mode_names[m]:
                    raise AssertionError(f"event {e} names an unknown mode")
