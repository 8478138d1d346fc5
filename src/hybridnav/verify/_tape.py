"""Interval tapes: an interval evaluation recorded once, replayed over a batch in one kernel call.

A margin (or any component function) evaluated on :class:`~hybridnav.verify._interval.IVal`
arrays costs one Python call and one kernel dispatch per interval operation (about 4 µs each on
batches of 8–80 boxes, most of it overhead). The laws are vectorised code without data-dependent
Python control flow, so one evaluation on *tracers* records the straight-line program of interval
operations it performed; :func:`~hybridnav.verify._tape_kernels.run_tape` then runs that program
over the whole batch.

Recording (:func:`record`): the inputs are :class:`Tracer` values, ``IVal`` subclasses that carry
their real ends (the recording evaluation computes exactly what the plain one computes, with the
same code) and a register of the tape. Arithmetic, comparisons, ``&``/``|``/``~`` of their truth
values and the namespace functions ``where``, ``minimum``, ``maximum``, ``sqrt``, ``sin``, ``cos``,
``exp``, ``tanh``, ``atan2`` and ``wrap_angle`` (patched onto the interval namespace
while recording) append an operation. Anything else that reads a tracer's ends (``.lo``, ``.hi``,
``.must``, ``.may``: a data-dependent branch, a memo keyed on the values, a helper working on the
ends) *taints* the recording, which is then dropped: such a function is always evaluated plainly.
Constants are Python numbers and 0-d arrays or intervals (parameters), read by value; a batch
array that is not a tracer taints the recording (it may come from the data).

Replay is bit for bit the plain evaluation (up to the sign of zero ends): the kernel's operations
are those of :mod:`hybridnav.verify._kernels` (the same inlined functions, so the same outward
rounding), the transcendental functions are crival's, called on the register rows between kernel
runs, and ``where``/``minimum``/``maximum`` follow NumPy's NaN-propagating ``minimum``/``maximum``
on the ends. Where the plain namespace takes a data-dependent path (``atan2`` across its cut,
``wrap_angle`` beyond ±pi) the tape holds a *guard*; a batch that fails one is evaluated plainly.

The same tape also replays on Taylor series (:func:`~hybridnav.verify._tape_kernels.run_dual`):
of order 0 with duals (a margin's gradient, :meth:`TapeCache.gradient`) and of order 1 without
(a Lie derivative, :meth:`TapeCache.series1`), each part formed as the ``Jet`` kernels form it.
A function whose series evaluation could take another path than its interval one (a branch on
the type) is caught by checking its first replays against the series bit for bit.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence
from typing import Any

import ival
import numpy as np

from hybridnav.verify._interval import IBool, IVal, NotSmooth, components, ival_op, kernels_enabled
from hybridnav.verify._interval import _OPS
from hybridnav.verify._interval import _pair_code as _pair
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.verify._tape_kernels import (
    ADD,
    AND,
    DIV,
    EQ,
    GE,
    GT,
    INSIDE,
    MAX,
    MIN,
    MUL,
    NEG,
    NOCUT,
    NOT,
    OR,
    SQR,
    SUB,
    WHERE,
    run_dual,
    run_tape,
)

__all__ = ["Tape", "TapeCache", "TracedBool", "Tracer", "evaluate_method", "record", "recording"]

# ----------------------------------------------------------------------------------------------
# recording


class _Recorder:
    """The operations recorded so far, their registers and constants."""

    def __init__(self, n_inputs: int):
        self.active = True
        self.tainted = ""
        self.n_regs = n_inputs
        self.ops: list[tuple[Any, ...]] = []  # ("k", op, out, a, b, c) or ("h", fn, out, args)
        self.consts: dict[tuple[bytes, bytes], int] = {}

    def taint(self, why: str) -> None:
        if not self.tainted:
            self.tainted = why

    def reg(self) -> int:
        self.n_regs += 1
        return self.n_regs - 1

    def const(self, lo: Any, hi: Any) -> int:
        lo, hi = np.float64(lo), np.float64(hi)
        key = (lo.tobytes(), hi.tobytes())
        if key not in self.consts:
            self.consts[key] = self.reg()
        return self.consts[key]

    def kernel_op(self, op: int, a: int, b: int = 0, c: int = 0) -> int:
        out = self.reg()
        self.ops.append(("k", op, out, a, b, c))
        return out

    def guard(self, op: int, a: int, b: int = 0) -> None:
        self.ops.append(("k", op, 0, a, b, 0))

    def host_op(self, fn: Any, *args: int) -> int:
        out = self.reg()
        self.ops.append(("h", fn, out, args))
        return out


_ACTIVE: list[_Recorder] = []


def recording() -> bool:
    """Whether a tape is being recorded (memos keyed on interval values must step aside: reading
    a tracer's ends taints the recording)."""
    return bool(_ACTIVE)


class Tracer(IVal):
    """An interval array being recorded: its real ends and its register in the tape."""

    __slots__ = ("_hi", "_lo", "_rec", "_reg")

    @classmethod
    def make(cls, rec: _Recorder, reg: int, lo: np.ndarray, hi: np.ndarray) -> Tracer:
        obj = object.__new__(cls)
        obj._rec, obj._reg, obj._lo, obj._hi = rec, reg, lo, hi
        return obj

    # reading the ends: a path the tape does not follow (see the module docstring)
    @property
    def lo(self) -> np.ndarray:  # type: ignore[override]
        if self._rec.active:
            self._rec.taint("reads .lo")
        return self._lo

    @property
    def hi(self) -> np.ndarray:  # type: ignore[override]
        if self._rec.active:
            self._rec.taint("reads .hi")
        return self._hi

    def _operand(self, o: Any) -> tuple[np.ndarray, np.ndarray, int] | None:
        """``(lo, hi, register)`` of another operand in this recording (None: taint)."""
        return _operand(self._rec, o)

    def _bin(self, name: str, other: Any, swap: bool = False) -> Any:
        rec = self._rec
        if not rec.active:
            return IVal._bin(IVal.raw(self._lo, self._hi), name, other, swap)
        o = self._operand(other)
        if o is None:
            if not _is_number_like(other):
                return NotImplemented
            return IVal._bin(IVal.raw(self._lo, self._hi), name, _plain(other), swap)
        a, b = ((o[0], o[1], o[2]), (self._lo, self._hi, self._reg))
        if not swap:
            a, b = b, a
        code = {"add": ADD, "sub": SUB, "mul": MUL, "div": DIV}[name]
        lo, hi = _pair(code, _OPS[name][1], (a[0], a[1]), (b[0], b[1]))
        return Tracer.make(rec, rec.kernel_op(code, a[2], b[2]), lo, hi)

    # defined here (not only inherited): with a plain interval on the left, Python tries the
    # subclass's reflected method first
    def __add__(self, o: Any) -> Any:
        return self._bin("add", o)

    def __radd__(self, o: Any) -> Any:
        return self._bin("add", o, True)

    def __sub__(self, o: Any) -> Any:
        return self._bin("sub", o)

    def __rsub__(self, o: Any) -> Any:
        return self._bin("sub", o, True)

    def __mul__(self, o: Any) -> Any:
        return self._bin("mul", o)

    def __rmul__(self, o: Any) -> Any:
        return self._bin("mul", o, True)

    def __truediv__(self, o: Any) -> Any:
        return self._bin("div", o)

    def __rtruediv__(self, o: Any) -> Any:
        return self._bin("div", o, True)

    def __gt__(self, o: Any) -> IBool:
        return self._cmp(o, True, False)

    def __ge__(self, o: Any) -> IBool:
        return self._cmp(o, False, False)

    def __lt__(self, o: Any) -> IBool:
        return self._cmp(o, True, True)

    def __le__(self, o: Any) -> IBool:
        return self._cmp(o, False, True)

    def __neg__(self) -> IVal:
        if not self._rec.active:
            return IVal.raw(-self._hi, -self._lo)
        return Tracer.make(self._rec, self._rec.kernel_op(NEG, self._reg), -self._hi, -self._lo)

    def __abs__(self) -> IVal:
        return _host(ival.Interval.__abs__, self)

    def __pow__(self, p: int) -> IVal:
        if p == 2 and self._rec.active:
            from hybridnav.verify._interval import isqr

            lo, hi = isqr((self._lo, self._hi))
            return Tracer.make(self._rec, self._rec.kernel_op(SQR, self._reg), lo, hi)
        return IVal.__pow__(IVal.raw(self.lo, self.hi), p)

    def _cmp(self, other: Any, strict: bool, flip: bool) -> IBool:
        rec = self._rec
        o = self._operand(other) if rec.active else None
        if o is None:
            return IVal._cmp(IVal.raw(self.lo, self.hi), _plain(other), strict, flip)
        a, b = ((o[0], o[1], o[2]), (self._lo, self._hi, self._reg)) if flip else \
            ((self._lo, self._hi, self._reg), (o[0], o[1], o[2]))
        if strict:
            must, may = a[0] > b[1], a[1] > b[0]
        else:
            must, may = a[0] >= b[1], a[1] >= b[0]
        return TracedBool.make(rec, rec.kernel_op(GT if strict else GE, a[2], b[2]), must, may)

    def __eq__(self, other: Any) -> IBool:  # type: ignore[override]
        rec = self._rec
        o = self._operand(other) if rec.active else None
        if o is None:
            return IVal.__eq__(IVal.raw(self.lo, self.hi), _plain(other))
        al, ah, bl, bh = self._lo, self._hi, o[0], o[1]
        return TracedBool.make(rec, rec.kernel_op(EQ, self._reg, o[2]),
                               (al == ah) & (bl == bh) & (al == bl), (al <= bh) & (bl <= ah))

    def __ne__(self, other: Any) -> IBool:  # type: ignore[override]
        return ~(self == other)

    __hash__ = object.__hash__


class TracedBool(IBool):
    """A three-valued truth array being recorded (``must``, ``may`` and its register)."""

    __slots__ = ("_may", "_must", "_rec", "_reg")

    @classmethod
    def make(cls, rec: _Recorder, reg: int, must: np.ndarray, may: np.ndarray) -> TracedBool:
        obj = object.__new__(cls)
        obj._rec, obj._reg = rec, reg
        obj._must = np.asarray(must, dtype=bool)
        obj._may = np.asarray(may, dtype=bool) | obj._must
        return obj

    @property
    def must(self) -> np.ndarray:  # type: ignore[override]
        if self._rec.active:
            self._rec.taint("reads .must")
        return self._must

    @property
    def may(self) -> np.ndarray:  # type: ignore[override]
        if self._rec.active:
            self._rec.taint("reads .may")
        return self._may

    def _logic(self, o: Any, op: int) -> IBool:
        rec = self._rec
        other = _truth_operand(rec, o) if rec.active else None
        if other is None:
            plain = IBool(self.must, self.may)
            return plain & o if op == AND else plain | o
        must, may = (self._must & other[0], self._may & other[1]) if op == AND else \
            (self._must | other[0], self._may | other[1])
        return TracedBool.make(rec, rec.kernel_op(op, self._reg, other[2]), must, may)

    def __and__(self, o: Any) -> IBool:
        return self._logic(o, AND)

    __rand__ = __and__

    def __or__(self, o: Any) -> IBool:
        return self._logic(o, OR)

    __ror__ = __or__

    def __invert__(self) -> IBool:
        rec = self._rec
        if not rec.active:
            return IBool(~self._may, ~self._must)
        return TracedBool.make(rec, rec.kernel_op(NOT, self._reg), ~self._may, ~self._must)


def _is_number_like(v: Any) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer, np.ndarray, IVal))


def _plain(v: Any) -> Any:
    """``v`` with a tracer replaced by its plain interval (reading its ends: a taint)."""
    if isinstance(v, Tracer):
        return IVal.raw(v.lo, v.hi)
    return v


def _operand(rec: _Recorder, o: Any) -> tuple[np.ndarray, np.ndarray, int] | None:
    """``(lo, hi, register)`` of an interval operand of the recording ``rec``: a tracer of it, or a
    constant (a number, a 0-d array or interval); ``None`` (and a taint) for anything else."""
    if isinstance(o, Tracer):
        if o._rec is rec:
            return o._lo, o._hi, o._reg
        rec.taint("a tracer of another recording")
        return None
    if isinstance(o, (bool, np.bool_)):
        rec.taint("a truth value as a number")
        return None
    if isinstance(o, IVal):
        lo, hi = np.asarray(o.lo, dtype=float), np.asarray(o.hi, dtype=float)
    elif isinstance(o, (int, float, np.floating, np.integer, np.ndarray)):
        lo = hi = np.asarray(o, dtype=float)
    else:
        rec.taint(f"an operand of type {type(o).__name__}")
        return None
    if lo.size != 1 or hi.size != 1 or lo.ndim > 1 or hi.ndim > 1:
        rec.taint("a batch array that is not a tracer")
        return None
    lo, hi = lo.reshape(()), hi.reshape(())
    return lo, hi, rec.const(lo, hi)


def _truth_operand(rec: _Recorder, o: Any) -> tuple[np.ndarray, np.ndarray, int] | None:
    """``(must, may, register)`` of a truth operand (a traced one or a constant Python/0-d bool)."""
    if isinstance(o, TracedBool):
        if o._rec is rec:
            return o._must, o._may, o._reg
        rec.taint("a truth value of another recording")
        return None
    if isinstance(o, IBool):
        must, may = np.asarray(o.must), np.asarray(o.may)
    elif isinstance(o, (bool, np.bool_)) or (isinstance(o, np.ndarray) and o.dtype == bool):
        must = may = np.asarray(o, dtype=bool)
    else:
        rec.taint(f"a truth operand of type {type(o).__name__}")
        return None
    if must.size != 1 or may.size != 1 or must.ndim > 1 or may.ndim > 1:
        rec.taint("a batch truth array that is not traced")
        return None
    must, may = must.reshape(()), may.reshape(()) | must.reshape(())
    return must, may, rec.const(float(must), float(may))


def _host(fn: Any, *args: Any) -> Any:
    """crival's ``fn`` on tracers (recorded as a host operation between kernel runs)."""
    rec = next((a._rec for a in args if isinstance(a, Tracer) and a._rec.active), None)
    ops = [_operand(rec, a) for a in args] if rec is not None else [None]
    if rec is None or any(o is None for o in ops):
        lo, hi = ival_op(fn, *((a.lo, a.hi) for a in map(_as_plain_ival, args)))
        return IVal.raw(lo, hi)
    lo, hi = ival_op(fn, *((o[0], o[1]) for o in ops))
    return Tracer.make(rec, rec.host_op(fn, *(o[2] for o in ops)), lo, hi)


def _as_plain_ival(a: Any) -> IVal:
    if isinstance(a, Tracer):
        return IVal.raw(a.lo, a.hi)
    if isinstance(a, IVal):
        return a
    x = np.asarray(a, dtype=float)
    return IVal.raw(x, x)


def _traced(*vals: Any) -> _Recorder | None:
    for v in vals:
        if isinstance(v, (Tracer, TracedBool)) and v._rec.active:
            return v._rec
    return None


# the interval namespace's functions while recording (set on the instance, removed afterwards)


def _unary(name: str) -> Callable[[Any], Any]:
    plain = getattr(type(ixp), name)
    fn = getattr(ival, name)

    def traced(a: Any) -> Any:
        if isinstance(a, Tracer) and a._rec.active:
            return _host(fn, a)
        return plain(ixp, a)

    return traced


def _atan2(y: Any, x: Any) -> Any:
    rec = _traced(y, x)
    if rec is None:
        return type(ixp).atan2(ixp, y, x)
    yo, xo = _operand(rec, y), _operand(rec, x)
    if yo is None or xo is None:
        return type(ixp).atan2(ixp, _plain(y), _plain(x))
    if np.any((xo[1] < 0.0) & (yo[0] <= 0.0) & (yo[1] >= 0.0)):  # across the cut: not traced
        rec.taint("atan2 across its cut")
        return type(ixp).atan2(ixp, _plain(y), _plain(x))
    rec.guard(NOCUT, yo[2], xo[2])
    lo, hi = ival_op(ival.atan2, (yo[0], yo[1]), (xo[0], xo[1]))
    return Tracer.make(rec, rec.host_op(ival.atan2, yo[2], xo[2]), lo, hi)


def _ends(op: int, name: str) -> Callable[[Any, Any], Any]:
    plain = getattr(type(ixp), name)
    np_fn = np.minimum if op == MIN else np.maximum

    def traced(a: Any, b: Any) -> Any:
        rec = _traced(a, b)
        if rec is None:
            return plain(ixp, a, b)
        ao, bo = _operand(rec, a), _operand(rec, b)
        if ao is None or bo is None:
            return plain(ixp, _plain(a), _plain(b))
        return Tracer.make(rec, rec.kernel_op(op, ao[2], bo[2]), np_fn(ao[0], bo[0]), np_fn(ao[1], bo[1]))

    return traced


def _wrap_angle(a: Any) -> Any:
    if not (isinstance(a, Tracer) and a._rec.active):
        return type(ixp).wrap_angle(ixp, a)
    rec = a._rec
    if not np.all((a._lo > -math.pi) & (a._hi < math.pi)):
        rec.taint("wrap_angle beyond ±pi")
        return type(ixp).wrap_angle(ixp, _plain(a))
    rec.guard(INSIDE, a._reg)  # inside (-pi, pi): wrap_angle is the identity
    return a


def _where(c: Any, a: Any, b: Any) -> Any:
    from hybridnav.verify._namespace import _is_truth

    rec = _traced(c, a, b)
    if rec is None:
        return type(ixp).where(ixp, c, a, b)
    if _is_truth(a) or _is_truth(b) or not (isinstance(a, IVal) or isinstance(b, IVal)):
        # a selection of truth values, or of plain numbers (a number or an interval, by the data)
        rec.taint("where of this kind")
        return type(ixp).where(ixp, _plain(c), _plain(a), _plain(b))
    co, ao, bo = _truth_operand(rec, c), _operand(rec, a), _operand(rec, b)
    if co is None or ao is None or bo is None:
        return type(ixp).where(ixp, _plain(c), _plain(a), _plain(b))
    must, may = co[0], co[1]
    if not isinstance(c, TracedBool) and must == may:
        # one decided condition for the whole batch: the chosen side (at the batch's shape)
        side, chosen = (ao, a) if must else (bo, b)
        shape = np.broadcast_shapes(ao[0].shape, bo[0].shape)
        # (a constant side is a series of its own on Taylor series: a register that is not a constant)
        reg = side[2] if isinstance(chosen, Tracer) else rec.kernel_op(MIN, side[2], side[2])
        return Tracer.make(rec, reg, np.array(np.broadcast_to(side[0], shape), dtype=float),
                           np.array(np.broadcast_to(side[1], shape), dtype=float))
    lo = np.where(must, ao[0], np.where(may, np.minimum(ao[0], bo[0]), bo[0]))
    hi = np.where(must, ao[1], np.where(may, np.maximum(ao[1], bo[1]), bo[1]))
    return Tracer.make(rec, rec.kernel_op(WHERE, ao[2], bo[2], co[2]), np.asarray(lo, float), np.asarray(hi, float))


_PATCHES: dict[str, Any] = {
    **{name: _unary(name) for name in ("sqrt", "sin", "cos", "exp", "tanh")},
    "atan2": _atan2,
    "minimum": _ends(MIN, "minimum"),
    "maximum": _ends(MAX, "maximum"),
    "where": _where,
    "wrap_angle": _wrap_angle,
}


# ----------------------------------------------------------------------------------------------
# tapes


_UNARY = (SQR, NEG, NOT)
_GUARDS = (NOCUT, INSIDE)


def _reads(op: tuple[Any, ...]) -> tuple[int, ...]:
    """The registers a recorded operation reads."""
    if op[0] == "h":
        return tuple(op[3])
    code, a, b, c = op[1], op[3], op[4], op[5]
    if code in _UNARY or code == INSIDE:
        return (a,)
    return (a, b, c) if code == WHERE else (a, b)


def _schedule(ops: list[tuple[Any, ...]], outputs: Sequence[int]) -> list[list[tuple[Any, ...]]]:
    """The live operations (those the outputs or a guard need) in groups: group ``g`` holds the
    kernel operations behind ``g`` host operations at most on any path (in recorded order), then
    the host operations behind ``g + 1``. Every operation reads registers written by earlier
    groups or earlier in its own group (registers are written once), so the program is the
    recorded one with as few kernel runs as the host operations' depth allows."""
    writer = {op[2]: k for k, op in enumerate(ops) if not (op[0] == "k" and op[1] in _GUARDS)}
    live = set()
    stack = [writer[r] for r in outputs if r in writer]
    stack += [k for k, op in enumerate(ops) if op[0] == "k" and op[1] in _GUARDS]
    while stack:
        k = stack.pop()
        if k in live:
            continue
        live.add(k)
        stack.extend(writer[r] for r in _reads(ops[k]) if r in writer)
    depth: dict[int, int] = {}  # register -> host operations behind it
    groups: dict[int, list[tuple[Any, ...]]] = {}
    for k, op in enumerate(ops):
        if k not in live:
            continue
        d = max((depth.get(r, 0) for r in _reads(op)), default=0)
        host = op[0] == "h"
        if host:
            d += 1
        if k in writer.values():
            depth[op[2]] = d
        # a host operation of depth d runs after the kernel operations of depth d - 1
        groups.setdefault(2 * d - 1 if host else 2 * d, []).append(op)
    return [groups[g] for g in sorted(groups)]


class Tape:
    """A recorded straight-line interval program.

    Attributes
    ----------
    n_inputs : int
        Registers ``0 .. n_inputs - 1`` hold the inputs.
    n_regs : int
    code : ndarray of int64 of shape (K, 5)
        The kernel operations (``op, out, a, b, c``).
    segments : list
        ``(start, stop)`` runs of ``code`` and ``(fn, out, args)`` host operations, in order.
    const_rows : ndarray of int64; const_lo, const_hi : ndarray of float64
        The constant registers and their values.
    outputs : tuple of int
        The registers of the results.
    """

    def __init__(self, rec: _Recorder, n_inputs: int, outputs: Sequence[int]):
        self.n_inputs = n_inputs
        self.n_regs = rec.n_regs
        rows: list[tuple[int, ...]] = []
        self.segments: list[Any] = []
        for group in _schedule(rec.ops, outputs):
            kernel = [op[1:] for op in group if op[0] == "k"]
            if kernel:
                self.segments.append((len(rows), len(rows) + len(kernel)))
                rows.extend(kernel)
            self.segments.extend(op[1:] for op in group if op[0] == "h")
        self.code = np.array(rows, dtype=np.int64).reshape(-1, 5)
        # the series' program: a product with (or a quotient by) a constant scales every part
        consts = set(rec.consts.values())
        self.series_code = self.code.copy()
        for row in self.series_code:
            if row[0] == MUL and (row[3] in consts or row[2] in consts):
                row[4] = 1 if row[3] in consts else 2
            elif row[0] == DIV and row[3] in consts:
                row[4] = 1
        items = sorted((reg, np.frombuffer(k[0])[0], np.frombuffer(k[1])[0]) for k, reg in rec.consts.items())
        self.const_rows = np.array([r for r, _, _ in items], dtype=np.int64)
        self.const_lo = np.array([lo for _, lo, _ in items], dtype=float)
        self.const_hi = np.array([hi for _, _, hi in items], dtype=float)
        self.outputs = tuple(outputs)
        self.constants: dict[int, Any] = {}  # results that are constants, by position

    def _registers(self, lo: np.ndarray, hi: np.ndarray, D: int,
                   parts: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Registers ``(R, D, N)`` holding the inputs (values ``lo, hi`` (N, n_inputs); parts
        ``1..D-1`` the given ``parts`` (D - 1, N, n_inputs), else the unit derivative directions)
        and the constants (parts ``1..D-1`` zero)."""
        N = lo.shape[0]
        rl = np.empty((self.n_regs, D, N))
        rh = np.empty((self.n_regs, D, N))
        rl[: self.n_inputs, 0] = lo.T
        rh[: self.n_inputs, 0] = hi.T
        if D > 1:
            if parts is None:
                unit = np.zeros((self.n_inputs, D - 1, N))
                unit[np.arange(self.n_inputs), np.arange(self.n_inputs)] = 1.0
                parts = (unit, unit)
            else:
                parts = (parts[0].transpose(2, 0, 1), parts[1].transpose(2, 0, 1))
            rl[: self.n_inputs, 1:] = parts[0]
            rh[: self.n_inputs, 1:] = parts[1]
            rl[self.const_rows, 1:] = 0.0
            rh[self.const_rows, 1:] = 0.0
        if self.const_rows.size:
            rl[self.const_rows, 0] = self.const_lo[:, None]
            rh[self.const_rows, 0] = self.const_hi[:, None]
        return rl, rh

    def dual(self, lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]] | None:
        """The outputs and their gradients with respect to the inputs on boxes ``lo, hi`` (N,
        n_inputs), as the order-0 Taylor series of ``Jet.variables(lo, hi, duals=True)`` give
        them: ``[(lo, hi) (1 + n_inputs, N), ...]`` (part 0 the value); ``None`` where the series
        would have no derivative somewhere (the plain evaluation raises ``NotSmooth`` there)."""
        return self._series(*self._registers(lo, hi, 1 + self.n_inputs), False)

    def series1(self, c_lo: np.ndarray, c_hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]] | None:
        """The outputs on Taylor series of order 1 without duals, coefficients ``c_lo, c_hi`` (2,
        N, n_inputs) (the ``ode_taylor`` coefficients of a flow: a Lie derivative), as the series
        give them: ``[(lo, hi) (2, N), ...]``; ``None`` where the series raises ``NotSmooth``."""
        return self._series(*self._registers(c_lo[0], c_hi[0], 2, (c_lo[1:], c_hi[1:])), True)

    def _series(self, rl: np.ndarray, rh: np.ndarray, order1: bool) -> list[tuple[np.ndarray, np.ndarray]] | None:
        shared: dict[int, Any] = {}  # sin and cos of one register share one evaluation
        for seg in self.segments:
            if len(seg) == 2:
                if not run_dual(self.series_code, rl, rh, seg[0], seg[1], order1):
                    return None
            elif not _dual_host(seg[0], rl, rh, seg[1], seg[2], order1, shared):
                return None
        return [(rl[o].copy(), rh[o].copy()) for o in self.outputs]

    def __call__(self, lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]] | None:
        """The outputs ``[(lo, hi) (N,), ...]`` on input boxes ``lo, hi`` (N, n_inputs); ``None``
        where a guard fails (evaluate plainly)."""
        rl, rh = self._registers(lo, hi, 1)
        rl, rh = rl[:, 0], rh[:, 0]
        for seg in self.segments:
            if len(seg) == 2:
                if not run_tape(self.code, rl, rh, seg[0], seg[1]):
                    return None
            else:
                fn, out, args = seg
                rl[out], rh[out] = ival_op(fn, *((rl[a], rh[a]) for a in args))
        return [(rl[o].copy(), rh[o].copy()) for o in self.outputs]


def _dual_host(fn: Any, rl: np.ndarray, rh: np.ndarray, out: int, args: Sequence[int], order1: bool,
               shared: dict[int, Any]) -> bool:
    """Host operation ``fn`` on series registers (R, D, N): the value by crival, the other parts by
    the chain rule as the Taylor-series kernels form them: at order 0 with duals (``jet_sqrt``,
    ``jet_sincos``, ``jet_exp``, ``jet_tanh``, ``Jet.__abs__``, ``Jet.atan2_with``), or, with
    ``order1``, coefficient 1 of series of order 1 (the recurrences' ``1 * a_1`` and ``/ 1``,
    each rounded outward, and the Clarke hull of ``abs`` at its kink). False where the series
    has no derivative (``sqrt`` at an interval reaching 0, ``abs`` at its kink with duals)."""
    from hybridnav.verify._interval import iadd, idiv, imul, isqr, isub

    a = args[0]
    v0 = (rl[a, 0], rh[a, 0])
    da = (rl[a, 1:], rh[a, 1:])
    one = np.asarray(1.0)
    if order1:  # the recurrences' scaled derivative 1 * a_1
        d1 = imul(da, (one, one))
    if fn is ival.Interval.__abs__:
        pos, neg = v0[0] >= 0.0, v0[1] <= 0.0
        kink = ~(pos | neg)
        if kink.any() and not order1:
            return False
        sel = pos[None, :]
        lo, hi = rl[a].copy(), rh[a].copy()
        rl[out], rh[out] = np.where(sel, lo, -hi), np.where(sel, hi, -lo)
        if kink.any():  # the Clarke hull of both sides' coefficient 1, the exact value
            rl[out, 0] = np.where(kink, 0.0, rl[out, 0])
            rh[out, 0] = np.where(kink, np.maximum(-v0[0], v0[1]), rh[out, 0])
            rl[out, 1:] = np.where(kink, np.minimum(lo[1:], -hi[1:]), rl[out, 1:])
            rh[out, 1:] = np.where(kink, np.maximum(hi[1:], -lo[1:]), rh[out, 1:])
        return True
    if fn is ival.atan2:
        x0, dx = (rl[args[1], 0], rh[args[1], 0]), (rl[args[1], 1:], rh[args[1], 1:])
        v = ival_op(ival.atan2, v0, x0)
        if order1:
            num = isub(imul(x0, d1), imul(v0, imul(dx, (one, one))))
            d = idiv(idiv(num, iadd(isqr(x0), isqr(v0))), (one, one))
        else:
            r = iadd(ival_op(ival.sqr, x0), ival_op(ival.sqr, v0))
            d = idiv(isub(imul(x0, da), imul(v0, dx)), r)
    elif fn is ival.sqrt:
        if np.any(v0[0] <= 0.0):
            return False
        v = ival_op(ival.sqrt, v0)
        two = np.asarray(2.0)
        d = idiv(da, imul((two, two), v))
    elif fn is ival.sin or fn is ival.cos:
        if a not in shared:
            shared[a] = (ival_op(ival.sin, v0), ival_op(ival.cos, v0))
        sv, cv = shared[a]
        if order1:
            if fn is ival.sin:
                v, d = sv, idiv(imul(d1, cv), (one, one))
            else:
                q = idiv(imul(d1, sv), (one, one))
                v, d = cv, (-q[1], -q[0])
        elif fn is ival.sin:
            v, d = sv, imul(cv, da)
        else:
            p = imul(sv, da)
            v, d = cv, (-p[1], -p[0])
    elif fn is ival.exp:
        v = ival_op(ival.exp, v0)
        d = idiv(imul(d1, v), (one, one)) if order1 else imul(v, da)
    elif fn is ival.tanh:
        v = ival_op(ival.tanh, v0)
        m = isub((one, one), isqr(v))
        d = idiv(imul(d1, m), (one, one)) if order1 else imul(m, da)
    else:
        return False
    rl[out, 0], rh[out, 0] = v
    rl[out, 1:], rh[out, 1:] = d
    return True


def record(fn: Callable[[Sequence[IVal]], Sequence[Any]], lo: np.ndarray,
           hi: np.ndarray) -> tuple[Tape | None, list[Any], str]:
    """Evaluate ``fn`` on the input boxes ``lo, hi`` (N, d) as components, recording a tape.

    Returns ``(tape, results, why)``: the tape (``None`` when the evaluation left what a tape
    follows, ``why`` saying how, or gave a result that is not traced) and ``fn``'s results (the
    plain evaluation's values; tracers are returned as plain intervals)."""
    d = lo.shape[1]
    rec = _Recorder(d)
    comps = [Tracer.make(rec, k, np.ascontiguousarray(lo[:, k]), np.ascontiguousarray(hi[:, k])) for k in range(d)]
    _ACTIVE.append(rec)
    for name, f in _PATCHES.items():
        setattr(ixp, name, f)
    try:
        out = list(fn(comps))
    finally:
        for name in _PATCHES:
            delattr(ixp, name)
        _ACTIVE.pop()
        rec.active = False
    results = [IVal.raw(v._lo, v._hi) if isinstance(v, Tracer) else v for v in out]
    if rec.tainted:
        return None, results, rec.tainted
    if not all(isinstance(v, Tracer) or _is_constant(v) for v in out) or not any(isinstance(v, Tracer) for v in out):
        return None, results, "a result that is not traced"
    tape = Tape(rec, d, [v._reg for v in out if isinstance(v, Tracer)])
    tape.constants = {k: v for k, v in enumerate(out) if not isinstance(v, Tracer)}
    return tape, results, ""


def _is_constant(v: Any) -> bool:
    """A result that is the same for every input: a number (or a 0-d array or interval)."""
    if isinstance(v, (bool, np.bool_)):
        return False
    if isinstance(v, (int, float, np.floating, np.integer)):
        return True
    return isinstance(v, (IVal, np.ndarray)) and not isinstance(v, Tracer) and np.ndim(v.lo if isinstance(v, IVal) else v) == 0


class TapeCache:
    """Tapes of one function per key, recorded at the first evaluations (a recording that fails
    is retried a few times: a taint may depend on the data, such as ``atan2`` across its cut).

    ``evaluate(key, fn, lo, hi)`` returns ``fn``'s results on the boxes as ``(lo, hi)`` pairs
    (plain evaluation whenever the kernels are off, no tape is held or a guard fails)."""

    RETRIES = 3

    def __init__(self) -> None:
        self.tapes: dict[Any, Tape | int] = {}
        self.checked: dict[Any, int] = {}  # dual replays found equal to the series (-1: differs)
        self.stats = {"replayed": 0, "recorded": 0, "plain": 0, "dual": 0, "dual_plain": 0, "dual_not_smooth": 0,
                      "dual_differs": 0}

    def evaluate(self, key: Any, fn: Callable[[Sequence[IVal]], Sequence[Any]], lo: np.ndarray,
                 hi: np.ndarray) -> list[Any]:
        entry = self.tapes.get(key, 0)
        if isinstance(entry, Tape) and kernels_enabled():
            out = entry(lo, hi)
            if out is not None:
                self.stats["replayed"] += 1
                traced = iter(out)
                return [entry.constants[k] if k in entry.constants else IVal.raw(*next(traced))
                        for k in range(len(out) + len(entry.constants))]
        # (a batch of at least two: a constant is then told from the data by its size)
        if isinstance(entry, int) and entry < self.RETRIES and lo.shape[0] > 1 and kernels_enabled() \
                and not recording():
            try:
                tape, results, _ = record(fn, lo, hi)
            except Exception:  # (a tracer where the code wants something else: evaluate plainly)
                tape = results = None
            self.tapes[key] = tape if tape is not None else entry + 1
            self.stats["recorded"] += 1
            if results is not None:
                return results
        self.stats["plain"] += 1
        return list(fn(list(components(lo, hi))))

    VALIDATE = 2  # dual replays checked against the series evaluation, per key

    def gradient(self, key: Any, fn: Callable[[Sequence[IVal]], Sequence[Any]], lo: np.ndarray, hi: np.ndarray,
                 plain: Callable[[], Any]) -> Any:
        """The single result of the key's function on ``Jet.variables(lo, hi, duals=True)`` (boxes
        (N, d)): by the tape's dual replay where the key holds a tape, else ``plain()`` (see
        :meth:`_series`)."""
        from hybridnav.verify._jet import Jet

        return self._series(key, fn, lo, hi, plain, lambda tape: tape.dual(lo, hi),
                            lambda lo_, hi_: Jet(np.ascontiguousarray(lo_.T)[None], np.ascontiguousarray(hi_.T)[None]))

    def series1(self, key: Any, fn: Callable[[Sequence[IVal]], Sequence[Any]], c_lo: np.ndarray, c_hi: np.ndarray,
                plain: Callable[[], Any]) -> Any:
        """The single result of the key's function on Taylor series of order 1 without duals with
        coefficients ``c_lo, c_hi`` (2, N, d) (a Lie derivative's), as a ``Jet`` (2, N, 1): by the
        tape's order-1 replay where the key holds a tape, else ``plain()`` (see :meth:`_series`)."""
        from hybridnav.verify._jet import Jet

        return self._series(key, fn, c_lo[0], c_hi[0], plain, lambda tape: tape.series1(c_lo, c_hi),
                            lambda lo_, hi_: Jet(lo_[:, :, None], hi_[:, :, None]))

    def _series(self, key: Any, fn: Callable[[Sequence[IVal]], Sequence[Any]], lo: np.ndarray, hi: np.ndarray,
                plain: Callable[[], Any], replay: Callable[[Tape], Any], as_jet: Callable[[Any, Any], Any]) -> Any:
        """A Taylor-series evaluation by a replay of the key's tape (recorded on the values ``lo,
        hi`` (N, d) if the key has none yet); ``plain()`` where there is none, the kernels are
        off, or (Clarke hulls asked for) a replay has no derivative. The first replays of a kind
        per key are checked against ``plain()`` bit for bit (a function whose series evaluation
        takes another path than its interval one, by the types, then keeps ``plain()``); after
        that a replay without derivative raises ``NotSmooth`` as the series does."""
        from hybridnav.verify._jet import _CLARKE

        entry = self.tapes.get(key, 0)
        if isinstance(entry, int) and entry < self.RETRIES and lo.shape[0] > 1:
            self.evaluate(key, fn, lo, hi)  # (records the key's tape, if it can)
        tape = self.tapes.get(key)
        kind = (key, replay.__code__)
        if not isinstance(tape, Tape) or len(tape.outputs) != 1 or tape.constants or not kernels_enabled() \
                or self.checked.get(kind, 0) < 0:
            return plain()
        out = replay(tape)
        if out is None:
            if self.checked.get(kind, 0) >= self.VALIDATE and not _CLARKE.get():
                self.stats["dual_not_smooth"] += 1
                raise NotSmooth("no derivative on the interval (a kink, a cut or a square root at 0)")
            self.stats["dual_plain"] += 1
            return plain()
        m = as_jet(*out[0])
        if self.checked.get(kind, 0) < self.VALIDATE:
            try:
                ref = plain()
            except Exception:
                self.checked[kind] = -1
                raise
            same = type(ref) is type(m) and ref.lo.shape == m.lo.shape and \
                np.array_equal(ref.lo, m.lo, equal_nan=True) and np.array_equal(ref.hi, m.hi, equal_nan=True)
            self.checked[kind] = self.checked.get(kind, 0) + 1 if same else -1
            if not same:
                self.stats["dual_differs"] += 1
                return ref
        self.stats["dual"] += 1
        return m


_BOUND: weakref.WeakKeyDictionary[Any, TapeCache] = weakref.WeakKeyDictionary()


def evaluate_method(fn: Callable[[Sequence[Any]], Sequence[Any]], lo: np.ndarray, hi: np.ndarray) -> list[Any]:
    """``fn`` on the boxes ``lo, hi`` (N, d) as components, by a tape where ``fn`` is a bound
    method (its tapes kept with the object, per method); other callables are evaluated plainly."""
    owner, func = getattr(fn, "__self__", None), getattr(fn, "__func__", None)
    if owner is None or func is None:
        return list(fn(list(components(lo, hi))))
    try:
        cache = _BOUND.get(owner)
        if cache is None:
            cache = _BOUND[owner] = TapeCache()
    except TypeError:  # an owner without a hash or weak references
        return list(fn(list(components(lo, hi))))
    return cache.evaluate(func, fn, lo, hi)
