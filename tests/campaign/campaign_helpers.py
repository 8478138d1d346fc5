"""Sweep dicts and store helpers shared by the campaign tests (imported by name: no clash with
other folders' conftest modules)."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any

SWEEP: dict[str, Any] = {
    "version": 1,
    "name": "campaign-test",
    "world": {"obstacles": [{"circle": {"center": [2.5, 0.6], "radius": 0.3}, "id": "rock"}]},
    "robots": [{
        "name": "r1", "radius": 0.2, "limits": {"v_max": 1.0, "omega_max": 2.0},
        "start": [0.0, 0.0, 0.0],
        "controller": {"type": "move_to_point", "goal": [4.0, 0.0], "goal_radius": 0.05, "gains": {"K_v": 1.0}},
    }],
    "sim": {"dt": 0.05, "duration": 6.0},
    "sweep": {
        "seed": 7,
        "samples": 6,
        "vary": [
            {"path": "robots[0].controller.gains.K_v", "values": [0.6, 1.2]},
            {"path": "robots[0].start", "box": {"half_widths": [0.4, 0.8, "20 deg"]}},
        ],
    },
}


def store_rows(path: Path, table: str = "runs") -> list[tuple[Any, ...]]:
    """Every row of a store table in key order (for comparing stores)."""
    conn = sqlite3.connect(str(path))
    try:
        order = "run_id" if table == "runs" else "run_id, robot"
        return conn.execute(f"SELECT * FROM {table} ORDER BY {order}").fetchall()
    finally:
        conn.close()
