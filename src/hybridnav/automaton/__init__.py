"""The closed loop of a scenario's robots as hybrid automata, exported for other tools.

``hybridnav verify FILE --export jani|spaceex --out DIR`` writes one model per robots entry;
:func:`closed_loop_automaton` builds the automaton from the controller's definition (see
:mod:`hybridnav.automaton._build` for what it holds), :func:`to_jani` and :func:`to_spaceex`
write it.
"""

import os
from pathlib import Path
from typing import Any

from hybridnav.automaton._build import (
    ClosedLoopAutomaton,
    Edge,
    Location,
    UnsafeRegion,
    Variable,
    closed_loop_automaton,
    scenario_automata,
)
from hybridnav.automaton._jani import to_jani

from hybridnav.automaton._spaceex import to_spaceex

__all__ = ["ClosedLoopAutomaton", "Edge", "Location", "UnsafeRegion", "Variable", "closed_loop_automaton",
           "export_scenario", "scenario_automata", "to_jani", "to_spaceex"]


def export_scenario(scenario: Any, fmt: str, out_dir: str | os.PathLike[str]) -> list[str]:
    """Write the automaton of every robots entry of ``scenario`` into ``out_dir``.

    Parameters
    ----------
    scenario : hybridnav.scenario.Scenario
    fmt : {"jani", "spaceex"}
        ``ROBOT.jani``, or ``ROBOT.xml`` with ``ROBOT.cfg``.
    out_dir : path
        An existing directory.

    Returns
    -------
    list of str
        The file names written.

    Raises
    ------
    ScenarioError
        A robots entry the export cannot write (it names the entry and why); nothing is written.
    """
    from hybridnav import __version__
    from hybridnav.automaton._jani import dumps
    from hybridnav.io import atomic_write

    documents: dict[str, str] = {}
    for automaton in scenario_automata(scenario):
        if fmt == "jani":
            documents[f"{automaton.robot}.jani"] = dumps(to_jani(automaton, version=__version__))
        elif fmt == "spaceex":
            model, config = to_spaceex(automaton)
            documents[f"{automaton.robot}.xml"] = model
            documents[f"{automaton.robot}.cfg"] = config
        else:
            raise ValueError(f"unknown export format {fmt!r} (jani or spaceex)")
    for name, text in documents.items():
        with atomic_write(Path(out_dir) / name, "wb") as fh:
            fh.write(text.encode("utf-8"))
    return list(documents)
