"""Where a sweep's tasks run: this process, local processes, or a Dask cluster.

Every executor has the same face: ``with executor: for task, result, error in executor.run(fn, tasks)``
yields each task as it finishes (in any order), with fn(task) or the exception that prevented it (a
worker process that died). ``cancel()`` drops what has not started. A task carries plain data only
and every worker imports freewrist itself (local processes are spawned, never forked; Dask workers
are separate processes, here or on other machines), so a result depends on the task alone.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context


class InProcessExecutor:
    """The tasks one after the other in this process (tests, debugging)."""

    name = "in-process"
    workers = 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(self, fn, tasks):
        for task in tasks:
            yield task, fn(task), None

    def cancel(self):
        pass

    def describe(self) -> str:
        return "in this process"


def _ignore_sigint():
    # Ctrl-C reaches the whole process group: the parent stops the sweep; the workers must not die mid-write.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _children_ignore_sigint():
    """Start worker processes with SIGINT ignored: an ignored signal stays ignored across exec, and a
    Python (and asyncio) that starts with SIGINT ignored leaves it so. Ctrl-C, which reaches the whole
    process group, then stops the parent only, which stops the sweep cleanly."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: signals are the main thread's
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _InterruptFlag:
    """True once SIGINT arrived (a plain attribute: a signal handler must not take a lock the
    interrupted code may hold, as threading.Event's would)."""

    def __init__(self):
        self.set = False

    def __bool__(self):
        return self.set


@contextlib.contextmanager
def _sigint_sets_flag():
    """SIGINT sets the yielded flag instead of raising where it lands (main thread only; elsewhere the
    flag never sets and signals stay as they are)."""
    flag = _InterruptFlag()

    def handler(signum, frame):
        flag.set = True

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        yield flag
        return
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


_DASK_POLL_S = 0.02  # how often the Dask loop looks for results and for Ctrl-C
DASK_WORKER_SWITCH_INTERVAL_S = 0.05  # sys.setswitchinterval of a LocalCluster's workers (CPython: 0.005)


class LocalProcessExecutor:
    """A pool of spawned worker processes on this machine (the default: one per core)."""

    name = "processes"

    def __init__(self, workers: int | None = None):
        workers = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"--workers: must be an integer >= 1 (got {workers!r})")
        self.workers = workers
        self._pool = None
        self._futures = {}

    def __enter__(self):
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=get_context("spawn"),
                                         initializer=_ignore_sigint)
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is not None:
            self.cancel()
        self._pool.shutdown(wait=exc_type is None, cancel_futures=True)
        return False

    def run(self, fn, tasks):
        with _children_ignore_sigint():  # the pool spawns its workers on the first submissions
            self._futures = {self._pool.submit(fn, task): task for task in tasks}
        pending = set(self._futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                task = self._futures.pop(future)
                if future.cancelled():
                    continue
                error = future.exception()
                yield task, (None if error else future.result()), error

    def cancel(self):
        # What has not started is cancelled by the pool's own thread (shutdown(cancel_futures=True)):
        # cancelling the futures from here races that thread's handling of the workers terminated
        # below, which then prints an InvalidStateError traceback (CPython gh-107219, fixed in 3.12).
        processes = list((getattr(self._pool, "_processes", None) or {}).values())  # shutdown drops them
        self._pool.shutdown(wait=False, cancel_futures=True)
        # The running tasks are abandoned (not finished: they will run again on resume).
        for process in processes:
            if process.is_alive():
                process.terminate()

    def describe(self) -> str:
        return f"{self.workers} local worker processes"


class DaskExecutor:
    """A Dask distributed cluster: ``scheduler='tcp://HOST:PORT'`` (its workers must have this freewrist
    installed), or ``local_workers=N`` to start a LocalCluster of N single-threaded worker processes on
    the loopback for the sweep's duration."""

    name = "dask"

    def __init__(self, scheduler: str | None = None, local_workers: int | None = None):
        if (scheduler is None) == (local_workers is None):
            raise ValueError("DaskExecutor: give either scheduler (tcp://HOST:PORT) or local_workers")
        if local_workers is not None and (isinstance(local_workers, bool) or not isinstance(local_workers, int)
                                          or local_workers < 1):
            raise ValueError(f"--dask-local: must be an integer >= 1 (got {local_workers!r})")
        if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
            raise ValueError(f"--scheduler: must be an address such as tcp://HOST:PORT (got {scheduler!r})")
        self.scheduler, self.local_workers = scheduler, local_workers
        self.cluster = self.client = None
        self._futures = {}
        self.workers = local_workers or 0

    def __enter__(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # the optional extra
            raise ValueError("the Dask executors need dask[distributed]: pip install 'freewrist[sweep]'") from None
        if self.local_workers is not None:
            import dask

            # No dashboard, so nothing reads the workers' statistical profiler: off (it samples the task's
            # thread every 10 ms; with it the tasks ran ~10 % slower here, bench/bench_sweep.py). Nor Dask's
            # MALLOC_TRIM_THRESHOLD_: a fixed trim threshold also fixes glibc's mmap threshold, so every
            # trajectory array of a move is a fresh mmap, page-faulted in; the tasks ran ~40 % slower.
            environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
            environ.pop("MALLOC_TRIM_THRESHOLD_", None)
            # And the event loop's periodic callbacks slowed: each one takes the GIL from the task's thread, and
            # on a loaded machine getting it back can take a scheduler time slice (the tick every 20 ms above all).
            settings = {"distributed.worker.profile.enabled": False, "distributed.nanny.pre-spawn-environ": environ,
                        "distributed.admin.tick.interval": "1s", "distributed.worker.memory.monitor-interval": "1s",
                        "distributed.admin.system-monitor.interval": "5s",
                        "distributed.admin.system-monitor.gil.enabled": False}
            with dask.config.set(settings), _children_ignore_sigint():
                # Dask's own logs are silenced: a task's error is the sweep's (a failure row), and the errors
                # Dask logs when Ctrl-C closes the cluster under a busy worker (a heartbeat cut off) are noise.
                self.cluster = LocalCluster(n_workers=self.local_workers, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=None,
                                            silence_logs=logging.CRITICAL)
            self.client = Client(self.cluster)
            # The task runs on a worker thread beside the worker's event loop: a longer switch interval lets
            # it keep the GIL between the loop's callbacks instead of handing it over every 5 ms.
            self.client.run(sys.setswitchinterval, DASK_WORKER_SWITCH_INTERVAL_S)
        else:
            try:
                self.client = Client(self.scheduler, timeout="20s")
            except (OSError, TimeoutError) as e:
                raise ValueError(f"--scheduler {self.scheduler}: cannot connect ({e})") from None
        self._check_workers()
        return self

    def _check_workers(self):
        from .. import __version__

        versions = self.client.run(_freewrist_version)
        self.workers = sum(self.client.nthreads().values())
        if not versions:
            raise ValueError(f"{self.describe()}: the cluster has no worker")
        wrong = {w: v for w, v in versions.items() if v != __version__}
        if wrong:
            raise ValueError(f"Dask workers run another freewrist than this one ({__version__}): {wrong}")

    def __exit__(self, exc_type, *exc):
        if exc_type is not None:
            self.cancel()
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False

    def run(self, fn, tasks):
        from distributed import as_completed

        by_key = {}
        for task in tasks:
            future = self.client.submit(fn, task, key=f"freewrist-sweep-{task.task_id}", pure=False)
            self._futures[future.key] = future
            by_key[future.key] = task
        pending = as_completed(list(self._futures.values()))
        # Ctrl-C only sets a flag while the client waits: a KeyboardInterrupt raised inside the client's
        # event-loop calls (asyncio's self-pipe write) was swallowed there and the sweep ran on. The
        # interrupt is raised here instead, between results, where nothing of the client is under way.
        with _sigint_sets_flag() as interrupted:
            while not pending.is_empty():
                if interrupted:
                    raise KeyboardInterrupt
                ready = pending.next_batch(block=False)
                if not ready:
                    time.sleep(_DASK_POLL_S)
                    continue
                for future in ready:
                    task = by_key.pop(future.key)
                    # Drop our reference as soon as the result is here: the cluster then forgets it (flat memory).
                    self._futures.pop(future.key, None)
                    if future.cancelled():
                        continue
                    if future.status == "error":
                        yield task, None, future.exception()
                    else:
                        yield task, future.result(), None
                    if interrupted:
                        raise KeyboardInterrupt

    def cancel(self):
        if self.client is not None and self._futures:
            self.client.cancel(list(self._futures.values()))
            self._futures = {}

    def describe(self) -> str:
        if self.local_workers is not None:
            return f"a Dask LocalCluster of {self.local_workers} workers"
        return f"the Dask cluster at {self.scheduler}"


def _freewrist_version() -> str:
    import freewrist

    return freewrist.__version__


def make_executor(workers: int | None = None, scheduler: str | None = None, dask_local: int | None = None,
                  in_process: bool = False):
    """The executor of the command-line options (at most one of them)."""
    chosen = [n for n, v in (("--workers", workers), ("--scheduler", scheduler), ("--dask-local", dask_local),
                             ("--in-process", in_process or None)) if v is not None]
    if len(chosen) > 1:
        raise ValueError(f"{' and '.join(chosen)}: choose one executor")
    if in_process:
        return InProcessExecutor()
    if scheduler is not None:
        return DaskExecutor(scheduler=scheduler)
    if dask_local is not None:
        return DaskExecutor(local_workers=dask_local)
    return LocalProcessExecutor(workers)
