"""An example CI check: scans on `gonio serve` (simulated rig) with faults on, none lost.

What a lab's own script does against the rig, made to prove itself under faults: wait for
the service, optionally set the fault rates (`PUT /api/v1/sim/faults`, admin key), queue
`--scans` small scans, resume any that a persistent fault paused (as an operator would after
a look), and check that every planned geometry of each was stored exactly once. Prints the
faults the twins injected; exit status 0 if all is well, 1 otherwise.

    GONIO_URL=http://127.0.0.1:8000 GONIO_API_KEY=… python examples/ci/check_scans.py \
        [--faults examples/ci/faults.json] [--scans 2] [--timeout 600]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import httpx

GRID = {"theta_i": [40.0, 50.0], "theta_r": {"start": 0, "stop": 60, "step": 20},
        "phi": [90.0, 180.0], "wavelength_nm": [600.0]}  # 16 geometries
FINAL = {"completed", "failed", "aborted"}
MAX_RESUMES = 20


def wait_healthy(http: httpx.Client, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if http.get("/healthz").status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.5)
    raise SystemExit("the service did not become healthy")


def run_scan(http: httpx.Client, deadline: float) -> tuple[dict[str, Any], int]:
    """Queue one scan and see it to its end; returns the scan and how often it was resumed."""
    r = http.post("/api/v1/scans", json={"grid": GRID, "sample": {"material": "iron"}})
    r.raise_for_status()
    scan_id = r.json()["id"]
    resumes = 0
    while time.monotonic() < deadline:
        scan = http.get(f"/api/v1/scans/{scan_id}").json()
        if scan["status"] in FINAL:
            return scan, resumes
        if scan["status"] == "paused" and resumes < MAX_RESUMES:
            print(f"scan {scan_id} paused ({scan['reason']}); resuming", file=sys.stderr)
            http.post(f"/api/v1/scans/{scan_id}/resume").raise_for_status()
            resumes += 1
        time.sleep(0.2)
    raise SystemExit(f"scan {scan_id} did not finish in time")


def problems_of(http: httpx.Client, scan: dict[str, Any]) -> list[str]:
    """What is wrong with a finished scan's data: lost or duplicated geometries."""
    rows = http.get(f"/api/v1/scans/{scan['id']}/stokes").json()
    keys = [(r["theta_i"], r["theta_r"], r["phi"], r["wavelength_nm"]) for r in rows]
    planned = scan["points"]["total"] - scan["points"]["skipped"]
    found = []
    if scan["status"] != "completed":
        found.append(f"scan {scan['id']} ended {scan['status']}: {scan['reason']}")
    if len(keys) != len(set(keys)):
        found.append(f"scan {scan['id']}: {len(keys) - len(set(keys))} duplicated points")
    if len(set(keys)) != planned:
        found.append(f"scan {scan['id']}: {planned - len(set(keys))} of {planned} points lost")
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--url", default=os.environ.get("GONIO_URL", "http://127.0.0.1:8000"))
    parser.add_argument("--api-key", default=os.environ.get("GONIO_API_KEY"))
    parser.add_argument("--faults", type=Path, help="JSON fault table to PUT first (admin)")
    parser.add_argument("--scans", type=int, default=2)
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds for it all")
    args = parser.parse_args()
    if not args.api_key:
        parser.error("an API key is needed: --api-key or GONIO_API_KEY")

    deadline = time.monotonic() + args.timeout
    with httpx.Client(base_url=args.url, headers={"X-API-Key": args.api_key},
                      timeout=30) as http:
        wait_healthy(http, args.timeout)
        if args.faults is not None:
            r = http.put("/api/v1/sim/faults", json=json.loads(args.faults.read_text()))
            r.raise_for_status()
        problems: list[str] = []
        for _ in range(args.scans):
            scan, resumes = run_scan(http, deadline)
            problems += problems_of(http, scan)
            print(f"scan {scan['id']}: {scan['status']}, {scan['points']['done']} points, "
                  f"resumed {resumes}×")
        table = http.get("/api/v1/sim/faults").json()
    injected = {twin: {k: n for k, n in kinds.items() if n}
                for twin, kinds in table["injected"].items()}
    print("faults injected:", json.dumps(injected, sort_keys=True))
    for problem in problems:
        print("PROBLEM:", problem, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
