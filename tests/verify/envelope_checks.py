"""Simulated poses against a verifier envelope: shared by the soundness tests."""

from __future__ import annotations

from typing import Any

import numpy as np


def step_boxes(trace: Any, env: Any, tol: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The samples of ``trace`` within the envelope's span: their step indices ``(S,)``, poses
    ``(runs, S, 3)`` of robot 0, and the step boxes ``lo, hi (S, 3)`` widened by ``tol (3,)``."""
    keep = trace.t <= env.t1[-1]
    step = np.minimum(np.searchsorted(env.t1, trace.t[keep], side="left"), env.n_steps - 1)
    pose = trace.pose[:, 0][:, keep]
    return step, pose, env.lo[step, :3] - tol, env.hi[step, :3] + tol


def assert_poses_inside(name: str, trace: Any, env: Any, tol: np.ndarray) -> np.ndarray:
    """Every pose of robot 0 within its step's box (widened by ``tol``); returns the poses
    ``(runs, S, 3)``."""
    step, pose, lo, hi = step_boxes(trace, env, tol)
    bad = np.argwhere((pose < lo[None]) | (pose > hi[None]))
    t = trace.t[: step.size]
    assert bad.size == 0, (name, [(float(t[s]), int(r), int(k), float(pose[r, s, k]), float(lo[s, k]),
                                   float(hi[s, k])) for r, s, k in bad[:5]])
    return pose


def box_starts(case: dict, random: int, rng: np.random.Generator) -> np.ndarray:
    """Starts ``(1 + 8 + random, 3)`` in the box ``case["start"] ± case["half"]``: its centre, its
    corners and ``random`` uniform draws."""
    c = np.asarray(case["start"], float)
    h = np.asarray(case["half"], float)
    corners = np.array([[sx, sy, st] for sx in (-1, 1) for sy in (-1, 1) for st in (-1, 1)], float)
    return np.asarray([c, *(c + corners * h), *(c + rng.uniform(-1, 1, (random, 3)) * h)])


def soundness_scenario(case: dict, dt: float, *, name: str = "soundness", radius: float = 0.2) -> dict:
    """The scenario of robot ``r1`` from ``case`` (``start``, ``controller``, ``obstacles``,
    ``horizon``, ``half`` and optionally ``model``, ``limits``, ``wheels``), RK4 at ``dt``, with
    the initial box ``start ± half`` in its ``verify:`` block."""
    robot = {"name": "r1", "model": case.get("model", "unicycle"), "radius": radius, "start": case["start"],
             "controller": case["controller"]}
    for key in ("limits", "wheels"):
        if case.get(key):
            robot[key] = case[key]
    half = case["half"]
    return {"version": 1, "name": name, "world": {"obstacles": case["obstacles"]}, "robots": [robot],
            "sim": {"dt": dt, "duration": case["horizon"], "integrator": "rk4", "stop": "duration"},
            "verify": {"horizon": case["horizon"], "initial_box": {"r1": {"x": half[0], "y": half[1], "theta": half[2]}}}}


def verify_and_simulate(case: dict, dt: float, n_split: int, random: int, **scenario: Any) -> tuple[Any, Any, Any]:
    """The :func:`soundness_scenario` (``scenario``: its keywords), loaded; the verdict of its robot
    ``r1``; and the trace of ``hybridnav.simulate`` from the :func:`box_starts` of its initial box."""
    import hybridnav
    from hybridnav.scenario import scenario_from_dict
    from hybridnav.verify import verify_scenario

    sc = scenario_from_dict(soundness_scenario(case, dt, **scenario))
    verdict = verify_scenario(sc, n_split=n_split)["r1"]
    starts = box_starts(case, random, np.random.default_rng(5))
    return sc, verdict, hybridnav.simulate(sc, runs=starts.shape[0], initial_poses=starts[:, None, :])
