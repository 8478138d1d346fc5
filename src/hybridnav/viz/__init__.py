"""Figures and animations of runs, verifications and sweeps (matplotlib, imported lazily), and the
HTML viewer of runs.

Figure functions take a :class:`~hybridnav.sim.Trace` and return matplotlib Axes (or a Figure
when they draw several axes)::

    ax = hybridnav.viz.paths(trace)          # world, paths coloured by mode, switches, collisions
    hybridnav.viz.timeline(trace)            # mode of each robot over time
    hybridnav.viz.lyapunov(trace)            # V of the active mode, switch-ins, MLF violations
    hybridnav.viz.clearance(trace)           # distance to obstacles and other robots
    hybridnav.viz.sensor_readings(trace)     # range readings over time
"""

from hybridnav.viz._outputs import FORMATS, plot_output, plot_run_dir, plot_verify_dir, read_envelope_csv
from hybridnav.viz._plots import (
    FEW_ROBOTS,
    clearance,
    clearance_over_time,
    draw_modes_path,
    draw_reference_paths,
    draw_world,
    escape,
    lyapunov,
    mode_colours,
    mode_pieces,
    paths,
    require_matplotlib,
    save_figure,
    sensor_ranges,
    sensor_readings,
    speeds,
    timeline,
)
from hybridnav.viz._viewer import (
    DEFAULT_MAX_SAMPLES,
    read_run_data,
    viewer_assets,
    viewer_element,
    viewer_payload,
    write_viewer,
)

#: Names imported on first use: (module, names); they need matplotlib's animation machinery or
#: the campaign store.
_LAZY = {"hybridnav.viz._animate": ("animate_run_dir",), "hybridnav.viz._sweep": ("store_figures",)}


def __getattr__(name: str):
    import importlib

    for module, names in _LAZY.items():
        if name in names:
            return getattr(importlib.import_module(module), name)
    raise AttributeError(f"module 'hybridnav.viz' has no attribute {name!r}")

__all__ = [
    "FEW_ROBOTS",
    "FORMATS",
    "clearance",
    "clearance_over_time",
    "draw_modes_path",
    "draw_reference_paths",
    "draw_world",
    "escape",
    "lyapunov",
    "mode_colours",
    "mode_pieces",
    "paths",
    "plot_output",
    "plot_run_dir",
    "plot_verify_dir",
    "read_envelope_csv",
    "require_matplotlib",
    "save_figure",
    "sensor_ranges",
    "sensor_readings",
    "speeds",
    "timeline",
    "write_viewer",
    "DEFAULT_MAX_SAMPLES",
    "animate_run_dir",
    "read_run_data",
    "store_figures",
    "viewer_assets",
    "viewer_element",
    "viewer_payload",
]
