"""Job leases: which service watches a job, and taking over the jobs nobody watches.

Jobs are leased (`service.store.job_repository`): the service that launches a job holds
its lease and renews it while it watches it; any service on the database takes over a job whose
lease lapsed (its service died) — a queued one is submitted, a running one re-queued within the
retry budget or failed with the reason. At start a service takes over at once the jobs of
its own rig's previous process: queued ones are submitted again, running ones failed with
"interrupted by a service restart" (their worker went with it) unless a retry is left.
Other services' live jobs are never touched.

New rows nobody holds are found by the lease sweep (`sweep`, every third of the lease, on the
progress poller's turn), so a job stored by a scan's completion runs even when no one tells
the queue about it.

All database work happens in worker threads, never on the loop.
"""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import KW_ONLY, dataclass, field

from sqlalchemy.orm import Session, sessionmaker

from service.events import JobStatusChanged
from service.jobs.job_launcher import JobLauncher, Publish
from service.store import job_repository as repo
from service.store.job_models import JobStatus

log = logging.getLogger(__name__)


@dataclass(eq=False)
class JobLeases:
    """Renews the leases of this process's jobs and takes over the lapsed ones."""

    sessions: sessionmaker[Session]
    launcher: JobLauncher
    publish: Publish
    _: KW_ONLY
    rig_id: str
    holder: str
    lease_s: float
    retries: int = 0
    _next_sweep: float = field(default=0.0, init=False)

    async def start(self) -> list[int]:
        """Take over the jobs nobody watches (this rig's previous process's among them); the
        ids to submit."""
        queued = await asyncio.to_thread(self._take_over)
        self._next_sweep = time.monotonic() + self.lease_s / 3
        return queued

    async def sweep(self) -> None:
        """Take over the jobs nobody watches (new rows included) and launch them."""
        for job_id in await asyncio.to_thread(self._take_over):
            await self.launcher.submit(job_id)

    async def watch(self, now: float) -> None:
        """Every third of the lease: renew our jobs' leases and sweep."""
        if now < self._next_sweep:
            return
        self._next_sweep = now + self.lease_s / 3
        watched = self.launcher.watched()
        mine = await asyncio.to_thread(self._renew, watched)
        for job_id in set(watched) - mine:
            log.error("job %s: its lease was taken over by another service", job_id)
        await self.sweep()

    def _take_over(self) -> list[int]:
        """Claim the jobs nobody watches (see the module notes); the ids to submit."""
        submit: list[int] = []
        with self.sessions() as session:
            for job_id, status, previous in repo.lapsed_jobs(session, self.rig_id, self.holder):
                if self.launcher.holds(job_id):
                    continue
                if not repo.claim_lease(session, job_id, self.holder, self.lease_s,
                                        previous=previous):
                    continue  # another service was quicker
                job = repo.find_job(session, job_id, fresh=True)
                if job is None:
                    continue
                if status == JobStatus.queued:
                    submit.append(job_id)
                    continue
                ours = previous is None or previous.startswith(f"{self.rig_id}/")
                reason = ("interrupted by a service restart while it ran" if ours else
                          f"its service ({previous}) stopped renewing the lease while it ran")
                if max(job.attempts or 0, 1) <= self.retries:  # a run is left
                    repo.requeue(session, job_id, f"{reason}; retrying")
                    submit.append(job_id)
                else:
                    error = f"{reason}; submit it again"
                    repo.store_outcome(session, job_id, JobStatus.failed, error=error)
                    self.publish(JobStatusChanged(id=job_id, status="failed", error=error))
        return submit

    def _renew(self, ids: list[int]) -> set[int]:
        with self.sessions() as session:
            return repo.renew_leases(session, ids, self.holder, self.lease_s)
