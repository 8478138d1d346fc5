"""Output files, written atomically: each appears complete or not at all, and a command's files
land in ``--out`` as one set (:class:`OutputSet`, completion marker ``manifest.json``).

The readers, the data-frame views and the ROS 2 bag writer are imported on first use (a run
writes without them)."""

from typing import Any

from hybridnav.io._outdir import (
    MANIFEST,
    PROJECT_OUTPUTS,
    OutputSet,
    add_to_manifest,
    check_out_dir,
    check_out_file,
    read_manifest,
    require_complete,
)
from hybridnav.io._writers import (
    TRACE_COLUMNS,
    EVENT_COLUMNS,
    atomic_write,
    new_file_mode,
    read_trace_csv,
    run_summary,
    write_events_csv,
    write_json,
    write_run_outputs,
    write_summary_json,
    write_trace,
)

__all__ = [
    "BagReport",
    "ros_name",
    "ros_names",
    "write_rosbag",
    "EVENT_FRAME_COLUMNS",
    "FRAME_COLUMNS",
    "events_dataframe",
    "read_run",
    "read_trace_columns",
    "trace_dataframe",
    "MANIFEST",
    "PROJECT_OUTPUTS",
    "OutputSet",
    "add_to_manifest",
    "check_out_dir",
    "check_out_file",
    "read_manifest",
    "require_complete",
    "run_summary",
    "TRACE_COLUMNS",
    "EVENT_COLUMNS",
    "atomic_write",
    "new_file_mode",
    "read_trace_csv",
    "write_events_csv",
    "write_json",
    "write_run_outputs",
    "write_summary_json",
    "write_trace",
    "BAG_DIR_NAME",
    "NAMES_FILE",
]

#: Names imported on first use: ``{name: submodule}``.
_LAZY = {
    **dict.fromkeys(("EVENT_FRAME_COLUMNS", "FRAME_COLUMNS", "events_dataframe", "trace_dataframe"), "_frames"),
    **dict.fromkeys(("read_run", "read_trace_columns"), "_readers"),
    **dict.fromkeys(("BAG_DIR_NAME", "NAMES_FILE", "BagReport", "ros_name", "ros_names", "write_rosbag"), "_rosbag"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f"hybridnav.io.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hybridnav.io' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(globals()))
