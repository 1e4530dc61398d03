"""Schedules: due times (cron and interval), the busy-rig rule (queued, not dropped or
doubled), pause/resume, persistence across a restart, and the HTTP API with the live loop."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy.orm import Session

from service.schedules import (
    ScheduleError,
    ScheduleRunner,
    check_timing,
    create_schedule,
    next_due,
    resume_schedule,
)
from service.store import scan_repository as repo
from service.store.db import Database, open_database
from service.store.scan_models import Scan, ScanStatus
from service.store.schedule_models import Schedule
from tests.service.ops_app import start_app, wait_until

T0 = datetime(2026, 12, 14, 10, 0, tzinfo=UTC)
REQUEST = {"preset": "inversion-training"}


def at(seconds: float) -> datetime:
    return T0 + timedelta(seconds=seconds)


def test_due_times() -> None:
    after = datetime(2026, 12, 14, 6, 0, tzinfo=UTC)
    assert next_due("0 3 * * *", None, after) == datetime(2026, 12, 15, 3, 0, tzinfo=UTC)
    assert next_due("*/15 * * * *", None, datetime(2026, 12, 14, 10, 7, tzinfo=UTC)) == \
        datetime(2026, 12, 14, 10, 15, tzinfo=UTC)
    # Intervals count from the anchor, not from whenever the poll happened to run.
    assert next_due(None, 600, at(25 * 60), anchor=T0) == at(30 * 60)
    assert next_due(None, 600, at(600), anchor=T0) == at(1200)  # strictly after
    with pytest.raises(ScheduleError):
        check_timing("61 * * * *", None)
    with pytest.raises(ScheduleError):
        check_timing("0 3 * * *", 600)
    with pytest.raises(ScheduleError):
        check_timing(None, 1)


class FakeSubmit:
    """Stores a queued scan like the real submitter; counts calls."""

    def __init__(self, fail: str | None = None) -> None:
        self.calls: list[str] = []
        self.fail = fail

    def __call__(self, session: Session, body: dict[str, Any], actor: str) -> int:
        self.calls.append(actor)
        if self.fail:
            raise ValueError(self.fail)
        point = repo.PlannedPoint(theta_i=50, theta_r=0, phi=180, wavelength_nm=600, visit_index=0)
        scan = repo.create_scan(session, sample_name="pp", material="polypropylene",
                                plan=body, points=[point], rig_config={}, actor=actor)
        return scan.id


def set_status(db: Database, scan_id: int, status: ScanStatus) -> None:
    with db.sessions() as session:
        session.get(Scan, scan_id).status = status
        session.commit()


def schedule_row(db: Database, schedule_id: int) -> Schedule:
    with db.sessions() as session:
        return session.get(Schedule, schedule_id)


def add_schedule(db: Database, **kwargs: Any) -> int:
    with db.sessions() as session:
        s = create_schedule(session, name="nightly", scan_request=REQUEST, actor="alice",
                            now=T0, **kwargs)
        return s.id


def test_a_run_due_while_the_rig_is_busy_waits_and_is_not_doubled(database: Database) -> None:
    submit = FakeSubmit()
    runner = ScheduleRunner(database.sessions, submit)
    sid = add_schedule(database, cron=None, interval_s=600, start_at=T0)

    assert runner.tick(at(-1)) == []
    [first] = runner.tick(T0)
    assert schedule_row(database, sid).next_run_at.replace(tzinfo=UTC) == at(600)
    set_status(database, first, ScanStatus.running)

    assert runner.tick(at(600)) == []  # due, but its own scan still runs
    row = schedule_row(database, sid)
    assert row.pending and row.next_run_at.replace(tzinfo=UTC) == at(1200)
    assert runner.tick(at(1300)) == []  # a second period passes: still one pending run
    row = schedule_row(database, sid)
    assert row.pending and row.next_run_at.replace(tzinfo=UTC) == at(1800)

    set_status(database, first, ScanStatus.completed)
    [second] = runner.tick(at(1301))
    assert runner.tick(at(1302)) == []
    row = schedule_row(database, sid)
    assert (row.runs, row.pending, row.last_scan_id) == (2, False, second)
    assert submit.calls == ["schedule:nightly", "schedule:nightly"]


def test_another_scan_on_the_rig_delays_the_run(database: Database) -> None:
    runner = ScheduleRunner(database.sessions, FakeSubmit())
    with database.sessions() as session:
        other = FakeSubmit()(session, {}, "bob")  # somebody else's queued scan
    add_schedule(database, cron="0 3 * * *", interval_s=None)
    due = datetime(2026, 12, 15, 3, 0, tzinfo=UTC)
    assert runner.tick(due) == []
    set_status(database, other, ScanStatus.completed)
    assert len(runner.tick(due + timedelta(minutes=5))) == 1


def test_paused_schedules_do_not_run_and_resume_does_not_catch_up(database: Database) -> None:
    runner = ScheduleRunner(database.sessions, FakeSubmit())
    sid = add_schedule(database, cron=None, interval_s=600, start_at=T0, paused=True)
    assert runner.tick(at(5000)) == []
    with database.sessions() as session:
        resume_schedule(session, session.get(Schedule, sid), now=at(5000))
    row = schedule_row(database, sid)
    assert not row.paused and row.next_run_at.replace(tzinfo=UTC) == at(5400)
    assert runner.tick(at(5001)) == []
    assert len(runner.tick(at(5400))) == 1


def test_schedules_survive_a_restart(database_url: str) -> None:
    first = open_database(database_url)
    try:
        add_schedule(first, cron=None, interval_s=600, start_at=T0)
    finally:
        first.dispose()
    again = open_database(database_url)  # a new process's view of the same database
    try:
        assert len(ScheduleRunner(again.sessions, FakeSubmit()).tick(at(10))) == 1
    finally:
        again.dispose()


def test_a_plan_that_no_longer_fits_is_reported_not_retried_every_second(
    database: Database,
) -> None:
    submit = FakeSubmit(fail="theta_i=70 is outside the allowed range [-60, 60]")
    runner = ScheduleRunner(database.sessions, submit)
    sid = add_schedule(database, cron=None, interval_s=600, start_at=T0)
    assert runner.tick(T0) == [] and runner.tick(at(1)) == []
    row = schedule_row(database, sid)
    assert "outside the allowed range" in row.last_error and not row.pending
    assert len(submit.calls) == 1


def test_schedules_over_http_and_the_live_loop(tmp_path: Path, database_url: str) -> None:
    with start_app(tmp_path, database_url) as client:
        body = {"name": "hourly", "scan": {"preset": "inversion-training"}, "interval_s": 3600}
        made = client.post("/api/v1/schedules", json=body)
        assert made.status_code == 201, made.text
        assert made.json()["next_run_at"].endswith(("Z", "+00:00"))  # UTC, never naive
        first_due = datetime.fromisoformat(made.json()["next_run_at"])
        assert first_due.replace(tzinfo=UTC) > datetime.now(UTC) + timedelta(minutes=59)

        bad = [
            ({**body, "interval_s": None, "cron": "every day"}, "cron"),
            ({**body, "cron": "0 3 * * *"}, "cron"),
            ({**body, "interval_s": 1}, "interval_s"),
            # found by the API fuzzer: 8,000 years overflowed datetime (a 500)
            ({**body, "interval_s": 251604144337.0}, "interval_s"),
            ({**body, "scan": {"grid": {"theta_i": [70], "theta_r": [0], "phi": [180],
                                        "wavelength_nm": [600]}}}, "theta_i"),
        ]
        for payload, field in bad:
            r = client.post("/api/v1/schedules", json=payload)
            assert r.status_code == 422 and field in str(r.json()["detail"]), (field, r.text)

        sid = made.json()["id"]
        assert client.post(f"/api/v1/schedules/{sid}/pause").json()["paused"] is True
        assert client.post(f"/api/v1/schedules/{sid}/resume").json()["paused"] is False
        assert client.delete(f"/api/v1/schedules/{sid}").status_code == 204
        assert client.get(f"/api/v1/schedules/{sid}").status_code == 404

        past = datetime.now(UTC) - timedelta(seconds=1)
        now_body = {**body, "name": "now", "start_at": past.isoformat()}
        sid = client.post("/api/v1/schedules", json=now_body).json()["id"]
        row = wait_until(lambda: client.get(f"/api/v1/schedules/{sid}").json(),
                         lambda s: s["runs"] == 1, "the schedule's first run", polls=1500)
        scan = client.get(f"/api/v1/scans/{row['last_scan_id']}").json()
        assert scan["created_by"] == "schedule:now"
        assert datetime.fromisoformat(row["next_run_at"]).replace(tzinfo=UTC) > past
        assert [s["name"] for s in client.get("/api/v1/schedules").json()] == ["now"]


def test_an_operator_holding_the_control_lock_delays_the_run(database: Database) -> None:
    claimed = [True]
    runner = ScheduleRunner(database.sessions, FakeSubmit(), rig_claimed=lambda: claimed[0])
    add_schedule(database, cron=None, interval_s=600, start_at=T0)
    assert runner.tick(T0) == []
    claimed[0] = False
    assert len(runner.tick(at(1))) == 1


def test_a_scheduled_run_keeps_a_stored_samples_material(session: Session) -> None:
    """Schedules queue scans through the same submit_scan as the API, with its rules."""
    from service.plans.validation import PlanError
    from service.rig_config import RigConfig
    from service.schedules import plan_submitter

    rig = RigConfig()
    submit = plan_submitter(rig, lambda: rig.lctf.nominal_range_nm)
    point = repo.PlannedPoint(theta_i=50, theta_r=0, phi=180, wavelength_nm=600, visit_index=0)
    repo.create_scan(session, sample_name="plate-1", material="iron", plan={},
                     points=[point], rig_config={})
    scan_id = submit(session, {"preset": "azimuth", "sample": {"name": "plate-1"}}, "schedule:x")
    scan = repo.get_scan(session, scan_id)
    assert scan.sample.material == "iron" and scan.plan["material"] == "iron"
    with pytest.raises(PlanError, match="iron"):
        submit(session, {"preset": "azimuth",
                         "sample": {"name": "plate-1", "material": "alumina_99"}}, "schedule:x")
