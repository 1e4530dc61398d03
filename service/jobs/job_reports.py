"""A worker's report as the job row's columns.

A job's worker reports through its channel (`service.jobs.channel`): where it runs, that it
started, its generation, best ΔE and fraction done, and when it ended. The progress poller
stores the reports while the job runs (`service.jobs.job_progress`), the launcher the last one
with the job's outcome (`service.jobs.job_launcher`); both turn them into columns here.

`started_at` and `finished_at` are the worker's own start and end of the run
(`run_in_worker`), not when the service noticed them.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from service.store import job_repository as repo


def worker_time(seconds: Any) -> datetime | None:
    """A worker's `time.time()` as a stored time."""
    return None if seconds is None else datetime.fromtimestamp(float(seconds), UTC)


def progress_of(report: dict[str, Any]) -> repo.Progress:
    """A worker's report as the columns it sets."""
    progress = report.get("progress")
    started = None
    if report.get("started"):
        started = worker_time(report.get("started_at")) or datetime.now(UTC)
    return repo.Progress(
        worker=str(report["worker"]) if "worker" in report else None,
        generation=None if report.get("generation") is None else int(report["generation"]),
        best_delta_e=(None if report.get("best_delta_e") is None
                      else float(report["best_delta_e"])),
        progress=None if progress is None else max(0.0, min(1.0, float(progress))),
        started_at=started,
    )
