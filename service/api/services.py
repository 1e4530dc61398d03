"""What the routes reach, as one typed object: `app.state.services`, set by the lifespan.

Routes get it through `service.api.deps` (`ServicesDep`, 503 before the service started);
the parts that only a full start brings (the rig runtime, the job queue) are asked for by
name (`running()`, `job_queue()`), each a 503 while it is not there. An app built for the
store alone (tests of the plan and read routes) carries a database and a rig configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from service.access.audit import AuditLog
from service.access.control_lock import ControlLock
from service.access.keys import KeyVerifier
from service.api.read_cache import ReadCache
from service.errors import NotReady
from service.jobs.job_queue import JobQueue
from service.rig_config import RigConfig
from service.runtime import Runtime, filter_range_of
from service.store.db import Database
from service.store.rig_models import DEFAULT_RIG_ID


@dataclass
class Services:
    db: Database
    rig_config: RigConfig
    keys: KeyVerifier
    audit: AuditLog
    control_lock: ControlLock = field(default_factory=ControlLock)
    read_cache: ReadCache = field(default_factory=ReadCache)
    runtime: Runtime | None = None
    jobs: JobQueue | None = None

    @classmethod
    def of(
        cls, db: Database, rig_config: RigConfig, *, runtime: Runtime | None = None,
        jobs: JobQueue | None = None, control_lock: ControlLock | None = None,
    ) -> Services:
        return cls(
            db=db, rig_config=rig_config, keys=KeyVerifier(db.sessions),
            audit=runtime.audit if runtime is not None else AuditLog(db.sessions),
            control_lock=control_lock or ControlLock(),
            runtime=runtime, jobs=jobs,
        )

    @property
    def rig_id(self) -> str:
        """This service's rig (the default rig in an app built for the store alone)."""
        return self.runtime.rig_id if self.runtime is not None else DEFAULT_RIG_ID

    def running(self) -> Runtime:
        """The rig runtime (rig, event bus, runner)."""
        if self.runtime is None:
            raise NotReady("the rig runtime is not running")
        return self.runtime

    def job_queue(self) -> JobQueue:
        if self.jobs is None:
            raise NotReady("the job queue is not running")
        return self.jobs

    def filter_range(self) -> tuple[float, float]:
        """The filter's own reported range when the rig is up, else the configured one."""
        if self.runtime is not None:
            return filter_range_of(self.runtime.rig)
        return self.rig_config.lctf.nominal_range_nm
