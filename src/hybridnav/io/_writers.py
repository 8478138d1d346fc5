"""Writers for ``trace.csv``/``trace.parquet``, ``events.csv`` and ``summary.json``."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.errors import DependencyNotInstalled

__all__ = [
    "TRACE_COLUMNS",
    "EVENT_COLUMNS",
    "atomic_write",
    "new_file_mode",
    "write_json",
    "write_trace",
    "write_events_csv",
    "write_summary_json",
    "write_run_outputs",
    "run_summary",
    "read_trace_csv",
    "recorded_rows",
]

TRACE_COLUMNS = ("t", "robot", "x", "y", "theta", "v", "omega", "mode")
EVENT_COLUMNS = ("t", "robot", "from", "to", "reason", "detail")


def _umask() -> int:
    """The process's file-creation mask (read by setting it and restoring it at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def new_file_mode() -> int:
    """The permissions a new output file gets: ``0o666`` less the user's umask."""
    return 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w") -> Iterator[Any]:
    """Open a temporary file beside ``path``; rename it onto ``path`` only on success.

    The file gets the permissions of any newly created file (``0o666`` less the umask), and a
    symlink planted at ``path`` is replaced, never followed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, new_file_mode())
        with os.fdopen(fd, mode, **({"newline": ""} if "b" not in mode else {})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _strict(value: Any) -> Any:
    """Replace non-finite floats by ``None`` (strict JSON), recursively; NumPy scalars to Python."""
    if isinstance(value, dict):
        return {str(k): _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return _strict(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path: str | Path, data: Any) -> None:
    """Strict JSON (no NaN or Infinity), atomically."""
    text = json.dumps(_strict(data), indent=2, allow_nan=False)
    with atomic_write(path) as fh:
        fh.write(text + "\n")


def recorded_rows(trace: Any, run: int, every: int) -> list[int]:
    """Sample indices written for one run: every ``every``-th valid sample, and the last one."""
    n = int(trace.n_recorded[run])
    idx = list(range(0, n, every))
    if idx and idx[-1] != n - 1:
        idx.append(n - 1)
    return idx


def _selected_runs(trace: Any, run: int | None) -> list[int]:
    return list(range(trace.runs)) if run is None else [run]


def _trace_columns(trace: Any, run: int, every: int) -> dict[str, np.ndarray]:
    """The ``TRACE_COLUMNS`` of one run as arrays of S x M rows (sample-major): floats for the
    numbers, object arrays of str for ``robot`` and ``mode``."""
    samples = np.array(recorded_rows(trace, run, every), dtype=np.int64)
    m = len(trace.robot_names)
    pose = trace.pose[run][:, samples].transpose(1, 0, 2).reshape(-1, 3)
    speed = trace.speed[run][:, samples].transpose(1, 0, 2).reshape(-1, 2)
    modes = np.empty((samples.size, m), dtype=object)
    for robot in range(m):
        modes[:, robot] = np.array(trace.mode_names[robot], dtype=object)[trace.mode[run, robot, samples]]
    return {
        "t": np.repeat(np.asarray(trace.t, dtype=np.float64)[samples], m),
        "robot": np.tile(np.array(trace.robot_names, dtype=object), samples.size),
        "x": pose[:, 0], "y": pose[:, 1], "theta": pose[:, 2], "v": speed[:, 0], "omega": speed[:, 1],
        "mode": modes.reshape(-1),
    }


def _runs_trace_columns(trace: Any, runs: list[int], every: int) -> tuple[tuple[str, ...], dict[str, np.ndarray]]:
    """Column names and columns of ``runs`` one after another; a last column ``run`` (int64)
    when there are several."""
    parts = [_trace_columns(trace, run, every) for run in runs]
    if len(parts) == 1:
        return TRACE_COLUMNS, parts[0]
    columns = {name: np.concatenate([part[name] for part in parts]) for name in TRACE_COLUMNS}
    columns["run"] = np.concatenate([np.full(part["t"].size, run, dtype=np.int64) for run, part in zip(runs, parts)])
    return TRACE_COLUMNS + ("run",), columns


def _csv_field(text: str) -> str:
    """``text`` as the csv module writes one field (quoted only when it must be)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([text])
    return buf.getvalue()[:-1]


def _number_texts(column: np.ndarray) -> list[str]:
    """``repr`` of each Python number of ``column (n,)`` (floats in the shortest round-trip form),
    formatted once per distinct value when most values repeat (a robot at rest writes the same
    pose row after row). Floats are told apart by their bits, so ``-0.0`` stays ``-0.0``."""
    values = column.tolist()
    if column.dtype != np.float64 or column.size < 64:
        return list(map(repr, values))
    bits, inverse = np.unique(column.view(np.int64), return_inverse=True)
    if 2 * bits.size > column.size:  # mostly distinct: formatting each costs less than gathering
        return list(map(repr, values))
    texts = np.array(list(map(repr, bits.view(np.float64).tolist())), dtype=object)
    return texts[inverse].tolist()


def _csv_lines(names: tuple[str, ...], columns: dict[str, np.ndarray]) -> str:
    """CSV text of the columns ``names``: numbers as ``repr`` of each Python number (floats in
    the shortest round-trip form; what NumPy's ``astype(str)`` gives, faster), names quoted once
    per distinct name."""
    cells = []
    for name in names:
        column = columns[name]
        if column.dtype == object:
            values = column.tolist()
            quoted = {text: _csv_field(text) for text in set(values)}
            cells.append(list(map(quoted.__getitem__, values)))
        else:
            cells.append(_number_texts(np.ascontiguousarray(column)))
    return "\n".join(map(",".join, zip(*cells))) + "\n" if cells and len(cells[0]) else ""


def write_trace(trace: Any, path: str | Path, *, run: int | None = 0, every: int = 1, fmt: str = "csv") -> Path:
    """Write the ``t,robot,x,y,theta,v,omega,mode`` rows of one run (``run=None``: of every run,
    with a ninth column ``run`` when the trace holds more than one); returns the path written."""
    path = Path(path)
    names, columns = _runs_trace_columns(trace, _selected_runs(trace, run), every)
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:  # pragma: no cover - depends on the environment
            raise DependencyNotInstalled("pyarrow", "parquet", "--format parquet") from None
        table = pa.table({name: pa.array(columns[name].tolist() if columns[name].dtype == object else columns[name])
                          for name in names})
        with atomic_write(path, "wb") as fh:
            pq.write_table(table, fh)
        return path
    with atomic_write(path) as fh:
        fh.write(",".join(names) + "\n")
        fh.write(_csv_lines(names, columns))
    return path


def write_events_csv(trace: Any, path: str | Path, *, run: int | None = 0) -> Path:
    """Write ``t,robot,from,to,reason,detail`` of one run (``run=None``: of every run, with a
    seventh column ``run`` when the trace holds more than one)."""
    runs = _selected_runs(trace, run)
    with_run = len(runs) > 1
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(EVENT_COLUMNS + (("run",) if with_run else ()))
    for r in runs:
        for e in trace.events_of(r):
            row = [repr(float(e.t)), e.robot, e.source, e.target, e.reason, e.detail]
            writer.writerow([*row, r] if with_run else row)
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())
    return Path(path)


def run_summary(trace: Any, *, seed: int | None = None) -> dict[str, Any]:
    """The ``summary.json`` document of a trace.

    The contract's keys (``robots``, ``failure``) describe run 0; with more than one run, ``runs``
    lists ``{"run": i, "robots": ..., "failure": ...}`` for every run (``failure`` only where one
    stopped). ``seed`` (the seed the runs were drawn from) is recorded when given, and
    ``scenario_file`` (the absolute path of the scenario file, an extension) when the scenario was
    loaded from a file, so that viewers and re-simulations find the world.
    """
    doc = trace.summary(0)
    if seed is not None:
        doc["seed"] = int(seed)
    source = getattr(trace.scenario, "source", None)
    if source and Path(source).is_file():
        doc.setdefault("scenario_file", str(Path(source).resolve()))
    if trace.runs > 1:
        doc["runs"] = []
        for r in range(trace.runs):
            entry = {"run": r, "robots": trace.metrics[r]}
            if trace.failure[r] is not None:
                entry["failure"] = trace.failure[r]
            doc["runs"].append(entry)
    return doc


def write_summary_json(trace: Any, path: str | Path, *, seed: int | None = None) -> Path:
    """Write :func:`run_summary` to ``path`` (strict JSON)."""
    write_json(path, run_summary(trace, seed=seed))
    return Path(path)


def write_run_outputs(trace: Any, out_dir: str | Path, *, every: int = 1, fmt: str = "csv",
                      seed: int | None = None) -> list[Path]:
    """``trace.csv|parquet``, ``events.csv``, ``summary.json`` (+ architecture extras such as
    ``supervisor.csv``, of run 0) of every run of ``trace`` in ``out_dir``, landing as one set
    (:class:`hybridnav.io.OutputSet`: an earlier run's outputs there are replaced, ``manifest.json``
    is written last). Returns the paths in ``out_dir``."""
    from hybridnav.io._outdir import OutputSet

    with OutputSet(out_dir, command="run") as outputs:
        stage = outputs.staging
        staged = [
            write_trace(trace, stage / f"trace.{fmt}", run=None, every=every, fmt=fmt),
            write_events_csv(trace, stage / "events.csv", run=None),
        ]
        for writer in trace.extras.get("writers", ()):
            staged.extend(writer(trace, stage, 0))
        staged.append(write_summary_json(trace, stage / "summary.json", seed=seed))
    return [outputs.out_dir / p.name for p in staged]


def read_trace_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a ``trace.csv`` as arrays (``robot`` and ``mode`` as str arrays)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, np.ndarray] = {}
    for col in TRACE_COLUMNS:
        vals = [r[col] for r in rows]
        out[col] = np.array(vals) if col in ("robot", "mode") else np.array(vals, dtype=float)
    return out
