"""Compiled products of batched Taylor models (:meth:`~._taylor_model.TaylorModel._times`).

:func:`product_sums` forms, for the coefficients ``a, b`` (N, K1, M) of two truncated time
series of degree-2 polynomials, the Cauchy products ``Q[n, t, i, j] = sum_(k<=t) a[n, k, i]
b[n, t - k, j]`` and sums them by the class of the monomial pair ``(i, j)``: kept (degree <= 2,
into the coefficient of their product monomial), of degree 3-4 ranging over [-1, 1] or over
[0, 1]; with each sum, the sum of the absolute values of its terms, which bounds its rounding.
It is the NumPy path's matrix products (``Q @ keep``, ``|Q| @ over_sym``, ...) as loops, without
the (N, P, M, M) intermediates; the rounding bounds are computed from these sums alike.
"""

from __future__ import annotations

import numpy as np

from hybridnav._numba import jit

__all__ = ["product_sums"]


@jit()
def product_sums(a: np.ndarray, b: np.ndarray, kind: np.ndarray, target: np.ndarray):
    """Sums of the products of two batches of series of polynomials.

    Parameters
    ----------
    a, b : ndarray of float64, shape (N, K1, M)
    kind : ndarray of int64, shape (M, M)
        0: the product monomial has degree <= 2 (kept), 1: degree 3-4 ranging over [-1, 1],
        2: degree 3-4 ranging over [0, 1] (even).
    target : ndarray of int64, shape (M, M)
        The kept product monomial's index (where ``kind == 0``).

    Returns
    -------
    c, c_abs : ndarray of shape (N, K1, M)
        The kept coefficients and the absolute sums of their terms.
    o_sym, o_hi, o_lo, o_abs : ndarray of shape (N, K1)
        Over the degree-3-4 pairs: the sum of ``|Q|`` of the symmetric ones, of the positive and
        of the negative ``Q`` of the even ones, and the absolute sum of all their terms.
    """
    N, K1, M = a.shape
    c = np.zeros((N, K1, M))
    c_abs = np.zeros((N, K1, M))
    o_sym = np.zeros((N, K1))
    o_hi = np.zeros((N, K1))
    o_lo = np.zeros((N, K1))
    o_abs = np.zeros((N, K1))
    for n in range(N):
        for t in range(K1):
            for i in range(M):
                for j in range(M):
                    q = 0.0
                    aq = 0.0
                    for k in range(t + 1):
                        v = a[n, k, i] * b[n, t - k, j]
                        q += v
                        aq += abs(v)
                    kd = kind[i, j]
                    if kd == 0:
                        g = target[i, j]
                        c[n, t, g] += q
                        c_abs[n, t, g] += aq
                    else:
                        o_abs[n, t] += aq
                        if kd == 1:
                            o_sym[n, t] += abs(q)
                        elif q > 0.0:
                            o_hi[n, t] += q
                        else:
                            o_lo[n, t] += q
    return c, c_abs, o_sym, o_hi, o_lo, o_abs
