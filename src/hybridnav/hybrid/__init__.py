"""Hybrid automata: modes holding closed-loop flows, transitions holding guards and resets."""

from hybridnav.hybrid._automaton import (
    AT_GOAL,
    Context,
    Controller,
    HybridAutomaton,
    Mode,
    Transition,
)

__all__ = ["AT_GOAL", "Context", "Controller", "HybridAutomaton", "Mode", "Transition"]
