"""Engines run batches and hand back their results, in any order; only the caller writes the store.

- :class:`SerialEngine`: in this process, one batch after another (for tests and debugging).
- :class:`LocalEngine`: every core through worker processes (``concurrent.futures``); a worker
  process that dies is replaced and its batch run again. Workers are forked from a server that
  has hybridnav and numba loaded (numba's start-up paid once, not per worker; no thread of
  numba's is started there, so forking stays safe).
- :class:`DaskEngine`: a ``dask.distributed`` cluster (given by its scheduler's address, or
  started on this machine bound to the loopback interface); the scheduler reruns the batch of a
  worker that died elsewhere.

Each engine keeps only a few batches in flight beyond one per worker, so memory stays bounded
and an interruption loses little.
"""

from __future__ import annotations

import collections
import contextlib
import os
import signal
import threading
import time
import uuid
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

from hybridnav.campaign._batch import BatchResult, BatchTask, limit_threads, run_batch
from hybridnav.campaign._spec import Campaign
from hybridnav.errors import DependencyNotInstalled, HybridnavError

if TYPE_CHECKING:  # imported where a pool starts (with multiprocessing: ~40 ms the other engines need not pay)
    from concurrent.futures import Future, ProcessPoolExecutor

__all__ = ["Engine", "SerialEngine", "LocalEngine", "DaskEngine", "make_engine", "ENGINES"]

ENGINES = ("local", "dask", "serial")


class Engine:
    """Runs batches of one campaign; :meth:`run` yields each :class:`BatchResult` once."""

    name = "engine"
    workers = 1

    def run(self, campaign: Campaign, tasks: Iterable[BatchTask]) -> Iterator[BatchResult]:  # pragma: no cover
        raise NotImplementedError

    def close(self) -> None:
        """Release processes and connections."""

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class SerialEngine(Engine):
    """Every batch in the calling process, in order."""

    name = "serial"

    def run(self, campaign: Campaign, tasks: Iterable[BatchTask]) -> Iterator[BatchResult]:
        for task in tasks:
            previous = limit_threads(1)
            try:
                result = run_batch(campaign, task)
            finally:
                limit_threads(previous)
            yield result


# ---------------------------------------------------------------------------- local processes

_WORKER_CAMPAIGN: Campaign | None = None


def _watch_coordinator(coordinator: int, parent: int) -> None:
    """End this worker when the coordinator is gone (``kill -9``): no orphans keep computing."""
    while True:
        time.sleep(0.5)
        try:
            os.kill(coordinator, 0)
        except OSError:
            os._exit(1)
        if os.getppid() != parent:
            os._exit(1)


def _end_on_sigterm(signum: int, frame: Any) -> None:
    """Stopped by the coordinator: release this process's semaphores (else the resource tracker
    warns about "leaked semaphore objects" at exit), then end at once."""
    from multiprocessing import util

    util._run_finalizers(0)  # noqa: SLF001 - what a normal exit runs
    os._exit(1)


def _init_worker(campaign: Campaign, coordinator: int) -> None:
    global _WORKER_CAMPAIGN
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the coordinator's to handle
    signal.signal(signal.SIGTERM, _end_on_sigterm)
    limit_threads()
    _WORKER_CAMPAIGN = campaign
    threading.Thread(target=_watch_coordinator, args=(coordinator, os.getppid()), daemon=True).start()


def _run_in_worker(task: BatchTask) -> BatchResult:
    if _WORKER_CAMPAIGN is None:  # pragma: no cover - the initializer always runs first
        raise RuntimeError("worker process was not initialised with a campaign")
    return run_batch(_WORKER_CAMPAIGN, task)


class LocalEngine(Engine):
    """Batches as tasks of a pool of worker processes on this machine.

    Parameters
    ----------
    workers : int, optional
        Worker processes (default: the number of cores).
    max_restarts : int
        How often a pool whose worker died is replaced before giving up.
    """

    name = "local"

    def __init__(self, workers: int | None = None, *, max_restarts: int = 3):
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers or os.cpu_count() or 1
        self.max_restarts = max_restarts
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self, campaign: Campaign) -> ProcessPoolExecutor:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["hybridnav.campaign._batch", "hybridnav.sim", "hybridnav.sim._fast",
                                    "hybridnav.scenario", "hybridnav.controllers",
                                    "hybridnav.campaign._worker_start"])  # numba loaded once, for every worker
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_init_worker,
                                   initargs=(campaign, os.getpid()))

    def run(self, campaign: Campaign, tasks: Iterable[BatchTask]) -> Iterator[BatchResult]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        pending: collections.deque[BatchTask] = collections.deque(tasks)
        if not pending:
            return
        window = 2 * self.workers
        inflight: dict[Future[BatchResult], BatchTask] = {}
        restarts = 0
        results_since_start = 0
        self._pool = self._new_pool(campaign)
        try:
            while pending or inflight:
                while pending and len(inflight) < window:
                    task = pending.popleft()
                    inflight[self._pool.submit(_run_in_worker, task)] = task
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                broken = False
                for future in done:
                    task = inflight.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        pending.appendleft(task)
                        broken = True
                        continue
                    results_since_start += 1
                    yield result
                if broken:
                    if not results_since_start:
                        raise HybridnavError(
                            "the worker processes could not start or died before finishing a batch; a script "
                            "that runs a campaign with the local engine needs the `if __name__ == \"__main__\":` "
                            "guard (as every multiprocessing program); or use engine 'serial'")
                    restarts += 1
                    results_since_start = 0
                    if restarts > self.max_restarts:
                        raise HybridnavError(f"worker processes died {restarts} times (out of memory?); "
                                             "the store keeps every finished run: run the command again to resume")
                    for task in inflight.values():
                        pending.appendleft(task)
                    inflight.clear()
                    self._shutdown(graceful=False)
                    self._pool = self._new_pool(campaign)
            self._shutdown(graceful=True)
        finally:
            self._shutdown(graceful=False)

    def _shutdown(self, *, graceful: bool) -> None:
        """Stop the pool: let idle workers exit, or (interrupted, failed) stop running batches now."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if graceful:
            pool.shutdown(wait=True)
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5)
            if process.is_alive():
                process.kill()
                process.join()
        pool.shutdown(wait=True)  # the manager thread sees the dead workers and ends

    def close(self) -> None:
        self._shutdown(graceful=False)


# ---------------------------------------------------------------------------- dask


def _run_on_dask_worker(campaign: Campaign, task: BatchTask) -> BatchResult:
    limit_threads()
    return run_batch(campaign, task)


@contextlib.contextmanager
def _quiet_children() -> Iterator[None]:
    """Processes started inside ignore SIGINT (Ctrl-C reaches the whole process group: stopping
    the workers is the coordinator's job, as with the local engine) and log only errors (no
    warnings about the batches cancelled by an interruption)."""
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    level = os.environ.get(_DASK_LOG_LEVEL)
    os.environ[_DASK_LOG_LEVEL] = "error"
    try:
        yield
    finally:
        if level is None:
            os.environ.pop(_DASK_LOG_LEVEL, None)
        else:
            os.environ[_DASK_LOG_LEVEL] = level
        if main_thread:
            signal.signal(signal.SIGINT, previous)


_DASK_LOG_LEVEL = "DASK_LOGGING__DISTRIBUTED"


class DaskEngine(Engine):
    """Batches as tasks of a ``dask.distributed`` cluster.

    Parameters
    ----------
    scheduler : str or distributed.Client, optional
        The scheduler's address (``tcp://host:8786``) or a connected client. The workers need
        hybridnav installed (same version). Without one, a cluster of ``workers`` processes is
        started on this machine, its scheduler listening on the loopback interface only (no
        dashboard): tasks are pickled, so a scheduler must never be reachable by others.
    workers : int, optional
        Worker processes of that local cluster (default: every core).
    timeout : float
        Seconds to wait for the scheduler.
    """

    name = "dask"

    def __init__(self, scheduler: Any = None, *, workers: int | None = None, timeout: float = 30.0):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise DependencyNotInstalled("distributed", "dask", "the dask engine") from None
        self.cluster = None
        if isinstance(scheduler, Client):
            self.client, self._own = scheduler, False
        elif scheduler is None:
            with _quiet_children():
                self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                            processes=True, host="127.0.0.1", dashboard_address=None)
            self.client, self._own = Client(self.cluster, timeout=timeout), True
        else:
            try:
                self.client, self._own = Client(scheduler, timeout=timeout), True
            except (OSError, TimeoutError) as exc:
                raise HybridnavError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None

    @property
    def workers(self) -> int:  # type: ignore[override]
        return max(1, sum(self.client.nthreads().values()))

    def run(self, campaign: Campaign, tasks: Iterable[BatchTask]) -> Iterator[BatchResult]:
        from distributed import as_completed

        pending: collections.deque[BatchTask] = collections.deque(tasks)
        if not pending:
            return
        session = uuid.uuid4().hex[:8]

        def submit(task: BatchTask) -> Any:
            return self.client.submit(_run_on_dask_worker, campaign, task, pure=False,
                                      key=f"hybridnav-batch-{campaign.sha256[:10]}-{session}-{task.key}")

        first = [submit(pending.popleft()) for _ in range(min(len(pending), 2 * self.workers + 2))]
        stream = as_completed(first)
        try:
            for future in stream:
                result = future.result()
                future.release()
                if pending:
                    stream.add(submit(pending.popleft()))
                yield result
        finally:
            for future in list(stream.futures):
                future.cancel()

    def close(self) -> None:
        if self._own:
            self.client.close()
        if self.cluster is not None:
            import logging

            nanny_log = logging.getLogger("distributed")  # the nannies live in this process
            level = nanny_log.level
            nanny_log.setLevel(logging.ERROR)  # not "worker still alive, killing" for each busy one
            try:
                self.cluster.close()
            finally:
                nanny_log.setLevel(level)
                self.cluster = None


def make_engine(name: str, *, workers: int | None = None, scheduler: Any = None) -> Engine:
    """The engine called ``name`` (``local``, ``dask`` on ``scheduler`` or on a loopback cluster of
    ``workers`` processes, or ``serial``)."""
    if name == "local":
        return LocalEngine(workers)
    if name == "serial":
        return SerialEngine()
    if name == "dask":
        return DaskEngine(scheduler, workers=workers)
    raise ValueError(f"unknown engine {name!r}; one of {', '.join(ENGINES)}")
