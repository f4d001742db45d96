"""Engines that answer chunks of JSON lines: a local process pool, or Ray tasks on a local or remote cluster.

Both run app.datasets.encoded_chunk, the same function, on the same chunks (answered, joined and, for a gzip
output, compressed in the worker), and hand the results back in input order with a bounded number of chunks in
flight, so they write the same bytes. The run logic (ordering, resume, error lines) is in app.datasets; an engine
only maps chunks.
"""

from __future__ import annotations

import gc
import os
import signal
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from concurrent.futures import TimeoutError as FutureTimeout

from .allocator import settle_allocator
from .collector import settle_collector
from .datasets import STOP_POLL, DatasetError, EncodedChunk, encoded_chunk, raise_if_stopped
from .worker_start import worker_context

#: Chunks in flight per worker: enough to keep every worker busy while the head of the queue is written.
IN_FLIGHT_PER_WORKER = 2
#: How often a chunk is retried on a fresh pool after a worker died under it.
POOL_RESTARTS = 2
#: How long a retired pool's manager thread is waited for (a broken pool's ends within milliseconds of the break).
MANAGER_JOIN_SECONDS = 5.0


def _start_worker() -> None:
    """Workers leave Ctrl-C to the parent, which writes what is done and stops, and end at once on SIGTERM (they are
    forks of the run, whose own SIGTERM handler only asks it to stop: app.worker_start); the solver they were forked
    with is out of the collector's sight (app.collector), and their chunks' stacks come from the heap
    (app.allocator)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    settle_collector()
    settle_allocator()


def encoded_chunk_in_worker(operation: str, start: int, lines: list[bytes], timings: bool = False, shape=None,
                            gzip_level: int | str | None = None) -> EncodedChunk:
    """encoded_chunk in an engine's worker process (a Ray task: its first chunk settles the collector and the
    allocator)."""
    settle_collector()
    settle_allocator()
    return encoded_chunk(operation, start, lines, timings, shape, gzip_level)


class LocalEngine:
    """A process pool of ``workers`` processes (default: one per core)."""

    name = "local"
    #: the workers read their lines from a plain input file and leave their answers in files (app.datasets)
    shares_files = True

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None

    @property
    def compresses_in_workers(self) -> bool:
        """Workers compress a gzip output's chunks when they take every core; else the writer uses the one left."""
        return self.workers >= (os.cpu_count() or 1)

    def _new_pool(self, operation: str) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=worker_context(operation),
                                   initializer=_start_worker)

    def map_ordered(self, operation: str, chunks, timings: bool = False, shape=None,
                    gzip_level: int | str | None = None, spill_dir: str | None = None) -> Iterator[EncodedChunk]:
        self._pool = self._new_pool(operation)
        self._timings, self._shape, self._gzip_level, self._spill_dir = timings, shape, gzip_level, spill_dir
        pending: deque = deque()
        limit = IN_FLIGHT_PER_WORKER * self.workers
        for start, lines in chunks:
            pending.append((start, lines, self._submit(operation, start, lines)))
            while len(pending) >= limit:
                yield self._result(operation, pending)
        while pending:
            yield self._result(operation, pending)

    def _submit(self, operation: str, start: int, lines: list[bytes]) -> Future:
        """The chunk's future; a pool found broken while chunks are handed out (a worker killed since the last
        result was taken) gives a future failed as a broken pool's are, so the chunk is answered by the fresh pool
        that _result starts, like the chunks the break caught in flight."""
        try:
            return self._pool.submit(encoded_chunk, operation, start, lines, self._timings, self._shape,
                                     self._gzip_level, self._spill_dir)
        except BrokenProcessPool as exc:
            failed: Future = Future()
            failed.set_exception(exc)
            return failed

    def _result(self, operation: str, pending: deque) -> EncodedChunk:
        start, lines, future = pending.popleft()
        for attempt in range(POOL_RESTARTS + 1):
            try:
                return _wait(future)
            except BrokenProcessPool:
                if attempt == POOL_RESTARTS:
                    raise DatasetError(f"worker processes died {POOL_RESTARTS + 1} times on the chunk starting at "
                                       f"line {start}; the lines before it are written (run again with --resume)")
                # a worker was killed: a fresh pool answers this chunk and everything still pending, forked once
                # the broken pool's manager thread has ended (it does as soon as it finds the pool broken): a fork
                # copies only the thread that calls it (app.worker_start)
                _retire(self._pool)
                self._pool = self._new_pool(operation)
                future = self._submit(operation, start, lines)
                for i, (s, ls, _) in enumerate(pending):
                    pending[i] = (s, ls, self._submit(operation, s, ls))
        raise AssertionError("unreachable")

    def close(self) -> None:
        """Stop the pool and the workers it forked (even mid-chunk: a stopped run keeps only the chunks written), so
        no process of the run outlives it or holds the caller's pipes."""
        if self._pool is not None:
            pool, self._pool = self._pool, None
            _retire(pool)
            # a forkserver's pool (app.worker_start) holds semaphores that the resource tracker has registered: they
            # are unlinked (and unregistered) when the queues are collected, which must happen while the tracker
            # still runs; a tracker stopped first unlinks them itself as leaked, and the queues' own unlink at exit
            # then fails with a traceback on stderr
            del pool
            gc.collect()
        _stop_helpers()


def _retire(pool: ProcessPoolExecutor) -> None:
    """Shut ``pool`` down without waiting for its work: kill the workers still alive (mid-chunk or not), join them,
    and join the pool's manager thread (which shutdown forgets), so that no thread of it is left when the next pool
    forks (app.worker_start) and its queues can be collected."""
    workers = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in workers:
        if process.is_alive():
            process.kill()
    for process in workers:
        process.join(timeout=5)
    if manager is not None:
        manager.join(timeout=MANAGER_JOIN_SECONDS)


def _wait(future):
    """The future's result, looking at the stop request every STOP_POLL seconds."""
    while True:
        raise_if_stopped()
        try:
            return future.result(timeout=STOP_POLL)
        except FutureTimeout:
            continue


def _stop_helpers() -> None:
    """End the forkserver and the resource tracker this process started for a pool that could not fork from it
    (app.worker_start: they would stay for minutes otherwise), and remove the folder of the forkserver's socket,
    which multiprocessing removes only at an exit that an interrupted run skips (app.cli leaves with os._exit).
    Nothing to do after a pool of forks, which starts neither."""
    from multiprocessing import forkserver, resource_tracker, util

    for helper in (forkserver._forkserver, resource_tracker._resource_tracker):
        stop = getattr(helper, "_stop", None)
        if stop is not None:
            try:
                stop()
            except (OSError, ChildProcessError):
                pass
    remove = getattr(util, "_remove_temp_dir", None)
    for finalizer in list(getattr(util, "_finalizer_registry", {}).values()):
        if remove is not None and getattr(finalizer, "_callback", None) is remove:
            finalizer()  # runs once: it leaves the registry, and a later pool makes a new folder


class RayEngine:
    """The same chunks as Ray tasks: on a local Ray started for the run (``address`` None, ``workers`` CPUs) or on
    an existing cluster (``address``, e.g. "auto" or "head-node:6379")."""

    name = "ray"

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise DatasetError("the ray engine needs the optional extra: pip install 'graspforce[ray]'") from exc
        self._ray = ray
        self.workers = workers
        self._started = False
        if not ray.is_initialized():
            kwargs = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
            if address is None:
                kwargs.update(num_cpus=workers or os.cpu_count() or 1, object_store_memory=256 * 1024 * 1024)
            else:
                kwargs["address"] = address
            env = {name: "1" for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
            ray.init(runtime_env={"env_vars": env}, **kwargs)
            self._started = True
        self._task = ray.remote(num_cpus=1, max_retries=POOL_RESTARTS)(encoded_chunk_in_worker)

    #: a cluster's workers compress a gzip output's chunks: the writer is one process for all of them
    compresses_in_workers = True
    #: a cluster's workers may not see this machine's files: lines and answers travel as objects
    shares_files = False

    def map_ordered(self, operation: str, chunks, timings: bool = False, shape=None,
                    gzip_level: int | str | None = None, spill_dir: str | None = None) -> Iterator[EncodedChunk]:
        ray = self._ray
        cpus = int(ray.cluster_resources().get("CPU", 1))
        limit = IN_FLIGHT_PER_WORKER * max(cpus, 1)
        pending: deque = deque()
        for start, lines in chunks:
            pending.append(self._task.remote(operation, start, lines, timings, shape, gzip_level))
            while len(pending) >= limit:
                yield self._get(pending.popleft())
        while pending:
            yield self._get(pending.popleft())

    def _get(self, reference):
        """The task's result, looking at the stop request every STOP_POLL seconds."""
        while True:
            raise_if_stopped()
            ready, _ = self._ray.wait([reference], timeout=STOP_POLL)
            if ready:
                return self._ray.get(reference)

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()
            self._started = False
