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
