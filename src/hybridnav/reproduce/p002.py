"""Seed 002 (Armah et al., AJEAS 2014): Corke's controllers and Egerstedt's navigation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hybridnav.data import scenario_path
from hybridnav.reproduce._report import PaperResult, Row
from hybridnav.scenario import load_scenario
from hybridnav.sim import simulate

TITLE = "Armah et al. 2014 — Corke controllers, Egerstedt GTG/AO/FW navigation"


def _move_to_point(out_dir: Path) -> tuple[list[Path], list[Row]]:
    from hybridnav.viz import plot_paths, save_figure

    scenario = load_scenario(scenario_path("002-move-to-point"))
    trace = simulate(scenario)
    final = trace.metrics[0]["robot"]["final"]
    goal = np.array(scenario.controllers[0].goal)
    error = float(np.hypot(*(np.array(final[:2]) - goal)))
    handle = plot_paths(trace)
    handle.axes.set_title("Move to a point (paper Fig. 21)")
    fig = save_figure(handle.figure, out_dir / "move_to_point.png")
    rows = [
        Row("002", "move to point: final (x, y)", (4.9920, 5.0036), (final[0], final[1]), "info",
            None, "start heading [R]; limits [D]"),
        Row("002", "move to point: final distance to goal (m)", 0.0088, error, "<= 0.01",
            error <= 0.01, "SPEC 002 §2.5 check 1"),
    ]
    return [fig], rows


def reproduce(out_dir: Path) -> PaperResult:
    figures, rows = _move_to_point(out_dir)
    return PaperResult("002", TITLE, figures=figures, rows=rows)
