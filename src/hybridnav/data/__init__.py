"""Bundled data: the seed papers' scenarios (``scenarios/`` in the repository)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["SCENARIO_DIR", "scenario_path", "bundled_scenarios"]

SCENARIO_DIR = Path(__file__).parent / "scenarios"


def scenario_path(name: str) -> Path:
    """Path of a bundled scenario by file name (``002-move-to-point`` or ``...yaml``)."""
    path = SCENARIO_DIR / (name if name.endswith(".yaml") else f"{name}.yaml")
    if not path.is_file():
        known = ", ".join(p.stem for p in bundled_scenarios())
        raise FileNotFoundError(f"no bundled scenario {name!r}; known: {known}")
    return path


def bundled_scenarios() -> list[Path]:
    return sorted(SCENARIO_DIR.glob("*.yaml"))
