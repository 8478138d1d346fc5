"""Batched simulation: :func:`simulate` returns a :class:`Trace`."""

from hybridnav.sim._simulate import simulate
from hybridnav.sim._trace import Event, Trace

__all__ = ["Event", "Trace", "simulate"]
