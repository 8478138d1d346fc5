"""The paths and the path-following laws as laws: every lowering agrees with the NumPy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav.controllers.path_following import (
    PathFollowingGains,
    dynamic_law,
    frenet_law,
    kinematic_law,
    path_following_dynamic,
    path_following_params,
)
from hybridnav.laws import lower, numpy_xp, scalar_xp
from hybridnav.paths import CirclePath, LinePath, WaypointPath

PATHS = {
    "line": LinePath(0.3, 1.0, -0.2),
    "circle_cw": CirclePath((1.0, 2.0), 3.0, "cw"),
    "waypoints": WaypointPath([[0.0, 0.0], [10.0, 0.0], [16.0, 6.0], [26.0, 6.0]], corner_radius=2.0),
    "tight_waypoints": WaypointPath([[0, 0], [3, 1], [4, 5], [1, 7], [-2, 6]], corner_radius=0.7),
}


def test_fresnel_on_floats_is_scipys():
    from scipy.special import fresnel

    rng = np.random.default_rng(0)
    small = rng.uniform(-1.6, 1.6, 2000)  # x^2 < 2.5625: every clothoid argument
    S, C = fresnel(small)
    mine = np.array([scalar_xp.fresnel(float(v)) for v in small])
    assert np.array_equal(mine[:, 0], S) and np.array_equal(mine[:, 1], C)
    large = rng.uniform(-1000.0, 1000.0, 2000)
    S, C = fresnel(large)
    mine = np.array([scalar_xp.fresnel(float(v)) for v in large])
    assert np.allclose(mine[:, 0], S, rtol=0, atol=1e-12) and np.allclose(mine[:, 1], C, rtol=0, atol=1e-12)
    assert scalar_xp.fresnel(0.0) == (0.0, 0.0) and scalar_xp.fresnel(1e6) == (0.5, 0.5)
    assert numpy_xp.fresnel(np.array([0.3]))[0].shape == (1,)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_sample_law_lowered_to_floats_is_the_reference(name):
    path = PATHS[name]
    s = np.concatenate([np.random.default_rng(1).uniform(-3.0, 40.0, 400), getattr(path, "piece_start", [])])
    point, heading, curvature, rate = path.sample(s)
    scalar = lower(type(path).sample_law, scalar_xp)
    rows = np.array([scalar(float(v), path.table) for v in s])
    np.testing.assert_allclose(rows, np.column_stack([point, heading, curvature, rate]), rtol=1e-14, atol=1e-14)


def test_waypoint_sample_is_continuous_and_ends_at_the_last_waypoint():
    path = PATHS["waypoints"]
    s = np.linspace(0.0, path.length, 20001)
    point, heading, curvature, _ = path.sample(s)
    steps = np.hypot(*np.diff(point, axis=0).T)
    assert np.all(steps <= np.diff(s) * (1 + 1e-9))  # unit speed along s, no jumps
    assert np.max(np.abs(np.diff(heading))) < 1e-3 and np.max(np.abs(np.diff(curvature))) < 1e-3
    assert np.allclose(point[-1], [26.0, 6.0], atol=1e-9) and np.allclose(point[0], [0.0, 0.0])


def _states(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return (rng.uniform(-2, 20, n), rng.uniform(-3, 8, n), rng.uniform(-math.pi, math.pi, n), rng.uniform(-1, 30, n),
            rng.uniform(0.2, 1.5, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-0.5, 0.5, n))


@pytest.mark.parametrize("name", ["line", "waypoints"])
@pytest.mark.parametrize("gamma_term", [True, False])
def test_path_following_laws_lowered_to_floats_are_the_reference(name, gamma_term):
    path = PATHS[name]
    gains = PathFollowingGains(k1=1.2, k2=0.8, gamma=1.5, k3=2.5, k4=1.1, gamma_term=gamma_term)
    pf = path_following_params(gains)
    x, y, theta, s, u, r, a = _states(64, 2)
    s = path.clamp(s)
    target = type(path).sample_law(s, path.table)
    fr = frenet_law(x, y, theta, s, target, path.s_min, path.s_max)
    reference = [np.broadcast_to(v, s.shape) for v in dynamic_law(fr, u, r, 1.0 + 0.1 * a, a, -a, 10.0, 0.5, pf)]
    kinematic = [np.broadcast_to(v, s.shape) for v in kinematic_law(fr, u, a, pf)]
    sample, frenet, dynamic, terms = (lower(f, scalar_xp) for f in (type(path).sample_law, frenet_law, dynamic_law,
                                                                   kinematic_law))
    for i in range(s.size):
        fr_i = frenet(x[i], y[i], theta[i], s[i], sample(s[i], path.table), path.s_min, path.s_max)
        # NumPy's and libm's sin/cos/tanh may differ in the last bit
        np.testing.assert_allclose(dynamic(fr_i, u[i], r[i], 1.0 + 0.1 * a[i], a[i], -a[i], 10.0, 0.5, pf),
                                   [v[i] for v in reference], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(terms(fr_i, u[i], a[i], pf), [v[i] for v in kinematic], rtol=1e-12, atol=1e-12)


def test_backstepping_decreases_v2_along_the_closed_loop():
    """V2' <= 0 for the dynamic unicycle under the law (docs/seed003.md §3 [C]), checked by a
    finite difference of V2 along one Euler step of the closed loop at many states."""
    path = PATHS["waypoints"]
    gains = PathFollowingGains()
    x, y, theta, s, u, r, _ = _states(200, 3)
    s = np.clip(s, 1.0, path.length - 1.0)  # the target moves freely
    out = path_following_dynamic(x, y, theta, u, r, s, path, gains, 10.0, 0.5, u_d=1.0)
    h = 1e-6
    after = path_following_dynamic(x + h * u * np.cos(theta), y + h * u * np.sin(theta), theta + h * r,
                                   u + h * out["F"] / 10.0, r + h * out["N"] / 0.5, s + h * out["s_dot"], path,
                                   gains, 10.0, 0.5, u_d=1.0)
    rate = (after["V2"] - out["V2"]) / h
    bound = -gains.k1 * out["s1"] ** 2 + out["y1"] * u * np.sin(out["delta"])
    assert np.all(rate <= bound + 1e-3 * (1.0 + np.abs(bound)))


@pytest.mark.slow
def test_path_laws_compile_with_numba():
    import numba

    from hybridnav.laws import numba_xp

    path = PATHS["tight_waypoints"]
    compiled = lower(type(path).sample_law, numba_xp(), compile=numba.njit)
    s = np.linspace(-1.0, path.length + 1.0, 301)
    point, heading, curvature, rate = path.sample(s)
    reference = np.column_stack([point, heading, curvature, rate])
    rows = np.array([compiled(float(v), path.table) for v in s])
    assert np.allclose(rows, reference, rtol=0, atol=1e-14)


def test_a_line_with_huge_coefficients_builds():
    """(a, b) with a**2 beyond the doubles (a = 1e308): the foot and direction stay finite."""
    from hybridnav.paths import LinePath

    line = LinePath(1e308, 1.0, 3.0)
    assert np.all(np.isfinite(line.foot)) and np.all(np.isfinite(line.direction))
    assert np.allclose(line.direction, [0.0, -1.0])
