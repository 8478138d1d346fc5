"""Robot models: conformance, differential-drive saturation, exact arcs, limits order."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.robots import DiffDrive, DynamicUnicycle, Limits, Unicycle, offset_point, offset_point_velocity_to_unicycle
from hybridnav.testing import check_robot

MODELS = [
    Unicycle(),
    Unicycle(limits=Limits(v_max=0.5, omega_max=1.0, accel_max=2.0, alpha_max=3.0)),
    DiffDrive(),
    DiffDrive(wheel_radius=0.085, track=0.26, wheel_speed_max=1 / 0.085),
    DynamicUnicycle(),
    DynamicUnicycle(limits=Limits(v_max=1.0, force_max=5.0)),
]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_conformance(model):
    check_robot(model)


@settings(max_examples=200, deadline=None)
@given(v=st.floats(-2, 2), w=st.floats(-20, 20))
def test_diffdrive_keeps_turn_rate_first(v, w):
    model = DiffDrive()
    u = model.ensure_turn_rate(np.array([[v, w]]))
    wheels = model.wheel_speeds(u)
    assert np.all(np.abs(wheels) <= model.wheel_speed_max + 1e-9)
    w_cap = model.wheel_speed_max * 2 * model.wheel_radius / model.track
    # the turn rate is kept whenever the wheels can do it at all
    assert u[0, 1] == pytest.approx(np.clip(w, -w_cap, w_cap), abs=1e-9)
    # the forward speed only shrinks, keeping its sign
    assert abs(u[0, 0]) <= abs(v) + 1e-12
    assert u[0, 0] * v >= -1e-12


def test_limits_rate_then_saturation():
    lim = Limits(v_max=1.0, accel_max=1.0)
    u = lim.apply_velocity(np.array([[5.0, 0.0]]), np.array([[0.95, 0.0]]), 0.1)
    assert u[0, 0] == 1.0  # rate limit allowed 1.05, saturation cut to 1.0
    u = lim.apply_velocity(np.array([[5.0, 0.0]]), np.array([[0.0, 0.0]]), 0.1)
    assert u[0, 0] == pytest.approx(0.1)


def test_exact_arc_matches_fine_integration():
    model = Unicycle()
    x = np.array([[0.3, -0.2, 0.7], [0.0, 0.0, 0.0]])
    u = np.array([[0.8, 1.3], [0.5, 0.0]])
    exact = model.exact_step(x, u, 0.5)
    fine = x.copy()
    for _ in range(5000):
        fine = fine + 1e-4 * model.f(fine, u)
    np.testing.assert_allclose(exact, fine, atol=1e-4)


def test_dynamic_speed_limit():
    model = DynamicUnicycle(limits=Limits(v_max=1.0))
    x = np.array([[0, 0, 0, 1.0, 0.0]])
    assert model.f(x, np.array([[10.0, 0.0]]))[0, 3] == 0.0
    assert model.f(x, np.array([[-10.0, 0.0]]))[0, 3] < 0.0


def test_offset_point_inverse():
    rng = np.random.default_rng(3)
    theta = rng.uniform(-3, 3, 20)
    pdot = rng.normal(size=(20, 2))
    u = offset_point_velocity_to_unicycle(pdot, theta, 0.15)
    # M(theta) u == pdot
    c, s = np.cos(theta), np.sin(theta)
    back = np.stack([c * u[:, 0] - 0.15 * s * u[:, 1], s * u[:, 0] + 0.15 * c * u[:, 1]], axis=1)
    np.testing.assert_allclose(back, pdot, atol=1e-12)
    x = np.array([[1.0, 2.0, np.pi / 2]])
    np.testing.assert_allclose(offset_point(x, 0.15), [[1.0, 2.15]], atol=1e-12)
