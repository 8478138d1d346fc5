"""Shared fixtures: scenario dicts and files."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

BASE: dict[str, Any] = {
    "version": 1,
    "name": "test",
    "world": {"obstacles": [{"circle": {"center": [3.0, 3.0], "radius": 0.5}, "id": "rock"}]},
    "robots": [
        {
            "name": "r1",
            "model": "unicycle",
            "radius": 0.2,
            "start": [0.0, 0.0, 0.0],
            "controller": {"type": "move_to_point", "goal": [5.0, 0.0], "goal_radius": 0.05, "gains": {"K_v": 2.0}},
        }
    ],
    "sim": {"dt": 0.01, "duration": 5.0},
}


@pytest.fixture
def base_scenario() -> dict[str, Any]:
    return copy.deepcopy(BASE)


@pytest.fixture
def write_scenario(tmp_path: Path):
    def write(data: Any, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
        return path

    return write
