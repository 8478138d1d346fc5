"""The follower supervisor of Cernega & Solea (ICANN 2010, seed 004) and its batch runtime.

* :func:`reconstructed_model` / :func:`reconstructed_supervisor`: the paper's 22-state automaton
  (Fig. 3, lost in the OCR) as reconstructed in docs/seed004.md §4.3 — transition table and its sources in
  :mod:`hybridnav.des.formation._reconstruction`.
* :func:`synthesize_follower_supervisor`: the supervisor synthesised by libFAUDES from plant
  components and a specification (:mod:`hybridnav.des.formation._synthesis`).
* :func:`sonar_case` and :class:`SupervisorRuntime`: what the simulator calls every step.

>>> import numpy as np
>>> from hybridnav.des.formation import SupervisorRuntime, sonar_case
>>> runtime = SupervisorRuntime.from_synthesis()
>>> ranges = np.array([[5, 5, 1.0, 1.1, 5, 5], [5, 5, 5, 5, 5, 5]])
>>> case = sonar_case(ranges, detect_range=2.0, min_distance=0.4)
>>> q, fired = runtime.advance(runtime.initial_states(2), case, np.ones(2, bool))
>>> runtime.labels(q).tolist(), runtime.reference(q)["mode"].tolist()
(['q6', 'q19'], ['tracking', 'searching'])
"""

from hybridnav.des.formation._reconstruction import (
    BEARING_OFFSETS,
    CASE_SEARCH,
    CASE_STOP,
    CONTROLLABLE,
    EVENTS,
    PAIRS,
    PAPER_STATES,
    UNCONTROLLABLE,
    Phase,
    PhaseKind,
    paper_label,
    reconstructed_model,
    reconstructed_phases,
    reconstructed_supervisor,
)
from hybridnav.des.formation._runtime import MAX_EVENTS_PER_CYCLE, MODES, SupervisorRuntime
from hybridnav.des.formation._sonar import pair_case, sonar_case
from hybridnav.des.formation._stored import (
    STORED_AUTOMATA,
    SUPERVISOR_DIR,
    stored_automaton,
    write_stored_automata,
)
from hybridnav.des.formation._synthesis import (
    SynthesisResult,
    component_states,
    plant_components,
    specification_components,
    synthesize_follower_supervisor,
)

__all__ = [
    "BEARING_OFFSETS",
    "CASE_SEARCH",
    "CASE_STOP",
    "CONTROLLABLE",
    "EVENTS",
    "MAX_EVENTS_PER_CYCLE",
    "MODES",
    "PAIRS",
    "PAPER_STATES",
    "STORED_AUTOMATA",
    "SUPERVISOR_DIR",
    "UNCONTROLLABLE",
    "Phase",
    "PhaseKind",
    "SupervisorRuntime",
    "SynthesisResult",
    "component_states",
    "pair_case",
    "paper_label",
    "plant_components",
    "reconstructed_model",
    "reconstructed_phases",
    "reconstructed_supervisor",
    "sonar_case",
    "specification_components",
    "stored_automaton",
    "synthesize_follower_supervisor",
    "write_stored_automata",
]
