"""What one service process owns while it runs: the database, the rig, the event bus, the runner.

Start order (the lifespan of `service.app.create_app`): open the database and bring it to the
Alembic head (refusing a newer one), hold the rig's lease (one live service per rig id on a
database), make the first admin key if there is none, build the rig (the twins by default),
mark this rig's scans left `running` by a dead process as `interrupted`, start the runner and
the reconnect task. A device that does not answer does not stop the start: the service runs
degraded (`Rig.unreachable()`: the device and why; `/healthz` 503 naming it, scans refused
with 409) and the reconnect task opens it once it answers (`service.device_link`). Stop
reverses it: the runner is cancelled (a point being stored finishes its transaction or
rolls back whole), the rig is closed, the lease released, the engine disposed. The app's lifespan
(`service.app`) starts it and hands it to the routes inside `service.api.services.Services`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivers.errors import DeviceUnreachable
from service.access.audit import AuditLog
from service.access.bootstrap import ensure_admin_key
from service.device_link import keep_connecting
from service.device_state import DeviceState
from service.events import DeviceStateChanged, EventBus, ScanStatusChanged
from service.rig import Rig, build_rig
from service.rig_config import RigConfig, load_rig_config
from service.rig_lease_keeper import RigLeaseKeeper
from service.runner import Runner, build_runner
from service.settings import Settings
from service.store import scan_repository as repo
from service.store.db import Database, default_database_url, open_database
from service.store.write_retry import WRITE_RETRY

log = logging.getLogger(__name__)


@dataclass
class Runtime:
    settings: Settings
    rig_config: RigConfig
    db: Database
    rig: Rig
    bus: EventBus
    runner: Runner
    interrupted_at_start: list[int]
    # The one audit writer of the service (its routes' and its runner's), with the runner's
    # storage retries.
    audit: AuditLog
    # Device state known without asking the busy rig (service.device_state).
    devices: DeviceState = field(default_factory=DeviceState)
    lease: RigLeaseKeeper | None = None
    reconnect: asyncio.Task[None] | None = None  # service.device_link.keep_connecting

    @property
    def rig_id(self) -> str:
        return self.settings.rig_id


RigFactory = Callable[[RigConfig], Rig]


def filter_range_of(rig: Rig) -> tuple[float, float]:
    """The filter's own tuning range, nm (cached by the driver at connect); the configured
    one while the filter is unreachable."""
    try:
        low, high = rig.filter.wavelength_range
    except DeviceUnreachable:
        if rig.nominal_filter_range_nm is None:
            raise
        return rig.nominal_filter_range_nm
    return (float(low), float(high))


Admission = Callable[[str], str | None]


def device_admission(rig: Rig, then: Admission | None = None) -> Admission:
    """For the runner (`Runner.admits`): no scan starts while a device of the rig is
    unreachable — it stays queued, its reason naming the device — else `then`'s answer (the
    control lock's, `service.access.scan_admission`). A scan can be queued while a device is
    out only past `POST /api/v1/scans`' own refusal: by a schedule, or another rig's service."""

    def admits(created_by: str) -> str | None:
        unreachable = rig.unreachable()
        if unreachable:
            return "waiting for " + "; ".join(
                f"{name} to answer ({reason})" for name, reason in sorted(unreachable.items()))
        return then(created_by) if then is not None else None

    return admits


def _default_rig(settings: Settings) -> RigFactory:
    return lambda config: build_rig(config, sim_speed=math.inf,
                                    backoff=settings.device_backoff())


async def start_runtime(
    settings: Settings, *, rig_factory: RigFactory | None = None,
    rig_lease: RigLeaseKeeper | None = None, **runner_kwargs: Any
) -> Runtime:
    """`rig_lease`: the rig's lease, already held (`gonio serve` takes it before it loads the
    app); without one the runtime acquires it here (`RigHeld` if a live service has it)."""
    data_dir = Path(settings.data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    url = settings.database_url or default_database_url(data_dir)
    db = await asyncio.to_thread(open_database, url)
    lease = rig_lease
    try:
        if lease is None:
            lease = RigLeaseKeeper(db.sessions, settings.rig_id, lease_s=settings.rig_lease_s)
            await asyncio.to_thread(lease.acquire)
        await asyncio.to_thread(ensure_admin_key, db.sessions, settings.admin_key)
        rig_config = load_rig_config(settings.rig_config)
        rig = await asyncio.to_thread(rig_factory or _default_rig(settings), rig_config)
    except BaseException:
        if lease is not None and rig_lease is None:
            lease.release()
        db.dispose()
        raise
    bus = EventBus(asyncio.get_running_loop())

    def mark() -> list[int]:
        with db.sessions() as session:
            return repo.mark_running_interrupted(session, rig_id=settings.rig_id)

    interrupted = await asyncio.to_thread(mark)
    for scan_id in interrupted:
        bus.publish(ScanStatusChanged(scan_id=scan_id, status="interrupted",
                                      reason="the service stopped while the scan was running"))
    cam = rig_config.camera
    runner_kwargs.setdefault("exposure_limits_us", (cam.exposure_min_us, cam.exposure_max_us))
    runner_kwargs.setdefault("lease_held", lambda: lease.held)
    # No scan starts while a device is unreachable; then the control lock's rule (operations).
    runner_kwargs["admits"] = device_admission(rig, runner_kwargs.get("admits"))
    audit = AuditLog(db.sessions, runner_kwargs.get("write_policy", WRITE_RETRY))
    runner = build_runner(rig, db, bus, data_dir=data_dir, rig_id=settings.rig_id,
                          audit=audit, **runner_kwargs)
    runner.start()

    def connected(name: str) -> None:
        bus.publish(DeviceStateChanged(device=name, state="reachable"))
        runner.control.notify()  # a scan held back for this device may start now

    reconnect = asyncio.create_task(keep_connecting(
        rig.links, rig.call, connected, poll_s=settings.device_reconnect_s))
    log.info("service started: %s, rig %s (%s), interrupted scans %s", url, settings.rig_id,
             "simulated" if rig.simulated else "hardware", interrupted)
    if rig.unreachable():
        log.warning("started degraded: unreachable %s", rig.unreachable())
    return Runtime(settings, rig_config, db, rig, bus, runner, interrupted, audit,
                   lease=lease, reconnect=reconnect)


async def stop_runtime(rt: Runtime) -> None:
    if rt.reconnect is not None:
        rt.reconnect.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await rt.reconnect
    await rt.runner.stop()
    await asyncio.to_thread(rt.rig.close)
    if rt.lease is not None:
        await asyncio.to_thread(rt.lease.release)
    rt.db.dispose()
