"""The campaign store: one SQLite file (WAL mode), written only by the coordinating process.

Tables
------
``meta(key, value)``
    ``format``, ``campaign_sha256``, ``campaign`` (the scenario and sweep as JSON), ``name``,
    ``total_runs``, ``keys`` (the varied parameters), ``robots``, ``robot`` (the first robot's name),
    ``hybridnav_version``, ``created``.
``runs``
    One row per finished run: ``run_id`` (primary key), ``variant``, ``sample``,
    ``scenario_sha256``, ``params`` (JSON of the varied values), ``status`` (``done`` | ``failed``),
    ``failure`` (JSON or NULL), then one column per summary.json metric (see
    :data:`~hybridnav.campaign._batch.METRIC_COLUMNS`).
``robot_runs``
    The same metric columns per robot: primary key ``(run_id, robot)``. With a single robot this is
    a view of ``runs`` (the run's columns are the robot's), so nothing is stored twice.

Every value is passed to SQLite as a bound parameter; no name or other user string is ever part
of an SQL statement. A batch's rows are inserted in one transaction, so a killed campaign loses only the batches that
were still running, and a run is in the store only when complete. Resuming skips the stored ids.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from typing import Any

from hybridnav.campaign._batch import METRIC_COLUMNS, BatchResult
from hybridnav.campaign._spec import Campaign
from hybridnav.errors import ScenarioError

__all__ = ["Store", "open_store", "read_store", "STORE_FORMAT"]

STORE_FORMAT = "hybridnav-sweep-1"

_RUN_HEAD = (("run_id", "INTEGER PRIMARY KEY"), ("variant", "INTEGER NOT NULL"), ("sample", "INTEGER NOT NULL"),
             ("scenario_sha256", "TEXT NOT NULL"), ("params", "TEXT NOT NULL"),
             ("status", "TEXT NOT NULL CHECK (status IN ('done', 'failed'))"), ("failure", "TEXT"))
RUN_COLUMNS = tuple(name for name, _ in _RUN_HEAD) + tuple(name for name, _ in METRIC_COLUMNS)
ROBOT_COLUMNS = ("run_id", "robot") + tuple(name for name, _ in METRIC_COLUMNS)


def _connect(path: Path, *, readonly: bool = False) -> sqlite3.Connection:
    if readonly:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, isolation_level=None, timeout=30.0)
    else:
        conn = sqlite3.connect(str(path), isolation_level=None, timeout=30.0)
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
    return conn


def _meta(conn: sqlite3.Connection) -> dict[str, str]:
    return dict(conn.execute("SELECT key, value FROM meta").fetchall())


class Store:
    """An open campaign store (the writer's side).

    Use :func:`open_store`; write finished batches with :meth:`write`.
    """

    def __init__(self, path: Path, conn: sqlite3.Connection, meta: dict[str, str]):
        self.path = path
        self.conn = conn
        self.meta = meta
        self._done: set[int] = {r for (r,) in conn.execute("SELECT run_id FROM runs")}
        marks = ", ".join("?" * len(RUN_COLUMNS))
        self._insert_run = f"INSERT INTO runs ({', '.join(RUN_COLUMNS)}) VALUES ({marks})"
        marks = ", ".join("?" * len(ROBOT_COLUMNS))
        self._insert_robot = f"INSERT INTO robot_runs ({', '.join(ROBOT_COLUMNS)}) VALUES ({marks})"
        self._robot_table = len(json.loads(meta["robots"])) > 1
        self.write_seconds = 0.0
        self.write_cpu_seconds = 0.0

    @property
    def done_ids(self) -> frozenset[int]:
        """Run ids already stored (done or failed)."""
        return frozenset(self._done)

    @property
    def total_runs(self) -> int:
        return int(self.meta["total_runs"])

    def write(self, result: BatchResult) -> int:
        """Insert a finished batch's rows in one transaction; return how many runs were new."""
        start, cpu = time.perf_counter(), time.thread_time()
        new_ids = {row[0] for row in result.runs} - self._done
        runs = [row for row in result.runs if row[0] in new_ids]
        robots = [row for row in result.robot_runs if row[0] in new_ids]
        if runs:
            self.conn.execute("BEGIN IMMEDIATE")
            try:
                self.conn.executemany(self._insert_run, runs)
                if self._robot_table:
                    self.conn.executemany(self._insert_robot, robots)
                self.conn.execute("COMMIT")
            except BaseException:
                self.conn.execute("ROLLBACK")
                raise
            self._done |= new_ids
        self.write_seconds += time.perf_counter() - start
        self.write_cpu_seconds += time.thread_time() - cpu
        return len(runs)

    def counts(self) -> dict[str, int]:
        rows = dict(self.conn.execute("SELECT status, COUNT(*) FROM runs GROUP BY status").fetchall())
        return {"done": int(rows.get("done", 0)), "failed": int(rows.get("failed", 0))}

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _create(conn: sqlite3.Connection, campaign: Campaign, robots: tuple[str, ...]) -> None:
    from hybridnav import __version__

    metric_sql = ", ".join(f"{name} {kind}" for name, kind in METRIC_COLUMNS)
    head_sql = ", ".join(f"{name} {kind}" for name, kind in _RUN_HEAD)
    conn.execute("BEGIN IMMEDIATE")
    try:
        conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        conn.execute(f"CREATE TABLE runs ({head_sql}, {metric_sql})")
        if len(robots) == 1:
            metrics = ", ".join(name for name, _ in METRIC_COLUMNS)
            # the robot's name comes from meta (no user string is ever spliced into SQL)
            conn.execute(f"CREATE VIEW robot_runs AS SELECT run_id, (SELECT value FROM meta WHERE key = 'robot') "
                         f"AS robot, {metrics} FROM runs WHERE status = 'done' OR t_end IS NOT NULL")
        else:
            conn.execute(f"CREATE TABLE robot_runs (run_id INTEGER NOT NULL, robot TEXT NOT NULL, {metric_sql}, "
                         "PRIMARY KEY (run_id, robot))")
        meta = {
            "format": STORE_FORMAT,
            "campaign_sha256": campaign.sha256,
            "campaign": json.dumps({"scenario": campaign.scenario,
                                    "sweep": campaign.sweep.model_dump(mode="json")}, sort_keys=True, default=str),
            "name": campaign.name,
            "source": campaign.source or "",
            "total_runs": str(campaign.total_runs),
            "runs_per_variant": str(campaign.runs_per_variant),
            "keys": json.dumps(list(campaign.keys)),
            "grid_keys": json.dumps([campaign.keys[i] for i in campaign.world_grid + campaign.start_grid]),
            "robots": json.dumps(list(robots)),
            "robot": robots[0],
            "hybridnav_version": __version__,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        conn.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", sorted(meta.items()))
        conn.execute("COMMIT")
    except BaseException:
        conn.execute("ROLLBACK")
        raise


def _check_format(conn: sqlite3.Connection, path: Path) -> dict[str, str]:
    try:
        meta = _meta(conn)
    except sqlite3.DatabaseError as exc:
        raise ScenarioError(f"is not a hybridnav sweep store ({exc})", file=str(path)) from None
    if meta.get("format") != STORE_FORMAT:
        raise ScenarioError(f"is not a hybridnav sweep store (format {meta.get('format')!r}, expected "
                            f"{STORE_FORMAT!r})", file=str(path))
    return meta


def open_store(path: str | Path, campaign: Campaign) -> Store:
    """Create the store for ``campaign`` or open it to resume.

    Raises
    ------
    ScenarioError
        ``path`` is not a sweep store, or holds a different campaign (another scenario or sweep).
    """
    path = Path(path)
    if path.is_dir():
        raise ScenarioError("is a directory; --out names the store file (e.g. results/sweep.sqlite)", file=str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        conn = _connect(path)
        tables = {name for (name,) in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.DatabaseError as exc:
        raise ScenarioError(f"is not a hybridnav sweep store ({exc})", file=str(path)) from None
    if not tables:
        _create(conn, campaign, campaign.robot_names)
    meta = _check_format(conn, path)
    if meta["campaign_sha256"] != campaign.sha256:
        conn.close()
        raise ScenarioError(
            f"holds another campaign ({meta.get('name')!r} from {meta.get('source') or 'a dict'}, "
            f"sha256 {meta['campaign_sha256'][:12]}; this sweep is {campaign.sha256[:12]}): "
            "a store is resumed only by the same scenario and sweep; choose another --out", file=str(path))
    return Store(path, conn, meta)


def read_store(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Meta data and every run row (as dicts, ``params`` decoded) of a store, for reports.

    Raises
    ------
    ScenarioError
        The file does not exist or is not a sweep store.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError("no such store file", file=str(path))
    try:
        conn = _connect(path, readonly=True)
        meta = _check_format(conn, path)
        cur = conn.execute(f"SELECT {', '.join(RUN_COLUMNS)} FROM runs ORDER BY run_id")
        rows = [dict(zip(RUN_COLUMNS, row)) for row in cur]
    except sqlite3.DatabaseError as exc:
        raise ScenarioError(f"is not a hybridnav sweep store ({exc})", file=str(path)) from None
    conn.close()
    for row in rows:
        row["params"] = json.loads(row["params"])
    decoded: dict[str, Any] = dict(meta)
    for key in ("keys", "grid_keys", "robots"):
        decoded[key] = json.loads(meta.get(key, "[]"))
    decoded["total_runs"] = int(meta["total_runs"])
    return decoded, rows
