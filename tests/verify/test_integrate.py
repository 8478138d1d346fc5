"""Validated integration and hybrid bounding on systems with known reachable sets."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from hybridnav.controllers import limit_cycle as lc
from hybridnav.verify import Box, Mode, VerifiableSystem, envelope_violations, reach
from hybridnav.verify._integrate import apriori_enclosure, apriori_faces
from hybridnav.xp import numpy_namespace as nxp


def _linear(A: np.ndarray) -> VerifiableSystem:
    def field(z, p, xp):
        return (A[0, 0] * z[0] + A[0, 1] * z[1], A[1, 0] * z[0] + A[1, 1] * z[1])

    return VerifiableSystem(("x", "y"), (Mode("m", field),), (), "m", {})


def _exact_hull(A: np.ndarray, box: Box, t: float) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array(list(itertools.product(*zip(box.lo, box.hi))))
    img = corners @ expm(A * t).T
    return img.min(axis=0), img.max(axis=0)


@pytest.mark.parametrize("strategy", ["hybrid_bounding", "taylor"])
def test_diagonal_system_is_enclosed_exactly(strategy: str) -> None:
    A = np.diag([-0.5, -2.0])
    box = Box(np.array([1.0, -0.2]), np.array([1.2, 0.1]))
    env = reach(_linear(A), box, 3.0, strategy=strategy, tol=1e-10)
    lo, hi = _exact_hull(A, box, float(env.t1[-1]))
    np.testing.assert_allclose(env.end_lo[-1], lo, atol=1e-10)
    np.testing.assert_allclose(env.end_hi[-1], hi, atol=1e-10)


def test_rotation_is_enclosed_by_its_exact_hull() -> None:
    """Lohner's QR form follows the rotated box: the hull is the exact one (mode 0)."""
    A = np.array([[0.0, -1.0], [1.0, 0.0]])
    box = Box(np.array([1.0, 0.0]), np.array([1.2, 0.1]))
    env = reach(_linear(A), box, 5.0, strategy="taylor", tol=1e-9)
    for k in (env.n_steps // 2, env.n_steps - 1):
        lo, hi = _exact_hull(A, box, float(env.t1[k]))
        assert np.all(env.end_lo[k] <= lo + 1e-12) and np.all(hi <= env.end_hi[k] + 1e-12)
        np.testing.assert_allclose(env.end_lo[k], lo, atol=1e-6)
        np.testing.assert_allclose(env.end_hi[k], hi, atol=1e-6)


@pytest.mark.parametrize("A", [np.array([[-1.0, 0.5], [0.3, -1.0]]),   # cooperative
                               np.array([[-1.0, -0.5], [-0.3, -1.0]])])  # competitive
def test_bounding_pairs_enclose_the_exact_hull(A: np.ndarray) -> None:
    box = Box(np.array([1.0, 2.0]), np.array([1.1, 2.2]))
    env = reach(_linear(A), box, 2.0, strategy="hybrid_bounding", tol=1e-10)
    assert env.diagnostics["bounding_set_steps"] > 0 and env.diagnostics["mode0_set_steps"] == 0
    lo, hi = _exact_hull(A, box, float(env.t1[-1]))
    assert np.all(env.end_lo[-1] <= lo + 1e-12) and np.all(hi <= env.end_hi[-1] + 1e-12)
    np.testing.assert_allclose(env.end_lo[-1], lo, atol=1e-8)  # 2-D: the vertex rule is exact
    np.testing.assert_allclose(env.end_hi[-1], hi, atol=1e-8)


def test_apriori_enclosure_holds_the_flow() -> None:
    def rhs(c):
        x, y = c
        return (y, -1.0 * x - 0.1 * y)

    lo = np.array([[1.0, 0.0], [0.0, -1.0]])
    hi = lo + 0.05
    b_lo, b_hi, ok = apriori_enclosure(rhs, lo, hi, 0.2)
    assert ok.all()
    for k in range(2):
        for z0 in itertools.product(*zip(lo[k], hi[k])):
            sol = solve_ivp(lambda t, z: [z[1], -z[0] - 0.1 * z[1]], (0, 0.2), z0, rtol=1e-11,
                            atol=1e-13, dense_output=True)
            zz = sol.sol(np.linspace(0, 0.2, 21)).T
            assert np.all(zz >= b_lo[k] - 1e-12) and np.all(zz <= b_hi[k] + 1e-12)


def _two_fields(z):
    x, y = z
    return (-8.0 * x + y, -1.0 * x), (-8.0 * x - y, 0.5 - x)


def test_face_wise_apriori_box_holds_every_switching_sequence() -> None:
    """The differential inclusion ``z' in hull{f_1(z), f_2(z)}`` (a contracting ``x``): the
    face-wise box holds solutions that switch at random instants, and the decay of ``x`` read
    at its bounds keeps it narrower than the whole-box Picard enclosure."""
    def rhs(c):
        f1, f2 = _two_fields(c)
        return tuple(a.hull(b) for a, b in zip(f1, f2))

    h = 0.1
    lo = np.array([[0.2, -0.3], [-0.1, 0.4]])
    hi = lo + np.array([[0.05, 0.02], [0.01, 0.1]])
    b_lo, b_hi, ok = apriori_faces(rhs, lo, hi, h)
    p_lo, p_hi, p_ok = apriori_enclosure(rhs, lo, hi, h)
    assert ok.all() and p_ok.all()
    assert np.all(b_hi[:, 0] - b_lo[:, 0] < p_hi[:, 0] - p_lo[:, 0])
    rng = np.random.default_rng(3)
    for k in range(2):
        starts = list(itertools.product(*zip(lo[k], hi[k]))) + list(rng.uniform(lo[k], hi[k], (6, 2)))
        for z0 in starts:
            for _ in range(8):
                z, t = np.array(z0, float), 0.0
                while t < h:
                    dt = min(h - t, rng.uniform(0.001, 0.02))
                    mode = rng.integers(2)
                    sol = solve_ivp(lambda s, w: list(_two_fields(w)[mode]), (0, dt), z, rtol=1e-11, atol=1e-13,
                                    dense_output=True)
                    zz = sol.sol(np.linspace(0, dt, 5)).T
                    assert np.all(zz >= b_lo[k] - 1e-12) and np.all(zz <= b_hi[k] + 1e-12), (k, z0, t)
                    z, t = sol.y[:, -1], t + dt


# ---- docs/seed000_001.md §0.5 / §0.7: attraction in offset-point coordinates

GOAL = (10.0, 0.0)
K, L1 = 0.5, 0.15


def _attraction_system() -> VerifiableSystem:
    def field(w, p, xp):
        return lc.attraction_field_offset(*w, p["gx"], p["gy"], p["K"], p["l1"], xp)

    return VerifiableSystem(("x_P", "y_P", "theta"), (Mode("attraction", field),), (), "attraction",
                            {"gx": GOAL[0], "gy": GOAL[1], "K": K, "l1": L1})


def test_offset_point_bounds_equal_the_exact_exponential() -> None:
    """docs/seed000_001.md §0.7 check 5: the x_P and y_P bounds are x_T + ([x_P0] - x_T) e^(-K t)."""
    box = Box(np.array([0.1, -0.35, -0.02]), np.array([0.2, -0.3, 0.02]))
    env = reach(_attraction_system(), box, 5.0, tol=1e-8)
    e = np.exp(-K * env.t1)
    for j, target in ((0, GOAL[0]), (1, GOAL[1])):
        np.testing.assert_allclose(env.end_lo[:, j], target + (box.lo[j] - target) * e, atol=1e-9)
        np.testing.assert_allclose(env.end_hi[:, j], target + (box.hi[j] - target) * e, atol=1e-9)


def test_heading_bounds_are_the_corner_trajectories() -> None:
    """With determinate signs the vertex rule follows real (corner) trajectories."""
    box = Box(np.array([0.1, -0.35, 0.05]), np.array([0.2, -0.3, 0.1]))
    system = _attraction_system()
    env = reach(system, box, 1.0, tol=1e-9)
    assert env.diagnostics["mode0_set_steps"] == 0
    p = system.parameters
    th = []
    for z0 in itertools.product(*zip(box.lo, box.hi)):
        sol = solve_ivp(lambda t, w: lc.attraction_field_offset(*w, p["gx"], p["gy"], p["K"], p["l1"], nxp),
                        (0, float(env.t1[-1])), z0, rtol=1e-12, atol=1e-14)
        th.append(sol.y[2, -1])
    assert env.end_lo[-1, 2] <= min(th) + 1e-12 and max(th) <= env.end_hi[-1, 2] + 1e-12
    np.testing.assert_allclose([env.end_lo[-1, 2], env.end_hi[-1, 2]], [min(th), max(th)], atol=1e-7)


def _determinate(face: np.ndarray) -> bool:
    """sin and cos keep their signs on [face[0], face[1]] (the partials (K/l1) sin theta and
    -(K/l1) cos theta of docs/seed000_001.md §0.5)."""
    lo, hi = face
    k_sin = np.floor(hi / np.pi) - np.ceil(lo / np.pi)  # multiples of pi inside
    k_cos = np.floor(hi / np.pi - 0.5) - np.ceil(lo / np.pi - 0.5)
    return k_sin < 0 and k_cos < 0


def test_mode0_is_entered_exactly_on_sign_ambiguous_steps() -> None:
    """docs/seed000_001.md §0.7 check 4: theta crosses 0, so sin theta changes sign on the theta faces."""
    box = Box(np.array([0.0, -1.0, -0.3]), np.array([0.05, -0.95, -0.25]))
    env = reach(_attraction_system(), box, 1.5, record=True, tol=1e-7)
    used = np.concatenate([r.used_bounding for r in env.records])
    faces = [(r.lower_faces[i, 2], r.upper_faces[i, 2]) for r in env.records for i in range(r.used_bounding.size)]
    expected = np.array([_determinate(lf) and _determinate(uf) for lf, uf in faces])
    assert (~used).any() and used.any()  # both kinds of steps occur
    np.testing.assert_array_equal(used, expected)
    _, bad = envelope_violations(_attraction_system(), box, env, random=4)
    assert not bad, bad[:3]


def test_uncertain_gain_is_enclosed() -> None:
    system = _attraction_system()
    box = Box(np.array([0.1, 0.3, 0.0]), np.array([0.15, 0.35, 0.05]))
    params = {"K": (0.45, 0.55)}
    env = reach(system, box, 2.0, params=params)
    e_fast, e_slow = np.exp(-0.55 * env.t1[-1]), np.exp(-0.45 * env.t1[-1])
    # x_P < x_T: the slowest gain keeps the lower bound lowest
    assert env.end_lo[-1, 0] <= GOAL[0] + (box.lo[0] - GOAL[0]) * e_slow + 1e-12
    assert env.end_hi[-1, 0] >= GOAL[0] + (box.hi[0] - GOAL[0]) * e_fast - 1e-12
    count, bad = envelope_violations(system, box, env, params=params, random=6)
    assert count >= 16 and not bad, bad[:3]


def test_doubleton_carries_a_box_through_a_collapsing_flow() -> None:
    """A flow that collapses one direction (eigenvectors far from orthogonal) maps a box to a
    flat zonotope: QR coordinates wrap it (heights about 1.45 and 1.7 times the exact hull's),
    a doubleton carries the box through ``C`` and encloses the exact hull."""
    V = np.array([[1.0, 0.0, 1.0], [0.3, 1.0, 0.8], [0.0, 0.5, 1.0]])
    A = V @ np.diag([-0.1, -0.3, -5.0]) @ np.linalg.inv(V)

    def system(doubleton: bool) -> VerifiableSystem:
        def field(z, p, xp):
            return tuple(sum(A[i, j] * z[j] for j in range(3)) for i in range(3))

        return VerifiableSystem(("x", "y", "z"), (Mode("m", field, doubleton=doubleton),), (), "m", {})

    box = Box(np.array([1.0, -0.2, 0.3]), np.array([1.2, 0.1, 0.5]))
    ratios = {}
    for doubleton in (False, True):
        env = reach(system(doubleton), box, 2.0, strategy="taylor", tol=1e-7)
        lo, hi = _exact_hull(A, box, float(env.t1[-1]))
        assert np.all(env.end_lo[-1] <= lo + 1e-12) and np.all(hi <= env.end_hi[-1] + 1e-12)
        ratios[doubleton] = (env.end_hi[-1] - env.end_lo[-1]) / (hi - lo)
    assert ratios[False].max() > 1.4
    np.testing.assert_allclose(ratios[True], 1.0, atol=1e-5)


def test_bounding_field_once_per_distinct_vertex_equals_every_vertex() -> None:
    """The bounding systems evaluate the field once per distinct vertex of a set: each bound
    gets, bit for bit, the field's component at its own vertex (intervals and Taylor series,
    batches stacked as the integrator stacks them)."""
    from hybridnav.verify import IVal, Jet
    from hybridnav.verify import interval_namespace as ixp
    from hybridnav.verify._bounding import bounding_rhs

    def rhs(z):
        return (ixp.cos(z[2]) * z[0] - 0.3 * z[1], z[0] * z[1] + 1.0, ixp.sin(z[0] - z[2]))

    rng = np.random.default_rng(5)
    N, d = 7, 3
    take_lower = rng.random((N, 2, d, d)) < 0.5
    take_lower[:3] = take_lower[:3, :1]  # some entries with every bound at one vertex
    field = bounding_rhs(rhs, take_lower)
    lo = rng.normal(size=(2 * N, 2 * d))
    hi = lo + rng.random((2 * N, 2 * d)) * 0.1
    comps = [IVal.raw(lo[:, k].copy(), hi[:, k].copy()) for k in range(2 * d)]
    jets = Jet.variables(lo, hi, duals=False)
    jets = tuple(j.extended(0.1 * j.lo[0], 0.1 * j.hi[0] + 0.01) for j in jets)  # order 1
    for c in (comps, jets):
        got = field(c)
        for f in range(2):
            for i in range(d):
                for b in range(2 * N):
                    n = b % N
                    vertex = [c[j if take_lower[n, f, i, j] else d + j] for j in range(d)]
                    if isinstance(c[0], Jet):
                        vertex = [Jet(v.lo[:, b:b + 1], v.hi[:, b:b + 1]) for v in vertex]
                        want = rhs(vertex)[i]
                        g = got[f * d + i]
                        assert np.array_equal(g.lo[:, b:b + 1], want.lo) and np.array_equal(g.hi[:, b:b + 1], want.hi)
                    else:
                        vertex = [IVal.raw(v.lo[b:b + 1], v.hi[b:b + 1]) for v in vertex]
                        want = rhs(vertex)[i]
                        g = got[f * d + i]
                        assert g.lo[b] == want.lo[0] and g.hi[b] == want.hi[0]
