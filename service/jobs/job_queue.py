"""The job queue: job rows in the database, their work on an executor, progress on the bus.

Every row is read and written through `service.store.job_repository` (its one owner).

States: queued → running → done | failed | cancelled (queued → cancelled also). A row is
`queued` from its creation until its worker says it started (so "running" means a worker
really has it).

`JobQueue` is what the rest of the service uses. It puts together three parts, each with its
own module and notes beside this one, and hands each what it needs when it is built:

* `job_launcher.JobLauncher`: hands a job to the executor (with its work, or prepared from
  its row), awaits it and stores its outcome, retries a dead worker's job; cancel.
* `job_leases.JobLeases`: at start, takes over this rig's previous process's jobs; renews
  the leases of this process's jobs and takes over those of dead services (the sweep).
* `job_progress.ProgressPoller`: every `poll_s`, the leases' turn, the jobs no worker answers
  for, and the workers' reports stored and published as `job.progress`.

`job_reports` turns a worker's report into the row's columns, for the launcher and the poller.

All database work and every executor call happen in worker threads, never on the loop.
"""

from __future__ import annotations

import asyncio
import contextlib

from sqlalchemy.orm import Session, sessionmaker

from service.events import EventBus, Fact
from service.jobs.executor import Executor
from service.jobs.job_launcher import JobLauncher, Observer, Prepare, Work
from service.jobs.job_leases import JobLeases
from service.jobs.job_progress import ProgressPoller
from service.store import job_repository as repo
from service.store.job_models import InversionJob
from service.store.rig_lease import new_holder_name
from service.store.rig_models import DEFAULT_RIG_ID


def _unheard(fact: Fact) -> None:
    """A queue without a bus tells no one."""


class JobQueue:
    """The service's job queue: its launcher, its leases and its progress poller."""

    def __init__(
        self,
        sessions: sessionmaker[Session],
        executor: Executor,
        prepare: Prepare,
        *,
        bus: EventBus | None = None,
        retries: int = 0,
        poll_s: float = 0.5,
        observer: Observer | None = None,
        rig_id: str = DEFAULT_RIG_ID,
        holder: str | None = None,
        lease_s: float = 60.0,
    ) -> None:
        self.executor = executor
        holder_name = repo.holder_name(rig_id, holder or new_holder_name())
        publish = bus.publish if bus is not None else _unheard
        self.launcher = JobLauncher(sessions, executor, prepare, publish, holder=holder_name,
                                    lease_s=lease_s, retries=retries, observer=observer)
        self.leases = JobLeases(sessions, self.launcher, publish, rig_id=rig_id,
                                holder=holder_name, lease_s=lease_s, retries=retries)
        self.progress = ProgressPoller(self.launcher, self.leases, sessions, executor, publish,
                                       poll_s=poll_s)
        # The poller's task: stopped before the launcher's, so no turn works on jobs let go.
        self._poller: asyncio.Task[None] | None = None

    # --- life cycle

    async def start(self) -> None:
        queued = await self.leases.start()
        self.launcher.start()
        self._poller = asyncio.create_task(self.progress.run(), name="job-progress")
        for job_id in queued:
            await self.submit(job_id)

    async def stop(self, *, shutdown_executor: bool = True) -> None:
        if self._poller is not None:
            self._poller.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._poller
        await self.launcher.stop()
        if shutdown_executor:
            await asyncio.to_thread(self.executor.shutdown)

    async def sweep(self) -> None:
        """Take over the jobs nobody watches (new rows included) and launch them."""
        await self.leases.sweep()

    # --- submitting and cancelling

    @property
    def active_ids(self) -> list[int]:
        return self.launcher.active_ids

    async def submit(self, job_id: int, work: Work | None = None) -> None:
        """Hand a stored `queued` job to the executor, with its work if the caller has it
        (else it is prepared from the row)."""
        await self.launcher.submit(job_id, work)

    async def cancel(self, job_id: int) -> InversionJob:
        return await self.launcher.cancel(job_id)

    # --- one turn of the poller (the poller runs them every `poll_s`)

    async def watch_once(self) -> None:
        """Give up the jobs no worker answered for within the lease; renew our leases and
        take over lapsed jobs every third of it."""
        await self.progress.watch_once()

    async def poll_once(self) -> None:
        await self.progress.poll_once()
