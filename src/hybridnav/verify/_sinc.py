"""``sinc`` on intervals and interval Taylor series (the tracking law's ``sin(theta~)/theta~``).

``xp.sinc(y)`` is NumPy's normalised ``sin(pi y) / (pi y)``; here ``g(x) = sin(x) / x`` (``g(0) =
1``) with ``x = pi y``. ``g`` is entire, even, and decreasing in ``|x|`` on ``[0, X1]``
(``X1 = 4.4934...``, its first extremum); its derivatives are
``g^(j)(x) = int_0^1 s^j cos^(j)(s x) ds``, so ``|g^(j)| <= 1 / (j + 1)`` everywhere.

- Values on an interval: the exact range from the monotonicity where ``|x| <= 4.49``, else
  ``sin(x) / x`` on intervals off 0, intersected with the global range ``[-0.2173, 1]``.
- Derivatives on an interval ``X``: the mean-value form ``g^(j)(m) +- rad(X) / (j + 2)`` around
  the midpoint ``m`` (``|g^(j+1)| <= 1 / (j + 2)``), intersected with ``+- 1 / (j + 1)``; the
  point values ``g^(j)(m)`` from the power series ``sum_k (-1)^k m^n / (n! (2k + 1))``,
  ``n = 2k - j``, in binary64 with a rounding bound ``1e-13 e^|m|`` (the terms' absolute sum is
  at most ``e^|m|`` and about 70 roundings touch each term: ``70 u e^|m|`` with ``u = 2^-53``
  is below ``1e-14 e^|m|``) plus the series' tail.
- A Taylor series ``g(a(t))``: with ``a(t) = a_0 + delta(t)`` (``delta(0) = 0``),
  ``g(a) = sum_(j <= K) g^(j)(a_0) delta^j / j!`` is exact to order ``K`` (``delta^j`` starts at
  ``t^j``), evaluated by Horner in ``delta`` with dual-number constants
  ``(g^(j)(a_0), g^(j+1)(a_0) a_0')``.
"""

from __future__ import annotations

import math

import numpy as np

from hybridnav.verify._interval import IVal, unary
from hybridnav.verify._jet import Jet, _chain

__all__ = ["interval_sinc", "jet_sinc", "sinc_derivatives"]

_MONOTONE = 4.49        # g decreases in |x| on [0, 4.4934...]
_G_MIN = -0.21723362821122166  # the global minimum of g (at |x| = 4.4934...)
_SERIES_MAX = 8.0       # beyond, derivatives take the global bound
_TERMS = 40             # series terms: the tail at |m| <= 8 is below 8^40 / 40! < 1e-11


def _point_derivatives(m: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """``g^(j)(m)`` for ``j = 0..order`` (shape ``(order + 1, B)``) and a bound of their error."""
    m = np.asarray(m, dtype=float)
    out = np.zeros((order + 1,) + m.shape)
    for j in range(order + 1):
        k0 = (j + 1) // 2
        n0 = 2 * k0 - j
        power = np.ones_like(m) if n0 == 0 else m.copy()  # m^n / n! for n = n0 (0 or 1)
        total = np.zeros_like(m)
        for k in range(k0, k0 + _TERMS):
            n = 2 * k - j
            if k > k0:
                power = power * m * m / ((n - 1) * n)
            total = total + (-1.0) ** k * power / (2 * k + 1)
        out[j] = total
    a = np.abs(m)
    n_last = 2 * _TERMS - order
    tail = a ** max(n_last, 0) / math.factorial(max(n_last, 0)) * 2.0
    return out, 1e-13 * np.exp(a) + tail


def sinc_derivatives(lo: np.ndarray, hi: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Enclosures of ``g^(j)`` over ``[lo, hi]``, ``j = 0..order``.

    Parameters
    ----------
    lo, hi : ndarray of shape (B,)
    order : int

    Returns
    -------
    lo, hi : ndarray of shape (order + 1, B)
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    m = 0.5 * lo + 0.5 * hi
    rad = np.maximum(hi - m, m - lo)
    rad = np.nextafter(rad, np.inf)
    values, err = _point_derivatives(np.where(np.abs(m) <= _SERIES_MAX, m, 0.0), order)
    j = np.arange(order + 1, dtype=float).reshape(-1, 1)
    spread = rad / (j + 2.0) + err
    out_lo = np.nextafter(values - spread, -np.inf)
    out_hi = np.nextafter(values + spread, np.inf)
    bound = np.nextafter(1.0 / (j + 1.0), np.inf)
    far = ~(np.abs(m) <= _SERIES_MAX) | ~np.isfinite(rad)
    out_lo = np.where(far, -bound, np.maximum(out_lo, -bound))
    out_hi = np.where(far, bound, np.minimum(out_hi, bound))
    value = interval_sinc(IVal.raw(lo, hi))
    out_lo[0] = np.maximum(out_lo[0], value.lo)
    out_hi[0] = np.minimum(out_hi[0], value.hi)
    return out_lo, out_hi


def _point_sinc(p: np.ndarray) -> IVal:
    """``sin(p) / p`` on points ``p > 0`` (crival, outward rounded)."""
    point = IVal.raw(p, p)
    return unary("sin", point) / point


def interval_sinc(x: IVal) -> IVal:
    """The range of ``g(x) = sin(x) / x`` over intervals ``x`` (exact where ``|x| <= 4.49``)."""
    lo = np.asarray(x.lo, dtype=float)
    hi = np.asarray(x.hi, dtype=float)
    far = np.maximum(np.abs(lo), np.abs(hi))
    near = np.where((lo <= 0.0) & (hi >= 0.0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    safe_far = np.where((far > 0.0) & (far <= _MONOTONE), far, 1.0)
    safe_near = np.where(near > 0.0, near, 1.0)
    low = np.where(far == 0.0, 1.0, _point_sinc(safe_far).lo)
    high = np.where(near == 0.0, 1.0, np.minimum(_point_sinc(safe_near).hi, 1.0))
    monotone = far <= _MONOTONE
    out_lo = np.where(monotone, low, _G_MIN - 1e-12)
    out_hi = np.where(monotone, high, 1.0)
    away = ~monotone & (near > 0.0)  # beyond the monotone part and off 0: sin(x) / x directly
    if np.any(away):
        xa = IVal.raw(np.where(away, lo, 1.0), np.where(away, hi, 1.0))
        quotient = unary("sin", xa) / xa
        out_lo = np.where(away, np.maximum(out_lo, quotient.lo), out_lo)
        out_hi = np.where(away, np.minimum(out_hi, quotient.hi), out_hi)
    return IVal.raw(np.asarray(out_lo, float), np.asarray(out_hi, float))


def jet_sinc(a: Jet) -> Jet:
    """``g(a(t))`` of a Taylor series (see the module notes)."""
    K = a.order
    a0 = (a.lo[0], a.hi[0])  # (B, D): value and dual parts
    glo, ghi = sinc_derivatives(a.lo[0, :, 0], a.hi[0, :, 0], K + 1)
    delta = Jet(a.lo.copy(), a.hi.copy())
    delta.lo[0] = 0.0
    delta.hi[0] = 0.0

    def constant(j: int) -> Jet:
        lo = np.zeros_like(a.lo)
        hi = np.zeros_like(a.hi)
        value = (glo[j][:, None], ghi[j][:, None])
        slope = (glo[j + 1][:, None], ghi[j + 1][:, None])
        lo[0], hi[0] = _chain(value, slope, a0)
        return Jet(lo, hi)

    out = constant(K)
    for j in range(K - 1, -1, -1):
        out = constant(j) + (delta / float(j + 1)) * out
    return out
