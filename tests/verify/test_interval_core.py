"""Interval arithmetic, Taylor-mode AD and their compiled kernels."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.verify import IVal, Jet, NotSmooth, backend, ode_taylor
from hybridnav.verify import interval_namespace as ixp
from hybridnav.verify._interval import sum_axis

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


def _contains(iv: IVal, x: Fraction) -> bool:
    lo, hi = float(iv.lo), float(iv.hi)
    return (lo == -math.inf or Fraction(lo) <= x) and (hi == math.inf or x <= Fraction(hi))


@settings(max_examples=200, deadline=None)
@given(a=finite, b=finite, c=finite, d=finite)
def test_basic_operations_enclose_the_exact_result(a: float, b: float, c: float, d: float) -> None:
    x = IVal(min(a, b), max(a, b))
    y = IVal(min(c, d), max(c, d))
    for kernels in (True, False):
        with backend(kernels=kernels):
            s, p, q = x + y, x * y, x - y
            for u in (a, b):
                for v in (c, d):
                    fu, fv = Fraction(u), Fraction(v)
                    assert _contains(s, fu + fv)
                    assert _contains(p, fu * fv)
                    assert _contains(q, fu - fv)
                    if not (y.lo <= 0 <= y.hi):
                        assert _contains(x / y, fu / fv)


def test_exact_zeros_stay_exact() -> None:
    z = IVal(0.0) * IVal(3.3, 4.4) + IVal(0.0)
    assert float(z.lo) == 0.0 and float(z.hi) == 0.0


def test_division_by_an_interval_holding_zero_is_entire() -> None:
    q = IVal(1.0, 2.0) / IVal(-1.0, 1.0)
    assert q.lo == -np.inf and q.hi == np.inf


def test_rigorous_sum_encloses_the_exact_sum() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(size=(7, 50)) * 10.0 ** rng.integers(-8, 8, size=(7, 50))
    lo, hi = sum_axis(x, x, axis=0)
    for j in range(50):
        exact = sum(Fraction(v) for v in x[:, j])
        assert Fraction(lo[j]) <= exact <= Fraction(hi[j])


def test_wrap_angle_and_unwrap_like_on_intervals() -> None:
    w = ixp.wrap_angle(IVal(np.array([7.0, 3.0]), np.array([7.1, 3.3])))
    np.testing.assert_allclose(w.lo, [7.0 - 2 * math.pi, -math.pi], rtol=1e-12)
    np.testing.assert_allclose(w.hi[1], math.pi, rtol=1e-12)  # straddles pi: whole circle
    u = ixp.unwrap_like(IVal(3.0, 3.1), IVal(-3.2, -3.1))
    assert u.lo == pytest.approx(3.0 - 2 * math.pi) and u.hi == pytest.approx(3.1 - 2 * math.pi)


# ---- Taylor-mode AD

A0 = 0.3
K = 6


def _series(fn, duals: bool = True):
    (a,) = Jet.variables(np.array([[A0]]), np.array([[A0]]), duals=duals)
    D = a.lo.shape[2]
    lo = np.concatenate([a.lo, np.zeros((K, 1, D))])
    hi = np.concatenate([a.hi, np.zeros((K, 1, D))])
    lo[1, 0, 0] = hi[1, 0, 0] = 1.0  # a(t) = A0 + t
    r = fn(Jet(lo, hi))
    return r.lo[:, 0, :], r.hi[:, 0, :]


def _cauchy_coefficients(f, n: int = K, r: float = 0.2, N: int = 256) -> np.ndarray:
    th = 2 * np.pi * np.arange(N) / N
    v = f(A0 + r * np.exp(1j * th))
    return np.array([np.real(np.mean(v * np.exp(-1j * k * th))) / r**k for k in range(n + 1)])


def _catan2(y, x):
    return -1j * np.log((x + 1j * y) / np.sqrt(x * x + y * y))


FUNCTIONS = [
    ("exp", lambda a: ixp.exp(a), np.exp),
    ("sin", lambda a: ixp.sin(a), np.sin),
    ("cos", lambda a: ixp.cos(a), np.cos),
    ("sqrt", lambda a: ixp.sqrt(a), np.sqrt),
    ("tanh", lambda a: ixp.tanh(a), np.tanh),
    ("quotient", lambda a: 1.0 / (a * a + 1.0), lambda x: 1 / (x * x + 1)),
    ("atan2", lambda a: ixp.atan2(a * a - 0.2, a + 1.0), lambda x: _catan2(x * x - 0.2, x + 1)),
    ("power", lambda a: a**5 - 3.0 * a, lambda x: x**5 - 3 * x),
    ("mixed", lambda a: ixp.sin(a) * ixp.exp(a) / (2.0 + ixp.cos(a * 3.0)),
     lambda x: np.sin(x) * np.exp(x) / (2 + np.cos(3 * x))),
]


@pytest.mark.parametrize("name,fn,ref", FUNCTIONS, ids=[f[0] for f in FUNCTIONS])
@pytest.mark.parametrize("kernels", [True, False])
def test_jet_coefficients_and_derivatives_enclose_the_exact_ones(name, fn, ref, kernels) -> None:
    with backend(kernels=kernels):
        lo, hi = _series(fn)
    exact = _cauchy_coefficients(ref)
    slope = _cauchy_coefficients(ref, n=K + 1)
    dexact = np.array([(n + 1) * slope[n + 1] for n in range(K + 1)])  # series of f'(A0 + t)
    tol = 1e-10 * (1 + np.abs(exact))
    assert np.all(lo[:, 0] - tol <= exact) and np.all(exact <= hi[:, 0] + tol)
    dtol = 1e-9 * (1 + np.abs(dexact))
    assert np.all(lo[:, 1] - dtol <= dexact) and np.all(dexact <= hi[:, 1] + dtol)
    assert np.max(hi - lo) < 1e-9


def test_kernels_and_crival_reference_agree() -> None:
    rng = np.random.default_rng(7)
    lo = rng.normal(size=(6, 9, 3))
    hi = lo + rng.random((6, 9, 3)) * 1e-3
    lo[0, :, 0] = 0.3 + rng.random(9) * 0.1
    hi[0, :, 0] = lo[0, :, 0] + 0.01
    a = Jet(lo, hi)
    for name, fn, _ in FUNCTIONS:
        with backend(kernels=False):
            r = fn(a)
        f = fn(a)
        mid = 0.5 * (r.lo + r.hi)
        assert np.all(f.lo <= mid) and np.all(mid <= f.hi), name
        np.testing.assert_allclose(f.hi - f.lo, r.hi - r.lo, rtol=1e-6, atol=1e-300, err_msg=name)


def test_not_smooth_functions_refuse_derivatives() -> None:
    x, y = Jet.variables(np.array([[-1.0, -0.1]]), np.array([[-0.5, 0.1]]), duals=True)
    with pytest.raises(NotSmooth):
        ixp.atan2(y, x)  # across the branch cut
    with pytest.raises(NotSmooth):
        abs(y)  # at the kink
    (t,) = Jet.variables(np.array([[3.0]]), np.array([[3.3]]), duals=True)
    with pytest.raises(NotSmooth):
        ixp.wrap_angle(t)


def test_ode_taylor_of_a_linear_system() -> None:
    """z' = A z: z^[n] = A^n z0 / n!, Jacobians A^n / n!."""
    A = np.array([[-0.5, 1.0], [-1.0, -0.2]])

    def rhs(z):
        return (A[0, 0] * z[0] + A[0, 1] * z[1], A[1, 0] * z[0] + A[1, 1] * z[1])

    z0 = np.array([[0.7, -0.3]])
    lo, hi = ode_taylor(rhs, z0, z0, 5, duals=True)
    M = np.eye(2)
    for n in range(6):
        want = M @ z0[0] / math.factorial(n)
        assert np.all(lo[n, 0, :, 0] <= want + 1e-15) and np.all(want - 1e-15 <= hi[n, 0, :, 0])
        np.testing.assert_allclose(lo[n, 0, :, 1:], M / math.factorial(n), atol=1e-14)
        M = A @ M


def test_crival_functions_called_directly_match_crival() -> None:
    """ival_op calls crival's elementwise functions in its C library directly: the same ends as
    crival's own path, bit for bit (signed zeros, infinite ends, NaN, one-element and 0-d
    arrays, read-only broadcast operands)."""
    import ival

    from hybridnav.verify import _interval

    rng = np.random.default_rng(3)

    def through_crival(fn, *pairs):
        r = fn(*(_interval._iv(lo, hi) for lo, hi in pairs))
        return np.asarray(r.lo, dtype=float), np.asarray(r.hi, dtype=float)

    def pair(n: int) -> tuple[np.ndarray, np.ndarray]:
        lo = rng.normal(size=n) * rng.choice([1e-3, 1.0, 1e3], size=n)
        hi = lo + np.abs(rng.normal(size=n)) * rng.choice([0.0, 1e-9, 1.0, 1e2], size=n)
        if n >= 5:
            lo[0], hi[1], lo[2], hi[2], lo[3], hi[3], lo[4], hi[4] = -np.inf, np.inf, np.nan, np.nan, 0.0, 0.0, -0.0, 0.0
        return lo, hi

    names = sorted(_interval._CRIVAL_UNARY | _interval._CRIVAL_BINARY)
    for name in names:
        fn = getattr(ival, name)
        arity = 1 if name in _interval._CRIVAL_UNARY else 2
        for n in (1, 9, 200):
            pairs = [pair(n) for _ in range(arity)]
            got, want = _interval.ival_op(fn, *pairs), through_crival(fn, *pairs)
            for g, w in zip(got, want):
                assert g.shape == w.shape
                assert np.array_equal(g, w, equal_nan=True) and np.array_equal(np.signbit(g), np.signbit(w))
        assert _interval._DIRECT[fn], name  # it took the direct path
    point = np.array(0.3)
    assert np.array_equal(_interval.ival_op(ival.sin, (point, point)), through_crival(ival.sin, (point, point)))
    ro = np.broadcast_to(np.array([0.25]), (4,))
    assert np.array_equal(_interval.ival_op(ival.sqrt, (ro, ro)), through_crival(ival.sqrt, (ro, ro)))
    assert _interval.ival_op(ival.cos, (np.zeros(0), np.zeros(0)))[0].shape == (0,)
    assert _interval._direct(ival.Interval.__add__) is False  # not an elementwise function: crival's path


def test_outward_steps_on_the_bits_are_nextafter() -> None:
    """The kernels move an end one ulp outward on its bits: the same double as ``nextafter``,
    sign of zero included, at zeros, subnormals, the normal range's ends, infinities and NaN."""
    from hybridnav._numba import Kernel, compiled
    from hybridnav.verify import _kernels

    dn, up = (compiled(k) if isinstance(k, Kernel) else k for k in (_kernels._dn, _kernels._up))
    tiny, big = 5e-324, np.finfo(float).max
    special = [0.0, -0.0, tiny, -tiny, 2 * tiny, -2 * tiny, 2.2250738585072014e-308, -2.2250738585072014e-308,
               big, -big, np.inf, -np.inf, np.nan, 1.0, -1.0, 2.0, -2.0, 0.5, -0.5]
    rng = np.random.default_rng(11)
    values = special + list(rng.standard_normal(300) * 10.0 ** rng.integers(-320, 308, 300))
    for x in values:
        with np.errstate(over="ignore"):  # (NumPy warns at the largest double's step to inf)
            pairs = ((dn(x), np.nextafter(x, -np.inf)), (up(x), np.nextafter(x, np.inf)))
        for got, want in pairs:
            assert (np.isnan(got) and np.isnan(want)) or (got == want and np.signbit(got) == np.signbit(want)), x


def test_where_on_a_decided_condition_returns_the_chosen_side_in_the_batch_shape() -> None:
    """A condition decided for the whole batch (a selection on the discrete state) gives the
    chosen side as the elementwise selection would: a constant lifted onto a Jet's shape, an
    interval broadcast to the batch, new arrays (not views of the operands)."""
    (x,) = Jet.variables(np.array([[0.1], [0.2]]), np.array([[0.3], [0.4]]), duals=True)
    x = x * 2.0
    for cond in (True, np.bool_(True), IVal(1.0) == 1.0):
        j = ixp.where(cond, 3.0, x)
        assert isinstance(j, Jet) and j.lo.shape == x.lo.shape
        assert np.array_equal(j.lo, x._lift(3.0).lo) and np.array_equal(j.hi, x._lift(3.0).hi)
        k = ixp.where(cond, x, 3.0)
        assert np.array_equal(k.lo, x.lo) and k.lo is not x.lo
    iv = IVal(np.array([1.0, 2.0, 3.0]), np.array([1.5, 2.5, 3.5]))
    for cond in (False, IVal(0.0) == 1.0):
        r = ixp.where(cond, 7.0, iv)
        assert np.array_equal(r.lo, iv.lo) and np.array_equal(r.hi, iv.hi) and r.lo is not iv.lo
        s = ixp.where(cond, iv, 7.0)
        assert s.lo.shape == (3,) and np.all(s.lo == 7.0) and np.all(s.hi == 7.0)
    assert ixp.where(True, 1.0, 2.0) == 1.0
