"""Verifier hints of ``gtg_ao_fw`` (seed 002): the go-to-goal speed below the cruise speed.

The unicycle mapping of ``gtg_ao_fw`` commands ``v = min(||u||, v0)`` (then scaled by the heading
error). In go-to-goal ``||u_GTG|| = v0 (1 - exp(-a ||e||^2)) < v0`` at every state, so the cap
never acts there, but on intervals ``||u_GTG||`` overlaps ``v0`` to rounding while the goal is far
(``exp(-a ||e||^2)`` is below the double precision of 1 beyond ``||e|| = 1.2`` m with ``a = 25``),
and the Taylor series of ``min`` has no derivatives at that kink: the enclosure could not take
a single step. The hint lowers go-to-goal's flow to an interval namespace whose ``minimum(a, b)``
is ``a`` (the cap is the only ``xp.minimum`` of that flow) and whose ``abs`` of a Taylor series
at 0 has unknown derivatives (go-to-goal only compares it); :func:`~hybridnav.verify._automaton.
definition_system` checks the lowering against the definition's at sampled states.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hybridnav.verify._jet import Jet
from hybridnav.verify._namespace import interval_namespace as ixp

__all__ = ["gtg_hints"]


class _SpeedBelowCap:
    """The interval namespace in which ``minimum(a, b)`` is ``a`` (the go-to-goal speed
    ``||u_GTG||`` against its cap ``v0``, which it never exceeds)."""

    name = "interval_gtg_speed_below_cap"

    def __getattr__(self, item: str) -> Any:
        return getattr(ixp, item)

    def minimum(self, a: Any, b: Any) -> Any:
        return a

    def abs(self, a: Any) -> Any:
        """``|a|``; of a Taylor series whose value holds 0 only the value is known (the derivative
        coefficients are NaN, read as unknown by every consumer): go-to-goal compares ``|rate|``
        of the heading filter, which starts at 0, with a threshold."""
        if isinstance(a, Jet):
            value = a.value()
            if np.any((value.lo <= 0.0) & (value.hi >= 0.0)):
                lo = np.full_like(a.lo, np.nan)
                hi = np.full_like(a.hi, np.nan)
                magnitude = abs(value)
                lo[0, :, 0], hi[0, :, 0] = magnitude.lo, magnitude.hi
                smooth = ~((value.lo <= 0.0) & (value.hi >= 0.0))
                if smooth.any():
                    exact = abs(Jet(a.lo[:, smooth], a.hi[:, smooth]))
                    lo[:, smooth], hi[:, smooth] = exact.lo, exact.hi
                return Jet(lo, hi)
        return ixp.abs(a)


def gtg_hints() -> Any:
    """The :class:`~hybridnav.verify._automaton.Hints` of ``gtg_ao_fw``."""
    from hybridnav.controllers.egerstedt import AVOID_OBSTACLE, BLENDED, FOLLOW_WALL_CCW, FOLLOW_WALL_CW, GO_TO_GOAL
    from hybridnav.verify._automaton import Hints

    return Hints(flow_namespace={GO_TO_GOAL: _SpeedBelowCap()},
                 first_order=frozenset({BLENDED, AVOID_OBSTACLE, FOLLOW_WALL_CW, FOLLOW_WALL_CCW}))
