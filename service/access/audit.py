"""The audit log writer: who did what (the store's `audit_log`), also as a JSON log line.

One writer for every part that acts on the rig or the data: the access routes, the manual
device moves, the scan runner, the schedules and the jobs' routes.

An entry is written with the storage retries of `service.store.write_retry`. Written before
an action (`record`), a failure stops the action: it did not happen (HTTP 503/507). Written
after an action that cannot be taken back (`record_done`: an e-stop, a status change), a
failure is logged (the JSON log line carries the entry) and the action still reports
success: it happened, and the caller is told so.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session

from service.access.roles import Principal
from service.store import scan_repository as repo
from service.store.write_retry import WRITE_RETRY, RetryPolicy, StorageFault, retry_storage

log = logging.getLogger(__name__)


class AuditLog:
    def __init__(self, sessions: Callable[[], Session], policy: RetryPolicy = WRITE_RETRY
                 ) -> None:
        """`policy`: the storage retries of an entry, the service's (as its runner's)."""
        self._sessions = sessions
        self._policy = policy

    def write(
        self, who: Principal | str, action: str, detail: dict[str, Any] | None = None,
        scan_id: int | None = None,
    ) -> None:
        """Blocking: one committed entry."""
        actor = who.name if isinstance(who, Principal) else who

        def add() -> None:
            with self._sessions() as session:
                repo.add_audit(session, actor, action, detail or {}, scan_id=scan_id)

        retry_storage(add, policy=self._policy, what=f"audit {action}")
        log.info("audit", extra={"actor": actor, "action": action, "detail": detail or {}})

    async def record(
        self, who: Principal | str, action: str, detail: dict[str, Any] | None = None,
        scan_id: int | None = None,
    ) -> None:
        """`write`, off the event loop."""
        await asyncio.to_thread(self.write, who, action, detail, scan_id)

    async def record_done(
        self, who: Principal | str, action: str, detail: dict[str, Any] | None = None,
        scan_id: int | None = None,
    ) -> bool:
        """`record` for an action that already happened: False (and an error log line with
        the entry) instead of raising when the database cannot take it."""
        try:
            await self.record(who, action, detail, scan_id)
            return True
        except StorageFault as fault:
            actor = who.name if isinstance(who, Principal) else who
            log.error("audit entry not stored: %s", fault,
                      extra={"actor": actor, "action": action, "detail": detail or {},
                             "scan_id": scan_id})
            return False
