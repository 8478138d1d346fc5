"""Compiled interval kernels (numba) for the hot paths of the verifier.

Rounding: every basic operation (``+ - * /``) is computed in IEEE binary64 round-to-nearest, which
is within half an ulp of the exact result, and each end is then moved one ulp outward
(``nextafter``, done on the bits: :func:`_dn`, :func:`_up`) — so the result encloses the exact
one. Results that are exact by construction are not moved: a product with an exact zero factor is 0, a sum with a zero term is the other term
(this keeps structurally zero partial derivatives exactly zero, which the sign tests of the
bounding method rely on). Transcendental functions are not computed here: their enclosures come
from crival (correctly rounded) and are passed in.

Each kernel has a plain NumPy/crival twin (the ``reference`` implementations in
:mod:`hybridnav.verify._jet` and :mod:`hybridnav.verify._interval`) that the tests compare with.

Layouts: interval arrays are pairs of float64 arrays ``(lo, hi)``; Jets are ``(K + 1, B, D)``
(Taylor order, batch, value + dual parts).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybridnav._numba import compiled, intrinsic, jit, prange

__all__ = [
    "elementwise",
    "imatmul",
    "jet_div",
    "jet_exp",
    "jet_mul",
    "jet_scale",
    "jet_sincos",
    "jet_sqrt",
    "jet_square",
    "jet_tanh",
]

_INF = np.inf

_jit = jit(nogil=True)
_pjit = jit(nogil=True, parallel=True)
_inline = jit(inline="always")


def _bitcast(source: str, target: str) -> Any:
    """The intrinsic reinterpreting the 64 bits of a ``source`` scalar as a ``target`` one."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic as numba_intrinsic

    llvm = {"float64": ir.DoubleType(), "int64": ir.IntType(64)}

    def bits(typingctx, x):
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], llvm[target])

        return getattr(types, target)(getattr(types, source)), codegen

    bits.__name__ = f"_{source}_as_{target}"
    return numba_intrinsic(bits)


_as_int = intrinsic(lambda: _bitcast("float64", "int64"))
_as_float = intrinsic(lambda: _bitcast("int64", "float64"))


@_inline
def _dn(x):
    """``nextafter(x, -inf)`` on the bits (NumPy's ``nextafter`` is a library call, about 10 ns,
    which was most of a kernel's time). The neighbours of a finite nonzero double are its bit
    pattern (sign and magnitude) with the magnitude one more or one less; a zero goes to the
    smallest subnormal, ``-inf`` and NaN stay."""
    if x != x or x == -_INF:
        return x
    if x == 0.0:
        return -5e-324
    i = _as_int(x)
    return _as_float(i + 1 if x < 0.0 else i - 1)


@_inline
def _up(x):
    """``nextafter(x, +inf)`` on the bits (see :func:`_dn`)."""
    if x != x or x == _INF:
        return x
    if x == 0.0:
        return 5e-324
    i = _as_int(x)
    return _as_float(i + 1 if x > 0.0 else i - 1)


@_inline
def _add(al, ah, bl, bh):
    lo = al + bl
    hi = ah + bh
    if al != 0.0 and bl != 0.0:
        lo = _dn(lo)
    if ah != 0.0 and bh != 0.0:
        hi = _up(hi)
    return lo, hi


@_inline
def _sub(al, ah, bl, bh):
    return _add(al, ah, -bh, -bl)


@_inline
def _pl(x, y):
    if x == 0.0 or y == 0.0:
        return 0.0
    return _dn(x * y)


@_inline
def _ph(x, y):
    if x == 0.0 or y == 0.0:
        return 0.0
    return _up(x * y)


@_inline
def _mul(al, ah, bl, bh):
    if math.isnan(al) or math.isnan(ah) or math.isnan(bl) or math.isnan(bh):
        return np.nan, np.nan
    if al >= 0.0 and bl >= 0.0:  # common sign cases: two products
        return _pl(al, bl), _ph(ah, bh)
    if ah <= 0.0 and bh <= 0.0:
        return _pl(ah, bh), _ph(al, bl)
    if al >= 0.0 and bh <= 0.0:
        return _pl(ah, bl), _ph(al, bh)
    if ah <= 0.0 and bl >= 0.0:
        return _pl(al, bh), _ph(ah, bl)
    lo = min(min(_pl(al, bl), _pl(al, bh)), min(_pl(ah, bl), _pl(ah, bh)))
    hi = max(max(_ph(al, bl), _ph(al, bh)), max(_ph(ah, bl), _ph(ah, bh)))
    return lo, hi


@_inline
def _sqr(al, ah):
    if math.isnan(al) or math.isnan(ah):
        return np.nan, np.nan
    if al >= 0.0:
        return _pl(al, al), _ph(ah, ah)
    if ah <= 0.0:
        return _pl(ah, ah), _ph(al, al)
    m = max(-al, ah)
    return 0.0, _ph(m, m)


@_inline
def _ql(x, y):
    if x == 0.0:
        return 0.0
    return _dn(x / y)


@_inline
def _qh(x, y):
    if x == 0.0:
        return 0.0
    return _up(x / y)


@_inline
def _div(al, ah, bl, bh):
    if math.isnan(al) or math.isnan(ah) or math.isnan(bl) or math.isnan(bh):
        return np.nan, np.nan
    if bl <= 0.0 <= bh:
        if al == 0.0 and ah == 0.0:
            return 0.0, 0.0
        return -_INF, _INF
    lo = min(min(_ql(al, bl), _ql(al, bh)), min(_ql(ah, bl), _ql(ah, bh)))
    hi = max(max(_qh(al, bl), _qh(al, bh)), max(_qh(ah, bl), _qh(ah, bh)))
    return lo, hi


# ---- elementwise on flat arrays (b may have size 1: broadcast)


@_jit
def elementwise(op, alo, ahi, blo, bhi, olo, ohi):
    """``o = a op b`` elementwise (op: 0 add, 1 sub, 2 mul, 3 div, 4 sqr of a); ``a`` or ``b`` of
    size 1 is broadcast."""
    n = olo.size
    sa = alo.size > 1
    sb = blo.size > 1
    for i in range(n):
        ia = i if sa else 0
        ib = i if sb else 0
        a0, a1 = alo[ia], ahi[ia]
        b0, b1 = blo[ib], bhi[ib]
        if op == 0:
            olo[i], ohi[i] = _add(a0, a1, b0, b1)
        elif op == 1:
            olo[i], ohi[i] = _sub(a0, a1, b0, b1)
        elif op == 2:
            olo[i], ohi[i] = _mul(a0, a1, b0, b1)
        elif op == 3:
            olo[i], ohi[i] = _div(a0, a1, b0, b1)
        else:
            olo[i], ohi[i] = _sqr(a0, a1)


# ---- Jets (K + 1, B, D)


@_inline
def _dual_term(alo, ahi, blo, bhi, i, j, b, c):
    """Part ``c`` of the dual product of ``a[i, b]`` and ``b[j, b]``."""
    if c == 0:
        return _mul(alo[i, b, 0], ahi[i, b, 0], blo[j, b, 0], bhi[j, b, 0])
    p0, p1 = _mul(alo[i, b, 0], ahi[i, b, 0], blo[j, b, c], bhi[j, b, c])
    q0, q1 = _mul(alo[i, b, c], ahi[i, b, c], blo[j, b, 0], bhi[j, b, 0])
    return _add(p0, p1, q0, q1)


def _jet_mul_body(alo, ahi, blo, bhi, olo, ohi):
    """Cauchy product of two Jets with dual coefficients."""
    K1, B, D = olo.shape
    for b in prange(B):
        for n in range(K1):
            for c in range(D):
                s0 = 0.0
                s1 = 0.0
                for i in range(n + 1):
                    p0, p1 = _dual_term(alo, ahi, blo, bhi, i, n - i, b, c)
                    s0, s1 = _add(s0, s1, p0, p1)
                olo[n, b, c] = s0
                ohi[n, b, c] = s1


def _jet_square_body(alo, ahi, olo, ohi):
    """Cauchy square; the value parts of the diagonal terms ``a_i^2`` are squared tightly."""
    K1, B, D = olo.shape
    for b in prange(B):
        for n in range(K1):
            for c in range(D):
                s0 = 0.0
                s1 = 0.0
                for i in range(n + 1):
                    j = n - i
                    if c == 0 and i == j:
                        p0, p1 = _sqr(alo[i, b, 0], ahi[i, b, 0])
                    else:
                        p0, p1 = _dual_term(alo, ahi, alo, ahi, i, j, b, c)
                    s0, s1 = _add(s0, s1, p0, p1)
                olo[n, b, c] = s0
                ohi[n, b, c] = s1


@_inline
def _dual_div(nlo, nhi, dlo, dhi, qlo, qhi, b, c_n, n):
    """Coefficient ``n`` of ``q``: dual quotient of numerator arrays (D,) by ``d[0, b]``."""
    D = nlo.shape[0]
    v0, v1 = _div(nlo[0], nhi[0], dlo[0, b, 0], dhi[0, b, 0])
    qlo[n, b, 0] = v0
    qhi[n, b, 0] = v1
    for c in range(1, D):
        p0, p1 = _mul(v0, v1, dlo[0, b, c], dhi[0, b, c])
        g0, g1 = _sub(nlo[c], nhi[c], p0, p1)
        qlo[n, b, c], qhi[n, b, c] = _div(g0, g1, dlo[0, b, 0], dhi[0, b, 0])


def _jet_div_body(alo, ahi, blo, bhi, olo, ohi):
    """``q = a / b``: ``q_n = (a_n - sum_(k=1..n) b_k q_(n-k)) / b_0`` (dual quotients)."""
    K1, B, D = olo.shape
    for b in prange(B):
        nlo = np.empty(D)  # per iteration: the batch loop runs in parallel
        nhi = np.empty(D)
        for n in range(K1):
            for c in range(D):
                s0 = alo[n, b, c]
                s1 = ahi[n, b, c]
                for k in range(1, n + 1):
                    p0, p1 = _dual_term(blo, bhi, olo, ohi, k, n - k, b, c)
                    s0, s1 = _sub(s0, s1, p0, p1)
                nlo[c] = s0
                nhi[c] = s1
            _dual_div(nlo, nhi, blo, bhi, olo, ohi, b, 0, n)


@_inline
def _recurrence_sum(dlo, dhi, ylo, yhi, n, b, c):
    """``sum_(k=1..n) (k a_k) y_(n-k)`` (part c), with ``d[k-1] = k a_k``."""
    s0 = 0.0
    s1 = 0.0
    for k in range(1, n + 1):
        p0, p1 = _dual_term(dlo, dhi, ylo, yhi, k - 1, n - k, b, c)
        s0, s1 = _add(s0, s1, p0, p1)
    return s0, s1


@_jit
def _scaled_derivative(alo, ahi, dlo, dhi):
    K1, B, D = alo.shape
    for k in range(1, K1):
        for b in range(B):
            for c in range(D):
                dlo[k - 1, b, c], dhi[k - 1, b, c] = _mul(alo[k, b, c], ahi[k, b, c], float(k), float(k))


@_inline
def _chain0(alo, ahi, vlo, vhi, slo, shi, olo, ohi, b):
    """Coefficient 0: value ``v``, derivatives ``slope * a_g``."""
    D = alo.shape[2]
    olo[0, b, 0] = vlo[b]
    ohi[0, b, 0] = vhi[b]
    for c in range(1, D):
        olo[0, b, c], ohi[0, b, c] = _mul(slo[b], shi[b], alo[0, b, c], ahi[0, b, c])


def _jet_exp_body(alo, ahi, vlo, vhi, olo, ohi):
    """``exp`` of a Jet, given the enclosure ``v`` (B,) of ``exp(a_0)``."""
    K1, B, D = olo.shape
    dlo = np.empty((max(K1 - 1, 1), B, D))
    dhi = np.empty((max(K1 - 1, 1), B, D))
    _scaled_derivative(alo, ahi, dlo, dhi)
    for b in prange(B):
        _chain0(alo, ahi, vlo, vhi, vlo, vhi, olo, ohi, b)
        for n in range(1, K1):
            for c in range(D):
                s0, s1 = _recurrence_sum(dlo, dhi, olo, ohi, n, b, c)
                olo[n, b, c], ohi[n, b, c] = _div(s0, s1, float(n), float(n))


def _jet_sincos_body(alo, ahi, svlo, svhi, cvlo, cvhi, slo, shi, clo, chi):
    """``sin`` and ``cos`` of a Jet, given enclosures of ``sin(a_0)``, ``cos(a_0)`` (B,)."""
    K1, B, D = slo.shape
    dlo = np.empty((max(K1 - 1, 1), B, D))
    dhi = np.empty((max(K1 - 1, 1), B, D))
    _scaled_derivative(alo, ahi, dlo, dhi)
    for b in prange(B):
        _chain0(alo, ahi, svlo, svhi, cvlo, cvhi, slo, shi, b)
        for c in range(1, D):  # cos' = -sin
            p0, p1 = _mul(svlo[b], svhi[b], alo[0, b, c], ahi[0, b, c])
            clo[0, b, c], chi[0, b, c] = -p1, -p0
        clo[0, b, 0] = cvlo[b]
        chi[0, b, 0] = cvhi[b]
        for n in range(1, K1):
            for c in range(D):
                s0, s1 = _recurrence_sum(dlo, dhi, clo, chi, n, b, c)
                slo[n, b, c], shi[n, b, c] = _div(s0, s1, float(n), float(n))
                t0, t1 = _recurrence_sum(dlo, dhi, slo, shi, n, b, c)
                q0, q1 = _div(t0, t1, float(n), float(n))
                clo[n, b, c], chi[n, b, c] = -q1, -q0


def _jet_sqrt_body(alo, ahi, vlo, vhi, olo, ohi):
    """``sqrt`` of a Jet, given the enclosure ``v`` (B,) of ``sqrt(a_0)`` (``a_0 > 0``)."""
    K1, B, D = olo.shape
    two_s0 = np.empty((1, B, D))
    two_s0h = np.empty((1, B, D))
    for b in prange(B):
        nlo = np.empty(D)  # per iteration: the batch loop runs in parallel
        nhi = np.empty(D)
        olo[0, b, 0] = vlo[b]
        ohi[0, b, 0] = vhi[b]
        t0, t1 = _mul(2.0, 2.0, vlo[b], vhi[b])
        for c in range(1, D):  # d sqrt = a_g / (2 sqrt a)
            olo[0, b, c], ohi[0, b, c] = _div(alo[0, b, c], ahi[0, b, c], t0, t1)
        for c in range(D):
            two_s0[0, b, c], two_s0h[0, b, c] = _mul(2.0, 2.0, olo[0, b, c], ohi[0, b, c])
        for n in range(1, K1):
            for c in range(D):
                s0 = alo[n, b, c]
                s1 = ahi[n, b, c]
                for k in range(1, n):
                    p0, p1 = _dual_term(olo, ohi, olo, ohi, k, n - k, b, c)
                    s0, s1 = _sub(s0, s1, p0, p1)
                nlo[c] = s0
                nhi[c] = s1
            _dual_div(nlo, nhi, two_s0, two_s0h, olo, ohi, b, 0, n)


def _jet_tanh_body(alo, ahi, vlo, vhi, olo, ohi):
    """``tanh`` of a Jet, given the enclosure ``v`` (B,) of ``tanh(a_0)``: ``t' = (1 - t^2) a'``."""
    K1, B, D = olo.shape
    dlo = np.empty((max(K1 - 1, 1), B, D))
    dhi = np.empty((max(K1 - 1, 1), B, D))
    _scaled_derivative(alo, ahi, dlo, dhi)
    ulo = np.empty((K1, B, D))
    uhi = np.empty((K1, B, D))
    for b in prange(B):
        q0, q1 = _sqr(vlo[b], vhi[b])
        m0, m1 = _sub(1.0, 1.0, q0, q1)
        olo[0, b, 0] = vlo[b]
        ohi[0, b, 0] = vhi[b]
        for c in range(1, D):
            olo[0, b, c], ohi[0, b, c] = _mul(m0, m1, alo[0, b, c], ahi[0, b, c])
        for n in range(1, K1):
            m = n - 1
            for c in range(D):  # u_m = [m == 0] - sum_i t_i t_(m-i)
                s0 = 0.0
                s1 = 0.0
                for i in range(m + 1):
                    p0, p1 = _dual_term(olo, ohi, olo, ohi, i, m - i, b, c)
                    s0, s1 = _add(s0, s1, p0, p1)
                ulo[m, b, c] = -s1
                uhi[m, b, c] = -s0
            if m == 0:
                ulo[0, b, 0] = m0
                uhi[0, b, 0] = m1
            for c in range(D):
                s0, s1 = _recurrence_sum(dlo, dhi, ulo, uhi, n, b, c)
                olo[n, b, c], ohi[n, b, c] = _div(s0, s1, float(n), float(n))


@_jit
def jet_scale(alo, ahi, clo, chi, op, olo, ohi):
    """Every coefficient times (op 0) or divided by (op 1) the constant ``c`` (B,) or (1,)."""
    K1, B, D = olo.shape
    sc = clo.size > 1
    for n in range(K1):
        for b in range(B):
            ib = b if sc else 0
            for c in range(D):
                if op == 0:
                    olo[n, b, c], ohi[n, b, c] = _mul(alo[n, b, c], ahi[n, b, c], clo[ib], chi[ib])
                else:
                    olo[n, b, c], ohi[n, b, c] = _div(alo[n, b, c], ahi[n, b, c], clo[ib], chi[ib])


@_jit
def imatmul(alo, ahi, blo, bhi, olo, ohi):
    """Batched interval matrix product: (N, d, k) x (N, k, m) -> (N, d, m)."""
    N, d, kk = alo.shape
    m = blo.shape[2]
    for b in range(N):
        for i in range(d):
            for j in range(m):
                s0 = 0.0
                s1 = 0.0
                for k in range(kk):
                    p0, p1 = _mul(alo[b, i, k], ahi[b, i, k], blo[b, k, j], bhi[b, k, j])
                    s0, s1 = _add(s0, s1, p0, p1)
                olo[b, i, j] = s0
                ohi[b, i, j] = s1


# Each Jet kernel exists twice: serial, and parallel over the batch (two cores pay off only for
# large batches; under load, threads on small batches cost more than they save).
_PARALLEL_FROM = 4096  # (K + 1) * B * D elements


def _dual_kernel(body):
    kernels = (_jit(body), _pjit(body))
    bound: list[Any] = []  # the two numba dispatchers, once loaded (no wrapper call per use)

    def run(*args):
        if not bound:
            bound.extend(compiled(k) for k in kernels)
        return bound[args[-1].size >= _PARALLEL_FROM](*args)

    run.__doc__ = body.__doc__
    run.__name__ = body.__name__.strip("_").replace("_body", "")
    return run


jet_mul = _dual_kernel(_jet_mul_body)
jet_square = _dual_kernel(_jet_square_body)
jet_div = _dual_kernel(_jet_div_body)
jet_exp = _dual_kernel(_jet_exp_body)
jet_sincos = _dual_kernel(_jet_sincos_body)
jet_sqrt = _dual_kernel(_jet_sqrt_body)
jet_tanh = _dual_kernel(_jet_tanh_body)
