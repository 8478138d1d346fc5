"""Taylor models of degree 2 (``verify/_taylor_model.py``) and the sets built on them
(``verify/_taylor_sets.py``): every sampled value lies in its model, the models' time series are
the solutions' Taylor coefficients, a step encloses the sampled flow, and models are tighter than
intervals where the function is curved."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hybridnav.laws import numpy_xp
from hybridnav.verify import Box, Mode, VerifiableSystem, reach
from hybridnav.verify._integrate import LohnerSet
from hybridnav.verify._interval import IVal, NotSmooth
from hybridnav.verify._jet import ode_taylor
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.verify import _taylor_model
from hybridnav.verify._taylor_model import TaylorModel, _layout, ode_taylor_models
from hybridnav.verify._taylor_sets import TaylorSet, halves, restarted, split_grown, spread_rate, taylor_step


def _models(rng: np.random.Generator, N: int, d: int, m: int, spread: float, shift: np.ndarray):
    center = rng.normal(size=(N, d)) * 0.1 + shift
    L = rng.normal(size=(N, d, m)) * spread
    return center, L, TaylorModel.affine(center, L)


def _samples(rng: np.random.Generator, m: int, n: int = 4000) -> np.ndarray:
    corners = np.array(np.meshgrid(*([[-1.0, 1.0]] * m))).reshape(m, -1).T
    return np.concatenate([corners, rng.uniform(-1.0, 1.0, (n, m))])


def _monomials(S: np.ndarray, m: int) -> np.ndarray:
    """(P, M) values of the monomials at the samples ``S`` (P, m)."""
    E = _layout(m)[0]
    return np.prod(S[:, None, :] ** E[None], axis=2)


def _assert_contains(model: TaylorModel, true: np.ndarray, S: np.ndarray, coefficient: int = 0) -> None:
    """``true`` (N, P) at the samples lies in ``p(s) + [r]`` of every batch entry (up to the
    rounding of this float evaluation itself)."""
    poly = _monomials(S, model.m) @ model.c[:, coefficient, :].T  # (P, N)
    dev = true - poly.T
    slack = 1e-14 * (1.0 + np.abs(true))
    assert np.all(dev + slack >= model.r_lo[:, coefficient:coefficient + 1]), (dev.min(axis=1), model.r_lo[:, coefficient])
    assert np.all(dev - slack <= model.r_hi[:, coefficient:coefficient + 1]), (dev.max(axis=1), model.r_hi[:, coefficient])


EXPRESSIONS = {
    "arithmetic": lambda x, y, xp: (x * y - 2.5) * (x - y * 0.3) / (x * x + 1.0) + 7.0,
    "sqrt": lambda x, y, xp: xp.sqrt(x * x + y * y) - xp.hypot(y, 0.5),
    "trig": lambda x, y, xp: xp.sin(x * y) * xp.cos(y - x) + xp.cos(3.0 * x),
    "atan2": lambda x, y, xp: xp.atan2(y, x) + xp.atan2(x, y + 3.0) - xp.atan2(-x - 1.0, -y),
    "wrap_angle": lambda x, y, xp: xp.wrap_angle(y * 0.5 + 6.5),
    "exp": lambda x, y, xp: xp.exp(0.3 * x) * y,
    "clip_where": lambda x, y, xp: xp.where(x > -10.0, xp.clip(y, -np.inf, np.inf), 0.0) + xp.minimum(x, 50.0),
}


@pytest.mark.parametrize("name", sorted(EXPRESSIONS))
@pytest.mark.parametrize("spread", [0.02, 0.1])
def test_sampled_values_lie_in_the_model(name: str, spread: float) -> None:
    rng = np.random.default_rng(3)
    m = 3
    center, L, (x, y) = _models(rng, 5, 2, m, spread, np.array([2.0, 1.0]))
    fn = EXPRESSIONS[name]
    out = fn(x, y, ixp)
    S = _samples(rng, m)
    xs = center[:, None, 0] + np.einsum("nm,pm->np", L[:, 0], S)
    ys = center[:, None, 1] + np.einsum("nm,pm->np", L[:, 1], S)
    _assert_contains(out, fn(xs, ys, numpy_xp), S)


def test_model_is_tighter_than_intervals_on_a_curved_function() -> None:
    """The range of ``sin(y) / x - cos(x) y`` over small parallelograms: the model's (the crude
    range of its quadratic part) is near the sampled one, the interval evaluation's on their
    hull more than twice as wide."""
    rng = np.random.default_rng(0)
    center = np.array([[0.5, 0.2], [0.4, -0.3], [0.6, 1.0]])
    L = np.array([[[0.03, 0.01], [-0.01, 0.03]]] * 3)
    x, y = TaylorModel.affine(center, L)
    fn = lambda x, y, xp: xp.sin(y) / x - xp.cos(x) * y  # noqa: E731
    model = fn(x, y, ixp).value()
    rad = np.abs(L).sum(axis=2)
    box = fn(IVal.raw(center[:, 0] - rad[:, 0], center[:, 0] + rad[:, 0]),
             IVal.raw(center[:, 1] - rad[:, 1], center[:, 1] + rad[:, 1]), ixp)
    S = _samples(rng, 2)
    true = fn(center[:, None, 0] + np.einsum("nm,pm->np", L[:, 0], S),
              center[:, None, 1] + np.einsum("nm,pm->np", L[:, 1], S), numpy_xp)
    spread = true.max(axis=1) - true.min(axis=1)
    assert np.all(model.lo <= true.min(axis=1)) and np.all(model.hi >= true.max(axis=1))
    assert np.all((model.hi - model.lo) < 1.15 * spread)  # (measured 1.07-1.11; the box's hull 2.1-2.7)
    assert np.all((box.hi - box.lo) > 2.0 * spread)


def test_functions_refuse_where_they_are_not_smooth() -> None:
    rng = np.random.default_rng(1)
    _, _, (x, y) = _models(rng, 3, 2, 2, 0.5, np.array([0.0, 3.1]))
    for fn in (lambda: ixp.sqrt(x), lambda: 1.0 / x, lambda: ixp.wrap_angle(y + 0.2), lambda: ixp.maximum(x, 0.0),
               lambda: ixp.where(x > 0.0, x, y)):
        with pytest.raises(NotSmooth):
            fn()


def _pendulum(z, xp):
    return (z[1], -xp.sin(z[0]) - 0.3 * z[1] + 0.1 * z[0] * z[1])


def test_series_are_the_taylor_coefficients_of_the_solutions() -> None:
    """Coefficient ``n`` of the series from the models holds the interval Taylor coefficient of
    the solution from each sampled point (:func:`~hybridnav.verify._jet.ode_taylor`)."""
    rng = np.random.default_rng(2)
    m, K = 2, 4
    center, L, z0 = _models(rng, 3, 2, m, 0.1, np.array([0.8, -0.2]))
    series = ode_taylor_models(lambda z: _pendulum(z, ixp), z0, K)
    S = _samples(rng, m, 50)
    for b in range(3):
        pts = center[b] + S @ L[b].T  # (P, 2)
        c_lo, c_hi = ode_taylor(lambda z: _pendulum(z, ixp), pts, pts, K, duals=False)
        mono = _monomials(S, m)
        for i, zi in enumerate(series):
            for n in range(K + 1):
                poly = mono @ zi.c[b, n]
                assert np.all(c_hi[n, :, i, 0] >= poly + zi.r_lo[b, n] - 1e-15)
                assert np.all(c_lo[n, :, i, 0] <= poly + zi.r_hi[b, n] + 1e-15)


def _flow(z0: np.ndarray, T: float) -> np.ndarray:
    sol = solve_ivp(lambda t, z: _pendulum(z, numpy_xp), (0.0, T), z0, rtol=1e-11, atol=1e-12)
    return sol.y[:, -1]


@pytest.mark.parametrize("restart", [False, True])
def test_taylor_steps_enclose_the_sampled_flow(restart: bool) -> None:
    """Twenty steps from a box (as a Lohner set, then a Taylor set): every sampled solution
    lies in the end box, and with restarts (the Lohner part absorbed) as well."""
    rng = np.random.default_rng(4)
    lo, hi = np.array([[0.7, -0.3]]), np.array([[0.9, -0.1]])
    s = TaylorSet.from_lohner(LohnerSet.from_box(lo, hi))
    h, steps = 0.05, 20
    for _ in range(steps):
        s, enc, end, _, ok = taylor_step(lambda z: _pendulum(z, ixp), s, h, 5)
        assert ok.all()
        if restart:
            s = restarted(s, fraction=-1.0)  # every step
    starts = np.concatenate([np.array([[0.7, -0.3], [0.7, -0.1], [0.9, -0.3], [0.9, -0.1]]),
                             rng.uniform(lo, hi, (60, 2))])
    ends = np.array([_flow(z, h * steps) for z in starts])
    e_lo, e_hi = s.box()
    assert np.all(ends >= end[0] - 1e-12) and np.all(ends <= end[1] + 1e-12)
    assert np.all(ends >= e_lo - 1e-12) and np.all(ends <= e_hi + 1e-12)
    if not restart:  # second order: the end box is the sampled hull's to a few per cent
        spread = ends.max(axis=0) - ends.min(axis=0)
        assert np.all(end[1] - end[0] < 1.05 * spread)


def test_halves_reparametrise_the_polynomial_exactly() -> None:
    """Each half of a set of random quadratics (split along a different variable per batch
    entry): at ``s_j = sigma / 2 + s_j' / 2`` its polynomial plus ``[rho]`` holds the parent's
    value, and its Lohner part is the parent's."""
    rng = np.random.default_rng(7)
    N, d, m = 4, 3, 3
    poly = rng.normal(size=(N, d, _layout(m)[0].shape[0]))
    zero = np.zeros((N, d))
    s = TaylorSet(poly, m, LohnerSet(zero, np.broadcast_to(np.eye(d), (N, d, d)).copy(), zero, zero.copy()),
                  zero, zero.copy())
    var = np.array([0, 1, 2, 1])
    S = _samples(rng, m, 500)
    parent = np.einsum("pM,ndM->npd", _monomials(S, m), poly)
    for half, sigma in zip(halves(s, var), (-1.0, 1.0)):
        assert np.array_equal(half.lohner.A, s.lohner.A)
        for b in range(N):
            inside = S[:, var[b]] * sigma >= 0.0
            T = S[inside].copy()
            T[:, var[b]] = 2.0 * T[:, var[b]] - sigma  # s_j'
            dev = parent[b, inside] - _monomials(T, m) @ half.poly[b].T
            assert np.all(dev >= half.rho_lo[b] - 1e-15) and np.all(dev <= half.rho_hi[b] + 1e-15)
            assert np.all(half.rho_hi[b] > 0.0)  # the rounding is bounded


def test_split_steps_enclose_the_sampled_flow() -> None:
    """Twenty steps with every set split in two after each of the first three (eight sets at
    the end): every sampled solution lies in one of the sets' end boxes, and the split sets'
    hull is no wider than the unsplit set's."""
    rng = np.random.default_rng(5)
    lo, hi = np.array([[0.6, -0.4]]), np.array([[1.0, 0.0]])
    whole = s = TaylorSet.from_lohner(LohnerSet.from_box(lo, hi))
    h, steps = 0.05, 20
    rhs = lambda z: _pendulum(z, ixp)  # noqa: E731
    for k in range(steps):
        s, _, end, _, ok = taylor_step(rhs, s, h, 5)
        whole, _, whole_end, _, _ = taylor_step(rhs, whole, h, 5)
        assert ok.all()
        if k < 3:
            s, parent = split_grown(s, s.n, rhs, rate=-1.0)
            assert s.n == 2 ** (k + 1) and parent.shape == (s.n,)
    starts = np.concatenate([np.array([[0.6, -0.4], [0.6, 0.0], [1.0, -0.4], [1.0, 0.0]]),
                             rng.uniform(lo, hi, (60, 2))])
    ends = np.array([_flow(z, h * steps) for z in starts])
    inside = np.all((ends[:, None, :] >= end[0][None] - 1e-12) & (ends[:, None, :] <= end[1][None] + 1e-12), axis=2)
    assert inside.any(axis=1).all()
    assert np.all(end[0].min(axis=0) >= whole_end[0][0] - 1e-9) and np.all(end[1].max(axis=0) <= whole_end[1][0] + 1e-9)


@pytest.mark.parametrize("m, K1", [(2, 1), (3, 5), (6, 4)])
def test_compiled_products_match_the_numpy_reference(m: int, K1: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled products (:mod:`~hybridnav.verify._tm_kernels`) have the NumPy path's
    coefficients (to their rounding) and remainders (to the rounding of the degree-3-4 sums),
    and both hold sampled values of the product of two series' constant coefficients."""
    rng = np.random.default_rng(11)
    N, M = 5, _layout(m)[0].shape[0]
    a, b = (TaylorModel(rng.normal(size=(N, K1, M)), -np.abs(rng.normal(size=(N, K1))) * 1e-3,
                        np.abs(rng.normal(size=(N, K1))) * 1e-3, m) for _ in range(2))
    monkeypatch.setattr(_taylor_model, "COMPILED", True)
    fast = a * b
    monkeypatch.setattr(_taylor_model, "COMPILED", False)
    ref = a * b
    scale = 1e-13 * (1.0 + np.abs(ref.c).sum(axis=2))
    assert np.all(np.abs(fast.c - ref.c) <= scale[:, :, None])
    assert np.all(np.abs(fast.r_lo - ref.r_lo) <= scale) and np.all(np.abs(fast.r_hi - ref.r_hi) <= scale)
    S = _samples(rng, m, 300)
    mono = _monomials(S, m)
    true = (mono @ a.c[:, 0].T) * (mono @ b.c[:, 0].T)  # (P, N) at the remainders' midpoints 0 +- r
    for model in (fast, ref):  # the remainders hold the product of the polynomials alone
        _assert_contains(model, true.T, S)


def test_spread_rate_is_of_first_order_in_the_set_size() -> None:
    """The Jacobian's spread over a set (the pendulum's ``sin``) halves with the set, and a field
    without a Jacobian on the hull gives the rate 0 (no split; the step says why) rather than an
    error."""
    rhs = lambda z: _pendulum(z, ixp)  # noqa: E731
    rates = []
    for r in (0.2, 0.1, 0.05):
        lo, hi = np.array([[0.8 - r, -0.2 - r]]), np.array([[0.8 + r, -0.2 + r]])
        s, *_ = taylor_step(rhs, TaylorSet.from_lohner(LohnerSet.from_box(lo, hi)), 0.05, 5)
        rates.append(spread_rate(rhs, s)[0])
    assert rates[0] > 0.0
    assert 1.7 < rates[0] / rates[1] < 2.3 and 1.7 < rates[1] / rates[2] < 2.3, rates
    s = TaylorSet.from_lohner(LohnerSet.from_box(np.array([[-0.1, 0.5]]), np.array([[0.1, 0.6]])))
    assert np.array_equal(spread_rate(lambda z: (ixp.sqrt(z[0]), z[1]), s), [0.0])


def test_reach_splits_taylor_sets_up_to_max_taylor_sets() -> None:
    """``reach`` on a mode of Taylor sets splits them up to ``max_taylor_sets`` per mode, no
    further; more room gives a tighter end box, and every sampled solution lies in both."""
    mode = Mode("m", lambda z, p, xp: _pendulum(z, xp), bounding=False, taylor_model=True)
    system = VerifiableSystem(("x", "v"), (mode,), (), "m", {})
    box = Box.around((1.0, 0.0), (0.3, 0.3))
    ends = [_flow(z0, 3.0) for z0 in np.random.default_rng(5).uniform(box.lo, box.hi, (40, 2))]
    widths = []
    for cap in (2, 8):
        env = reach(system, box, 3.0, max_taylor_sets=cap)
        assert env.complete and env.diagnostics["largest_batch"] == cap
        assert np.all(env.end_lo[-1] <= np.min(ends, axis=0)) and np.all(np.max(ends, axis=0) <= env.end_hi[-1])
        widths.append(env.end_hi[-1] - env.end_lo[-1])
    assert np.all(widths[1] < widths[0])
