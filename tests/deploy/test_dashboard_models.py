"""The dashboard draws a model selection: the ranked table, the verdict, the best model's
residuals, and every candidate's curve over the measured points of Fig. 8 and Fig. 10.

A real `gonio serve` on the twins with the `pplastic` sample of `examples/ci/rig-pplastic.yaml`,
a scan and a model selection started over HTTP; then headless Chromium (Debian's package)
opens the job from the list. The screenshot is kept at test-artifacts/dashboard-models.png.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.deploy.dashboard_page import browser, signed_in  # noqa: F401 - fixture
from tests.service.live_service import LiveService, running_service
from tests.xdist_groups import CPU_BOUND

ROOT = Path(__file__).resolve().parents[2]
ARTIFACT = ROOT / "test-artifacts" / "dashboard-models.png"
RIG = ROOT / "examples" / "ci" / "rig-pplastic.yaml"
# θi = 40°: Fig. 8 along θr at φ = 180°, Fig. 10 along φ at θr = 40°.
PLAN = {"grid": {"theta_i": [40, 55], "theta_r": {"start": 0, "stop": 60, "step": 10},
                 "phi": {"start": 0, "stop": 330, "step": 30}, "wavelength_nm": [600]}}
SELECTION = {"models": ["paper", "pplastic"], "seed": 2, "folds": 3,
             "population_size": 16, "max_generations": 10, "patience": 3}

pytestmark = CPU_BOUND


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveService]:
    with running_service(tmp_path_factory.mktemp("models-service"), "--rig", str(RIG)) as live:
        yield live


def _until(fetch: Any, done: Any, what: str, seconds: float = 240.0) -> Any:
    deadline = time.monotonic() + seconds
    while True:
        value = fetch()
        if done(value):
            return value
        assert time.monotonic() < deadline, f"{what}: still {value}"
        time.sleep(0.3)


def test_a_model_selection_is_drawn_with_every_candidate(
    service: LiveService, browser: Any  # noqa: F811 - the fixture's value
) -> None:
    key = service.create_key("models-operator", "operator")
    http = httpx.Client(base_url=service.url, headers={"X-API-Key": key}, timeout=30)
    scan = http.post("/api/v1/scans", json=PLAN)
    assert scan.status_code == 201, scan.text
    scan_id = scan.json()["id"]
    _until(lambda: http.get(f"/api/v1/scans/{scan_id}").json()["status"],
           lambda s: s not in ("queued", "running"), f"scan {scan_id}")
    started = http.post(f"/api/v1/scans/{scan_id}/model-selection", json=SELECTION)
    assert started.status_code == 202, started.text
    job = _until(lambda: http.get(f"/api/v1/inversions/{started.json()['id']}").json(),
                 lambda j: j["status"] in ("done", "failed", "cancelled"), "model selection")
    assert job["status"] == "done", job["error"]
    candidates = len(job["result"]["models"])
    # θi = 40°, φ = 180°: θr 0…60° every 10°; θr = 40°: 12 azimuths, φ = 0° on the source
    on_fig8 = 7
    on_fig10 = 11

    with signed_in(browser, service, key, height=1100) as (page, errors):
        page.wait_for_selector(f"#inversions tr[data-job='{job['id']}']")
        assert "models" in page.inner_text(f"#inversions tr[data-job='{job['id']}']")
        page.click(f"#inversions tr[data-job='{job['id']}']")
        page.wait_for_selector("#model-ranking")
        rows = page.locator("#model-ranking tbody tr")
        assert rows.count() == candidates
        assert page.locator(f"#model-ranking tr.best[data-model='{job['result']['best']}']"
                            ).count() == 1
        header = page.inner_text("#model-ranking thead")
        for column in ("χ²/dof", "AIC", "BIC", "CV RMSE DoLP"):
            assert column in header
        assert job["result"]["best"] in page.inner_text("#selection-verdict")
        for axis in ("theta_r", "phi"):
            plot = page.locator(f"#inversion-detail .residual-plot[data-axis={axis}]")
            assert plot.locator(".series-points circle").count() > 0
        # every candidate's curve over the measured points, on both figures
        page.select_option("#plot-theta-i", "40")
        count = "document.querySelectorAll('{}').length === {}"
        page.wait_for_function(" && ".join([
            count.format("#fig8 .series-line", candidates),
            count.format("#fig8 .series-points circle", on_fig8),
            count.format("#fig10 .series-line", candidates),
            count.format("#fig10 .series-points circle", on_fig10),
        ]))
        assert "model selection" in page.inner_text("#model-note")
        legend = page.inner_text("#fig8")
        assert all(e["model"] in legend for e in job["result"]["models"])
        ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=str(ARTIFACT), full_page=True)
    assert not errors, f"JavaScript errors on the page: {errors}"
