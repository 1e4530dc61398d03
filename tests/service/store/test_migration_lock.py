"""Any number of services may start on one new database at once: the migration holds a
database-wide lock (a PostgreSQL advisory lock; SQLite's write lock, BEGIN EXCLUSIVE), so one
migrates and the others find the database at head. Without it two PostgreSQL services both
created `alembic_version` and one died with UniqueViolation on pg_type_typname_nsp_index.

Processes, as services are (Alembic's `context` is one per process: threads would share it).
"""

from __future__ import annotations

import sqlite3
import subprocess
import sys

import pytest
from sqlalchemy import inspect

from service.store.db import (
    SQLITE_BUSY_TIMEOUT_MS,
    current_revision,
    head_revision,
    make_engine,
    sqlite_pragmas,
    switch_to_wal,
)
from tests.service.store.populated import SCAN_TABLES

SERVICES = 4
# Imports first, then "ready", then the migration once the parent says go (a line on stdin),
# so every process migrates at the same moment.
MIGRATE = """
import sys
from service.store.db import make_engine, upgrade_to_head
engine = make_engine(sys.argv[1])
print("ready", flush=True)
sys.stdin.readline()
upgrade_to_head(engine)
"""


def test_services_migrating_one_new_database_at_once_all_succeed(database_url: str) -> None:
    services = [subprocess.Popen([sys.executable, "-c", MIGRATE, database_url],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
                for _ in range(SERVICES)]
    try:
        for p in services:
            assert p.stdout is not None and p.stdout.readline().strip() == "ready"
        for p in services:  # go, all together
            assert p.stdin is not None
            p.stdin.write("go\n")
            p.stdin.flush()
        failures = []
        for p in services:
            _, err = p.communicate(timeout=120)
            if p.returncode != 0:
                failures.append(err.strip().splitlines()[-1:])
        assert failures == []
    finally:
        for p in services:
            if p.poll() is None:
                p.kill()
    engine = make_engine(database_url)
    try:
        assert current_revision(engine) == head_revision()
        assert set(inspect(engine).get_table_names()) >= SCAN_TABLES
    finally:
        engine.dispose()


def test_a_connection_waits_for_a_held_database_before_it_asks_for_wal() -> None:
    # Switching to WAL takes a lock: asked before the busy timeout is set, it waits only
    # sqlite3's 5 s default for a migration another process holds (seen failing at load).
    executed: list[str] = []

    class Recording:
        def cursor(self) -> Recording:
            return self

        def execute(self, sql: str) -> None:
            executed.append(sql)

        def close(self) -> None:
            pass

    sqlite_pragmas(Recording())
    wal = executed.index("PRAGMA journal_mode=WAL")
    assert executed[:wal] == [f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}"]


def test_a_wal_switch_refused_as_locked_is_retried_and_other_errors_are_not() -> None:
    # SQLite refuses the switch at once, without its busy handler, where two connections
    # would deadlock on it; a lost race must wait and retry, not fail the service's start.
    class Refusing:
        def __init__(self, refusals: int, message: str) -> None:
            self.refusals, self.message, self.tries = refusals, message, 0

        def execute(self, sql: str) -> None:
            assert sql == "PRAGMA journal_mode=WAL"
            self.tries += 1
            if self.tries <= self.refusals:
                raise sqlite3.OperationalError(self.message)

    waits: list[float] = []
    locked = Refusing(3, "database is locked")
    switch_to_wal(locked, sleep=waits.append)
    assert locked.tries == 4 and len(waits) == 3 and waits == sorted(waits)
    broken = Refusing(1, "disk I/O error")
    with pytest.raises(sqlite3.OperationalError, match="disk I/O error"):
        switch_to_wal(broken, sleep=waits.append)
    assert broken.tries == 1
