"""The runner's claim of its next scan: atomic, so no scan is ever taken by two runners.

Many services (one per rig) share one database. A runner takes only its own rig's scans, and
takes one with a conditional `UPDATE … WHERE id = ? AND status = 'queued'`: of two claims of
the same row only one sees a row count of 1. On PostgreSQL the candidate is read with
`FOR UPDATE SKIP LOCKED`, so a concurrent claimer skips a row another one is claiming instead
of waiting for it; SQLite omits that clause and serialises writers itself.
"""

from __future__ import annotations

from collections.abc import Callable

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session, lazyload

from service.store.scan_models import Scan, utc_now
from service.store.scan_states import TRANSITIONS, ScanCommand

# A claim that lost a race looks at the next candidate; a few rounds are plenty with one
# runner per rig (a race can only be with a stray process of the same rig).
CLAIM_ROUNDS = 3
# How far down the queue a claim looks for a scan the control lock lets start.
QUEUE_LOOKAHEAD = 100


def claim_next_scan(
    session: Session, rig_id: str, admit: Callable[[Scan], bool] | None = None
) -> Scan | None:
    """Set the rig's oldest queued scan that `admit` lets start (all, without it) `running`
    and return it, or None. A scan `admit` refuses stays queued, where it was."""
    start = TRANSITIONS[ScanCommand.start]
    for _ in range(CLAIM_ROUNDS):
        try:
            queue = session.scalars(
                select(Scan)
                .where(Scan.rig_id == rig_id, Scan.status.in_(start.sources))
                .order_by(Scan.id)
                .limit(QUEUE_LOOKAHEAD)
                # No eager join of the sample: PostgreSQL refuses FOR UPDATE on the
                # nullable side of the outer join it would add.
                .options(lazyload(Scan.sample))
                .with_for_update(skip_locked=True)
            ).all()
            candidate = next((s.id for s in queue if admit is None or admit(s)), None)
            if candidate is None:
                session.commit()
                return None
            now = utc_now()
            claimed = session.execute(
                update(Scan)
                .where(Scan.id == candidate, Scan.status.in_(start.sources))
                .values(status=start.target, reason=None, updated_at=now,
                        started_at=func.coalesce(Scan.started_at, now))
                .execution_options(synchronize_session=False)
            ).rowcount
            session.commit()
        except BaseException:
            session.rollback()
            raise
        if claimed == 1:
            return session.get(Scan, candidate, populate_existing=True)
    return None
