"""Engine and session factory, and bringing the database to the code's Alembic head.

SQLite (the default, `<data_dir>/gonio.sqlite3`) runs in WAL mode so the API can read while
the runner writes, with a busy timeout instead of instant "database is locked" errors.
PostgreSQL is chosen by a `postgresql+psycopg://…` URL.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from alembic.util.exc import CommandError
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

import migrations
from service.errors import GonioError
from service.store.change_feed import ChangeFeed, watch_changes
from service.store.write_counter import WriteCounter

SQLITE_BUSY_TIMEOUT_MS = 30_000
SQLITE_FILE_NAME = "gonio.sqlite3"


class DatabaseError(GonioError, RuntimeError):
    """The database cannot be used by this version of the service."""


class DatabaseTooNew(DatabaseError):
    """The database was migrated by a newer version of the code than this one."""

    def __init__(self, found: str, head: str) -> None:
        super().__init__(
            f"the database is at Alembic revision {found!r}, which this code does not know "
            f"(its newest revision is {head!r}): it was written by a newer gonio. "
            "Upgrade gonio, or point DATABASE_URL at another database."
        )
        self.found = found
        self.head = head


@dataclass(frozen=True)
class Database:
    """What the service holds for its lifetime: the engine, a session factory, and the count
    of committed writes through it (`service.store.write_counter`)."""

    engine: Engine
    sessions: sessionmaker[Session]
    writes: WriteCounter = field(default_factory=WriteCounter)
    changes: ChangeFeed = field(init=False)

    def __post_init__(self) -> None:
        self.writes.watch(self.sessions)
        # Other processes' writes too (other rigs' services on the same database).
        object.__setattr__(self, "changes", watch_changes(self.engine, self.writes))

    def dispose(self) -> None:
        self.changes.stop()
        self.engine.dispose()


def default_database_url(data_dir: Path) -> str:
    return f"sqlite:///{(Path(data_dir) / SQLITE_FILE_NAME).resolve()}"


def sqlite_pragmas(dbapi_connection: Any, _record: Any = None, *, foreign_keys: bool = True
                   ) -> None:
    """Every SQLite connection's settings (a migration's has foreign keys off:
    `service.store.migration_lock`)."""
    cursor = dbapi_connection.cursor()
    # The timeout first: switching to WAL takes a lock too, and another process may hold the
    # database (a migration's exclusive transaction) for longer than sqlite3's 5 s default.
    cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    switch_to_wal(cursor)
    cursor.execute(f"PRAGMA foreign_keys={'ON' if foreign_keys else 'OFF'}")
    # FULL: with WAL every commit is synced to disk before it returns, so a point the API
    # reports as stored survives a power loss or a disk gone read-only (docs/recovery.md).
    cursor.execute("PRAGMA synchronous=FULL")
    cursor.close()


def switch_to_wal(cursor: Any, *, sleep: Callable[[float], None] = time.sleep) -> None:
    """Switch the database to WAL, retrying "database is locked" for the busy timeout.

    The switch needs an exclusive lock, and where two connections would deadlock on it (both
    reading a new database, both asking to switch) SQLite answers SQLITE_BUSY at once,
    without its busy handler: four services starting on one new file lost that race about
    once in twenty. WAL is kept in the file, so the first switch serves every later one.
    """
    deadline = time.monotonic() + SQLITE_BUSY_TIMEOUT_MS / 1000
    delay = 0.005
    while True:
        try:
            cursor.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) or time.monotonic() >= deadline:
                raise
        sleep(delay)
        delay = min(2 * delay, 0.1)


def make_engine(url: str) -> Engine:
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(
            url,
            connect_args={"timeout": SQLITE_BUSY_TIMEOUT_MS / 1000, "check_same_thread": False},
        )
        event.listen(engine, "connect", sqlite_pragmas)
        return engine
    return create_engine(url, pool_pre_ping=True)


def alembic_config(engine: Engine | None = None) -> Config:
    """Programmatic Alembic config: the scripts ship inside the `migrations` package."""
    config = Config()
    config.set_main_option("script_location", str(Path(migrations.__file__).parent))
    if engine is not None:
        config.attributes["engine"] = engine
    return config


def head_revision() -> str:
    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    assert head is not None, "migrations/versions holds no revision"
    return head


def current_revision(engine: Engine) -> str | None:
    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def check_not_newer(engine: Engine) -> None:
    """Raise DatabaseTooNew if the database's revision is unknown to this code."""
    script = ScriptDirectory.from_config(alembic_config())
    with engine.connect() as connection:
        found = MigrationContext.configure(connection).get_current_heads()
    for revision in found:
        try:
            known = script.get_revision(revision)
        except CommandError:
            known = None
        if known is None:
            raise DatabaseTooNew(revision, head_revision())


def upgrade_to_head(engine: Engine) -> None:
    check_not_newer(engine)
    command.upgrade(alembic_config(engine), "head")


def downgrade(engine: Engine, revision: str) -> None:
    command.downgrade(alembic_config(engine), revision)


def open_database(url: str, *, migrate: bool = True) -> Database:
    """Connect, bring the schema to head (refusing a newer database), return the factory."""
    engine = make_engine(url)
    try:
        if migrate:
            upgrade_to_head(engine)
        else:
            check_not_newer(engine)
    except BaseException:
        engine.dispose()
        raise
    return Database(engine=engine, sessions=sessionmaker(engine, expire_on_commit=False))
