"""Which queued scans may start while someone holds the control lock.

The lock claims the whole rig, scans included: while a key holds it, only that key's scans
start; another key's scan waits in the queue (it stays `queued`, its `reason` says why) and
starts once the lock is released or lapses. Schedules do the same from their side: they
queue nothing while the lock is held (`service.schedules`).
"""

from __future__ import annotations

from collections.abc import Callable
from datetime import UTC, datetime

from service.access.control_lock import ControlLock


def lock_admission(lock: ControlLock) -> Callable[[str], str | None]:
    """For the runner: given a scan's `created_by`, None if it may start now, else why not."""

    def admits(created_by: str) -> str | None:
        holder = lock.holder()
        if holder is None or holder.name == created_by:
            return None
        until = datetime.fromtimestamp(holder.expires_at, UTC).isoformat(timespec="seconds")
        return (f"waiting for the control lock: held by {holder.name!r} until {until}; "
                "starts when it is released or lapses")

    return admits
