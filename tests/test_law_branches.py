"""``xp.cond`` and ``xp.all``: branches a law skips where it runs on floats, and early stops."""

from __future__ import annotations

import numpy as np
import pytest

from hybridnav.laws import law, lower, numpy_xp, scalar_xp, xp


@law
def _reciprocal(a, b):
    return 1.0 / a, b


@law
def _zero(a, b):
    return 0.0, -b


@law
def _safe_reciprocal(a, b):
    """``(1 / a, b)`` where ``a > 0``, else ``(0, -b)``."""
    return xp.cond(a > 0.0, _reciprocal, _zero, a, b)


@law
def _halvings(a, tol):
    """Halve ``a`` until it is below ``tol``, rows that are done frozen; count the halvings."""
    count = 0.0 * a
    for _ in range(60):
        done = a < tol
        if xp.all(done):
            break
        a = xp.where(done, a, 0.5 * a)
        count = count + xp.where(done, 0.0, 1.0)
    return count


def test_cond_on_arrays_selects_elementwise_from_both_branches():
    a = np.array([2.0, 0.0, -1.0])
    with np.errstate(divide="ignore"):
        first, second = _safe_reciprocal(a, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(first, [0.5, 0.0, 0.0])
    np.testing.assert_array_equal(second, [1.0, -2.0, -3.0])


def test_cond_on_floats_runs_only_the_branch_taken():
    lowered = lower(_safe_reciprocal, scalar_xp)
    assert lowered(2.0, 1.0) == (0.5, 1.0)
    assert lowered(0.0, 2.0) == (0.0, -2.0)  # 1 / 0 is never evaluated on floats
    with pytest.raises(ZeroDivisionError):
        lower(_reciprocal, scalar_xp)(0.0, 2.0)
    # the rewritten law keeps its file and line numbers
    code = lowered.__code__
    assert code.co_filename == _safe_reciprocal.__code__.co_filename
    assert code.co_firstlineno == _safe_reciprocal.__code__.co_firstlineno + 1  # the line after @law


def test_cond_lowered_to_numba_agrees():
    numba_xp = pytest.importorskip("hybridnav.laws").numba_xp
    import numba

    lowered = lower(_safe_reciprocal, numba_xp(), compile=numba.njit)
    assert lowered(2.0, 1.0) == (0.5, 1.0)
    assert lowered(0.0, 2.0) == (0.0, -2.0)


def test_all_stops_an_iteration_once_every_row_is_done():
    a = np.array([1.0, 8.0, 0.01])
    batched = _halvings(a, 0.1)
    np.testing.assert_array_equal(batched, [4.0, 7.0, 0.0])
    rows = [lower(_halvings, scalar_xp)(float(v), 0.1) for v in a]
    assert rows == batched.tolist()
    assert numpy_xp.all(np.array([True, True])) and not scalar_xp.all(False)
