"""Schedules over HTTP: create (a scan request + cron or interval), list, read, pause,
resume, delete. Due runs are started by `service.schedules.ScheduleRunner` in the service."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from fastapi import APIRouter, Response
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import select

from service.api.deps import FilterRangeDep, Operator, RigConfigDep, ServicesDep, SessionDep, Viewer
from service.api.ids import ScheduleId
from service.api.plans import prepare_or_422
from service.errors import InvalidInput, NotFound
from service.json_schema_rules import exactly_one_of
from service.plans.request import PlanRequest
from service.schedules import (
    MAX_INTERVAL_S,
    MIN_INTERVAL_S,
    ScheduleError,
    create_schedule,
    resume_schedule,
)
from service.store.schedule_models import Schedule
from service.timestamps import as_utc

router = APIRouter(prefix="/api/v1/schedules", tags=["schedules"])


class ScheduleCreate(BaseModel):
    """A scan to run on a timetable: exactly one of `cron` or `interval_s`."""

    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False,
        json_schema_extra=exactly_one_of("cron", "interval_s"),
    )

    name: str = Field(min_length=1, max_length=200, description="What the schedule is for")
    scan: PlanRequest = Field(description="The body of `POST /api/v1/scans` to run")
    cron: str | None = Field(
        None, max_length=100,
        # In the schema only: the server's own check gives the clearer message.
        json_schema_extra={"pattern": r"^\s*\S+(\s+\S+){4}\s*$"},
        description="Five-field cron expression in UTC, e.g. `0 2 * * *` (02:00 daily)",
    )
    interval_s: float | None = Field(
        None, ge=MIN_INTERVAL_S, le=MAX_INTERVAL_S, strict=True,
        description=f"Or: every this many seconds ({MIN_INTERVAL_S:g} to {MAX_INTERVAL_S:.0f}, "
        "i.e. up to 366 days)",
    )
    start_at: datetime | None = Field(
        None, description="First run (UTC); default: the next cron time, or now + interval"
    )
    paused: bool = Field(False, strict=True, description="Create paused")


class ScheduleOut(BaseModel):
    id: int
    name: str
    scan: dict[str, Any] = Field(description="The scan request it runs")
    cron: str | None
    interval_s: float | None
    paused: bool
    next_run_at: datetime = Field(description="When it next falls due (UTC)")
    pending: bool = Field(description="A run fell due while the rig was busy; it starts "
                          "as soon as the rig is free")
    pending_since: datetime | None
    last_run_at: datetime | None
    last_scan_id: int | None
    runs: int
    rig_id: str = Field(description="The rig whose service runs it: the one it was created on")
    last_error: str | None = Field(None, description="Why the last due run did not start")
    created_by: str
    created_at: datetime

    @classmethod
    def of(cls, s: Schedule) -> ScheduleOut:
        return cls(
            id=s.id, name=s.name, scan=s.scan_request, cron=s.cron, interval_s=s.interval_s,
            paused=s.paused, next_run_at=as_utc(s.next_run_at), pending=s.pending,
            pending_since=as_utc(s.pending_since), last_run_at=as_utc(s.last_run_at),
            last_scan_id=s.last_scan_id, runs=s.runs, rig_id=s.rig_id, last_error=s.last_error,
            created_by=s.created_by, created_at=as_utc(s.created_at),
        )


def _get(session: Any, schedule_id: int) -> Schedule:
    schedule = session.get(Schedule, schedule_id)
    if schedule is None:
        raise NotFound("schedule", schedule_id)
    return schedule


@router.post("", response_model=ScheduleOut, status_code=201)
def create(
    body: ScheduleCreate, session: SessionDep, services: ServicesDep, rig: RigConfigDep,
    filter_range: FilterRangeDep, who: Operator,
) -> Any:
    """Store a schedule. The plan is checked now (422 as for `POST /api/v1/scans`) and again
    at every run, against the rig as it is then."""
    prepare_or_422(body.scan, rig, filter_range, session)
    try:
        schedule = create_schedule(
            session, name=body.name, scan_request=body.scan.model_dump(mode="json",
                                                                        exclude_unset=True),
            cron=body.cron, interval_s=body.interval_s, actor=who.name,
            start_at=body.start_at, paused=body.paused, rig_id=services.rig_id,
        )
    except ScheduleError as exc:
        field = "cron" if body.cron is not None else "interval_s"
        raise InvalidInput(["body", field], str(exc)) from exc
    services.audit.write(who, "schedule.create", {"schedule_id": schedule.id, "name": body.name})
    return ScheduleOut.of(schedule)


@router.get("", response_model=list[ScheduleOut])
def list_all(session: SessionDep, _who: Viewer) -> Any:
    return [ScheduleOut.of(s) for s in session.scalars(select(Schedule).order_by(Schedule.id))]


@router.get("/{schedule_id}", response_model=ScheduleOut)
def get_one(schedule_id: ScheduleId, session: SessionDep, _who: Viewer) -> Any:
    return ScheduleOut.of(_get(session, schedule_id))


@router.post("/{schedule_id}/pause", response_model=ScheduleOut)
def pause(
    schedule_id: ScheduleId, session: SessionDep, services: ServicesDep, who: Operator
) -> Any:
    """Stop starting runs (a pending one is kept and starts after resume)."""
    schedule = _get(session, schedule_id)
    schedule.paused = True
    session.commit()
    services.audit.write(who, "schedule.pause", {"schedule_id": schedule_id})
    return ScheduleOut.of(schedule)


@router.post("/{schedule_id}/resume", response_model=ScheduleOut)
def resume(
    schedule_id: ScheduleId, session: SessionDep, services: ServicesDep, who: Operator
) -> Any:
    schedule = _get(session, schedule_id)
    resume_schedule(session, schedule)
    services.audit.write(who, "schedule.resume", {"schedule_id": schedule_id})
    return ScheduleOut.of(schedule)


@router.delete("/{schedule_id}", status_code=204)
def delete(
    schedule_id: ScheduleId, session: SessionDep, services: ServicesDep, who: Operator
) -> Response:
    """Delete the schedule; scans it already started are kept."""
    schedule = _get(session, schedule_id)
    session.delete(schedule)
    session.commit()
    services.audit.write(who, "schedule.delete", {"schedule_id": schedule_id})
    return Response(status_code=204)
