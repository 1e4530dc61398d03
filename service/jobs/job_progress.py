"""The progress poller: every `poll_s`, a turn over the jobs this process watches.

The workers' reports (generation, best ΔE, fraction done) are polled every `poll_s` and
written to the rows and published as `job.progress` events (`JobProgress`).

The same turn is the leases' (`JobLeases.watch`: renewed, and lapsed jobs taken over, every
third of the lease) and the executor's: a job no worker answers for (`Executor.answering`: on
Dask, the scheduler has no worker for it, or cannot be reached) for `lease_s` is abandoned, so
that the launcher gives it up as it does a worker's death, with the reason "no worker answered
for 60 s".

All database work and every executor call happen in worker threads, never on the loop.
"""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import KW_ONLY, dataclass
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from service.events import JobProgress
from service.jobs.executor import Executor
from service.jobs.job_launcher import JobLauncher, Publish
from service.jobs.job_leases import JobLeases
from service.jobs.job_reports import progress_of
from service.store import job_repository as repo

log = logging.getLogger(__name__)


@dataclass(eq=False)
class ProgressPoller:
    """Every `poll_s`: the leases' turn, the jobs no worker answers for, the reports."""

    launcher: JobLauncher  # the jobs it watches
    leases: JobLeases  # given their turn
    sessions: sessionmaker[Session]
    executor: Executor
    publish: Publish
    _: KW_ONLY
    poll_s: float = 0.5

    async def run(self) -> None:
        """Take a turn every `poll_s`, until cancelled."""
        while True:
            await asyncio.sleep(self.poll_s)
            try:
                await self.watch_once()
            except Exception:  # a database hiccup must not stop the queue
                log.exception("watching the job leases failed")
            if not self.launcher.launched:
                continue
            try:
                await self.poll_once()
            except Exception:  # a hiccup reading progress must not stop the queue
                log.exception("reading job progress failed")

    async def watch_once(self) -> None:
        """Give up the jobs no worker answered for within the lease; renew our leases and
        take over lapsed jobs every third of it."""
        now = time.monotonic()
        await self.leases.watch(now)
        lease_s = self.leases.lease_s
        ids = list(self.launcher.launched)
        if ids:
            answering = await asyncio.to_thread(self.executor.answering, ids)
            for job_id in ids:
                job = self.launcher.launched.get(job_id)
                if job is None:
                    continue
                if answering.get(job_id):
                    job.answered = now
                elif now - job.answered > lease_s:
                    reason = f"no worker answered for {lease_s:g} s"
                    log.warning("job %s: %s", job_id, reason)
                    await asyncio.to_thread(self.executor.abandon, job_id, reason)

    async def poll_once(self) -> None:
        ids = list(self.launcher.launched)
        reports = await asyncio.to_thread(self._read_reports, ids)
        changed = {}
        for job_id, report in reports.items():
            job = self.launcher.launched.get(job_id)
            if job is None or report is None or report == job.last_report:
                continue
            job.last_report = report
            changed[job_id] = report
        if changed:
            await asyncio.to_thread(self._store_reports, changed)
            for job_id, report in changed.items():
                self.publish(JobProgress(
                    id=job_id, status="running", worker=report.get("worker"),
                    generation=report.get("generation"), best_delta_e=report.get("best_delta_e"),
                    progress=report.get("progress")))

    def _read_reports(self, ids: list[int]) -> dict[int, dict[str, Any] | None]:
        return self.executor.reports(ids)

    def _store_reports(self, reports: dict[int, dict[str, Any]]) -> None:
        with self.sessions() as session:
            repo.store_progress(session, {i: progress_of(r) for i, r in reports.items()})
