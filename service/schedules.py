"""Server-side schedules: run a stored scan request on a cron expression or an interval.

`ScheduleRunner.tick(now)` is the whole rule, called every `poll_s` by a loop task (in a
thread; it only touches the database and the plan code):

1. A schedule whose `next_run_at` has passed becomes `pending` (at most one pending run per
   schedule) and its `next_run_at` moves to the first due time after *now*: periods missed
   while the service was down or the rig was busy give one run, not a burst.
2. A pending run starts — a scan is queued, exactly as `POST /api/v1/scans` would — when the
   rig is free (no scan queued or running, nobody holding the control lock) and the
   schedule's previous scan has finished.
   Until then it stays pending: delayed, never dropped, never doubled.

Schedules live in the database, so they survive a restart; times are UTC. Cron expressions
are the five-field kind (`croniter`), evaluated in UTC.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any

from croniter import croniter
from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from service.errors import GonioError
from service.plans.request import PlanRequest
from service.rig_config import RigConfig
from service.scans.submission import submit_scan
from service.store.rig_models import DEFAULT_RIG_ID
from service.store.scan_models import Scan, ScanStatus
from service.store.schedule_models import Schedule

log = logging.getLogger(__name__)

MIN_INTERVAL_S = 10.0
# A year and a day: longer is no timetable (and far enough out overflows datetime: a 500).
MAX_INTERVAL_S = 366 * 86_400.0
# Scans in these states hold the rig (or are about to).
RIG_BUSY = (ScanStatus.queued, ScanStatus.running)
# A schedule's own previous scan blocks its next run while it is in one of these.
UNFINISHED = (ScanStatus.queued, ScanStatus.running, ScanStatus.paused)

# (session, scan request body, actor) -> the new scan's id. Raises ValueError for a plan
# that no longer fits the rig.
SubmitScan = Callable[[Session, dict[str, Any], str], int]


class ScheduleError(GonioError, ValueError):
    """A cron expression or interval that cannot be used."""


def utc(value: datetime) -> datetime:
    # SQLite hands back naive datetimes; every time stored here is UTC.
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def check_timing(cron: str | None, interval_s: float | None) -> None:
    if (cron is None) == (interval_s is None):
        raise ScheduleError("give exactly one of cron or interval_s")
    if cron is not None and not croniter.is_valid(cron):
        raise ScheduleError(f"cron={cron!r} is not a valid five-field cron expression")
    if interval_s is not None and not MIN_INTERVAL_S <= interval_s <= MAX_INTERVAL_S:
        raise ScheduleError(f"interval_s must be {MIN_INTERVAL_S:g} to {MAX_INTERVAL_S:.0f} s "
                            f"(up to 366 days), got {interval_s}")


def next_due(cron: str | None, interval_s: float | None, after: datetime,
             anchor: datetime | None = None) -> datetime:
    """The first due time strictly after `after`. Intervals count from `anchor` (the
    schedule's first due time), so they do not drift with the poll period."""
    after = utc(after)
    if cron is not None:
        return utc(croniter(cron, after).get_next(datetime))
    assert interval_s is not None
    step = timedelta(seconds=interval_s)
    start = utc(anchor) if anchor is not None else after
    if start > after:
        return start
    periods = int((after - start) / step) + 1
    return start + periods * step


def _utc_now() -> datetime:
    return datetime.now(UTC)


def _unclaimed() -> bool:
    return False


@dataclass(eq=False)
class ScheduleRunner:
    sessions: sessionmaker[Session]
    submit_scan: SubmitScan
    _: KW_ONLY
    poll_s: float = 1.0
    clock: Callable[[], datetime] = _utc_now
    on_started: Callable[[int], None] | None = None  # e.g. wake the scan runner
    # True while an operator holds the control lock: working the rig by hand is busy too.
    rig_claimed: Callable[[], bool] = _unclaimed
    # Only this rig's schedules, and "busy" means this rig's scans: each service runs the
    # schedules created on it, so two services never start the same run.
    rig_id: str = DEFAULT_RIG_ID
    _task: asyncio.Task[None] | None = field(default=None, init=False)

    # --- the rule

    def tick(self, now: datetime | None = None) -> list[int]:
        """Blocking. Returns the ids of the scans it queued."""
        now = utc(now or self.clock())
        started: list[int] = []
        with self.sessions() as session:
            schedules = session.scalars(
                select(Schedule)
                .where(Schedule.paused.is_(False), Schedule.rig_id == self.rig_id)
                .order_by(Schedule.id)
            ).all()
            for schedule in schedules:
                if utc(schedule.next_run_at) <= now:
                    if not schedule.pending:
                        schedule.pending = True
                        schedule.pending_since = schedule.next_run_at
                    schedule.next_run_at = next_due(
                        schedule.cron, schedule.interval_s, now, anchor=schedule.next_run_at
                    )
            session.commit()
            for schedule in schedules:
                if schedule.pending and not self._busy(session, schedule):
                    scan_id = self._start(session, schedule, now)
                    if scan_id is not None:
                        started.append(scan_id)
        return started

    def _busy(self, session: Session, schedule: Schedule) -> bool:
        if self.rig_claimed():
            return True
        if schedule.last_scan_id is not None:
            previous = session.get(Scan, schedule.last_scan_id)
            if previous is not None and previous.status in UNFINISHED:
                return True
        busy = session.scalars(
            select(Scan.id).where(Scan.status.in_(RIG_BUSY), Scan.rig_id == self.rig_id).limit(1)
        )
        return busy.first() is not None

    def _start(self, session: Session, schedule: Schedule, now: datetime) -> int | None:
        try:
            scan_id = self.submit_scan(session, schedule.scan_request, f"schedule:{schedule.name}")
        except ValueError as exc:
            # The plan no longer fits (the rig changed): keep the schedule, say why, try
            # again at the next due time rather than every second.
            session.rollback()
            schedule.pending = False
            schedule.pending_since = None
            schedule.last_error = str(exc)
            session.commit()
            log.warning("schedule %s: the scan could not be queued: %s", schedule.id, exc)
            return None
        schedule.pending = False
        schedule.pending_since = None
        schedule.last_run_at = now
        schedule.last_scan_id = scan_id
        schedule.last_error = None
        schedule.runs = (schedule.runs or 0) + 1
        session.commit()
        log.info("schedule %s queued scan %s", schedule.id, scan_id)
        if self.on_started is not None:
            self.on_started(scan_id)
        return scan_id

    # --- the loop

    def start(self) -> None:
        self._task = asyncio.create_task(self._loop(), name="schedules")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    async def _loop(self) -> None:
        while True:
            try:
                await asyncio.to_thread(self.tick)
            except Exception:  # a bad tick must not end the schedules
                log.exception("schedule tick failed")
            await asyncio.sleep(self.poll_s)


def create_schedule(
    session: Session, *, name: str, scan_request: dict[str, Any], cron: str | None,
    interval_s: float | None, actor: str, start_at: datetime | None = None,
    paused: bool = False, now: datetime | None = None, rig_id: str = DEFAULT_RIG_ID,
) -> Schedule:
    check_timing(cron, interval_s)
    now = utc(now or datetime.now(UTC))
    if start_at is not None:
        first = utc(start_at)
    else:
        first = next_due(cron, interval_s, now) if cron else now + timedelta(seconds=interval_s)
    schedule = Schedule(
        name=name, scan_request=scan_request, cron=cron, interval_s=interval_s,
        paused=paused, next_run_at=first, created_by=actor, rig_id=rig_id,
    )
    session.add(schedule)
    session.commit()
    return schedule


def resume_schedule(session: Session, schedule: Schedule, now: datetime | None = None) -> None:
    """Unpause; the next run is the next due time from now (no catch-up of paused time)."""
    now = utc(now or datetime.now(UTC))
    schedule.paused = False
    if utc(schedule.next_run_at) <= now:
        schedule.next_run_at = next_due(schedule.cron, schedule.interval_s, now,
                                        anchor=schedule.next_run_at)
    session.commit()


def plan_submitter(
    rig_config: RigConfig, filter_range: Callable[[], tuple[float, float]],
    rig_id: str = DEFAULT_RIG_ID,
) -> SubmitScan:
    """The `SubmitScan` of the running service: `submit_scan`, as `POST /api/v1/scans`
    does, against the rig as it is now."""

    def submit(session: Session, body: dict[str, Any], actor: str) -> int:
        try:
            request = PlanRequest.model_validate(body)
        except ValidationError as exc:
            raise ValueError(f"the stored scan request is no longer valid: {exc}") from exc
        scan = submit_scan(session, request, rig=rig_config, filter_range=filter_range(),
                           actor=actor, rig_id=rig_id)  # PlanError is a ValueError
        return scan.id

    return submit
