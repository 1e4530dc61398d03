"""The dashboard, `/docs` and `/redoc` in headless Chromium under the service's
Content-Security-Policy: each page works, the console reports no CSP violation, and no page
may be framed (issue 22: none of them sent a CSP, so any site could frame the dashboard).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from tests.deploy.dashboard_page import TIMEOUT_MS, browser  # noqa: F401 - fixture
from tests.service.live_service import LiveService, running_service


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveService]:
    with running_service(tmp_path_factory.mktemp("docs-service")) as live:
        yield live


def _watched(browser: Any) -> tuple[Any, list[str]]:  # noqa: F811 - the fixture's value
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.set_default_timeout(TIMEOUT_MS)
    problems: list[str] = []
    page.on("console", lambda msg: problems.append(msg.text)
            if "Content Security Policy" in msg.text else None)
    page.on("pageerror", lambda exc: problems.append(str(exc)))
    # A failed load names no URL in the console: its response does (the browser's own
    # /favicon.ico probe is no part of the pages).
    page.on("response", lambda r: problems.append(f"{r.status} {r.url}")
            if r.status >= 400 and not r.url.endswith("/favicon.ico") else None)
    return page, problems


REDOC_BADGE = "https://cdn.redoc.ly/redoc/logo-mini.svg"
PAGES = {
    "/": "#estop",  # the dashboard's e-stop button
    "/docs": ".opblock",  # Swagger UI drew an operation
    "/redoc": "[data-section-id]",  # ReDoc drew a section
}


@pytest.mark.parametrize("path", list(PAGES))
def test_the_page_works_under_its_csp(service: LiveService, browser: Any, path: str  # noqa: F811
                                      ) -> None:
    page, problems = _watched(browser)
    try:
        response = page.goto(service.url + path)
        assert "frame-ancestors 'none'" in response.headers["content-security-policy"]
        page.wait_for_selector(PAGES[path])
        page.wait_for_load_state("networkidle")
    finally:
        page.close()
    # ReDoc's "API docs by Redocly" badge comes from its CDN: blocked on purpose (no CDN,
    # service/api/docs_pages.py); the page works without it.
    assert [p for p in problems if REDOC_BADGE not in p] == []


def test_another_site_cannot_frame_the_dashboard(service: LiveService, browser: Any  # noqa: F811
                                                 ) -> None:
    page, problems = _watched(browser)
    try:
        page.set_content(f'<iframe id="f" src="{service.url}/"></iframe>')  # waits for load
        assert page.frame_locator("#f").locator("#estop").count() == 0  # not rendered
    finally:
        page.close()
    assert any("frame-ancestors" in p for p in problems), problems  # and the browser says why
