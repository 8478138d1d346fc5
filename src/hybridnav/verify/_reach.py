"""Guaranteed reachability of a :class:`VerifiableSystem` (docs/seed000_001.md §0.5, Algorithms 1–2).

The reachable set is carried as *branches*, one per mode, each a batch of sets (Lohner form or
boxes) that advance together on a common time grid. One step:

1. every set advances by ``h``: in a bounding mode ``sigma`` by the bracketing system from its
   box's corners (redone in mode 0 when the signs on the step's enclosure differ from ``sigma``),
   in mode 0 by the Lohner interval Taylor method (:mod:`._integrate`); the signs on the
   enclosure select ``sigma`` for the next step (Algorithm 1). In a ``first_order`` mode the
   sets whose field has no Taylor series take :func:`~._integrate.clarke_step` instead (and the
   next step is at most ``crossing_step``);
2. each outgoing transition's margin is evaluated on the step's enclosure with three outcomes:
   never (the margin's upper bound is ``<= 0``, or its Lie derivative proves it cannot rise
   through 0), surely (positive on the end box: the set leaves the mode), possibly: the part of
   the enclosure on the margin's zero level is paved out, contracted onto that level (interval
   Newton, in the source's and the target's chart) and enters the target mode, flowing there for
   up to ``h``; that entry is checked again (a chain of jumps within the step, pruned
   by what the entry implies about the target's invariant), up to ``max_chain`` jumps; what an
   entry holds at the step end is also bounded by the source's own flow plus ``h`` times the
   rate difference of the modes entered (the time-parametrised crossing, :class:`_Anchor`);
3. the step's envelope is the hull of every enclosure, in output coordinates.

A sampled system (``VerifiableSystem.period``) has steps that end on its sampling instants, where
every set is mapped by its mode's ``sample`` (the held input reset) after that instant's jumps.

Margins are evaluated in the mean-value form intersected with the natural form. When a crossing
is possible the step is shortened to ``crossing_step`` (the entry sets are then
small); sets are bisected when the a-priori enclosure cannot be found, and merged when a branch
holds more than ``max_boxes``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hybridnav.verify._bounding import bounding_rhs, face_boxes, face_signs
from hybridnav.verify._integrate import (
    LohnerSet,
    StepOutcome,
    affine_update,
    apriori_enclosure,
    apriori_faces,
    clarke_step,
    direct_step,
    lohner_step,
    matmat,
    matvec,
)
from hybridnav.verify._interval import IVal, NotSmooth, iadd
from hybridnav.verify._interval import components as _comps
from hybridnav.verify._interval import stack_bounds as _stack
from hybridnav.verify._jet import Jet, ode_taylor
from hybridnav.verify._namespace import interval_namespace as ixp
from hybridnav.verify._sampled import sampled_sets
from hybridnav.verify._taylor_model import TaylorModel
from hybridnav.verify._taylor_sets import TaylorSet, restarted, split_grown, taylor_step
from hybridnav.verify._system import (
    Box,
    ChartPoint,
    Mode,
    Transition,
    VerifiableSystem,
    split_counts,
)
from hybridnav.verify._tape import TapeCache, evaluate_method, recording

__all__ = ["CROSSING_STEP", "Envelope", "StepRecord", "reach"]

#: The largest step (s) while a guard may be crossed, unless the system or the caller says otherwise.
CROSSING_STEP = 0.005


# ----------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class StepRecord:
    """How one branch advanced in one step (kept when ``reach(..., record=True)``).

    Attributes
    ----------
    t0, t1 : float
    mode : str
        Mode name.
    used_bounding : ndarray of bool of shape (N,)
        Per set: the accepted step used a bounding pair (else mode 0).
    lower_faces, upper_faces : ndarray of shape (N, d, 2)
        The ranges of each bound's own coordinate on which the signs were decided (the bounding
        attempt's enclosure, or the step-start box when the step began in mode 0).
    box : ndarray of shape (N, d, 2)
        The range of every coordinate on those faces.
    """

    t0: float
    t1: float
    mode: str
    used_bounding: np.ndarray
    lower_faces: np.ndarray
    upper_faces: np.ndarray
    box: np.ndarray


@dataclass(frozen=True)
class Envelope:
    """Boxes enclosing every trajectory of the closed loop from the initial box.

    Attributes
    ----------
    state_names : tuple of str
    t0, t1 : ndarray of shape (S,)
        Step intervals (``t1[k] == t0[k + 1]``).
    lo, hi : ndarray of shape (S, n)
        Enclosure of the states over ``[t0, t1]`` (output coordinates; angles unwrapped).
    end_lo, end_hi : ndarray of shape (S, n)
        Enclosure of the states at ``t1``.
    modes : tuple of tuple of str
        Mode labels possible in each step.
    boxes : tuple of (ndarray, ndarray)
        Per step, the individual enclosures ``(lo (M, n), hi (M, n))`` whose hull is
        ``lo, hi`` (finer than the hull: used for clearance bounds).
    horizon : float
    complete : bool
        The enclosure reaches the horizon (else ``reason`` says why it stopped).
    reason : str or None
    modes_visited : tuple of str
        Labels in order of first appearance.
    goal_time : float or None
        First step end by which every trajectory is in the system's goal mode.
    diagnostics : mapping
        Counts and timings (steps, bounding, mode-0 and first-order set-steps, of these the
        set-steps of the differential inclusion, redone steps, crossings, largest batch, seconds,
        CPU seconds).
    records : tuple of StepRecord
        Empty unless recorded.
    """

    state_names: tuple[str, ...]
    t0: np.ndarray
    t1: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    end_lo: np.ndarray
    end_hi: np.ndarray
    modes: tuple[tuple[str, ...], ...]
    boxes: tuple[tuple[np.ndarray, np.ndarray], ...]
    horizon: float
    complete: bool
    reason: str | None
    modes_visited: tuple[str, ...]
    goal_time: float | None
    diagnostics: Mapping[str, Any] = field(default_factory=dict)
    records: tuple[StepRecord, ...] = ()

    @property
    def n_steps(self) -> int:
        return int(self.t0.shape[0])

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Enclosure ``(lo, hi)`` of the states at time ``t`` (the step containing ``t``)."""
        k = int(np.searchsorted(self.t1, t, side="left"))
        if k >= self.n_steps or t < self.t0[0]:
            raise ValueError(f"Envelope.at: t={t} outside [{self.t0[0]}, {self.t1[-1]}]")
        if t == self.t1[k]:
            return self.end_lo[k], self.end_hi[k]
        return self.lo[k], self.hi[k]


class _Failure(Exception):
    """The step cannot be proved at this step size (retry smaller or split)."""


class _Stop(Exception):
    """The analysis cannot continue (reason in the message)."""


# ----------------------------------------------------------------------------------------------
# per-mode model: the mode's field on augmented components (chart coordinates + uncertain params)


class _Model:
    def __init__(self, system: VerifiableSystem, mode: Mode, fixed: Mapping[str, IVal],
                 uncertain: Sequence[str]):
        self.system = system
        self.mode = mode
        self.fixed = dict(fixed)
        self.uncertain = tuple(uncertain)
        self.n = system.n
        self.d = self.n + len(self.uncertain)
        self._points: dict[Any, ChartPoint] = {}  # the last margin_args conversions

    def params(self, comps: Sequence[Any]) -> dict[str, Any]:
        p: dict[str, Any] = dict(self.fixed)
        p.update(zip(self.uncertain, comps[self.n:]))
        return p

    def rhs(self, comps: Sequence[Any]) -> tuple[Any, ...]:
        w = tuple(comps[: self.n])
        f = self.mode.field(w, self.params(comps), ixp)
        return tuple(f) + (0.0,) * (self.d - self.n)

    def to_output(self, comps: Sequence[Any]) -> tuple[Any, ...]:
        """Chart components (+ params) to output components (+ params)."""
        if self.mode.chart is None:
            return tuple(comps)
        z = self.mode.chart.from_chart(tuple(comps[: self.n]), self.params(comps), ixp)
        return tuple(z) + tuple(comps[self.n:])

    def margin_args(self, comps: Sequence[Any]) -> tuple[tuple[Any, ...], dict[str, Any]]:
        """``(z, p)`` for a margin on chart components (+ params): ``z`` the output components, a
        :class:`ChartPoint` keeping the chart coordinates where the mode has a chart."""
        p = self.params(comps)
        if self.mode.chart is None:
            return tuple(comps[: self.n]), p
        if recording():  # (a memo keyed on the values would read a tape's tracers)
            w = tuple(comps[: self.n])
            return ChartPoint(self.mode.chart.from_chart(w, p, ixp), self.mode.chart, w), p
        # the edges of a mode read their margins on the same boxes: convert them once
        key = tuple((c.lo.shape, c.lo.tobytes(), c.hi.tobytes()) if hasattr(c, "lo") else float(c) for c in comps)
        point = self._points.get(key)
        if point is None:
            w = tuple(comps[: self.n])
            point = ChartPoint(self.mode.chart.from_chart(w, p, ixp), self.mode.chart, w)
            if len(self._points) >= 4:
                self._points.pop(next(iter(self._points)))
            self._points[key] = point
        return point, p

    def from_output(self, comps: Sequence[Any]) -> tuple[Any, ...]:
        if self.mode.chart is None:
            return tuple(comps)
        w = self.mode.chart.to_chart(tuple(comps[: self.n]), self.params(comps), ixp)
        return tuple(w) + tuple(comps[self.n:])

    def output_rate(self, comps: Sequence[Any]) -> tuple[Any, ...] | None:
        """The mode's field in output coordinates on output components (+ params, rate 0);
        ``None`` for a chart mode without an ``output_field``."""
        mode = self.mode
        fn = mode.output_field if mode.output_field is not None else (mode.field if mode.chart is None else None)
        if fn is None:
            return None
        return tuple(fn(tuple(comps[: self.n]), self.params(comps), ixp)) + (0.0,) * (self.d - self.n)

    def output_rates(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Enclosure (N, d) of :meth:`output_rate` over output boxes (N, d) (non-finite rows
        ``[-inf, inf]``)."""
        if self.mode.output_field is None and self.mode.chart is not None:
            return None  # (output_rate is None)
        f = evaluate_method(self.output_rate, lo, hi)
        r_lo, r_hi = _stack(f, lo.shape[0])
        bad = ~(np.isfinite(r_lo) & np.isfinite(r_hi))
        r_lo[bad], r_hi[bad] = -np.inf, np.inf
        return r_lo, r_hi

    def output_boxes(self, sets: LohnerSet, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Output boxes (N, d) of chart sets ``{c + A r}`` lying in the chart boxes ``[lo, hi]``.

        The natural image of the box intersected with the mean-value form of the chart map on
        the set, ``g(c) + [Dg](hull([lo, hi], c)) A [r]``: an output coordinate that is a combination of
        correlated chart coordinates (the heading ``phi - alpha`` of the goal-polar chart) keeps
        the correlation the parallelepiped carries.
        """
        natural = _convert(self.to_output, lo, hi)
        if self.mode.chart is None:
            return natural
        # Dg over a box holding every segment from c to a state of the set
        d_lo, d_hi = np.minimum(lo, sets.center), np.maximum(hi, sets.center)
        try:
            jets = self.to_output(Jet.variables(d_lo, d_hi, duals=True))
        except (NotSmooth, FloatingPointError):
            return natural
        jacobian = _jacobian(jets, *lo.shape)
        if jacobian is None or not (np.all(np.isfinite(jacobian[0])) and np.all(np.isfinite(jacobian[1]))):
            return natural
        g_lo, g_hi = jacobian
        at_c = _convert(self.to_output, sets.center, sets.center)
        ga = matmat((g_lo, g_hi), (sets.A, sets.A))
        mv_lo, mv_hi = iadd(at_c, matvec(ga, (sets.r_lo, sets.r_hi)))
        ok = np.all(np.isfinite(mv_lo) & np.isfinite(mv_hi), axis=1)[:, None]
        return (np.where(ok, np.maximum(natural[0], mv_lo), natural[0]),
                np.where(ok, np.minimum(natural[1], mv_hi), natural[1]))

    def chart_sets(self, lo: np.ndarray, hi: np.ndarray) -> LohnerSet | None:
        """Output boxes (N, d) as chart sets in the mean-value form of the chart map, ``[h(c)] +
        [Dh](box) ([z] - c)`` (``h`` the map to the chart, ``c`` the box centres), kept with
        their shape (:func:`affine_update`'s ``keep_shape``): exact for an affine chart, where the
        image's hull is wider; ``None`` where it cannot be formed."""
        c = 0.5 * lo + 0.5 * hi
        try:
            jets = self.from_output(Jet.variables(lo, hi, duals=True))
        except (NotSmooth, FloatingPointError):
            return None
        jacobian = _jacobian(jets, *lo.shape)
        if jacobian is None:
            return None
        r = _offsets(lo, hi, c)
        sets, _, _, finite = affine_update(jacobian, r.lo, r.hi, *_convert(self.from_output, c, c),
                                           keep_shape=True)
        return sets if finite.all() else None


    def chart_taylor(self, lo: np.ndarray, hi: np.ndarray) -> TaylorSet | None:
        """Output boxes (N, d) as Taylor sets of the chart: the chart map on the boxes' affine
        Taylor models (a variable per coordinate of nonzero width); ``None`` where it has none."""
        wide = np.any(hi > lo, axis=0)
        cols = np.flatnonzero(wide)
        box = IVal.raw(lo, hi)
        mid = np.asarray(box.mid, float)
        rad = np.nextafter(np.maximum(hi - mid, mid - lo), np.inf)
        N, d = lo.shape
        L = np.zeros((N, d, cols.size))
        L[:, cols, np.arange(cols.size)] = rad[:, cols]
        try:
            w = self.from_output(TaylorModel.affine(mid, L))
        except (NotSmooth, FloatingPointError):
            return None
        return _taylor_set_of(w, N, cols.size)

    def taylor_output_boxes(self, sets: TaylorSet) -> tuple[np.ndarray, np.ndarray] | None:
        """Output boxes (N, d) of Taylor sets: the ranges of the output map's Taylor models on
        them (``None`` where it has none)."""
        try:
            z = self.to_output(sets.models(whole=True))
        except (NotSmooth, FloatingPointError):
            return None
        return _stack([c.value() if isinstance(c, TaylorModel) else c for c in z], sets.n)


def _taylor_set_of(comps: Sequence[Any], N: int, m: int) -> TaylorSet | None:
    """Components (Taylor models in ``m`` variables, or constants) as a Taylor set: the
    polynomials as ``p``, their remainders as ``[rho]``."""
    d = len(comps)
    models = [c if isinstance(c, TaylorModel) else TaylorModel.affine(np.zeros((N, 1)), np.zeros((N, 1, m)))[0] + c
              for c in comps]
    poly = np.stack([c._padded(1, m).c[:, 0, :] for c in models], axis=1)
    rho_lo = np.stack([c.r_lo[:, 0] for c in models], axis=1)
    rho_hi = np.stack([c.r_hi[:, 0] for c in models], axis=1)
    if not (np.all(np.isfinite(poly)) and np.all(np.isfinite(rho_lo)) and np.all(np.isfinite(rho_hi))):
        return None
    zero = np.zeros((N, d))
    return TaylorSet(poly, m, LohnerSet(zero, np.broadcast_to(np.eye(d), (N, d, d)).copy(), zero, zero.copy()),
                     rho_lo, rho_hi)


def _jacobian(jets: Sequence[Any], N: int, d: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Interval Jacobian ``(g_lo, g_hi)`` (N, d, d) of components computed on
    ``Jet.variables(..., duals=True)`` of ``d`` variables (a plain-number component: a zero row);
    ``None`` where a component is not formed from those jets."""
    g_lo, g_hi = np.zeros((N, d, d)), np.zeros((N, d, d))
    for k, jet in enumerate(jets):
        if isinstance(jet, Jet):
            g_lo[:, k], g_hi[:, k] = jet.lo[0, :, 1:], jet.hi[0, :, 1:]
        elif isinstance(jet, IVal) or not np.isscalar(jet):
            return None
    return g_lo, g_hi


def _convert(fn: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval image of boxes (N, d) under a component map (by a tape for a model's or an
    edge's method)."""
    out_lo, out_hi = _stack(evaluate_method(fn, lo, hi), lo.shape[0])
    bad = ~(np.isfinite(out_lo) & np.isfinite(out_hi))
    out_lo[bad], out_hi[bad] = -np.inf, np.inf
    return out_lo, out_hi


def _offsets(lo: np.ndarray, hi: np.ndarray, c: np.ndarray) -> IVal:
    """Enclosure of ``[lo, hi] - c`` (outward rounded)."""
    return IVal.raw((IVal.raw(lo, lo) - IVal.raw(c, c)).lo, (IVal.raw(hi, hi) - IVal.raw(c, c)).hi)


def _straddling(m: IVal) -> np.ndarray:
    """Indices of the rows of a margin enclosure (N,) that hold 0 (``lo <= 0 < hi``)."""
    return np.flatnonzero((m.lo <= 0.0) & (m.hi > 0.0))


def _mean_value(natural: IVal, idx: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                grad: tuple[np.ndarray, np.ndarray, np.ndarray, IVal] | None) -> IVal:
    """``natural`` (N,) intersected, on its rows ``idx``, with the mean-value form of the boxes
    ``[lo, hi]`` (len(idx), d) from :meth:`_Edge.gradient_and_centre`'s ``grad`` on them
    (``natural`` itself when ``grad`` is ``None``)."""
    if grad is None:
        return natural
    g_lo, g_hi, c, mv = grad
    for k in range(lo.shape[1]):
        mv = mv + IVal.raw(g_lo[:, k], g_hi[:, k]) * _offsets(lo[:, k], hi[:, k], c[:, k])
    ok = np.isfinite(mv.lo) & np.isfinite(mv.hi)
    # both enclose the margin's range on the box, so they intersect
    out_lo, out_hi = natural.lo.copy(), natural.hi.copy()
    out_lo[idx] = np.where(ok, np.maximum(natural.lo[idx], mv.lo), natural.lo[idx])
    out_hi[idx] = np.where(ok, np.minimum(natural.hi[idx], mv.hi), natural.hi[idx])
    return IVal.raw(out_lo, out_hi)


# ----------------------------------------------------------------------------------------------
# transitions: effective margins and the parts they are the minimum of


class _Edge:
    """A transition with its effective margin ``min(parts)`` (output components + params)."""

    def __init__(self, index: int, tr: Transition, system: VerifiableSystem, model: _Model):
        self.index = index
        self.tr = tr
        self.model = model  # of the source mode
        self.tapes = TapeCache()  # of the margin's natural form, per chart model and parts
        src, tgt = system.mode(tr.source), system.mode(tr.target)
        self.parts: list[tuple[str, Any]] = []
        if tr.guard is None:
            inv = src.invariant
            self.parts.append(("neg_inv:" + src.name, lambda z, p, xp, f=inv: -f(z, p, xp)))
        else:
            self.parts.append(("guard", tr.guard))
        if tgt.invariant is not None:  # the target's invariant holds after the jump
            inv = tgt.invariant if tr.reset is None else \
                (lambda z, p, xp, f=tgt.invariant, r=tr.reset: f(tuple(r(tuple(z), p, xp)), p, xp))
            self.parts.append(("inv:" + tgt.name, inv))

    def reset(self, comps: Sequence[Any]) -> tuple[Any, ...]:
        """The transition's reset on output components (+ params)."""
        n = self.model.n
        z = self.tr.reset(tuple(comps[:n]), self.model.params(comps), ixp)
        return tuple(z) + tuple(comps[n:])

    def margin(self, z: Sequence[Any], p: Mapping[str, Any], parts: Sequence[int] | None = None,
               upper_only: bool = False) -> Any:
        """``min`` of the parts; with ``upper_only``, ``[-inf, hi]`` as soon as the parts so far
        are ``<= 0`` everywhere (the edge cannot fire there; the other parts are not evaluated)."""
        sel = range(len(self.parts)) if parts is None else parts
        z = z if isinstance(z, tuple) else tuple(z)
        m = None
        for k in sel:
            v = self.parts[k][1](z, p, ixp)
            m = v if m is None else ixp.minimum(m, v)
            if upper_only and isinstance(m, IVal) and k != sel[-1] and np.all(m.hi <= 0.0):
                return IVal.raw(np.full(np.shape(m.hi), -np.inf), m.hi)
        return m

    def on_chart_boxes(self, lo: np.ndarray, hi: np.ndarray, parts: Sequence[int] | None = None,
                       model: _Model | None = None, upper_only: bool = False) -> IVal:
        """Margin enclosure (N,) on boxes in the chart coordinates of ``model`` (the source's by
        default); ``upper_only``: see :meth:`margin`."""
        model = self.model if model is None else model
        (m,) = self.tapes.evaluate(  # (a tape holds the whole margin; upper_only's shortcut is for plain runs)
            (model, None if parts is None else tuple(parts)),
            lambda comps: (self.margin(*model.margin_args(comps), parts, upper_only and not recording()),), lo, hi)
        m = m if isinstance(m, IVal) else IVal.raw(np.asarray(m, float), np.asarray(m, float))
        mlo = np.broadcast_to(m.lo, (lo.shape[0],)).astype(float)
        mhi = np.broadcast_to(m.hi, (lo.shape[0],)).astype(float)
        # a margin that is -inf on the whole box (a guard of no candidate: the definition's
        # "nearest allowed obstacle" with none allowed) never fires; other non-finite bounds
        # (nan, an overflow) are unknown (with upper_only a lower bound -inf is that of the shortcut)
        bad = ~((np.isfinite(mlo) | (upper_only & (mlo == -np.inf))) & np.isfinite(mhi)) & ~(mhi == -np.inf)
        return IVal.raw(np.where(bad, -np.inf, mlo), np.where(bad, np.inf, mhi))

    def gradient_and_centre(self, lo: np.ndarray, hi: np.ndarray, parts: Sequence[int] | None = None,
                            model: _Model | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, IVal] | None:
        """Enclosure of the margin's gradient with respect to the chart coordinates of ``model``
        (the source's by default) over the boxes (N, d) (AD on the margin code), and the margin at
        the box centres ``c``, from one evaluation on Taylor series (boxes and centres as one
        batch); ``None`` where the gradient cannot be formed (a kink of ``min``/``max``/``abs``
        inside a box).

        Returns
        -------
        g_lo, g_hi : ndarray of shape (N, d)
            Non-finite rows are ``[-inf, inf]``.
        c : ndarray of shape (N, d)
        m_c : IVal of shape (N,)
            The margin at ``c`` (``[-inf, inf]`` where not finite).
        """
        model = self.model if model is None else model
        N = lo.shape[0]
        c = np.clip(0.5 * lo + 0.5 * hi, lo, hi)
        both_lo, both_hi = np.concatenate([lo, c]), np.concatenate([hi, c])

        def on_jets() -> Any:
            return self.margin(*model.margin_args(Jet.variables(both_lo, both_hi, duals=True)), parts)

        try:
            m = self.tapes.gradient((model, None if parts is None else tuple(parts)),
                                    lambda comps: (self.margin(*model.margin_args(comps), parts),),
                                    both_lo, both_hi, on_jets)
        except (NotSmooth, FloatingPointError):
            return None
        if not isinstance(m, Jet):
            return np.zeros(lo.shape), np.zeros(lo.shape), c, self.on_chart_boxes(c, c, parts, model)
        g_lo, g_hi = m.lo[0, :N, 1:].copy(), m.hi[0, :N, 1:].copy()
        bad = ~np.all(np.isfinite(g_lo) & np.isfinite(g_hi), axis=1)
        g_lo[bad], g_hi[bad] = -np.inf, np.inf
        c_lo, c_hi = m.lo[0, N:, 0], m.hi[0, N:, 0]
        bad = ~(np.isfinite(c_lo) & np.isfinite(c_hi))
        return g_lo, g_hi, c, IVal.raw(np.where(bad, -np.inf, c_lo), np.where(bad, np.inf, c_hi))

    def centred(self, lo: np.ndarray, hi: np.ndarray, parts: Sequence[int] | None = None,
                model: _Model | None = None, gradients: dict[str, Any] | None = None) -> IVal:
        """Margin enclosure (N,) on chart boxes: the natural enclosure intersected with the
        mean-value form ``m(c) + sum_k [dm/dw_k](box) ([w_k] - c_k)`` about the box centres ``c``.

        The mean-value form is tight where the margin is flat (a near-tangent guard), where the
        natural form overestimates in proportion to the box width. Where the gradient cannot be
        formed the natural enclosure is returned. ``gradients``: a dict that receives the rows
        (``"rows"``, indices into the boxes) the gradient was formed on and
        :meth:`gradient_and_centre`'s result on them (``"grad"``, ``None`` when it could not be).
        """
        natural = self.on_chart_boxes(lo, hi, parts, model)
        # only the sign matters to the callers: refine where the natural enclosure holds 0
        idx = _straddling(natural)
        if idx.size == 0:
            return natural
        grad = self.gradient_and_centre(lo[idx], hi[idx], parts, model)
        if gradients is not None:
            gradients["rows"], gradients["grad"] = idx, grad
        return _mean_value(natural, idx, lo[idx], hi[idx], grad)

    def centred_with_end(self, lo: np.ndarray, hi: np.ndarray, end_lo: np.ndarray,
                         end_hi: np.ndarray) -> tuple[IVal, IVal]:
        """:meth:`centred` on step enclosures (N, d) and on the end boxes of the rows where the
        margin may be positive over the step (``m.hi > 0``), as two separate calls would give
        them, from one natural evaluation on both batches and one gradient evaluation.

        The end rows refined are those whose enclosure's natural form may be positive (a superset
        of the rows asked for; the forms are row by row). Where the gradient of the stacked rows
        cannot be formed (a kink in some box: no row gets the mean-value form), the two gradients
        are formed separately, as :meth:`centred` would.

        Returns
        -------
        m : IVal of shape (N,)
            ``centred(lo, hi)``.
        m_end : IVal of shape (M,)
            ``centred(end_lo[i], end_hi[i])`` for ``i = flatnonzero(m.hi > 0)``.
        """
        N = lo.shape[0]
        all_lo, all_hi = np.concatenate([lo, end_lo]), np.concatenate([hi, end_hi])
        natural = self.on_chart_boxes(all_lo, all_hi, upper_only=True)
        nat, nat_end = natural[:N], natural[N:]
        rows_a = _straddling(nat)
        rows_b = np.flatnonzero(((nat_end.lo <= 0.0) & (nat_end.hi > 0.0)) & (nat.hi > 0.0))
        rows = np.concatenate([rows_a, N + rows_b])
        grad = self.gradient_and_centre(all_lo[rows], all_hi[rows]) if rows.size else None
        if grad is not None or rows_a.size == 0 or rows_b.size == 0:
            # (with one side empty the stacked gradient is that side's own)
            m = _mean_value(natural, rows, all_lo[rows], all_hi[rows], grad) if rows.size else natural
            m_enc = m[:N]
            return m_enc, m[N:][np.flatnonzero(m_enc.hi > 0.0)]
        g_a = self.gradient_and_centre(lo[rows_a], hi[rows_a])
        m_enc = _mean_value(nat, rows_a, lo[rows_a], hi[rows_a], g_a)
        idx = np.flatnonzero(m_enc.hi > 0.0)
        return m_enc, self.centred(end_lo[idx], end_hi[idx])

    def contract_to_zero(self, lo: np.ndarray, hi: np.ndarray, model: _Model, sweeps: int = 2,
                         first: tuple[np.ndarray, np.ndarray, np.ndarray, IVal] | None = None,
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shrink boxes (N, d) of ``model``'s chart to a box around their part on the margin's
        zero level ``{m = 0}`` (interval Newton on the mean-value form, coordinate by coordinate:
        ``w_k in c_k - (m(c) + sum_(j != k) g_j (w_j - c_j)) / g_k`` where ``0 not in g_k``).

        A first crossing of a continuous margin happens on its zero level, so this is where an
        entry state lies. Returns the contracted boxes and whether each can still hold a zero.
        ``first``: :meth:`gradient_and_centre` on these boxes (with ``model``), when already formed.
        """
        lo, hi = lo.copy(), hi.copy()
        N, d = lo.shape
        alive = np.ones(N, bool)
        for sweep in range(sweeps):
            grad = first if sweep == 0 and first is not None else self.gradient_and_centre(lo, hi, None, model)
            if grad is None:
                break
            g_lo, g_hi, c, mc = grad
            for k in range(d):
                gk = IVal.raw(g_lo[:, k], g_hi[:, k])
                usable = ((gk.lo > 0.0) | (gk.hi < 0.0)) & np.isfinite(mc.lo) & np.isfinite(mc.hi)
                if not usable.any():
                    continue
                rest = mc
                for j in range(d):
                    if j != k:
                        rest = rest + IVal.raw(g_lo[:, j], g_hi[:, j]) * _offsets(lo[:, j], hi[:, j], c[:, j])
                safe_g = IVal.raw(np.where(usable, gk.lo, 1.0), np.where(usable, gk.hi, 1.0))
                wk = IVal.raw(c[:, k], c[:, k]) - rest / safe_g
                ok = usable & np.isfinite(wk.lo) & np.isfinite(wk.hi)
                new_lo = np.where(ok, np.maximum(lo[:, k], wk.lo), lo[:, k])
                new_hi = np.where(ok, np.minimum(hi[:, k], wk.hi), hi[:, k])
                alive &= new_lo <= new_hi
                lo[:, k] = np.where(alive, new_lo, lo[:, k])
                hi[:, k] = np.where(alive, new_hi, hi[:, k])
        return lo, hi, alive

    def lie_derivative(self, lo: np.ndarray, hi: np.ndarray, parts: Sequence[int] | None = None) -> IVal:
        """Enclosure (N,) of ``d/dt`` of the margin (or of ``parts``) along the source's flow over
        the chart boxes (Clarke hull at the kinks of min/max/abs); ``[-inf, inf]`` where it cannot
        be computed."""
        N = lo.shape[0]
        model = self.model
        try:
            c_lo, c_hi = ode_taylor(model.rhs, lo, hi, 1, duals=False)  # (2, N, d, 1)

            def on_jets() -> Any:
                jets = tuple(Jet(c_lo[:, :, k, :], c_hi[:, :, k, :]) for k in range(lo.shape[1]))
                return self.margin(*model.margin_args(jets), parts)

            m = self.tapes.series1((model, None if parts is None else tuple(parts)),
                                   lambda comps: (self.margin(*model.margin_args(comps), parts),),
                                   c_lo[:, :, :, 0], c_hi[:, :, :, 0], on_jets)
        except (NotSmooth, FloatingPointError):
            return IVal.raw(np.full(N, -np.inf), np.full(N, np.inf))
        if not isinstance(m, Jet):
            return IVal.raw(np.zeros(N), np.zeros(N))
        dl, dh = m.lo[1, :, 0], m.hi[1, :, 0]
        bad = ~(np.isfinite(dl) & np.isfinite(dh))
        return IVal.raw(np.where(bad, -np.inf, dl), np.where(bad, np.inf, dh))


# ----------------------------------------------------------------------------------------------
# branch state


@dataclass
class _Sets:
    """A batch of sets of one mode."""

    lohner: LohnerSet
    bounding: np.ndarray  # (N,) bool: sigma known (use a bounding pair next step)
    take_lower: np.ndarray  # (N, 2, d, d) bool
    fresh: np.ndarray  # (N,) bool: sigma still to be initialised from the box
    taylor: TaylorSet | None = field(default=None, kw_only=True)  # the same sets of second order (a Taylor-model mode); lohner holds them too
    #: (N, E) upper bounds of the mode's out edges' effective margins at the sets' time, over their
    #: true states (inf: none known; ``None``: none for any set). A set that has left an edge's zero
    #: level keeps the fact: it cannot cross while the bound plus ``h`` times the margin's rate is <= 0.
    ceiling: np.ndarray | None = field(default=None, kw_only=True)

    @property
    def n(self) -> int:
        return self.lohner.n

    @staticmethod
    def from_boxes(lo: np.ndarray, hi: np.ndarray, ceiling: np.ndarray | None = None) -> _Sets:
        N, d = lo.shape
        return _Sets(LohnerSet.from_box(lo, hi), np.zeros(N, bool), np.zeros((N, 2, d, d), bool),
                     np.ones(N, bool), ceiling=ceiling)

    def take(self, idx: np.ndarray) -> _Sets:
        return _Sets(self.lohner.take(idx), self.bounding[idx], self.take_lower[idx], self.fresh[idx],
                     taylor=None if self.taylor is None else self.taylor.take(idx),
                     ceiling=None if self.ceiling is None else self.ceiling[idx])

    def ceilings(self, n_edges: int) -> np.ndarray:
        """:attr:`ceiling` as an array (N, n_edges) (inf where none is known)."""
        return np.full((self.n, n_edges), np.inf) if self.ceiling is None else self.ceiling

    @staticmethod
    def concat(parts: Sequence[_Sets]) -> _Sets:
        taylor = None
        if any(p.taylor is not None for p in parts):  # (sets of a Taylor-model mode: the others converted)
            taylor = TaylorSet.concat([p.taylor if p.taylor is not None else TaylorSet.from_lohner(p.lohner)
                                       for p in parts])
        widths = [p.ceiling.shape[1] for p in parts if p.ceiling is not None]
        ceiling = np.concatenate([p.ceilings(widths[0]) for p in parts]) if widths else None
        return _Sets(LohnerSet.concat([p.lohner for p in parts]),
                     np.concatenate([p.bounding for p in parts]),
                     np.concatenate([p.take_lower for p in parts]),
                     np.concatenate([p.fresh for p in parts]), taylor=taylor, ceiling=ceiling)



@dataclass
class _Advance:
    """One branch advanced by ``h``."""

    sets: _Sets  # at t + h
    enc_lo: np.ndarray
    enc_hi: np.ndarray
    end_lo: np.ndarray
    end_hi: np.ndarray
    rem: float  # largest remainder width
    n_bounding: int
    n_mode0: int
    n_redo: int
    n_first_order: int
    record: StepRecord | None
    n_inclusion: int = 0  # sets stepped by the differential inclusion (the field may jump on them)


@dataclass
class _Options:
    order: int
    strategy: str
    h_max: float
    h_min: float
    tol: float
    crossing_step: float
    guard_depth: int
    max_boxes: int
    max_chain: int
    record: bool
    cpu_budget: float | None = None
    max_taylor_sets: int = 64

    def set_cap(self, model: _Model) -> int:
        """Sets of ``model``'s mode before neighbours are merged."""
        return self.max_taylor_sets if model.mode.taylor_model else self.max_boxes


def _advance(model: _Model, sets: _Sets, h: float, t: float, opt: _Options) -> _Advance:
    """Algorithms 1–2 for one step of every set of a branch (raises _Failure)."""
    if model.mode.taylor_model:
        return _advance_taylor(model, sets, h, t, opt)
    N, d = sets.n, model.d
    K = opt.order
    use_bounding = opt.strategy == "hybrid_bounding" and model.mode.bounding
    if model.mode.doubleton:
        sets = replace(sets, lohner=sets.lohner.as_doubleton())

    def from_box(lo: np.ndarray, hi: np.ndarray) -> LohnerSet:
        boxes = LohnerSet.from_box(lo, hi)
        return boxes.as_doubleton() if model.mode.doubleton else boxes

    box_lo, box_hi = sets.lohner.box()
    bounding = sets.bounding.copy()
    take_lower = sets.take_lower.copy()
    lower_faces = np.stack([box_lo, box_lo], axis=2)
    upper_faces = np.stack([box_hi, box_hi], axis=2)
    face_box = np.stack([box_lo, box_hi], axis=2)
    if use_bounding and sets.fresh.any():  # initialization(f, [z0], [p]) on the box's faces
        f = np.flatnonzero(sets.fresh)
        fl, fh = face_boxes(box_lo[f], box_lo[f], box_hi[f], box_hi[f])
        try:
            tl, det = face_signs(model.rhs, fl, fh)
        except NotSmooth:
            tl, det = take_lower[f], np.zeros(f.size, bool)
        take_lower[f], bounding[f] = tl, det
    if not use_bounding:
        bounding[:] = False
    enc_lo = np.empty((N, d))
    enc_hi = np.empty((N, d))
    end_lo = np.empty((N, d))
    end_hi = np.empty((N, d))
    new_lohner = LohnerSet(sets.lohner.center.copy(), sets.lohner.A.copy(), sets.lohner.r_lo.copy(),
                           sets.lohner.r_hi.copy())
    rem = 0.0
    n_first_order = n_inclusion = 0
    mode0 = ~bounding
    redo = np.zeros(N, bool)
    used_b = np.zeros(N, bool)
    b_idx = np.flatnonzero(bounding)
    if b_idx.size:
        lo_b, hi_b = box_lo[b_idx], box_hi[b_idx]
        rhs_b = bounding_rhs(model.rhs, take_lower[b_idx])
        corners = np.concatenate([lo_b, hi_b], axis=1)
        try:
            out = direct_step(rhs_b, rhs_b, corners, corners, h, K)
        except NotSmooth as exc:
            raise _Failure(str(exc)) from exc
        if not out.ok.all():
            raise _Failure("a-priori enclosure of a bounding system not found")
        # signs on the faces of the step's enclosure [inf lower~, sup upper~]
        fl, fh = face_boxes(out.enclosure_lo[:, :d], out.enclosure_hi[:, :d],
                            out.enclosure_lo[:, d:], out.enclosure_hi[:, d:])
        try:
            tl, det = face_signs(model.rhs, fl, fh)
        except NotSmooth:
            tl, det = take_lower[b_idx], np.zeros(b_idx.size, bool)
        off = ~np.eye(d, dtype=bool)[None, None]
        same = det & np.all((tl == take_lower[b_idx]) | ~off, axis=(1, 2, 3))
        lower_faces[b_idx] = np.stack([out.enclosure_lo[:, :d], out.enclosure_hi[:, :d]], axis=2)
        upper_faces[b_idx] = np.stack([out.enclosure_lo[:, d:], out.enclosure_hi[:, d:]], axis=2)
        face_box[b_idx] = np.stack([np.minimum(out.enclosure_lo[:, :d], out.enclosure_lo[:, d:]),
                                    np.maximum(out.enclosure_hi[:, :d], out.enclosure_hi[:, d:])], axis=2)
        acc = b_idx[same]
        a = np.flatnonzero(same)
        enc_lo[acc] = np.minimum(out.enclosure_lo[a, :d], out.enclosure_lo[a, d:])
        enc_hi[acc] = np.maximum(out.enclosure_hi[a, :d], out.enclosure_hi[a, d:])
        lo_new = np.minimum(out.end_lo[a, :d], out.end_lo[a, d:])
        hi_new = np.maximum(out.end_hi[a, :d], out.end_hi[a, d:])
        end_lo[acc], end_hi[acc] = lo_new, hi_new
        if acc.size:
            fresh_box = from_box(lo_new, hi_new)
            new_lohner.center[acc], new_lohner.A[acc] = fresh_box.center, fresh_box.A
            new_lohner.r_lo[acc], new_lohner.r_hi[acc] = fresh_box.r_lo, fresh_box.r_hi
            rem = max(rem, float(np.max(out.remainder_width[a])))
        used_b[acc] = True
        bad = b_idx[~same]
        redo[bad] = True
        mode0[bad] = True
    z_idx = np.flatnonzero(mode0)
    if z_idx.size:
        start = sets.lohner.take(z_idx)
        if redo.any():  # a redone bounding step starts from its box
            rb = np.flatnonzero(redo[z_idx])
            boxes = from_box(box_lo[z_idx[rb]], box_hi[z_idx[rb]])
            start = LohnerSet(start.center.copy(), start.A.copy(), start.r_lo.copy(), start.r_hi.copy())
            start.center[rb], start.A[rb] = boxes.center, boxes.A
            start.r_lo[rb], start.r_hi[rb] = boxes.r_lo, boxes.r_hi
        try:
            out = lohner_step(model.rhs, model.rhs, start, h, K, model.mode.parallelepiped)
        except NotSmooth as exc:
            if not model.mode.first_order:
                raise _Failure(str(exc)) from exc
            out, n_first_order = _first_order_where_needed(model, start, h, K)
            n_inclusion = int(out.inclusion.sum())
        if not out.ok.all():
            raise _Failure("a-priori enclosure not found")
        enc_lo[z_idx], enc_hi[z_idx] = out.enclosure_lo, out.enclosure_hi
        end_lo[z_idx], end_hi[z_idx] = out.end_lo, out.end_hi
        new_lohner.center[z_idx], new_lohner.A[z_idx] = out.new.center, out.new.A
        new_lohner.r_lo[z_idx], new_lohner.r_hi[z_idx] = out.new.r_lo, out.new.r_hi
        # where the QR coordinates mix a coordinate the flow keeps apart (the hull of the new
        # parallelepiped clearly wider than the end box somewhere), go on from the end box
        p_lo, p_hi = out.new.box()
        to_box = z_idx[np.any(out.end_hi - out.end_lo < 0.9 * (p_hi - p_lo), axis=1)]
        if to_box.size:
            fresh_box = from_box(end_lo[to_box], end_hi[to_box])
            new_lohner.center[to_box], new_lohner.A[to_box] = fresh_box.center, fresh_box.A
            new_lohner.r_lo[to_box], new_lohner.r_hi[to_box] = fresh_box.r_lo, fresh_box.r_hi
        if not n_first_order:  # (a first-order step's error is O(h^2): its step is the crossing step)
            rem = max(rem, float(np.max(out.remainder_width)))
    # sigma for the next step: signs on the faces of the next box (re-checked after that step)
    nb = np.zeros(N, bool)
    ntl = take_lower.copy()
    if use_bounding:
        n_lo, n_hi = new_lohner.box()
        fl, fh = face_boxes(n_lo, n_lo, n_hi, n_hi)
        try:
            ntl, nb = face_signs(model.rhs, fl, fh)
        except NotSmooth:
            nb = np.zeros(N, bool)
        # sets that go on in bounding mode are boxes (A = I)
        sw = np.flatnonzero(nb & mode0)
        if sw.size:
            fresh_box = from_box(end_lo[sw], end_hi[sw])
            new_lohner.center[sw], new_lohner.A[sw] = fresh_box.center, fresh_box.A
            new_lohner.r_lo[sw], new_lohner.r_hi[sw] = fresh_box.r_lo, fresh_box.r_hi
    record = None
    if opt.record:
        record = StepRecord(t, t + h, model.mode.name, used_b.copy(), lower_faces, upper_faces, face_box)
    return _Advance(_Sets(new_lohner, nb, ntl, np.zeros(N, bool)), enc_lo, enc_hi, end_lo, end_hi,
                    rem, int(used_b.sum()), int(mode0.sum()), int(redo.sum()), n_first_order, record, n_inclusion)


def _advance_taylor(model: _Model, sets: _Sets, h: float, t: float, opt: _Options) -> _Advance:
    """One step of a Taylor-model mode's sets (:func:`~._taylor_sets.taylor_step`; sets that come
    without a Taylor form start from their Lohner form)."""
    start = sets.taylor if sets.taylor is not None else TaylorSet.from_lohner(sets.lohner)
    try:
        new, enc, end, rem_w, ok = taylor_step(model.rhs, start, h, opt.order)
    except NotSmooth as exc:
        raise _Failure(str(exc)) from exc
    if not ok.all():
        raise _Failure("a-priori enclosure not found")
    new = restarted(new)
    N, d = sets.n, model.d
    record = None
    if opt.record:
        faces = np.stack([enc[0], enc[1]], axis=2)
        record = StepRecord(t, t + h, model.mode.name, np.zeros(N, bool), faces, faces, faces)
    kept = _Sets(LohnerSet.from_box(*end), np.zeros(N, bool), np.zeros((N, 2, d, d), bool), np.zeros(N, bool),
                 taylor=new)
    return _Advance(kept, enc[0], enc[1], end[0], end[1], float(np.max(rem_w)), 0, N, 0, 0, record)


def _first_order_where_needed(model: _Model, start: LohnerSet, h: float, K: int) -> tuple[StepOutcome, int]:
    """The Taylor step for the sets that have a series, :func:`clarke_step` for the others
    (found by halving the batch); returns the outcome (its ``inclusion`` set everywhere) and how
    many sets stepped first-order."""
    try:
        return replace(lohner_step(model.rhs, model.rhs, start, h, K, model.mode.parallelepiped),
                       inclusion=np.zeros(start.n, bool)), 0
    except NotSmooth:
        if start.n == 1:
            return clarke_step(model.rhs, model.rhs, start, h, K), 1
    half = start.n // 2
    a, na = _first_order_where_needed(model, start.take(np.arange(half)), h, K)
    b, nb = _first_order_where_needed(model, start.take(np.arange(half, start.n)), h, K)
    parts = (a, b)
    return StepOutcome(LohnerSet.concat([o.new for o in parts]),
                       *(np.concatenate([getattr(o, f) for o in parts])
                         for f in ("enclosure_lo", "enclosure_hi", "end_lo", "end_hi", "remainder_width", "ok",
                                   "inclusion"))), \
        na + nb


# ----------------------------------------------------------------------------------------------
# guard contraction (paving)


def _bisect_pieces(owner: np.ndarray, p_lo: np.ndarray, p_hi: np.ndarray,
                   scale: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split every piece in two along its widest coordinate (relative to its owner's box)."""
    rel = (p_hi - p_lo) / scale[owner]
    k = np.argmax(rel, axis=1)
    rows = np.arange(owner.size)
    mid = 0.5 * (p_lo[rows, k] + p_hi[rows, k])
    a_hi = p_hi.copy()
    a_hi[rows, k] = mid
    b_lo = p_lo.copy()
    b_lo[rows, k] = mid
    return np.concatenate([owner, owner]), np.concatenate([p_lo, b_lo]), np.concatenate([a_hi, p_hi])


def _pieces(lo: np.ndarray, hi: np.ndarray, depth: int, keep_fn: Any,
            keep0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Pave boxes (N, d): bisect ``depth`` times, keeping pieces where ``keep_fn(lo, hi)`` holds
    (``keep0``: its value (N,) on the boxes themselves, when known).

    Returns the owners (M,), the pieces (M, d) and their rows in the batch of the last
    ``keep_fn`` call (``None`` when the last level was ``keep0``)."""
    N = lo.shape[0]
    scale = np.where(hi - lo > 0, hi - lo, np.inf)
    owner = np.arange(N)
    p_lo, p_hi = lo.copy(), hi.copy()
    rows = None
    for level in range(depth + 1):
        if level == 0 and keep0 is not None:
            keep, rows = keep0, None
        else:
            keep = keep_fn(p_lo, p_hi)
            rows = np.flatnonzero(keep)
        owner, p_lo, p_hi = owner[keep], p_lo[keep], p_hi[keep]
        if level == depth or owner.size == 0:
            break
        if not np.any(np.isfinite(scale[owner])):
            break
        owner, p_lo, p_hi = _bisect_pieces(owner, p_lo, p_hi, scale)
        rows = None
    return owner, p_lo, p_hi, rows


def _pave(edge: _Edge, lo: np.ndarray, hi: np.ndarray, depth: int, boundary: bool,
          target: _Model, margin: IVal | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The part of each chart box (N, d) where the edge may fire, in the target's chart.

    Bisects the boxes ``depth`` times (widest coordinate relative to the box, pieces that cannot
    fire dropped). With ``boundary`` (a first crossing from a margin ``<= 0``) only pieces that
    reach the margin's zero level and where its rate along the flow may be ``>= 0`` are kept (at
    the crossing the margin is 0 and not decreasing); otherwise pieces where it may be positive.
    ``margin``: the edge's :meth:`_Edge.centred` margin (N,) on the boxes, when already computed.

    Returns
    -------
    g_lo, g_hi : ndarray of shape (N, d)
        Hull of the kept pieces, converted to the target mode's chart (kept as they are when
        the target has the source's chart, the same object, and the jump no reset).
    any : ndarray of bool of shape (N,)
        Whether anything was kept.
    """
    N, d = lo.shape

    def kept(m: IVal) -> np.ndarray:
        return (m.hi > 0.0) & (m.lo <= 0.0) if boundary else m.hi > 0.0

    last: dict[str, Any] = {}  # the gradients of the last level (reused by the contraction)

    def keep_fn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        last.clear()
        return kept(edge.centred(a, b, gradients=last))

    owner, p_lo, p_hi, rows = _pieces(lo, hi, depth, keep_fn, None if margin is None else kept(margin))
    if boundary and owner.size:
        rising = edge.lie_derivative(p_lo, p_hi).hi >= 0.0
        owner, p_lo, p_hi = owner[rising], p_lo[rising], p_hi[rising]
        rows = None if rows is None else rows[rising]
    if boundary and owner.size:  # a first crossing lies on the margin's zero level
        first = None
        if rows is not None and last.get("grad") is not None:
            # a kept piece straddles 0 in the natural form, so the last level formed its gradient
            at = np.searchsorted(last["rows"], rows)
            g_lo, g_hi, c, mc = last["grad"]
            first = (g_lo[at], g_hi[at], c[at], mc[at])
        p_lo, p_hi, alive = edge.contract_to_zero(p_lo, p_hi, edge.model, first=first)
        owner, p_lo, p_hi = owner[alive], p_lo[alive], p_hi[alive]
    # to the target's chart (via output coordinates), piece by piece, then hull per owner
    src = edge.model
    g_lo = np.full((N, d), np.inf)
    g_hi = np.full((N, d), -np.inf)
    same_chart = edge.tr.reset is None and src.mode.chart is not None and target.mode.chart is src.mode.chart
    if owner.size and same_chart:  # the same coordinates: no round trip through the output's
        t_lo, t_hi = p_lo, p_hi
    elif owner.size:
        o_lo, o_hi = _convert(src.to_output, p_lo, p_hi)
        if edge.tr.reset is not None:
            o_lo, o_hi = _convert(edge.reset, o_lo, o_hi)
        t_lo, t_hi = _convert(target.from_output, o_lo, o_hi)
        if not (np.all(np.isfinite(t_lo)) and np.all(np.isfinite(t_hi))):
            raise _Stop(f"a set entering {target.mode.name!r} cannot be expressed in its "
                        "coordinates (the enclosure has grown too wide)")
        if boundary and edge.tr.reset is None:  # (after a reset the zero level is behind)
            t_lo, t_hi, alive = edge.contract_to_zero(t_lo, t_hi, target)
            owner, t_lo, t_hi = owner[alive], t_lo[alive], t_hi[alive]
    if owner.size:
        np.minimum.at(g_lo, owner, t_lo)
        np.maximum.at(g_hi, owner, t_hi)
    has = np.zeros(N, bool)
    has[owner] = True
    return g_lo, g_hi, has


def _may_rise(edge: _Edge, part: int, lo: np.ndarray, hi: np.ndarray, depth: int) -> np.ndarray:
    """Whether, in each box (N, d), margin part ``part`` may cross 0 upwards: some piece reaches
    its zero level with a rate along the flow that may be ``>= 0``. When a part is ``<= 0`` at
    entry and this is False, it stays ``<= 0`` (so the edge cannot fire) while in the box."""
    def at_zero(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        m = edge.on_chart_boxes(a, b, [part])
        return (m.lo <= 0.0) & (m.hi >= 0.0)

    owner, p_lo, p_hi, _ = _pieces(lo, hi, depth, at_zero)
    out = np.zeros(lo.shape[0], bool)
    if owner.size:
        rising = edge.lie_derivative(p_lo, p_hi, [part]).hi >= 0.0
        out[owner[rising]] = True
    return out


# ----------------------------------------------------------------------------------------------
# the main loop


@dataclass
class _Anchor:
    """The source's own flow for the sets an entry came from, to bound where they are at the
    step end whatever the jumps within the step (the time-parametrised crossing).

    A trajectory from ``z(t)`` in a source set, jumping without resets within ``[t, t + h]``,
    has ``z(t + h) = x(t + h) + int_t^(t+h) (f_m(s)(z(s)) - f_src(x(s))) ds`` with ``x`` the source's
    flow from ``z(t)`` (the integrand is 0 until the first jump). So
    ``z(t + h) in X_end + [0, h] hull(0, F_m(B_m) - F_src(B_src))`` over the modes ``m`` entered:
    the spread along the entry time is the rate *difference* times ``h``, not the target's rate
    times ``h`` (the a-priori enclosure of the entry set).

    Attributes (arrays of shape (M, d), output coordinates + params, one row per entry set)
    ----------
    end_lo, end_hi : the source's end set ``X_end`` (at ``t + h``).
    rate_lo, rate_hi : the source's rate ``F_src`` over its step enclosure ``B_src``.
    gap_lo, gap_hi : hull of 0 and ``F_m(B_m) - F_src(B_src)`` over the modes entered so far.
    """

    end_lo: np.ndarray
    end_hi: np.ndarray
    rate_lo: np.ndarray
    rate_hi: np.ndarray
    gap_lo: np.ndarray
    gap_hi: np.ndarray
    chart: Any = None  # the Chart the rows are written in (None: output coordinates)

    def take(self, idx: np.ndarray) -> _Anchor:
        return _Anchor(*(a[idx] for a in (self.end_lo, self.end_hi, self.rate_lo, self.rate_hi,
                                          self.gap_lo, self.gap_hi)), chart=self.chart)

    def widen(self, rates: tuple[np.ndarray, np.ndarray] | None) -> _Anchor | None:
        """With a mode of rates ``(lo, hi)`` (M, d) entered (``None``: rates unknown, no bound)."""
        if rates is None:
            return None
        diff = IVal.raw(rates[0], rates[1]) - IVal.raw(self.rate_lo, self.rate_hi)
        return _Anchor(self.end_lo, self.end_hi, self.rate_lo, self.rate_hi,
                       np.minimum(self.gap_lo, diff.lo), np.maximum(self.gap_hi, diff.hi), self.chart)

    def widen_in(self, model: _Model, lo: np.ndarray, hi: np.ndarray) -> _Anchor | None:
        """With ``model``'s mode entered, its sets over the step in the boxes ``[lo, hi]`` (M, d)
        of its chart: its rates in the anchor's coordinates (``None``: another chart, no bound)."""
        if self.chart is None:
            return self.widen(model.output_rates(*_convert(model.to_output, lo, hi)))
        if model.mode.chart is not self.chart:
            return None
        return self.widen(_finite_rates(model.rhs(_comps(lo, hi)), lo.shape[0]))

    def bound(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Boxes (M, d) (output coordinates) holding the sets' states at the step end."""
        z = IVal.raw(self.end_lo, self.end_hi) + IVal.raw(np.zeros(1), np.full(1, h)) * \
            IVal.raw(self.gap_lo, self.gap_hi)
        lo, hi = np.asarray(z.lo, float), np.asarray(z.hi, float)
        bad = ~(np.isfinite(lo) & np.isfinite(hi))
        lo[bad], hi[bad] = -np.inf, np.inf
        return lo, hi


def _raised(ceiling: np.ndarray, h: float, rate: np.ndarray) -> np.ndarray:
    """``ceiling + h rate`` rounded up (arrays (M,)); ``ceiling`` itself where ``rate`` is 0."""
    out = IVal.raw(ceiling, ceiling) + IVal.raw(np.asarray(h), np.asarray(h)) * IVal.raw(rate, rate)
    return np.where(rate == 0.0, ceiling, np.asarray(out.hi, float))


def _received_sets(boxes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray | None]], n_edges: int) -> _Sets:
    """The boxes a mode receives, with their margins' bounds, as one batch of sets."""
    lo, hi = np.concatenate([b[0] for b in boxes]), np.concatenate([b[1] for b in boxes])
    known = [b[2] for b in boxes if b[2] is not None]
    ceiling = np.concatenate([b[2] if b[2] is not None else np.full((b[0].shape[0], n_edges), np.inf)
                              for b in boxes]) if known else None
    return _Sets.from_boxes(lo, hi, ceiling)


def _finite_rates(rates: Sequence[Any], N: int) -> tuple[np.ndarray, np.ndarray]:
    """Rates (components) as bounds (N, d), non-finite rows ``[-inf, inf]``."""
    r_lo, r_hi = _stack(rates, N)
    bad = ~(np.isfinite(r_lo) & np.isfinite(r_hi))
    r_lo[bad], r_hi[bad] = -np.inf, np.inf
    return r_lo, r_hi


def _tightened(b_lo: np.ndarray, b_hi: np.ndarray, bound: tuple[np.ndarray, np.ndarray] | None,
               model: _Model, in_chart: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (M, d) of ``model``'s chart intersected with a bound in output coordinates (or, with
    ``in_chart``, in that chart; rows whose intersection would be empty, e.g. an angle on
    another branch, are kept as they are)."""
    if bound is None:
        return b_lo, b_hi
    w_lo, w_hi = bound if in_chart else _convert(model.from_output, bound[0], bound[1])
    lo, hi = np.maximum(b_lo, w_lo), np.minimum(b_hi, w_hi)
    ok = np.all(lo <= hi, axis=1)[:, None]
    return np.where(ok, lo, b_lo), np.where(ok, hi, b_hi)


@dataclass
class _Entry:
    mode: str
    lo: np.ndarray  # (M, d) in the mode's chart
    hi: np.ndarray
    facts: frozenset[tuple[int, int]]  # (edge index, part index) known <= 0 at entry
    depth: int
    path: tuple[str, ...] = ()  # modes the chain went through before this one
    anchor: _Anchor | None = None  # (M rows) the source's flow for these sets, if known
    via: tuple[int, ...] = ()  # the edges (indices) the chain jumped through within the step
    ceiling: np.ndarray | None = None  # (M, E) upper bounds of the mode's out edges' margins at entry


class _Engine:
    def __init__(self, system: VerifiableSystem, params: Mapping[str, tuple[float, float]],
                 opt: _Options):
        self.system = system
        self.opt = opt
        unknown = [k for k in params if k not in system.parameters]
        if unknown:
            raise ValueError(f"reach: unknown parameters {unknown}; the system has "
                             f"{sorted(system.parameters)}")
        self.uncertain = tuple(k for k in system.parameters if k in params)
        self.p_lo = np.array([float(params[k][0]) for k in self.uncertain])
        self.p_hi = np.array([float(params[k][1]) for k in self.uncertain])
        if np.any(~(self.p_lo <= self.p_hi)):
            raise ValueError(f"reach: parameter intervals need lo <= hi, got {dict(params)}")
        fixed = {k: IVal.raw(np.asarray(float(v)), np.asarray(float(v)))
                 for k, v in system.parameters.items() if k not in params}
        self.models = {m.name: _Model(system, m, fixed, self.uncertain) for m in system.modes}
        self.edges: list[_Edge] = []
        for k, tr in enumerate(system.transitions):
            self.edges.append(_Edge(k, tr, system, self.models[tr.source]))
        self.out_edges = {m.name: [e for e in self.edges if e.tr.source == m.name] for m in system.modes}
        self.d = system.n + len(self.uncertain)

    def initial_parts(self, w_lo: np.ndarray, w_hi: np.ndarray, z_lo: np.ndarray, z_hi: np.ndarray
                      ) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]]:
        """The initial sets as ``(mode, lo, hi, ceiling)`` parts (chart boxes (M, d) of the initial
        mode, the upper bounds (M, E) of the mode's out edges' margins or ``None``): all in the
        initial mode, or divided at the system's :class:`~hybridnav.verify._system.InitialSplit`
        (``z_lo, z_hi``: the same boxes in output coordinates): a box wholly on one side of the cut
        starts there, with its side's exact bound on the margins of the jumps across; a box across
        it in two, its cut coordinate clipped to the doubles about the cut, the bound 0."""
        split = self.system.initial_split
        if split is None:
            return [(self.system.initial_mode, w_lo, w_hi, None)]
        k, n = split.coordinate, self.system.n
        params = {name: (float(v), float(v)) for name, v in self.system.parameters.items()}
        params.update({name: (float(a), float(b)) for name, a, b in zip(self.uncertain, self.p_lo, self.p_hi)})
        side, bound = split.sides(z_lo[:, :n], z_hi[:, :n], params)
        below, above = split.cuts(w_lo[:, k], w_hi[:, k], params)
        parts = []
        for mode, sign, reason in ((split.below, -1, split.exits[0]), (split.above, 1, split.exits[1])):
            rows = np.flatnonzero((side == sign) | (side == 0))
            if rows.size == 0:
                continue
            lo, hi = w_lo[rows].copy(), w_hi[rows].copy()
            across = side[rows] == 0
            # (a box across another cut than the one its range is clipped at: kept whole on both sides)
            across &= (below[rows] >= lo[:, k]) & (above[rows] <= hi[:, k])
            if sign < 0:
                hi[across, k] = np.minimum(hi[across, k], below[rows][across])
            else:
                lo[across, k] = np.maximum(lo[across, k], above[rows][across])
            edges = self.out_edges[mode]
            ceiling = np.full((rows.size, len(edges)), np.inf)
            for j, edge in enumerate(edges):
                if edge.tr.reason == reason:
                    ceiling[:, j] = np.where(across, 0.0, bound[rows])
            parts.append((mode, lo, hi, ceiling))
        return parts

    # -- facts implied by entering through an edge (the semantics in _system)
    def entry_facts(self, edge: _Edge) -> frozenset[tuple[int, int]]:
        facts = set()
        target = edge.tr.target
        tgt = self.system.mode(target)
        for e in self.out_edges[target]:
            if e.tr.is_exit and (tgt.invariant is not None or e.tr.guard is not None):
                facts.add((e.index, 0))  # an exit's guard <= 0: just entered where it holds
            if edge.tr.is_exit and edge.tr.reset is None and e.tr.reset is None:
                # left the source because its invariant failed (at the same state)
                for k, (name, _) in enumerate(e.parts):
                    if name == "inv:" + edge.tr.source:
                        facts.add((e.index, k))
        return frozenset(facts)

    def entry_ceiling(self, ent: _Entry) -> np.ndarray:
        """Upper bounds (M, E) of the out edges' margins of an entry's mode at entry: its own, and
        0 where a fact says a part of the margin is ``<= 0``."""
        edges = self.out_edges[ent.mode]
        out = np.full((ent.lo.shape[0], len(edges)), np.inf) if ent.ceiling is None else ent.ceiling.copy()
        for ei, _ in ent.facts:
            j = next(j for j, e in enumerate(edges) if e.index == ei)
            out[:, j] = np.minimum(out[:, j], 0.0)
        return out

    def process_entries(self, entries: list[_Entry], h: float, zero_time: bool,
                        stats: dict[str, Any]) -> tuple[dict[str, list[tuple[np.ndarray, np.ndarray, Any]]],
                                                         list[tuple[np.ndarray, np.ndarray]]]:
        """Chains of jumps within one step. Returns the boxes each mode receives at the step end
        and the enclosures (output coordinates) of the entries over the step."""
        received: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]] = {}
        shown: list[tuple[np.ndarray, np.ndarray]] = []
        work = list(entries)
        pool: list[_Entry] = []
        while work:
            ent = work.pop()
            if ent.depth > self.opt.max_chain or ent.mode in ent.path:
                pool.append(ent)  # a cycle of jumps within the step: enclose it as a whole
                continue
            model = self.models[ent.mode]
            if zero_time:
                b_lo, b_hi = ent.lo, ent.hi
            else:
                b_lo, b_hi, ok = apriori_enclosure(model.rhs, ent.lo, ent.hi, h)
                if not ok.all():
                    raise _Failure("a-priori enclosure of an entry set not found")
            out = _convert(model.to_output, b_lo, b_hi)
            anchor = None if ent.anchor is None else ent.anchor.widen_in(model, b_lo, b_hi)
            alive = np.ones(ent.lo.shape[0], bool)
            ceiling = self.entry_ceiling(ent)
            after = np.full(ceiling.shape, np.inf)  # the margins' bounds at the step end
            for j, edge in enumerate(self.out_edges[ent.mode]):
                m = edge.on_chart_boxes(b_lo, b_hi)
                maybe = m.hi > 0.0
                after[:, j] = m.hi
                # (a bound of 0 from the facts is read part by part below)
                known = np.flatnonzero(maybe & ((ceiling[:, j] < 0.0) | (zero_time & (ceiling[:, j] <= 0.0))))
                if known.size:  # at most the bound at entry plus (up to) h times the rate
                    rise = ceiling[known, j] if zero_time else _raised(
                        ceiling[known, j], h, np.maximum(edge.lie_derivative(b_lo[known], b_hi[known]).hi, 0.0))
                    after[known, j] = np.minimum(after[known, j], rise)
                    maybe[known[rise <= 0.0]] = False
                for (ei, part) in ent.facts:
                    if ei != edge.index or not maybe.any():
                        continue
                    if zero_time:
                        maybe[:] = False
                    else:  # the part is <= 0 at entry: can it rise through 0 in the enclosure?
                        idx = np.flatnonzero(maybe)
                        lie = edge.lie_derivative(b_lo[idx], b_hi[idx], [part])
                        maybe[idx[lie.hi < 0.0]] = False
                        idx = np.flatnonzero(maybe)
                        if idx.size:
                            maybe[idx[~_may_rise(edge, part, b_lo[idx], b_hi[idx], self.opt.guard_depth)]] = False
                    after[~maybe, j] = np.minimum(after[~maybe, j], 0.0)  # the part stays <= 0
                if not maybe.any():
                    continue
                alive &= ~(m.lo > 0.0)
                idx = np.flatnonzero(maybe)
                g_lo, g_hi, has = _pave(edge, b_lo[idx], b_hi[idx], self.opt.guard_depth, False,
                                        self.models[edge.tr.target])
                if has.any():
                    stats["crossings"] += 1
                    child = None if anchor is None or edge.tr.reset is not None else anchor.take(idx[has])
                    work.append(_Entry(edge.tr.target, g_lo[has], g_hi[has], self.entry_facts(edge),
                                       ent.depth + 1, ent.path + (ent.mode,), child, ent.via + (edge.index,)))
            shown.append((out[0][:, : self.system.n], out[1][:, : self.system.n]))
            if alive.any():
                e_lo, e_hi = b_lo[alive], b_hi[alive]
                if anchor is not None:
                    e_lo, e_hi = _tightened(e_lo, e_hi, anchor.take(np.flatnonzero(alive)).bound(h), model,
                                            anchor.chart is not None)
                received.setdefault(ent.mode, []).append((e_lo, e_hi, after[alive]))
        if pool:
            stats["merged_chains"] += 1
            self.merge_chain(pool, h, zero_time, received, shown)
        return received, shown

    def merge_chain(self, pool: list[_Entry], h: float, zero_time: bool,
                    received: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]],
                    shown: list[tuple[np.ndarray, np.ndarray]]) -> None:
        """Jumps may go on within the step: enclose the set under the differential inclusion
        ``z' in hull{f_m(z)}`` over the modes ``m`` it may visit (a switching trajectory's velocity
        is always one of them) and place that enclosure in every one of those modes."""
        n = self.system.n
        resets = sorted({e.tr.reason for m in set().union(*[set(e.path) | {e.mode} for e in pool])
                         for e in self.out_edges[m] if e.tr.reset is not None})
        if resets:
            raise _Stop(f"jumps may go on within one step between modes with resets ({', '.join(resets)}): "
                        f"chattering is not enclosed; {self.chattering(pool)}")
        if self._merge_in_chart(pool, h, zero_time, received, shown):
            return
        outs = [_convert(self.models[e.mode].to_output, e.lo, e.hi) for e in pool]
        g_lo = np.concatenate([o[0] for o in outs]).min(axis=0, keepdims=True)
        g_hi = np.concatenate([o[1] for o in outs]).max(axis=0, keepdims=True)
        modes = set().union(*[set(e.path) | {e.mode} for e in pool])
        for _ in range(len(self.system.modes) + 1):
            missing = [m for m in modes if self.system.mode(m).output_field is None
                       and self.system.mode(m).chart is not None]
            if missing:
                raise _Stop(f"jumps may go on within one step between {sorted(modes)} and mode "
                            f"{missing[0]!r} has no output_field to enclose them")
            if zero_time:
                b_lo, b_hi = g_lo, g_hi
            else:
                b_lo, b_hi, ok = apriori_enclosure(self._hull_field(sorted(modes)), g_lo, g_hi, h)
                if not ok.all():
                    raise _Failure("a-priori enclosure of a chattering set not found")
            grown = set(modes)
            for m in modes:
                w_lo, w_hi = _convert(self.models[m].from_output, b_lo, b_hi)
                for edge in self.out_edges[m]:
                    if edge.tr.target not in grown and (edge.on_chart_boxes(w_lo, w_hi).hi > 0.0).any():
                        if edge.tr.reset is not None:
                            raise _Stop(f"jumps may go on within one step and reach {edge.tr.reason!r}, "
                                        "which has a reset: chattering is not enclosed")
                        grown.add(edge.tr.target)
            if grown == modes:
                break
            modes = grown
        shown.append((b_lo[:, :n], b_hi[:, :n]))
        bound = None
        if not zero_time and all(e.anchor is not None for e in pool):
            hull = _stack(self._hull_field(sorted(modes))(_comps(b_lo, b_hi)), 1)
            bounds = [e.anchor.widen((np.broadcast_to(hull[0], e.anchor.rate_lo.shape),
                                      np.broadcast_to(hull[1], e.anchor.rate_hi.shape))).bound(h)
                      for e in pool]
            bound = (np.concatenate([b[0] for b in bounds]).min(axis=0, keepdims=True),
                     np.concatenate([b[1] for b in bounds]).max(axis=0, keepdims=True))
            lo, hi = np.maximum(b_lo, bound[0]), np.minimum(b_hi, bound[1])
            if np.all(lo <= hi):
                b_lo, b_hi = lo, hi
        for m in sorted(modes):
            w_lo, w_hi = _convert(self.models[m].from_output, b_lo, b_hi)
            if not (np.all(np.isfinite(w_lo)) and np.all(np.isfinite(w_hi))):
                raise _Stop(f"jumps may go on within one step between {sorted(modes)} and the set "
                            f"cannot be expressed in the coordinates of {m!r}")
            received.setdefault(m, []).append((w_lo, w_hi, None))

    def chattering(self, pool: list[_Entry]) -> str:
        """What a pool of chains of jumps within one step is: the guards crossed (source ->
        target), the guards with a reset that may hold on the sets (their margins' enclosures)
        and the sets (see :func:`_described`)."""
        crossed = sorted({self.edges[i] for e in pool for i in e.via}, key=lambda edge: edge.index)
        margins: dict[int, tuple[float, float]] = {}
        for e in pool:
            for edge in self.out_edges[e.mode]:
                if edge.tr.reset is None:
                    continue
                m = edge.on_chart_boxes(e.lo, e.hi)
                if np.any(m.hi > 0.0):
                    old = margins.get(edge.index, (math.inf, -math.inf))
                    margins[edge.index] = (min(old[0], float(m.lo.min())), max(old[1], float(m.hi.max())))
        outs = [_convert(self.models[e.mode].to_output, e.lo, e.hi) for e in pool]
        lo = np.concatenate([o[0] for o in outs]).min(axis=0)[: self.system.n]
        hi = np.concatenate([o[1] for o in outs]).max(axis=0)[: self.system.n]
        may = "; ".join(f"{_named(self.edges[i])}, margin in [{m_lo:.3g}, {m_hi:.3g}]"
                        for i, (m_lo, m_hi) in sorted(margins.items()))
        return (f"the guards crossed: {', '.join(_named(edge) for edge in crossed) or 'none'}; with a reset and "
                f"possibly holding there: {may or 'none'}; {_described(self.system, lo, hi)}")

    def _merge_in_chart(self, pool: list[_Entry], h: float, zero_time: bool,
                        received: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]],
                        shown: list[tuple[np.ndarray, np.ndarray]]) -> bool:
        """:meth:`merge_chain` where every mode the chain may visit holds its sets in one chart
        (the same :class:`Chart` object) and no jump resets: the differential inclusion of their
        chart fields, enclosed in that chart (no conversion through the output coordinates,
        which adds the width of one angle to another's at every round trip). Returns ``False``
        (nothing done) where the modes do not share a chart."""
        modes = set().union(*[set(e.path) | {e.mode} for e in pool])
        chart = self.system.mode(next(iter(modes))).chart
        if chart is None:
            return False

        def shared(names: set[str]) -> bool:
            return all(self.system.mode(m).chart is chart for m in names)

        if not shared(modes):
            return False
        g_lo = np.concatenate([e.lo for e in pool])
        g_hi = np.concatenate([e.hi for e in pool])
        for _ in range(len(self.system.modes) + 1):
            if zero_time:
                b_lo, b_hi = g_lo, g_hi
            else:
                b_lo, b_hi, ok = apriori_faces(self._hull_rhs(sorted(modes)), g_lo, g_hi, h)
                if not ok.all():
                    raise _Failure("a-priori enclosure of a chattering set not found")
            grown = set(modes)
            for m in modes:
                for edge in self.out_edges[m]:
                    if edge.tr.target not in grown and (edge.on_chart_boxes(b_lo, b_hi).hi > 0.0).any():
                        if edge.tr.reset is not None:
                            raise _Stop(f"jumps may go on within one step and reach {edge.tr.reason!r}, "
                                        "which has a reset: chattering is not enclosed")
                        grown.add(edge.tr.target)
            if not shared(grown):
                return False
            if grown == modes:
                break
            modes = grown
        if not zero_time and all(e.anchor is not None and e.anchor.chart is chart for e in pool):
            hull = _finite_rates(self._hull_rhs(sorted(modes))(_comps(b_lo, b_hi)), b_lo.shape[0])
            rows = np.cumsum([0] + [e.lo.shape[0] for e in pool])
            bound = [np.concatenate(x) for x in zip(*[
                e.anchor.widen((hull[0][rows[j]:rows[j + 1]], hull[1][rows[j]:rows[j + 1]])).bound(h)
                for j, e in enumerate(pool)])]
            b_lo, b_hi = _tightened(b_lo, b_hi, (bound[0], bound[1]), self.models[next(iter(modes))], True)
        out = _convert(self.models[next(iter(modes))].to_output, b_lo, b_hi)
        shown.append((out[0][:, : self.system.n], out[1][:, : self.system.n]))
        for m in sorted(modes):
            received.setdefault(m, []).append((b_lo.copy(), b_hi.copy(), None))
        return True

    def _hull_rhs(self, modes: Sequence[str]):
        """The interval hull of the chart fields of ``modes`` that share one chart."""
        return _hull_of([self.models[m].rhs for m in modes])

    def sample(self, branches: dict[str, _Sets]) -> dict[str, _Sets]:
        """Every branch after a sampling instant: its mode's ``sample`` map on each set (in the
        mean-value form, :func:`~hybridnav.verify._sampled.sampled_sets`); the sets start a fresh
        sign pattern."""
        out = {}
        for k, sets in branches.items():
            model = self.models[k]
            if model.mode.sample is None:
                out[k] = sets
                continue

            def fn(comps: Sequence[Any], model: _Model = model) -> tuple[Any, ...]:
                z = model.to_output(comps)
                new = model.mode.sample(tuple(z[: model.n]), model.params(z), ixp)
                return model.from_output(tuple(new) + tuple(z[model.n:]))

            lohner = sampled_sets(fn, sets.lohner)
            N = lohner.n
            out[k] = _Sets(lohner, np.zeros(N, bool), np.zeros_like(sets.take_lower), np.ones(N, bool))
        return out

    def _hull_field(self, modes: Sequence[str]):
        """The interval hull of the output-coordinate fields of ``modes`` (components + params)."""
        return _hull_of([self.models[m].output_rate for m in modes])


def _hull_of(fields: Sequence[Callable[[Sequence[Any]], Sequence[Any]]]):
    """The interval hull of fields on the same components (each component an ``IVal``)."""
    def field(comps: Sequence[Any]) -> tuple[Any, ...]:
        out = None
        for fn in fields:
            f = [c if isinstance(c, IVal) else IVal.raw(np.asarray(c, float), np.asarray(c, float))
                 for c in fn(comps)]
            out = f if out is None else [a.hull(b) for a, b in zip(out, f)]
        return tuple(out)

    return field


def _merge(sets: _Sets, max_boxes: int) -> _Sets:
    """Replace pairs of sets by their hull until at most ``max_boxes`` remain, choosing the pairs
    whose hull adds the least width (relative to the spread of the branch, coordinate by
    coordinate)."""
    if sets.n <= max_boxes:
        return sets
    lo, hi = sets.lohner.box()
    scale = np.maximum(hi.max(axis=0) - lo.min(axis=0), 1e-300)
    # cost of merging i and j: the largest relative width the hull adds to either
    h_lo = np.minimum(lo[:, None, :], lo[None, :, :])
    h_hi = np.maximum(hi[:, None, :], hi[None, :, :])
    grow = (h_hi - h_lo) - np.maximum((hi - lo)[:, None, :], (hi - lo)[None, :, :])
    cost = np.max(grow / scale, axis=2)
    iu, ju = np.triu_indices(sets.n, k=1)
    order = np.argsort(cost[iu, ju], kind="stable")
    used = np.zeros(sets.n, bool)
    pairs = []
    need = sets.n - max_boxes
    for k in order:
        i, j = iu[k], ju[k]
        if used[i] or used[j]:
            continue
        used[i] = used[j] = True
        pairs.append((i, j))
        if len(pairs) == need:
            break
    pairs_a = np.array(pairs)
    ceiling = None if sets.ceiling is None else np.maximum(sets.ceiling[pairs_a[:, 0]], sets.ceiling[pairs_a[:, 1]])
    merged = _Sets.from_boxes(np.minimum(lo[pairs_a[:, 0]], lo[pairs_a[:, 1]]),
                              np.maximum(hi[pairs_a[:, 0]], hi[pairs_a[:, 1]]), ceiling)
    rest = np.flatnonzero(~used)
    out = _Sets.concat([merged, sets.take(rest)]) if rest.size else merged
    return _merge(out, max_boxes)


def _split_taylor(model: _Model, sets: _Sets, max_boxes: int) -> _Sets:
    """A Taylor-model mode's ``sets`` with those whose Lohner part grows fast split in two
    (:func:`~._taylor_sets.split_grown`), up to ``max_boxes`` sets; each half's box is its own
    hull within its parent's."""
    if not model.mode.taylor_model or sets.taylor is None or sets.n >= max_boxes:
        return sets
    taylor, parent = split_grown(sets.taylor, max_boxes - sets.n, model.rhs)
    if taylor.n == sets.n:
        return sets
    p_lo, p_hi = sets.lohner.box()
    h_lo, h_hi = taylor.box()
    lo, hi = np.maximum(h_lo, p_lo[parent]), np.minimum(h_hi, p_hi[parent])
    return _Sets(LohnerSet.from_box(lo, hi), sets.bounding[parent], sets.take_lower[parent], sets.fresh[parent],
                 taylor=taylor, ceiling=None if sets.ceiling is None else sets.ceiling[parent])


def _bisect(sets: _Sets) -> _Sets:
    """Split every set in two along the coordinate of ``r`` carrying the largest extent."""
    L = sets.lohner
    extent = np.linalg.norm(L.A, axis=1) * (L.r_hi - L.r_lo)
    k = np.argmax(extent, axis=1)
    rows = np.arange(L.n)
    mid = 0.5 * (L.r_lo[rows, k] + L.r_hi[rows, k])
    a_hi = L.r_hi.copy()
    a_hi[rows, k] = mid
    b_lo = L.r_lo.copy()
    b_lo[rows, k] = mid
    lohner = LohnerSet(np.concatenate([L.center, L.center]), np.concatenate([L.A, L.A]),
                       np.concatenate([L.r_lo, b_lo]), np.concatenate([a_hi, L.r_hi]))
    N = L.n
    return _Sets(lohner, np.zeros(2 * N, bool), np.concatenate([sets.take_lower, sets.take_lower]),
                 np.ones(2 * N, bool), ceiling=None if sets.ceiling is None else np.concatenate([sets.ceiling, sets.ceiling]))


def reach(system: VerifiableSystem, box: Box, horizon: float, *,
          params: Mapping[str, tuple[float, float]] | None = None, order: int = 5,
          n_split: int = 1, strategy: str = "hybrid_bounding", h_max: float = 0.2,
          h_min: float = 1e-5, tol: float = 1e-5, crossing_step: float | None = None,
          guard_depth: int = 4, max_boxes: int = 32, max_taylor_sets: int = 64, max_chain: int = 4,
          record: bool = False, cpu_budget: float | None = None) -> Envelope:
    """Enclose every trajectory of ``system`` from ``box`` over ``[0, horizon]``.

    Parameters
    ----------
    system : VerifiableSystem
    box : Box
        Initial states (output coordinates), shape ``(n,)`` ends.
    horizon : float
        Final time (s).
    params : mapping of str to (float, float), optional
        Uncertain parameters as intervals ``[lo, hi]`` (the others keep their nominal values).
    order : int
        Taylor order ``K`` of the validated integration (``>= 2``; 5 by default).
    n_split : int
        Initial bisection into about this many sub-boxes (a power of two; coordinates with the
        widest pieces are split first). The sub-boxes advance together (vectorised).
    strategy : {"hybrid_bounding", "taylor"}
        ``"hybrid_bounding"``: Algorithms 1–2 (bounding pairs where the signs are determinate, in
        modes that allow it; mode 0 elsewhere). ``"taylor"``: mode 0 (Lohner) everywhere.
    h_max, h_min : float
        Step-size limits (s).
    tol : float
        Allowed width of the Taylor remainder per unit time (step-size control).
    crossing_step : float, optional
        Largest step while a guard may be crossed (default: the system's
        :attr:`~hybridnav.verify.VerifiableSystem.crossing_step`, else :data:`CROSSING_STEP`).
    guard_depth : int
        Bisections when paving out the part of an enclosure that may jump.
    max_boxes : int
        Sets per mode before neighbours are merged.
    max_taylor_sets : int
        The same in a mode of second-order sets (:attr:`~._system.Mode.taylor_model`), whose sets
        are split in two while there is room (:func:`~._taylor_sets.split_grown`).
    max_chain : int
        Jumps allowed within one step before the analysis gives up (Zeno protection).
    record : bool
        Keep a :class:`StepRecord` per branch and step.
    cpu_budget : float, optional
        CPU seconds (of this process) the enclosure may take; once spent it stops, incomplete,
        with the reason ``"budget exhausted at t=..."`` and the time it covers.

    Returns
    -------
    Envelope
        ``complete`` is False (with a ``reason``) when the enclosure could not be continued.
    """
    if strategy not in ("hybrid_bounding", "taylor"):
        raise ValueError(f"reach: strategy must be 'hybrid_bounding' or 'taylor', got {strategy!r}")
    if order < 2:
        raise ValueError(f"reach: order must be >= 2, got {order}")
    if not horizon > 0:
        raise ValueError(f"reach: horizon must be > 0, got {horizon}")
    if box.lo.shape != (system.n,):
        raise ValueError(f"reach: box has {box.lo.shape[0]} coordinates, the system {system.n}")
    if cpu_budget is not None and not cpu_budget > 0:
        raise ValueError(f"reach: cpu_budget must be > 0, got {cpu_budget}")
    if crossing_step is None:
        crossing_step = system.crossing_step if system.crossing_step is not None else CROSSING_STEP
    if not crossing_step > 0:
        raise ValueError(f"reach: crossing_step must be > 0, got {crossing_step}")
    opt = _Options(order, strategy, h_max, h_min, tol, crossing_step, guard_depth, max_boxes,
                   max_chain, record, cpu_budget, max_taylor_sets=max_taylor_sets)
    eng = _Engine(system, params or {}, opt)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # unbounded sets are flagged, not warned
        return _run(eng, box, float(horizon), int(n_split))


def _run(eng: _Engine, box: Box, horizon: float, n_split: int) -> Envelope:
    system, opt = eng.system, eng.opt
    n, d = system.n, eng.d
    wall, cpu = time.perf_counter(), time.process_time()
    stats: dict[str, Any] = {"steps": 0, "bounding_set_steps": 0, "mode0_set_steps": 0,
                             "redone_set_steps": 0, "first_order_set_steps": 0, "inclusion_set_steps": 0,
                             "crossings": 0, "rejected_steps": 0,
                             "bisections": 0, "merges": 0, "merged_chains": 0, "largest_batch": 0, "samples": 0}
    counts = split_counts(max(1, n_split), box.hi - box.lo)
    lo0, hi0 = box.split(counts)
    N0 = lo0.shape[0]
    aug_lo = np.concatenate([lo0, np.broadcast_to(eng.p_lo, (N0, d - n))], axis=1)
    aug_hi = np.concatenate([hi0, np.broadcast_to(eng.p_hi, (N0, d - n))], axis=1)
    init_model = eng.models[system.initial_mode]
    w_lo, w_hi = _convert(init_model.from_output, aug_lo, aug_hi)
    # jumps at t = 0: a zero-time chain from the initial mode (from each side of a cut)
    starts = [_Entry(mode, lo, hi, frozenset(), 0, ceiling=c) for mode, lo, hi, c in eng.initial_parts(w_lo, w_hi, aug_lo, aug_hi)]
    t0s: list[float] = []
    t1s: list[float] = []
    los: list[np.ndarray] = []
    his: list[np.ndarray] = []
    elos: list[np.ndarray] = []
    ehis: list[np.ndarray] = []
    step_modes: list[tuple[str, ...]] = []
    step_boxes: list[tuple[np.ndarray, np.ndarray]] = []
    records: list[StepRecord] = []
    visited: list[str] = []
    reason: str | None = None
    complete = False
    goal_time: float | None = None
    try:
        received, _ = eng.process_entries(starts, 0.0, True, stats)
    except _Stop as exc:
        received, reason = {}, str(exc)
    branches: dict[str, _Sets] = {}
    for k, v in received.items():
        lo, hi = np.concatenate([b[0] for b in v]), np.concatenate([b[1] for b in v])
        branches[k] = _received_sets(v, len(eng.out_edges[k]))
        model = eng.models[k]
        if any(k == s.mode for s in starts) and (model.mode.parallelepiped or model.mode.doubleton
                                                 or model.mode.taylor_model):
            branches[k] = _shaped(model, branches[k], lo, hi, (aug_lo, aug_hi), (w_lo, w_hi))
    samples = 0  # sampling instants taken (a sampled system: at t = k period, after the jumps)
    if system.period is not None:
        branches, samples = eng.sample(branches), 1
    t = 0.0
    h = min(opt.h_max, horizon)
    crossing_prev = False
    heading = system.state_names.index("theta") if "theta" in system.state_names else None  # (unwrapped)
    while reason is None:
        if not branches:
            reason = "no trajectory left (every set left every mode)"
            break
        if t >= horizon * (1.0 - 1e-12):
            complete = True
            break
        if opt.cpu_budget is not None and time.process_time() - cpu >= opt.cpu_budget:
            reason = (f"budget exhausted at t={t:.6g}: {opt.cpu_budget:g} s CPU spent, the enclosure "
                      f"covers [0, {t:.6g}] s of {horizon:g} s; {_where_sets(eng, branches)}"
                      f"{_growth_of_widths(system, t, t1s, los, his)}")
            break
        h = min(h, horizon - t)
        if system.period is not None:
            h = min(h, samples * system.period - t)
        if crossing_prev:
            h = min(h, opt.crossing_step)
        try:
            result = _step(eng, branches, t, h, stats)
        except _Failure as exc:
            stats["rejected_steps"] += 1
            if h > opt.h_min:
                h = max(opt.h_min, 0.5 * h)
                continue
            total = sum(s.n for s in branches.values())
            if 2 * total <= sum(opt.set_cap(eng.models[k]) for k in branches):
                branches = {k: _bisect(s) for k, s in branches.items()}
                stats["bisections"] += 1
                h = opt.crossing_step
                continue
            modes = sorted({eng.system.mode(k).display for k in branches})
            reason = (f"cannot continue at t={t:.6g} (in {', '.join(modes)}): {exc}; {_where_sets(eng, branches)}"
                      f"{_growth_of_widths(system, t, t1s, los, his)}")
            if system.period is not None:
                reason += _growth(system, t1s, elos, ehis, step_modes)
            break
        except _Stop as exc:
            reason = f"t={t:.6g}: {exc}{_growth_of_widths(system, t, t1s, los, his)}"
            break
        if result is None:  # a crossing at a long step: redo it short
            stats["rejected_steps"] += 1
            h = opt.crossing_step
            crossing_prev = True
            continue
        new_branches, enc_boxes, end_boxes, labels, rem, crossing, recs, counts = result
        if rem > 4.0 * opt.tol * h and h > opt.h_min:  # remainder far too wide: retry shorter
            stats["rejected_steps"] += 1
            h = max(opt.h_min, h * min(0.5, max(0.1, (0.9 * opt.tol * h / rem) ** (1.0 / (opt.order - 1)))))
            continue
        stats["steps"] += 1
        for key, value in counts.items():
            stats[key] += value
        records.extend(recs)
        all_lo = np.concatenate([b[0] for b in enc_boxes])
        all_hi = np.concatenate([b[1] for b in enc_boxes])
        t0s.append(t)
        t1s.append(t + h)
        los.append(all_lo.min(axis=0))
        his.append(all_hi.max(axis=0))
        if end_boxes:
            elos.append(np.concatenate([b[0] for b in end_boxes]).min(axis=0))
            ehis.append(np.concatenate([b[1] for b in end_boxes]).max(axis=0))
        else:
            elos.append(los[-1])
            ehis.append(his[-1])
        step_boxes.append((all_lo, all_hi))
        step_modes.append(labels)
        for lab in labels:
            if lab not in visited:
                visited.append(lab)
        t = t + h
        if heading is not None and his[-1][heading] - los[-1][heading] > 2.0 * math.pi:
            reason = (f"the heading's enclosure is wider than a full turn at t={t:.6g} "
                      f"({his[-1][heading] - los[-1][heading]:.3g} rad): the enclosure has lost it; "
                      f"{_where_sets(eng, new_branches)}{_growth_of_widths(system, t, t1s, los, his)}")
            if system.period is not None:
                reason += _growth(system, t1s, elos, ehis, step_modes)
            break
        caps = {k: opt.set_cap(eng.models[k]) for k in new_branches}
        stats["merges"] += sum(max(0, s.n - caps[k]) for k, s in new_branches.items())
        branches = {k: _split_taylor(eng.models[k], _merge(s, caps[k]), caps[k])
                    for k, s in new_branches.items() if s.n}
        if system.period is not None and t >= samples * system.period - 1e-12 * max(1.0, t):
            t = samples * system.period
            branches, samples = eng.sample(branches), samples + 1
            stats["samples"] += 1
        stats["largest_batch"] = max([stats["largest_batch"]] + [s.n for s in branches.values()])
        if goal_time is None and system.goal_mode is not None and branches and \
                set(branches) == {system.goal_mode}:
            goal_time = t
        crossing_prev = crossing or counts["first_order_set_steps"] > 0
        # step-size control from the remainder width
        if rem > 0:
            grow = (0.9 * opt.tol * h / rem) ** (1.0 / max(1, opt.order - 1))
            h = h * min(2.0, max(0.5, grow))
        else:
            h = 2.0 * h
        h = min(max(h, opt.h_min), opt.h_max)
    stats["seconds"] = time.perf_counter() - wall
    stats["cpu_seconds"] = time.process_time() - cpu
    S = len(t0s)
    empty = np.zeros((0, n))
    return Envelope(
        state_names=system.state_names,
        t0=np.array(t0s), t1=np.array(t1s),
        lo=np.array(los) if S else empty, hi=np.array(his) if S else empty,
        end_lo=np.array(elos) if S else empty, end_hi=np.array(ehis) if S else empty,
        modes=tuple(step_modes), boxes=tuple(step_boxes), horizon=horizon, complete=complete,
        reason=None if complete else reason, modes_visited=tuple(visited), goal_time=goal_time,
        diagnostics=stats, records=tuple(records))


def _named(edge: _Edge) -> str:
    return f"{edge.tr.reason} ({edge.tr.source} -> {edge.tr.target})"


def _described(system: VerifiableSystem, lo: np.ndarray, hi: np.ndarray) -> str:
    """The widths of a hull of sets (output coordinates ``lo``, ``hi`` (n,), the components that
    are not one value) and what the guards read there (``system.describe``)."""
    width = hi - lo
    shown = ", ".join(f"{name} {w:.3g}" for name, w in zip(system.state_names, width) if w > 1e-12)
    text = f"the sets' widths: {shown or 'none'}"
    if system.describe is not None and np.all(np.isfinite(lo[:3])) and np.all(np.isfinite(hi[:3])):
        text += "; " + system.describe(lo, hi)
    return text


def _where_sets(eng: _Engine, branches: dict[str, _Sets]) -> str:
    """:func:`_described` of the hull of every branch's sets (output coordinates)."""
    boxes = [_convert(eng.models[k].to_output, *sets.lohner.box()) for k, sets in branches.items()]
    n = eng.system.n
    return _described(eng.system, np.concatenate([b[0] for b in boxes]).min(axis=0)[:n],
                      np.concatenate([b[1] for b in boxes]).max(axis=0)[:n])


def _growth_of_widths(system: VerifiableSystem, t: float, t1s: Sequence[float], los: Sequence[np.ndarray],
                      his: Sequence[np.ndarray], back: float = 0.1) -> str:
    """The widths of the pose (the first three output coordinates) over the step that ends
    ``back`` s before ``t`` and over the last step: how fast the enclosure was growing."""
    if not t1s:
        return ""
    k = min(int(np.searchsorted(np.asarray(t1s), t - back)), len(t1s) - 1)
    names = system.state_names[:3]

    def widths(j: int) -> str:
        return ", ".join(f"{name} {w:.3g}" for name, w in zip(names, his[j][:3] - los[j][:3]))

    return f" (the enclosure's widths at t={t1s[k]:.4g}: {widths(k)}; at t={t1s[-1]:.4g}: {widths(len(t1s) - 1)})"


def _shaped(model: _Model, sets: _Sets, lo: np.ndarray, hi: np.ndarray, output: tuple[np.ndarray, np.ndarray],
            chart: tuple[np.ndarray, np.ndarray]) -> _Sets:
    """Initial ``sets`` (of the boxes ``[lo, hi]``): those that stayed in their mode at ``t = 0``
    (a box of ``chart``, the images of the ``output`` boxes) as the chart images of their output
    boxes (:meth:`_Model.chart_sets`; in a Taylor-model mode :meth:`_Model.chart_taylor`), the
    others as they are."""
    if model.mode.taylor_model:
        return _taylor_shaped(model, sets, lo, hi, output, chart)
    shaped = model.chart_sets(*output)
    if shaped is None:
        return sets
    rows = _rows_in(chart, lo, hi)
    if np.all(rows < 0):
        return sets
    lohner = sets.lohner.take(np.arange(sets.n))
    at = np.flatnonzero(rows >= 0)
    lohner.center[at], lohner.A[at] = shaped.center[rows[at]], shaped.A[rows[at]]
    lohner.r_lo[at], lohner.r_hi[at] = shaped.r_lo[rows[at]], shaped.r_hi[rows[at]]
    return replace(sets, lohner=lohner)


def _rows_in(boxes: tuple[np.ndarray, np.ndarray], lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """For each box ``[lo[i], hi[i]]`` its row among ``boxes`` (``lo, hi`` (M, d)), -1 where absent."""
    row_of = {(a.tobytes(), b.tobytes()): k for k, (a, b) in enumerate(zip(*boxes))}
    return np.array([row_of.get((a.tobytes(), b.tobytes()), -1) for a, b in zip(lo, hi)])


def _taylor_shaped(model: _Model, sets: _Sets, lo: np.ndarray, hi: np.ndarray,
                   output: tuple[np.ndarray, np.ndarray], chart: tuple[np.ndarray, np.ndarray]) -> _Sets:
    """:func:`_shaped` for a Taylor-model mode: the Taylor sets of the output boxes, the sets
    that are not those boxes' images from their Lohner form."""
    shaped = model.chart_taylor(*output)
    if shaped is None:
        return sets
    rows = _rows_in(chart, lo, hi)
    if np.any(rows < 0):
        return sets
    return replace(sets, taylor=shaped.take(rows))


def _growth(system: VerifiableSystem, t1s: Sequence[float], elos: Sequence[np.ndarray],
            ehis: Sequence[np.ndarray], step_modes: Sequence[tuple[str, ...]]) -> str:
    """How the enclosure's widths grew from the step end before its first mode switch to the last
    step end (a sampled loop's reason to stop: the held inputs' enclosure and the pose's feeding
    each other sample after sample)."""
    if not t1s:
        return ""
    first = next((k for k, labels in enumerate(step_modes) if labels != step_modes[0]), None)

    def widths(k: int) -> str:
        return ", ".join(f"{name} {w:.3g}" for name, w in zip(system.state_names, ehis[k] - elos[k]))

    last = f"({widths(len(t1s) - 1)}) at t={t1s[-1]:.6g}"
    if first is None:
        return f"; the enclosure's widths were {last}"
    k = max(first - 1, 0)
    return (f"; the enclosure's widths grew from ({widths(k)}) at t={t1s[k]:.6g}, before the switch into "
            f"{', '.join(m for m in step_modes[first] if m not in step_modes[0])}, to {last}")


def _source_anchor(model: _Model, adv: _Advance, in_chart: bool = False) -> _Anchor | None:
    """The :class:`_Anchor` of every set of an advanced branch (``None`` without output rates);
    ``in_chart``: written in the mode's chart (for targets that hold their sets in it)."""
    if in_chart:
        rates = _finite_rates(model.rhs(_comps(adv.enc_lo, adv.enc_hi)), adv.enc_lo.shape[0])
        zero = np.zeros_like(adv.end_lo)
        return _Anchor(adv.end_lo, adv.end_hi, rates[0], rates[1], zero, zero, model.mode.chart)
    rates = model.output_rates(*_convert(model.to_output, adv.enc_lo, adv.enc_hi))
    if rates is None:
        return None
    end_lo, end_hi = model.output_boxes(adv.sets.lohner, adv.end_lo, adv.end_hi)
    zero = np.zeros_like(end_lo)
    return _Anchor(end_lo, end_hi, rates[0], rates[1], zero, zero)


def _step(eng: _Engine, branches: dict[str, _Sets], t: float, h: float, stats: dict[str, Any]):
    """Advance every branch by ``h``; ``None`` when a crossing asks for a shorter step."""
    system, opt = eng.system, eng.opt
    n = system.n
    advances = {}
    for k, sets in branches.items():
        try:
            advances[k] = _advance(eng.models[k], sets, h, t, opt)
        except _Failure as exc:  # the reason names the mode whose step failed
            raise _Failure(f"the step of {eng.system.mode(k).display}: {exc}") from exc
    entries: list[_Entry] = []
    kept: dict[str, np.ndarray] = {}
    crossing = False
    ceilings: dict[str, np.ndarray] = {}
    for k, adv in advances.items():
        N = adv.enc_lo.shape[0]
        keep = np.ones(N, bool)
        anchors: dict[bool, _Anchor | None] = {}
        ceiling = branches[k].ceilings(len(eng.out_edges[k]))
        ceilings[k] = after = np.full(ceiling.shape, np.inf)  # the margins' bounds at t + h
        for j, edge in enumerate(eng.out_edges[k]):
            m, m_end = edge.centred_with_end(adv.enc_lo, adv.enc_hi, adv.end_lo, adv.end_hi)
            maybe = m.hi > 0.0
            after[:, j] = m.hi
            if maybe.any():  # sets whose every state has jumped by the step end leave the mode
                idx = np.flatnonzero(maybe)
                keep[idx[m_end.lo > 0.0]] = False
                after[idx, j] = np.minimum(after[idx, j], m_end.hi)
            if maybe.any():  # a margin <= 0 at t whose rate is <= 0 cannot rise through 0
                idx = np.flatnonzero(maybe)
                lie = edge.lie_derivative(adv.enc_lo[idx], adv.enc_hi[idx])
                maybe[idx[lie.hi < 0.0]] = False
                # nor one whose bound at t (a set that has left the zero level) plus h times its rate is <= 0
                known = np.isfinite(ceiling[idx, j])
                if known.any():
                    rows = idx[known]
                    maybe[rows[_raised(ceiling[rows, j], h, np.maximum(lie.hi[known], 0.0)) <= 0.0]] = False
                    after[rows, j] = np.minimum(after[rows, j], _raised(ceiling[rows, j], h, lie.hi[known]))
            if not maybe.any():
                continue
            idx = np.flatnonzero(maybe)
            g_lo, g_hi, has = _pave(edge, adv.enc_lo[idx], adv.enc_hi[idx], opt.guard_depth, True,
                                    eng.models[edge.tr.target], m[idx])
            if not has.any():
                continue
            crossing = True
            if h > opt.crossing_step * (1.0 + 1e-9):
                return None
            stats["crossings"] += 1
            chart = system.mode(k).chart
            in_chart = chart is not None and eng.models[edge.tr.target].mode.chart is chart
            if in_chart not in anchors and edge.tr.reset is None:
                anchors[in_chart] = _source_anchor(eng.models[k], adv, in_chart)
            anchor = anchors.get(in_chart)
            rows = idx[has]
            entries.append(_Entry(edge.tr.target, g_lo[has], g_hi[has], eng.entry_facts(edge), 1,
                                  anchor=None if anchor is None or edge.tr.reset is not None else anchor.take(rows),
                                  via=(edge.index,)))
        kept[k] = keep
    received, shown = eng.process_entries(entries, h, False, stats)
    enc_boxes: list[tuple[np.ndarray, np.ndarray]] = []
    end_boxes: list[tuple[np.ndarray, np.ndarray]] = []
    labels: list[str] = []
    new_branches: dict[str, _Sets] = {}
    rem = 0.0
    records: list[StepRecord] = []
    counts = {"bounding_set_steps": 0, "mode0_set_steps": 0, "redone_set_steps": 0, "first_order_set_steps": 0,
              "inclusion_set_steps": 0}
    for k, adv in advances.items():
        model = eng.models[k]
        o = _convert(model.to_output, adv.enc_lo, adv.enc_hi)
        enc_boxes.append((o[0][:, :n], o[1][:, :n]))
        keep = kept[k]
        if keep.any():
            idx = np.flatnonzero(keep)
            new_branches[k] = replace(adv.sets.take(idx), ceiling=ceilings[k][idx])
            e = model.output_boxes(new_branches[k].lohner, adv.end_lo[idx], adv.end_hi[idx])
            if new_branches[k].taylor is not None:
                t_out = model.taylor_output_boxes(new_branches[k].taylor)
                if t_out is not None:
                    e = (np.maximum(e[0], t_out[0]), np.minimum(e[1], t_out[1]))
            end_boxes.append((e[0][:, :n], e[1][:, :n]))
        lab = system.mode(k).display
        if lab not in labels:
            labels.append(lab)
        rem = max(rem, adv.rem)
        counts["bounding_set_steps"] += adv.n_bounding
        counts["mode0_set_steps"] += adv.n_mode0
        counts["redone_set_steps"] += adv.n_redo
        counts["first_order_set_steps"] += adv.n_first_order
        counts["inclusion_set_steps"] += adv.n_inclusion
        if adv.record is not None:
            records.append(adv.record)
    enc_boxes.extend(shown)
    for k, boxes in received.items():
        lo = np.concatenate([b[0] for b in boxes])
        hi = np.concatenate([b[1] for b in boxes])
        e = _convert(eng.models[k].to_output, lo, hi)
        end_boxes.append((e[0][:, :n], e[1][:, :n]))
        fresh = _received_sets(boxes, len(eng.out_edges[k]))
        new_branches[k] = _Sets.concat([new_branches[k], fresh]) if k in new_branches else fresh
        lab = system.mode(k).display
        if lab not in labels:
            labels.append(lab)
    return new_branches, enc_boxes, end_boxes, tuple(labels), rem, crossing, records, counts
