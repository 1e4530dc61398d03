"""The dashboard in headless Chromium (Debian's package) against a real `gonio serve`.

Load the page, enter the key, preview and submit a plan from the form, watch the scan
progress arrive over server-sent events, press pause, see the plots drawn from the stored
points with the model curves. The screenshot is kept at test-artifacts/dashboard.png.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.deploy.dashboard_page import TIMEOUT_MS, browser  # noqa: F401 - fixture
from tests.service.live_service import LiveService, running_service

ROOT = Path(__file__).resolve().parents[2]
ARTIFACT = ROOT / "test-artifacts" / "dashboard.png"
FAILURE = ROOT / "test-artifacts" / "dashboard-failure.png"


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveService]:
    with running_service(tmp_path_factory.mktemp("dashboard-service")) as live:
        yield live


def test_dashboard_watch_a_scan_pause_it_and_see_the_plots(
    service: LiveService, browser: Any  # noqa: F811 - the fixture's value
) -> None:
    # Playwright evaluates wait_for_function's predicate with eval, which the page's CSP
    # forbids, as it should; the CSP itself is checked in test_docs_browser.py.
    page = browser.new_page(viewport={"width": 1400, "height": 1000}, bypass_csp=True)
    try:
        _walk_through(service, page)
    except BaseException:
        # what the page looked like when it went wrong, beside the normal artifact
        FAILURE.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(FAILURE), full_page=True)
        raise
    finally:
        page.close()


def _walk_through(service: LiveService, page: Any) -> None:
    key = service.create_key("dashboard-operator", "operator")
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.set_default_timeout(TIMEOUT_MS)

    page.goto(service.url + "/")
    assert page.locator("#estop").is_visible()
    # a favicon that needs no request (the page fetches nothing from elsewhere)
    assert page.evaluate("document.querySelector('link[rel=icon]').href").startswith(
        "data:image/svg+xml")
    page.fill("#api-key", key)
    page.click("#key-form button")
    assert page.evaluate("localStorage.getItem('gonio.apiKey')") == key
    page.wait_for_selector("#conn.conn-live")  # the event stream is connected
    page.wait_for_selector("#devices tr[data-device='incidence']")
    assert page.locator("#devices tr[data-device='lctf'] .badge").inner_text() == "ok"
    page.click("#lock-acquire")  # hold the rig while driving it from this page
    page.wait_for_function(
        "document.querySelector('#lock-state').textContent.includes('held by dashboard-operator')"
    )

    # a disabled Abort is drawn grey, not in the armed red of an active one
    assert page.locator("#abort").is_disabled()
    assert page.evaluate("getComputedStyle(document.querySelector('#abort')).color") != (
        page.evaluate("getComputedStyle(document.querySelector('#estop')).backgroundColor"))
    assert page.evaluate("getComputedStyle(document.querySelector('#abort')).color") != (
        "rgb(198, 40, 40)")

    # a preset's preview goes away once the form says something else (the custom grid)
    page.click("#preview")
    page.wait_for_selector("#preview-points")
    page.select_option("#plan-preset", "")
    assert page.locator("#preview-points").count() == 0

    # A custom grid from the form: long enough for a pause to land before the end.
    page.fill("#grid-theta_i", "40, 50, 60")
    page.fill("#grid-theta_r", "0:60:10")
    page.fill("#grid-phi", "0:345:15")
    page.fill("#plan-repeats", "3")
    page.click("#preview")
    page.wait_for_selector("#preview-points")
    points = int(page.inner_text("#preview-points").split()[0])
    skipped = int(page.inner_text("#preview-skipped").split()[0])
    assert points + skipped == 3 * 7 * 24 and skipped >= 1  # φ 0°, θr = θi is on the source
    assert "estimated" in page.inner_text("#preview-duration")
    assert "real rig" in page.inner_text("#preview-duration")  # not the simulated rig's time
    assert "simulated" in page.inner_text("#preview-time-note")

    page.click("#submit")
    page.wait_for_function(
        "document.querySelector('#current-status')?.textContent === 'running'"
        " && Number(document.querySelector('#progress-fill').dataset.done) >= 3"
    )
    # the rigs panel follows the scan's events (it polled every 10 s and showed none)
    running = httpx.get(f"{service.url}/api/v1/scans", params={"status": "running"},
                        headers={"X-API-Key": key}).json()
    page.wait_for_function(
        "(id) => [...document.querySelectorAll('#rigs tr[data-rig] td')]"
        ".some((td) => td.textContent === `#${id}`)", arg=running[0]["id"], timeout=5_000)
    page.click("#pause")
    page.wait_for_function("document.querySelector('#current-status')?.textContent === 'paused'")

    # The devices panel followed the scan's motion: each stage row shows where the API's
    # fresh probe (the rig is idle now) finds it, not the position it had before the scan.
    found = httpx.get(f"{service.url}/api/v1/devices", headers={"X-API-Key": key}).json()
    for stage in ("incidence", "detection", "azimuth"):
        want = found[stage]["position_deg"]
        page.wait_for_function(
            "([name, want]) => { const row = document.querySelector("
            "`#devices tr[data-device='${name}']`);"
            " return row && Math.abs(JSON.parse(row.title).position_deg - want) < 0.01; }",
            arg=[stage, want], timeout=5_000)

    scans = httpx.get(f"{service.url}/api/v1/scans", headers={"X-API-Key": key}).json()
    scan = scans[0]
    assert scan["status"] == "paused"
    assert 0 < scan["points"]["done"] < points

    # Fig. 7 draws one polar cell per stored geometry, once the page has the paused scan's points
    done = scan["points"]["done"]
    page.wait_for_function(f"document.querySelectorAll('#fig7 path.cell').length === {done}")

    # resume from the page; the scan finishes and every plot fills in
    page.click("#resume")
    page.wait_for_function(
        "document.querySelector('#queue tr[data-scan] .badge')?.textContent === 'completed'"
    )
    page.wait_for_function(f"document.querySelectorAll('#fig7 path.cell').length === {points}")
    assert "White wedges" in page.inner_text("#fig7-note")  # the skipped geometries, explained
    page.wait_for_function(
        "document.querySelectorAll('#fig8 .series-line').length === 3"
        " && document.querySelectorAll('#fig8 .series-points circle').length === 7"
        # θr = θi = 40°: 24 azimuths but φ = 0° (detector on the source) is skipped
        " && document.querySelectorAll('#fig10 .series-points circle').length === 23"
    )
    legend = page.inner_text("#fig8")
    assert "this model" in legend and "reference 1" in legend and "reference 2" in legend

    # an inversion of the plotted scan, its parameters with intervals and the comparison
    page.click("#invert")
    page.wait_for_selector("#inversion-detail svg", timeout=120_000)
    intervals = page.locator("#inversion-detail > div").first
    assert intervals.locator("svg circle").count() == 6  # n, k, σ, c, ρ0, R∞
    # the fit verdict next to the intervals, and residuals against θr and φ
    assert "χ²/dof" in page.inner_text("#fit-verdict")
    assert page.locator("#fit-verdict [data-adequate]").count() == 1
    for axis in ("theta_r", "phi"):
        plot = page.locator(f"#inversion-detail .residual-plot[data-axis={axis}]")
        assert plot.locator(".series-points circle").count() > 0
    assert "reference_2" in page.inner_text("#comparison")
    page.wait_for_function("document.querySelector('#model-note').textContent.includes('inversion')")

    ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
    page.evaluate("window.scrollTo(0, 0)")  # the sticky header belongs at the top of the shot
    page.screenshot(path=str(ARTIFACT), full_page=True)
    assert ARTIFACT.stat().st_size > 10_000
    assert not errors, f"JavaScript errors on the page: {errors}"
