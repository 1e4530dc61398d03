"""The dashboard draws a spectral inversion: each parameter against λ with its interval.

A real `gonio serve`, a three-wavelength dataset imported over HTTP and fitted as one job
with σ shared; then headless Chromium (Debian's package) opens the job from the list. The
screenshot is kept at test-artifacts/dashboard-spectral.png.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

import pbrdf
from pbrdf.batch import Geometry
from tests.deploy.dashboard_page import browser, signed_in  # noqa: F401 - fixture
from tests.service.live_service import LiveService, running_service

ROOT = Path(__file__).resolve().parents[2]
ARTIFACT = ROOT / "test-artifacts" / "dashboard-spectral.png"
WAVELENGTHS = (500.0, 600.0, 700.0)


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveService]:
    with running_service(tmp_path_factory.mktemp("spectral-service")) as live:
        yield live


def _rows() -> list[dict[str, float]]:
    rng = np.random.default_rng(3)
    ti = rng.choice([30.0, 45.0, 60.0], 60)
    tr = rng.choice(np.arange(0.0, 61.0, 10.0), 60)
    ph = rng.choice(np.arange(30.0, 331.0, 30.0), 60)
    rows = []
    for j, w in enumerate(WAVELENGTHS):
        params = pbrdf.MATERIALS["alumina_99"].replace(n=1.75 - 0.04 * j)
        dolp = Geometry(ti, tr, ph).evaluate(params.to_array()[None]).dolp[0]
        dolp = np.clip(dolp + rng.normal(0.0, 0.003, dolp.size), 0.0, 1.0)
        rows += [{"theta_i": float(a), "theta_r": float(b), "phi": float(c),
                  "wavelength_nm": w, "dolp": float(d)}
                 for a, b, c, d in zip(ti, tr, ph, dolp, strict=True)]
    return rows


def test_a_spectral_job_is_plotted_against_wavelength(
    service: LiveService, browser: Any  # noqa: F811 - the fixture's value
) -> None:
    key = service.create_key("spectral-operator", "operator")
    http = httpx.Client(base_url=service.url, headers={"X-API-Key": key}, timeout=30)
    dataset = http.post("/api/v1/datasets", json={"name": "three colours", "rows": _rows()})
    assert dataset.status_code == 201, dataset.text
    job = http.post(f"/api/v1/datasets/{dataset.json()['id']}/inversions",
                    json={"shared": ["sigma"], "seed": 1, "population_size": 16,
                          "max_generations": 6, "compare": False}).json()
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        job = http.get(f"/api/v1/inversions/{job['id']}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            break
        time.sleep(0.2)
    assert job["status"] == "done", job
    http.close()

    with signed_in(browser, service, key) as (page, errors):
        try:
            _look(page, job)
        finally:
            ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(ARTIFACT), full_page=True)
    assert not errors, errors


def _look(page: Any, job: dict[str, Any]) -> None:
    row = f"#inversions tr[data-job='{job['id']}']"
    page.wait_for_selector(row)
    assert "dataset" in page.inner_text(row)
    page.click(row)
    page.wait_for_selector("#spectral-plots svg")
    plots = page.locator("#spectral-plots [data-param]")
    assert plots.count() == 6  # n, k, σ, c, ρ0, R∞
    # one fitted value per wavelength in each plot, the interval's ends as two dashed lines
    for i in range(6):
        assert plots.nth(i).locator(".series-points circle").count() == len(WAVELENGTHS)
        assert plots.nth(i).locator(".series-line path").count() == 2
    assert "shared" in page.inner_text("#spectral-plots [data-param='sigma']")
    assert "shared" not in page.inner_text("#spectral-plots [data-param='n']")
    table = page.inner_text("#spectral-table")
    assert all(f"{w:g}" in table for w in WAVELENGTHS)
