"""Faults on demand on the simulated rig: from the rig configuration (`sim.faults`) and live
through `PUT /api/v1/sim/faults`, end to end with scans that lose nothing (SQLite, and
PostgreSQL when TEST_DATABASE_URL is set)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import Settings
from tests.service.rig_fakes import fake_rig
from tests.service.test_e2e_scan import ADMIN_KEY, CONTROL_GRID, submit, wait_for

KINDS = {"drop", "corrupt", "error", "alarm", "stall", "frame_timeout"}
TWINS = {"lctf", "analyzer", "stages", "camera"}


def start(tmp_path: Path, database_url: str, rig: dict[str, Any] | None = None,
          **kwargs: Any) -> TestClient:
    path = None
    if rig is not None:
        path = tmp_path / "rig.json"
        path.write_text(json.dumps(rig))
    settings = Settings(data_dir=tmp_path / "data", database_url=database_url,
                        admin_key=ADMIN_KEY, rig_config=path)
    return TestClient(create_app(settings, idle_poll_s=0.05, **kwargs),
                      headers={"X-API-Key": ADMIN_KEY})


def assert_whole(api: TestClient, scan_id: int) -> None:
    scan = wait_for(api, scan_id, {"completed", "paused", "failed"})
    assert scan["status"] == "completed", scan
    rows = api.get(f"/api/v1/scans/{scan_id}/stokes").json()
    assert len(rows) == scan["points"]["done"] == 16
    assert len({(r["theta_i"], r["theta_r"], r["phi"]) for r in rows}) == 16


def test_rates_from_the_rig_configuration_inject_and_nothing_is_lost(
    tmp_path: Path, database_url: str
) -> None:
    rig = {"sim": {"seed": 7, "faults": {"stages": {"corrupt": 0.05},
                                         "camera": {"frame_timeout": 0.03},
                                         "lctf": {"drop": 0.05}}}}
    with start(tmp_path, database_url, rig) as api:
        table = api.get("/api/v1/sim/faults").json()
        assert table["seed"] == 7
        assert set(table["rates"]) == TWINS and set(table["rates"]["stages"]) == KINDS
        assert table["rates"]["stages"]["corrupt"] == 0.05
        assert table["rates"]["camera"]["frame_timeout"] == 0.03
        assert table["rates"]["analyzer"] == dict.fromkeys(KINDS, 0.0)
        scan_id = submit(api, {"grid": CONTROL_GRID})
        assert_whole(api, scan_id)
        injected = api.get("/api/v1/sim/faults").json()["injected"]
        assert injected["stages"]["corrupt"] > 0
        assert injected["camera"]["frame_timeout"] + injected["lctf"]["drop"] > 0
        assert sum(injected["analyzer"].values()) == 0  # a rate of 0 injects nothing


def test_put_sets_the_whole_table_live(tmp_path: Path, database_url: str) -> None:
    with start(tmp_path, database_url) as api:
        operator = api.post("/api/v1/keys", json={"name": "op", "role": "operator"}).json()
        body = {"rates": {"analyzer": {"error": 0.1}, "stages": {"alarm": 0.05}}}
        r = api.put("/api/v1/sim/faults", json=body, headers={"X-API-Key": operator["key"]})
        assert r.status_code == 403
        r = api.put("/api/v1/sim/faults", json=body)
        assert r.status_code == 200, r.text
        assert r.json()["rates"]["analyzer"]["error"] == 0.1
        assert r.json()["rates"]["stages"] == {**dict.fromkeys(KINDS, 0.0), "alarm": 0.05}
        scan_id = submit(api, {"grid": CONTROL_GRID})
        assert_whole(api, scan_id)
        injected = api.get("/api/v1/sim/faults").json()["injected"]
        assert injected["analyzer"]["error"] + injected["stages"]["alarm"] > 0
        # A second PUT replaces the table: what it does not name is 0 again.
        r = api.put("/api/v1/sim/faults", json={"rates": {"camera": {"drop": 0.01}}})
        assert r.json()["rates"]["analyzer"]["error"] == 0.0
        assert r.json()["injected"] == injected  # counts are kept


def test_bad_rates_are_refused_naming_the_field(tmp_path: Path, database_url: str) -> None:
    with start(tmp_path, database_url) as api:
        for bad, field in (({"stages": {"stall": 1.5}}, "stall"),
                           ({"laser": {"drop": 0.1}}, "laser"),
                           ({"camera": {"smoke": 0.1}}, "smoke"),
                           # a rate is a number: true is not read as 1, "0.1" not as 0.1
                           ({"camera": {"frame_timeout": True}}, "frame_timeout"),
                           ({"lctf": {"drop": "0.1"}}, "drop")):
            r = api.put("/api/v1/sim/faults", json={"rates": bad})
            assert r.status_code == 422, (bad, r.text)
            assert field in json.dumps(r.json()["detail"])
        assert api.get("/api/v1/sim/faults").json()["rates"]["stages"]["stall"] == 0.0


def test_hardware_rig_has_no_faults_to_set(tmp_path: Path, database_url: str) -> None:
    with start(tmp_path, database_url, rig_factory=lambda config: fake_rig()[0]) as api:
        assert api.get("/api/v1/sim/faults").status_code == 409
        r = api.put("/api/v1/sim/faults", json={"rates": {}})
        assert r.status_code == 409 and "hardware" in r.json()["detail"]
