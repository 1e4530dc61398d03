"""Leased jobs: of two services (two queues on one database) exactly one runs a job; a job
whose service died is taken over (re-queued within the retry budget, else failed with the
reason); a live service's job is left alone; and on Dask a worker, then the scheduler, lost
mid-job → the job ends with the true reason, not "cancelled"."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Iterator
from datetime import timedelta
from pathlib import Path

import pytest

from service.jobs.executor import DaskExecutor, LocalExecutor
from service.jobs.job_queue import JobQueue
from service.store.db import Database
from service.store.job_models import InversionJob, JobStatus
from service.store.scan_models import utc_now
from tests.service.jobs.test_job_queue import add_job, load, prepare, wait_for, wait_running_pid
from tests.service.live_service import free_port

DASK = Path(sys.executable).with_name("dask")


@pytest.fixture(scope="module")
def local_executor() -> Iterator[LocalExecutor]:
    executor = LocalExecutor(max_workers=1)
    yield executor
    executor.shutdown()


async def _queue(database: Database, executor, *, rig_id: str, retries: int = 0,
                 lease_s: float = 60.0) -> JobQueue:
    queue = JobQueue(database.sessions, executor, prepare, retries=retries, poll_s=0.05,
                     rig_id=rig_id, lease_s=lease_s)
    await queue.start()
    return queue


@contextlib.asynccontextmanager
async def _service(database: Database, executor: LocalExecutor, *, rig_id: str,
                   retries: int = 0) -> AsyncIterator[JobQueue]:
    """A service's queue on the shared executor, stopped (the executor kept) on the way out."""
    queue = await _queue(database, executor, rig_id=rig_id, retries=retries)
    try:
        yield queue
    finally:
        await queue.stop(shutdown_executor=False)


def _hold(database: Database, job_id: int, holder: str, *, status: JobStatus,
          expires_in_s: float, attempts: int = 1) -> None:
    with database.sessions() as session:
        job = session.get(InversionJob, job_id)
        job.status, job.attempts = status, attempts
        job.lease_holder = holder
        job.lease_expires_at = utc_now() + timedelta(seconds=expires_in_s)
        session.commit()


async def test_of_two_services_exactly_one_runs_a_job(
    database: Database, local_executor: LocalExecutor
) -> None:
    async with (_service(database, local_executor, rig_id="rig-a") as a,
                _service(database, local_executor, rig_id="rig-b") as b):
        job_id = add_job(database, "square", 4.0)
        await asyncio.gather(a.submit(job_id), b.submit(job_id))
        job = await wait_for(database, job_id, JobStatus.done, JobStatus.failed)
        assert (job.status, job.result, job.attempts) == (JobStatus.done, 16.0, 1)


@pytest.mark.parametrize("retries", [1, 0], ids=["retried by another", "no retry left"])
async def test_a_dead_services_running_job_is_taken_over(
    database: Database, local_executor: LocalExecutor, retries: int
) -> None:
    """With a retry left another service runs it again; without, it fails with the reason."""
    job_id = add_job(database, "square", 3.0)
    _hold(database, job_id, "rig-a/elsewhere:1:dead", status=JobStatus.running,
          expires_in_s=-1)
    async with _service(database, local_executor, rig_id="rig-b", retries=retries):
        job = await wait_for(database, job_id, JobStatus.done, JobStatus.failed)
        if retries:
            assert (job.status, job.result, job.attempts) == (JobStatus.done, 9.0, 2)
            assert job.lease_holder is None  # finished: nobody holds it
        else:
            assert job.status == JobStatus.failed
            assert "rig-a/elsewhere:1:dead" in job.error and "stopped renewing" in job.error


async def test_a_live_services_jobs_are_left_alone(
    database: Database, local_executor: LocalExecutor
) -> None:
    running = add_job(database, "square", 3.0)
    queued = add_job(database, "square", 5.0)
    _hold(database, running, "rig-a/elsewhere:1:live", status=JobStatus.running,
          expires_in_s=600)
    _hold(database, queued, "rig-a/elsewhere:1:live", status=JobStatus.queued,
          expires_in_s=600, attempts=0)
    async with _service(database, local_executor, rig_id="rig-b") as b:
        await b.submit(queued)  # refused: rig-a's service holds it
        await asyncio.sleep(0.5)
        assert load(database, running).status == JobStatus.running
        assert load(database, queued).status == JobStatus.queued
        assert load(database, queued).attempts == 0


# --- Dask: `dask scheduler` and `dask worker --no-nanny` subprocesses on loopback


ROOT = Path(__file__).resolve().parents[3]


def _spawn(*args: str, log: Path) -> subprocess.Popen[bytes]:
    # The worker unpickles the test's job functions: it needs the tree on its path.
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with log.open("ab") as out:
        return subprocess.Popen([str(DASK), *args], stdout=out, stderr=subprocess.STDOUT,
                                env=env, cwd=ROOT)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[tuple[str, subprocess.Popen, subprocess.Popen]]:
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _spawn("scheduler", "--host", "127.0.0.1", "--port", str(port),
                       "--dashboard-address", ":0", log=tmp_path / "scheduler.log")
    # No nanny: a killed worker stays dead, so the cluster is empty afterwards.
    worker = _spawn("worker", address, "--no-nanny", "--nthreads", "1",
                    "--dashboard-address", ":0", log=tmp_path / "worker.log")
    try:
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(1, timeout=30)
                break
            except Exception:
                assert time.monotonic() < deadline, (tmp_path / "scheduler.log").read_text()
                time.sleep(0.5)
        yield address, scheduler, worker
    finally:
        _stop(worker)
        _stop(scheduler)


NO_ANSWER = "no worker answered for 2 s"
DROPPED = ("the Dask scheduler dropped the task (it restarted, or this service lost its "
           "connection to it)")


@pytest.mark.slow
@pytest.mark.parametrize(("lost", "reasons"), [
    ("worker", (NO_ANSWER,)),  # the only worker: the cluster is empty afterwards
    ("scheduler", (NO_ANSWER, DROPPED)),  # whichever the client notices first
])
async def test_a_dask_worker_or_scheduler_lost_mid_job_fails_it_with_the_true_reason(
    database: Database, dask_cluster, lost: str, reasons: tuple[str, ...]
) -> None:
    address, scheduler, worker = dask_cluster
    executor = await asyncio.to_thread(DaskExecutor, address)
    queue = await _queue(database, executor, rig_id="rig-a", lease_s=2.0)
    try:
        job_id = add_job(database, "count", {"steps": 100_000, "step_s": 0.01})
        await queue.submit(job_id)
        await wait_running_pid(database, job_id)
        os.kill((worker if lost == "worker" else scheduler).pid, signal.SIGKILL)
        job = await wait_for(database, job_id, JobStatus.failed, JobStatus.done)
        assert job.status == JobStatus.failed
        assert job.error in reasons, job.error  # never "cancelled": nobody cancelled it
    finally:
        await queue.stop()
