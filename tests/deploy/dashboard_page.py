"""Headless Chromium (Debian's package) for the dashboard's browser tests: the browser
fixture, and a dashboard page signed in with a key whose JavaScript errors are collected."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.service.live_service import LiveService

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]
TIMEOUT_MS = 60_000


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if not CHROMIUM.exists():
        found = shutil.which("chromium")
        pytest.fail(
            f"Chromium is not installed at {CHROMIUM}{f' (found {found})' if found else ''}: "
            "run `apt-get install -y chromium` (make system-deps; .ci/run does this). The "
            "dashboard is tested in a real browser, so this test fails rather than skips."
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@contextlib.contextmanager
def signed_in(browser: Any, service: LiveService, key: str, *,
              height: int = 1000) -> Iterator[tuple[Any, list[str]]]:
    """The dashboard opened with `key` entered, and the list its page errors land in; the
    page is closed on the way out."""
    # Playwright evaluates wait_for_function's predicate with eval, which the page's CSP
    # forbids, as it should; the CSP itself is checked in test_docs_browser.py.
    page = browser.new_page(viewport={"width": 1400, "height": height}, bypass_csp=True)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.set_default_timeout(TIMEOUT_MS)
    try:
        page.goto(service.url + "/")
        page.fill("#api-key", key)
        page.click("#key-form button")
        yield page, errors
    finally:
        page.close()
