"""A second writer at the worst moment: its commit lands after a write has read the row and
before that write's own UPDATE — what another thread or another service may do.

`with commit_before_update(engine, "scans", statement) as race:` runs `statement` on another
connection, committed, just before the first UPDATE of the table through `engine`;
`race.fired` says it happened, so a test knows its race really ran.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Engine, Executable, event


@dataclass
class Race:
    fired: bool = False


@contextmanager
def commit_before_update(engine: Engine, table: str, statement: Executable) -> Iterator[Race]:
    race = Race()
    prefix = f"UPDATE {table.upper()}"

    def other_writer_first(conn: Any, cursor: Any, sql: str, *args: Any) -> None:
        if not race.fired and sql.lstrip().upper().startswith(prefix):
            race.fired = True
            with engine.begin() as other:
                other.execute(statement)

    event.listen(engine, "before_cursor_execute", other_writer_first)
    try:
        yield race
    finally:
        event.remove(engine, "before_cursor_execute", other_writer_first)
