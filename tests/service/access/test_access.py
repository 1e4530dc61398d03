"""Access control: the role matrix over every endpoint group, keys stored hashed, revocation,
the admin bootstrap and the `gonio keys` CLI."""

from __future__ import annotations

import hashlib
from typing import Any

from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select

from service.access.bootstrap import BOOTSTRAP_NAME, BadAdminKey, ensure_admin_key
from service.access.keys import create_key, lookup
from service.api.auth_rate_limit import FailedAuthLimiter
from service.cli.main import main as gonio
from service.store import scan_repository as repo
from service.store.access_models import ApiKey
from service.store.db import Database

RANK = {None: 0, "viewer": 1, "operator": 2, "admin": 3}

# Reads: any key, a viewer's included, may make them.
VIEWER_READS = (
    "/api/v1/scans",
    "/api/v1/scans/1",
    "/api/v1/scans/1/stokes",
    "/api/v1/scans/1/captures",
    "/api/v1/devices",
    "/api/v1/inversions",
    "/api/v1/inversions/1",
    "/api/v1/schedules",
    "/api/v1/control",
    "/api/v1/exports/scans/1/stokes",
    "/api/v1/exports/inversions/1",
    "/api/v1/model/materials",
)
# (method, path, body, least role needed). Bodies are minimal: a request that passes the
# access check may still fail later (404, 422, 503 without a rig); only 401/403 matter here.
MATRIX: list[tuple[str, str, Any, str]] = [
    *(("GET", path, None, "viewer") for path in VIEWER_READS),
    # state changes and motion
    ("POST", "/api/v1/scans", {"preset": "inversion-training"}, "operator"),
    ("POST", "/api/v1/plans/preview", {"preset": "inversion-training"}, "viewer"),
    ("POST", "/api/v1/scans/1/pause", None, "operator"),
    ("POST", "/api/v1/scans/1/resume", None, "operator"),
    ("POST", "/api/v1/scans/1/abort", None, "operator"),
    ("POST", "/api/v1/estop", None, "viewer"),  # anyone may stop the rig
    ("POST", "/api/v1/estop/release", None, "operator"),  # only an operator restarts it
    ("POST", "/api/v1/devices/incidence/move", {"deg": 10}, "operator"),
    ("POST", "/api/v1/devices/lctf/wavelength", {"nm": 600}, "operator"),
    ("POST", "/api/v1/devices/analyzer/turn", {"deg": 45}, "operator"),
    ("POST", "/api/v1/control/acquire", {"ttl_s": 60}, "operator"),
    ("POST", "/api/v1/control/release", None, "operator"),
    ("POST", "/api/v1/scans/1/inversions", {}, "operator"),
    ("POST", "/api/v1/inversions/batch", {"scan_ids": [1]}, "operator"),
    ("POST", "/api/v1/inversions/1/cancel", None, "operator"),
    ("POST", "/api/v1/schedules", {"name": "n", "scan": {"preset": "inversion-training"},
                                   "interval_s": 3600}, "operator"),
    ("POST", "/api/v1/schedules/1/pause", None, "operator"),
    ("DELETE", "/api/v1/schedules/1", None, "operator"),
    # key management
    ("GET", "/api/v1/keys", None, "admin"),
    ("POST", "/api/v1/keys", {"name": "new-key", "role": "viewer"}, "admin"),
    ("POST", "/api/v1/keys/999/revoke", None, "admin"),
]
PUBLIC = ["/healthz", "/metrics"]


def _call(client: TestClient, method: str, path: str, body: Any, key: str | None) -> int:
    headers = {"X-API-Key": key} if key is not None else {}
    return client.request(method, path, json=body, headers=headers).status_code


def test_role_matrix(api_app: FastAPI, api_keys: dict[str, str]) -> None:
    client = TestClient(api_app)  # no default key
    # A wrong key on every route, one address: past the failed-key limit it would be 429s
    # (tests/service/api/test_auth_rate_limit.py tests that limit).
    api_app.state.auth_limiter = FailedAuthLimiter(1_000_000, 60.0)
    wrong: list[str] = []
    for method, path, body, needed in MATRIX:
        for role in (None, "wrong", "viewer", "operator", "admin"):
            key = {None: None, "wrong": "gk_not-a-key"}.get(role, api_keys.get(role or ""))
            status = _call(client, method, path, body, key)
            if role in (None, "wrong"):
                expected = {401}
            elif RANK[role] < RANK[needed]:
                expected = {403}
            else:
                expected = None  # anything but 401/403
            ok = status not in (401, 403) if expected is None else status in expected
            if not ok:
                wrong.append(f"{method} {path} as {role}: {status}")
    assert not wrong, "\n".join(wrong)


def test_401_and_403_say_what_is_missing(api_app: FastAPI, api_keys: dict[str, str]) -> None:
    client = TestClient(api_app)
    r = client.get("/api/v1/scans")
    assert r.status_code == 401
    assert "X-API-Key" in r.json()["detail"]
    assert r.headers["www-authenticate"] == "X-API-Key"
    r = client.get("/api/v1/keys", headers={"X-API-Key": api_keys["operator"]})
    assert r.status_code == 403
    assert "admin" in r.json()["detail"] and "operator" in r.json()["detail"]


def test_public_endpoints_need_no_key(api_app: FastAPI) -> None:
    client = TestClient(api_app)
    for path in PUBLIC:
        assert client.get(path).status_code not in (401, 403), path


def test_keys_are_stored_hashed_and_shown_once(
    api_app: FastAPI, api_keys: dict[str, str], database: Database
) -> None:
    client = TestClient(api_app, headers={"X-API-Key": api_keys["admin"]})
    made = client.post("/api/v1/keys", json={"name": "alice", "role": "operator"}).json()
    key = made["key"]
    assert len(key) >= 40 and key.startswith(made["prefix"])
    with database.sessions() as session:
        row = session.scalars(select(ApiKey).where(ApiKey.name == "alice")).one()
        assert row.key_hash == hashlib.sha256(key.encode()).hexdigest()
        stored = [str(v) for v in vars(row).values()]
    assert key not in stored  # only the hash
    listing = client.get("/api/v1/keys").json()
    assert {k["name"] for k in listing} >= {"alice", "test-admin"}
    assert all("key" not in k for k in listing)
    assert client.get("/api/v1/scans", headers={"X-API-Key": key}).status_code == 200
    dup = client.post("/api/v1/keys", json={"name": "alice", "role": "viewer"})
    assert dup.status_code == 409
    bad = client.post("/api/v1/keys", json={"name": "bob", "role": "root"})
    assert bad.status_code == 422 and "role" in str(bad.json()["detail"])


def test_a_revoked_key_is_refused_at_once(
    api_app: FastAPI, api_keys: dict[str, str]
) -> None:
    admin = TestClient(api_app, headers={"X-API-Key": api_keys["admin"]})
    made = admin.post("/api/v1/keys", json={"name": "temp", "role": "viewer"}).json()
    headers = {"X-API-Key": made["key"]}
    assert admin.get("/api/v1/scans", headers=headers).status_code == 200  # now cached
    revoked = admin.post(f"/api/v1/keys/{made['id']}/revoke")
    assert revoked.status_code == 200 and revoked.json()["revoked"] is True
    assert admin.get("/api/v1/scans", headers=headers).status_code == 401


def test_bootstrap_makes_one_admin_key_only_on_an_empty_table(database: Database) -> None:
    shown: list[str] = []
    key = ensure_admin_key(database.sessions, None, emit=shown.append)
    assert key is not None and key in shown[0]
    with database.sessions() as session:
        principal = lookup(session, key)
    assert principal is not None and principal.name == BOOTSTRAP_NAME
    assert principal.role.name == "admin"
    assert ensure_admin_key(database.sessions, None, emit=shown.append) is None
    assert len(shown) == 1


def test_bootstrap_takes_gonio_admin_key(database: Database) -> None:
    chosen = "a-long-enough-admin-key-for-tests"
    assert ensure_admin_key(database.sessions, chosen, emit=lambda _t: None) == chosen
    with database.sessions() as session:
        assert lookup(session, chosen) is not None
        assert lookup(session, chosen + "x") is None
    try:
        ensure_admin_key(database.sessions, "short", emit=lambda _t: None)
    except BadAdminKey as exc:
        assert "20" in str(exc)
    else:
        raise AssertionError("a short GONIO_ADMIN_KEY was accepted")


def test_keys_cli_create_list_revoke(database: Database, database_url: str, capsys: Any
                                     ) -> None:
    # `database`: the service has created it (the CLI never makes a database of its own)
    assert gonio(["keys", "create", "--role", "operator", "--name", "carol",
                  "--database-url", database_url]) == 0
    key = capsys.readouterr().out.strip()
    assert key.startswith("gk_")
    assert gonio(["keys", "list", "--json", "--database-url", database_url]) == 0
    listed = capsys.readouterr().out
    assert '"carol"' in listed and key not in listed
    assert gonio(["keys", "revoke", "carol", "--database-url", database_url]) == 0
    from service.store.db import open_database

    db = open_database(database_url)
    try:
        with db.sessions() as session:
            assert lookup(session, key) is None
            _, info = create_key(session, "dave", "viewer")
            assert info.role == "viewer"
            actions = [(e.actor, e.action) for e in repo.audit_entries(session)]
        assert [a for _, a in actions[:2]] == ["key.revoke", "key.create"]
        assert all(actor.startswith("cli") for actor, _ in actions[:2])
    finally:
        db.dispose()
    assert gonio(["keys", "revoke", "nobody", "--database-url", database_url]) == 8
