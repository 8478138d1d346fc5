"""Guard margins on boxes: the mean-value enclosure and the contraction onto the zero level.

Both are checked against the margin evaluated in floating point at sampled points of the box (a
point on the zero level is found by bisection along one coordinate), on the seed-000 guards in
the charts the verifier uses: the avoidance exit (near-tangent) in the limit-cycle chart, the
avoidance entry in the limit-cycle chart and the exit again in attraction's polar chart.
"""

from __future__ import annotations

import numpy as np
import pytest

from hybridnav.verify import IVal, reactive_limit_cycle_system
from hybridnav.verify._reach import _convert, _Edge, _Model
from hybridnav.xp import numpy_namespace as nxp

GOAL = (10.0, 0.0)
SYSTEM = reactive_limit_cycle_system(GOAL, [(5.0, 0.3, 0.5)], robot_radius=0.2, d_detect=1.0)
RNG = np.random.default_rng(7)


def _edge(reason: str, source: str) -> _Edge:
    fixed = {k: IVal(v) for k, v in SYSTEM.parameters.items()}
    models = {m.name: _Model(SYSTEM, m, fixed, ()) for m in SYSTEM.modes}
    k, tr = next((k, tr) for k, tr in enumerate(SYSTEM.transitions)
                 if tr.reason == reason and tr.source == source)
    return _Edge(k, tr, SYSTEM, models[tr.source]), models


def _float_margin(edge: _Edge, z, p) -> np.ndarray:
    m = None
    for _, part in edge.parts:
        v = np.asarray(part(tuple(z), p, nxp), dtype=float)
        m = v if m is None else np.minimum(m, v)
    return m


def _exit_state() -> np.ndarray:
    """The benchmark trajectory's state at its return to attraction, in the limit-cycle chart."""
    from hybridnav.verify import simulate_hybrid

    tr = simulate_hybrid(SYSTEM, [2.0, 0.0, 0.0], 5.0)
    t_exit = next(t for t, _, to, _ in tr.events if to == "attraction")
    z = tr.states(np.array([t_exit]))[0]
    chart = SYSTEM.mode("avoidance:0:ccw").chart
    return np.array(chart.to_chart(tuple(z), dict(SYSTEM.parameters), nxp), dtype=float)


EXIT = _exit_state()


def _boxes_near_exit(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes in (r, phi, theta_e) about obstacle 0 (ccw) around the (near-tangent) exit."""
    c = EXIT + RNG.uniform(-1.0, 1.0, (n, 3)) * np.array([0.001, 0.01, 0.005])
    half = RNG.uniform(0.2, 1.0, (n, 1)) * np.array([0.002, 0.02, 0.01])
    return c - half, c + half


CASES = [("obstacle_cleared", "avoidance:0:ccw", "avoidance:0:ccw"),
         ("obstacle_cleared", "avoidance:0:ccw", "attraction")]


@pytest.mark.parametrize("reason, source, chart_of", CASES)
def test_centred_margin_holds_sampled_values(reason, source, chart_of) -> None:
    edge, models = _edge(reason, source)
    model = models[chart_of]
    lo, hi = _boxes_near_exit(40)
    if chart_of != source:  # the same boxes expressed in the other chart (interval image)
        o = _convert(models[source].to_output, lo, hi)
        lo, hi = _convert(model.from_output, *o)
    enc = edge.centred(lo, hi, None, model)
    nat = edge.on_chart_boxes(lo, hi, None, model)
    assert np.all(enc.lo >= nat.lo) and np.all(enc.hi <= nat.hi)
    assert np.mean(enc.hi - enc.lo < 0.9 * (nat.hi - nat.lo)) > 0.5  # the guard is flattish here
    for b in range(lo.shape[0]):
        pts = RNG.uniform(lo[b], hi[b], (300, 3))
        m = _float_margin(edge, model.mode.chart.from_chart(tuple(pts.T), dict(SYSTEM.parameters), nxp),
                          dict(SYSTEM.parameters))
        assert np.all((m >= enc.lo[b] - 1e-12) & (m <= enc.hi[b] + 1e-12))


def test_margins_with_end_boxes_are_those_of_separate_calls() -> None:
    """centred_with_end (one natural and one gradient evaluation on enclosures and end boxes)
    gives what centred gives on each batch, bit for bit: with the end boxes near the zero
    level too, and with a box across a kink of the margin's min (no gradient for that batch)."""
    edge, _ = _edge("obstacle_cleared", "avoidance:0:ccw")
    lo, hi = _boxes_near_exit(30)
    shift = np.array([0.0005, 0.004, 0.002])
    cases = [(lo, hi, lo + shift, hi + shift), (lo, hi, lo + 10 * shift, hi + 10 * shift)]
    wide_lo, wide_hi = lo.copy(), hi.copy()
    wide_lo[0], wide_hi[0] = lo[0] - np.array([0.2, 0.5, 0.2]), hi[0] + np.array([0.2, 0.5, 0.2])
    cases += [(wide_lo, wide_hi, lo + shift, hi + shift), (lo, hi, wide_lo, wide_hi)]
    for a_lo, a_hi, b_lo, b_hi in cases:
        m, m_end = edge.centred_with_end(a_lo, a_hi, b_lo, b_hi)
        want = edge.centred(a_lo, a_hi)
        idx = np.flatnonzero(want.hi > 0.0)
        want_end = edge.centred(b_lo[idx], b_hi[idx])
        assert idx.size
        for got, ref in ((m, want), (m_end, want_end)):
            assert np.array_equal(got.lo, ref.lo) and np.array_equal(got.hi, ref.hi)


def _zero_points(edge: _Edge, model: _Model, lo: np.ndarray, hi: np.ndarray, k: int,
                 count: int) -> np.ndarray:
    """Points of the box on the margin's zero level: random in the other coordinates, bisection
    along coordinate ``k`` where the margin changes sign between the faces."""
    p = dict(SYSTEM.parameters)
    pts = RNG.uniform(lo, hi, (count, 3))
    a, b = pts.copy(), pts.copy()
    a[:, k], b[:, k] = lo[k], hi[k]

    def m(w: np.ndarray) -> np.ndarray:
        return _float_margin(edge, model.mode.chart.from_chart(tuple(w.T), p, nxp), p)

    ma, mb = m(a), m(b)
    sel = np.sign(ma) != np.sign(mb)
    a, b, ma = a[sel], b[sel], ma[sel]
    for _ in range(60):
        mid = 0.5 * (a + b)
        mm = m(mid)
        same = np.sign(mm) == np.sign(ma)
        a[same], ma[same] = mid[same], mm[same]
        b[~same] = mid[~same]
    return 0.5 * (a + b)


@pytest.mark.parametrize("reason, source, chart_of", CASES)
def test_contraction_keeps_every_zero_of_the_margin(reason, source, chart_of) -> None:
    edge, models = _edge(reason, source)
    model = models[chart_of]
    lo, hi = _boxes_near_exit(40)
    if chart_of != source:
        o = _convert(models[source].to_output, lo, hi)
        lo, hi = _convert(model.from_output, *o)
    c_lo, c_hi, alive = edge.contract_to_zero(lo, hi, model)
    assert np.all(c_lo >= lo) and np.all(c_hi <= hi)
    found = 0
    shrunk = 0
    for b in range(lo.shape[0]):
        shrunk += np.any(c_hi[b] - c_lo[b] < 0.5 * (hi[b] - lo[b]))
        for k in range(3):
            z = _zero_points(edge, model, lo[b], hi[b], k, 60)
            found += z.shape[0]
            if z.shape[0]:
                assert alive[b], "a box holding zeros of the margin was dropped"
                assert np.all((z >= c_lo[b] - 1e-9) & (z <= c_hi[b] + 1e-9)), (b, k)
    assert found > 100 and shrunk > 0


def test_reactive_selection_hint_holds_wherever_the_reset_chooses() -> None:
    """The hint that replaces ``enter_avoidance``'s interval image: wherever the guard holds and
    the reset picks ``(i, direction)``, the hint's margin for it is >= 0 (so no real entry is
    dropped), and the avoided obstacle's ``obstacle_cleared`` margin is < 0 (the invariant exit
    hint: avoidance is entered only where it does not fire)."""
    from hybridnav.controllers.limit_cycle import influence_radius
    from hybridnav.controllers.reactive import ReactiveParams, blocking, cleared_margin, enter_avoidance
    from hybridnav.verify._reactive import reactive_hints

    rng = np.random.default_rng(4)
    circles = np.array([[4.0, 0.4, 0.5], [6.0, -0.5, 0.4], [5.0, 1.5, 0.6]])
    table = np.column_stack([circles, influence_radius(0.2, circles[:, 2], 0.3)])
    hints = reactive_hints(3, 1.5)
    params = ReactiveParams(10.0, 0.0, 0.1, 0.5, 0.15, 4.0, 0.4, 1.5, table)
    flat = {"goal_x": 10.0, "goal_y": 0.0}
    flat.update({f"obstacles[{i},{k}]": float(table[i, k]) for i in range(3) for k in range(4)})
    n = 20000
    x = (rng.uniform(0.0, 9.0, n), rng.uniform(-3.0, 3.0, n), rng.uniform(-np.pi, np.pi, n))
    holds = blocking(x, (), None, params) > 0
    index, direction = enter_avoidance(x, (), None, params)
    assert holds.sum() > 1000
    for i in range(3):
        for d in (1.0, -1.0):
            chosen = holds & (index == i) & (direction == d)
            if not chosen.any():
                continue
            sel = hints.selection("obstacle_blocking", (float(i), d))
            m = np.asarray(sel(x, flat, nxp)) * np.ones(n)
            assert np.all(m[chosen] >= 0.0), (i, d)
            z = (np.full(n, float(i)), np.full(n, d))
            assert np.all(np.asarray(cleared_margin(x, z, None, params))[chosen] < 0.0)
    assert hints.selection("obstacle_blocking", (-1.0, 0.0)) is False
