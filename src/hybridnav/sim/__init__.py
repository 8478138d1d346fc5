"""Batched simulation: :func:`simulate` returns a :class:`Trace`.

:class:`Simulation` (stepwise control) is imported on first use: a run does not need it."""

from typing import Any

from hybridnav.sim._simulate import simulate
from hybridnav.sim._trace import Event, Trace

__all__ = ["Event", "Simulation", "SimulationState", "Trace", "compiled_loop_count", "simulate"]


def compiled_loop_count() -> int:
    """How many generated closed loops this process has compiled (or loaded from the cache) with
    numba (the generator is imported on first need, not here)."""
    from hybridnav.sim import _closed_loop

    return _closed_loop.compiled_loop_count()


def __getattr__(name: str) -> Any:
    if name in ("Simulation", "SimulationState"):
        from hybridnav.sim import _simulation

        value = getattr(_simulation, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hybridnav.sim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(globals()))
