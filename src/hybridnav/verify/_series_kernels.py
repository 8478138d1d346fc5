"""The compiled Taylor-series interpreter of interval tapes: the Taylor coefficients of an ODE's
solutions (:func:`~hybridnav.verify._jet.ode_taylor`) from the tape of its field
(:meth:`hybridnav.verify._tape.Tape.ode_taylor`).

Registers ``lo, hi`` (R, K + 1, D, U) hold truncated Taylor series whose coefficients carry D
parts (the value, then the derivatives with respect to the initial state). :func:`run_coefficient`
computes coefficient ``n`` (every part) of each operation's result from coefficients ``0..n`` of
its operands, by the recurrences of the ``Jet`` kernels of :mod:`hybridnav.verify._kernels`
(``jet_mul``, ``jet_square``, ``jet_div``, ``jet_scale``, ``jet_sincos``, ``jet_sqrt``,
``jet_exp``): the same inlined operations in the same order, so the same outward rounding and the
same bits. A ``Jet`` evaluation of order ``n`` computes coefficients ``0..n`` and each depends on
the lower ones only, so computing them one order at a time gives what ``ode_taylor``'s ``K``
evaluations of the field on Jets of growing order give. Where the series path would raise
``NotSmooth`` or take its Clarke/NaN conventions (a kink of ``minimum``/``maximum``, an undecided
``where``, ``sqrt`` of derivatives at an interval reaching 0, a guard) the kernels return False
and the caller evaluates on Jets.

numba's cache checks this file's own stamp only: after changing the inlined operations in
``_kernels.py`` or ``_tape_kernels.py``, touch this file too.
"""

from __future__ import annotations

from hybridnav._numba import jit
from hybridnav.verify._kernels import _add, _div, _mul, _sqr, _sub
from hybridnav.verify._tape_kernels import (
    ADD,
    DIV,
    INSIDE,
    MAX,
    MIN,
    MUL,
    NEG,
    NOCUT,
    SQR,
    SUB,
    WHERE,
    _PI,
    _npmax,
    _npmin,
    _truth,
)

__all__ = ["EXP", "SINCOS", "SQRT", "gather_inputs", "run_coefficient", "run_orders", "update_state"]

# the series program's opcodes beyond run_tape's (rows op, out, a, b, c): SINCOS writes sin(a)
# to out and cos(a) to b; SQRT and EXP write out; coefficient 0's values come from crival
SINCOS, SQRT, EXP = 17, 18, 19


# Each operation is a kernel of its own, over the whole batch (called, not inlined into the
# interpreter: numba compiles the inlined interval operations of one function at a cost that grows
# fast with its size; one call per operation keeps the calls' reference counting off the loops).


@jit(inline="always")
def _term(lo, hi, x, y, k, j, q, i):
    """Part ``q`` of the dual product of coefficient ``k`` of register ``x`` and coefficient ``j``
    of register ``y`` at column ``i`` (``_dual_term`` of the Jet kernels)."""
    if q == 0:
        return _mul(lo[x, k, 0, i], hi[x, k, 0, i], lo[y, j, 0, i], hi[y, j, 0, i])
    p0, p1 = _mul(lo[x, k, 0, i], hi[x, k, 0, i], lo[y, j, q, i], hi[y, j, q, i])
    r0, r1 = _mul(lo[x, k, q, i], hi[x, k, q, i], lo[y, j, 0, i], hi[y, j, 0, i])
    return _add(p0, p1, r0, r1)


@jit(inline="always")
def _recurrence(lo, hi, a, y, n, q, i):
    """``sum_(k=1..n) (k a_k) y_(n-k)`` (part q; ``_recurrence_sum`` on ``_scaled_derivative``)."""
    s0 = 0.0
    s1 = 0.0
    for k in range(1, n + 1):
        fk = float(k)
        d00, d01 = _mul(lo[a, k, 0, i], hi[a, k, 0, i], fk, fk)
        if q == 0:
            p0, p1 = _mul(d00, d01, lo[y, n - k, 0, i], hi[y, n - k, 0, i])
        else:
            dq0, dq1 = _mul(lo[a, k, q, i], hi[a, k, q, i], fk, fk)
            t0, t1 = _mul(d00, d01, lo[y, n - k, q, i], hi[y, n - k, q, i])
            r0, r1 = _mul(dq0, dq1, lo[y, n - k, 0, i], hi[y, n - k, 0, i])
            p0, p1 = _add(t0, t1, r0, r1)
        s0, s1 = _add(s0, s1, p0, p1)
    return s0, s1


@jit(inline="always")
def _copy(lo, hi, o, src, n, i):
    for q in range(lo.shape[2]):
        lo[o, n, q, i] = lo[src, n, q, i]
        hi[o, n, q, i] = hi[src, n, q, i]


@jit(inline="always")
def _same(lo, hi, a, b, n, i):
    """Coefficients ``0..n`` of registers ``a`` and ``b`` are the same enclosures (``Jet._same``)."""
    for k in range(n + 1):
        for q in range(lo.shape[2]):
            if lo[a, k, q, i] != lo[b, k, q, i] or hi[a, k, q, i] != hi[b, k, q, i]:
                return False
    return True


@jit(nogil=True)
def _add_sub(lo, hi, sub, o, a, b, c, n):
    """``a + b`` or (``sub``) ``a - b``; a constant operand (``c`` 1: ``b``, 2: ``a``) meets the
    value of coefficient 0 only (``Jet._with_constant``; ``c - a`` negates the series)."""
    for i in range(lo.shape[3]):
        D = lo.shape[2]
        if c == 0:
            for q in range(D):
                if sub:
                    lo[o, n, q, i], hi[o, n, q, i] = _sub(lo[a, n, q, i], hi[a, n, q, i], lo[b, n, q, i], hi[b, n, q, i])
                else:
                    lo[o, n, q, i], hi[o, n, q, i] = _add(lo[a, n, q, i], hi[a, n, q, i], lo[b, n, q, i], hi[b, n, q, i])
            continue
        s = a if c == 1 else b
        neg = sub and c == 2
        for q in range(D):
            if neg:
                x0 = lo[s, n, q, i]
                lo[o, n, q, i] = -hi[s, n, q, i]
                hi[o, n, q, i] = -x0
            else:
                lo[o, n, q, i] = lo[s, n, q, i]
                hi[o, n, q, i] = hi[s, n, q, i]
        if n == 0:
            if sub:
                lo[o, 0, 0, i], hi[o, 0, 0, i] = _sub(lo[a, 0, 0, i], hi[a, 0, 0, i], lo[b, 0, 0, i], hi[b, 0, 0, i])
            else:
                lo[o, 0, 0, i], hi[o, 0, 0, i] = _add(lo[a, 0, 0, i], hi[a, 0, 0, i], lo[b, 0, 0, i], hi[b, 0, 0, i])


@jit(nogil=True)
def _scale(lo, hi, div, o, t, s, n):
    """Every part of coefficient ``n`` of ``t`` times (``div``: divided by) the constant ``s``
    (``jet_scale``)."""
    for i in range(lo.shape[3]):
        for q in range(lo.shape[2]):
            if div:
                lo[o, n, q, i], hi[o, n, q, i] = _div(lo[t, n, q, i], hi[t, n, q, i], lo[s, 0, 0, i], hi[s, 0, 0, i])
            else:
                lo[o, n, q, i], hi[o, n, q, i] = _mul(lo[t, n, q, i], hi[t, n, q, i], lo[s, 0, 0, i], hi[s, 0, 0, i])


@jit(nogil=True)
def _cauchy(lo, hi, square, o, a, b, n):
    """Coefficient ``n`` of ``a b`` (``jet_mul``) or, ``square``, of ``a^2`` with the diagonal
    values squared tightly (``jet_square``)."""
    for i in range(lo.shape[3]):
        for q in range(lo.shape[2]):
            s0 = 0.0
            s1 = 0.0
            for j in range(n + 1):
                if square and q == 0 and 2 * j == n:
                    p0, p1 = _sqr(lo[a, j, 0, i], hi[a, j, 0, i])
                else:
                    p0, p1 = _term(lo, hi, a, b, j, n - j, q, i)
                s0, s1 = _add(s0, s1, p0, p1)
            lo[o, n, q, i] = s0
            hi[o, n, q, i] = s1


@jit(nogil=True)
def _quotient(lo, hi, o, a, b, root, n):
    """Coefficient ``n`` of a quotient series by dual quotients (``_dual_div``): ``jet_div``'s
    ``(a_n - sum_(k=1..n) b_k o_(n-k)) / b_0``, or (``root``, ``b`` is ``o``) ``jet_sqrt``'s
    ``(a_n - sum_(k=1..n-1) o_k o_(n-k)) / (2 o_0)``."""
    D = lo.shape[2]
    last = n - 1 if root else n
    for i in range(lo.shape[3]):
        if root:
            w0, w1 = _mul(2.0, 2.0, lo[o, 0, 0, i], hi[o, 0, 0, i])
        else:
            w0 = lo[b, 0, 0, i]
            w1 = hi[b, 0, 0, i]
        n0 = lo[a, n, 0, i]
        n1 = hi[a, n, 0, i]
        for j in range(1, last + 1):
            p0, p1 = _term(lo, hi, b, o, j, n - j, 0, i)
            n0, n1 = _sub(n0, n1, p0, p1)
        v0, v1 = _div(n0, n1, w0, w1)
        for q in range(1, D):
            g0 = lo[a, n, q, i]
            g1 = hi[a, n, q, i]
            for j in range(1, last + 1):
                p0, p1 = _term(lo, hi, b, o, j, n - j, q, i)
                g0, g1 = _sub(g0, g1, p0, p1)
            if root:
                x0, x1 = _mul(2.0, 2.0, lo[o, 0, q, i], hi[o, 0, q, i])
            else:
                x0 = lo[b, 0, q, i]
                x1 = hi[b, 0, q, i]
            p0, p1 = _mul(v0, v1, x0, x1)
            g0, g1 = _sub(g0, g1, p0, p1)
            lo[o, n, q, i], hi[o, n, q, i] = _div(g0, g1, w0, w1)
        lo[o, n, 0, i] = v0
        hi[o, n, 0, i] = v1


@jit(nogil=True)
def _sincos(lo, hi, vlo, vhi, o, a, b, n):
    """``jet_sincos``: ``sin`` to ``o``, ``cos`` to ``b``: ``s_n = (1/n) sum k a_k c_(n-k)``,
    ``c_n = -(1/n) sum k a_k s_(n-k)``; coefficient 0 from crival's values."""
    for i in range(lo.shape[3]):
        D = lo.shape[2]
        if n == 0:
            lo[o, 0, 0, i] = vlo[o, i]
            hi[o, 0, 0, i] = vhi[o, i]
            lo[b, 0, 0, i] = vlo[b, i]
            hi[b, 0, 0, i] = vhi[b, i]
            for q in range(1, D):
                lo[o, 0, q, i], hi[o, 0, q, i] = _mul(vlo[b, i], vhi[b, i], lo[a, 0, q, i], hi[a, 0, q, i])
                p0, p1 = _mul(vlo[o, i], vhi[o, i], lo[a, 0, q, i], hi[a, 0, q, i])
                lo[b, 0, q, i] = -p1
                hi[b, 0, q, i] = -p0
            continue
        fn = float(n)
        for q in range(D):
            s0, s1 = _recurrence(lo, hi, a, b, n, q, i)
            lo[o, n, q, i], hi[o, n, q, i] = _div(s0, s1, fn, fn)
            t0, t1 = _recurrence(lo, hi, a, o, n, q, i)
            r0, r1 = _div(t0, t1, fn, fn)
            lo[b, n, q, i] = -r1
            hi[b, n, q, i] = -r0


@jit(nogil=True)
def _exp(lo, hi, vlo, vhi, o, a, n):
    """``jet_exp``: ``e_n = (1/n) sum k a_k e_(n-k)``; coefficient 0 from crival's value."""
    for i in range(lo.shape[3]):
        D = lo.shape[2]
        if n == 0:
            lo[o, 0, 0, i] = vlo[o, i]
            hi[o, 0, 0, i] = vhi[o, i]
            for q in range(1, D):
                lo[o, 0, q, i], hi[o, 0, q, i] = _mul(vlo[o, i], vhi[o, i], lo[a, 0, q, i], hi[a, 0, q, i])
            continue
        fn = float(n)
        for q in range(D):
            s0, s1 = _recurrence(lo, hi, a, o, n, q, i)
            lo[o, n, q, i], hi[o, n, q, i] = _div(s0, s1, fn, fn)


@jit(nogil=True)
def _sqrt(lo, hi, vlo, vhi, o, a, n):
    """``jet_sqrt`` (see :func:`_quotient`); coefficient 0 from crival's value. False where the
    series has no derivatives (``a_0`` reaching 0, at order >= 1 or with duals)."""
    D = lo.shape[2]
    for i in range(lo.shape[3]):
        if lo[a, 0, 0, i] <= 0.0 and (n > 0 or D > 1):
            return False
    if n > 0:
        _quotient(lo, hi, o, a, o, True, n)
        return True
    for i in range(lo.shape[3]):
        lo[o, 0, 0, i] = vlo[o, i]
        hi[o, 0, 0, i] = vhi[o, i]
        t0, t1 = _mul(2.0, 2.0, vlo[o, i], vhi[o, i])
        for q in range(1, D):
            lo[o, 0, q, i], hi[o, 0, q, i] = _div(lo[a, 0, q, i], hi[a, 0, q, i], t0, t1)
    return True


@jit(nogil=True)
def run_coefficient(code, lo, hi, vlo, vhi, start, stop, n):
    """Coefficient ``n`` of operations ``code[start:stop]`` (rows ``op, out, a, b, c``; for ``ADD``,
    ``SUB``, ``MUL``, ``DIV`` ``c`` = 1 where ``b`` is a constant, 2 where ``a`` is) on the
    registers ``lo, hi`` (R, K + 1, D, U); ``vlo, vhi`` (R, U): crival's values of ``SINCOS``,
    ``SQRT``, ``EXP`` on coefficient 0 (read at ``n = 0``). Truth values sit in coefficient 0's
    value as ``(must, may)`` in ``{0, 1}``. Returns False where the ``Jet`` path would raise or
    leave its NaN/Clarke conventions (see the module docstring)."""
    D = lo.shape[2]
    U = lo.shape[3]
    for k in range(start, stop):
        op = code[k, 0]
        o = code[k, 1]
        a = code[k, 2]
        b = code[k, 3]
        c = code[k, 4]
        if op == NOCUT:
            for i in range(U):
                if lo[a, 0, 0, i] <= 0.0 and hi[a, 0, 0, i] >= 0.0 and lo[b, 0, 0, i] <= 0.0:
                    return False
            continue
        if op == INSIDE:
            if n == 0:
                for i in range(U):
                    if not (lo[a, 0, 0, i] > -_PI and hi[a, 0, 0, i] < _PI):
                        return False
            continue
        if op == ADD or op == SUB:
            _add_sub(lo, hi, op == SUB, o, a, b, c, n)
        elif op == MUL and c != 0:
            _scale(lo, hi, False, o, a if c == 1 else b, b if c == 1 else a, n)
        elif op == DIV and c == 1:
            _scale(lo, hi, True, o, a, b, n)
        elif op == MUL or op == SQR:
            _cauchy(lo, hi, op == SQR, o, a, a if op == SQR else b, n)
        elif op == DIV:
            _quotient(lo, hi, o, a, b, False, n)
        elif op == SINCOS:
            _sincos(lo, hi, vlo, vhi, o, a, b, n)
        elif op == EXP:
            _exp(lo, hi, vlo, vhi, o, a, n)
        elif op == SQRT:
            if not _sqrt(lo, hi, vlo, vhi, o, a, n):
                return False
        elif op == NEG:
            for i in range(U):
                for q in range(D):
                    x0 = lo[a, n, q, i]
                    lo[o, n, q, i] = -hi[a, n, q, i]
                    hi[o, n, q, i] = -x0
        elif op == MIN or op == MAX:
            for i in range(U):
                al = lo[a, 0, 0, i]
                ah = hi[a, 0, 0, i]
                bl = lo[b, 0, 0, i]
                bh = hi[b, 0, 0, i]
                if op == MIN:
                    pick_a = ah <= bl
                    pick_b = bh < al
                else:
                    pick_a = al >= bh
                    pick_b = bl > ah
                if not (pick_a or pick_b):
                    if not _same(lo, hi, a, b, n, i):
                        return False  # a kink
                    pick_a = True
                _copy(lo, hi, o, a if pick_a else b, n, i)
        elif op == WHERE:
            for i in range(U):
                if lo[c, 0, 0, i] != 0.0:
                    _copy(lo, hi, o, a, n, i)
                elif hi[c, 0, 0, i] == 0.0:
                    _copy(lo, hi, o, b, n, i)
                else:
                    return False  # undecided
        else:  # comparisons and logic: on the values of coefficient 0
            for i in range(U):
                for q in range(D):
                    lo[o, n, q, i] = 0.0
                    hi[o, n, q, i] = 0.0
                if n == 0:
                    must, may = _truth(op, lo[a, 0, 0, i], hi[a, 0, 0, i], lo[b, 0, 0, i], hi[b, 0, 0, i])
                    lo[o, 0, 0, i] = 1.0 if must else 0.0
                    hi[o, 0, 0, i] = 1.0 if (may or must) else 0.0
    return True


@jit(nogil=True)
def gather_inputs(lo, hi, slo, shi, in_comp, in_col, n):
    """Coefficient ``n`` of the input registers ``j`` (``lo, hi`` (R, K + 1, D, U)) from the state
    series ``slo, shi`` (S, K + 1, D, B): register ``j`` at column ``u`` is state component
    ``in_comp[j, u]`` at column ``in_col[u]``."""
    D = lo.shape[2]
    for j in range(in_comp.shape[0]):
        for u in range(in_comp.shape[1]):
            s = in_comp[j, u]
            b = in_col[u]
            for q in range(D):
                lo[j, n, q, u] = slo[s, n, q, b]
                hi[j, n, q, u] = shi[s, n, q, b]


@jit(nogil=True)
def update_state(lo, hi, slo, shi, out_reg, out_col, c_lo, c_hi, n):
    """``ode_taylor``'s ``z_(n+1) = f_n / (n + 1)``: state component ``i`` at column ``b`` gets
    coefficient ``n`` of register ``out_reg[i]`` at column ``out_col[i, b]`` (a constant ``c_lo[i],
    c_hi[i]`` where ``out_reg[i] < 0``: its value at ``n = 0``, else 0), divided by ``n + 1``
    (outward) from ``n = 1`` on."""
    D = slo.shape[2]
    m = float(n + 1)
    for s in range(slo.shape[0]):
        r = out_reg[s]
        for b in range(slo.shape[3]):
            for q in range(D):
                if r >= 0:
                    f0 = lo[r, n, q, out_col[s, b]]
                    f1 = hi[r, n, q, out_col[s, b]]
                elif n == 0 and q == 0:
                    f0 = c_lo[s]
                    f1 = c_hi[s]
                else:
                    f0 = 0.0
                    f1 = 0.0
                if n > 0:
                    f0, f1 = _div(f0, f1, m, m)
                slo[s, n + 1, q, b] = f0
                shi[s, n + 1, q, b] = f1


@jit(nogil=True)
def run_orders(code, lo, hi, vlo, vhi, slo, shi, in_comp, in_col, out_reg, out_col, c_lo, c_hi, first, order):
    """Coefficients ``first..order - 1`` of the field and ``first + 1..order`` of the state: per
    order :func:`gather_inputs`, :func:`run_coefficient` over the whole program,
    :func:`update_state`. False as soon as an order is refused (see :func:`run_coefficient`)."""
    for n in range(first, order):
        gather_inputs(lo, hi, slo, shi, in_comp, in_col, n)
        if not run_coefficient(code, lo, hi, vlo, vhi, 0, code.shape[0], n):
            return False
        update_state(lo, hi, slo, shi, out_reg, out_col, c_lo, c_hi, n)
    return True
