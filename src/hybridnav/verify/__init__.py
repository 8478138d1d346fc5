"""Guaranteed reachability: the hybrid bounding method with validated interval Taylor integration.

The verifier encloses every trajectory of a hybrid closed loop (a :class:`VerifiableSystem`, whose
fields and guards are the same namespace-generic code the simulator runs) from a box of initial
states and intervals of parameters, over a finite horizon (Ramdani, Meslem & Candau, IEEE TAC
2009; the method is restated in docs/seed000_001.md §0.5). See
``docs/verification.md``.

:func:`verify` is the top-level ``hybridnav.verify``: a scenario (or its file) in, a
:class:`Verdict` out. Everything else is imported on first use, so ``import hybridnav`` stays fast.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hybridnav.scenario import Scenario
    from hybridnav.verify._verdict import Verdict

__all__ = [
    "Box",
    "Chart",
    "ChartHint",
    "ClosedLoop",
    "Envelope",
    "Hints",
    "HybridTrajectory",
    "IVal",
    "Jet",
    "Mode",
    "NotSmooth",
    "RobotVerdict",
    "StepRecord",
    "Transition",
    "Verdict",
    "VerifiableSystem",
    "backend",
    "clearance_lower_bound",
    "definition_system",
    "envelope_violations",
    "interval_namespace",
    "ode_taylor",
    "reach",
    "reactive_limit_cycle_system",
    "sample_initial_states",
    "simulate_hybrid",
    "verdict_document",
    "verdict_to_dict",
    "verify",
    "verify_reactive",
    "verify_scenario",
    "verify_scenario_to_dir",
    "verify_system",
    "write_envelope_csv",
    "write_envelopes_csv",
]

_HOME = {
    "hybridnav.verify._automaton": ("ChartHint", "ClosedLoop", "Hints", "definition_system"),
    "hybridnav.verify._interval": ("IVal", "NotSmooth", "backend"),
    "hybridnav.verify._jet": ("Jet", "ode_taylor"),
    "hybridnav.verify._namespace": ("interval_namespace",),
    "hybridnav.verify._reach": ("Envelope", "StepRecord", "reach"),
    "hybridnav.verify._reactive": ("reactive_limit_cycle_system",),
    "hybridnav.verify._scenario": ("verify_scenario", "verify_scenario_to_dir"),
    "hybridnav.verify._simulate": ("HybridTrajectory", "envelope_violations", "sample_initial_states",
                                   "simulate_hybrid"),
    "hybridnav.verify._system": ("Box", "Chart", "Mode", "Transition", "VerifiableSystem"),
    "hybridnav.verify._verdict": ("RobotVerdict", "Verdict", "clearance_lower_bound", "verdict_document",
                                  "verdict_to_dict", "verify_reactive", "verify_system",
                                  "write_envelope_csv", "write_envelopes_csv"),
}
_MODULE_OF = {name: module for module, names in _HOME.items() for name in names}


def verify(scenario_or_path: Scenario | str | os.PathLike[str] | Mapping[str, Any], *,
           cpu_budget: float | None = None) -> Verdict:
    """Verify every robot of a scenario over ``verify.horizon`` from ``verify.initial_box``.

    Parameters
    ----------
    scenario_or_path : Scenario, path or mapping
        A loaded scenario, the path of a scenario file, or its parsed content.
    cpu_budget : float, optional
        CPU seconds each robot's enclosure may take (default: ``verify.cpu_budget``, 600 s unless
        the scenario sets it); once spent its verdict is null with ``"budget exhausted at t=..."``.

    Returns
    -------
    Verdict
        The content of ``verdict.json``: ``verdict["r1"].safe``, ``verdict.supervisors``,
        ``verdict.to_dict()``.

    Raises
    ------
    ScenarioError
        The file or mapping is not a valid scenario.
    """
    from hybridnav.scenario import as_scenario
    from hybridnav.verify._scenario import scenario_verdict

    return scenario_verdict(as_scenario(scenario_or_path), cpu_budget=cpu_budget)


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'hybridnav.verify' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names (``__all__``, imported or not yet) and the module's dunder attributes."""
    return sorted(set(__all__) | {name for name in globals() if name.startswith("__")})
