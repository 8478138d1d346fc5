"""Fixtures of the campaign tests."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

from campaign_helpers import SWEEP


@pytest.fixture
def sweep_dict() -> dict[str, Any]:
    return copy.deepcopy(SWEEP)


@pytest.fixture
def write_sweep(tmp_path: Path):
    def write(data: Any, name: str = "sweep.yaml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
        return path

    return write


@pytest.fixture(autouse=True)
def _one_kernel_thread():
    """Simulations in the test process use one kernel thread, as the engines' workers do (fast on a
    busy machine; results do not depend on it)."""
    from hybridnav.campaign._batch import limit_threads

    previous = limit_threads(1)
    yield
    limit_threads(previous)
