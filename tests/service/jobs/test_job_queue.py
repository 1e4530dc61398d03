"""The job queue on both executors: results, errors, cancel, and a worker killed mid-job."""

from __future__ import annotations

import asyncio
import os
import signal
from collections.abc import AsyncIterator, Iterator
from typing import Any

import dask
import pytest
from sqlalchemy.orm import Session

from service.jobs.executor import DaskExecutor, Executor, LocalExecutor, make_executor
from service.jobs.job_queue import JobQueue
from service.store.db import Database
from service.store.job_models import InversionJob, JobStatus
from service.store.job_repository import JobFinished
from tests.service import job_probes
from tests.service.write_race import commit_before_update

PROBES = {
    "square": job_probes.square,
    "fail": job_probes.fail,
    "count": job_probes.count_until_cancelled,
    "sleep": job_probes.sleep_for,
}


def prepare(session: Session, job: InversionJob) -> tuple[Any, Any]:
    return PROBES[job.settings["probe"]], job.settings["payload"]


@pytest.fixture(scope="module")
def local_executor() -> Iterator[LocalExecutor]:
    executor = LocalExecutor(max_workers=1)
    yield executor
    executor.shutdown()


@pytest.fixture(scope="module")
def dask_executor() -> Iterator[DaskExecutor]:
    from distributed import LocalCluster

    # One death fails the task at once (the default re-runs it on another worker 3 times).
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        )
        # Through the service's own switch, as with DASK_SCHEDULER_ADDRESS set.
        executor = make_executor(cluster.scheduler_address)
        assert isinstance(executor, DaskExecutor)
        yield executor
        executor.shutdown()
        cluster.close()


@pytest.fixture(params=["process-pool", pytest.param("dask", marks=pytest.mark.slow)])
def executor(request: pytest.FixtureRequest) -> Executor:
    name = "local_executor" if request.param == "process-pool" else "dask_executor"
    return request.getfixturevalue(name)


async def make_queue(database: Database, executor: Executor, retries: int = 0) -> JobQueue:
    queue = JobQueue(database.sessions, executor, prepare, retries=retries, poll_s=0.05)
    await queue.start()
    return queue


@pytest.fixture
async def queue(database: Database, executor: Executor) -> AsyncIterator[JobQueue]:
    q = await make_queue(database, executor)
    yield q
    await q.stop(shutdown_executor=False)


def add_job(database: Database, probe: str, payload: Any) -> int:
    with database.sessions() as session:
        job = InversionJob(settings={"probe": probe, "payload": payload})
        session.add(job)
        session.commit()
        return job.id


def load(database: Database, job_id: int) -> InversionJob:
    with database.sessions() as session:
        job = session.get(InversionJob, job_id)
        assert job is not None
        return job


async def wait_for(database: Database, job_id: int, *statuses: JobStatus) -> InversionJob:
    for _ in range(1200):  # bounded by iterations: the test's own timeout is the real guard
        job = load(database, job_id)
        if job.status in statuses:
            return job
        await asyncio.sleep(0.05)
    raise AssertionError(f"job {job_id} stuck in {load(database, job_id).status}")


async def wait_running_pid(database: Database, job_id: int) -> int:
    for _ in range(1200):
        job = load(database, job_id)
        if job.status == JobStatus.running and job.worker and job.generation is not None:
            return int(job.worker.rsplit(":", 1)[1])
        await asyncio.sleep(0.05)
    raise AssertionError(f"job {job_id} never reported running")


async def test_a_job_runs_to_its_result(database: Database, queue: JobQueue) -> None:
    job_id = add_job(database, "square", 7.0)
    await queue.submit(job_id)
    job = await wait_for(database, job_id, JobStatus.done, JobStatus.failed)
    assert job.status == JobStatus.done
    assert job.result == 49.0
    assert job.progress == 1.0
    assert job.attempts == 1
    assert job.worker and int(job.worker.rsplit(":", 1)[1]) != os.getpid()


async def test_started_and_finished_are_the_workers_own_start_and_end(
    database: Database, local_executor: LocalExecutor
) -> None:
    """Issue 21: a fit of 0.12 s was stored 35–45 µs long (a job that ended before the first
    progress poll got both times when the service stored its outcome). No poll comes here
    before the end; the stored run holds at least the job's own sleep."""
    queue = JobQueue(database.sessions, local_executor, prepare, poll_s=600)
    await queue.start()
    try:
        job_id = add_job(database, "sleep", 0.3)
        await queue.submit(job_id)
        job = await wait_for(database, job_id, JobStatus.done, JobStatus.failed)
    finally:
        await queue.stop(shutdown_executor=False)
    assert job.status == JobStatus.done, job.error
    assert job.started_at is not None and job.finished_at is not None
    assert (job.finished_at - job.started_at).total_seconds() >= 0.3


async def test_an_error_in_the_job_fails_it_with_the_message(
    database: Database, queue: JobQueue
) -> None:
    job_id = add_job(database, "fail", "no points at 600 nm")
    await queue.submit(job_id)
    job = await wait_for(database, job_id, JobStatus.done, JobStatus.failed)
    assert job.status == JobStatus.failed
    assert job.error == "ValueError: no points at 600 nm"


async def test_cancel_stops_a_running_job(database: Database, queue: JobQueue) -> None:
    job_id = add_job(database, "count", {"steps": 100_000, "step_s": 0.01})
    await queue.submit(job_id)
    await wait_running_pid(database, job_id)
    await queue.cancel(job_id)
    job = await wait_for(database, job_id, JobStatus.cancelled, JobStatus.done, JobStatus.failed)
    assert job.status == JobStatus.cancelled
    assert job.cancel_requested
    assert job.generation is not None and job.generation < 100_000
    with pytest.raises(JobFinished):
        await queue.cancel(job_id)


async def test_a_killed_worker_fails_the_job_and_the_queue_carries_on(
    database: Database, queue: JobQueue
) -> None:
    job_id = add_job(database, "count", {"steps": 100_000, "step_s": 0.01})
    await queue.submit(job_id)
    pid = await wait_running_pid(database, job_id)
    os.kill(pid, signal.SIGKILL)
    job = await wait_for(database, job_id, JobStatus.failed, JobStatus.done)
    assert job.status == JobStatus.failed
    assert job.error is not None and "worker process died" in job.error

    after = add_job(database, "square", 3.0)
    await queue.submit(after)
    job = await wait_for(database, after, JobStatus.done, JobStatus.failed)
    assert (job.status, job.result) == (JobStatus.done, 9.0), job.error


def test_a_report_read_before_the_outcome_never_writes_over_it(
    database: Database, local_executor: LocalExecutor
) -> None:
    """The race CI once lost: a progress report saying "started" is stored while, in
    another thread, the job's outcome is committed. The report must not set the finished
    row back to `running` (a lease sweep would then fail the done job as interrupted)."""
    from sqlalchemy import update

    job_id = add_job(database, "square", 3.0)
    queue = JobQueue(database.sessions, local_executor, prepare, poll_s=0.05)
    outcome = (update(InversionJob).where(InversionJob.id == job_id)
               .values(status=JobStatus.done, result=9.0, progress=1.0))
    # The outcome lands between the report's read and its write.
    with commit_before_update(database.engine, "inversion_jobs", outcome) as race:
        queue.progress._store_reports({job_id: {"started": True, "worker": "w:1", "progress": 0.5}})
    assert race.fired
    job = load(database, job_id)
    assert (job.status, job.result, job.progress) == (JobStatus.done, 9.0, 1.0)


async def test_with_one_retry_a_killed_worker_runs_the_job_again(
    database: Database, local_executor: LocalExecutor
) -> None:
    queue = await make_queue(database, local_executor, retries=1)
    try:
        job_id = add_job(database, "count", {"steps": 40, "step_s": 0.02})
        await queue.submit(job_id)
        first = await wait_running_pid(database, job_id)
        os.kill(first, signal.SIGKILL)
        job = await wait_for(database, job_id, JobStatus.done, JobStatus.failed)
        assert job.status == JobStatus.done, job.error
        assert job.result == 40
        assert job.attempts == 2
        assert int(job.worker.rsplit(":", 1)[1]) != first
    finally:
        await queue.stop(shutdown_executor=False)


async def test_a_queued_job_is_cancelled_without_running(
    database: Database, local_executor: LocalExecutor
) -> None:
    queue = await make_queue(database, local_executor)
    try:
        job_id = add_job(database, "square", 2.0)  # stored, never submitted
        job = await queue.cancel(job_id)
        assert load(database, job_id).status == JobStatus.cancelled
        assert job.started_at is None
    finally:
        await queue.stop(shutdown_executor=False)


async def test_restart_resubmits_queued_jobs_and_fails_interrupted_ones(
    database: Database, local_executor: LocalExecutor
) -> None:
    queued = add_job(database, "square", 5.0)
    interrupted = add_job(database, "square", 6.0)
    with database.sessions() as session:
        session.get(InversionJob, interrupted).status = JobStatus.running
        session.commit()
    queue = await make_queue(database, local_executor)
    try:
        job = await wait_for(database, queued, JobStatus.done, JobStatus.failed)
        assert (job.status, job.result) == (JobStatus.done, 25.0)
        gone = load(database, interrupted)
        assert gone.status == JobStatus.failed
        assert "restart" in (gone.error or "")
    finally:
        await queue.stop(shutdown_executor=False)


@pytest.mark.slow
def test_the_inversion_job_runs_on_a_dask_worker(dask_executor: DaskExecutor) -> None:
    """The same job function the service runs, here on a Dask worker process: noiseless
    DoLP of polypropylene from the forward model, fitted again."""
    import numpy as np

    import pbrdf
    from service.jobs.inversion_job import run_inversion
    from service.jobs.inversion_settings import InversionSettings
    from service.jobs.payloads import PointsBlock, ScanInversion

    theta_r = np.arange(0.0, 61.0, 10.0)
    geometry = {"theta_i": [50.0] * 7 + [60.0] * 7, "theta_r": [*theta_r, *theta_r],
                "phi": [180.0] * 14}
    truth = pbrdf.MATERIALS["polypropylene"]
    dolp = [float(pbrdf.dolp(ti, tr, ph, truth))
            for ti, tr, ph in zip(*geometry.values(), strict=True)]
    payload = ScanInversion(
        InversionSettings(seed=3, max_generations=10, population_size=16),
        PointsBlock(point_ids=list(range(14)), wavelength_nm=600.0, dolp=dolp, **geometry),
        scan_id=1,
    )
    result = dask_executor.submit(900, 0, run_inversion, payload).result(timeout=240).to_json()
    fit = result["inversion"]
    assert fit["n_points"] == 14 and fit["seed"] == 3
    assert fit["rmse"] < 0.01  # the DoLP of the data it was given, refitted closely
    assert [r["name"] for r in result["comparison"]["references"]] == [
        "reference_1", "reference_2"]
    report = dask_executor.report(900)
    assert report is not None and report["generation"] >= 1
    dask_executor.forget(900)


async def test_a_job_waiting_behind_another_is_cancelled_before_doing_work(
    database: Database, local_executor: LocalExecutor
) -> None:
    queue = await make_queue(database, local_executor)  # one worker process
    try:
        busy = add_job(database, "count", {"steps": 100_000, "step_s": 0.01})
        waiting = add_job(database, "count", {"steps": 100_000, "step_s": 0.01})
        await queue.submit(busy)
        await wait_running_pid(database, busy)
        await queue.submit(waiting)
        assert load(database, waiting).status == JobStatus.queued
        await queue.cancel(waiting)
        await queue.cancel(busy)
        job = await wait_for(database, waiting, JobStatus.cancelled, JobStatus.done,
                             JobStatus.failed)
        assert job.status == JobStatus.cancelled
        assert (job.generation or 0) == 0  # it stopped at its first check, if it ran at all
        assert (await wait_for(database, busy, JobStatus.cancelled, JobStatus.done,
                               JobStatus.failed)).status == JobStatus.cancelled
    finally:
        await queue.stop(shutdown_executor=False)


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat", encoding="ascii") as stat:  # a zombie counts as gone
        return stat.read().split(")")[-1].split()[0] == "Z"


def test_a_service_killed_with_sigkill_leaves_no_worker_or_manager_behind() -> None:
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    probe = subprocess.Popen(
        [sys.executable, "-m", "tests.service.orphan_probe"], cwd=root,
        stdout=subprocess.PIPE, text=True,
    )
    try:
        worker, manager = (int(v) for v in probe.stdout.readline().split())
        assert not _gone(worker) and not _gone(manager)
        probe.kill()  # SIGKILL: nothing runs in the dying process
        probe.wait()
        for _ in range(500):
            if _gone(worker) and _gone(manager):
                break
            time.sleep(0.02)
        assert _gone(worker), "the pool worker outlived the service"
        assert _gone(manager), "the manager outlived the service"
    finally:
        if probe.poll() is None:
            probe.kill()
