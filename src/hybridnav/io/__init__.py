"""Output files (CONTRACT §4), written atomically: each appears complete or not at all."""

from hybridnav.io._writers import (
    TRACE_COLUMNS,
    EVENT_COLUMNS,
    atomic_write,
    read_trace_csv,
    write_events_csv,
    write_json,
    write_run_outputs,
    write_summary_json,
    write_trace,
)

__all__ = [
    "TRACE_COLUMNS",
    "EVENT_COLUMNS",
    "atomic_write",
    "read_trace_csv",
    "write_events_csv",
    "write_json",
    "write_run_outputs",
    "write_summary_json",
    "write_trace",
]
