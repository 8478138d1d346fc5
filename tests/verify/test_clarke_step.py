"""First-order steps for fields without a Taylor series on the set (``Mode.first_order``): a kink
of ``abs``/``min``/``max`` (the Clarke hull of the Jacobian) and a jump (the differential
inclusion), against the exact solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav.verify import Box, Mode, VerifiableSystem, reach
from hybridnav.verify._interval import NotSmooth
from hybridnav.verify._jet import Jet, clarke_jacobians


def test_minimum_with_duals_is_the_hull_of_both_gradients_only_when_asked():
    a, b = Jet.variables(np.array([[-0.1, 0.0]]), np.array([[0.2, 0.0]]), duals=True)
    with pytest.raises(NotSmooth):
        a.minimum(2.0 * a + b)
    with clarke_jacobians():
        kink = a.minimum(2.0 * a + b)
    np.testing.assert_allclose(kink.lo[0, 0], [-0.2, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(kink.hi[0, 0], [0.2, 2.0, 1.0], atol=1e-15)


def _kinked(first_order: bool) -> VerifiableSystem:
    """``x' = -x - |x| / 2`` (rates 1.5 above 0, 0.5 below), ``y' = 1``."""
    def field(z, p, xp):
        return (-z[0] - 0.5 * xp.abs(z[0]), 1.0 + 0.0 * z[1])

    return VerifiableSystem(("x", "y"), (Mode("m", field, first_order=first_order, bounding=False),), (), "m", {})


def test_a_kink_inside_the_set_is_stepped_over_and_the_set_keeps_contracting():
    box = Box(np.array([-0.1, 0.0]), np.array([0.2, 0.0]))
    stopped = reach(_kinked(False), box, 1.0)
    assert not stopped.complete and "kink" in stopped.reason
    env = reach(_kinked(True), box, 1.0, crossing_step=0.01)
    assert env.complete, env.reason
    assert env.diagnostics["first_order_set_steps"] > 0
    t = float(env.t1[-1])
    exact = np.array([-0.1 * math.exp(-0.5 * t), 0.2 * math.exp(-1.5 * t)])
    assert env.end_lo[-1, 0] <= exact[0] and exact[1] <= env.end_hi[-1, 0]
    assert env.end_lo[-1, 1] <= t <= env.end_hi[-1, 1]
    # the set keeps contracting, at least at the slower rate (the Clarke hull of the slopes is
    # [0.5, 1.5]); without a Jacobian (the inclusion x' in f(B)) it would grow
    assert env.end_hi[-1, 0] - env.end_lo[-1, 0] < 1.1 * 0.3 * math.exp(-0.5 * t)
    for k in range(env.n_steps):  # every step's box holds the exact solutions over it
        for x0, rate in ((-0.1, 0.5), (0.2, 1.5)):
            for s in (env.t0[k], env.t1[k]):
                assert env.lo[k, 0] - 1e-12 <= x0 * math.exp(-rate * s) <= env.hi[k, 0] + 1e-12


def test_a_jump_inside_the_set_is_enclosed_by_the_differential_inclusion():
    """``x' = -sign(x)`` (sliding at 0) from a box across 0: the boxes hold every solution
    ``sign(x0) max(|x0| - t, 0)``, and the ends the field pushes inwards do not move outwards
    while the box straddles the jump (the inclusion ``x' in [-1, 1]`` end by end)."""
    def field(z, p, xp):
        return (xp.where(z[0] > 0.0, -1.0, 1.0) + 0.0 * z[0], 0.5 + 0.0 * z[1])

    system = VerifiableSystem(("x", "y"), (Mode("m", field, first_order=True, bounding=False),), (), "m", {})
    env = reach(system, Box(np.array([-0.05, 0.0]), np.array([0.1, 0.0])), 0.3, crossing_step=0.01)
    assert env.complete, env.reason
    for k in range(env.n_steps):  # x(t) = sign(x0) max(|x0| - t, 0)
        t = env.t0[k]
        assert env.lo[k, 0] <= -max(0.05 - t, 0.0) and env.hi[k, 0] >= max(0.1 - t, 0.0)
        assert env.lo[k, 1] <= 0.5 * t <= env.hi[k, 1]
    assert env.end_hi[-1, 0] - env.end_lo[-1, 0] <= 0.15 + 1e-9
