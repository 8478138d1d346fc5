"""Guaranteed reachability: the hybrid bounding method with validated interval Taylor integration.

The verifier encloses every trajectory of a hybrid closed loop (a :class:`VerifiableSystem`, whose
fields and guards are the same namespace-generic code the simulator runs) from a box of initial
states and intervals of parameters, over a finite horizon (SPEC §0.5; Ramdani, Meslem & Candau,
IEEE TAC 2009). See ``docs/verification.md``.
"""

import sys as _sys
import types as _types

from hybridnav.verify._interval import IVal, NotSmooth, backend
from hybridnav.verify._jet import Jet, ode_taylor
from hybridnav.verify._namespace import interval_namespace
from hybridnav.verify._reach import Envelope, StepRecord, reach
from hybridnav.verify._reactive import reactive_limit_cycle_system
from hybridnav.verify._scenario import verify, verify_scenario, verify_scenario_to_dir
from hybridnav.verify._simulate import (
                                        HybridTrajectory,
                                        envelope_violations,
                                        sample_initial_states,
                                        simulate_hybrid,
)
from hybridnav.verify._system import Box, Chart, Mode, Transition, VerifiableSystem
from hybridnav.verify._verdict import (
                                        Verdict,
                                        clearance_lower_bound,
                                        verdict_document,
                                        verdict_to_dict,
                                        verify_reactive,
                                        verify_system,
                                        write_envelope_csv,
                                        write_envelopes_csv,
)

__all__ = [
                                        "Box",
                                        "Chart",
                                        "Envelope",
                                        "HybridTrajectory",
                                        "IVal",
                                        "Jet",
                                        "Mode",
                                        "NotSmooth",
                                        "StepRecord",
                                        "Transition",
                                        "Verdict",
                                        "VerifiableSystem",
                                        "backend",
                                        "clearance_lower_bound",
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


class _CallablePackage(_types.ModuleType):
    """``hybridnav.verify`` is both this package and the CONTRACT's top-level function
    ``hybridnav.verify(scenario)``; importing the package rebinds the name, so the package itself
    calls :func:`verify`."""

    def __call__(self, scenario: object) -> dict[str, Verdict]:
        return verify(scenario)


_sys.modules[__name__].__class__ = _CallablePackage
