"""The dashboard as a viewer key sees it, in headless Chromium against a real `gonio serve`:
the controls it cannot use are disabled, a refusal reads as a permission problem, the queue's
times carry their zone, and the inversion detail follows the plotted scan."""

from __future__ import annotations

import re
from typing import Any

import httpx

from tests.deploy.dashboard_page import browser, signed_in  # noqa: F401 - fixture
from tests.deploy.test_dashboard_browser import service  # noqa: F401 - fixture
from tests.service.live_service import LiveService
from tests.service.ops_app import wait_until

GRID = {"grid": {"theta_i": [50], "theta_r": {"start": 0, "stop": 60, "step": 10},
                 "phi": [180], "wavelength_nm": [600]}}
OPERATOR_CONTROLS = ("submit", "lock-acquire", "lock-release", "invert", "invert-joint",
                     "estop-release", "pause", "resume", "abort")
UTC_TIME = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC$")


def _completed_scan(live: LiveService, headers: dict[str, str]) -> int:
    r = httpx.post(f"{live.url}/api/v1/scans", json=GRID, headers=headers, timeout=30)
    assert r.status_code == 201, r.text
    scan_id = int(r.json()["id"])
    wait_until(lambda: httpx.get(f"{live.url}/api/v1/scans/{scan_id}", headers=headers).json(),
               lambda s: s["status"] == "completed", f"scan {scan_id}", polls=6000)
    return scan_id


def test_a_viewer_sees_disabled_controls_and_the_fit_of_the_plotted_scan(
    service: LiveService, browser: Any  # noqa: F811
) -> None:
    admin = {"X-API-Key": service.admin_key}
    fitted = _completed_scan(service, admin)
    plain = _completed_scan(service, admin)
    r = httpx.post(f"{service.url}/api/v1/scans/{fitted}/inversions", headers=admin,
                   json={"seed": 1, "population_size": 16, "max_generations": 5,
                         "compare": False}, timeout=30)
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    wait_until(lambda: httpx.get(f"{service.url}/api/v1/inversions/{job_id}", headers=admin).json(),
               lambda j: j["status"] == "done", f"inversion {job_id}", polls=6000)

    viewer = service.create_key("dashboard-viewer", "viewer")
    with signed_in(browser, service, viewer) as (page, errors):
        page.wait_for_function(
            "document.querySelector('#whoami').textContent.includes('viewer')")
        assert "watch only" in page.inner_text("#whoami")
        page.wait_for_selector(f"#queue tr[data-scan='{plain}']")
        for control in OPERATOR_CONTROLS:
            assert page.locator(f"#{control}").is_disabled(), control

        # queue times say their zone (the "created" column, the sixth)
        created = page.locator(f"#queue tr[data-scan='{plain}'] td").nth(5).inner_text()
        assert UTC_TIME.match(created), created

        # the inversion detail follows the plotted scan, both ways
        page.select_option("#plot-scan", str(plain))
        page.wait_for_selector("#no-inversion")
        assert f"scan {plain} has no inversion" in page.inner_text("#inversion-detail")
        page.select_option("#plot-scan", str(fitted))
        page.wait_for_function(
            f"document.querySelector('#inversion-detail').textContent"
            f".includes('of scan {fitted}')")

        # had the page let it through (a key demoted while open), the 403 says why
        page.evaluate("document.getElementById('submit').disabled = false")
        page.click("#submit")
        page.wait_for_function(
            "document.querySelector('#toast').textContent.includes('not permitted')")
        toast = page.inner_text("#toast")
        assert "operator" in toast and "rejected" not in toast

        # the E-STOP works for a viewer (anyone who sees a collision coming); its release not
        assert page.locator("#estop").is_enabled()
        page.click("#estop")
        page.wait_for_selector("#estop-state:not([hidden])")
        assert page.locator("#estop-release").is_disabled()
        devices = httpx.get(f"{service.url}/api/v1/devices", headers=admin, timeout=30).json()
        assert devices["estop"]["engaged"] is True
        released = httpx.post(f"{service.url}/api/v1/estop/release", headers=admin, timeout=30)
        assert released.status_code == 200, released.text
        assert not errors, f"JavaScript errors on the page: {errors}"

