"""The compiled interpreters of interval tapes (:mod:`hybridnav.verify._tape`): one kernel call
runs a straight-line program of interval operations over a whole batch.

The operations are those of :mod:`hybridnav.verify._kernels` (the same inlined functions: the same
outward rounding); ``minimum``/``maximum`` and ``where`` follow NumPy's NaN-propagating
``np.minimum``/``np.maximum`` on the ends, as the interval namespace computes them.

numba's cache checks this file's own stamp only: after changing the inlined operations in
``_kernels.py``, touch this file too (the bit-for-bit comparisons of ``tests/verify/test_tape.py``
fail on a stale cache).
"""

from __future__ import annotations

import math

import numpy as np

from hybridnav._numba import jit
from hybridnav.verify._kernels import _add, _div, _mul, _sqr, _sub

__all__ = ["run_dual", "run_tape"]

# opcodes of run_tape (rows of Tape.code: op, out, a, b, c)
ADD, SUB, MUL, DIV, SQR, NEG, MIN, MAX, WHERE, GT, GE, EQ, AND, OR, NOT, NOCUT, INSIDE = range(17)

_PI = math.pi


@jit(inline="always")
def _npmin(x, y):
    """NumPy's ``minimum`` of two doubles (NaN propagates)."""
    return x if (x < y or x != x) else y


@jit(inline="always")
def _npmax(x, y):
    return x if (x > y or x != x) else y


@jit(inline="always")
def _truth(op, al, ah, bl, bh):
    """``(must, may)`` of a comparison or logical operation on the ends of two intervals
    (truth values as 0/1 intervals)."""
    if op == GT:
        return al > bh, ah > bl
    if op == GE:
        return al >= bh, ah >= bl
    if op == EQ:
        return al == ah and bl == bh and al == bl, al <= bh and bl <= ah
    if op == AND:
        return al != 0.0 and bl != 0.0, ah != 0.0 and bh != 0.0
    if op == OR:
        return al != 0.0 or bl != 0.0, ah != 0.0 or bh != 0.0
    return ah == 0.0, al == 0.0  # NOT


@jit(nogil=True)
def run_tape(code, lo, hi, start, stop):
    """Run operations ``code[start:stop]`` (rows ``op, out, a, b, c``) on the registers ``lo, hi``
    (R, N) over the batch; returns False as soon as a guard fails (``NOCUT``: ``atan2(a, b)``
    across its cut somewhere; ``INSIDE``: ``a`` not inside (-pi, pi) somewhere). Truth values sit
    in the registers as ``(must, may)`` in ``{0, 1}``."""
    N = lo.shape[1]
    for k in range(start, stop):
        op = code[k, 0]
        o = code[k, 1]
        a = code[k, 2]
        b = code[k, 3]
        c = code[k, 4]
        if op == NOCUT:
            for i in range(N):
                if hi[b, i] < 0.0 and lo[a, i] <= 0.0 and hi[a, i] >= 0.0:
                    return False
            continue
        if op == INSIDE:
            for i in range(N):
                if not (lo[a, i] > -_PI and hi[a, i] < _PI):
                    return False
            continue
        for i in range(N):
            al = lo[a, i]
            ah = hi[a, i]
            bl = lo[b, i]
            bh = hi[b, i]
            if op == ADD:
                lo[o, i], hi[o, i] = _add(al, ah, bl, bh)
            elif op == SUB:
                lo[o, i], hi[o, i] = _sub(al, ah, bl, bh)
            elif op == MUL:
                lo[o, i], hi[o, i] = _mul(al, ah, bl, bh)
            elif op == DIV:
                lo[o, i], hi[o, i] = _div(al, ah, bl, bh)
            elif op == SQR:
                lo[o, i], hi[o, i] = _sqr(al, ah)
            elif op == NEG:
                lo[o, i] = -ah
                hi[o, i] = -al
            elif op == MIN:
                lo[o, i] = _npmin(al, bl)
                hi[o, i] = _npmin(ah, bh)
            elif op == MAX:
                lo[o, i] = _npmax(al, bl)
                hi[o, i] = _npmax(ah, bh)
            elif op == WHERE:  # c: the condition (must, may)
                if lo[c, i] != 0.0:
                    lo[o, i] = al
                    hi[o, i] = ah
                elif hi[c, i] != 0.0:
                    lo[o, i] = _npmin(al, bl)
                    hi[o, i] = _npmax(ah, bh)
                else:
                    lo[o, i] = bl
                    hi[o, i] = bh
            else:
                must, may = _truth(op, al, ah, bl, bh)
                lo[o, i] = 1.0 if must else 0.0
                hi[o, i] = 1.0 if (may or must) else 0.0
    return True


@jit(nogil=True)
def run_dual(code, lo, hi, start, stop, order1):
    """:func:`run_tape` on first-order dual numbers: registers ``lo, hi`` (R, D, N) hold the value
    (part 0) and the derivatives (parts 1..D-1), computed as the Taylor-series kernels compute
    them (``jet_mul``'s dual terms, ``jet_div``'s dual quotient, ``jet_scale`` for a product with
    or a quotient by a constant: ``c`` = 1 where ``b`` is one, 2 where ``a`` is; ``where`` leaving
    NaN derivatives where undecided). ``order1``: the parts are the two coefficients of series of
    order 1 without duals (the same formulas; a kink of ``minimum``/``maximum`` inside an interval
    gives the hull of both sides' coefficient 1, the Clarke hull). Returns False where the series
    path would have no derivative (a kink of ``minimum``/``maximum`` unless ``order1``, ``atan2``
    at its cut ``x <= 0, y = 0``, ``wrap_angle`` beyond ±pi): evaluate plainly there."""
    D = lo.shape[1]
    N = lo.shape[2]
    for k in range(start, stop):
        op = code[k, 0]
        o = code[k, 1]
        a = code[k, 2]
        b = code[k, 3]
        c = code[k, 4]
        if op == NOCUT:
            for i in range(N):
                if lo[a, 0, i] <= 0.0 and hi[a, 0, i] >= 0.0 and lo[b, 0, i] <= 0.0:
                    return False
            continue
        if op == INSIDE:
            for i in range(N):
                if not (lo[a, 0, i] > -_PI and hi[a, 0, i] < _PI):
                    return False
            continue
        for i in range(N):
            al = lo[a, 0, i]
            ah = hi[a, 0, i]
            bl = lo[b, 0, i]
            bh = hi[b, 0, i]
            if op == ADD:
                for q in range(D):
                    lo[o, q, i], hi[o, q, i] = _add(lo[a, q, i], hi[a, q, i], lo[b, q, i], hi[b, q, i])
            elif op == SUB:
                for q in range(D):
                    lo[o, q, i], hi[o, q, i] = _sub(lo[a, q, i], hi[a, q, i], lo[b, q, i], hi[b, q, i])
            elif op == MUL and c != 0:  # jet_scale: every part times the constant
                s = b if c == 1 else a
                t = a if c == 1 else b
                for q in range(D):
                    lo[o, q, i], hi[o, q, i] = _mul(lo[t, q, i], hi[t, q, i], lo[s, 0, i], hi[s, 0, i])
            elif op == DIV and c == 1:  # jet_scale: every part divided by the constant
                for q in range(D):
                    lo[o, q, i], hi[o, q, i] = _div(lo[a, q, i], hi[a, q, i], bl, bh)
            elif op == MUL or op == SQR:
                if op == SQR:
                    b = a
                for q in range(1, D):
                    p0, p1 = _mul(al, ah, lo[b, q, i], hi[b, q, i])
                    r0, r1 = _mul(lo[a, q, i], hi[a, q, i], lo[b, 0, i], hi[b, 0, i])
                    lo[o, q, i], hi[o, q, i] = _add(p0, p1, r0, r1)
                if op == SQR:
                    lo[o, 0, i], hi[o, 0, i] = _sqr(al, ah)
                else:
                    lo[o, 0, i], hi[o, 0, i] = _mul(al, ah, bl, bh)
            elif op == DIV:
                v0, v1 = _div(al, ah, bl, bh)
                for q in range(1, D):
                    p0, p1 = _mul(v0, v1, lo[b, q, i], hi[b, q, i])
                    g0, g1 = _sub(lo[a, q, i], hi[a, q, i], p0, p1)
                    lo[o, q, i], hi[o, q, i] = _div(g0, g1, bl, bh)
                lo[o, 0, i] = v0
                hi[o, 0, i] = v1
            elif op == NEG:
                for q in range(D):
                    x0 = lo[a, q, i]
                    lo[o, q, i] = -hi[a, q, i]
                    hi[o, q, i] = -x0
            elif op == MIN or op == MAX:
                same = True
                for q in range(D):
                    if lo[a, q, i] != lo[b, q, i] or hi[a, q, i] != hi[b, q, i]:
                        same = False
                if op == MIN:
                    pick_a = ah <= bl or same
                    pick_b = bh < al
                else:
                    pick_a = al >= bh or same
                    pick_b = bl > ah
                if not (pick_a or pick_b):
                    if not order1:
                        return False
                    if op == MIN:  # the ends' minimum, the hull of the coefficients 1
                        lo[o, 0, i] = _npmin(al, bl)
                        hi[o, 0, i] = _npmin(ah, bh)
                    else:
                        lo[o, 0, i] = _npmax(al, bl)
                        hi[o, 0, i] = _npmax(ah, bh)
                    for q in range(1, D):
                        lo[o, q, i] = _npmin(lo[a, q, i], lo[b, q, i])
                        hi[o, q, i] = _npmax(hi[a, q, i], hi[b, q, i])
                    continue
                src = a if pick_a else b
                for q in range(D):
                    lo[o, q, i] = lo[src, q, i]
                    hi[o, q, i] = hi[src, q, i]
            elif op == WHERE:
                if lo[c, 0, i] != 0.0 or hi[c, 0, i] == 0.0:
                    src = a if lo[c, 0, i] != 0.0 else b
                    for q in range(D):
                        lo[o, q, i] = lo[src, q, i]
                        hi[o, q, i] = hi[src, q, i]
                else:
                    lo[o, 0, i] = _npmin(al, bl)
                    hi[o, 0, i] = _npmax(ah, bh)
                    for q in range(1, D):
                        lo[o, q, i] = np.nan
                        hi[o, q, i] = np.nan
            else:
                must, may = _truth(op, al, ah, bl, bh)
                lo[o, 0, i] = 1.0 if must else 0.0
                hi[o, 0, i] = 1.0 if (may or must) else 0.0
                for q in range(1, D):
                    lo[o, q, i] = 0.0
                    hi[o, q, i] = 0.0
    return True
