"""Entry sets of a saturation switch bounded in the shared chart (``_reach._source_anchor(..., in_chart=True)``).

A trajectory jumping without reset within a step ends at its source flow's end state plus at most
``h`` times the rate difference of the modes; where the target has the source's chart (the pieces
of a Corke location) that bound is taken in the chart's coordinates. ``move_to_pose`` crosses its
``v_max+ -> free`` switch (``K_rho rho = v_max`` at ``rho = 1``) at about 1.4 s: the simulated
poses (``hybridnav.simulate``, dense starts) lie in the envelope, and the envelope after the switch
is narrower than without the chart-coordinate bound.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from envelope_checks import assert_poses_inside, verify_and_simulate

DT = 0.002
CASE = dict(controller={"type": "move_to_pose", "goal": [2.0, 1.0, 0.0], "goal_radius": 0.05, "heading_tol": None,
                        "gains": {"K_rho": 1.0, "K_alpha": 4.0, "K_beta": -1.0}},
            limits={"v_max": 1.0, "omega_max": 3.0}, start=[0.0, 0.0, 0.2], half=(0.03, 0.03, 0.02),
            horizon=2.0, obstacles=[], bound=(1.0, 3.0))


def _check(random: int, n_split: int):
    sc, verdict, trace = verify_and_simulate(CASE, DT, n_split, random)
    env = verdict.envelope
    assert env is not None and env.complete, verdict.reason
    assert any(label == "move_to_pose" for labels in env.modes for label in labels)
    v_bound, w_bound = CASE["bound"]
    tol = np.array([2 * DT * v_bound, 2 * DT * v_bound, 2 * DT * w_bound]) + 1e-9
    assert_poses_inside("move_to_pose_switch", trace, env, tol)
    return env


def test_entry_sets_bounded_in_the_chart_hold_every_simulated_pose(monkeypatch: pytest.MonkeyPatch) -> None:
    env = _check(random=30, n_split=1)
    reach = importlib.import_module("hybridnav.verify._reach")
    anchor = reach._source_anchor
    monkeypatch.setattr(reach, "_source_anchor", lambda model, adv, in_chart=False: anchor(model, adv, False))
    _, without, _ = verify_and_simulate(CASE, DT, 1, 0)
    assert without.envelope.complete
    w_new = env.end_hi[-1, :3] - env.end_lo[-1, :3]  # at the horizon, after every set has crossed
    w_old = without.envelope.end_hi[-1, :3] - without.envelope.end_lo[-1, :3]
    assert np.all(w_new <= w_old * (1 + 1e-9)), (w_new, w_old)
    assert np.min(w_new / w_old) < 0.99, (w_new, w_old)


@pytest.mark.slow
def test_entry_sets_bounded_in_the_chart_dense() -> None:
    _check(random=200, n_split=8)
