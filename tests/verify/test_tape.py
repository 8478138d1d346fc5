"""Interval tapes: a recorded evaluation replayed over new batches equals the plain evaluation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridnav.verify import Box, IVal, Jet, NotSmooth, reach, reactive_limit_cycle_system
from hybridnav.verify import interval_namespace as ixp
from hybridnav.verify import _tape
from hybridnav.verify._interval import PI


def _law(z, p=None):
    """Every traced operation: arithmetic with constants (Python floats, 0-d intervals),
    comparisons and their logic, undecided ``where``, kinks of ``minimum``/``maximum``/``abs``,
    divisions by intervals holding 0, crival functions, ``atan2`` and ``wrap_angle``."""
    x, y, t = z
    c = IVal.raw(np.asarray(0.25), np.asarray(0.5))
    near = (x > 0.1) & ~(y <= -0.2) | (t == 0.0)
    a = ixp.where(near, x * y - 1.0 / t, ixp.sqrt(abs(x) + 1.0))
    b = ixp.minimum(x - y, c * t) + ixp.maximum(2.0 - x, y**2)
    d = ixp.atan2(y + 3.0, x + 2.5) + ixp.sin(t) * ixp.cos(x) - ixp.exp(y / 4.0) + ixp.tanh(x)
    e = ixp.wrap_angle(t * 2.0) - PI + ixp.where(x >= y, 1.0 - x, x / (y - 0.5))
    return a, b, d, e


def _boxes(rng: np.random.Generator, n: int, scale: float = 1.0, span: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    c = rng.uniform(-span, span, (n, 3))
    r = rng.uniform(0.0, scale, (n, 3)) * (rng.random((n, 3)) < 0.8)  # some point intervals
    c[rng.random(n) < 0.1, 2] = 0.0  # divisions by intervals holding 0, t == 0 decided
    return c - r, c + r


def _plain(fn, lo, hi):
    return fn([IVal.raw(lo[:, k].copy(), hi[:, k].copy()) for k in range(lo.shape[1])])


def _same(a, b) -> bool:
    """Equal ends (NaN equal to NaN; the sign of a zero end aside)."""
    a_lo, a_hi = np.broadcast_arrays(np.asarray(a.lo, float), np.asarray(a.hi, float))
    return np.array_equal(a_lo, b.lo, equal_nan=True) and np.array_equal(a_hi, b.hi, equal_nan=True)


def test_replay_equals_the_plain_evaluation_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    tape, first, why = _tape.record(_law, *_boxes(rng, 8, 0.01, 1.0))
    assert tape is not None, why
    replays = guarded = 0
    for k in range(40):
        lo, hi = _boxes(rng, 25, 0.3, 1.6 if k % 4 == 0 else 1.2)  # (2 t beyond pi: the guard)
        ref = _plain(_law, lo, hi)
        out = tape(lo, hi)
        if out is None:  # a guard: atan2 across its cut or wrap_angle beyond ±pi somewhere
            guarded += 1
            continue
        replays += 1
        assert all(_same(r, IVal.raw(*o)) for r, o in zip(ref, out))
    assert replays > 10 and guarded > 0  # both paths were exercised


def test_dual_replay_equals_the_taylor_series_of_order_zero() -> None:
    def law(z):  # (no where: its undecided rows have no derivatives; no wrap_angle: no kink there)
        x, y, t = z
        return (ixp.minimum(x * y, t - 1.0) / (y + 4.0) + ixp.atan2(y + 3.0, x + 2.5) * ixp.sqrt(t * t + 1.0)
                - abs(x - 2.0) + ixp.exp(ixp.sin(t) - ixp.cos(y)) * ixp.tanh(x),)

    rng = np.random.default_rng(2)
    tape, _, why = _tape.record(law, *_boxes(rng, 6, 0.01))
    assert tape is not None, why
    compared = refused = 0
    for k in range(40):
        lo, hi = _boxes(rng, 6, 0.5 if k % 4 == 0 else 0.02)  # (wide boxes: kinks inside)
        out = tape.dual(lo, hi)
        try:
            (ref,) = law(Jet.variables(lo, hi, duals=True))
        except NotSmooth:
            assert out is None  # the replay refuses where the series has no derivative
            refused += 1
            continue
        assert out is not None
        (g_lo, g_hi), = out
        assert np.array_equal(ref.lo[0], g_lo.T, equal_nan=True) and np.array_equal(ref.hi[0], g_hi.T, equal_nan=True)
        compared += 1
    assert compared > 10 and refused > 0


def test_order_one_replay_equals_the_taylor_series_of_a_flow() -> None:
    """Coefficient 1 on series of order 1 (a Lie derivative's): kinks give the Clarke hull, an
    undecided ``where`` NaN, as the series give them."""
    def law(z):
        x, y, t = z
        return (ixp.minimum(x * y, t - 1.0) / (y + 4.0) + ixp.atan2(y + 3.0, x + 2.5) * ixp.sqrt(t * t + 1.0)
                - abs(x - 0.2) + ixp.exp(ixp.sin(t) - ixp.cos(y)) * ixp.tanh(x) + ixp.where(x > y, 2.0 * x, y),)

    rng = np.random.default_rng(6)
    tape, _, why = _tape.record(law, *_boxes(rng, 6, 0.01))
    assert tape is not None, why
    kinks = 0
    for k in range(30):
        lo, hi = _boxes(rng, 6, 0.5 if k % 3 == 0 else 0.02)
        rate = rng.uniform(-2.0, 2.0, (6, 3))
        c_lo, c_hi = np.stack([lo, rate - 0.1]), np.stack([hi, rate + 0.1])
        (ref,) = law(tuple(Jet(c_lo[:, :, j, None].copy(), c_hi[:, :, j, None].copy()) for j in range(3)))
        (m_lo, m_hi), = tape.series1(c_lo, c_hi)
        assert np.array_equal(ref.lo[:, :, 0], m_lo, equal_nan=True) and np.array_equal(ref.hi[:, :, 0], m_hi, equal_nan=True)
        kinks += int(np.any((lo[:, 0] < 0.2) & (hi[:, 0] > 0.2)))
    assert kinks > 0


def test_reading_the_ends_leaves_no_tape() -> None:
    def law(z):
        x, y, _ = z
        return (x * 2.0 + IVal.raw(np.maximum(y.lo, 0.0), np.maximum(y.hi, 0.0)),)

    lo, hi = _boxes(np.random.default_rng(3), 5)
    tape, (m,), why = _tape.record(law, lo, hi)
    assert tape is None and "reads" in why
    assert _same(m, law(_plain(lambda z: z, lo, hi))[0])  # the recording run's values are the plain ones


def test_batch_constants_that_are_not_tracers_leave_no_tape() -> None:
    other = IVal.raw(np.arange(5.0), np.arange(5.0) + 1.0)  # a batch array (a value of the data)

    tape, _, why = _tape.record(lambda z: (z[0] + other,), *_boxes(np.random.default_rng(4), 5))
    assert tape is None and "batch" in why


def test_tape_cache_falls_back_where_a_guard_fails() -> None:
    cache = _tape.TapeCache()
    rng = np.random.default_rng(5)
    lo, hi = _boxes(rng, 4, 0.0, 1.0)
    cache.evaluate("k", _law, lo, hi)
    assert isinstance(cache.tapes["k"], _tape.Tape)
    lo[:, 2], hi[:, 2] = 1.5, 1.7  # wrap_angle(2 t) beyond pi: the plain path
    out = cache.evaluate("k", _law, lo, hi)
    assert all(_same(r, o) for r, o in zip(_plain(_law, lo, hi), out))
    assert cache.stats["plain"] == 1


@pytest.mark.parametrize("n_split", [1, 4])
def test_reach_envelope_is_the_same_without_tapes(n_split: int, monkeypatch: pytest.MonkeyPatch) -> None:
    system = reactive_limit_cycle_system((10.0, 0.0), [(5.0, 0.3, 0.5)], robot_radius=0.2, d_detect=1.0,
                                         goal_radius=0.3)
    box = Box.around((4.0, 0.0, 0.0), (0.05, 0.05, 0.02))  # (crosses into avoidance at once)
    with_tapes = reach(system, box, 0.2, n_split=n_split)
    monkeypatch.setattr(_tape.TapeCache, "RETRIES", 0)  # nothing recorded: the plain evaluations
    plain = reach(system, box, 0.2, n_split=n_split)
    assert with_tapes.complete and plain.complete
    for name in ("lo", "hi", "end_lo", "end_hi"):
        assert np.array_equal(getattr(with_tapes, name), getattr(plain, name)), name
    assert math.isfinite(float(np.max(with_tapes.hi)))
