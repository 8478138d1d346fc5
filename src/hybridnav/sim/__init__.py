"""Batched simulation: :func:`simulate` returns a :class:`Trace`."""

from hybridnav.sim._simulate import simulate
from hybridnav.sim._simulation import Simulation, SimulationState
from hybridnav.sim._trace import Event, Trace

__all__ = ["Event", "Simulation", "SimulationState", "Trace", "compiled_loop_count", "simulate"]


def compiled_loop_count() -> int:
    """How many generated closed loops this process has compiled (or loaded from the cache) with
    numba (the generator is imported on first need, not here)."""
    from hybridnav.sim import _closed_loop

    return _closed_loop.compiled_loop_count()
