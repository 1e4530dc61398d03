"""`GET /api/v1/scans/{id}/documents`: a scan as Bluesky documents, checked by event-model's
own schemas and routers, against the service's Stokes and capture tables."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import cv2
import event_model
import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.bluesky.frame_handler import PNG16Handler
from service.store.records import STOKES_COLUMNS
from tests.service.live_service import running_service
from tests.service.ops_app import make_key, run_scan, start_app, wait_until

GRID = {"grid": {"theta_i": [40, 50], "theta_r": [0, 20, 40], "phi": [180],
                 "wavelength_nm": [600], "repeats": 2}}
NDJSON = "application/x-ndjson"


def documents(client: TestClient, scan_id: int, **params: Any) -> list[tuple[str, dict]]:
    r = client.get(f"/api/v1/scans/{scan_id}/documents", params=params)
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith(NDJSON)
    return [tuple(json.loads(line)) for line in r.text.splitlines()]  # type: ignore[misc]


# kind: (the field naming its parent, the parent's kind, the field of its own id)
LINKS = {"descriptor": ("run_start", "start", "uid"),
         "resource": ("run_start", "start", "uid"),
         "datum": ("resource", "resource", "datum_id")}


class Order(event_model.DocumentRouter):
    """Checks what event-model's routers need of a run: each document after what it names."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: dict[str, set[str]] = {"start": set(), "descriptor": set(),
                                           "resource": set(), "datum": set()}
        self.stopped = False

    def _after_parent(self, kind: str, doc: dict) -> None:
        parent_field, parent, own = LINKS[kind]
        assert doc[parent_field] in self.seen[parent], (kind, doc)
        self.seen[kind].add(doc[own])

    def start(self, doc: dict) -> None:
        self.seen["start"].add(doc["uid"])

    def descriptor(self, doc: dict) -> None:
        self._after_parent("descriptor", doc)

    def resource(self, doc: dict) -> None:
        self._after_parent("resource", doc)

    def datum(self, doc: dict) -> None:
        self._after_parent("datum", doc)

    def event(self, doc: dict) -> None:
        assert doc["descriptor"] in self.seen["descriptor"]
        for key, filled in doc.get("filled", {}).items():
            assert filled is False and doc["data"][key] in self.seen["datum"]

    def stop(self, doc: dict) -> None:
        assert doc["run_start"] in self.seen["start"] and not self.stopped
        self.stopped = True


def check_valid(docs: list[tuple[str, dict]]) -> None:
    order = Order()
    for name, doc in docs:
        event_model.schema_validators[event_model.DocumentNames(name)].validate(doc)
        order(name, doc)


def by_stream(docs: list[tuple[str, dict]]) -> dict[str, list[dict]]:
    names = {d["uid"]: d["name"] for n, d in docs if n == "descriptor"}
    out: dict[str, list[dict]] = {name: [] for name in names.values()}
    for name, doc in docs:
        if name == "event":
            out[names[doc["descriptor"]]].append(doc)
    return out


def test_a_completed_scan_is_a_valid_run_equal_to_its_tables(tmp_path: Path,
                                                             database_url: str) -> None:
    with start_app(tmp_path, database_url) as client:
        scan_id = run_scan(client, GRID)
        docs = documents(client, scan_id)
        check_valid(docs)
        assert documents(client, scan_id) == docs  # same documents, uids and times each GET

        names = [n for n, _ in docs]
        assert names[0] == "start" and names[-1] == "stop" and names.count("start") == 1
        start, stop = docs[0][1], docs[-1][1]
        scan = client.get(f"/api/v1/scans/{scan_id}").json()
        assert start["scan_id"] == scan_id
        assert start["plan"] == scan["plan"] and start["rig_config"] == scan["rig_config"]
        assert start["sample"]["name"] == scan["plan"]["sample_name"]
        assert stop["exit_status"] == "success"

        streams = by_stream(docs)
        stokes = client.get(f"/api/v1/scans/{scan_id}/stokes").json()
        assert len(streams["primary"]) == len(stokes) == 6
        assert stop["num_events"] == {"primary": 6, "captures": 6 * 4 * 2}
        for seq, (event, row) in enumerate(zip(streams["primary"], stokes, strict=True), 1):
            assert event["seq_num"] == seq
            for column in STOKES_COLUMNS:
                if column in ("point_id", "visit_index", "brdf", "brdf_se"):
                    continue
                assert event["data"][column] == row[column], column  # bit-exact
            assert sorted(event["data"]["analyzer_deg"]) == scan["plan"]["analyzer_deg"]
        # An uncalibrated scan describes no BRDF.
        primary = next(d for n, d in docs if n == "descriptor" and d["name"] == "primary")
        assert "brdf" not in primary["data_keys"]
        assert primary["data_keys"]["theta_r"]["units"] == "deg"
        assert primary["data_keys"]["analyzer_deg"]["shape"] == [4]

        captures = client.get(f"/api/v1/scans/{scan_id}/captures").json()
        events = streams["captures"]
        assert len(events) == len(captures)
        for event, capture in zip(events, captures, strict=True):
            for key in ("analyzer_deg", "repeat", "roi_mean", "roi_std", "dark_mean",
                        "exposure_us", "gain_db"):
                assert event["data"][key] == capture[key], key
        # Each capture points at its point's event (by seq_num), in the point's order.
        point_of = {p["seq_num"]: p["data"]["theta_r"] for p in streams["primary"]}
        assert [point_of[e["data"]["point"]] for e in events] == [
            c["theta_r"] for c in captures]


def test_frames_are_external_data_a_handler_reads(tmp_path: Path, database_url: str) -> None:
    body = {"grid": {**GRID["grid"], "theta_r": [20], "repeats": 1},
            "options": {"save_frames": True}}
    with start_app(tmp_path, database_url) as client:
        scan_id = run_scan(client, body)
        docs = documents(client, scan_id)
        check_valid(docs)
        resources = [d for n, d in docs if n == "resource"]
        assert len(resources) == 1 and resources[0]["spec"] == "GONIO_PNG16"
        filler = event_model.Filler({"GONIO_PNG16": PNG16Handler}, inplace=False)
        filled = []
        for name, doc in docs:
            out = filler(name, doc)
            if name == "event" and "frame" in doc["data"]:
                filled.append(out[1])
        assert len(filled) == 2 * 4
        for event in filled:
            frame = event["data"]["frame"]
            assert isinstance(frame, np.ndarray) and frame.dtype == np.uint16
            # The acquisition took roi_mean from the frame in memory: the file is that frame.
            x, y, w, h = client.app.state.services.runtime.rig.camera.roi  # type: ignore[attr-defined]
            assert float(frame[y:y + h, x:x + w].mean()) == pytest.approx(
                event["data"]["roi_mean"], rel=1e-12)
        path = Path(resources[0]["root"]) / resources[0]["resource_path"]
        assert path.is_dir() and cv2.imread(str(next(path.iterdir())),
                                            cv2.IMREAD_UNCHANGED).dtype == np.uint16


def test_statuses_map_to_stops_and_a_follower_gets_the_live_points(
        tmp_path: Path, database_url: str) -> None:
    with start_app(tmp_path, database_url) as client:
        holder = make_key(client, "holder", "operator")
        r = client.post("/api/v1/control/acquire", json={"ttl_s": 300},
                        headers={"X-API-Key": holder})
        assert r.status_code == 200, r.text
        # Another key's scans wait in the queue while the lock is held.
        r = client.post("/api/v1/scans", json=GRID)
        assert r.status_code == 201, r.text
        aborted = r.json()["id"]
        assert [n for n, _ in documents(client, aborted)][-1] == "descriptor"  # queued: no stop
        r = client.post(f"/api/v1/scans/{aborted}/abort", headers={"X-API-Key": holder})
        assert r.status_code == 200, r.text
        docs = documents(client, aborted)
        check_valid(docs)
        assert docs[-1][0] == "stop" and docs[-1][1]["exit_status"] == "abort"
        assert docs[-1][1]["num_events"] == {"primary": 0, "captures": 0}

        scan_id = client.post("/api/v1/scans", json=GRID).json()["id"]
        followed: dict[str, Any] = {}

        def follow() -> None:
            followed["docs"] = documents(client, scan_id, follow="true")

        reader = threading.Thread(target=follow)
        reader.start()
        streams = client.app.state.event_streams  # type: ignore[attr-defined]
        wait_until(lambda: len(streams), lambda n: n == 1, "the follower's stream")
        assert client.get(f"/api/v1/scans/{scan_id}").json()["status"] == "queued"
        # The scan starts only now: every point reaches the follower as it is stored.
        client.post("/api/v1/control/release", headers={"X-API-Key": holder})
        reader.join(timeout=120)
        assert not reader.is_alive()
        docs = followed["docs"]
        check_valid(docs)
        assert docs == documents(client, scan_id)
        assert docs[-1][1]["exit_status"] == "success"
        assert len(by_stream(docs)["primary"]) == 6
        assert len(streams) == 0


def test_no_such_scan_is_a_404(tmp_path: Path, database_url: str) -> None:
    with start_app(tmp_path, database_url) as client:
        assert client.get("/api/v1/scans/999/documents").status_code == 404
        assert client.get("/api/v1/scans/999/documents",
                          params={"follow": "true"}).status_code == 404


def test_a_follower_ends_at_shutdown_and_the_service_stops_cleanly(tmp_path: Path) -> None:
    with running_service(tmp_path / "data") as service:
        holder = service.create_key("holder", "operator")
        admin = {"X-API-Key": service.admin_key}
        assert httpx.post(f"{service.url}/api/v1/control/acquire", json={"ttl_s": 300},
                          headers={"X-API-Key": holder}, timeout=30).is_success
        scan_id = httpx.post(f"{service.url}/api/v1/scans", json=GRID, headers=admin,
                             timeout=30).json()["id"]  # held in the queue by the lock
        lines: list[tuple[str, dict]] = []
        opened = threading.Event()

        def follow() -> None:
            with httpx.stream("GET", f"{service.url}/api/v1/scans/{scan_id}/documents",
                              params={"follow": "true"}, headers=admin, timeout=120) as r:
                for line in r.iter_lines():
                    lines.append(tuple(json.loads(line)))  # type: ignore[arg-type]
                    opened.set()

        reader = threading.Thread(target=follow)
        reader.start()
        assert opened.wait(60)
        service.process.terminate()  # SIGTERM: the stream must not hold the stop up
        reader.join(timeout=60)
        assert not reader.is_alive()
        assert service.process.wait(timeout=60) == 0
    assert [n for n, _ in lines] == ["start", "descriptor", "descriptor"]  # no stop: queued
