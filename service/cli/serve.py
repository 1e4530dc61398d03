"""`gonio serve`: the scan service on uvicorn, one worker process that owns the rig.

Only one process may drive a rig: `serve` takes an exclusive `fcntl.flock` on
`<data dir>/gonio.lock` before it opens anything and holds it until it exits (the kernel
drops it even after kill -9). A second `serve` on the same data directory is refused with a
message naming the holder's pid and exit status 3. Settings that cannot work (a
`GONIO_ADMIN_KEY` shorter than 20 characters, a malformed `GONIO_…` value) are refused
before that with a message and exit status 78 (EX_CONFIG), never the lock's 3.

A rig also has a name (`--rig-id`, `GONIO_RIG_ID`, default `rig-1`) and a lease in the
database (`service.store.rig_lease`): `serve` takes it before it loads the app, so a second
service for a rig that a live one drives on the same database — another host, another data
directory — is refused with a message naming the holder and exit status 4.

A clean stop on SIGTERM or SIGINT (the lifespan's shutdown complete) exits 0: uvicorn would
raise the signal again once it is done, and the process would end 143 / 130 as if killed.
"""

from __future__ import annotations

import argparse
import fcntl
import math
import os
import sys
from pathlib import Path
from typing import IO, Any

from service.cli.arguments import given
from service.errors import GonioError

# Imports inside `run`: `gonio --help` starts without the service, and only the process
# that holds the data folder's lock loads the app (and touches the database or devices).

LOCK_FILE_NAME = "gonio.lock"
EXIT_LOCKED = 3
EXIT_BAD_SETTINGS = 78  # sysexits' EX_CONFIG
EXIT_RIG_HELD = 4
# The app's start failed for a reason of its own (e.g. the database cannot be reached): not
# uvicorn's 3, which would read as EXIT_LOCKED.
EXIT_START_FAILED = 1


class RigLocked(GonioError, RuntimeError):
    pass


def acquire_rig_lock(data_dir: Path) -> IO[str]:
    """The open, locked lock file (keep it open for the process's life), or RigLocked."""
    data_dir.mkdir(parents=True, exist_ok=True)
    path = data_dir / LOCK_FILE_NAME
    handle = open(path, "a+", encoding="utf-8")  # noqa: SIM115 - held for the process's life
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "unknown"
        handle.close()
        raise RigLocked(
            f"another gonio serve (pid {holder}) already owns the rig for data directory "
            f"{data_dir}: one worker process owns the rig. Stop it first, or use another "
            "--data-dir."
        ) from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"{os.getpid()}\n")
    handle.flush()
    return handle


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the scan service (one worker owns the rig)")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    p.add_argument("--data-dir", type=Path, default=None,
                   help="data folder: SQLite database, frames, lock (default GONIO_DATA_DIR "
                   "or ./data)")
    p.add_argument("--rig-id", default=None,
                   help="this rig's name on a shared database (default GONIO_RIG_ID or "
                   "rig-1); one live service per rig id")
    p.add_argument("--rig", type=Path, default=None,
                   help="rig configuration file (YAML/JSON); default GONIO_RIG or the "
                   "simulated rig")
    p.add_argument("--sim-speed", type=float, default=math.inf,
                   help="simulated rig only: simulated seconds per real second "
                   "(default inf: as fast as possible; 1 for real time)")
    p.add_argument("--log-level", default="info", help="uvicorn log level")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from service.access.bootstrap import MIN_ADMIN_KEY_LENGTH
    from service.settings import Settings, settings_error_text

    overrides = given(args, data_dir="data_dir", rig_config="rig", rig_id="rig_id")
    try:
        settings = Settings(**overrides)  # type: ignore[arg-type]
    except ValidationError as exc:
        print(f"gonio serve: bad settings: {settings_error_text(exc)}", file=sys.stderr)
        return EXIT_BAD_SETTINGS
    if settings.admin_key is not None and len(settings.admin_key) < MIN_ADMIN_KEY_LENGTH:
        print(f"gonio serve: GONIO_ADMIN_KEY must be at least {MIN_ADMIN_KEY_LENGTH} "
              f"characters long (it has {len(settings.admin_key)})", file=sys.stderr)
        return EXIT_BAD_SETTINGS
    try:
        lock = acquire_rig_lock(Path(settings.data_dir))
    except RigLocked as exc:
        print(f"gonio serve: {exc}", file=sys.stderr)
        return EXIT_LOCKED
    from service.store.rig_lease import RigHeld

    try:
        lease = hold_rig_lease(settings, f"http://{args.host}:{args.port}")
    except RigHeld as exc:
        lock.close()
        print(f"gonio serve: {exc}", file=sys.stderr)
        return EXIT_RIG_HELD
    # Only the lock holder loads the app (and touches the database or the devices).
    from service.app import create_app
    from service.cli.http_server import limit_repeated_log_lines, run_server
    from service.rig import build_rig
    from service.rig_config import RigConfig

    speed = args.sim_speed

    def rig_factory(config: RigConfig):  # type: ignore[no-untyped-def]
        return build_rig(config, sim_speed=speed)

    app = create_app(settings, check_hosts=True, rig_factory=rig_factory, rig_lease=lease)
    from service.metrics import configure_logging

    # Structured logs (JSON lines unless GONIO_JSON_LOGS=false), uvicorn's included.
    configure_logging(settings.json_logs, level=args.log_level.upper())
    limit_repeated_log_lines()
    # The rig's worker thread, the twins and the request threads share one GIL; with the
    # default 5 ms switch interval a thread woken by a device reply or a request can wait a
    # whole interval for it. 0.5 ms keeps both the scan and the API responsive.
    sys.setswitchinterval(0.0005)
    try:
        # One worker, in this process: the rig and its runner live here. Timeouts, the
        # connection cap and the event streams' end at shutdown: service.cli.http_server.
        started = run_server(app, settings, host=args.host, port=args.port,
                             log_level=args.log_level)
    finally:
        lease.release()  # the runtime released it already on a clean stop; a no-op then
        lock.close()
    return 0 if started else EXIT_START_FAILED


def hold_rig_lease(settings: Any, url: str) -> Any:
    """The rig's lease, held (heartbeat running) before the app loads; `RigHeld` if a live
    service has it. Opens (and migrates) the database once for it."""
    from sqlalchemy.orm import sessionmaker

    from service.rig_lease_keeper import RigLeaseKeeper
    from service.store.db import default_database_url, make_engine, upgrade_to_head

    # A bare engine (no write counter, no change feed): the heartbeat needs nothing else.
    engine = make_engine(settings.database_url or default_database_url(Path(settings.data_dir)))
    try:
        upgrade_to_head(engine)
        keeper = RigLeaseKeeper(sessionmaker(engine), settings.rig_id,
                                lease_s=settings.rig_lease_s, url=url,
                                simulated=settings.rig_config is None)
        keeper.acquire()
    except BaseException:
        engine.dispose()
        raise
    return keeper
