"""Launching a job on the executor, awaiting it and storing its outcome; cancelling it.

A job is handed over with its work when its creator has it (`submit(id, work)`: the payload
was built to check the request, and is not built again); a job without (a scan's completion
stored it, or it is taken over) is prepared from its row (`prepare`). Launching claims the
job's lease (`service.jobs.job_leases`), starts and counts an attempt, and hands the work to
the executor; a task per job then awaits its outcome and stores it, with the worker's last
report.

Cancel: a queued job that no worker took yet is cancelled at once; a running one gets its
cancel flag set (the channel) and stops at its next check, raising `JobCancelled`.

A worker that dies fails the job with the reason (`failed`, `error` says so) — or, with
`retries=1`, the job runs once more; the service itself carries on (the executor replaces a
broken pool). A job no worker answered for within the lease is given up the same way (the
progress poller abandons it, `service.jobs.job_progress`); one the scheduler dropped (a
restart) says so.

All database work and every executor call happen in worker threads, never on the loop.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from service.events import Fact, JobStatusChanged
from service.jobs.channel import JobCancelled
from service.jobs.executor import Executor, JobFunction, death_reason, worker_died
from service.jobs.job_reports import progress_of, worker_time
from service.store import job_repository as repo
from service.store.job_models import InversionJob, JobStatus

log = logging.getLogger(__name__)

# The work of one job: the job function and its input.
Work = tuple[JobFunction, Any]
# Builds the work of one job from its row (blocking; runs in a thread). Raising ValueError
# fails the job with that message (bad data, no points).
Prepare = Callable[[Session, InversionJob], Work]
# Called with (status, seconds) when a job ends (metrics).
Observer = Callable[[str, float], None]
# Tells the service a job's fact (the bus's publish, or nothing for a queue without a bus).
Publish = Callable[[Fact], object]


def stored_result(result: Any) -> Any:
    """The JSON of a job's result (typed results say it themselves)."""
    to_json = getattr(result, "to_json", None)
    return to_json() if callable(to_json) else result


@dataclass
class LaunchedJob:
    """A job on the executor that this process awaits."""

    future: concurrent.futures.Future[Any]
    attempt: int
    submitted: float
    work: Work
    last_report: dict[str, Any] = field(default_factory=dict)  # the poller's latest
    task: asyncio.Task[None] | None = None
    answered: float = field(default_factory=time.monotonic)  # a worker last had it


@dataclass(eq=False)
class JobLauncher:
    """Hands jobs to the executor, awaits each and stores its outcome; cancels them."""

    sessions: sessionmaker[Session]
    executor: Executor
    prepare: Prepare
    publish: Publish
    _: KW_ONLY
    holder: str
    lease_s: float
    retries: int = 0
    observer: Observer | None = None
    launched: dict[int, LaunchedJob] = field(default_factory=dict, init=False)
    _launching: set[int] = field(default_factory=set, init=False)
    _finishing: set[int] = field(default_factory=set, init=False)
    # Cancelled while being handed to the executor: passed on once it has been.
    _cancel_on_launch: set[int] = field(default_factory=set, init=False)
    # Outside start..stop a future found cancelled was cancelled by stopping (a task's
    # cancel reaches its future), not by `cancel`: its row is left for the takeover.
    _started: bool = field(default=False, init=False)

    # --- life cycle

    def start(self) -> None:
        self._started = True

    async def stop(self) -> None:
        """Stop awaiting the launched jobs; their rows stay as they are, for a takeover."""
        self._started = False
        tasks = [job.task for job in self.launched.values() if job.task is not None]
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        self.launched.clear()

    # --- what this process holds

    @property
    def active_ids(self) -> list[int]:
        return sorted(self.launched)

    def holds(self, job_id: int) -> bool:
        """Whether the job is in hand here (being launched, launched or being finished): no
        one may launch or take it over meanwhile."""
        return job_id in self.launched or job_id in self._launching | self._finishing

    def watched(self) -> list[int]:
        """The jobs whose leases this process renews."""
        return list(self.launched) + list(self._finishing)

    # --- submitting and cancelling

    async def submit(self, job_id: int, work: Work | None = None) -> None:
        """Hand a stored `queued` job to the executor, with its work if the caller has it
        (else it is prepared from the row)."""
        if self.holds(job_id):
            return
        self._launching.add(job_id)
        try:
            await self._launch(job_id, attempt=0, work=work)
        finally:
            self._launching.discard(job_id)

    async def _launch(self, job_id: int, attempt: int, work: Work | None = None) -> None:
        try:
            prepared = await asyncio.to_thread(self._prepare_row, job_id, work)
        except (ValueError, LookupError) as exc:
            await self._finish(job_id, JobStatus.failed, error=str(exc))
            return
        if prepared is None:  # cancelled or gone meanwhile
            return
        fn, payload = prepared
        try:
            future = await asyncio.to_thread(self.executor.submit, job_id, attempt, fn, payload)
        except Exception as exc:  # e.g. no scheduler to hand it to
            await self._finish(job_id, JobStatus.failed,
                               error=f"could not hand the job to {self.executor.name}: {exc}")
            return
        job = LaunchedJob(future=future, attempt=attempt, submitted=time.monotonic(),
                          work=prepared)
        self.launched[job_id] = job
        job.task = asyncio.create_task(self._await(job_id, job), name=f"job-{job_id}")
        if job_id in self._cancel_on_launch:
            self._cancel_on_launch.discard(job_id)
            if not future.cancel():
                await asyncio.to_thread(self.executor.request_cancel, job_id)

    def _prepare_row(self, job_id: int, work: Work | None) -> Work | None:
        with self.sessions() as session:
            if not repo.claim_lease(session, job_id, self.holder, self.lease_s):
                return None  # finished, gone, or another service runs it
            job = repo.start_attempt(session, job_id)
            if job is None:  # ended meanwhile, or cancelled before it started
                return None
            if work is None:
                work = self.prepare(session, job)
            repo.count_attempt(session, job)
            return work

    async def cancel(self, job_id: int) -> InversionJob:
        job = await asyncio.to_thread(self._mark_cancel_requested, job_id)
        launched = self.launched.get(job_id)
        if launched is None:
            if job_id in self._launching:
                self._cancel_on_launch.add(job_id)
                return job
            if job.status == JobStatus.queued:
                return await self._finish(job_id, JobStatus.cancelled, error="cancelled")
            return job
        if launched.future.cancel():  # never reached a worker: _await records it
            return job
        await asyncio.to_thread(self.executor.request_cancel, job_id)
        return job

    def _mark_cancel_requested(self, job_id: int) -> InversionJob:
        with self.sessions() as session:
            return repo.request_cancel(session, job_id)

    # --- outcomes

    async def _await(self, job_id: int, job: LaunchedJob) -> None:
        status, result, error = JobStatus.failed, None, None
        try:
            result = await asyncio.wrap_future(job.future)
            status = JobStatus.done
        except asyncio.CancelledError:
            if not job.future.cancelled() or not self._started:
                raise  # the service is stopping: leave the row for recovery
            status, error = JobStatus.cancelled, "cancelled before it started"
        except JobCancelled as exc:
            status, error = JobStatus.cancelled, str(exc) or "cancelled"
        except Exception as exc:
            if worker_died(exc):
                if job.attempt < self.retries:
                    log.warning("job %s: %s; retrying", job_id, death_reason(exc))
                    self.launched.pop(job_id, None)
                    await asyncio.to_thread(self._requeue, job_id, death_reason(exc))
                    await self._launch(job_id, attempt=job.attempt + 1, work=job.work)
                    return
                error = death_reason(exc)
            else:
                error = f"{type(exc).__name__}: {exc}"
        self.launched.pop(job_id, None)
        self._finishing.add(job_id)  # still ours: no sweep may take it over meanwhile
        try:
            report = job.last_report
            with contextlib.suppress(Exception):  # the last word before it ended, then tidy
                report = await asyncio.to_thread(self.executor.report, job_id) or report
                await asyncio.to_thread(self.executor.forget, job_id)
            await self._finish(job_id, status, result=result, error=error, report=report)
        finally:
            self._finishing.discard(job_id)
        if self.observer is not None:
            self.observer(status.value, time.monotonic() - job.submitted)

    def _requeue(self, job_id: int, reason: str) -> None:
        with self.sessions() as session:
            repo.requeue(session, job_id, f"{reason}; retrying once")

    async def _finish(
        self, job_id: int, status: JobStatus, *, result: Any = None, error: str | None = None,
        report: dict[str, Any] | None = None,
    ) -> InversionJob:
        job = await asyncio.to_thread(self._store_outcome, job_id, status, result, error, report)
        self.publish(JobStatusChanged(id=job_id, status=status.value, error=error))
        return job

    def _store_outcome(
        self, job_id: int, status: JobStatus, result: Any, error: str | None,
        report: dict[str, Any] | None,
    ) -> InversionJob:
        with self.sessions() as session:
            return repo.store_outcome(
                session, job_id, status, result=stored_result(result), error=error,
                report=progress_of(report) if report else None,
                finished_at=worker_time((report or {}).get("finished_at")),
            )
