"""The coordinator: plans the batches still missing from the store, runs them on an engine and
writes each finished batch in one transaction."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hybridnav.campaign._batch import BatchResult, default_batch_size, plan_batches
from hybridnav.campaign._engines import Engine, make_engine
from hybridnav.campaign._spec import Campaign
from hybridnav.campaign._store import open_store

__all__ = ["CampaignResult", "run_campaign"]


@dataclass(frozen=True)
class CampaignResult:
    """What one call of :func:`run_campaign` did.

    Attributes
    ----------
    total_runs : int
        Runs of the campaign.
    skipped : int
        Runs already in the store when it started (resumed).
    new_runs : int
        Runs simulated and stored by this call.
    failed : int
        Runs stored as failed (whole store).
    done : int
        Runs stored as done (whole store).
    seconds : float
        Wall time of the call.
    write_seconds : float
        Wall time the coordinator spent writing the store.
    write_cpu_seconds : float
        CPU time of those writes (what the store takes from the workers on a busy machine).
    robot_steps : int
        Robot-steps simulated by this call.
    batches : int
    batch_size : int
    engine : str
    workers : int
    """

    total_runs: int
    skipped: int
    new_runs: int
    failed: int
    done: int
    seconds: float
    write_seconds: float
    write_cpu_seconds: float
    robot_steps: int
    batches: int
    batch_size: int
    engine: str
    workers: int

    @property
    def complete(self) -> bool:
        return self.done + self.failed == self.total_runs

    @property
    def runs_per_second(self) -> float:
        return self.new_runs / self.seconds if self.seconds > 0 else 0.0


class _Progress:
    """A tqdm bar (runs done, rate, ETA) on a terminal, a callback, or nothing."""

    def __init__(self, progress: bool | Callable[[int, int], None] | None, total: int, initial: int):
        self.callback = progress if callable(progress) else None
        self.bar = None
        self.done = initial
        self.total = total
        if progress is True or (progress is None and sys.stderr.isatty()):
            try:
                from tqdm import tqdm
            except ImportError:
                return
            self.bar = tqdm(total=total, initial=initial, unit="run", desc="sweep", file=sys.stderr,
                            dynamic_ncols=True, smoothing=0.1)

    def update(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        if self.callback is not None:
            self.callback(self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_campaign(
    campaign: Campaign,
    store: str | Path,
    *,
    engine: str | Engine = "local",
    workers: int | None = None,
    scheduler: Any = None,
    batch_size: int | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
    on_batch: Callable[[BatchResult], None] | None = None,
) -> CampaignResult:
    """Run every run of ``campaign`` that ``store`` does not hold yet.

    Parameters
    ----------
    campaign : Campaign
        From :func:`load_sweep` or :func:`sweep_from_dict`.
    store : path
        The SQLite store; created if missing, resumed if it holds this campaign.
    engine : {"local", "dask", "serial"} or Engine
    workers : int, optional
        Worker processes of the local engine (default: every core).
    scheduler : str or distributed.Client, optional
        For the dask engine.
    batch_size : int, optional
        Runs per batch (default: ``sweep.batch_size`` or a size chosen for the engine). Results
        never depend on it.
    progress : bool or callable, optional
        ``True`` for a tqdm bar, a callable ``(done, total)``, or ``None`` for a bar on a terminal.
    on_batch : callable, optional
        Called with each batch result after it was stored.

    Returns
    -------
    CampaignResult

    Raises
    ------
    ScenarioError
        The store holds another campaign or is not a store.
    KeyboardInterrupt
        Passed on after the store was left consistent (finished batches kept).
    """
    start = time.perf_counter()
    db = open_store(store, campaign)
    owned = not isinstance(engine, Engine)
    runner: Engine | None = None
    bar: _Progress | None = None
    new_runs = robot_steps = 0
    try:
        skip = db.done_ids
        runner = make_engine(engine, workers=workers, scheduler=scheduler) if owned else engine  # type: ignore[arg-type]
        size = batch_size or campaign.sweep.batch_size or default_batch_size(campaign, runner.workers)
        tasks = plan_batches(campaign, size, skip)
        bar = _Progress(progress, campaign.total_runs, len(skip))
        for result in runner.run(campaign, tasks):
            n = db.write(result)
            new_runs += n
            robot_steps += result.robot_steps
            bar.update(n)
            if on_batch is not None:
                on_batch(result)
        counts = db.counts()
        return CampaignResult(
            total_runs=campaign.total_runs, skipped=len(skip), new_runs=new_runs, failed=counts["failed"],
            done=counts["done"], seconds=time.perf_counter() - start, write_seconds=db.write_seconds,
            write_cpu_seconds=db.write_cpu_seconds,
            robot_steps=robot_steps, batches=len(tasks), batch_size=size, engine=runner.name, workers=runner.workers,
        )
    finally:
        if bar is not None:
            bar.close()
        if owned and runner is not None:
            runner.close()
        db.close()
