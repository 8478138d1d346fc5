"""The follower automata as libFAUDES ``.gen`` files in ``hybridnav/data/supervisors``.

The files are reference copies (readable with any libFAUDES tool); the tests check that the code
still produces the same languages. Regenerate them with ``write_stored_automata()``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from hybridnav.des._automaton import Automaton
from hybridnav.des._faudes import read_gen, write_gen
from hybridnav.des.formation._reconstruction import reconstructed_model, reconstructed_supervisor
from hybridnav.des.formation._synthesis import synthesize_follower_supervisor
from hybridnav.errors import ScenarioError

__all__ = ["SUPERVISOR_DIR", "STORED_AUTOMATA", "stored_automaton", "write_stored_automata"]

SUPERVISOR_DIR = Path(__file__).resolve().parents[2] / "data" / "supervisors"
"""Where the ``.gen`` files live inside the package."""

STORED_AUTOMATA: dict[str, Callable[[], Automaton]] = {
    "follower_model_reconstructed": reconstructed_model,
    "follower_supervisor_reconstructed": reconstructed_supervisor,
    "follower_plant": lambda: synthesize_follower_supervisor().plant,
    "follower_specification": lambda: synthesize_follower_supervisor().specification,
    "follower_supervisor": lambda: synthesize_follower_supervisor().supervisor,
}
"""File stem → the function that builds the automaton."""


def stored_automaton(name: str) -> Automaton:
    """Read ``<name>.gen`` from :data:`SUPERVISOR_DIR` (a key of :data:`STORED_AUTOMATA`)."""
    if name not in STORED_AUTOMATA:
        raise ScenarioError(f"unknown stored automaton {name!r}; known: {sorted(STORED_AUTOMATA)}")
    return read_gen(SUPERVISOR_DIR / f"{name}.gen")


def write_stored_automata(directory: str | os.PathLike[str] = SUPERVISOR_DIR) -> list[Path]:
    """Write every automaton of :data:`STORED_AUTOMATA` as ``<directory>/<name>.gen``."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, build in STORED_AUTOMATA.items():
        path = out / f"{name}.gen"
        write_gen(build(), path)
        paths.append(path)
    return paths
