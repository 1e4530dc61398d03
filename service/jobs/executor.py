"""Where job functions run: a local process pool by default, a Dask cluster on request.

Both executors take the same job function `fn(payload, channel) -> result` (module-level, so
it pickles by reference) and return a `concurrent.futures.Future`, so the service awaits
either with `asyncio.wrap_future` and never runs the work on its event loop.

* `LocalExecutor`: `ProcessPoolExecutor` on the `forkserver` start method (forking the
  service itself, with its threads, is unsafe), plus one `multiprocessing.Manager` for the
  channels. A worker that dies breaks the whole pool (every job in it fails with
  `BrokenProcessPool`); the executor then builds a fresh pool, so the service keeps running.
  Workers and the manager end themselves when the service process ends, even by SIGKILL
  (`exit_with`), so a crashed service leaves no orphans computing.
* `DaskExecutor`: a `distributed.Client` to `DASK_SCHEDULER_ADDRESS` (or a given cluster).
  A dead worker is retried by the scheduler up to its `allowed-failures`, then the task fails
  with `KilledWorker`; our own retry comes on top of that.

`worker_died(exc)` tells either kind of worker death apart from an error in the job itself.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import select
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from multiprocessing.managers import SyncManager
from typing import Any, Protocol

from service.errors import GonioError
from service.jobs.channel import (
    DaskChannel,
    JobChannel,
    ManagerChannel,
    dask_variable_names,
    worker_identity,
)

JobFunction = Callable[[Any, JobChannel], Any]


def exit_with(pid: int) -> None:
    """In a pool worker or the manager: end this process when the service `pid` ends.

    The forkserver's children outlive a service killed with SIGKILL (nothing tells them);
    a daemon thread waits on a pidfd of the service (Linux) or polls it, then exits hard.
    """

    def alive() -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def watch() -> None:
        try:
            fd = os.pidfd_open(pid)
        except (AttributeError, OSError):  # not Linux ≥ 5.3: poll once a second
            while alive():
                time.sleep(1.0)
        else:
            select.select([fd], [], [])  # readable once the process has ended
        os._exit(70)

    if not alive():
        os._exit(70)
    threading.Thread(target=watch, name=f"exit-with-{pid}", daemon=True).start()


def service_child(pid: int) -> None:
    """The initializer of the manager: Ctrl+C is the service's to handle (it stops its
    children itself, `LocalExecutor.shutdown`); end with the service (`exit_with`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with(pid)


def pool_worker(pid: int) -> None:
    """The initializer of a pool worker: as `service_child`, and numba's threading layer
    guarded by a thread lock instead of its process lock.

    numba takes a process lock when the start method's name contains "fork", which
    "forkserver" does: a named semaphore that only the process's exit handlers release. A
    worker ended any other way — a stop signal to the service's whole process group
    (systemd, `timeout`), `exit_with` after a crash — left it to the resource tracker, which
    warned "There appear to be N leaked semaphore objects" at every stop of `gonio serve`.
    The lock is for a fork in the middle of numba's start; a forkserver's child is forked
    from a clean server, so a lock of this process's threads is all it needs."""
    service_child(pid)
    from numba.np.ufunc import parallel

    if parallel._backend_init_process_lock is None:  # private, read once by numba's start
        parallel._backend_init_process_lock = threading.RLock()


def run_in_worker(fn: JobFunction, payload: Any, channel: JobChannel) -> Any:
    """The task both executors run: say where we are and when the run starts, run the job,
    say when it ended (the job row's `started_at`/`finished_at` are these, the worker's
    own times, not when the service got to read them)."""
    channel.report(force=True, worker=worker_identity(), started=True, started_at=time.time())
    try:
        return fn(payload, channel)
    finally:
        # A channel that fails now (its manager gone) must not hide the job's own outcome.
        with contextlib.suppress(Exception):
            channel.report(force=True, finished_at=time.time())


class WorkerLost(GonioError, RuntimeError):
    """The job's run is gone without an error of its own: no worker answered for it within
    the lease, or the scheduler dropped it. The message is the reason, as it happened."""


def worker_died(exc: BaseException) -> bool:
    if isinstance(exc, (BrokenProcessPool, WorkerLost)):
        return True
    return type(exc).__name__ == "KilledWorker"  # distributed.scheduler.KilledWorker


def death_reason(exc: BaseException) -> str:
    if isinstance(exc, WorkerLost):
        return str(exc)
    if isinstance(exc, BrokenProcessPool):
        return f"worker process died (the pool reported: {exc})"
    return f"worker process died ({type(exc).__name__}: {exc})"


# How long a stopping service waits for the pool's workers to end by themselves.
# Imports every job function the service runs (`inversion_prepare.WORKERS`).
JOB_MODULES = "service.jobs.inversion_prepare"
SHUTDOWN_GRACE_S = 10.0
# How long to wait for the scheduler to say where the jobs are.
ANSWER_TIMEOUT_S = 5.0
# How long to wait for a job's progress report; none is "no news".
REPORT_TIMEOUT_S = 1.0
# Scheduler task states in which a live worker has the task or will get it.
_ANSWERED_STATES = frozenset({"processing", "queued", "waiting", "memory"})


def _task_states(keys: list[str], dask_scheduler: Any = None) -> dict[str, Any]:
    """Runs on the scheduler: each task's state, and how many workers the scheduler has."""
    out: dict[str, Any] = {"workers": len(dask_scheduler.workers)}
    for key in keys:
        task = dask_scheduler.tasks.get(key)
        out[key] = None if task is None else task.state
    return out


class Executor(Protocol):
    name: str

    def submit(self, job_id: int, attempt: int, fn: JobFunction, payload: Any
               ) -> concurrent.futures.Future[Any]: ...

    def request_cancel(self, job_id: int) -> None: ...

    def report(self, job_id: int) -> dict[str, Any] | None: ...

    def reports(self, job_ids: list[int]) -> dict[int, dict[str, Any] | None]: ...

    def forget(self, job_id: int) -> None: ...

    def answering(self, job_ids: list[int]) -> dict[int, bool]:
        """Per job: does a live worker have it, or is one certain to get it?"""
        ...

    def abandon(self, job_id: int, reason: str) -> None:
        """Give up on a job nobody answered for: its future fails with `WorkerLost`."""
        ...

    def shutdown(self) -> None: ...


class LocalExecutor:
    name = "process-pool"

    def __init__(self, max_workers: int = 1, start_method: str = "forkserver") -> None:
        self.max_workers = max_workers
        self._context = multiprocessing.get_context(start_method)
        if start_method == "forkserver":
            # The job functions' modules (numpy, scipy, pbrdf: about 2 s) imported once in
            # the fork server, not again in every worker it forks: a first job, and the
            # worker replacing a dead one, start at once. Ignored once the server runs.
            self._context.set_forkserver_preload([JOB_MODULES])
        self._lock = threading.Lock()
        # Started on the first job, or at service start by `warm` (make_executor does).
        self._manager: Any = None
        self._cancels: Any = {}
        self._reports: Any = {}
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._closed = False

    def _ensure_started(self) -> concurrent.futures.ProcessPoolExecutor:
        with self._lock:
            if self._manager is None:
                manager = SyncManager(ctx=self._context)
                manager.start(initializer=service_child, initargs=(os.getpid(),))
                self._manager = manager
                self._cancels = self._manager.dict()
                self._reports = self._manager.dict()
            if self._pool is None:
                self._pool = self._new_pool()
            return self._pool

    def _new_pool(self) -> concurrent.futures.ProcessPoolExecutor:
        return concurrent.futures.ProcessPoolExecutor(
            max_workers=self.max_workers, mp_context=self._context,
            initializer=pool_worker, initargs=(os.getpid(),),
        )

    def _replace_broken_pool(self, broken: concurrent.futures.ProcessPoolExecutor) -> None:
        with self._lock:
            if self._pool is broken:
                self._pool = self._new_pool()
                broken.shutdown(wait=False, cancel_futures=True)

    def submit(self, job_id: int, attempt: int, fn: JobFunction, payload: Any
               ) -> concurrent.futures.Future[Any]:
        pool = self._ensure_started()
        self._cancels[job_id] = False
        self._reports.pop(job_id, None)
        channel = ManagerChannel(job_id, self._cancels, self._reports)
        try:
            future = pool.submit(run_in_worker, fn, payload, channel)
        except BrokenProcessPool:
            self._replace_broken_pool(pool)
            pool = self._ensure_started()
            future = pool.submit(run_in_worker, fn, payload, channel)

        def _on_done(f: concurrent.futures.Future[Any]) -> None:
            if not f.cancelled() and isinstance(f.exception(), BrokenProcessPool):
                self._replace_broken_pool(pool)

        future.add_done_callback(_on_done)
        return future

    def request_cancel(self, job_id: int) -> None:
        self._cancels[job_id] = True

    def report(self, job_id: int) -> dict[str, Any] | None:
        value = self._reports.get(job_id)
        return dict(value) if value is not None else None

    def reports(self, job_ids: list[int]) -> dict[int, dict[str, Any] | None]:
        everything = dict(self._reports.items())  # one round trip to the manager
        return {i: (dict(everything[i]) if i in everything else None) for i in job_ids}

    def forget(self, job_id: int) -> None:
        self._cancels.pop(job_id, None)
        self._reports.pop(job_id, None)

    def warm(self) -> None:
        """Start the pool in the background and load the compiled kernels in each worker,
        so the first inversion does not pay for it (pbrdf.warm)."""
        from pbrdf.warm import warm

        def start() -> None:
            if self._closed:  # shut down before this thread ran: start nothing
                return
            pool = self._ensure_started()
            with self._lock:  # not into a pool `shutdown` has taken (it would wait for it)
                if self._closed or pool is not self._pool:
                    return
                for _ in range(self.max_workers):
                    pool.submit(warm)

        threading.Thread(target=start, name="warm-job-workers", daemon=True).start()

    def worker_pids(self) -> list[int]:
        """The pool's live worker processes (for diagnostics and the killed-worker test)."""
        processes = getattr(self._pool, "_processes", None) or {}  # no public accessor
        return [p.pid for p in processes.values() if p.pid is not None]

    def answering(self, job_ids: list[int]) -> dict[int, bool]:
        # The pool is ours: a dying worker breaks it and fails the future at once
        # (BrokenProcessPool), so a job waiting in it always has a worker coming.
        return {job_id: True for job_id in job_ids}

    def abandon(self, job_id: int, reason: str) -> None:
        pass  # never needed: see answering

    def shutdown(self) -> None:
        with self._lock:
            self._closed = True
            pool, manager = self._pool, self._manager
            self._pool = self._manager = None
        if pool is not None:
            self._close_pool(pool)
        if manager is not None:
            manager.shutdown()

    def _close_pool(self, pool: concurrent.futures.ProcessPoolExecutor) -> None:
        """End the workers by their own exit, not by a signal: running jobs are asked to
        cancel (their rows are left for recovery, as before) and the pool is waited for,
        within `SHUTDOWN_GRACE_S`; only a job that never checks its flag is killed."""
        running_jobs = True
        with contextlib.suppress(Exception):  # the manager may be gone already
            running_jobs = bool(self._cancels)
            for job_id in list(self._cancels.keys()):
                self._cancels[job_id] = True
        if not running_jobs:  # only the warm-up, which has nothing to keep: end it now
            self._kill_workers(pool)
        closer = threading.Thread(target=pool.shutdown, name="close-job-pool", daemon=True,
                                  kwargs={"wait": True, "cancel_futures": True})
        closer.start()
        closer.join(SHUTDOWN_GRACE_S)
        if closer.is_alive():
            self._kill_workers(pool)
            closer.join()

    @staticmethod
    def _kill_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
        for process in list((getattr(pool, "_processes", None) or {}).values()):  # no public
            with contextlib.suppress(Exception):
                process.kill()


class DaskExecutor:
    name = "dask"

    def __init__(self, address: Any, *, warm: bool = True) -> None:
        """`address`: a scheduler address ("tcp://host:8786") or a cluster object."""
        from distributed import Client

        self._client = Client(address)
        # Every worker (and any that joins later) loads the job code and the compiled
        # kernel once at its start, so a first job does not pay for it (warmup.py).
        from service.jobs.warmup import WarmWorker

        if warm:  # an optimisation: never a reason not to run jobs
            with contextlib.suppress(Exception):
                self._client.register_plugin(WarmWorker())
        self._attempts: dict[int, int] = {}
        self._futures: dict[int, Any] = {}
        self._plain: dict[int, concurrent.futures.Future[Any]] = {}
        self._asker = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="dask-ask")
        # Reports apart from the asker: a read that hangs must not delay `answering`.
        self._reader = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="dask-read")

    @property
    def client(self) -> Any:
        return self._client

    def _variable(self, job_id: int, which: int) -> Any:
        from distributed import Variable

        attempt = self._attempts.get(job_id, 0)
        return Variable(dask_variable_names(job_id, attempt)[which], self._client)

    def submit(self, job_id: int, attempt: int, fn: JobFunction, payload: Any
               ) -> concurrent.futures.Future[Any]:
        self._attempts[job_id] = attempt
        self._variable(job_id, 0).set(False)
        self._variable(job_id, 1).set({})  # so reading it never waits for a first report
        channel = DaskChannel(job_id, attempt)
        dask_future = self._client.submit(
            run_in_worker, fn, payload, channel, key=f"gonio-job-{job_id}-{attempt}", pure=False
        )
        self._futures[job_id] = dask_future
        future: concurrent.futures.Future[Any] = concurrent.futures.Future()
        future.set_running_or_notify_cancel()
        self._plain[job_id] = future

        def _on_done(done: Any) -> None:
            # Runs on the client's thread; hand the outcome to the plain Future, then drop
            # the Dask future so the cluster does not keep (or recompute) the result.
            if self._futures.get(job_id) is done:
                del self._futures[job_id]
            if future.done():  # abandoned already, with its reason
                return
            try:
                if done.status == "finished":
                    future.set_result(done.result())
                elif done.status == "cancelled":
                    # We never cancel a Dask future ourselves (a cancel is cooperative, via
                    # the channel): the scheduler dropped it, e.g. it restarted.
                    future.set_exception(WorkerLost(
                        "the Dask scheduler dropped the task (it restarted, or this service "
                        "lost its connection to it)"))
                else:
                    future.set_exception(done.exception())
            except BaseException as exc:  # a result that fails to unpickle, a lost scheduler
                if not future.done():
                    future.set_exception(exc)

        dask_future.add_done_callback(_on_done)
        return future

    def request_cancel(self, job_id: int) -> None:
        self._variable(job_id, 0).set(True)

    def _read_report(self, job_id: int) -> dict[str, Any] | None:
        try:
            value = self._variable(job_id, 1).get(timeout=0.5)
        except TimeoutError:
            return None
        return dict(value) if value else None

    def report(self, job_id: int) -> dict[str, Any] | None:
        return self.reports([job_id])[job_id]

    def reports(self, job_ids: list[int]) -> dict[int, dict[str, Any] | None]:
        # Bounded, all together: with the scheduler gone the client waits for it to come
        # back (30 s by default), and the queue's poller, which gives up on lost jobs,
        # would wait with it. A report not read in time is no news.
        pending = {job_id: self._reader.submit(self._read_report, job_id)
                   for job_id in job_ids}
        deadline = time.monotonic() + REPORT_TIMEOUT_S
        out: dict[int, dict[str, Any] | None] = {}
        for job_id, future in pending.items():
            try:
                out[job_id] = future.result(timeout=max(0.0, deadline - time.monotonic()))
            except concurrent.futures.TimeoutError:
                future.cancel()
                out[job_id] = None
        return out

    def forget(self, job_id: int) -> None:
        for which in (0, 1):
            self._variable(job_id, which).delete()
        self._attempts.pop(job_id, None)
        self._futures.pop(job_id, None)
        self._plain.pop(job_id, None)

    def answering(self, job_ids: list[int]) -> dict[int, bool]:
        keys = {f"gonio-job-{i}-{self._attempts.get(i, 0)}": i for i in job_ids}
        try:
            # Bounded: a client whose scheduler is gone may wait long to reconnect.
            states = self._asker.submit(
                self._client.run_on_scheduler, _task_states, list(keys)
            ).result(timeout=ANSWER_TIMEOUT_S)
        except Exception:  # no scheduler to ask: nobody can be said to answer
            return {i: False for i in job_ids}
        live = states.get("workers", 0) > 0
        return {i: live and states.get(key) in _ANSWERED_STATES for key, i in keys.items()}

    def abandon(self, job_id: int, reason: str) -> None:
        dask_future = self._futures.pop(job_id, None)
        future = self._plain.pop(job_id, None)
        if future is not None and not future.done():
            future.set_exception(WorkerLost(reason))
        if dask_future is not None:
            # So a worker that comes back does not run it as well.
            with contextlib.suppress(Exception):
                dask_future.cancel()

    def shutdown(self) -> None:
        self._asker.shutdown(wait=False, cancel_futures=True)
        self._reader.shutdown(wait=False, cancel_futures=True)
        self._client.close()


def make_executor(dask_scheduler_address: str | None, max_workers: int = 1, *,
                  warm: bool = True) -> Executor:
    """Dask when an address is configured, else the local pool; `warm` starts the workers
    now and loads the kernels in them (`Settings.warm_job_workers`)."""
    if dask_scheduler_address:
        return DaskExecutor(dask_scheduler_address, warm=warm)
    executor = LocalExecutor(max_workers=max_workers)
    if warm:
        executor.warm()
    return executor
